#!/usr/bin/env python3
"""Writes the structural seeds of fuzz/corpus/ that are made from the real files (run from
fuzz/; needs flatc from Debian's flatbuffers-compiler). The image seeds are the bundled photos
scaled down by ffmpeg (see README.md); tiny_*.tflite come from tests/data/tflite.

- tflite: each trained network's graph with every constant buffer cut to 8 bytes, so the seed
  keeps all operators and tensors (the structure the importer walks) in a few tens of KB.
- safetensors: the first few tensors of each bundled synthetic checkpoint, in a valid file
  with the original metadata, so the builders get as far as the first tensor left out.
- tfjs: the authors' model.json, a NUL, and 64 bytes of shard.
- npy: small float32/float64/int arrays, C and Fortran order.
- points: two small CSVs.
- onnx: small test graphs of tests/data/onnx (two-tensor arithmetic among them) and
  conformance cases of each lowering path
  (Resize's tap tables and its own modes, ConvTranspose's geometry, DepthToSpace, grouped and
  dilated convs, a Pad of a concat).
"""
import json, os, shutil, struct, subprocess, tempfile

SCHEMA = "../src/import/tflite/schema.fbs"


def shrink_tflite(src, dst):
    with tempfile.TemporaryDirectory() as d:
        subprocess.run(["flatc", "--json", "--strict-json", "--raw-binary", "--defaults-json",
                        "-o", d, SCHEMA, "--", src], check=True)
        j = os.path.join(d, os.path.splitext(os.path.basename(src))[0] + ".json")
        model = json.load(open(j))
        for b in model.get("buffers", []):
            if "data" in b:
                b["data"] = b["data"][:8]
        json.dump(model, open(j, "w"))
        subprocess.run(["flatc", "-b", "-o", d, SCHEMA, j], check=True)
        out = j[:-5] + ".tflite"
        os.replace(out if os.path.exists(out) else j[:-5] + ".bin", dst)


def safetensors_head(src, dst, keep):
    b = open(src, "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    header = json.loads(b[8:8 + n])
    base = 8 + n
    out, data = {"__metadata__": header.get("__metadata__", {})}, b""
    names = sorted((k for k in header if k != "__metadata__"),
                   key=lambda k: header[k]["data_offsets"][0])
    for k in names[:keep]:
        s, e = header[k]["data_offsets"]
        out[k] = dict(header[k], data_offsets=[len(data), len(data) + e - s])
        data += b[base + s:base + e]
    h = json.dumps(out, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    open(dst, "wb").write(struct.pack("<Q", len(h)) + h + data)


def npy(dst, descr, shape, payload, fortran=False):
    header = "{'descr': '%s', 'fortran_order': %s, 'shape': (%s), }" % (
        descr, fortran, "".join(f"{d}," for d in shape))
    header += " " * (-(len(header) + 11) % 64) + "\n"
    open(dst, "wb").write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) +
                          header.encode() + payload)


if __name__ == "__main__":
    for name in ["fastdepth_quant", "optimized_pydnet++"]:
        shrink_tflite(f"../weights/{name}.tflite", f"corpus/tflite/{name}_structure.tflite")
    kitti = "../weights/pydnet_kitti.tflite"
    if os.path.exists(kitti):
        shrink_tflite(kitti, "corpus/tflite/pydnet_kitti_structure.tflite")
    for name in ["pydnet_synthetic", "fastdepth_synthetic"]:
        safetensors_head(f"../weights/{name}.safetensors", f"corpus/safetensors/{name}_head.safetensors", 3)
    safetensors_head("../weights/pydnet_synthetic.safetensors", "corpus/safetensors/empty.safetensors", 0)
    model = open("../tests/data/pydnet_mobile_v2_tfjs_model.json", "rb").read()
    open("corpus/tfjs/pydnet_v2_model.json_shard", "wb").write(model + b"\0" + bytes(range(64)))
    open("corpus/tfjs/small.json", "wb").write(
        b'{"weightsManifest":[{"paths":["a.bin"],"weights":[{"name":"w","shape":[2],"dtype":"float32"}]}]}')
    f32 = struct.pack("<12f", *[i * 0.25 for i in range(12)])
    npy("corpus/npy/f4_2x2x3.npy", "<f4", [2, 2, 3], f32)
    npy("corpus/npy/f4_1x1x4x3.npy", "<f4", [1, 1, 4, 3], f32)
    npy("corpus/npy/f8_6.npy", "<f8", [6], struct.pack("<6d", *range(6)))
    npy("corpus/npy/i4_3.npy", "<i4", [3], struct.pack("<3i", 1, 2, 3))
    npy("corpus/npy/fortran.npy", "<f4", [3, 4], f32, fortran=True)
    open("corpus/points/three.csv", "w").write("x,y,depth_m\n10,20,1.5\n320.5,160,4\n# far\n600,300,12.25\n")
    open("corpus/points/one.csv", "w").write("5,5,2\n")
    for name in ["tiny", "acts", "bad_softmax", "gates"]:
        shutil.copy(f"../tests/data/onnx/{name}.onnx", f"corpus/onnx/{name}.onnx")
    for case in ["averagepool_2d_ceil", "maxpool_2d_pads", "resize_downsample_scales_nearest",
                 "resize_upsample_sizes_nearest_axes_3_2", "resize_downsample_sizes_nearest_not_larger",
                 "convtranspose_output_shape", "convtranspose_group_2", "convtranspose_dilations",
                 "depthtospace_crd_mode_example", "pytorch_Conv2d_groups", "pytorch_Conv2d_dilated",
                 "pytorch_ReflectionPad2d"]:
        shutil.copy(f"../tests/data/onnx/conformance/{case}/model.onnx", f"corpus/onnx/{case}.onnx")

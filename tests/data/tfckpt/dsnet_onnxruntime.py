"""DSNet's graph as wgdepth writes it (`wgdepth export --model dsnet`), run by onnxruntime
against TensorFlow's float64 result: an engine other than wgdepth's own kernels runs the graph
wgdepth builds from the checkpoint, and a CPU-native peer for `wgdepth bench --model dsnet`.

    pip install onnx onnxruntime numpy
    cargo build --release
    python3 tests/data/tfckpt/dsnet_onnxruntime.py [--wgdepth target/release/wgdepth] [--bench]

It rebuilds the checkpoint from the committed skeleton (as tests/tf_checkpoint.rs does), exports
it, checks the file with `onnx.checker`, and prints the worst element against
`dsnet_{W}x{H}.npy` at each size; with `--bench`, onnxruntime's median of 10 runs after 2 at
640x384 (CPU execution provider, 2 threads).
"""
import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import onnx
import onnxruntime as ort

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
from fill import fill  # noqa: E402 (tests/data/fill.py)

SIZES = [(640, 384), (1024, 320)]


def rebuild(folder):
    """The checkpoint in `folder`: the index as TensorFlow wrote it, the data shard rebuilt from
    its skeleton and checked by its SHA-256."""
    with open(os.path.join(HERE, "omeganet.data.json")) as f:
        meta = json.load(f)
    with open(os.path.join(HERE, "omeganet.data.skel"), "rb") as f:
        skel = f.read()
    data = bytearray()
    pos = 0  # where the skeleton is read from
    for at, name, n, s, o in meta["holes"]:
        keep = at - len(data)
        data += skel[pos:pos + keep]
        pos += keep
        data += fill(name, n, s, o).astype("<f4").tobytes()
    data += skel[pos:]
    assert len(data) == meta["bytes"] and hashlib.sha256(data).hexdigest() == meta["sha256"]
    with open(os.path.join(folder, "omeganet.data-00000-of-00001"), "wb") as f:
        f.write(data)
    with open(os.path.join(HERE, "omeganet.index"), "rb") as f:
        index = f.read()
    with open(os.path.join(folder, "omeganet.index"), "wb") as f:
        f.write(index)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wgdepth", default=os.path.join(HERE, "../../../target/release/wgdepth"))
    ap.add_argument("--bench", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rebuild(tmp)
        path = os.path.join(tmp, "dsnet.onnx")
        out = subprocess.run([args.wgdepth, "export", "--model", "dsnet", "--weights", tmp,
                              "--output", path], check=True, capture_output=True, text=True)
        print(out.stdout.strip())
        onnx.checker.check_model(onnx.load(path), full_check=True)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 2
        sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
        name = sess.get_inputs()[0].name
        for w, h in SIZES:
            x = fill("input", h * w * 3, 0.5, 0.5).reshape(1, h, w, 3).transpose(0, 3, 1, 2)
            got = sess.run(None, {name: np.ascontiguousarray(x)})[0]
            want = np.load(os.path.join(HERE, f"dsnet_{w}x{h}.npy")).transpose(0, 3, 1, 2)
            assert got.shape == want.shape, (got.shape, want.shape)
            err = np.abs(got - want)
            i = np.unravel_index(err.argmax(), err.shape)
            print(f"{w}x{h}: onnxruntime {ort.__version__} off TensorFlow's float64 result by at "
                  f"most {err.max():.3g} at {tuple(int(j) for j in i)} "
                  f"({got[i]:.6f} vs {want[i]:.6f})")
        if args.bench:
            w, h = SIZES[0]
            x = np.ascontiguousarray(
                fill("input", h * w * 3, 0.5, 0.5).reshape(1, h, w, 3).transpose(0, 3, 1, 2))
            times = []
            for i in range(12):
                t = time.perf_counter()
                sess.run(None, {name: x})
                if i >= 2:
                    times.append((time.perf_counter() - t) * 1e3)
            print(f"{w}x{h}: onnxruntime CPU, 2 threads, median of 10 after 2: "
                  f"{np.median(times):.1f} ms (min {min(times):.1f}, max {max(times):.1f})")


if __name__ == "__main__":
    main()

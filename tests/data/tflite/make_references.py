#!/usr/bin/env python3
"""Build the committed reference outputs, validate float_reference.py against
ai-edge-litert, and time ai-edge-litert.

Usage (from this directory, in a venv with numpy, pillow, ai-edge-litert, tflite):
    python make_references.py            # everything; writes *.npy and results.txt
    python make_references.py --no-timing

Inputs (read-only):
    /work/shared/data/weights/optimized_pydnet++.tflite
    /work/shared/data/weights/fastdepth_quant.tflite
    /work/shared/data/fastdepth_official/{rgb,pred}.npy
    ../../../data/images/street.png
Environment overrides: WGDEPTH_SHARED (default /work/shared/data).

Scratch models written to $TMPDIR (default /tmp): float-weight variants of both
graphs (int8 weights dequantized into float32 buffers, activation quantization
removed, QUANTIZE/DEQUANTIZE dropped) and a 320x256 variant of pydnet-v1 whose
TRANSPOSE_CONV output_shape and RESIZE size constants are patched. Nothing there is
committed.
"""
import copy
import os
import platform
import sys
import tempfile
import time

import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from dump_ops import load_model  # noqa: E402
from float_reference import FloatGraph, dequantize_const  # noqa: E402

from ai_edge_litert import schema_py_generated as schema  # noqa: E402
from ai_edge_litert.interpreter import Interpreter, OpResolverType  # noqa: E402
from ai_edge_litert.tools import flatbuffer_utils  # noqa: E402

SHARED = os.environ.get("WGDEPTH_SHARED", "/work/shared/data")
PYDNET = os.path.join(SHARED, "weights/optimized_pydnet++.tflite")
FASTDEPTH = os.path.join(SHARED, "weights/fastdepth_quant.tflite")
FD_DIR = os.path.join(SHARED, "fastdepth_official")
STREET = os.path.abspath(os.path.join(HERE, "../../../data/images/street.png"))
TMP = tempfile.gettempdir()

LOG = []


def save(name, arr):
    """C-order .npy (format 1.0, little-endian) so a Rust reader needs no transposes."""
    arr = np.ascontiguousarray(arr)
    if arr.dtype != np.uint8:
        arr = arr.astype("<f4")
    np.save(os.path.join(HERE, name), arr)


def log(s=""):
    print(s, flush=True)
    LOG.append(s)


# ----------------------------------------------------------------------------
# model rewriting (object API of the LiteRT schema)
# ----------------------------------------------------------------------------


def rewrite_model(src, dst, dequant=True, new_hw=None):
    """Write a variant of src.

    dequant: replace every quantized constant by its float32 dequantization
             ((q - zp) * scale, the same function float_reference uses), make all
             activations FLOAT32 without quantization, drop QUANTIZE/DEQUANTIZE.
    new_hw:  (H, W) for an NHWC input: set the input shape and patch every
             TRANSPOSE_CONV output_shape (-> 2x its input, computed by
             shape propagation of strides) and RESIZE size constant (scaled).
    """
    raw = open(src, "rb").read()
    parsed = load_model(src)
    m = flatbuffer_utils.read_model_from_bytearray(bytearray(raw))
    sg = m.subgraphs[0]
    opnames = {i: flatbuffer_utils.opcode_to_name(m, i) for i in range(len(m.operatorCodes))}

    def new_buffer(arr):
        b = schema.BufferT()
        b.data = np.frombuffer(np.ascontiguousarray(arr).tobytes(), np.uint8)
        m.buffers.append(b)
        return len(m.buffers) - 1

    if dequant:
        for i, t in enumerate(sg.tensors):
            pt = parsed["tensors"][i]
            if pt["data"] is not None:
                if pt["quant"] is not None and len(pt["quant"]["scale"]) and pt["dtype"] in ("INT8", "UINT8", "INT32", "INT16"):
                    t.buffer = new_buffer(dequantize_const(pt).astype(np.float32))
                    t.type = schema.TensorType.FLOAT32
                    t.quantization = None
                elif pt["dtype"] == "FLOAT16":
                    t.buffer = new_buffer(pt["data"].astype(np.float32))
                    t.type = schema.TensorType.FLOAT32
            else:
                if t.type in (schema.TensorType.INT8, schema.TensorType.UINT8):
                    t.type = schema.TensorType.FLOAT32
                t.quantization = None
        # drop identity ops
        keep = []
        for op in sg.operators:
            if opnames[op.opcodeIndex] in ("QUANTIZE", "DEQUANTIZE"):
                a, b = op.inputs[0], op.outputs[0]
                if b in list(sg.outputs):
                    # make a's producer write b directly; consumers of a read b
                    for o2 in sg.operators:
                        o2.outputs = [b if x == a else x for x in o2.outputs]
                        o2.inputs = [b if x == a else x for x in o2.inputs]
                    sg.inputs = [b if x == a else x for x in sg.inputs]
                else:
                    for o2 in sg.operators:
                        o2.inputs = [a if x == b else x for x in o2.inputs]
                    sg.outputs = [a if x == b else x for x in sg.outputs]
                continue
            keep.append(op)
        sg.operators = keep

    if new_hw is not None:
        H, W = new_hw
        t_in = sg.tensors[sg.inputs[0]]
        dH, dW = int(t_in.shape[1]), int(t_in.shape[2])
        t_in.shape = np.array([1, H, W, t_in.shape[3]], np.int32)
        t_in.shapeSignature = None
        for op in sg.operators:
            name = opnames[op.opcodeIndex]
            if name == "TRANSPOSE_CONV":
                t = sg.tensors[op.inputs[0]]
                old = parsed["tensors"][op.inputs[0]]["data"]
                new = np.array([old[0], old[1] * H // dH, old[2] * W // dW, old[3]], np.int32)
                t.buffer = new_buffer(new)
            elif name in ("RESIZE_BILINEAR", "RESIZE_NEAREST_NEIGHBOR"):
                t = sg.tensors[op.inputs[1]]
                old = parsed["tensors"][op.inputs[1]]["data"]
                t.buffer = new_buffer(np.array([old[0] * H // dH, old[1] * W // dW], np.int32))
        for t in sg.tensors:  # let the interpreter re-infer activation shapes
            t.shapeSignature = None
    open(dst, "wb").write(flatbuffer_utils.convert_object_to_bytearray(m))
    return dst


# ----------------------------------------------------------------------------
# LiteRT helpers
# ----------------------------------------------------------------------------


def litert_run(model_path, x, preserve=False, threads=2, resolver=None):
    kw = dict(model_path=model_path, num_threads=threads)
    if preserve:
        kw["experimental_preserve_all_tensors"] = True
        kw["experimental_op_resolver_type"] = OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES
    if resolver is not None:
        kw["experimental_op_resolver_type"] = resolver
    it = Interpreter(**kw)
    inp = it.get_input_details()[0]
    if list(inp["shape"]) != list(x.shape):
        it.resize_tensor_input(inp["index"], list(x.shape))
    it.allocate_tensors()
    it.set_tensor(inp["index"], x.astype(np.float32))
    it.invoke()
    outs = [it.get_tensor(o["index"]).copy() for o in it.get_output_details()]
    tensors = None
    if preserve:
        tensors = {}
        for d in it.get_tensor_details():
            try:
                tensors[d["index"]] = (it.get_tensor(d["index"]).copy(), d["quantization_parameters"])
            except ValueError:
                pass
    return outs, tensors


def deq_act(arr, qp):
    if arr.dtype in (np.int8, np.uint8, np.int16) and len(qp["scales"]):
        return ((arr.astype(np.int64) - int(qp["zero_points"][0])).astype(np.float32) * np.float32(qp["scales"][0]))
    return arr.astype(np.float32)


def err(a, ref):
    a = a.astype(np.float64)
    ref = ref.astype(np.float64)
    d = a - ref
    mx = float(np.abs(d).max())
    scale = float(np.abs(ref).max()) or 1.0
    rms = float(np.sqrt((d * d).mean()))
    rrms = rms / (float(np.sqrt((ref * ref).mean())) or 1.0)
    return mx, mx / scale, rrms


# ----------------------------------------------------------------------------
# per-op comparisons
# ----------------------------------------------------------------------------


def weight_kind(g, op):
    """'float', 'int8' or '-' (no weights) for an op of graph g."""
    if op["opcode"] not in ("CONV_2D", "DEPTHWISE_CONV_2D", "TRANSPOSE_CONV", "FULLY_CONNECTED"):
        return "-"
    wi = op["inputs"][1]
    return g.tensors[wi]["dtype"].lower()


def per_op_report(title, g, lit, ref_vals, act_quant=False, verbose=True):
    """Compare each op output of LiteRT (lit: tensor id -> (array, qparams)) with
    (a) the float reference propagated through the whole graph (ref_vals) and
    (b) a replay of the single op by the float reference on LiteRT's own inputs.
    For int8-activation graphs the LiteRT tensors are dequantized, and the replay
    is clamped to the output's representable int8 range; errors are then also
    given in output LSBs.
    Returns summary dict kind -> worst (replay rel, propagated rel).
    """
    log("")
    log("### " + title)
    log("columns: op, opcode, weights, output tensor, |ref|max, replay max-abs, replay rel(max/|ref|max), "
        "propagated max-abs, propagated rel" + (", replay LSB" if act_quant else ""))
    summary = {}
    for op in g.ops:
        outs = op["outputs"]
        if any(o not in lit for o in outs):
            continue
        ins = {}
        for i in op["inputs"]:
            if i < 0:
                continue
            if i in g.consts:
                ins[i] = g.consts[i]
            else:
                a, qp = lit[i]
                ins[i] = deq_act(a, qp)
        rep = g.run_op(op, ins)[0]
        a, qp = lit[outs[0]]
        la = deq_act(a, qp)
        lsb = None
        if act_quant and a.dtype == np.int8 and len(qp["scales"]):
            s, zp = float(qp["scales"][0]), int(qp["zero_points"][0])
            rep = np.clip(rep, (-128 - zp) * s, (127 - zp) * s)
            lsb = float(np.abs(rep.astype(np.float64) - la).max()) / s
        r_mx, r_rel, _ = err(rep, la)
        p_mx, p_rel, _ = err(ref_vals[outs[0]], la)
        wk = weight_kind(g, op)
        kind = op["opcode"] + ("[%s]" % wk if wk != "-" else "")
        w = summary.setdefault(kind, [0.0, 0.0, 0.0, 0])
        w[0] = max(w[0], r_rel)
        w[1] = max(w[1], p_rel)
        w[2] = max(w[2], lsb) if lsb is not None else w[2]
        w[3] += 1
        if verbose:
            line = "op %3d %-24s %-5s %-48s %9.4g  %9.3g %9.3g  %9.3g %9.3g" % (
                op["index"], op["opcode"], wk, g.tensors[outs[0]]["name"][:48], float(np.abs(la).max()),
                r_mx, r_rel, p_mx, p_rel)
            if lsb is not None:
                line += "  %6.2f" % lsb
            log(line)
    log("summary (worst per op kind): kind, count, replay rel, propagated rel" + (", replay LSB" if act_quant else ""))
    for k, (r, p, l, n) in sorted(summary.items()):
        log("  %-32s n=%3d  replay %.3g  propagated %.3g%s" % (k, n, r, p, ("  LSB %.2f" % l) if act_quant else ""))
    return summary


# ----------------------------------------------------------------------------
# inputs
# ----------------------------------------------------------------------------


def street_u8(w, h):
    img = Image.open(STREET).convert("RGB").resize((w, h), Image.BILINEAR)
    return np.asarray(img, dtype=np.uint8).copy()


def to_input(u8):
    return (u8.astype(np.float32) / np.float32(255))[None]


def pearson(a, b):
    a = a.astype(np.float64).ravel()
    b = b.astype(np.float64).ravel()
    a -= a.mean()
    b -= b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


# ----------------------------------------------------------------------------
# timing
# ----------------------------------------------------------------------------


def time_litert(model_path, x, threads, n=10, warm=3, resolver=None):
    kw = dict(model_path=model_path, num_threads=threads)
    if resolver is not None:
        kw["experimental_op_resolver_type"] = resolver
    it = Interpreter(**kw)
    inp = it.get_input_details()[0]
    if list(inp["shape"]) != list(x.shape):
        it.resize_tensor_input(inp["index"], list(x.shape))
    it.allocate_tensors()
    it.set_tensor(inp["index"], x.astype(np.float32))
    for _ in range(warm):
        it.invoke()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        it.invoke()
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts) * 1e3
    return float(np.median(ts)), float(ts.min()), float(ts.max())


# ----------------------------------------------------------------------------


def main():
    timing = "--no-timing" not in sys.argv
    import ai_edge_litert
    import flatbuffers
    import PIL
    import tflite

    log("# make_references.py results")
    log("python %s, numpy %s, ai-edge-litert %s, pillow %s, flatbuffers %s, tflite %s, platform %s" % (
        platform.python_version(), np.__version__, getattr(ai_edge_litert, "__version__", "?"), PIL.__version__,
        getattr(flatbuffers, "__version__", "?"), tflite.__version__, platform.platform()))

    # ------------------------------------------------------------------ pydnet
    g = FloatGraph(PYDNET)
    pyd_float = rewrite_model(PYDNET, os.path.join(TMP, "pydnet_v1_floatweights.tflite"))
    pyd_small_float = rewrite_model(PYDNET, os.path.join(TMP, "pydnet_v1_floatweights_320x256.tflite"), new_hw=(256, 320))
    pyd_small_hyb = rewrite_model(PYDNET, os.path.join(TMP, "pydnet_v1_320x256.tflite"), dequant=False, new_hw=(256, 320))

    u8 = street_u8(640, 448)
    save("pydnet_v1_input_640x448_u8.npy", u8)
    x = to_input(u8)
    ref = g.run(x)
    out_ref = ref[g.outputs[0]][0, :, :, 0]
    save("pydnet_v1_float_640x448.npy", out_ref.astype(np.float32))
    l1 = ref[g.ops[129]["outputs"][0]][0, :, :, 0]  # L1 estimator (pre-resize, 320x224)
    save("pydnet_v1_float_L1_320x224.npy", l1.astype(np.float32))
    log("")
    log("## pydnet-v1 (optimized_pydnet++.tflite) on street.png -> 640x448 (PIL bilinear, /255)")
    log("float reference output: min %.6g max %.6g mean %.6g" % (out_ref.min(), out_ref.max(), out_ref.mean()))
    for k, ti in enumerate(g.outputs):
        v = ref[ti]
        log("  output %d '%s' %s: min %.6g max %.6g mean %.6g" % (k, g.tensors[ti]["name"], list(v.shape), v.min(), v.max(), v.mean()))

    # whole-net: original hybrid model, default resolver (XNNPACK where it applies)
    outs_def, _ = litert_run(PYDNET, x)
    outs_ref_kernels, _ = litert_run(PYDNET, x, resolver=OpResolverType.BUILTIN_REF)
    outs_nod, lit = litert_run(PYDNET, x, preserve=True)
    # committed: the builtin kernels without the XNNPACK delegate (their error statistics
    # equal the reference kernels'; XNNPACK's dynamic-range-quantized convs differ)
    save("pydnet_v1_litert_640x448.npy", outs_nod[0][0, :, :, 0].astype(np.float32))
    log("")
    log("whole network, LiteRT (original hybrid int8-weight model) vs float reference, per graph output:")
    for name, outs in (("default resolver", outs_def), ("BUILTIN_WITHOUT_DEFAULT_DELEGATES", outs_nod),
                       ("BUILTIN_REF (reference kernels)", outs_ref_kernels)):
        for k, ti in enumerate(g.outputs):
            mx, rel, rrms = err(outs[k], ref[ti])
            log("  %-36s out%d: max abs %.4g, max abs/|ref|max %.4g, relative RMS %.4g" % (name, k, mx, rel, rrms))
    mx, rel, rrms = err(outs_def[0], outs_nod[0])
    log("  default (XNNPACK) vs no-delegate (out0): max abs %.3g, relative RMS %.3g" % (mx, rrms))
    mx, rel, rrms = err(outs_nod[0], outs_ref_kernels[0])
    log("  no-delegate vs BUILTIN_REF (out0): max abs %.3g, relative RMS %.3g" % (mx, rrms))
    again, _ = litert_run(PYDNET, x, resolver=OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)
    log("  no-delegate run-to-run identical: %s" % np.array_equal(again[0], outs_nod[0]))
    per_op_report("pydnet-v1 per op: LiteRT original (hybrid) model vs float reference", g, lit, ref)

    # float-weight variant
    gf = FloatGraph(pyd_float)
    ref_f = gf.run(x)
    mx, rel, rrms = err(ref_f[gf.outputs[0]], ref[g.outputs[0]])
    log("")
    log("float reference on the float-weight variant vs on the original: max abs %.3g (must be 0)" % mx)
    outs_f_def, _ = litert_run(pyd_float, x)
    outs_f, lit_f = litert_run(pyd_float, x, preserve=True)
    log("whole network, LiteRT on float-weight variant vs float reference:")
    for name, outs in (("default (XNNPACK)", outs_f_def), ("no default delegates", outs_f)):
        for k, ti in enumerate(gf.outputs):
            mx, rel, rrms = err(outs[k], ref_f[ti])
            log("  %-22s out%d: max abs %.4g, max abs/|ref|max %.4g, relative RMS %.4g" % (name, k, mx, rel, rrms))
    per_op_report("pydnet-v1 per op: LiteRT float-weight variant vs float reference", gf, lit_f, ref_f)

    # small case 320x256
    u8s = street_u8(320, 256)
    save("pydnet_v1_input_320x256_u8.npy", u8s)
    xs = to_input(u8s)
    ref_s = g.run(xs, adapt_shapes=True)
    out_s = ref_s[g.outputs[0]][0, :, :, 0]
    save("pydnet_v1_float_320x256.npy", out_s.astype(np.float32))
    log("")
    log("## pydnet-v1 at 320x256 (street.png PIL-bilinear to 320x256), float reference with adapt_shapes")
    log("float reference output: min %.6g max %.6g mean %.6g" % (out_s.min(), out_s.max(), out_s.mean()))
    o_sf, _ = litert_run(pyd_small_float, xs, preserve=True)
    o_sh, _ = litert_run(pyd_small_hyb, xs)
    mx, rel, rrms = err(o_sf[0], ref_s[g.outputs[0]])
    log("  LiteRT float-weight variant patched to 320x256 vs float ref: max abs %.4g, rel %.4g, relative RMS %.4g" % (mx, rel, rrms))
    mx, rel, rrms = err(o_sh[0], ref_s[g.outputs[0]])
    log("  LiteRT hybrid model patched to 320x256 vs float ref:        max abs %.4g, rel %.4g, relative RMS %.4g" % (mx, rel, rrms))

    # ------------------------------------------------------------------ fastdepth
    fd = FloatGraph(FASTDEPTH)
    fd_float = rewrite_model(FASTDEPTH, os.path.join(TMP, "fastdepth_floatweights.tflite"))
    rgb = np.load(os.path.join(FD_DIR, "rgb.npy")).astype(np.float32)  # HWC
    pred = np.load(os.path.join(FD_DIR, "pred.npy"))[0, 0]
    xf = np.ascontiguousarray(rgb.transpose(2, 0, 1))[None]  # NCHW, as the graph wants
    rfd = fd.run(xf)
    out_fd = rfd[fd.outputs[0]][0, 0]
    save("fastdepth_float_224.npy", out_fd.astype(np.float32))
    o_fd, lit_fd = litert_run(FASTDEPTH, xf, preserve=True)
    o_fd_def, _ = litert_run(FASTDEPTH, xf)
    save("fastdepth_litert_224.npy", o_fd[0][0, 0].astype(np.float32))  # builtin kernels, no XNNPACK
    log("")
    log("## fastdepth (fastdepth_quant.tflite) on fastdepth_official/rgb.npy (float32, HWC->NCHW)")
    log("float reference: min %.6g max %.6g mean %.6g" % (out_fd.min(), out_fd.max(), out_fd.mean()))
    log("official pred.npy: min %.6g max %.6g mean %.6g" % (pred.min(), pred.max(), pred.mean()))
    rmse = float(np.sqrt(((out_fd.astype(np.float64) - pred) ** 2).mean()))
    log("float reference vs pred.npy: RMSE %.5f m, Pearson r %.6f, max abs %.4f m" % (rmse, pearson(out_fd, pred), float(np.abs(out_fd - pred).max())))
    for name, o in (("default resolver", o_fd_def), ("no default delegates", o_fd)):
        li = o[0][0, 0]
        rm = float(np.sqrt(((li.astype(np.float64) - pred) ** 2).mean()))
        mx, rel, rrms = err(li, out_fd)
        log("LiteRT int8 (%s): min %.4g max %.4g; vs pred.npy RMSE %.4f m r %.4f; vs float ref max abs %.4g, relative RMS %.4g" % (
            name, li.min(), li.max(), rm, pearson(li, pred), mx, rrms))
    per_op_report("fastdepth per op: LiteRT original int8 model vs float reference (replay on dequantized LiteRT inputs)",
                  fd, lit_fd, rfd, act_quant=True)
    gff = FloatGraph(fd_float)
    rff = gff.run(xf)
    log("")
    log("float reference on fastdepth float variant vs original: max abs %.3g (must be 0)" % float(np.abs(rff[gff.outputs[0]] - rfd[fd.outputs[0]]).max()))
    o_ff_def, _ = litert_run(fd_float, xf)
    o_ff, lit_ff = litert_run(fd_float, xf, preserve=True)
    for name, o in (("default (XNNPACK)", o_ff_def), ("no default delegates", o_ff)):
        mx, rel, rrms = err(o[0], rff[gff.outputs[0]])
        log("whole network, LiteRT fastdepth float-weight variant (%s) vs float ref: max abs %.4g, rel %.4g, relative RMS %.4g" % (name, mx, rel, rrms))
    per_op_report("fastdepth per op: LiteRT float-weight variant vs float reference", gff, lit_ff, rff)

    # ------------------------------------------------------------------ timing
    if timing:
        log("")
        cpu = platform.machine()
        try:
            cpu = [l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")][0]
        except (OSError, IndexError):
            pass
        log("## ai-edge-litert timing on this CPU (%s, %d cores visible): median [min-max] ms of 10 invokes after 3 warm-ups" % (
            cpu, os.cpu_count()))
        log("   'default' = OpResolverType.AUTO (XNNPACK delegate applied), 'no-delegates' = BUILTIN_WITHOUT_DEFAULT_DELEGATES")
        cases = [("pydnet-v1 640x448 original (hybrid int8 weights)", PYDNET, x),
                 ("pydnet-v1 640x448 float-weight variant", pyd_float, x),
                 ("pydnet-v1 320x256 original (patched shapes)", pyd_small_hyb, xs),
                 ("pydnet-v1 320x256 float-weight variant", pyd_small_float, xs),
                 ("fastdepth 224 original (full int8)", FASTDEPTH, xf),
                 ("fastdepth 224 float-weight variant", fd_float, xf)]
        for name, path, inp in cases:
            for th in (2, 1):
                for res_name, res in (("default", None), ("no-delegates", OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)):
                    med, lo, hi = time_litert(path, inp, th, resolver=res)
                    log("  %-50s threads=%d %-12s %8.1f ms [%.1f-%.1f]" % (name, th, res_name, med, lo, hi))

    open(os.path.join(HERE, "results.txt"), "w").write("\n".join(LOG) + "\n")


if __name__ == "__main__":
    main()

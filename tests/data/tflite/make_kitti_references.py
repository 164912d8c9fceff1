#!/usr/bin/env python3
"""Build the pydnet-kitti reference data (mobile_pydnet_pruned35.tflite), validate
float_reference.py against ai-edge-litert on this graph, and time ai-edge-litert.

Usage (from this directory, in the venv of README.md):
    python dump_ops.py $WGDEPTH_SHARED/weights/mobile_pydnet_pruned35.tflite > ops_pydnet_kitti.txt
    python make_kitti_references.py            # ~45 s on 2 cores; writes pydnet_kitti_*.npy, results_kitti.txt
    python make_kitti_references.py --no-timing

Inputs (read-only): $WGDEPTH_SHARED/weights/mobile_pydnet_pruned35.tflite and
$WGDEPTH_SHARED/images/street.png (default WGDEPTH_SHARED=/work/shared/data; the photo is
byte-identical to the repository's data/images/street.png).

Writes (committed):
    pydnet_kitti_input_640x192_u8.npy   uint8 HWC [192,640,3] (PIL bilinear resize of street.png)
    pydnet_kitti_input_384x128_u8.npy   uint8 HWC [128,384,3]
    pydnet_kitti_float_640x192.npy      float32 [96,320]  float reference (int8 weights dequantized)
    pydnet_kitti_float_384x128.npy      float32 [64,192]
    pydnet_kitti_litert_640x192.npy     float32 [96,320]  LiteRT, original hybrid model, builtin
                                        kernels without default delegates
    results_kitti.txt                   the log (structure checks, agreement numbers, timings)
The network input is float32(u8)/255 transposed to NCHW [1,3,H,W].

Scratch (not committed, $TMPDIR): pydnet_kitti_floatweights.tflite, the same graph with the
35 int8 per-channel weight tensors replaced by their float32 dequantization.
No size patching is needed for 384x128: no constant bakes in the input size (checked below),
so Interpreter.resize_tensor_input alone makes LiteRT run it.
"""
import collections
import os
import sys
import time

# Single-threaded BLAS before numpy loads: the float reference's float32 sums then have one
# fixed order (OpenBLAS with 2 threads changes the last bits, ~1e-7 relative).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_references as mr  # noqa: E402  (rewrite_model, litert_run, err, per_op_report, ...)
from float_reference import FloatGraph  # noqa: E402

from ai_edge_litert.interpreter import Interpreter, OpResolverType  # noqa: E402

SHARED = os.environ.get("WGDEPTH_SHARED", "/work/shared/data")
MODEL = os.path.join(SHARED, "weights/mobile_pydnet_pruned35.tflite")
STREET = os.path.join(SHARED, "images/street.png")
TMP = mr.TMP
log = mr.log  # appends to mr.LOG, written to results_kitti.txt at the end
NOD = OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES


def street_u8(w, h):
    img = Image.open(STREET).convert("RGB").resize((w, h), Image.BILINEAR)
    return np.asarray(img, dtype=np.uint8).copy()


def to_input(u8):
    """uint8 HWC -> float32 NCHW [1,3,H,W], x = u8 / 255."""
    x = u8.astype(np.float32) / np.float32(255)
    return np.ascontiguousarray(x.transpose(2, 0, 1))[None]


def stats(a, ref):
    """median per-pixel |a-b|/|b|, relative RMS, max abs, max abs / max|b|, 99th pct rel."""
    a = np.asarray(a, np.float64).ravel()
    b = np.asarray(ref, np.float64).ravel()
    d = np.abs(a - b)
    r = d / np.abs(b)
    return dict(median_rel=float(np.median(r)), p99_rel=float(np.percentile(r, 99)),
                rel_rms=float(np.sqrt((d * d).sum() / (b * b).sum())), max_abs=float(d.max()),
                max_rel_of_max=float(d.max() / np.abs(b).max()))


def fmt(s):
    return ("median rel %.3g, p99 rel %.3g, relative RMS %.3g, max abs %.3g, max abs/max|ref| %.3g" %
            (s["median_rel"], s["p99_rel"], s["rel_rms"], s["max_abs"], s["max_rel_of_max"]))


# ----------------------------------------------------------------------------
# structure
# ----------------------------------------------------------------------------


def conv_roles():
    """Role of each CONV_2D in op order, with the PyTorch module name of
    zshn25/Pydnet-Pytorch (pydnet.py, mobile version) it came from."""
    roles = []
    for n in range(1, 7):
        roles.append(("enc conv%da (s2)" % n, "encoder.conv%d.0" % (n - 1)))
        roles.append(("enc conv%db (s1)" % n, "encoder.conv%d.2" % (n - 1)))
    for k in range(6, 0, -1):
        for j, c in enumerate((96, 64, 32, 8)):
            roles.append(("L%d disp-%d (->%d)" % (k, j + 3, c), "decoder.decoder%d.%d" % (k - 1, 2 * j)))
        roles.append(("L%d upsampler (shared)" % k, "decoder.deconv.2") if k > 1 else ("L1 regressor", "decoder.regressor"))
    return roles


def check_structure(g):
    T, ops = g.tensors, g.ops
    cnt = collections.Counter(o["opcode"] for o in ops)
    log("op counts (%d ops, %d tensors): %s" % (len(ops), len(T), ", ".join("%s x%d" % kv for kv in sorted(cnt.items()))))
    assert len(ops) == 280 and cnt["CONV_2D"] == 42 and cnt["TRANSPOSE"] == 89 and cnt["SPLIT"] == 42

    # every SPLIT is an identity (num_splits 1, axis -1 = channels of the NHWC tensor)
    for o in ops:
        if o["opcode"] == "SPLIT":
            assert o["options"]["NumSplits"] == 1 and int(g.consts[o["inputs"][0]]) == -1
        if o["opcode"] == "LEAKY_RELU":
            assert np.float32(o["options"]["Alpha"]) == np.float32(0.2)
        if o["opcode"] == "PAD":
            assert g.consts[o["inputs"][1]].reshape(-1).tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
        if o["opcode"] == "PADV2":
            assert g.consts[o["inputs"][1]].reshape(-1).tolist() == [0, 0, 0, 0, 0, 1, 0, 1]
            assert float(g.consts[o["inputs"][2]]) == 0.0
        if o["opcode"] == "RESIZE_BILINEAR":
            assert o["options"]["AlignCorners"] and not o["options"]["HalfPixelCenters"]
            assert o["inputs"][1] not in g.consts

    # no constant bakes in the input size (small values 0..3 are perms/pads/slice indices)
    ints = sorted({int(v) for i, c in g.consts.items() if T[i]["dtype"] in ("INT32", "INT64") for v in np.ravel(c)})
    log("all integer constant values in the graph: %s (none depends on the input size)" % ints)
    assert max(ints) <= 3

    # conv table
    log("")
    log("CONV_2D table: op, role, PyTorch module, weight tensor [O,kh,kw,I] dtype quant, bias tensor, stride, "
        "padding, input tensor -> output tensor")
    convs = [o for o in ops if o["opcode"] == "CONV_2D"]
    roles = conv_roles()
    assert len(convs) == len(roles)
    for o, (role, torch_name) in zip(convs, roles):
        w, b = T[o["inputs"][1]], T[o["inputs"][2]]
        q = w["quant"]
        if q is None:
            qs = "float32"
        else:
            assert len(q["scale"]) == w["shape"][0] and q["quantized_dimension"] == 0
            assert (q["zero_point"] == 0).all()
            d = w["data"]
            qs = "int8 per-channel(dim0) zp 0, %d scales %.4g..%.4g, q range [%d,%d]" % (
                len(q["scale"]), q["scale"].min(), q["scale"].max(), d.min(), d.max())
        assert b["dtype"] == "FLOAT32" and b["quant"] is None
        log("  op %3d %-22s %-22s %-15s %-13s %s; %s %s; s%d %s; %s -> %s" % (
            o["index"], role, torch_name, w["name"], str(w["shape"]), qs, b["name"], b["shape"],
            o["options"]["StrideH"], o["options"]["Padding"], T[o["inputs"][0]]["name"], T[o["outputs"][0]]["name"]))

    # shared tensors
    users = collections.defaultdict(list)
    for o in convs:
        users[o["inputs"][1]].append(o["index"])
        users[o["inputs"][2]].append(o["index"])
    shared = {T[i]["name"]: v for i, v in users.items() if len(v) > 1}
    log("weight/bias tensors used by more than one op: %s" % shared)

    # concatenations: which tensor comes first
    log("")
    for o in ops:
        if o["opcode"] == "CONCATENATION":
            a, b = o["inputs"]
            pa = [p for p in ops if a in p["outputs"]][0]
            pb = [p for p in ops if b in p["outputs"]][0]
            log("  CONCATENATION op %d axis %d (NCHW): in0 '%s' %s (from op %d %s) + in1 '%s' %s (from op %d %s) -> '%s' %s" % (
                o["index"], o["options"]["Axis"], T[a]["name"], T[a]["shape"], pa["index"], pa["opcode"],
                T[b]["name"], T[b]["shape"], pb["index"], pb["opcode"], T[o["outputs"][0]]["name"], T[o["outputs"][0]]["shape"]))
            assert pa["opcode"] == "LEAKY_RELU" and pb["opcode"] == "TRANSPOSE"

    # resize chains: which tensor the SHAPE reads, which tensor the resize reads
    for o in ops:
        if o["opcode"] == "RESIZE_BILINEAR":
            src = o["inputs"][0]
            p = [q for q in ops if src in q["outputs"]][0]
            log("  RESIZE_BILINEAR op %d reads '%s' %s (NHWC output of CONV_2D op %d, no activation), size from op %d CAST" % (
                o["index"], T[src]["name"], T[src]["shape"], p["index"], o["index"] - 1))
            assert p["opcode"] == "CONV_2D"


# ----------------------------------------------------------------------------


def time_float_ref(g, x, n=3):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        g.run(x, adapt_shapes=True)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e3


def main():
    timing = "--no-timing" not in sys.argv
    import ai_edge_litert
    import platform

    log("# make_kitti_references.py results (pydnet-kitti, %s)" % os.path.basename(MODEL))
    log("python %s, numpy %s, ai-edge-litert %s, platform %s" % (
        platform.python_version(), np.__version__, getattr(ai_edge_litert, "__version__", "?"), platform.platform()))
    log("model size %d bytes" % os.path.getsize(MODEL))
    g = FloatGraph(MODEL)
    check_structure(g)
    fw = mr.rewrite_model(MODEL, os.path.join(TMP, "pydnet_kitti_floatweights.tflite"))
    gf = FloatGraph(fw)

    res = {}
    for (w, h) in ((640, 192), (384, 128)):
        tag = "%dx%d" % (w, h)
        u8 = street_u8(w, h)
        mr.save("pydnet_kitti_input_%s_u8.npy" % tag, u8)
        x = to_input(u8)
        vals = g.run(x, adapt_shapes=(w, h) != (640, 192))
        ref = vals[g.outputs[0]]
        assert ref.shape == (1, 1, h // 2, w // 2)
        out = ref[0, 0]
        mr.save("pydnet_kitti_float_%s.npy" % tag, out)
        log("")
        log("## %s: street.png PIL-bilinear to %s, /255, NCHW" % (tag, tag))
        log("float reference output [1,1,%d,%d]: min %.6g max %.6g mean %.6g; row means top->bottom (every %d rows): %s" % (
            h // 2, w // 2, out.min(), out.max(), out.mean(), h // 16,
            np.round(out.mean(1)[:: h // 16], 4).tolist()))
        sizes = [vals[o["outputs"][0]].tolist() for o in g.ops if o["opcode"] == "CAST" and g.tensors[o["outputs"][0]]["dtype"] == "INT32"]
        log("computed RESIZE sizes (levels 6..2): %s" % sizes)
        vf = gf.run(x, adapt_shapes=(w, h) != (640, 192))[gf.outputs[0]]
        log("float reference on the float-weight variant vs on the original: max abs %.3g (must be 0)" % float(np.abs(vf - ref).max()))
        assert np.array_equal(vf, ref)

        runs = {}
        for name, path, resolver in (("original hybrid, builtin no delegates", MODEL, NOD),
                                     ("original hybrid, default (XNNPACK)", MODEL, OpResolverType.AUTO),
                                     ("original hybrid, BUILTIN_REF", MODEL, OpResolverType.BUILTIN_REF),
                                     ("float-weight variant, builtin no delegates", fw, NOD),
                                     ("float-weight variant, default (XNNPACK)", fw, OpResolverType.AUTO)):
            o, _ = mr.litert_run(path, x, resolver=resolver)
            runs[name] = o[0]
            s = stats(o[0], ref)
            res[(tag, name)] = s
            log("  LiteRT %-44s vs float ref: %s" % (name, fmt(s)))
        a, b = runs["original hybrid, builtin no delegates"], runs["original hybrid, default (XNNPACK)"]
        log("  LiteRT hybrid XNNPACK vs hybrid builtin: %s" % fmt(stats(b, a)))
        log("  LiteRT hybrid builtin vs BUILTIN_REF: max abs %.3g" % float(np.abs(a - runs["original hybrid, BUILTIN_REF"]).max()))
        again, _ = mr.litert_run(MODEL, x, resolver=NOD)
        log("  hybrid builtin run-to-run identical: %s" % np.array_equal(again[0], a))
        if (w, h) == (640, 192):
            mr.save("pydnet_kitti_litert_640x192.npy", a[0, 0])
            lo = a[0, 0]
            log("  LiteRT hybrid builtin output: min %.6g max %.6g mean %.6g" % (lo.min(), lo.max(), lo.mean()))
            # per-op: float-weight variant (semantics) and original hybrid (int8 weight/activation effects)
            _, lit_f = mr.litert_run(fw, x, preserve=True)
            vals_f = gf.run(x)
            mr.per_op_report("pydnet-kitti 640x192 per op: LiteRT float-weight variant vs float reference", gf, lit_f, vals_f)
            _, lit_r = mr.litert_run(fw, x, preserve=True, resolver=OpResolverType.BUILTIN_REF)
            mr.per_op_report("pydnet-kitti 640x192 per op: LiteRT float-weight variant with BUILTIN_REF (reference kernels) "
                             "vs float reference", gf, lit_r, vals_f, verbose=False)
            _, lit = mr.litert_run(MODEL, x, preserve=True)
            mr.per_op_report("pydnet-kitti 640x192 per op: LiteRT original (hybrid int8 weights) vs float reference", g, lit, vals)
            xnnpack_partitions(MODEL)
            x640 = x
        else:
            x384 = x

    if timing:
        log("")
        log("## ai-edge-litert timing: median [min-max] ms of 10 invokes after 3 warm-ups; load average before: %s" %
            open("/proc/loadavg").read().split()[:3])
        cases = [("640x192 original (hybrid int8 weights)", MODEL, x640),
                 ("640x192 float-weight variant", fw, x640),
                 ("384x128 original (resize_tensor_input)", MODEL, x384),
                 ("384x128 float-weight variant", fw, x384)]
        for name, path, inp in cases:
            for th in (2, 1):
                for rn, rs in (("default", None), ("no-delegates", NOD)):
                    med, lo, hi = mr.time_litert(path, inp, th, resolver=rs)
                    log("  %-42s threads=%d %-12s %8.2f ms [%.2f-%.2f]" % (name, th, rn, med, lo, hi))
        log("  numpy float reference (OPENBLAS_NUM_THREADS=%s): 640x192 %.0f ms, 384x128 %.0f ms (median of 3)" % (
            os.environ["OPENBLAS_NUM_THREADS"], time_float_ref(g, x640), time_float_ref(g, x384)))

    open(os.path.join(HERE, "results_kitti.txt"), "w").write("\n".join(mr.LOG) + "\n")


def xnnpack_partitions(path):
    """Which ops the default XNNPACK delegate takes (inferred from the DELEGATE nodes'
    boundary tensors; uses the interpreter's private _get_ops_details)."""
    try:
        it = Interpreter(model_path=path, num_threads=2, experimental_op_resolver_type=OpResolverType.AUTO)
        it.allocate_tensors()
        ops = it._get_ops_details()
    except Exception as e:  # noqa: BLE001
        log("XNNPACK partition listing unavailable: %s" % e)
        return
    n = len(mr.load_model(path)["ops"])
    prod = {t: o["index"] for o in ops[:n] for t in o["outputs"]}
    taken = set()
    for d in ops[n:]:
        ins, stack = set(d["inputs"]), list(d["outputs"])
        while stack:
            t = stack.pop()
            if t in ins or t not in prod or prod[t] in taken:
                continue
            taken.add(prod[t])
            stack.extend(x for x in ops[prod[t]]["inputs"] if x >= 0)
    c_in = collections.Counter(ops[k]["op_name"] for k in taken)
    c_out = collections.Counter(o["op_name"] for o in ops[:n] if o["index"] not in taken)
    log("")
    log("default resolver: XNNPACK makes %d DELEGATE partitions covering %d of %d ops: %s; left to the builtin kernels: %s" % (
        len(ops) - n, len(taken), n, dict(c_in), dict(c_out)))


if __name__ == "__main__":
    main()

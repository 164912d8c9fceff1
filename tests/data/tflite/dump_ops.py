#!/usr/bin/env python3
"""Dump every operator and tensor of a .tflite flatbuffer in readable text.

Usage:  python dump_ops.py MODEL.tflite > ops.txt

Needs the `tflite` PyPI package (generated flatbuffer schema bindings) and numpy.
The parsing helpers (`load_model`) are also used by float_reference.py.
"""
import inspect
import sys

import numpy as np
import tflite

# ----------------------------------------------------------------------------
# enum tables
# ----------------------------------------------------------------------------


def _enum_names(cls):
    return {v: k for k, v in vars(cls).items() if not k.startswith("_") and isinstance(v, int)}


OPCODE_NAMES = _enum_names(tflite.BuiltinOperator)
OPTIONS_NAMES = _enum_names(tflite.BuiltinOptions)
TYPE_NAMES = _enum_names(tflite.TensorType)
PADDING_NAMES = _enum_names(tflite.Padding)
ACT_NAMES = _enum_names(tflite.ActivationFunctionType)

NP_DTYPES = {
    "FLOAT32": np.float32,
    "FLOAT16": np.float16,
    "FLOAT64": np.float64,
    "INT32": np.int32,
    "INT64": np.int64,
    "INT16": np.int16,
    "INT8": np.int8,
    "UINT8": np.uint8,
    "BOOL": np.bool_,
}

# option fields holding enums
ENUM_FIELDS = {
    "Padding": PADDING_NAMES,
    "FusedActivationFunction": ACT_NAMES,
}


def _options_to_dict(op):
    """Decode an operator's builtin options table into {field: value}."""
    otype = op.BuiltinOptionsType()
    if otype == 0:
        return None, {}
    oname = OPTIONS_NAMES.get(otype, "Options%d" % otype)
    table = op.BuiltinOptions()
    cls = getattr(tflite, oname, None)
    if cls is None or table is None:
        return oname, {}
    obj = cls()
    obj.Init(table.Bytes, table.Pos)
    out = {}
    for name, fn in vars(cls).items():
        if name.startswith("_") or not callable(fn) or name == "Init":
            continue
        if name.startswith("GetRootAs") or name.endswith("BufferHasIdentifier"):
            continue
        if name.endswith("IsNone") or name.endswith("Length"):
            continue
        params = list(inspect.signature(fn).parameters)
        if params != ["self"]:
            continue  # vector accessor taking j; its AsNumpy twin is used instead
        val = getattr(obj, name)()
        if name.endswith("AsNumpy"):
            name = name[: -len("AsNumpy")]
            if isinstance(val, int):  # absent vector
                val = []
            else:
                val = [int(v) for v in val]
        elif name in ENUM_FIELDS:
            val = ENUM_FIELDS[name].get(val, val)
        elif isinstance(val, float):
            val = float(np.float32(val))
        out[name] = val
    return oname, out


def _buffer_bytes(model, buf_idx, raw):
    if buf_idx == 0:
        return None
    b = model.Buffers(buf_idx)
    if b is None:
        return None
    if b.DataLength() > 0:
        return b.DataAsNumpy().tobytes()
    # large models (>2GB) keep data outside the flatbuffer
    off, size = b.Offset(), b.Size()
    if off > 1 and size > 0:
        return raw[off : off + size]
    return None


def load_model(path):
    """Parse a .tflite file into plain python structures.

    Returns dict with keys: version, description, inputs, outputs (tensor ids),
    tensors (list of dicts: name, shape, shape_signature (list or None), dtype,
             data (np array or None), quant),
    ops (list of dicts: index, opcode, version, inputs, outputs, options_name, options).
    """
    raw = open(path, "rb").read()
    model = tflite.Model.GetRootAsModel(raw, 0)
    if model.SubgraphsLength() != 1:
        raise ValueError("expected exactly one subgraph")
    sg = model.Subgraphs(0)

    tensors = []
    for i in range(sg.TensorsLength()):
        t = sg.Tensors(i)
        dtype = TYPE_NAMES.get(t.Type(), str(t.Type()))
        shape = [int(s) for s in t.ShapeAsNumpy()] if t.ShapeLength() else []
        # shape_signature: -1 marks a dimension only known at run time (None when absent)
        sig = [int(s) for s in t.ShapeSignatureAsNumpy()] if t.ShapeSignatureLength() else None
        data = None
        b = _buffer_bytes(model, t.Buffer(), raw)
        if b is not None:
            data = np.frombuffer(b, dtype=NP_DTYPES[dtype]).reshape(shape).copy()
        quant = None
        q = t.Quantization()
        if q is not None and (q.ScaleLength() or q.ZeroPointLength() or q.MinLength()):
            quant = {
                "scale": q.ScaleAsNumpy().astype(np.float32) if q.ScaleLength() else np.zeros(0, np.float32),
                "zero_point": q.ZeroPointAsNumpy().astype(np.int64) if q.ZeroPointLength() else np.zeros(0, np.int64),
                "quantized_dimension": int(q.QuantizedDimension()),
                "min": q.MinAsNumpy() if q.MinLength() else None,
                "max": q.MaxAsNumpy() if q.MaxLength() else None,
            }
        tensors.append(
            {
                "index": i,
                "name": t.Name().decode(),
                "shape": shape,
                "shape_signature": sig,
                "dtype": dtype,
                "buffer": int(t.Buffer()),
                "data": data,
                "quant": quant,
            }
        )

    ops = []
    for i in range(sg.OperatorsLength()):
        op = sg.Operators(i)
        oc = model.OperatorCodes(op.OpcodeIndex())
        code = max(oc.BuiltinCode(), oc.DeprecatedBuiltinCode())
        name = OPCODE_NAMES.get(code, "CODE%d" % code)
        if name == "CUSTOM":
            name = "CUSTOM:" + oc.CustomCode().decode()
        oname, opts = _options_to_dict(op)
        ops.append(
            {
                "index": i,
                "opcode": name,
                "version": int(oc.Version()),
                "inputs": [int(x) for x in op.InputsAsNumpy()] if op.InputsLength() else [],
                "outputs": [int(x) for x in op.OutputsAsNumpy()] if op.OutputsLength() else [],
                "options_name": oname,
                "options": opts,
            }
        )

    return {
        "path": path,
        "version": int(model.Version()),
        "description": (model.Description() or b"").decode(errors="replace"),
        "inputs": [int(x) for x in sg.InputsAsNumpy()],
        "outputs": [int(x) for x in sg.OutputsAsNumpy()],
        "tensors": tensors,
        "ops": ops,
    }


# ----------------------------------------------------------------------------
# printing
# ----------------------------------------------------------------------------


def _fmt_shape(s):
    return "[" + ",".join(str(x) for x in s) + "]"


def _fmt_quant(q, short=True):
    if q is None:
        return "none"
    sc, zp = q["scale"], q["zero_point"]
    parts = []
    if len(sc) == 1:
        parts.append("per-tensor scale=%.9g zp=%d" % (sc[0], zp[0] if len(zp) else 0))
    elif len(sc) > 1:
        zps = sorted(set(int(z) for z in zp))
        parts.append(
            "per-channel %d scales along dim %d (min %.6g max %.6g) zp=%s"
            % (len(sc), q["quantized_dimension"], sc.min(), sc.max(), zps if len(zps) <= 4 else "%d distinct" % len(zps))
        )
    if q["min"] is not None:
        parts.append("min=%s max=%s" % (np.array2string(q["min"], precision=6), np.array2string(q["max"], precision=6)))
    return "; ".join(parts) if parts else "empty"


def _const_summary(t):
    d = t["data"]
    if d is None:
        return ""
    if d.dtype.kind in "iu" and d.size <= 16 and t["dtype"] in ("INT32", "INT64"):
        return " values=" + str(d.reshape(-1).tolist())
    if d.size == 1:
        return " value=%s" % d.reshape(-1)[0]
    return " range=[%.6g, %.6g]" % (float(d.min()), float(d.max()))


def _tensor_line(m, ti, role):
    if ti < 0:
        return "      %s: (optional, absent)" % role
    t = m["tensors"][ti]
    kind = "const" if t["data"] is not None else "activation"
    s = "      %s: t%d '%s' %s %s %s" % (role, ti, t["name"], _fmt_shape(t["shape"]), t["dtype"], kind)
    s += _const_summary(t)
    if t["quant"] is not None:
        s += "\n           quant: " + _fmt_quant(t["quant"])
    return s


INPUT_ROLES = {
    "CONV_2D": ["input", "filter", "bias"],
    "DEPTHWISE_CONV_2D": ["input", "filter", "bias"],
    "TRANSPOSE_CONV": ["output_shape", "filter", "input", "bias"],
    "PAD": ["input", "paddings"],
    "TRANSPOSE": ["input", "perm"],
    "RESIZE_BILINEAR": ["input", "size"],
    "RESIZE_NEAREST_NEIGHBOR": ["input", "size"],
    "MUL": ["x", "y"],
    "ADD": ["x", "y"],
    "MAXIMUM": ["x", "y"],
}


def _wdesc(t):
    q = t["quant"]
    if t["dtype"] == "FLOAT32" or q is None or not len(q["scale"]):
        return "%s %s" % (t["name"], t["dtype"].lower())
    kind = "per-tensor" if len(q["scale"]) == 1 else "per-channel(dim %d)" % q["quantized_dimension"]
    return "%s %s %s" % (t["name"], t["dtype"].lower(), kind)


def summary_line(m, op):
    T = m["tensors"]
    acts = [i for i in op["inputs"] if i >= 0 and T[i]["data"] is None]
    consts = [i for i in op["inputs"] if i >= 0 and T[i]["data"] is not None]
    s = "%3d %-23s %s -> %s" % (op["index"], op["opcode"], " + ".join("t%d%s" % (i, _fmt_shape(T[i]["shape"])) for i in acts),
                              " ".join("t%d%s" % (i, _fmt_shape(T[i]["shape"])) for i in op["outputs"]))
    o = op["options"]
    name = op["opcode"]
    extra = []
    if name in ("CONV_2D", "DEPTHWISE_CONV_2D", "TRANSPOSE_CONV"):
        wt = T[op["inputs"][1]]
        k = wt["shape"][1:3]
        extra.append("k%dx%d s%d %s" % (k[0], k[1], o.get("StrideH", 1), o.get("Padding")))
        if o.get("DilationHFactor", 1) != 1:
            extra.append("dil%d" % o["DilationHFactor"])
        if name == "DEPTHWISE_CONV_2D":
            extra.append("mult%d" % o.get("DepthMultiplier", 1))
        if o.get("FusedActivationFunction", "NONE") != "NONE":
            extra.append(o["FusedActivationFunction"])
        extra.append("W=" + _wdesc(wt))
        nb = 3 if name == "TRANSPOSE_CONV" else 2
        bi = op["inputs"][nb] if len(op["inputs"]) > nb else -1
        if bi >= 0:
            extra.append("B=" + _wdesc(T[bi]))
        if name == "TRANSPOSE_CONV":
            if bi < 0:
                extra.append("no bias input")
            extra.append("output_shape=%s" % T[op["inputs"][0]]["data"].tolist())
    elif name in ("RESIZE_BILINEAR", "RESIZE_NEAREST_NEIGHBOR"):
        sz = T[op["inputs"][1]]
        sz = sz["data"].tolist() if sz["data"] is not None else "t%d (computed)" % op["inputs"][1]
        extra.append("size=%s align_corners=%s half_pixel_centers=%s" % (sz, o.get("AlignCorners"), o.get("HalfPixelCenters")))
    elif name in ("PAD", "TRANSPOSE", "RESHAPE", "STRIDED_SLICE"):
        extra.append(" ".join(str(T[i]["data"].reshape(-1).tolist()) for i in consts))
    elif name in ("PADV2", "SPLIT", "CAST", "SHAPE"):
        extra.append(" ".join(str(T[i]["data"].reshape(-1).tolist()) for i in consts))
        if name == "SPLIT":
            extra.append("num_splits=%s" % o.get("NumSplits"))
    elif name == "LEAKY_RELU":
        extra.append("alpha=%g" % o.get("Alpha"))
    elif name in ("ADD", "MUL", "SUB", "MAXIMUM", "MINIMUM"):
        for i in consts:
            d = T[i]["data"]
            extra.append("const t%d %s" % (i, ("%g" % d.reshape(-1)[0]) if d.size == 1 else "'%s'%s" % (T[i]["name"], _fmt_shape(T[i]["shape"]))))
        if o.get("FusedActivationFunction", "NONE") != "NONE":
            extra.append(o["FusedActivationFunction"])
    elif name == "CONCATENATION":
        extra.append("axis=%d" % o["Axis"])
    return s + ("   " + "; ".join(extra) if extra else "")


def dump(m, out=sys.stdout):
    w = lambda s="": print(s, file=out)
    T = m["tensors"]
    w("# file: %s" % m["path"].split("/")[-1])
    w("# schema version %d, description %r" % (m["version"], m["description"]))
    w("# %d tensors, %d operators" % (len(T), len(m["ops"])))
    w("# graph inputs : " + ", ".join("t%d '%s' %s %s" % (i, T[i]["name"], _fmt_shape(T[i]["shape"]), T[i]["dtype"]) for i in m["inputs"]))
    w("# graph outputs: " + ", ".join("t%d '%s' %s %s" % (i, T[i]["name"], _fmt_shape(T[i]["shape"]), T[i]["dtype"]) for i in m["outputs"]))
    counts = {}
    for op in m["ops"]:
        counts[op["opcode"]] = counts.get(op["opcode"], 0) + 1
    w("# operator counts: " + ", ".join("%s x%d" % kv for kv in sorted(counts.items())))
    w("# Layouts: CONV_2D filter OHWI [out,kh,kw,in]; DEPTHWISE_CONV_2D filter [1,kh,kw,in*mult];")
    w("#          TRANSPOSE_CONV filter [out,kh,kw,in]; activations NHWC unless a TRANSPOSE says otherwise.")
    w("# Dequantize: real = (q - zero_point) * scale, per-channel scales indexed along quantized_dimension.")
    w()
    w("=" * 100)
    w("COMPACT SUMMARY (one line per op: index, opcode, activation inputs -> output, key options, weights)")
    w("=" * 100)
    for op in m["ops"]:
        w(summary_line(m, op))
    w()
    w("=" * 100)
    w("OPERATORS (execution order)")
    w("=" * 100)
    for op in m["ops"]:
        w("op %d: %s (opcode version %d)" % (op["index"], op["opcode"], op["version"]))
        roles = INPUT_ROLES.get(op["opcode"], [])
        for k, ti in enumerate(op["inputs"]):
            w(_tensor_line(m, ti, roles[k] if k < len(roles) else "in%d" % k))
        for k, ti in enumerate(op["outputs"]):
            w(_tensor_line(m, ti, "out%d" % k if len(op["outputs"]) > 1 else "output"))
        if op["options_name"]:
            w("      options (%s): %s" % (op["options_name"], ", ".join("%s=%s" % kv for kv in op["options"].items())))
        else:
            w("      options: none")
        w()
    w("=" * 100)
    w("TENSORS (index, name, shape, dtype, buffer, quantization)")
    w("=" * 100)
    for t in T:
        kind = "const" if t["data"] is not None else "act  "
        w("t%-4d %s %-12s %-8s buf=%-4d %s" % (t["index"], kind, _fmt_shape(t["shape"]), t["dtype"], t["buffer"], t["name"]))
        q = t["quant"]
        if q is not None:
            sc, zp = q["scale"], q["zero_point"]
            w("        quant: %d scale(s), %d zero point(s), quantized_dimension=%d" % (len(sc), len(zp), q["quantized_dimension"]))
            if len(sc) <= 8:
                w("               scales=%s zero_points=%s" % ([float("%.9g" % s) for s in sc], [int(z) for z in zp]))
            else:
                zps = sorted(set(int(z) for z in zp))
                w("               scales min=%.9g max=%.9g; zero_points %s" % (sc.min(), sc.max(), zps if len(zps) <= 4 else "(%d distinct)" % len(zps)))
            if q["min"] is not None:
                w("               min=%s max=%s" % (q["min"].tolist(), q["max"].tolist()))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    dump(load_model(sys.argv[1]))

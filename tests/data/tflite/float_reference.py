#!/usr/bin/env python3
"""Plain-numpy float32 executor for TFLite graphs (reference for the Rust importer).

Every constant tensor is dequantized exactly as
    real = float32(q - zero_point) * float32(scale)
(per-tensor, or per-channel along quantized_dimension; int32 biases use their own
scale; float16 buffers are widened), and every op then runs in float32 with
TFLite's semantics. Activation quantization parameters (fastdepth) are ignored:
QUANTIZE / DEQUANTIZE are identities.

Library use:
    g = FloatGraph("model.tflite")
    vals = g.run(x)                  # dict tensor index -> np.float32 array (all tensors)
    y = vals[g.outputs[0]]

Command line (runs one graph on an .npy input and writes every graph output):
    python float_reference.py MODEL.tflite INPUT.npy OUT_PREFIX
    (INPUT.npy must already have the graph input's layout, e.g. [1,448,640,3] or
     [448,640,3] (a missing batch dim is added); uint8 inputs are converted as
     float32(u8) / 255.)

When the input's spatial size differs from the one stored in the graph, pass
--adapt-shapes: TRANSPOSE_CONV output_shape constants are recomputed from the
input (in * stride for SAME padding) and RESIZE_* size constants are scaled by
actual/declared input size (this is what lets pydnet-v1 run at 320x256). RESIZE
sizes computed inside the graph (pydnet-kitti: SHAPE -> STRIDED_SLICE -> CAST -> MUL
-> CAST) are never scaled; they follow the input by themselves.

pydnet-kitti's input is NCHW [1,3,H,W]: for the command line, pass an NCHW array
(np.transpose(u8_hwc, (2,0,1))[None]).

Ops: CONV_2D, DEPTHWISE_CONV_2D, TRANSPOSE_CONV, RESIZE_BILINEAR,
RESIZE_NEAREST_NEIGHBOR, PAD, PADV2, TRANSPOSE, RESHAPE, STRIDED_SLICE, SPLIT,
SPLIT_V, CONCATENATION, SHAPE, CAST, ADD, SUB, MUL (float32, or integer when both
inputs are integers), MAXIMUM, MINIMUM, RELU, RELU6, LEAKY_RELU (alpha from the
options), QUANTIZE/DEQUANTIZE (identities).
"""
import math
import sys

import numpy as np

from dump_ops import load_model

f32 = np.float32


# ----------------------------------------------------------------------------
# constants
# ----------------------------------------------------------------------------


def dequantize_const(t):
    """float32 value of a constant tensor, dequantized as (q - zp) * scale."""
    d = t["data"]
    if d is None:
        return None
    q = t["quant"]
    if d.dtype == np.float32:
        return d
    if d.dtype == np.float16:
        return d.astype(f32)
    if q is None or len(q["scale"]) == 0:
        return d  # plain int tensors (shapes, paddings, perms, sizes)
    scale = q["scale"].astype(f32)
    zp = q["zero_point"] if len(q["zero_point"]) else np.zeros(len(scale), np.int64)
    if len(scale) == 1:
        return (d.astype(np.int64) - int(zp[0])).astype(f32) * scale[0]
    dim = q["quantized_dimension"]
    bshape = [1] * d.ndim
    bshape[dim] = len(scale)
    zpb = np.broadcast_to(zp, scale.shape).reshape(bshape)
    return (d.astype(np.int64) - zpb).astype(f32) * scale.reshape(bshape)


# ----------------------------------------------------------------------------
# kernels (all NHWC, float32)
# ----------------------------------------------------------------------------


def _act(x, name):
    if name in (None, "NONE", 0):
        return x
    if name == "RELU":
        return np.maximum(x, f32(0))
    if name == "RELU6":
        return np.minimum(np.maximum(x, f32(0)), f32(6))
    if name == "RELU_N1_TO_1":
        return np.minimum(np.maximum(x, f32(-1)), f32(1))
    raise NotImplementedError("fused activation %s" % name)


def _same_pad(in_size, k, stride, dil):
    """TFLite ComputePaddingWithOffset for SAME: (out, pad_before, pad_after)."""
    eff = (k - 1) * dil + 1
    out = (in_size + stride - 1) // stride
    total = max((out - 1) * stride + eff - in_size, 0)
    return out, total // 2, total - total // 2


def _valid_out(in_size, k, stride, dil):
    eff = (k - 1) * dil + 1
    return (in_size - eff + stride) // stride


def _pad_spatial(x, padding, kh, kw, sh, sw, dh, dw):
    N, H, W, C = x.shape
    if padding == "SAME":
        oh, pt, pb = _same_pad(H, kh, sh, dh)
        ow, pl, pr = _same_pad(W, kw, sw, dw)
        x = np.pad(x, ((0, 0), (pt, pb), (pl, pr), (0, 0)))
    elif padding == "VALID":
        oh, ow = _valid_out(H, kh, sh, dh), _valid_out(W, kw, sw, dw)
    else:
        raise NotImplementedError(padding)
    return x, oh, ow


def conv2d(x, w, b, stride=(1, 1), padding="SAME", dilation=(1, 1), act=None, rows_per_chunk=None):
    """x [N,H,W,I], w OHWI [O,kh,kw,I], b [O] or None."""
    sh, sw = stride
    dh, dw = dilation
    O, kh, kw, I = w.shape
    assert x.shape[3] == I, (x.shape, w.shape)
    xp, oh, ow = _pad_spatial(x, padding, kh, kw, sh, sw, dh, dw)
    N = x.shape[0]
    wm = np.ascontiguousarray(w.reshape(O, kh * kw * I).T)  # [(ky,kx,i), O]
    out = np.empty((N, oh, ow, O), f32)
    if rows_per_chunk is None:
        rows_per_chunk = max(1, int(2e7 // max(1, ow * kh * kw * I)))
    for n in range(N):
        for y0 in range(0, oh, rows_per_chunk):
            y1 = min(oh, y0 + rows_per_chunk)
            taps = []
            for ky in range(kh):
                for kx in range(kw):
                    ys = y0 * sh + ky * dh
                    xs = kx * dw
                    taps.append(xp[n, ys : ys + (y1 - y0 - 1) * sh + 1 : sh, xs : xs + (ow - 1) * sw + 1 : sw, :])
            patches = np.stack(taps, axis=2).reshape((y1 - y0) * ow, kh * kw * I)
            out[n, y0:y1] = (patches @ wm).reshape(y1 - y0, ow, O)
    if b is not None:
        out += b.astype(f32)
    return _act(out, act)


def depthwise_conv2d(x, w, b, stride=(1, 1), padding="SAME", dilation=(1, 1), multiplier=1, act=None):
    """x [N,H,W,C], w [1,kh,kw,C*M]; output channel c*M+m reads input channel c."""
    sh, sw = stride
    dh, dw = dilation
    _, kh, kw, CM = w.shape
    C = x.shape[3]
    M = CM // C
    assert C * M == CM, (x.shape, w.shape)
    if M > 1:
        x = np.repeat(x, M, axis=3)
    xp, oh, ow = _pad_spatial(x, padding, kh, kw, sh, sw, dh, dw)
    out = np.zeros((x.shape[0], oh, ow, CM), f32)
    for ky in range(kh):
        for kx in range(kw):
            ys, xs = ky * dh, kx * dw
            out += xp[:, ys : ys + (oh - 1) * sh + 1 : sh, xs : xs + (ow - 1) * sw + 1 : sw, :] * w[0, ky, kx, :]
    if b is not None:
        out += b.astype(f32)
    return _act(out, act)


def transpose_conv(x, w, out_shape, b=None, stride=(2, 2), padding="SAME", act=None):
    """TFLite TRANSPOSE_CONV: x [N,h,w,I], w [O,kh,kw,I], out_shape [N,H,W,O].

    Padding is the one the forward conv H->h would use (ComputePaddingHeightWidth on
    the OUTPUT size): out[iy*s + ky - pad_top] += x[iy] * w[ky].
    """
    sh, sw = stride
    O, kh, kw, I = w.shape
    N, H, W, O2 = [int(v) for v in out_shape]
    assert O2 == O and x.shape[3] == I
    h, wd = x.shape[1], x.shape[2]
    if padding == "SAME":
        _, pt, _ = _same_pad(H, kh, sh, 1)
        _, pl, _ = _same_pad(W, kw, sw, 1)
    else:
        pt = pl = 0
    # scatter into a canvas big enough for every tap, then crop
    CH = max(H + pt, (h - 1) * sh + kh)
    CW = max(W + pl, (wd - 1) * sw + kw)
    canvas = np.zeros((N, CH, CW, O), f32)
    for ky in range(kh):
        for kx in range(kw):
            contrib = x.reshape(-1, I) @ w[:, ky, kx, :].T  # [N*h*w, O]
            canvas[:, ky : ky + (h - 1) * sh + 1 : sh, kx : kx + (wd - 1) * sw + 1 : sw, :] += contrib.reshape(N, h, wd, O)
    out = np.ascontiguousarray(canvas[:, pt : pt + H, pl : pl + W, :])
    if b is not None:
        out += b.astype(f32)
    return _act(out, act)


def resize_bilinear(x, size, align_corners=False, half_pixel_centers=False):
    """TFLite reference_ops::ResizeBilinear (float path), computed in float32."""
    N, H, W, C = x.shape
    OH, OW = int(size[0]), int(size[1])

    def scale(i, o):
        if align_corners and o > 1:
            return f32(i - 1) / f32(o - 1)
        return f32(i) / f32(o)

    def interp(o, i, s):
        v = np.arange(o, dtype=f32)
        v = (v + f32(0.5)) * s - f32(0.5) if half_pixel_centers else v * s
        lo = np.maximum(np.floor(v).astype(np.int64), 0)
        hi = np.minimum(np.ceil(v).astype(np.int64), i - 1)
        return v, lo, hi

    iy, y0, y1 = interp(OH, H, scale(H, OH))
    ix, x0, x1 = interp(OW, W, scale(W, OW))
    dy = (iy - y0.astype(f32))[None, :, None, None]
    dx = (ix - x0.astype(f32))[None, None, :, None]
    one = f32(1)
    a = x[:, y0][:, :, x0]
    b = x[:, y1][:, :, x0]
    c = x[:, y0][:, :, x1]
    d = x[:, y1][:, :, x1]
    out = a * (one - dy) * (one - dx) + b * dy * (one - dx) + c * (one - dy) * dx + d * dy * dx
    return np.ascontiguousarray(out, dtype=f32)


def resize_nearest(x, size, align_corners=False, half_pixel_centers=False):
    """TFLite reference_ops::ResizeNearestNeighbor index rule."""
    N, H, W, C = x.shape
    OH, OW = int(size[0]), int(size[1])

    def idx(o, i):
        s = f32(i - 1) / f32(o - 1) if (align_corners and o > 1) else f32(i) / f32(o)
        off = f32(0.5) if half_pixel_centers else f32(0)
        v = (np.arange(o, dtype=f32) + off) * s
        # TfLiteRound rounds half away from zero; v >= 0 here
        r = np.floor(v)
        if align_corners:
            r = np.where(v - r >= f32(0.5), r + 1, r)
        r = np.minimum(r.astype(np.int64), i - 1)
        if half_pixel_centers:
            r = np.maximum(r, 0)
        return r

    return np.ascontiguousarray(x[:, idx(OH, H)][:, :, idx(OW, W)])


def strided_slice(x, begin, end, strides, opts):
    if opts.get("EllipsisMask", 0) or opts.get("NewAxisMask", 0):
        raise NotImplementedError("strided_slice ellipsis/new_axis")
    bm, em, sm = opts.get("BeginMask", 0), opts.get("EndMask", 0), opts.get("ShrinkAxisMask", 0)
    sl = []
    for d in range(x.ndim):
        s = int(strides[d])
        b = None if (bm >> d) & 1 else int(begin[d])
        e = None if (em >> d) & 1 else int(end[d])
        if (sm >> d) & 1:
            b = int(begin[d])
            sl.append(b)
            continue
        sl.append(slice(b, e, s))
    return np.ascontiguousarray(x[tuple(sl)])


# ----------------------------------------------------------------------------
# graph executor
# ----------------------------------------------------------------------------


class FloatGraph:
    def __init__(self, path):
        self.m = load_model(path)
        self.path = path
        self.tensors = self.m["tensors"]
        self.ops = self.m["ops"]
        self.inputs = self.m["inputs"]
        self.outputs = self.m["outputs"]
        self.consts = {}
        for t in self.tensors:
            if t["data"] is not None:
                self.consts[t["index"]] = dequantize_const(t)

    def declared_input_hw(self):
        s = self.tensors[self.inputs[0]]["shape"]
        return s

    def run_op(self, op, vals, adapt=None):
        """Execute one op given vals (dict tensor id -> array). Returns list of outputs."""
        name, o = op["opcode"], op["options"]
        ins = [vals[i] if i >= 0 else None for i in op["inputs"]]
        act = o.get("FusedActivationFunction")
        if name == "CONV_2D":
            return [conv2d(ins[0], ins[1], ins[2] if len(ins) > 2 else None, (o["StrideH"], o["StrideW"]), o["Padding"],
                           (o.get("DilationHFactor", 1), o.get("DilationWFactor", 1)), act)]
        if name == "DEPTHWISE_CONV_2D":
            return [depthwise_conv2d(ins[0], ins[1], ins[2] if len(ins) > 2 else None, (o["StrideH"], o["StrideW"]),
                                     o["Padding"], (o.get("DilationHFactor", 1), o.get("DilationWFactor", 1)),
                                     o.get("DepthMultiplier", 1), act)]
        if name == "TRANSPOSE_CONV":
            out_shape = [int(v) for v in ins[0]]
            x = ins[2]
            if adapt is not None:
                if o["Padding"] == "SAME":
                    out_shape = [x.shape[0], x.shape[1] * o["StrideH"], x.shape[2] * o["StrideW"], out_shape[3]]
                else:
                    w = ins[1]
                    out_shape = [x.shape[0], (x.shape[1] - 1) * o["StrideH"] + w.shape[1],
                                 (x.shape[2] - 1) * o["StrideW"] + w.shape[2], out_shape[3]]
            return [transpose_conv(x, ins[1], out_shape, ins[3] if len(ins) > 3 else None,
                                   (o["StrideH"], o["StrideW"]), o["Padding"], act)]
        if name in ("RESIZE_BILINEAR", "RESIZE_NEAREST_NEIGHBOR"):
            size = [int(v) for v in ins[1]]
            # only a constant size bakes in the input size; a size computed at run time
            # (SHAPE -> STRIDED_SLICE -> CAST -> MUL -> CAST, pydnet-kitti) adapts by itself
            if adapt is not None and op["inputs"][1] in self.consts:
                (dh, dw), (ah, aw) = adapt
                size = [size[0] * ah // dh, size[1] * aw // dw]
            fn = resize_bilinear if name == "RESIZE_BILINEAR" else resize_nearest
            return [fn(ins[0], size, o.get("AlignCorners", False), o.get("HalfPixelCenters", False))]
        if name in ("ADD", "SUB", "MUL"):
            a, b = np.asarray(ins[0]), np.asarray(ins[1])
            fn = {"ADD": np.add, "SUB": np.subtract, "MUL": np.multiply}[name]
            if a.dtype.kind in "iu" and b.dtype.kind in "iu":
                # integer arithmetic (shape computations) stays in the output tensor's dtype
                dt = self._out_dtype(op, np.result_type(a, b))
                return [_act(fn(a.astype(dt), b.astype(dt)), act)]
            return [_act(fn(a.astype(f32), b.astype(f32)), act)]
        if name == "MAXIMUM":
            return [np.maximum(ins[0], ins[1]).astype(f32)]
        if name == "MINIMUM":
            return [np.minimum(ins[0], ins[1]).astype(f32)]
        if name == "RELU":
            return [_act(ins[0], "RELU")]
        if name == "RELU6":
            return [_act(ins[0], "RELU6")]
        if name == "LEAKY_RELU":
            a = f32(o["Alpha"])
            return [np.where(ins[0] > 0, ins[0], ins[0] * a).astype(f32)]
        if name == "CONCATENATION":
            ax = o["Axis"]
            return [_act(np.concatenate(ins, axis=ax), act)]
        if name == "PAD":
            p = np.asarray(ins[1]).reshape(-1, 2)
            return [np.pad(ins[0], [(int(a), int(b)) for a, b in p])]
        if name == "PADV2":
            # like PAD, with an explicit scalar pad value (input 2; 0 when absent)
            p = np.asarray(ins[1]).reshape(-1, 2)
            cv = ins[2] if len(ins) > 2 and ins[2] is not None else 0
            cv = np.asarray(cv).reshape(-1)[0] if np.size(cv) else 0
            return [np.pad(ins[0], [(int(a), int(b)) for a, b in p], constant_values=ins[0].dtype.type(cv))]
        if name == "SPLIT":
            # inputs (axis, x); num_splits equal parts along axis (num_splits=1 is an identity)
            ax = int(np.asarray(ins[0]).reshape(-1)[0])
            n = int(o.get("NumSplits", len(op["outputs"])))
            return [np.ascontiguousarray(v) for v in np.split(ins[1], n, axis=ax)]
        if name == "SPLIT_V":
            sizes = [int(v) for v in np.asarray(ins[1]).reshape(-1)]
            ax = int(np.asarray(ins[2]).reshape(-1)[0])
            if -1 in sizes:
                k = sizes.index(-1)
                sizes[k] = ins[0].shape[ax] - (sum(sizes) + 1)
            return [np.ascontiguousarray(v) for v in np.split(ins[0], np.cumsum(sizes)[:-1], axis=ax)]
        if name == "SHAPE":
            # OutType: TensorType enum (2 INT32, 4 INT64); the output tensor's dtype decides
            dt = self._out_dtype(op, np.int32)
            return [np.array(ins[0].shape, dt)]
        if name == "CAST":
            # TFLite Cast is a static_cast: float -> int truncates toward zero
            dt = self._out_dtype(op, f32)
            return [np.asarray(ins[0]).astype(dt)]
        if name == "TRANSPOSE":
            return [np.ascontiguousarray(np.transpose(ins[0], [int(v) for v in ins[1]]))]
        if name == "RESHAPE":
            if len(ins) > 1 and ins[1] is not None:
                shape = [int(v) for v in ins[1]]
            else:
                shape = o["NewShape"]
            return [ins[0].reshape(shape)]
        if name == "STRIDED_SLICE":
            return [strided_slice(ins[0], ins[1], ins[2], ins[3], o)]
        if name in ("QUANTIZE", "DEQUANTIZE"):
            return [ins[0].astype(f32)]
        raise NotImplementedError(name)

    def _out_dtype(self, op, default):
        from dump_ops import NP_DTYPES

        return NP_DTYPES.get(self.tensors[op["outputs"][0]]["dtype"], default)

    def _check_shape(self, op, ti, v):
        """Assert that a computed value matches the tensor's declared shape. Dimensions
        marked -1 in shape_signature are only known at run time (their stored shape is a
        placeholder such as 1, e.g. after pydnet-kitti's computed-size RESIZE_BILINEAR)
        and are not checked."""
        t = self.tensors[ti]
        decl, sig = t["shape"], t.get("shape_signature")
        ok = v.ndim == len(decl)
        if ok:
            for k, d in enumerate(decl):
                if sig is not None and len(sig) == len(decl) and sig[k] == -1:
                    continue
                ok = ok and v.shape[k] == d
        assert ok, (op["index"], op["opcode"], v.shape, decl, sig)

    def run(self, x, adapt_shapes=False):
        """Run the graph on input x (float32 array in the graph's input layout).

        Returns dict tensor index -> value for every tensor (consts included).
        """
        x = np.asarray(x)
        if x.dtype == np.uint8:
            x = x.astype(f32) / f32(255)
        x = x.astype(f32)
        decl = self.tensors[self.inputs[0]]["shape"]
        adapt = None
        if list(x.shape) != list(decl):
            if not adapt_shapes:
                raise ValueError("input shape %s != declared %s (use adapt_shapes)" % (x.shape, decl))
            # spatial dims: NHWC -> 1,2 ; NCHW -> 2,3 (assume channels is the size-3 dim)
            sp = (1, 2) if decl[3] == 3 else (2, 3)
            adapt = ((decl[sp[0]], decl[sp[1]]), (x.shape[sp[0]], x.shape[sp[1]]))
        vals = dict(self.consts)
        vals[self.inputs[0]] = x
        for op in self.ops:
            outs = self.run_op(op, vals, adapt)
            for ti, v in zip(op["outputs"], outs):
                if adapt is None:
                    self._check_shape(op, ti, v)
                vals[ti] = v
        return vals


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 3:
        sys.exit(__doc__)
    g = FloatGraph(args[0])
    x = np.load(args[1])
    decl = g.tensors[g.inputs[0]]["shape"]
    if x.ndim == len(decl) - 1:
        x = x[None]  # add the batch dimension
    vals = g.run(x, adapt_shapes="--adapt-shapes" in sys.argv)
    for k, ti in enumerate(g.outputs):
        fn = "%s_out%d.npy" % (args[2], k)
        np.save(fn, vals[ti])
        print(fn, vals[ti].shape, g.tensors[ti]["name"])

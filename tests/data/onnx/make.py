"""Writes the ONNX test graphs of tests/onnx.rs and their onnxruntime references.

    pip install onnx onnxruntime numpy
    python3 tests/data/onnx/make.py

Deterministic (seeded weights and inputs). `tiny.onnx` exercises what an exporter emits around
the ops wgdepth lowers: a conv + BatchNormalization + Relu (folded), a stride-2 conv at odd
sizes, LeakyRelu, Clip(0, 6), a nearest resize whose sizes come from TorchScript-style shape
arithmetic (Shape, Gather, Unsqueeze, Concat, Cast), a channel Concat read by a conv, Sigmoid,
a scalar Mul after an activation (a standalone affine), an Add of two tensors, a transposed
conv and a half-pixel bilinear x2 resize; channels 3, 6, 10, 7, 13, 5, 2 (none a multiple of
4 but none 1 either). `tiny_external.onnx` is the same graph with its weights in
`tiny_external.bin`. `acts.onnx`: ELU, Tanh, HardSwish, HardSigmoid, Softplus, a scalar PRelu, a
zero Pad before a conv, a depthwise conv, an align-corners resize and a per-channel Add, on
inputs of standard deviation 3 (so tanh and softplus reach their flat ends).
`monodepth2_1_16.onnx`: MonoDepth2's encoder and depth decoder at 1/16 of the channels (see
`monodepth2`), 64x96. `midas_small_1_16.onnx`: MiDaS small's EfficientNet-Lite3 encoder and
decoder at 1/16 of the channels (see `midas_small`), 64x96. `alias.onnx`: a conv read directly and through Identity + Relu (no
fusion may change what the direct reader sees). `gates.onnx`: a squeeze-and-excitation gate
and arithmetic of two computed tensors (see `gates`). `prelu.onnx`: PRelu with a slope per
channel. `spatial.onnx`: arithmetic of a map and its one-channel mask (see `spatial`; `python3
make.py --only spatial` writes it alone). `two_outputs.onnx`: a graph of two outputs (`--only
two_outputs`). `wrap.onnx`: ONNX's wrap pad, round more than once (`--only wrap`). `bad_*.onnx` are graphs wgdepth must refuse with one
clear line. The same two
networks as PyTorch's exporters write them, full width, are `torch_exports.py`'s.

    python3 tests/data/onnx/make.py --bench DIR

writes, instead, the full-width MonoDepth2 architecture at 640x192 (`monodepth2_640x192.onnx`,
60 MB of seeded weights: not committed) and the same 1/16 and 1/4 widths, and MiDaS small's at
256x256 in full (`midas_small_256x256.onnx`) and 1/8 width, for the benchmarks in
docs/performance.md.
"""
import os
import sys

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(25)
H, W = 23, 31


def init(name, shape, scale=0.3):
    return numpy_helper.from_array((rng.standard_normal(shape) * scale).astype(np.float32), name)


def ints(name, values):
    return numpy_helper.from_array(np.array(values, dtype=np.int64), name)


def model_of(nodes, inits, name, input_dims, output):
    """An opset-17 model of `nodes` over one float input `x` of `input_dims`; `output` is
    (name, dims)."""
    graph = helper.make_graph(
        nodes, name,
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, input_dims)],
        [helper.make_tensor_value_info(output[0], TensorProto.FLOAT, output[1])],
        inits,
    )
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="wgdepth make.py")


def write_case(name, model, x):
    """Checks and writes `name`.onnx, `x` as its input and onnxruntime's output; returns it."""
    onnx.checker.check_model(model)
    path = os.path.join(HERE, name + ".onnx")
    onnx.save(model, path)
    np.save(os.path.join(HERE, name + "_input.npy"), x)
    (y,) = ort.InferenceSession(path, providers=["CPUExecutionProvider"]).run(None, {"x": x})
    np.save(os.path.join(HERE, name + "_output.npy"), y)
    return y


def tiny():
    inits = [
        init("c1.w", (6, 3, 3, 3)), init("c1.b", (6,)),
        numpy_helper.from_array((1 + 0.2 * rng.standard_normal(6)).astype(np.float32), "bn.scale"),
        init("bn.bias", (6,)), init("bn.mean", (6,), 0.1),
        numpy_helper.from_array((0.5 + rng.random(6)).astype(np.float32), "bn.var"),
        init("c2.w", (10, 6, 3, 3)), init("c2.b", (10,)),
        init("c3.w", (7, 10, 1, 1)), init("c3.b", (7,)),
        init("c4.w", (5, 13, 3, 3)), init("c4.b", (5,)),
        init("c5.w", (5, 5, 3, 3)), init("c5.b", (5,)),
        init("t1.w", (5, 2, 3, 3)), init("t1.b", (2,)),
        ints("idx2", 2), ints("idx3", 3), ints("axes0", [0]), ints("nc", [1, 7]),
        numpy_helper.from_array(np.array(6.0, dtype=np.float32), "six"),
        numpy_helper.from_array(np.array(0.0, dtype=np.float32), "zero"),
        numpy_helper.from_array(np.array(2.0, dtype=np.float32), "two"),
        numpy_helper.from_array(np.array([1, 1, 2, 2], dtype=np.float32), "x2"),
    ]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "c1.w", "c1.b"], ["c1"], name="conv1", pads=[1, 1, 1, 1]),
        n("BatchNormalization", ["c1", "bn.scale", "bn.bias", "bn.mean", "bn.var"], ["bn"], name="bn1", epsilon=1e-3),
        n("Relu", ["bn"], ["r1"], name="relu1"),
        n("Conv", ["r1", "c2.w", "c2.b"], ["c2"], name="conv2", strides=[2, 2], pads=[1, 1, 1, 1]),
        n("LeakyRelu", ["c2"], ["l2"], name="leaky2", alpha=0.1),
        n("Conv", ["l2", "c3.w", "c3.b"], ["c3"], name="conv3"),
        n("Clip", ["c3", "zero", "six"], ["r3"], name="relu6"),
        # TorchScript's interpolate(size=x.shape[2:]) arithmetic.
        n("Shape", ["r1"], ["s"], name="shape"),
        n("Gather", ["s", "idx2"], ["h"], name="gather_h", axis=0),
        n("Gather", ["s", "idx3"], ["w"], name="gather_w", axis=0),
        n("Unsqueeze", ["h", "axes0"], ["h1"], name="unsq_h"),
        n("Unsqueeze", ["w", "axes0"], ["w1"], name="unsq_w"),
        n("Concat", ["nc", "h1", "w1"], ["hw"], name="sizes", axis=0),
        n("Cast", ["hw"], ["sizes"], name="cast", to=TensorProto.INT64),
        n("Resize", ["r3", "", "", "sizes"], ["up"], name="up", mode="nearest",
          coordinate_transformation_mode="asymmetric", nearest_mode="floor"),
        n("Concat", ["up", "r1"], ["cat"], name="cat", axis=1),
        n("Conv", ["cat", "c4.w", "c4.b"], ["c4"], name="conv4", pads=[1, 1, 1, 1]),
        n("Sigmoid", ["c4"], ["s4"], name="sig4"),
        n("Mul", ["s4", "two"], ["m4"], name="mul2"),
        n("Conv", ["m4", "c5.w", "c5.b"], ["c5"], name="conv5", pads=[1, 1, 1, 1]),
        n("Add", ["c5", "m4"], ["res"], name="residual"),
        n("ConvTranspose", ["res", "t1.w", "t1.b"], ["t1"], name="deconv", strides=[2, 2], pads=[1, 1, 1, 1]),
        n("Resize", ["t1", "", "x2"], ["y"], name="up2", mode="linear",
          coordinate_transformation_mode="half_pixel"),
    ]
    return model_of(nodes, inits, "tiny", [1, 3, "height", "width"], ("y", [1, 2, "out_h", "out_w"]))


def acts():
    """Activations, a zero Pad folded into the conv after it, depthwise, PRelu, align-corners."""
    inits = [
        init("a1.w", (5, 3, 3, 3)), init("a1.b", (5,)),
        init("a2.w", (6, 5, 3, 3), 0.5), init("a2.b", (6,)),
        init("a3.w", (7, 6, 1, 1), 0.8), init("a3.b", (7,)),
        init("dw.w", (7, 1, 3, 3), 0.8), init("dw.b", (7,)),
        init("a4.w", (4, 7, 3, 3), 0.8), init("a4.b", (4,)),
        ints("pads", [0, 0, 1, 1, 0, 0, 1, 1]), ints("size", [1, 4, 11, 13]),
        numpy_helper.from_array(np.array([0.25], dtype=np.float32), "slope"),
        init("shift", (1, 4, 1, 1), 1.0),
    ]
    n = helper.make_node
    nodes = [
        n("Pad", ["x", "pads"], ["p"], name="pad", mode="constant"),
        n("Conv", ["p", "a1.w", "a1.b"], ["a1"], name="conv1"),
        n("Elu", ["a1"], ["e1"], name="elu", alpha=0.7),
        n("Conv", ["e1", "a2.w", "a2.b"], ["a2"], name="conv2", pads=[1, 1, 1, 1]),
        n("Tanh", ["a2"], ["t2"], name="tanh"),
        n("Conv", ["t2", "a3.w", "a3.b"], ["a3"], name="conv3"),
        n("HardSwish", ["a3"], ["h3"], name="hardswish"),
        n("Conv", ["h3", "dw.w", "dw.b"], ["d"], name="depthwise", group=7, pads=[1, 1, 1, 1]),
        n("HardSigmoid", ["d"], ["hs"], name="hardsigmoid", alpha=1.0 / 6.0, beta=0.5),
        n("Conv", ["hs", "a4.w", "a4.b"], ["a4"], name="conv4", strides=[2, 2], pads=[0, 0, 1, 1]),
        n("PRelu", ["a4", "slope"], ["pr"], name="prelu"),
        n("Resize", ["pr", "", "", "size"], ["r"], name="resize", mode="linear",
          coordinate_transformation_mode="align_corners"),
        n("Softplus", ["r"], ["sp"], name="softplus"),
        n("Add", ["sp", "shift"], ["y"], name="shift"),
    ]
    return model_of(nodes, inits, "acts", [1, 3, 17, 21], ("y", [1, 4, 11, 13]))


class Builder:
    """Nodes and initializers of a graph, named in order, as an exporter writes them."""

    def __init__(self):
        self.nodes, self.inits, self.n = [], [], 0

    def name(self, what):
        self.n += 1
        return f"{what}_{self.n}"

    def const(self, value, what="c"):
        name = self.name(what)
        self.inits.append(numpy_helper.from_array(np.asarray(value), name))
        return name

    def op(self, op, inputs, **attrs):
        out = self.name(op.lower())
        self.nodes.append(helper.make_node(op, inputs, [out], name=out, **attrs))
        return out

    def conv(self, x, cin, cout, k, stride=1, pad=0, bn=True, group=1):
        cg = cin // group
        w = self.const((rng.standard_normal((cout, cg, k, k)) * (2.0 / (cg * k * k)) ** 0.5).astype(np.float32), "w")
        b = self.const((0.1 * rng.standard_normal(cout)).astype(np.float32), "b")
        attrs = {"group": group} if group != 1 else {}
        y = self.op("Conv", [x, w, b], kernel_shape=[k, k], strides=[stride, stride], pads=[pad] * 4, **attrs)
        if bn:
            g = self.const((1 + 0.1 * rng.standard_normal(cout)).astype(np.float32), "bn_scale")
            bb = self.const((0.1 * rng.standard_normal(cout)).astype(np.float32), "bn_bias")
            m = self.const((0.1 * rng.standard_normal(cout)).astype(np.float32), "bn_mean")
            v = self.const((0.5 + rng.random(cout)).astype(np.float32), "bn_var")
            y = self.op("BatchNormalization", [y, g, bb, m, v], epsilon=1e-5)
        return y


def monodepth2(h, w, div=16, name="monodepth2_1_16"):
    """MonoDepth2's architecture (Godard et al., ICCV 2019: a ResNet18 encoder, the depth decoder
    of reflection-padded 3x3 convs with ELU, nearest x2 upsampling, skip concats and a sigmoid
    disparity head) at 1/div of its channel widths (1/16 in the tests, so the file stays small:
    channels 1 to 32),
    as torch.onnx's TorchScript exporter writes its ops: the input normalised by Sub and Div,
    ReflectionPad2d as Pad(reflect), F.interpolate(scale_factor=2) as Resize with scales."""
    bl = Builder()
    x = bl.op("Sub", ["x", bl.const(np.float32(0.45))])
    x = bl.op("Div", [x, bl.const(np.float32(0.225))])
    enc = [64 // div, 64 // div, 128 // div, 256 // div, 512 // div]
    x = bl.op("Relu", [bl.conv(x, 3, enc[0], 7, 2, 3)])
    feats = [x]
    x = bl.op("MaxPool", [x], kernel_shape=[3, 3], strides=[2, 2], pads=[1, 1, 1, 1])
    cin = enc[0]
    for i, c in enumerate(enc[1:]):
        for block in range(2):
            stride = 2 if (i > 0 and block == 0) else 1
            y = bl.op("Relu", [bl.conv(x, cin, c, 3, stride, 1)])
            y = bl.conv(y, c, c, 3, 1, 1)
            skip = bl.conv(x, cin, c, 1, stride, 0) if (stride != 1 or cin != c) else x
            x = bl.op("Relu", [bl.op("Add", [y, skip])])
            cin = c
        feats.append(x)
    dec = [16 // div, 32 // div, 64 // div, 128 // div, 256 // div]
    scales = bl.const(np.array([1, 1, 2, 2], dtype=np.float32), "scales")
    pads = bl.const(np.array([0, 0, 1, 1, 0, 0, 1, 1], dtype=np.int64), "pads")

    def conv_block(x, cin, cout, act=True):
        p = bl.op("Pad", [x, pads], mode="reflect")
        y = bl.conv(p, cin, cout, 3, 1, 0, bn=False)
        return bl.op("Elu", [y]) if act else y

    x, cin = feats[4], enc[4]
    for i in range(4, -1, -1):
        x = conv_block(x, cin, dec[i])
        x = bl.op("Resize", [x, "", scales], mode="nearest", coordinate_transformation_mode="asymmetric",
                  nearest_mode="floor")
        cin = dec[i]
        if i > 0:
            x = bl.op("Concat", [x, feats[i - 1]], axis=1)
            cin += enc[i - 1]
        x = conv_block(x, cin, dec[i])
        cin = dec[i]
    disp = bl.op("Sigmoid", [conv_block(x, dec[0], 1, act=False)])
    bl.nodes[-1].output[0] = "disp"
    return model_of(bl.nodes, bl.inits, name, [1, 3, h, w], ("disp", [1, 1, h, w]))


def midas_small(h, w, div=16, name="midas_small_1_16"):
    """MiDaS small's architecture (Ranftl et al., MiDaS v2.1 small: `MidasNet_small`, features 64,
    expand) at 1/div of its channel widths: the EfficientNet-Lite3 encoder of gen-efficientnet
    (width 1.2, depth 1.4: a 3x3 stride-2 stem of 32, then depthwise-separable and inverted
    residual blocks of 24, 32, 48, 96, 136, 232, 384 channels, 1 3 3 5 5 6 1 of them, kernels 3 3 5
    3 5 5 3, ReLU6, batch norm, residuals where shape allows) as its `exportable` variant writes
    TF's SAME padding (an explicit zero Pad before each stride-2 conv), then the scratch decoder:
    3x3 convs to 64, 128, 256, 512, four feature fusion blocks (residual conv units of ReLU, 3x3
    conv, ReLU, 3x3 conv, skip add; bilinear x2 with align_corners; a 1x1 conv halving the
    channels but the last), and the output head (3x3 conv, bilinear x2 half-pixel, 3x3 conv,
    ReLU, 1x1 conv to one channel, ReLU), squeezed to [1, H, W] as the release exports it."""
    bl = Builder()
    c = lambda n: max(1, n // div)
    six = (bl.const(np.float32(0.0), "zero"), bl.const(np.float32(6.0), "six"))
    relu6 = lambda x: bl.op("Clip", [x, *six])

    def same_pad(x, k):
        # TF SAME at stride 2 on an even side: a total of k - 2, the odd one after.
        before, after = (k - 2) // 2, k - 2 - (k - 2) // 2
        p = bl.const(np.array([0, 0, before, before, 0, 0, after, after], dtype=np.int64), "pads")
        return bl.op("Pad", [x, p], mode="constant")

    def conv(x, cin, cout, k, stride, group=1, act=True):
        if stride == 2:
            x = bl.conv(same_pad(x, k), cin, cout, k, 2, 0, group=group)
        else:
            x = bl.conv(x, cin, cout, k, 1, k // 2, group=group)
        return relu6(x) if act else x

    x = conv("x", 3, c(32), 3, 2)
    cin, feats = c(32), []
    stages = [(1, 3, 1, 1, 24), (3, 3, 2, 6, 32), (3, 5, 2, 6, 48), (5, 3, 2, 6, 96),
              (5, 5, 1, 6, 136), (6, 5, 2, 6, 232), (1, 3, 1, 6, 384)]
    for i, (repeats, k, stride, e, cout) in enumerate(stages):
        for r in range(repeats):
            s, y = (stride if r == 0 else 1), x
            if e != 1:
                y = conv(y, cin, cin * e, 1, 1)
            y = conv(y, cin * e, cin * e, k, s, group=cin * e)
            y = conv(y, cin * e, c(cout), 1, 1, act=False)
            x = bl.op("Add", [y, x]) if (s == 1 and cin == c(cout)) else y
            cin = c(cout)
        if i in (1, 2, 4, 6):
            feats.append((x, cin))
    widths = [c(64), c(128), c(256), c(512)]
    rn = [bl.conv(f, fc, wd, 3, 1, 1, bn=False) for (f, fc), wd in zip(feats, widths)]
    scales = bl.const(np.array([1, 1, 2, 2], dtype=np.float32), "scales")

    def rcu(x, ch):
        y = bl.conv(bl.op("Relu", [x]), ch, ch, 3, 1, 1, bn=False)
        y = bl.conv(bl.op("Relu", [y]), ch, ch, 3, 1, 1, bn=False)
        return bl.op("Add", [y, x])

    path = None
    for i in (3, 2, 1, 0):
        ch = widths[i]
        x = rn[i] if path is None else bl.op("Add", [path, rcu(rn[i], ch)])
        x = rcu(x, ch)
        x = bl.op("Resize", [x, "", scales], mode="linear", coordinate_transformation_mode="align_corners")
        path = bl.conv(x, ch, ch // 2 if i > 0 else ch, 1, 1, 0, bn=False)
    x = bl.conv(path, c(64), c(32), 3, 1, 1, bn=False)
    x = bl.op("Resize", [x, "", scales], mode="linear", coordinate_transformation_mode="half_pixel")
    x = bl.op("Relu", [bl.conv(x, c(32), 32, 3, 1, 1, bn=False)])
    x = bl.op("Relu", [bl.conv(x, 32, 1, 1, 1, 0, bn=False)])
    bl.op("Squeeze", [x, bl.const(np.array([1], dtype=np.int64), "axes")])
    bl.nodes[-1].output[0] = "depth"
    return model_of(bl.nodes, bl.inits, name, [1, 3, h, w], ("depth", [1, h, w]))


def alias():
    """A conv read twice, once through an Identity and a Relu: the Relu must not be fused into
    the conv, whose other reader needs it without."""
    inits = [init("w", (4, 3, 3, 3)), init("b", (4,))]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w", "b"], ["c"], name="conv", pads=[1, 1, 1, 1]),
        n("Identity", ["c"], ["i"], name="identity"),
        n("Relu", ["i"], ["r"], name="relu"),
        n("Add", ["r", "c"], ["y"], name="add"),
    ]
    return model_of(nodes, inits, "alias", [1, 3, 9, 7], ("y", [1, 4, 9, 7]))


def gates():
    """A squeeze-and-excitation gate (GlobalAveragePool, 1x1 convs, Sigmoid, a Mul broadcasting
    [1, 8, 1, 1] over the map), Sub and Div of two computed tensors, a constant minus a tensor,
    and ONNX's default nearest resize (half_pixel, round_prefer_floor) to sizes 15x19 -> 22x27,
    which runs on tap tables."""
    inits = [init("w1", (8, 3, 3, 3)), init("b1", (8,)), init("ws", (4, 8, 1, 1)), init("bs", (4,)),
             init("we", (8, 4, 1, 1)), init("be", (8,)), init("wb", (8, 3, 1, 1)), init("bb", (8,)),
             init("wo", (1, 8, 3, 3)), init("bo", (1,)),
             numpy_helper.from_array(np.float32(0.5), "half"), numpy_helper.from_array(np.float32(1.0), "one"),
             ints("sizes", [1, 8, 22, 27])]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w1", "b1"], ["c1"], name="conv1", pads=[1, 1, 1, 1]),
        n("Relu", ["c1"], ["a"], name="relu1"),
        n("GlobalAveragePool", ["a"], ["gap"], name="squeeze"),
        n("Conv", ["gap", "ws", "bs"], ["s1"], name="reduce"),
        n("Relu", ["s1"], ["s2"], name="reduce_relu"),
        n("Conv", ["s2", "we", "be"], ["e1"], name="expand"),
        n("Sigmoid", ["e1"], ["g"], name="gate"),
        n("Mul", ["a", "g"], ["s"], name="excite"),
        n("Conv", ["x", "wb", "bb"], ["b"], name="branch"),
        n("Sub", ["s", "b"], ["d"], name="sub"),
        n("Sigmoid", ["b"], ["sb"], name="branch_sigmoid"),
        n("Add", ["sb", "half"], ["den"], name="denominator"),
        n("Div", ["d", "den"], ["q"], name="div"),
        n("Sub", ["one", "q"], ["f"], name="one_minus"),
        n("Resize", ["f", "", "", "sizes"], ["r"], name="resize", mode="nearest"),
        n("Conv", ["r", "wo", "bo"], ["y"], name="out", pads=[1, 1, 1, 1]),
    ]
    return model_of(nodes, inits, "gates", [1, 3, 15, 19], ("y", [1, 1, 22, 27]))


def prelu():
    """PRelu with a slope per channel ([5, 1, 1], some negative) between two convs."""
    inits = [init("w1", (5, 3, 3, 3)), init("b1", (5,)), init("slope", (5, 1, 1), 0.5),
             init("w2", (2, 5, 1, 1)), init("b2", (2,))]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w1", "b1"], ["c"], name="conv", pads=[1, 1, 1, 1]),
        n("PRelu", ["c", "slope"], ["p"], name="prelu"),
        n("Conv", ["p", "w2", "b2"], ["y"], name="out"),
    ]
    return model_of(nodes, inits, "prelu", [1, 3, 11, 13], ("y", [1, 2, 11, 13]))


def reciprocal():
    """MonoDepth2's disp_to_depth as its exporter writes it: a conv's sigmoid, times (1/0.1 -
    1/100), plus 1/100, Reciprocal. Its own seed (27), so it is the same file whichever
    cases are made; IR version 10 (onnxruntime 1.23, which made it, reads up to 11)."""
    own = np.random.default_rng(27)
    inits = [numpy_helper.from_array((own.standard_normal(s) * 0.3).astype(np.float32), n)
             for n, s in (("w", (2, 3, 3, 3)), ("b", (2,)))] + [
             numpy_helper.from_array(np.array([9.99], np.float32), "scale"),
             numpy_helper.from_array(np.array([0.01], np.float32), "min")]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w", "b"], ["c"], name="conv", pads=[1, 1, 1, 1]),
        n("Sigmoid", ["c"], ["disp"], name="disp"),
        n("Mul", ["disp", "scale"], ["m"], name="mul"),
        n("Add", ["m", "min"], ["s"], name="add"),
        n("Reciprocal", ["s"], ["y"], name="depth"),
    ]
    m = model_of(nodes, inits, "reciprocal", [1, 3, 13, 11], ("y", [1, 2, 13, 11]))
    m.ir_version = 10
    return m, own.standard_normal((1, 3, 13, 11)).astype(np.float32)


def spatial():
    """Arithmetic broadcast over channels, as a spatial attention map is: a conv's features f
    (6 channels) and a one-channel sigmoid mask m of them; f * m, m + f, their quotient, m minus
    it (the mask on both sides), and a conv. Its own seed (31), so it is the same file whichever
    cases are made; IR version 10."""
    own = np.random.default_rng(31)
    inits = [numpy_helper.from_array((own.standard_normal(s) * 0.3).astype(np.float32), n)
             for n, s in (("w1", (6, 3, 3, 3)), ("b1", (6,)), ("wm", (1, 6, 3, 3)), ("bm", (1,)),
                          ("wo", (2, 6, 1, 1)), ("bo", (2,)))]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w1", "b1"], ["c"], name="features", pads=[1, 1, 1, 1]),
        n("Relu", ["c"], ["f"], name="relu"),
        n("Conv", ["f", "wm", "bm"], ["mc"], name="mask_conv", pads=[1, 1, 1, 1]),
        n("Sigmoid", ["mc"], ["m"], name="mask"),
        n("Mul", ["f", "m"], ["p"], name="attend"),
        n("Add", ["m", "f"], ["q"], name="add"),
        n("Div", ["p", "q"], ["r"], name="div"),
        n("Sub", ["m", "r"], ["d"], name="sub"),
        n("Conv", ["d", "wo", "bo"], ["y"], name="out"),
    ]
    m = model_of(nodes, inits, "spatial", [1, 3, 13, 17], ("y", [1, 2, 13, 17]))
    m.ir_version = 10
    return m, own.standard_normal((1, 3, 13, 17)).astype(np.float32)


def wrap():
    """ONNX's wrap pad (opset 19; PyTorch's circular padding): a conv's map padded [2, 3] before
    and [1, 4] after (more than its 3 columns: round twice), then a conv. Its own seed (41);
    IR version 10."""
    own = np.random.default_rng(41)
    inits = [numpy_helper.from_array((own.standard_normal(s) * 0.3).astype(np.float32), n)
             for n, s in (("w1", (4, 3, 3, 3)), ("b1", (4,)), ("w2", (2, 4, 3, 3)), ("b2", (2,)))] + [
             ints("pads", [0, 0, 2, 3, 0, 0, 1, 4])]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w1", "b1"], ["c"], name="conv", strides=[2, 2]),
        n("Pad", ["c", "pads"], ["p"], name="wrap", mode="wrap"),
        n("Conv", ["p", "w2", "b2"], ["y"], name="out"),
    ]
    m = model_of(nodes, inits, "wrap", [1, 3, 11, 7], ("y", [1, 2, 6, 8]))
    m.opset_import[0].version = 19
    m.ir_version = 10
    return m, own.standard_normal((1, 3, 11, 7)).astype(np.float32)


def two_outputs():
    """A graph of two outputs, a conv's features and the depth head over them, written with
    onnxruntime's values of both (`two_outputs_{features,depth}.npy`). Its own seed (37); IR
    version 10."""
    own = np.random.default_rng(37)
    inits = [numpy_helper.from_array((own.standard_normal(s) * 0.3).astype(np.float32), n)
             for n, s in (("w1", (5, 3, 3, 3)), ("b1", (5,)), ("w2", (1, 5, 3, 3)), ("b2", (1,)))]
    n = helper.make_node
    nodes = [
        n("Conv", ["x", "w1", "b1"], ["c"], name="conv", pads=[1, 1, 1, 1]),
        n("Relu", ["c"], ["features"], name="relu"),
        n("Conv", ["features", "w2", "b2"], ["d"], name="head", pads=[1, 1, 1, 1]),
        n("Sigmoid", ["d"], ["depth"], name="sigmoid"),
    ]
    dims = [1, 3, 9, 11]
    graph = helper.make_graph(
        nodes, "two_outputs", [helper.make_tensor_value_info("x", TensorProto.FLOAT, dims)],
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, [1, 5, 9, 11]),
         helper.make_tensor_value_info("depth", TensorProto.FLOAT, [1, 1, 9, 11])], inits)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                          producer_name="wgdepth make.py")
    m.ir_version = 10
    onnx.checker.check_model(m)
    path = os.path.join(HERE, "two_outputs.onnx")
    onnx.save(m, path)
    x = own.standard_normal(dims).astype(np.float32)
    np.save(os.path.join(HERE, "two_outputs_input.npy"), x)
    ys = ort.InferenceSession(path, providers=["CPUExecutionProvider"]).run(None, {"x": x})
    for name, y in zip(["features", "depth"], ys):
        np.save(os.path.join(HERE, f"two_outputs_{name}.npy"), y)


def with_op(model, op, **attrs):
    """`model` with a node of `op` after its output (an op wgdepth does not lower)."""
    m = onnx.ModelProto()
    m.CopyFrom(model)
    m.graph.node.append(helper.make_node(op, ["y"], ["z"], name="extra", **attrs))
    m.graph.output[0].name = "z"
    return m


def main():
    model = tiny()
    x = rng.standard_normal((1, 3, H, W)).astype(np.float32)
    y = write_case("tiny", model, x)
    print("tiny.onnx: output", y.shape, "onnxruntime", ort.__version__)

    ext = onnx.ModelProto()
    ext.CopyFrom(model)
    # onnx appends to an existing data file; start from none so the offsets are the same.
    if os.path.exists(os.path.join(HERE, "tiny_external.bin")):
        os.remove(os.path.join(HERE, "tiny_external.bin"))
    onnx.save(ext, os.path.join(HERE, "tiny_external.onnx"), save_as_external_data=True,
              all_tensors_to_one_file=True, location="tiny_external.bin", size_threshold=64)
    (y2,) = ort.InferenceSession(os.path.join(HERE, "tiny_external.onnx"),
                                 providers=["CPUExecutionProvider"]).run(None, {"x": x})
    assert np.array_equal(y, y2)

    # Each model is built before its input is drawn, so the seeded draws stay in one order.
    a = acts()
    write_case("acts", a, (3 * rng.standard_normal((1, 3, 17, 21))).astype(np.float32))
    md = monodepth2(64, 96)
    ym = write_case("monodepth2_1_16", md, rng.random((1, 3, 64, 96)).astype(np.float32))
    print("monodepth2_1_16.onnx:", len(md.graph.node), "nodes, output", ym.shape)
    al = alias()
    write_case("alias", al, rng.standard_normal((1, 3, 9, 7)).astype(np.float32))
    ga = gates()
    write_case("gates", ga, rng.standard_normal((1, 3, 15, 19)).astype(np.float32))
    ms = midas_small(64, 96, 16, "midas_small_1_16")
    write_case("midas_small_1_16", ms, rng.random((1, 3, 64, 96)).astype(np.float32))
    print("midas_small_1_16.onnx:", len(ms.graph.node), "nodes")
    pr = prelu()
    write_case("prelu", pr, rng.standard_normal((1, 3, 11, 13)).astype(np.float32))
    write_case("reciprocal", *reciprocal())
    write_case("spatial", *spatial())
    two_outputs()
    write_case("wrap", *wrap())
    write_case("wrap", *wrap())

    onnx.save(with_op(model, "Softmax", axis=1), os.path.join(HERE, "bad_softmax.onnx"))
    escape = onnx.ModelProto()
    escape.CopyFrom(model)
    onnx.save(escape, os.path.join(HERE, "bad_escape.onnx"), save_as_external_data=True,
              all_tensors_to_one_file=True, location="tiny_escape.bin", size_threshold=64)
    # Point the external data outside the model's folder, as a hostile file would.
    m = onnx.load(os.path.join(HERE, "bad_escape.onnx"), load_external_data=False)
    for t in m.graph.initializer:
        for e in t.external_data:
            if e.key == "location":
                e.value = "../../../etc/passwd"
    onnx.save(m, os.path.join(HERE, "bad_escape.onnx"))
    os.remove(os.path.join(HERE, "tiny_escape.bin"))


def bench(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    for div, name in [(1, "monodepth2_640x192"), (4, "monodepth2_1_4_640x192"), (16, "monodepth2_1_16_640x192")]:
        md = monodepth2(192, 640, div, name)
        onnx.save(md, os.path.join(out_dir, name + ".onnx"))
        print(name, len(md.graph.node), "nodes")
    for div, name in [(1, "midas_small_256x256"), (8, "midas_small_1_8_256x256")]:
        ms = midas_small(256, 256, div, name)
        onnx.save(ms, os.path.join(out_dir, name + ".onnx"))
        print(name, len(ms.graph.node), "nodes")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--bench"]:
        bench(sys.argv[2])
    elif sys.argv[1:2] == ["--only"]:
        # The cases of their own seed, one at a time: the others' files stay as they are.
        if sys.argv[2] == "two_outputs":
            two_outputs()
        else:
            cases = {"reciprocal": reciprocal, "spatial": spatial, "wrap": wrap}
            write_case(sys.argv[2], *cases[sys.argv[2]]())
    else:
        main()

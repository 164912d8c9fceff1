"""Writes ONNX's own node tests that are in wgdepth's scope, for tests/onnx.rs.

    pip install onnx numpy
    python3 tests/data/onnx/conformance/make.py

From `onnx.backend.test.case.node.collect_testcases` (the cases behind ONNX's backend test
data), every case of an op family wgdepth lowers or is expected to (conv, convtranspose,
activations, batchnorm, pads, resize, pooling, depthtospace, ...) whose first input is a float32
NCHW tensor of batch 1 and which has one output. The other inputs (weights, scales, sizes,
pads) become initializers, as an exporter writes them. Each case is a folder: model.onnx,
input.npy, output.npy (ONNX's expected output). `passing.txt` lists the cases wgdepth must
pass; the rest must fail with an error line.

Then ONNX's `pytorch-converted` cases (PyTorch modules exported by torch.onnx, in the package's
backend/test/data) of those ops with a 4-D float input, written as `pytorch_<Module>`: converted
from their opset 6 to 13 by `onnx.version_converter` (wgdepth reads 11 and later), and cut to
the first image of their batch of 2 (input and expected output alike: the ops are per image);
those whose image exceeds 65536 values are left out to keep the files small.
"""
import os
import shutil

import numpy as np
import onnx
from onnx import numpy_helper, version_converter
from onnx.backend.test.case.node import collect_testcases

HERE = os.path.dirname(os.path.abspath(__file__))
FAMILIES = ("basic_conv", "conv", "convtranspose", "relu", "leakyrelu", "sigmoid", "elu", "tanh", "hardswish",
            "hardsigmoid", "softplus", "prelu", "resize", "batchnorm", "clip", "add", "sub", "mul",
            "div", "concat", "identity", "pad", "constant_pad", "edge_pad", "reflect_pad",
            "wrap_pad", "dequantizelinear", "maxpool_2d", "averagepool_2d", "globalaveragepool",
            "depthtospace", "upsample", "dropout")


def in_scope(case):
    if not any(case.name.startswith("test_" + f) for f in FAMILIES):
        return False
    g = case.model.graph
    t = g.input[0].type.tensor_type
    dims = [d.dim_value for d in t.shape.dim]
    return t.elem_type == onnx.TensorProto.FLOAT and len(dims) == 4 and dims[0] == 1 \
        and len(g.output) == 1 and case.data_sets


def main():
    for d in os.listdir(HERE):
        if os.path.isdir(os.path.join(HERE, d)):
            shutil.rmtree(os.path.join(HERE, d))
    n = 0
    for case in collect_testcases(None):
        if not in_scope(case):
            continue
        inputs, outputs = case.data_sets[0]
        model = onnx.ModelProto()
        model.CopyFrom(case.model)
        g = model.graph
        for vi, value in list(zip(g.input, inputs))[1:]:
            g.initializer.append(numpy_helper.from_array(np.asarray(value), vi.name))
        while len(g.input) > 1:
            g.input.pop()
        d = os.path.join(HERE, case.name[len("test_"):])
        os.makedirs(d)
        onnx.save(model, os.path.join(d, "model.onnx"))
        np.save(os.path.join(d, "input.npy"), np.asarray(inputs[0], dtype=np.float32))
        np.save(os.path.join(d, "output.npy"), np.asarray(outputs[0], dtype=np.float32))
        n += 1
    n += pytorch_converted()
    print(n, "cases, onnx", onnx.__version__)


# PyTorch modules among the pytorch-converted cases whose ops wgdepth lowers or is expected to.
MODULES = ("Conv2d", "ConvTranspose2d", "MaxPool2d", "AvgPool2d", "BatchNorm2d", "ReLU",
           "LeakyReLU", "PReLU_2d", "ELU", "Sigmoid", "Tanh", "Softplus", "ReflectionPad2d",
           "ReplicationPad2d", "ZeroPad2d", "ConstantPad2d", "PixelShuffle")


def pytorch_converted():
    root = os.path.join(os.path.dirname(onnx.__file__), "backend", "test", "data", "pytorch-converted")
    n = 0
    for name in sorted(os.listdir(root)):
        module = name[len("test_"):]
        if not any(module == m or module.startswith(m + "_") for m in MODULES):
            continue
        model = onnx.load(os.path.join(root, name, "model.onnx"))
        data = os.path.join(root, name, "test_data_set_0")
        x = numpy_helper.to_array(onnx.load_tensor(os.path.join(data, "input_0.pb")))
        y = numpy_helper.to_array(onnx.load_tensor(os.path.join(data, "output_0.pb")))
        # (MaxPool2d_stride_padding_dilation's 1000x1000 input would be 4 MB here.)
        if x.ndim != 4 or x.dtype != np.float32 or x[:1].size > 1 << 16:
            continue
        model = version_converter.convert_version(model, 13)
        inits = {t.name for t in model.graph.initializer}
        for vi in list(model.graph.input) + list(model.graph.output):
            if vi.name not in inits:
                vi.type.tensor_type.shape.dim[0].dim_value = 1
        d = os.path.join(HERE, "pytorch_" + module)
        os.makedirs(d)
        onnx.save(model, os.path.join(d, "model.onnx"))
        np.save(os.path.join(d, "input.npy"), np.ascontiguousarray(x[:1]))
        np.save(os.path.join(d, "output.npy"), np.ascontiguousarray(y[:1].astype(np.float32)))
        n += 1
    return n


if __name__ == "__main__":
    main()

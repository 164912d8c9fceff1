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
"""
import os
import shutil

import numpy as np
import onnx
from onnx import numpy_helper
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
    print(n, "cases, onnx", onnx.__version__)


if __name__ == "__main__":
    main()

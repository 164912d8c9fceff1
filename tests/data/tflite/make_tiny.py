"""Writes tiny_conv.tflite: a valid TensorFlow Lite model of no network wgdepth knows (one
3x3 CONV_2D, [1,8,8,3] -> [1,8,8,4], float weights), for the importer's error tests.

    /tmp/venv/bin/python tests/data/tflite/make_tiny.py   # ai-edge-litert, flatbuffers
"""
import os

import flatbuffers
import numpy as np
from ai_edge_litert import schema_py_generated as s

m = s.ModelT()
m.version = 3
m.description = "wgdepth test: one conv"
op_code = s.OperatorCodeT()
op_code.builtinCode = s.BuiltinOperator.CONV_2D
op_code.deprecatedBuiltinCode = s.BuiltinOperator.CONV_2D
op_code.version = 1
m.operatorCodes = [op_code]
rng = np.random.default_rng(0)
empty = s.BufferT()
weights = s.BufferT()
weights.data = list(rng.standard_normal((4, 3, 3, 3)).astype("<f4").tobytes())
bias = s.BufferT()
bias.data = list(np.zeros(4, "<f4").tobytes())
m.buffers = [empty, empty, weights, bias, empty]


def tensor(name, shape, buffer):
    t = s.TensorT()
    t.name, t.shape, t.type, t.buffer = name, shape, s.TensorType.FLOAT32, buffer
    return t


g = s.SubGraphT()
g.tensors = [
    tensor("input", [1, 8, 8, 3], 1),
    tensor("conv/weights", [4, 3, 3, 3], 2),
    tensor("conv/bias", [4], 3),
    tensor("output", [1, 8, 8, 4], 4),
]
g.inputs, g.outputs = [0], [3]
op = s.OperatorT()
op.opcodeIndex, op.inputs, op.outputs = 0, [0, 1, 2], [3]
op.builtinOptionsType = s.BuiltinOptions.Conv2DOptions
opts = s.Conv2DOptionsT()
opts.padding, opts.strideW, opts.strideH = s.Padding.SAME, 1, 1
op.builtinOptions = opts
g.operators = [op]
m.subgraphs = [g]
b = flatbuffers.Builder(1024)
b.Finish(m.Pack(b), file_identifier=b"TFL3")
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tiny_conv.tflite")
with open(out, "wb") as f:
    f.write(b.Output())
print(out, len(b.Output()), "bytes")

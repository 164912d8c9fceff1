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


def quantized(name, shape, data, dtype, scales, zeros, dim):
    t = tensor(name, shape, len(m2.buffers))
    t.type = dtype
    q = s.QuantizationParametersT()
    q.scale, q.zeroPoint, q.quantizedDimension = scales, zeros, dim
    t.quantization = q
    buf = s.BufferT()
    buf.data = list(data)
    m2.buffers.append(buf)
    return t


# tiny_dtypes.tflite: no ops, one constant of each stored form the importer dequantizes.
m2 = s.ModelT()
m2.version = 3
m2.operatorCodes = []
m2.buffers = [s.BufferT()]
g2 = s.SubGraphT()
f16 = tensor("f16", [2, 2], 1)
f16.type = s.TensorType.FLOAT16
b16 = s.BufferT()
b16.data = list(np.array([1.0, -2.5, 0.1, 65504.0], "<f2").tobytes())
m2.buffers.append(b16)
g2.tensors = [
    f16,
    # int8 per channel along dimension 1 (3 channels): scales 0.5, 0.25, 2; zero points 0, 1, -3.
    quantized("int8_per_channel", [2, 3], np.array([[1, 2, 3], [-4, -5, 127]], "i1").tobytes(),
              s.TensorType.INT8, [0.5, 0.25, 2.0], [0, 1, -3], 1),
    # int32 bias, per tensor, a value past 2^24.
    quantized("int32_bias", [2], np.array([16777217, -7], "<i4").tobytes(),
              s.TensorType.INT32, [0.125], [0], 0),
    # int32 without quantization: plain integers (a shape constant).
    tensor("shape", [4], 0),
]
shape_buf = s.BufferT()
shape_buf.data = list(np.array([1, 8, 8, 3], "<i4").tobytes())
m2.buffers.append(shape_buf)
g2.tensors[3].type = s.TensorType.INT32
g2.tensors[3].buffer = len(m2.buffers) - 1
g2.inputs, g2.outputs, g2.operators = [], [], []
m2.subgraphs = [g2]
b = flatbuffers.Builder(1024)
b.Finish(m2.Pack(b), file_identifier=b"TFL3")
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tiny_dtypes.tflite")
with open(out, "wb") as f:
    f.write(b.Output())
print(out, len(b.Output()), "bytes")

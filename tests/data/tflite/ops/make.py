"""Small TF-made TFLite graphs of the ops `tflite::to_onnx` rewrites, with LiteRT's outputs.

    pip install tensorflow-cpu ai-edge-litert numpy
    python3 tests/data/tflite/ops/make.py

Each graph is a `tf.function` of one NHWC float input at an odd size (1x23x31x5 unless said),
seeded constants, converted by TensorFlow's TFLiteConverter (float, no optimisations) and run
by LiteRT on a seeded input: `NAME.tflite`, `NAME_input.npy`, `NAME_output.npy` (both NHWC).
The script checks that the converter wrote the ops the graph is for (a converter that fused or
split them differently would test something else) and prints each graph's op list.

- `pools`: a 2x2 stride-2 VALID average pool (23x31 -> 11x15, the odd row and column
  dropped), a 3x3 stride-2 SAME max pool (11x15 -> 6x8, its pad on the bottom and right), a 3x3
  stride-1 SAME average pool (the padding left out of each edge's count), each after a conv.
- `pads`: PAD (zeros, uneven), PADV2 (value 0.5), MIRROR_PAD (REFLECT), each read by a conv.
- `acts`: ELU, HARD_SWISH, PRELU with an alpha per channel ([1, 1, C]) and one shared alpha.
- `gate`: a squeeze-and-excitation gate: MEAN over height and width (keep_dims), 1x1 convs,
  a LOGISTIC, the MUL broadcasting one pixel, then a SUB of two computed tensors with its
  fused RELU.
- `d2s`: DEPTH_TO_SPACE (block 2, 20 -> 5 channels) between convs, then a 1-channel conv.
- `depth`: a depth network in miniature, RGB at 96x64 to one sigmoid channel (a stride-2 conv,
  a max pool, a bilinear x4 back to the input's size): a `.tflite` none of the built-in
  networks is, which `run --weights` runs as a graph.
"""
import os

import numpy as np
import tensorflow as tf
from ai_edge_litert.interpreter import Interpreter

HERE = os.path.dirname(os.path.abspath(__file__))
SHAPE = (1, 23, 31, 5)


def conv(rng, x, cout, k=3):
    cin = x.shape[-1]
    w = tf.constant((rng.uniform(-1, 1, (k, k, cin, cout)) / np.sqrt(k * k * cin)).astype(np.float32))
    b = tf.constant(rng.uniform(-0.1, 0.1, cout).astype(np.float32))
    return tf.nn.conv2d(x, w, 1, "SAME") + b


def pools(rng, x):
    x = tf.nn.avg_pool2d(conv(rng, x, 7), 2, 2, "VALID")
    x = tf.nn.max_pool2d(conv(rng, x, 6), 3, 2, "SAME")
    return tf.nn.avg_pool2d(conv(rng, x, 3), 3, 1, "SAME")


def pads(rng, x):
    x = tf.pad(x, [[0, 0], [1, 2], [0, 3], [0, 0]])
    x = tf.pad(conv(rng, x, 6), [[0, 0], [2, 0], [1, 1], [0, 0]], constant_values=0.5)
    x = tf.pad(conv(rng, x, 7), [[0, 0], [2, 1], [1, 2], [0, 0]], mode="REFLECT")
    return conv(rng, x, 3)


def acts(rng, x):
    x = tf.nn.elu(conv(rng, x, 7) * 2.0)
    x = conv(rng, x, 6) * 3.0
    x = x * tf.nn.relu6(x + 3.0) / 6.0  # the converter's HARD_SWISH pattern
    x = conv(rng, x, 6)
    alpha = tf.constant(rng.uniform(0.05, 0.5, (1, 1, 6)).astype(np.float32))
    # relu(x) + relu(-x) * (-alpha): the pattern the converter fuses into PRELU.
    x = tf.nn.relu(x) + tf.nn.relu(-x) * -alpha
    x = conv(rng, x, 4)
    x = tf.nn.relu(x) + tf.nn.relu(-x) * tf.constant([[[-0.2]]])  # one alpha
    return conv(rng, x, 3)


def gate(rng, x):
    y = conv(rng, x, 8)
    s = tf.reduce_mean(y, axis=[1, 2], keepdims=True)
    s = tf.nn.relu(conv(rng, s, 3, k=1))
    s = tf.sigmoid(conv(rng, s, 8, k=1))
    z = y * s
    return tf.nn.relu(conv(rng, z, 5) - conv(rng, y, 5))


def d2s(rng, x):
    x = tf.nn.depth_to_space(conv(rng, x, 20), 2)
    x = conv(rng, x, 6)
    return conv(rng, x, 1)


def depth(rng, x):
    y = tf.nn.relu(conv(rng, x, 8))
    y = tf.nn.max_pool2d(tf.nn.relu(tf.nn.conv2d(y, tf.constant(
        rng.uniform(-0.3, 0.3, (3, 3, 8, 12)).astype(np.float32)), 2, "SAME")), 2, 2, "SAME")
    y = tf.image.resize(y, [x.shape[1], x.shape[2]], method="bilinear")
    return tf.sigmoid(conv(rng, y, 1))


GRAPHS = {
    "pools": (pools, {"MAX_POOL_2D", "AVERAGE_POOL_2D"}, SHAPE),
    "pads": (pads, {"PAD", "PADV2", "MIRROR_PAD"}, SHAPE),
    "acts": (acts, {"ELU", "HARD_SWISH", "PRELU"}, SHAPE),
    "gate": (gate, {"MEAN", "LOGISTIC", "MUL", "SUB"}, SHAPE),
    "d2s": (d2s, {"DEPTH_TO_SPACE"}, SHAPE),
    "depth": (depth, {"RESIZE_BILINEAR", "LOGISTIC"}, (1, 64, 96, 3)),
}


def main():
    for i, (name, (build, wanted, shape)) in enumerate(GRAPHS.items()):
        rng = np.random.default_rng(100 + i)
        fn = tf.function(lambda x, build=build, rng=rng: build(rng, x))
        concrete = fn.get_concrete_function(tf.TensorSpec(shape, tf.float32))
        model = tf.lite.TFLiteConverter.from_concrete_functions([concrete], fn).convert()
        interp = Interpreter(model_content=model)
        ops = [o["op_name"] for o in interp._get_ops_details()]
        missing = wanted - set(ops)
        assert not missing, f"{name}: the converter wrote {ops}, not {sorted(missing)}"
        interp.allocate_tensors()
        x = np.random.default_rng(200 + i).uniform(-2, 2, shape).astype(np.float32)
        interp.set_tensor(interp.get_input_details()[0]["index"], x)
        interp.invoke()
        y = interp.get_tensor(interp.get_output_details()[0]["index"])
        with open(os.path.join(HERE, f"{name}.tflite"), "wb") as f:
            f.write(model)
        np.save(os.path.join(HERE, f"{name}_input.npy"), x)
        np.save(os.path.join(HERE, f"{name}_output.npy"), y)
        print(f"{name}: {ops} -> {y.shape}, [{y.min():.3g}, {y.max():.3g}]")


if __name__ == "__main__":
    main()

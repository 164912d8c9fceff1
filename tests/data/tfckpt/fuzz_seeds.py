"""Small TensorFlow checkpoints for the `tf_checkpoint` fuzz target and the reader's dtype test.

    pip install tensorflow-cpu numpy
    python3 tests/data/tfckpt/fuzz_seeds.py

Each seed is one checkpoint written by `tf.compat.v1.train.Saver` as one input of the fuzz
target: the `.index` file's length (u32, little-endian), the `.index`, then the single data
shard. `kinds.bin` holds one variable of each kind the reader meets: `w` (float32 2x3, 0..5),
`half` (float16, 0..3), `double` (float64 scalar 2.5), `step` (int64 scalar 7), `name`
(a string), and enough long-named variables (`pad/...`) that the index spans several data
blocks. tests/tf_checkpoint.rs reads it and checks every value.
"""
import os
import struct
import tempfile

import numpy as np

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
import tensorflow as tf  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "..", "..", "fuzz", "corpus", "tf_checkpoint")


def seed(name, values):
    tf.compat.v1.disable_eager_execution()
    with tf.Graph().as_default():
        vs = [tf.compat.v1.Variable(v, name=k) for k, v in values.items()]
        saver = tf.compat.v1.train.Saver(vs)
        with tf.compat.v1.Session() as sess, tempfile.TemporaryDirectory() as d:
            sess.run(tf.compat.v1.global_variables_initializer())
            prefix = os.path.join(d, "ckpt")
            saver.save(sess, prefix, write_meta_graph=False, write_state=False)
            index = open(prefix + ".index", "rb").read()
            data = open(prefix + ".data-00000-of-00001", "rb").read()
    with open(os.path.join(OUT, name + ".bin"), "wb") as f:
        f.write(struct.pack("<I", len(index)) + index + data)
    print(f"{name}.bin: index {len(index)} bytes, data {len(data)} bytes")


def main():
    kinds = {
        "w": np.arange(6, dtype=np.float32).reshape(2, 3),
        "half": np.arange(4, dtype=np.float16),
        "double": np.float64(2.5),
        "step": np.int64(7),
        "name": np.array(b"dsnet"),
    }
    for i in range(200):
        kinds[f"pad/{'x' * 40}/{i:03d}"] = np.float32(i)
    seed("kinds", kinds)
    seed("one", {"MultiViewNetwork/monocular_depthnet/L5/x": np.ones((2, 2), np.float32)})


if __name__ == "__main__":
    main()

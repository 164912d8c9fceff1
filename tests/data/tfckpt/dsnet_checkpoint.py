"""A DSNet (Omega-Net's depth network) checkpoint with synthetic weights, written by TensorFlow
as its authors' training wrote theirs (`tf.train.Saver`, the tensor-bundle format).

    pip install tensorflow-cpu numpy
    python3 tests/data/tfckpt/dsnet_checkpoint.py

The variables are named and shaped as in the authors' `networks/network_components.py` and
`networks/ops.py` (github.com/CVLAB-Unibo/omeganet, Apache-2.0), written anew here: under
`MultiViewNetwork/`, the image pyramid `feature_extractor/img_pyramid/conv{1..5}{a,b}` (3x3,
16..256 channels, the `a` convs stride 2) and `monocular_depthnet/L{5..1}/` with
`estimator/build_estimator/disp-{3..6}`, `disparity/disparity_estimator/conv{1,2,3}` and its
`disparity` conv (sigmoid, x10, +0.01), and `upsampler/bilinear_upsampling_by_convolution`
(nearest x2, 3x3). Every conv is `tf.contrib.layers.conv2d` behind a reflection pad:
`Conv/weights` (HWIO), then slim's batch norm without a scale (`Conv/BatchNorm/{beta,
moving_mean, moving_variance}`, epsilon 0.001) and ReLU, or `Conv/biases` where it has no
norm. The semantic head of L1 (19 classes), a pose-network variable and `global_step` are in
the file too, as in the authors' checkpoint, for the reader to pass over.

Committed: `omeganet.index` as TensorFlow wrote it; `omeganet.data.skel`, the data file with
the weight fills cut out; `omeganet.data.json`, its length, SHA-256 and per hole its offset,
tensor, count, S and O (for the tensors of 16 or more elements; element i is
`O + S * (2u - 1)`, tests/data/fill.py). Batch-norm statistics are measured on the test input at
640x384, as training leaves them, and stay in the skeleton. tests/tf_checkpoint.rs (and the
page test, web/test/page.mjs) rebuild the data file, check its SHA-256 and run it.

`dsnet_{W}x{H}.npy` is the network's output (the finest disparity over its mean, resized to
the input with TF's legacy bilinear rule) for the input `fill("input", H * W * 3, 0.5, 0.5)`
in NHWC, computed in float64 (stored as f32); the script prints how far TensorFlow's own
float32 run (fused batch norm, `resize_bilinear`, `resize_nearest_neighbor`) is from it.
"""
import hashlib
import json
import os
import sys

import numpy as np

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
import tensorflow as tf  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
from fill import fill  # noqa: E402 (tests/data/fill.py)

PREFIX = "MultiViewNetwork/"
EPS = 0.001
SIZES = [(640, 384), (1024, 320)]
CALIBRATE = (640, 384)


def layers():
    """(scope, cin, cout, stride, norm) of every conv, in the order the network runs them."""
    out = []
    c = 3
    for k in range(1, 6):
        f = 16 * 2 ** (k - 1)
        out.append((f"feature_extractor/img_pyramid/conv{k}a", c, f, 2, True))
        out.append((f"feature_extractor/img_pyramid/conv{k}b", f, f, 1, True))
        c = f
    for k in range(5, 0, -1):
        f = 16 * 2 ** (k - 1)
        cin = f + (16 if k < 5 else 0)
        base = f"monocular_depthnet/L{k}/"
        for i, cout in zip(range(3, 7), [64, 48, 32, 16]):
            out.append((base + f"estimator/build_estimator/disp-{i}", cin, cout, 1, True))
            cin = cout
        d = base + "disparity/disparity_estimator/"
        out += [(d + "conv1", 16, 64, 1, True), (d + "conv2", 64, 32, 1, True),
                (d + "conv3", 32, 16, 1, True), (d + "disparity", 16, 1, 1, False)]
        if k > 1:
            out.append((base + "upsampler/bilinear_upsampling_by_convolution", 16, 16, 1, True))
    s = "monocular_depthnet/L1/semantic/semantic_estimator/"
    out += [(s + "conv1", 16, 64, 1, True), (s + "conv2", 64, 32, 1, True),
            (s + "conv3", 32, 16, 1, True), (s + "disparity", 16, 19, 1, True)]
    return out


LAYERS = {name: (cin, cout, stride, norm) for name, cin, cout, stride, norm in layers()}


def weights():
    """The filled tensors: name -> (array, S, O)."""
    out = {}
    for name, cin, cout, _, norm in layers():
        key = PREFIX + name + "/Conv/"
        s = float(np.float32(np.sqrt(6.0 / (9 * cin))))
        out[key + "weights"] = (fill(key + "weights", 9 * cin * cout, s, 0.0).reshape(3, 3, cin, cout), s, 0.0)
        tail = "BatchNorm/beta" if norm else "biases"
        out[key + tail] = (fill(key + tail, cout, 0.05, 0.0), 0.05, 0.0)
    return out


class Net:
    """The forward pass in `dt`, on TensorFlow's real ops (float32) or exact ones (float64)."""

    def __init__(self, vals, dt):
        self.vals, self.dt = vals, dt
        self.stats = {}

    def v(self, key):
        return tf.constant(self.vals[PREFIX + key], dtype=self.dt)

    def conv(self, name, x, up=False):
        cin, cout, stride, norm = LAYERS[name]
        if up:
            x = self.nearest2(x)
        x = tf.pad(x, [[0, 0], [1, 1], [1, 1], [0, 0]], "REFLECT")
        y = tf.nn.conv2d(x, self.v(name + "/Conv/weights"), stride, "VALID")
        if not norm:
            return y + self.v(name + "/Conv/biases")
        bn = name + "/Conv/BatchNorm/"
        if PREFIX + bn + "moving_mean" not in self.vals:
            # Calibration: the statistics of this very map, rounded to the f32 they are saved as.
            m, var = tf.nn.moments(y, axes=[0, 1, 2])
            self.vals[PREFIX + bn + "moving_mean"] = np.float32(m.numpy())
            self.vals[PREFIX + bn + "moving_variance"] = np.float32(var.numpy())
        mean, var, beta = self.v(bn + "moving_mean"), self.v(bn + "moving_variance"), self.v(bn + "beta")
        if self.dt == tf.float32:
            y, _, _ = tf.compat.v1.nn.fused_batch_norm(
                y, tf.ones_like(beta), beta, mean, var, epsilon=EPS, is_training=False)
        else:
            y = (y - mean) * tf.math.rsqrt(var + EPS) + beta
        return tf.nn.relu(y)

    def nearest2(self, x):
        if self.dt == tf.float32:
            s = tf.shape(x)
            return tf.compat.v1.image.resize_nearest_neighbor(x, [2 * s[1], 2 * s[2]])
        return tf.repeat(tf.repeat(x, 2, axis=1), 2, axis=2)

    def bilinear2(self, x):
        """TF1's resize_bilinear to twice the size (align_corners and half_pixel_centers off)."""
        if self.dt == tf.float32:
            s = tf.shape(x)
            return tf.compat.v1.image.resize_bilinear(x, [2 * s[1], 2 * s[2]])
        for axis in (1, 2):
            nxt = tf.concat([tf.gather(x, tf.range(1, tf.shape(x)[axis]), axis=axis),
                             tf.gather(x, [tf.shape(x)[axis] - 1], axis=axis)], axis=axis)
            mid = 0.5 * (x + nxt)
            x = tf.reshape(tf.stack([x, mid], axis=axis + 1),
                           tf.concat([tf.shape(x)[:axis], [2 * tf.shape(x)[axis]], tf.shape(x)[axis + 1:]], 0))
        return x

    def forward(self, image):
        x = tf.constant(image, dtype=self.dt)
        pyramid = [x]
        for k in range(1, 6):
            x = self.conv(f"feature_extractor/img_pyramid/conv{k}a", x)
            x = self.conv(f"feature_extractor/img_pyramid/conv{k}b", x)
            pyramid.append(x)
        up, updisp = None, None
        for k in range(5, 0, -1):
            base = f"monocular_depthnet/L{k}/"
            x = pyramid[k] if up is None else tf.concat([pyramid[k], up], -1)
            for i in range(3, 7):
                x = self.conv(base + f"estimator/build_estimator/disp-{i}", x)
            d = base + "disparity/disparity_estimator/"
            y = self.conv(d + "conv3", self.conv(d + "conv2", self.conv(d + "conv1", x)))
            disp = 10.0 * tf.sigmoid(self.conv(d + "disparity", y)) + 0.01
            if updisp is not None:
                disp = disp + updisp
            if k > 1:
                updisp = self.bilinear2(disp)
                up = self.conv(base + "upsampler/bilinear_upsampling_by_convolution", x, up=True)
        if "calibrated" not in self.stats:
            s = "monocular_depthnet/L1/semantic/semantic_estimator/"
            y = x
            for n in ["conv1", "conv2", "conv3", "disparity"]:
                y = self.conv(s + n, y)
            self.stats["calibrated"] = True
        disp = disp / tf.reduce_mean(disp, axis=[1, 2, 3], keepdims=True)
        return self.bilinear2(disp).numpy()


def image(w, h):
    return fill("input", h * w * 3, 0.5, 0.5).reshape(1, h, w, 3)


def main():
    filled = weights()
    vals = {k: v[0] for k, v in filled.items()}
    Net(vals, tf.float64).forward(image(*CALIBRATE))
    for w, h in SIZES:
        exact = Net(vals, tf.float64).forward(image(w, h))
        tf32 = Net(vals, tf.float32).forward(image(w, h))
        print(f"{w}x{h}: output {exact.min():.4f}..{exact.max():.4f}, TensorFlow float32 off the "
              f"float64 result by at most {np.abs(tf32 - exact).max():.3g}")
        np.save(os.path.join(HERE, f"dsnet_{w}x{h}.npy"), exact.astype(np.float32))

    tf.compat.v1.disable_eager_execution()
    graph = tf.Graph()
    with graph.as_default():
        variables = [tf.compat.v1.Variable(v, name=k) for k, v in sorted(vals.items())]
        variables.append(tf.compat.v1.Variable(np.zeros((3, 3, 9, 128), np.float32),
                                               name=PREFIX + "pose_net/conv1_a/Conv/weights"))
        variables.append(tf.compat.v1.Variable(np.int64(0), name="global_step"))
        saver = tf.compat.v1.train.Saver(variables)
        with tf.compat.v1.Session() as sess:
            sess.run(tf.compat.v1.global_variables_initializer())
            prefix = os.path.join(HERE, "omeganet")
            saver.save(sess, prefix, write_meta_graph=False, write_state=False)

    data_path = prefix + ".data-00000-of-00001"
    with open(data_path, "rb") as f:
        data = f.read()
    holes = []
    for name, (arr, s, o) in filled.items():
        if arr.size < 16:
            continue  # too short to find by its bytes: it stays in the skeleton
        raw = np.ascontiguousarray(arr, dtype="<f4").tobytes()
        at = data.find(raw)
        assert at >= 0 and data.find(raw, at + 1) < 0, name
        holes.append([at, name, arr.size, s, o])
    holes.sort()
    skel = bytearray()
    last = 0
    for at, _, n, _, _ in holes:
        skel += data[last:at]
        last = at + 4 * n
    skel += data[last:]
    with open(prefix + ".data.skel", "wb") as f:
        f.write(skel)
    meta = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "holes": holes}
    with open(prefix + ".data.json", "w") as f:
        json.dump(meta, f, indent=0)
    os.remove(data_path)
    print(f"{data_path}: {len(data)} bytes, {len(holes)} holes, skeleton {len(skel)} bytes; "
          f"index {os.path.getsize(prefix + '.index')} bytes")


if __name__ == "__main__":
    main()

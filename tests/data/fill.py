"""The deterministic fill of wgdepth's synthetic-weight test files (tests/common/mod.rs `fill`):
element i of tensor `name` is `offset + scale * (2u - 1)` in f32, u = (splitmix64(fnv1a64(name)
+ (i + 1) * 0x9E3779B97F4A7C15) >> 40) / 2^24. Used by tests/data/onnx/torch_exports.py and
tests/data/pth/monodepth2_release.py."""
import numpy as np

GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def fnv1a64(name):
    h = 0xCBF29CE484222325
    for b in name.encode():
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return np.uint64(h)


def fill(name, count, scale, offset):
    """The values tests/common/mod.rs computes for a tensor of `count` elements."""
    with np.errstate(over="ignore"):
        z = fnv1a64(name) + (np.arange(count, dtype=np.uint64) + np.uint64(1)) * GOLDEN
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(40)).astype(np.float32) * np.float32(2.0**-24)
    t = np.float32(2) * u - np.float32(1)
    return np.float32(offset) + np.float32(scale) * t

"""Writes pred.npy, gt.npy and expected.json: random prediction and ground truth (with
invalid zeros and values past the cap) and the seven metrics after each alignment, computed
with numpy in float64 as Monodepth's evaluation does, for tests/eval.rs.

    /tmp/venv/bin/python tests/data/eval/make_reference.py
"""
import json
import os

import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(11)
h, w = 48, 64
gt = rng.uniform(0.5, 12.0, (h, w)).astype(np.float32)
gt[rng.random((h, w)) < 0.1] = 0.0
pred = (gt * rng.uniform(0.7, 1.4, (h, w)) + 0.3).astype(np.float32)
pred[0, :5] = 25.0  # past the cap
np.save(os.path.join(here, "pred.npy"), pred)
np.save(os.path.join(here, "gt.npy"), gt)

MIN, MAX = 1e-3, 10.0
g = gt.astype(np.float64)
p = pred.astype(np.float64)
mask = (g > MIN) & (g <= MAX)
g, p = g[mask], p[mask]
out = {"valid_pixels": int(mask.sum())}
for align in ["none", "median", "scale", "scale-shift"]:
    if align == "none":
        s, t = 1.0, 0.0
    elif align == "median":
        s, t = np.median(g) / np.median(p), 0.0
    elif align == "scale":
        s, t = (p * g).sum() / (p * p).sum(), 0.0
    else:
        mp, mg = p.mean(), g.mean()
        s = ((p - mp) * (g - mg)).sum() / ((p - mp) ** 2).sum()
        t = mg - s * mp
    d = np.clip(s * p + t, MIN, MAX)
    ratio = np.maximum(d / g, g / d)
    out[align] = {
        "scale": s,
        "shift": t,
        "abs_rel": np.mean(np.abs(d - g) / g),
        "sq_rel": np.mean((d - g) ** 2 / g),
        "rmse": np.sqrt(np.mean((d - g) ** 2)),
        "rmse_log": np.sqrt(np.mean((np.log(d) - np.log(g)) ** 2)),
        "delta1": np.mean(ratio < 1.25),
        "delta2": np.mean(ratio < 1.25**2),
        "delta3": np.mean(ratio < 1.25**3),
    }
with open(os.path.join(here, "expected.json"), "w") as f:
    json.dump(out, f, indent=1, default=float)
print(json.dumps(out["none"]))

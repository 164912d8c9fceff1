"""MonoDepth2 release folders with synthetic weights, written by PyTorch as its authors' are.

    pip install torch torchvision numpy
    python3 tests/data/pth/monodepth2_release.py

The official releases (github.com/nianticlabs/monodepth2, `mono_640x192.zip` and the other
variants) hold `encoder.pth` (torchvision's ResNet18 under `ResnetEncoder`, plus the `height`,
`width` and `use_stereo` entries its trainer adds) and `depth.pth` (`DepthDecoder`'s fourteen
convs in its `decoder` ModuleList: `decoder.{0..9}.conv.conv` are the ConvBlocks of
`("upconv", i, j)` for i = 4..0, j = 0, 1; `decoder.{10..13}.conv` the disparity convs of
scales 0..3). The modules below follow the authors' `networks/resnet_encoder.py`,
`networks/depth_decoder.py` and `layers.py` (Copyright Niantic, Inc. 2019, the non-commercial
Monodepth2 licence), written anew: no code or weights copied.

Two folders are made, so both of torch.save's formats and both sizes are read:

- `mono_640x192`: the legacy stream format (`_use_new_zipfile_serialization=False`, what
  PyTorch 0.4.1, which trained the released models, wrote), `use_stereo` False.
- `mono+stereo_1024x320`: the zip format of PyTorch 1.6 and later, `use_stereo` True.

(The legacy format keys its storages by their objects' addresses, so its files differ from run
to run in those keys; each committed skeleton and its JSON are of one run.)

The files (57 MB a folder) are not committed. Every float tensor of 16 or more elements but the
batch norms' running statistics (measured on the test input at 640x192, as training leaves
them, so the maps keep unit scale and the sigmoid is not saturated) holds a deterministic fill, element i being `O + S * (2u - 1)` in f32 with u = (splitmix64(fnv1a64(name)
+ (i + 1) * 0x9E3779B97F4A7C15) >> 40) / 2^24 (tests/data/fill.py).
What is committed is each file with those bytes cut out (`NAME.pth.skel`) and where they were
(`NAME.pth.json`: the file's length and SHA-256, and per hole its offset, tensor, count, S and
O); tests/pth.rs puts the fills back, checks the SHA-256 (so it reads the very bytes PyTorch
wrote) and runs the folder. `*_disp.npy` is PyTorch's scale-0 disparity (the sigmoid) for the
input `fill("input", 3 * H * W, 0.5, 0.5)` in NCHW, computed in float64 (stored as f32): the
exact result, which PyTorch's own float32 run misses by up to 7.8e-6 (640x192) and 8.7e-6
(1024x320), the floor any f32 engine is measured against.
"""
import hashlib
import json
import os
import sys
from collections import OrderedDict

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
from fill import fill  # noqa: E402 (tests/data/fill.py)
FILLED = 16


def scale_offset(name, shape):
    """He's uniform bound for a conv weight, batch-norm scales near 1, 0.05 for the rest."""
    if len(shape) == 4:
        return float(np.float32(np.sqrt(6.0 / (shape[1] * shape[2] * shape[3])))), 0.0
    if (".bn" in name or "downsample.1" in name) and name.endswith("weight"):
        return 0.25, 1.0
    return 0.05, 0.0


class ResnetEncoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = torchvision.models.resnet18(weights=None)

    def forward(self, image):
        e = self.encoder
        x = (image - 0.45) / 0.225
        f = [e.relu(e.bn1(e.conv1(x)))]
        f.append(e.layer1(e.maxpool(f[-1])))
        for layer in (e.layer2, e.layer3, e.layer4):
            f.append(layer(f[-1]))
        return f


class Conv3x3(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(int(cin), int(cout), 3)

    def forward(self, x):
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = Conv3x3(cin, cout)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x):
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    def __init__(self, enc=(64, 64, 128, 256, 512), scales=range(4)):
        super().__init__()
        dec = (16, 32, 64, 128, 256)
        self.convs = OrderedDict()
        for i in range(4, -1, -1):
            self.convs[("upconv", i, 0)] = ConvBlock(enc[-1] if i == 4 else dec[i + 1], dec[i])
            self.convs[("upconv", i, 1)] = ConvBlock(dec[i] + (enc[i - 1] if i > 0 else 0), dec[i])
        for s in scales:
            self.convs[("dispconv", s)] = Conv3x3(dec[s], 1)
        self.decoder = nn.ModuleList(list(self.convs.values()))

    def forward(self, features):
        x = features[-1]
        for i in range(4, -1, -1):
            x = [F.interpolate(self.convs[("upconv", i, 0)](x), scale_factor=2, mode="nearest")]
            if i > 0:
                x.append(features[i - 1])
            x = self.convs[("upconv", i, 1)](torch.cat(x, 1))
        return torch.sigmoid(self.convs[("dispconv", 0)](x))


def filled(module):
    """`module`'s state dict with its fills, and the names filled. The batch norms' running
    statistics are not a fill: they are measured on the test input, as training would leave
    them, so the maps stay near unit scale and the sigmoid is not saturated."""
    sd, names = module.state_dict(), set()
    for name, t in sd.items():
        if t.is_floating_point() and t.numel() >= FILLED and "running_" not in name:
            s, o = scale_offset(name, tuple(t.shape))
            t.copy_(torch.from_numpy(fill(name, t.numel(), s, o).reshape(t.shape)))
            names.add(name)
    return sd, names


def calibrate(enc, x):
    bns = [m for m in enc.modules() if isinstance(m, nn.BatchNorm2d)]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None
    enc.train()
    with torch.no_grad():
        enc(x)
    enc.eval()


def save(state, names, path, legacy):
    torch.save(state, path, _use_new_zipfile_serialization=not legacy)
    data = open(path, "rb").read()
    holes = []
    for name, t in state.items():
        if name not in names:
            continue
        raw = t.contiguous().numpy().tobytes()
        at = data.find(raw)
        assert at >= 0 and data.find(raw, at + 1) < 0, f"{name}: not found once in {path}"
        s, o = scale_offset(name, tuple(t.shape))
        holes.append([at, name, t.numel(), s, o])
    holes.sort()
    skel, pos = bytearray(), 0
    for at, name, n, _, _ in holes:
        assert at >= pos, f"{name}: overlaps"
        skel += data[pos:at]
        pos = at + 4 * n
    skel += data[pos:]
    with open(path + ".skel", "wb") as f:
        f.write(skel)
    meta = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "holes": holes}
    with open(path + ".json", "w") as f:
        json.dump(meta, f, indent=0)
        f.write("\n")
    os.remove(path)
    print(f"{path}: {len(data)} bytes, {len(holes)} holes, skeleton {len(skel)} bytes")


def main():
    torch.manual_seed(0)
    enc, dec = ResnetEncoder().eval(), DepthDecoder().eval()
    (enc_sd, enc_names), (dec_sd, dec_names) = filled(enc), filled(dec)
    h, w = 192, 640
    calibrate(enc, torch.from_numpy(fill("input", 3 * h * w, 0.5, 0.5).reshape(1, 3, h, w)))
    for folder, (w, h), legacy, stereo in (
        ("mono_640x192", (640, 192), True, False),
        ("mono+stereo_1024x320", (1024, 320), False, True),
    ):
        out = os.path.join(HERE, folder)
        os.makedirs(out, exist_ok=True)
        to_save = OrderedDict(enc_sd)
        to_save._metadata = enc_sd._metadata
        to_save["height"], to_save["width"], to_save["use_stereo"] = h, w, stereo
        save(to_save, enc_names, os.path.join(out, "encoder.pth"), legacy)
        save(dec_sd, dec_names, os.path.join(out, "depth.pth"), legacy)
        x = torch.from_numpy(fill("input", 3 * h * w, 0.5, 0.5).reshape(1, 3, h, w))
        with torch.no_grad():
            d32 = dec(enc(x)).numpy()
            d64 = dec.double()(enc.double()(x.double())).numpy()
            enc.float(), dec.float()
        np.save(os.path.join(HERE, f"{folder}_disp.npy"), d64.astype(np.float32))
        print(
            f"{folder}: disp {d64.shape} in [{d64.min():.4g}, {d64.max():.4g}], std "
            f"{d64.std():.4g}; PyTorch in f32 is within {np.abs(d32 - d64).max():.3g} of it"
        )


if __name__ == "__main__":
    main()

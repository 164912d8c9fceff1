"""Real `torch.onnx` exports of MonoDepth2 and MiDaS small, with onnxruntime's references.

    pip install torch torchvision timm onnx onnxruntime onnxscript numpy
    python3 tests/data/onnx/torch_exports.py

The networks are built in PyTorch from their published code, full width: MonoDepth2 is
torchvision's ResNet18 under MonoDepth2's `ResnetEncoder` (its (x - 0.45) / 0.225 input
normalisation) and its `DepthDecoder` (reflection-padded 3x3 convs, ELU, nearest x2, skip
concats, the sigmoid disparity at scale 0 only: a graph has one output here); MiDaS small is
timm's `tf_efficientnet_lite3` (`exportable=True`, so its TF SAME pads are computed from the
input's shape at run time) cut into MiDaS's four encoder stages, and `MidasNet_small`'s scratch
(expand=True, 64 features): residual conv units, align-corners bilinear x2 fusion, the head's
half-pixel x2 and the output squeeze. Each is exported twice, by the TorchScript exporter
(`dynamo=False`: the Shape/Gather/Ceil/Cast/ConstantOfShape/Slice pad arithmetic and
BatchNormalization folded into the convs) and by the dynamo exporter (static pads, opset 18).

The module structure follows the authors' code, written anew here (no code or weights copied):
MonoDepth2's `networks/resnet_encoder.py` and `depth_decoder.py` (github.com/nianticlabs/
monodepth2, Copyright Niantic, Inc. 2019, its non-commercial Monodepth2 licence) and MiDaS's
`midas/midas_net_custom.py` and `blocks.py` (github.com/isl-org/MiDaS, MIT License).

The weights (57 and 66 MB) are not committed: every float initializer of 16 or more elements
is replaced by a deterministic fill its `doc_string` describes, `wgdepth-fill scale=S
offset=O`: element i is `O + S * (2u - 1)` in f32, u = (splitmix64(fnv1a64(name) + (i + 1) *
0x9E3779B97F4A7C15) >> 40) / 2^24. The graph-only files (`*_graph.onnx`, external data
pointing at a file that does not exist) are committed; tests/onnx.rs fills them the same way
and compares with `*_output.npy`, onnxruntime's output for `*_input.npy` on the filled graph.
Scales are He's for each conv (fan-in from the weight's shape) and 0.05 for biases, so the
maps neither vanish nor saturate the sigmoid.

    python3 tests/data/onnx/torch_exports.py --bench DIR

writes the four filled graphs at 640x192 (MonoDepth2) and 256x256 (MiDaS small) with their
weights inline into DIR, for docs/performance.md; nothing there is committed.
"""
import os
import sys
import warnings

import numpy as np
import onnx
import onnxruntime as ort
import timm
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
from fill import fill  # noqa: E402 (tests/data/fill.py)
FILLED = 16  # float initializers of at least this many elements are filled


# --- MonoDepth2 (github.com/nianticlabs/monodepth2, networks/*.py) ---------------------------


class ResnetEncoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = torchvision.models.resnet18(weights=None)

    def forward(self, input_image):
        e = self.encoder
        x = (input_image - 0.45) / 0.225
        f = [e.relu(e.bn1(e.conv1(x)))]
        f.append(e.layer1(e.maxpool(f[-1])))
        f.append(e.layer2(f[-1]))
        f.append(e.layer3(f[-1]))
        f.append(e.layer4(f[-1]))
        return f


class Conv3x3(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(cin, cout, 3)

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
    def __init__(self, enc=(64, 64, 128, 256, 512)):
        super().__init__()
        self.enc, self.dec = enc, (16, 32, 64, 128, 256)
        self.up0 = nn.ModuleList()
        self.up1 = nn.ModuleList()
        for i in range(4, -1, -1):
            cin = enc[-1] if i == 4 else self.dec[i + 1]
            self.up0.append(ConvBlock(cin, self.dec[i]))
            cin = self.dec[i] + (enc[i - 1] if i > 0 else 0)
            self.up1.append(ConvBlock(cin, self.dec[i]))
        self.dispconv = Conv3x3(self.dec[0], 1)

    def forward(self, features):
        x = features[-1]
        for j, i in enumerate(range(4, -1, -1)):
            x = self.up0[j](x)
            x = [F.interpolate(x, scale_factor=2, mode="nearest")]
            if i > 0:
                x += [features[i - 1]]
            x = self.up1[j](torch.cat(x, 1))
        return torch.sigmoid(self.dispconv(x))


class MonoDepth2(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder, self.decoder = ResnetEncoder(), DepthDecoder()

    def forward(self, x):
        return self.decoder(self.encoder(x))


# --- MiDaS small (github.com/isl-org/MiDaS, midas/midas_net_custom.py, blocks.py) -----------


class ResidualConvUnit(nn.Module):
    def __init__(self, ch):
        super().__init__()
        self.conv1 = nn.Conv2d(ch, ch, 3, padding=1)
        self.conv2 = nn.Conv2d(ch, ch, 3, padding=1)
        self.activation = nn.ReLU(False)

    def forward(self, x):
        out = self.conv2(self.activation(self.conv1(self.activation(x))))
        return out + x


class FeatureFusionBlock(nn.Module):
    def __init__(self, ch):
        super().__init__()
        self.resConfUnit1 = ResidualConvUnit(ch)
        self.resConfUnit2 = ResidualConvUnit(ch)
        self.out_conv = nn.Conv2d(ch, ch // 2, 1)

    def forward(self, *xs):
        output = xs[0]
        if len(xs) == 2:
            output = output + self.resConfUnit1(xs[1])
        output = self.resConfUnit2(output)
        output = F.interpolate(output, scale_factor=2, mode="bilinear", align_corners=True)
        return self.out_conv(output)


class MidasSmall(nn.Module):
    def __init__(self, features=64):
        super().__init__()
        eff = timm.create_model("tf_efficientnet_lite3", pretrained=False, exportable=True)
        self.layer1 = nn.Sequential(eff.conv_stem, eff.bn1, *eff.blocks[0:2])
        self.layer2 = nn.Sequential(*eff.blocks[2:3])
        self.layer3 = nn.Sequential(*eff.blocks[3:5])
        self.layer4 = nn.Sequential(*eff.blocks[5:9])
        f = [features, features * 2, features * 4, features * 8]
        self.rn = nn.ModuleList(
            nn.Conv2d(cin, cout, 3, padding=1, bias=False)
            for cin, cout in zip((32, 48, 136, 384), f)
        )
        self.refinenet = nn.ModuleList(FeatureFusionBlock(c) for c in f)
        self.output_conv = nn.Sequential(
            nn.Conv2d(features // 2, features // 4, 3, padding=1),
            nn.Upsample(scale_factor=2, mode="bilinear"),
            nn.Conv2d(features // 4, 32, 3, padding=1),
            nn.ReLU(True),
            nn.Conv2d(32, 1, 1),
            nn.ReLU(True),
        )

    def forward(self, x):
        l1 = self.layer1(x)
        l2 = self.layer2(l1)
        l3 = self.layer3(l2)
        l4 = self.layer4(l3)
        r = [rn(l) for rn, l in zip(self.rn, (l1, l2, l3, l4))]
        path = self.refinenet[3](r[3])
        path = self.refinenet[2](path, r[2])
        path = self.refinenet[1](path, r[1])
        path = self.refinenet[0](path, r[0])
        return torch.squeeze(self.output_conv(path), dim=1)


# --- the deterministic fill -----------------------------------------------------------------


def fill_scale(dims):
    """He's uniform bound for a conv weight (fan-in from its shape), 0.05 for a bias."""
    if len(dims) == 4:
        return float(np.float32(np.sqrt(6.0 / (dims[1] * dims[2] * dims[3]))))
    return 0.05


def filled(model):
    """`model` with every float initializer of FILLED+ elements replaced by its fill, the fill
    recorded in its doc_string."""
    for t in model.graph.initializer:
        dims = list(t.dims)
        if t.data_type != onnx.TensorProto.FLOAT or int(np.prod(dims)) < FILLED:
            continue
        scale = fill_scale(dims)
        values = fill(t.name, int(np.prod(dims)), scale, 0.0).reshape(dims)
        t.CopyFrom(onnx.numpy_helper.from_array(values, t.name))
        t.doc_string = f"wgdepth-fill scale={scale!r} offset=0.0"
    return model


def graph_only(model, name):
    """`model` with its filled initializers' data moved out: external data that names
    `NAME.weights` (never written), and without the exporter's per-node metadata (source
    locations), so the file stays small."""
    for node in model.graph.node:
        del node.metadata_props[:]
    for v in model.graph.value_info:
        del v.metadata_props[:]
    offset = 0
    for t in model.graph.initializer:
        if not t.doc_string.startswith("wgdepth-fill"):
            continue
        length = len(t.raw_data)
        t.ClearField("raw_data")
        t.data_location = onnx.TensorProto.EXTERNAL
        del t.external_data[:]
        for k, v in (("location", f"{name}.weights"), ("offset", str(offset)), ("length", str(length))):
            e = t.external_data.add()
            e.key, e.value = k, v
        offset += length
    return model


# --- export ---------------------------------------------------------------------------------


def export(net, h, w, dynamo, path):
    x = torch.zeros(1, 3, h, w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kwargs = {"opset_version": 18} if dynamo else {"opset_version": 17}
        torch.onnx.export(
            net, (x,), path, dynamo=dynamo, input_names=["image"], output_names=["depth"],
            external_data=False, **kwargs,
        )
    return onnx.load(path)


NETS = {"monodepth2": MonoDepth2, "midas_small": MidasSmall}


def main():
    torch.manual_seed(0)
    rng = np.random.default_rng(26)
    h, w = 64, 96
    x = rng.uniform(0, 1, (1, 3, h, w)).astype(np.float32)
    tmp = os.path.join(HERE, "_export.onnx")
    for net_name, net in NETS.items():
        net = net().eval()
        for exporter, dynamo in (("torchscript", False), ("dynamo", True)):
            name = f"{net_name}_{exporter}"
            model = filled(export(net, h, w, dynamo, tmp))
            sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
            (y,) = sess.run(None, {"image": x})
            onnx.save(graph_only(model, name), os.path.join(HERE, f"{name}_graph.onnx"))
            np.save(os.path.join(HERE, f"{name}_input.npy"), x)
            np.save(os.path.join(HERE, f"{name}_output.npy"), y)
            print(f"{name}: {y.shape} in [{y.min():.4g}, {y.max():.4g}], std {y.std():.4g}")
    os.remove(tmp)


def bench(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    for net_name, (h, w) in (("monodepth2", (192, 640)), ("midas_small", (256, 256))):
        net = NETS[net_name]().eval()
        for exporter, dynamo in (("torchscript", False), ("dynamo", True)):
            path = os.path.join(out_dir, f"{net_name}_{exporter}_{w}x{h}.onnx")
            onnx.save(filled(export(net, h, w, dynamo, path)), path)
            print("wrote", path)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--bench"]:
        bench(sys.argv[2])
    else:
        main()

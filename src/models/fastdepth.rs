//! FastDepth (MobileNetSkipAdd, depthwise NNConv5 decoder) as `docs/networks.md` gives it.
//! PyTorch weights (OIHW) are transposed to the engine's HWIO/`[cin][cout]` layouts and every
//! batch norm is folded into the conv before it, once, at load. Channel counts come from the
//! weight shapes, so the authors' pruned release loads unchanged.

use std::collections::HashMap;

use super::{Arch, Head, Larger, ModelConfig, ModelDef};
use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::import::tflite::layers::{self, ConvSpec, Layers, Pad};
use crate::import::tflite::{self, Fused, Walk};
use crate::ops::{Activation, Depthwise, Padding, ResizeMode};
use crate::rng::Rng;
use crate::synth::uniform_bound;
use crate::tensor::Size;
use crate::weights::{Dim, TensorMap, VarStore, Vars};

/// The network's registration.
pub const ARCH: Arch = Arch::new(&MODEL);

const MODEL: ModelDef = ModelDef {
    name: "fastdepth",
    default_size: Size::new(224, 224),
    size_multiple: 32,
    default_head: Head::Relu,
    has_upsample: true,
    output_meaning: "depth in metres",
    metric: true,
    larger: Larger::Farther,
    trained_weights: Some("weights/fastdepth_quant.tflite"),
    synthetic_weights: Some("weights/fastdepth_synthetic.safetensors"),
    signature_tensor: "conv0.0.weight",
    scope_separator: '.',
    build,
    synth_tensor,
    synth_metadata: &[("upsample", "nearest")],
    from_tflite: Some(from_tflite),
};

/// Batch-norm epsilon of the reference model.
pub const BN_EPS: f32 = 1e-5;

/// Encoder strides of `conv1`..`conv13`.
pub const STRIDES: [usize; 13] = [1, 2, 1, 2, 1, 2, 1, 1, 1, 1, 1, 2, 1];

/// Folds eval-mode batch norm into a bias-free conv whose weights have output channel
/// `co = i % cout` for flat index `i` (true of HWIO and `[..][cout]` layouts).
/// Returns the folded weights and the new bias.
pub fn fold_batch_norm(
    weights: &[f32],
    cout: usize,
    gamma: &[f32],
    beta: &[f32],
    mean: &[f32],
    var: &[f32],
    eps: f32,
) -> (Vec<f32>, Vec<f32>) {
    let scale: Vec<f32> = gamma
        .iter()
        .zip(var)
        .map(|(&g, &v)| g / (v + eps).sqrt())
        .collect();
    let w = weights
        .iter()
        .enumerate()
        .map(|(i, &x)| x * scale[i % cout])
        .collect();
    let b = (0..cout).map(|c| beta[c] - mean[c] * scale[c]).collect();
    (w, b)
}

/// The weights and bias of the conv in scope `conv` with weights `weights` (`c` outputs):
/// its own `bias` where the checkpoint has batch norm already folded (the TFLite release,
/// which has no batch-norm tensors), else the batch norm in scope `bn` folded in.
fn conv_bias(
    (conv, bn): (&Vars, &Vars),
    weights: Vec<f32>,
    c: usize,
) -> Result<(Vec<f32>, Vec<f32>)> {
    if conv.contains("bias") && !bn.contains("weight") {
        let (_, bias) = conv.get("bias", &[Dim::Is(c)])?;
        return Ok((weights, bias.into_owned()));
    }
    fold(bn, &weights, c)
}

/// Reads the batch norm in scope `bn` (`weight`, `bias`, `running_mean`, `running_var`) for
/// `c` channels and folds it into `weights`.
fn fold(bn: &Vars, weights: &[f32], c: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    let get = |s: &str| bn.get(s, &[Dim::Is(c)]).map(|(_, d)| d);
    let (gamma, beta, mean, var) = (
        get("weight")?,
        get("bias")?,
        get("running_mean")?,
        get("running_var")?,
    );
    if let Some(i) = var
        .iter()
        .position(|&v| (v + BN_EPS).is_nan() || v + BN_EPS <= 0.0)
    {
        return Err(Error::checkpoint(
            bn.label(),
            format!(
                "tensor '{}' has a negative or invalid value at index {i}",
                bn.path("running_var")
            ),
        ));
    }
    Ok(fold_batch_norm(
        weights, c, &gamma, &beta, &mean, &var, BN_EPS,
    ))
}

/// Depthwise `conv.weight` ([C,1,k,k], C = the input's channels) + the batch norm `bn`.
fn depthwise(
    g: &mut Graph,
    (conv, bn): (&Vars, &Vars),
    x: TensorId,
    (k, stride): (usize, usize),
    act: Activation,
) -> Result<TensorId> {
    let c = g.shape(x).c;
    let dims = [Dim::Is(c), Dim::Is(1), Dim::Is(k), Dim::Is(k)];
    let (_, raw) = conv.get("weight", &dims)?;
    // [c][1][ky][kx] -> [ky][kx][c]
    let mut hwc = vec![0.0; k * k * c];
    for ch in 0..c {
        for t in 0..k * k {
            hwc[t * c + ch] = raw[ch * k * k + t];
        }
    }
    let (wts, bias) = conv_bias((conv, bn), hwc, c)?;
    let op = Depthwise {
        kh: k,
        kw: k,
        stride,
        padding: Padding::Explicit(k / 2),
        c,
        weights: wts,
        bias,
        act,
    };
    g.add(conv.prefix(), op, &[x])
}

/// Pointwise `conv.weight` ([cout,cin,1,1], cin = the input's channels, `cout` in the
/// reference plan) + the batch norm `bn`.
fn pointwise(
    g: &mut Graph,
    (conv, bn): (&Vars, &Vars),
    x: TensorId,
    cout: usize,
    act: Activation,
) -> Result<TensorId> {
    let cin = g.shape(x).c;
    let dims = [Dim::Any(cout), Dim::Is(cin), Dim::Is(1), Dim::Is(1)];
    let (shape, raw) = conv.get("weight", &dims)?;
    let cout = shape[0];
    // [cout][cin] -> [cin][cout]
    let mut io = vec![0.0; cin * cout];
    for co in 0..cout {
        for ci in 0..cin {
            io[ci * cout + co] = raw[co * cin + ci];
        }
    }
    let (wts, bias) = conv_bias((conv, bn), io, cout)?;
    g.pointwise(conv.prefix(), x, cout, wts, bias, act)
}

/// conv0: dense 3x3 stride 2, padding 1, OIHW -> HWIO, + BN, ReLU6.
fn stem(g: &mut Graph, v: &Vars, plan: &Channels) -> Result<TensorId> {
    let (conv, bn) = (v.pp("conv0").pp(0), v.pp("conv0").pp(1));
    let dims = [Dim::Any(plan.stem), Dim::Is(3), Dim::Is(3), Dim::Is(3)];
    let (shape, raw) = conv.get("weight", &dims)?;
    let c0 = shape[0];
    let mut hwio = vec![0.0; 9 * 3 * c0];
    for co in 0..c0 {
        for ci in 0..3 {
            for t in 0..9 {
                hwio[(t * 3 + ci) * c0 + co] = raw[(co * 3 + ci) * 9 + t];
            }
        }
    }
    let (wts, bias) = conv_bias((&conv, &bn), hwio, c0)?;
    let pad = Padding::Explicit(1);
    g.conv2d(
        conv.prefix(),
        &[Graph::INPUT],
        (3, 3, c0),
        2,
        pad,
        wts,
        bias,
        Activation::Relu6,
    )
}

/// The MobileNet encoder after the stem; returns its output and the skip sources x1, x2, x3
/// (the outputs of conv1, conv3, conv5) with the weight names that sized them.
fn encoder(
    g: &mut Graph,
    v: &Vars,
    mut x: TensorId,
    plan: &Channels,
) -> Result<(TensorId, Vec<(TensorId, String)>)> {
    let mut skips = Vec::new();
    for (i, &stride) in STRIDES.iter().enumerate() {
        let n = i + 1;
        let block = v.pp(format!("conv{n}"));
        let dw = (&block.pp(0), &block.pp(1));
        x = depthwise(g, dw, x, (3, stride), Activation::Relu6)?;
        let pw = (&block.pp(3), &block.pp(4));
        x = pointwise(g, pw, x, plan.encoder[i], Activation::Relu6)?;
        if [1, 3, 5].contains(&n) {
            skips.push((x, block.pp(3).path("weight")));
        }
    }
    Ok((x, skips))
}

/// The NNConv5 decoder: five depthwise 5x5 + pointwise blocks, each followed by a x2
/// upsample, the middle three adding x3, x2, x1; then the 1x1 head (before the last
/// upsample where that is nearest: the same bits for less work).
fn decoder(
    g: &mut Graph,
    v: &Vars,
    mut x: TensorId,
    skips: &[(TensorId, String)],
    config: &ModelConfig,
    plan: &Channels,
) -> Result<TensorId> {
    let mode = match config.upsample {
        super::Upsample::Nearest => ResizeMode::Nearest,
        super::Upsample::Bilinear => ResizeMode::HalfPixel,
    };
    for i in 1..=5 {
        let p = format!("decode_conv{i}");
        let block = v.pp(&p);
        let dw = (&block.pp("0.0"), &block.pp("0.1"));
        x = depthwise(g, dw, x, (5, 1), Activation::Relu)?;
        let pw = (&block.pp("1.0"), &block.pp("1.1"));
        x = pointwise(g, pw, x, plan.decoder[i - 1], Activation::Relu)?;
        // decode_conv2 meets x3, decode_conv3 x2, decode_conv4 x1.
        let skip = match i {
            2..=4 => Some(&skips[4 - i]),
            _ => None,
        };
        let s = g.shape(x);
        if let Some((t, src)) = skip {
            let k = g.shape(*t);
            if k.c != s.c {
                return Err(Error::checkpoint(
                    v.label(),
                    format!(
                        "skip add after {p} cannot match channels: '{}' gives {} but skip source '{src}' gives {}",
                        pw.0.path("weight"),
                        s.c,
                        k.c
                    ),
                ));
            }
        }
        let up = if skip.is_some() {
            format!("{p}/upsample_add")
        } else {
            format!("{p}/upsample")
        };
        let doubled = s.size().doubled();
        if i == 5 && skip.is_none() && mode == ResizeMode::Nearest {
            // The head before the last upsample: a nearest upsample copies pixels and the
            // 1x1 head and its activation work pixel by pixel, so the order changes no bit,
            // and the head runs on a quarter of the pixels and the upsample moves 1 channel
            // instead of 32 (16 pruned; the trained 224x224 on lavapipe: 2.5 -> 0.7 ms of 41).
            let out = head(g, v, config, x)?;
            return g.resize(&up, out, mode, doubled, None);
        }
        x = g.resize(&up, x, mode, doubled, skip.map(|(t, _)| *t))?;
    }
    head(g, v, config, x)
}

/// The 1x1 `decode_conv6` head over `x`, checked to give one channel.
fn head(g: &mut Graph, v: &Vars, config: &ModelConfig, x: TensorId) -> Result<TensorId> {
    let last = v.pp("decode_conv6");
    let head = config.head.activation();
    let out = pointwise(g, (&last.pp(0), &last.pp(1)), x, 1, head)?;
    let c = g.shape(out).c;
    if c != 1 {
        return Err(Error::checkpoint(
            v.label(),
            format!(
                "tensor '{}' has {c} output channels, expected 1",
                last.pp(0).path("weight")
            ),
        ));
    }
    Ok(out)
}

/// Builds FastDepth for `config` from `v`; `plan` gives the channel counts to record when
/// listing tensors (a checkpoint's own counts are read off its shapes).
fn build_with(v: &Vars, config: &ModelConfig, plan: &Channels) -> Result<Graph> {
    let mut g = Graph::new(config.size.with_channels(3));
    let x = stem(&mut g, v, plan)?;
    let (x, skips) = encoder(&mut g, v, x, plan)?;
    decoder(&mut g, v, x, &skips, config, plan)?;
    Ok(g)
}

fn build(v: &Vars, config: &ModelConfig) -> Result<Graph> {
    build_with(v, config, &Channels::reference())
}

/// Conv weights uniform with He variance for ReLU (fan-in from OIHW); batch-norm scales and
/// variances in [0.6, 1.4), other statistics small.
fn synth_tensor(rng: &mut Rng, name: &str, shape: &[usize]) -> Vec<f32> {
    let n: usize = shape.iter().product();
    if let [_, cin, kh, kw] = *shape {
        rng.vec(n, uniform_bound(2.0 / (cin * kh * kw) as f32))
    } else if name.ends_with(".running_var") || name.ends_with(".weight") {
        (0..n).map(|_| rng.uniform(0.6, 1.4)).collect()
    } else {
        rng.vec(n, 0.1)
    }
}

/// The channel plan of a FastDepth checkpoint: conv0's output, each encoder block's
/// pointwise output, and each decoder block's pointwise output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Channels {
    /// conv0 output channels.
    pub stem: usize,
    /// conv1..conv13 pointwise outputs.
    pub encoder: [usize; 13],
    /// decode_conv1..5 pointwise outputs.
    pub decoder: [usize; 5],
}

impl Channels {
    /// The reference model's channel counts.
    pub fn reference() -> Self {
        Channels {
            stem: 32,
            encoder: [
                64, 128, 128, 256, 256, 512, 512, 512, 512, 512, 512, 1024, 1024,
            ],
            decoder: [512, 256, 128, 64, 32],
        }
    }
}

/// Every (name, shape) of a FastDepth checkpoint with channel plan `ch`, grouped per conv:
/// the weight, then its batch norm's weight, bias, running_mean, running_var. A plan whose
/// channels do not fit together (a decoder output that cannot meet its skip) lists the
/// tensors up to where loading a checkpoint of it fails, which is how the tests make such
/// checkpoints.
pub fn tensor_specs(ch: &Channels) -> Vec<(String, Vec<usize>)> {
    let store = VarStore::recorder();
    // An inconsistent plan stops the builder exactly where it would reject the file.
    let _ = build_with(&store.root('.'), &ModelConfig::defaults(ARCH), ch);
    store.recorded()
}

/// Synthetic FastDepth weights with channel plan `ch` and their metadata.
pub fn synthetic(ch: &Channels, seed: u64) -> (TensorMap, HashMap<String, String>) {
    ARCH.synthesize(&tensor_specs(ch), seed)
}

/// Maps the TFLite export of the pruned FastDepth (from ONNX: NCHW, PAD + VALID convs,
/// batch norm folded) onto this network's tensors in their folded form: `<conv>.weight`
/// (OIHW) and `<conv>.bias`, by position, checking kernel sizes, strides, paddings,
/// activations and every connection (each block reads the previous one; the skip adds read
/// conv1, conv3 and conv5).
fn from_tflite(g: &tflite::Graph) -> Result<TensorMap> {
    let mut w = Walk::new(g);
    if !g.ops.iter().any(|o| o.kind == "DEPTHWISE_CONV_2D") {
        return Err(w.error("not a FastDepth graph: it has no depthwise convolutions"));
    }
    let lowered = layers::lower(&mut w, "FastDepth")?;
    w.finish()?;
    let mut q = Layers::new(&g.label, lowered);
    let conv = |depthwise, k, stride, pad, act| ConvSpec {
        depthwise,
        k,
        stride,
        pad: Pad::all(pad),
        act,
    };
    let mut x = q.conv("conv0.0", conv(false, 3, 2, 1, Fused::Relu6), layers::INPUT)?;
    let mut skips = Vec::new();
    for (i, &stride) in STRIDES.iter().enumerate() {
        let n = i + 1;
        x = q.conv(
            &format!("conv{n}.0"),
            conv(true, 3, stride, 1, Fused::Relu6),
            x,
        )?;
        x = q.conv(&format!("conv{n}.3"), conv(false, 1, 1, 0, Fused::Relu6), x)?;
        if [1, 3, 5].contains(&n) {
            skips.push((x, format!("conv{n}")));
        }
    }
    for i in 1..=5 {
        let block = format!("decode_conv{i}");
        x = q.conv(&format!("{block}.0.0"), conv(true, 5, 1, 2, Fused::Relu), x)?;
        x = q.conv(
            &format!("{block}.1.0"),
            conv(false, 1, 1, 0, Fused::Relu),
            x,
        )?;
        x = q.upsample(&block, ResizeMode::Nearest, x)?;
        if (2..=4).contains(&i) {
            let (skip, name) = &skips[4 - i];
            x = q.add(&block, x, (*skip, name))?;
        }
    }
    x = q.conv("decode_conv6.0", conv(false, 1, 1, 0, Fused::Relu), x)?;
    q.finish(x, "the head")
}

//! FastDepth (MobileNetSkipAdd, depthwise NNConv5 decoder) as `spec/networks.md` gives it.
//! PyTorch weights (OIHW) are transposed to the engine's HWIO/`[cin][cout]` layouts and every
//! batch norm is folded into the conv before it, once, at load. Channel counts come from the
//! weight shapes, so the authors' pruned release loads unchanged.

use crate::error::{Error, Result};
use crate::graph::{Graph, Shape, TensorId};
use crate::ops::{Activation, Padding, ResizeMode};
use crate::weights::WeightFile;

use super::{ModelConfig, Upsample};

/// A tensor every FastDepth checkpoint has, used to recognise one.
pub const FIRST_TENSOR: &str = "conv0.0.weight";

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

/// Reads the batch norm under `prefix` (`.weight`, `.bias`, `.running_mean`, `.running_var`)
/// for `c` channels and folds it into `weights`.
fn fold(w: &WeightFile, prefix: &str, weights: &[f32], c: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    let get = |s: &str| w.get(&format!("{prefix}.{s}"), &[Some(c)]).map(|(_, d)| d);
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
        return Err(Error::Weights(format!(
            "weights file '{}': tensor '{prefix}.running_var' has a negative or invalid value at index {i}",
            w.label()
        )));
    }
    Ok(fold_batch_norm(weights, c, gamma, beta, mean, var, BN_EPS))
}

#[allow(clippy::too_many_arguments)]
/// Depthwise `name` ([C,1,k,k], C = the input's channels) + BN `bn`, as a graph node.
fn depthwise(
    g: &mut Graph,
    w: &WeightFile,
    name: &str,
    bn: &str,
    x: TensorId,
    k: usize,
    stride: usize,
    act: Activation,
) -> Result<TensorId> {
    let c = g.shape(x).c;
    let (_, raw) = w.get(name, &[Some(c), Some(1), Some(k), Some(k)])?;
    // [c][1][ky][kx] -> [ky][kx][c]
    let mut hwc = vec![0.0; k * k * c];
    for ch in 0..c {
        for t in 0..k * k {
            hwc[t * c + ch] = raw[ch * k * k + t];
        }
    }
    let (wts, bias) = fold(w, bn, &hwc, c)?;
    let scope = name.trim_end_matches(".weight");
    g.depthwise(
        scope,
        x,
        (k, k),
        stride,
        Padding::Explicit(k / 2),
        wts,
        bias,
        act,
    )
}

/// Pointwise `name` ([cout,cin,1,1], cin = the input's channels) + BN `bn`, as a graph node.
fn pointwise(
    g: &mut Graph,
    w: &WeightFile,
    name: &str,
    bn: &str,
    x: TensorId,
    act: Activation,
) -> Result<TensorId> {
    let cin = g.shape(x).c;
    let (shape, raw) = w.get(name, &[None, Some(cin), Some(1), Some(1)])?;
    let cout = shape[0];
    // [cout][cin] -> [cin][cout]
    let mut io = vec![0.0; cin * cout];
    for co in 0..cout {
        for ci in 0..cin {
            io[ci * cout + co] = raw[co * cin + ci];
        }
    }
    let (wts, bias) = fold(w, bn, &io, cout)?;
    Ok(g.pointwise(name.trim_end_matches(".weight"), x, cout, wts, bias, act))
}

/// Builds FastDepth for `config.size` from `w`.
pub fn build(w: &WeightFile, config: &ModelConfig) -> Result<Graph> {
    let (width, height) = config.size;
    let mut g = Graph::new(Shape {
        h: height,
        w: width,
        c: 3,
    });

    // conv0: dense 3x3 stride 2, padding 1, OIHW -> HWIO.
    let (shape, raw) = w.get(FIRST_TENSOR, &[None, Some(3), Some(3), Some(3)])?;
    let c0 = shape[0];
    let mut hwio = vec![0.0; 9 * 3 * c0];
    for co in 0..c0 {
        for ci in 0..3 {
            for t in 0..9 {
                hwio[(t * 3 + ci) * c0 + co] = raw[(co * 3 + ci) * 9 + t];
            }
        }
    }
    let (wts, bias) = fold(w, "conv0.1", &hwio, c0)?;
    let mut x = g.conv2d(
        "conv0.0",
        &[Graph::INPUT],
        (3, 3, c0),
        2,
        Padding::Explicit(1),
        wts,
        bias,
        Activation::Relu6,
    )?;

    let mut skips: [(TensorId, String); 3] = Default::default();
    for (i, &stride) in STRIDES.iter().enumerate() {
        let n = i + 1;
        x = depthwise(
            &mut g,
            w,
            &format!("conv{n}.0.weight"),
            &format!("conv{n}.1"),
            x,
            3,
            stride,
            Activation::Relu6,
        )?;
        x = pointwise(
            &mut g,
            w,
            &format!("conv{n}.3.weight"),
            &format!("conv{n}.4"),
            x,
            Activation::Relu6,
        )?;
        if let Some(s) = [1, 3, 5].iter().position(|&k| k == n) {
            skips[s] = (x, format!("conv{n}.3.weight"));
        }
    }

    let mode = match config.upsample {
        Upsample::Nearest => ResizeMode::Nearest,
        Upsample::Bilinear => ResizeMode::HalfPixel,
    };
    for i in 1..=5 {
        let p = format!("decode_conv{i}");
        x = depthwise(
            &mut g,
            w,
            &format!("{p}.0.0.weight"),
            &format!("{p}.0.1"),
            x,
            5,
            1,
            Activation::Relu,
        )?;
        let pw = format!("{p}.1.0.weight");
        x = pointwise(&mut g, w, &pw, &format!("{p}.1.1"), x, Activation::Relu)?;
        // decode_conv2 meets x3, decode_conv3 x2, decode_conv4 x1.
        let skip = match i {
            2 => Some(&skips[2]),
            3 => Some(&skips[1]),
            4 => Some(&skips[0]),
            _ => None,
        };
        let s = g.shape(x);
        if let Some((t, src)) = skip {
            let k = g.shape(*t);
            if k.c != s.c {
                return Err(Error::Weights(format!(
                    "weights file '{}': skip add after {p} cannot match channels: '{pw}' gives {} but skip source '{src}' gives {}",
                    w.label(),
                    s.c,
                    k.c
                )));
            }
        }
        let up = if skip.is_some() {
            format!("{p}/upsample_add")
        } else {
            format!("{p}/upsample")
        };
        x = g.resize(&up, x, mode, (2 * s.h, 2 * s.w), skip.map(|(t, _)| *t))?;
    }
    let head = config.head.activation();
    let out = pointwise(
        &mut g,
        w,
        "decode_conv6.0.weight",
        "decode_conv6.1",
        x,
        head,
    )?;
    let c = g.shape(out).c;
    if c != 1 {
        return Err(Error::Weights(format!(
            "weights file '{}': tensor 'decode_conv6.0.weight' has {c} output channels, expected 1",
            w.label()
        )));
    }
    Ok(g)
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
/// the weight, then its batch norm's weight, bias, running_mean, running_var.
pub fn tensor_specs(ch: &Channels) -> Vec<(String, Vec<usize>)> {
    let mut v = Vec::new();
    let mut conv = |name: String, bn: String, shape: Vec<usize>| {
        let c = shape[0];
        v.push((name, shape));
        for s in ["weight", "bias", "running_mean", "running_var"] {
            v.push((format!("{bn}.{s}"), vec![c]));
        }
    };
    conv(
        "conv0.0.weight".into(),
        "conv0.1".into(),
        vec![ch.stem, 3, 3, 3],
    );
    let mut c = ch.stem;
    for n in 1..=13 {
        let co = ch.encoder[n - 1];
        conv(
            format!("conv{n}.0.weight"),
            format!("conv{n}.1"),
            vec![c, 1, 3, 3],
        );
        conv(
            format!("conv{n}.3.weight"),
            format!("conv{n}.4"),
            vec![co, c, 1, 1],
        );
        c = co;
    }
    for i in 1..=5 {
        let co = ch.decoder[i - 1];
        conv(
            format!("decode_conv{i}.0.0.weight"),
            format!("decode_conv{i}.0.1"),
            vec![c, 1, 5, 5],
        );
        conv(
            format!("decode_conv{i}.1.0.weight"),
            format!("decode_conv{i}.1.1"),
            vec![co, c, 1, 1],
        );
        c = co;
    }
    conv(
        "decode_conv6.0.weight".into(),
        "decode_conv6.1".into(),
        vec![1, c, 1, 1],
    );
    v
}

//! The seed's mobile PyDNet (v2) as Zeeshan Khan Suri reimplemented it in PyTorch and trained
//! it on KITTI with monodepth2 (`mobile_pydnet_pruned35.tflite`): the same six-level encoder
//! and per-level estimators as [`super::pydnet`], in PyTorch form: symmetric explicit padding
//! (also on the stride-2 convs, unlike TF SAME), OIHW weights, and **one** upsampler (bilinear
//! x2 with `align_corners=True`, zero pad right/bottom by 1, 2x2 conv 8 -> 8) and **one**
//! 8 -> 1 regressor shared by every level. The output is level 1's regressor, at half the
//! input's resolution: negative, more negative = nearer.
//!
//! Tensor names are the PyTorch module's state dict (`encoder.conv0.0.weight`,
//! `decoder.decoder5.6.bias`, `decoder.deconv.2.weight`, `decoder.regressor.weight`).

use super::pydnet::{ENCODER, LRELU};
use super::{Arch, Head, Larger, ModelConfig, ModelDef};
use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::import::tflite::layers::{self, ConvSpec, Layers, Pad};
use crate::import::tflite::{self, Walk};
use crate::ops::{Activation, Padding, ResizeMode};
use crate::rng::Rng;
use crate::synth::uniform_bound;
use crate::tensor::Size;
use crate::weights::{Dim, TensorMap, Vars};

/// The network's registration.
pub const ARCH: Arch = Arch::new(&MODEL);

const MODEL: ModelDef = ModelDef {
    name: "pydnet-kitti",
    default_size: Size::new(640, 192),
    size_multiple: 64,
    default_head: Head::None,
    has_upsample: false,
    output_meaning: "negative disparity at half resolution (KITTI training)",
    metric: false,
    larger: Larger::NegatedNearer,
    trained_weights: Some("weights/pydnet_kitti.tflite"),
    synthetic_weights: None,
    signature_tensor: "decoder.regressor.weight",
    scope_separator: '.',
    build,
    synth_tensor,
    synth_metadata: &[],
    from_tflite: Some(from_tflite),
};

/// Output channels of each level's decoder block (`decoder{i}.0/.2/.4/.6`), and whether a
/// LeakyReLU follows: the last (the features the regressor and upsampler read) has none.
pub const DECODER: [(usize, usize, bool); 4] =
    [(0, 96, true), (2, 64, true), (4, 32, true), (6, 8, false)];

/// The shared upsampler's conv (`nn.Sequential(Upsample, ZeroPad2d, Conv2d)`, index 2).
pub const DECONV: &str = "decoder.deconv.2";

/// The shared 8 -> 1 regressor.
pub const REGRESSOR: &str = "decoder.regressor";

/// Scope of encoder level `i`'s conv `part` (0: stride 2, 2: stride 1).
pub fn encoder_scope(i: usize, part: usize) -> String {
    format!("encoder.conv{i}.{part}")
}

/// Scope of decoder block `i`'s conv `part`.
pub fn decoder_scope(i: usize, part: usize) -> String {
    format!("decoder.decoder{i}.{part}")
}

/// OIHW (PyTorch) to the engine's HWIO.
pub fn oihw_to_hwio(raw: &[f32], (o, i, kh, kw): (usize, usize, usize, usize)) -> Vec<f32> {
    let mut hwio = vec![0.0; raw.len()];
    for oc in 0..o {
        for ic in 0..i {
            for t in 0..kh * kw {
                hwio[(t * i + ic) * o + oc] = raw[(oc * i + ic) * kh * kw + t];
            }
        }
    }
    hwio
}

/// Adds the conv at `v` (`weight` OIHW `[cout, cin, k, k]`, `bias`) over the concat of
/// `inputs`, as layer `name` (a shared conv is one scope read by several layers).
fn conv(
    g: &mut Graph,
    v: &Vars,
    name: &str,
    inputs: &[TensorId],
    (k, stride, cout): (usize, usize, usize),
    padding: Padding,
    act: Activation,
) -> Result<TensorId> {
    let cin: usize = inputs.iter().map(|&t| g.shape(t).c).sum();
    let (shape, raw) = v.get(
        "weight",
        &[Dim::Any(cout), Dim::Is(cin), Dim::Is(k), Dim::Is(k)],
    )?;
    let cout = shape[0];
    let (_, bias) = v.get("bias", &[Dim::Is(cout)])?;
    let hwio = oihw_to_hwio(&raw, (cout, cin, k, k));
    g.conv2d(
        name,
        inputs,
        (k, k, cout),
        stride,
        padding,
        hwio,
        bias.into_owned(),
        act,
    )
}

/// Decoder block `i` over the concat of `inputs`: four 3x3 convs to 96, 64, 32, 8.
fn decoder_block(g: &mut Graph, v: &Vars, i: usize, inputs: &[TensorId]) -> Result<TensorId> {
    let mut x = inputs.to_vec();
    for (part, c, leaky) in DECODER {
        let scope = decoder_scope(i, part);
        let act = if leaky { LRELU } else { Activation::None };
        let y = conv(
            g,
            &v.pp(&scope),
            &scope,
            &x,
            (3, 1, c),
            Padding::Explicit(1),
            act,
        )?;
        x = vec![y];
    }
    let d = x[0];
    if g.shape(d).c != 8 {
        return Err(Error::checkpoint(
            v.label(),
            format!(
                "tensor '{}' has {} output channels; the shared upsampler and regressor read 8",
                v.pp(decoder_scope(i, 6)).path("weight"),
                g.shape(d).c
            ),
        ));
    }
    Ok(d)
}

/// Builds the network for `config` from `v`.
fn build(v: &Vars, config: &ModelConfig) -> Result<Graph> {
    let mut g = Graph::new(config.size.with_channels(3));
    let mut features = Vec::new();
    let mut x = Graph::INPUT;
    for (i, &c) in ENCODER.iter().enumerate() {
        for (part, stride) in [(0, 2), (2, 1)] {
            let scope = encoder_scope(i, part);
            x = conv(
                &mut g,
                &v.pp(&scope),
                &scope,
                &[x],
                (3, stride, c),
                Padding::Explicit(1),
                LRELU,
            )?;
        }
        features.push(x);
    }
    let deconv = v.pp(DECONV);
    let mut d = decoder_block(&mut g, v, 5, &[features[5]])?;
    for i in (0..5).rev() {
        // The shared upsampler: bilinear x2 (align_corners), then the 2x2 conv over the image
        // zero-padded right and bottom by one, which is TF SAME for a 2x2 stride-1 kernel.
        let up = format!("decoder.deconv@{}", i + 1);
        let doubled = g.shape(d).size().doubled();
        let r = g.resize(
            &format!("{up}/resize"),
            d,
            ResizeMode::AlignCorners,
            doubled,
            None,
        )?;
        let u = conv(
            &mut g,
            &deconv,
            &up,
            &[r],
            (2, 1, 8),
            Padding::Same,
            Activation::None,
        )?;
        d = decoder_block(&mut g, v, i, &[features[i], u])?;
    }
    let head = config.head.activation();
    let out = conv(
        &mut g,
        &v.pp(REGRESSOR),
        REGRESSOR,
        &[d],
        (3, 1, 1),
        Padding::Explicit(1),
        head,
    )?;
    if g.shape(out).c != 1 {
        return Err(Error::checkpoint(
            v.label(),
            format!(
                "tensor '{REGRESSOR}.weight' has {} output channels, expected 1",
                g.shape(out).c
            ),
        ));
    }
    Ok(g)
}

/// Conv weights uniform with He variance for LeakyReLU(0.2) from the OIHW fan-in; biases
/// small.
fn synth_tensor(rng: &mut Rng, _name: &str, shape: &[usize]) -> Vec<f32> {
    let n: usize = shape.iter().product();
    if let [_, cin, kh, kw] = *shape {
        rng.vec(n, uniform_bound(2.0 / (1.04 * (cin * kh * kw) as f32)))
    } else {
        rng.vec(n, 0.05)
    }
}

/// The LeakyReLU slope, as the TFLite graph stores it.
const ALPHA: f32 = 0.2;

/// Takes decoder block `i` reading `x` from the lowered graph: its four convs, LeakyReLUs
/// after the first three.
fn take_block(q: &mut Layers, i: usize, mut x: usize) -> Result<usize> {
    for (part, _, leaky) in DECODER {
        let scope = decoder_scope(i, part);
        x = q.conv(&scope, ConvSpec::dense(3, 1, Pad::all(1)), x)?;
        if leaky {
            x = q.leaky(&scope, ALPHA, x)?;
        }
    }
    Ok(x)
}

/// Maps the KITTI mobile PyDNet's TFLite export (from ONNX: NCHW, PAD + VALID convs,
/// LEAKY_RELU ops, the shared upsampler with its SHAPE-computed x2 size) onto this network's
/// tensors, checking every layer and connection; the shared upsampler and regressor are one
/// tensor each, and a file whose levels had different ones is an error.
fn from_tflite(g: &tflite::Graph) -> Result<TensorMap> {
    let mut w = Walk::new(g);
    if !g.ops.iter().any(|o| o.kind == "LEAKY_RELU")
        || g.ops.iter().any(|o| o.kind == "DEPTHWISE_CONV_2D")
    {
        return Err(w.error(
            "not a KITTI mobile PyDNet graph: it has no LEAKY_RELU ops, or depthwise convolutions",
        ));
    }
    let lowered = layers::lower(&mut w, "the KITTI mobile PyDNet")?;
    w.finish()?;
    let mut q = Layers::new(&g.label, lowered);
    let mut x = layers::INPUT;
    let mut features = Vec::new();
    for i in 0..ENCODER.len() {
        for (part, stride) in [(0, 2), (2, 1)] {
            let scope = encoder_scope(i, part);
            x = q.conv(&scope, ConvSpec::dense(3, stride, Pad::all(1)), x)?;
            x = q.leaky(&scope, ALPHA, x)?;
        }
        features.push(x);
    }
    let mut d = take_block(&mut q, 5, features[5])?;
    for i in (0..5).rev() {
        let after = format!("decoder.decoder{}", i + 1);
        let r = q.upsample(&after, ResizeMode::AlignCorners, d)?;
        let u = q.conv(DECONV, ConvSpec::dense(2, 1, Pad::AFTER_1), r)?;
        let cat = q.concat(&format!("decoder.decoder{i}"), &[features[i], u])?;
        d = take_block(&mut q, i, cat)?;
    }
    let out = q.conv(REGRESSOR, ConvSpec::dense(3, 1, Pad::all(1)), d)?;
    q.finish(out, "the regressor")
}

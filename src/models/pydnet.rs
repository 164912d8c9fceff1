//! PyDNet mobile v2, as `docs/networks.md` gives it: a six-level stride-2 encoder and a
//! coarse-to-fine decoder whose levels read `concat([feature k, up_{k+1}])`. TensorFlow
//! names and layouts (HWIO weights, SAME padding, legacy bilinear resize).

use super::{Arch, Head, Larger, ModelConfig, ModelDef};
use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::ops::{Activation, Padding, ResizeMode};
use crate::rng::Rng;
use crate::synth::uniform_bound;
use crate::tensor::Size;
use crate::weights::{Dim, Vars};

/// The network's registration.
pub const ARCH: Arch = Arch::new(&MODEL);

const MODEL: ModelDef = ModelDef {
    name: "pydnet",
    default_size: Size::new(640, 384),
    size_multiple: 64,
    default_head: Head::None,
    has_upsample: false,
    output_meaning: "inverse depth",
    metric: false,
    larger: Larger::Nearer,
    trained_weights: None,
    synthetic_weights: Some("weights/pydnet_synthetic.safetensors"),
    signature_tensor: "encoder/conv1a/weights",
    scope_separator: '/',
    build,
    synth_tensor,
    synth_metadata: &[],
    from_tflite: None,
};

/// PyDNet's LeakyReLU.
pub(super) const LRELU: Activation = Activation::LeakyRelu(0.2);

/// Encoder channels of levels 1..6 in the authors' network.
pub(super) const ENCODER: [usize; 6] = [16, 32, 64, 96, 128, 192];
/// Estimator layers of every level, their output channels and activations.
const ESTIMATOR: [EstimatorLayer; 4] = [
    ("disp-3", 96, LRELU),
    ("disp-4", 64, LRELU),
    ("disp-5", 32, LRELU),
    ("disp-6", 8, LRELU),
];

/// The decoder of this network.
const DECODER: Decoder = Decoder {
    estimator: estimator_scope,
    layers: ESTIMATOR,
    upsample,
    head: GET_DISP,
};

/// Scope of level `k`'s estimator layers.
pub fn estimator_scope(k: usize, layer: &str) -> String {
    format!("decoder/L{k}/estimator/build_estimator/{layer}")
}

/// Scope of level `k`'s upsampling conv.
pub fn upsampler_scope(k: usize) -> String {
    format!("decoder/L{k}/upsampler/bilinear_upsampling_by_convolution")
}

/// Scope of the final 3x3 conv to one channel.
pub const GET_DISP: &str = "decoder/L1/estimator/get_disp";

/// Adds `<scope>/weights` (HWIO) and `<scope>/biases` as a SAME conv over the concat of
/// `inputs`; cin must match the inputs, cout is read off the weights (`cout` in the
/// authors' network).
fn conv(
    g: &mut Graph,
    v: &Vars,
    inputs: &[TensorId],
    (k, stride, cout): (usize, usize, usize),
    act: Activation,
) -> Result<TensorId> {
    let cin: usize = inputs.iter().map(|&t| g.shape(t).c).sum();
    let (shape, wts) = v.get(
        "weights",
        &[Dim::Is(k), Dim::Is(k), Dim::Is(cin), Dim::Any(cout)],
    )?;
    let cout = shape[3];
    let (_, bias) = v.get("biases", &[Dim::Is(cout)])?;
    g.conv2d(
        v.prefix(),
        inputs,
        (k, k, cout),
        stride,
        Padding::Same,
        wts.into_owned(),
        bias.into_owned(),
        act,
    )
}

/// Adds the one-channel 3x3 conv at `scope` over the finest decoder features `d`, then the
/// legacy resize to the output `size` (the head of v1 and v2); a checkpoint whose head has
/// more than one output channel is an error naming the tensor.
fn head(
    g: &mut Graph,
    v: &Vars,
    scope: &str,
    d: TensorId,
    act: Activation,
    size: Size,
) -> Result<()> {
    let disp = conv(g, &v.pp(scope), &[d], (3, 1, 1), act)?;
    let c = g.shape(disp).c;
    if c != 1 {
        return Err(Error::checkpoint(
            v.label(),
            format!("tensor '{scope}/weights' has {c} output channels, expected 1"),
        ));
    }
    g.resize("output/resize", disp, ResizeMode::TfLegacy, size, None)?;
    Ok(())
}

/// The six-level encoder (shared by v1 and v2): the input and each level's output.
fn encoder(g: &mut Graph, v: &Vars) -> Result<Vec<TensorId>> {
    let mut features = vec![Graph::INPUT];
    let mut x = Graph::INPUT;
    let enc = v.pp("encoder");
    for (k, &c) in (1..=6).zip(&ENCODER) {
        x = conv(g, &enc.pp(format!("conv{k}a")), &[x], (3, 2, c), LRELU)?;
        x = conv(g, &enc.pp(format!("conv{k}b")), &[x], (3, 1, c), LRELU)?;
        features.push(x);
    }
    Ok(features)
}

/// One estimator layer of a decoder level: its name, output channels and activation.
pub(super) type EstimatorLayer = (&'static str, usize, Activation);

/// The coarse-to-fine decoder of a PyDNet (v1 or v2): how its layers are named, and how a
/// level's estimate is upsampled for the next.
pub(super) struct Decoder {
    /// Scope of level `k`'s estimator layer.
    pub estimator: fn(usize, &str) -> String,
    /// The estimator layers of every level, in order.
    pub layers: [EstimatorLayer; 4],
    /// Adds level `k`'s upsampler over its estimate, reading its weights from the network's
    /// root `Vars`; returns the doubled features.
    pub upsample: fn(&mut Graph, &Vars, usize, TensorId) -> Result<TensorId>,
    /// Scope of the head on level 1.
    pub head: &'static str,
}

/// Builds a PyDNet of `decoder` for `config` from `v`: the shared encoder, then level by
/// level from the coarsest, each estimating from `concat([feature k, up_{k+1}])`.
pub(super) fn build_with(v: &Vars, config: &ModelConfig, decoder: &Decoder) -> Result<Graph> {
    let size = config.size;
    let mut g = Graph::new(size.with_channels(3));
    let features = encoder(&mut g, v)?;
    let mut up: Option<TensorId> = None;
    for k in (1..=6).rev() {
        let mut e: Vec<TensorId> = [features[k]].into_iter().chain(up).collect();
        for (layer, c, act) in decoder.layers {
            let scope = v.pp((decoder.estimator)(k, layer));
            e = vec![conv(&mut g, &scope, &e, (3, 1, c), act)?];
        }
        let d = e[0];
        if k > 1 {
            up = Some((decoder.upsample)(&mut g, v, k, d)?);
        } else {
            head(&mut g, v, decoder.head, d, config.head.activation(), size)?;
        }
    }
    Ok(g)
}

/// Builds PyDNet for `config` from `v`.
fn build(v: &Vars, config: &ModelConfig) -> Result<Graph> {
    build_with(v, config, &DECODER)
}

/// Level `k`'s upsampler over `d`: a legacy bilinear x2 resize, then a 2x2 conv.
fn upsample(g: &mut Graph, v: &Vars, k: usize, d: TensorId) -> Result<TensorId> {
    let scope = v.pp(upsampler_scope(k));
    let doubled = g.shape(d).size().doubled();
    let resize = format!("{}/resize", scope.prefix());
    let r = g.resize(&resize, d, ResizeMode::TfLegacy, doubled, None)?;
    conv(g, &scope, &[r], (2, 1, 8), LRELU)
}

/// Conv weights uniform with He variance for LeakyReLU(0.2), `2 / ((1 + alpha^2) fan_in)`;
/// biases small.
fn synth_tensor(rng: &mut Rng, _name: &str, shape: &[usize]) -> Vec<f32> {
    let n: usize = shape.iter().product();
    if let [kh, kw, cin, _] = *shape {
        let fan_in = (kh * kw * cin) as f32;
        rng.vec(n, uniform_bound(2.0 / (1.04 * fan_in)))
    } else {
        rng.vec(n, 0.05)
    }
}

/// Every (name, shape) a PyDNet checkpoint with the authors' channel counts holds, in the
/// order the graph reads them.
pub fn tensor_specs() -> Vec<(String, Vec<usize>)> {
    ARCH.tensor_specs()
}

//! PyDNet mobile v2, as `spec/networks.md` gives it: a six-level stride-2 encoder and a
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
/// Estimator layers of every level and their output channels.
const ESTIMATOR: [(&str, usize); 4] = [
    ("disp-3", 96),
    ("disp-4", 64),
    ("disp-5", 32),
    ("disp-6", 8),
];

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
pub(super) fn conv(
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
pub(super) fn head(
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
pub(super) fn encoder(g: &mut Graph, v: &Vars) -> Result<Vec<TensorId>> {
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

/// Builds PyDNet for `config` from `v`.
fn build(v: &Vars, config: &ModelConfig) -> Result<Graph> {
    let size = config.size;
    let mut g = Graph::new(size.with_channels(3));
    let features = encoder(&mut g, v)?;
    let mut up: Option<TensorId> = None;
    for k in (1..=6).rev() {
        let mut e: Vec<TensorId> = [features[k]].into_iter().chain(up).collect();
        for (layer, c) in ESTIMATOR {
            e = vec![conv(
                &mut g,
                &v.pp(estimator_scope(k, layer)),
                &e,
                (3, 1, c),
                LRELU,
            )?];
        }
        let d = e[0];
        if k > 1 {
            let scope = v.pp(upsampler_scope(k));
            let doubled = g.shape(d).size().doubled();
            let resize = format!("{}/resize", scope.prefix());
            let r = g.resize(&resize, d, ResizeMode::TfLegacy, doubled, None)?;
            up = Some(conv(&mut g, &scope, &[r], (2, 1, 8), LRELU)?);
        } else {
            head(&mut g, v, GET_DISP, d, config.head.activation(), size)?;
        }
    }
    Ok(g)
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

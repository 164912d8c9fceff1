//! PyDNet mobile v2, as `spec/networks.md` gives it: a six-level stride-2 encoder and a
//! coarse-to-fine decoder whose levels read `concat([feature k, up_{k+1}])`.

use crate::error::{Error, Result};
use crate::graph::{Graph, Shape, TensorId};
use crate::ops::{Activation, Padding, ResizeMode};
use crate::weights::WeightFile;

use super::ModelConfig;

/// A tensor every PyDNet checkpoint has, used to recognise one.
pub const FIRST_TENSOR: &str = "encoder/conv1a/weights";

const LRELU: Activation = Activation::LeakyRelu(0.2);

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
/// `inputs`; cin must match the inputs, cout is read off the weights.
fn conv(
    g: &mut Graph,
    w: &WeightFile,
    scope: &str,
    inputs: &[TensorId],
    k: usize,
    stride: usize,
    act: Activation,
) -> Result<TensorId> {
    let cin: usize = inputs.iter().map(|&t| g.shape(t).c).sum();
    let wname = format!("{scope}/weights");
    let (shape, wts) = w.get(&wname, &[Some(k), Some(k), Some(cin), None])?;
    let cout = shape[3];
    let (_, bias) = w.get(&format!("{scope}/biases"), &[Some(cout)])?;
    g.conv2d(
        scope,
        inputs,
        (k, k, cout),
        stride,
        Padding::Same,
        wts.to_vec(),
        bias.to_vec(),
        act,
    )
}

/// Builds PyDNet for `config.size` from `w`.
pub fn build(w: &WeightFile, config: &ModelConfig) -> Result<Graph> {
    let (width, height) = config.size;
    let mut g = Graph::new(Shape {
        h: height,
        w: width,
        c: 3,
    });
    let mut features = vec![Graph::INPUT];
    let mut x = Graph::INPUT;
    for k in 1..=6 {
        x = conv(&mut g, w, &format!("encoder/conv{k}a"), &[x], 3, 2, LRELU)?;
        x = conv(&mut g, w, &format!("encoder/conv{k}b"), &[x], 3, 1, LRELU)?;
        features.push(x);
    }
    let mut up: Option<TensorId> = None;
    for k in (1..=6).rev() {
        let mut inputs = vec![features[k]];
        inputs.extend(up);
        let mut e = inputs.as_slice().to_vec();
        for layer in ["disp-3", "disp-4", "disp-5", "disp-6"] {
            let t = conv(&mut g, w, &estimator_scope(k, layer), &e, 3, 1, LRELU)?;
            e = vec![t];
        }
        let d = e[0];
        if k > 1 {
            let s = g.shape(d);
            let scope = upsampler_scope(k);
            let r = g.resize(
                &format!("{scope}/resize"),
                d,
                ResizeMode::TfLegacy,
                (2 * s.h, 2 * s.w),
                None,
            )?;
            up = Some(conv(&mut g, w, &scope, &[r], 2, 1, LRELU)?);
        } else {
            let disp = conv(&mut g, w, GET_DISP, &[d], 3, 1, config.head.activation())?;
            let c = g.shape(disp).c;
            if c != 1 {
                return Err(Error::Weights(format!(
                    "weights file '{}': tensor '{GET_DISP}/weights' has {c} output channels, expected 1",
                    w.label()
                )));
            }
            g.resize(
                "output/resize",
                disp,
                ResizeMode::TfLegacy,
                (height, width),
                None,
            )?;
        }
    }
    Ok(g)
}

/// Every (name, shape) a PyDNet checkpoint with the authors' channel counts holds, in the
/// order the graph reads them.
pub fn tensor_specs() -> Vec<(String, Vec<usize>)> {
    let mut v = Vec::new();
    let mut push = |scope: String, k: usize, cin: usize, cout: usize| {
        v.push((format!("{scope}/weights"), vec![k, k, cin, cout]));
        v.push((format!("{scope}/biases"), vec![cout]));
    };
    let enc = [16, 32, 64, 96, 128, 192];
    let mut c = 3;
    for (i, &co) in enc.iter().enumerate() {
        push(format!("encoder/conv{}a", i + 1), 3, c, co);
        push(format!("encoder/conv{}b", i + 1), 3, co, co);
        c = co;
    }
    for k in (1..=6).rev() {
        let cin = enc[k - 1] + if k == 6 { 0 } else { 8 };
        push(estimator_scope(k, "disp-3"), 3, cin, 96);
        push(estimator_scope(k, "disp-4"), 3, 96, 64);
        push(estimator_scope(k, "disp-5"), 3, 64, 32);
        push(estimator_scope(k, "disp-6"), 3, 32, 8);
        if k > 1 {
            push(upsampler_scope(k), 2, 8, 8);
        } else {
            push(GET_DISP.to_string(), 3, 8, 1);
        }
    }
    v
}

//! PyDNet as its authors trained and shipped it in their Android demo (the 2018
//! architecture, `optimized_pydnet++.tflite`): the mobile v2 encoder, per-level estimators
//! whose last layer (disp-6) has no activation, 2x2 stride-2 transposed-conv upsamplers
//! with a LeakyReLU, and a 1-channel head on level 1, resized x2 (TF legacy bilinear) to the
//! input. Trained on Matterport with Kinect depth: the output is depth-like (larger =
//! farther), not metres. TensorFlow names; HWIO conv weights, `[out, kh, kw, in]` for the
//! transposed convs (`weights_transposed`, as the authors name and store them).

use super::pydnet::{Decoder, ENCODER, EstimatorLayer, LRELU, build_with};
use super::{Arch, Head, Larger, ModelConfig, ModelDef};
use crate::error::Result;
use crate::graph::{Graph, TensorId};
use crate::import::tflite::{self, OpOptions, Walk};
use crate::ops::{Activation, Padding, TransposedConv};
use crate::rng::Rng;
use crate::synth::uniform_bound;
use crate::tensor::Size;
use crate::weights::{Dim, TensorMap, Vars};

/// The network's registration.
pub const ARCH: Arch = Arch::new(&MODEL);

const MODEL: ModelDef = ModelDef {
    name: "pydnet-v1",
    default_size: Size::new(640, 448),
    size_multiple: 64,
    default_head: Head::LeakyRelu,
    has_upsample: false,
    output_meaning: "depth-like values (indoor training, not metres)",
    metric: false,
    larger: Larger::Farther,
    trained_weights: Some("weights/optimized_pydnet++.tflite"),
    synthetic_weights: None,
    signature_tensor: "decoder/L2/upsampler/weights_transposed",
    scope_separator: '/',
    build,
    synth_tensor,
    synth_metadata: &[],
    from_tflite: Some(from_tflite),
};

/// Estimator layers of every level, their output channels and activations.
const ESTIMATOR: [EstimatorLayer; 4] = [
    ("disp-3", 96, LRELU),
    ("disp-4", 64, LRELU),
    ("disp-5", 32, LRELU),
    ("disp-6", 8, Activation::None),
];

/// The decoder of this network.
const DECODER: Decoder = Decoder {
    estimator,
    layers: ESTIMATOR,
    upsample,
    head: HEAD,
};

/// Scope of level `k`'s estimator layer.
fn estimator(k: usize, layer: &str) -> String {
    format!("decoder/L{k}/estimator/{layer}")
}

/// Scope of level `k`'s upsampler.
fn upsampler(k: usize) -> String {
    format!("decoder/L{k}/upsampler")
}

/// Scope of level 1's head (`weights` [3,3,8,1], `biases`).
const HEAD: &str = "decoder/L1/estimator";

/// Level `k`'s transposed-conv upsampler over `d`, then LeakyReLU.
fn upsample(g: &mut Graph, v: &Vars, k: usize, d: TensorId) -> Result<TensorId> {
    let v = &v.pp(upsampler(k));
    let cin = g.shape(d).c;
    let dims = [Dim::Any(8), Dim::Is(2), Dim::Is(2), Dim::Is(cin)];
    let (shape, raw) = v.get("weights_transposed", &dims)?;
    let cout = shape[0];
    let (_, bias) = v.get("biases", &[Dim::Is(cout)])?;
    let weights = ohwi_to_hwio(&raw, cout, 4, cin);
    let op = TransposedConv {
        kh: 2,
        kw: 2,
        stride: (2, 2),
        padding: Padding::Same.into(),
        cin,
        cout,
        weights,
        bias: bias.into_owned(),
        act: LRELU,
    };
    g.add(v.prefix(), op, &[d])
}

/// `[out][taps][in]` weights (OHWI, `taps` = kh * kw) as `[taps][in][out]` (HWIO).
fn ohwi_to_hwio(raw: &[f32], cout: usize, taps: usize, cin: usize) -> Vec<f32> {
    let mut hwio = vec![0.0; raw.len()];
    for o in 0..cout {
        for t in 0..taps {
            for i in 0..cin {
                hwio[(t * cin + i) * cout + o] = raw[(o * taps + t) * cin + i];
            }
        }
    }
    hwio
}

/// Builds PyDNet v1 for `config` from `v`.
fn build(v: &Vars, config: &ModelConfig) -> Result<Graph> {
    build_with(v, config, &DECODER)
}

/// He variance for LeakyReLU(0.2) over each layer's fan-in; biases small.
fn synth_tensor(rng: &mut Rng, name: &str, shape: &[usize]) -> Vec<f32> {
    let n: usize = shape.iter().product();
    let fan_in = match *shape {
        [_, kh, kw, cin] if name.ends_with("weights_transposed") => kh * kw * cin,
        [kh, kw, cin, _] => kh * kw * cin,
        _ => return rng.vec(n, 0.05),
    };
    rng.vec(n, uniform_bound(2.0 / (1.04 * fan_in as f32)))
}

/// Takes a 3x3 SAME conv reading `x` (`cin` -> `cout` channels, `stride`), and with `leaky`
/// the `MAXIMUM(y, MUL(y, 0.2))` after it; returns the result and the conv's weights
/// (HWIO) and bias.
fn take_conv(
    w: &mut Walk,
    x: usize,
    (cin, cout, stride): (usize, usize, usize),
    leaky: bool,
) -> Result<(usize, Vec<f32>, Vec<f32>)> {
    let op = w.consumer(x, "CONV_2D", 0)?;
    let want = OpOptions::Conv {
        stride: (stride, stride),
        dilation: (1, 1),
        same: true,
        act: tflite::Fused::None,
        multiplier: 1,
    };
    if op.options != want {
        return Err(w.error(format!(
            "operator {} (CONV_2D) has options {:?}; expected {want:?}",
            op.index, op.options
        )));
    }
    let ohwi = w.weights(w.input(op, 1)?, &[cout, 3, 3, cin])?;
    let bias = w.weights(w.input(op, 2)?, &[cout])?;
    let hwio = ohwi_to_hwio(&ohwi, cout, 9, cin);
    let y = w.output(op)?;
    let y = if leaky { take_leaky(w, y)? } else { y };
    Ok((y, hwio, bias))
}

/// Takes `MAXIMUM(y, MUL(y, 0.2))`, the authors' LeakyReLU, and returns its output.
fn take_leaky(w: &mut Walk, y: usize) -> Result<usize> {
    let mul = w.consumer_any(y, "MUL")?;
    let alpha = mul.inputs.iter().flatten().find(|&&t| t != y).copied();
    let alpha = alpha.map(|t| w.floats(t)).transpose()?;
    if !matches!(alpha, Some((_, ref v)) if v.len() == 1 && (v[0] - 0.2).abs() < 1e-6) {
        return Err(w.error(format!(
            "operator {} (MUL) after '{}' is not a multiplication by 0.2",
            mul.index,
            w.name(y)
        )));
    }
    let m = w.output(mul)?;
    let max = w.consumer_any(y, "MAXIMUM")?;
    if !max.inputs.contains(&Some(m)) {
        return Err(w.error(format!(
            "operator {} (MAXIMUM) does not take the maximum of '{}' and 0.2 times it",
            max.index,
            w.name(y)
        )));
    }
    w.output(max)
}

/// Takes level `k`'s head (a 1-channel conv on disp-6 `d`, LeakyReLU, a channel slice and
/// the resize to the input size, a graph output); returns the conv's weights and bias.
fn take_head(w: &mut Walk, d: usize, input: Size) -> Result<(Vec<f32>, Vec<f32>)> {
    let (h, weights, bias) = take_conv(w, d, (8, 1, 1), true)?;
    let slice = w.consumer(h, "STRIDED_SLICE", 0)?;
    let sliced = w.output(slice)?;
    let resize = w.consumer(sliced, "RESIZE_BILINEAR", 0)?;
    let legacy = OpOptions::Resize {
        align_corners: false,
        half_pixel_centers: false,
    };
    let size = w.ints(w.input(resize, 1)?)?;
    let out = w.output(resize)?;
    if resize.options != legacy || size != [input.h as i64, input.w as i64] {
        return Err(w.error(format!(
            "operator {} (RESIZE_BILINEAR) is not a TF legacy resize to {}x{}",
            resize.index, input.h, input.w
        )));
    }
    if !w.graph().outputs.contains(&out) {
        return Err(w.error(format!("tensor '{}' is not a graph output", w.name(out))));
    }
    Ok((weights, bias))
}

/// Takes level `k`'s upsampler on disp-6 `d` (h x w): `TRANSPOSE_CONV` 2x2 stride 2 SAME to
/// 2h x 2w x 8, `ADD` of its bias, LeakyReLU. Returns the output, weights and bias.
fn take_upsampler(w: &mut Walk, d: usize) -> Result<(usize, Vec<f32>, Vec<f32>)> {
    let op = w.consumer(d, "TRANSPOSE_CONV", 2)?;
    let same = OpOptions::Conv {
        stride: (2, 2),
        dilation: (1, 1),
        same: true,
        act: tflite::Fused::None,
        multiplier: 1,
    };
    let dims = w.graph().tensor(d).shape.clone();
    let want = [1, 2 * dims[1] as i64, 2 * dims[2] as i64, 8];
    if op.options != same
        || w.ints(w.input(op, 0)?)? != want
        || op.inputs.get(3).is_some_and(Option::is_some)
    {
        return Err(w.error(format!(
            "operator {} (TRANSPOSE_CONV) is not a 2x2 stride-2 SAME upsampling to {want:?} without bias",
            op.index
        )));
    }
    let weights = w.weights(w.input(op, 1)?, &[8, 2, 2, 8])?;
    let t = w.output(op)?;
    let add = w.consumer_any(t, "ADD")?;
    let b = add.inputs.iter().flatten().find(|&&i| i != t).copied();
    let b = b.ok_or_else(|| w.error(format!("operator {} (ADD) has no bias", add.index)))?;
    let bias = w.weights(b, &[8])?;
    let added = w.output(add)?;
    Ok((take_leaky(w, added)?, weights, bias))
}

/// Maps the authors' TFLite export onto this network's tensors, checking every op and its
/// connections on the way.
fn from_tflite(g: &tflite::Graph) -> Result<TensorMap> {
    let mut w = Walk::new(g);
    let input = match g.inputs.as_slice() {
        [i] if matches!(g.tensor(*i).shape.as_slice(), [1, _, _, 3]) => *i,
        _ => return Err(w.error("not a PyDNet v1 graph: its input is not one NHWC RGB image")),
    };
    let dims = &g.tensor(input).shape;
    let size = Size::new(dims[2], dims[1]);
    if !g.ops.iter().any(|o| o.kind == "TRANSPOSE_CONV") {
        return Err(w.error("not a PyDNet v1 graph: it has no transposed convolutions"));
    }
    w.mark(input);
    let mut map = TensorMap::new();
    let features = take_encoder(&mut w, input, &mut map)?;
    let mut up: Option<usize> = None;
    for k in (1..=6).rev() {
        up = take_level(&mut w, (k, features[k]), up, size, &mut map)?;
    }
    w.finish()?;
    Ok(map)
}

/// Adds tensor `<scope>/<suffix>`.
fn put(map: &mut TensorMap, scope: &str, suffix: &str, shape: Vec<usize>, v: Vec<f32>) {
    map.insert(format!("{scope}/{suffix}"), (shape, v));
}

/// Takes the encoder over `input`; returns the input and each level's output.
fn take_encoder(w: &mut Walk, input: usize, map: &mut TensorMap) -> Result<Vec<usize>> {
    let (mut x, mut c) = (input, 3);
    let mut features = vec![input];
    for (k, &co) in (1..=6).zip(&ENCODER) {
        for (part, stride) in [("a", 2), ("b", 1)] {
            let (y, wt, b) = take_conv(w, x, (c, co, stride), true)?;
            let scope = format!("encoder/conv{k}{part}");
            put(map, &scope, "weights", vec![3, 3, c, co], wt);
            put(map, &scope, "biases", vec![co], b);
            (x, c) = (y, co);
        }
        features.push(x);
    }
    Ok(features)
}

/// Takes decoder level `k` over its encoder `features` and the upsampled level below it,
/// `up`; returns its own upsampled output (`None` on level 1). `input` is the graph's size.
fn take_level(
    w: &mut Walk,
    (k, features): (usize, usize),
    up: Option<usize>,
    input: Size,
    map: &mut TensorMap,
) -> Result<Option<usize>> {
    let (mut e, mut cin) = (features, ENCODER[k - 1]);
    if let Some(u) = up {
        e = take_concat(w, e, u)?;
        cin += 8;
    }
    for (layer, co, act) in ESTIMATOR {
        let (y, wt, b) = take_conv(w, e, (cin, co, 1), act == LRELU)?;
        let scope = estimator(k, layer);
        put(map, &scope, "weights", vec![3, 3, cin, co], wt);
        put(map, &scope, "biases", vec![co], b);
        (e, cin) = (y, co);
    }
    let mut next = None;
    if k > 1 {
        let (u, wt, b) = take_upsampler(w, e)?;
        put(
            map,
            &upsampler(k),
            "weights_transposed",
            vec![8, 2, 2, 8],
            wt,
        );
        put(map, &upsampler(k), "biases", vec![8], b);
        next = Some(u);
    }
    // Levels 2 and 3 export side outputs too; they are checked, not imported.
    if k <= 3 {
        let (wt, b) = take_head(w, e, input)?;
        if k == 1 {
            put(map, HEAD, "weights", vec![3, 3, 8, 1], wt);
            put(map, HEAD, "biases", vec![1], b);
        }
    }
    Ok(next)
}

/// Takes the channel concat of features `e` and the upsampled level `u`; returns it.
fn take_concat(w: &mut Walk, e: usize, u: usize) -> Result<usize> {
    let cat = w.consumer(e, "CONCATENATION", 0)?;
    let axis_ok = matches!(cat.options, OpOptions::Concat { axis: 3 | -1, .. });
    if cat.inputs != [Some(e), Some(u)] || !axis_ok {
        return Err(w.error(format!(
            "operator {} (CONCATENATION) does not join '{}' and '{}' along channels",
            cat.index,
            w.name(e),
            w.name(u)
        )));
    }
    w.output(cat)
}

//! The computing layers of a TFLite graph converted from ONNX (FastDepth, the KITTI mobile
//! PyDNet): NCHW activations, explicit PAD before VALID convs, and layout plumbing around
//! every op. [`lower`] reads such a graph op by op in file order and folds the plumbing away
//! (TRANSPOSE, identity SPLIT, QUANTIZE/DEQUANTIZE, a final layout RESHAPE), attaches each
//! PAD to the conv that reads it, and resolves the SHAPE-computed resize sizes; what is left
//! is a list of [`Layer`]s that a network then takes one by one through [`Layers`], checking
//! kinds, kernel sizes, strides, paddings, activations and every connection.

use std::collections::HashMap;

use super::{Fused, OpOptions, Walk};
use crate::error::{Error, Result};
use crate::ops::ResizeMode;
use crate::weights::TensorMap;

/// Zero padding of a value: rows before and after, columns before and after.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Pad {
    /// Rows added at the top.
    pub top: usize,
    /// Rows added at the bottom.
    pub bottom: usize,
    /// Columns added at the left.
    pub left: usize,
    /// Columns added at the right.
    pub right: usize,
}

impl Pad {
    /// `p` on every side (PyTorch's `padding=p`).
    pub const fn all(p: usize) -> Self {
        Pad {
            top: p,
            bottom: p,
            left: p,
            right: p,
        }
    }

    /// One row at the bottom and one column at the right (`ZeroPad2d((0, 1, 0, 1))`, which is
    /// TF SAME for a 2x2 stride-1 kernel).
    pub const AFTER_1: Pad = Pad {
        top: 0,
        bottom: 1,
        left: 0,
        right: 1,
    };

    fn is_zero(self) -> bool {
        self == Pad::default()
    }
}

impl std::fmt::Display for Pad {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if *self == Pad::all(self.top) {
            write!(f, "{}", self.top)
        } else {
            write!(
                f,
                "{} top, {} bottom, {} left, {} right",
                self.top, self.bottom, self.left, self.right
            )
        }
    }
}

/// A value of the graph, whatever layout a tensor holds it in, with the zero padding a PAD
/// added to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Value {
    id: usize,
    pad: Pad,
}

/// The layout of a 4D activation tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    Nchw,
    Nhwc,
}

/// An integer vector computed from a value's shape (the run-time resize size).
#[derive(Clone, Copy, Debug, PartialEq)]
enum ShapeExpr {
    /// SHAPE of value `id`, in `layout`.
    Shape { id: usize, layout: Layout },
    /// `[H, W]` of value `id` times `times`, as floats or as integers.
    Spatial { id: usize, times: f32, float: bool },
}

/// What a tensor of the graph holds while lowering.
#[derive(Clone, Copy, Debug)]
enum Slot {
    Activation(Value, Layout),
    Shape(ShapeExpr),
}

/// One computing layer of the graph.
#[derive(Debug)]
pub enum Layer {
    /// CONV_2D or DEPTHWISE_CONV_2D over a padded value, with PyTorch-layout weights (OIHW;
    /// depthwise `[c, 1, kh, kw]`).
    Conv {
        /// DEPTHWISE_CONV_2D.
        depthwise: bool,
        /// Square kernel size.
        k: usize,
        /// Stride (both axes).
        stride: usize,
        /// The padding of the value it reads.
        pad: Pad,
        /// Fused activation.
        act: Fused,
        /// Shape and values.
        weights: Weights,
        /// Bias.
        bias: Vec<f32>,
        /// The weight and bias tensors of the file (shared by convs that reuse them).
        tensors: (usize, usize),
        /// The value read.
        input: usize,
        /// The value written.
        output: usize,
        /// The weight tensor's name and shape in the file, for errors.
        source: (String, Vec<usize>),
    },
    /// LEAKY_RELU.
    Leaky {
        /// Slope below zero.
        alpha: f32,
        /// The value read.
        input: usize,
        /// The value written.
        output: usize,
    },
    /// A x2 upsampling (RESIZE_NEAREST_NEIGHBOR or RESIZE_BILINEAR).
    Upsample {
        /// How output pixels map to input pixels.
        mode: ResizeMode,
        /// The value read.
        input: usize,
        /// The value written.
        output: usize,
    },
    /// ADD of two values.
    Add {
        /// One side.
        a: usize,
        /// The other.
        b: usize,
        /// The sum.
        output: usize,
    },
    /// CONCATENATION along channels.
    Concat {
        /// The values joined, in order.
        inputs: Vec<usize>,
        /// The result.
        output: usize,
    },
}

/// The layers of a graph and the values of its input (0) and output.
pub struct Lowered {
    /// In file order.
    pub layers: Vec<Layer>,
    /// The value the graph's output holds.
    pub output: usize,
}

/// The ids of the graph's input value.
pub const INPUT: usize = 0;

/// Lowers the graph of `w` to its layers (taking every op; the caller's [`Walk::finish`]
/// then reports any tensor left over). `network` names the network in errors about ops it
/// does not have.
pub fn lower(w: &mut Walk, network: &str) -> Result<Lowered> {
    let g = w.graph();
    let input = match g.inputs.as_slice() {
        [i] if matches!(g.tensor(*i).shape.as_slice(), [1, 3, _, _]) => *i,
        _ => {
            return Err(w.error(format!(
                "not a {network} graph: its input is not one NCHW RGB image"
            )));
        }
    };
    let mut slots: Vec<Option<Slot>> = vec![None; g.tensors.len()];
    slots[input] = Some(Slot::Activation(
        Value {
            id: INPUT,
            pad: Pad::default(),
        },
        Layout::Nchw,
    ));
    w.mark(input);
    let mut next = INPUT + 1;
    let mut layers = Vec::new();
    for op in &g.ops {
        w.take(op.index);
        let at = |slot: usize| -> Result<(usize, Option<Slot>)> {
            let t = w.input(op, slot)?;
            Ok((t, slots[t]))
        };
        let value_of = |slot: usize| -> Result<(Value, Layout)> {
            match at(slot)? {
                (_, Some(Slot::Activation(v, l))) => Ok((v, l)),
                (t, _) => Err(w.error(format!(
                    "operator {} ({}) reads '{}', which is not an activation of the network",
                    op.index,
                    op.kind,
                    w.name(t)
                ))),
            }
        };
        let unpadded = |slot: usize| -> Result<(Value, Layout)> {
            let (v, l) = value_of(slot)?;
            if !v.pad.is_zero() {
                return Err(w.error(format!(
                    "operator {} ({}) reads a padded value; only convolutions read padding",
                    op.index, op.kind
                )));
            }
            Ok((v, l))
        };
        let bad = |what: String| w.error(format!("operator {} ({}) {what}", op.index, op.kind));
        let out = w.output(op)?;
        let mut fresh = || {
            next += 1;
            next - 1
        };
        // A new value, unpadded, that a layer wrote.
        let written = |id: usize, layout: Layout| {
            Slot::Activation(
                Value {
                    id,
                    pad: Pad::default(),
                },
                layout,
            )
        };
        let result = match op.kind.as_str() {
            // Identities here: float graphs of quantized ones, and an ONNX Split into one part
            // (whose inputs are the axis, then the value).
            "QUANTIZE" | "DEQUANTIZE" | "SPLIT" => {
                let (v, l) = value_of(if op.kind == "SPLIT" { 1 } else { 0 })?;
                Slot::Activation(v, l)
            }
            "TRANSPOSE" => {
                let (v, layout) = value_of(0)?;
                let perm = w.ints(w.input(op, 1)?)?;
                match (layout, perm.as_slice()) {
                    (Layout::Nchw, [0, 2, 3, 1]) => Slot::Activation(v, Layout::Nhwc),
                    (Layout::Nhwc, [0, 3, 1, 2]) => Slot::Activation(v, Layout::Nchw),
                    _ => return Err(bad(format!("permutes {layout:?} by {perm:?}"))),
                }
            }
            "RESHAPE" => {
                // Only [1,H,W,1] -> [1,1,H,W]: a layout change since C = 1.
                let (v, layout) = unpadded(0)?;
                let from = &g.tensor(w.input(op, 0)?).shape;
                let to = &g.tensor(out).shape;
                match (layout, from.as_slice(), to.as_slice()) {
                    (Layout::Nhwc, [1, h, wd, 1], [1, 1, h2, w2]) if (h, wd) == (h2, w2) => {
                        Slot::Activation(v, Layout::Nchw)
                    }
                    _ => {
                        return Err(bad(format!(
                            "from {from:?} to {to:?} is not a layout change"
                        )));
                    }
                }
            }
            "PAD" | "PADV2" => {
                let (v, layout) = value_of(0)?;
                let p = w.ints(w.input(op, 1)?)?;
                if op.kind == "PADV2" {
                    let (_, fill) = w.floats(w.input(op, 2)?)?;
                    if fill != [0.0] {
                        return Err(bad(format!("pads with {fill:?}; expected zeros")));
                    }
                }
                // [[n], [c], [h], [w]] before/after pairs in NCHW, [[n], [h], [w], [c]] in NHWC.
                let (hy, wx) = match layout {
                    Layout::Nchw => (4, 6),
                    Layout::Nhwc => (2, 4),
                };
                let others_zero = p.len() == 8
                    && p.iter().enumerate().all(|(i, &q)| {
                        q >= 0 && (q == 0 || i == hy || i == hy + 1 || i == wx || i == wx + 1)
                    });
                if !others_zero || !v.pad.is_zero() {
                    return Err(bad(format!(
                        "pads {p:?}; expected non-negative padding of H and W only"
                    )));
                }
                let pad = Pad {
                    top: p[hy] as usize,
                    bottom: p[hy + 1] as usize,
                    left: p[wx] as usize,
                    right: p[wx + 1] as usize,
                };
                Slot::Activation(Value { id: v.id, pad }, layout)
            }
            "CONV_2D" | "DEPTHWISE_CONV_2D" => {
                let depthwise = op.kind == "DEPTHWISE_CONV_2D";
                let (v, layout) = value_of(0)?;
                let OpOptions::Conv {
                    stride: (sy, sx),
                    dilation: (1, 1),
                    same: false,
                    act,
                    multiplier: 1,
                } = op.options
                else {
                    return Err(bad(format!(
                        "has options {:?}; expected a VALID undilated conv",
                        op.options
                    )));
                };
                if layout != Layout::Nhwc || sy != sx {
                    return Err(bad(format!(
                        "reads {layout:?} or has strides {sy} and {sx}"
                    )));
                }
                let wt = w.input(op, 1)?;
                let (shape, raw) = w.floats(wt)?;
                let (k, weights) = pytorch_layout(depthwise, &shape, &raw).ok_or_else(|| {
                    w.error(format!(
                        "tensor '{}' has shape {shape:?}, which is no square {} kernel",
                        w.name(wt),
                        op.kind
                    ))
                })?;
                let c = weights.0[0];
                let bt = w.input(op, 2)?;
                let bias = w.weights(bt, &[c])?;
                let output = fresh();
                layers.push(Layer::Conv {
                    depthwise,
                    k,
                    stride: sy,
                    pad: v.pad,
                    act,
                    weights,
                    bias,
                    tensors: (wt, bt),
                    input: v.id,
                    output,
                    source: (w.name(wt).to_string(), shape),
                });
                written(output, Layout::Nhwc)
            }
            "LEAKY_RELU" => {
                let (v, layout) = unpadded(0)?;
                let OpOptions::LeakyRelu { alpha } = op.options else {
                    return Err(bad("has no alpha".into()));
                };
                let output = fresh();
                layers.push(Layer::Leaky {
                    alpha,
                    input: v.id,
                    output,
                });
                written(output, layout)
            }
            "SHAPE" => {
                let (v, layout) = unpadded(0)?;
                Slot::Shape(ShapeExpr::Shape { id: v.id, layout })
            }
            "STRIDED_SLICE" => {
                let (_, slot) = at(0)?;
                let begin = w.ints(w.input(op, 1)?)?;
                let end = w.ints(w.input(op, 2)?)?;
                let strides = w.ints(w.input(op, 3)?)?;
                let OpOptions::StridedSlice {
                    begin_mask,
                    end_mask,
                    other_masks: false,
                } = op.options
                else {
                    return Err(bad("has ellipsis, new-axis or shrink masks".into()));
                };
                let from_begin = begin_mask & 1 == 0;
                let to_end = end_mask & 1 == 1;
                // [first, last) of the 4 dims; "to the end" only reaches H and W in NCHW.
                let spatial = |first: i64, last: i64| {
                    from_begin
                        && begin == [first]
                        && strides == [1]
                        && if to_end { last == 4 } else { end == [last] }
                };
                match slot {
                    Some(Slot::Shape(ShapeExpr::Shape { id, layout }))
                        if match layout {
                            Layout::Nchw => spatial(2, 4),
                            Layout::Nhwc => spatial(1, 3),
                        } =>
                    {
                        Slot::Shape(ShapeExpr::Spatial {
                            id,
                            times: 1.0,
                            float: false,
                        })
                    }
                    _ => {
                        return Err(bad(format!(
                            "slices {begin:?}..{end:?} by {strides:?}; expected the [H, W] of a shape"
                        )));
                    }
                }
            }
            "CAST" => match at(0)? {
                (_, Some(Slot::Shape(ShapeExpr::Spatial { id, times, .. }))) => {
                    let float = match g.tensor(out).dtype.as_str() {
                        "FLOAT32" => true,
                        "INT32" | "INT64" => false,
                        other => return Err(bad(format!("casts a shape to {other}"))),
                    };
                    Slot::Shape(ShapeExpr::Spatial { id, times, float })
                }
                _ => return Err(bad("casts something other than a shape".into())),
            },
            "MUL" => {
                let (_, slot) = at(0)?;
                let (_, factor) = w.floats(w.input(op, 1)?)?;
                match (slot, factor.as_slice()) {
                    (
                        Some(Slot::Shape(ShapeExpr::Spatial {
                            id,
                            times,
                            float: true,
                        })),
                        &[fy, fx],
                    ) if fy == fx
                        && op.options == (OpOptions::Elementwise { act: Fused::None }) =>
                    {
                        Slot::Shape(ShapeExpr::Spatial {
                            id,
                            times: times * fy,
                            float: true,
                        })
                    }
                    _ => return Err(bad("is not a scaling of a float [H, W]".into())),
                }
            }
            "RESIZE_NEAREST_NEIGHBOR" | "RESIZE_BILINEAR" => {
                let (v, layout) = unpadded(0)?;
                let (size_t, size) = at(1)?;
                let doubles = match size {
                    Some(Slot::Shape(ShapeExpr::Spatial {
                        id,
                        times,
                        float: false,
                    })) => id == v.id && times == 2.0,
                    _ => {
                        let from = &g.tensor(w.input(op, 0)?).shape;
                        let size = w.ints(size_t)?;
                        from.len() == 4 && size == [2 * from[1] as i64, 2 * from[2] as i64]
                    }
                };
                let OpOptions::Resize {
                    align_corners,
                    half_pixel_centers,
                } = op.options
                else {
                    return Err(bad("has no resize options".into()));
                };
                let mode = match (op.kind.as_str(), align_corners, half_pixel_centers) {
                    // For an exact x2 both of these read source pixel floor(i / 2).
                    ("RESIZE_NEAREST_NEIGHBOR", false, _) => ResizeMode::Nearest,
                    ("RESIZE_BILINEAR", true, false) => ResizeMode::AlignCorners,
                    ("RESIZE_BILINEAR", false, true) => ResizeMode::HalfPixel,
                    ("RESIZE_BILINEAR", false, false) => ResizeMode::TfLegacy,
                    _ => {
                        return Err(bad(format!(
                            "has align_corners {align_corners} and half_pixel_centers {half_pixel_centers}"
                        )));
                    }
                };
                if layout != Layout::Nhwc || !doubles {
                    return Err(bad("is not a x2 upsampling".into()));
                }
                let output = fresh();
                layers.push(Layer::Upsample {
                    mode,
                    input: v.id,
                    output,
                });
                written(output, Layout::Nhwc)
            }
            "ADD" => {
                let ((a, la), (b, lb)) = (unpadded(0)?, unpadded(1)?);
                if la != lb || op.options != (OpOptions::Elementwise { act: Fused::None }) {
                    return Err(bad("is not a plain skip add".into()));
                }
                let output = fresh();
                layers.push(Layer::Add {
                    a: a.id,
                    b: b.id,
                    output,
                });
                written(output, la)
            }
            "CONCATENATION" => {
                let mut inputs = Vec::new();
                let mut layouts = Vec::new();
                for slot in 0..op.inputs.len() {
                    let (v, l) = unpadded(slot)?;
                    inputs.push(v.id);
                    layouts.push(l);
                }
                let joined = match layouts.as_slice() {
                    [first, rest @ ..] if !rest.is_empty() && rest.iter().all(|l| l == first) => {
                        Some(*first)
                    }
                    _ => None,
                };
                let channels = match joined {
                    Some(Layout::Nchw) => [1, -3],
                    _ => [3, -1],
                };
                let axis_ok = matches!(op.options, OpOptions::Concat { axis, act: Fused::None } if channels.contains(&axis));
                let Some(layout) = joined.filter(|_| axis_ok) else {
                    return Err(bad("does not join values along channels".into()));
                };
                let output = fresh();
                layers.push(Layer::Concat { inputs, output });
                written(output, layout)
            }
            other => {
                return Err(w.error(format!(
                    "unexpected operator {} ({other}) for {network}",
                    op.index
                )));
            }
        };
        slots[out] = Some(result);
    }
    let output = match g.outputs.as_slice() {
        [o] => match slots[*o] {
            Some(Slot::Activation(v, _)) if v.pad.is_zero() => Some(v.id),
            _ => None,
        },
        _ => None,
    };
    let output = output.ok_or_else(|| w.error("the graph's output is not the network's"))?;
    Ok(Lowered { layers, output })
}

/// A tensor's shape and values.
type Weights = (Vec<usize>, Vec<f32>);

/// TFLite conv weights in PyTorch's layout, with the kernel size: `[o][kh][kw][i]` to
/// `[o][i][kh][kw]`, depthwise `[1][kh][kw][c]` to `[c][1][kh][kw]`. `None` for a kernel that
/// is not square (or a depthwise one with a multiplier).
fn pytorch_layout(depthwise: bool, shape: &[usize], raw: &[f32]) -> Option<(usize, Weights)> {
    let mut v = vec![0.0; raw.len()];
    match (depthwise, shape) {
        (true, &[1, kh, kw, c]) if kh == kw => {
            for ch in 0..c {
                for t in 0..kh * kw {
                    v[ch * kh * kw + t] = raw[t * c + ch];
                }
            }
            Some((kh, (vec![c, 1, kh, kw], v)))
        }
        (false, &[o, kh, kw, i]) if kh == kw => {
            for oc in 0..o {
                for t in 0..kh * kw {
                    for ic in 0..i {
                        v[(oc * i + ic) * kh * kw + t] = raw[(oc * kh * kw + t) * i + ic];
                    }
                }
            }
            Some((kh, (vec![o, i, kh, kw], v)))
        }
        _ => None,
    }
}

/// A conv a network expects next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvSpec {
    /// Depthwise (else dense).
    pub depthwise: bool,
    /// Square kernel size.
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Padding of the value it reads.
    pub pad: Pad,
    /// Fused activation.
    pub act: Fused,
}

impl ConvSpec {
    /// A dense `k`x`k` conv with `pad` on every side, no fused activation.
    pub const fn dense(k: usize, stride: usize, pad: Pad) -> Self {
        ConvSpec {
            depthwise: false,
            k,
            stride,
            pad,
            act: Fused::None,
        }
    }
}

/// The layers of a graph, consumed in order as a network is matched against them; what is
/// matched becomes the network's tensors, named by the network.
pub struct Layers {
    layers: std::vec::IntoIter<Layer>,
    map: TensorMap,
    label: String,
    /// Channels of each value matched so far.
    channels: HashMap<usize, usize>,
    /// The file's weight and bias tensors behind each name taken, so that a name taken twice
    /// (a shared conv) must come from the same tensors.
    sources: HashMap<String, (usize, usize)>,
    output: usize,
}

impl Layers {
    /// The layers of `lowered`, for a file named `label`, whose input has 3 channels.
    pub fn new(label: &str, lowered: Lowered) -> Self {
        Layers {
            layers: lowered.layers.into_iter(),
            map: TensorMap::new(),
            label: label.to_string(),
            channels: HashMap::from([(INPUT, 3)]),
            sources: HashMap::new(),
            output: lowered.output,
        }
    }

    fn error(&self, problem: String) -> Error {
        Error::checkpoint(&self.label, problem)
    }

    /// Takes the next layer as conv `name` (its tensors `<name>.weight`, OIHW, and
    /// `<name>.bias`) reading value `x`; returns its output. A name taken before must be
    /// the same tensors of the file (one conv the network applies several times).
    pub fn conv(&mut self, name: &str, spec: ConvSpec, x: usize) -> Result<usize> {
        match self.layers.next() {
            Some(Layer::Conv {
                depthwise,
                k,
                stride,
                pad,
                act,
                weights,
                bias,
                tensors,
                input,
                output,
                source,
            }) if (ConvSpec {
                depthwise,
                k,
                stride,
                pad,
                act,
            }) == spec
                && input == x =>
            {
                // OIHW: dense convs read [1] channels; depthwise ones as many as they have.
                let cin = weights.0[if depthwise { 0 } else { 1 }];
                let have = self.channels.get(&x).copied().unwrap_or(cin);
                if cin != have {
                    let expected = if depthwise {
                        format!("1, {k}, {k}, {have}")
                    } else {
                        format!("_, {k}, {k}, {have}")
                    };
                    return Err(Error::TensorShape {
                        file: self.label.clone(),
                        tensor: source.0,
                        found: source.1,
                        expected,
                    });
                }
                self.channels.insert(output, weights.0[0]);
                match self.sources.get(name) {
                    Some(&first) if first != tensors => {
                        return Err(self.error(format!(
                            "conv {name} is applied more than once, but its weights '{}' here are not the ones it had first",
                            source.0
                        )));
                    }
                    Some(_) => {}
                    None => {
                        self.sources.insert(name.to_string(), tensors);
                        self.map
                            .insert(format!("{name}.bias"), (vec![bias.len()], bias));
                        self.map.insert(format!("{name}.weight"), weights);
                    }
                }
                Ok(output)
            }
            other => {
                let kind = if spec.depthwise { "depthwise" } else { "dense" };
                let found = describe(other.as_ref());
                let k = spec.k;
                Err(self.error(format!(
                    "layer {name}: expected a {kind} {k}x{k} conv, stride {}, padding {}, {:?}, reading the layer before; found {found}",
                    spec.stride, spec.pad, spec.act
                )))
            }
        }
    }

    /// Takes the next layer as a LeakyReLU of slope `alpha` on `x` (the output of `after`).
    pub fn leaky(&mut self, after: &str, alpha: f32, x: usize) -> Result<usize> {
        match self.layers.next() {
            Some(Layer::Leaky {
                alpha: a,
                input,
                output,
            }) if input == x && (a - alpha).abs() < 1e-6 => {
                self.same_channels(x, output);
                Ok(output)
            }
            other => {
                let found = describe(other.as_ref());
                Err(self.error(format!(
                    "after {after}: expected a LeakyReLU({alpha}) of it, found {found}"
                )))
            }
        }
    }

    /// Takes the next layer as the x2 upsampling of `x` in `mode`.
    pub fn upsample(&mut self, after: &str, mode: ResizeMode, x: usize) -> Result<usize> {
        match self.layers.next() {
            Some(Layer::Upsample {
                mode: m,
                input,
                output,
            }) if input == x && m == mode => {
                self.same_channels(x, output);
                Ok(output)
            }
            other => {
                let found = describe(other.as_ref());
                Err(self.error(format!(
                    "after {after}: expected a x2 {mode:?} upsampling of it, found {found}"
                )))
            }
        }
    }

    /// Takes the next layer as `x + skip` (`skip.1` names the skip's source).
    pub fn add(&mut self, after: &str, x: usize, skip: (usize, &str)) -> Result<usize> {
        match self.layers.next() {
            Some(Layer::Add { a, b, output }) if (a, b) == (x, skip.0) || (b, a) == (x, skip.0) => {
                let (cx, cs) = (self.channels.get(&x), self.channels.get(&skip.0));
                if cx != cs {
                    return Err(self.error(format!(
                        "after {after}: the skip add meets {cx:?} channels with {cs:?} of {}",
                        skip.1
                    )));
                }
                self.same_channels(x, output);
                Ok(output)
            }
            other => {
                let found = describe(other.as_ref());
                Err(self.error(format!(
                    "after {after}: expected its upsampled output plus the output of {}, found {found}",
                    skip.1
                )))
            }
        }
    }

    /// Takes the next layer as the channel concat of `inputs` in that order, before `what`.
    pub fn concat(&mut self, what: &str, inputs: &[usize]) -> Result<usize> {
        match self.layers.next() {
            Some(Layer::Concat { inputs: i, output }) if i == inputs => {
                let c: Option<usize> = inputs.iter().map(|t| self.channels.get(t)).sum();
                if let Some(c) = c {
                    self.channels.insert(output, c);
                }
                Ok(output)
            }
            other => {
                let found = describe(other.as_ref());
                Err(self.error(format!(
                    "before {what}: expected the concat of the encoder's features and the upsampled level, found {found}"
                )))
            }
        }
    }

    fn same_channels(&mut self, from: usize, to: usize) {
        if let Some(&c) = self.channels.get(&from) {
            self.channels.insert(to, c);
        }
    }

    /// The tensors matched, once every layer is taken and `x` (the network's last output)
    /// is the graph's output.
    pub fn finish(mut self, x: usize, last: &str) -> Result<TensorMap> {
        if let Some(extra) = self.layers.next() {
            return Err(self.error(format!(
                "unexpected layer after {last}: {}",
                describe(Some(&extra))
            )));
        }
        if x != self.output {
            return Err(self.error(format!("the output of {last} is not the graph's output")));
        }
        Ok(self.map)
    }
}

/// A layer in a few words, for errors.
pub fn describe(layer: Option<&Layer>) -> String {
    match layer {
        None => "the end of the graph".into(),
        Some(Layer::Conv {
            depthwise,
            k,
            stride,
            pad,
            act,
            weights,
            ..
        }) => format!(
            "a {} {k}x{k} conv, stride {stride}, padding {pad}, {act:?}, weights {:?}",
            if *depthwise { "depthwise" } else { "dense" },
            weights.0
        ),
        Some(Layer::Leaky { alpha, .. }) => format!("a LeakyReLU({alpha})"),
        Some(Layer::Upsample { mode, .. }) => format!("a x2 {mode:?} upsampling"),
        Some(Layer::Add { .. }) => "an add".into(),
        Some(Layer::Concat { inputs, .. }) => format!("a concat of {} values", inputs.len()),
    }
}

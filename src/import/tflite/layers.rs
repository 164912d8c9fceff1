//! The computing layers of a TFLite graph converted from ONNX (FastDepth, the KITTI mobile
//! PyDNet): NCHW activations, explicit PAD before VALID convs, and layout plumbing around
//! every op. [`lower`] reads such a graph op by op in file order and folds the plumbing away
//! (TRANSPOSE, identity SPLIT, QUANTIZE/DEQUANTIZE, a final layout RESHAPE), attaches each
//! PAD to the conv that reads it, and resolves the SHAPE-computed resize sizes; what is left
//! is a list of [`Layer`]s that a network then takes one by one through [`Layers`], checking
//! kinds, kernel sizes, strides, paddings, activations and every connection.

use std::collections::HashMap;

use super::{Fused, OpInfo, OpOptions, Walk};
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
        /// Its kind, kernel, stride (both axes), padding and activation.
        spec: ConvSpec,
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
    let mut state = State {
        slots: vec![None; g.tensors.len()],
        layers: Vec::new(),
        next: INPUT + 1,
    };
    state.slots[input] = Some(Slot::unpadded(INPUT, Layout::Nchw));
    w.mark(input);
    for op in &g.ops {
        w.take(op.index);
        let out = w.output(op)?;
        let Some(&(_, rule)) = RULES.iter().find(|(kind, _)| *kind == op.kind) else {
            return Err(w.error(format!(
                "unexpected operator {} ({}) for {network}",
                op.index, op.kind
            )));
        };
        let w = &*w;
        let slot = rule(&mut Step {
            w,
            op,
            out,
            state: &mut state,
        })?;
        state.slots[out] = Some(slot);
    }
    let output = match g.outputs.as_slice() {
        [o] => match state.slots[*o] {
            Some(Slot::Activation(v, _)) if v.pad.is_zero() => Some(v.id),
            _ => None,
        },
        _ => None,
    };
    let output = output.ok_or_else(|| w.error("the graph's output is not the network's"))?;
    Ok(Lowered {
        layers: state.layers,
        output,
    })
}

/// What lowering has made so far.
struct State {
    /// What each tensor of the graph holds, once an op has written it.
    slots: Vec<Option<Slot>>,
    /// The layers, in file order.
    layers: Vec<Layer>,
    /// The id of the next value a layer writes.
    next: usize,
}

/// One op being lowered, with what lowering has made before it.
struct Step<'s, 'g> {
    w: &'s Walk<'g>,
    op: &'g OpInfo,
    /// Its output tensor.
    out: usize,
    state: &'s mut State,
}

/// Lowers one op of a kind: what its output tensor holds.
type Rule = fn(&mut Step) -> Result<Slot>;

/// How each op kind is lowered; any other kind is not the network's.
const RULES: [(&str, Rule); 18] = [
    // Plumbing, folded away.
    ("QUANTIZE", identity),
    ("DEQUANTIZE", identity),
    ("SPLIT", identity),
    ("TRANSPOSE", transpose),
    ("RESHAPE", reshape),
    // Padding, attached to the value for the conv that reads it.
    ("PAD", pad),
    ("PADV2", pad),
    // A resize size the graph computes from a value's shape.
    ("SHAPE", shape_of),
    ("STRIDED_SLICE", slice_shape),
    ("CAST", cast_shape),
    ("MUL", scale_shape),
    // The layers.
    ("CONV_2D", conv),
    ("DEPTHWISE_CONV_2D", conv),
    ("LEAKY_RELU", leaky),
    ("RESIZE_NEAREST_NEIGHBOR", upsample),
    ("RESIZE_BILINEAR", upsample),
    ("ADD", add),
    ("CONCATENATION", concat),
];

impl Slot {
    /// Value `id`, without padding, in `layout`.
    fn unpadded(id: usize, layout: Layout) -> Self {
        Slot::Activation(
            Value {
                id,
                pad: Pad::default(),
            },
            layout,
        )
    }
}

impl Step<'_, '_> {
    /// The tensor of input `slot` and what it holds.
    fn at(&self, slot: usize) -> Result<(usize, Option<Slot>)> {
        let t = self.w.input(self.op, slot)?;
        Ok((t, self.state.slots[t]))
    }

    /// The value input `slot` holds, and its layout.
    fn value(&self, slot: usize) -> Result<(Value, Layout)> {
        match self.at(slot)? {
            (_, Some(Slot::Activation(v, l))) => Ok((v, l)),
            (t, _) => Err(self.bad(format!(
                "reads '{}', which is not an activation of the network",
                self.w.name(t)
            ))),
        }
    }

    /// [`Step::value`] of an input that must not be padded.
    fn unpadded(&self, slot: usize) -> Result<(Value, Layout)> {
        let (v, l) = self.value(slot)?;
        if !v.pad.is_zero() {
            return Err(self.bad("reads a padded value; only convolutions read padding"));
        }
        Ok((v, l))
    }

    /// The integer constant of input `slot`.
    fn ints(&self, slot: usize) -> Result<Vec<i64>> {
        self.w.ints(self.w.input(self.op, slot)?)
    }

    /// The float constant of input `slot`.
    fn floats(&self, slot: usize) -> Result<Vec<f32>> {
        Ok(self.w.floats(self.w.input(self.op, slot)?)?.1)
    }

    /// An error about the op.
    fn bad(&self, what: impl std::fmt::Display) -> Error {
        self.w.error(format!(
            "operator {} ({}) {what}",
            self.op.index, self.op.kind
        ))
    }

    /// Adds the layer `make` gives for the id of the value it writes; returns that value,
    /// unpadded in `layout`.
    fn emit(&mut self, layout: Layout, make: impl FnOnce(usize) -> Layer) -> Slot {
        let id = self.state.next;
        self.state.next += 1;
        self.state.layers.push(make(id));
        Slot::unpadded(id, layout)
    }
}

/// QUANTIZE and DEQUANTIZE (in float graphs of quantized ones) and an ONNX Split into one
/// part (whose inputs are the axis, then the value): identities.
fn identity(s: &mut Step) -> Result<Slot> {
    let (v, l) = s.value(if s.op.kind == "SPLIT" { 1 } else { 0 })?;
    Ok(Slot::Activation(v, l))
}

/// TRANSPOSE between NCHW and NHWC.
fn transpose(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.value(0)?;
    let perm = s.ints(1)?;
    match (layout, perm.as_slice()) {
        (Layout::Nchw, [0, 2, 3, 1]) => Ok(Slot::Activation(v, Layout::Nhwc)),
        (Layout::Nhwc, [0, 3, 1, 2]) => Ok(Slot::Activation(v, Layout::Nchw)),
        _ => Err(s.bad(format!("permutes {layout:?} by {perm:?}"))),
    }
}

/// RESHAPE, only [1,H,W,1] -> [1,1,H,W]: a layout change since C = 1.
fn reshape(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.unpadded(0)?;
    let g = s.w.graph();
    let from = &g.tensor(s.w.input(s.op, 0)?).shape;
    let to = &g.tensor(s.out).shape;
    match (layout, from.as_slice(), to.as_slice()) {
        (Layout::Nhwc, [1, h, wd, 1], [1, 1, h2, w2]) if (h, wd) == (h2, w2) => {
            Ok(Slot::Activation(v, Layout::Nchw))
        }
        _ => Err(s.bad(format!("from {from:?} to {to:?} is not a layout change"))),
    }
}

/// PAD, or PADV2 with zeros, of H and W.
fn pad(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.value(0)?;
    let p = s.ints(1)?;
    if s.op.kind == "PADV2" {
        let fill = s.floats(2)?;
        if fill != [0.0] {
            return Err(s.bad(format!("pads with {fill:?}; expected zeros")));
        }
    }
    match spatial_pad(&p, layout) {
        Some(pad) if v.pad.is_zero() => Ok(Slot::Activation(Value { id: v.id, pad }, layout)),
        _ => Err(s.bad(format!(
            "pads {p:?}; expected non-negative padding of H and W only"
        ))),
    }
}

/// The padding that TFLite paddings `p` of a 4D value add to H and W, or `None` unless they
/// pad only those, by amounts that are not negative.
fn spatial_pad(p: &[i64], layout: Layout) -> Option<Pad> {
    // [[n], [c], [h], [w]] before/after pairs in NCHW, [[n], [h], [w], [c]] in NHWC.
    let (hy, wx) = match layout {
        Layout::Nchw => (4, 6),
        Layout::Nhwc => (2, 4),
    };
    let others_zero = p.len() == 8
        && p.iter()
            .enumerate()
            .all(|(i, &q)| q >= 0 && (q == 0 || i == hy || i == hy + 1 || i == wx || i == wx + 1));
    others_zero.then(|| Pad {
        top: p[hy] as usize,
        bottom: p[hy + 1] as usize,
        left: p[wx] as usize,
        right: p[wx + 1] as usize,
    })
}

/// SHAPE of a value.
fn shape_of(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.unpadded(0)?;
    Ok(Slot::Shape(ShapeExpr::Shape { id: v.id, layout }))
}

/// STRIDED_SLICE of a shape to its [H, W].
fn slice_shape(s: &mut Step) -> Result<Slot> {
    let (_, slot) = s.at(0)?;
    let (begin, end, strides) = (s.ints(1)?, s.ints(2)?, s.ints(3)?);
    let OpOptions::StridedSlice {
        begin_mask,
        end_mask,
        other_masks: false,
    } = s.op.options
    else {
        return Err(s.bad("has ellipsis, new-axis or shrink masks"));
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
            Ok(Slot::Shape(ShapeExpr::Spatial {
                id,
                times: 1.0,
                float: false,
            }))
        }
        _ => Err(s.bad(format!(
            "slices {begin:?}..{end:?} by {strides:?}; expected the [H, W] of a shape"
        ))),
    }
}

/// CAST of an [H, W] to floats or integers.
fn cast_shape(s: &mut Step) -> Result<Slot> {
    let (_, Some(Slot::Shape(ShapeExpr::Spatial { id, times, .. }))) = s.at(0)? else {
        return Err(s.bad("casts something other than a shape"));
    };
    let float = match s.w.graph().tensor(s.out).dtype.as_str() {
        "FLOAT32" => true,
        "INT32" | "INT64" => false,
        other => return Err(s.bad(format!("casts a shape to {other}"))),
    };
    Ok(Slot::Shape(ShapeExpr::Spatial { id, times, float }))
}

/// MUL of a float [H, W] by one factor for both.
fn scale_shape(s: &mut Step) -> Result<Slot> {
    let (_, slot) = s.at(0)?;
    let factor = s.floats(1)?;
    let plain = s.op.options == (OpOptions::Elementwise { act: Fused::None });
    match (slot, factor.as_slice()) {
        (
            Some(Slot::Shape(ShapeExpr::Spatial {
                id,
                times,
                float: true,
            })),
            &[fy, fx],
        ) if fy == fx && plain => Ok(Slot::Shape(ShapeExpr::Spatial {
            id,
            times: times * fy,
            float: true,
        })),
        _ => Err(s.bad("is not a scaling of a float [H, W]")),
    }
}

/// CONV_2D or DEPTHWISE_CONV_2D: VALID and undilated over an NHWC value (padded by the PAD
/// before it), its weights turned to PyTorch's layout.
fn conv(s: &mut Step) -> Result<Slot> {
    let depthwise = s.op.kind == "DEPTHWISE_CONV_2D";
    let (v, layout) = s.value(0)?;
    let OpOptions::Conv {
        stride: (sy, sx),
        dilation: (1, 1),
        same: false,
        act,
        multiplier: 1,
    } = s.op.options
    else {
        return Err(s.bad(format!(
            "has options {:?}; expected a VALID undilated conv",
            s.op.options
        )));
    };
    if layout != Layout::Nhwc || sy != sx {
        return Err(s.bad(format!("reads {layout:?} or has strides {sy} and {sx}")));
    }
    let w = s.w;
    let wt = w.input(s.op, 1)?;
    let (shape, raw) = w.floats(wt)?;
    let (k, weights) = pytorch_layout(depthwise, &shape, &raw).ok_or_else(|| {
        w.error(format!(
            "tensor '{}' has shape {shape:?}, which is no square {} kernel",
            w.name(wt),
            s.op.kind
        ))
    })?;
    let bt = w.input(s.op, 2)?;
    let bias = w.weights(bt, &[weights.0[0]])?;
    let source = (w.name(wt).to_string(), shape);
    let spec = ConvSpec {
        depthwise,
        k,
        stride: sy,
        pad: v.pad,
        act,
    };
    Ok(s.emit(Layout::Nhwc, move |output| Layer::Conv {
        spec,
        weights,
        bias,
        tensors: (wt, bt),
        input: v.id,
        output,
        source,
    }))
}

/// LEAKY_RELU.
fn leaky(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.unpadded(0)?;
    let OpOptions::LeakyRelu { alpha } = s.op.options else {
        return Err(s.bad("has no alpha"));
    };
    Ok(s.emit(layout, |output| Layer::Leaky {
        alpha,
        input: v.id,
        output,
    }))
}

/// RESIZE_NEAREST_NEIGHBOR or RESIZE_BILINEAR of an NHWC value to twice its size.
fn upsample(s: &mut Step) -> Result<Slot> {
    let (v, layout) = s.unpadded(0)?;
    let doubles = doubles(s, v)?;
    let OpOptions::Resize {
        align_corners,
        half_pixel_centers,
    } = s.op.options
    else {
        return Err(s.bad("has no resize options"));
    };
    let mode = match (s.op.kind.as_str(), align_corners, half_pixel_centers) {
        // For an exact x2 both of these read source pixel floor(i / 2).
        ("RESIZE_NEAREST_NEIGHBOR", false, _) => ResizeMode::Nearest,
        ("RESIZE_BILINEAR", true, false) => ResizeMode::AlignCorners,
        ("RESIZE_BILINEAR", false, true) => ResizeMode::HalfPixel,
        ("RESIZE_BILINEAR", false, false) => ResizeMode::TfLegacy,
        _ => {
            return Err(s.bad(format!(
                "has align_corners {align_corners} and half_pixel_centers {half_pixel_centers}"
            )));
        }
    };
    if layout != Layout::Nhwc || !doubles {
        return Err(s.bad("is not a x2 upsampling"));
    }
    Ok(s.emit(Layout::Nhwc, |output| Layer::Upsample {
        mode,
        input: v.id,
        output,
    }))
}

/// Whether the size a resize of `v` reads is twice `v`'s [H, W]: computed from its shape,
/// or a constant.
fn doubles(s: &Step, v: Value) -> Result<bool> {
    let (size_t, size) = s.at(1)?;
    if let Some(Slot::Shape(ShapeExpr::Spatial {
        id,
        times,
        float: false,
    })) = size
    {
        return Ok(id == v.id && times == 2.0);
    }
    let from = &s.w.graph().tensor(s.w.input(s.op, 0)?).shape;
    let size = s.w.ints(size_t)?;
    Ok(from.len() == 4 && size == [2 * from[1] as i64, 2 * from[2] as i64])
}

/// ADD of two values in the same layout.
fn add(s: &mut Step) -> Result<Slot> {
    let ((a, la), (b, lb)) = (s.unpadded(0)?, s.unpadded(1)?);
    if la != lb || s.op.options != (OpOptions::Elementwise { act: Fused::None }) {
        return Err(s.bad("is not a plain skip add"));
    }
    Ok(s.emit(la, |output| Layer::Add {
        a: a.id,
        b: b.id,
        output,
    }))
}

/// CONCATENATION of values of one layout along channels.
fn concat(s: &mut Step) -> Result<Slot> {
    let mut inputs = Vec::new();
    let mut layouts = Vec::new();
    for slot in 0..s.op.inputs.len() {
        let (v, l) = s.unpadded(slot)?;
        inputs.push(v.id);
        layouts.push(l);
    }
    let joined = match layouts.as_slice() {
        [first, rest @ ..] if !rest.is_empty() && rest.iter().all(|l| l == first) => Some(*first),
        _ => None,
    };
    let channels = match joined {
        Some(Layout::Nchw) => [1, -3],
        _ => [3, -1],
    };
    let axis_ok = matches!(s.op.options, OpOptions::Concat { axis, act: Fused::None } if channels.contains(&axis));
    let Some(layout) = joined.filter(|_| axis_ok) else {
        return Err(s.bad("does not join values along channels"));
    };
    Ok(s.emit(layout, |output| Layer::Concat { inputs, output }))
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

impl std::fmt::Display for ConvSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = if self.depthwise { "depthwise" } else { "dense" };
        let k = self.k;
        write!(
            f,
            "a {kind} {k}x{k} conv, stride {}, padding {}, {:?}",
            self.stride, self.pad, self.act
        )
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
                spec: found,
                weights,
                bias,
                tensors,
                input,
                output,
                source,
            }) if found == spec && input == x => {
                self.check_channels(x, spec, &weights.0, &source)?;
                self.channels.insert(output, weights.0[0]);
                self.record(name, tensors, &source.0, weights, bias)?;
                Ok(output)
            }
            other => {
                let found = describe(other.as_ref());
                Err(self.error(format!(
                    "layer {name}: expected {spec}, reading the layer before; found {found}"
                )))
            }
        }
    }

    /// Checks that a conv of `spec` with (OIHW) weights of `shape` reads as many channels
    /// as value `x` has; `source` is its weight tensor in the file.
    fn check_channels(
        &self,
        x: usize,
        spec: ConvSpec,
        shape: &[usize],
        source: &(String, Vec<usize>),
    ) -> Result<()> {
        // OIHW: dense convs read [1] channels; depthwise ones as many as they have.
        let cin = shape[if spec.depthwise { 0 } else { 1 }];
        let have = self.channels.get(&x).copied().unwrap_or(cin);
        if cin == have {
            return Ok(());
        }
        let k = spec.k;
        let expected = if spec.depthwise {
            format!("1, {k}, {k}, {have}")
        } else {
            format!("_, {k}, {k}, {have}")
        };
        Err(Error::TensorShape {
            file: self.label.clone(),
            tensor: source.0.clone(),
            found: source.1.clone(),
            expected,
        })
    }

    /// Records conv `name`'s tensors, the file's `tensors` (weights named `file_name`), the
    /// first time the name is taken; a later take must be of the same tensors.
    fn record(
        &mut self,
        name: &str,
        tensors: (usize, usize),
        file_name: &str,
        weights: Weights,
        bias: Vec<f32>,
    ) -> Result<()> {
        match self.sources.get(name) {
            Some(&first) if first != tensors => Err(self.error(format!(
                "conv {name} is applied more than once, but its weights '{file_name}' here are not the ones it had first"
            ))),
            Some(_) => Ok(()),
            None => {
                self.sources.insert(name.to_string(), tensors);
                self.map
                    .insert(format!("{name}.bias"), (vec![bias.len()], bias));
                self.map.insert(format!("{name}.weight"), weights);
                Ok(())
            }
        }
    }

    /// Takes the next layer as a LeakyReLU of slope `alpha` on `x` (the output of `after`).
    pub fn leaky(&mut self, after: &str, alpha: f32, x: usize) -> Result<usize> {
        self.channelwise(
            x,
            |layer| match *layer {
                Layer::Leaky {
                    alpha: a,
                    input,
                    output,
                } if input == x && (a - alpha).abs() < 1e-6 => Some(output),
                _ => None,
            },
            || format!("after {after}: expected a LeakyReLU({alpha}) of it"),
        )
    }

    /// Takes the next layer as the x2 upsampling of `x` in `mode`.
    pub fn upsample(&mut self, after: &str, mode: ResizeMode, x: usize) -> Result<usize> {
        self.channelwise(
            x,
            |layer| match *layer {
                Layer::Upsample {
                    mode: m,
                    input,
                    output,
                } if input == x && m == mode => Some(output),
                _ => None,
            },
            || format!("after {after}: expected a x2 {mode:?} upsampling of it"),
        )
    }

    /// Takes the next layer, which keeps the channels of `x`, where `take` gives its output;
    /// else fails with what was `expected` and what was found.
    fn channelwise(
        &mut self,
        x: usize,
        take: impl FnOnce(&Layer) -> Option<usize>,
        expected: impl FnOnce() -> String,
    ) -> Result<usize> {
        let next = self.layers.next();
        match next.as_ref().and_then(take) {
            Some(output) => {
                self.same_channels(x, output);
                Ok(output)
            }
            None => Err(self.error(format!("{}, found {}", expected(), describe(next.as_ref())))),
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
        Some(Layer::Conv { spec, weights, .. }) => format!("{spec}, weights {:?}", weights.0),
        Some(Layer::Leaky { alpha, .. }) => format!("a LeakyReLU({alpha})"),
        Some(Layer::Upsample { mode, .. }) => format!("a x2 {mode:?} upsampling"),
        Some(Layer::Add { .. }) => "an add".into(),
        Some(Layer::Concat { inputs, .. }) => format!("a concat of {} values", inputs.len()),
    }
}

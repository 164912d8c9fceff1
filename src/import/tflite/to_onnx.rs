//! A TensorFlow-made TFLite graph (NHWC, SAME or VALID padding, fused activations) rewritten
//! as ONNX nodes, so that one generic lowering ([`crate::import::onnx::lower`]) runs both
//! formats: the engine is HWC, so NHWC needs no transposes, only the constants re-laid (conv
//! weights OHWI to OIHW, per-channel vectors to `[1, C, 1, 1]`). Tensor names become value
//! and node names, so reports name layers as the file does. TF's LeakyReLU export
//! (`MAXIMUM(y, MUL(y, a))`) becomes one LeakyRelu. Graphs converted from ONNX (NCHW inside
//! TRANSPOSEs) are followed tensor by tensor: between the TRANSPOSEs a tensor's axes are
//! NCHW, so those TRANSPOSEs are Identities and the ops between them take their axes as NCHW.
//! Any op not listed here is one error naming the operator.

use std::collections::HashMap;

use super::{Constant, Fused, Graph, OpInfo, OpOptions};
use crate::error::{Error, Result};
use crate::import::onnx::build::{float_attr, int_attr, ints_attr, text_attr};
use crate::import::onnx::proto::{AttributeProto, NodeProto};
use crate::import::onnx::{Data, Dim, OnnxModel, Port, Value};

/// The ops [`to_onnx`] rewrites.
pub const REWRITTEN: &[&str] = &[
    "ADD",
    "AVERAGE_POOL_2D",
    "CAST",
    "CONCATENATION",
    "CONV_2D",
    "DEPTHWISE_CONV_2D",
    "DEPTH_TO_SPACE",
    "DEQUANTIZE",
    "DIV",
    "ELU",
    "HARD_SWISH",
    "LEAKY_RELU",
    "LOGISTIC",
    "MAXIMUM",
    "MAX_POOL_2D",
    "MEAN",
    "MIRROR_PAD",
    "MUL",
    "PAD",
    "PADV2",
    "PRELU",
    "QUANTIZE",
    "RELU",
    "RELU6",
    "RESHAPE",
    "RESIZE_BILINEAR",
    "RESIZE_NEAREST_NEIGHBOR",
    "SHAPE",
    "SPLIT",
    "STRIDED_SLICE",
    "SUB",
    "TANH",
    "TRANSPOSE",
    "TRANSPOSE_CONV",
];

/// The ops that read and write NHWC only (their options, weights or sizes are NHWC's).
const NHWC_ONLY: &[&str] = &[
    "AVERAGE_POOL_2D",
    "CONV_2D",
    "DEPTHWISE_CONV_2D",
    "DEPTH_TO_SPACE",
    "MAX_POOL_2D",
    "MEAN",
    "PRELU",
    "RESIZE_BILINEAR",
    "RESIZE_NEAREST_NEIGHBOR",
    "STRIDED_SLICE",
    "TRANSPOSE_CONV",
];

struct Rewrite<'g> {
    g: &'g Graph,
    nodes: Vec<NodeProto>,
    inits: HashMap<String, Value>,
    /// Readers of each tensor, for the LeakyReLU pattern.
    readers: Vec<usize>,
    /// MULs taken into a LeakyRelu.
    skipped: Vec<bool>,
    /// Tensors whose name another tensor shares (named with their index too).
    shared: Vec<bool>,
    /// Tensors whose TFLite axes are N, C, H, W (an ONNX-made graph between its TRANSPOSEs);
    /// the engine's data is HWC either way, so such a TRANSPOSE is an Identity.
    nchw: Vec<bool>,
}

impl Rewrite<'_> {
    fn name(&self, t: usize) -> String {
        let name = &self.g.tensors[t].name;
        if self.shared[t] {
            format!("{name}#{t}")
        } else {
            name.clone()
        }
    }

    fn error(&self, op: &OpInfo, problem: impl std::fmt::Display) -> Error {
        Error::checkpoint(
            &self.g.label,
            format!("operator {} ({}): {problem}", op.index, op.kind),
        )
    }

    fn input(&self, op: &OpInfo, slot: usize) -> Result<usize> {
        op.inputs
            .get(slot)
            .copied()
            .flatten()
            .ok_or_else(|| self.error(op, format!("input {slot} is missing")))
    }

    /// The float constant at `op`'s input `slot`, with its TFLite shape.
    fn floats(&self, op: &OpInfo, slot: usize) -> Result<(Vec<usize>, Vec<f32>)> {
        let t = &self.g.tensors[self.input(op, slot)?];
        match &t.constant {
            Some(Constant::Floats(v)) if v.len() == t.shape.iter().product::<usize>() => {
                Ok((t.shape.clone(), v.clone()))
            }
            Some(Constant::Floats(v)) => Err(self.error(
                op,
                format!(
                    "constant '{}' of shape {:?} holds {} values",
                    t.name,
                    t.shape,
                    v.len()
                ),
            )),
            _ => Err(self.error(op, format!("input '{}' is not a float constant", t.name))),
        }
    }

    fn is_constant(&self, t: usize) -> bool {
        self.g.tensors[t].constant.is_some()
    }

    fn constant(&mut self, what: &str, dims: Vec<usize>, v: Vec<f32>) -> String {
        let name = format!("{what}#{}", self.inits.len());
        self.inits.insert(
            name.clone(),
            Value {
                dims,
                data: Data::F32(v),
            },
        );
        name
    }

    fn node(&mut self, kind: &str, inputs: Vec<String>, out: String, attrs: Vec<AttributeProto>) {
        self.named_node(out.clone(), kind, inputs, out, attrs);
    }

    /// A node called `name` (the kernel's name in reports) writing `out`.
    fn named_node(
        &mut self,
        name: String,
        kind: &str,
        inputs: Vec<String>,
        out: String,
        attrs: Vec<AttributeProto>,
    ) {
        self.nodes.push(NodeProto {
            name: Some(name),
            op_type: Some(kind.into()),
            input: inputs,
            output: vec![out],
            attribute: attrs,
            ..Default::default()
        });
    }

    /// `Clip(x, 0, 6)` called `name`, writing `out`.
    fn relu6(&mut self, name: String, x: String, out: String) {
        let lo = self.constant("zero", vec![], vec![0.0]);
        let hi = self.constant("six", vec![], vec![6.0]);
        self.named_node(name, "Clip", vec![x, lo, hi], out, vec![]);
    }

    /// `op`'s node writing `out`, then its fused activation.
    fn with_act(
        &mut self,
        op: &OpInfo,
        kind: &str,
        inputs: Vec<String>,
        attrs: Vec<AttributeProto>,
        act: Fused,
    ) -> Result<()> {
        let out = self.name(op.outputs[0]);
        let pre = match act {
            Fused::None => out.clone(),
            _ => format!("{out}/pre_act"),
        };
        // The op keeps the TFLite tensor's name (its kernel, with the activation fused, is
        // what reports list); the activation node is named after it.
        self.named_node(out.clone(), kind, inputs, pre.clone(), attrs);
        match act {
            Fused::None => {}
            Fused::Relu => self.named_node(format!("{out}/relu"), "Relu", vec![pre], out, vec![]),
            Fused::Relu6 => self.relu6(format!("{out}/relu6"), pre, out),
            Fused::Other(c) => {
                return Err(self.error(op, format!("fused activation {c} is not supported")));
            }
        }
        Ok(())
    }

    fn conv(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::Conv {
            stride,
            dilation,
            same,
            act,
            multiplier,
        } = op.options
        else {
            return Err(self.error(op, "has no conv options"));
        };
        let x = self.name(self.input(op, 0)?);
        let (dims, w) = self.floats(op, 1)?;
        let &[a, kh, kw, b] = dims.as_slice() else {
            return Err(self.error(op, format!("weights of shape {dims:?}; expected 4-D")));
        };
        let depthwise = op.kind == "DEPTHWISE_CONV_2D";
        if depthwise && (a != 1 || multiplier == 0 || b % multiplier != 0) {
            return Err(self.error(op, format!("weights of shape {dims:?} with multiplier {multiplier}; expected [1, kh, kw, channels * multiplier]")));
        }
        // OHWI (depthwise: 1, H, W, C * multiplier) -> OIHW.
        let (cout, cin_g) = if depthwise { (b, 1) } else { (a, b) };
        let mut oihw = vec![0.0; w.len()];
        for o in 0..cout {
            for y in 0..kh {
                for xx in 0..kw {
                    for i in 0..cin_g {
                        let src = if depthwise {
                            (y * kw + xx) * b + o
                        } else {
                            ((o * kh + y) * kw + xx) * b + i
                        };
                        oihw[((o * cin_g + i) * kh + y) * kw + xx] = w[src];
                    }
                }
            }
        }
        let w = self.constant("weights", vec![cout, cin_g, kh, kw], oihw);
        let mut inputs = vec![x, w];
        if op.inputs.get(2).copied().flatten().is_some() {
            let (_, bias) = self.floats(op, 2)?;
            inputs.push(self.constant("bias", vec![bias.len()], bias));
        }
        let mut attrs = vec![
            ints_attr("strides", &[stride.0 as i64, stride.1 as i64]),
            ints_attr("dilations", &[dilation.0 as i64, dilation.1 as i64]),
            text_attr("auto_pad", if same { "SAME_UPPER" } else { "VALID" }),
        ];
        if depthwise {
            attrs.push(int_attr("group", (cout / multiplier.max(1)) as i64));
        }
        self.with_act(op, "Conv", inputs, attrs, act)
    }

    fn transpose_conv(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::Conv {
            stride, same, act, ..
        } = op.options
        else {
            return Err(self.error(op, "has no conv options"));
        };
        let shape = match &self.g.tensors[self.input(op, 0)?].constant {
            Some(Constant::Ints(v)) if v.len() == 4 => v.clone(),
            _ => return Err(self.error(op, "its output shape is not a constant of 4 values")),
        };
        let (dims, w) = self.floats(op, 1)?;
        let &[o, kh, kw, i] = dims.as_slice() else {
            return Err(self.error(op, format!("weights of shape {dims:?}; expected 4-D")));
        };
        // OHWI -> ONNX's [in, out, kh, kw].
        let mut iohw = vec![0.0; w.len()];
        for oo in 0..o {
            for t in 0..kh * kw {
                for ii in 0..i {
                    iohw[(ii * o + oo) * kh * kw + t] = w[(oo * kh * kw + t) * i + ii];
                }
            }
        }
        let x = self.name(self.input(op, 2)?);
        let w = self.constant("weights", vec![i, o, kh, kw], iohw);
        let mut inputs = vec![x, w];
        if op.inputs.get(3).copied().flatten().is_some() {
            let (_, bias) = self.floats(op, 3)?;
            inputs.push(self.constant("bias", vec![bias.len()], bias));
        }
        let mut attrs = vec![
            ints_attr("strides", &[stride.0 as i64, stride.1 as i64]),
            text_attr("auto_pad", if same { "SAME_UPPER" } else { "VALID" }),
        ];
        // SAME's output is the input times the stride: left to ONNX's rule, so it follows the
        // input at any size; any other output shape stays as the file gives it.
        let input = &self.g.tensors[self.input(op, 2)?].shape;
        let scaled = input.len() == 4
            && shape[1] == (input[1] * stride.0) as i64
            && shape[2] == (input[2] * stride.1) as i64;
        if !(same && scaled) {
            attrs.push(ints_attr("output_shape", &shape[1..3]));
        }
        self.with_act(op, "ConvTranspose", inputs, attrs, act)
    }

    /// ADD, SUB, MUL, DIV: a constant operand as a scalar or `[1, C, 1, 1]`.
    fn arithmetic(&mut self, op: &OpInfo) -> Result<()> {
        let act = match op.options {
            OpOptions::Elementwise { act } => act,
            _ => Fused::None,
        };
        let mut inputs = Vec::new();
        for slot in 0..2 {
            let t = self.input(op, slot)?;
            if self.is_constant(t) {
                let (dims, v) = self.floats(op, slot)?;
                // Per channel: one axis of C, the last (NHWC) or the fourth from the end
                // (NCHW, [C, 1, 1] or [1, C, 1, 1]).
                let other = self.input(op, 1 - slot)?;
                if self.g.tensors[other].shape.len() != 4 {
                    // Shape arithmetic: the constant as it is.
                    inputs.push(self.constant("k", dims, v));
                    continue;
                }
                let channel_axis = if self.nchw[other] { 2 } else { 0 };
                let per_channel = dims.len() <= 1
                    || (dims.len() > channel_axis
                        && dims
                            .iter()
                            .rev()
                            .enumerate()
                            .all(|(i, &d)| i == channel_axis || d == 1));
                let d = if v.len() == 1 {
                    vec![]
                } else if per_channel {
                    vec![1, v.len(), 1, 1]
                } else {
                    return Err(self.error(
                        op,
                        format!("constant of shape {dims:?} is neither a scalar nor per channel"),
                    ));
                };
                inputs.push(self.constant("k", d, v));
            } else {
                inputs.push(self.name(t));
            }
        }
        let kind = match op.kind.as_str() {
            "ADD" => "Add",
            "SUB" => "Sub",
            "MUL" => "Mul",
            _ => "Div",
        };
        self.with_act(op, kind, inputs, vec![], act)
    }

    /// The LeakyReLU `op` is, if it is TF's `MAXIMUM(y, MUL(y, a))` (either order, the MUL
    /// read by nothing else): `y`, `a` and the MUL's index.
    fn leaky(&self, op: &OpInfo) -> Option<(usize, f32, usize)> {
        let (a, b) = (op.inputs.first().copied()??, op.inputs.get(1).copied()??);
        [(a, b), (b, a)].into_iter().find_map(|(y, m)| {
            let mul = self
                .g
                .ops
                .iter()
                .find(|o| o.kind == "MUL" && o.outputs.first() == Some(&m))?;
            let ins: Vec<usize> = mul.inputs.iter().flatten().copied().collect();
            let k = *ins.iter().find(|&&t| t != y)?;
            match &self.g.tensors[k].constant {
                Some(Constant::Floats(v))
                    if ins.contains(&y) && self.readers[m] == 1 && v.len() == 1 =>
                {
                    Some((y, v[0], mul.index))
                }
                _ => None,
            }
        })
    }

    fn maximum(&mut self, op: &OpInfo) -> Result<()> {
        let (y, alpha, _) = self
            .leaky(op)
            .ok_or_else(|| self.error(op, "is not MAXIMUM(y, MUL(y, a)) (a LeakyReLU)"))?;
        let out = self.name(op.outputs[0]);
        self.node(
            "LeakyRelu",
            vec![self.name(y)],
            out,
            vec![float_attr("alpha", alpha)],
        );
        Ok(())
    }

    fn resize(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::Resize {
            align_corners,
            half_pixel_centers,
        } = op.options
        else {
            return Err(self.error(op, "has no resize options"));
        };
        let x = self.input(op, 0)?;
        let c = *self.g.tensors[x].shape.last().unwrap_or(&0);
        let size_t = self.input(op, 1)?;
        let sizes = format!("sizes#{}", self.inits.len());
        let mut scales = String::new();
        let whole = |n: i64, d: usize| (d > 0 && n > 0 && n % d as i64 == 0).then(|| n / d as i64);
        match (
            &self.g.tensors[size_t].constant,
            &self.g.tensors[x].shape[..],
        ) {
            // An integer factor of the file's size is that factor at any input size.
            (Some(Constant::Ints(v)), &[1, h, w, _])
                if v.len() == 2 && whole(v[0], h).is_some() && whole(v[1], w).is_some() =>
            {
                let f = |n: i64, d: usize| n as f32 / d as f32;
                scales = self.constant("scales", vec![4], vec![1.0, 1.0, f(v[0], h), f(v[1], w)]);
            }
            (Some(Constant::Ints(v)), _) if v.len() == 2 => {
                self.inits
                    .insert(sizes.clone(), Value::ints(vec![1, c as i64, v[0], v[1]]));
            }
            (Some(_), _) => return Err(self.error(op, "its size is not a constant [H, W]")),
            (None, _) => {
                // Computed from a shape (an ONNX export's Upsample): [1, C] then the size,
                // folded by the lowering once the input size is known.
                let nc = format!("batch_channels#{}", self.inits.len());
                self.inits
                    .insert(nc.clone(), Value::ints(vec![1, c as i64]));
                let hw = format!("{sizes}/hw");
                self.node(
                    "Cast",
                    vec![self.name(size_t)],
                    hw.clone(),
                    vec![int_attr("to", 7)],
                );
                self.node(
                    "Concat",
                    vec![nc, hw],
                    sizes.clone(),
                    vec![int_attr("axis", 0)],
                );
            }
        }
        let linear = op.kind == "RESIZE_BILINEAR";
        // TF's rules: legacy is asymmetric (nearest floors), half-pixel nearest floors
        // (x + 0.5) * scale (half_pixel rounding halves up), align_corners nearest rounds.
        let coord = match (align_corners, half_pixel_centers) {
            (true, _) => "align_corners",
            (false, true) => "half_pixel",
            (false, false) => "asymmetric",
        };
        let nearest = if align_corners || half_pixel_centers {
            "round_prefer_ceil"
        } else {
            "floor"
        };
        let mut attrs = vec![
            text_attr("mode", if linear { "linear" } else { "nearest" }),
            text_attr("coordinate_transformation_mode", coord),
        ];
        if !linear {
            attrs.push(text_attr("nearest_mode", nearest));
        }
        let out = self.name(op.outputs[0]);
        let inputs = if scales.is_empty() {
            vec![self.name(x), String::new(), String::new(), sizes]
        } else {
            vec![self.name(x), String::new(), scales]
        };
        self.node("Resize", inputs, out, attrs);
        Ok(())
    }

    /// The integer constant at `op`'s input `slot`.
    fn ints(&self, op: &OpInfo, slot: usize) -> Result<Vec<i64>> {
        let t = &self.g.tensors[self.input(op, slot)?];
        match &t.constant {
            Some(Constant::Ints(v)) => Ok(v.clone()),
            _ => Err(self.error(op, format!("input '{}' is not an integer constant", t.name))),
        }
    }

    /// STRIDED_SLICE of a vector (a shape's height and width): an ONNX Slice, the masks'
    /// ends taken as the vector's.
    fn slice_vector(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::StridedSlice {
            begin_mask,
            end_mask,
            other_masks: false,
        } = op.options
        else {
            return Err(self.error(
                op,
                "ellipsis, new-axis or shrink-axis masks are not supported",
            ));
        };
        let (begin, end, step) = (self.ints(op, 1)?, self.ints(op, 2)?, self.ints(op, 3)?);
        let ([b], [e], [st]) = (&begin[..], &end[..], &step[..]) else {
            return Err(self.error(op, "slices a vector along more than one axis"));
        };
        let b = if begin_mask & 1 == 1 { 0 } else { *b };
        let e = if end_mask & 1 == 1 { i64::MAX } else { *e };
        let mut inputs = vec![self.name(self.input(op, 0)?)];
        for (what, v) in [("starts", b), ("ends", e), ("axes", 0), ("steps", *st)] {
            let name = format!("{what}#{}", self.inits.len());
            self.inits.insert(name.clone(), Value::ints(vec![v]));
            inputs.push(name);
        }
        let out = self.name(op.outputs[0]);
        self.node("Slice", inputs, out, vec![]);
        Ok(())
    }

    /// MAX_POOL_2D and AVERAGE_POOL_2D: TF's SAME pads are ONNX's SAME_UPPER, and its
    /// average leaves the padding out of the count, as ONNX's default does.
    fn pool(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::Pool {
            filter,
            stride,
            same,
            act,
        } = op.options
        else {
            return Err(self.error(op, "has no pool options"));
        };
        let x = self.name(self.input(op, 0)?);
        let kind = if op.kind == "MAX_POOL_2D" {
            "MaxPool"
        } else {
            "AveragePool"
        };
        let attrs = vec![
            ints_attr("kernel_shape", &[filter.0 as i64, filter.1 as i64]),
            ints_attr("strides", &[stride.0 as i64, stride.1 as i64]),
            text_attr("auto_pad", if same { "SAME_UPPER" } else { "VALID" }),
        ];
        self.with_act(op, kind, vec![x], attrs, act)
    }

    /// MEAN over height and width, kept as 1x1 (what a squeeze-and-excitation gate reads):
    /// a GlobalAveragePool.
    fn mean(&mut self, op: &OpInfo) -> Result<()> {
        let OpOptions::Reducer { keep_dims } = op.options else {
            return Err(self.error(op, "has no reducer options"));
        };
        let mut axes = self.ints(op, 1)?;
        axes.iter_mut().for_each(|a| *a = a.rem_euclid(4));
        axes.sort_unstable();
        if axes != [1, 2] || !keep_dims {
            return Err(self.error(
                op,
                format!(
                    "means over axes {axes:?}{}; wgdepth averages height and width (axes 1 and 2) with keep_dims",
                    if keep_dims { "" } else { " without keep_dims" }
                ),
            ));
        }
        let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
        self.node("GlobalAveragePool", vec![x], out, vec![]);
        Ok(())
    }

    /// PAD, PADV2 (its constant value) and MIRROR_PAD (REFLECT): the `[4, 2]` paddings (NHWC
    /// or, between an ONNX-made graph's TRANSPOSEs, NCHW) as ONNX's NCHW begins then ends.
    fn pad(&mut self, op: &OpInfo) -> Result<()> {
        let p = self.ints(op, 1)?;
        if p.len() != 8 {
            return Err(self.error(op, format!("paddings {p:?}: expected [4, 2]")));
        }
        // (begin, end) pairs in the tensor's axes -> [n, c, h, w] begins, then ends.
        let nchw = if self.nchw[self.input(op, 0)?] {
            [0, 1, 2, 3]
        } else {
            [0, 3, 1, 2]
        };
        let pads: Vec<i64> = (0..2)
            .flat_map(|side| nchw.map(|axis| p[axis * 2 + side]))
            .collect();
        let x = self.name(self.input(op, 0)?);
        let pads_name = format!("pads#{}", self.inits.len());
        self.inits.insert(pads_name.clone(), Value::ints(pads));
        let mut inputs = vec![x, pads_name];
        let mode = match (op.kind.as_str(), op.options) {
            ("MIRROR_PAD", OpOptions::MirrorPad { symmetric: true }) => {
                return Err(self.error(
                    op,
                    "mode SYMMETRIC (the edge repeated) is not supported; wgdepth mirror-pads as REFLECT",
                ));
            }
            ("MIRROR_PAD", _) => "reflect",
            ("PADV2", _) => {
                let (_, v) = self.floats(op, 2)?;
                let [v] = v[..] else {
                    return Err(self.error(op, "its constant value is not a scalar"));
                };
                inputs.push(self.constant("pad_value", vec![], vec![v]));
                "constant"
            }
            _ => "constant",
        };
        let out = self.name(op.outputs[0]);
        self.node("Pad", inputs, out, vec![text_attr("mode", mode)]);
        Ok(())
    }

    /// PRELU: TF's alpha broadcasts over NHWC, so `[C]`, `[1, 1, C]` or one value.
    fn prelu(&mut self, op: &OpInfo) -> Result<()> {
        let (dims, v) = self.floats(op, 1)?;
        let d = if v.len() == 1 {
            vec![]
        } else if dims.iter().rev().skip(1).all(|&d| d == 1) {
            vec![1, v.len(), 1, 1]
        } else {
            return Err(self.error(
                op,
                format!("alpha of shape {dims:?} is neither one value nor per channel"),
            ));
        };
        let slope = self.constant("alpha", d, v);
        let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
        self.node("PRelu", vec![x, slope], out, vec![]);
        Ok(())
    }

    /// Whether `op`'s output is NCHW: a TRANSPOSE between NHWC and NCHW flips it, a RESHAPE of
    /// one channel may, ops in [`NHWC_ONLY`] need NHWC, the rest keep their inputs' layout.
    fn output_layout(&self, op: &OpInfo) -> Result<bool> {
        let ins: Vec<usize> = op
            .inputs
            .iter()
            .flatten()
            .copied()
            .filter(|&t| !self.is_constant(t))
            .collect();
        let Some(&x) = ins.first() else {
            return Ok(false);
        };
        // Shapes and sizes (the arithmetic of an exporter's resize) have no layout.
        if op.kind == "SHAPE" || self.g.tensors[x].shape.len() != 4 {
            return Ok(false);
        }
        let nchw = self.nchw[x];
        if ins.iter().any(|&t| self.nchw[t] != nchw) {
            return Err(self.error(op, "mixes NCHW and NHWC inputs"));
        }
        let shape = |t: usize| self.g.tensors[t].shape.as_slice();
        match op.kind.as_str() {
            "TRANSPOSE" => match (nchw, &self.ints(op, 1)?[..]) {
                (true, [0, 2, 3, 1]) => Ok(false),
                (false, [0, 3, 1, 2]) => Ok(true),
                (_, perm) => Err(self.error(
                    op,
                    format!(
                        "permutation {perm:?} of an {} tensor: wgdepth transposes between NCHW and NHWC only",
                        if nchw { "NCHW" } else { "NHWC" }
                    ),
                )),
            },
            "RESHAPE" => match (nchw, shape(x), shape(op.outputs[0])) {
                (_, a, b) if a == b => Ok(nchw),
                (false, &[1, h, w, 1], b) if b == [1, 1, h, w] => Ok(true),
                (true, &[1, 1, h, w], b) if b == [1, h, w, 1] => Ok(false),
                // One channel dropped (a depth map's `[1, H, W]` output): no layout left.
                (false, &[1, h, w, 1], b) | (true, &[1, 1, h, w], b) if b == [1, h, w] => {
                    Ok(false)
                }
                (_, a, b) => Err(self.error(
                    op,
                    format!("reshapes {a:?} to {b:?}; wgdepth reshapes one channel between NHWC and NCHW only"),
                )),
            },
            kind if NHWC_ONLY.contains(&kind) && nchw => Err(self.error(
                op,
                format!(
                    "reads '{}', an NCHW tensor (after a TRANSPOSE); wgdepth runs {kind} on NHWC",
                    self.g.tensors[x].name
                ),
            )),
            _ => Ok(nchw),
        }
    }

    /// Rewrites `op` where it is one ONNX node of its input (an activation, or the layout and
    /// shape plumbing of an export); `false` where it is none of those.
    fn unary_or_plumbing(&mut self, op: &OpInfo) -> Result<bool> {
        let unary = |kind: &str| Some(kind.to_string());
        let simple = match op.kind.as_str() {
            "RELU" => unary("Relu"),
            "LOGISTIC" => unary("Sigmoid"),
            "TANH" => unary("Tanh"),
            "ELU" => unary("Elu"),
            "HARD_SWISH" => unary("HardSwish"),
            "QUANTIZE" | "DEQUANTIZE" | "TRANSPOSE" => unary("Identity"),
            "RESHAPE" if self.g.tensors[self.input(op, 0)?].shape.len() != 4 => {
                // Shape arithmetic: reshaped to the shape the file gives its output.
                let dims = &self.g.tensors[op.outputs[0]].shape;
                let to = dims.iter().map(|&d| d as i64).collect::<Vec<_>>();
                let shape = format!("shape#{}", self.inits.len());
                self.inits.insert(shape.clone(), Value::ints(to));
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                self.node("Reshape", vec![x, shape], out, vec![]);
                return Ok(true);
            }
            "RESHAPE" if self.g.tensors[op.outputs[0]].shape.len() == 3 => {
                // The single channel dropped (output_layout checked it): ONNX's Squeeze of
                // its axis 1, which the lowering takes at the graph's output.
                let axes = format!("axes#{}", self.inits.len());
                self.inits.insert(axes.clone(), Value::ints(vec![1]));
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                self.node("Squeeze", vec![x, axes], out, vec![]);
                return Ok(true);
            }
            // Layout plumbing (output_layout checked it): the same data, HWC in the engine.
            "RESHAPE" => unary("Identity"),
            "STRIDED_SLICE" if self.g.tensors[self.input(op, 0)?].shape.len() == 1 => {
                return self.slice_vector(op).map(|()| true);
            }
            "SPLIT" => {
                // One part (an ONNX export's Split of one output): the tensor itself. Its
                // axis is input 0.
                let x = self.name(self.input(op, 1)?);
                let out = self.name(op.outputs[0]);
                self.node("Identity", vec![x], out, vec![]);
                return Ok(true);
            }
            "SHAPE" => {
                // ONNX's Shape is N, C, H, W; an NHWC tensor's TFLite shape is N, H, W, C.
                let x = self.input(op, 0)?;
                let (name, out) = (self.name(x), self.name(op.outputs[0]));
                if self.g.tensors[x].shape.len() != 4 || self.nchw[x] {
                    self.node("Shape", vec![name], out, vec![]);
                } else {
                    let nchw = format!("{out}/nchw");
                    self.node("Shape", vec![name], nchw.clone(), vec![]);
                    let order = format!("nhwc_order#{}", self.inits.len());
                    self.inits
                        .insert(order.clone(), Value::ints(vec![0, 2, 3, 1]));
                    self.node("Gather", vec![nchw, order], out, vec![]);
                }
                return Ok(true);
            }
            "CAST" => {
                let to = match self.g.tensors[op.outputs[0]].dtype.as_str() {
                    "FLOAT32" => 1,
                    "INT32" | "INT64" => 7,
                    other => return Err(self.error(op, format!("casts to {other}"))),
                };
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                self.node("Cast", vec![x], out, vec![int_attr("to", to)]);
                return Ok(true);
            }
            "STRIDED_SLICE" => {
                // Only a slice that keeps the whole tensor (the PyDNet head's channel 0 of 1).
                let (i, o) = (self.input(op, 0)?, op.outputs[0]);
                if self.g.tensors[i].shape != self.g.tensors[o].shape {
                    return Err(self.error(
                        op,
                        "slices the tensor; wgdepth takes slices that keep it whole",
                    ));
                }
                unary("Identity")
            }
            _ => None,
        };
        let Some(kind) = simple else {
            return Ok(false);
        };
        let out = self.name(op.outputs[0]);
        let x = self.name(self.input(op, 0)?);
        self.node(&kind, vec![x], out, vec![]);
        Ok(true)
    }

    /// Rewrites one operator as ONNX nodes, in the layout its inputs are in.
    fn op(&mut self, op: &OpInfo) -> Result<()> {
        if self.skipped[op.index] {
            return Ok(());
        }
        if op.outputs.len() != 1 {
            return Err(self.error(op, format!("has {} outputs; expected 1", op.outputs.len())));
        }
        let nchw = self.output_layout(op)?;
        self.nchw[op.outputs[0]] = nchw;
        if self.unary_or_plumbing(op)? {
            return Ok(());
        }
        match op.kind.as_str() {
            "CONV_2D" | "DEPTHWISE_CONV_2D" => self.conv(op),
            "TRANSPOSE_CONV" => self.transpose_conv(op),
            "ADD" | "SUB" | "MUL" | "DIV" => self.arithmetic(op),
            "MAXIMUM" => self.maximum(op),
            "RESIZE_BILINEAR" | "RESIZE_NEAREST_NEIGHBOR" => self.resize(op),
            "MAX_POOL_2D" | "AVERAGE_POOL_2D" => self.pool(op),
            "MEAN" => self.mean(op),
            "PAD" | "PADV2" | "MIRROR_PAD" => self.pad(op),
            "PRELU" => self.prelu(op),
            "DEPTH_TO_SPACE" => {
                // TF's order is ONNX's DCR: the block's position major, then the channel.
                let OpOptions::DepthToSpace { block } = op.options else {
                    return Err(self.error(op, "has no block size"));
                };
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                let attrs = vec![
                    int_attr("blocksize", block as i64),
                    text_attr("mode", "DCR"),
                ];
                self.node("DepthToSpace", vec![x], out, attrs);
                Ok(())
            }
            "RELU6" => {
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                self.relu6(out.clone(), x, out);
                Ok(())
            }
            "LEAKY_RELU" => {
                let OpOptions::LeakyRelu { alpha } = op.options else {
                    return Err(self.error(op, "has no alpha"));
                };
                let (x, out) = (self.name(self.input(op, 0)?), self.name(op.outputs[0]));
                self.node("LeakyRelu", vec![x], out, vec![float_attr("alpha", alpha)]);
                Ok(())
            }
            "CONCATENATION" => {
                let OpOptions::Concat { axis, act } = op.options else {
                    return Err(self.error(op, "has no concat options"));
                };
                let channels = if self.nchw[self.input(op, 0)?] { 1 } else { 3 };
                if axis.rem_euclid(4) != channels {
                    return Err(self.error(
                        op,
                        format!("axis {axis}: wgdepth concatenates channels (axis {channels})"),
                    ));
                }
                let inputs = op.inputs.iter().flatten().map(|&t| self.name(t)).collect();
                self.with_act(op, "Concat", inputs, vec![int_attr("axis", 1)], act)
            }
            other => Err(self.error(
                op,
                format!(
                    "op {other} is not supported yet (wgdepth rewrites {})",
                    REWRITTEN.join(", ")
                ),
            )),
        }
    }
}

/// The `shape` (NHWC, or NCHW where `nchw`) as NCHW dims of a port; a 4-D input's height and
/// width `resizable` (the lowering re-derives every shape from the size it runs at).
fn port(name: String, shape: &[usize], nchw: bool, resizable: bool) -> Port {
    let four = shape.len() == 4;
    let dims = match *shape {
        [n, h, w, c] if !nchw => vec![n, c, h, w],
        _ => shape.to_vec(),
    };
    let dims = dims
        .into_iter()
        .enumerate()
        .map(|(i, d)| match i {
            2 | 3 if four && resizable => Dim::Resizable(d),
            _ => Dim::Fixed(d),
        })
        .collect();
    Port {
        name,
        elem: "FLOAT".into(),
        dims,
    }
}

/// Whether the graph's `input` is NCHW: an ONNX-made graph's input reaches, through ops
/// that do not care (QUANTIZE, PAD, arithmetic with constants), a TRANSPOSE to NHWC before
/// any op that reads NHWC.
fn input_is_nchw(g: &Graph, input: usize) -> bool {
    let mut t = input;
    for _ in 0..g.ops.len() {
        let mut readers = g.ops.iter().filter(|o| o.inputs.contains(&Some(t)));
        let (Some(op), None) = (readers.next(), readers.next()) else {
            return false;
        };
        let computed = op
            .inputs
            .iter()
            .flatten()
            .filter(|&&u| g.tensors[u].constant.is_none())
            .count();
        match op.kind.as_str() {
            "TRANSPOSE" => {
                let perm = op.inputs.get(1).copied().flatten();
                return matches!(
                    perm.and_then(|p| g.tensors[p].constant.as_ref()),
                    Some(Constant::Ints(v)) if v[..] == [0, 2, 3, 1]
                );
            }
            "QUANTIZE" | "DEQUANTIZE" | "PAD" | "PADV2" | "ADD" | "SUB" | "MUL" | "DIV"
                if computed == 1 =>
            {
                match op.outputs.first() {
                    Some(&o) => t = o,
                    None => return false,
                }
            }
            _ => return false,
        }
    }
    false
}

/// The `.tflite` file at `path`, verified and rewritten by [`to_onnx`] (at `output`).
pub fn read(path: &std::path::Path, output: Option<&str>) -> Result<OnnxModel> {
    to_onnx(&read_graph(path)?, output)
}

/// The `.tflite` file at `path`, verified, as it is (for [`to_onnx`] at each of its outputs).
pub fn read_graph(path: &std::path::Path) -> Result<Graph> {
    let bytes = crate::weights::read_file(path)?;
    Graph::parse(&bytes, &path.display().to_string())
}

/// `g` as an ONNX model of its one input and its output `output` (a tensor name; required
/// where the graph has several outputs).
pub fn to_onnx(g: &Graph, output: Option<&str>) -> Result<OnnxModel> {
    the_input(g)?;
    let names: Vec<&str> = g
        .outputs
        .iter()
        .map(|&t| g.tensors[t].name.as_str())
        .collect();
    let out = match (output, g.outputs.as_slice()) {
        (Some(name), _) => g
            .outputs
            .iter()
            .copied()
            .find(|&t| g.tensors[t].name == name)
            .ok_or_else(|| Error::no_such_output(name, &names))?,
        (None, [one]) => *one,
        (None, _) => {
            return Err(Error::argument(
                "--output",
                format!(
                    "the graph has {} outputs ({}); name the one to run",
                    names.len(),
                    names.join(", ")
                ),
            ));
        }
    };
    rewrite(g, &[out])
}

/// `g` as an ONNX model of its one input and every output it has (what `wgdepth export`
/// writes).
pub fn to_onnx_all(g: &Graph) -> Result<OnnxModel> {
    rewrite(g, &g.outputs)
}

/// The tensor of `g`'s one input.
fn the_input(g: &Graph) -> Result<usize> {
    match g.inputs.as_slice() {
        [input] => Ok(*input),
        _ => Err(Error::checkpoint(
            &g.label,
            format!(
                "the graph has {} inputs; wgdepth runs graphs of one image input",
                g.inputs.len()
            ),
        )),
    }
}

/// Every op of `g` rewritten as ONNX nodes, the model ending in the tensors `outs`.
fn rewrite(g: &Graph, outs: &[usize]) -> Result<OnnxModel> {
    let input = &the_input(g)?;
    let mut readers = vec![0; g.tensors.len()];
    for op in &g.ops {
        for &t in op.inputs.iter().flatten() {
            readers[t] += 1;
        }
    }
    let mut r = Rewrite {
        g,
        nodes: Vec::new(),
        inits: HashMap::new(),
        readers,
        skipped: vec![false; g.ops.len()],
        shared: g
            .tensors
            .iter()
            .map(|t| g.tensors.iter().filter(|u| u.name == t.name).count() > 1 || t.name.is_empty())
            .collect(),
        nchw: vec![false; g.tensors.len()],
    };
    r.nchw[*input] = input_is_nchw(g, *input);
    // The MULs of LeakyReLUs come before their MAXIMUMs: taken out first.
    for op in g.ops.iter().filter(|o| o.kind == "MAXIMUM") {
        if let Some((_, _, mul)) = r.leaky(op) {
            r.skipped[mul] = true;
        }
    }
    for op in &g.ops {
        r.op(op)?;
    }
    Ok(OnnxModel {
        file: g.label.clone(),
        opset: 17,
        inputs: vec![port(
            r.name(*input),
            &g.tensors[*input].shape,
            r.nchw[*input],
            true,
        )],
        outputs: outs
            .iter()
            .map(|&out| port(r.name(out), &g.tensors[out].shape, r.nchw[out], false))
            .collect(),
        nodes: r.nodes,
        initializers: r.inits,
        producer: "TFLite".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::onnx::lower::lower;
    use crate::import::tflite::TensorInfo;
    use crate::tensor::Size;

    fn tensor(name: &str, shape: &[usize], dtype: &str, constant: Option<Constant>) -> TensorInfo {
        TensorInfo {
            name: name.into(),
            shape: shape.to_vec(),
            dtype: dtype.into(),
            constant,
        }
    }

    fn op(index: usize, kind: &str, inputs: &[usize], output: usize, options: OpOptions) -> OpInfo {
        OpInfo {
            index,
            kind: kind.into(),
            inputs: inputs.iter().map(|&t| Some(t)).collect(),
            outputs: vec![output],
            options,
        }
    }

    /// A TF-made (NHWC) nearest x2 whose size is computed from the input's SHAPE, as
    /// `tf.shape(x)[1:3] * 2`: TFLite's shape is [N, H, W, C], so [1:3] is H, W. (ONNX's
    /// Shape is [N, C, H, W]: taken as is, [1:3] would be C, H.)
    fn computed_upsample() -> Graph {
        let ints = |v: &[i64]| Some(Constant::Ints(v.to_vec()));
        let tensors = vec![
            tensor("x", &[1, 4, 6, 3], "FLOAT32", None),
            tensor("shape", &[4], "INT32", None),
            tensor("begin", &[1], "INT32", ints(&[1])),
            tensor("end", &[1], "INT32", ints(&[3])),
            tensor("step", &[1], "INT32", ints(&[1])),
            tensor("hw", &[2], "INT32", None),
            tensor("hw_f", &[2], "FLOAT32", None),
            tensor("two", &[], "FLOAT32", Some(Constant::Floats(vec![2.0]))),
            tensor("size_f", &[2], "FLOAT32", None),
            tensor("size", &[2], "INT32", None),
            tensor("y", &[1, 8, 12, 3], "FLOAT32", None),
        ];
        let none = OpOptions::Other;
        let slice = OpOptions::StridedSlice {
            begin_mask: 0,
            end_mask: 0,
            other_masks: false,
        };
        let act = OpOptions::Elementwise { act: Fused::None };
        let resize = OpOptions::Resize {
            align_corners: false,
            half_pixel_centers: false,
        };
        let ops = vec![
            op(0, "SHAPE", &[0], 1, none),
            op(1, "STRIDED_SLICE", &[1, 2, 3, 4], 5, slice),
            op(2, "CAST", &[5], 6, none),
            op(3, "MUL", &[6, 7], 8, act),
            op(4, "CAST", &[8], 9, none),
            op(5, "RESIZE_NEAREST_NEIGHBOR", &[0, 9], 10, resize),
        ];
        Graph {
            label: "computed.tflite".into(),
            tensors,
            ops,
            inputs: vec![0],
            outputs: vec![10],
        }
    }

    #[test]
    fn a_size_computed_from_an_nhwc_shape_reads_height_and_width() {
        let m = to_onnx(&computed_upsample(), None).unwrap();
        for (size, want) in [(None, (8, 12)), (Some(Size::new(10, 6)), (12, 20))] {
            let g = lower(&m, size).unwrap().graph;
            let s = g.shape(g.output);
            assert_eq!((s.h, s.w, s.c), (want.0, want.1, 3), "at {size:?}");
        }
    }

    #[test]
    fn a_reshape_of_shape_arithmetic_reshapes() {
        let mut g = computed_upsample();
        // [H, W] as [2, 1] and back: a real reshape, not an identity.
        g.tensors.push(tensor("hw_col", &[2, 1], "INT32", None));
        g.tensors.push(tensor("hw_row", &[2], "INT32", None));
        g.tensors.push(tensor(
            "col",
            &[2],
            "INT32",
            Some(Constant::Ints(vec![2, 1])),
        ));
        g.tensors
            .push(tensor("row", &[1], "INT32", Some(Constant::Ints(vec![2]))));
        let (col, row) = (g.tensors.len() - 4, g.tensors.len() - 3);
        g.ops[2].inputs[0] = Some(row);
        g.ops.insert(
            2,
            op(
                2,
                "RESHAPE",
                &[5, g.tensors.len() - 2],
                col,
                OpOptions::Other,
            ),
        );
        g.ops.insert(
            3,
            op(
                3,
                "RESHAPE",
                &[col, g.tensors.len() - 1],
                row,
                OpOptions::Other,
            ),
        );
        for (i, o) in g.ops.iter_mut().enumerate() {
            o.index = i;
        }
        let m = to_onnx(&g, None).unwrap();
        let reshapes = m.nodes.iter().filter(|n| n.op_type() == "Reshape").count();
        assert_eq!(reshapes, 2);
        let l = lower(&m, None).unwrap().graph;
        let s = l.shape(l.output);
        assert_eq!((s.h, s.w), (8, 12));
    }
}

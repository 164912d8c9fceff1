//! A TensorFlow-made TFLite graph (NHWC, SAME or VALID padding, fused activations) rewritten
//! as ONNX nodes, so that one generic lowering ([`crate::import::onnx::lower`]) runs both
//! formats: the engine is HWC, so NHWC needs no transposes, only the constants re-laid (conv
//! weights OHWI to OIHW, per-channel vectors to `[1, C, 1, 1]`). Tensor names become value
//! and node names, so reports name layers as the file does. TF's LeakyReLU export
//! (`MAXIMUM(y, MUL(y, a))`) becomes one LeakyRelu. Graphs converted from ONNX (NCHW inside
//! TRANSPOSEs) are the structural importers' (`layers.rs`); any op not listed here is one error
//! naming the operator.

use std::collections::HashMap;

use super::{Constant, Fused, Graph, OpInfo, OpOptions};
use crate::error::{Error, Result};
use crate::import::onnx::proto::{AttributeProto, NodeProto, attribute_proto::AttributeType};
use crate::import::onnx::{Data, Dim, OnnxModel, Port, Value};

/// The ops [`to_onnx`] rewrites.
pub const REWRITTEN: &[&str] = &[
    "ADD",
    "AVERAGE_POOL_2D",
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
    "RESIZE_BILINEAR",
    "RESIZE_NEAREST_NEIGHBOR",
    "STRIDED_SLICE",
    "SUB",
    "TANH",
    "TRANSPOSE_CONV",
];

fn int_attr(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        i: Some(v),
        r#type: Some(AttributeType::Int as i32),
        ..Default::default()
    }
}

fn ints_attr(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        ints: v.to_vec(),
        r#type: Some(AttributeType::Ints as i32),
        ..Default::default()
    }
}

fn float_attr(name: &str, v: f32) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        f: Some(v),
        r#type: Some(AttributeType::Float as i32),
        ..Default::default()
    }
}

fn text_attr(name: &str, v: &str) -> AttributeProto {
    AttributeProto {
        name: Some(name.into()),
        s: Some(v.as_bytes().to_vec()),
        r#type: Some(AttributeType::String as i32),
        ..Default::default()
    }
}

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
        self.nodes.push(NodeProto {
            name: Some(out.clone()),
            op_type: Some(kind.into()),
            input: inputs,
            output: vec![out],
            attribute: attrs,
            ..Default::default()
        });
    }

    /// `Clip(x, 0, 6)` writing `out`.
    fn relu6(&mut self, x: String, out: String) {
        let lo = self.constant("zero", vec![], vec![0.0]);
        let hi = self.constant("six", vec![], vec![6.0]);
        self.node("Clip", vec![x, lo, hi], out, vec![]);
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
        self.node(kind, inputs, pre.clone(), attrs);
        match act {
            Fused::None => {}
            Fused::Relu => self.node("Relu", vec![pre], out, vec![]),
            Fused::Relu6 => self.relu6(pre, out),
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
        let attrs = vec![
            ints_attr("strides", &[stride.0 as i64, stride.1 as i64]),
            ints_attr("output_shape", &shape[1..3]),
            text_attr("auto_pad", if same { "SAME_UPPER" } else { "VALID" }),
        ];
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
                let d = if v.len() == 1 {
                    vec![]
                } else if dims.len() <= 1 || dims.iter().rev().skip(1).all(|&d| d == 1) {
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
        let size = match &self.g.tensors[self.input(op, 1)?].constant {
            Some(Constant::Ints(v)) if v.len() == 2 => v.clone(),
            _ => return Err(self.error(op, "its size is not a constant [H, W]")),
        };
        let sizes = format!("sizes#{}", self.inits.len());
        self.inits.insert(
            sizes.clone(),
            Value::ints(vec![1, c as i64, size[0], size[1]]),
        );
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
        self.node(
            "Resize",
            vec![self.name(x), String::new(), String::new(), sizes],
            out,
            attrs,
        );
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

    /// PAD, PADV2 (its constant value) and MIRROR_PAD (REFLECT): the NHWC `[4, 2]` paddings
    /// as ONNX's NCHW begins then ends.
    fn pad(&mut self, op: &OpInfo) -> Result<()> {
        let p = self.ints(op, 1)?;
        if p.len() != 8 {
            return Err(self.error(op, format!("paddings {p:?}: expected [4, 2] (NHWC)")));
        }
        // NHWC (begin, end) pairs -> [n, c, h, w] begins, then ends.
        let nchw = [0, 3, 1, 2];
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

    fn op(&mut self, op: &OpInfo) -> Result<()> {
        if self.skipped[op.index] {
            return Ok(());
        }
        if op.outputs.len() != 1 {
            return Err(self.error(op, format!("has {} outputs; expected 1", op.outputs.len())));
        }
        let unary = |kind: &str| Some(kind.to_string());
        let simple = match op.kind.as_str() {
            "RELU" => unary("Relu"),
            "LOGISTIC" => unary("Sigmoid"),
            "TANH" => unary("Tanh"),
            "ELU" => unary("Elu"),
            "HARD_SWISH" => unary("HardSwish"),
            "QUANTIZE" | "DEQUANTIZE" => unary("Identity"),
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
        if let Some(kind) = simple {
            let out = self.name(op.outputs[0]);
            let x = self.name(self.input(op, 0)?);
            self.node(&kind, vec![x], out, vec![]);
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
                self.relu6(x, out);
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
                if axis != 3 && axis != -1 {
                    return Err(self.error(
                        op,
                        format!("axis {axis}: wgdepth concatenates channels (axis 3)"),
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

/// The NHWC `shape` as NCHW dims of a port.
fn port(name: String, shape: &[usize]) -> Port {
    let dims = match *shape {
        [n, h, w, c] => vec![n, c, h, w],
        _ => shape.to_vec(),
    };
    Port {
        name,
        elem: "FLOAT".into(),
        dims: dims.into_iter().map(Dim::Fixed).collect(),
    }
}

/// `g` as an ONNX model of its one input and its output `output` (a tensor name; required
/// where the graph has several outputs).
pub fn to_onnx(g: &Graph, output: Option<&str>) -> Result<OnnxModel> {
    let [input] = g.inputs.as_slice() else {
        return Err(Error::checkpoint(
            &g.label,
            format!(
                "the graph has {} inputs; wgdepth runs graphs of one image input",
                g.inputs.len()
            ),
        ));
    };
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
            .ok_or_else(|| {
                Error::argument(
                    "--output",
                    format!(
                        "the graph has no output '{name}'; its outputs are {}",
                        names.join(", ")
                    ),
                )
            })?,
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
    };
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
        inputs: vec![port(r.name(*input), &g.tensors[*input].shape)],
        outputs: vec![port(r.name(out), &g.tensors[out].shape)],
        nodes: r.nodes,
        initializers: r.inits,
        producer: "TFLite".into(),
    })
}

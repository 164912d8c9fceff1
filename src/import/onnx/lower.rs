//! An ONNX graph lowered onto wgdepth's ops, node by node, for one input size: constants
//! folded ([`super::fold`]), NCHW converted once at the boundary (the engine is HWC),
//! BatchNormalization and activations fused into the kernel that produces their input where
//! it has no other reader, a channel Concat read in place by the conv after it. Anything the
//! engine cannot compute exactly is one error naming the node, its op and the attribute,
//! before anything runs.

use std::collections::HashMap;

use super::fold::{self, int_attr, ints_attr};
use super::proto::NodeProto;
use super::{Data, Dim, OnnxModel, Port, Value, attribute};
use crate::error::{Error, Result};
use crate::graph::{Graph, TensorId};
use crate::ops::{
    Activation, Binary, BinaryKind, Conv2d, DepthOrder, DepthToSpace, Depthwise, Op, Pad, PadMode,
    Padding, Pointwise, Pool, PoolKind, Resize, ResizeMode, TransposedConv, TransposedPadding,
};
use crate::tensor::{Shape, Size};

/// The largest stride, pad or resized side taken (larger ones are errors, not overflows).
pub(super) const MAX_SIDE: i64 = 1 << 16;

/// The ops [`lower`] maps onto engine kernels (besides those [`fold::FOLDED`] on constants).
pub const LOWERED: &[&str] = &[
    "Add",
    "BatchNormalization",
    "Clip",
    "Concat",
    "Constant",
    "Conv",
    "ConvTranspose",
    "DepthToSpace",
    "DequantizeLinear",
    "Div",
    "Dropout",
    "Elu",
    "GlobalAveragePool",
    "HardSigmoid",
    "HardSwish",
    "Identity",
    "LeakyRelu",
    "AveragePool",
    "MaxPool",
    "Mul",
    "PRelu",
    "Pad",
    "Reciprocal",
    "Relu",
    "Resize",
    "Shape",
    "Sigmoid",
    "Softplus",
    "Squeeze",
    "Sub",
    "Tanh",
];

/// A lowered model: the engine graph and the ONNX names and NCHW shapes at its boundary.
#[derive(Clone, Debug)]
pub struct Lowered {
    /// The graph (tensor 0 is the input, HWC).
    pub graph: Graph,
    /// The ONNX input's name.
    pub input: String,
    /// The ONNX output's name.
    pub output: String,
}

/// What an ONNX value is once lowered.
#[derive(Clone, Debug)]
enum Val {
    /// Known at load.
    Const(Value),
    /// An engine tensor.
    Act(TensorId),
    /// A channel concat of engine tensors, not yet materialised (a conv reads it in place).
    Cat(Vec<TensorId>),
    /// A zero `Pad` of an engine tensor or of a two-part concat, `[top, left, bottom, right]`,
    /// not yet applied (the conv that reads it takes it as padding and reads the concat in
    /// place; anything else, a pad kernel, which reads it in place too).
    Padded(Vec<TensorId>, [usize; 4]),
    /// An engine tensor reshaped to 6-D as the first step of DepthToSpace written out
    /// (`torch.nn.PixelShuffle`'s export, ONNX's expanded function): `[1, C, H, W]` viewed as
    /// `dims`, then, once transposed, the order it moves blocks in. Only the pattern's next
    /// step reads it.
    Blocks {
        x: TensorId,
        block: usize,
        dims: [usize; 6],
        order: Option<DepthOrder>,
    },
}

struct Lowering<'a> {
    model: &'a OnnxModel,
    graph: Graph,
    vals: HashMap<String, Val>,
    /// Readers of each value not lowered yet (graph outputs count as one, never lowered).
    readers: HashMap<String, usize>,
}

/// The one-line error for `node`.
fn node_error(model: &OnnxModel, node: &NodeProto, problem: impl std::fmt::Display) -> Error {
    Error::checkpoint(
        &model.file,
        format!("node '{}' ({}): {problem}", name_of(node), node.op_type()),
    )
}

/// The name of input `i` of `node`, which it must have.
fn input_name(node: &NodeProto, i: usize) -> std::result::Result<&str, String> {
    match node.input.get(i) {
        Some(n) if !n.is_empty() => Ok(n),
        _ => Err(format!("input {i} is missing")),
    }
}

/// The node's name, or its first output's when it has none.
fn name_of(node: &NodeProto) -> &str {
    if node.name().is_empty() {
        node.output.first().map_or("", |s| s.as_str())
    } else {
        node.name()
    }
}

/// Lowers `model` for an input of `size` (needed where the file leaves height or width free).
pub fn lower(model: &OnnxModel, size: Option<Size>) -> Result<Lowered> {
    lower_with(model, size, None)
}

/// [`lower`] of the graph's output `name`, one of several: only the nodes it depends on run.
pub fn lower_output(model: &OnnxModel, size: Option<Size>, name: &str) -> Result<Lowered> {
    let port = model
        .outputs
        .iter()
        .find(|p| p.name == name)
        .ok_or_else(|| Error::no_such_output(name, &output_names(model)))?;
    lower_port(model, size, None, port)
}

/// The graph's output names, for errors.
fn output_names(model: &OnnxModel) -> Vec<&str> {
    model.outputs.iter().map(|p| p.name.as_str()).collect()
}

/// [`lower`] with the input normalised per channel first, `(x - mean) / std` (the
/// preprocessing a graph exported without it expects), as one 1x1 depthwise kernel.
pub fn lower_with(
    model: &OnnxModel,
    size: Option<Size>,
    normalise: Option<(Vec<f32>, Vec<f32>)>,
) -> Result<Lowered> {
    let [output] = model.outputs.as_slice() else {
        return Err(Error::checkpoint(
            &model.file,
            format!(
                "the graph has {} outputs ({}); wgdepth runs one at a time (exec --output NAME=FILE)",
                model.outputs.len(),
                output_names(model).join(", ")
            ),
        ));
    };
    lower_port(model, size, normalise, output)
}

/// [`lower_with`] to the graph output `output`.
fn lower_port(
    model: &OnnxModel,
    size: Option<Size>,
    normalise: Option<(Vec<f32>, Vec<f32>)>,
    output: &Port,
) -> Result<Lowered> {
    let file = &model.file;
    let [input] = model.inputs.as_slice() else {
        return Err(Error::checkpoint(
            file,
            format!(
                "the graph has {} inputs ({}); wgdepth runs graphs of one image input",
                model.inputs.len(),
                model
                    .inputs
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    };
    if input.elem != "FLOAT" {
        return Err(Error::checkpoint(
            file,
            format!("input '{}' is {}, expected FLOAT", input.name, input.elem),
        ));
    }
    let shape = input_shape(model, &input.dims, size)?;
    let mut readers: HashMap<String, usize> = HashMap::new();
    for n in &model.nodes {
        for i in n.input.iter().filter(|i| !i.is_empty()) {
            *readers.entry(i.clone()).or_default() += 1;
        }
    }
    *readers.entry(output.name.clone()).or_default() += 1;
    let mut l = Lowering {
        model,
        graph: Graph::new(shape),
        vals: HashMap::new(),
        readers,
    };
    let first = normalised(&mut l.graph, normalise, &input.name)?;
    l.vals.insert(input.name.clone(), Val::Act(first));
    for node in &model.nodes {
        l.node(node).map_err(|m| node_error(model, node, m))?;
    }
    let out = l
        .output(&output.name)
        .map_err(|m| Error::checkpoint(file, m))?;
    l.graph.output = out;
    prune(&mut l.graph);
    Ok(Lowered {
        graph: l.graph,
        input: input.name.clone(),
        output: output.name.clone(),
    })
}

/// The graph's first tensor: the input, or the input less `mean` over `std` per channel
/// (one 1x1 depthwise kernel; the identity, DSNet's photo / 255, none).
fn normalised(
    graph: &mut Graph,
    normalise: Option<(Vec<f32>, Vec<f32>)>,
    input: &str,
) -> Result<TensorId> {
    let c = graph.shape(Graph::INPUT).c;
    match normalise {
        None => Ok(Graph::INPUT),
        Some((mean, std)) if mean.len() != c || std.len() != c => Err(Error::argument(
            "--mean",
            format!(
                "--mean and --std give {} and {} values; input '{input}' has {c} channels",
                mean.len(),
                std.len()
            ),
        )),
        Some((mean, std)) if mean.iter().all(|&m| m == 0.0) && std.iter().all(|&s| s == 1.0) => {
            Ok(Graph::INPUT)
        }
        Some((mean, std)) => {
            let scale: Vec<f32> = std.iter().map(|s| 1.0 / s).collect();
            let shift = mean.iter().zip(&scale).map(|(m, k)| -m * k).collect();
            let op = channel_affine(scale, shift, Activation::None);
            graph.add("normalise", op, &[Graph::INPUT])
        }
    }
}

/// The engine shape of the NCHW input `dims`: batch 1, channels fixed, height and width fixed
/// or given by `size` (which must agree with fixed ones).
fn input_shape(model: &OnnxModel, dims: &[Dim], size: Option<Size>) -> Result<Shape> {
    let file = &model.file;
    let [n, c, h, w] = dims else {
        return Err(Error::checkpoint(
            file,
            format!("input has rank {}; expected NCHW (rank 4)", dims.len()),
        ));
    };
    if matches!(n, Dim::Fixed(b) if *b != 1) {
        return Err(Error::checkpoint(
            file,
            format!("input batch is {n}; wgdepth runs batch 1"),
        ));
    }
    let Dim::Fixed(c) = c else {
        return Err(Error::checkpoint(file, "input channels are not fixed"));
    };
    let pick = |d: &Dim, given: Option<usize>, what: &str| -> Result<usize> {
        match (d, given) {
            (Dim::Fixed(v), Some(g)) if *v != g => Err(Error::argument(
                "--size",
                format!("the model's input {what} is fixed at {v}, but --size asks for {g}"),
            )),
            (Dim::Fixed(v) | Dim::Resizable(v), None) | (Dim::Fixed(v), Some(_)) => Ok(*v),
            (Dim::Free(_) | Dim::Resizable(_), Some(g)) => Ok(g),
            (Dim::Free(name), None) => Err(Error::argument(
                "--size",
                format!(
                    "{}: the input's {what} is free ('{name}'); give --size WxH",
                    model.file
                ),
            )),
        }
    };
    let shape = Shape {
        h: pick(h, size.map(|s| s.h), "height")?,
        w: pick(w, size.map(|s| s.w), "width")?,
        c: *c,
    };
    if shape.is_empty() {
        return Err(Error::checkpoint(
            file,
            format!("the input is {shape}; wgdepth runs non-empty images"),
        ));
    }
    Ok(shape)
}

/// Drops the nodes the output does not depend on.
fn prune(graph: &mut Graph) {
    let mut needed = vec![false; graph.tensors.len()];
    needed[graph.output] = true;
    for node in graph.nodes.iter().rev() {
        if needed[node.output] {
            for &i in &node.inputs {
                needed[i] = true;
            }
        }
    }
    graph.nodes.retain(|n| needed[n.output]);
    // Renumber the tensors left (inputs first, then in the order the nodes write them), so
    // none is left that nothing writes: the executor places every tensor.
    let mut id = vec![usize::MAX; graph.tensors.len()];
    let mut tensors = Vec::new();
    for t in graph
        .inputs
        .iter()
        .copied()
        .chain(graph.nodes.iter().map(|n| n.output))
    {
        if id[t] == usize::MAX {
            id[t] = tensors.len();
            tensors.push(graph.tensors[t]);
        }
    }
    for t in graph.inputs.iter_mut() {
        *t = id[*t];
    }
    for n in &mut graph.nodes {
        n.output = id[n.output];
        n.inputs.iter_mut().for_each(|t| *t = id[*t]);
    }
    graph.output = id[graph.output];
    graph.tensors = tensors;
}

type Step = std::result::Result<(), String>;

/// A per-channel constant of `c` channels from an ONNX operand that broadcasts (numpy's
/// rules, aligned right against NCHW) along channels only: `[]`, `[1]`, `[c,1,1]`,
/// `[1,c,1,1]`. (`[c]` aligns with the width, so it is not one.)
fn per_channel(v: &Value, c: usize) -> Option<Vec<f32>> {
    if v.dims.len() > 4 {
        return None;
    }
    let mut dims = vec![1; 4 - v.dims.len()];
    dims.extend_from_slice(&v.dims);
    if dims[0] != 1 || dims[2] != 1 || dims[3] != 1 || (dims[1] != 1 && dims[1] != c) {
        return None;
    }
    let f = v.floats();
    match f.len() {
        1 => Some(vec![f[0]; c]),
        n if n == c => Some(f),
        _ => None,
    }
}

impl Lowering<'_> {
    fn constant(&self, name: &str) -> std::result::Result<Value, String> {
        if let Some(v) = self.model.initializers.get(name) {
            return Ok(v.clone());
        }
        match self.vals.get(name) {
            Some(Val::Const(v)) => Ok(v.clone()),
            Some(_) => Err(format!(
                "input '{name}' must be a constant (known at load), it is computed from the image"
            )),
            None => Err(format!("input '{name}' is not computed before this node")),
        }
    }

    fn optional_constant(
        &self,
        node: &NodeProto,
        i: usize,
    ) -> std::result::Result<Option<Value>, String> {
        match node.input.get(i) {
            Some(name) if !name.is_empty() => self.constant(name).map(Some),
            _ => Ok(None),
        }
    }

    /// The engine tensor of input `i`, materialising a concat.
    fn act(&mut self, node: &NodeProto, i: usize) -> std::result::Result<TensorId, String> {
        let name = node
            .input
            .get(i)
            .ok_or_else(|| format!("input {i} is missing"))?;
        match self.lookup(name)? {
            Val::Act(t) => Ok(t),
            Val::Cat(parts) => self.materialise(&parts, name),
            // Zeros a conv did not take: written out.
            Val::Padded(parts, pads) => self.write_padded(&parts, pads, &format!("{name}/pad")),
            Val::Const(_) => Err(format!(
                "input '{name}' is a constant; wgdepth lowers this op on image tensors only"
            )),
            Val::Blocks { .. } => Err(format!("input '{name}' {BLOCKS_ONLY}")),
        }
    }

    /// A zero pad of `parts` (a tensor or a two-part concat, read in place) written out.
    fn write_padded(
        &mut self,
        parts: &[TensorId],
        pads: [usize; 4],
        name: &str,
    ) -> std::result::Result<TensorId, String> {
        let op = Pad {
            mode: PadMode::Constant(0.0),
            pads,
        };
        self.graph.add(name, op, parts).map_err(|e| e.to_string())
    }

    /// The constant `name` is bound to, borrowed, if it is one.
    fn const_ref(&self, name: &str) -> Option<&Value> {
        match self.vals.get(name) {
            Some(Val::Const(v)) => Some(v),
            Some(_) => None,
            None => self.model.initializers.get(name),
        }
    }

    /// The value `name` is bound to (initializers are constants).
    fn lookup(&self, name: &str) -> std::result::Result<Val, String> {
        if let Some(v) = self.vals.get(name) {
            return Ok(v.clone());
        }
        if let Some(v) = self.model.initializers.get(name) {
            return Ok(Val::Const(v.clone()));
        }
        Err(format!("input '{name}' is not computed before this node"))
    }

    /// A concat written out: an identity 1x1 conv over two parts at a time (exact: each
    /// output is one input times 1 plus zeros).
    fn materialise(
        &mut self,
        parts: &[TensorId],
        name: &str,
    ) -> std::result::Result<TensorId, String> {
        let Some(&first) = parts.first() else {
            return Err(format!("concat '{name}' of no tensors"));
        };
        let mut acc = first;
        for &p in &parts[1..] {
            let c = self.graph.shape(acc).c + self.graph.shape(p).c;
            let mut weights = vec![0.0; c * c];
            for i in 0..c {
                weights[i * c + i] = 1.0;
            }
            acc = self
                .graph
                .conv2d(
                    &format!("{name}/concat"),
                    &[acc, p],
                    (1, 1, c),
                    1,
                    Padding::Explicit(0),
                    weights,
                    vec![0.0; c],
                    Activation::None,
                )
                .map_err(|e| e.to_string())?;
        }
        Ok(acc)
    }

    /// The engine tensor of the graph output `name`: a concat written out, the identity a
    /// kernel of its own.
    fn output(&mut self, name: &str) -> std::result::Result<TensorId, String> {
        let out = match self.vals.get(name) {
            Some(Val::Act(t)) => *t,
            Some(Val::Cat(parts)) => {
                let parts = parts.clone();
                self.materialise(&parts, name)?
            }
            Some(Val::Padded(parts, pads)) => {
                let (parts, pads) = (parts.clone(), *pads);
                self.write_padded(&parts, pads, name)?
            }
            Some(Val::Const(_)) => return Err(format!("output '{name}' is a constant")),
            Some(Val::Blocks { .. }) => return Err(format!("output '{name}' {BLOCKS_ONLY}")),
            None => return Err(format!("no node computes output '{name}'")),
        };
        if out != Graph::INPUT {
            return Ok(out);
        }
        // The graph is the identity: one exact kernel, so the output is a tensor of its own.
        let c = self.graph.shape(out).c;
        let op = channel_affine(vec![1.0; c], vec![0.0; c], Activation::None);
        self.graph.add(name, op, &[out]).map_err(|e| e.to_string())
    }

    /// Adds `op` over `inputs` as `node`'s kernel and binds `node`'s output to it.
    fn emit(
        &mut self,
        node: &NodeProto,
        name: &str,
        op: impl Into<Op>,
        inputs: &[TensorId],
    ) -> Step {
        let t = self
            .graph
            .add(name, op, inputs)
            .map_err(|e| e.to_string())?;
        self.bind(node, Val::Act(t));
        Ok(())
    }

    /// A conv's bias (input 2) of `cout` values, zeros where it has none.
    fn bias(&self, node: &NodeProto, cout: usize) -> std::result::Result<Vec<f32>, String> {
        match self.optional_constant(node, 2)? {
            Some(b) if b.len() == cout => Ok(b.floats()),
            Some(b) => Err(format!("bias has {} values for {cout} outputs", b.len())),
            None => Ok(vec![0.0; cout]),
        }
    }

    fn bind(&mut self, node: &NodeProto, v: Val) {
        if let Some(out) = node.output.first() {
            self.vals.insert(out.clone(), v);
        }
    }

    /// A 1x1 stride-1 conv of `x`; after a nearest upsample read by nothing else it runs
    /// before the upsample, on a fraction of the pixels (each output pixel is a copy, so the
    /// same bits).
    fn pointwise(&mut self, node: &NodeProto, name: &str, op: Pointwise, x: TensorId) -> Step {
        let Some(src) = self.nearest_upsample_of(x) else {
            return self.emit(node, name, op, &[x]);
        };
        let out = self.graph.shape(x);
        let low = self
            .graph
            .add(&format!("{name}/before_upsample"), op, &[src])
            .map_err(|e| e.to_string())?;
        let up = Resize {
            mode: ResizeMode::Nearest,
            out: Size { w: out.w, h: out.h },
            add_skip: false,
        };
        self.emit(node, name, up, &[low])
    }

    /// The input of the nearest resize (no skip add) that wrote `t`, where nothing else
    /// reads `t`.
    fn nearest_upsample_of(&mut self, t: TensorId) -> Option<TensorId> {
        let is_nearest = matches!(
            self.sole_producer(t),
            Some(Op::Resize(Resize {
                mode: ResizeMode::Nearest,
                add_skip: false,
                ..
            }))
        );
        let node = self.graph.nodes.iter().rev().find(|n| n.output == t)?;
        is_nearest.then(|| node.inputs[0])
    }

    /// The node that produced tensor `t`, for fusing into, when nothing but the node being
    /// lowered reads it: no later node and no graph output reads any value bound to `t` (an
    /// alias made by Identity or by an earlier fusion, a concat or pad over it), and no kernel
    /// already emitted reads `t` (it would see the fused result).
    fn sole_producer(&mut self, t: TensorId) -> Option<&mut Op> {
        self.producer_read_by(t, 0)
    }

    /// As [`Self::sole_producer`], `emitted` kernels already emitted allowed to read `t`.
    fn producer_read_by(&mut self, t: TensorId, emitted: usize) -> Option<&mut Op> {
        if self
            .graph
            .nodes
            .iter()
            .filter(|n| n.inputs.contains(&t))
            .count()
            != emitted
        {
            return None;
        }
        let later: usize = self
            .vals
            .iter()
            .filter(|(_, v)| match v {
                Val::Act(a) => *a == t,
                Val::Cat(parts) | Val::Padded(parts, _) => parts.contains(&t),
                Val::Blocks { x, .. } => *x == t,
                Val::Const(_) => false,
            })
            .map(|(name, _)| self.readers.get(name).copied().unwrap_or(0))
            .sum();
        if later != 0 || t == Graph::INPUT {
            return None;
        }
        self.graph
            .nodes
            .iter_mut()
            .rev()
            .find(|n| n.output == t)
            .map(|n| &mut n.op)
    }

    fn node(&mut self, node: &NodeProto) -> Step {
        for name in node.input.iter().filter(|n| !n.is_empty()) {
            if let Some(r) = self.readers.get_mut(name) {
                *r = r.saturating_sub(1);
            }
        }
        let op = node.op_type();
        // The inputs as constants (`None` for an absent optional one), where all are; borrowed,
        // as they are weights as often as shapes.
        let consts: Option<Vec<Option<&Value>>> = node
            .input
            .iter()
            .map(|name| match name.as_str() {
                "" => Some(None),
                name => self.const_ref(name).map(Some),
            })
            .collect();
        if op == "Constant" {
            let v = fold::constant(node)?;
            self.bind(node, Val::Const(v));
            return Ok(());
        }
        if op == "DequantizeLinear" {
            let ins = consts.ok_or("DequantizeLinear of a computed tensor")?;
            let v = dequantize(node, &ins)?;
            self.bind(node, Val::Const(v));
            return Ok(());
        }
        if let Some(ins) = &consts
            && fold::FOLDED.contains(&op)
            && !ins.is_empty()
        {
            let v = fold::eval(node, ins)?;
            self.bind(node, Val::Const(v));
            return Ok(());
        }
        match op {
            "Identity" | "Dropout" => {
                let v = self.lookup(input_name(node, 0)?)?;
                self.bind(node, v);
                Ok(())
            }
            "Shape" => self.shape(node),
            "Conv" => self.conv(node),
            "ConvTranspose" => self.conv_transpose(node),
            "BatchNormalization" => self.batch_norm(node),
            "Relu" | "LeakyRelu" | "Sigmoid" | "Clip" | "Elu" | "Tanh" | "HardSwish"
            | "HardSigmoid" | "Softplus" | "PRelu" | "Reciprocal" => self.activation(node),
            "Pad" => self.pad(node),
            "MaxPool" | "AveragePool" | "GlobalAveragePool" => self.pool(node),
            "Add" | "Sub" | "Mul" | "Div" => self.arithmetic(node),
            "Concat" => self.concat(node),
            "Resize" => self.resize(node),
            "DepthToSpace" => self.depth_to_space(node),
            "Reshape" => self.reshape(node),
            "Transpose" => self.transpose(node),
            "Squeeze" => self.squeeze(node),
            other => Err(format!(
                "op {other} is not supported yet (wgdepth lowers {})",
                LOWERED.join(", ")
            )),
        }
    }

    fn shape(&mut self, node: &NodeProto) -> Step {
        let dims: Vec<i64> = match self.lookup(input_name(node, 0)?)? {
            Val::Const(v) => v.dims.iter().map(|&d| d as i64).collect(),
            Val::Act(t) => {
                let s = self.graph.shape(t);
                vec![1, s.c as i64, s.h as i64, s.w as i64]
            }
            Val::Cat(parts) => {
                let s = self.graph.shape(parts[0]);
                let c: usize = parts.iter().map(|&p| self.graph.shape(p).c).sum();
                vec![1, c as i64, s.h as i64, s.w as i64]
            }
            Val::Padded(parts, [top, left, bottom, right]) => {
                let s = self.graph.shape(parts[0]);
                let c: usize = parts.iter().map(|&p| self.graph.shape(p).c).sum();
                let (h, w) = (s.h + top + bottom, s.w + left + right);
                vec![1, c as i64, h as i64, w as i64]
            }
            Val::Blocks { dims, .. } => dims.iter().map(|&d| d as i64).collect(),
        };
        let r = dims.len() as i64;
        let clamp = |x: i64| (if x < 0 { x + r } else { x }).clamp(0, r) as usize;
        let (s, e) = (
            clamp(int_attr(node, "start", 0)),
            clamp(int_attr(node, "end", r)),
        );
        self.bind(node, Val::Const(Value::ints(dims[s..e.max(s)].to_vec())));
        Ok(())
    }

    /// The conv attributes common to Conv and ConvTranspose: the strides and dilations
    /// (height, width) and the pads `[top, left, bottom, right]`.
    #[allow(clippy::type_complexity)]
    fn window(
        &self,
        node: &NodeProto,
        k: (usize, usize),
    ) -> std::result::Result<((usize, usize), (usize, usize), [usize; 4], String), String> {
        let stride = match ints_attr(node, "strides")[..] {
            [] => (1, 1),
            [s, t] if (1..=MAX_SIDE).contains(&s) && (1..=MAX_SIDE).contains(&t) => {
                (s as usize, t as usize)
            }
            ref other => {
                return Err(format!(
                    "attribute strides {other:?}: expected two of 1 to {MAX_SIDE}"
                ));
            }
        };
        let dilation = match ints_attr(node, "dilations")[..] {
            [] => (1, 1),
            [dy, dx] if (1..=64).contains(&dy) && (1..=64).contains(&dx) => {
                (dy as usize, dx as usize)
            }
            ref other => {
                return Err(format!(
                    "attribute dilations {other:?}: expected two of 1 to 64"
                ));
            }
        };
        let ks = ints_attr(node, "kernel_shape");
        if !ks.is_empty() && ks != [k.0 as i64, k.1 as i64] {
            return Err(format!(
                "attribute kernel_shape {ks:?} disagrees with the weights' {}x{}",
                k.0, k.1
            ));
        }
        let (pads, auto) = pads_and_auto(node)?;
        Ok((stride, dilation, pads, auto))
    }

    /// GlobalAveragePool of `x`: one window over the whole map, or over a large one the mean of
    /// the rows' means (the same average): llvmpipe ends any loop after 65535 iterations, so
    /// one loop over a 512x160 map (DSNet's prepare_disp) averages its first 128 rows,
    /// silently; two passes loop at most a side each.
    fn global_average(&mut self, node: &NodeProto, x: TensorId) -> Step {
        let s = self.graph.shape(x);
        let whole = |kernel| Pool {
            kind: PoolKind::Average,
            kernel,
            stride: (1, 1),
            dilation: (1, 1),
            pads: [0; 4],
            ceil: false,
            count_include_pad: false,
        };
        if s.h * s.w <= GLOBAL_POOL_TAPS {
            return self.emit(node, name_of(node), whole((s.h, s.w)), &[x]);
        }
        let rows = self
            .graph
            .add(&format!("{}/rows", name_of(node)), whole((1, s.w)), &[x])
            .map_err(|e| e.to_string())?;
        self.emit(node, name_of(node), whole((s.h, 1)), &[rows])
    }

    /// MaxPool, AveragePool and GlobalAveragePool (a window over the whole input).
    fn pool(&mut self, node: &NodeProto) -> Step {
        let x = self.act(node, 0)?;
        let s = self.graph.shape(x);
        let kind = if node.op_type() == "MaxPool" {
            PoolKind::Max
        } else {
            PoolKind::Average
        };
        if node.output.iter().skip(1).any(|o| !o.is_empty()) {
            return Err("the Indices output is not supported".into());
        }
        if int_attr(node, "storage_order", 0) != 0 {
            return Err("attribute storage_order 1 is not supported".into());
        }
        if node.op_type() == "GlobalAveragePool" {
            return self.global_average(node, x);
        }
        let op = {
            let pair =
                |name: &str, default: usize| -> std::result::Result<(usize, usize), String> {
                    match ints_attr(node, name)[..] {
                        [] => Ok((default, default)),
                        [a, b] if (1..=MAX_SIDE).contains(&a) && (1..=MAX_SIDE).contains(&b) => {
                            Ok((a as usize, b as usize))
                        }
                        ref other => Err(format!(
                            "attribute {name} {other:?}: expected two values from 1 to {MAX_SIDE}"
                        )),
                    }
                };
            let kernel = match ints_attr(node, "kernel_shape")[..] {
                [_, _] => pair("kernel_shape", 1)?,
                ref other => {
                    return Err(format!(
                        "attribute kernel_shape {other:?}: expected 2-D pooling"
                    ));
                }
            };
            let (stride, dilation) = (pair("strides", 1)?, pair("dilations", 1)?);
            let (pads, auto) = pads_and_auto(node)?;
            let pads = match auto.as_str() {
                "NOTSET" => pads,
                "VALID" => [0; 4],
                "SAME_UPPER" | "SAME_LOWER" => {
                    let total = |n: usize, k: usize, st: usize, d: usize| {
                        ((n.div_ceil(st) - 1) * st + (k - 1) * d + 1).saturating_sub(n)
                    };
                    let (th, tw) = (
                        total(s.h, kernel.0, stride.0, dilation.0),
                        total(s.w, kernel.1, stride.1, dilation.1),
                    );
                    let before = |t: usize| {
                        if auto == "SAME_UPPER" {
                            t / 2
                        } else {
                            t - t / 2
                        }
                    };
                    [before(th), before(tw), th - before(th), tw - before(tw)]
                }
                other => return Err(format!("attribute auto_pad {other} is unknown")),
            };
            Pool {
                kind,
                kernel,
                stride,
                dilation,
                pads,
                ceil: int_attr(node, "ceil_mode", 0) != 0,
                count_include_pad: int_attr(node, "count_include_pad", 0) != 0,
            }
        };
        self.emit(node, name_of(node), op, &[x])
    }

    /// `Pad` over height and width: zeros kept for the conv after it (written out only where
    /// something else reads them), reflect, edge and other constants a pad kernel.
    fn pad(&mut self, node: &NodeProto) -> Step {
        let mode = attribute(node, "mode").map_or_else(
            || "constant".into(),
            |a| String::from_utf8_lossy(a.s()).into_owned(),
        );
        if attribute(node, "pads").is_some() {
            return Err("attribute pads (opset 2-10): export at opset 11 or later".into());
        }
        let value = match self.optional_constant(node, 2)? {
            Some(v) => *v.floats().first().ok_or("constant_value is empty")?,
            None => 0.0,
        };
        let mode = match mode.as_str() {
            "constant" => PadMode::Constant(value),
            "reflect" => PadMode::Reflect,
            "edge" => PadMode::Edge,
            "wrap" => PadMode::Wrap,
            other => {
                return Err(format!(
                    "attribute mode {other} is not supported (constant, reflect, edge and wrap are)"
                ));
            }
        };
        let spec = self.constant(input_name(node, 1)?)?.to_ints();
        let axes: Vec<i64> = match self.optional_constant(node, 3)? {
            Some(a) => a
                .to_ints()
                .iter()
                .map(|&x| if x < 0 { x + 4 } else { x })
                .collect(),
            None => (0..4).collect(),
        };
        if spec.len() != 2 * axes.len() {
            return Err(format!(
                "pads {spec:?} for axes {axes:?}: expected two per axis"
            ));
        }
        let mut full = [0i64; 8];
        for (k, &a) in axes.iter().enumerate() {
            if !(0..4).contains(&a) {
                return Err(format!("axes {axes:?}: expected axes of a 4-D tensor"));
            }
            full[a as usize] = spec[k];
            full[a as usize + 4] = spec[k + axes.len()];
        }
        let [0, 0, top, left, 0, 0, bottom, right] = full else {
            return Err(format!("pads {spec:?}: wgdepth pads height and width only"));
        };
        let side = |p: i64| usize::try_from(p).ok().filter(|&p| p <= MAX_SIDE as usize);
        let (Some(t), Some(l), Some(b), Some(r)) =
            (side(top), side(left), side(bottom), side(right))
        else {
            return Err(format!("pads {spec:?}: negative or too large"));
        };
        let op = Pad {
            mode,
            pads: [t, l, b, r],
        };
        // The pad kernel reads a two-part concat in place (a decoder's skip concat, padded
        // before its conv), so it is never written out for it.
        if mode != PadMode::Constant(0.0)
            && let Val::Cat(parts) = self.lookup(input_name(node, 0)?)?
            && parts.len() == 2
        {
            return self.emit(node, name_of(node), op, &parts);
        }
        if mode == PadMode::Constant(0.0) {
            // Zeros before a conv are its padding; a two-part concat stays unwritten.
            let parts = match self.lookup(input_name(node, 0)?)? {
                Val::Cat(parts) if parts.len() == 2 => parts,
                _ => vec![self.act(node, 0)?],
            };
            self.bind(node, Val::Padded(parts, [t, l, b, r]));
            return Ok(());
        }
        let x = self.act(node, 0)?;
        self.emit(node, name_of(node), op, &[x])
    }

    fn conv(&mut self, node: &NodeProto) -> Step {
        let w = self
            .constant(input_name(node, 1)?)
            .map_err(|m| format!("weights: {m}"))?;
        let [cout, cin_g, kh, kw] = w.dims[..] else {
            return Err(format!(
                "weights have shape {:?}; expected [cout, cin/group, kh, kw]",
                w.dims
            ));
        };
        let bias = self.bias(node, cout)?;
        let group = int_attr(node, "group", 1);
        if !(1..=cout as i64).contains(&group) || cout % group as usize != 0 {
            return Err(format!(
                "attribute group {group} does not divide the {cout} output channels"
            ));
        }
        let group = group as usize;
        let (strides, dilation, pads, auto) = self.window(node, (kh, kw))?;
        if strides.0 != strides.1 {
            return Err(format!(
                "attribute strides {strides:?}: wgdepth's convs take one stride for both axes"
            ));
        }
        let stride = strides.0;
        // A dilated kernel runs as the dense kernel with zeros between its taps (exact; the
        // zeros cost MACs).
        let (wf, (kh, kw)) = dilate(&w.floats(), (cout, cin_g, kh, kw), dilation)?;
        let depthwise = group > 1 && group == cout && cin_g == 1;
        let (parts, padding) = self.conv_input(node, pads, &auto, (kh, kw), stride, depthwise)?;
        let cin: usize = parts.iter().map(|&p| self.graph.shape(p).c).sum();
        if cin_g * group != cin {
            return Err(format!(
                "weights take {cin_g} x group {group} input channels, the input has {cin}"
            ));
        }
        let name = name_of(node).to_string();
        let t = if !depthwise {
            // Groups (other than depthwise ones) run as one dense conv, zeros off the
            // diagonal blocks (exact; the zeros cost MACs).
            let dense = ungroup(&wf, (cout, cin_g, kh * kw), group)?;
            let hwio = oihw_to_hwio(&dense, (cout, cin, kh, kw));
            if (kh, kw, stride, padding, parts.len()) == (1, 1, 1, Padding::Explicit(0), 1) {
                let op = Pointwise {
                    cin,
                    cout,
                    weights: hwio,
                    bias,
                    act: Activation::None,
                };
                return self.pointwise(node, &name, op, parts[0]);
            }
            // A reflect pad read by it alone, mirrored as it reads (the pad is then pruned).
            let (parts, padding, reflect) = match self.reflect_pad_of(&parts, padding, (kh, kw)) {
                Some((mirrored, p)) => (mirrored, Padding::Explicit(p), true),
                None => (parts, padding, false),
            };
            let op = Conv2d {
                kh,
                kw,
                stride,
                padding,
                cin,
                cout,
                weights: hwio,
                bias,
                act: Activation::None,
                reflect,
            };
            self.graph.add(&name, op, &parts)
        } else {
            // A depthwise conv's [c][1][kh][kw] as its [kh][kw][c]. (With a channel
            // multiplier it is a grouped conv above.)
            let hwio = oihw_to_hwio(&wf, (cout, 1, kh, kw));
            let op = Depthwise {
                kh,
                kw,
                stride,
                padding,
                c: cin,
                weights: hwio,
                bias,
                act: Activation::None,
            };
            self.graph.add(&name, op, &parts)
        }
        .map_err(|e| e.to_string())?;
        self.bind(node, Val::Act(t));
        Ok(())
    }

    /// Where a conv of a `k` window without padding of its own reads only a reflect pad of
    /// `p` on every side (`p` smaller than the sides), read by nothing else: the pad's inputs
    /// and `p`, for the conv to mirror them itself.
    fn reflect_pad_of(
        &mut self,
        parts: &[TensorId],
        padding: Padding,
        (kh, kw): (usize, usize),
    ) -> Option<(Vec<TensorId>, usize)> {
        let [t] = *parts else { return None };
        if padding != Padding::Explicit(0) || kh < 2 || kw < 2 {
            return None;
        }
        let Some(Op::Pad(Pad {
            mode: PadMode::Reflect,
            pads: [p, l, b, r],
        })) = self.sole_producer(t).map(|o| o.clone())
        else {
            return None;
        };
        let node = self.graph.nodes.iter().rev().find(|n| n.output == t)?;
        let s = self.graph.shape(node.inputs[0]);
        ([l, b, r] == [p; 3] && p > 0 && p < s.h && p < s.w).then(|| (node.inputs.clone(), p))
    }

    /// A conv's input parts (a concat read in place, at most two parts; one where `whole`)
    /// and its padding: a zero Pad before it folded in, pads the engine's padding cannot say
    /// applied by a pad kernel first.
    fn conv_input(
        &mut self,
        node: &NodeProto,
        mut pads: [usize; 4],
        auto: &str,
        k: (usize, usize),
        stride: usize,
        whole: bool,
    ) -> std::result::Result<(Vec<TensorId>, Padding), String> {
        let mut auto = auto;
        let parts = match self.lookup(input_name(node, 0)?)? {
            Val::Act(t) => vec![t],
            Val::Cat(p) => p,
            Val::Blocks { .. } => return Err(format!("input 0 {BLOCKS_ONLY}")),
            Val::Padded(cat, extra) => {
                // Zeros padded before the conv are the conv's own zero padding; its SAME or
                // VALID pads (TF's, over the padded size) made explicit first.
                if auto != "NOTSET" {
                    let s = self.graph.shape(cat[0]);
                    let size = (s.h + extra[0] + extra[2], s.w + extra[1] + extra[3]);
                    pads = auto_pads(auto, size, k, stride)?;
                    auto = "NOTSET";
                }
                for (p, e) in pads.iter_mut().zip(extra) {
                    *p += e;
                }
                cat
            }
            Val::Const(_) => return Err("input is a constant".into()),
        };
        let parts = if parts.len() > 2 || whole {
            let t = self.materialise(&parts, name_of(node))?;
            vec![t]
        } else {
            parts
        };
        let first = self.graph.shape(parts[0]);
        match padding(auto, pads, (first.h, first.w), k, stride) {
            Ok(p) => Ok((parts, p)),
            Err(_) if auto == "NOTSET" && parts.len() == 1 => {
                // Pads the conv's own padding cannot say (per axis, or one side only): a zero
                // pad kernel first, exact, then a conv without padding.
                let op = Pad {
                    mode: PadMode::Constant(0.0),
                    pads,
                };
                let padded = self
                    .graph
                    .add(&format!("{}/pad", name_of(node)), op, &parts);
                Ok((
                    vec![padded.map_err(|e| e.to_string())?],
                    Padding::Explicit(0),
                ))
            }
            Err(e) => Err(e),
        }
    }

    fn conv_transpose(&mut self, node: &NodeProto) -> Step {
        let w = self
            .constant(input_name(node, 1)?)
            .map_err(|m| format!("weights: {m}"))?;
        let [cin, cout_g, kh, kw] = w.dims[..] else {
            return Err(format!(
                "weights have shape {:?}; expected [cin, cout/group, kh, kw]",
                w.dims
            ));
        };
        let group = int_attr(node, "group", 1);
        if !(1..=cin as i64).contains(&group) || cin % group as usize != 0 {
            return Err(format!(
                "attribute group {group} does not divide the {cin} input channels"
            ));
        }
        let group = group as usize;
        let cout = cout_g * group;
        let (stride, dilation, pads, auto) = self.window(node, (kh, kw))?;
        // Dilated and grouped kernels run dense, zeros between the taps and off the diagonal
        // blocks (exact; the zeros cost MACs).
        let (wf, (kh, kw)) = dilate(&w.floats(), (cin, cout_g, kh, kw), dilation)?;
        // [cin][cout / group] grouped along cin, as a Conv's [cout][cin / group] along cout.
        let wf = ungroup(&wf, (cin, cout_g, kh * kw), group)?;
        let bias = self.bias(node, cout)?;
        let x = self.act(node, 0)?;
        let s = self.graph.shape(x);
        let padding = transposed_padding(node, (s.h, s.w), (kh, kw), stride, pads, &auto)?;
        let mut hwio = vec![0.0; wf.len()];
        for i in 0..cin {
            for o in 0..cout {
                for t in 0..kh * kw {
                    hwio[(t * cin + i) * cout + o] = wf[(i * cout + o) * kh * kw + t];
                }
            }
        }
        let op = TransposedConv {
            kh,
            kw,
            stride,
            padding,
            cin,
            cout,
            weights: hwio,
            bias,
            act: Activation::None,
        };
        self.emit(node, name_of(node), op, &[x])
    }

    /// A per-channel `x * scale + shift` on input 0: folded into the producing kernel's
    /// weights where that has no other reader and no activation yet, else a 1x1 depthwise.
    fn affine(&mut self, node: &NodeProto, scale: Vec<f32>, shift: Vec<f32>) -> Step {
        let x = self.act(node, 0)?;
        let c = self.graph.shape(x).c;
        if let Some(op) = self.sole_producer(x) {
            let folded = match op {
                Op::Conv2d(Conv2d {
                    weights,
                    bias,
                    act: Activation::None,
                    ..
                })
                | Op::Pointwise(Pointwise {
                    weights,
                    bias,
                    act: Activation::None,
                    ..
                })
                | Op::Depthwise(Depthwise {
                    weights,
                    bias,
                    act: Activation::None,
                    ..
                })
                | Op::TransposedConv(TransposedConv {
                    weights,
                    bias,
                    act: Activation::None,
                    ..
                }) => {
                    for (i, w) in weights.iter_mut().enumerate() {
                        *w *= scale[i % c];
                    }
                    for (o, b) in bias.iter_mut().enumerate() {
                        *b = *b * scale[o] + shift[o];
                    }
                    true
                }
                _ => false,
            };
            if folded {
                self.bind(node, Val::Act(x));
                return Ok(());
            }
        }
        let op = channel_affine(scale, shift, Activation::None);
        self.emit(node, name_of(node), op, &[x])
    }

    fn batch_norm(&mut self, node: &NodeProto) -> Step {
        if int_attr(node, "training_mode", 0) != 0 {
            return Err("attribute training_mode 1: only inference batch norm is lowered".into());
        }
        let eps = attribute(node, "epsilon").map_or(1e-5, |a| a.f()) as f64;
        let get = |i: usize| self.constant(node.input.get(i).map_or("", |s| s.as_str()));
        let (g, b, m, v) = (
            get(1)?.floats(),
            get(2)?.floats(),
            get(3)?.floats(),
            get(4)?.floats(),
        );
        let c = g.len();
        if [b.len(), m.len(), v.len()] != [c; 3] {
            return Err("scale, B, mean and var differ in length".into());
        }
        let scale: Vec<f32> = (0..c)
            .map(|i| (g[i] as f64 / (v[i] as f64 + eps).sqrt()) as f32)
            .collect();
        let shift: Vec<f32> = (0..c)
            .map(|i| (b[i] as f64 - m[i] as f64 * scale[i] as f64) as f32)
            .collect();
        self.affine(node, scale, shift)
    }

    /// PRelu with a slope per channel, in four exact kernels: `r = relu(x)`, `n = x - r` (x
    /// where negative, else 0), `s = n * slope`, `r + s` (one of the two is 0).
    fn prelu_per_channel(&mut self, node: &NodeProto, slope: &Value) -> Step {
        let x = self.act(node, 0)?;
        let c = self.graph.shape(x).c;
        let slopes = per_channel(slope, c).ok_or_else(|| {
            format!(
                "slope of shape {:?}: expected one slope or one per channel ([{c}, 1, 1])",
                slope.dims
            )
        })?;
        let name = name_of(node).to_string();
        let mut add = |what: &str, op: Op, ins: &[TensorId]| {
            self.graph
                .add(&format!("{name}/{what}"), op, ins)
                .map_err(|e| e.to_string())
        };
        let relu = channel_affine(vec![1.0; c], vec![0.0; c], Activation::Relu);
        let r = add("relu", relu.into(), &[x])?;
        let n = add(
            "negative",
            Binary {
                kind: BinaryKind::Sub,
            }
            .into(),
            &[x, r],
        )?;
        let scaled = channel_affine(slopes, vec![0.0; c], Activation::None);
        let s = add("scaled", scaled.into(), &[n])?;
        self.emit(
            node,
            &name,
            Binary {
                kind: BinaryKind::Add,
            },
            &[r, s],
        )
    }

    fn activation(&mut self, node: &NodeProto) -> Step {
        let act = match node.op_type() {
            "Relu" => Activation::Relu,
            "Sigmoid" => Activation::Sigmoid,
            "LeakyRelu" => Activation::LeakyRelu(attribute(node, "alpha").map_or(0.01, |a| a.f())),
            "Elu" => Activation::Elu(attribute(node, "alpha").map_or(1.0, |a| a.f())),
            "Tanh" => Activation::Tanh,
            "HardSwish" => Activation::HardSwish,
            "Softplus" => Activation::Softplus,
            "Reciprocal" => Activation::Reciprocal,
            "HardSigmoid" => {
                let beta = attribute(node, "beta").map_or(0.5, |a| a.f());
                if beta != 0.5 {
                    return Err(format!(
                        "attribute beta {beta}: wgdepth's hard sigmoid has beta 0.5"
                    ));
                }
                Activation::HardSigmoid(attribute(node, "alpha").map_or(0.2, |a| a.f()))
            }
            "PRelu" => {
                // One slope for every channel is a leaky ReLU, fused where it can be.
                let slope = self.constant(input_name(node, 1)?)?;
                let f = slope.floats();
                match f.first() {
                    Some(&a) if f.iter().all(|&v| v == a) => Activation::LeakyRelu(a),
                    _ => return self.prelu_per_channel(node, &slope),
                }
            }
            _ => {
                let lo = self
                    .optional_constant(node, 1)?
                    .and_then(|v| v.floats().first().copied());
                let hi = self
                    .optional_constant(node, 2)?
                    .and_then(|v| v.floats().first().copied());
                match (lo, hi) {
                    (Some(0.0), Some(6.0)) => Activation::Relu6,
                    (Some(0.0), None) => Activation::Relu,
                    (lo, hi) => {
                        return Err(format!(
                            "Clip to [{lo:?}, {hi:?}]: wgdepth lowers Clip(0, 6) and Clip(0)"
                        ));
                    }
                }
            }
        };
        let x = self.act(node, 0)?;
        // An activation after a nearest upsample of a conv's output (read by nothing else) is
        // the conv's: each output pixel is a copy, so the order does not change a bit.
        let upsampled = self.nearest_upsample_of(x);
        let producer = match upsampled {
            Some(src) => self.producer_read_by(src, 1),
            None => self.sole_producer(x),
        };
        if let Some(op) = producer {
            let slot = match op {
                Op::Conv2d(o) => Some(&mut o.act),
                Op::Pointwise(o) => Some(&mut o.act),
                Op::Depthwise(o) => Some(&mut o.act),
                Op::TransposedConv(o) => Some(&mut o.act),
                _ => None,
            };
            if let Some(slot) = slot.filter(|a| **a == Activation::None) {
                *slot = act;
                self.bind(node, Val::Act(x));
                return Ok(());
            }
        }
        let c = self.graph.shape(x).c;
        let op = channel_affine(vec![1.0; c], vec![0.0; c], act);
        self.emit(node, name_of(node), op, &[x])
    }

    fn arithmetic(&mut self, node: &NodeProto) -> Step {
        let op = node.op_type();
        let (a, b) = (
            self.lookup(input_name(node, 0)?)?,
            self.lookup(input_name(node, 1)?)?,
        );
        match (a, b) {
            (Val::Const(_), Val::Const(_)) => Err(format!("{op} of two constants was not folded")),
            (Val::Const(k), _) if matches!(op, "Add" | "Mul") => {
                // Commutative: put the image first.
                let mut swapped = node.clone();
                swapped.input.swap(0, 1);
                self.scalar_op(&swapped, &k)
            }
            (_, Val::Const(k)) => self.scalar_op(node, &k),
            (Val::Const(k), x) if op == "Sub" => {
                // k - x = x * -1 + k, exact.
                let c = self.channels(&x).unwrap_or(0);
                let k = per_channel(&k, c).ok_or_else(|| {
                    format!(
                        "constant of shape {:?} is neither a scalar nor per channel ({c})",
                        k.dims
                    )
                })?;
                let mut swapped = node.clone();
                swapped.input.swap(0, 1);
                self.affine(&swapped, vec![-1.0; c], k)
            }
            (Val::Const(_), _) => Err(format!(
                "{op} of a constant by an image tensor is not supported yet"
            )),
            _ => {
                let x = self.act(node, 0)?;
                let y = self.act(node, 1)?;
                let (sx, sy) = (self.graph.shape(x), self.graph.shape(y));
                if op == "Add" && sx == sy {
                    // A resize read by nothing but this Add is the resize-add kernel's own
                    // upsample (the resize left unread, pruned); the sum is the same bits.
                    for (a, b) in [(x, y), (y, x)] {
                        let Some(Op::Resize(r)) = self.sole_producer(a).map(|o| o.clone()) else {
                            continue;
                        };
                        let small = self
                            .graph
                            .nodes
                            .iter()
                            .rev()
                            .find(|n| n.output == a)
                            .map(|n| n.inputs[0]);
                        if let (false, Some(small)) = (r.add_skip, small) {
                            let op = Resize {
                                add_skip: true,
                                ..r
                            };
                            return self.emit(node, name_of(node), op, &[small, b]);
                        }
                    }
                    // resize to the same size, nearest, is the identity (s = d exactly), and
                    // its skip add is the sum: the vectorised kernel, fused where it can be.
                    let op = Resize {
                        mode: ResizeMode::Nearest,
                        out: Size { w: sx.w, h: sx.h },
                        add_skip: true,
                    };
                    return self.emit(node, name_of(node), op, &[x, y]);
                }
                let kind = match op {
                    "Add" => BinaryKind::Add,
                    "Sub" => BinaryKind::Sub,
                    "Mul" => BinaryKind::Mul,
                    _ => BinaryKind::Div,
                };
                self.emit(node, name_of(node), Binary { kind }, &[x, y])
            }
        }
    }

    /// The channels of an image value (`None` for a constant).
    fn channels(&self, v: &Val) -> Option<usize> {
        match v {
            Val::Act(t) => Some(self.graph.shape(*t).c),
            Val::Cat(p) | Val::Padded(p, _) => Some(p.iter().map(|&t| self.graph.shape(t).c).sum()),
            Val::Const(_) | Val::Blocks { .. } => None,
        }
    }

    /// Image tensor (input 0) with a scalar or per-channel constant.
    fn scalar_op(&mut self, node: &NodeProto, k: &Value) -> Step {
        let x = self.lookup(input_name(node, 0)?)?;
        let c = self
            .channels(&x)
            .ok_or_else(|| format!("{} of two constants was not folded", node.op_type()))?;
        let k = per_channel(k, c).ok_or_else(|| {
            format!(
                "constant of shape {:?} is neither a scalar nor per channel ({c})",
                k.dims
            )
        })?;
        let (scale, shift) = match node.op_type() {
            "Add" => (vec![1.0; c], k),
            "Sub" => (vec![1.0; c], k.iter().map(|v| -v).collect()),
            "Mul" => (k, vec![0.0; c]),
            _ => (k.iter().map(|v| 1.0 / v).collect(), vec![0.0; c]),
        };
        self.affine(node, scale, shift)
    }

    fn concat(&mut self, node: &NodeProto) -> Step {
        let ax = int_attr(node, "axis", 1);
        if ax != 1 && ax != -3 {
            return Err(format!(
                "attribute axis {ax}: wgdepth concatenates image tensors along channels (axis 1)"
            ));
        }
        let mut parts = Vec::new();
        for name in &node.input {
            match self.lookup(name)? {
                Val::Act(t) => parts.push(t),
                Val::Cat(p) => parts.extend(p),
                Val::Padded(p, pads) => {
                    parts.push(self.write_padded(&p, pads, &format!("{name}/pad"))?);
                }
                Val::Const(_) => {
                    return Err(format!(
                        "input '{name}' is a constant; Concat of a constant with an image is not supported"
                    ));
                }
                Val::Blocks { .. } => return Err(format!("input '{name}' {BLOCKS_ONLY}")),
            }
        }
        let Some(&first) = parts.first() else {
            return Err("Concat of no inputs".into());
        };
        let s = self.graph.shape(first);
        if let Some(&o) = parts
            .iter()
            .find(|&&p| (self.graph.shape(p).h, self.graph.shape(p).w) != (s.h, s.w))
        {
            return Err(format!(
                "inputs differ in size ({s} and {})",
                self.graph.shape(o)
            ));
        }
        self.bind(node, Val::Cat(parts));
        Ok(())
    }

    /// A Squeeze of an image tensor that drops only its batch or single channel axis, as the
    /// graph's output (MiDaS's `torch.squeeze(out, dim=1)`): the same engine tensor, whose
    /// values are in the squeezed layout already.
    fn squeeze(&mut self, node: &NodeProto) -> Step {
        let is_output = self.model.outputs.first().map(|p| p.name.as_str())
            == node.output.first().map(|o| o.as_str());
        let x = self.act(node, 0)?;
        let s = self.graph.shape(x);
        let axes = match self.optional_constant(node, 1)? {
            Some(v) => v.to_ints(),
            None => ints_attr(node, "axes"),
        };
        let dims = [1, s.c, s.h, s.w];
        let axes: Vec<i64> = if axes.is_empty() {
            (0..4).filter(|&a| dims[a as usize] == 1).collect()
        } else {
            axes.iter()
                .map(|&a| if a < 0 { a + 4 } else { a })
                .collect()
        };
        if !is_output
            || axes
                .iter()
                .any(|&a| !(0..2).contains(&a) || dims[a as usize] != 1)
        {
            return Err(format!(
                "Squeeze of axes {axes:?} of {dims:?}: wgdepth drops only the batch or a single channel axis, at the graph's output"
            ));
        }
        self.bind(node, Val::Act(x));
        Ok(())
    }

    fn depth_to_space(&mut self, node: &NodeProto) -> Step {
        let block = int_attr(node, "blocksize", 0);
        if !(1..=64).contains(&block) {
            return Err(format!("attribute blocksize {block}: expected 1 to 64"));
        }
        let order = match attribute(node, "mode").map(|a| a.s()) {
            None | Some(b"DCR") => DepthOrder::Dcr,
            Some(b"CRD") => DepthOrder::Crd,
            Some(other) => {
                return Err(format!(
                    "attribute mode {}: expected DCR or CRD",
                    String::from_utf8_lossy(other)
                ));
            }
        };
        let x = self.act(node, 0)?;
        let op = DepthToSpace {
            block: block as usize,
            order,
        };
        self.emit(node, name_of(node), op, &[x])
    }

    /// A Reshape of an image tensor: the first step of DepthToSpace written out (`[1, C, H, W]`
    /// to `[1, b, b, C/b², H, W]` or `[1, C/b², b, b, H, W]`), or its last (the transposed blocks
    /// to `[1, C/b², H b, W b]`), lowered as one DepthToSpace kernel.
    fn reshape(&mut self, node: &NodeProto) -> Step {
        let shape = self
            .optional_constant(node, 1)?
            .ok_or("input 1 (the shape) is missing")?
            .to_ints();
        let allowzero = int_attr(node, "allowzero", 0) != 0;
        match self.lookup(input_name(node, 0)?)? {
            Val::Blocks {
                x,
                block,
                dims,
                order: Some(order),
            } => {
                let [_, c, h, _, w, _] = dims;
                let want = [1, c, h * block, w * block];
                if reshaped(&dims, &shape, allowzero)? != want {
                    return Err(format!("reshapes the blocks to {shape:?}; {BLOCKS_ONLY}"));
                }
                let op = DepthToSpace { block, order };
                self.emit(node, name_of(node), op, &[x])
            }
            Val::Blocks { .. } => Err(format!("reshapes blocks not transposed; {BLOCKS_ONLY}")),
            _ => {
                let x = self.act(node, 0)?;
                let s = self.graph.shape(x);
                let to = reshaped(&[1, s.c, s.h, s.w], &shape, allowzero)?;
                if to == [1, s.c, s.h, s.w] {
                    // Exporters' no-op reshapes (a flatten undone).
                    self.bind(node, Val::Act(x));
                    return Ok(());
                }
                let dims: [usize; 6] = to
                    .as_slice()
                    .try_into()
                    .map_err(|_| format!("reshapes an image tensor to {to:?}; {BLOCKS_ONLY}"))?;
                // DCR's [1, b, b, C/b², H, W] or CRD's [1, C/b², b, b, H, W].
                let block = match dims {
                    [1, b, b2, c, h, w] | [1, c, b, b2, h, w]
                        if b == b2 && b > 1 && (c * b * b, h, w) == (s.c, s.h, s.w) =>
                    {
                        b
                    }
                    _ => return Err(format!("reshapes an image tensor to {to:?}; {BLOCKS_ONLY}")),
                };
                self.bind(
                    node,
                    Val::Blocks {
                        x,
                        block,
                        dims,
                        order: None,
                    },
                );
                Ok(())
            }
        }
    }

    /// The Transpose of DepthToSpace written out: DCR's `[0, 3, 4, 1, 5, 2]` of
    /// `[1, b, b, C/b², H, W]` or CRD's `[0, 1, 4, 2, 5, 3]` of `[1, C/b², b, b, H, W]`, both
    /// to `[1, C/b², H, b, W, b]`.
    fn transpose(&mut self, node: &NodeProto) -> Step {
        let perm = attribute(node, "perm")
            .map(|a| a.ints.clone())
            .unwrap_or_default();
        let (x, block, dims) = match self.lookup(input_name(node, 0)?)? {
            Val::Blocks {
                x,
                block,
                dims,
                order: None,
            } => (x, block, dims),
            // The identity permutation of an image tensor (as exporters leave it).
            v @ (Val::Act(_) | Val::Cat(_) | Val::Padded(..)) if perm == [0, 1, 2, 3] => {
                self.bind(node, v);
                return Ok(());
            }
            _ => {
                return Err(format!(
                    "transposes an image tensor by {perm:?}; {BLOCKS_ONLY}"
                ));
            }
        };
        let b = block;
        let (order, c) = match (&perm[..], dims) {
            ([0, 3, 4, 1, 5, 2], [1, _, _, c, ..]) if dims[1..3] == [b, b] => (DepthOrder::Dcr, c),
            ([0, 1, 4, 2, 5, 3], [1, c, ..]) if dims[2..4] == [b, b] => (DepthOrder::Crd, c),
            _ => return Err(format!("transposes the blocks by {perm:?}; {BLOCKS_ONLY}")),
        };
        let [.., h, w] = dims;
        let val = Val::Blocks {
            x,
            block,
            dims: [1, c, h, b, w, b],
            order: Some(order),
        };
        self.bind(node, val);
        Ok(())
    }

    fn resize(&mut self, node: &NodeProto) -> Step {
        let x = self.act(node, 0)?;
        let s = self.graph.shape(x);
        let nonempty = |v: Option<Value>| v.filter(|v| !v.is_empty());
        let scales = nonempty(self.optional_constant(node, 2)?).map(|v| v.floats());
        let sizes = nonempty(self.optional_constant(node, 3)?).map(|v| v.to_ints());
        let op = super::resize::resize_op(node, s, scales.as_deref(), sizes.as_deref())?;
        self.emit(node, name_of(node), op, &[x])
    }
}

/// What a Reshape or Transpose of an image tensor may be.
const BLOCKS_ONLY: &str = "wgdepth lowers a Reshape or Transpose of an image tensor only as the \
     Reshape, Transpose, Reshape of DepthToSpace (DCR or CRD; PixelShuffle)";

/// `shape` (a Reshape's second input) resolved against `from`: 0 copies the input's size at
/// its position unless `allowzero`, one -1 takes what is left; the element counts must agree.
fn reshaped(
    from: &[usize],
    shape: &[i64],
    allowzero: bool,
) -> std::result::Result<Vec<usize>, String> {
    let total: usize = from.iter().product();
    let mut to = Vec::with_capacity(shape.len());
    let mut free = None;
    for (i, &d) in shape.iter().enumerate() {
        to.push(match d {
            0 if !allowzero => *from
                .get(i)
                .ok_or_else(|| format!("shape {shape:?}: 0 past the input's rank"))?,
            -1 if free.is_none() => {
                free = Some(i);
                1
            }
            d if (0..=MAX_SIDE).contains(&d) => d as usize,
            _ => return Err(format!("shape {shape:?}: expected sizes, 0 or one -1")),
        });
    }
    // Checked: six sizes of up to 2^16 overflow a usize.
    let count = |v: &[usize]| v.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    if let (Some(i), Some(known)) = (free, count(&to))
        && known > 0
        && total.is_multiple_of(known)
    {
        to[i] = total / known;
    }
    if count(&to) != Some(total) {
        return Err(format!(
            "shape {shape:?} does not hold the {total} elements of {from:?}"
        ));
    }
    Ok(to)
}

/// `x * scale + shift` per channel, then `act`: a 1x1 depthwise conv (exact for scale 1 and
/// shift 0).
fn channel_affine(scale: Vec<f32>, shift: Vec<f32>, act: Activation) -> Depthwise {
    Depthwise {
        kh: 1,
        kw: 1,
        stride: 1,
        padding: Padding::Explicit(0),
        c: scale.len(),
        weights: scale,
        bias: shift,
        act,
    }
}

/// ONNX conv weights `[cout][cin][kh][kw]` laid out HWIO, `[kh][kw][cin][cout]`.
fn oihw_to_hwio(w: &[f32], (cout, cin, kh, kw): (usize, usize, usize, usize)) -> Vec<f32> {
    let mut hwio = vec![0.0; w.len()];
    for o in 0..cout {
        for i in 0..cin {
            for y in 0..kh {
                for x in 0..kw {
                    hwio[((y * kw + x) * cin + i) * cout + o] =
                        w[((o * cin + i) * kh + y) * kw + x];
                }
            }
        }
    }
    hwio
}

/// `[o][i][kh][kw]` weights with `dy - 1` (`dx - 1`) zero rows (columns) between the taps: a
/// dilated kernel as the dense one it equals, and its size.
fn dilate(
    w: &[f32],
    (o, i, kh, kw): (usize, usize, usize, usize),
    (dy, dx): (usize, usize),
) -> std::result::Result<(Vec<f32>, (usize, usize)), String> {
    if (dy, dx) == (1, 1) {
        return Ok((w.to_vec(), (kh, kw)));
    }
    let (h, wd) = ((kh - 1) * dy + 1, (kw - 1) * dx + 1);
    let mut out = vec![0.0; dense_len("dilated kernel", [o, i, h, wd])?];
    for oi in 0..o * i {
        for y in 0..kh {
            for x in 0..kw {
                out[(oi * h + y * dy) * wd + x * dx] = w[(oi * kh + y) * kw + x];
            }
        }
    }
    Ok((out, (h, wd)))
}

/// The largest dense kernel a dilated or grouped one is expanded to (256 MiB of f32).
/// A global average pool over more pixels than this runs as two passes (rows, then the
/// column of their means); up to it, one loop as the reference sums it.
const GLOBAL_POOL_TAPS: usize = 4096;

const MAX_DENSE: usize = 1 << 26;

/// The element count of a dense kernel of `dims`, or why it is too large to expand.
fn dense_len(what: &str, dims: [usize; 4]) -> std::result::Result<usize, String> {
    dims.iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= MAX_DENSE)
        .ok_or_else(|| {
            format!("the {what} would be {dims:?}, over {MAX_DENSE} weights; wgdepth runs it dense")
        })
}

/// Grouped `[outer][inner / group][taps]` weights as dense `[outer][inner][taps]` (a Conv's
/// `[cout][cin / group]`, a ConvTranspose's `[cin][cout / group]`): row `o` of group
/// `o / (outer / group)` keeps that group's columns, zeros elsewhere.
fn ungroup(
    w: &[f32],
    (outer, inner_g, taps): (usize, usize, usize),
    group: usize,
) -> std::result::Result<Vec<f32>, String> {
    if group == 1 {
        return Ok(w.to_vec());
    }
    let inner = inner_g * group;
    let mut out = vec![0.0; dense_len("ungrouped kernel", [outer, inner, taps, 1])?];
    let row = inner_g * taps;
    for o in 0..outer {
        let g = o / (outer / group);
        out[(o * inner + g * inner_g) * taps..][..row].copy_from_slice(&w[o * row..][..row]);
    }
    Ok(out)
}

/// A conv's or pool's `pads` `[top, left, bottom, right]` and `auto_pad`.
fn pads_and_auto(node: &NodeProto) -> std::result::Result<([usize; 4], String), String> {
    let pads = ints_attr(node, "pads");
    let pads = match pads.as_slice() {
        [] => [0; 4],
        [a, b, c, d] if pads.iter().all(|p| (0..=MAX_SIDE).contains(p)) => {
            [*a as usize, *b as usize, *c as usize, *d as usize]
        }
        other => {
            return Err(format!(
                "attribute pads {other:?}: expected 4 non-negative pads"
            ));
        }
    };
    let auto = attribute(node, "auto_pad")
        .map(|a| String::from_utf8_lossy(a.s()).into_owned())
        .unwrap_or_else(|| "NOTSET".into());
    Ok((pads, auto))
}

/// The engine padding equal to ONNX's `auto_pad` and `pads` over an `h x w` input.
fn padding(
    auto: &str,
    pads: [usize; 4],
    (h, w): (usize, usize),
    (kh, kw): (usize, usize),
    stride: usize,
) -> std::result::Result<Padding, String> {
    let [t, l, b, r] = pads;
    match auto {
        "VALID" => return Ok(Padding::Explicit(0)),
        "SAME_UPPER" => return Ok(Padding::Same),
        "SAME_LOWER" => {
            // The odd pixel goes before, unlike TF's SAME: the same only where there is none.
            let even = |n: usize, k: usize| {
                ((n.div_ceil(stride) - 1) * stride + k)
                    .saturating_sub(n)
                    .is_multiple_of(2)
            };
            if even(h, kh) && even(w, kw) {
                return Ok(Padding::Same);
            }
            return Err(
                "attribute auto_pad SAME_LOWER with an odd total pad is not supported".into(),
            );
        }
        "NOTSET" => {}
        other => return Err(format!("attribute auto_pad {other} is unknown")),
    }
    // ONNX: out = floor((n + before + after - k) / stride) + 1; an engine padding that gives
    // the same out and the same pad before reads the same pixels.
    let onnx = |n: usize, k: usize, before: usize, after: usize| {
        (n + before + after)
            .checked_sub(k)
            .map(|v| (v / stride + 1, before))
    };
    let want = (onnx(h, kh, t, b), onnx(w, kw, l, r));
    for p in [Padding::Explicit(t), Padding::Same] {
        let got = (p.resolve(h, kh, stride).ok(), p.resolve(w, kw, stride).ok());
        if got == want && want.0.is_some() {
            return Ok(p);
        }
    }
    Err(format!(
        "attribute pads {pads:?} over {h}x{w}: asymmetric pads other than TF's SAME are not supported yet"
    ))
}

/// `auto_pad`'s pads `[top, left, bottom, right]` for a `k` window at `stride` over an
/// `(h, w)` input: none for VALID; for SAME the total TF and ONNX give, the odd one after
/// (SAME_UPPER) or before (SAME_LOWER).
fn auto_pads(
    auto: &str,
    (h, w): (usize, usize),
    (kh, kw): (usize, usize),
    stride: usize,
) -> std::result::Result<[usize; 4], String> {
    let total = |n: usize, k: usize| ((n.div_ceil(stride) - 1) * stride + k).saturating_sub(n);
    let split = |t: usize| match auto {
        "SAME_LOWER" => (t.div_ceil(2), t / 2),
        _ => (t / 2, t.div_ceil(2)),
    };
    match auto {
        "VALID" => Ok([0; 4]),
        "SAME_UPPER" | "SAME_LOWER" => {
            let ((t, b), (l, r)) = (split(total(h, kh)), split(total(w, kw)));
            Ok([t, l, b, r])
        }
        other => Err(format!("attribute auto_pad {other} is unknown")),
    }
}

/// ConvTranspose's output geometry from its `pads`, `output_padding`, `output_shape` and
/// `auto_pad` over an `(h, w)` input, as ONNX's reference computes it: `output_shape` (or,
/// with `SAME_*` and no pads, `input * stride`) fixes the size and the pads are its total
/// padding split by `auto_pad` (`SAME_UPPER` puts the odd one after, otherwise before).
fn transposed_padding(
    node: &NodeProto,
    (h, w): (usize, usize),
    (kh, kw): (usize, usize),
    (sy, sx): (usize, usize),
    pads: [usize; 4],
    auto: &str,
) -> std::result::Result<TransposedPadding, String> {
    let op = match ints_attr(node, "output_padding")[..] {
        [] => [0, 0],
        [a, b] if (0..sy as i64).contains(&a) && (0..sx as i64).contains(&b) => {
            [a as usize, b as usize]
        }
        ref other => {
            return Err(format!(
                "attribute output_padding {other:?}: expected two values below the strides ({sy}, {sx})"
            ));
        }
    };
    let full = |n: usize, k: usize, o: usize, s: usize| (n - 1) * s + k + o;
    let (fh, fw) = (full(h, kh, op[0], sy), full(w, kw, op[1], sx));
    let shape = ints_attr(node, "output_shape");
    let given = match shape[..] {
        [] => None,
        [.., oh, ow] if (1..=MAX_SIDE).contains(&oh) && (1..=MAX_SIDE).contains(&ow) => {
            Some((oh as usize, ow as usize))
        }
        ref other => return Err(format!("attribute output_shape {other:?}: expected [H, W]")),
    };
    let explicit = |pads: [usize; 4]| TransposedPadding::Explicit {
        pads,
        output_padding: op,
    };
    let same = auto == "SAME_UPPER" || auto == "SAME_LOWER";
    let out = match (given, same) {
        (Some(o), _) => o,
        (None, true) if attribute(node, "pads").is_none() => (h * sy, w * sx),
        (None, _) => return Ok(explicit(pads)),
    };
    // The total padding along each axis, split as ONNX's reference does (floor division: a
    // negative total, an output larger than the scatter, extends it after).
    let (mut split, mut extra) = ([0usize; 4], op);
    for (axis, (f, o)) in [(fh, out.0), (fw, out.1)].into_iter().enumerate() {
        let total = f as i64 - o as i64;
        let (before, after) = if auto == "SAME_UPPER" {
            (total.div_euclid(2), total - total.div_euclid(2))
        } else {
            (total - total.div_euclid(2), total.div_euclid(2))
        };
        if before < 0 {
            return Err(format!(
                "output {}x{} needs rows or columns before the full scatter {fh}x{fw}",
                out.0, out.1
            ));
        }
        split[axis] = before as usize;
        if after >= 0 {
            split[axis + 2] = after as usize;
        } else {
            extra[axis] += (-after) as usize;
        }
    }
    Ok(TransposedPadding::Explicit {
        pads: split,
        output_padding: extra,
    })
}

/// `DequantizeLinear` of constants: `(x - zero_point) * scale`, per tensor or along `axis`.
fn dequantize(node: &NodeProto, ins: &[Option<&Value>]) -> std::result::Result<Value, String> {
    let x = ins.first().copied().flatten().ok_or("x is missing")?;
    let scale = ins
        .get(1)
        .copied()
        .flatten()
        .ok_or("x_scale is missing")?
        .floats();
    let zp = ins
        .get(2)
        .copied()
        .flatten()
        .map(|v| v.to_ints())
        .unwrap_or_else(|| vec![0; scale.len()]);
    if zp.len() != scale.len() || scale.is_empty() {
        return Err("x_scale and x_zero_point differ in length".into());
    }
    let q = x.to_ints();
    let per = |i: usize| -> usize {
        if scale.len() == 1 {
            return 0;
        }
        let rank = x.dims.len() as i64;
        let a = int_attr(node, "axis", 1);
        let a = if a < 0 { a + rank } else { a } as usize;
        let inner: usize = x.dims.get(a + 1..).map_or(1, |d| d.iter().product());
        (i / inner) % x.dims.get(a).copied().unwrap_or(1)
    };
    if scale.len() > 1 {
        let a = int_attr(node, "axis", 1);
        let rank = x.dims.len() as i64;
        let a = if a < 0 { a + rank } else { a };
        if !(0..rank).contains(&a) || x.dims[a as usize] != scale.len() {
            return Err(format!(
                "{} scales along axis {a} of shape {:?}",
                scale.len(),
                x.dims
            ));
        }
    }
    let data = q
        .iter()
        .enumerate()
        .map(|(i, &v)| (v - zp[per(i)]) as f32 * scale[per(i)])
        .collect();
    Ok(Value {
        dims: x.dims.clone(),
        data: Data::F32(data),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-worked: PyTorch's `padding=1` is symmetric; a stride-2 3x3 over 8 with pads
    /// [0, 0, 1, 1] is TF's SAME (out 4, nothing before); over 7 the same pads give
    /// floor((7 + 1 - 3) / 2) + 1 = 3 outputs, whose last window (4..6) never reads the pad
    /// after, so they are `Explicit(0)` (SAME would give 4 and pad 1 before). Pads that differ
    /// on the left and right are refused.
    #[test]
    fn pads_map_to_engine_padding_or_are_refused() {
        assert_eq!(
            padding("NOTSET", [1; 4], (7, 9), (3, 3), 1),
            Ok(Padding::Explicit(1))
        );
        assert_eq!(
            padding("NOTSET", [0, 0, 1, 1], (8, 8), (3, 3), 2),
            Ok(Padding::Same)
        );
        assert_eq!(
            padding("NOTSET", [0, 0, 1, 1], (7, 7), (3, 3), 2),
            Ok(Padding::Explicit(0))
        );
        assert!(padding("NOTSET", [1, 0, 1, 0], (8, 8), (3, 3), 1).is_err());
        assert_eq!(
            padding("SAME_UPPER", [0; 4], (7, 7), (3, 3), 2),
            Ok(Padding::Same)
        );
        assert_eq!(
            padding("VALID", [0; 4], (7, 7), (3, 3), 2),
            Ok(Padding::Explicit(0))
        );
        // SAME_LOWER puts an odd pixel before: stride 2 over 8 with k 3 pads 1 in all, so no.
        assert!(padding("SAME_LOWER", [0; 4], (8, 8), (3, 3), 2).is_err());
        assert_eq!(
            padding("SAME_LOWER", [0; 4], (7, 7), (3, 3), 1),
            Ok(Padding::Same)
        );
    }

    /// TF's SAME over a padded size, hand-worked: k 3 stride 2 over 8 needs (4 - 1) * 2 + 3 - 8
    /// = 1, after (UPPER) or before (LOWER); over 7, 2, one each side; stride 1, k 5 over 6:
    /// 4, two each side; VALID none.
    #[test]
    fn auto_pads_split_as_tf_and_onnx() {
        assert_eq!(auto_pads("SAME_UPPER", (8, 7), (3, 3), 2), Ok([0, 1, 1, 1]));
        assert_eq!(auto_pads("SAME_LOWER", (8, 7), (3, 3), 2), Ok([1, 1, 0, 1]));
        assert_eq!(auto_pads("SAME_UPPER", (6, 6), (5, 1), 1), Ok([2, 0, 2, 0]));
        assert_eq!(auto_pads("VALID", (6, 6), (5, 5), 1), Ok([0; 4]));
        assert!(auto_pads("SAME", (6, 6), (5, 5), 1).is_err());
    }

    /// `(q - zero_point) * scale`, per tensor and along axis 0 of a [2, 2] tensor, hand-worked.
    #[test]
    fn dequantize_per_tensor_and_per_axis() {
        let node = NodeProto {
            op_type: Some("DequantizeLinear".into()),
            attribute: vec![super::super::proto::AttributeProto {
                name: Some("axis".into()),
                i: Some(0),
                ..Default::default()
            }],
            ..Default::default()
        };
        let q = Value {
            dims: vec![2, 2],
            data: Data::I64(vec![-3, 5, 10, 0]),
        };
        let one = |v: Vec<f32>| Value {
            dims: vec![v.len()],
            data: Data::F32(v),
        };
        let per_tensor = dequantize(&node, &[Some(&q), Some(&one(vec![0.5])), None]).unwrap();
        assert_eq!(per_tensor.floats(), vec![-1.5, 2.5, 5.0, 0.0]);
        let zp = Value::ints(vec![1, -2]);
        let per_axis =
            dequantize(&node, &[Some(&q), Some(&one(vec![0.5, 2.0])), Some(&zp)]).unwrap();
        assert_eq!(per_axis.floats(), vec![-2.0, 2.0, 24.0, 4.0]);
        assert!(dequantize(&node, &[Some(&q), Some(&one(vec![1.0, 2.0, 3.0])), None]).is_err());
    }

    #[test]
    fn per_channel_constants_broadcast() {
        let v = |dims: Vec<usize>, f: Vec<f32>| Value {
            dims,
            data: Data::F32(f),
        };
        assert_eq!(per_channel(&v(vec![], vec![2.0]), 3), Some(vec![2.0; 3]));
        assert_eq!(
            per_channel(&v(vec![1, 3, 1, 1], vec![1.0, 2.0, 3.0]), 3),
            Some(vec![1.0, 2.0, 3.0])
        );
        assert_eq!(
            per_channel(&v(vec![3, 1, 1], vec![1.0, 2.0, 3.0]), 3),
            Some(vec![1.0, 2.0, 3.0])
        );
        assert_eq!(
            per_channel(&v(vec![1, 1, 1, 3], vec![1.0, 2.0, 3.0]), 3),
            None
        );
        assert_eq!(per_channel(&v(vec![2], vec![1.0, 2.0]), 3), None);
    }

    /// Hand-worked: 0 copies the input's size at its position (not under `allowzero`), one -1
    /// takes what is left, and the counts must agree.
    #[test]
    fn reshape_shapes_resolve_as_onnx_says() {
        let from = [1, 8, 2, 3];
        assert_eq!(
            reshaped(&from, &[0, 2, 2, -1, 2, 3], false),
            Ok(vec![1, 2, 2, 2, 2, 3])
        );
        assert_eq!(reshaped(&from, &[1, -1, 4, 6], false), Ok(vec![1, 2, 4, 6]));
        assert!(reshaped(&from, &[0, 2, 2, -1, 2, 3], true).is_err());
        assert!(reshaped(&from, &[1, 8, 2, 2], false).is_err());
        assert!(reshaped(&from, &[-1, -1, 6, 8], false).is_err());
        assert!(reshaped(&from, &[65536, 65536, 65536, 65536, 65536, 0], true).is_err());
    }

    /// `[1, 8, H, W]` through Reshape `shape`, Transpose `perm`, Reshape to `[1, 2, 2H, 2W]`.
    fn blocks_model(shape: &[i64], perm: &[i64]) -> OnnxModel {
        use crate::import::onnx::build::{Writer, ints_attr};
        let mut w = Writer::default();
        let six = w.constant("six", vec![6], Data::I64(shape.to_vec()));
        let four = w.constant("four", vec![4], Data::I64(vec![1, 2, 4, 6]));
        let r = w.op("r", "Reshape", &["x", &six], vec![]);
        let t = w.op("t", "Transpose", &[&r], vec![ints_attr("perm", perm)]);
        w.op("y", "Reshape", &[&t, &four], vec![]);
        let mut m = w.finish("blocks.onnx".into(), "", "x", "y");
        m.inputs[0].dims = [1, 8, 2, 3].map(Dim::Fixed).to_vec();
        m
    }

    /// DepthToSpace written out (ONNX's expanded function, PyTorch's PixelShuffle) is one
    /// DepthToSpace kernel in either order, exactly the op's own result; any other Reshape or
    /// Transpose of an image tensor is an error naming the pattern.
    #[test]
    fn depth_to_space_written_out_is_one_kernel() {
        use crate::ops::Op;
        let x = crate::Tensor::new(2, 3, 8, (0..48).map(|v| v as f32).collect());
        for (shape, perm, order) in [
            ([1, 2, 2, 2, 2, 3], [0, 3, 4, 1, 5, 2], DepthOrder::Dcr),
            ([1, 2, 2, 2, 2, 3], [0, 1, 4, 2, 5, 3], DepthOrder::Crd),
        ] {
            let l = lower(&blocks_model(&shape, &perm), None).unwrap();
            assert_eq!(l.graph.nodes.len(), 1);
            assert!(
                matches!(&l.graph.nodes[0].op, Op::DepthToSpace(d) if d.block == 2 && d.order == order)
            );
            let mut direct = Graph::new(crate::tensor::Shape { h: 2, w: 3, c: 8 });
            direct
                .add("d2s", DepthToSpace { block: 2, order }, &[Graph::INPUT])
                .unwrap();
            assert_eq!(
                l.graph.run_cpu(&x).unwrap().data,
                direct.run_cpu(&x).unwrap().data
            );
        }
        // Exporters' no-op Reshape and Transpose of an image are no kernels.
        let mut w = crate::import::onnx::build::Writer::default();
        let same = w.constant("same", vec![4], Data::I64(vec![1, -1, 2, 3]));
        let r = w.op("r", "Reshape", &["x", &same], vec![]);
        let perm = crate::import::onnx::build::ints_attr("perm", &[0, 1, 2, 3]);
        let t = w.op("t", "Transpose", &[&r], vec![perm]);
        w.op("y", "Relu", &[&t], vec![]);
        let mut m = w.finish("same.onnx".into(), "", "x", "y");
        m.inputs[0].dims = [1, 8, 2, 3].map(Dim::Fixed).to_vec();
        let l = lower(&m, None).unwrap();
        assert_eq!(l.graph.nodes.len(), 1, "{:?}", l.graph.nodes);
        for (shape, perm, what) in [
            (
                [1, 4, 2, 1, 2, 3],
                [0, 3, 4, 1, 5, 2],
                "reshapes an image tensor to [1, 4, 2, 1, 2, 3]",
            ),
            (
                [1, 2, 2, 2, 2, 3],
                [0, 3, 1, 4, 5, 2],
                "transposes the blocks by [0, 3, 1, 4, 5, 2]",
            ),
        ] {
            let e = lower(&blocks_model(&shape, &perm), None)
                .unwrap_err()
                .to_string();
            assert!(e.contains(what) && e.contains(BLOCKS_ONLY), "{e}");
        }
    }
}

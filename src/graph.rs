//! A network as a straight-line list of nodes over numbered tensors. Models build one of these
//! from their weights; the CPU reference and the GPU executor both run it, so the two are
//! compared on exactly the same graph.

use crate::error::{Error, Result};
use crate::ops::{Activation, Conv2d, Depthwise, Padding, Pointwise, Resize, ResizeMode, Sigmoid};
use crate::reference;
use crate::tensor::Tensor;

/// Index of a tensor in [`Graph::tensors`].
pub type TensorId = usize;

/// Shape of an intermediate tensor (HWC, batch 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    /// Height.
    pub h: usize,
    /// Width.
    pub w: usize,
    /// Channels.
    pub c: usize,
}

impl Shape {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.h * self.w * self.c
    }

    /// True when the tensor holds no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The operation of one node with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// Dense conv over one input or the concat of two.
    Conv2d(Conv2d),
    /// Depthwise conv.
    Depthwise(Depthwise),
    /// 1x1 conv as a matrix product.
    Pointwise(Pointwise),
    /// Resize, with an optional second input added to the result.
    Resize(Resize),
    /// Element-wise scaled sigmoid.
    Sigmoid(Sigmoid),
}

impl Op {
    /// Short op name for reports and kernel tables.
    pub fn kind(&self) -> &'static str {
        match self {
            Op::Conv2d(_) => "conv2d",
            Op::Depthwise(_) => "depthwise",
            Op::Pointwise(_) => "pointwise",
            Op::Resize(r) => match r.mode {
                ResizeMode::TfLegacy => "resize_tf",
                ResizeMode::HalfPixel => "resize_bilinear",
                ResizeMode::Nearest => "resize_nearest",
            },
            Op::Sigmoid(_) => "sigmoid",
        }
    }
}

/// One step of the network: `output = op(inputs)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Layer name (the weight scope it came from).
    pub name: String,
    /// What it computes.
    pub op: Op,
    /// Input tensors: 1, or 2 for a concat conv or a resize with skip add.
    pub inputs: Vec<TensorId>,
    /// The tensor it writes.
    pub output: TensorId,
}

/// A whole network, nodes in execution order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Graph {
    /// Every tensor's shape; tensor 0 is the input.
    pub tensors: Vec<Shape>,
    /// Nodes in execution order.
    pub nodes: Vec<Node>,
    /// The network's output tensor.
    pub output: TensorId,
}

impl Graph {
    /// An empty graph whose input has the given shape.
    pub fn new(input: Shape) -> Self {
        Graph {
            tensors: vec![input],
            nodes: Vec::new(),
            output: 0,
        }
    }

    /// The input tensor's id.
    pub const INPUT: TensorId = 0;

    /// Shape of a tensor.
    pub fn shape(&self, t: TensorId) -> Shape {
        self.tensors[t]
    }

    fn push(&mut self, name: &str, op: Op, inputs: Vec<TensorId>, shape: Shape) -> TensorId {
        self.tensors.push(shape);
        let output = self.tensors.len() - 1;
        self.nodes.push(Node {
            name: name.to_string(),
            op,
            inputs,
            output,
        });
        self.output = output;
        output
    }

    /// Adds a dense conv. `inputs` are concatenated along channels. `weights` are HWIO.
    #[allow(clippy::too_many_arguments)]
    pub fn conv2d(
        &mut self,
        name: &str,
        inputs: &[TensorId],
        (kh, kw, cout): (usize, usize, usize),
        stride: usize,
        padding: Padding,
        weights: Vec<f32>,
        bias: Vec<f32>,
        act: Activation,
    ) -> Result<TensorId> {
        let s = self.shape(inputs[0]);
        for &i in &inputs[1..] {
            let o = self.shape(i);
            if (o.h, o.w) != (s.h, s.w) {
                return Err(Error::Weights(format!(
                    "{name}: concat inputs differ in size ({}x{} vs {}x{})",
                    s.h, s.w, o.h, o.w
                )));
            }
        }
        let cin = inputs.iter().map(|&i| self.shape(i).c).sum();
        let (out_h, pad_top) = padding.resolve(s.h, kh, stride)?;
        let (out_w, pad_left) = padding.resolve(s.w, kw, stride)?;
        let op = Conv2d {
            kh,
            kw,
            stride,
            pad_top,
            pad_left,
            cin,
            cout,
            weights,
            bias,
            act,
        };
        Ok(self.push(
            name,
            Op::Conv2d(op),
            inputs.to_vec(),
            Shape {
                h: out_h,
                w: out_w,
                c: cout,
            },
        ))
    }

    /// Adds a depthwise conv. `weights` are `[kh][kw][c]`.
    #[allow(clippy::too_many_arguments)]
    pub fn depthwise(
        &mut self,
        name: &str,
        input: TensorId,
        (kh, kw): (usize, usize),
        stride: usize,
        padding: Padding,
        weights: Vec<f32>,
        bias: Vec<f32>,
        act: Activation,
    ) -> Result<TensorId> {
        let s = self.shape(input);
        let (out_h, pad_top) = padding.resolve(s.h, kh, stride)?;
        let (out_w, pad_left) = padding.resolve(s.w, kw, stride)?;
        let op = Depthwise {
            kh,
            kw,
            stride,
            pad_top,
            pad_left,
            c: s.c,
            weights,
            bias,
            act,
        };
        Ok(self.push(
            name,
            Op::Depthwise(op),
            vec![input],
            Shape {
                h: out_h,
                w: out_w,
                c: s.c,
            },
        ))
    }

    /// Adds a 1x1 conv. `weights` are `[cin][cout]`.
    pub fn pointwise(
        &mut self,
        name: &str,
        input: TensorId,
        cout: usize,
        weights: Vec<f32>,
        bias: Vec<f32>,
        act: Activation,
    ) -> TensorId {
        let s = self.shape(input);
        let op = Pointwise {
            cin: s.c,
            cout,
            weights,
            bias,
            act,
        };
        self.push(name, Op::Pointwise(op), vec![input], Shape { c: cout, ..s })
    }

    /// Adds a resize to `out_h x out_w`, plus `skip` (same shape as the result) if given.
    pub fn resize(
        &mut self,
        name: &str,
        input: TensorId,
        mode: ResizeMode,
        (out_h, out_w): (usize, usize),
        skip: Option<TensorId>,
    ) -> Result<TensorId> {
        let s = self.shape(input);
        let shape = Shape {
            h: out_h,
            w: out_w,
            c: s.c,
        };
        let mut inputs = vec![input];
        if let Some(k) = skip {
            if self.shape(k) != shape {
                let o = self.shape(k);
                return Err(Error::Weights(format!(
                    "{name}: skip tensor is {}x{}x{} but the upsampled tensor is {}x{}x{}",
                    o.h, o.w, o.c, shape.h, shape.w, shape.c
                )));
            }
            inputs.push(k);
        }
        Ok(self.push(
            name,
            Op::Resize(Resize { mode, out_h, out_w }),
            inputs,
            shape,
        ))
    }

    /// Adds an element-wise `scale * sigmoid(x)`.
    pub fn sigmoid(&mut self, name: &str, input: TensorId, scale: f32) -> TensorId {
        let s = self.shape(input);
        self.push(name, Op::Sigmoid(Sigmoid { scale }), vec![input], s)
    }

    /// Multiply-accumulates of one node, counted as `spec/networks.md` does (convs only).
    pub fn node_macs(&self, node: &Node) -> u64 {
        let o = self.shape(node.output);
        let px = (o.h * o.w) as u64;
        match &node.op {
            Op::Conv2d(c) => px * (c.cout * c.kh * c.kw * c.cin) as u64,
            Op::Depthwise(d) => px * (d.c * d.kh * d.kw) as u64,
            Op::Pointwise(p) => px * (p.cin * p.cout) as u64,
            Op::Resize(_) | Op::Sigmoid(_) => 0,
        }
    }

    /// Total multiply-accumulates of the network.
    pub fn macs(&self) -> u64 {
        self.nodes.iter().map(|n| self.node_macs(n)).sum()
    }

    /// Runs the network with the CPU reference ops.
    pub fn run_cpu(&self, input: &Tensor) -> Result<Tensor> {
        let s = self.shape(Self::INPUT);
        if input.shape() != [s.h, s.w, s.c] {
            return Err(Error::Input(format!(
                "input is {}x{}x{} but the network expects {}x{}x{}",
                input.h, input.w, input.c, s.h, s.w, s.c
            )));
        }
        let mut values: Vec<Option<Tensor>> = vec![None; self.tensors.len()];
        values[Self::INPUT] = Some(input.clone());
        let last_use = self.last_uses();
        for (i, node) in self.nodes.iter().enumerate() {
            let o = self.shape(node.output);
            let ins: Vec<&Tensor> = node
                .inputs
                .iter()
                .map(|&t| values[t].as_ref().expect("tensor computed"))
                .collect();
            let out = match &node.op {
                Op::Conv2d(p) => reference::conv2d(&ins, p, o.h, o.w),
                Op::Depthwise(p) => reference::depthwise(ins[0], p, o.h, o.w),
                Op::Pointwise(p) => reference::pointwise(ins[0], p),
                Op::Resize(p) => reference::resize(ins[0], p, ins.get(1).copied()),
                Op::Sigmoid(p) => reference::sigmoid(ins[0], p),
            };
            values[node.output] = Some(out);
            // Free what no later node reads, keeping peak memory near the GPU plan's.
            for &t in &node.inputs {
                if last_use[t] == i && t != self.output {
                    values[t] = None;
                }
            }
        }
        Ok(values[self.output].take().expect("output computed"))
    }

    /// For every tensor, the index of the last node that reads it (or writes it, if unread).
    pub fn last_uses(&self) -> Vec<usize> {
        let mut last = vec![0usize; self.tensors.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            last[node.output] = i;
            for &t in &node.inputs {
                last[t] = i;
            }
        }
        last
    }
}

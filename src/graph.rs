//! A network as a straight-line list of nodes over numbered tensors. Models build one of these
//! from their weights; the CPU reference and the GPU executor both run it, so the two are
//! compared on exactly the same graph.

use crate::error::{Error, Result};
use crate::ops::{Activation, Conv2d, Op, Padding, Pointwise, Resize, ResizeMode};
use crate::tensor::{Shape, Size, Tensor};

/// Checks `inputs` against `shapes`, in order: their count, then each shape.
pub fn check_input_shapes(shapes: &[Shape], inputs: &[&Tensor]) -> Result<()> {
    if inputs.len() != shapes.len() {
        return Err(Error::graph(
            "inputs",
            format!(
                "the graph takes {} inputs, {} were given",
                shapes.len(),
                inputs.len()
            ),
        ));
    }
    for (s, input) in shapes.iter().zip(inputs) {
        if input.shape() != s.dims() {
            return Err(Error::InputShape {
                found: input.shape(),
                expected: s.dims(),
            });
        }
    }
    Ok(())
}

/// Index of a tensor in [`Graph::tensors`].
pub type TensorId = usize;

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

impl Node {
    /// Multiply-accumulates of this node in `graph`.
    pub fn macs(&self, graph: &Graph) -> u64 {
        self.op.macs(graph.shape(self.output))
    }
}

/// A whole network, nodes in execution order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Graph {
    /// Every tensor's shape; tensor 0 is the (first) input.
    pub tensors: Vec<Shape>,
    /// The tensors fed from outside, in the order `run_cpu_inputs` takes them: tensor 0,
    /// then any added by [`Graph::add_input`] (e.g. the full-size photo a depth-of-field
    /// effect after the network reads).
    pub inputs: Vec<TensorId>,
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
            inputs: vec![0],
            nodes: Vec::new(),
            output: 0,
        }
    }

    /// Adds another input tensor of `shape`.
    pub fn add_input(&mut self, shape: Shape) -> TensorId {
        self.tensors.push(shape);
        let t = self.tensors.len() - 1;
        self.inputs.push(t);
        t
    }

    /// The input tensor's id.
    pub const INPUT: TensorId = 0;

    /// Shape of a tensor.
    pub fn shape(&self, t: TensorId) -> Shape {
        self.tensors[t]
    }

    /// Adds a node computing `op` over `inputs`, after checking them against the op's shape
    /// rule; the node's output becomes the graph's output. Ops with no helper below (a
    /// depthwise or transposed conv, whose parameters are all the op's own) are added so.
    pub fn add(&mut self, name: &str, op: impl Into<Op>, inputs: &[TensorId]) -> Result<TensorId> {
        let op = op.into();
        let shapes: Vec<Shape> = inputs.iter().map(|&t| self.shape(t)).collect();
        let shape = op
            .output_shape(&shapes)
            .map_err(|m| Error::graph(name, m))?;
        self.tensors.push(shape);
        let output = self.tensors.len() - 1;
        self.nodes.push(Node {
            name: name.to_string(),
            op,
            inputs: inputs.to_vec(),
            output,
        });
        self.output = output;
        Ok(output)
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
        let cin = inputs.iter().map(|&i| self.shape(i).c).sum();
        let op = Conv2d {
            kh,
            kw,
            stride,
            padding,
            cin,
            cout,
            weights,
            bias,
            act,
            reflect: false,
        };
        self.add(name, op, inputs)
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
    ) -> Result<TensorId> {
        let op = Pointwise {
            cin: self.shape(input).c,
            cout,
            weights,
            bias,
            act,
        };
        self.add(name, op, &[input])
    }

    /// Adds a resize to `out`, plus `skip` (same shape as the result) if given.
    pub fn resize(
        &mut self,
        name: &str,
        input: TensorId,
        mode: ResizeMode,
        out: Size,
        skip: Option<TensorId>,
    ) -> Result<TensorId> {
        let op = Resize {
            mode,
            out,
            add_skip: skip.is_some(),
        };
        let mut inputs = vec![input];
        inputs.extend(skip);
        self.add(name, op, &inputs)
    }

    /// `input` resized to `out` with `mode`, or `input` itself where it already has that size
    /// (so an appended stage adds no node when the network runs at the photo's size).
    pub fn resize_to(
        &mut self,
        name: &str,
        input: TensorId,
        mode: ResizeMode,
        out: Size,
    ) -> Result<TensorId> {
        if self.shape(input).size() == out {
            Ok(input)
        } else {
            self.resize(name, input, mode, out, None)
        }
    }

    /// Multiply-accumulates of one node, counted as `docs/networks.md` does (convs only).
    pub fn node_macs(&self, node: &Node) -> u64 {
        node.macs(self)
    }

    /// Total multiply-accumulates of the network.
    pub fn macs(&self) -> u64 {
        self.nodes.iter().map(|n| n.macs(self)).sum()
    }

    /// Checks that `inputs` match the graph's input shapes, in order.
    pub fn check_inputs(&self, inputs: &[&Tensor]) -> Result<()> {
        let shapes: Vec<Shape> = self.inputs.iter().map(|&t| self.shape(t)).collect();
        check_input_shapes(&shapes, inputs)
    }

    /// Runs the network with the CPU reference ops.
    pub fn run_cpu(&self, input: &Tensor) -> Result<Tensor> {
        self.run_cpu_inputs(&[input])
    }

    /// Runs a graph of several inputs (in [`Graph::inputs`] order) with the CPU reference.
    pub fn run_cpu_inputs(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        self.check_inputs(inputs)?;
        let mut values: Vec<Option<Tensor>> = vec![None; self.tensors.len()];
        for (&t, &input) in self.inputs.iter().zip(inputs) {
            values[t] = Some(input.clone());
        }
        let last_use = self.last_uses();
        for (i, node) in self.nodes.iter().enumerate() {
            let ins: Vec<&Tensor> = node
                .inputs
                .iter()
                .map(|&t| values[t].as_ref().expect("tensor computed"))
                .collect();
            let out = node.op.run_cpu(&ins, self.shape(node.output));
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

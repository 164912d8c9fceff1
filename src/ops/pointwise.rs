//! 1x1 convolution, the matrix product `[pixels, cin] x [cin, cout]`.

use super::reference;
use super::{Activation, Conv2d, Operation, Padding, check_weighted, expect_inputs};
use crate::tensor::{Shape, Tensor};

/// A 1x1 convolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Pointwise {
    /// Input channels.
    pub cin: usize,
    /// Output channels.
    pub cout: usize,
    /// Weights `[cin][cout]`.
    pub weights: Vec<f32>,
    /// One bias per output channel.
    pub bias: Vec<f32>,
    /// Fused epilogue.
    pub act: Activation,
}

impl Pointwise {
    /// The same conv as a [`Conv2d`] with a 1x1 window (`[cin][cout]` is HWIO there).
    pub fn as_conv2d(&self) -> Conv2d {
        Conv2d {
            kh: 1,
            kw: 1,
            stride: 1,
            padding: Padding::Explicit(0),
            cin: self.cin,
            cout: self.cout,
            weights: self.weights.clone(),
            bias: self.bias.clone(),
            act: self.act,
            reflect: false,
        }
    }
}

impl Operation for Pointwise {
    fn label(&self) -> &'static str {
        "pointwise"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, "pointwise")?;
        let s = inputs[0];
        check_weighted(
            (s.c, self.cin),
            (self.weights.len(), self.bias.len()),
            (self.cin * self.cout, self.cout),
        )?;
        Ok(Shape { c: self.cout, ..s })
    }

    fn macs(&self, out: Shape) -> u64 {
        (out.h * out.w) as u64 * (self.cin * self.cout) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::pointwise(inputs[0], self)
    }
}

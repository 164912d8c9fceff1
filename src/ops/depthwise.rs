//! Depthwise convolution: groups = channels, one filter per channel.

use super::reference;
use super::{Activation, Operation, Padding, Window, check_weighted, expect_inputs};
use crate::tensor::{Shape, Tensor};

/// A depthwise convolution (channel `c` of the output sees only channel `c` of the input).
#[derive(Clone, Debug, PartialEq)]
pub struct Depthwise {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride along both axes.
    pub stride: usize,
    /// How the input is padded.
    pub padding: Padding,
    /// Channels in and out.
    pub c: usize,
    /// Weights `[kh][kw][c]`.
    pub weights: Vec<f32>,
    /// One bias per channel.
    pub bias: Vec<f32>,
    /// Fused epilogue.
    pub act: Activation,
}

impl Depthwise {
    /// Where the kernel lies over an `h x w` input.
    pub fn window(&self, h: usize, w: usize) -> Window {
        Window::new((h, w), (self.kh, self.kw), self.stride, self.padding)
            .expect("shapes were checked when the node was added")
    }
}

impl Operation for Depthwise {
    fn label(&self) -> &'static str {
        "depthwise"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, "depthwise")?;
        let s = inputs[0];
        check_weighted(
            (s.c, self.c),
            (self.weights.len(), self.bias.len()),
            (self.kh * self.kw * self.c, self.c),
        )?;
        let win = Window::new((s.h, s.w), (self.kh, self.kw), self.stride, self.padding)?;
        Ok(Shape {
            h: win.out_h,
            w: win.out_w,
            c: self.c,
        })
    }

    fn macs(&self, out: Shape) -> u64 {
        (out.h * out.w) as u64 * (self.c * self.kh * self.kw) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::depthwise(inputs[0], self, out)
    }
}

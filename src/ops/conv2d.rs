//! Dense 2D convolution over one input or the channel concatenation of two.

use super::reference;
use super::{Activation, Operation, Padding, Window, check_weighted};
use crate::tensor::{Shape, Tensor};

/// A dense 2D convolution; with two inputs it reads their channel concat (first input first).
#[derive(Clone, Debug, PartialEq)]
pub struct Conv2d {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride, the same along both axes.
    pub stride: usize,
    /// How the input is padded.
    pub padding: Padding,
    /// Input channels (the sum over both inputs for a concat).
    pub cin: usize,
    /// Output channels.
    pub cout: usize,
    /// Weights in HWIO order: `[kh][kw][cin][cout]`.
    pub weights: Vec<f32>,
    /// One bias per output channel.
    pub bias: Vec<f32>,
    /// Fused epilogue.
    pub act: Activation,
    /// The `Explicit` padding mirrors the input (ONNX's and TF's `REFLECT`, PyTorch's
    /// `ReflectionPad2d`: the edge pixel not repeated) instead of reading zeros.
    pub reflect: bool,
}

impl Conv2d {
    /// Where the kernel lies over an `h x w` input.
    pub fn window(&self, h: usize, w: usize) -> Window {
        Window::new((h, w), (self.kh, self.kw), self.stride, self.padding)
            .expect("shapes were checked when the node was added")
    }
}

impl Operation for Conv2d {
    fn label(&self) -> &'static str {
        "conv2d"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        let Some(first) = inputs.first() else {
            return Err("conv2d takes 1 or 2 inputs, got 0".into());
        };
        if inputs.len() > 2 {
            return Err(format!("conv2d takes 1 or 2 inputs, got {}", inputs.len()));
        }
        for o in &inputs[1..] {
            if (o.h, o.w) != (first.h, first.w) {
                return Err(format!(
                    "concat inputs differ in size ({}x{} vs {}x{})",
                    first.h, first.w, o.h, o.w
                ));
            }
        }
        let cin: usize = inputs.iter().map(|s| s.c).sum();
        check_weighted(
            (cin, self.cin),
            (self.weights.len(), self.bias.len()),
            (self.kh * self.kw * self.cin * self.cout, self.cout),
        )?;
        if self.reflect {
            match self.padding {
                Padding::Explicit(p) if p < first.h && p < first.w => {}
                other => {
                    return Err(format!(
                        "reflect padding {other:?} of a {}x{} input: mirroring needs explicit \
                         pads smaller than each side",
                        first.w, first.h
                    ));
                }
            }
        }
        let win = Window::new(
            (first.h, first.w),
            (self.kh, self.kw),
            self.stride,
            self.padding,
        )?;
        Ok(Shape {
            h: win.out_h,
            w: win.out_w,
            c: self.cout,
        })
    }

    fn macs(&self, out: Shape) -> u64 {
        (out.h * out.w) as u64 * (self.cout * self.kh * self.kw * self.cin) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    fn reads_concat(&self) -> bool {
        true
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::conv2d(inputs, self, out)
    }
}

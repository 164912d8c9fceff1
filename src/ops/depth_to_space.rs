//! Depth to space (ONNX `DepthToSpace`, TFLite `DEPTH_TO_SPACE`, PyTorch's `PixelShuffle`):
//! each input pixel's channels spread over a `block x block` patch of output pixels.

use super::reference;
use super::{Operation, expect_inputs};
use crate::tensor::{Shape, Tensor};

/// Which of an input pixel's channels lands where in its output patch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthOrder {
    /// Depth-column-row (ONNX's default, TFLite's and TF's): channel
    /// `(by * block + bx) * c_out + c`.
    Dcr,
    /// Column-row-depth (ONNX `mode="CRD"`, PyTorch's `PixelShuffle`): channel
    /// `c * block * block + by * block + bx`.
    Crd,
}

/// Moves `block * block` groups of channels into `block x block` patches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthToSpace {
    /// The patch side.
    pub block: usize,
    /// The channel order.
    pub order: DepthOrder,
}

impl DepthToSpace {
    /// The input channel output channel `c` of `c_out` reads at patch offset `(by, bx)`.
    pub fn source_channel(&self, c: usize, (by, bx): (usize, usize), c_out: usize) -> usize {
        let b = self.block;
        match self.order {
            DepthOrder::Dcr => (by * b + bx) * c_out + c,
            DepthOrder::Crd => (c * b + by) * b + bx,
        }
    }
}

impl Operation for DepthToSpace {
    fn label(&self) -> &'static str {
        "depth_to_space"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, "depth_to_space")?;
        let (s, b) = (inputs[0], self.block);
        if b == 0 || s.c == 0 || !s.c.is_multiple_of(b * b) {
            return Err(format!(
                "depth to space by {b} needs channels in a multiple of {}, the input is {s}",
                b * b
            ));
        }
        Ok(Shape {
            h: s.h * b,
            w: s.w * b,
            c: s.c / (b * b),
        })
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::depth_to_space(inputs[0], self, out)
    }
}

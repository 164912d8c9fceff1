//! Elementwise arithmetic of two image tensors (ONNX `Add`, `Sub`, `Mul`, `Div` of two computed
//! values): of one shape, or one of them a single pixel (a per-channel vector, as a
//! squeeze-and-excitation gate after a global average pool is) broadcast over the other.

use super::Operation;
use super::reference;
use crate::tensor::{Shape, Tensor};

/// Which arithmetic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryKind {
    /// `a + b`.
    Add,
    /// `a - b`.
    Sub,
    /// `a * b`.
    Mul,
    /// `a / b` (IEEE: a zero divisor gives an infinity or NaN, as ONNX's float division does).
    Div,
}

impl BinaryKind {
    /// The value of the kernel's `KIND` override constant.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The arithmetic on one pair.
    pub fn apply(self, a: f32, b: f32) -> f32 {
        match self {
            BinaryKind::Add => a + b,
            BinaryKind::Sub => a - b,
            BinaryKind::Mul => a * b,
            BinaryKind::Div => a / b,
        }
    }
}

/// `a op b` elementwise, either input broadcast where it is one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Binary {
    /// The arithmetic.
    pub kind: BinaryKind,
}

impl Operation for Binary {
    fn label(&self) -> &'static str {
        match self.kind {
            BinaryKind::Add => "add",
            BinaryKind::Sub => "sub",
            BinaryKind::Mul => "mul",
            BinaryKind::Div => "div",
        }
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        super::expect_inputs(inputs, 2, self.label())?;
        let (a, b) = (inputs[0], inputs[1]);
        let pixel = |s: Shape| (s.h, s.w) == (1, 1);
        if a.c != b.c || !(a == b || pixel(a) || pixel(b)) {
            return Err(format!(
                "{} of {a} and {b}: the shapes must be equal, or one a 1x1 of the same channels",
                self.label()
            ));
        }
        Ok(if pixel(a) { b } else { a })
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::binary(inputs[0], inputs[1], self, out)
    }
}

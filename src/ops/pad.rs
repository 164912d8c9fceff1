//! Padding a tensor's height and width as ONNX's `Pad` and PyTorch's `ReflectionPad2d`,
//! `ReplicationPad2d` and `ConstantPad2d` do. (A zero pad before a conv is the conv's own
//! padding; this op is for the rest.) Its input may be a channel concat of two tensors, read
//! in place (MonoDepth2's decoder pads every skip concat before its conv).

use super::Operation;
use super::reference;
use crate::tensor::{Shape, Tensor};

/// What the pixels outside the input are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PadMode {
    /// A constant.
    Constant(f32),
    /// The input mirrored about its edge pixel, which is not repeated (`dcb|abcd|cba`).
    Reflect,
    /// The edge pixel repeated (`aaa|abcd|ddd`).
    Edge,
    /// The input repeated, as if the axis were a circle (`bcd|abcd|abc`; ONNX's `wrap`,
    /// PyTorch's `circular`).
    Wrap,
}

/// Pads `[top, left, bottom, right]` pixels around each channel.
#[derive(Clone, Debug, PartialEq)]
pub struct Pad {
    /// How the new pixels are filled.
    pub mode: PadMode,
    /// `[top, left, bottom, right]`.
    pub pads: [usize; 4],
}

impl Pad {
    /// The input index output index `o` reads along an axis of `n` padded `before`, or `None`
    /// for the constant.
    pub fn source(&self, o: usize, n: usize, before: usize) -> Option<usize> {
        let i = o as i64 - before as i64;
        let last = n as i64 - 1;
        match self.mode {
            _ if (0..=last).contains(&i) => Some(i as usize),
            PadMode::Constant(_) => None,
            PadMode::Edge => Some(i.clamp(0, last) as usize),
            PadMode::Reflect if i < 0 => Some((-i) as usize),
            PadMode::Reflect => Some((2 * last - i) as usize),
            PadMode::Wrap => Some(i.rem_euclid(n as i64) as usize),
        }
    }
}

impl Operation for Pad {
    fn label(&self) -> &'static str {
        "pad"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        let (&[s] | &[s, _]) = inputs else {
            return Err(format!("pad takes 1 or 2 inputs, got {}", inputs.len()));
        };
        if let Some(o) = inputs.get(1)
            && (o.h, o.w) != (s.h, s.w)
        {
            return Err(format!("concat inputs differ in size ({s} vs {o})"));
        }
        let s = Shape {
            c: inputs.iter().map(|t| t.c).sum(),
            ..s
        };
        let [top, left, bottom, right] = self.pads;
        if self.mode == PadMode::Reflect && (top.max(bottom) >= s.h || left.max(right) >= s.w) {
            return Err(format!(
                "reflect pads {:?} need each pad smaller than the side it mirrors ({s})",
                self.pads
            ));
        }
        if s.is_empty() && !matches!(self.mode, PadMode::Constant(_)) {
            return Err(format!("cannot {:?}-pad an empty tensor", self.mode));
        }
        Ok(Shape {
            h: s.h + top + bottom,
            w: s.w + left + right,
            c: s.c,
        })
    }

    fn reads_concat(&self) -> bool {
        true
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::pad(inputs, self, out)
    }
}

//! Resizing to any size, bilinear (TF legacy or half-pixel) or nearest, with an optional
//! fused skip add.

use super::Operation;
use super::reference;
use crate::tensor::{Shape, Size, Tensor};

/// How [`Resize`] maps output coordinates to input coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResizeMode {
    /// TF `ResizeBilinear`, `align_corners=false, half_pixel_centers=false`: `s = d * scale`.
    TfLegacy,
    /// PyTorch bilinear, `align_corners=False`: `s = max((d + 0.5) * scale - 0.5, 0)`.
    HalfPixel,
    /// PyTorch nearest: `s = floor(d * scale)`.
    Nearest,
    /// Bilinear with `align_corners=True` (PyTorch and TF alike): the corner pixels of input
    /// and output coincide, `s = d * (in - 1) / (out - 1)`.
    AlignCorners,
}

impl ResizeMode {
    /// The value of the resize shader's `MODE` override constant.
    pub fn code(self) -> u32 {
        match self {
            ResizeMode::TfLegacy => 0,
            ResizeMode::HalfPixel => 1,
            ResizeMode::Nearest => 2,
            ResizeMode::AlignCorners => 3,
        }
    }

    /// The source step per output pixel along an axis of `in_size` -> `out_size`, in f32 as
    /// both the shader (which gets it as a uniform) and the CPU reference use it.
    pub fn scale(self, in_size: usize, out_size: usize) -> f32 {
        match self {
            ResizeMode::AlignCorners if out_size > 1 => {
                (in_size - 1) as f32 / (out_size - 1) as f32
            }
            ResizeMode::AlignCorners => 0.0,
            _ => in_size as f32 / out_size as f32,
        }
    }
}

/// Resizing to an arbitrary output size; with `add_skip`, a second input of the output's
/// shape is added (`out = resize(x) + skip`), so that an upsample-and-add is one pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resize {
    /// Coordinate mapping.
    pub mode: ResizeMode,
    /// Output size.
    pub out: Size,
    /// Whether a second input is added to the result.
    pub add_skip: bool,
}

impl Operation for Resize {
    fn label(&self) -> &'static str {
        match (self.add_skip, self.mode) {
            (true, _) => "resize_add",
            (false, ResizeMode::TfLegacy) => "resize_tf",
            (false, ResizeMode::HalfPixel) => "resize_bilinear",
            (false, ResizeMode::Nearest) => "resize_nearest",
            (false, ResizeMode::AlignCorners) => "resize_aligned",
        }
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        let n = 1 + self.add_skip as usize;
        super::expect_inputs(inputs, n, self.label())?;
        if inputs[0].is_empty() || self.out.w == 0 || self.out.h == 0 {
            return Err(format!("cannot resize {} to {}", inputs[0], self.out));
        }
        let shape = self.out.with_channels(inputs[0].c);
        if let Some(&skip) = inputs.get(1)
            && skip != shape
        {
            return Err(format!(
                "skip tensor is {skip} but the upsampled tensor is {shape}"
            ));
        }
        Ok(shape)
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::resize(inputs[0], self, inputs.get(1).copied())
    }
}

/// One input coordinate pair and blend weight of a resize along one axis:
/// `value = (1 - t) * v[i0] + t * v[i1]`. Shared by the CPU reference and documentation of
/// the shader, which computes the same in f32.
pub fn resize_source(
    mode: ResizeMode,
    d: usize,
    in_size: usize,
    out_size: usize,
) -> (usize, usize, f32) {
    let scale = mode.scale(in_size, out_size);
    let last = in_size - 1;
    match mode {
        ResizeMode::Nearest => {
            let i = ((d as f32 * scale).floor() as usize).min(last);
            (i, i, 0.0)
        }
        ResizeMode::TfLegacy | ResizeMode::HalfPixel | ResizeMode::AlignCorners => {
            let s = if mode == ResizeMode::HalfPixel {
                ((d as f32 + 0.5) * scale - 0.5).max(0.0)
            } else {
                d as f32 * scale
            };
            let i0 = (s.floor() as usize).min(last);
            let i1 = (i0 + 1).min(last);
            (i0, i1, s - i0 as f32)
        }
    }
}

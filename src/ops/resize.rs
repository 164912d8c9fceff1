//! Resizing to any size: [`Resize`], bilinear (TF legacy, half-pixel, align-corners) or
//! nearest with an optional fused skip add, and [`Resample`], every ONNX coordinate rule and
//! rounding as tap tables.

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

/// Where an output coordinate samples the input along one axis: ONNX `Resize`'s
/// `coordinate_transformation_mode`s (PyTorch's and TF's rules are among them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoordinateRule {
    /// `(x + 0.5) / scale - 0.5`.
    HalfPixel,
    /// As `HalfPixel`, but `-0.5` (the first pixel) when the output has one pixel.
    PytorchHalfPixel,
    /// `x * (in - 1) / (out - 1)` with `out = scale * in` unrounded; 0 when that is 1.
    AlignCorners,
    /// `x / scale`.
    Asymmetric,
    /// `HalfPixel` shifted so the rounded output's centre maps to the input's.
    HalfPixelSymmetric,
}

/// How a nearest resize rounds the source coordinate (ONNX `nearest_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rounding {
    /// Halves go down.
    RoundPreferFloor,
    /// Halves go up.
    RoundPreferCeil,
    /// Always down (PyTorch's nearest with `asymmetric`).
    Floor,
    /// Always up.
    Ceil,
}

/// How a [`Resample`] blends the input pixels around a source coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// The pixel the coordinate rounds to.
    Nearest(Rounding),
    /// The two pixels around it, weighted by distance.
    Linear,
}

/// One output index's taps along an axis: `(1 - t) * v[i0] + t * v[i1]` (`t = 0` for nearest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tap {
    /// The first input index.
    pub i0: u32,
    /// The second input index.
    pub i1: u32,
    /// The weight of `i1`.
    pub t: f32,
}

/// The taps of every output index along an axis of `in_len -> out_len` at `scale` (the
/// factor ONNX's rules divide by: the `scales` entry as given, or `out_len / in_len` for
/// `sizes`), computed in f64 as ONNX's reference implementation does, then clamped to the
/// input as its edge padding is.
pub fn axis_taps(
    rule: CoordinateRule,
    interp: Interpolation,
    in_len: usize,
    out_len: usize,
    scale: f64,
) -> Vec<Tap> {
    if in_len == 0 {
        // Nothing to sample; the op's shape rule refuses the empty input.
        return Vec::new();
    }
    let n = in_len as f64;
    // The unrounded output length, as the rules use it (differs from out_len only for
    // scales that do not give a whole size).
    let out_f = scale * n;
    let last = in_len as i64 - 1;
    let clamp = |i: i64| i.clamp(0, last) as u32;
    (0..out_len)
        .map(|x| {
            let x = x as f64;
            let s = match rule {
                CoordinateRule::AlignCorners if out_f == 1.0 => 0.0,
                CoordinateRule::AlignCorners => x * (n - 1.0) / (out_f - 1.0),
                CoordinateRule::Asymmetric => x / scale,
                CoordinateRule::PytorchHalfPixel if out_f == 1.0 => -0.5,
                CoordinateRule::HalfPixel | CoordinateRule::PytorchHalfPixel => {
                    (x + 0.5) / scale - 0.5
                }
                CoordinateRule::HalfPixelSymmetric => {
                    let offset = n / 2.0 * (1.0 - out_len as f64 / out_f);
                    offset + (x + 0.5) / scale - 0.5
                }
            };
            let floor = s.floor();
            let frac = s - floor;
            let i = floor as i64;
            match interp {
                Interpolation::Nearest(r) => {
                    let up = match r {
                        _ if frac == 0.0 => false,
                        Rounding::RoundPreferFloor => frac > 0.5,
                        Rounding::RoundPreferCeil => frac >= 0.5,
                        Rounding::Floor => false,
                        Rounding::Ceil => true,
                    };
                    let k = clamp(i + up as i64);
                    Tap {
                        i0: k,
                        i1: k,
                        t: 0.0,
                    }
                }
                // Outside the input both taps clamp to the edge pixel, as ONNX's edge padding.
                Interpolation::Linear if i < 0 => Tap {
                    i0: 0,
                    i1: 0,
                    t: 0.0,
                },
                Interpolation::Linear if i >= last => {
                    let k = clamp(i);
                    Tap {
                        i0: k,
                        i1: k,
                        t: 0.0,
                    }
                }
                Interpolation::Linear => Tap {
                    i0: i as u32,
                    i1: i as u32 + 1,
                    t: frac as f32,
                },
            }
        })
        .collect()
}

/// A resize given as per-axis tap tables, which say every coordinate rule and rounding of ONNX's
/// `Resize` (scales or sizes, up or down) exactly: the tables are made once at load in f64 by
/// [`axis_taps`], and the kernel only blends.
#[derive(Clone, Debug, PartialEq)]
pub struct Resample {
    /// The input size the tables index.
    pub input: Size,
    /// Taps of each output row.
    pub rows: Vec<Tap>,
    /// Taps of each output column.
    pub cols: Vec<Tap>,
}

impl Resample {
    /// The resample of an `input` tensor along both axes by `rule` and `interp`, to `out`, at
    /// `scales` (height, width) as [`axis_taps`] takes them.
    pub fn new(
        rule: CoordinateRule,
        interp: Interpolation,
        input: Size,
        out: Size,
        scales: (f64, f64),
    ) -> Resample {
        Resample {
            input,
            rows: axis_taps(rule, interp, input.h, out.h, scales.0),
            cols: axis_taps(rule, interp, input.w, out.w, scales.1),
        }
    }

    /// The output size.
    pub fn out(&self) -> Size {
        Size::new(self.cols.len(), self.rows.len())
    }

    /// The tables as the kernel reads them: `[i0, i1, t as bits]` per row, then per column.
    pub fn words(&self) -> Vec<u32> {
        self.rows
            .iter()
            .chain(&self.cols)
            .flat_map(|t| [t.i0, t.i1, t.t.to_bits()])
            .collect()
    }
}

impl Operation for Resample {
    fn label(&self) -> &'static str {
        "resample"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        super::expect_inputs(inputs, 1, "resample")?;
        let s = inputs[0];
        if (s.h, s.w) != (self.input.h, self.input.w) || s.c == 0 {
            return Err(format!(
                "resample tables are for {} inputs, the input is {s}",
                self.input
            ));
        }
        let (h, w) = (self.input.h as u32, self.input.w as u32);
        let fits = |taps: &[Tap], n: u32| taps.iter().all(|t| t.i0 < n && t.i1 < n);
        if self.rows.is_empty()
            || self.cols.is_empty()
            || !fits(&self.rows, h)
            || !fits(&self.cols, w)
        {
            return Err(format!(
                "resample tables do not index a {} input",
                self.input
            ));
        }
        Ok(self.out().with_channels(s.c))
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::resample(inputs[0], self)
    }
}

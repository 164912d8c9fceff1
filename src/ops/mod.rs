//! The operations the networks are built from, described independently of where they run.
//! Each op here has a CPU reference in [`crate::reference`] and a WGSL kernel driven from
//! [`crate::gpu::kernels`]; both read the same parameter struct.

use crate::error::{Error, Result};

/// The epilogue fused into a producing kernel after the bias add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// Identity.
    None,
    /// `max(x, 0)`.
    Relu,
    /// `min(max(x, 0), 6)`.
    Relu6,
    /// `x > 0 ? x : alpha * x`.
    LeakyRelu(f32),
    /// `1 / (1 + exp(-x))`.
    Sigmoid,
    /// `scale / (1 + exp(-x))` (the original PyDNet's `0.3 * sigmoid`).
    ScaledSigmoid(f32),
}

impl Activation {
    /// Applies the activation to one value.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::None => x,
            Activation::Relu => x.max(0.0),
            Activation::Relu6 => x.clamp(0.0, 6.0),
            Activation::LeakyRelu(a) => {
                if x > 0.0 {
                    x
                } else {
                    a * x
                }
            }
            Activation::Sigmoid => 1.0 / (1.0 + (-x).exp()),
            Activation::ScaledSigmoid(s) => s / (1.0 + (-x).exp()),
        }
    }

    /// The value of the shaders' `ACT` override constant (see `shaders/epilogue.wgsl`).
    pub fn code(self) -> u32 {
        match self {
            Activation::None => 0,
            Activation::Relu => 1,
            Activation::Relu6 => 2,
            Activation::LeakyRelu(_) => 3,
            Activation::Sigmoid => 4,
            Activation::ScaledSigmoid(_) => 5,
        }
    }

    /// The value of the shaders' `ACT_PARAM` override constant.
    pub fn param(self) -> f32 {
        match self {
            Activation::LeakyRelu(a) => a,
            Activation::ScaledSigmoid(s) => s,
            Activation::Sigmoid => 1.0,
            _ => 0.0,
        }
    }
}

/// How a convolution pads its input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Padding {
    /// TensorFlow `SAME`: `out = ceil(in / stride)`, the odd pixel of padding goes after.
    Same,
    /// PyTorch `padding=p`: `p` zeros on each side.
    Explicit(usize),
}

impl Padding {
    /// Output size and padding before the first pixel along one axis, per `spec/networks.md`.
    pub fn resolve(self, input: usize, k: usize, stride: usize) -> Result<(usize, usize)> {
        if input == 0 || k == 0 || stride == 0 {
            return Err(Error::Usage(format!(
                "convolution over size {input} with kernel {k} and stride {stride} is empty"
            )));
        }
        match self {
            Padding::Same => {
                let out = input.div_ceil(stride);
                let total = ((out - 1) * stride + k).saturating_sub(input);
                Ok((out, total / 2))
            }
            Padding::Explicit(p) => {
                if input + 2 * p < k {
                    return Err(Error::Usage(format!(
                        "size {input} with padding {p} is smaller than kernel {k}"
                    )));
                }
                Ok(((input + 2 * p - k) / stride + 1, p))
            }
        }
    }
}

/// A dense 2D convolution over one input or the channel concatenation of two.
#[derive(Clone, Debug, PartialEq)]
pub struct Conv2d {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride, the same along both axes.
    pub stride: usize,
    /// Zero rows added above the input.
    pub pad_top: usize,
    /// Zero columns added left of the input.
    pub pad_left: usize,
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
}

/// A depthwise convolution (groups = channels, one filter per channel).
#[derive(Clone, Debug, PartialEq)]
pub struct Depthwise {
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride along both axes.
    pub stride: usize,
    /// Zero rows above.
    pub pad_top: usize,
    /// Zero columns left.
    pub pad_left: usize,
    /// Channels in and out.
    pub c: usize,
    /// Weights `[kh][kw][c]`.
    pub weights: Vec<f32>,
    /// One bias per channel.
    pub bias: Vec<f32>,
    /// Fused epilogue.
    pub act: Activation,
}

/// A 1x1 convolution: the matrix product `[pixels, cin] x [cin, cout]`.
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

/// How [`Resize`] maps output coordinates to input coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResizeMode {
    /// TF `ResizeBilinear`, `align_corners=false, half_pixel_centers=false`: `s = d * scale`.
    TfLegacy,
    /// PyTorch bilinear, `align_corners=False`: `s = max((d + 0.5) * scale - 0.5, 0)`.
    HalfPixel,
    /// PyTorch nearest: `s = floor(d * scale)`.
    Nearest,
}

impl ResizeMode {
    /// The value of the resize shader's `MODE` override constant.
    pub fn code(self) -> u32 {
        match self {
            ResizeMode::TfLegacy => 0,
            ResizeMode::HalfPixel => 1,
            ResizeMode::Nearest => 2,
        }
    }
}

/// Resizing to an arbitrary output size, optionally adding a skip tensor of the output's shape
/// (`out = resize(x) + skip`), so that an upsample-and-add is one pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resize {
    /// Coordinate mapping.
    pub mode: ResizeMode,
    /// Output height.
    pub out_h: usize,
    /// Output width.
    pub out_w: usize,
}

/// `out = scale * sigmoid(x)`, element-wise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sigmoid {
    /// Multiplier (1 for a plain sigmoid).
    pub scale: f32,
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
    let scale = in_size as f32 / out_size as f32;
    let last = in_size - 1;
    match mode {
        ResizeMode::Nearest => {
            let i = ((d as f32 * scale).floor() as usize).min(last);
            (i, i, 0.0)
        }
        ResizeMode::TfLegacy | ResizeMode::HalfPixel => {
            let s = if mode == ResizeMode::TfLegacy {
                d as f32 * scale
            } else {
                ((d as f32 + 0.5) * scale - 0.5).max(0.0)
            };
            let i0 = (s.floor() as usize).min(last);
            let i1 = (i0 + 1).min(last);
            (i0, i1, s - i0 as f32)
        }
    }
}

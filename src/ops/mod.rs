//! The operations networks are built from, as graph-level meaning: each op is one type in one
//! module here that implements [`Operation`]: its parameters, its shape rule, its MAC and
//! parameter counts, and its CPU reference (in [`reference`]). Nothing here knows the
//! GPU: an op's GPU side is `crate::gpu::drivers::GpuOp`, implemented by its driver, and which
//! kernel runs it is `crate::gpu::plan`'s.
//!
//! Adding an op: its module here and one line in the `operations!` list below, its reference,
//! its kernel, plan rule and driver, and its tests (see `docs/adding-an-op.md`).

mod binary;
mod conv2d;
mod depth_to_space;
mod depthwise;
mod image;
mod pad;
mod pointwise;
mod pool;
pub mod reference;
mod resize;
mod transposed_conv;

pub use binary::{Binary, BinaryKind, broadcast_strides};
pub use conv2d::Conv2d;
pub use depth_to_space::{DepthOrder, DepthToSpace};
pub use depthwise::Depthwise;
pub use image::{
    Axis, Blend, Blur1d, FocusMask, Occlude, Range, gaussian_kernel, near_high, reflect101,
};
pub use pad::{Pad, PadMode};
pub use pointwise::Pointwise;
pub use pool::{Pool, PoolKind, pool_axis};
pub use resize::{
    CoordinateRule, Interpolation, Resample, Resize, ResizeMode, Rounding, Tap, axis_taps,
    resize_source,
};
pub use transposed_conv::{TransposedConv, TransposedPadding, transposed_axis};

use std::fmt::Debug;

use crate::error::{Error, Result};
use crate::tensor::{Shape, Tensor};

/// What every op provides. Shapes are checked once, by [`Operation::output_shape`], when a
/// node is added to a graph; the run methods may then rely on them.
pub trait Operation: Debug {
    /// Short name for reports, kernel tables and traces.
    fn label(&self) -> &'static str;

    /// The output shape for inputs of these shapes, or why they do not fit the op.
    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String>;

    /// Multiply-accumulates to produce an output of shape `out`, counted as
    /// `docs/networks.md` does (convolutions only).
    fn macs(&self, _out: Shape) -> u64 {
        0
    }

    /// Weight and bias values the op holds (read once per run).
    fn param_count(&self) -> usize {
        0
    }

    /// True when two inputs are read as one tensor, their channels concatenated (the GPU
    /// executor then places them side by side where it can, see `GpuGraph`).
    fn reads_concat(&self) -> bool {
        false
    }

    /// The CPU reference: the output of shape `out` for `inputs`.
    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor;
}

/// Registers the ops: one line each, `Variant(Type)`.
macro_rules! operations {
    ($($variant:ident($ty:ty)),* $(,)?) => {
        /// One node's operation: a closed set of the registered ops, each delegating to its
        /// [`Operation`] implementation (through `Deref`).
        #[derive(Clone, Debug, PartialEq)]
        pub enum Op {
            $(
                #[doc = concat!("[`", stringify!($ty), "`].")]
                $variant($ty),
            )*
        }

        impl std::ops::Deref for Op {
            type Target = dyn Operation;
            fn deref(&self) -> &Self::Target {
                match self {
                    $(Op::$variant(op) => op,)*
                }
            }
        }

        $(
            impl From<$ty> for Op {
                fn from(op: $ty) -> Self {
                    Op::$variant(op)
                }
            }
        )*
    };
}

operations! {
    Conv2d(Conv2d),
    Depthwise(Depthwise),
    Pointwise(Pointwise),
    Resize(Resize),
    Resample(Resample),
    TransposedConv(TransposedConv),
    Pool(Pool),
    Pad(Pad),
    DepthToSpace(DepthToSpace),
    Binary(Binary),
    Blur1d(Blur1d),
    Range(Range),
    FocusMask(FocusMask),
    Blend(Blend),
    Occlude(Occlude),
}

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
    /// `x > 0 ? x : alpha * (exp(x) - 1)` (ONNX `Elu`, MonoDepth2's decoder).
    Elu(f32),
    /// `tanh(x)`.
    Tanh,
    /// `x * clamp(x / 6 + 1 / 2, 0, 1)` (ONNX `HardSwish`, PyTorch's `Hardswish`).
    HardSwish,
    /// `clamp(alpha * x + 1 / 2, 0, 1)` (ONNX `HardSigmoid` with `beta = 0.5`; PyTorch's
    /// `Hardsigmoid` is `alpha = 1 / 6`).
    HardSigmoid(f32),
    /// `ln(1 + exp(x))`, as `x` past 20 (where the two agree to f32).
    Softplus,
    /// `1 / x` (ONNX `Reciprocal`; MonoDepth2's `disp_to_depth`).
    Reciprocal,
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
            Activation::Elu(a) => {
                if x > 0.0 {
                    x
                } else {
                    a * (x.exp() - 1.0)
                }
            }
            Activation::Tanh => {
                // The shader's form: exp of a non-positive argument cannot overflow.
                let t = (-2.0 * x.abs()).exp();
                ((1.0 - t) / (1.0 + t)).copysign(x)
            }
            Activation::HardSwish => x * (x / 6.0 + 0.5).clamp(0.0, 1.0),
            Activation::HardSigmoid(a) => (a * x + 0.5).clamp(0.0, 1.0),
            Activation::Softplus => {
                if x > 20.0 {
                    x
                } else {
                    x.exp().ln_1p()
                }
            }
            Activation::Reciprocal => 1.0 / x,
        }
    }

    /// The shaders' `ACT` and `ACT_PARAM` override constants (see `shaders/epilogue.wgsl`).
    pub fn constants(self) -> [(&'static str, f64); 2] {
        let (code, param) = match self {
            Activation::None => (0, 0.0),
            Activation::Relu => (1, 0.0),
            Activation::Relu6 => (2, 0.0),
            Activation::LeakyRelu(a) => (3, a),
            Activation::Sigmoid => (4, 1.0),
            Activation::ScaledSigmoid(s) => (5, s),
            Activation::Elu(a) => (6, a),
            Activation::Tanh => (7, 0.0),
            Activation::HardSwish => (8, 0.0),
            Activation::HardSigmoid(a) => (9, a),
            Activation::Softplus => (10, 0.0),
            Activation::Reciprocal => (11, 0.0),
        };
        [("ACT", code as f64), ("ACT_PARAM", param as f64)]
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
    /// Output size and padding before the first pixel along one axis, per `docs/networks.md`.
    pub fn resolve(self, input: usize, k: usize, stride: usize) -> Result<(usize, usize)> {
        self.resolve_axis(input, k, stride)
            .map_err(|m| Error::graph("convolution", m))
    }

    fn resolve_axis(
        self,
        input: usize,
        k: usize,
        stride: usize,
    ) -> std::result::Result<(usize, usize), String> {
        check_window("convolution", input, k, stride)?;
        match self {
            Padding::Same => {
                let out = input.div_ceil(stride);
                let total = ((out - 1) * stride + k).saturating_sub(input);
                Ok((out, total / 2))
            }
            Padding::Explicit(p) => {
                if input + 2 * p < k {
                    return Err(format!(
                        "size {input} with padding {p} is smaller than kernel {k}"
                    ));
                }
                Ok(((input + 2 * p - k) / stride + 1, p))
            }
        }
    }
}

/// Where a sliding window lies over an input: the output size and the padding before the
/// first row and column. Shared by the convolutions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// Output height.
    pub out_h: usize,
    /// Output width.
    pub out_w: usize,
    /// Zero rows above the input.
    pub pad_top: usize,
    /// Zero columns left of the input.
    pub pad_left: usize,
}

impl Window {
    /// The window of a `kh x kw` kernel at `stride` with `padding` over an `h x w` input.
    pub fn new(
        (h, w): (usize, usize),
        (kh, kw): (usize, usize),
        stride: usize,
        padding: Padding,
    ) -> std::result::Result<Self, String> {
        let (out_h, pad_top) = padding.resolve_axis(h, kh, stride)?;
        let (out_w, pad_left) = padding.resolve_axis(w, kw, stride)?;
        Ok(Window {
            out_h,
            out_w,
            pad_top,
            pad_left,
        })
    }
}

/// Fails where a window of `k` at `stride` over `input` (along one axis) is empty, naming
/// the op (`what`).
pub(crate) fn check_window(
    what: &str,
    input: usize,
    k: usize,
    stride: usize,
) -> std::result::Result<(), String> {
    if input == 0 || k == 0 || stride == 0 {
        return Err(format!(
            "{what} over size {input} with kernel {k} and stride {stride} is empty"
        ));
    }
    Ok(())
}

/// Checks that `inputs` has `n` tensors, for an op's shape rule.
pub(crate) fn expect_inputs(
    inputs: &[Shape],
    n: usize,
    what: &str,
) -> std::result::Result<(), String> {
    if inputs.len() == n {
        Ok(())
    } else {
        Err(format!("{what} takes {n} input(s), got {}", inputs.len()))
    }
}

/// Checks a weighted op's input channels and its weight and bias counts, for its shape rule.
pub(crate) fn check_weighted(
    (found_c, want_c): (usize, usize),
    (weights, bias): (usize, usize),
    (want_w, want_b): (usize, usize),
) -> std::result::Result<(), String> {
    if found_c != want_c {
        return Err(format!(
            "inputs have {found_c} channels, the weights {want_c}"
        ));
    }
    if (weights, bias) != (want_w, want_b) {
        return Err(format!(
            "{weights} weights and {bias} biases where the op needs {want_w} and {want_b}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Activation;

    /// The added activations at hand-worked points, and where exp would overflow.
    #[test]
    fn activations_at_hand_worked_points() {
        let close = |a: f32, b: f32| assert!((a - b).abs() < 1e-6, "{a} against {b}");
        close(
            Activation::Elu(0.5).apply(-1.0),
            0.5 * ((-1.0f32).exp() - 1.0),
        );
        close(Activation::Elu(0.5).apply(2.0), 2.0);
        close(Activation::Tanh.apply(0.5), 0.5f32.tanh());
        close(Activation::Tanh.apply(-100.0), -1.0);
        close(Activation::HardSwish.apply(1.0), 1.0 * (1.0 / 6.0 + 0.5));
        close(Activation::HardSwish.apply(-3.0), 0.0);
        close(Activation::HardSwish.apply(3.0), 3.0);
        close(Activation::HardSigmoid(1.0 / 6.0).apply(1.5), 0.75);
        close(Activation::HardSigmoid(0.2).apply(-10.0), 0.0);
        close(Activation::Softplus.apply(0.0), std::f32::consts::LN_2);
        close(Activation::Softplus.apply(100.0), 100.0);
        close(Activation::Softplus.apply(-30.0), 0.0);
    }
}

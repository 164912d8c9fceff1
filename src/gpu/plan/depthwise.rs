//! Which kernel runs a depthwise conv: a px depthwise row variant where it fits on CPU
//! adapters, else the generic kernel.

use super::{GpuOptions, Layer, Policy};
use crate::gpu::kernels::{depthwise, depthwise_px};
use crate::gpu::shader::Kernel;
use crate::ops::Depthwise;

/// The kernel that runs a depthwise conv.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthwisePlan {
    /// `depthwise_conv.wgsl`, this many output pixels along x per invocation.
    Generic {
        /// Pixels per invocation (1 to 4).
        pixels: usize,
    },
    /// A px depthwise variant.
    Px(&'static depthwise_px::Variant),
}

impl DepthwisePlan {
    /// The kernel the plan launches.
    pub fn kernel(&self) -> &'static Kernel {
        match *self {
            DepthwisePlan::Generic { .. } => &depthwise::GENERIC,
            DepthwisePlan::Px(v) => v.kernel,
        }
    }
}

/// The plan of `d` over `layer`: the px variant of `d`'s kernel size and stride with the
/// forced pixels, or 16 pixels on maps at least 14 wide and 8 below (16 share more of each
/// row's loads; below 14 wide they would mostly be idle), where the kernels for CPU adapters
/// are wanted and the channels are a multiple of 4; else the generic kernel.
pub(super) fn plan(
    d: &Depthwise,
    layer: &Layer,
    policy: &Policy,
    opts: &GpuOptions,
) -> DepthwisePlan {
    let pixels = opts
        .depthwise_pixels
        .unwrap_or(if layer.output.w >= 14 { 16 } else { 8 });
    let shape = |v: &&depthwise_px::Variant| d.kh == v.k && d.kw == v.k && d.stride == v.stride;
    let has_shape = depthwise_px::VARIANTS.iter().any(shape);
    let px = depthwise_px::VARIANTS
        .iter()
        .copied()
        .find(|v| v.pixels == pixels && shape(v))
        .filter(|_| policy.cpu_kernels && has_shape && d.c.is_multiple_of(4));
    match px {
        Some(v) => DepthwisePlan::Px(v),
        None => DepthwisePlan::Generic {
            pixels: depthwise::pixels_per_invocation(d.kw, d.stride),
        },
    }
}

//! `shaders/resize.wgsl` and its vec4 twin: every resize mode (TF legacy, half-pixel,
//! nearest, align-corners), with an optional fused skip add.

use crate::gpu::shader::{Binding, Kernel, STORAGE, Source, UniformParams};
use crate::wgsl;

crate::uniform_params! {
    /// The uniform of both resize kernels.
    pub struct ResizeParams {
        in_h: u32,
        in_w: u32,
        c: u32,
        total: u32,
        out_h: u32,
        out_w: u32,
        scale_y: f32,
        scale_x: f32,
    }
}

/// `shaders/resize_common.wgsl`: the mode constants and the coordinate rule both resize
/// kernels share.
const COMMON: (&str, &str) = wgsl!("resize_common.wgsl");

/// Params, input, skip, output.
const BINDINGS: &[Binding] = &[
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// `shaders/resize.wgsl`: one output element per invocation.
pub static SCALAR: Kernel = Kernel {
    name: "resize",
    parts: &[STORAGE, COMMON],
    source: Source::File(wgsl!("resize.wgsl")),
    bindings: BINDINGS,
    params: Some(ResizeParams::LAYOUT),
    subgroups: false,
};

/// `shaders/resize_vec4.wgsl`: the same for channels in multiples of 4, vec4 loads (CPU
/// adapters).
pub static VEC4: Kernel = Kernel {
    name: "resize_vec4",
    parts: &[STORAGE, COMMON],
    source: Source::File(wgsl!("resize_vec4.wgsl")),
    bindings: BINDINGS,
    params: Some(ResizeParams::LAYOUT),
    subgroups: false,
};

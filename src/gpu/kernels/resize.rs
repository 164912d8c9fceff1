//! `shaders/resize.wgsl` and its vec4 twin: every resize mode (TF legacy, half-pixel,
//! nearest, align-corners), with an optional fused skip add; `shaders/resample.wgsl`, the
//! resize by tap tables.

use crate::gpu::shader::{Binding, STORAGE, hand_written};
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

hand_written! {
    /// `shaders/resize.wgsl`: one output element per invocation.
    pub static SCALAR = "resize": [STORAGE, COMMON] + "resize.wgsl", Binding::reads(2), ResizeParams;
}

hand_written! {
    /// `shaders/resize_vec4.wgsl`: the same for channels in multiples of 4, vec4 loads (CPU
    /// adapters).
    pub static VEC4 = "resize_vec4": [STORAGE, COMMON] + "resize_vec4.wgsl", Binding::reads(2), ResizeParams;
}

crate::uniform_params! {
    /// The uniform of `shaders/resample.wgsl`.
    pub struct ResampleParams {
        in_w: u32,
        c: u32,
        total: u32,
        out_h: u32,
        out_w: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

hand_written! {
    /// `shaders/resample.wgsl`: a resize by tap tables, one output element per invocation.
    pub static RESAMPLE = "resample": [STORAGE] + "resample.wgsl", Binding::reads(2), ResampleParams;
}

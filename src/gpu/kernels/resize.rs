//! Driver of `shaders/resize.wgsl`.

use super::{Bind, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{Binding, Kernel, STORAGE, UniformParams};
use crate::ops::Resize;
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/resize_common.wgsl`.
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

/// `shaders/resize_common.wgsl`: `Params`, the mode constants and the coordinate rule both
/// resize kernels share.
const COMMON: (&str, &str) = wgsl!("resize_common.wgsl");

/// `shaders/resize.wgsl`.
pub static KERNEL: Kernel = Kernel {
    name: "resize",
    parts: &[STORAGE, COMMON, wgsl!("resize.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(ResizeParams::LAYOUT),
    subgroups: false,
};

/// `shaders/resize_vec4.wgsl`: the same for channels in multiples of 4, vec4 loads (CPU
/// adapters).
pub static KERNEL_VEC4: Kernel = Kernel {
    name: "resize_vec4",
    parts: &[STORAGE, COMMON, wgsl!("resize_vec4.wgsl")],
    bindings: &[
        Binding::Uniform,
        Binding::Read,
        Binding::Read,
        Binding::ReadWrite,
    ],
    params: Some(ResizeParams::LAYOUT),
    subgroups: false,
};

/// Builds the dispatch of a resize, adding `skip` to the result when given: vec4 loads where
/// the factory picks them (CPU adapters, channels in multiples of 4).
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Resize,
    input: TensorRef,
    skip: Option<TensorRef>,
    out: TensorRef,
) -> Result<Dispatch> {
    let vec4 = f.resize_vec4(input.shape.c);
    let (kernel, total) = if vec4 {
        (&KERNEL_VEC4, out.shape.len() / 4)
    } else {
        (&KERNEL, out.shape.len())
    };
    let params = ResizeParams {
        in_h: input.shape.h as u32,
        in_w: input.shape.w as u32,
        c: input.shape.c as u32,
        total: total as u32,
        out_h: p.out.h as u32,
        out_w: p.out.w as u32,
        // Same f32 division as ops::resize_source, so both sides sample the same points.
        scale_y: p.mode.scale(input.shape.h, p.out.h),
        scale_x: p.mode.scale(input.shape.w, p.out.w),
    };
    let constants = [
        ("MODE", p.mode.code() as f64),
        ("HAS_SKIP", skip.is_some() as u8 as f64),
    ];
    let binds = [
        Bind::Params(&params),
        input.bind(),
        skip.map_or(Bind::Absent, |t| t.bind()),
        out.bind(),
    ];
    let workgroups = f.fold(name, total.div_ceil(64))?;
    Ok(f.launch(name, kernel, &constants, &binds, workgroups))
}

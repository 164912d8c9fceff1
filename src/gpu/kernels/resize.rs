//! Driver of `shaders/resize.wgsl`.

use super::{Binding, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::Shader;
use crate::ops::Resize;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    in_h: u32,
    in_w: u32,
    c: u32,
    total: u32,
    out_h: u32,
    out_w: u32,
    scale_y: f32,
    scale_x: f32,
}

const BINDINGS: [Binding; 4] = [
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// Builds the dispatch of a resize, adding `skip` to the result when given.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Resize,
    input: TensorRef,
    skip: Option<TensorRef>,
    out: TensorRef,
) -> Result<Dispatch> {
    let total = out.shape.len();
    let params = Params {
        in_h: input.shape.h as u32,
        in_w: input.shape.w as u32,
        c: input.shape.c as u32,
        total: total as u32,
        out_h: p.out_h as u32,
        out_w: p.out_w as u32,
        // Same f32 division as ops::resize_source, so both sides sample the same points.
        scale_y: input.shape.h as f32 / p.out_h as f32,
        scale_x: input.shape.w as f32 / p.out_w as f32,
    };
    let constants = [
        ("MODE", p.mode.code() as f64),
        ("HAS_SKIP", skip.is_some() as u8 as f64),
    ];
    let (pipeline, layout) = f.cache.get(Shader::Resize, &constants, &BINDINGS);
    let uniform = f.uniform(name, &params);
    let skip_buf = skip.map_or(f.dummy, |t| t.buffer);
    let bind_group = f.bind_group(&layout, &[&uniform, input.buffer, skip_buf, out.buffer]);
    let op = if skip.is_some() {
        "resize_add"
    } else {
        "resize"
    };
    Ok(Dispatch {
        name: name.to_string(),
        op,
        pipeline,
        bind_group,
        workgroups: f.fold(name, total.div_ceil(64))?,
    })
}

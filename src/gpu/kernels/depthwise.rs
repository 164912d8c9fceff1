//! Driver of `shaders/depthwise_conv.wgsl`.

use super::{Binding, Dispatch, KernelFactory, TensorRef};
use crate::error::{Error, Result};
use crate::gpu::shader::Shader;
use crate::ops::Depthwise;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    in_h: u32,
    in_w: u32,
    c: u32,
    total: u32,
    out_h: u32,
    out_w: u32,
    pad_top: u32,
    pad_left: u32,
}

/// Most outputs per invocation (the shader's accumulator array).
const MAX_PIX: usize = 4;
/// Input values one kernel row may span (the shader's segment array).
const SEGMENT: usize = 16;
const BINDINGS: [Binding; 5] = [
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// Builds the dispatch of a depthwise conv.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Depthwise,
    input: TensorRef,
    out: TensorRef,
) -> Result<Dispatch> {
    // Outputs per invocation along x: 4, or fewer where the shared input segment would not
    // fit the shader's 16 registers (wide kernels at large strides).
    let pix = (1..=MAX_PIX)
        .rev()
        .find(|&n| (n - 1) * p.stride + p.kw <= SEGMENT)
        .unwrap_or(1);
    if p.kw > SEGMENT {
        return Err(Error::Weights(format!(
            "{name}: depthwise kernel width {} exceeds {SEGMENT}",
            p.kw
        )));
    }
    let total = out.shape.h * out.shape.w.div_ceil(pix) * p.c;
    let params = Params {
        in_h: input.shape.h as u32,
        in_w: input.shape.w as u32,
        c: p.c as u32,
        total: total as u32,
        out_h: out.shape.h as u32,
        out_w: out.shape.w as u32,
        pad_top: p.pad_top as u32,
        pad_left: p.pad_left as u32,
    };
    let constants = [
        ("KH", p.kh as f64),
        ("KW", p.kw as f64),
        ("STRIDE", p.stride as f64),
        ("PIX", pix as f64),
        ("ACT", p.act.code() as f64),
        ("ACT_PARAM", p.act.param() as f64),
    ];
    let (pipeline, layout) = f.cache.get(Shader::Depthwise, &constants, &BINDINGS);
    let uniform = f.uniform(name, &params);
    let wbuf = f.storage(name, &p.weights);
    let bbuf = f.storage(name, &p.bias);
    let bind_group = f.bind_group(&layout, &[&uniform, input.buffer, &wbuf, &bbuf, out.buffer]);
    Ok(Dispatch {
        name: name.to_string(),
        op: "depthwise",
        pipeline,
        bind_group,
        workgroups: f.fold(name, total.div_ceil(64))?,
    })
}

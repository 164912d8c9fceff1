//! Driver of `shaders/sigmoid.wgsl`.

use super::{Binding, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::Shader;
use crate::ops::Sigmoid;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    total: u32,
    _pad: [u32; 3],
}

const BINDINGS: [Binding; 3] = [Binding::Uniform, Binding::Read, Binding::ReadWrite];

/// Builds the dispatch of an element-wise scaled sigmoid.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Sigmoid,
    input: TensorRef,
    out: TensorRef,
) -> Result<Dispatch> {
    let total = out.shape.len();
    let params = Params {
        total: total as u32,
        _pad: [0; 3],
    };
    let (pipeline, layout) = f
        .cache
        .get(Shader::Sigmoid, &[("SCALE", p.scale as f64)], &BINDINGS);
    let uniform = f.uniform(name, &params);
    let bind_group = f.bind_group(&layout, &[&uniform, input.buffer, out.buffer]);
    Ok(Dispatch {
        name: name.to_string(),
        op: "sigmoid",
        pipeline,
        bind_group,
        workgroups: f.fold(name, total.div_ceil(64))?,
    })
}

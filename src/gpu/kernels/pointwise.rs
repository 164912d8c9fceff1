//! Driver of `shaders/pointwise_conv.wgsl`.

use super::{Binding, Dispatch, KernelFactory, TensorRef};
use crate::error::{Error, Result};
use crate::gpu::shader::Shader;
use crate::ops::{Conv2d, Pointwise};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    m: u32,
    k: u32,
    n: u32,
    _pad: u32,
}

/// Output tile of one workgroup (must match TM and TN in the shader).
const TILE: usize = 64;
const BINDINGS: [Binding; 5] = [
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// Which kernel runs a 1x1 conv.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointwiseVariant {
    /// `shaders/pointwise_conv.wgsl`: shared-memory tiled matrix product (GPUs).
    Tiled,
    /// `shaders/conv2d.wgsl` specialised to 1x1: one pixel per invocation, 16 output
    /// channels in registers, no shared memory or barriers. About 3x faster than `Tiled` on
    /// CPU adapters (lavapipe), where barriers are expensive, and better for narrow outputs
    /// on any adapter, where a 64-wide tile would mostly idle.
    Direct,
}

impl PointwiseVariant {
    /// The variant for a layer of `cout` outputs on an adapter of `device_type`.
    pub fn choose(device_type: wgpu::DeviceType, cout: usize) -> Self {
        if device_type == wgpu::DeviceType::Cpu || cout < 32 {
            PointwiseVariant::Direct
        } else {
            PointwiseVariant::Tiled
        }
    }
}

/// Builds the dispatch of a 1x1 conv as a `[pixels, cin] x [cin, cout]` matrix product.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Pointwise,
    input: TensorRef,
    out: TensorRef,
    variant: PointwiseVariant,
) -> Result<Dispatch> {
    if variant == PointwiseVariant::Direct {
        let conv = Conv2d {
            kh: 1,
            kw: 1,
            stride: 1,
            pad_top: 0,
            pad_left: 0,
            cin: p.cin,
            cout: p.cout,
            // [cin][cout] is HWIO with a 1x1 window.
            weights: p.weights.clone(),
            bias: p.bias.clone(),
            act: p.act,
        };
        let mut d = super::conv2d::build(f, name, &conv, &[input], out)?;
        d.op = "pointwise";
        return Ok(d);
    }
    let m = input.shape.h * input.shape.w;
    let params = Params {
        m: m as u32,
        k: p.cin as u32,
        n: p.cout as u32,
        _pad: 0,
    };
    let constants = [
        ("ACT", p.act.code() as f64),
        ("ACT_PARAM", p.act.param() as f64),
    ];
    let (pipeline, layout) = f.cache.get(Shader::Pointwise, &constants, &BINDINGS);
    let uniform = f.uniform(name, &params);
    let wbuf = f.storage(name, &p.weights);
    let bbuf = f.storage(name, &p.bias);
    let bind_group = f.bind_group(&layout, &[&uniform, input.buffer, &wbuf, &bbuf, out.buffer]);
    let (gx, gy) = (m.div_ceil(TILE), p.cout.div_ceil(TILE));
    if gx > f.max_workgroups as usize {
        return Err(Error::Gpu(format!(
            "{name}: {m} pixels exceed this adapter's workgroup limit"
        )));
    }
    Ok(Dispatch {
        name: name.to_string(),
        op: "pointwise",
        pipeline,
        bind_group,
        workgroups: [gx as u32, gy as u32, 1],
    })
}

//! Driver of `shaders/pointwise_conv.wgsl`.

use super::{Bind, Dispatch, KernelFactory, TensorRef};
use crate::error::{Error, Result};
use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, UniformParams, WEIGHTED_BINDINGS};
use crate::ops::{Conv2d, Padding, Pointwise};
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/pointwise_conv.wgsl`.
    pub struct PointwiseParams {
        m: u32,
        k: u32,
        n: u32,
        _pad: u32,
    }
}

/// Output tile of one workgroup (must match TM and TN in the shader).
const TILE: usize = 64;

/// `shaders/pointwise_conv.wgsl`.
pub static KERNEL: Kernel = Kernel {
    name: "pointwise",
    parts: &[STORAGE, EPILOGUE, wgsl!("pointwise_conv.wgsl")],
    bindings: WEIGHTED_BINDINGS,
    params: Some(PointwiseParams::LAYOUT),
    subgroups: false,
};

crate::named_enum! {
    /// Which kernel runs a 1x1 conv.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum PointwiseVariant {
        /// `shaders/pointwise_conv.wgsl`: shared-memory tiled matrix product (GPUs).
        Tiled = "tiled",
        /// `shaders/conv2d.wgsl` specialised to 1x1: one pixel per invocation, 16 output
        /// channels in registers, no shared memory or barriers. About 3x faster than `Tiled`
        /// on CPU adapters (lavapipe), where barriers are expensive, and better for narrow
        /// outputs on any adapter, where a 64-wide tile would mostly idle.
        Direct = "direct",
    }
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
) -> Result<Dispatch> {
    if f.pointwise_variant(p.cout) == PointwiseVariant::Direct {
        let conv = Conv2d {
            kh: 1,
            kw: 1,
            stride: 1,
            padding: Padding::Explicit(0),
            cin: p.cin,
            cout: p.cout,
            // [cin][cout] is HWIO with a 1x1 window.
            weights: p.weights.clone(),
            bias: p.bias.clone(),
            act: p.act,
        };
        return super::conv2d::build(f, name, &conv, &[input], out);
    }
    let m = input.shape.h * input.shape.w;
    let params = PointwiseParams {
        m: m as u32,
        k: p.cin as u32,
        n: p.cout as u32,
        _pad: 0,
    };
    let (gx, gy) = (m.div_ceil(TILE), p.cout.div_ceil(TILE));
    if gx > f.max_workgroups() as usize {
        return Err(Error::Gpu(format!(
            "{name}: {m} pixels exceed this adapter's workgroup limit"
        )));
    }
    let binds = [
        Bind::Params(&params),
        input.bind(),
        Bind::Data(&p.weights),
        Bind::Data(&p.bias),
        out.bind(),
    ];
    let constants = p.act.constants();
    Ok(f.launch(name, &KERNEL, &constants, &binds, [gx as u32, gy as u32, 1]))
}

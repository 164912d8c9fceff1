//! Driver of `shaders/conv2d.wgsl`.

use super::{Binding, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::Shader;
use crate::ops::Conv2d;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    in_h: u32,
    in_w: u32,
    c0: u32,
    c1: u32,
    out_h: u32,
    out_w: u32,
    cout: u32,
    groups4: u32,
    pad_top: u32,
    pad_left: u32,
    pix_per_row: u32,
    _pad: u32,
}

const WORKGROUP: usize = 64;
/// Most vec4 accumulators per invocation (the shader's array size).
const MAX_COB: usize = 4;
const BINDINGS: [Binding; 6] = [
    Binding::Uniform,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::Read,
    Binding::ReadWrite,
];

/// How conv2d.wgsl loads its weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvWeightLoads {
    /// `conv2d_weights.wgsl`: every invocation loads what it uses (GPUs broadcast these
    /// same-address loads from cache).
    PerInvocation,
    /// `conv2d_weights_subgroup.wgsl`: a subgroup loads each weight row once and shares it
    /// by shuffles. For CPU adapters whose storage loads cost a loop over SIMD lanes
    /// whatever the address (Mesa 22 lavapipe: about 5x faster 1x1 convs).
    Subgroup,
}

impl ConvWeightLoads {
    /// Subgroup loads on CPU adapters with a fixed subgroup size of 4 to 64 that divides the
    /// 64-invocation workgroup; per-invocation loads everywhere else.
    pub fn choose(device_type: wgpu::DeviceType, fixed_subgroup_size: Option<u32>) -> Self {
        match fixed_subgroup_size {
            Some(s) if device_type == wgpu::DeviceType::Cpu && Self::supports(s) => {
                ConvWeightLoads::Subgroup
            }
            _ => ConvWeightLoads::PerInvocation,
        }
    }

    /// True when the subgroup variant works with subgroups of `size` (a row of 16 floats must
    /// fit in 4 loads, and subgroups must tile the workgroup).
    pub fn supports(size: u32) -> bool {
        (4..=64).contains(&size) && (WORKGROUP as u32).is_multiple_of(size)
    }
}

/// Builds the dispatch of a dense conv over `inputs` (one, or two read as a channel concat).
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Conv2d,
    inputs: &[TensorRef],
    out: TensorRef,
) -> Result<Dispatch> {
    // Up to 16 output channels per invocation; fewer for narrow layers so little is wasted.
    let cob = p.cout.div_ceil(4).min(MAX_COB);
    let blocks = p.cout.div_ceil(4 * cob);
    let groups4 = blocks * cob;
    let cout4 = groups4 * 4;
    // Pad cout with zero weights so the shader loads whole vec4 blocks.
    let mut w = vec![0.0f32; p.kh * p.kw * p.cin * cout4];
    for (row, src) in w
        .chunks_exact_mut(cout4)
        .zip(p.weights.chunks_exact(p.cout))
    {
        row[..p.cout].copy_from_slice(src);
    }
    let mut b = vec![0.0f32; cout4];
    b[..p.cout].copy_from_slice(&p.bias);

    let npix = out.shape.h * out.shape.w;
    let [x, _, z] = f.fold(name, npix.div_ceil(WORKGROUP))?;
    let (in0, in1) = (inputs[0], inputs.get(1).copied());
    let params = Params {
        in_h: in0.shape.h as u32,
        in_w: in0.shape.w as u32,
        c0: in0.shape.c as u32,
        c1: in1.map_or(0, |t| t.shape.c as u32),
        out_h: out.shape.h as u32,
        out_w: out.shape.w as u32,
        cout: p.cout as u32,
        groups4: groups4 as u32,
        pad_top: p.pad_top as u32,
        pad_left: p.pad_left as u32,
        pix_per_row: x * WORKGROUP as u32,
        _pad: 0,
    };
    let constants = [
        ("KH", p.kh as f64),
        ("KW", p.kw as f64),
        ("STRIDE", p.stride as f64),
        ("COB", cob as f64),
        (
            "VEC4_IN",
            (params.c0.is_multiple_of(4) && params.c1.is_multiple_of(4)) as u8 as f64,
        ),
        ("ACT", p.act.code() as f64),
        ("ACT_PARAM", p.act.param() as f64),
    ];
    let (pipeline, layout) = match f.conv_subgroup {
        Some(size) => {
            let mut c = constants.to_vec();
            c.push(("SG_SIZE", size as f64));
            c.push(("NPARTS", (4 * cob).div_ceil(size as usize) as f64));
            f.cache.get(Shader::Conv2dSubgroup, &c, &BINDINGS)
        }
        None => f.cache.get(Shader::Conv2d, &constants, &BINDINGS),
    };
    let uniform = f.uniform(name, &params);
    let wbuf = f.storage(name, &w);
    let bbuf = f.storage(name, &b);
    let in1_buf = in1.map_or(f.dummy, |t| t.buffer);
    let bind_group = f.bind_group(
        &layout,
        &[&uniform, in0.buffer, in1_buf, &wbuf, &bbuf, out.buffer],
    );
    Ok(Dispatch {
        name: name.to_string(),
        op: "conv2d",
        pipeline,
        bind_group,
        // z folds pixels past the per-dimension limit; y walks blocks of 4 * COB channels.
        workgroups: [x, blocks as u32, z],
    })
}

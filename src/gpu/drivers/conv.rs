//! The conv driver: launches a [`ConvPlan`] for a dense conv (one input, or two read as a
//! channel concat) or a 1x1 conv, on `conv2d.wgsl`, a px tile, Winograd or the tiled matrix
//! product. Every conv kernel reads [`Conv2dParams`] and binds params, both inputs, weights,
//! biases and the output, so [`launch_conv`] is their one launch.

use super::GpuOp;
use crate::error::{Error, Result};
use crate::gpu::kernels::conv::{self as kernels, Conv2dParams};
use crate::gpu::kernels::pointwise::{self as tiled, PointwiseParams};
use crate::gpu::kernels::{conv_px, winograd};
use crate::gpu::launch::{Bind, Dispatch, Launcher, NodeIo};
use crate::gpu::plan::{ConvPlan, Plan};
use crate::gpu::shader::{Family, Kernel, family_kernels};
use crate::ops::{Conv2d, Pointwise};

impl GpuOp for Conv2d {
    fn kernels() -> Vec<&'static Kernel> {
        let mut v = vec![&kernels::GENERIC, &kernels::GENERIC_SUBGROUP, &tiled::TILED];
        v.extend(family_kernels::<conv_px::Variant>());
        v.extend(family_kernels::<winograd::Variant>());
        v
    }

    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let Plan::Conv(plan) = *plan else {
            unreachable!("a conv is planned as a conv")
        };
        match plan {
            ConvPlan::Generic { subgroup } => generic(self, subgroup, l, io),
            ConvPlan::Px(v) => px(self, v, l, io),
            ConvPlan::Winograd(v) => winograd(self, v, l, io),
            ConvPlan::Tiled => matrix_product(self, l, io),
        }
    }
}

impl GpuOp for Pointwise {
    fn kernels() -> Vec<&'static Kernel> {
        Conv2d::kernels()
    }

    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        self.as_conv2d().launch(plan, l, io)
    }
}

/// `conv2d.wgsl`: up to 16 output channels per invocation (fewer for narrow layers, so
/// little is wasted), the weights loaded cooperatively by subgroups of `subgroup` lanes or
/// per invocation.
fn generic(p: &Conv2d, subgroup: Option<u32>, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
    let cob = p.cout.div_ceil(4).min(kernels::MAX_COB);
    let blocks = p.cout.div_ceil(4 * cob);
    let groups4 = blocks * cob;
    // Cout padded with zero weights so the shader loads whole vec4 blocks.
    let w = kernels::padded_weights(&p.weights, p.cout, groups4 * 4);
    let b = kernels::padded_bias(&p.bias, groups4 * 4);
    let npix = io.output.shape.h * io.output.shape.w;
    let [x, _, z] = l.fold(io.layer, npix.div_ceil(kernels::WORKGROUP))?;
    let (c0, c1) = channels(io);
    let vec4_in = c0.is_multiple_of(4) && c1.is_multiple_of(4);
    let mut constants = vec![
        ("KH", p.kh as f64),
        ("KW", p.kw as f64),
        ("STRIDE", p.stride as f64),
        ("COB", cob as f64),
        ("VEC4_IN", vec4_in as u8 as f64),
    ];
    constants.extend(p.act.constants());
    let kernel = match subgroup {
        Some(size) => {
            constants.push(("SG_SIZE", size as f64));
            constants.push(("NPARTS", (4 * cob).div_ceil(size as usize) as f64));
            &kernels::GENERIC_SUBGROUP
        }
        None => &kernels::GENERIC,
    };
    // z folds pixels past the per-dimension limit; y walks blocks of 4 * COB channels.
    let launch = ConvLaunch {
        kernel,
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4,
        workgroups: [x, blocks as u32, z],
        one_binding: None,
    };
    Ok(launch_conv(l, p, io, launch))
}

/// A px tile: one subgroup (a workgroup) per job of `LANES` cells and one block.
fn px(p: &Conv2d, v: &conv_px::Variant, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
    let out = io.output.shape;
    let block = v.tile.block;
    let blocks = p.cout.div_ceil(block);
    let b = kernels::padded_bias(&p.bias, blocks * block);
    let w = v.weights(&p.weights, (p.kh * p.kw, p.cin, p.cout));
    let jobs = v.jobs((out.h, out.w), p.cout);
    let per_workgroup = conv_px::WORKGROUP / conv_px::LANES as usize;
    let [x, _, z] = l.fold(io.layer, jobs.div_ceil(per_workgroup))?;
    let [act, act_param] = p.act.constants();
    let constants = [
        act,
        act_param,
        ("CONCAT", (io.inputs.len() > 1) as u8 as f64),
    ];
    let launch = ConvLaunch {
        kernel: v.kernel(),
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4: blocks * block / 4,
        workgroups: [x, 1, z],
        one_binding: None,
    };
    Ok(launch_conv(l, p, io, launch))
}

/// Winograd: one subgroup (a workgroup) per job; a concat read through one binding over
/// both inputs, which the plan checked the executor placed side by side.
fn winograd(p: &Conv2d, v: &winograd::Variant, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
    let out = io.output.shape;
    let blocks = p.cout.div_ceil(v.block);
    let b = kernels::padded_bias(&p.bias, blocks * v.block);
    let w = v.weights(&p.weights, (p.cin, p.cout));
    let [x, _, z] = l.fold(io.layer, v.jobs((out.h, out.w), p.cout))?;
    let constants = p.act.constants();
    let launch = ConvLaunch {
        kernel: v.kernel(),
        constants: &constants,
        weights: &w,
        bias: &b,
        groups4: blocks * v.block / 4,
        workgroups: [x, 1, z],
        one_binding: l.one_binding(io.inputs),
    };
    Ok(launch_conv(l, p, io, launch))
}

/// `pointwise_conv.wgsl`: a 1x1 conv as a `[pixels, cin] x [cin, cout]` matrix product
/// (its weights `[cin][cout]` are HWIO with a 1x1 window).
fn matrix_product(p: &Conv2d, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
    let input = io.inputs[0];
    let m = input.shape.h * input.shape.w;
    let params = PointwiseParams {
        m: m as u32,
        k: p.cin as u32,
        n: p.cout as u32,
        _pad: 0,
    };
    let (gx, gy) = (m.div_ceil(tiled::TILE), p.cout.div_ceil(tiled::TILE));
    if gx > l.max_workgroups() as usize {
        return Err(Error::Gpu(format!(
            "{}: {m} pixels exceed this adapter's workgroup limit",
            io.layer
        )));
    }
    let binds = super::weighted_binds(&params, io, &p.weights, &p.bias);
    let constants = p.act.constants();
    Ok(l.launch(
        io.layer,
        &tiled::TILED,
        &constants,
        &binds,
        [gx as u32, gy as u32, 1],
    ))
}

/// The channels of the first and second input (0 where there is one).
fn channels(io: NodeIo) -> (usize, usize) {
    (
        io.inputs[0].shape.c,
        io.inputs.get(1).map_or(0, |t| t.shape.c),
    )
}

/// What differs between the conv kernels' launches.
struct ConvLaunch<'a> {
    kernel: &'static Kernel,
    constants: &'a [(&'a str, f64)],
    /// Weights in the kernel's layout.
    weights: &'a [f32],
    /// Biases padded to the kernel's channel blocks.
    bias: &'a [f32],
    /// Padded output channels / 4.
    groups4: usize,
    /// Workgroups; x times the kernel's workgroup size is a dispatch row's invocations.
    workgroups: [u32; 3],
    /// The second input's start, in vec4s from the first's, where the kernel reads a concat
    /// through the first input's binding, extended over both (see [`Launcher::one_binding`]).
    one_binding: Option<u32>,
}

/// Launches a conv kernel over `io.inputs` (one, or two read as a channel concat).
fn launch_conv(l: &mut Launcher, p: &Conv2d, io: NodeIo, c: ConvLaunch) -> Dispatch {
    let (in0, in1) = (io.inputs[0], io.inputs.get(1).copied());
    let out = io.output;
    let win = p.window(in0.shape.h, in0.shape.w);
    let params = Conv2dParams {
        in_h: in0.shape.h as u32,
        in_w: in0.shape.w as u32,
        c0: in0.shape.c as u32,
        c1: in1.map_or(0, |t| t.shape.c as u32),
        out_h: out.shape.h as u32,
        out_w: out.shape.w as u32,
        cout: p.cout as u32,
        groups4: c.groups4 as u32,
        pad_top: win.pad_top as u32,
        pad_left: win.pad_left as u32,
        pix_per_row: c.workgroups[0] * kernels::WORKGROUP as u32,
        in1_offset: c.one_binding.unwrap_or(0),
    };
    let (first, second) = match (c.one_binding, in1) {
        (Some(_), Some(b)) => (
            Bind::Range(in0.buffer, in0.offset, b.offset + b.size - in0.offset),
            Bind::Absent,
        ),
        _ => (in0.bind(), in1.map_or(Bind::Absent, |t| t.bind())),
    };
    let binds = [
        Bind::Params(&params),
        first,
        second,
        Bind::Data(c.weights),
        Bind::Data(c.bias),
        out.bind(),
    ];
    // REFLECT only where it is set: every pipeline of zero padding stays the one it was.
    let mut constants = c.constants.to_vec();
    if p.reflect {
        constants.push(("REFLECT", 1.0));
    }
    l.launch(io.layer, c.kernel, &constants, &binds, c.workgroups)
}

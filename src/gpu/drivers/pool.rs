//! The pooling, padding, depth-to-space and elementwise-arithmetic drivers, the ops that move
//! no weights: one invocation per output element.

use super::{GpuOp, launch_1d};
use crate::error::Result;
use crate::gpu::kernels::pad::{self, BinaryParams, DepthToSpaceParams, PadParams};
use crate::gpu::kernels::pool::{KERNEL, PoolParams};
use crate::gpu::launch::{Bind, Dispatch, Launcher, NodeIo};
use crate::gpu::plan::Plan;
use crate::gpu::shader::Kernel;
use crate::ops::{
    Binary, DepthOrder, DepthToSpace, Pad, PadMode, Pool, PoolKind, broadcast_strides,
};

/// The most taps one invocation of the pooling kernel loops over.
const MAX_TAPS: usize = 65535;

impl GpuOp for Pool {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&KERNEL]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let (input, out) = (io.inputs[0].shape, io.output.shape);
        if self.kernel.0 * self.kernel.1 > MAX_TAPS {
            // llvmpipe ends a loop after 65535 iterations without a word: refuse, never a
            // wrong average (the ONNX lowering splits a global pool in two passes).
            return Err(crate::error::Error::graph(
                io.layer,
                format!(
                    "a {}x{} pooling window: at most {MAX_TAPS} taps run in one invocation",
                    self.kernel.0, self.kernel.1
                ),
            ));
        }
        let [top, left, bottom, right] = self.pads;
        let params = PoolParams {
            in_h: input.h as u32,
            in_w: input.w as u32,
            c: input.c as u32,
            total: out.len() as u32,
            out_h: out.h as u32,
            out_w: out.w as u32,
            kh: self.kernel.0 as u32,
            kw: self.kernel.1 as u32,
            sy: self.stride.0 as u32,
            sx: self.stride.1 as u32,
            dy: self.dilation.0 as u32,
            dx: self.dilation.1 as u32,
            pad_top: top as u32,
            pad_left: left as u32,
            pad_bottom: bottom as u32,
            pad_right: right as u32,
        };
        let kind = match self.kind {
            PoolKind::Max => 0.0,
            PoolKind::Average => 1.0,
        };
        let constants = [
            ("KIND", kind),
            ("COUNT_PAD", self.count_include_pad as u8 as f64),
        ];
        let binds = [Bind::Params(&params), io.inputs[0].bind(), io.output.bind()];
        launch_1d(l, io.layer, &KERNEL, &constants, &binds, out.len())
    }
}

impl GpuOp for Pad {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&pad::KERNEL]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let (input, out) = (io.inputs[0].shape, io.output.shape);
        let second = io.inputs.get(1);
        let params = PadParams {
            in_h: input.h as u32,
            in_w: input.w as u32,
            c0: input.c as u32,
            c1: second.map_or(0, |t| t.shape.c as u32),
            total: out.len() as u32,
            out_w: out.w as u32,
            pad_top: self.pads[0] as u32,
            pad_left: self.pads[1] as u32,
        };
        let (mode, value) = match self.mode {
            PadMode::Constant(v) => (0.0, v as f64),
            PadMode::Reflect => (1.0, 0.0),
            PadMode::Edge => (2.0, 0.0),
            PadMode::Wrap => (3.0, 0.0),
        };
        let binds = [
            Bind::Params(&params),
            io.inputs[0].bind(),
            second.map_or(Bind::Absent, |t| t.bind()),
            io.output.bind(),
        ];
        launch_1d(
            l,
            io.layer,
            &pad::KERNEL,
            &[("MODE", mode), ("VALUE", value)],
            &binds,
            out.len(),
        )
    }
}

impl GpuOp for DepthToSpace {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&pad::DEPTH_TO_SPACE]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let out = io.output.shape;
        let params = DepthToSpaceParams {
            c_out: out.c as u32,
            out_w: out.w as u32,
            block: self.block as u32,
            total: out.len() as u32,
        };
        let crd = (self.order == DepthOrder::Crd) as u8 as f64;
        let binds = [Bind::Params(&params), io.inputs[0].bind(), io.output.bind()];
        launch_1d(
            l,
            io.layer,
            &pad::DEPTH_TO_SPACE,
            &[("CRD", crd)],
            &binds,
            out.len(),
        )
    }
}

impl GpuOp for Binary {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&pad::BINARY]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let out = io.output.shape;
        let [a_y, a_x, a_c] = broadcast_strides(io.inputs[0].shape).map(|s| s as u32);
        let [b_y, b_x, b_c] = broadcast_strides(io.inputs[1].shape).map(|s| s as u32);
        let params = BinaryParams {
            c: out.c as u32,
            w: out.w as u32,
            total: out.len() as u32,
            a_y,
            a_x,
            a_c,
            b_y,
            b_x,
            b_c,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let same = io.inputs.iter().all(|i| i.shape == out);
        let constants = [
            ("KIND", self.kind.code() as f64),
            ("BROADCAST", f64::from(u8::from(!same))),
        ];
        let binds = [
            Bind::Params(&params),
            io.inputs[0].bind(),
            io.inputs[1].bind(),
            io.output.bind(),
        ];
        launch_1d(l, io.layer, &pad::BINARY, &constants, &binds, out.len())
    }
}

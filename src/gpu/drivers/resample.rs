//! The resize and transposed conv drivers: launch their plans' kernels, one output element,
//! one pixel and 4 channels (vec4), or one input pixel, tap and 4 channels (broadcast) per
//! invocation.

use super::GpuOp;
use crate::error::Result;
use crate::gpu::kernels::resize::{self, ResampleParams, ResizeParams};
use crate::gpu::kernels::transposed_conv::{self, TransposedConvParams};
use crate::gpu::launch::{Bind, Dispatch, Launcher, NodeIo};
use crate::gpu::plan::{Plan, TransposedPlan};
use crate::gpu::shader::Kernel;
use crate::ops::{Resample, Resize, TransposedConv};

impl GpuOp for Resize {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&resize::SCALAR, &resize::VEC4]
    }

    /// The resize of the first input, adding the second (the skip) to the result where
    /// there is one.
    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let (input, skip, out) = (io.inputs[0], io.inputs.get(1), io.output);
        let vec4 = matches!(plan, Plan::Resize { vec4: true });
        let total = if vec4 {
            out.shape.len() / 4
        } else {
            out.shape.len()
        };
        let params = ResizeParams {
            in_h: input.shape.h as u32,
            in_w: input.shape.w as u32,
            c: input.shape.c as u32,
            total: total as u32,
            out_h: self.out.h as u32,
            out_w: self.out.w as u32,
            // Same f32 division as ops::resize_source, so both sides sample the same points.
            scale_y: self.mode.scale(input.shape.h, self.out.h),
            scale_x: self.mode.scale(input.shape.w, self.out.w),
        };
        let constants = [
            ("MODE", self.mode.code() as f64),
            ("HAS_SKIP", skip.is_some() as u8 as f64),
        ];
        let binds = [
            Bind::Params(&params),
            input.bind(),
            skip.map_or(Bind::Absent, |t| t.bind()),
            out.bind(),
        ];
        super::launch_1d(l, io.layer, plan.kernel(), &constants, &binds, total)
    }
}

impl GpuOp for Resample {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&resize::RESAMPLE]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let (input, out) = (io.inputs[0].shape, io.output.shape);
        let params = ResampleParams {
            in_w: input.w as u32,
            c: input.c as u32,
            total: out.len() as u32,
            out_h: out.h as u32,
            out_w: out.w as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let words = self.words();
        let binds = [
            Bind::Params(&params),
            io.inputs[0].bind(),
            Bind::Words(&words),
            io.output.bind(),
        ];
        super::launch_1d(l, io.layer, &resize::RESAMPLE, &[], &binds, out.len())
    }
}

impl GpuOp for TransposedConv {
    fn kernels() -> Vec<&'static Kernel> {
        vec![
            &transposed_conv::SCALAR,
            &transposed_conv::VEC4,
            &transposed_conv::BROADCAST,
        ]
    }

    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let Plan::TransposedConv(plan) = *plan else {
            unreachable!("a transposed conv is planned as one")
        };
        let p = self;
        let (input, out) = (io.inputs[0], io.output);
        let (_, (top, left)) = p.geometry(input.shape.h, input.shape.w);
        let total = match plan {
            TransposedPlan::Broadcast => transposed_conv::broadcast_invocations(
                p.cout,
                (p.kh, p.kw),
                input.shape.h * input.shape.w,
            ),
            TransposedPlan::Vec4 => out.shape.len() / 4,
            TransposedPlan::Scalar => out.shape.len(),
        };
        let params = TransposedConvParams {
            in_h: input.shape.h as u32,
            in_w: input.shape.w as u32,
            cin: p.cin as u32,
            cout: p.cout as u32,
            out_h: out.shape.h as u32,
            out_w: out.shape.w as u32,
            crop_top: top as u32,
            crop_left: left as u32,
            total: total as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let mut constants = vec![
            ("KH", p.kh as f64),
            ("KW", p.kw as f64),
            ("STRIDE_Y", p.stride.0 as f64),
            ("STRIDE_X", p.stride.1 as f64),
        ];
        constants.extend(p.act.constants());
        let binds = super::weighted_binds(&params, io, &p.weights, &p.bias);
        super::launch_1d(l, io.layer, plan.kernel(), &constants, &binds, total)
    }
}

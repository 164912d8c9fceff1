//! The depthwise driver: launches a [`DepthwisePlan`] on `depthwise_conv.wgsl` or a px
//! depthwise variant (both read [`DepthwiseParams`]).

use super::GpuOp;
use crate::error::{Error, Result};
use crate::gpu::kernels::depthwise::{self as kernels, DepthwiseParams};
use crate::gpu::kernels::depthwise_px;
use crate::gpu::launch::{Dispatch, Launcher, NodeIo};
use crate::gpu::plan::{DepthwisePlan, Plan};
use crate::gpu::shader::{Kernel, family_kernels};
use crate::ops::Depthwise;

impl GpuOp for Depthwise {
    fn kernels() -> Vec<&'static Kernel> {
        let mut v = vec![&kernels::GENERIC];
        v.extend(family_kernels::<depthwise_px::Variant>());
        v
    }

    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let Plan::Depthwise(plan) = *plan else {
            unreachable!("a depthwise conv is planned as one")
        };
        let p = self;
        if p.kw > kernels::SEGMENT {
            return Err(Error::graph(
                io.layer,
                format!(
                    "depthwise kernel width {} exceeds {}",
                    p.kw,
                    kernels::SEGMENT
                ),
            ));
        }
        // Each invocation: pixels x rows of one channel, or of one group of 4 channels.
        let (pixels, rows, lanes, mut constants) = match plan {
            DepthwisePlan::Px(v) => (v.pixels, v.rows, p.c / 4, vec![]),
            DepthwisePlan::Generic { pixels } => {
                let constants = vec![
                    ("KH", p.kh as f64),
                    ("KW", p.kw as f64),
                    ("STRIDE", p.stride as f64),
                    ("PIX", pixels as f64),
                ];
                (pixels, 1, p.c, constants)
            }
        };
        let (input, out) = (io.inputs[0], io.output);
        let win = p.window(input.shape.h, input.shape.w);
        let total = out.shape.h.div_ceil(rows) * out.shape.w.div_ceil(pixels) * lanes;
        let params = DepthwiseParams {
            in_h: input.shape.h as u32,
            in_w: input.shape.w as u32,
            c: p.c as u32,
            total: total as u32,
            out_h: out.shape.h as u32,
            out_w: out.shape.w as u32,
            pad_top: win.pad_top as u32,
            pad_left: win.pad_left as u32,
        };
        constants.extend(p.act.constants());
        let binds = super::weighted_binds(&params, io, &p.weights, &p.bias);
        super::launch_1d(l, io.layer, plan.kernel(), &constants, &binds, total)
    }
}

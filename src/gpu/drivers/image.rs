//! The image drivers (depth-aware blur, AR occlusion): one invocation per output element,
//! except the range (one workgroup).

use super::{GpuOp, launch_1d};
use crate::error::Result;
use crate::gpu::kernels::image::{
    BLEND, BLUR, BlendParams, BlurParams, FOCUS_MASK, FocusMaskParams, OCCLUDE, OccludeParams,
    RANGE, RangeParams,
};
use crate::gpu::launch::{Bind, Dispatch, Launcher, NodeIo};
use crate::gpu::plan::Plan;
use crate::gpu::shader::Kernel;
use crate::ops::{Axis, Blend, Blur1d, FocusMask, Occlude, Range};
use crate::sense::Larger;

/// The `SENSE` constant of the range and focus-mask shaders: how a map shows near as high.
fn sense(larger: Larger) -> (&'static str, f64) {
    let code = match larger {
        Larger::Nearer => 0,
        Larger::Farther => 1,
        Larger::NegatedNearer => 2,
    };
    ("SENSE", code as f64)
}

/// The binds of a kernel over all of `io`'s inputs: params, each input, the output.
fn binds<'a>(params: &'a dyn crate::gpu::launch::ParamsBytes, io: NodeIo<'a>) -> Vec<Bind<'a>> {
    let mut v = vec![Bind::Params(params)];
    v.extend(io.inputs.iter().map(|t| t.bind()));
    v.push(io.output.bind());
    v
}

impl GpuOp for Blur1d {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&BLUR]
    }

    /// One blur pass, its taps uploaded as data.
    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let s = io.output.shape;
        let params = BlurParams {
            h: s.h as u32,
            w: s.w as u32,
            c: s.c as u32,
            total: s.len() as u32,
            taps: self.weights.len() as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let axis = match self.axis {
            Axis::X => 0.0,
            Axis::Y => 1.0,
        };
        let binds = [
            Bind::Params(&params),
            io.inputs[0].bind(),
            Bind::Data(&self.weights),
            io.output.bind(),
        ];
        launch_1d(l, io.layer, &BLUR, &[("AXIS", axis)], &binds, s.len())
    }
}

impl GpuOp for Range {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&RANGE]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let params = RangeParams {
            n: io.inputs[0].shape.len() as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let constants = [sense(self.larger)];
        Ok(l.launch(io.layer, &RANGE, &constants, &binds(&params, io), [1, 1, 1]))
    }
}

impl GpuOp for FocusMask {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&FOCUS_MASK]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let n = io.output.shape.len();
        let params = FocusMaskParams {
            n: n as u32,
            focus: self.focus,
            feather: self.feather,
            _pad: 0,
        };
        let constants = [sense(self.larger)];
        launch_1d(l, io.layer, &FOCUS_MASK, &constants, &binds(&params, io), n)
    }
}

impl GpuOp for Blend {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&BLEND]
    }

    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let s = io.output.shape;
        let params = BlendParams {
            total: s.len() as u32,
            c: s.c as u32,
            _pad0: 0,
            _pad1: 0,
        };
        launch_1d(l, io.layer, &BLEND, &[], &binds(&params, io), s.len())
    }
}

impl GpuOp for Occlude {
    fn kernels() -> Vec<&'static Kernel> {
        vec![&OCCLUDE]
    }

    /// The sprite composited behind nearer pixels, at its origin and depth.
    fn launch(&self, _: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
        let (s, sprite) = (io.output.shape, io.inputs[1].shape);
        let params = OccludeParams {
            h: s.h as u32,
            w: s.w as u32,
            sh: sprite.h as u32,
            sw: sprite.w as u32,
            x0: self.origin.0,
            y0: self.origin.1,
            depth: self.depth,
            total: s.len() as u32,
        };
        launch_1d(l, io.layer, &OCCLUDE, &[], &binds(&params, io), s.len())
    }
}

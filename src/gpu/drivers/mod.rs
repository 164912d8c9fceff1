//! The GPU side of each op ([`GpuOp`]): which kernels its driver may launch, and how it
//! launches the kernel its [`Plan`] names (weights in the kernel's layout, uniform, bindings,
//! workgroups). Drivers do not choose kernels (the plan does) and do not call each other:
//! each owns the launches of one kernel family.

mod conv;
mod depthwise;
mod image;
mod pool;
mod resample;

use super::launch::{Bind, Dispatch, Launcher, NodeIo, ParamsBytes};
use super::plan::Plan;
use super::shader::Kernel;
use crate::error::Result;
use crate::ops::{
    Binary, Blend, Blur1d, Conv2d, DepthToSpace, Depthwise, FocusMask, Occlude, Op, Pad, Pointwise,
    Pool, Range, Resample, Resize, TransposedConv,
};

/// An op's GPU side.
pub trait GpuOp {
    /// Every kernel its driver may launch (each is validated, mirror-checked and run
    /// against the CPU reference by the tests).
    fn kernels() -> Vec<&'static Kernel>
    where
        Self: Sized;

    /// The dispatch computing the node's output from its inputs on the kernel `plan` names
    /// (weights uploaded here). The plan must be one made for this op.
    fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch>;
}

/// Registers each op's GPU side, one line each: [`Op`]'s [`GpuOp`] delegates to it, and its
/// kernels join [`kernels`].
macro_rules! gpu_ops {
    ($($variant:ident),* $(,)?) => {
        impl GpuOp for Op {
            fn kernels() -> Vec<&'static Kernel> {
                let mut v: Vec<&'static Kernel> = Vec::new();
                for k in [$($variant::kernels()),*].into_iter().flatten() {
                    // The 1x1 conv shares the conv kernels.
                    if !v.iter().any(|have| std::ptr::eq(*have, k)) {
                        v.push(k);
                    }
                }
                v
            }

            fn launch(&self, plan: &Plan, l: &mut Launcher, io: NodeIo) -> Result<Dispatch> {
                match self {
                    $(Op::$variant(o) => o.launch(plan, l, io),)*
                }
            }
        }
    };
}

gpu_ops! {
    Conv2d,
    Pointwise,
    Depthwise,
    Resize,
    Resample,
    TransposedConv,
    Pool,
    Pad,
    DepthToSpace,
    Binary,
    Blur1d,
    Range,
    FocusMask,
    Blend,
    Occlude,
}

/// Every kernel the ops' drivers may launch.
pub fn kernels() -> Vec<&'static Kernel> {
    Op::kernels()
}

/// Launches `kernel` over `invocations` in workgroups of 64, folded into y past the
/// adapter's per-dimension limit (the shaders rebuild the index from `num_workgroups`).
fn launch_1d(
    l: &mut Launcher,
    layer: &str,
    kernel: &'static Kernel,
    constants: &[(&str, f64)],
    binds: &[Bind],
    invocations: usize,
) -> Result<Dispatch> {
    let workgroups = l.fold(layer, invocations.div_ceil(64))?;
    Ok(l.launch(layer, kernel, constants, binds, workgroups))
}

/// The binds of a weighted one-input kernel: params, input, weights, biases, output.
fn weighted_binds<'a>(
    params: &'a dyn ParamsBytes,
    io: NodeIo<'a>,
    weights: &'a [f32],
    bias: &'a [f32],
) -> [Bind<'a>; 5] {
    [
        Bind::Params(params),
        io.inputs[0].bind(),
        Bind::Data(weights),
        Bind::Data(bias),
        io.output.bind(),
    ]
}

//! Which kernel runs a resize and a transposed conv: vec4 loads on CPU adapters where the
//! channels are a multiple of 4, and for transposed convs whose kernel equals their stride
//! the subgroup-broadcast kernel (PyDNet v1's 2x2 upsamplers 24.1 -> 8.3 ms on vec4 loads,
//! then 8.3 -> 3.6-4.1 ms broadcast).

use super::{Layer, Policy};
use crate::gpu::kernels::transposed_conv;
use crate::gpu::shader::Kernel;
use crate::ops::TransposedConv;

/// True when a resize reads and writes vec4s: the kernels for CPU adapters are wanted and its
/// channels are a multiple of 4.
pub(super) fn resize_vec4(layer: &Layer, policy: &Policy) -> bool {
    policy.cpu_kernels && layer.inputs[0].c.is_multiple_of(4)
}

/// The kernel that runs a transposed conv.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransposedPlan {
    /// `transposed_conv.wgsl`: one output element per invocation.
    Scalar,
    /// `transposed_conv_vec4.wgsl`: one pixel and 4 output channels per invocation.
    Vec4,
    /// `transposed_conv_bcast.wgsl`: one input pixel, tap and 4 output channels per
    /// invocation, the weights broadcast by 8-lane subgroups.
    Broadcast,
}

impl TransposedPlan {
    /// The kernel the plan launches.
    pub fn kernel(&self) -> &'static Kernel {
        match self {
            TransposedPlan::Scalar => &transposed_conv::SCALAR,
            TransposedPlan::Vec4 => &transposed_conv::VEC4,
            TransposedPlan::Broadcast => &transposed_conv::BROADCAST,
        }
    }
}

/// The plan of `t`: broadcast where the kernel equals the stride, the input channels are a
/// multiple of 8 and the px convs broadcast (8-lane subgroups); else vec4 where the kernels
/// for CPU adapters are wanted and both channel counts are multiples of 4.
pub(super) fn transposed(t: &TransposedConv, policy: &Policy) -> TransposedPlan {
    let vec4 = policy.cpu_kernels && t.cin.is_multiple_of(4) && t.cout.is_multiple_of(4);
    let no_overlap = (t.kh, t.kw) == t.stride;
    if vec4 && no_overlap && t.cin.is_multiple_of(8) && policy.px_subgroups() {
        TransposedPlan::Broadcast
    } else if vec4 {
        TransposedPlan::Vec4
    } else {
        TransposedPlan::Scalar
    }
}

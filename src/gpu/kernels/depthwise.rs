//! `shaders/depthwise_conv.wgsl`, the generic depthwise conv (any adapter, any channel
//! count): up to 4 output pixels along x of one channel per invocation.

use crate::gpu::shader::{EPILOGUE, STORAGE, WEIGHTED_BINDINGS, hand_written};

crate::uniform_params! {
    /// The uniform of every depthwise kernel (generic and px).
    pub struct DepthwiseParams {
        in_h: u32,
        in_w: u32,
        c: u32,
        /// Invocations that compute (the rest of the last workgroup return).
        total: u32,
        out_h: u32,
        out_w: u32,
        pad_top: u32,
        pad_left: u32,
    }
}

hand_written! {
    /// `shaders/depthwise_conv.wgsl`.
    pub static GENERIC = "depthwise": [STORAGE, EPILOGUE] + "depthwise_conv.wgsl", WEIGHTED_BINDINGS, DepthwiseParams;
}

/// Most outputs per invocation (the shader's accumulator array).
pub const MAX_PIX: usize = 4;
/// Input values one kernel row may span (the shader's segment array).
pub const SEGMENT: usize = 16;

/// Outputs per invocation along x for a `kw`-wide kernel at `stride`: 4, or fewer where the
/// shared input segment would not fit the shader's 16 registers (wide kernels at large
/// strides).
pub fn pixels_per_invocation(kw: usize, stride: usize) -> usize {
    (1..=MAX_PIX)
        .rev()
        .find(|&n| (n - 1) * stride + kw <= SEGMENT)
        .unwrap_or(1)
}

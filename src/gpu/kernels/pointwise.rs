//! `shaders/pointwise_conv.wgsl`: a 1x1 conv as a shared-memory tiled matrix product
//! `[pixels, cin] x [cin, cout]`, for GPUs (barriers are cheap there, not on CPU adapters).

use crate::gpu::shader::{EPILOGUE, STORAGE, WEIGHTED_BINDINGS, hand_written};

crate::uniform_params! {
    /// The uniform of `shaders/pointwise_conv.wgsl`.
    pub struct PointwiseParams {
        m: u32,
        k: u32,
        n: u32,
        _pad: u32,
    }
}

/// Output tile of one workgroup (must match TM and TN in the shader).
pub const TILE: usize = 64;

hand_written! {
    /// `shaders/pointwise_conv.wgsl`.
    pub static TILED = "pointwise": [STORAGE, EPILOGUE] + "pointwise_conv.wgsl", WEIGHTED_BINDINGS, PointwiseParams;
}

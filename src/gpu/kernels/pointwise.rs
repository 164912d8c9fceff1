//! `shaders/pointwise_conv.wgsl`: a 1x1 conv as a shared-memory tiled matrix product
//! `[pixels, cin] x [cin, cout]`, for GPUs (barriers are cheap there, not on CPU adapters).

use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, Source, UniformParams, WEIGHTED_BINDINGS};
use crate::wgsl;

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

/// `shaders/pointwise_conv.wgsl`.
pub static TILED: Kernel = Kernel {
    name: "pointwise",
    parts: &[STORAGE, EPILOGUE],
    source: Source::File(wgsl!("pointwise_conv.wgsl")),
    bindings: WEIGHTED_BINDINGS,
    params: Some(PointwiseParams::LAYOUT),
    subgroups: false,
};

//! `shaders/transposed_conv.wgsl`, its vec4 twin and the subgroup-broadcast kernel for
//! kernels that equal their stride (PyDNet's 2x2 stride-2 upsamplers).

use crate::gpu::shader::{EPILOGUE, STORAGE, WEIGHTED_BINDINGS, hand_written};
use crate::wgsl;

crate::uniform_params! {
    /// The uniform of the three transposed conv kernels.
    pub struct TransposedConvParams {
        in_h: u32,
        in_w: u32,
        cin: u32,
        cout: u32,
        out_h: u32,
        out_w: u32,
        crop_top: u32,
        crop_left: u32,
        total: u32,
        _pad0: u32,
        _pad1: u32,
        _pad2: u32,
    }
}

/// The constants and the tap test the three kernels share.
const COMMON: (&str, &str) = wgsl!("transposed_conv_common.wgsl");

hand_written! {
    /// `shaders/transposed_conv.wgsl`: one output element per invocation.
    pub static SCALAR = "transposed_conv": [STORAGE, EPILOGUE, COMMON] + "transposed_conv.wgsl", WEIGHTED_BINDINGS, TransposedConvParams;
}

hand_written! {
    /// `shaders/transposed_conv_vec4.wgsl`: the same for channels in multiples of 4, vec4 loads
    /// (CPU adapters).
    pub static VEC4 = "transposed_conv_vec4": [STORAGE, EPILOGUE, COMMON] + "transposed_conv_vec4.wgsl", WEIGHTED_BINDINGS, TransposedConvParams;
}

hand_written! {
    /// `shaders/transposed_conv_bcast.wgsl`: kernels equal to their stride (no overlap), input
    /// channels in multiples of 8, outputs in multiples of 4, weights broadcast by 8-lane
    /// subgroups; one invocation per input pixel, tap and 4 output channels.
    pub static BROADCAST = "transposed_conv_bcast": [STORAGE, EPILOGUE, COMMON] + "transposed_conv_bcast.wgsl", WEIGHTED_BINDINGS, TransposedConvParams, subgroups;
}

/// Invocations the broadcast kernel runs for `cout` outputs of a `kh x kw` kernel over
/// `pixels` input pixels: `[output vec4][tap][input pixel]`, the pixels padded to whole
/// subgroups of 8.
pub fn broadcast_invocations(cout: usize, (kh, kw): (usize, usize), pixels: usize) -> usize {
    cout / 4 * kh * kw * pixels.next_multiple_of(8)
}

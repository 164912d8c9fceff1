//! `shaders/conv2d.wgsl`, the generic dense conv (any adapter): one output pixel and up to
//! 16 output channels per invocation, with its two weight-loading preludes; and the `Params`
//! and bindings every conv kernel shares (the px tiles and Winograd read them too).

use crate::gpu::shader::{
    Binding, CONV_SOURCE, EPILOGUE, Kernel, STORAGE, Source, UniformParams, hand_written,
};
use crate::wgsl;

crate::uniform_params! {
    /// The uniform of every conv kernel (`conv2d.wgsl`, the px tiles, Winograd).
    pub struct Conv2dParams {
        in_h: u32,
        in_w: u32,
        c0: u32,
        /// 0 where the conv reads one input.
        c1: u32,
        out_h: u32,
        out_w: u32,
        cout: u32,
        /// Output channels padded to the kernel's blocks, / 4.
        groups4: u32,
        pad_top: u32,
        pad_left: u32,
        /// Invocations per dispatch row along x (pixels fold into z past the workgroup limit).
        pix_per_row: u32,
        /// Where the second input starts, in vec4s from the first's binding, for kernels
        /// that read both through that one binding; 0 otherwise.
        in1_offset: u32,
    }
}

/// The conv kernels' bindings: params, both inputs, weights, biases, the output.
pub const CONV_BINDINGS: &[Binding] = Binding::reads(4);

hand_written! {
    /// `shaders/conv2d.wgsl` with per-invocation weight loads.
    pub static GENERIC = "conv2d": [STORAGE, EPILOGUE, CONV_SOURCE, wgsl!("conv2d_weights.wgsl")] + "conv2d.wgsl", CONV_BINDINGS, Conv2dParams;
}

hand_written! {
    /// `shaders/conv2d.wgsl` with subgroup-cooperative weight loads (needs subgroups).
    pub static GENERIC_SUBGROUP = "conv2d_subgroup": [STORAGE, EPILOGUE, CONV_SOURCE, wgsl!("conv2d_weights_subgroup.wgsl")] + "conv2d.wgsl", CONV_BINDINGS, Conv2dParams, subgroups;
}

/// A generated conv kernel (a px tile or Winograd block) of `name`, written by `body`: the
/// storage and epilogue parts, [`CONV_BINDINGS`] and [`Conv2dParams`].
pub(super) const fn generated(name: &'static str, body: fn() -> String, subgroups: bool) -> Kernel {
    Kernel {
        name,
        parts: &[STORAGE, EPILOGUE, CONV_SOURCE],
        source: Source::Generated(body),
        bindings: CONV_BINDINGS,
        params: Some(Conv2dParams::LAYOUT),
        subgroups,
    }
}

/// Invocations per workgroup of `conv2d.wgsl`.
pub const WORKGROUP: usize = 64;
/// Most vec4 accumulators per invocation (the shader's array size).
pub const MAX_COB: usize = 4;

/// True when the subgroup weight loads work with subgroups of `size`: a row of 16 floats
/// must fit in 4 loads, and subgroups must tile the workgroup.
pub fn subgroup_loads_support(size: u32) -> bool {
    (4..=64).contains(&size) && (WORKGROUP as u32).is_multiple_of(size)
}

/// Weights `[taps][cin][cout]` with cout padded by zeros to `cout4` (whole vec4 blocks).
pub fn padded_weights(weights: &[f32], cout: usize, cout4: usize) -> Vec<f32> {
    let rows = weights.len() / cout;
    let mut w = vec![0.0f32; rows * cout4];
    for (row, src) in w.chunks_exact_mut(cout4).zip(weights.chunks_exact(cout)) {
        row[..cout].copy_from_slice(src);
    }
    w
}

/// `bias` padded by zeros to `len`.
pub fn padded_bias(bias: &[f32], len: usize) -> Vec<f32> {
    let mut b = vec![0.0f32; len];
    b[..bias.len()].copy_from_slice(bias);
    b
}

//! Driver of `shaders/transposed_conv.wgsl`, its vec4 twin and the subgroup-broadcast kernel
//! for kernels that equal their stride.

use super::{Bind, Dispatch, KernelFactory, TensorRef};
use crate::error::Result;
use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, UniformParams, WEIGHTED_BINDINGS};
use crate::ops::TransposedConv;
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/transposed_conv_common.wgsl`.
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

/// The `Params` and constants the three kernels share.
const COMMON: (&str, &str) = wgsl!("transposed_conv_common.wgsl");

/// `shaders/transposed_conv.wgsl`.
pub static KERNEL: Kernel = Kernel {
    name: "transposed_conv",
    parts: &[STORAGE, EPILOGUE, COMMON, wgsl!("transposed_conv.wgsl")],
    bindings: WEIGHTED_BINDINGS,
    params: Some(TransposedConvParams::LAYOUT),
    subgroups: false,
};

/// `shaders/transposed_conv_vec4.wgsl`: the same for channels in multiples of 4, vec4 loads
/// (CPU adapters).
pub static KERNEL_VEC4: Kernel = Kernel {
    name: "transposed_conv_vec4",
    parts: &[
        STORAGE,
        EPILOGUE,
        COMMON,
        wgsl!("transposed_conv_vec4.wgsl"),
    ],
    bindings: WEIGHTED_BINDINGS,
    params: Some(TransposedConvParams::LAYOUT),
    subgroups: false,
};

/// `shaders/transposed_conv_bcast.wgsl`: kernels equal to their stride (no overlap), input
/// channels in multiples of 8, outputs in multiples of 4, weights broadcast by 8-lane
/// subgroups.
pub static KERNEL_BCAST: Kernel = Kernel {
    name: "transposed_conv_bcast",
    parts: &[
        STORAGE,
        EPILOGUE,
        COMMON,
        wgsl!("transposed_conv_bcast.wgsl"),
    ],
    bindings: WEIGHTED_BINDINGS,
    params: Some(TransposedConvParams::LAYOUT),
    subgroups: true,
};

/// Builds the dispatch of a transposed conv: one invocation per output element, or, where the
/// factory picks vec4 loads (CPU adapters, channels in multiples of 4), per pixel and 4 output
/// channels, or, where the kernel also equals the stride, the input channels are a multiple
/// of 8 and the subgroups 8 lanes, per input pixel, tap and 4 output channels with the
/// weights broadcast.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &TransposedConv,
    input: TensorRef,
    out: TensorRef,
) -> Result<Dispatch> {
    let (_, (top, left)) = p.geometry(input.shape.h, input.shape.w);
    let vec4 = f.transposed_conv_vec4(p.cin, p.cout);
    let no_overlap = p.kh == p.stride && p.kw == p.stride;
    let (kernel, total) = if vec4 && no_overlap && p.cin.is_multiple_of(8) && f.px_subgroups() {
        // [output vec4][tap][input pixel], the pixels padded to whole subgroups.
        let pixels = (input.shape.h * input.shape.w).next_multiple_of(8);
        (&KERNEL_BCAST, p.cout / 4 * p.kh * p.kw * pixels)
    } else if vec4 {
        (&KERNEL_VEC4, out.shape.len() / 4)
    } else {
        (&KERNEL, out.shape.len())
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
        ("STRIDE", p.stride as f64),
    ];
    constants.extend(p.act.constants());
    let binds = [
        Bind::Params(&params),
        input.bind(),
        Bind::Data(&p.weights),
        Bind::Data(&p.bias),
        out.bind(),
    ];
    let workgroups = f.fold(name, total.div_ceil(64))?;
    Ok(f.launch(name, kernel, &constants, &binds, workgroups))
}

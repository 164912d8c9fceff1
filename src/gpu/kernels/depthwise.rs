//! Driver of `shaders/depthwise_conv.wgsl`.

use super::{Bind, Dispatch, KernelFactory, TensorRef};
use crate::error::{Error, Result};
use crate::gpu::shader::{EPILOGUE, Kernel, STORAGE, UniformParams, WEIGHTED_BINDINGS};
use crate::ops::Depthwise;
use crate::wgsl;

crate::uniform_params! {
    /// Mirrors `Params` in `shaders/depthwise_conv.wgsl`.
    pub struct DepthwiseParams {
        in_h: u32,
        in_w: u32,
        c: u32,
        total: u32,
        out_h: u32,
        out_w: u32,
        pad_top: u32,
        pad_left: u32,
    }
}

/// `shaders/depthwise_conv.wgsl`.
pub static KERNEL: Kernel = Kernel {
    name: "depthwise",
    parts: &[STORAGE, EPILOGUE, wgsl!("depthwise_conv.wgsl")],
    bindings: WEIGHTED_BINDINGS,
    params: Some(DepthwiseParams::LAYOUT),
    subgroups: false,
};

/// Most outputs per invocation (the shader's accumulator array).
const MAX_PIX: usize = 4;
/// Input values one kernel row may span (the shader's segment array).
const SEGMENT: usize = 16;

/// Builds the dispatch of a depthwise conv: the px vec4 kernels where the factory picks it
/// (CPU adapters, channels in multiples of 4), else the generic one.
pub fn build(
    f: &mut KernelFactory,
    name: &str,
    p: &Depthwise,
    input: TensorRef,
    out: TensorRef,
) -> Result<Dispatch> {
    if p.kw > SEGMENT {
        return Err(Error::graph(
            name,
            format!("depthwise kernel width {} exceeds {SEGMENT}", p.kw),
        ));
    }
    let (kernel, pix, rows, lanes, mut constants) = match f.depthwise_px4(p, out.shape.w) {
        // Each invocation: pixels x rows of one group of 4 channels.
        Some((kernel, pixels, rows)) => (kernel, pixels, rows, p.c / 4, vec![]),
        None => {
            // Outputs per invocation along x: 4, or fewer where the shared input segment
            // would not fit the shader's 16 registers (wide kernels at large strides).
            let pix = (1..=MAX_PIX)
                .rev()
                .find(|&n| (n - 1) * p.stride + p.kw <= SEGMENT)
                .unwrap_or(1);
            let constants = vec![
                ("KH", p.kh as f64),
                ("KW", p.kw as f64),
                ("STRIDE", p.stride as f64),
                ("PIX", pix as f64),
            ];
            (&KERNEL, pix, 1, p.c, constants)
        }
    };
    let win = p.window(input.shape.h, input.shape.w);
    let total = out.shape.h.div_ceil(rows) * out.shape.w.div_ceil(pix) * lanes;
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

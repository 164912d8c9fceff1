//! 2-D pooling, max or average, as ONNX and PyTorch define it: a window of `kh x kw` taps
//! `dilation` apart, `stride` apart, over an input padded by `pads`; the output size rounded
//! down, or up (`ceil`) without a last window that starts in the end padding. Padding is never
//! a maximum; an average divides by the taps inside the input, or with `count_include_pad` by
//! those inside the padded input.

use super::reference;
use super::{Operation, expect_inputs};
use crate::tensor::{Shape, Tensor};

/// What a pooling window reduces to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoolKind {
    /// The largest tap inside the input.
    Max,
    /// The mean of the taps (see [`Pool::count_include_pad`]).
    Average,
}

/// A pooling layer (global average pooling is a window over the whole input).
#[derive(Clone, Debug, PartialEq)]
pub struct Pool {
    /// Max or average.
    pub kind: PoolKind,
    /// Window (height, width).
    pub kernel: (usize, usize),
    /// Step between windows (y, x).
    pub stride: (usize, usize),
    /// Step between taps of a window (y, x).
    pub dilation: (usize, usize),
    /// Padding `[top, left, bottom, right]`.
    pub pads: [usize; 4],
    /// Round the output size up (ONNX `ceil_mode`).
    pub ceil: bool,
    /// Average over the padded input's taps too (ONNX `count_include_pad`).
    pub count_include_pad: bool,
}

/// Output size along one axis: `(n + before + after - span) / stride + 1`, rounded down or
/// (`ceil`) up without a window that starts past the input and its front padding.
pub fn pool_axis(
    n: usize,
    (k, stride, dilation): (usize, usize, usize),
    (before, after): (usize, usize),
    ceil: bool,
) -> std::result::Result<usize, String> {
    let span = (k - 1) * dilation + 1;
    let padded = n + before + after;
    if k == 0 || stride == 0 || dilation == 0 || padded < span {
        return Err(format!(
            "pooling window of {k} (dilation {dilation}) does not fit {n} padded by {before}+{after}"
        ));
    }
    let room = padded - span;
    let mut out = if ceil {
        room.div_ceil(stride)
    } else {
        room / stride
    } + 1;
    if ceil && (out - 1) * stride >= n + before {
        out -= 1;
    }
    Ok(out)
}

impl Pool {
    /// Output (height, width) over an `h x w` input.
    pub fn output_size(&self, h: usize, w: usize) -> std::result::Result<(usize, usize), String> {
        let [top, left, bottom, right] = self.pads;
        let y = (self.kernel.0, self.stride.0, self.dilation.0);
        let x = (self.kernel.1, self.stride.1, self.dilation.1);
        Ok((
            pool_axis(h, y, (top, bottom), self.ceil)?,
            pool_axis(w, x, (left, right), self.ceil)?,
        ))
    }
}

impl Operation for Pool {
    fn label(&self) -> &'static str {
        match self.kind {
            PoolKind::Max => "maxpool",
            PoolKind::Average => "avgpool",
        }
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, self.label())?;
        let s = inputs[0];
        let (h, w) = self.output_size(s.h, s.w)?;
        Ok(Shape { h, w, c: s.c })
    }

    fn run_cpu(&self, inputs: &[&Tensor], out: Shape) -> Tensor {
        reference::pool(inputs[0], self, out)
    }
}

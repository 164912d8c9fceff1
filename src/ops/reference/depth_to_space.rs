//! Depth to space: each output element a copy of the input element
//! [`DepthToSpace::source_channel`] names.

use crate::ops::DepthToSpace;
use crate::tensor::{Shape, Tensor};

/// `p` of `x`, into an output of shape `out`.
pub fn depth_to_space(x: &Tensor, p: &DepthToSpace, out: Shape) -> Tensor {
    let b = p.block;
    let mut data = vec![0.0; out.len()];
    for y in 0..out.h {
        for xx in 0..out.w {
            for c in 0..out.c {
                let ch = p.source_channel(c, (y % b, xx % b), out.c);
                data[(y * out.w + xx) * out.c + c] = x.at(y / b, xx / b, ch);
            }
        }
    }
    Tensor::new(out.h, out.w, out.c, data)
}

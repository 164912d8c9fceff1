//! Elementwise arithmetic, a one-pixel input read at its channel for every pixel.

use crate::ops::Binary;
use crate::tensor::{Shape, Tensor};

/// `a op b` into an output of shape `out`.
pub fn binary(a: &Tensor, b: &Tensor, p: &Binary, out: Shape) -> Tensor {
    let at = |t: &Tensor, i: usize| {
        if t.data.len() == out.c {
            t.data[i % out.c]
        } else {
            t.data[i]
        }
    };
    let data = (0..out.len())
        .map(|i| p.kind.apply(at(a, i), at(b, i)))
        .collect();
    Tensor::new(out.h, out.w, out.c, data)
}

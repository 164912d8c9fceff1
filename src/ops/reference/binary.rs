//! Elementwise arithmetic, each input read once along the axes it is broadcast over.

use crate::ops::Binary;
use crate::ops::broadcast_strides;
use crate::tensor::{Shape, Tensor};

/// `a op b` into an output of shape `out`.
pub fn binary(a: &Tensor, b: &Tensor, p: &Binary, out: Shape) -> Tensor {
    let shape = |t: &Tensor| Shape {
        h: t.h,
        w: t.w,
        c: t.c,
    };
    let (sa, sb) = (broadcast_strides(shape(a)), broadcast_strides(shape(b)));
    let at = |s: [usize; 3], y: usize, x: usize, c: usize| y * s[0] + x * s[1] + c * s[2];
    let mut data = Vec::with_capacity(out.len());
    for y in 0..out.h {
        for x in 0..out.w {
            for c in 0..out.c {
                let (u, v) = (a.data[at(sa, y, x, c)], b.data[at(sb, y, x, c)]);
                data.push(p.kind.apply(u, v));
            }
        }
    }
    Tensor::new(out.h, out.w, out.c, data)
}

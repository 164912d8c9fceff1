//! Pooling: each output the max or mean of its window's taps (see `ops::pool`).

use crate::ops::{Pool, PoolKind};
use crate::tensor::{Shape, Tensor};

/// `p` over `x` into an output of shape `out`.
pub fn pool(x: &Tensor, p: &Pool, out: Shape) -> Tensor {
    let [top, left, bottom, right] = p.pads;
    let (kh, kw) = p.kernel;
    let mut data = vec![0.0f32; out.len()];
    for oy in 0..out.h {
        for ox in 0..out.w {
            for c in 0..x.c {
                let (mut best, mut sum, mut inside, mut padded) = (f32::NEG_INFINITY, 0.0f32, 0, 0);
                for ky in 0..kh {
                    let iy = (oy * p.stride.0 + ky * p.dilation.0) as i64 - top as i64;
                    for kx in 0..kw {
                        let ix = (ox * p.stride.1 + kx * p.dilation.1) as i64 - left as i64;
                        // Taps in the padding count for count_include_pad; past it, not.
                        if iy < x.h as i64 + bottom as i64 && ix < x.w as i64 + right as i64 {
                            padded += 1;
                        }
                        if iy < 0 || ix < 0 || iy >= x.h as i64 || ix >= x.w as i64 {
                            continue;
                        }
                        let v = x.data[(iy as usize * x.w + ix as usize) * x.c + c];
                        best = best.max(v);
                        sum += v;
                        inside += 1;
                    }
                }
                data[(oy * out.w + ox) * out.c + c] = match p.kind {
                    PoolKind::Max => best,
                    PoolKind::Average => {
                        let n = if p.count_include_pad { padded } else { inside };
                        sum / n.max(1) as f32
                    }
                };
            }
        }
    }
    Tensor::new(out.h, out.w, out.c, data)
}

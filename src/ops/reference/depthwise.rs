use crate::ops::Depthwise;
use crate::tensor::{Shape, Tensor};

/// Depthwise convolution: channel `c` of the output sees only channel `c` of the input.
pub fn depthwise(input: &Tensor, p: &Depthwise, out: Shape) -> Tensor {
    assert_eq!(input.c, p.c, "depthwise channels");
    let (out_h, out_w) = (out.h, out.w);
    let win = p.window(input.h, input.w);
    let c = p.c;
    let mut out = Tensor::zeros(out_h, out_w, c);
    let mut acc = vec![0.0f32; c];
    for oy in 0..out_h {
        for ox in 0..out_w {
            acc.copy_from_slice(&p.bias);
            for ky in 0..p.kh {
                let iy = (oy * p.stride + ky) as isize - win.pad_top as isize;
                if iy < 0 || iy >= input.h as isize {
                    continue;
                }
                for kx in 0..p.kw {
                    let ix = (ox * p.stride + kx) as isize - win.pad_left as isize;
                    if ix < 0 || ix >= input.w as isize {
                        continue;
                    }
                    let px = &input.data[(iy as usize * input.w + ix as usize) * c..][..c];
                    let w = &p.weights[(ky * p.kw + kx) * c..][..c];
                    for ((a, &v), &wv) in acc.iter_mut().zip(px).zip(w) {
                        *a += v * wv;
                    }
                }
            }
            let o = &mut out.data[(oy * out_w + ox) * c..][..c];
            for (dst, &a) in o.iter_mut().zip(&acc) {
                *dst = p.act.apply(a);
            }
        }
    }
    out
}

use crate::ops::Conv2d;
use crate::tensor::{Shape, Tensor};

/// Dense convolution of the channel concatenation of `inputs` (one or two tensors of the same
/// height and width; the first supplies the first channels) to a map of shape `out`.
pub fn conv2d(inputs: &[&Tensor], p: &Conv2d, out: Shape) -> Tensor {
    let (in_h, in_w) = (inputs[0].h, inputs[0].w);
    let (out_h, out_w) = (out.h, out.w);
    let win = p.window(in_h, in_w);
    let cin: usize = inputs.iter().map(|t| t.c).sum();
    assert_eq!(cin, p.cin, "conv2d input channels");
    let mut out = Tensor::zeros(out_h, out_w, p.cout);
    let mut acc = vec![0.0f32; p.cout];
    for oy in 0..out_h {
        for ox in 0..out_w {
            acc.copy_from_slice(&p.bias);
            for ky in 0..p.kh {
                let iy = (oy * p.stride + ky) as isize - win.pad_top as isize;
                let Some(iy) = source(iy, in_h, p.reflect) else {
                    continue;
                };
                for kx in 0..p.kw {
                    let ix = (ox * p.stride + kx) as isize - win.pad_left as isize;
                    let Some(ix) = source(ix, in_w, p.reflect) else {
                        continue;
                    };
                    let mut ci = 0;
                    for t in inputs {
                        let px = &t.data[(iy * in_w + ix) * t.c..][..t.c];
                        for &v in px {
                            let w =
                                &p.weights[((ky * p.kw + kx) * p.cin + ci) * p.cout..][..p.cout];
                            for (a, &wv) in acc.iter_mut().zip(w) {
                                *a += v * wv;
                            }
                            ci += 1;
                        }
                    }
                }
            }
            let o = &mut out.data[(oy * out_w + ox) * p.cout..][..p.cout];
            for (dst, &a) in o.iter_mut().zip(&acc) {
                *dst = p.act.apply(a);
            }
        }
    }
    out
}

/// The input row or column tap `i` reads along a side of `n`: itself inside, its mirror
/// (`-i`, `2(n-1) - i`) in reflect padding, none (a zero) in zero padding.
fn source(i: isize, n: usize, reflect: bool) -> Option<usize> {
    let last = n as isize - 1;
    match i {
        0.. if i <= last => Some(i as usize),
        _ if reflect => Some((last - (last - i.abs()).abs()) as usize),
        _ => None,
    }
}

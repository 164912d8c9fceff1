use crate::ops::TransposedConv;
use crate::tensor::{Shape, Tensor};

/// Transposed convolution, gathered per output pixel: output `(oy, ox)` sums `x[iy, ix] *
/// w[ky, kx]` over the taps with `iy * stride + ky - top = oy` (and the same along x).
pub fn transposed_conv(input: &Tensor, p: &TransposedConv, out: Shape) -> Tensor {
    assert_eq!(input.c, p.cin, "transposed conv input channels");
    let (_, (top, left)) = p.geometry(input.h, input.w);
    let mut dst = Tensor::zeros(out.h, out.w, p.cout);
    let mut acc = vec![0.0f32; p.cout];
    // The input index of output index o through tap k, if that tap reaches it.
    let source = |o: usize, k: usize, crop: usize, len: usize, stride: usize| {
        let t = (o + crop).checked_sub(k)?;
        (t % stride == 0 && t / stride < len).then_some(t / stride)
    };
    for oy in 0..out.h {
        for ox in 0..out.w {
            acc.copy_from_slice(&p.bias);
            for ky in 0..p.kh {
                let Some(iy) = source(oy, ky, top, input.h, p.stride.0) else {
                    continue;
                };
                for kx in 0..p.kw {
                    let Some(ix) = source(ox, kx, left, input.w, p.stride.1) else {
                        continue;
                    };
                    let px = &input.data[(iy * input.w + ix) * p.cin..][..p.cin];
                    for (ci, &v) in px.iter().enumerate() {
                        let w = &p.weights[((ky * p.kw + kx) * p.cin + ci) * p.cout..][..p.cout];
                        for (a, &wv) in acc.iter_mut().zip(w) {
                            *a += v * wv;
                        }
                    }
                }
            }
            let o = &mut dst.data[(oy * out.w + ox) * p.cout..][..p.cout];
            for (d, &a) in o.iter_mut().zip(&acc) {
                *d = p.act.apply(a);
            }
        }
    }
    dst
}

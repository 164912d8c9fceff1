use crate::ops::Pointwise;
use crate::tensor::Tensor;

/// 1x1 convolution: every pixel's channel vector times the `[cin][cout]` weight matrix.
pub fn pointwise(input: &Tensor, p: &Pointwise) -> Tensor {
    assert_eq!(input.c, p.cin, "pointwise input channels");
    let mut out = Tensor::zeros(input.h, input.w, p.cout);
    let mut acc = vec![0.0f32; p.cout];
    for (px, o) in input
        .data
        .chunks_exact(p.cin)
        .zip(out.data.chunks_exact_mut(p.cout))
    {
        acc.copy_from_slice(&p.bias);
        for (ci, &v) in px.iter().enumerate() {
            let w = &p.weights[ci * p.cout..][..p.cout];
            for (a, &wv) in acc.iter_mut().zip(w) {
                *a += v * wv;
            }
        }
        for (dst, &a) in o.iter_mut().zip(&acc) {
            *dst = p.act.apply(a);
        }
    }
    out
}

use crate::ops::{Resample, Resize, resize_source};
use crate::tensor::Tensor;

/// Resizes `input` (separably, rows then columns, as TF and PyTorch do) and adds `skip`
/// element-wise when given.
pub fn resize(input: &Tensor, p: &Resize, skip: Option<&Tensor>) -> Tensor {
    let c = input.c;
    let mut out = Tensor::zeros(p.out.h, p.out.w, c);
    if let Some(s) = skip {
        assert_eq!(s.shape(), out.shape(), "skip shape");
    }
    let cols: Vec<_> = (0..p.out.w)
        .map(|x| resize_source(p.mode, x, input.w, p.out.w))
        .collect();
    for y in 0..p.out.h {
        let (y0, y1, ty) = resize_source(p.mode, y, input.h, p.out.h);
        for (x, &(x0, x1, tx)) in cols.iter().enumerate() {
            for ch in 0..c {
                let top = (1.0 - tx) * input.at(y0, x0, ch) + tx * input.at(y0, x1, ch);
                let bottom = (1.0 - tx) * input.at(y1, x0, ch) + tx * input.at(y1, x1, ch);
                let mut v = (1.0 - ty) * top + ty * bottom;
                let i = (y * p.out.w + x) * c + ch;
                if let Some(s) = skip {
                    v += s.data[i];
                }
                out.data[i] = v;
            }
        }
    }
    out
}

/// Blends `input` by `p`'s tap tables, in the kernel's order (columns, then rows, in f32).
pub fn resample(input: &Tensor, p: &Resample) -> Tensor {
    let c = input.c;
    let out = p.out();
    let mut data = vec![0.0; out.h * out.w * c];
    for (y, r) in p.rows.iter().enumerate() {
        for (x, q) in p.cols.iter().enumerate() {
            for ch in 0..c {
                let at = |i: u32, j: u32| input.at(i as usize, j as usize, ch);
                let top = (1.0 - q.t) * at(r.i0, q.i0) + q.t * at(r.i0, q.i1);
                let bottom = (1.0 - q.t) * at(r.i1, q.i0) + q.t * at(r.i1, q.i1);
                data[(y * out.w + x) * c + ch] = (1.0 - r.t) * top + r.t * bottom;
            }
        }
    }
    Tensor::new(out.h, out.w, c, data)
}

//! Padding: each output pixel a copy of the input pixel [`Pad::source`] names, or the constant.

use crate::ops::{Pad, PadMode};
use crate::tensor::{Shape, Tensor};

/// `p` around the channel concat of `inputs` (one or two tensors, the first supplying the
/// first channels), into an output of shape `out`.
pub fn pad(inputs: &[&Tensor], p: &Pad, out: Shape) -> Tensor {
    let (h, w) = (inputs[0].h, inputs[0].w);
    let c = out.c;
    let mut data = Vec::with_capacity(h * w * c);
    for px in 0..h * w {
        for t in inputs {
            data.extend_from_slice(&t.data[px * t.c..][..t.c]);
        }
    }
    let x = &Tensor::new(h, w, c, data);
    let fill = match p.mode {
        PadMode::Constant(v) => v,
        _ => 0.0,
    };
    let mut data = vec![fill; out.len()];
    for oy in 0..out.h {
        let Some(iy) = p.source(oy, x.h, p.pads[0]) else {
            continue;
        };
        for ox in 0..out.w {
            let Some(ix) = p.source(ox, x.w, p.pads[1]) else {
                continue;
            };
            let (o, i) = ((oy * out.w + ox) * x.c, (iy * x.w + ix) * x.c);
            data[o..o + x.c].copy_from_slice(&x.data[i..i + x.c]);
        }
    }
    Tensor::new(out.h, out.w, out.c, data)
}

use crate::ops::{Axis, Blur1d, FocusMask, Occlude, Range, near_high, reflect101};
use crate::tensor::Tensor;

/// One separable blur pass, borders reflected (BORDER_REFLECT_101).
pub fn blur1d(input: &Tensor, p: &Blur1d) -> Tensor {
    let (h, w, c) = (input.h, input.w, input.c);
    let r = (p.weights.len() / 2) as i64;
    let mut out = Tensor::zeros(h, w, c);
    for y in 0..h {
        for x in 0..w {
            for ch in 0..c {
                let mut acc = 0.0f32;
                for (k, &wk) in p.weights.iter().enumerate() {
                    let d = k as i64 - r;
                    let v = match p.axis {
                        Axis::X => input.at(y, reflect101(x as i64 + d, w), ch),
                        Axis::Y => input.at(reflect101(y as i64 + d, h), x, ch),
                    };
                    acc += wk * v;
                }
                out.data[(y * w + x) * c + ch] = acc;
            }
        }
    }
    out
}

/// The robust range of the near-high values of a 1-channel map, as `shaders/range.wgsl`
/// computes it: the lower edge of the histogram bin (1024 between min and max) holding the
/// value of rank ceil(n / 100), and the upper edge of the bin holding rank ceil(99 n / 100);
/// non-finite values ignored.
pub fn range(input: &Tensor, p: &Range) -> Tensor {
    const BINS: usize = 1024;
    let values: Vec<f32> = input
        .data
        .iter()
        .map(|&v| near_high(v, p.larger))
        .filter(|v| v.is_finite())
        .collect();
    if values.is_empty() {
        return Tensor::new(1, 1, 2, vec![0.0, 0.0]);
    }
    let (mn, mx) = values
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let span = mx - mn;
    let mut hist = vec![0usize; BINS];
    for &v in &values {
        let b = if span > 0.0 {
            (((v - mn) / span * BINS as f32) as usize).min(BINS - 1)
        } else {
            0
        };
        hist[b] += 1;
    }
    let n = values.len();
    let (r_lo, r_hi) = (n.div_ceil(100).max(1), (99 * n).div_ceil(100).max(1));
    let (mut seen, mut b_lo, mut b_hi) = (0, None, BINS - 1);
    for (b, &count) in hist.iter().enumerate() {
        seen += count;
        if b_lo.is_none() && seen >= r_lo {
            b_lo = Some(b);
        }
        if seen >= r_hi {
            b_hi = b;
            break;
        }
    }
    let edge = |b: usize| mn + b as f32 / BINS as f32 * span;
    Tensor::new(1, 1, 2, vec![edge(b_lo.unwrap_or(0)), edge(b_hi + 1)])
}

/// The blur weight of every pixel (see [`FocusMask`]).
pub fn focus_mask(map: &Tensor, range: &Tensor, p: &FocusMask) -> Tensor {
    let (lo, hi) = (range.data[0], range.data[1]);
    let span = hi - lo;
    let data = map
        .data
        .iter()
        .map(|&d| {
            let v = near_high(d, p.larger);
            let t = if span > 0.0 {
                ((v - lo) / span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            p.weight(t)
        })
        .collect();
    Tensor::new(map.h, map.w, 1, data)
}

/// `a * (1 - w) + b * w`, `w` one weight per pixel.
pub fn blend(a: &Tensor, b: &Tensor, w: &Tensor) -> Tensor {
    let c = a.c;
    let data = a
        .data
        .iter()
        .zip(&b.data)
        .enumerate()
        .map(|(i, (&x, &y))| {
            let t = w.data[i / c];
            x * (1.0 - t) + y * t
        })
        .collect();
    Tensor::new(a.h, a.w, c, data)
}

/// The photo with the sprite composited where the scene is not nearer than it.
pub fn occlude(photo: &Tensor, sprite: &Tensor, scene: &Tensor, p: &Occlude) -> Tensor {
    let mut out = photo.clone();
    for y in 0..photo.h {
        for x in 0..photo.w {
            let (sx, sy) = (x as i64 - p.origin.0 as i64, y as i64 - p.origin.1 as i64);
            if sx < 0 || sy < 0 || sx >= sprite.w as i64 || sy >= sprite.h as i64 {
                continue;
            }
            let (sx, sy) = (sx as usize, sy as usize);
            // Hidden where the scene is nearer; a NaN depth hides nothing (as the shader).
            let hidden = scene.at(y, x, 0) < p.depth;
            let a = if hidden { 0.0 } else { sprite.at(sy, sx, 3) };
            for c in 0..3 {
                let i = (y * photo.w + x) * 3 + c;
                out.data[i] = photo.data[i] * (1.0 - a) + sprite.at(sy, sx, c) * a;
            }
        }
    }
    out
}

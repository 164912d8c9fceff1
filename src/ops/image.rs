//! Image ops of the depth applications (depth of field): a separable blur pass, the range of
//! a depth map, the focus mask drawn from it, and a per-pixel blend. Unlike the network ops
//! they run at the photo's full resolution.

use super::reference;
use super::{Operation, expect_inputs};
use crate::sense::Larger;
use crate::tensor::{Shape, Tensor};

/// The axis a [`Blur1d`] pass runs along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// Along x (rows).
    X,
    /// Along y (columns).
    Y,
}

/// One pass of a separable blur: `out[i] = sum_k w[k] * in[reflect(i + k - r)]` along `axis`,
/// `r = (len - 1) / 2`, borders reflected without repeating the edge (OpenCV's default,
/// BORDER_REFLECT_101: `dcb|abcd|cba`).
#[derive(Clone, Debug, PartialEq)]
pub struct Blur1d {
    /// Axis.
    pub axis: Axis,
    /// Odd-length kernel.
    pub weights: Vec<f32>,
}

/// OpenCV's `getGaussianKernel(k, sigma)`: `exp(-(i - (k-1)/2)^2 / (2 sigma^2))`, normalised
/// to sum 1, computed in f64; `sigma <= 0` takes OpenCV's `0.3 * ((k - 1) * 0.5 - 1) + 0.8`.
pub fn gaussian_kernel(k: usize, sigma: f64) -> Vec<f32> {
    let sigma = if sigma > 0.0 {
        sigma
    } else {
        0.3 * ((k as f64 - 1.0) * 0.5 - 1.0) + 0.8
    };
    let c = (k as f64 - 1.0) / 2.0;
    let w: Vec<f64> = (0..k)
        .map(|i| (-(i as f64 - c).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|v| (v / sum) as f32).collect()
}

/// The index `i` reflects to in `0..n`, BORDER_REFLECT_101 (repeated for kernels wider than
/// the image, as OpenCV does).
pub fn reflect101(mut i: i64, n: usize) -> usize {
    let n = n as i64;
    if n == 1 {
        return 0;
    }
    loop {
        if i < 0 {
            i = -i;
        } else if i >= n {
            i = 2 * n - 2 - i;
        } else {
            return i as usize;
        }
    }
}

impl Operation for Blur1d {
    fn label(&self) -> &'static str {
        match self.axis {
            Axis::X => "blur_x",
            Axis::Y => "blur_y",
        }
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, self.label())?;
        if self.weights.len().is_multiple_of(2) {
            return Err(format!("blur kernel of even length {}", self.weights.len()));
        }
        Ok(inputs[0])
    }

    fn macs(&self, out: Shape) -> u64 {
        (out.len() * self.weights.len()) as u64
    }

    fn param_count(&self) -> usize {
        self.weights.len()
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::blur1d(inputs[0], self)
    }
}

/// The value a depth map shows near as high: the map itself where larger = nearer, else its
/// inverse (`1 / max(d, 1e-6)`).
#[inline]
pub fn near_high(v: f32, larger: Larger) -> f32 {
    match larger {
        Larger::Nearer => v,
        Larger::Farther => 1.0 / v.max(1e-6),
        Larger::NegatedNearer => -v,
    }
}

/// The robust range `[lo, hi]` of a 1-channel map's [`near_high`] values, its 1st and 99th
/// percentiles read off a 1024-bin histogram (non-finite values ignored), so that a few
/// extreme pixels do not decide the normalisation: a `1 x 1 x 2` tensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// What larger values of the map mean.
    pub larger: Larger,
}

impl Operation for Range {
    fn label(&self) -> &'static str {
        "range"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 1, "range")?;
        if inputs[0].c != 1 || inputs[0].is_empty() {
            return Err(format!("range of a {} map; expected 1 channel", inputs[0]));
        }
        Ok(Shape { h: 1, w: 1, c: 2 })
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::range(inputs[0], self)
    }
}

/// The depth-of-field mask of a 1-channel depth map and its [`Range`]: with `v` the map's
/// [`near_high`] value normalised over the range and clamped to [0, 1] (1 = nearest; a flat
/// map is all nearest), the weight of the
/// blurred photo is `clamp((focus - v) / feather, 0, 1)`, a hard `v < focus` when `feather`
/// is 0: pixels nearer than `focus` stay sharp, farther ones are blurred. `focus >= 1`
/// blurs everything, `focus <= 0` nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FocusMask {
    /// What larger values of the map mean.
    pub larger: Larger,
    /// Normalised inverse depth of the focus plane.
    pub focus: f32,
    /// Width of the sharp-to-blurred transition in normalised inverse depth.
    pub feather: f32,
}

impl FocusMask {
    /// The blur weight of a normalised near-high value `v`.
    #[inline]
    pub fn weight(&self, v: f32) -> f32 {
        if self.focus >= 1.0 {
            1.0
        } else if self.feather > 0.0 {
            ((self.focus - v) / self.feather).clamp(0.0, 1.0)
        } else {
            (v < self.focus) as u8 as f32
        }
    }
}

impl Operation for FocusMask {
    fn label(&self) -> &'static str {
        "focus_mask"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 2, "focus_mask")?;
        if inputs[0].c != 1 || inputs[1] != (Shape { h: 1, w: 1, c: 2 }) {
            return Err(format!(
                "focus mask of {} with range {}; expected 1 channel and 1x1x2",
                inputs[0], inputs[1]
            ));
        }
        Ok(inputs[0])
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::focus_mask(inputs[0], inputs[1], self)
    }
}

/// `out = a * (1 - w) + b * w` per pixel, `a` and `b` of the same shape, `w` 1-channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blend;

impl Operation for Blend {
    fn label(&self) -> &'static str {
        "blend"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 3, "blend")?;
        let (a, b, w) = (inputs[0], inputs[1], inputs[2]);
        if a != b || w != a.size().with_channels(1) {
            return Err(format!("blend of {a} and {b} by {w}"));
        }
        Ok(a)
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::blend(inputs[0], inputs[1], inputs[2])
    }
}

/// Augmented-reality occlusion: an RGBA sprite composited over an RGB photo with its top-left
/// corner at `origin` (photo pixels, possibly outside), hidden wherever the scene (a
/// 1-channel metric depth map at the photo's size) is nearer than the sprite's `depth`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occlude {
    /// (x, y) of the sprite's top-left pixel in the photo.
    pub origin: (i32, i32),
    /// The sprite's depth in metres.
    pub depth: f32,
}

impl Operation for Occlude {
    fn label(&self) -> &'static str {
        "occlude"
    }

    fn output_shape(&self, inputs: &[Shape]) -> std::result::Result<Shape, String> {
        expect_inputs(inputs, 3, "occlude")?;
        let (photo, sprite, scene) = (inputs[0], inputs[1], inputs[2]);
        if photo.c != 3 || sprite.c != 4 || scene != photo.size().with_channels(1) {
            return Err(format!(
                "occlusion of a {sprite} sprite over a {photo} photo with a {scene} depth map; expected RGBA, RGB and 1 channel at the photo's size"
            ));
        }
        Ok(photo)
    }

    fn run_cpu(&self, inputs: &[&Tensor], _out: Shape) -> Tensor {
        reference::occlude(inputs[0], inputs[1], inputs[2], self)
    }
}

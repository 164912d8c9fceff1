//! Metric scale from sparse points, as AR frameworks anchor a relative depth map: a robust
//! (RANSAC) fit of the network's output to a few points of known depth in metres, then the
//! whole map in metres. One point is enough for a scale-only fit, as the seed paper says.
//!
//! For an inverse-depth network (larger = nearer) the fit is `1/depth = s * pred + t`
//! (scale-shift) or `depth = s / pred` (scale only); for a depth network
//! `depth = s * pred (+ t)`. Minimal samples are 1 point (scale) or 2 (scale-shift); a point
//! is an inlier when the fitted depth is within `inlier` of its depth, relatively; the best
//! sample's inliers are refit by least squares (in `1/depth` or depth, as the model is
//! linear there).

use std::path::Path;

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::sense::Larger;
use crate::tensor::{Size, Tensor};

/// A point of known depth, in the photo's pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Column, in pixels (pixel centres at whole numbers, 0 = the first).
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Depth in metres.
    pub depth: f32,
    /// Line of the points file it came from (1-based), for messages.
    pub line: usize,
}

/// Reads `x,y,depth_m` rows (a header line allowed; blank lines and `#` comments skipped).
pub fn read_points(path: &Path) -> Result<Vec<Point>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot be read: {e}")))?;
    parse_points(&text, path)
}

/// [`read_points`] of text already in memory; `path` names it in errors.
pub fn parse_points(text: &str, path: &Path) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let nums: Option<Vec<f32>> = fields.iter().map(|f| f.parse().ok()).collect();
        match (nums, fields.len()) {
            (Some(v), 3) => {
                let p = Point {
                    x: v[0],
                    y: v[1],
                    depth: v[2],
                    line: i + 1,
                };
                if !(p.depth.is_finite() && p.depth > 0.0) {
                    return Err(Error::input(
                        path,
                        format!(
                            "line {}: depth {} is not a positive number of metres",
                            i + 1,
                            fields[2]
                        ),
                    ));
                }
                if !(p.x.is_finite() && p.y.is_finite()) {
                    return Err(Error::input(
                        path,
                        format!("line {}: the coordinates are not numbers", i + 1),
                    ));
                }
                points.push(p);
            }
            // A header: a first line of words.
            (None, _) if points.is_empty() && i == first_content_line(text) => {}
            _ => {
                return Err(Error::input(
                    path,
                    format!(
                        "line {}: expected x,y,depth_m (three numbers), found '{}'",
                        i + 1,
                        line.chars().take(60).collect::<String>()
                    ),
                ));
            }
        }
    }
    if points.is_empty() {
        return Err(Error::input(
            path,
            "holds no points (expected x,y,depth_m rows)",
        ));
    }
    Ok(points)
}

fn first_content_line(text: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim();
            !l.is_empty() && !l.starts_with('#')
        })
        .unwrap_or(0)
}

crate::named_enum! {
    /// Which model is fitted.
    pub enum FitKind {
        /// One parameter: `depth = s / pred` (inverse-depth networks) or `depth = s * pred`.
        Scale = "scale",
        /// Two: `1/depth = s * pred + t` or `depth = s * pred + t`.
        ScaleShift = "scale-shift",
    }
}

/// How to fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// The model.
    pub kind: FitKind,
    /// Inlier threshold, relative to each point's depth.
    pub inlier: f32,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            kind: FitKind::ScaleShift,
            inlier: 0.1,
        }
    }
}

/// A fitted scale (and shift).
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The model.
    pub kind: FitKind,
    /// What larger predictions meant.
    pub larger: Larger,
    /// `s` of the model.
    pub scale: f64,
    /// `t` of the model (0 for scale only).
    pub shift: f64,
    /// Per point: an inlier?
    pub inliers: Vec<bool>,
    /// RMS relative depth error over the inliers.
    pub residual: f64,
}

impl Fit {
    /// The model in words, e.g. `1/depth = s * pred + t`.
    pub fn formula(&self) -> &'static str {
        match (self.larger, self.kind) {
            (Larger::NegatedNearer, FitKind::Scale) => "depth = s / (-pred)",
            (Larger::NegatedNearer, FitKind::ScaleShift) => "1/depth = s * (-pred) + t",
            (Larger::Nearer, FitKind::Scale) => "depth = s / pred",
            (Larger::Nearer, FitKind::ScaleShift) => "1/depth = s * pred + t",
            (Larger::Farther, FitKind::Scale) => "depth = s * pred",
            (Larger::Farther, FitKind::ScaleShift) => "depth = s * pred + t",
        }
    }

    /// The metric depth of a prediction value (NaN where the model gives none).
    pub fn depth(&self, pred: f32) -> f32 {
        let (larger, sign) = self.larger.canonical();
        let p = (sign * pred) as f64;
        let d = match (larger, self.kind) {
            (Larger::Nearer, FitKind::Scale) => self.scale / p,
            (Larger::Nearer, FitKind::ScaleShift) => 1.0 / (self.scale * p + self.shift),
            (Larger::Farther | Larger::NegatedNearer, _) => self.scale * p + self.shift,
        };
        if d.is_finite() && d > 0.0 {
            d as f32
        } else {
            f32::NAN
        }
    }

    /// The whole prediction in metres.
    pub fn apply(&self, pred: &Tensor) -> Tensor {
        let data = pred.data.iter().map(|&v| self.depth(v)).collect();
        Tensor::new(pred.h, pred.w, pred.c, data)
    }
}

/// The prediction at a photo pixel: `pred` (any resolution, 1 channel) sampled bilinearly
/// with half-pixel centres at the point's position in a photo of `photo` size.
pub fn sample(pred: &Tensor, photo: Size, x: f32, y: f32) -> f32 {
    // The photo's pixel centres in the prediction's grid, as a half-pixel resize maps them.
    let axis = |d: f32, out: usize, size: usize| {
        let s = ((d + 0.5) * size as f32 / out as f32 - 0.5).clamp(0.0, (size - 1) as f32);
        let i0 = s.floor() as usize;
        (i0, (i0 + 1).min(size - 1), s - i0 as f32)
    };
    let (y0, y1, ty) = axis(y, photo.h, pred.h);
    let (x0, x1, tx) = axis(x, photo.w, pred.w);
    let top = (1.0 - tx) * pred.at(y0, x0, 0) + tx * pred.at(y0, x1, 0);
    let bottom = (1.0 - tx) * pred.at(y1, x0, 0) + tx * pred.at(y1, x1, 0);
    (1.0 - ty) * top + ty * bottom
}

/// (feature, target) of a point in the space where the model is linear.
fn linear(pred: f64, depth: f64, larger: Larger) -> (f64, f64) {
    match larger {
        Larger::Nearer | Larger::NegatedNearer => (pred, 1.0 / depth),
        Larger::Farther => (pred, depth),
    }
}

/// A point the model can use: (feature, target) in the space where the model is linear, and
/// the point's depth.
type Sample = (f64, f64, f64);

/// Fits `pred` (the network's output, 1 channel, any resolution) to `points` in a photo of
/// `photo` size.
pub fn fit_scale(
    pred: &Tensor,
    photo: Size,
    points: &[Point],
    larger: Larger,
    opts: &FitOptions,
) -> Result<Fit> {
    check_inlier(opts.inlier)?;
    if larger == Larger::NegatedNearer {
        // Fitted as the inverse depth it is the negative of.
        let (sense, disparity) = larger.canonical_map(pred);
        let mut fit = fit_scale(&disparity, photo, points, sense, opts)?;
        fit.larger = larger;
        return Ok(fit);
    }
    check_inside(points, photo)?;
    let samples = samples(pred, photo, points, larger);
    let usable: Vec<usize> = (0..points.len())
        .filter(|&i| samples[i].is_some())
        .collect();
    check_enough(usable.len(), points.len(), opts.kind)?;
    let mut fit = Fit {
        kind: opts.kind,
        larger,
        scale: 0.0,
        shift: 0.0,
        inliers: vec![false; points.len()],
        residual: 0.0,
    };
    let candidates = candidates(opts.kind, &samples, &usable);
    let (a, b) = fit.best_candidate(candidates, &samples, opts.inlier)?;
    fit.set_linear(a, b);
    let (flags, _) = fit.score(&samples, opts.inlier);
    let inliers: Vec<(f64, f64)> = samples
        .iter()
        .zip(&flags)
        .filter_map(|(s, &f)| if f { s.map(|(x, y, _)| (x, y)) } else { None })
        .collect();
    let (a, b) = least_squares(opts.kind, &inliers).unwrap_or((a, b));
    if a.is_finite() && b.is_finite() {
        fit.set_linear(a, b);
    }
    (fit.inliers, fit.residual) = fit.score(&samples, opts.inlier);
    Ok(fit)
}

fn check_inlier(inlier: f32) -> Result<()> {
    if inlier > 0.0 && inlier.is_finite() {
        return Ok(());
    }
    Err(Error::argument(
        "--inlier",
        format!("--inlier {inlier} must be a positive fraction (e.g. 0.1)"),
    ))
}

fn check_inside(points: &[Point], photo: Size) -> Result<()> {
    for p in points {
        if !(0.0..photo.w as f32).contains(&p.x) || !(0.0..photo.h as f32).contains(&p.y) {
            return Err(Error::argument(
                "--points",
                format!(
                    "the point on line {} ({}, {}) is outside the {photo} photo",
                    p.line, p.x, p.y
                ),
            ));
        }
    }
    Ok(())
}

/// Per point, its [`Sample`] where the model can use it: an inverse-depth scale needs a
/// positive prediction.
fn samples(pred: &Tensor, photo: Size, points: &[Point], larger: Larger) -> Vec<Option<Sample>> {
    points
        .iter()
        .map(|p| {
            let v = sample(pred, photo, p.x, p.y) as f64;
            let usable = v.is_finite() && (larger == Larger::Farther || v > 0.0);
            usable.then(|| {
                let (x, y) = linear(v, p.depth as f64, larger);
                (x, y, p.depth as f64)
            })
        })
        .collect()
}

fn check_enough(usable: usize, points: usize, kind: FitKind) -> Result<()> {
    let needed = match kind {
        FitKind::Scale => 1,
        FitKind::ScaleShift => 2,
    };
    if usable >= needed {
        return Ok(());
    }
    Err(Error::argument(
        "--points",
        format!("{usable} usable point(s) (of {points}); the {kind} fit needs {needed}"),
    ))
}

/// Samples tried at most for a scale-shift: every pair of points up to this many pairs, else
/// this many random pairs.
const MAX_PAIRS: usize = 5000;

/// The RANSAC hypotheses `(a, b)` of `y = a x + b`: one per usable point (scale), or per
/// pair of usable points with different predictions (scale-shift).
fn candidates(kind: FitKind, samples: &[Option<Sample>], usable: &[usize]) -> Vec<(f64, f64)> {
    match kind {
        FitKind::Scale => usable
            .iter()
            .filter_map(|&i| samples[i].map(|(x, y, _)| (y / x, 0.0)))
            .collect(),
        FitKind::ScaleShift => point_pairs(usable)
            .into_iter()
            .filter_map(|(i, j)| {
                let ((xi, yi, _), (xj, yj, _)) = (samples[i]?, samples[j]?);
                let a = (yi - yj) / (xi - xj);
                (a.is_finite() && xi != xj).then_some((a, yi - a * xi))
            })
            .collect(),
    }
}

/// Pairs of the `usable` points: all of them where there are at most [`MAX_PAIRS`], else
/// that many drawn with a fixed seed (so a fit is repeatable).
fn point_pairs(usable: &[usize]) -> Vec<(usize, usize)> {
    if usable.len() * (usable.len() - 1) / 2 <= MAX_PAIRS {
        return usable
            .iter()
            .enumerate()
            .flat_map(|(k, &i)| usable[k + 1..].iter().map(move |&j| (i, j)))
            .collect();
    }
    let mut rng = Rng::new(1);
    (0..MAX_PAIRS)
        .map(|_| {
            let i = usable[rng.range(0, usable.len() - 1)];
            let j = usable[rng.range(0, usable.len() - 1)];
            (i, j)
        })
        .collect()
}

/// The least-squares `(a, b)` of `y = a x + b` over `pts`; `None` for a scale-shift of fewer
/// than two points.
fn least_squares(kind: FitKind, pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = pts.len() as f64;
    match kind {
        FitKind::Scale => {
            let (sxy, sxx) = pts
                .iter()
                .fold((0.0, 0.0), |(a, b), (x, y)| (a + x * y, b + x * x));
            Some((sxy / sxx, 0.0))
        }
        FitKind::ScaleShift if pts.len() >= 2 => {
            let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
            let (mx, my) = (sx / n, sy / n);
            let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(p, q), (x, y)| {
                (p + (x - mx) * (y - my), q + (x - mx) * (x - mx))
            });
            let a = sxy / sxx;
            Some((a, my - a * mx))
        }
        FitKind::ScaleShift => None,
    }
}

impl Fit {
    /// Sets `s` and `t` from `y = a x + b` in the linear space.
    fn set_linear(&mut self, a: f64, b: f64) {
        (self.scale, self.shift) = match (self.larger, self.kind) {
            (Larger::Nearer, FitKind::Scale) => (1.0 / a, 0.0),
            _ => (a, b),
        };
    }

    /// Per sample: an inlier (relative depth error under `inlier`)? And the RMS relative
    /// error over the inliers (infinite without any).
    fn score(&self, samples: &[Option<Sample>], inlier: f32) -> (Vec<bool>, f64) {
        let mut sq = 0.0;
        let mut k = 0;
        let flags = samples
            .iter()
            .map(|s| match s {
                Some((x, _, d)) => {
                    let e = ((self.depth(*x as f32) as f64 - d) / d).abs();
                    let inlier = e < inlier as f64;
                    if inlier {
                        sq += e * e;
                        k += 1;
                    }
                    inlier
                }
                None => false,
            })
            .collect();
        let residual = if k > 0 {
            (sq / k as f64).sqrt()
        } else {
            f64::INFINITY
        };
        (flags, residual)
    }

    /// The candidate with the most inliers, the smaller residual breaking ties (the first
    /// where both tie).
    fn best_candidate(
        &mut self,
        candidates: Vec<(f64, f64)>,
        samples: &[Option<Sample>],
        inlier: f32,
    ) -> Result<(f64, f64)> {
        let mut best: Option<(usize, f64, f64, f64)> = None;
        for (a, b) in candidates {
            self.set_linear(a, b);
            let (flags, residual) = self.score(samples, inlier);
            let n = flags.iter().filter(|&&f| f).count();
            if best.is_none_or(|(bn, br, _, _)| n > bn || (n == bn && residual < br)) {
                best = Some((n, residual, a, b));
            }
        }
        best.map(|(_, _, a, b)| (a, b)).ok_or_else(|| {
            Error::argument(
                "--points",
                "the points' predictions are all equal, so no scale-shift fits them",
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_are_named_as_the_command_line_spells_them() {
        assert_eq!(FitKind::names(), "scale or scale-shift");
        assert_eq!("scale-shift".parse(), Ok(FitKind::ScaleShift));
    }

    #[test]
    fn too_few_points_say_how_many_the_fit_needs() {
        let e = check_enough(1, 3, FitKind::ScaleShift).unwrap_err();
        assert_eq!(
            e.to_string(),
            "1 usable point(s) (of 3); the scale-shift fit needs 2"
        );
        assert!(check_enough(1, 3, FitKind::Scale).is_ok());
    }

    #[test]
    fn pairs_are_every_pair_of_usable_points_up_to_the_cap() {
        assert_eq!(point_pairs(&[0, 2, 5]), vec![(0, 2), (0, 5), (2, 5)]);
        let many: Vec<usize> = (0..200).collect();
        let drawn = point_pairs(&many);
        assert_eq!(drawn.len(), MAX_PAIRS);
        assert_eq!(drawn, point_pairs(&many), "a fixed seed");
    }

    #[test]
    fn least_squares_by_hand() {
        // y = 2x + 1 through (0, 1), (1, 3), (2, 5); scale only: (3 + 10) / (1 + 4).
        let pts = [(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)];
        assert_eq!(least_squares(FitKind::ScaleShift, &pts), Some((2.0, 1.0)));
        assert_eq!(least_squares(FitKind::Scale, &pts), Some((13.0 / 5.0, 0.0)));
        assert_eq!(least_squares(FitKind::ScaleShift, &pts[..1]), None);
    }
}

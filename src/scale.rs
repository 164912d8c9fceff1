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

use clap::ValueEnum;

use crate::error::{Error, Result};
use crate::models::Larger;
use crate::rng::Rng;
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
    let header = first_content_line(text);
    let mut points = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        match point(line, i + 1).map_err(|m| Error::input(path, m))? {
            Some(p) => points.push(p),
            // A header: a first line of words.
            None if points.is_empty() && i == header => {}
            None => return Err(Error::input(path, malformed(line, i + 1))),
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

/// The point of line `n` (1-based), `None` where its fields are not all numbers, or why it
/// is no point.
fn point(line: &str, n: usize) -> std::result::Result<Option<Point>, String> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    let Some(v) = fields
        .iter()
        .map(|f| f.parse().ok())
        .collect::<Option<Vec<f32>>>()
    else {
        return Ok(None);
    };
    if v.len() != 3 {
        return Err(malformed(line, n));
    }
    let p = Point {
        x: v[0],
        y: v[1],
        depth: v[2],
        line: n,
    };
    if !(p.depth.is_finite() && p.depth > 0.0) {
        return Err(format!(
            "line {n}: depth {} is not a positive number of metres",
            fields[2]
        ));
    }
    if !(p.x.is_finite() && p.y.is_finite()) {
        return Err(format!("line {n}: the coordinates are not numbers"));
    }
    Ok(Some(p))
}

/// The error for line `n`, which is not a point.
fn malformed(line: &str, n: usize) -> String {
    format!(
        "line {n}: expected x,y,depth_m (three numbers), found '{}'",
        line.chars().take(60).collect::<String>()
    )
}

fn first_content_line(text: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim();
            !l.is_empty() && !l.starts_with('#')
        })
        .unwrap_or(0)
}

/// Which model is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FitKind {
    /// One parameter: `depth = s / pred` (inverse-depth networks) or `depth = s * pred`.
    Scale,
    /// Two: `1/depth = s * pred + t` or `depth = s * pred + t`.
    ScaleShift,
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

/// Fits `pred` (the network's output, 1 channel, any resolution) to `points` in a photo of
/// `photo` size.
pub fn fit_scale(
    pred: &Tensor,
    photo: Size,
    points: &[Point],
    larger: Larger,
    opts: &FitOptions,
) -> Result<Fit> {
    if !(opts.inlier > 0.0 && opts.inlier.is_finite()) {
        return Err(Error::argument(
            "--inlier",
            format!(
                "--inlier {} must be a positive fraction (e.g. 0.1)",
                opts.inlier
            ),
        ));
    }
    if larger == Larger::NegatedNearer {
        // Fitted as the inverse depth it is the negative of.
        let (sense, disparity) = larger.canonical_map(pred);
        let mut fit = fit_scale(&disparity, photo, points, sense, opts)?;
        fit.larger = larger;
        return Ok(fit);
    }
    check_in_photo(points, photo)?;
    let fitter = Fitter {
        kind: opts.kind,
        larger,
        inlier: opts.inlier as f64,
        samples: samples(pred, photo, points, larger),
    };
    let usable: Vec<usize> = (0..points.len())
        .filter(|&i| fitter.samples[i].is_some())
        .collect();
    check_enough(usable.len(), points.len(), opts.kind)?;
    let Some((a, b)) = fitter.best(fitter.candidates(&usable)) else {
        return Err(Error::argument(
            "--points",
            "the points' predictions are all equal, so no scale-shift fits them",
        ));
    };
    let (flags, _) = fitter.score(&fitter.fit(a, b));
    let (a, b) = match fitter.refit(&flags, (a, b)) {
        (ra, rb) if ra.is_finite() && rb.is_finite() => (ra, rb),
        _ => (a, b),
    };
    let mut fit = fitter.fit(a, b);
    (fit.inliers, fit.residual) = fitter.score(&fit);
    Ok(fit)
}

/// Fails naming the first of `points` outside a photo of size `photo`.
fn check_in_photo(points: &[Point], photo: Size) -> Result<()> {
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

/// (feature, target, depth) of every point the model can use: an inverse-depth scale needs a
/// positive prediction.
fn samples(
    pred: &Tensor,
    photo: Size,
    points: &[Point],
    larger: Larger,
) -> Vec<Option<(f64, f64, f64)>> {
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

/// Fails unless `usable` of the `total` points are enough for a minimal sample of `kind`.
fn check_enough(usable: usize, total: usize, kind: FitKind) -> Result<()> {
    let (needed, name) = match kind {
        FitKind::Scale => (1, "scale"),
        FitKind::ScaleShift => (2, "scale-shift"),
    };
    if usable < needed {
        return Err(Error::argument(
            "--points",
            format!("{usable} usable point(s) (of {total}); the {name} fit needs {needed}"),
        ));
    }
    Ok(())
}

/// A model and the points it is fitted to. In the linear space (see [`linear`]) each model
/// is `y = a x + b`.
struct Fitter {
    kind: FitKind,
    larger: Larger,
    /// Inlier threshold, relative to each point's depth.
    inlier: f64,
    /// (feature, target, depth) of each point, `None` where the model cannot use it.
    samples: Vec<Option<(f64, f64, f64)>>,
}

impl Fitter {
    /// The fit of `y = a x + b` (its inliers and residual not yet scored).
    fn fit(&self, a: f64, b: f64) -> Fit {
        let (scale, shift) = match (self.larger, self.kind) {
            (Larger::Nearer, FitKind::Scale) => (1.0 / a, 0.0),
            _ => (a, b),
        };
        Fit {
            kind: self.kind,
            larger: self.larger,
            scale,
            shift,
            inliers: Vec::new(),
            residual: 0.0,
        }
    }

    /// Per point, whether `fit` makes it an inlier; and the RMS relative depth error over
    /// the inliers (infinite without any).
    fn score(&self, fit: &Fit) -> (Vec<bool>, f64) {
        let mut sq = 0.0;
        let mut k = 0;
        let flags = self
            .samples
            .iter()
            .map(|s| match s {
                Some((x, _, d)) => {
                    let e = ((fit.depth(*x as f32) as f64 - d) / d).abs();
                    let inlier = e < self.inlier;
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

    /// (a, b) of every minimal sample of the `usable` points: each point for a scale, pairs
    /// of points for a scale-shift.
    fn candidates(&self, usable: &[usize]) -> Vec<(f64, f64)> {
        match self.kind {
            FitKind::Scale => usable
                .iter()
                .filter_map(|&i| self.samples[i].map(|(x, y, _)| (y / x, 0.0)))
                .collect(),
            FitKind::ScaleShift => pairs(usable)
                .into_iter()
                .filter_map(|(i, j)| {
                    let ((xi, yi, _), (xj, yj, _)) = (self.samples[i]?, self.samples[j]?);
                    let a = (yi - yj) / (xi - xj);
                    (a.is_finite() && xi != xj).then_some((a, yi - a * xi))
                })
                .collect(),
        }
    }

    /// The candidate with the most inliers, the smaller residual among equals.
    fn best(&self, candidates: Vec<(f64, f64)>) -> Option<(f64, f64)> {
        let mut best: Option<(usize, f64, f64, f64)> = None;
        for (a, b) in candidates {
            let (flags, residual) = self.score(&self.fit(a, b));
            let n = flags.iter().filter(|&&f| f).count();
            if best.is_none_or(|(bn, br, _, _)| n > bn || (n == bn && residual < br)) {
                best = Some((n, residual, a, b));
            }
        }
        best.map(|(_, _, a, b)| (a, b))
    }

    /// Least squares over the points `flags` marks, in the linear space; a scale-shift of
    /// fewer than two keeps `(a, b)`.
    fn refit(&self, flags: &[bool], (a, b): (f64, f64)) -> (f64, f64) {
        let pts: Vec<(f64, f64)> = self
            .samples
            .iter()
            .zip(flags)
            .filter_map(|(s, &f)| if f { s.map(|(x, y, _)| (x, y)) } else { None })
            .collect();
        let n = pts.len() as f64;
        match self.kind {
            FitKind::Scale => {
                let (sxy, sxx) = pts
                    .iter()
                    .fold((0.0, 0.0), |(a, b), (x, y)| (a + x * y, b + x * x));
                (sxy / sxx, 0.0)
            }
            FitKind::ScaleShift if pts.len() >= 2 => {
                let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
                let (mx, my) = (sx / n, sy / n);
                let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(p, q), (x, y)| {
                    (p + (x - mx) * (y - my), q + (x - mx) * (x - mx))
                });
                let a = sxy / sxx;
                (a, my - a * mx)
            }
            FitKind::ScaleShift => (a, b),
        }
    }
}

/// Pairs of the `usable` points: all of them up to 5000, else 5000 drawn at random (with a
/// fixed seed, so a fit is repeatable).
fn pairs(usable: &[usize]) -> Vec<(usize, usize)> {
    if usable.len() * (usable.len() - 1) / 2 <= 5000 {
        return usable
            .iter()
            .enumerate()
            .flat_map(|(k, &i)| usable[k + 1..].iter().map(move |&j| (i, j)))
            .collect();
    }
    let mut rng = Rng::new(1);
    (0..5000)
        .map(|_| {
            let i = usable[rng.range(0, usable.len() - 1)];
            let j = usable[rng.range(0, usable.len() - 1)];
            (i, j)
        })
        .collect()
}

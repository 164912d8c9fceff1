//! Depth evaluation with the metrics the seed paper's tables report (Abs Rel, Sq Rel, RMSE,
//! log RMSE, delta < 1.25, 1.25^2, 1.25^3), after the usual alignments. Ground truth of 0
//! (or outside `[min_depth, max_depth]`) is invalid; predictions are clamped to that range
//! after alignment, as the Monodepth evaluation does.
//!
//! Predictions of inverse-depth networks are aligned in inverse-depth space (against
//! `1 / gt`, `scale-shift` there being the MiDaS-style least-squares alignment) and inverted
//! after; depth predictions align in depth space (`median` is the Monodepth convention).

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::folders::{self, frame_name};
use crate::ops::reference;
use crate::ops::{Resize, ResizeMode};
use crate::sense::Larger;
use crate::tensor::Tensor;

crate::named_enum! {
    /// How a prediction is brought to the ground truth's scale before the metrics.
    #[derive(Serialize)]
    #[serde(rename_all = "kebab-case")]
    pub enum Align {
        /// As it is.
        None = "none",
        /// Times median(target) / median(prediction) over the valid pixels.
        Median = "median",
        /// Times the least-squares scale.
        Scale = "scale",
        /// The least-squares scale and shift.
        ScaleShift = "scale-shift",
    }
}

crate::named_enum! {
    /// Which pixels are evaluated besides the valid ones.
    pub enum Crop {
        /// All.
        None = "none",
        /// KITTI's Garg/Eigen crop: rows 40.8%..99.2%, columns 3.6%..96.4%.
        Eigen = "eigen",
        /// NYU's Eigen crop: rows 45..471 and columns 41..601 of 480x640, scaled to the size.
        Nyu = "nyu",
    }
}

/// Evaluation settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// Alignment.
    pub align: Align,
    /// Smallest valid depth (exclusive).
    pub min_depth: f32,
    /// Largest valid depth (inclusive).
    pub max_depth: f32,
    /// Crop.
    pub crop: Crop,
    /// What larger predictions mean.
    pub larger: Larger,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            align: Align::None,
            min_depth: 1e-3,
            max_depth: 10.0,
            crop: Crop::None,
            larger: Larger::Farther,
        }
    }
}

/// The seven metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    /// mean |p - g| / g.
    pub abs_rel: f64,
    /// mean (p - g)^2 / g.
    pub sq_rel: f64,
    /// sqrt(mean (p - g)^2), metres.
    pub rmse: f64,
    /// sqrt(mean (ln p - ln g)^2).
    pub rmse_log: f64,
    /// Fraction with max(p / g, g / p) < 1.25.
    pub delta1: f64,
    /// ... < 1.25^2.
    pub delta2: f64,
    /// ... < 1.25^3.
    pub delta3: f64,
}

impl Metrics {
    /// The mean of several frames' metrics.
    pub fn mean(all: &[Metrics]) -> Metrics {
        let n = all.len().max(1) as f64;
        let sum = |f: fn(&Metrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        Metrics {
            abs_rel: sum(|m| m.abs_rel),
            sq_rel: sum(|m| m.sq_rel),
            rmse: sum(|m| m.rmse),
            rmse_log: sum(|m| m.rmse_log),
            delta1: sum(|m| m.delta1),
            delta2: sum(|m| m.delta2),
            delta3: sum(|m| m.delta3),
        }
    }
}

/// One frame's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameResult {
    /// The frame (file stem).
    pub name: String,
    /// Pixels evaluated.
    pub valid_pixels: usize,
    /// Alignment scale (1 without).
    pub scale: f64,
    /// Alignment shift (0 without).
    pub shift: f64,
    /// The metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// True when the prediction was resized to the ground truth's size.
    #[serde(skip)]
    pub resized: bool,
}

fn in_crop(crop: Crop, y: usize, x: usize, h: usize, w: usize) -> bool {
    let (fy, fx) = (y as f64, x as f64);
    let (h, w) = (h as f64, w as f64);
    match crop {
        Crop::None => true,
        Crop::Eigen => {
            fy >= (0.40810811 * h).floor()
                && fy < (0.99189189 * h).floor()
                && fx >= (0.03594771 * w).floor()
                && fx < (0.96405229 * w).floor()
        }
        Crop::Nyu => {
            fy >= (45.0 / 480.0 * h).floor()
                && fy < (471.0 / 480.0 * h).floor()
                && fx >= (41.0 / 640.0 * w).floor()
                && fx < (601.0 / 640.0 * w).floor()
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Evaluates one prediction (`h x w x 1`, any size: resized bilinearly to the ground
/// truth's) against ground-truth depth in metres. `name` names the frame in errors.
pub fn evaluate(name: &str, pred: &Tensor, gt: &Tensor, opts: &EvalOptions) -> Result<FrameResult> {
    if opts.larger == Larger::NegatedNearer {
        // Evaluated as the inverse depth it is the negative of.
        let (larger, disparity) = opts.larger.canonical_map(pred);
        let opts = EvalOptions { larger, ..*opts };
        return evaluate(name, &disparity, gt, &opts);
    }
    let resized = pred.size() != gt.size();
    let pred = if resized {
        let op = Resize {
            mode: ResizeMode::HalfPixel,
            out: gt.size(),
            add_skip: false,
        };
        reference::resize(pred, &op, None)
    } else {
        pred.clone()
    };
    let valid = valid_pixels(&pred, gt, opts);
    if valid.is_empty() {
        return Err(no_valid_pixels(name, opts));
    }
    // The prediction and its target in the space where it is aligned.
    let target = |g: f32| match opts.larger {
        Larger::Nearer | Larger::NegatedNearer => 1.0 / g as f64,
        Larger::Farther => g as f64,
    };
    let (p, t): (Vec<f64>, Vec<f64>) = valid
        .iter()
        .map(|&i| (pred.data[i] as f64, target(gt.data[i])))
        .unzip();
    let (scale, shift) = alignment(opts.align, &p, &t);
    let g: Vec<f64> = valid.iter().map(|&i| gt.data[i] as f64).collect();
    Ok(FrameResult {
        name: name.to_string(),
        valid_pixels: valid.len(),
        scale,
        shift,
        metrics: metrics(&p, &g, (scale, shift), opts),
        resized,
    })
}

/// The pixels evaluated: finite ground truth in (min, max], inside the crop, and a
/// prediction that can be aligned (finite; positive for inverse depth).
fn valid_pixels(pred: &Tensor, gt: &Tensor, opts: &EvalOptions) -> Vec<usize> {
    (0..gt.data.len())
        .filter(|&i| {
            let g = gt.data[i];
            let p = pred.data[i];
            let (y, x) = (i / gt.w, i % gt.w);
            g.is_finite()
                && g > opts.min_depth
                && g <= opts.max_depth
                && p.is_finite()
                && (opts.larger == Larger::Farther || p > 0.0)
                && in_crop(opts.crop, y, x, gt.h, gt.w)
        })
        .collect()
}

fn no_valid_pixels(name: &str, opts: &EvalOptions) -> Error {
    Error::input(
        name,
        format!(
            "has no valid pixels (ground truth in ({}, {}] m{})",
            opts.min_depth,
            opts.max_depth,
            if opts.crop == Crop::None {
                ""
            } else {
                " inside the crop"
            }
        ),
    )
}

/// (scale, shift) taking predictions `p` to their targets `t` as `align` says.
fn alignment(align: Align, p: &[f64], t: &[f64]) -> (f64, f64) {
    let n = p.len() as f64;
    match align {
        Align::None => (1.0, 0.0),
        Align::Median => (median(&mut t.to_vec()) / median(&mut p.to_vec()), 0.0),
        Align::Scale => {
            let pt: f64 = p.iter().zip(t).map(|(a, b)| a * b).sum();
            let pp: f64 = p.iter().map(|a| a * a).sum();
            (pt / pp, 0.0)
        }
        Align::ScaleShift => {
            let (mp, mt) = (p.iter().sum::<f64>() / n, t.iter().sum::<f64>() / n);
            let cov: f64 = p.iter().zip(t).map(|(a, b)| (a - mp) * (b - mt)).sum();
            let var: f64 = p.iter().map(|a| (a - mp) * (a - mp)).sum();
            let s = if var > 0.0 { cov / var } else { 0.0 };
            (s, mt - s * mp)
        }
    }
}

/// The metrics of predictions `p` against ground truth `g` (metres) after `(scale, shift)`,
/// the aligned depths clamped to the valid range.
fn metrics(p: &[f64], g: &[f64], (scale, shift): (f64, f64), opts: &EvalOptions) -> Metrics {
    let (lo, hi) = (opts.min_depth as f64, opts.max_depth as f64);
    let mut m = Metrics::default();
    for (&pv, &g) in p.iter().zip(g) {
        let a = scale * pv + shift;
        let d = match opts.larger {
            Larger::Nearer | Larger::NegatedNearer => 1.0 / a,
            Larger::Farther => a,
        };
        let d = if d.is_nan() { hi } else { d.clamp(lo, hi) };
        let e = d - g;
        m.abs_rel += e.abs() / g;
        m.sq_rel += e * e / g;
        m.rmse += e * e;
        m.rmse_log += (d.ln() - g.ln()).powi(2);
        let ratio = (d / g).max(g / d);
        m.delta1 += (ratio < 1.25) as u8 as f64;
        m.delta2 += (ratio < 1.25f64.powi(2)) as u8 as f64;
        m.delta3 += (ratio < 1.25f64.powi(3)) as u8 as f64;
    }
    let n = p.len() as f64;
    Metrics {
        abs_rel: m.abs_rel / n,
        sq_rel: m.sq_rel / n,
        rmse: (m.rmse / n).sqrt(),
        rmse_log: (m.rmse_log / n).sqrt(),
        delta1: m.delta1 / n,
        delta2: m.delta2 / n,
        delta3: m.delta3 / n,
    }
}

/// A prediction file and the ground truth it is evaluated against.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EvalPair {
    /// The frame: the prediction's file stem.
    pub name: String,
    /// The prediction (or, for `eval --input`, the image the network ran on).
    pub pred: PathBuf,
    /// The ground truth.
    pub gt: PathBuf,
}

/// The ground truth of frame `name` in the folder `gt_dir`: `<name>.npy`, else `<name>.png`.
/// `frame` (the prediction or image) is named in the error when there is neither.
pub fn ground_truth_in(gt_dir: &Path, name: &str, frame: &Path) -> Result<PathBuf> {
    ["npy", "png"]
        .iter()
        .map(|ext| gt_dir.join(format!("{name}.{ext}")))
        .find(|g| g.exists())
        .ok_or_else(|| {
            Error::input(
                frame,
                format!(
                    "has no ground truth {name}.npy or {name}.png in '{}'",
                    gt_dir.display()
                ),
            )
        })
}

/// The pairs to evaluate: `pred` and `gt` as given when `pred` is a file; when it is a
/// folder (then `gt` must be one too), every `.npy` in it, by name, with the ground truth of
/// its stem. A prediction without ground truth is an error naming it.
pub fn eval_pairs(pred: &Path, gt: &Path) -> Result<Vec<EvalPair>> {
    if !pred.is_dir() {
        return Ok(vec![EvalPair {
            name: frame_name(pred),
            pred: pred.to_path_buf(),
            gt: gt.to_path_buf(),
        }]);
    }
    if !gt.is_dir() {
        return Err(Error::argument(
            "--gt",
            format!(
                "--pred '{}' is a folder, so --gt must be one too",
                pred.display()
            ),
        ));
    }
    folders::files_in(pred, &["npy"], ".npy predictions")?
        .into_iter()
        .map(|p| {
            let name = frame_name(&p);
            let gt = ground_truth_in(gt, &name, &p)?;
            Ok(EvalPair { name, pred: p, gt })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(root: &Path, name: &str, files: &[&str]) -> PathBuf {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in files {
            std::fs::write(dir.join(f), b"").unwrap();
        }
        dir
    }

    #[test]
    fn folders_pair_by_stem_preferring_npy_ground_truth() {
        let root = tempfile::tempdir().unwrap();
        let pred = folder(
            root.path(),
            "pred",
            &["b.npy", "a.npy", "a.png", "notes.txt"],
        );
        let gt = folder(root.path(), "gt", &["a.png", "b.png", "b.npy", "c.npy"]);
        let pairs = eval_pairs(&pred, &gt).unwrap();
        let want = |name: &str, g: &str| EvalPair {
            name: name.to_string(),
            pred: pred.join(format!("{name}.npy")),
            gt: gt.join(g),
        };
        assert_eq!(pairs, vec![want("a", "a.png"), want("b", "b.npy")]);
    }

    #[test]
    fn a_prediction_without_ground_truth_is_named() {
        let root = tempfile::tempdir().unwrap();
        let pred = folder(root.path(), "pred", &["a.npy", "lonely.npy"]);
        let gt = folder(root.path(), "gt", &["a.npy", "lonely.jpg"]);
        let e = eval_pairs(&pred, &gt).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "input '{}' has no ground truth lonely.npy or lonely.png in '{}'",
                pred.join("lonely.npy").display(),
                gt.display()
            )
        );
    }

    #[test]
    fn files_pair_as_given_and_a_folder_needs_a_folder() {
        let root = tempfile::tempdir().unwrap();
        let pred = folder(root.path(), "pred", &["x.npy"]);
        let (file, gt) = (pred.join("x.npy"), root.path().join("gt.png"));
        assert_eq!(
            eval_pairs(&file, &gt).unwrap(),
            vec![EvalPair {
                name: "x".to_string(),
                pred: file.clone(),
                gt: gt.clone(),
            }]
        );
        let e = eval_pairs(&pred, &gt).unwrap_err();
        assert_eq!(e.exit_code(), 2, "a usage mistake");
        assert!(
            e.to_string()
                .ends_with("is a folder, so --gt must be one too")
        );
        let empty = folder(root.path(), "empty", &["x.png"]);
        let e = eval_pairs(&empty, &pred).unwrap_err().to_string();
        assert!(e.ends_with("holds no .npy predictions"), "{e}");
    }

    #[test]
    fn alignments_by_hand() {
        let (p, t) = ([1.0, 2.0, 3.0], [3.0, 5.0, 7.0]);
        assert_eq!(alignment(Align::None, &p, &t), (1.0, 0.0));
        assert_eq!(alignment(Align::Median, &p, &t), (2.5, 0.0));
        // (3 + 10 + 21) / (1 + 4 + 9)
        assert_eq!(alignment(Align::Scale, &p, &t), (34.0 / 14.0, 0.0));
        assert_eq!(alignment(Align::ScaleShift, &p, &t), (2.0, 1.0));
        // All predictions equal: no slope to fit, the shift takes the mean.
        assert_eq!(
            alignment(Align::ScaleShift, &[2.0, 2.0], &t[..2]),
            (0.0, 4.0)
        );
    }

    #[test]
    fn choices_keep_their_command_line_names() {
        assert_eq!(Align::names(), "none, median, scale or scale-shift");
        assert_eq!(Crop::names(), "none, eigen or nyu");
        assert_eq!("scale-shift".parse(), Ok(Align::ScaleShift));
    }
}

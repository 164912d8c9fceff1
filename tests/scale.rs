//! Metric scale from sparse points: RANSAC on synthetic data with known answers, one point,
//! and every kind of bad points file.

mod common;

use common::{tmp, wgdepth};
use wgdepth::models::Larger;
use wgdepth::rng::Rng;
use wgdepth::scale::{self, FitKind, FitOptions, Point};
use wgdepth::{Error, Size, Tensor};

const SIZE: Size = Size::new(64, 48);

/// A depth map from 1 to 5 m (a floor rising to the top) and a prediction of it.
fn scene(mut pred_of: impl FnMut(f32) -> f32) -> (Tensor, Tensor) {
    let (w, h) = (SIZE.w, SIZE.h);
    let depth: Vec<f32> = (0..w * h)
        .map(|i| 1.0 + 4.0 * (1.0 - (i / w) as f32 / (h - 1) as f32) + 0.01 * (i % w) as f32)
        .collect();
    let pred = depth.iter().map(|&d| pred_of(d)).collect();
    (Tensor::new(h, w, 1, depth), Tensor::new(h, w, 1, pred))
}

#[test]
fn ransac_recovers_scale_and_shift_and_flags_the_outliers() {
    // An inverse-depth network: pred = 2 / depth + 0.3, plus 0.1% noise, so
    // 1/depth = s * pred + t with s = 0.5 and t = -0.15.
    let mut rng = Rng::new(3);
    let (depth, pred) = scene(|d| (2.0 / d + 0.3) * (1.0 + 0.001 * (rng.unit() - 0.5)));
    let mut pick = Rng::new(8);
    let mut points = Vec::new();
    let mut outlier = Vec::new();
    for i in 0..50 {
        let (x, y) = (pick.range(0, SIZE.w - 1), pick.range(0, SIZE.h - 1));
        let mut d = depth.at(y, x, 0);
        // 30% gross outliers: 15 points whose depth is off by a factor 1.5 to 3.
        let bad = i % 10 < 3;
        if bad {
            d *= 1.5 + 1.5 * pick.unit();
        }
        outlier.push(bad);
        points.push(Point {
            x: x as f32,
            y: y as f32,
            depth: d,
            line: i + 2,
        });
    }
    let fit =
        scale::fit_scale(&pred, SIZE, &points, Larger::Nearer, &FitOptions::default()).unwrap();
    assert!((fit.scale - 0.5).abs() < 0.005, "scale {}", fit.scale);
    assert!((fit.shift + 0.15).abs() < 0.0015, "shift {}", fit.shift);
    for (i, (&inlier, &bad)) in fit.inliers.iter().zip(&outlier).enumerate() {
        assert_eq!(inlier, !bad, "point {i}");
    }
    assert!(fit.residual < 0.01, "residual {}", fit.residual);
    // The metric map: within 1% of the truth everywhere.
    let metric = fit.apply(&pred);
    for (m, d) in metric.data.iter().zip(&depth.data) {
        assert!(((m - d) / d).abs() < 0.01, "{m} vs {d}");
    }
}

#[test]
fn one_point_gives_the_scale_exactly() {
    // A depth network at a third of the truth; one point at 6 m where it says 2.
    let mut pred = Tensor::zeros(SIZE.h, SIZE.w, 1);
    pred.data.iter_mut().for_each(|v| *v = 2.0);
    let points = [Point {
        x: 10.0,
        y: 20.0,
        depth: 6.0,
        line: 1,
    }];
    let opts = FitOptions {
        kind: FitKind::Scale,
        ..Default::default()
    };
    let fit = scale::fit_scale(&pred, SIZE, &points, Larger::Farther, &opts).unwrap();
    assert_eq!((fit.scale, fit.shift), (3.0, 0.0));
    // Inverse depth, scale only: depth = s / pred, s = 6 * 2 = 12.
    let fit = scale::fit_scale(&pred, SIZE, &points, Larger::Nearer, &opts).unwrap();
    assert_eq!(fit.scale, 12.0);
    assert_eq!(fit.depth(2.0), 6.0);
}

#[test]
fn bad_points_are_clear_errors() {
    let pred = Tensor::new(SIZE.h, SIZE.w, 1, vec![1.0; SIZE.h * SIZE.w]);
    let one = [Point {
        x: 1.0,
        y: 1.0,
        depth: 2.0,
        line: 7,
    }];
    // Fewer usable points than the model needs.
    let e =
        scale::fit_scale(&pred, SIZE, &one, Larger::Nearer, &FitOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("1 usable point(s) (of 1); the scale-shift fit needs 2"),
        "{e}"
    );
    // Outside the photo.
    let out = [Point { x: 64.0, ..one[0] }];
    let e =
        scale::fit_scale(&pred, SIZE, &out, Larger::Nearer, &FitOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("line 7 (64, 1) is outside the 64x48 photo"),
        "{e}"
    );
    // Files: empty, malformed (named by line), NaN and negative depths.
    for (text, needle) in [
        ("", "holds no points"),
        ("x,y,depth_m\n", "holds no points"),
        (
            "x,y,depth_m\n1,2,3\n4,five,6\n",
            "line 3: expected x,y,depth_m",
        ),
        ("1,2\n", "line 1: expected x,y,depth_m"),
        ("1,2,NaN\n", "line 1: depth NaN is not a positive number"),
        (
            "# comment\nx,y,d\n1,2,-1\n",
            "line 3: depth -1 is not a positive number",
        ),
    ] {
        let p = tmp("points.csv");
        std::fs::write(&p, text).unwrap();
        let e: Error = scale::read_points(&p).unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains(needle) && s.contains("points.csv") && !s.contains('\n'),
            "{text:?}: {s}"
        );
    }
}

#[test]
fn scale_command_fits_a_saved_prediction() {
    let (depth, pred) = scene(|d| 3.0 * d);
    let pred_path = tmp("pred.npy");
    std::fs::write(
        &pred_path,
        wgdepth::npy::to_bytes(&[SIZE.h, SIZE.w], &pred.data),
    )
    .unwrap();
    let photo = tmp("photo.png");
    image::RgbImage::new(SIZE.w as u32, SIZE.h as u32)
        .save(&photo)
        .unwrap();
    let points = tmp("pts.csv");
    std::fs::write(
        &points,
        format!(
            "x,y,depth_m\n5,5,{}\n40,30,{}\n",
            depth.at(5, 5, 0),
            depth.at(30, 40, 0)
        ),
    )
    .unwrap();
    let (raw, json) = (tmp("metric.npy"), tmp("fit.json"));
    let (code, stdout, stderr) = wgdepth(&[
        "scale",
        "--input",
        photo.to_str().unwrap(),
        "--points",
        points.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
        "--pred",
        pred_path.to_str().unwrap(),
        "--sense",
        "depth",
        "--fit",
        "scale",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("depth = s * pred") && stdout.contains("2 of 2 points"),
        "{stdout}"
    );
    let (shape, metric) = wgdepth::npy::read_f32(&raw).unwrap();
    assert_eq!(shape, vec![SIZE.h, SIZE.w]);
    for (m, d) in metric.iter().zip(&depth.data) {
        assert!(((m - d) / d).abs() < 1e-5, "{m} vs {d}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(
        (v["scale"].as_f64().unwrap() - 1.0 / 3.0).abs() < 1e-6,
        "{v}"
    );
    assert_eq!(v["inliers"], 2);
    // A bare --json prints the fit on stdout alone; the summary moves to stderr.
    let (code, stdout, stderr) = wgdepth(&[
        "scale",
        "--input",
        photo.to_str().unwrap(),
        "--points",
        points.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
        "--pred",
        pred_path.to_str().unwrap(),
        "--sense",
        "depth",
        "--json",
        "--fit",
        "scale",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("2 of 2 points"), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("stdout is the JSON alone");
    assert!(
        (v["scale"].as_f64().unwrap() - 1.0 / 3.0).abs() < 1e-6,
        "{v}"
    );
    assert_eq!(v["inliers"], 2);
}

//! The depth metrics: hand-worked on a tiny case (every metric, each alignment), against
//! numpy on random data, on the fast-depth authors' frame, and the command over folders.

mod common;

use std::path::Path;

use common::{tmp, wgdepth, wgdepth_on_any};
use wgdepth::eval::{self, Align, Crop, EvalOptions};
use wgdepth::models::Larger;
use wgdepth::{Tensor, image_io};

fn map(v: &[f32]) -> Tensor {
    Tensor::new(1, v.len(), 1, v.to_vec())
}

fn close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-6 * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

#[test]
fn every_metric_by_hand() {
    // gt [1, 2, 4, 0 (invalid)], pred [1.1, 1.8, 5, 3]: errors 0.1, -0.2, 1 on 3 pixels.
    let (gt, pred) = (map(&[1.0, 2.0, 4.0, 0.0]), map(&[1.1, 1.8, 5.0, 3.0]));
    let r = eval::evaluate("tiny", &pred, &gt, &EvalOptions::default()).unwrap();
    assert_eq!(r.valid_pixels, 3);
    let m = r.metrics;
    // abs_rel = (0.1/1 + 0.2/2 + 1/4) / 3; sq_rel = (0.01/1 + 0.04/2 + 1/4) / 3;
    // rmse = sqrt((0.01 + 0.04 + 1) / 3); rmse_log = sqrt((ln²1.1 + ln²0.9 + ln²1.25) / 3);
    // ratios 1.1, 1.111, 1.25 (not < 1.25): delta1 = 2/3, delta2 = delta3 = 1.
    close(m.abs_rel, 0.15, "abs_rel");
    close(m.sq_rel, 0.28 / 3.0, "sq_rel");
    close(m.rmse, 0.35f64.sqrt(), "rmse");
    close(m.rmse_log, 0.1527285, "rmse_log");
    close(m.delta1, 2.0 / 3.0, "delta1");
    close(m.delta2, 1.0, "delta2");
    close(m.delta3, 1.0, "delta3");
    let with = |align| {
        let opts = EvalOptions {
            align,
            ..Default::default()
        };
        eval::evaluate("tiny", &pred, &gt, &opts).unwrap()
    };
    // median: s = median(1, 2, 4) / median(1.1, 1.8, 5) = 2 / 1.8 -> [1.2222, 2, 5.5556],
    // abs_rel = (0.2222 + 0 + 1.5556 / 4) / 3 = 0.203704.
    let r = with(Align::Median);
    close(r.scale, 2.0 / 1.8, "median scale");
    close(r.metrics.abs_rel, 0.2037037, "median abs_rel");
    // scale: s = (1.1 + 3.6 + 20) / (1.21 + 3.24 + 25) = 0.838710, rmse 0.307610.
    let r = with(Align::Scale);
    close(r.scale, 24.7 / 29.45, "ls scale");
    close(r.metrics.rmse, 0.3076104, "ls rmse");
    // scale-shift: s = 6.266667 / 8.646667 = 0.724749, t = 2.333333 - s * 2.633333 = 0.424827,
    // abs_rel = (0.222052 + 0.270624 / 2 + 0.048573 / 4) / 3 = 0.123169.
    let r = with(Align::ScaleShift);
    close(r.scale, 0.7247494, "ls-shift scale");
    close(r.shift, 0.4248265, "ls-shift shift");
    close(r.metrics.abs_rel, 0.1231690, "ls-shift abs_rel");
}

#[test]
fn inverse_depth_aligns_in_inverse_space_and_caps_clamp() {
    let gt = map(&[1.0, 2.0, 4.0]);
    // Twice the inverse depth: scale-only alignment against 1/gt recovers s = 0.5 exactly.
    let opts = EvalOptions {
        align: Align::Scale,
        larger: Larger::Nearer,
        ..Default::default()
    };
    let r = eval::evaluate("inv", &map(&[2.0, 1.0, 0.5]), &gt, &opts).unwrap();
    assert_eq!(r.scale, 0.5);
    assert_eq!(r.metrics.rmse, 0.0);
    assert_eq!(r.metrics.delta1, 1.0);
    // A prediction of 20 m where the cap is 10 counts as 10; ground truth past the cap is
    // invalid.
    let r = eval::evaluate(
        "cap",
        &map(&[20.0, 3.0]),
        &map(&[5.0, 11.0]),
        &EvalOptions::default(),
    )
    .unwrap();
    assert_eq!(r.valid_pixels, 1);
    close(r.metrics.abs_rel, 1.0, "capped abs_rel");
    // No valid pixels at all.
    let e =
        eval::evaluate("void", &map(&[1.0]), &map(&[0.0]), &EvalOptions::default()).unwrap_err();
    assert!(e.to_string().contains("has no valid pixels"), "{e}");
}

#[test]
fn crops_keep_exactly_their_pixels() {
    for (crop, (h, w), want) in [
        (Crop::Nyu, (480, 640), (471 - 45) * (601 - 41)),
        // KITTI 375x1242: rows floor(0.4081 * 375) = 153 .. floor(0.9919 * 375) = 371, columns
        // floor(0.0359 * 1242) = 44 .. floor(0.9641 * 1242) = 1197.
        (Crop::Eigen, (375, 1242), (371 - 153) * (1197 - 44)),
    ] {
        let ones = Tensor::new(h, w, 1, vec![1.0; h * w]);
        let opts = EvalOptions {
            crop,
            ..Default::default()
        };
        let r = eval::evaluate("crop", &ones, &ones, &opts).unwrap();
        assert_eq!(r.valid_pixels, want, "{crop:?}");
    }
}

#[test]
fn metrics_match_numpy_on_random_data() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/eval");
    let pred = image_io::read_map(&dir.join("pred.npy"), None).unwrap();
    let gt = image_io::read_map(&dir.join("gt.npy"), None).unwrap();
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    for (align, key) in [
        (Align::None, "none"),
        (Align::Median, "median"),
        (Align::Scale, "scale"),
        (Align::ScaleShift, "scale-shift"),
    ] {
        let opts = EvalOptions {
            align,
            ..Default::default()
        };
        let r = eval::evaluate("random", &pred, &gt, &opts).unwrap();
        assert_eq!(
            r.valid_pixels as u64,
            want["valid_pixels"].as_u64().unwrap()
        );
        let w = &want[key];
        let m = serde_json::to_value(r.metrics).unwrap();
        for k in [
            "abs_rel", "sq_rel", "rmse", "rmse_log", "delta1", "delta2", "delta3",
        ] {
            close(
                m[k].as_f64().unwrap(),
                w[k].as_f64().unwrap(),
                &format!("{key} {k}"),
            );
        }
        close(
            r.scale,
            w["scale"].as_f64().unwrap(),
            &format!("{key} scale"),
        );
        close(
            r.shift,
            w["shift"].as_f64().unwrap(),
            &format!("{key} shift"),
        );
    }
}

#[test]
fn the_fast_depth_authors_frame() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fastdepth_official");
    let gt = image_io::read_map(&dir.join("depth.npy"), None).unwrap();
    // Their own output, [1, 1, 224, 224]: RMSE 0.618 m, as they report.
    let theirs = image_io::read_map(&dir.join("pred.npy"), None).unwrap();
    let r = eval::evaluate("pred", &theirs, &gt, &EvalOptions::default()).unwrap();
    assert!((r.metrics.rmse - 0.618).abs() < 5e-4, "{}", r.metrics.rmse);
    // wgdepth's trained FastDepth on their input: RMSE 0.624 m measured (CPU reference).
    let model = wgdepth::models::load(&wgdepth::models::LoadRequest {
        arch: Some(wgdepth::models::fastdepth::ARCH),
        ..Default::default()
    })
    .unwrap();
    let (_, rgb) = wgdepth::npy::read_f32(&dir.join("rgb.npy")).unwrap();
    let ours = model.graph.run_cpu(&Tensor::new(224, 224, 3, rgb)).unwrap();
    let r = eval::evaluate("ours", &ours, &gt, &EvalOptions::default()).unwrap();
    assert!((r.metrics.rmse - 0.624).abs() < 0.005, "{}", r.metrics.rmse);
}

#[test]
fn eval_command_over_folders_with_png_ground_truth() {
    let root = tmp("eval");
    let (pd, gd) = (root.join("pred"), root.join("gt"));
    std::fs::create_dir_all(&pd).unwrap();
    std::fs::create_dir_all(&gd).unwrap();
    for (i, d) in [(0, 1.5f32), (1, 3.0)] {
        let name = format!("frame{i}");
        std::fs::write(
            pd.join(format!("{name}.npy")),
            wgdepth::npy::to_bytes(&[4, 6], &[d; 24]),
        )
        .unwrap();
        // 16-bit PNG in millimetres: 1.2 * the prediction.
        let mm = (d * 1200.0) as u16;
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(6, 4, vec![mm; 24])
            .unwrap()
            .save(gd.join(format!("{name}.png")))
            .unwrap();
    }
    let json = root.join("eval.json");
    let (code, stdout, stderr) = wgdepth(&[
        "eval",
        "--pred",
        pd.to_str().unwrap(),
        "--gt",
        gd.to_str().unwrap(),
        "--gt-scale",
        "1000",
        "--align",
        "median",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("2 frame(s), 48 valid pixels"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for k in [
        "abs_rel", "sq_rel", "rmse", "rmse_log", "delta1", "delta2", "delta3",
    ] {
        assert!(v["mean"][k].is_number(), "{k}");
    }
    assert_eq!(v["frames"][1]["name"], "frame1");
    assert!((v["frames"][0]["scale"].as_f64().unwrap() - 1.2).abs() < 1e-3);
    assert!(v["mean"]["rmse"].as_f64().unwrap() < 1e-3);
    // A prediction without ground truth is named.
    std::fs::write(
        pd.join("orphan.npy"),
        wgdepth::npy::to_bytes(&[4, 6], &[1.0; 24]),
    )
    .unwrap();
    let (code, _, stderr) = wgdepth(&[
        "eval",
        "--pred",
        pd.to_str().unwrap(),
        "--gt",
        gd.to_str().unwrap(),
        "--gt-scale",
        "1000",
    ]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("orphan.npy")
            && stderr.contains("has no ground truth orphan.npy or orphan.png"),
        "{stderr}"
    );
}

#[test]
fn eval_runs_the_network_in_one_go() {
    let args = vec![
        "eval",
        "--model",
        "fastdepth",
        "--input",
        "data/images/nyu_indoor.png",
        "--gt",
        "tests/data/fastdepth_official/depth.npy",
    ];
    let (code, stdout, stderr) = wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    // nyu_indoor.png is the authors' input frame: the same 0.624 m as from their rgb.npy.
    assert!(
        stdout.contains("1 frame(s), 50176 valid pixels") && stdout.contains("rmse 0.62"),
        "{stdout}"
    );
}

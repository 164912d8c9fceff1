//! The depth-of-field effect: each image kernel against its CPU reference over odd sizes and
//! 1- and 3-channel images, hand-worked Gaussian, border and mask cases, and the whole effect
//! on a synthetic scene of known depth.

mod common;

use common::{assert_close, gpu, random_tensor, tmp, wgdepth, wgdepth_on_any};
use wgdepth::bokeh::{self, BokehOptions};
use wgdepth::gpu::GpuGraph;
use wgdepth::graph::Graph;
use wgdepth::models::Larger;
use wgdepth::ops::{Axis, Blend, Blur1d, FocusMask, Range, gaussian_kernel};
use wgdepth::rng::Rng;
use wgdepth::{Shape, Size, Tensor};

/// Sums of up to 25 products of values in [0, 1]: f32 in another order at most.
const RTOL: f32 = 1e-5;
const ATOL: f32 = 1e-6;

/// Runs `g` on the CPU and, where there is one, on the GPU; compares every element.
fn check(what: &str, g: &Graph, inputs: &[&Tensor], rtol: f32, atol: f32) -> Tensor {
    let cpu = g.run_cpu_inputs(inputs).unwrap();
    if let Some(ctx) = gpu() {
        let got = GpuGraph::new(ctx, g).unwrap().run_inputs(inputs).unwrap();
        assert_close(&format!("{what} (GPU)"), &got, &cpu, rtol, atol);
    }
    cpu
}

#[test]
fn blur_passes_match_reference_over_odd_sizes() {
    let mut rng = Rng::new(1);
    // (h, w, c, k): kernels wider than the image (reflected more than once), 1 pixel.
    for &(h, w, c, k) in &[
        (7, 9, 3, 5),
        (5, 3, 1, 25),
        (1, 6, 3, 3),
        (6, 1, 1, 7),
        (13, 11, 3, 25),
    ] {
        for axis in [Axis::X, Axis::Y] {
            let mut g = Graph::new(Shape { h, w, c });
            let op = Blur1d {
                axis,
                weights: gaussian_kernel(k, 0.0),
            };
            g.add("blur", op, &[Graph::INPUT]).unwrap();
            let x = random_tensor(&mut rng, h, w, c);
            check(
                &format!("blur {h}x{w}x{c} k{k} {axis:?}"),
                &g,
                &[&x],
                RTOL,
                ATOL,
            );
        }
    }
}

#[test]
fn gaussian_kernel_and_reflect101_by_hand() {
    // k = 3: sigma = 0.3 * ((3 - 1) * 0.5 - 1) + 0.8 = 0.8, w = exp(-x^2 / (2 * 0.64)):
    // e^-0.78125 = 0.457833 for x = +-1, 1 for x = 0, sum 1.915666 ->
    // [0.238994, 0.522011, 0.238994].
    let w = gaussian_kernel(3, 0.0);
    for (got, want) in w.iter().zip([0.238994f32, 0.522011, 0.238994]) {
        assert!((got - want).abs() < 2e-6, "{w:?}");
    }
    // The row [1, 2, 3] blurred along x, borders reflect-101 (x[-1] = x[1], x[3] = x[1]):
    // out0 = w0*2 + w1*1 + w0*2 = 1.477987, out1 = w0*1 + w1*2 + w0*3 = 2,
    // out2 = w0*2 + w1*3 + w0*2 = 2.522009.
    let mut g = Graph::new(Shape { h: 1, w: 3, c: 1 });
    g.add(
        "blur",
        Blur1d {
            axis: Axis::X,
            weights: w,
        },
        &[Graph::INPUT],
    )
    .unwrap();
    let x = Tensor::new(1, 3, 1, vec![1.0, 2.0, 3.0]);
    let want = Tensor::new(1, 3, 1, vec![1.477987, 2.0, 2.522009]);
    let got = check("blur by hand", &g, &[&x], RTOL, ATOL);
    assert_close("blur by hand", &got, &want, 1e-6, 1e-5);
}

/// A graph: map -> range -> focus mask.
fn mask_graph(h: usize, w: usize, larger: Larger, focus: f32, feather: f32) -> Graph {
    let mut g = Graph::new(Shape { h, w, c: 1 });
    let r = g.add("range", Range { larger }, &[Graph::INPUT]).unwrap();
    let op = FocusMask {
        larger,
        focus,
        feather,
    };
    g.add("mask", op, &[Graph::INPUT, r]).unwrap();
    g
}

#[test]
fn focus_mask_threshold_by_hand() {
    // Depth [1, 2, 4, 8] (larger = farther) -> inverse [1, .5, .25, .125]. Four values: the
    // 1st and 99th percentiles are the minimum and maximum (ranks 1 and 4), bins 0 and 1023,
    // so lo = .125 and hi = .125 + 1024/1024 * .875 = 1. Normalised: [1, .428571, .142857, 0].
    // focus .3: blurred (1) where below .3 -> [0, 0, 1, 1]; feather .2: clamp((.3 - t) / .2)
    // -> [0, 0, .785714, 1].
    let depth = Tensor::new(1, 4, 1, vec![1.0, 2.0, 4.0, 8.0]);
    let hard = check(
        "hard mask",
        &mask_graph(1, 4, Larger::Farther, 0.3, 0.0),
        &[&depth],
        0.0,
        0.0,
    );
    assert_eq!(hard.data, vec![0.0, 0.0, 1.0, 1.0]);
    let soft = check(
        "feathered mask",
        &mask_graph(1, 4, Larger::Farther, 0.3, 0.2),
        &[&depth],
        1e-5,
        1e-6,
    );
    assert_close(
        "feathered mask by hand",
        &soft,
        &Tensor::new(1, 4, 1, vec![0.0, 0.0, 0.785714, 1.0]),
        1e-5,
        1e-6,
    );
    // focus 0 blurs nothing, focus 1 everything.
    for (focus, want) in [(0.0, 0.0), (1.0, 1.0)] {
        let m = check(
            "edge focus",
            &mask_graph(1, 4, Larger::Farther, focus, 0.0),
            &[&depth],
            0.0,
            0.0,
        );
        assert!(
            m.data.iter().all(|&v| v == want),
            "focus {focus}: {:?}",
            m.data
        );
    }
}

#[test]
fn range_ignores_outliers_and_matches_reference() {
    // 1000 values 1..=1000 and one huge outlier (larger = nearer): the 99th percentile is
    // near 990, not 1e9.
    let mut v: Vec<f32> = (1..=1000).map(|i| i as f32).collect();
    v.push(1e9);
    let n = v.len();
    let mut g = Graph::new(Shape { h: 1, w: n, c: 1 });
    g.add(
        "range",
        Range {
            larger: Larger::Nearer,
        },
        &[Graph::INPUT],
    )
    .unwrap();
    let x = Tensor::new(1, n, 1, v);
    let r = check("range", &g, &[&x], 0.0, 0.0);
    // Every finite value but the outlier lies in bin 0 of [1, 1e9]: lo = 1 and hi is that
    // bin's upper edge, 1 + 1e9 / 1024, far below the outlier.
    assert_eq!(r.data[0], 1.0);
    assert!(r.data[1] < 1e9 / 500.0, "{:?}", r.data);
    // Random maps of odd sizes, both senses, and masks from them.
    let mut rng = Rng::new(4);
    for &(h, w) in &[(7, 13), (1, 1), (33, 5)] {
        for larger in [Larger::Nearer, Larger::Farther] {
            let mut m = random_tensor(&mut rng, h, w, 1);
            m.data.iter_mut().for_each(|v| *v = v.abs() + 0.1);
            let g = mask_graph(h, w, larger, 0.6, 0.15);
            check(&format!("mask {h}x{w} {larger:?}"), &g, &[&m], 1e-5, 1e-5);
        }
    }
}

#[test]
fn blend_matches_reference() {
    let mut rng = Rng::new(5);
    for &(h, w, c) in &[(5, 7, 3), (3, 2, 1)] {
        let mut g = Graph::new(Shape { h, w, c });
        let b = g.add_input(Shape { h, w, c });
        let m = g.add_input(Shape { h, w, c: 1 });
        g.add("blend", Blend, &[Graph::INPUT, b, m]).unwrap();
        let (x, y) = (
            random_tensor(&mut rng, h, w, c),
            random_tensor(&mut rng, h, w, c),
        );
        let mut t = random_tensor(&mut rng, h, w, 1);
        t.data.iter_mut().for_each(|v| *v = v.abs());
        check(&format!("blend {h}x{w}x{c}"), &g, &[&x, &y, &t], RTOL, ATOL);
    }
}

/// A 40x48 scene: a near square (inverse depth 1) at rows 10..22, columns 14..30 on a far
/// plane (0.1), a random photo, the effect with a 5x5 Gaussian.
fn scene(focus: f32) -> (Tensor, Tensor, Tensor) {
    let (h, w) = (40, 48);
    let mut rng = Rng::new(6);
    let mut photo = random_tensor(&mut rng, h, w, 3);
    photo
        .data
        .iter_mut()
        .for_each(|v| *v = (v.abs() * 255.0).round() / 255.0);
    let depth = Tensor::new(
        h,
        w,
        1,
        (0..h * w)
            .map(|i| {
                let (y, x) = (i / w, i % w);
                if (10..22).contains(&y) && (14..30).contains(&x) {
                    1.0
                } else {
                    0.1
                }
            })
            .collect(),
    );
    let mut g = Graph::new(Shape { h, w, c: 1 });
    let opts = BokehOptions {
        focus,
        kernel: 5,
        ..Default::default()
    };
    bokeh::append(&mut g, Size::new(w, h), Larger::Nearer, &opts).unwrap();
    let out = check("bokeh scene", &g, &[&depth, &photo], 1e-5, 1e-5);
    // The fully blurred photo, by the reference blur.
    let mut b = Graph::new(Shape { h, w, c: 3 });
    let k = gaussian_kernel(5, 0.0);
    let bx = b
        .add(
            "x",
            Blur1d {
                axis: Axis::X,
                weights: k.clone(),
            },
            &[Graph::INPUT],
        )
        .unwrap();
    b.add(
        "y",
        Blur1d {
            axis: Axis::Y,
            weights: k,
        },
        &[bx],
    )
    .unwrap();
    let blurred = b.run_cpu(&photo).unwrap();
    (photo, out, blurred)
}

#[test]
fn bokeh_keeps_the_near_square_and_blurs_the_far_plane() {
    let (photo, out, blurred) = scene(0.7);
    let (h, w) = (photo.h, photo.w);
    let mut far_checked = 0;
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let i = (y * w + x) * 3 + c;
                if (10..22).contains(&y) && (14..30).contains(&x) {
                    assert!(
                        (out.data[i] - photo.data[i]).abs() <= 1.0 / 255.0,
                        "near ({y},{x})"
                    );
                } else {
                    // Far pixels are the blurred photo (their mask is 1, whatever the
                    // neighbourhood the blur reads).
                    assert!(
                        (out.data[i] - blurred.data[i]).abs() <= 1.0 / 255.0,
                        "far ({y},{x})"
                    );
                    far_checked += 1;
                }
            }
        }
    }
    assert!(far_checked > 1000);
    let (photo, none, _) = scene(0.0);
    assert_close("focus 0 is the photo", &none, &photo, 0.0, 1.0 / 255.0);
    let (_, all, blurred) = scene(1.0);
    assert_close(
        "focus 1 is the blurred photo",
        &all,
        &blurred,
        0.0,
        1.0 / 255.0,
    );
}

#[test]
fn bokeh_command_writes_the_photo_and_mask_and_rejects_bad_options() {
    let (out, mask) = (tmp("bokeh.png"), tmp("mask.png"));
    let args = vec![
        "bokeh",
        "--model",
        "fastdepth",
        "--input",
        "data/images/nyu_indoor.png",
        "--output",
        out.to_str().unwrap(),
        "--mask",
        mask.to_str().unwrap(),
        "--kernel",
        "9",
    ];
    let (code, stdout, stderr) = wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("far side blurred"), "{stdout}");
    assert_eq!(image::image_dimensions(&out).unwrap(), (224, 224));
    assert_eq!(image::image_dimensions(&mask).unwrap(), (224, 224));
    // A given depth map at another resolution (resized to the photo on the GPU).
    let depth = tmp("depth.npy");
    let d: Vec<f32> = (0..56 * 56).map(|i| 1.0 + (i % 56) as f32).collect();
    std::fs::write(&depth, wgdepth::npy::to_bytes(&[56, 56], &d)).unwrap();
    let from_depth = tmp("bokeh_depth.png");
    let args = vec![
        "bokeh",
        "--input",
        "data/images/nyu_indoor.png",
        "--output",
        from_depth.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
        "--sense",
        "depth",
    ];
    let (code, stdout, stderr) = wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("bokeh from depth map"), "{stdout}");
    assert_eq!(image::image_dimensions(&from_depth).unwrap(), (224, 224));
    let never = tmp("never_bokeh.png");
    for (flag, value, needle) in [
        ("--kernel", "24", "--kernel 24 must be odd"),
        ("--focus", "1.5", "--focus 1.5 must be in [0, 1]"),
    ] {
        let (code, _, stderr) = wgdepth(&[
            "bokeh",
            "--input",
            "data/images/nyu_indoor.png",
            "--output",
            never.to_str().unwrap(),
            flag,
            value,
            "--cpu",
        ]);
        assert_eq!(code, 2, "{stderr}");
        assert!(
            stderr.contains(needle) && stderr.lines().count() == 1,
            "{stderr}"
        );
        assert!(!never.exists());
    }
}

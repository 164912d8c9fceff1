//! AR occlusion: the composite kernel against its CPU reference (odd sizes, a sprite partly
//! outside the photo, fractional alpha), a synthetic scene where the answer is known, and the
//! command's errors.

mod common;

use common::{assert_close, gpu, random_tensor, tmp, wgdepth, wgdepth_on_any};
use wgdepth::gpu::GpuGraph;
use wgdepth::graph::Graph;
use wgdepth::occlusion;
use wgdepth::rng::Rng;
use wgdepth::{Shape, Size, Tensor};

fn run(g: &Graph, inputs: &[&Tensor]) -> Tensor {
    let cpu = g.run_cpu_inputs(inputs).unwrap();
    if let Some(ctx) = gpu() {
        let got = GpuGraph::new(ctx, g).unwrap().run_inputs(inputs).unwrap();
        // One multiply-add per element: the same in f32 on both sides.
        assert_close("occlusion (GPU)", &got, &cpu, 1e-6, 1e-6);
    }
    cpu
}

#[test]
fn composite_matches_reference_with_clipping_and_alpha() {
    let mut rng = Rng::new(2);
    // (photo h, w, sprite h, w, anchor): inside, clipped on the left/top, and on the
    // right/bottom; a depth map at another resolution.
    for &(h, w, sh, sw, at, dh, dw) in &[
        (31, 45, 9, 7, (20, 15), 31, 45),
        (17, 13, 12, 10, (2, 5), 9, 7),
        (20, 22, 15, 15, (21, 19), 40, 44),
    ] {
        let mut scene = random_tensor(&mut rng, dh, dw, 1);
        scene.data.iter_mut().for_each(|v| *v = 2.0 + 2.0 * *v);
        let mut photo = random_tensor(&mut rng, h, w, 3);
        photo.data.iter_mut().for_each(|v| *v = v.abs());
        let mut sprite = random_tensor(&mut rng, sh, sw, 4);
        sprite.data.iter_mut().for_each(|v| *v = v.abs());
        let mut g = Graph::new(Shape { h: dh, w: dw, c: 1 });
        occlusion::append(&mut g, Size::new(w, h), Size::new(sw, sh), at, 2.0).unwrap();
        run(&g, &[&scene, &photo, &sprite]);
    }
}

#[test]
fn the_object_is_hidden_exactly_where_the_scene_is_nearer() {
    // A 30x40 scene: a near square (1 m) at rows 5..15, columns 10..20 on a far plane (5 m);
    // an opaque white 12x12 sprite standing at (16, 18), so covering rows 7..19 and columns
    // 10..22, at 3 m: behind the square, in front of the plane.
    let (h, w) = (30, 40);
    let near = |y: usize, x: usize| (5..15).contains(&y) && (10..20).contains(&x);
    let scene = Tensor::new(
        h,
        w,
        1,
        (0..h * w)
            .map(|i| if near(i / w, i % w) { 1.0 } else { 5.0 })
            .collect(),
    );
    let photo = Tensor::zeros(h, w, 3);
    let sprite = Tensor::new(12, 12, 4, vec![1.0; 12 * 12 * 4]);
    let mut g = Graph::new(Shape { h, w, c: 1 });
    let at = (16, 18);
    assert_eq!(occlusion::origin(Size::new(12, 12), at), (10, 7));
    occlusion::append(&mut g, Size::new(w, h), Size::new(12, 12), at, 3.0).unwrap();
    let out = run(&g, &[&scene, &photo, &sprite]);
    for y in 0..h {
        for x in 0..w {
            let on_sprite = (7..19).contains(&y) && (10..22).contains(&x);
            let want = if on_sprite && !near(y, x) { 1.0 } else { 0.0 };
            assert_eq!(out.at(y, x, 0), want, "({y}, {x})");
        }
    }
}

#[test]
fn occlude_needs_metres() {
    let out = tmp("never_occlude.png");
    let (code, _, stderr) = wgdepth(&[
        "occlude",
        "--model",
        "pydnet-v1",
        "--input",
        "data/images/table.png",
        "--at",
        "320,300",
        "--depth",
        "2",
        "--output",
        out.to_str().unwrap(),
        "--cpu",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("pydnet-v1's output is not in metres: pass --points"),
        "{stderr}"
    );
    assert!(!out.exists());
    let (code, _, stderr) = wgdepth(&[
        "occlude",
        "--input",
        "data/images/table.png",
        "--at",
        "here",
        "--depth",
        "2",
        "--output",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("'here' is not X,Y"), "{stderr}");
}

#[test]
fn occlude_runs_on_the_trained_fastdepth_and_with_points() {
    let out = tmp("occluded.png");
    let args = vec![
        "occlude",
        "--model",
        "fastdepth",
        "--input",
        "data/images/nyu_indoor.png",
        "--at",
        "150,200",
        "--depth",
        "2.5",
        "--output",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("metric output"), "{stdout}");
    assert_eq!(image::image_dimensions(&out).unwrap(), (224, 224));
    // pydnet-v1 with a scale-only fit from one point.
    let points = tmp("one_point.csv");
    std::fs::write(&points, "x,y,depth_m\n320,300,1.5\n").unwrap();
    let args = vec![
        "occlude",
        "--input",
        "data/images/table.png",
        "--at",
        "320,300",
        "--depth",
        "2",
        "--points",
        points.to_str().unwrap(),
        "--fit",
        "scale",
        "--output",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = wgdepth_on_any(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("fitted to 1 points"), "{stdout}");
}

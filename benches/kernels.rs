//! Every kernel at the shapes the two networks run it at (their default sizes): each
//! dispatch of each network timed alone, with an explicit wait for the GPU per iteration.
//! `cargo bench --bench kernels -- conv2d` filters by name; the adapter is the default one or
//! `WGDEPTH_ADAPTER`. `conv_kernel/...` times PyDNet's largest 3x3 layers (stride 1 and 2, a
//! concat) on each 3x3 kernel family (generic, px direct and with Winograd, plain px), so a
//! kernel change can be compared layer by layer.

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use wgdepth::bench::{bench_context, bench_input, kernel_infos};
use wgdepth::gpu::kernels::conv_px::Tile;
use wgdepth::gpu::kernels::depthwise_px;
use wgdepth::gpu::{ConvKernel, GpuGraph, GpuOptions};
use wgdepth::models::{self, Arch, LoadRequest};

fn kernels(c: &mut Criterion) {
    let Some(ctx) = bench_context() else { return };
    for arch in Arch::ALL {
        let model = models::load(&LoadRequest {
            arch: Some(arch),
            ..Default::default()
        })
        .unwrap();
        let gpu = GpuGraph::new(&ctx, &model.graph).unwrap();
        gpu.run(&bench_input(&model.graph)).unwrap(); // real activations in every buffer
        let mut group = c.benchmark_group(format!("{arch}/kernels"));
        for (i, k) in kernel_infos(&model.graph).iter().enumerate() {
            let [h, w, ch] = k.shape;
            group.bench_function(format!("{} {} {h}x{w}x{ch}", k.name, k.op), |b| {
                b.iter(|| gpu.run_dispatches(i..i + 1).unwrap())
            });
        }
        group.finish();
    }
}

fn conv_kernel_variants(c: &mut Criterion) {
    let Some(ctx) = bench_context() else { return };
    let arch = models::pydnet::ARCH;
    let model = models::load(&LoadRequest {
        arch: Some(arch),
        weights: models::synthetic_weights_path(arch),
        ..Default::default()
    })
    .unwrap();
    let layers = [
        "decoder/L1/estimator/build_estimator/disp-3",
        "decoder/L1/estimator/build_estimator/disp-4",
        "encoder/conv2a",
    ];
    let mut group = c.benchmark_group("conv_kernel");
    // The px family with its 3x3 stride-1 layers direct and as Winograd.
    let variants = [
        (ConvKernel::Generic, None),
        (ConvKernel::Px4, Some(false)),
        (ConvKernel::Px4, Some(true)),
        (ConvKernel::Px4Plain, None),
    ];
    for (variant, winograd) in variants {
        let opts = GpuOptions {
            conv_kernel: Some(variant),
            winograd,
            ..Default::default()
        };
        let gpu = GpuGraph::with_options(&ctx, &model.graph, opts).unwrap();
        gpu.run(&bench_input(&model.graph)).unwrap();
        for (i, k) in kernel_infos(&model.graph).iter().enumerate() {
            if layers.contains(&k.name.as_str()) {
                let shader = gpu.dispatches()[i].kernel;
                group.bench_function(format!("{variant:?} {} {shader}", k.name), |b| {
                    b.iter(|| gpu.run_dispatches(i..i + 1).unwrap())
                });
            }
        }
    }
    group.finish();
}

/// Each px conv tile and depthwise pixel count forced on layers of both networks that pick
/// different ones by default (stride 1 and 2, wide and small maps, 8 and 1 outputs), so a
/// selection rule can be checked layer by layer: `cargo bench --bench kernels -- tile/`.
fn tile_variants(c: &mut Criterion) {
    let Some(ctx) = bench_context() else { return };
    let cases: [(Arch, Option<&str>, &[&str]); 2] = [
        (
            models::pydnet::ARCH,
            Some("synthetic"),
            &[
                "decoder/L1/estimator/build_estimator/disp-4",
                "decoder/L1/estimator/build_estimator/disp-6",
                "decoder/L1/estimator/get_disp",
                "decoder/L5/estimator/build_estimator/disp-3",
                "encoder/conv2a",
                "encoder/conv6a",
                "encoder/conv6b",
                "decoder/L6/estimator/build_estimator/disp-3",
            ],
        ),
        (
            models::fastdepth::ARCH,
            None,
            &["conv3.3", "conv7.3", "decode_conv5.0.0", "conv13.0"],
        ),
    ];
    let mut group = c.benchmark_group("tile");
    for (arch, synthetic, layers) in cases {
        let model = models::load(&LoadRequest {
            arch: Some(arch),
            weights: synthetic.and_then(|_| models::synthetic_weights_path(arch)),
            ..Default::default()
        })
        .unwrap();
        let forced = Tile::ALL
            .iter()
            .map(|&t| (t.to_string(), Some(t), None))
            .chain(
                depthwise_px::pixel_counts()
                    .into_iter()
                    .map(|px| (format!("dw{px}"), None, Some(px))),
            );
        for (label, conv_tile, depthwise_pixels) in forced {
            let opts = GpuOptions {
                conv_kernel: Some(ConvKernel::Px4),
                conv_tile,
                depthwise_pixels,
                ..Default::default()
            };
            let gpu = GpuGraph::with_options(&ctx, &model.graph, opts).unwrap();
            gpu.run(&bench_input(&model.graph)).unwrap();
            for (i, d) in gpu.dispatches().iter().enumerate() {
                let is_depthwise = d.kernel.starts_with("depthwise_px");
                let relevant = if depthwise_pixels.is_some() {
                    is_depthwise
                } else {
                    d.kernel.starts_with("conv2d_px")
                };
                if layers.contains(&d.name.as_str()) && relevant {
                    group.bench_function(format!("{label} {} {}", d.name, d.kernel), |b| {
                        b.iter(|| gpu.run_dispatches(i..i + 1).unwrap())
                    });
                }
            }
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = kernels, conv_kernel_variants, tile_variants
}
criterion_main!(benches);

//! Per-kernel GPU timing, `wgdepth bench --json` and `wgdepth profile --trace`: times are
//! positive, add up to the frame, fit inside the CPU-measured latency, and every dispatch of
//! every frame appears in the outputs.

mod common;

use common::{tmp, wgdepth};

use std::path::Path;
use std::time::Instant;

use wgdepth::Size;
use wgdepth::bench;
use wgdepth::gpu::GpuGraph;
use wgdepth::gpu::profiler::TimingMode;
use wgdepth::models::{self, Arch, fastdepth, pydnet};

fn small(arch: Arch) -> models::LoadedModel {
    let size = if arch.size_multiple() == 64 {
        Size::new(256, 128)
    } else {
        Size::new(96, 64)
    };
    common::load(arch, size)
}

#[test]
fn kernel_times_are_positive_and_add_up_to_the_frame() {
    let Some(ctx) = common::gpu() else { return };
    if !ctx.has_timestamps() {
        eprintln!("adapter has no timestamps; the CPU-only fallback is all there is to test");
        return;
    }
    let modes: Vec<TimingMode> = [TimingMode::InsidePass, TimingMode::PassPerKernel]
        .into_iter()
        .filter(|&m| {
            m != TimingMode::InsidePass || TimingMode::best(ctx.features) == TimingMode::InsidePass
        })
        .collect();
    for arch in Arch::ALL {
        let model = small(arch);
        let gpu = GpuGraph::new(ctx, &model.graph).unwrap();
        let input = bench::bench_input(&model.graph);
        gpu.run(&input).unwrap();
        for &mode in &modes {
            let profiler = gpu.profiler(Some(mode));
            let t = Instant::now();
            let (_, timing) = gpu.run_profiled(&input, &profiler).unwrap();
            let wall_ns = t.elapsed().as_secs_f64() * 1e9;
            let timing = timing.expect("timestamps");
            assert_eq!(timing.kernels_ns.len(), model.graph.nodes.len());
            for (i, &ns) in timing.kernels_ns.iter().enumerate() {
                assert!(
                    ns > 0.0,
                    "{arch} {mode:?}: dispatch {i} ({}) took {ns} ns",
                    model.graph.nodes[i].name
                );
            }
            let sum: f64 = timing.kernels_ns.iter().sum();
            // Margin: the kernels cover at least 70% of the frame (the rest is pass
            // boundaries) and never more than the frame plus 1% of clock rounding.
            assert!(
                sum <= timing.frame_ns * 1.01 && sum >= timing.frame_ns * 0.7,
                "{arch} {mode:?}: sum of kernels {sum} ns vs frame {} ns",
                timing.frame_ns
            );
            // GPU time must fit inside the CPU-measured submit-to-readback time, which checks
            // the timestamp period too.
            assert!(
                timing.frame_ns < wall_ns,
                "{arch} {mode:?}: GPU frame {} ns > wall {wall_ns} ns",
                timing.frame_ns
            );
        }
    }
}

#[test]
fn bench_json_has_the_documented_schema_and_every_dispatch() {
    let Some(ctx) = common::gpu() else { return };
    for (arch, size) in [(pydnet::ARCH, "256x128"), (fastdepth::ARCH, "96x64")] {
        let json_path = tmp(&format!("{arch}.json"));
        let (code, stdout, stderr) = wgdepth(&[
            "bench",
            "--model",
            arch.name(),
            "--size",
            size,
            "--runs",
            "3",
            "--warmup",
            "1",
            "--json",
            json_path.to_str().unwrap(),
            "--cpu-runs",
            "2",
        ]);
        assert_eq!(code, 0, "{stderr}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
        for key in [
            "adapter",
            "model",
            "size",
            "gmac",
            "load_ms",
            "first_ms",
            "first_compile_ms",
            "e2e_ms",
            "gpu_ms",
            "fps",
            "kernels",
        ] {
            assert!(v.get(key).is_some(), "{arch}: key {key} missing");
        }
        assert_eq!(v["model"], arch.name());
        assert_eq!(v["cpu_reference_ms"]["runs"], 2, "{arch}: {v}");
        assert!(v["cpu_reference_ms"]["median"].as_f64().unwrap() > 0.0);
        assert!(v["cpu_paired_gpu_ms"]["median"].as_f64().unwrap() > 0.0);
        assert!(stdout.contains("CPU ref      median"), "{stdout}");
        assert!(
            v["e2e_ms"]["median"].as_f64().unwrap() > 0.0 && v["e2e_ms"]["p90"].as_f64().is_some()
        );
        let model = small(arch);
        let kernels = v["kernels"].as_array().unwrap();
        assert_eq!(
            kernels.len(),
            model.graph.nodes.len(),
            "{arch}: one row per dispatch"
        );
        let mut names: Vec<&str> = kernels
            .iter()
            .map(|k| k["name"].as_str().unwrap())
            .collect();
        let mut want: Vec<&str> = model.graph.nodes.iter().map(|n| n.name.as_str()).collect();
        names.sort_unstable();
        want.sort_unstable();
        assert_eq!(names, want);
        let macs: u64 = kernels.iter().map(|k| k["macs"].as_u64().unwrap()).sum();
        assert_eq!(macs, model.graph.macs());
        for k in kernels {
            for key in ["op", "shape", "bytes", "median_us", "gflops"] {
                assert!(k.get(key).is_some(), "{arch}: kernel key {key} missing");
            }
            assert!(!k["shader"].as_str().unwrap().is_empty(), "{arch}: {k}");
        }
        if ctx.has_timestamps() {
            assert!(v["gpu_ms"]["median"].as_f64().unwrap() > 0.0);
            assert!(
                kernels
                    .iter()
                    .all(|k| k["median_us"].as_f64().unwrap() > 0.0)
            );
        }
        assert!(
            stdout.contains("sum of kernel medians") && stdout.contains("profiling    on:"),
            "{stdout}"
        );
    }
}

#[test]
fn trace_has_one_gpu_slice_per_kernel_per_frame() {
    let Some(ctx) = common::gpu() else { return };
    if !ctx.has_timestamps() {
        return;
    }
    let path = tmp("trace.json");
    let frames = 3;
    let (code, _, stderr) = wgdepth(&[
        "profile",
        "--model",
        "fastdepth",
        "--size",
        "96x64",
        "--frames",
        "3",
        "--trace",
        path.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(&path)).unwrap()).unwrap();
    let events = v["traceEvents"].as_array().unwrap();
    let model = small(fastdepth::ARCH);
    let n = model.graph.nodes.len();
    let gpu: Vec<&serde_json::Value> = events
        .iter()
        .filter(|e| e["ph"] == "X" && e["tid"] == 2)
        .collect();
    assert_eq!(gpu.len(), frames * n, "one GPU slice per kernel per frame");
    for f in 0..frames {
        let names: Vec<&str> = gpu
            .iter()
            .filter(|e| e["args"]["frame"] == f)
            .map(|e| e["name"].as_str().unwrap())
            .collect();
        let want: Vec<&str> = model.graph.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, want, "frame {f} slices in dispatch order");
    }
    for e in &gpu {
        assert!(e["dur"].as_f64().unwrap() > 0.0 && e["ts"].as_f64().unwrap() >= 0.0);
    }
    let cpu: Vec<&str> = events
        .iter()
        .filter(|e| e["ph"] == "X" && e["tid"] == 1)
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    assert_eq!(cpu.len(), 3 * frames);
    assert!(
        ["upload", "encode+submit", "wait+readback"]
            .iter()
            .all(|s| cpu.contains(s))
    );
}

#[test]
fn bench_without_timestamps_says_so_and_falls_back_to_cpu_timing() {
    let Some(_) = common::gpu() else { return };
    let json_path = tmp("cpu_only.json");
    let (code, stdout, stderr) = wgdepth(&[
        "bench",
        "--model",
        "fastdepth",
        "--size",
        "64x64",
        "--runs",
        "2",
        "--warmup",
        "0",
        "--timing",
        "cpu",
        "--no-roofline",
        "--json",
        json_path.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("no GPU timestamps") && stdout.contains("GPU time     unavailable"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert!(v["gpu_ms"]["median"].is_null());
    assert!(v["e2e_ms"]["median"].as_f64().unwrap() > 0.0);
}

#[test]
fn roofline_measures_both_roofs_and_the_dispatch_floor() {
    let Some(ctx) = common::gpu() else { return };
    let r = wgdepth::gpu::roofline::measure(ctx).unwrap();
    assert!(
        r.gflops > 0.0 && r.gflops.is_finite(),
        "FMA roof {}",
        r.gflops
    );
    assert!(r.gbps > 0.0 && r.gbps.is_finite(), "copy roof {}", r.gbps);
    // The floor is timed between dispatches, so it exists exactly where timestamps do; a
    // 1 KiB copy takes more than nothing and far less than a second on any adapter.
    match (ctx.has_timestamps(), r.dispatch_us) {
        (true, Some(us)) => assert!(us > 0.0 && us < 1e6, "dispatch floor {us} us"),
        (false, None) => {}
        (t, f) => panic!("timestamps {t} but dispatch floor {f:?}"),
    }
}

/// `wgdepth shaders --compile`'s timing: every kernel asked for is created and dispatched, and
/// each time is a real duration.
#[test]
fn compile_times_time_each_kernel_apart() {
    let Some(ctx) = common::gpu() else { return };
    use wgdepth::gpu::kernels::{conv, resize};
    let kernels = [&conv::GENERIC, &resize::SCALAR];
    let mut seen = Vec::new();
    let times =
        wgdepth::gpu::compile::compile_times(ctx, &kernels, |t| seen.push(t.kernel)).unwrap();
    assert_eq!(seen, ["conv2d", "resize"]);
    for t in &times {
        assert!(t.create_ms > 0.0 && t.first_dispatch_ms >= 0.0, "{t:?}");
        assert!(t.lines > 20, "{t:?}: the complete source");
    }
    let table = wgdepth::gpu::compile::table(&times);
    assert!(
        table.lines().last().unwrap().starts_with("total"),
        "{table}"
    );
}

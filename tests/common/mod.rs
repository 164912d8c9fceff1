//! Helpers shared by the integration tests: the GPU context (a failure, not a skip, in CI),
//! deterministic random tensors, and an element-wise comparison that names the worst element.
#![allow(dead_code)]

#[cfg(not(target_arch = "wasm32"))]
use std::sync::OnceLock;

use wgdepth::Tensor;
use wgdepth::gpu::ConvWeightLoads;
use wgdepth::gpu::GpuContext;
#[cfg(not(target_arch = "wasm32"))]
use wgdepth::gpu::GpuOptions;
#[cfg(not(target_arch = "wasm32"))]
use wgdepth::graph::Graph;
use wgdepth::rng::Rng;

/// This test thread's GPU context, or `None` (with a note on stderr) when this machine has no
/// adapter. With `CI=true` a missing adapter panics: CI must never silently skip GPU tests.
///
/// A test binary opens `WGDEPTH_TEST_DEVICES` devices (default 2) and hands them to its test
/// threads in turn: lavapipe compiles a shader at its first dispatch on the device's queue
/// thread, so two threads on one device compile one after the other (docs/testing.md).
#[cfg(not(target_arch = "wasm32"))]
pub fn gpu() -> Option<&'static GpuContext> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static CTX: OnceLock<Vec<Option<GpuContext>>> = OnceLock::new();
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    thread_local! {
        static SLOT: usize = NEXT.fetch_add(1, Ordering::Relaxed);
    }
    let all = CTX.get_or_init(|| {
        let n: usize = std::env::var("WGDEPTH_TEST_DEVICES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(2)
            .max(1);
        (0..n).map(|_| open()).collect()
    });
    all[SLOT.with(|s| *s) % all.len()].as_ref()
}

#[cfg(not(target_arch = "wasm32"))]
fn open() -> Option<GpuContext> {
    match GpuContext::new(None) {
        Ok(ctx) => {
            eprintln!("GPU tests run on: {}", ctx.describe());
            // CI names the adapter it installed, so a run on anything else fails loudly.
            if let Ok(want) = std::env::var("WGDEPTH_EXPECT_ADAPTER") {
                assert!(
                    ctx.info.name.to_lowercase().contains(&want.to_lowercase()),
                    "WGDEPTH_EXPECT_ADAPTER={want} but the tests got {}",
                    ctx.describe()
                );
            }
            Some(ctx)
        }
        Err(e) => {
            if std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") {
                panic!("CI=true but no GPU adapter is available: {e}");
            }
            eprintln!("SKIPPING GPU test: {e}");
            None
        }
    }
}

/// A random tensor with values in [-1, 1).
pub fn random_tensor(rng: &mut Rng, h: usize, w: usize, c: usize) -> Tensor {
    Tensor::new(h, w, c, rng.vec(h * w * c, 1.0))
}

/// Asserts `|got - want| <= atol + rtol * |want|` for every element, naming the worst one.
pub fn assert_close(what: &str, got: &Tensor, want: &Tensor, rtol: f32, atol: f32) {
    assert_eq!(got.shape(), want.shape(), "{what}: shape");
    let mut worst: Option<(usize, f32)> = None;
    let mut bad = 0usize;
    for (i, (&g, &w)) in got.data.iter().zip(&want.data).enumerate() {
        let err = (g - w).abs();
        let allowed = atol + rtol * w.abs();
        let excess = if err.is_nan() {
            f32::INFINITY
        } else {
            err - allowed
        };
        if excess > 0.0 {
            bad += 1;
            if worst.is_none_or(|(_, e)| excess > e) {
                worst = Some((i, excess));
            }
        }
    }
    if let Some((i, _)) = worst {
        let c = want.c;
        let (pix, ch) = (i / c, i % c);
        panic!(
            "{what}: {bad} of {} elements outside rtol {rtol} atol {atol}; worst at index {i} (y {}, x {}, c {ch}): got {}, want {}",
            want.data.len(),
            pix / want.w,
            pix % want.w,
            got.data[i],
            want.data[i]
        );
    }
}

/// Runs `graph` on the GPU (when there is one) and on the CPU, and compares every element.
#[cfg(not(target_arch = "wasm32"))]
pub fn gpu_matches_cpu(what: &str, graph: &Graph, input: &Tensor, rtol: f32, atol: f32) {
    gpu_matches_cpu_with(what, graph, input, rtol, atol, GpuOptions::default());
}

/// As [`gpu_matches_cpu`] with forced kernel choices.
#[cfg(not(target_arch = "wasm32"))]
pub fn gpu_matches_cpu_with(
    what: &str,
    graph: &Graph,
    input: &Tensor,
    rtol: f32,
    atol: f32,
    options: GpuOptions,
) {
    let Some(ctx) = gpu() else { return };
    let want = graph.run_cpu(input).unwrap();
    let gg = wgdepth::gpu::GpuGraph::with_options(ctx, graph, options).unwrap();
    let got = gg.run(input).unwrap();
    assert_close(what, &got, &want, rtol, atol);
}

/// The conv weight-loading variants this adapter can run: per-invocation always, subgroup
/// loads where the adapter has a usable fixed subgroup size.
pub fn conv_weight_variants(ctx: &GpuContext) -> Vec<ConvWeightLoads> {
    let mut v = vec![ConvWeightLoads::PerInvocation];
    if ctx
        .fixed_subgroup_size()
        .is_some_and(ConvWeightLoads::supports)
    {
        v.push(ConvWeightLoads::Subgroup);
    }
    v
}

/// A request for `arch` on its bundled synthetic weights (the trained ones are the default
/// where a network has them; these tests pin exact arithmetic on synthetic weights).
pub fn synthetic(arch: wgdepth::models::Arch) -> wgdepth::models::LoadRequest {
    wgdepth::models::LoadRequest {
        arch: Some(arch),
        weights: Some(wgdepth::models::synthetic_weights_path(arch).expect("synthetic weights")),
        ..Default::default()
    }
}

/// `arch` at `size` on its default weights (the trained ones where the network has them).
/// The test adapter where it offers SHADER_F16 (for `--precision f16`); `None`, with a
/// note, elsewhere, except in CI (`CI=true`), whose lavapipe offers it: there it fails.
#[cfg(not(target_arch = "wasm32"))]
pub fn gpu_with_f16() -> Option<&'static GpuContext> {
    let ctx = gpu()?;
    if ctx.features.contains(wgpu::Features::SHADER_F16) {
        return Some(ctx);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{}: no SHADER_F16 in CI, where lavapipe offers it",
        ctx.describe()
    );
    eprintln!("{}: no SHADER_F16, f16 not tested", ctx.describe());
    None
}

pub fn load(arch: wgdepth::models::Arch, size: wgdepth::Size) -> wgdepth::models::LoadedModel {
    wgdepth::models::load(&wgdepth::models::LoadRequest {
        arch: Some(arch),
        size: Some(size),
        ..Default::default()
    })
    .unwrap()
}

/// A fresh path under this test process's temp directory.
pub fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wgdepth-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Runs the wgdepth binary with `args` on the GPU where this machine has one, else with
/// `--cpu` (in CI a missing adapter has already failed in [`gpu`]).
#[cfg(not(target_arch = "wasm32"))]
pub fn wgdepth_on_any(args: &[&str]) -> (i32, String, String) {
    let mut args = args.to_vec();
    if gpu().is_none() {
        args.push("--cpu");
    }
    wgdepth(&args)
}

/// Runs the wgdepth binary in the crate root; returns (exit code, stdout, stderr without
/// lavapipe's harmless XDG_RUNTIME_DIR warning).
pub fn wgdepth(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wgdepth"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .collect::<Vec<_>>()
        .join("\n");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr,
    )
}

/// The fill of the synthetic-weight files (`tests/data/onnx/torch_exports.py`,
/// `tests/data/pth/monodepth2_release.py`): element `i` of tensor `name` is
/// `offset + scale * (2u - 1)`, u from splitmix64 of the name's FNV-1a hash, in f32.
pub fn fill(name: &str, count: usize, scale: f32, offset: f32) -> Vec<f32> {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3);
    }
    (0..count as u64)
        .map(|i| {
            let mut z = h.wrapping_add((i + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            let u = (z >> 40) as f32 * 2f32.powi(-24);
            offset + scale * (2.0 * u - 1.0)
        })
        .collect()
}

/// A file a generator wrote, rebuilt from what is committed of it: `SKEL` (the file with its
/// filled tensors cut out) and `META` (its length and SHA-256, and per hole the byte offset,
/// tensor, element count, scale and offset of its [`fill`], in f32 little-endian). Panics
/// where the SHA-256 differs, so a test reads the very bytes the generator wrote.
pub fn unskeleton(skel: &std::path::Path, meta: &std::path::Path) -> Vec<u8> {
    let read =
        |p: &std::path::Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let skeleton = read(skel);
    let meta: serde_json::Value = serde_json::from_slice(&read(meta)).unwrap();
    let mut out = Vec::with_capacity(meta["bytes"].as_u64().unwrap() as usize);
    let mut from = 0;
    for hole in meta["holes"].as_array().unwrap() {
        let at = hole[0].as_u64().unwrap() as usize;
        let (tensor, n) = (
            hole[1].as_str().unwrap(),
            hole[2].as_u64().unwrap() as usize,
        );
        let (scale, offset) = (
            hole[3].as_f64().unwrap() as f32,
            hole[4].as_f64().unwrap() as f32,
        );
        let take = at - out.len();
        out.extend_from_slice(&skeleton[from..from + take]);
        from += take;
        for v in fill(tensor, n, scale, offset) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend_from_slice(&skeleton[from..]);
    assert_eq!(
        wgdepth::import::sha256_hex(&out),
        meta["sha256"].as_str().unwrap(),
        "{}: rebuilt file differs from the generator's",
        skel.display()
    );
    out
}

/// The byte offset of tensor `name`'s hole in an [`unskeleton`] `META` file.
pub fn hole_offset(meta: &std::path::Path, name: &str) -> usize {
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(meta).unwrap()).unwrap();
    let hole = meta["holes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| h[1] == name)
        .unwrap_or_else(|| panic!("no hole for {name}"));
    hole[0].as_u64().unwrap() as usize
}

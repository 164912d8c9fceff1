//! The browser build in a real browser: `cargo test --target wasm32-unknown-unknown --test web`
//! with wasm-bindgen-test-runner driving headless Chromium (WebGPU on SwiftShader; see
//! `.ci/test`). Every network on the page's WebGPU device against the native CPU
//! reference of the same graph (`tests/data/web/`, kept true by `tests/web_references.rs`),
//! and the trained PyDNet on a bundled photo against the native GPU output.

#![cfg(target_arch = "wasm32")]

mod common;
mod web_cases;

use wasm_bindgen_test::*;
use wgdepth::gpu::{GpuContext, GpuGraph, GpuOptions};
use wgdepth::models::Arch;
use wgdepth::{Tensor, npy};

wasm_bindgen_test_configure!(run_in_browser);

/// The native references, embedded (the browser has no filesystem).
const SYNTHETIC: [(&str, &[u8]); 4] = [
    (
        "pydnet-v1",
        include_bytes!("data/web/pydnet-v1_synthetic_64x64_cpu.npy"),
    ),
    (
        "pydnet",
        include_bytes!("data/web/pydnet_synthetic_64x64_cpu.npy"),
    ),
    (
        "fastdepth",
        include_bytes!("data/web/fastdepth_synthetic_64x64_cpu.npy"),
    ),
    (
        "pydnet-kitti",
        include_bytes!("data/web/pydnet-kitti_synthetic_64x64_cpu.npy"),
    ),
];

const TRAINED: &[u8] = include_bytes!("data/web/pydnet-v1_table_320x256_gpu.npy");

fn tensor(bytes: &[u8], what: &str) -> Tensor {
    let (s, v) = npy::parse_f32(bytes, std::path::Path::new(what)).unwrap();
    Tensor::new(s[0], s[1], s[2], v)
}

fn max_abs(t: &Tensor) -> f32 {
    t.data.iter().fold(0.0, |m, v| m.max(v.abs()))
}

async fn context() -> GpuContext {
    let ctx = GpuContext::request(None)
        .await
        .expect("the browser offers no WebGPU adapter");
    console_log!("browser tests run on: {}", ctx.describe());
    assert_eq!(
        ctx.info.backend,
        wgpu::Backend::BrowserWebGpu,
        "{}",
        ctx.describe()
    );
    ctx
}

#[wasm_bindgen_test]
async fn every_network_on_webgpu_matches_the_native_cpu_reference() {
    let ctx = context().await;
    assert!(
        ctx.fixed_subgroup_size().is_none(),
        "the web device must not have been given subgroups it cannot use"
    );
    let input = web_cases::synthetic_input();
    for arch in Arch::ALL {
        let (_, bytes) = SYNTHETIC.iter().find(|(n, _)| *n == arch.name()).unwrap();
        let want = tensor(bytes, &web_cases::synthetic_reference(arch));
        let graph = web_cases::synthetic_graph(arch);
        // The CPU reference compiled to wasm computes the native bits.
        let cpu = graph.run_cpu(&input).unwrap();
        assert!(
            cpu.data
                .iter()
                .zip(&want.data)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{arch}: the wasm CPU reference differs from the native one"
        );
        let gpu = GpuGraph::create_async(&ctx, &graph, GpuOptions::default())
            .await
            .unwrap();
        let got = gpu.run_async(&input).await.unwrap();
        // As tests/networks.rs for whole networks: rtol 1e-3, atol 1e-4 of the maximum.
        common::assert_close(
            &format!("{arch} on WebGPU vs the native CPU reference"),
            &got,
            &want,
            1e-3,
            1e-4 * max_abs(&want),
        );
    }
}

#[wasm_bindgen_test]
async fn the_trained_pydnet_on_a_bundled_photo_matches_the_native_gpu_output() {
    let ctx = context().await;
    let graph = web_cases::trained_graph();
    let gpu = GpuGraph::create_async(&ctx, &graph, GpuOptions::default())
        .await
        .unwrap();
    let got = gpu.run_async(&web_cases::trained_input()).await.unwrap();
    let want = tensor(TRAINED, web_cases::TRAINED_REFERENCE);
    common::assert_close(
        "pydnet-v1 on table.png, WebGPU vs native GPU",
        &got,
        &want,
        1e-4,
        1e-4 * max_abs(&want),
    );
}

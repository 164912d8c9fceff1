//! The references of the browser tests (`tests/web.rs`), computed natively and kept in
//! `tests/data/web/`: each synthetic network's CPU reference on the shared input, bit for bit,
//! and the trained PyDNet's native GPU output on a bundled photo. This test fails when the
//! native build no longer computes what the files hold (so the browser is always compared
//! with today's native numbers); `WGDEPTH_WRITE_WEB_REFERENCES=1` rewrites them.

mod common;
mod web_cases;

use std::path::{Path, PathBuf};

use wgdepth::gpu::GpuGraph;
use wgdepth::models::Arch;
use wgdepth::{Tensor, npy};

fn path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn write() -> bool {
    std::env::var("WGDEPTH_WRITE_WEB_REFERENCES").is_ok_and(|v| v == "1")
}

fn kept(rel: &str) -> Tensor {
    let (shape, v) = npy::read_f32(&path(rel)).unwrap();
    Tensor::new(shape[0], shape[1], shape[2], v)
}

fn save(rel: &str, t: &Tensor) {
    std::fs::write(path(rel), npy::to_bytes(&[t.h, t.w, t.c], &t.data)).unwrap();
}

#[test]
fn the_synthetic_references_are_the_native_cpu_outputs_bit_for_bit() {
    let input = web_cases::synthetic_input();
    for arch in Arch::ALL {
        let rel = web_cases::synthetic_reference(arch);
        let out = web_cases::synthetic_graph(arch).run_cpu(&input).unwrap();
        if write() {
            save(&rel, &out);
        }
        let want = kept(&rel);
        assert_eq!(out.shape(), want.shape(), "{arch}");
        let same = out
            .data
            .iter()
            .zip(&want.data)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{arch}: the CPU reference no longer gives {rel}");
    }
}

#[test]
fn the_trained_reference_is_the_native_gpu_output() {
    let Some(ctx) = common::gpu() else { return };
    let graph = web_cases::trained_graph();
    let out = GpuGraph::new(ctx, &graph)
        .unwrap()
        .run(&web_cases::trained_input())
        .unwrap();
    if write() {
        save(web_cases::TRAINED_REFERENCE, &out);
    }
    let want = kept(web_cases::TRAINED_REFERENCE);
    // Another adapter sums in another order: f32 noise over 40 layers, as in tests/trained.rs.
    let max = want.data.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    common::assert_close("trained reference", &out, &want, 1e-4, 1e-4 * max);
}

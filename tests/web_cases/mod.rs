//! The cases the browser tests run (`tests/web.rs`, wasm32 in headless Chromium), shared with
//! the native test that writes and checks their references (`tests/web_references.rs`): the
//! same graphs on the same inputs, so the browser's WebGPU output is compared with what the
//! native build computes.

#![allow(dead_code)]

use wgdepth::graph::Graph;
use wgdepth::models::{self, Arch, LoadRequest};
use wgdepth::rng::Rng;
use wgdepth::weights::WeightFile;
use wgdepth::{Size, Tensor, image_io};

/// Size of the synthetic-weight networks (a multiple of every network's size rule).
pub const SYNTH_SIZE: Size = Size::new(64, 64);

/// The trained PyDNet's size in the browser test (SwiftShader is slow).
pub const TRAINED_SIZE: Size = Size::new(320, 256);

/// The trained PyDNet the browser test runs: the bundled default network.
pub const TRAINED_WEIGHTS: &[u8] = include_bytes!("../../weights/optimized_pydnet++.tflite");

/// Its file name (which says how to read it).
pub const TRAINED_NAME: &str = "optimized_pydnet++.tflite";

/// The bundled photo it runs on.
pub const PHOTO: &[u8] = include_bytes!("../../data/images/table.png");

/// The reference of the trained case: the native GPU output.
pub const TRAINED_REFERENCE: &str = "tests/data/web/pydnet-v1_table_320x256_gpu.npy";

/// Where the native CPU output of `arch`'s synthetic case is kept.
pub fn synthetic_reference(arch: Arch) -> String {
    format!("tests/data/web/{}_synthetic_64x64_cpu.npy", arch.name())
}

/// `arch` with its synthetic weights (seed 2026, as `synth-weights`) at [`SYNTH_SIZE`].
pub fn synthetic_graph(arch: Arch) -> Graph {
    let (tensors, metadata) = arch.synthetic_weights(2026);
    let file = WeightFile::from_tensors("synthetic", tensors, metadata);
    let config = models::resolve_config(&file, arch, Some(SYNTH_SIZE), None, None).unwrap();
    arch.build(&file, &config).unwrap()
}

/// A deterministic image in [0, 1) at [`SYNTH_SIZE`].
pub fn synthetic_input() -> Tensor {
    let mut rng = Rng::new(11);
    let n = SYNTH_SIZE.w * SYNTH_SIZE.h * 3;
    Tensor::new(
        SYNTH_SIZE.h,
        SYNTH_SIZE.w,
        3,
        (0..n).map(|_| rng.unit()).collect(),
    )
}

/// The trained PyDNet at [`TRAINED_SIZE`], loaded from bytes as the page loads it.
pub fn trained_graph() -> Graph {
    let req = LoadRequest {
        arch: Some(models::pydnet_v1::ARCH),
        size: Some(TRAINED_SIZE),
        ..Default::default()
    };
    models::load_bytes(TRAINED_WEIGHTS, TRAINED_NAME, &req)
        .unwrap()
        .graph
}

/// The bundled photo at [`TRAINED_SIZE`], as `wgdepth run` makes the network's input.
pub fn trained_input() -> Tensor {
    let photo = image_io::photo_from_bytes(PHOTO, std::path::Path::new("table.png")).unwrap();
    image_io::resized(&photo, TRAINED_SIZE)
}

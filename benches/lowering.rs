//! Each bundled `.tflite` network at its default size on its structural builder's graph (A)
//! and lowered op by op through `tflite::to_onnx` and the ONNX lowering (B), frames
//! interleaved ABBA in one sitting so drift hits both alike; prints each side's median and the
//! ratio B/A. The two graphs are the same kernels by construction (`tests/onnx.rs` checks it),
//! so the ratio should be 1 within noise. `cargo bench --bench lowering [-- PAIRS]`; the
//! adapter is the default one or `WGDEPTH_ADAPTER`.

use wgdepth::bench::{abba, bench_context, bench_input};
use wgdepth::gpu::GpuGraph;
use wgdepth::import::onnx::lower;
use wgdepth::import::tflite::{Graph as Tflite, to_onnx::to_onnx};
use wgdepth::models::{self, LoadRequest, fastdepth, pydnet_kitti, pydnet_v1};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let Some(ctx) = bench_context() else { return };
    // `cargo bench` passes `--bench`; a number among the arguments is the pair count.
    let pairs = std::env::args()
        .find_map(|a| a.parse::<usize>().ok())
        .unwrap_or(20);
    let networks = [
        (pydnet_v1::ARCH, Some("PSD/resize_images/ResizeBilinear")),
        (fastdepth::ARCH, None),
        (pydnet_kitti::ARCH, None),
    ];
    for (arch, output) in networks {
        let req = LoadRequest {
            arch: Some(arch),
            ..Default::default()
        };
        let loaded = models::load(&req).unwrap();
        let (structural, size) = (loaded.graph, loaded.config.size);
        let path = models::bundled_weights_path(arch);
        let name = path.display().to_string();
        let bytes = std::fs::read(&path).unwrap();
        let model = to_onnx(&Tflite::parse(&bytes, &name).unwrap(), output).unwrap();
        let generic = lower::lower(&model, None).unwrap().graph;
        let a = GpuGraph::new(&ctx, &structural).unwrap();
        let b = GpuGraph::new(&ctx, &generic).unwrap();
        let input = bench_input(&structural);
        // The first frames compile every pipeline; not timed.
        a.run(&input).unwrap();
        b.run(&input).unwrap();
        let (ta, tb) = abba(pairs, |generic| {
            let gpu = if generic { &b } else { &a };
            gpu.run(&input).map(|_| ())
        })
        .unwrap();
        let (ma, mb) = (median(ta), median(tb));
        println!(
            "{arch} {size}: structural {ma:.2} ms, generic {mb:.2} ms, generic/structural {:.3} ({} kernels each, {pairs} pairs, ABBA)",
            mb / ma,
            structural.nodes.len(),
        );
    }
}

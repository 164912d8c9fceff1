//! `wgdepth bench` and `wgdepth profile`: steady-state latency with profiling off and on,
//! per-kernel GPU times from timestamps, each kernel's place under the roofline ([`report`]),
//! and a Chrome trace of whole frames ([`trace`]).

pub mod report;
pub mod soak;
pub mod stats;
pub mod trace;

pub use report::{BenchReport, KernelInfo, KernelRow, kernel_infos};
pub use stats::{median, percentile};
pub use trace::trace;

use web_time::Instant;

use crate::error::{Error, Result};
use crate::gpu::profiler::{FrameTiming, Profiler, TimingMode};
use crate::gpu::roofline::Roofline;
use crate::gpu::{GpuContext, GpuGraph, GpuOptions};
use crate::graph::Graph;
use crate::models::LoadedModel;
use crate::rng::Rng;
use crate::tensor::Tensor;

/// Benchmark settings.
#[derive(Clone, Copy, Debug)]
pub struct BenchOptions {
    /// Timed runs (each of: profiling off, profiling on).
    pub runs: usize,
    /// Untimed runs first.
    pub warmup: usize,
    /// Force a timing mode (default: the best the adapter offers).
    pub timing: Option<TimingMode>,
    /// Forced kernel choices.
    pub gpu: GpuOptions,
    /// Also time this many runs of the CPU reference, interleaved with as many GPU runs
    /// ([`abba`]), for a same-sitting ratio; 0 skips it.
    pub cpu_runs: usize,
}

/// The default adapter for `cargo bench`, announced on stderr; `None` (with a note) when
/// there is no GPU, so benchmarks skip instead of failing.
pub fn bench_context() -> Option<GpuContext> {
    match GpuContext::new(None) {
        Ok(ctx) => {
            eprintln!("adapter: {}", ctx.describe());
            Some(ctx)
        }
        Err(e) => {
            eprintln!("no GPU, nothing to benchmark: {e}");
            None
        }
    }
}

/// A deterministic input in [0, 1), like a normalised photo.
pub fn bench_input(graph: &Graph) -> Tensor {
    let s = graph.shape(Graph::INPUT);
    let mut rng = Rng::new(1);
    Tensor::new(s.h, s.w, s.c, (0..s.len()).map(|_| rng.unit()).collect())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Timed frames: end-to-end latencies with profiling off and on, and the GPU timings.
struct Samples {
    e2e_ms: Vec<f64>,
    e2e_profiled_ms: Vec<f64>,
    frames: Vec<FrameTiming>,
}

/// Runs `pairs` pairs of frames, `frame(false)` and `frame(true)`, interleaved in ABBA order
/// (whichever runs second in a pair is not always the same one) so drift hits both alike;
/// returns each side's wall-clock milliseconds, `false`'s first.
pub fn abba(
    pairs: usize,
    mut frame: impl FnMut(bool) -> Result<()>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut a, mut b) = (Vec::with_capacity(pairs), Vec::with_capacity(pairs));
    for i in 0..pairs {
        let order = if i % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for side in order {
            let t = Instant::now();
            frame(side)?;
            if side { &mut b } else { &mut a }.push(ms(t));
        }
    }
    Ok((a, b))
}

/// Times `runs` frames with profiling off and `runs` with it on, interleaved ([`abba`]).
fn time_frames(
    gpu: &GpuGraph,
    input: &Tensor,
    profiler: &Profiler,
    runs: usize,
) -> Result<Samples> {
    let mut timings = Vec::with_capacity(runs);
    let (e2e_ms, e2e_profiled_ms) = abba(runs, |profiled| {
        if profiled {
            timings.push(gpu.run_profiled(input, profiler)?.1);
        } else {
            gpu.run(input)?;
        }
        Ok(())
    })?;
    Ok(Samples {
        e2e_ms,
        e2e_profiled_ms,
        frames: timings.into_iter().flatten().collect(),
    })
}

/// Per-kernel rows from the frames' timings, longest median first.
fn kernel_rows(graph: &Graph, frames: &[FrameTiming], gpu: &GpuGraph) -> Vec<KernelRow> {
    let mut rows: Vec<KernelRow> = kernel_infos(graph)
        .into_iter()
        .enumerate()
        .map(|(i, info)| {
            let samples: Vec<f64> = frames.iter().map(|f| f.kernels_ns[i] / 1e3).collect();
            KernelRow {
                info,
                median_us: median(&samples),
                shader: gpu.dispatches()[i].kernel,
            }
        })
        .collect();
    rows.sort_by(|a, b| b.median_us.total_cmp(&a.median_us));
    rows
}

/// Runs the benchmark of an already loaded model. `load_started` marks when loading began.
pub fn run(
    ctx: &GpuContext,
    model: &LoadedModel,
    load_started: Instant,
    opts: BenchOptions,
    roofline: Option<Roofline>,
    mut progress: impl FnMut(&str),
) -> Result<BenchReport> {
    if opts.runs == 0 {
        return Err(Error::argument("--runs", "--runs must be at least 1"));
    }
    let gpu = GpuGraph::with_options(ctx, &model.graph, opts.gpu)?;
    let load_ms = ms(load_started);
    let input = bench_input(&model.graph);
    // Said before the first frame, which can take long without a word otherwise.
    progress(&format!(
        "loaded in {load_ms:.0} ms; first inference (drivers compile kernels they have not \
         cached on first use: llvmpipe with an empty shader cache takes about a minute for the \
         PyDNets, 50 s of it Winograd's kernel)"
    ));
    let t = Instant::now();
    gpu.run(&input)?;
    let first_ms = ms(t);
    progress(&format!(
        "first inference {first_ms:.0} ms; warming up ({} runs)",
        opts.warmup
    ));
    for _ in 0..opts.warmup {
        gpu.run(&input)?;
    }
    let profiler = gpu.profiler(opts.timing);
    progress(&format!(
        "timing {} runs each with profiling off and on, interleaved (ABBA) so drift hits both alike ({})",
        opts.runs,
        profiler.mode().describe()
    ));
    let samples = time_frames(&gpu, &input, &profiler, opts.runs)?;
    let (cpu_paired_gpu_ms, cpu_ms) = if opts.cpu_runs > 0 {
        progress(&format!(
            "timing the CPU reference: {} runs interleaved with as many GPU runs",
            opts.cpu_runs
        ));
        abba(opts.cpu_runs, |cpu| {
            if cpu {
                model.graph.run_cpu(&input)?;
            } else {
                gpu.run(&input)?;
            }
            Ok(())
        })?
    } else {
        (Vec::new(), Vec::new())
    };
    Ok(BenchReport {
        adapter: ctx.describe(),
        model: model.name(),
        size: model.config.size,
        gmac: model.graph.macs() as f64 / 1e9,
        load_ms,
        first_ms,
        gpu_ms: samples.frames.iter().map(|f| f.frame_ns / 1e6).collect(),
        kernels: kernel_rows(&model.graph, &samples.frames, &gpu),
        e2e_ms: samples.e2e_ms,
        e2e_profiled_ms: samples.e2e_profiled_ms,
        timing: profiler.mode(),
        roofline,
        pipelines: gpu.pipeline_count(),
        variants: gpu.variants().to_string(),
        activation_bytes: gpu.activation_bytes(),
        cpu_ms,
        cpu_paired_gpu_ms,
    })
}

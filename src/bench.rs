//! `wgdepth bench` and `wgdepth profile`: steady-state latency with profiling off and on,
//! per-kernel GPU times from timestamps, each kernel's place under the roofline, and a Chrome
//! trace of whole frames.

use std::fmt::Write;
use std::time::Instant;

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::gpu::profiler::{FrameTiming, TimingMode};
use crate::gpu::roofline::Roofline;
use crate::gpu::{GpuContext, GpuGraph, GpuOptions};
use crate::graph::{Graph, Node, Op};
use crate::models::LoadedModel;
use crate::rng::Rng;
use crate::tensor::Tensor;

/// Static facts of one dispatch: what it computes and the traffic it must move.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelInfo {
    /// Layer name.
    pub name: String,
    /// Op kind.
    pub op: &'static str,
    /// Output shape `[h, w, c]`.
    pub shape: [usize; 3],
    /// Multiply-accumulates.
    pub macs: u64,
    /// Compulsory bytes: every input, weight and bias read once, the output written once.
    pub bytes: u64,
}

/// Kernel facts of every node of `graph`, in dispatch order.
pub fn kernel_infos(graph: &Graph) -> Vec<KernelInfo> {
    graph.nodes.iter().map(|n| kernel_info(graph, n)).collect()
}

fn kernel_info(graph: &Graph, n: &Node) -> KernelInfo {
    let o = graph.shape(n.output);
    let inputs: usize = n.inputs.iter().map(|&t| graph.shape(t).len()).sum();
    let params = match &n.op {
        Op::Conv2d(c) => c.weights.len() + c.bias.len(),
        Op::Depthwise(d) => d.weights.len() + d.bias.len(),
        Op::Pointwise(p) => p.weights.len() + p.bias.len(),
        Op::Resize(_) | Op::Sigmoid(_) => 0,
    };
    KernelInfo {
        name: n.name.clone(),
        op: match &n.op {
            Op::Resize(_) if n.inputs.len() == 2 => "resize_add",
            op => op.kind(),
        },
        shape: [o.h, o.w, o.c],
        macs: graph.node_macs(n),
        bytes: 4 * (inputs + params + o.len()) as u64,
    }
}

/// Median of a sample (sorted copy).
pub fn median(v: &[f64]) -> f64 {
    percentile(v, 50.0)
}

/// Nearest-rank percentile.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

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
}

/// One kernel's row of the report.
#[derive(Clone, Debug)]
pub struct KernelRow {
    /// Static facts.
    pub info: KernelInfo,
    /// Median GPU time, microseconds.
    pub median_us: f64,
}

/// Everything `wgdepth bench` reports.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// Adapter description.
    pub adapter: String,
    /// Model name.
    pub model: String,
    /// (width, height).
    pub size: (usize, usize),
    /// Multiply-accumulates per frame / 1e9.
    pub gmac: f64,
    /// Weights + graph + GPU resources and pipelines, milliseconds.
    pub load_ms: f64,
    /// First inference, milliseconds.
    pub first_ms: f64,
    /// End-to-end (upload to readback) per frame with profiling off, milliseconds.
    pub e2e_ms: Vec<f64>,
    /// The same with per-kernel timestamps on.
    pub e2e_profiled_ms: Vec<f64>,
    /// GPU frame time from timestamps, milliseconds (empty without timestamps).
    pub gpu_ms: Vec<f64>,
    /// How kernels were timed.
    pub timing: TimingMode,
    /// Per-kernel rows, sorted by median time, longest first.
    pub kernels: Vec<KernelRow>,
    /// The adapter's roofs, when measured.
    pub roofline: Option<Roofline>,
    /// Distinct pipelines.
    pub pipelines: usize,
    /// Kernel variants chosen for the adapter.
    pub variants: String,
    /// Activation memory after lifetime sharing, bytes.
    pub activation_bytes: u64,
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
        return Err(Error::Usage("--runs must be at least 1".into()));
    }
    let gpu = GpuGraph::with_options(ctx, &model.graph, opts.gpu)?;
    let load_ms = ms(load_started);
    let input = bench_input(&model.graph);
    let t = Instant::now();
    gpu.run(&input)?;
    let first_ms = ms(t);
    progress(&format!(
        "loaded in {load_ms:.0} ms, first inference {first_ms:.0} ms; warming up ({} runs)",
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
    let mut e2e_ms = Vec::with_capacity(opts.runs);
    let mut e2e_profiled_ms = Vec::with_capacity(opts.runs);
    let mut frames: Vec<FrameTiming> = Vec::new();
    for i in 0..opts.runs {
        // ABBA order: whichever runs second in a pair is not always the same one.
        for profiled in if i % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        } {
            let t = Instant::now();
            if profiled {
                let (_, timing) = gpu.run_profiled(&input, &profiler)?;
                e2e_profiled_ms.push(ms(t));
                frames.extend(timing);
            } else {
                gpu.run(&input)?;
                e2e_ms.push(ms(t));
            }
        }
    }
    let infos = kernel_infos(&model.graph);
    let mut kernels: Vec<KernelRow> = infos
        .into_iter()
        .enumerate()
        .map(|(i, info)| {
            let samples: Vec<f64> = frames.iter().map(|f| f.kernels_ns[i] / 1e3).collect();
            KernelRow {
                info,
                median_us: median(&samples),
            }
        })
        .collect();
    kernels.sort_by(|a, b| b.median_us.total_cmp(&a.median_us));
    Ok(BenchReport {
        adapter: ctx.describe(),
        model: model.config.arch.name().to_string(),
        size: model.config.size,
        gmac: model.graph.macs() as f64 / 1e9,
        load_ms,
        first_ms,
        e2e_ms,
        e2e_profiled_ms,
        gpu_ms: frames.iter().map(|f| f.frame_ns / 1e6).collect(),
        timing: profiler.mode(),
        kernels,
        roofline,
        pipelines: gpu.pipeline_count(),
        variants: gpu.variants().to_string(),
        activation_bytes: gpu.activation_bytes(),
    })
}

impl KernelRow {
    /// Achieved GFLOP/s (2 x MAC / time).
    pub fn gflops(&self) -> f64 {
        2.0 * self.info.macs as f64 / (self.median_us * 1e3)
    }

    /// Achieved GB/s of compulsory traffic.
    pub fn gbps(&self) -> f64 {
        self.info.bytes as f64 / (self.median_us * 1e3)
    }

    /// Fraction of the bounding roof reached and which roof bounds it.
    pub fn roof_fraction(&self, roof: &Roofline) -> (f64, &'static str) {
        let flops = 2.0 * self.info.macs as f64;
        if flops == 0.0 {
            return (self.gbps() / roof.gbps, "memory");
        }
        let (attainable, compute) = roof.attainable(flops, self.info.bytes as f64);
        (
            self.gflops() / attainable,
            if compute { "compute" } else { "memory" },
        )
    }
}

impl BenchReport {
    /// Median GPU frame time, ms (NaN without timestamps).
    pub fn gpu_median_ms(&self) -> f64 {
        median(&self.gpu_ms)
    }

    /// Frames per second at the median end-to-end latency.
    pub fn fps(&self) -> f64 {
        1e3 / median(&self.e2e_ms)
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let (w, h) = self.size;
        let gpu_ms = self.gpu_median_ms();
        writeln!(s, "adapter      {}", self.adapter).unwrap();
        writeln!(
            s,
            "model        {} at {w}x{h}: {:.3} GMAC, {} dispatches, {} pipelines",
            self.model,
            self.gmac,
            self.kernels.len(),
            self.pipelines
        )
        .unwrap();
        writeln!(s, "kernels      {}", self.variants).unwrap();
        writeln!(
            s,
            "load         {:.1} ms (weights, graph, buffers, pipelines); {:.1} MiB of activation buffers",
            self.load_ms,
            self.activation_bytes as f64 / (1 << 20) as f64
        )
        .unwrap();
        writeln!(s, "first run    {:.1} ms", self.first_ms).unwrap();
        writeln!(
            s,
            "end-to-end   median {:.2} ms, p90 {:.2} ms over {} runs ({:.1} FPS), upload to readback",
            median(&self.e2e_ms),
            percentile(&self.e2e_ms, 90.0),
            self.e2e_ms.len(),
            self.fps()
        )
        .unwrap();
        let overhead = median(&self.e2e_profiled_ms) / median(&self.e2e_ms) - 1.0;
        writeln!(
            s,
            "profiling    on: median {:.2} ms, p90 {:.2} ms ({:+.1}% vs off); {}",
            median(&self.e2e_profiled_ms),
            percentile(&self.e2e_profiled_ms, 90.0),
            overhead * 100.0,
            self.timing.describe()
        )
        .unwrap();
        if self.gpu_ms.is_empty() {
            writeln!(s, "GPU time     unavailable (no timestamp queries)").unwrap();
            return s;
        }
        writeln!(
            s,
            "GPU time     median {gpu_ms:.2} ms per frame, {:.2} GFLOP/s achieved",
            2.0 * self.gmac / (gpu_ms / 1e3)
        )
        .unwrap();
        if let Some(r) = &self.roofline {
            writeln!(
                s,
                "roofline     {:.1} GFLOP/s FMA, {:.1} GB/s copy (ridge at {:.2} FLOP/byte)",
                r.gflops,
                r.gbps,
                r.gflops / r.gbps
            )
            .unwrap();
        }
        writeln!(s).unwrap();
        let roof_col = if self.roofline.is_some() {
            "  % roof (bound)"
        } else {
            ""
        };
        writeln!(
            s,
            "{:<64} {:<15} {:>14} {:>9} {:>9} {:>10} {:>8} {:>7} {:>6}{roof_col}",
            "kernel", "op", "output HxWxC", "MMAC", "KB", "median us", "GFLOP/s", "GB/s", "share"
        )
        .unwrap();
        let mut sum_us = 0.0;
        for k in &self.kernels {
            sum_us += k.median_us;
            let [oh, ow, oc] = k.info.shape;
            let roof = self.roofline.as_ref().map_or(String::new(), |r| {
                let (f, bound) = k.roof_fraction(r);
                format!("  {:>5.1}% ({bound})", f * 100.0)
            });
            writeln!(
                s,
                "{:<64} {:<15} {:>14} {:>9.2} {:>9.1} {:>10.1} {:>8.2} {:>7.2} {:>5.1}%{roof}",
                truncate(&k.info.name, 64),
                k.info.op,
                format!("{oh}x{ow}x{oc}"),
                k.info.macs as f64 / 1e6,
                k.info.bytes as f64 / 1e3,
                k.median_us,
                k.gflops(),
                k.gbps(),
                100.0 * k.median_us / (gpu_ms * 1e3)
            )
            .unwrap();
        }
        writeln!(
            s,
            "sum of kernel medians {:.2} ms vs median GPU frame {gpu_ms:.2} ms ({:.1}%)",
            sum_us / 1e3,
            100.0 * sum_us / 1e3 / gpu_ms
        )
        .unwrap();
        s
    }

    /// The `--json` document (schema in the README).
    pub fn to_json(&self) -> Value {
        let kernels: Vec<Value> = self
            .kernels
            .iter()
            .map(|k| {
                let mut v = json!({
                    "name": k.info.name,
                    "op": k.info.op,
                    "shape": k.info.shape,
                    "macs": k.info.macs,
                    "bytes": k.info.bytes,
                    "median_us": k.median_us,
                    "gflops": k.gflops(),
                    "gbps": k.gbps(),
                });
                if let Some(r) = &self.roofline {
                    let (f, bound) = k.roof_fraction(r);
                    v["roof_fraction"] = json!(f);
                    v["bound"] = json!(bound);
                }
                v
            })
            .collect();
        json!({
            "adapter": self.adapter,
            "model": self.model,
            "size": [self.size.0, self.size.1],
            "gmac": self.gmac,
            "load_ms": self.load_ms,
            "first_ms": self.first_ms,
            "e2e_ms": {"median": median(&self.e2e_ms), "p90": percentile(&self.e2e_ms, 90.0), "runs": self.e2e_ms.len()},
            "e2e_profiled_ms": {"median": median(&self.e2e_profiled_ms), "p90": percentile(&self.e2e_profiled_ms, 90.0)},
            "gpu_ms": {"median": if self.gpu_ms.is_empty() { Value::Null } else { json!(self.gpu_median_ms()) }},
            "fps": self.fps(),
            "timing": format!("{:?}", self.timing),
            "pipelines": self.pipelines,
            "variants": self.variants,
            "activation_bytes": self.activation_bytes,
            "roofline": self.roofline.map(|r| json!({"gflops": r.gflops, "gbps": r.gbps})),
            "kernels": kernels,
        })
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.len() <= n {
        s.to_string()
    } else {
        format!("...{}", &s[s.len() - (n - 3)..])
    }
}

/// Profiles `frames` inferences and returns a Chrome trace event document: per frame, CPU
/// slices for upload, submit and readback (thread "CPU"), and one slice per kernel on the
/// thread "GPU", placed from the frame's submit time by the GPU timestamps.
pub fn trace(gpu: &GpuGraph, graph: &Graph, frames: usize) -> Result<Value> {
    let profiler = gpu.profiler(None);
    if profiler.mode() == TimingMode::CpuOnly {
        return Err(Error::Gpu(
            "this adapter has no timestamp queries, so no per-kernel GPU trace can be made".into(),
        ));
    }
    let infos = kernel_infos(graph);
    let input = bench_input(graph);
    let origin = Instant::now();
    let us = |t: Instant| t.duration_since(origin).as_secs_f64() * 1e6;
    let mut events = vec![
        json!({"name": "process_name", "ph": "M", "pid": 1, "args": {"name": "wgdepth"}}),
        json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": 1, "args": {"name": "CPU"}}),
        json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": 2, "args": {"name": "GPU"}}),
    ];
    let mut slice = |name: &str, cat: &str, tid: u32, ts: f64, dur: f64, args: Value| {
        events.push(json!({"name": name, "cat": cat, "ph": "X", "pid": 1, "tid": tid, "ts": ts, "dur": dur, "args": args}));
    };
    for frame in 0..frames {
        let t0 = Instant::now();
        gpu.upload(&input)?;
        let t1 = Instant::now();
        let mut enc = gpu.device().create_command_encoder(&Default::default());
        profiler.encode(&mut enc, gpu.dispatches());
        gpu.encode_readback_copy(&mut enc);
        gpu.queue().submit([enc.finish()]);
        let t2 = Instant::now();
        gpu.read_output()?;
        let timing = profiler.read(gpu.device())?.expect("timestamps");
        let t3 = Instant::now();
        let fa = json!({"frame": frame});
        slice("upload", "cpu", 1, us(t0), us(t1) - us(t0), fa.clone());
        slice(
            "encode+submit",
            "cpu",
            1,
            us(t1),
            us(t2) - us(t1),
            fa.clone(),
        );
        slice(
            "wait+readback",
            "cpu",
            1,
            us(t2),
            us(t3) - us(t2),
            fa.clone(),
        );
        let mut ts = us(t2);
        for (info, &ns) in infos.iter().zip(&timing.kernels_ns) {
            let dur = ns / 1e3;
            slice(
                &info.name,
                info.op,
                2,
                ts,
                dur,
                json!({"frame": frame, "op": info.op, "shape": info.shape, "macs": info.macs}),
            );
            ts += dur;
        }
    }
    Ok(json!({"traceEvents": events, "displayTimeUnit": "ms"}))
}

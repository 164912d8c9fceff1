//! What `wgdepth bench` reports: per-kernel facts and times, the text table and the `--json`
//! document (schema in `docs/performance.md`).

use std::fmt::Write;

use serde::Serialize;

use super::stats::{median, percentile};
use crate::gpu::profiler::TimingMode;
use crate::gpu::roofline::Roofline;
use crate::graph::{Graph, Node};
use crate::tensor::Size;

/// Static facts of one dispatch: what it computes and the traffic it must move.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelInfo {
    /// Layer name.
    pub name: String,
    /// Op label ([`crate::ops::Operation::label`]).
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
    KernelInfo {
        name: n.name.clone(),
        op: n.op.label(),
        shape: o.dims(),
        macs: n.macs(graph),
        bytes: 4 * (inputs + n.op.param_count() + o.len()) as u64,
    }
}

/// One kernel's row of the report.
#[derive(Clone, Debug)]
pub struct KernelRow {
    /// Static facts.
    pub info: KernelInfo,
    /// Median GPU time, microseconds.
    pub median_us: f64,
    /// The kernel that ran it (see [`crate::gpu::kernels::Dispatch::kernel`]).
    pub shader: &'static str,
}

/// Everything `wgdepth bench` reports.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// Adapter description.
    pub adapter: String,
    /// Model name.
    pub model: String,
    /// Network input size.
    pub size: Size,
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
    /// The CPU reference's runs, ms (empty unless asked for).
    pub cpu_ms: Vec<f64>,
    /// The GPU runs (end-to-end, profiling off) interleaved with them, ms.
    pub cpu_paired_gpu_ms: Vec<f64>,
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

    /// Fraction of the bounding roof reached and what bounds it: "compute" or "memory" (the
    /// roof), or "dispatch" where the adapter's empty dispatch takes longer than the kernel
    /// would at its roof, so the roof is out of reach (the fraction is still of the roof).
    pub fn roof_fraction(&self, roof: &Roofline) -> (f64, &'static str) {
        let flops = 2.0 * self.info.macs as f64;
        let bytes = self.info.bytes as f64;
        let (fraction, roof_us, bound) = if flops == 0.0 {
            (self.gbps() / roof.gbps, bytes / roof.gbps * 1e-3, "memory")
        } else {
            let (attainable, compute) = roof.attainable(flops, bytes);
            let bound = if compute { "compute" } else { "memory" };
            (self.gflops() / attainable, flops / attainable * 1e-3, bound)
        };
        match roof.dispatch_us {
            Some(floor) if floor > roof_us => (fraction, "dispatch"),
            _ => (fraction, bound),
        }
    }
}

/// `{"median", "p90", "runs"}` of a latency sample.
#[derive(Serialize)]
struct Latency {
    median: f64,
    p90: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    runs: Option<usize>,
}

impl Latency {
    fn of(v: &[f64], with_runs: bool) -> Self {
        Latency {
            median: median(v),
            p90: percentile(v, 90.0),
            runs: with_runs.then_some(v.len()),
        }
    }
}

#[derive(Serialize)]
struct GpuTime {
    median: Option<f64>,
}

#[derive(Serialize)]
struct RoofJson {
    gflops: f64,
    gbps: f64,
    dispatch_us: Option<f64>,
}

#[derive(Serialize)]
struct KernelJson<'a> {
    name: &'a str,
    op: &'a str,
    shape: [usize; 3],
    macs: u64,
    bytes: u64,
    median_us: f64,
    gflops: f64,
    gbps: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    roof_fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bound: Option<&'static str>,
    shader: &'a str,
}

/// The `--json` document (schema in `docs/performance.md`).
#[derive(Serialize)]
struct ReportJson<'a> {
    adapter: &'a str,
    model: &'a str,
    size: [usize; 2],
    gmac: f64,
    load_ms: f64,
    first_ms: f64,
    first_compile_ms: f64,
    e2e_ms: Latency,
    e2e_profiled_ms: Latency,
    gpu_ms: GpuTime,
    fps: f64,
    timing: String,
    pipelines: usize,
    variants: &'a str,
    activation_bytes: u64,
    roofline: Option<RoofJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cpu_reference_ms: Option<Latency>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cpu_paired_gpu_ms: Option<Latency>,
    kernels: Vec<KernelJson<'a>>,
}

impl BenchReport {
    /// How much longer the first run took than the median one, ms: on drivers that compile
    /// a shader at its first dispatch (llvmpipe), about what compiling the uncached kernels
    /// cost; elsewhere the compile is in the load.
    pub fn first_compile_ms(&self) -> f64 {
        (self.first_ms - median(&self.e2e_ms)).max(0.0)
    }

    /// Median GPU frame time, ms (NaN without timestamps).
    pub fn gpu_median_ms(&self) -> f64 {
        median(&self.gpu_ms)
    }

    /// Frames per second at the median end-to-end latency.
    pub fn fps(&self) -> f64 {
        1e3 / median(&self.e2e_ms)
    }

    /// The human-readable report: the summary, then the kernel table when there are GPU
    /// timestamps.
    pub fn to_text(&self) -> String {
        let mut s = self.summary_text();
        if !self.gpu_ms.is_empty() {
            s.push('\n');
            s.push_str(&self.kernel_table());
        }
        s
    }

    fn summary_text(&self) -> String {
        let mut s = String::new();
        for (label, text) in self.setup_lines().into_iter().chain(self.timing_lines()) {
            writeln!(s, "{label:<12} {text}").unwrap();
        }
        s
    }

    /// The adapter, the model, its kernels, the load and the first run.
    fn setup_lines(&self) -> Vec<(&'static str, String)> {
        vec![
            ("adapter", self.adapter.clone()),
            (
                "model",
                format!(
                    "{} at {}: {:.3} GMAC, {} dispatches, {} pipelines",
                    self.model,
                    self.size,
                    self.gmac,
                    self.kernels.len(),
                    self.pipelines
                ),
            ),
            ("kernels", self.variants.clone()),
            (
                "load",
                format!(
                    "{:.1} ms (weights, graph, buffers, pipelines); {:.1} MiB of activation buffers",
                    self.load_ms,
                    self.activation_bytes as f64 / (1 << 20) as f64
                ),
            ),
            (
                "first run",
                format!(
                    "{:.1} ms, of which about {:.1} ms compiling kernels at their first dispatch \
                     (the first run less the median; llvmpipe compiles there)",
                    self.first_ms,
                    self.first_compile_ms()
                ),
            ),
        ]
    }

    /// Latency with profiling off and on, the CPU reference, the GPU time and the roofline.
    fn timing_lines(&self) -> Vec<(&'static str, String)> {
        let mut lines = vec![(
            "end-to-end",
            format!(
                "median {:.2} ms, p90 {:.2} ms over {} runs ({:.1} FPS), upload to readback",
                median(&self.e2e_ms),
                percentile(&self.e2e_ms, 90.0),
                self.e2e_ms.len(),
                self.fps()
            ),
        )];
        let overhead = median(&self.e2e_profiled_ms) / median(&self.e2e_ms) - 1.0;
        lines.push((
            "profiling",
            format!(
                "on: median {:.2} ms, p90 {:.2} ms ({:+.1}% vs off); {}",
                median(&self.e2e_profiled_ms),
                percentile(&self.e2e_profiled_ms, 90.0),
                overhead * 100.0,
                self.timing.describe()
            ),
        ));
        if !self.cpu_ms.is_empty() {
            let (cpu, gpu) = (median(&self.cpu_ms), median(&self.cpu_paired_gpu_ms));
            lines.push((
                "CPU ref",
                format!(
                    "median {cpu:.2} ms over {} runs, interleaved with GPU runs of median {gpu:.2} ms: the GPU path {:.2}x {}",
                    self.cpu_ms.len(),
                    if gpu <= cpu { cpu / gpu } else { gpu / cpu },
                    if gpu <= cpu { "faster" } else { "slower" }
                ),
            ));
        }
        lines.extend(self.gpu_lines());
        lines
    }

    /// The GPU time and the roofline, where the adapter has timestamps.
    fn gpu_lines(&self) -> Vec<(&'static str, String)> {
        if self.gpu_ms.is_empty() {
            return vec![("GPU time", "unavailable (no timestamp queries)".into())];
        }
        let gpu_ms = self.gpu_median_ms();
        let mut lines = vec![(
            "GPU time",
            format!(
                "median {gpu_ms:.2} ms per frame, {:.2} GFLOP/s achieved",
                2.0 * self.gmac / (gpu_ms / 1e3)
            ),
        )];
        if let Some(r) = &self.roofline {
            lines.push((
                "roofline",
                format!(
                    "{:.1} GFLOP/s FMA, {:.1} GB/s copy (ridge at {:.2} FLOP/byte){}",
                    r.gflops,
                    r.gbps,
                    r.gflops / r.gbps,
                    r.dispatch_us
                        .map_or(String::new(), |us| format!(", empty dispatch {us:.0} us"))
                ),
            ));
        }
        lines
    }

    fn kernel_table(&self) -> String {
        let mut s = String::new();
        let gpu_ms = self.gpu_median_ms();
        let roof_col = if self.roofline.is_some() {
            "  % roof (bound)"
        } else {
            ""
        };
        writeln!(
            s,
            "{:<64} {:<15} {:>14} {:>9} {:>9} {:>10} {:>8} {:>7} {:>6}{roof_col}  shader",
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
                "{:<64} {:<15} {:>14} {:>9.2} {:>9.1} {:>10.1} {:>8.2} {:>7.2} {:>5.1}%{roof}  {}",
                truncate(&k.info.name, 64),
                k.info.op,
                format!("{oh}x{ow}x{oc}"),
                k.info.macs as f64 / 1e6,
                k.info.bytes as f64 / 1e3,
                k.median_us,
                k.gflops(),
                k.gbps(),
                100.0 * k.median_us / (gpu_ms * 1e3),
                k.shader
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

    /// The `--json` document (schema in `docs/performance.md`), pretty-printed.
    pub fn to_json(&self) -> String {
        let kernels = self
            .kernels
            .iter()
            .map(|k| {
                let roof = self.roofline.as_ref().map(|r| k.roof_fraction(r));
                KernelJson {
                    name: &k.info.name,
                    op: k.info.op,
                    shape: k.info.shape,
                    macs: k.info.macs,
                    bytes: k.info.bytes,
                    median_us: k.median_us,
                    gflops: k.gflops(),
                    gbps: k.gbps(),
                    roof_fraction: roof.map(|(f, _)| f),
                    bound: roof.map(|(_, b)| b),
                    shader: k.shader,
                }
            })
            .collect();
        let doc = ReportJson {
            adapter: &self.adapter,
            model: &self.model,
            size: [self.size.w, self.size.h],
            gmac: self.gmac,
            load_ms: self.load_ms,
            first_ms: self.first_ms,
            first_compile_ms: self.first_compile_ms(),
            e2e_ms: Latency::of(&self.e2e_ms, true),
            e2e_profiled_ms: Latency::of(&self.e2e_profiled_ms, false),
            gpu_ms: GpuTime {
                median: (!self.gpu_ms.is_empty()).then(|| self.gpu_median_ms()),
            },
            fps: self.fps(),
            timing: format!("{:?}", self.timing),
            pipelines: self.pipelines,
            variants: &self.variants,
            activation_bytes: self.activation_bytes,
            roofline: self.roofline.map(|r| RoofJson {
                gflops: r.gflops,
                gbps: r.gbps,
                dispatch_us: r.dispatch_us,
            }),
            cpu_reference_ms: (!self.cpu_ms.is_empty()).then(|| Latency::of(&self.cpu_ms, true)),
            cpu_paired_gpu_ms: (!self.cpu_ms.is_empty())
                .then(|| Latency::of(&self.cpu_paired_gpu_ms, false)),
            kernels,
        };
        serde_json::to_string_pretty(&doc).expect("the report serialises")
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.len() <= n {
        s.to_string()
    } else {
        format!("...{}", &s[s.len() - (n - 3)..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(macs: u64, bytes: u64, median_us: f64) -> KernelRow {
        KernelRow {
            info: KernelInfo {
                name: "k".into(),
                op: "conv2d",
                shape: [1, 1, 1],
                macs,
                bytes,
            },
            median_us,
            shader: "conv2d",
        }
    }

    /// A 100 GFLOP/s, 10 GB/s adapter (ridge at 10 FLOP/byte) whose empty dispatch takes
    /// 50 us: fractions and bounds worked out by hand.
    #[test]
    fn roof_fraction_names_the_bound_and_the_dispatch_floor() {
        let roof = Roofline {
            gflops: 100.0,
            gbps: 10.0,
            dispatch_us: Some(50.0),
        };
        // 10 MFLOP over 100 KB (100 FLOP/byte): compute-bound, 100 us at the roof; in 200
        // us that is 50 GFLOP/s, half the roof.
        let (f, bound) = row(5_000_000, 100_000, 200.0).roof_fraction(&roof);
        assert!((f - 0.5).abs() < 1e-12 && bound == "compute", "{f} {bound}");
        // 1 MFLOP over 1 MB (1 FLOP/byte): memory-bound, 10 GFLOP/s attainable, 100 us at
        // the roof; in 400 us, a quarter of it.
        let (f, bound) = row(500_000, 1_000_000, 400.0).roof_fraction(&roof);
        assert!((f - 0.25).abs() < 1e-12 && bound == "memory", "{f} {bound}");
        // 2 MFLOP, compute-bound: 20 us at the roof, under the 50 us floor.
        let (f, bound) = row(1_000_000, 10_000, 80.0).roof_fraction(&roof);
        assert!(
            (f - 0.25).abs() < 1e-12 && bound == "dispatch",
            "{f} {bound}"
        );
        // No MACs (a resize): 100 KB at 10 GB/s is 10 us, under the floor.
        let (f, bound) = row(0, 100_000, 40.0).roof_fraction(&roof);
        assert!(
            (f - 0.25).abs() < 1e-12 && bound == "dispatch",
            "{f} {bound}"
        );
        // Without a floor (no timestamps) the roof alone names the bound.
        let no_floor = Roofline {
            dispatch_us: None,
            ..roof
        };
        assert_eq!(row(0, 100_000, 40.0).roof_fraction(&no_floor).1, "memory");
    }
}

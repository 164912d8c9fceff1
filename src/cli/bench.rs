//! Measuring: `bench` (latency, GPU time per kernel, roofline fractions, optionally the CPU
//! reference and the bokeh pipeline), `profile` (a Chrome trace), `soak` (memory, resource
//! counts and latency drift over many frames) and `roofline` (the adapter's FMA throughput
//! and bandwidth).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use web_time::Instant;
use wgdepth::gpu::profiler::TimingMode;
use wgdepth::gpu::{GpuContext, GpuGraph, roofline};
use wgdepth::models::{self, LoadedModel};
use wgdepth::output::write_atomically;
use wgdepth::{Error, Result, bench, image_io};

use super::args::{AdapterArgs, ModelArgs};

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Timed runs, with profiling off and again with it on.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Untimed runs before timing.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Also write the report as JSON (schema in docs/performance.md).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Skip the roofline microbenchmarks (no roof fractions in the table).
    #[arg(long)]
    pub no_roofline: bool,
    /// Kernel timing (cpu: no timestamps, whole-submission CPU timing only).
    #[arg(long, value_enum, default_value_t = Timing::Auto)]
    pub timing: Timing,
    /// Also time this many runs of the CPU reference (`--cpu`), interleaved with as many GPU
    /// runs, and print the ratio.
    #[arg(long, default_value_t = 0)]
    pub cpu_runs: usize,
    /// Also time the bokeh pipeline (network + depth of field, default options) per frame on
    /// this photo, at its resolution, beside the network alone.
    #[arg(long)]
    pub bokeh: Option<PathBuf>,
}

/// `--timing`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Timing {
    /// The best the adapter offers.
    Auto,
    /// Timestamps between dispatches in one pass.
    InsidePass,
    /// One pass per dispatch, timestamps around each.
    PassPerKernel,
    /// No GPU timestamps.
    Cpu,
}

impl Timing {
    /// The mode forced, or `None` for the best the adapter offers.
    fn mode(self) -> Option<TimingMode> {
        match self {
            Timing::Auto => None,
            Timing::InsidePass => Some(TimingMode::InsidePass),
            Timing::PassPerKernel => Some(TimingMode::PassPerKernel),
            Timing::Cpu => Some(TimingMode::CpuOnly),
        }
    }

    /// An error where `ctx` cannot time this way.
    fn check(self, ctx: &GpuContext) -> Result<()> {
        let supported = match self.mode() {
            None | Some(TimingMode::CpuOnly) => true,
            Some(TimingMode::InsidePass) => {
                TimingMode::best(ctx.features) == TimingMode::InsidePass
            }
            Some(TimingMode::PassPerKernel) => ctx.has_timestamps(),
        };
        if supported {
            return Ok(());
        }
        let name = self.to_possible_value().expect("named");
        Err(Error::argument(
            "--timing",
            format!(
                "--timing {} is not supported by {}",
                name.get_name(),
                ctx.describe()
            ),
        ))
    }
}

#[derive(Args)]
pub struct ProfileArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Chrome trace event JSON to write.
    #[arg(long)]
    pub trace: PathBuf,
    /// Frames to profile.
    #[arg(long, default_value_t = 3)]
    pub frames: usize,
}

#[derive(Args)]
pub struct SoakArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Frames to run.
    #[arg(long, default_value_t = 1000)]
    pub frames: usize,
}

/// `bench`: the report on stdout (progress on stderr), optionally as JSON too.
pub fn bench(args: &BenchArgs) -> Result<()> {
    let ctx = args.model.device.context()?;
    let roofline = if args.no_roofline {
        None
    } else {
        eprintln!("measuring the roofline...");
        Some(roofline::measure(&ctx)?)
    };
    let t = Instant::now();
    let model = models::load(&args.model.request())?;
    eprintln!(
        "benchmarking {} at {} on {}",
        model.name(),
        model.config.size,
        ctx.describe()
    );
    args.timing.check(&ctx)?;
    let opts = bench::BenchOptions {
        gpu: args.model.gpu_options(),
        runs: args.runs,
        warmup: args.warmup,
        timing: args.timing.mode(),
        cpu_runs: args.cpu_runs,
    };
    let report = bench::run(&ctx, &model, t, opts, roofline, |m| eprintln!("{m}"))?;
    print!("{}", report.to_text());
    if let Some(photo) = &args.bokeh {
        bench_bokeh(&ctx, &model, photo, args)?;
    }
    if let Some(p) = &args.json {
        write_atomically(p, report.to_json().as_bytes())?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// Times the network alone and the network + bokeh graph, alternating (ABBA), on `photo`.
fn bench_bokeh(
    ctx: &GpuContext,
    model: &LoadedModel,
    photo: &Path,
    args: &BenchArgs,
) -> Result<()> {
    let image = image_io::load_photo(photo)?;
    let input = image_io::load_input(photo, model.config.size)?.tensor;
    let mut graph = model.graph.clone();
    let opts = wgdepth::bokeh::BokehOptions::default();
    wgdepth::bokeh::append(&mut graph, image.size(), model.larger, &opts)?;
    let net = GpuGraph::with_options(ctx, &model.graph, args.model.gpu_options())?;
    let full = GpuGraph::with_options(ctx, &graph, args.model.gpu_options())?;
    let (mut alone, mut with) = bench::abba(args.runs.max(1) + 1, |bokeh| {
        if bokeh {
            full.run_inputs(&[&input, &image])?;
        } else {
            net.run(&input)?;
        }
        Ok(())
    })?;
    // The first pair warms up.
    alone.remove(0);
    with.remove(0);
    let (a, b) = (bench::median(&alone), bench::median(&with));
    println!(
        "bokeh        network + depth of field ({}x{} Gaussian) at {}: median {b:.2} ms per frame against {a:.2} ms for the network alone (+{:.2} ms), {} runs each, ABBA",
        opts.kernel,
        opts.kernel,
        image.size(),
        b - a,
        alone.len()
    );
    Ok(())
}

/// The adapter and the model for `frames` frames of `soak` or `profile`.
fn load_for_frames(model: &ModelArgs, frames: usize) -> Result<(GpuContext, LoadedModel)> {
    if frames == 0 {
        return Err(Error::argument("--frames", "--frames must be at least 1"));
    }
    let ctx = model.device.context()?;
    Ok((ctx, models::load(&model.request())?))
}

/// `soak`: a line per sample, then the drift after the first tenth.
pub fn soak(args: &SoakArgs) -> Result<()> {
    let (ctx, model) = load_for_frames(&args.model, args.frames)?;
    println!(
        "soak: {} frames of {} at {} on {}",
        args.frames,
        model.name(),
        model.config.size,
        ctx.describe()
    );
    let report = bench::soak::soak(&ctx, &model, args.frames, args.model.gpu_options(), |s| {
        println!(
            "frame {:>7}: RSS {:>8.1} MiB, wgpu buffers {} ({:.1} MiB), bind groups {}, command encoders {}",
            s.frame,
            s.rss_kib as f64 / 1024.0,
            s.buffers,
            s.buffer_memory as f64 / (1 << 20) as f64,
            s.bind_groups,
            s.command_encoders
        );
    })?;
    let (first, last) = (report.samples[1], report.samples[report.samples.len() - 1]);
    println!(
        "after the first tenth: RSS {:+.1} MiB, buffers {:+}, bind groups {:+}; latency median {:.2} ms in the first tenth, {:.2} ms in the last ({:+.1}%)",
        (last.rss_kib as f64 - first.rss_kib as f64) / 1024.0,
        last.buffers - first.buffers,
        last.bind_groups - first.bind_groups,
        report.first_ms,
        report.last_ms,
        100.0 * (report.last_ms / report.first_ms - 1.0)
    );
    Ok(())
}

/// `profile`: one warm-up frame, then `--frames` traced ones written as a Chrome trace.
pub fn profile(args: &ProfileArgs) -> Result<()> {
    let (ctx, model) = load_for_frames(&args.model, args.frames)?;
    let gpu = GpuGraph::with_options(&ctx, &model.graph, args.model.gpu_options())?;
    gpu.run(&bench::bench_input(&model.graph))?; // warm-up, not traced
    let doc = bench::trace(&gpu, &model.graph, args.frames)?;
    let text = serde_json::to_string(&doc).expect("JSON");
    write_atomically(&args.trace, text.as_bytes())?;
    println!(
        "wrote {}: {} frames of {} at {}, {} kernel slices per frame, on {} (open in ui.perfetto.dev or chrome://tracing)",
        args.trace.display(),
        args.frames,
        model.name(),
        model.config.size,
        gpu.dispatches().len(),
        ctx.describe()
    );
    Ok(())
}

/// `roofline`: the adapter's compute and bandwidth roofs and its dispatch floor.
pub fn roofline(args: &AdapterArgs) -> Result<()> {
    let ctx = args.context()?;
    let r = roofline::measure(&ctx)?;
    println!("adapter    {}", ctx.describe());
    println!(
        "compute    {:.1} GFLOP/s (vec4 FMA chains, median of 5)",
        r.gflops
    );
    println!(
        "bandwidth  {:.1} GB/s (streaming copy, read + write, median of 5)",
        r.gbps
    );
    println!(
        "ridge      {:.2} FLOP/byte: kernels below it are bandwidth-bound",
        r.gflops / r.gbps
    );
    match r.dispatch_us {
        Some(us) => println!(
            "dispatch   {us:.1} us (one workgroup copying 1 KiB, timed between dispatches, median of {})",
            roofline::FLOOR_SAMPLES
        ),
        None => println!("dispatch   not measured (no timestamps on this adapter)"),
    }
    Ok(())
}

//! The `wgdepth` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use web_time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};
use wgdepth::gpu::kernels::conv2d::ConvWeightLoads;
use wgdepth::gpu::kernels::conv2d_px4::Tile;
use wgdepth::gpu::kernels::pointwise::PointwiseVariant;
use wgdepth::gpu::profiler::TimingMode;
use wgdepth::gpu::shader::Precision;
use wgdepth::gpu::{ConvKernel, GpuContext, GpuGraph, GpuOptions, Workload, context, roofline};
use wgdepth::models::{self, Arch, Head, LoadRequest, Upsample};
use wgdepth::output::write_atomically;
use wgdepth::weights::{self, StoreDtype};
use wgdepth::{Error, Result, Size, bench, image_io, synth};

#[derive(Parser)]
#[command(
    name = "wgdepth",
    version,
    about = "Monocular depth (PyDNet, FastDepth) on any GPU through wgpu"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List GPU adapters, the one wgdepth would use, and its relevant features and limits.
    Info {
        /// Pick an adapter whose name contains this (e.g. llvmpipe); also WGDEPTH_ADAPTER.
        #[arg(long)]
        adapter: Option<String>,
    },
    /// Run a network on one image or array and write the depth map.
    Run(RunArgs),
    /// Blur the far side of a photo by its depth, as the seed paper's bokeh filter, on the GPU
    /// after the network (or from a given depth map).
    Bokeh(BokehArgs),
    /// Fit the network's output to points of known depth (RANSAC) and write it in metres.
    Scale(ScaleArgs),
    /// Place a virtual object in the photo at a depth, hidden where the scene is nearer.
    Occlude(OccludeArgs),
    /// Evaluate predictions against ground truth with the standard depth metrics.
    Eval(EvalArgs),
    /// Depth for a stream of raw frames: rgb24 frames of --size on stdin, depth frames on
    /// stdout (for ffmpeg pipes).
    Stream(StreamArgs),
    /// Run many frames, watching memory, wgpu's resource counts and latency drift.
    Soak(SoakArgs),
    /// Benchmark one model: latency, GPU time per kernel, roofline fractions.
    Bench(BenchArgs),
    /// Write a Chrome trace (Perfetto, chrome://tracing) of profiled frames.
    Profile(ProfileArgs),
    /// Measure the adapter's FMA throughput and memory bandwidth.
    Roofline {
        /// Pick an adapter whose name contains this (e.g. llvmpipe); also WGDEPTH_ADAPTER.
        #[arg(long)]
        adapter: Option<String>,
    },
    /// Convert a trained network (.tflite, or a TF.js model.json with its shards) into a
    /// safetensors checkpoint, after checking it against the network it holds.
    Import {
        /// The .tflite file or TF.js model.json.
        input: PathBuf,
        /// The safetensors file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Write the deterministic synthetic weights that ship in weights/.
    SynthWeights {
        /// Which network's weights (default: every network).
        #[arg(long, value_parser = parse_arch)]
        model: Option<Arch>,
        /// Output directory.
        #[arg(long, default_value = "weights")]
        out_dir: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = synth::DEFAULT_SEED)]
        seed: u64,
    },
}

#[derive(Args)]
struct ModelArgs {
    #[arg(long, value_parser = parse_arch, help = model_help())]
    model: Option<Arch>,
    /// A safetensors checkpoint; default: the bundled synthetic weights of the model.
    #[arg(long)]
    weights: Option<PathBuf>,
    #[arg(long, help = size_help())]
    size: Option<Size>,
    /// Final activation: none, relu, sigmoid or sigmoid*SCALE; overrides the file's metadata.
    #[arg(long, value_parser = parse_head)]
    head: Option<Head>,
    /// FastDepth decoder upsampling: nearest (release) or bilinear; overrides metadata.
    #[arg(long, value_enum)]
    upsample: Option<Upsample>,
    /// Pick an adapter whose name contains this (e.g. llvmpipe); also WGDEPTH_ADAPTER.
    #[arg(long)]
    adapter: Option<String>,
    /// Force how conv2d loads weights (default: per adapter).
    #[arg(long, value_parser = parse_choice::<ConvWeightLoads>)]
    conv_weights: Option<ConvWeightLoads>,
    /// Force the 1x1 conv kernel (default: per adapter and layer).
    #[arg(long, value_parser = parse_choice::<PointwiseVariant>)]
    pointwise: Option<PointwiseVariant>,
    /// Force the kernels of 3x3 and direct 1x1 convs, depthwise convs and resizes where they
    /// fit (default: px4 on CPU adapters, generic elsewhere; px4 convs broadcast their
    /// weights with 8-lane subgroups and run as their plain twins without them).
    #[arg(long, value_parser = parse_choice::<ConvKernel>)]
    conv_kernel: Option<ConvKernel>,
    /// Force the px conv tile, pixels x output channels per invocation, wherever it has a
    /// kernel for the layer (16x16, 10x16, 8x32, 5x32, 8x16, 4x16, 8x8 or 32x4; default: per
    /// layer).
    #[arg(long)]
    conv_tile: Option<Tile>,
    /// Run the 3x3 stride-1 px convs that fit it as Winograd F(4x4,3x3) everywhere (on) or
    /// nowhere (off). Default: per layer where it measured faster (maps of 24x40 and up on
    /// CPU adapters with 8-lane subgroups) for commands that run many frames (bench, stream,
    /// soak, profile, folders); off for one image, as its kernels take seconds to compile.
    /// Values: on, off.
    #[arg(long, value_parser = parse_on_off)]
    winograd: Option<bool>,
    /// Force the px depthwise pixels per invocation (8 or 16; default: per layer).
    #[arg(long, value_parser = parse_depthwise_pixels)]
    depthwise_pixels: Option<usize>,
    /// How the GPU stores activations, weights and biases: f32, or f16 (half the memory,
    /// arithmetic still f32; needs the adapter's SHADER_F16; network ops only).
    #[arg(long, value_parser = parse_choice::<Precision>, default_value_t = Precision::F32)]
    precision: Precision,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// PNG/JPEG image (resized to the network size), float32/64 .npy [H,W,3], or a folder
    /// of PNG/JPEG images (with --output-dir and/or --raw-dir).
    #[arg(long)]
    input: PathBuf,
    /// Colour depth map (magma, 1st-99th percentile, bright = near for every network), at
    /// the input image's size.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Raw network output as float32 .npy [H,W] at network resolution.
    #[arg(long)]
    raw: Option<PathBuf>,
    /// With a folder --input: write each image's colour map here, as <name>.png.
    #[arg(long)]
    output_dir: Option<PathBuf>,
    /// With a folder --input: write each image's raw output here, as <name>.npy.
    #[arg(long)]
    raw_dir: Option<PathBuf>,
    /// With a folder --input: one frame at a time instead of the next frame's decode and
    /// upload overlapping the GPU's work on this one.
    #[arg(long)]
    no_pipeline: bool,
    /// Run the CPU reference instead of the GPU.
    #[arg(long)]
    cpu: bool,
}

#[derive(Args)]
struct BokehArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The photo (PNG/JPEG); the effect runs at its full resolution.
    #[arg(long)]
    input: PathBuf,
    /// The blurred photo (.png or .jpg).
    #[arg(long)]
    output: PathBuf,
    /// Focus plane in normalised inverse depth (1 = nearest): farther pixels are blurred.
    #[arg(long, default_value_t = 0.7)]
    focus: f32,
    /// Gaussian kernel size (odd).
    #[arg(long, default_value_t = 25)]
    kernel: usize,
    /// Gaussian sigma (default: OpenCV's for the kernel size, 4.1 for 25).
    #[arg(long)]
    sigma: Option<f64>,
    /// Blend over this band of normalised inverse depth instead of a hard step.
    #[arg(long, default_value_t = 0.0)]
    feather: f32,
    /// Also write the focus mask (white = blurred) for inspection.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// Use this depth map (float32/64 .npy [H,W], any resolution) instead of a network.
    #[arg(long, requires = "sense")]
    depth: Option<PathBuf>,
    /// What larger values of --depth mean: inverse (nearer) or depth (farther).
    #[arg(long, value_enum, requires = "depth")]
    sense: Option<Sense>,
    /// Run on the CPU reference instead of the GPU.
    #[arg(long)]
    cpu: bool,
}

#[derive(Args)]
struct ScaleArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The photo the points are in (PNG/JPEG); the network runs on it unless --pred.
    #[arg(long)]
    input: PathBuf,
    /// CSV of x,y,depth_m rows in the photo's pixel coordinates (a header line allowed).
    #[arg(long)]
    points: PathBuf,
    /// Metric depth (float32 .npy [H,W], metres) at the prediction's resolution.
    #[arg(long)]
    raw: PathBuf,
    /// Also a colour map of it at the photo's size (bright = near).
    #[arg(long)]
    output: Option<PathBuf>,
    /// The model fitted.
    #[arg(long, value_enum, default_value_t = wgdepth::scale::FitKind::ScaleShift)]
    fit: wgdepth::scale::FitKind,
    /// Inlier threshold, relative to each point's depth.
    #[arg(long, default_value_t = 0.1)]
    inlier: f32,
    /// Fit this saved network output (.npy [H,W]) instead of running a network.
    #[arg(long, requires = "sense")]
    pred: Option<PathBuf>,
    /// What larger values of --pred mean: inverse (nearer) or depth (farther).
    #[arg(long, value_enum, requires = "pred")]
    sense: Option<Sense>,
    /// Also give the fit as JSON: to this file, or to stdout with no value or `-` (the summary
    /// lines then go to stderr).
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
    /// Run the network on the CPU reference instead of the GPU.
    #[arg(long)]
    cpu: bool,
}

#[derive(Args)]
struct OccludeArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The photo (PNG/JPEG).
    #[arg(long)]
    input: PathBuf,
    /// An RGBA sprite (PNG); default: wgdepth's own traffic cone.
    #[arg(long)]
    object: Option<PathBuf>,
    /// Where the object stands (its bottom-centre), photo pixels: X,Y.
    #[arg(long, value_parser = parse_point)]
    at: (i32, i32),
    /// How far away it stands, metres.
    #[arg(long)]
    depth: f32,
    /// The composite (.png or .jpg).
    #[arg(long)]
    output: PathBuf,
    /// Points of known depth (x,y,depth_m CSV) to put a relative network in metres (needed
    /// unless the network is metric, like FastDepth).
    #[arg(long)]
    points: Option<PathBuf>,
    /// The fit with --points.
    #[arg(long, value_enum, default_value_t = wgdepth::scale::FitKind::ScaleShift)]
    fit: wgdepth::scale::FitKind,
    /// Run on the CPU reference instead of the GPU.
    #[arg(long)]
    cpu: bool,
}

fn parse_point(s: &str) -> std::result::Result<(i32, i32), String> {
    let bad = || format!("'{s}' is not X,Y (e.g. 320,300)");
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        x.trim().parse().map_err(|_| bad())?,
        y.trim().parse().map_err(|_| bad())?,
    ))
}

#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// A prediction (.npy, e.g. a --raw output) or a folder of them.
    #[arg(long, required_unless_present = "input", conflicts_with = "input")]
    pred: Option<PathBuf>,
    /// Instead of --pred: run the network on this image or folder of images and evaluate
    /// its outputs (--sense is then the network's).
    #[arg(long)]
    input: Option<PathBuf>,
    /// Run the network on the CPU reference instead of the GPU (with --input).
    #[arg(long)]
    cpu: bool,
    /// Ground truth (.npy in metres, or 16-bit PNG with --gt-scale), or a folder, matched
    /// to the predictions by file stem.
    #[arg(long)]
    gt: PathBuf,
    /// What larger predictions mean: depth (farther) or inverse (nearer).
    #[arg(long, value_enum, default_value_t = Sense::Depth)]
    sense: Sense,
    /// Alignment before the metrics.
    #[arg(long, value_enum, default_value_t = wgdepth::eval::Align::None)]
    align: wgdepth::eval::Align,
    /// Smallest valid depth, metres (exclusive).
    #[arg(long, default_value_t = 1e-3)]
    min_depth: f32,
    /// Largest valid depth, metres.
    #[arg(long, default_value_t = 10.0)]
    max_depth: f32,
    /// Crop.
    #[arg(long, value_enum, default_value_t = wgdepth::eval::Crop::None)]
    crop: wgdepth::eval::Crop,
    /// Divisor of 16-bit PNG ground truth (256 KITTI, 1000 millimetres, 5000 TUM).
    #[arg(long)]
    gt_scale: Option<f32>,
    /// Also write the results as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct StreamArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The frames' pixel format.
    #[arg(long, value_enum, default_value_t = FrameFormat::Rgb24)]
    format: FrameFormat,
    /// What each output frame holds: the raw output (little-endian f32), or 8- or 16-bit
    /// grey (near = bright, normalised per frame between its 1st and 99th percentile).
    #[arg(long, value_enum, default_value_t = StreamOut::Gray8)]
    out: StreamOut,
    /// One frame at a time instead of reading and writing while the GPU works.
    #[arg(long)]
    no_pipeline: bool,
}

/// `--format`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FrameFormat {
    /// 3 bytes per pixel, R G B, rows top to bottom.
    Rgb24,
}

/// `--out` of `stream`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StreamOut {
    /// f32 per pixel, little-endian, the network's own values.
    RawF32,
    /// 1 byte per pixel.
    Gray8,
    /// 2 bytes per pixel, little-endian.
    Gray16,
}

#[derive(Args)]
struct SoakArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Frames to run.
    #[arg(long, default_value_t = 1000)]
    frames: usize,
}

/// `--sense`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Sense {
    /// Larger = nearer (inverse depth, disparity).
    Inverse,
    /// Larger = farther (depth).
    Depth,
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Timed runs, with profiling off and again with it on.
    #[arg(long, default_value_t = 20)]
    runs: usize,
    /// Untimed runs before timing.
    #[arg(long, default_value_t = 3)]
    warmup: usize,
    /// Also write the report as JSON (schema in the README).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Skip the roofline microbenchmarks (no roof fractions in the table).
    #[arg(long)]
    no_roofline: bool,
    /// Kernel timing (cpu: no timestamps, whole-submission CPU timing only).
    #[arg(long, value_enum, default_value_t = Timing::Auto)]
    timing: Timing,
    /// Also time this many runs of the CPU reference (`--cpu`), interleaved with as many GPU
    /// runs, and print the ratio.
    #[arg(long, default_value_t = 0)]
    cpu_runs: usize,
    /// Also time the bokeh pipeline (network + depth of field, default options) per frame on
    /// this photo, at its resolution, beside the network alone.
    #[arg(long)]
    bokeh: Option<PathBuf>,
}

/// `--timing`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Timing {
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
    fn mode(self) -> Option<TimingMode> {
        match self {
            Timing::Auto => None,
            Timing::InsidePass => Some(TimingMode::InsidePass),
            Timing::PassPerKernel => Some(TimingMode::PassPerKernel),
            Timing::Cpu => Some(TimingMode::CpuOnly),
        }
    }
}

#[derive(Args)]
struct ProfileArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Chrome trace event JSON to write.
    #[arg(long)]
    trace: PathBuf,
    /// Frames to profile.
    #[arg(long, default_value_t = 3)]
    frames: usize,
}

fn model_help() -> String {
    format!(
        "Network: {}; default: detected from --weights, or {} with bundled weights",
        models::names(),
        models::DEFAULT_ARCH
    )
}

fn size_help() -> String {
    let rules: Vec<String> = Arch::ALL
        .iter()
        .map(|a| {
            format!(
                "{a}: multiples of {}, default {}",
                a.size_multiple(),
                a.default_size()
            )
        })
        .collect();
    format!("Network input size WIDTHxHEIGHT ({})", rules.join("; "))
}

fn parse_arch(s: &str) -> std::result::Result<Arch, String> {
    s.parse().map_err(|e: Error| e.to_string())
}

/// A [`wgdepth::named_enum!`] choice by name.
fn parse_choice<T: std::str::FromStr<Err = String>>(s: &str) -> std::result::Result<T, String> {
    s.parse()
}

fn parse_depthwise_pixels(s: &str) -> std::result::Result<usize, String> {
    match s {
        "8" => Ok(8),
        "16" => Ok(16),
        _ => Err("expected 8 or 16".to_string()),
    }
}

fn parse_on_off(s: &str) -> std::result::Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err("expected on or off".to_string()),
    }
}

fn parse_head(s: &str) -> std::result::Result<Head, String> {
    s.parse().map_err(|e: Error| e.to_string())
}

impl ModelArgs {
    /// The options for one image: the library's [`Workload::OneImage`] hint.
    fn gpu_options_one_frame(&self) -> GpuOptions {
        GpuOptions {
            workload: Workload::OneImage,
            ..self.gpu_options()
        }
    }

    fn gpu_options(&self) -> GpuOptions {
        GpuOptions {
            pointwise: self.pointwise,
            conv_weights: self.conv_weights,
            conv_kernel: self.conv_kernel,
            conv_tile: self.conv_tile,
            winograd: self.winograd,
            depthwise_pixels: self.depthwise_pixels,
            precision: self.precision,
            workload: Workload::Frames,
        }
    }

    fn request(&self) -> LoadRequest {
        LoadRequest {
            arch: self.model,
            weights: self.weights.clone(),
            size: self.size,
            head: self.head,
            upsample: self.upsample,
        }
    }
}

/// The PNG and JPEG images in `dir`, sorted by name.
fn images_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::input(dir, format!("cannot be listed: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(Error::input(dir, "holds no PNG or JPEG images"));
    }
    Ok(v)
}

/// A folder frame in flight: (name, source size, when it was read) and its output.
type FolderFrame = ((String, Size, Instant), wgdepth::Tensor);

/// `run --input DIR`: every image, one model load; a bad image is reported by name and the
/// rest still run; a summary at the end, non-zero exit if any failed.
fn run_folder(args: &RunArgs) -> Result<()> {
    use std::io::IsTerminal;
    if args.output_dir.is_none() && args.raw_dir.is_none() {
        return Err(Error::argument(
            "--output-dir",
            "nothing to write: with a folder --input pass --output-dir and/or --raw-dir",
        ));
    }
    for d in [&args.output_dir, &args.raw_dir].into_iter().flatten() {
        std::fs::create_dir_all(d).map_err(|e| Error::output(d, e))?;
    }
    let images = images_in(&args.input)?;
    let model = models::load(&args.model.request())?;
    let cfg = model.config;
    let ctx = if args.cpu {
        None
    } else {
        Some(GpuContext::new(args.model.adapter.as_deref())?)
    };
    let gpu = match &ctx {
        Some(c) => Some(GpuGraph::with_options(
            c,
            &model.graph,
            args.model.gpu_options(),
        )?),
        None => None,
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(images.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames, {per_sec}, ETA {eta} {msg}",
            )
            .expect("template"),
        );
        bar
    });
    let (t0, mut latencies, mut failed) = (Instant::now(), Vec::new(), 0usize);
    let report = |line: String, error: bool| match &bar {
        Some(b) => {
            if error {
                b.println(&line);
            }
            b.inc(1);
        }
        None => eprintln!("{line}"),
    };
    // Writes one frame's outputs; returns its latency (from when it was read).
    let write =
        |name: &str, size: Size, started: Instant, depth: &wgdepth::Tensor| -> Result<f64> {
            if let Some(d) = &args.raw_dir {
                image_io::write_raw(&d.join(format!("{name}.npy")), depth)?;
            }
            if let Some(d) = &args.output_dir {
                let p = d.join(format!("{name}.png"));
                image_io::write_color(&p, depth, size, cfg.arch.larger())?;
            }
            Ok(ms(started))
        };
    let mut pipeline = gpu
        .as_ref()
        .map(|g| g.pipeline::<(String, Size, Instant)>(if args.no_pipeline { 1 } else { 2 }));
    let count = images.len();
    let finish = |done: FolderFrame, latencies: &mut Vec<f64>, failed: &mut usize| {
        let ((name, size, started), depth) = done;
        match write(&name, size, started, &depth) {
            Ok(took) => {
                latencies.push(took);
                let n = latencies.len() + *failed;
                report(format!("frame {n}/{count} {name}: {took:.1} ms"), false);
            }
            Err(e) => {
                *failed += 1;
                report(format!("error: {e}"), true);
            }
        }
    };
    for path in &images {
        let name = path
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
        let t = Instant::now();
        let step = (|| -> Result<Option<FolderFrame>> {
            let input = image_io::load_input(path, cfg.size)?;
            let tag = (name.clone(), input.source_size, t);
            match &mut pipeline {
                Some(p) => p.submit(&[&input.tensor], tag),
                None => Ok(Some((tag, model.graph.run_cpu(&input.tensor)?))),
            }
        })();
        match step {
            Ok(Some(done)) => finish(done, &mut latencies, &mut failed),
            Ok(None) => {}
            Err(e) => {
                failed += 1;
                report(format!("error: {e}"), true);
            }
        }
    }
    if let Some(p) = &mut pipeline {
        while let Some(done) = p.pop()? {
            finish(done, &mut latencies, &mut failed);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let total_s = t0.elapsed().as_secs_f64();
    println!(
        "{} ({}) at {} on {}: {} of {} frames, latency mean {:.1} ms, median {:.1} ms, p90 {:.1} ms, {:.2} frames/s{}",
        cfg.arch,
        display_path(&model.weights_path),
        cfg.size,
        ctx.as_ref()
            .map_or("CPU reference".to_string(), |c| c.describe()),
        latencies.len(),
        images.len(),
        latencies.iter().sum::<f64>() / latencies.len().max(1) as f64,
        bench::median(&latencies),
        bench::percentile(&latencies, 90.0),
        latencies.len() as f64 / total_s,
        if gpu.is_some() && !args.no_pipeline {
            ", 2 frames in flight"
        } else {
            ""
        }
    );
    if failed > 0 {
        return Err(Error::input(
            &args.input,
            format!(
                "had {failed} of {} images that failed (named above)",
                images.len()
            ),
        ));
    }
    Ok(())
}

fn run(args: &RunArgs) -> Result<()> {
    if args.input.is_dir() {
        return run_folder(args);
    }
    if args.output.is_none() && args.raw.is_none() {
        return Err(Error::argument(
            "--output",
            "nothing to write: pass --output depth.png and/or --raw depth.npy",
        ));
    }
    let t0 = Instant::now();
    let mut request = args.model.request();
    // An array input has one size; run at it unless --size says otherwise.
    if request.size.is_none() {
        request.size = image_io::npy_input_size(&args.input);
    }
    let model = models::load(&request)?;
    let cfg = model.config;
    let input = image_io::load_input(&args.input, cfg.size)?;
    let (device, depth, infer_ms) = if args.cpu {
        let t = Instant::now();
        let d = model.graph.run_cpu(&input.tensor)?;
        ("CPU reference".to_string(), d, ms(t))
    } else {
        let ctx = GpuContext::new(args.model.adapter.as_deref())?;
        let gpu = GpuGraph::with_options(&ctx, &model.graph, args.model.gpu_options_one_frame())?;
        let t = Instant::now();
        let d = gpu.run(&input.tensor)?;
        (ctx.describe(), d, ms(t))
    };
    if let Some(p) = &args.raw {
        image_io::write_raw(p, &depth)?;
    }
    if let Some(p) = &args.output {
        image_io::write_color(p, &depth, input.source_size, cfg.arch.larger())?;
    }
    println!(
        "{} ({} via {}, {}) at {} on {device}: inference {infer_ms:.1} ms, total {:.1} ms",
        cfg.arch,
        display_path(&model.weights_path),
        model.arch_source,
        cfg.describe_choices(),
        cfg.size,
        ms(t0)
    );
    let mut wrote = Vec::new();
    if let Some(p) = &args.output {
        wrote.push(format!(
            "{} ({} magma, bright = nearer{})",
            p.display(),
            input.source_size,
            match cfg.arch.larger() {
                models::Larger::Nearer => "",
                models::Larger::Farther => ", the output inverted",
                models::Larger::NegatedNearer => ", the output negated",
            }
        ));
    }
    if let Some(p) = &args.raw {
        wrote.push(format!(
            "{} (float32 [{}, {}], {})",
            p.display(),
            depth.h,
            depth.w,
            cfg.arch.output_sense()
        ));
    }
    println!("wrote {}", wrote.join(" and "));
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// A depth map `.npy` of shape [H,W] (leading or trailing 1-dimensions allowed).
fn load_depth(path: &Path) -> Result<wgdepth::Tensor> {
    image_io::read_map(path, None)
}

fn bokeh(args: &BokehArgs) -> Result<()> {
    let t0 = Instant::now();
    let opts = wgdepth::bokeh::BokehOptions {
        focus: args.focus,
        kernel: args.kernel,
        sigma: args.sigma.unwrap_or(0.0),
        feather: args.feather,
    };
    opts.check()?;
    let photo = image_io::load_photo(&args.input)?;
    let (mut graph, first, larger, source) = match (&args.depth, args.sense) {
        (Some(d), Some(sense)) => {
            let depth = load_depth(d)?;
            let larger = sense.larger();
            let graph = wgdepth::graph::Graph::new(depth.size().with_channels(1));
            (graph, depth, larger, format!("depth map {}", d.display()))
        }
        _ => {
            let model = models::load(&args.model.request())?;
            let cfg = model.config;
            let input = image_io::load_input(&args.input, cfg.size)?;
            let what = format!(
                "{} ({}) at {}",
                cfg.arch,
                display_path(&model.weights_path),
                cfg.size
            );
            (model.graph, input.tensor, cfg.arch.larger(), what)
        }
    };
    let nodes = wgdepth::bokeh::append(&mut graph, photo.size(), larger, &opts)?;
    let mut outputs = vec![(nodes.output, &args.output, "--output")];
    if let Some(m) = &args.mask {
        outputs.push((nodes.mask, m, "--mask"));
    }
    let inputs = [&first, &photo];
    let ctx = if args.cpu {
        None
    } else {
        Some(GpuContext::new(args.model.adapter.as_deref())?)
    };
    let mut infer_ms = 0.0;
    for (tensor, path, flag) in outputs {
        graph.output = tensor;
        let t = Instant::now();
        let image = run_graph(ctx.as_ref(), &args.model, &graph, &inputs)?;
        infer_ms += ms(t);
        image_io::write_image(path, &image, flag)?;
    }
    let device = ctx
        .as_ref()
        .map_or("CPU reference".to_string(), |c| c.describe());
    println!(
        "bokeh from {source} on {device}: focus {}, {}x{} Gaussian (sigma {:.2}), feather {}, {} photo: {infer_ms:.1} ms, total {:.1} ms",
        opts.focus,
        opts.kernel,
        opts.kernel,
        if opts.sigma > 0.0 {
            opts.sigma
        } else {
            0.3 * ((opts.kernel as f64 - 1.0) * 0.5 - 1.0) + 0.8
        },
        opts.feather,
        photo.size(),
        ms(t0)
    );
    let mask = args.mask.as_ref().map_or(String::new(), |m| {
        format!(" and {} (white = blurred)", m.display())
    });
    println!("wrote {} (far side blurred){mask}", args.output.display());
    Ok(())
}

/// Times the network alone and the network + bokeh graph, alternating (ABBA), on `photo`.
fn bench_bokeh(
    ctx: &GpuContext,
    model: &models::LoadedModel,
    photo: &Path,
    args: &BenchArgs,
) -> Result<()> {
    let image = image_io::load_photo(photo)?;
    let input = image_io::load_input(photo, model.config.size)?.tensor;
    let mut graph = model.graph.clone();
    let opts = wgdepth::bokeh::BokehOptions::default();
    wgdepth::bokeh::append(&mut graph, image.size(), model.config.arch.larger(), &opts)?;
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

impl Sense {
    fn larger(self) -> models::Larger {
        match self {
            Sense::Inverse => models::Larger::Nearer,
            Sense::Depth => models::Larger::Farther,
        }
    }
}

/// Runs the model of `args` on `photo`: its raw output and the network.
/// Runs `graph` once on `inputs`: on the GPU of `ctx` with the kernel choices of `model`, or
/// on the CPU reference without one.
fn run_graph(
    ctx: Option<&GpuContext>,
    model: &ModelArgs,
    graph: &wgdepth::graph::Graph,
    inputs: &[&wgdepth::Tensor],
) -> Result<wgdepth::Tensor> {
    match ctx {
        None => graph.run_cpu_inputs(inputs),
        Some(ctx) => {
            GpuGraph::with_options(ctx, graph, model.gpu_options_one_frame())?.run_inputs(inputs)
        }
    }
}

fn predict(model: &ModelArgs, photo: &Path, cpu: bool) -> Result<(wgdepth::Tensor, Arch, String)> {
    let loaded = models::load(&model.request())?;
    let cfg = loaded.config;
    let input = image_io::load_input(photo, cfg.size)?;
    let ctx = (!cpu)
        .then(|| GpuContext::new(model.adapter.as_deref()))
        .transpose()?;
    let out = run_graph(ctx.as_ref(), model, &loaded.graph, &[&input.tensor])?;
    let what = format!("{} ({})", cfg.arch, display_path(&loaded.weights_path));
    Ok((out, cfg.arch, what))
}

fn scale(args: &ScaleArgs) -> Result<()> {
    use wgdepth::scale;
    let photo = image_io::load_photo(&args.input)?.size();
    let points = scale::read_points(&args.points)?;
    let (pred, larger, source) = match (&args.pred, args.sense) {
        (Some(p), Some(sense)) => (load_depth(p)?, sense.larger(), p.display().to_string()),
        _ => {
            let (pred, arch, what) = predict(&args.model, &args.input, args.cpu)?;
            (pred, arch.larger(), what)
        }
    };
    let opts = scale::FitOptions {
        kind: args.fit,
        inlier: args.inlier,
    };
    let fit = scale::fit_scale(&pred, photo, &points, larger, &opts)?;
    let metric = fit.apply(&pred);
    image_io::write_raw(&args.raw, &metric)?;
    if let Some(p) = &args.output {
        image_io::write_color(p, &metric, photo, models::Larger::Farther)?;
    }
    let outliers: Vec<usize> = points
        .iter()
        .zip(&fit.inliers)
        .filter(|(_, i)| !**i)
        .map(|(p, _)| p.line)
        .collect();
    let inliers = points.len() - outliers.len();
    let json_to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let say = |line: String| {
        if json_to_stdout {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
    };
    say(format!(
        "fit {} to {source}: s = {:.6}, t = {:.6}; {inliers} of {} points inliers (within {:.0}%), RMS relative error {:.2}%{}",
        fit.formula(),
        fit.scale,
        fit.shift,
        points.len(),
        args.inlier * 100.0,
        fit.residual * 100.0,
        if outliers.is_empty() {
            String::new()
        } else {
            format!("; outliers on lines {outliers:?}")
        }
    ));
    if let Some(p) = &args.json {
        let doc = serde_json::json!({
            "model": fit.formula(),
            "fit": format!("{:?}", fit.kind),
            "scale": fit.scale,
            "shift": fit.shift,
            "points": points.len(),
            "inliers": inliers,
            "outlier_lines": outliers,
            "residual": fit.residual,
        });
        let text = serde_json::to_string_pretty(&doc).expect("JSON");
        if json_to_stdout {
            println!("{text}");
        } else {
            write_atomically(p, text.as_bytes())?;
        }
    }
    say(format!(
        "wrote {} (float32 [{}, {}], metres)",
        args.raw.display(),
        metric.h,
        metric.w
    ));
    Ok(())
}

fn occlude(args: &OccludeArgs) -> Result<()> {
    let photo = image_io::load_photo(&args.input)?;
    let sprite = match &args.object {
        Some(p) => image_io::load_rgba(p)?,
        None => wgdepth::occlusion::default_sprite(),
    };
    let loaded = models::load(&args.model.request())?;
    let arch = loaded.config.arch;
    if args.points.is_none() && !arch.def().metric {
        return Err(Error::argument(
            "--points",
            format!(
                "{arch}'s output is not in metres: pass --points x,y,depth_m rows to scale it (or --model fastdepth)"
            ),
        ));
    }
    let input = image_io::load_input(&args.input, loaded.config.size)?;
    let source = format!("{arch} ({})", display_path(&loaded.weights_path));
    let ctx = if args.cpu {
        None
    } else {
        Some(GpuContext::new(args.model.adapter.as_deref())?)
    };
    let run = |graph: &wgdepth::graph::Graph, inputs: &[&wgdepth::Tensor]| {
        run_graph(ctx.as_ref(), &args.model, graph, inputs)
    };
    // A metric network's output feeds the composite in the same graph (one upload, one
    // command buffer); a points fit needs the prediction back on the CPU first.
    let (mut graph, depth, how) = match &args.points {
        Some(p) => {
            let pred = run(&loaded.graph, &[&input.tensor])?;
            let points = wgdepth::scale::read_points(p)?;
            let opts = wgdepth::scale::FitOptions {
                kind: args.fit,
                ..Default::default()
            };
            let fit =
                wgdepth::scale::fit_scale(&pred, photo.size(), &points, arch.larger(), &opts)?;
            let how = format!(
                "{} fitted to {} points ({})",
                fit.formula(),
                points.len(),
                p.display()
            );
            let metric = fit.apply(&pred);
            let graph = wgdepth::graph::Graph::new(metric.size().with_channels(1));
            (graph, metric, how)
        }
        None => (loaded.graph, input.tensor, "metric output".to_string()),
    };
    wgdepth::occlusion::append(&mut graph, photo.size(), sprite.size(), args.at, args.depth)?;
    let out = run(&graph, &[&depth, &photo, &sprite])?;
    image_io::write_image(&args.output, &out, "--output")?;
    println!(
        "placed a {} object at {},{} {} m away in {} ({source}, {how}); wrote {}",
        sprite.size(),
        args.at.0,
        args.at.1,
        args.depth,
        photo.size(),
        args.output.display()
    );
    Ok(())
}

/// (name, prediction, ground truth) pairs: two files, or two folders matched by stem.
fn eval_pairs(pred: &Path, gt: &Path) -> Result<Vec<(String, PathBuf, PathBuf)>> {
    let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned());
    if !pred.is_dir() {
        let name = stem(pred).unwrap_or_default();
        return Ok(vec![(name, pred.to_path_buf(), gt.to_path_buf())]);
    }
    if !gt.is_dir() {
        return Err(Error::argument(
            "--gt",
            format!(
                "--pred '{}' is a folder, so --gt must be one too",
                pred.display()
            ),
        ));
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(pred)
        .map_err(|e| Error::input(pred, format!("cannot be listed: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy")))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::input(pred, "holds no .npy predictions"));
    }
    files
        .into_iter()
        .map(|p| {
            let name = stem(&p).unwrap_or_default();
            let g = ["npy", "png"]
                .iter()
                .map(|ext| gt.join(format!("{name}.{ext}")))
                .find(|g| g.exists())
                .ok_or_else(|| {
                    Error::input(
                        &p,
                        format!(
                            "has no ground truth {name}.npy or {name}.png in '{}'",
                            gt.display()
                        ),
                    )
                })?;
            Ok((name, p, g))
        })
        .collect()
}

fn eval(args: &EvalArgs) -> Result<()> {
    use wgdepth::eval::{self, Metrics};
    let opts = eval::EvalOptions {
        align: args.align,
        min_depth: args.min_depth,
        max_depth: args.max_depth,
        crop: args.crop,
        larger: args.sense.larger(),
    };
    let mut frames = Vec::new();
    let mut opts = opts;
    // With --input, the network's outputs by image stem, run here.
    let mut predicted = std::collections::HashMap::new();
    let pairs = match (&args.pred, &args.input) {
        (Some(p), _) => eval_pairs(p, &args.gt)?,
        (None, Some(input)) => {
            let images = if input.is_dir() {
                images_in(input)?
            } else {
                vec![input.clone()]
            };
            let model = models::load(&args.model.request())?;
            opts.larger = model.config.arch.larger();
            let gpu = if args.cpu {
                None
            } else {
                let ctx = GpuContext::new(args.model.adapter.as_deref())?;
                Some(GpuGraph::with_options(
                    &ctx,
                    &model.graph,
                    args.model.gpu_options(),
                )?)
            };
            let mut pairs = Vec::new();
            for image in images {
                let tensor = image_io::load_input(&image, model.config.size)?.tensor;
                let out = match &gpu {
                    Some(g) => g.run(&tensor)?,
                    None => model.graph.run_cpu(&tensor)?,
                };
                let name = image
                    .file_stem()
                    .map_or(String::new(), |s| s.to_string_lossy().into_owned());
                let gt = if args.gt.is_dir() {
                    ["npy", "png"]
                        .iter()
                        .map(|ext| args.gt.join(format!("{name}.{ext}")))
                        .find(|g| g.exists())
                        .ok_or_else(|| {
                            Error::input(
                                &image,
                                format!(
                                    "has no ground truth {name}.npy or {name}.png in '{}'",
                                    args.gt.display()
                                ),
                            )
                        })?
                } else {
                    args.gt.clone()
                };
                predicted.insert(image.clone(), out);
                pairs.push((name, image, gt));
            }
            pairs
        }
        (None, None) => unreachable!("clap requires --pred or --input"),
    };
    for (name, p, g) in pairs {
        let pred = match predicted.remove(&p) {
            Some(t) => t,
            None => image_io::read_map(&p, None)?,
        };
        let gt = image_io::read_map(&g, args.gt_scale)?;
        let r = eval::evaluate(&p.display().to_string(), &pred, &gt, &opts)?;
        if r.resized {
            eprintln!(
                "{name}: prediction {} resized (bilinear) to the ground truth's {}",
                pred.size(),
                gt.size()
            );
        }
        frames.push(eval::FrameResult { name, ..r });
    }
    let mean = Metrics::mean(&frames.iter().map(|f| f.metrics).collect::<Vec<_>>());
    let valid: usize = frames.iter().map(|f| f.valid_pixels).sum();
    println!(
        "{} frame(s), {valid} valid pixels, align {:?}: abs_rel {:.4}  sq_rel {:.4}  rmse {:.4}  rmse_log {:.4}  d1 {:.4}  d2 {:.4}  d3 {:.4}",
        frames.len(),
        args.align,
        mean.abs_rel,
        mean.sq_rel,
        mean.rmse,
        mean.rmse_log,
        mean.delta1,
        mean.delta2,
        mean.delta3
    );
    if let Some(j) = &args.json {
        let doc = serde_json::json!({"mean": mean, "frames": frames});
        write_atomically(
            j,
            serde_json::to_string_pretty(&doc).expect("JSON").as_bytes(),
        )?;
        println!("wrote {}", j.display());
    }
    Ok(())
}

/// Reads one frame of `len` bytes; `None` at a clean end of the stream.
fn read_frame(input: &mut impl std::io::Read, buf: &mut [u8], frame: usize) -> Result<Option<()>> {
    let mut got = 0;
    while got < buf.len() {
        match input.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Error::input("stdin", format!("cannot be read: {e}"))),
        }
    }
    match got {
        0 => Ok(None),
        n if n == buf.len() => Ok(Some(())),
        n => Err(Error::input(
            "stdin",
            format!("ends inside frame {frame}: {n} of its {} bytes", buf.len()),
        )),
    }
}

/// One depth frame as bytes.
fn encode_frame(depth: &wgdepth::Tensor, out: StreamOut, larger: models::Larger) -> Vec<u8> {
    match out {
        StreamOut::RawF32 => depth.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
        StreamOut::Gray8 | StreamOut::Gray16 => {
            let near: Vec<f32> = depth
                .data
                .iter()
                .map(|&v| wgdepth::ops::near_high(v, larger))
                .collect();
            let t = wgdepth::colormap::normalize(&near);
            if out == StreamOut::Gray8 {
                t.iter().map(|v| (v * 255.0).round() as u8).collect()
            } else {
                t.iter()
                    .flat_map(|v| ((v * 65535.0).round() as u16).to_le_bytes())
                    .collect()
            }
        }
    }
}

fn stream(args: &StreamArgs) -> Result<()> {
    use std::io::Write;
    let Some(size) = args.model.size else {
        return Err(Error::argument(
            "--size",
            "--size WxH (the frames' size, which the network runs at) is required",
        ));
    };
    let FrameFormat::Rgb24 = args.format;
    let model = models::load(&args.model.request())?;
    let larger = model.config.arch.larger();
    let ctx = GpuContext::new(args.model.adapter.as_deref())?;
    let gpu = GpuGraph::with_options(&ctx, &model.graph, args.model.gpu_options())?;
    let mut pipeline = gpu.pipeline::<usize>(if args.no_pipeline { 1 } else { 2 });
    let (mut stdin, stdout) = (std::io::stdin().lock(), std::io::stdout());
    let mut stdout = std::io::BufWriter::new(stdout.lock());
    let mut buf = vec![0u8; size.w * size.h * 3];
    let t0 = Instant::now();
    let mut written = 0usize;
    // A closed stdout (the reader went away) ends the stream quietly.
    let mut emit = |depth: &wgdepth::Tensor| -> Result<bool> {
        let bytes = encode_frame(depth, args.out, larger);
        match stdout.write_all(&bytes).and_then(|_| stdout.flush()) {
            Ok(()) => {
                written += 1;
                Ok(true)
            }
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
            Err(e) => Err(Error::output("stdout", e)),
        }
    };
    let mut frame = 0;
    while read_frame(&mut stdin, &mut buf, frame + 1)?.is_some() {
        frame += 1;
        let data = buf.iter().map(|&b| b as f32 / 255.0).collect();
        let input = wgdepth::Tensor::new(size.h, size.w, 3, data);
        if let Some((_, depth)) = pipeline.submit(&[&input], frame)?
            && !emit(&depth)?
        {
            return Ok(());
        }
    }
    while let Some((_, depth)) = pipeline.pop()? {
        if !emit(&depth)? {
            return Ok(());
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    eprintln!(
        "{} frames of {} at {size} on {}: {:.2} frames/s{}",
        written,
        model.config.arch,
        ctx.describe(),
        written as f64 / secs.max(1e-9),
        if args.no_pipeline {
            ""
        } else {
            ", 2 frames in flight"
        }
    );
    Ok(())
}

fn soak(args: &SoakArgs) -> Result<()> {
    if args.frames == 0 {
        return Err(Error::argument("--frames", "--frames must be at least 1"));
    }
    let ctx = GpuContext::new(args.model.adapter.as_deref())?;
    let model = models::load(&args.model.request())?;
    println!(
        "soak: {} frames of {} at {} on {}",
        args.frames,
        model.config.arch,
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

fn bench(args: &BenchArgs) -> Result<()> {
    let timing = args.timing.mode();
    let ctx = GpuContext::new(args.model.adapter.as_deref())?;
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
        model.config.arch,
        model.config.size,
        ctx.describe()
    );
    if let Some(mode) = timing {
        let supported = match mode {
            TimingMode::InsidePass => TimingMode::best(ctx.features) == TimingMode::InsidePass,
            TimingMode::PassPerKernel => ctx.has_timestamps(),
            TimingMode::CpuOnly => true,
        };
        if !supported {
            let name = args.timing.to_possible_value().expect("named");
            return Err(Error::argument(
                "--timing",
                format!(
                    "--timing {} is not supported by {}",
                    name.get_name(),
                    ctx.describe()
                ),
            ));
        }
    }
    let opts = bench::BenchOptions {
        gpu: args.model.gpu_options(),
        runs: args.runs,
        warmup: args.warmup,
        timing,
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

fn profile(args: &ProfileArgs) -> Result<()> {
    if args.frames == 0 {
        return Err(Error::argument("--frames", "--frames must be at least 1"));
    }
    let ctx = GpuContext::new(args.model.adapter.as_deref())?;
    let model = models::load(&args.model.request())?;
    let gpu = GpuGraph::with_options(&ctx, &model.graph, args.model.gpu_options())?;
    gpu.run(&bench::bench_input(&model.graph))?; // warm-up, not traced
    let doc = bench::trace(&gpu, &model.graph, args.frames)?;
    let text = serde_json::to_string(&doc).expect("JSON");
    write_atomically(&args.trace, text.as_bytes())?;
    println!(
        "wrote {}: {} frames of {} at {}, {} kernel slices per frame, on {} (open in ui.perfetto.dev or chrome://tracing)",
        args.trace.display(),
        args.frames,
        model.config.arch,
        model.config.size,
        gpu.dispatches().len(),
        ctx.describe()
    );
    Ok(())
}

fn roofline_cmd(adapter: Option<&str>) -> Result<()> {
    let ctx = GpuContext::new(adapter)?;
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

fn display_path(p: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

fn import(input: &Path, out: &Path) -> Result<()> {
    let Some(importer) = models::importer_for(input) else {
        return Err(Error::argument(
            "input",
            format!(
                "'{}' is not a file wgdepth imports: expected a .tflite file or a TF.js model.json",
                input.display()
            ),
        ));
    };
    let imported = importer(input)?;
    // Build the network at its default size, so the file is checked against everything the
    // graph reads before anything is written.
    let file = weights::WeightFile::from_tensors(
        &input.display().to_string(),
        imported.tensors.clone(),
        imported.metadata.clone(),
    );
    let (arch, _) = models::detect_arch(&file, None)?;
    let config = models::resolve_config(&file, arch, None, None, None)?;
    arch.build(&file, &config)?;
    let bytes = weights::to_bytes(&imported.tensors, &imported.metadata, StoreDtype::F32)?;
    write_atomically(out, &bytes)?;
    let n: usize = imported.tensors.values().map(|(_, v)| v.len()).sum();
    println!(
        "wrote {}: {arch} from {} ({} tensors, {n} values, f32)",
        out.display(),
        input.display(),
        imported.tensors.len()
    );
    Ok(())
}

fn synth_weights(model: Option<Arch>, out_dir: &Path, seed: u64) -> Result<()> {
    std::fs::create_dir_all(out_dir).map_err(|e| Error::output(out_dir, e))?;
    // Without --model: every network that ships synthetic weights, so the shipped files can
    // be remade exactly.
    let archs: Vec<Arch> = model.map_or_else(
        || {
            Arch::ALL
                .into_iter()
                .filter(|a| a.def().synthetic_weights.is_some())
                .collect()
        },
        |a| vec![a],
    );
    for arch in archs {
        let (tensors, meta) = arch.synthetic_weights(seed);
        let bytes = weights::to_bytes(&tensors, &meta, StoreDtype::F16)?;
        let name = arch.def().synthetic_weights.map_or_else(
            || format!("{}_synthetic.safetensors", arch.name()),
            |p| {
                Path::new(p)
                    .file_name()
                    .expect("file name")
                    .to_string_lossy()
                    .into_owned()
            },
        );
        let path = out_dir.join(name);
        write_atomically(&path, &bytes)?;
        let n: usize = tensors.values().map(|(_, v)| v.len()).sum();
        println!(
            "wrote {} ({} tensors, {n} values, f16, seed {seed})",
            path.display(),
            tensors.len()
        );
    }
    Ok(())
}

/// Parses the command line; usage mistakes become one line on stderr and exit code 2.
fn parse_cli() -> std::result::Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(
            e.kind(),
            ErrorKind::DisplayHelp
                | ErrorKind::DisplayVersion
                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        ) {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        // clap's message up to its first blank line, folded onto one line.
        let text = e.render().to_string();
        let head: Vec<&str> = text
            .lines()
            .take_while(|l| !l.trim().is_empty())
            .map(str::trim)
            .collect();
        eprintln!("{} (see wgdepth --help)", head.join(" "));
        ExitCode::from(2)
    })
}

fn main() -> ExitCode {
    // Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on every
    // device open without it, which reads like a failure; give them the temp directory.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: nothing else runs yet, so no thread reads the environment meanwhile.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    let cli = match parse_cli() {
        Ok(c) => c,
        Err(code) => return code,
    };
    let result = match &cli.command {
        Command::Info { adapter } => {
            context::info_report(adapter.as_deref()).map(|s| print!("{s}"))
        }
        Command::Run(args) => run(args),
        Command::Bokeh(args) => bokeh(args),
        Command::Scale(args) => scale(args),
        Command::Occlude(args) => occlude(args),
        Command::Eval(args) => eval(args),
        Command::Stream(args) => stream(args),
        Command::Soak(args) => soak(args),
        Command::Bench(args) => bench(args),
        Command::Profile(args) => profile(args),
        Command::Roofline { adapter } => roofline_cmd(adapter.as_deref()),
        Command::Import { input, out } => import(input, out),
        Command::SynthWeights {
            model,
            out_dir,
            seed,
        } => synth_weights(*model, out_dir, *seed),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

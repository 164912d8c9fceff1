//! `run`: a network on one image or array, or on every image of a folder (one model load,
//! frames pipelined, a bad image reported by name while the rest still run).

use std::path::{Path, PathBuf};

use clap::Args;
use web_time::Instant;
use wgdepth::folders::{self, OutputDirs};
use wgdepth::gpu::Pipeline;
use wgdepth::models::{self, LoadedModel};
use wgdepth::{Error, Result, Size, Tensor, bench, image_io};

use super::args::ModelArgs;
use super::{device_name, display_path, gpu_graph, ms, run_on};

#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// PNG/JPEG image (resized to the network size), float32/64 .npy [H,W,3], or a folder
    /// of PNG/JPEG images (with --output-dir and/or --raw-dir).
    #[arg(long)]
    pub input: PathBuf,
    /// Colour depth map (magma, 1st-99th percentile, bright = near for every network), at
    /// the input image's size.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Raw network output as float32 .npy [H,W] at network resolution.
    #[arg(long)]
    pub raw: Option<PathBuf>,
    /// With a folder --input: write each image's colour map here, as <name>.png.
    #[arg(long)]
    pub output_dir: Option<PathBuf>,
    /// With a folder --input: write each image's raw output here, as <name>.npy.
    #[arg(long)]
    pub raw_dir: Option<PathBuf>,
    /// With a folder --input: one frame at a time instead of the next frame's decode and
    /// upload overlapping the GPU's work on this one.
    #[arg(long)]
    pub no_pipeline: bool,
    /// Run the CPU reference instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
}

/// `run`: one image, or every image of a folder `--input`.
pub fn run(args: &RunArgs) -> Result<()> {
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
    let mut request = args.model.request_for(&args.input);
    // An array input has one size; run at it unless --size says otherwise.
    if request.size.is_none() {
        request.size = image_io::npy_input_size(&args.input);
    }
    let model = models::load(&request)?;
    let cfg = model.config;
    let input = image_io::load_input(&args.input, cfg.size)?;
    let (device, depth, infer_ms) = run_one(args, &model, &input.tensor)?;
    if let Some(p) = &args.raw {
        image_io::write_raw(p, &depth)?;
    }
    if let Some(p) = &args.output {
        image_io::write_color(p, &depth, input.source_size, model.larger)?;
    }
    println!(
        "{} ({} via {}, {}) at {} on {device}: inference {infer_ms:.1} ms, total {:.1} ms",
        model.name(),
        display_path(&model.weights_path),
        model.arch_source,
        cfg.describe_choices(),
        cfg.size,
        ms(t0)
    );
    println!("wrote {}", written(args, &model, &depth, input.source_size));
    Ok(())
}

/// Runs the network once: (the device, the output, milliseconds of inference).
fn run_one(args: &RunArgs, model: &LoadedModel, input: &Tensor) -> Result<(String, Tensor, f64)> {
    let ctx = args.model.device.context_unless(args.cpu)?;
    let options = args.model.gpu_options_one_frame();
    let gpu = gpu_graph(ctx.as_ref(), &model.graph, options)?;
    let t = Instant::now();
    let depth = run_on(gpu.as_ref(), &model.graph, &[input])?;
    Ok((device_name(ctx.as_ref()), depth, ms(t)))
}

/// The files one `run` wrote, and what they hold.
fn written(args: &RunArgs, model: &LoadedModel, depth: &Tensor, source: Size) -> String {
    let mut wrote = Vec::new();
    if let Some(p) = &args.output {
        wrote.push(format!(
            "{} ({source} magma, bright = nearer{})",
            p.display(),
            match model.larger {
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
            model.output_sense()
        ));
    }
    wrote.join(" and ")
}

/// A folder frame on its way through the pipeline.
struct FrameTag {
    name: String,
    /// The image's own size, which its colour map is written at.
    source_size: Size,
    /// When it was read: its latency counts from here.
    started: Instant,
}

/// `run --input DIR`: every image, one model load; a bad image is reported by name and the
/// rest still run; a summary at the end, non-zero exit if any failed.
fn run_folder(args: &RunArgs) -> Result<()> {
    let dirs = OutputDirs {
        color: args.output_dir.clone(),
        raw: args.raw_dir.clone(),
    };
    if dirs.is_empty() {
        return Err(Error::argument(
            "--output-dir",
            "nothing to write: with a folder --input pass --output-dir and/or --raw-dir",
        ));
    }
    dirs.create()?;
    let images = folders::images_in(&args.input)?;
    let model = models::load(&args.model.request_for(&args.input))?;
    let ctx = args.model.device.context_unless(args.cpu)?;
    let gpu = gpu_graph(ctx.as_ref(), &model.graph, args.model.gpu_options())?;
    let t0 = Instant::now();
    let mut progress = Progress::new(images.len(), &dirs, &model);
    let mut pipeline = gpu
        .as_ref()
        .map(|g| g.pipeline::<FrameTag>(if args.no_pipeline { 1 } else { 2 }));
    for path in &images {
        match submit(path, &model, pipeline.as_mut()) {
            Ok(Some(done)) => progress.finish(done),
            Ok(None) => {}
            Err(e) => progress.fail(&e),
        }
    }
    if let Some(p) = &mut pipeline {
        while let Some(done) = p.pop()? {
            progress.finish(done);
        }
    }
    let pipelined = gpu.is_some() && !args.no_pipeline;
    let failed = progress.summarise(t0, &device_name(ctx.as_ref()), pipelined);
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

/// Reads one image and runs it: on the CPU reference at once, or into the GPU pipeline,
/// which hands back the frame it finished, if any.
fn submit(
    path: &Path,
    model: &LoadedModel,
    pipeline: Option<&mut Pipeline<'_, FrameTag>>,
) -> Result<Option<(FrameTag, Tensor)>> {
    let started = Instant::now();
    let input = image_io::load_input(path, model.config.size)?;
    let tag = FrameTag {
        name: folders::frame_name(path),
        source_size: input.source_size,
        started,
    };
    match pipeline {
        Some(p) => p.submit(&[&input.tensor], tag),
        None => Ok(Some((tag, model.graph.run_cpu(&input.tensor)?))),
    }
}

/// A folder run's progress: each frame's outputs written and reported (a bar on a terminal,
/// a line each otherwise), its latency kept for the summary.
struct Progress<'a> {
    bar: Option<indicatif::ProgressBar>,
    count: usize,
    dirs: &'a OutputDirs,
    model: &'a LoadedModel,
    latencies: Vec<f64>,
    failed: usize,
}

impl<'a> Progress<'a> {
    fn new(count: usize, dirs: &'a OutputDirs, model: &'a LoadedModel) -> Self {
        use std::io::IsTerminal;
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(count as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} frames, {per_sec}, ETA {eta} {msg}",
                )
                .expect("template"),
            );
            bar
        });
        Progress {
            bar,
            count,
            dirs,
            model,
            latencies: Vec::new(),
            failed: 0,
        }
    }

    /// One frame done: a line, or a step of the bar (errors printed above it).
    fn report(&self, line: String, error: bool) {
        match &self.bar {
            Some(b) => {
                if error {
                    b.println(&line);
                }
                b.inc(1);
            }
            None => eprintln!("{line}"),
        }
    }

    fn fail(&mut self, e: &Error) {
        self.failed += 1;
        self.report(format!("error: {e}"), true);
    }

    /// Writes a finished frame's outputs and reports it with its latency.
    fn finish(&mut self, (tag, depth): (FrameTag, Tensor)) {
        match self.write(&tag, &depth) {
            Ok(()) => {
                let took = ms(tag.started);
                self.latencies.push(took);
                let n = self.latencies.len() + self.failed;
                let line = format!("frame {n}/{} {}: {took:.1} ms", self.count, tag.name);
                self.report(line, false);
            }
            Err(e) => self.fail(&e),
        }
    }

    fn write(&self, tag: &FrameTag, depth: &Tensor) -> Result<()> {
        if let Some(p) = self.dirs.raw_path(&tag.name) {
            image_io::write_raw(&p, depth)?;
        }
        if let Some(p) = self.dirs.color_path(&tag.name) {
            let larger = self.model.larger;
            image_io::write_color(&p, depth, tag.source_size, larger)?;
        }
        Ok(())
    }

    /// Clears the bar and prints the summary line; the number of frames that failed.
    fn summarise(self, t0: Instant, device: &str, pipelined: bool) -> usize {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        let (cfg, latencies) = (self.model.config, &self.latencies);
        let total_s = t0.elapsed().as_secs_f64();
        println!(
            "{} ({}) at {} on {device}: {} of {} frames, latency mean {:.1} ms, median {:.1} ms, p90 {:.1} ms, {:.2} frames/s{}",
            self.model.name(),
            display_path(&self.model.weights_path),
            cfg.size,
            latencies.len(),
            self.count,
            latencies.iter().sum::<f64>() / latencies.len().max(1) as f64,
            bench::median(latencies),
            bench::percentile(latencies, 90.0),
            latencies.len() as f64 / total_s,
            if pipelined {
                ", 2 frames in flight"
            } else {
                ""
            }
        );
        self.failed
    }
}

//! Depth put to use on a photo: `bokeh` (the far side blurred), `scale` (the output fitted to
//! points of known depth, in metres) and `occlude` (a virtual object hidden where the scene
//! is nearer), each from the network or a given map.

use std::path::{Path, PathBuf};

use clap::Args;
use web_time::Instant;
use wgdepth::bokeh::BokehOptions;
use wgdepth::gpu::GpuContext;
use wgdepth::graph::Graph;
use wgdepth::models::{self, Larger};
use wgdepth::output::write_atomically;
use wgdepth::scale::{self, Fit, FitKind, Point};
use wgdepth::{Error, Result, Tensor, image_io};

use super::args::{ModelArgs, Sense, parse_choice, with_values};
use super::{device_name, display_path, gpu_graph, ms, run_on};

#[derive(Args)]
pub struct BokehArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The photo (PNG/JPEG); the effect runs at its full resolution.
    #[arg(long)]
    pub input: PathBuf,
    /// The blurred photo (.png or .jpg).
    #[arg(long)]
    pub output: PathBuf,
    /// Focus plane in normalised inverse depth (1 = nearest): farther pixels are blurred.
    #[arg(long, default_value_t = 0.7)]
    pub focus: f32,
    /// Gaussian kernel size (odd).
    #[arg(long, default_value_t = 25)]
    pub kernel: usize,
    /// Gaussian sigma (default: OpenCV's for the kernel size, 4.1 for 25).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Blend over this band of normalised inverse depth instead of a hard step.
    #[arg(long, default_value_t = 0.0)]
    pub feather: f32,
    /// Also write the focus mask (white = blurred) for inspection.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Use this depth map (float32/64 .npy [H,W], any resolution) instead of a network.
    #[arg(long, requires = "sense")]
    pub depth: Option<PathBuf>,
    /// What larger values of --depth mean: inverse (nearer) or depth (farther).
    #[arg(long, value_enum, requires = "depth")]
    pub sense: Option<Sense>,
    /// Run on the CPU reference instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
}

#[derive(Args)]
pub struct ScaleArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The photo the points are in (PNG/JPEG); the network runs on it unless --pred.
    #[arg(long)]
    pub input: PathBuf,
    /// CSV of x,y,depth_m rows in the photo's pixel coordinates (a header line allowed).
    #[arg(long)]
    pub points: PathBuf,
    /// Metric depth (float32 .npy [H,W], metres) at the prediction's resolution.
    #[arg(long)]
    pub raw: PathBuf,
    /// Also a colour map of it at the photo's size (bright = near).
    #[arg(long)]
    pub output: Option<PathBuf>,
    #[arg(long, value_parser = parse_choice::<FitKind>, default_value_t = FitKind::ScaleShift,
        help = with_values(
            "The model fitted (scale: `depth = s / pred` for inverse-depth networks, else \
             `depth = s * pred`; scale-shift: `1/depth = s * pred + t` or `depth = s * pred + t`)",
            FitKind::names(),
        ))]
    pub fit: FitKind,
    /// Inlier threshold, relative to each point's depth.
    #[arg(long, default_value_t = 0.1)]
    pub inlier: f32,
    /// Fit this saved network output (.npy [H,W]) instead of running a network.
    #[arg(long, requires = "sense")]
    pub pred: Option<PathBuf>,
    /// What larger values of --pred mean: inverse (nearer) or depth (farther).
    #[arg(long, value_enum, requires = "pred")]
    pub sense: Option<Sense>,
    /// Also give the fit as JSON: to this file, or to stdout with no value or `-` (the summary
    /// lines then go to stderr).
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Run the network on the CPU reference instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
}

#[derive(Args)]
pub struct OccludeArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The photo (PNG/JPEG).
    #[arg(long)]
    pub input: PathBuf,
    /// An RGBA sprite (PNG); default: wgdepth's own traffic cone.
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Where the object stands (its bottom-centre), photo pixels: X,Y.
    #[arg(long, value_parser = parse_point)]
    pub at: (i32, i32),
    /// How far away it stands, metres.
    #[arg(long)]
    pub depth: f32,
    /// The composite (.png or .jpg).
    #[arg(long)]
    pub output: PathBuf,
    /// Points of known depth (x,y,depth_m CSV) to put a relative network in metres (needed
    /// unless the network is metric, like FastDepth).
    #[arg(long)]
    pub points: Option<PathBuf>,
    #[arg(long, value_parser = parse_choice::<FitKind>, default_value_t = FitKind::ScaleShift,
        help = with_values("The fit with --points (as scale's --fit)", FitKind::names()))]
    pub fit: FitKind,
    /// Run on the CPU reference instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
}

fn parse_point(s: &str) -> std::result::Result<(i32, i32), String> {
    let bad = || format!("'{s}' is not X,Y (e.g. 320,300)");
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        x.trim().parse().map_err(|_| bad())?,
        y.trim().parse().map_err(|_| bad())?,
    ))
}

/// Runs `graph` once on `inputs`: on the GPU of `ctx` with the kernel choices of `model`, or
/// on the CPU reference without one.
fn run_graph(
    ctx: Option<&GpuContext>,
    model: &ModelArgs,
    graph: &Graph,
    inputs: &[&Tensor],
) -> Result<Tensor> {
    let gpu = gpu_graph(ctx, graph, model.gpu_options_one_frame())?;
    run_on(gpu.as_ref(), graph, inputs)
}

/// The network's output on `photo`, the sense of its values, and the network in words.
fn predict(model: &ModelArgs, photo: &Path, cpu: bool) -> Result<(Tensor, Larger, String)> {
    let loaded = models::load(&model.request_for(photo))?;
    let cfg = loaded.config;
    let input = image_io::load_input(photo, cfg.size)?;
    let ctx = model.device.context_unless(cpu)?;
    let out = run_graph(ctx.as_ref(), model, &loaded.graph, &[&input.tensor])?;
    let what = format!("{} ({})", loaded.name(), display_path(&loaded.weights_path));
    Ok((out, loaded.larger, what))
}

/// A depth map `.npy` of shape [H,W] (leading or trailing 1-dimensions allowed).
fn load_depth(path: &Path) -> Result<Tensor> {
    image_io::read_map(path, None)
}

/// `bokeh`: the blurred photo (and its mask), from the network or `--depth`.
pub fn bokeh(args: &BokehArgs) -> Result<()> {
    let t0 = Instant::now();
    let opts = BokehOptions {
        focus: args.focus,
        kernel: args.kernel,
        sigma: args.sigma.unwrap_or(0.0),
        feather: args.feather,
    };
    opts.check()?;
    let photo = image_io::load_photo(&args.input)?;
    let (mut graph, first, larger, source) = bokeh_depth(args)?;
    let nodes = wgdepth::bokeh::append(&mut graph, photo.size(), larger, &opts)?;
    let mut outputs = vec![(nodes.output, &args.output, "--output")];
    if let Some(m) = &args.mask {
        outputs.push((nodes.mask, m, "--mask"));
    }
    let inputs = [&first, &photo];
    let ctx = args.model.device.context_unless(args.cpu)?;
    let mut infer_ms = 0.0;
    for (tensor, path, flag) in outputs {
        graph.output = tensor;
        let t = Instant::now();
        let image = run_graph(ctx.as_ref(), &args.model, &graph, &inputs)?;
        infer_ms += ms(t);
        image_io::write_image(path, &image, flag)?;
    }
    println!(
        "bokeh from {source} on {}: focus {}, {}x{} Gaussian (sigma {:.2}), feather {}, {} photo: {infer_ms:.1} ms, total {:.1} ms",
        device_name(ctx.as_ref()),
        opts.focus,
        opts.kernel,
        opts.kernel,
        sigma(&opts),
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

/// Where bokeh's depth comes from: (the graph up to it, its first input, the sense of its
/// values, the source in words): `--depth` through an empty graph, or the network.
fn bokeh_depth(args: &BokehArgs) -> Result<(Graph, Tensor, Larger, String)> {
    if let (Some(d), Some(sense)) = (&args.depth, args.sense) {
        let depth = load_depth(d)?;
        let graph = Graph::new(depth.size().with_channels(1));
        return Ok((
            graph,
            depth,
            sense.larger(),
            format!("depth map {}", d.display()),
        ));
    }
    let model = models::load(&args.model.request_for(&args.input))?;
    let cfg = model.config;
    let input = image_io::load_input(&args.input, cfg.size)?;
    let what = format!(
        "{} ({}) at {}",
        model.name(),
        display_path(&model.weights_path),
        cfg.size
    );
    Ok((model.graph, input.tensor, model.larger, what))
}

/// The Gaussian's sigma: as given, or OpenCV's for the kernel size.
fn sigma(opts: &BokehOptions) -> f64 {
    if opts.sigma > 0.0 {
        opts.sigma
    } else {
        0.3 * ((opts.kernel as f64 - 1.0) * 0.5 - 1.0) + 0.8
    }
}

/// `scale`: the fitted map in metres (and its colour map), a summary, optionally JSON.
pub fn scale(args: &ScaleArgs) -> Result<()> {
    let photo = image_io::load_photo(&args.input)?.size();
    let points = scale::read_points(&args.points)?;
    let (pred, larger, source) = match (&args.pred, args.sense) {
        (Some(p), Some(sense)) => (load_depth(p)?, sense.larger(), p.display().to_string()),
        _ => predict(&args.model, &args.input, args.cpu)?,
    };
    let opts = scale::FitOptions {
        kind: args.fit,
        inlier: args.inlier,
    };
    let fit = scale::fit_scale(&pred, photo, &points, larger, &opts)?;
    let metric = fit.apply(&pred);
    image_io::write_raw(&args.raw, &metric)?;
    if let Some(p) = &args.output {
        image_io::write_color(p, &metric, photo, Larger::Farther)?;
    }
    let outliers: Vec<usize> = points
        .iter()
        .zip(&fit.inliers)
        .filter(|(_, i)| !**i)
        .map(|(p, _)| p.line)
        .collect();
    let json_to_stdout = args.json.as_deref() == Some(Path::new("-"));
    // With the JSON on stdout, the summary goes to stderr so the JSON stays parseable.
    let say = |line: String| {
        if json_to_stdout {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
    };
    say(fit_summary(&fit, &source, &points, &outliers, args.inlier));
    if let Some(p) = &args.json {
        let text = fit_json(&fit, &points, &outliers);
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

/// The fit in one line: its formula and parameters, the inliers, the error, the outliers.
fn fit_summary(
    fit: &Fit,
    source: &str,
    points: &[Point],
    outliers: &[usize],
    inlier: f32,
) -> String {
    format!(
        "fit {} to {source}: s = {:.6}, t = {:.6}; {} of {} points inliers (within {:.0}%), RMS relative error {:.2}%{}",
        fit.formula(),
        fit.scale,
        fit.shift,
        points.len() - outliers.len(),
        points.len(),
        inlier * 100.0,
        fit.residual * 100.0,
        if outliers.is_empty() {
            String::new()
        } else {
            format!("; outliers on lines {outliers:?}")
        }
    )
}

/// The fit as pretty JSON.
fn fit_json(fit: &Fit, points: &[Point], outliers: &[usize]) -> String {
    let doc = serde_json::json!({
        "model": fit.formula(),
        "fit": format!("{:?}", fit.kind),
        "scale": fit.scale,
        "shift": fit.shift,
        "points": points.len(),
        "inliers": points.len() - outliers.len(),
        "outlier_lines": outliers,
        "residual": fit.residual,
    });
    serde_json::to_string_pretty(&doc).expect("JSON")
}

/// `occlude`: the composite with the object placed at `--at`, `--depth` metres away.
pub fn occlude(args: &OccludeArgs) -> Result<()> {
    let photo = image_io::load_photo(&args.input)?;
    let sprite = match &args.object {
        Some(p) => image_io::load_rgba(p)?,
        None => wgdepth::occlusion::default_sprite(),
    };
    let loaded = models::load(&args.model.request_for(&args.input))?;
    let name = loaded.name();
    if args.points.is_none() && !loaded.metric {
        return Err(Error::argument(
            "--points",
            format!(
                "{name}'s output is not in metres: pass --points x,y,depth_m rows to scale it (or --model fastdepth)"
            ),
        ));
    }
    let input = image_io::load_input(&args.input, loaded.config.size)?;
    let source = format!("{name} ({})", display_path(&loaded.weights_path));
    let ctx = args.model.device.context_unless(args.cpu)?;
    let run =
        |graph: &Graph, inputs: &[&Tensor]| run_graph(ctx.as_ref(), &args.model, graph, inputs);
    // A metric network's output feeds the composite in the same graph (one upload, one
    // command buffer); a points fit needs the prediction back on the CPU first.
    let (mut graph, depth, how) = match &args.points {
        Some(p) => {
            let pred = run(&loaded.graph, &[&input.tensor])?;
            let (metric, how) = metric_by_points(&pred, p, photo.size(), loaded.larger, args.fit)?;
            let graph = Graph::new(metric.size().with_channels(1));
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

/// `pred` in metres by a `kind` fit to the points in `path`, and the fit in words.
fn metric_by_points(
    pred: &Tensor,
    path: &Path,
    photo: wgdepth::Size,
    larger: Larger,
    kind: FitKind,
) -> Result<(Tensor, String)> {
    let points = scale::read_points(path)?;
    let opts = scale::FitOptions {
        kind,
        ..Default::default()
    };
    let fit = scale::fit_scale(pred, photo, &points, larger, &opts)?;
    let how = format!(
        "{} fitted to {} points ({})",
        fit.formula(),
        points.len(),
        path.display()
    );
    Ok((fit.apply(pred), how))
}

//! `eval`: predictions (saved ones, or the network run here on images) against ground truth
//! with the standard depth metrics; the pairing and metrics are the library's
//! [`wgdepth::eval`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use clap::Args;
use wgdepth::eval::{self, Align, Crop, EvalOptions, EvalPair, FrameResult, Metrics};
use wgdepth::folders::{self, frame_name};
use wgdepth::models;
use wgdepth::output::write_atomically;
use wgdepth::{Result, Tensor, image_io};

use super::args::{ModelArgs, Sense, parse_choice, with_values};
use super::{gpu_graph, run_on};

#[derive(Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// A prediction (.npy, e.g. a --raw output) or a folder of them.
    #[arg(long, required_unless_present = "input", conflicts_with = "input")]
    pub pred: Option<PathBuf>,
    /// Instead of --pred: run the network on this image or folder of images and evaluate
    /// its outputs (--sense is then the network's).
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Run the network on the CPU reference instead of the GPU (with --input).
    #[arg(long)]
    pub cpu: bool,
    /// Ground truth (.npy in metres, or 16-bit PNG with --gt-scale), or a folder, matched
    /// to the predictions by file stem.
    #[arg(long)]
    pub gt: PathBuf,
    /// What larger predictions mean: depth (farther) or inverse (nearer).
    #[arg(long, value_enum, default_value_t = Sense::Depth)]
    pub sense: Sense,
    #[arg(long, value_parser = parse_choice::<Align>, default_value_t = Align::None,
        help = with_values(
            "Alignment before the metrics (median: times median(target) / median(prediction); \
             scale: the least-squares scale; scale-shift: the least-squares scale and shift)",
            Align::names(),
        ))]
    pub align: Align,
    /// Smallest valid depth, metres (exclusive).
    #[arg(long, default_value_t = 1e-3)]
    pub min_depth: f32,
    /// Largest valid depth, metres.
    #[arg(long, default_value_t = 10.0)]
    pub max_depth: f32,
    #[arg(long, value_parser = parse_choice::<Crop>, default_value_t = Crop::None,
        help = with_values(
            "Crop (eigen: KITTI's Garg/Eigen crop, rows 40.8%..99.2%, columns 3.6%..96.4%; \
             nyu: NYU's Eigen crop, rows 45..471 and columns 41..601 of 480x640, scaled to the \
             size)",
            Crop::names(),
        ))]
    pub crop: Crop,
    /// Divisor of 16-bit PNG ground truth (256 KITTI, 1000 millimetres, 5000 TUM).
    #[arg(long)]
    pub gt_scale: Option<f32>,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// `eval`: a line per resized prediction on stderr, the mean metrics on stdout.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let mut opts = EvalOptions {
        align: args.align,
        min_depth: args.min_depth,
        max_depth: args.max_depth,
        crop: args.crop,
        larger: args.sense.larger(),
    };
    let (pairs, mut predicted) = match (&args.pred, &args.input) {
        (Some(p), _) => (eval::eval_pairs(p, &args.gt)?, HashMap::new()),
        (None, Some(input)) => predict(args, input, &mut opts)?,
        (None, None) => unreachable!("clap requires --pred or --input"),
    };
    let frames = pairs
        .into_iter()
        .map(|pair| {
            let pred = predicted.remove(&pair.pred);
            evaluate_pair(pair, pred, args.gt_scale, &opts)
        })
        .collect::<Result<Vec<_>>>()?;
    report(&frames, args)
}

/// `eval --input`: the network's output on each image, by image path, and each image paired
/// with its ground truth (the one `--gt` file, or its stem's in the `--gt` folder). The
/// network's sense replaces `--sense` in `opts`.
fn predict(
    args: &EvalArgs,
    input: &Path,
    opts: &mut EvalOptions,
) -> Result<(Vec<EvalPair>, HashMap<PathBuf, Tensor>)> {
    let images = folders::images_at(input)?;
    let model = models::load(&args.model.request_for(input))?;
    opts.larger = model.larger;
    let ctx = args.model.device.context_unless(args.cpu)?;
    let gpu = gpu_graph(ctx.as_ref(), &model.graph, args.model.gpu_options())?;
    let (mut pairs, mut predicted) = (Vec::new(), HashMap::new());
    for image in images {
        let tensor = image_io::load_input(&image, model.config.size)?.tensor;
        let out = run_on(gpu.as_ref(), &model.graph, &[&tensor])?;
        let name = frame_name(&image);
        let gt = if args.gt.is_dir() {
            eval::ground_truth_in(&args.gt, &name, &image)?
        } else {
            args.gt.clone()
        };
        predicted.insert(image.clone(), out);
        pairs.push(EvalPair {
            name,
            pred: image,
            gt,
        });
    }
    Ok((pairs, predicted))
}

/// One pair's metrics; `pred` is the network's output where it ran here, else the file is
/// read. A resized prediction is said on stderr.
fn evaluate_pair(
    pair: EvalPair,
    pred: Option<Tensor>,
    gt_scale: Option<f32>,
    opts: &EvalOptions,
) -> Result<FrameResult> {
    let pred = match pred {
        Some(t) => t,
        None => image_io::read_map(&pair.pred, None)?,
    };
    let gt = image_io::read_map(&pair.gt, gt_scale)?;
    let r = eval::evaluate(&pair.pred.display().to_string(), &pred, &gt, opts)?;
    if r.resized {
        eprintln!(
            "{}: prediction {} resized (bilinear) to the ground truth's {}",
            pair.name,
            pred.size(),
            gt.size()
        );
    }
    Ok(FrameResult {
        name: pair.name,
        ..r
    })
}

/// The mean metrics on stdout, and the JSON with `--json`.
fn report(frames: &[FrameResult], args: &EvalArgs) -> Result<()> {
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

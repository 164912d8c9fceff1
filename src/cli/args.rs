//! The arguments several subcommands share: the model and the GPU options it runs with
//! ([`ModelArgs`]), the adapter ([`AdapterArgs`]), what a given map's values mean
//! ([`Sense`]), and the parsers and help texts of choices, each help listing its values from
//! the type's own names.

use std::fmt::Display;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use wgdepth::choice::join_names;
use wgdepth::gpu::ConvWeightLoads;
use wgdepth::gpu::PointwiseVariant;
use wgdepth::gpu::kernels::conv_px::Tile;
use wgdepth::gpu::kernels::depthwise_px;
use wgdepth::gpu::shader::Precision;
use wgdepth::gpu::{ConvKernel, GpuContext, GpuOptions, Workload};
use wgdepth::models::{self, Arch, Head, LoadRequest, Upsample};
use wgdepth::{Error, Result, Size};

/// `--adapter`.
#[derive(Args)]
pub struct AdapterArgs {
    /// Pick an adapter whose name contains this (e.g. llvmpipe); also WGDEPTH_ADAPTER.
    #[arg(long)]
    pub adapter: Option<String>,
}

impl AdapterArgs {
    /// The chosen adapter's context.
    pub fn context(&self) -> Result<GpuContext> {
        GpuContext::new(self.adapter.as_deref())
    }

    /// The adapter's context, or none where `cpu` asks for the CPU reference.
    pub fn context_unless(&self, cpu: bool) -> Result<Option<GpuContext>> {
        (!cpu).then(|| self.context()).transpose()
    }
}

/// The model, its weights and configuration, and how the GPU runs it.
#[derive(Args)]
pub struct ModelArgs {
    #[arg(long, value_parser = parse_arch, help = model_help())]
    pub model: Option<Arch>,
    /// A safetensors checkpoint, a .tflite file or a TF.js model.json; default: the model's
    /// bundled weights (trained where it has them). Or a whole ONNX graph (.onnx) of one RGB
    /// input and one output channel, lowered onto wgdepth's kernels. Networks that are not
    /// bundled take their authors' files: midas-small its .onnx or .tflite, monodepth2 a
    /// release folder (or its .zip) holding encoder.pth and depth.pth, dsnet Omega-Net's
    /// TensorFlow checkpoint (its prefix, .index, folder or .zip).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// What larger output values mean: inverse (inverse depth, disparity: nearer) or depth
    /// (farther). Default: the network's; inverse for .onnx graphs.
    #[arg(long, value_enum)]
    pub output_sense: Option<Sense>,
    /// R,G,B means subtracted from an .onnx graph's input (the image in 0..1) before it runs,
    /// for graphs exported without their normalisation (with --std).
    #[arg(long, value_parser = parse_triple, requires = "std")]
    pub mean: Option<[f32; 3]>,
    /// R,G,B divisors of an .onnx graph's input, after --mean.
    #[arg(long, value_parser = parse_triple, requires = "mean")]
    pub std: Option<[f32; 3]>,
    #[arg(long, help = size_help())]
    pub size: Option<Size>,
    /// Final activation: none, relu, leaky-relu, sigmoid or sigmoid*SCALE; overrides the
    /// file's metadata.
    #[arg(long, value_parser = parse_head)]
    pub head: Option<Head>,
    #[arg(long, value_parser = parse_choice::<Upsample>, help = with_values(
        "FastDepth decoder upsampling, overriding metadata (nearest: the authors' release; \
         bilinear: half-pixel, the seed paper's retrained variant)",
        Upsample::names(),
    ))]
    pub upsample: Option<Upsample>,
    #[command(flatten)]
    pub device: AdapterArgs,
    #[arg(long, value_parser = parse_choice::<ConvWeightLoads>, help = with_values(
        "Force how conv2d loads weights (default: per adapter)",
        ConvWeightLoads::names(),
    ))]
    pub conv_weights: Option<ConvWeightLoads>,
    #[arg(long, value_parser = parse_choice::<PointwiseVariant>, help = with_values(
        "Force the 1x1 conv kernel (default: per adapter and layer)",
        PointwiseVariant::names(),
    ))]
    pub pointwise: Option<PointwiseVariant>,
    #[arg(long, value_parser = parse_choice::<ConvKernel>, help = with_values(
        "Force the kernels of 3x3 and direct 1x1 convs, depthwise convs and resizes where they \
         fit (default: px4 on CPU adapters, generic elsewhere; px4 convs broadcast their \
         weights with 8-lane subgroups and run as their plain twins without them)",
        ConvKernel::names(),
    ))]
    pub conv_kernel: Option<ConvKernel>,
    #[arg(long, help = conv_tile_help())]
    pub conv_tile: Option<Tile>,
    /// Run the 3x3 stride-1 px convs that fit it as Winograd F(4x4,3x3) everywhere (on) or
    /// nowhere (off). Default: per layer where it measured faster (maps of 24x40 and up on
    /// CPU adapters with 8-lane subgroups) for commands that run many frames (bench, stream,
    /// soak, profile, folders); off for one image, as its kernels take seconds to compile.
    /// Values: on, off.
    #[arg(long, value_parser = parse_on_off)]
    pub winograd: Option<bool>,
    #[arg(long, value_parser = parse_depthwise_pixels, help = depthwise_pixels_help())]
    pub depthwise_pixels: Option<usize>,
    #[arg(long, value_parser = parse_choice::<Precision>, default_value_t = Precision::F32,
        help = with_values(
            "How the GPU stores activations, weights and biases (f16: half the memory, \
             arithmetic still f32; needs the adapter's SHADER_F16; network ops only)",
            Precision::names(),
        ))]
    pub precision: Precision,
}

impl ModelArgs {
    /// The options for one image: the library's [`Workload::OneImage`] hint.
    pub fn gpu_options_one_frame(&self) -> GpuOptions {
        GpuOptions {
            workload: Workload::OneImage,
            ..self.gpu_options()
        }
    }

    /// The options for frame after frame, with the kernels the flags force.
    pub fn gpu_options(&self) -> GpuOptions {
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

    /// What to load.
    pub fn request(&self) -> LoadRequest {
        LoadRequest {
            arch: self.model,
            weights: self.weights.clone(),
            size: self.size,
            head: self.head,
            upsample: self.upsample,
            larger: self.output_sense.map(Sense::larger),
            mean: self.mean,
            std: self.std,
            photo: None,
        }
    }

    /// [`Self::request`] for a run on `input` (a photo, or a folder whose first photo is
    /// taken), so a network whose default size follows the photo's sees it.
    pub fn request_for(&self, input: &std::path::Path) -> LoadRequest {
        let first = if input.is_dir() {
            wgdepth::folders::images_at(input)
                .ok()
                .and_then(|v| v.into_iter().next())
        } else {
            Some(input.to_path_buf())
        };
        let photo = first
            .and_then(|p| image::image_dimensions(p).ok())
            .map(|(w, h)| wgdepth::Size::new(w as usize, h as usize));
        LoadRequest {
            photo,
            ..self.request()
        }
    }
}

/// `--sense`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sense {
    /// Larger = nearer (inverse depth, disparity).
    Inverse,
    /// Larger = farther (depth).
    Depth,
}

impl Sense {
    /// The library's name for it.
    pub fn larger(self) -> models::Larger {
        match self {
            Sense::Inverse => models::Larger::Nearer,
            Sense::Depth => models::Larger::Farther,
        }
    }
}

/// `text` and then the values a choice takes, so no help lists them by hand. Like clap's
/// help from doc comments, `text` has no final full stop.
pub fn with_values(text: &str, values: impl Display) -> String {
    format!("{text}. Values: {values}")
}

fn model_help() -> String {
    format!(
        "Network: {}; default: detected from --weights, or {} with bundled weights",
        models::names(),
        models::DEFAULT_ARCH
    )
}

fn size_help() -> String {
    let rules: Vec<String> = Arch::named()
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

fn conv_tile_help() -> String {
    format!(
        "Force the px conv tile, pixels x output channels per invocation, wherever it has a \
         kernel for the layer ({}; default: per layer)",
        Tile::names()
    )
}

fn depthwise_pixels_help() -> String {
    format!(
        "Force the px depthwise pixels per invocation ({}; default: per layer)",
        pixel_names()
    )
}

/// The px depthwise pixel counts, "8 or 16".
fn pixel_names() -> String {
    join_names(depthwise_px::pixel_counts().iter().map(usize::to_string))
}

pub fn parse_arch(s: &str) -> std::result::Result<Arch, String> {
    s.parse().map_err(|e: Error| e.to_string())
}

fn parse_head(s: &str) -> std::result::Result<Head, String> {
    s.parse().map_err(|e: Error| e.to_string())
}

/// A [`wgdepth::named_enum!`] choice by name.
pub fn parse_choice<T: std::str::FromStr<Err = String>>(s: &str) -> std::result::Result<T, String> {
    s.parse()
}

fn parse_depthwise_pixels(s: &str) -> std::result::Result<usize, String> {
    s.parse()
        .ok()
        .filter(|n| depthwise_px::pixel_counts().contains(n))
        .ok_or_else(|| format!("expected {}", pixel_names()))
}

/// `R,G,B`: three finite numbers.
fn parse_triple(s: &str) -> std::result::Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("'{s}' is not three numbers R,G,B"))?;
    <[f32; 3]>::try_from(v).map_err(|_| format!("'{s}' is not three numbers R,G,B"))
}

fn parse_on_off(s: &str) -> std::result::Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err("expected on or off".to_string()),
    }
}

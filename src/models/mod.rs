//! The two networks: which one a checkpoint holds, its head, its size rules, and the builders
//! that turn a weight file into a [`Graph`].

pub mod fastdepth;
pub mod pydnet;

use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::graph::Graph;
use crate::ops::Activation;
use crate::weights::WeightFile;

/// A supported architecture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arch {
    /// PyDNet mobile v2 (TensorFlow names, HWIO).
    PyDNet,
    /// FastDepth, MobileNetSkipAdd with the depthwise NNConv5 decoder (PyTorch names, OIHW).
    FastDepth,
}

impl Arch {
    /// Both architectures.
    pub const ALL: [Arch; 2] = [Arch::PyDNet, Arch::FastDepth];

    /// The name used on the command line and in metadata.
    pub fn name(self) -> &'static str {
        match self {
            Arch::PyDNet => "pydnet",
            Arch::FastDepth => "fastdepth",
        }
    }

    /// Default network input size, (width, height).
    pub fn default_size(self) -> (usize, usize) {
        match self {
            Arch::PyDNet => (640, 384),
            Arch::FastDepth => (224, 224),
        }
    }

    /// Input sides must be multiples of this.
    pub fn size_multiple(self) -> usize {
        match self {
            Arch::PyDNet => 64,
            Arch::FastDepth => 32,
        }
    }

    /// The head of the authors' release.
    pub fn default_head(self) -> Head {
        match self {
            Arch::PyDNet => Head::None,
            Arch::FastDepth => Head::Relu,
        }
    }

    /// The bundled synthetic weights, relative to the crate root.
    pub fn bundled_weights(self) -> &'static str {
        match self {
            Arch::PyDNet => "weights/pydnet_synthetic.safetensors",
            Arch::FastDepth => "weights/fastdepth_synthetic.safetensors",
        }
    }

    /// What larger output values mean.
    pub fn output_sense(self) -> &'static str {
        match self {
            Arch::PyDNet => "inverse depth, larger = nearer",
            Arch::FastDepth => "depth in metres, larger = farther",
        }
    }

    /// Checks a (width, height) against the architecture's size rule.
    pub fn check_size(self, (w, h): (usize, usize)) -> Result<()> {
        let m = self.size_multiple();
        if w == 0 || h == 0 || w % m != 0 || h % m != 0 {
            return Err(Error::Usage(format!(
                "--size {w}x{h} is invalid for {}: width and height must be positive multiples of {m}",
                self.name()
            )));
        }
        Ok(())
    }
}

impl fmt::Display for Arch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Arch {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "pydnet" => Ok(Arch::PyDNet),
            "fastdepth" => Ok(Arch::FastDepth),
            _ => Err(Error::Usage(format!(
                "unknown model '{s}': expected pydnet or fastdepth"
            ))),
        }
    }
}

/// The network's final activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Head {
    /// No activation (PyDNet mobile v2 release).
    None,
    /// ReLU (FastDepth release).
    Relu,
    /// Sigmoid (the seed paper's retrained variants).
    Sigmoid,
    /// `scale * sigmoid` (the original 2018 PyDNet used 0.3).
    ScaledSigmoid(f32),
}

impl Head {
    /// The epilogue that implements it.
    pub fn activation(self) -> Activation {
        match self {
            Head::None => Activation::None,
            Head::Relu => Activation::Relu,
            Head::Sigmoid => Activation::Sigmoid,
            Head::ScaledSigmoid(s) => Activation::ScaledSigmoid(s),
        }
    }
}

impl fmt::Display for Head {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Head::None => f.write_str("none"),
            Head::Relu => f.write_str("relu"),
            Head::Sigmoid => f.write_str("sigmoid"),
            Head::ScaledSigmoid(s) => write!(f, "sigmoid*{s}"),
        }
    }
}

impl FromStr for Head {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            Error::Usage(format!(
                "unknown head '{s}': expected none, relu, sigmoid or sigmoid*SCALE (e.g. sigmoid*0.3)"
            ))
        };
        match s.trim() {
            "none" => Ok(Head::None),
            "relu" => Ok(Head::Relu),
            "sigmoid" => Ok(Head::Sigmoid),
            other => {
                let scale = other.strip_prefix("sigmoid*").ok_or_else(bad)?;
                let v: f32 = scale.trim().parse().map_err(|_| bad())?;
                if !v.is_finite() {
                    return Err(bad());
                }
                Ok(Head::ScaledSigmoid(v))
            }
        }
    }
}

/// FastDepth's decoder upsampling.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Upsample {
    /// Nearest x2 (the authors' release).
    Nearest,
    /// Bilinear half-pixel x2 (the seed paper's retrained variant).
    Bilinear,
}

impl FromStr for Upsample {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "nearest" => Ok(Upsample::Nearest),
            "bilinear" => Ok(Upsample::Bilinear),
            _ => Err(Error::Usage(format!(
                "unknown upsample '{s}': expected nearest or bilinear"
            ))),
        }
    }
}

impl fmt::Display for Upsample {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Upsample::Nearest => "nearest",
            Upsample::Bilinear => "bilinear",
        })
    }
}

/// Everything that decides a network's graph besides its weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelConfig {
    /// Architecture.
    pub arch: Arch,
    /// Input (width, height).
    pub size: (usize, usize),
    /// Final activation.
    pub head: Head,
    /// FastDepth decoder upsampling (ignored by PyDNet).
    pub upsample: Upsample,
}

/// Works out the architecture of a checkpoint: `--model` if given, else the `arch` metadata,
/// else the tensor names. Returns it with how it was decided.
pub fn detect_arch(weights: &WeightFile, requested: Option<Arch>) -> Result<(Arch, &'static str)> {
    if let Some(a) = requested {
        return Ok((a, "--model"));
    }
    if let Some(a) = weights.meta("arch") {
        let arch = a.parse::<Arch>().map_err(|_| {
            Error::Weights(format!(
                "weights file '{}': metadata arch '{a}' is not pydnet or fastdepth",
                weights.label()
            ))
        })?;
        return Ok((arch, "metadata"));
    }
    if weights.contains(pydnet::FIRST_TENSOR) {
        Ok((Arch::PyDNet, "tensor names"))
    } else if weights.contains(fastdepth::FIRST_TENSOR) {
        Ok((Arch::FastDepth, "tensor names"))
    } else {
        Err(Error::Weights(format!(
            "weights file '{}' is neither PyDNet (no '{}') nor FastDepth (no '{}'); pass --model",
            weights.label(),
            pydnet::FIRST_TENSOR,
            fastdepth::FIRST_TENSOR
        )))
    }
}

/// Resolves the full configuration: explicit choices win over metadata, metadata over defaults.
pub fn resolve_config(
    weights: &WeightFile,
    arch: Arch,
    size: Option<(usize, usize)>,
    head: Option<Head>,
    upsample: Option<Upsample>,
) -> Result<ModelConfig> {
    let size = size.unwrap_or(arch.default_size());
    arch.check_size(size)?;
    let head = match (head, weights.meta("head")) {
        (Some(h), _) => h,
        (None, Some(m)) => m.parse().map_err(|e: Error| {
            Error::Weights(format!("weights file '{}': metadata {e}", weights.label()))
        })?,
        (None, None) => arch.default_head(),
    };
    let upsample = match (upsample, weights.meta("upsample")) {
        (Some(u), _) => u,
        (None, Some(m)) => m.parse().map_err(|e: Error| {
            Error::Weights(format!("weights file '{}': metadata {e}", weights.label()))
        })?,
        (None, None) => Upsample::Nearest,
    };
    Ok(ModelConfig {
        arch,
        size,
        head,
        upsample,
    })
}

/// Builds the graph of `config.arch` from `weights`, checking every tensor.
pub fn build_graph(weights: &WeightFile, config: &ModelConfig) -> Result<Graph> {
    config.arch.check_size(config.size)?;
    match config.arch {
        Arch::PyDNet => pydnet::build(weights, config),
        Arch::FastDepth => fastdepth::build(weights, config),
    }
}

/// What the user asked for when loading a model; `None` means "decide from the file".
#[derive(Clone, Debug, Default)]
pub struct LoadRequest {
    /// `--model`.
    pub arch: Option<Arch>,
    /// `--weights`; `None` uses the bundled synthetic weights.
    pub weights: Option<std::path::PathBuf>,
    /// `--size` as (width, height).
    pub size: Option<(usize, usize)>,
    /// `--head`.
    pub head: Option<Head>,
    /// `--upsample`.
    pub upsample: Option<Upsample>,
}

/// A network ready to run: its graph and how it was chosen.
pub struct LoadedModel {
    /// The resolved configuration.
    pub config: ModelConfig,
    /// The graph, weights folded in.
    pub graph: Graph,
    /// The weights file it came from.
    pub weights_path: std::path::PathBuf,
    /// How the architecture was decided ("--model", "metadata", "tensor names", "default").
    pub arch_source: &'static str,
}

/// The architecture run when neither `--model` nor `--weights` is given.
pub const DEFAULT_ARCH: Arch = Arch::FastDepth;

/// Path of the bundled synthetic weights of `arch` in this checkout.
pub fn bundled_weights_path(arch: Arch) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(arch.bundled_weights())
}

/// Loads weights, decides the architecture and configuration, and builds the graph. All
/// checks of the file against the graph happen here, before any GPU work.
pub fn load(req: &LoadRequest) -> Result<LoadedModel> {
    let (path, default_arch) = match &req.weights {
        Some(p) => (p.clone(), None),
        None => {
            let arch = req.arch.unwrap_or(DEFAULT_ARCH);
            let p = bundled_weights_path(arch);
            if !p.exists() {
                return Err(Error::Weights(format!(
                    "bundled weights '{}' are missing; recreate them with `wgdepth synth-weights`",
                    p.display()
                )));
            }
            (p, Some(arch))
        }
    };
    let weights = WeightFile::load(&path)?;
    let (arch, arch_source) = match (req.arch, default_arch) {
        (None, Some(a)) => (a, "default"),
        _ => detect_arch(&weights, req.arch)?,
    };
    let config = resolve_config(&weights, arch, req.size, req.head, req.upsample)?;
    let graph = build_graph(&weights, &config).map_err(|e| match (e, detect_arch(&weights, None)) {
        // `--model` disagrees with what the file holds: say so rather than only naming the
        // first tensor that is missing.
        (Error::Weights(m), Ok((found, how))) if found != arch => {
            Error::Weights(format!("{m} (the file looks like {found} by its {how}; drop --model or pass --model {found})"))
        }
        (e, _) => e,
    })?;
    Ok(LoadedModel {
        config,
        graph,
        weights_path: path,
        arch_source,
    })
}

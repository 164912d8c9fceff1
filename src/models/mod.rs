//! The networks. Each is one module that describes itself once, as a [`ModelDef`]: its name,
//! sizes, head, output sense, bundled weights, how to recognise its checkpoints, and one
//! builder that reads its weights through [`Vars`] (so the same builder yields its graph and
//! its tensor list). [`Arch::ALL`] registers them; nothing outside this module asks which
//! network it is holding. A weights file of any format becomes a checkpoint of one of them
//! here too ([`load_weights`]): `import` reads formats, and which network a file holds is
//! decided in this module.
//!
//! Adding a network: its module here and one entry in [`Arch::ALL`] (see
//! `docs/adding-a-network.md`).

pub mod dsnet;
pub mod fastdepth;
mod files;
pub mod imported;
pub mod monodepth2;
pub mod pydnet;
pub mod pydnet_kitti;
pub mod pydnet_v1;

pub use files::{Importer, from_tflite, import_tfjs, import_tflite, importer_for, load_weights};
pub(crate) use files::{import_tfjs_from, import_tflite_bytes};

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::graph::Graph;
use crate::ops::Activation;
use crate::rng::Rng;
pub use crate::sense::Larger;
use crate::tensor::Size;
use crate::weights::{TensorMap, VarStore, Vars, WeightFile};

/// Everything the engine knows about one network, in one place.
#[derive(Debug)]
pub struct ModelDef {
    /// The name on the command line and in checkpoint metadata.
    pub name: &'static str,
    /// Default network input size.
    pub default_size: Size,
    /// Input sides must be multiples of this.
    pub size_multiple: usize,
    /// The head of the authors' release.
    pub default_head: Head,
    /// Whether `--upsample` (the decoder's upsampling) applies.
    pub has_upsample: bool,
    /// What the output holds ("inverse depth").
    pub output_meaning: &'static str,
    /// What larger output values mean.
    pub larger: Larger,
    /// True when the output is depth in metres (occlusion needs no fit then).
    pub metric: bool,
    /// Bundled trained weights (any format `--weights` reads), relative to the crate root:
    /// what runs when no `--weights` is given.
    pub trained_weights: Option<&'static str>,
    /// Bundled synthetic weights, relative to the crate root, exactly what `synth-weights`
    /// writes: for tests and benchmarks, and the default where there are no trained ones.
    pub synthetic_weights: Option<&'static str>,
    /// A tensor every checkpoint of this network has, to recognise one by.
    pub signature_tensor: &'static str,
    /// Joins weight scopes in tensor names (`/` for TensorFlow, `.` for PyTorch).
    pub scope_separator: char,
    /// Builds the graph for `config` from the weights `vars` gives.
    pub build: fn(&Vars, &ModelConfig) -> Result<Graph>,
    /// Synthetic values for one tensor of the list (He-scaled for its layer).
    pub synth_tensor: fn(&mut Rng, &str, &[usize]) -> Vec<f32>,
    /// Extra metadata of the synthetic checkpoint (besides arch, head and provenance).
    pub synth_metadata: &'static [(&'static str, &'static str)],
    /// Maps a TFLite graph of this network onto its tensors, checking its structure.
    pub from_tflite: Option<fn(&crate::import::tflite::Graph) -> Result<TensorMap>>,
}

/// The largest network input side accepted. An 8192x8192 input is 768 MiB in f32 and its
/// first feature maps several GiB: past what any GPU binds, and a size typed by mistake would
/// otherwise be allocated (and filled) on the CPU before the GPU refuses it.
pub const MAX_SIDE: usize = 8192;

/// A supported network: a handle on its [`ModelDef`].
#[derive(Clone, Copy)]
pub struct Arch(&'static ModelDef);

impl Arch {
    /// Every network the engine knows: the registry.
    pub const ALL: [Arch; 4] = [
        pydnet_v1::ARCH,
        pydnet::ARCH,
        fastdepth::ARCH,
        pydnet_kitti::ARCH,
    ];

    /// Every network `--model` names: [`Arch::ALL`], then those run from their authors' graph
    /// files ([`imported::NETWORKS`]).
    pub fn named() -> Vec<Arch> {
        let graphs = imported::NETWORKS.iter().map(|n| n.arch);
        Arch::ALL.into_iter().chain(graphs).collect()
    }

    /// The network of `def`.
    pub const fn new(def: &'static ModelDef) -> Self {
        Arch(def)
    }

    /// Its definition.
    pub fn def(self) -> &'static ModelDef {
        self.0
    }

    /// The name used on the command line and in metadata.
    pub fn name(self) -> &'static str {
        self.0.name
    }

    /// Default network input size.
    pub fn default_size(self) -> Size {
        self.0.default_size
    }

    /// Input sides must be multiples of this.
    pub fn size_multiple(self) -> usize {
        self.0.size_multiple
    }

    /// The head of the authors' release.
    pub fn default_head(self) -> Head {
        self.0.default_head
    }

    /// The weights run when none are given (trained where bundled, else synthetic),
    /// relative to the crate root.
    pub fn bundled_weights(self) -> &'static str {
        self.0
            .trained_weights
            .or(self.0.synthetic_weights)
            .expect("every network bundles weights")
    }

    /// What larger values mean.
    pub fn larger(self) -> Larger {
        self.0.larger
    }

    /// Checks a size against the network's size rule.
    pub fn check_size(self, size: Size) -> Result<()> {
        let m = self.size_multiple();
        if size.w == 0 || size.h == 0 || !size.w.is_multiple_of(m) || !size.h.is_multiple_of(m) {
            return Err(Error::argument(
                "--size",
                format!(
                    "--size {size} is invalid for {}: width and height must be positive multiples of {m}",
                    self.name()
                ),
            ));
        }
        if size.w > MAX_SIDE || size.h > MAX_SIDE {
            return Err(Error::argument(
                "--size",
                format!(
                    "--size {size} is too large: wgdepth runs networks at up to {MAX_SIDE} pixels a side"
                ),
            ));
        }
        Ok(())
    }

    /// Builds the graph of `config` from `weights`, checking every tensor.
    pub fn build(self, weights: &WeightFile, config: &ModelConfig) -> Result<Graph> {
        self.check_size(config.size)?;
        let store = VarStore::file(weights);
        (self.0.build)(&store.root(self.0.scope_separator), config)
    }

    /// Every (name, shape) a checkpoint of the reference network holds, in the order the
    /// builder reads them.
    pub fn tensor_specs(self) -> Vec<(String, Vec<usize>)> {
        let store = VarStore::recorder();
        let config = ModelConfig::defaults(self);
        (self.0.build)(&store.root(self.0.scope_separator), &config)
            .expect("every network builds from its own tensor list");
        store.recorded()
    }

    /// Deterministic synthetic weights for `specs` and their metadata: what
    /// `wgdepth synth-weights` writes.
    pub fn synthesize(
        self,
        specs: &[(String, Vec<usize>)],
        seed: u64,
    ) -> (TensorMap, std::collections::HashMap<String, String>) {
        let mut rng = Rng::new(seed);
        let map = specs
            .iter()
            .map(|(name, shape)| {
                let values = (self.0.synth_tensor)(&mut rng, name, shape);
                (name.clone(), (shape.clone(), values))
            })
            .collect();
        let mut meta = std::collections::HashMap::from([
            ("arch".to_string(), self.name().to_string()),
            ("head".to_string(), self.default_head().to_string()),
            (
                "synthetic".to_string(),
                format!("untrained, seed {seed}; made by `wgdepth synth-weights`"),
            ),
        ]);
        for (k, v) in self.0.synth_metadata {
            meta.insert(k.to_string(), v.to_string());
        }
        (map, meta)
    }

    /// The bundled synthetic checkpoint of the reference network.
    pub fn synthetic_weights(
        self,
        seed: u64,
    ) -> (TensorMap, std::collections::HashMap<String, String>) {
        self.synthesize(&self.tensor_specs(), seed)
    }
}

impl PartialEq for Arch {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl Eq for Arch {}

impl fmt::Debug for Arch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Arch({})", self.name())
    }
}

impl fmt::Display for Arch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The registered names as "a, b or c".
pub fn names() -> String {
    let names: Vec<&str> = Arch::named().iter().map(|a| a.name()).collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
}

impl FromStr for Arch {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let lower = s.to_ascii_lowercase();
        Arch::named()
            .into_iter()
            .find(|a| a.name() == lower)
            .ok_or_else(|| {
                Error::argument(
                    "--model",
                    format!("unknown model '{s}': expected {}", names()),
                )
            })
    }
}

/// The network's final activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Head {
    /// No activation (PyDNet mobile v2 release).
    None,
    /// ReLU (FastDepth release).
    Relu,
    /// LeakyReLU 0.2 (the authors' trained PyDNet v1).
    LeakyRelu,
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
            Head::LeakyRelu => Activation::LeakyRelu(0.2),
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
            Head::LeakyRelu => f.write_str("leaky-relu"),
            Head::Sigmoid => f.write_str("sigmoid"),
            Head::ScaledSigmoid(s) => write!(f, "sigmoid*{s}"),
        }
    }
}

impl FromStr for Head {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            Error::argument(
                "--head",
                format!(
                    "unknown head '{s}': expected none, relu, leaky-relu, sigmoid or sigmoid*SCALE (e.g. sigmoid*0.3)"
                ),
            )
        };
        match s.trim() {
            "none" => Ok(Head::None),
            "relu" => Ok(Head::Relu),
            "leaky-relu" => Ok(Head::LeakyRelu),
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

crate::named_enum! {
    /// The decoder's upsampling, where a network lets it be chosen (FastDepth).
    pub enum Upsample {
        /// Nearest x2 (the authors' release).
        Nearest = "nearest",
        /// Bilinear half-pixel x2 (the seed paper's retrained variant).
        Bilinear = "bilinear",
    }
}

impl Upsample {
    /// Parses an `upsample` metadata entry (or a `--upsample` value): an unknown name is an
    /// error naming `--upsample` and listing [`Upsample::names`].
    pub fn parse(s: &str) -> Result<Self> {
        s.parse().map_err(|_: String| {
            Error::argument(
                "--upsample",
                format!("unknown upsample '{s}': expected {}", Upsample::names()),
            )
        })
    }
}

/// Everything that decides a network's graph besides its weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelConfig {
    /// Architecture.
    pub arch: Arch,
    /// Network input size.
    pub size: Size,
    /// Final activation.
    pub head: Head,
    /// Decoder upsampling (for networks where [`ModelDef::has_upsample`]).
    pub upsample: Upsample,
}

impl ModelConfig {
    /// The release configuration of `arch` at its default size.
    pub fn defaults(arch: Arch) -> Self {
        ModelConfig {
            arch,
            size: arch.default_size(),
            head: arch.default_head(),
            upsample: Upsample::Nearest,
        }
    }

    /// "head relu, nearest upsampling": the choices that shape this network, for reports.
    pub fn describe_choices(&self) -> String {
        if imported::is_imported(self.arch) {
            "lowered op by op".to_string()
        } else if self.arch.def().has_upsample {
            format!("head {}, {} upsampling", self.head, self.upsample)
        } else {
            format!("head {}", self.head)
        }
    }
}

/// Works out the architecture of a checkpoint: `--model` if given, else the `arch` metadata,
/// else the tensor names. Returns it with how it was decided.
pub fn detect_arch(weights: &WeightFile, requested: Option<Arch>) -> Result<(Arch, &'static str)> {
    if let Some(a) = requested {
        return Ok((a, "--model"));
    }
    if let Some(a) = weights.meta("arch") {
        let arch = a.parse::<Arch>().map_err(|_| {
            Error::checkpoint(
                weights.label(),
                format!("metadata arch '{a}' is not {}", names()),
            )
        })?;
        return Ok((arch, "metadata"));
    }
    if let Some(a) = Arch::ALL
        .into_iter()
        .find(|a| weights.contains(a.def().signature_tensor))
    {
        return Ok((a, "tensor names"));
    }
    let needs: Vec<String> = Arch::ALL
        .iter()
        .map(|a| format!("{a} has '{}'", a.def().signature_tensor))
        .collect();
    Err(Error::checkpoint(
        weights.label(),
        format!(
            "holds none of the known networks ({}); pass --model",
            needs.join(", ")
        ),
    ))
}

/// Resolves the full configuration: explicit choices win over metadata, metadata over defaults.
pub fn resolve_config(
    weights: &WeightFile,
    arch: Arch,
    size: Option<Size>,
    head: Option<Head>,
    upsample: Option<Upsample>,
) -> Result<ModelConfig> {
    let size = size.unwrap_or(arch.default_size());
    arch.check_size(size)?;
    let bad_meta = |e: Error| Error::checkpoint(weights.label(), format!("metadata {e}"));
    let head = match (head, weights.meta("head")) {
        (Some(h), _) => h,
        (None, Some(m)) => m.parse().map_err(bad_meta)?,
        (None, None) => arch.default_head(),
    };
    let upsample = match (upsample, weights.meta("upsample")) {
        (Some(u), _) => u,
        (None, Some(m)) => Upsample::parse(m).map_err(bad_meta)?,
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
    config.arch.build(weights, config)
}

/// What the user asked for when loading a model; `None` means "decide from the file".
#[derive(Clone, Debug, Default)]
pub struct LoadRequest {
    /// `--model`.
    pub arch: Option<Arch>,
    /// `--weights`; `None` uses the bundled weights (trained where there are any).
    pub weights: Option<PathBuf>,
    /// `--size`.
    pub size: Option<Size>,
    /// `--head`.
    pub head: Option<Head>,
    /// `--upsample`.
    pub upsample: Option<Upsample>,
    /// `--output-sense`: what larger output values mean, overriding the network's.
    pub larger: Option<Larger>,
    /// `--mean`: per-channel means subtracted from an imported graph's input.
    pub mean: Option<[f32; 3]>,
    /// `--std`: per-channel divisors of an imported graph's input (after `mean`).
    pub std: Option<[f32; 3]>,
    /// The size of the photo it will run on, where the caller knows it: a network whose
    /// default size follows the photo (MiDaS small from a file of free size, 256 on the long
    /// side) takes it from this; `size` still wins.
    pub photo: Option<Size>,
}

/// A network ready to run: its graph and how it was chosen.
pub struct LoadedModel {
    /// The resolved configuration.
    pub config: ModelConfig,
    /// The graph, weights folded in.
    pub graph: Graph,
    /// The weights file it came from.
    pub weights_path: PathBuf,
    /// How the architecture was decided ("--model", "metadata", "tensor names", "default",
    /// "ONNX graph").
    pub arch_source: &'static str,
    /// What larger output values mean: the network's, or `--output-sense`.
    pub larger: Larger,
    /// True where the output is in metres (the network's [`ModelDef::metric`], or what its
    /// file says: a stereo-trained MonoDepth2).
    pub metric: bool,
}

impl LoadedModel {
    /// The network's name, or an imported graph's file name, for reports.
    pub fn name(&self) -> String {
        if self.config.arch == imported::GRAPH {
            let file = self.weights_path.file_name().unwrap_or_default();
            file.to_string_lossy().into_owned()
        } else {
            self.config.arch.name().to_string()
        }
    }

    /// What the output holds and what larger values mean, for reports.
    pub fn output_sense(&self) -> String {
        format!(
            "{}, larger = {}",
            self.config.arch.def().output_meaning,
            self.larger
        )
    }
}

/// The architecture run when neither `--model` nor `--weights` is given: the authors'
/// trained PyDNet.
pub const DEFAULT_ARCH: Arch = pydnet_v1::ARCH;

/// Path of the weights of `arch` run when none are given, in this checkout.
pub fn bundled_weights_path(arch: Arch) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(arch.bundled_weights())
}

/// Path of the bundled synthetic weights of `arch`, if it has them.
pub fn synthetic_weights_path(arch: Arch) -> Option<PathBuf> {
    arch.def()
        .synthetic_weights
        .map(|p| Path::new(env!("CARGO_MANIFEST_DIR")).join(p))
}

/// Loads weights, decides the architecture and configuration, and builds the graph. All
/// checks of the file against the graph happen here, before any GPU work.
pub fn load(req: &LoadRequest) -> Result<LoadedModel> {
    if let Some(net) = req.arch.and_then(imported::network) {
        return imported::load_network(net, req);
    }
    if let Some(p) = req
        .weights
        .as_deref()
        .filter(|p| imported::is_graph_file(p))
    {
        return imported::load_graph(p, req);
    }
    // A `.tflite` none of the built-in networks' mappings take is run as a graph.
    let tflite = req.weights.as_deref().filter(|p| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("tflite"))
    });
    if let (Some(p), None) = (tflite, req.arch) {
        match load_weights(p) {
            Err(e) if e.is_checkpoint_mismatch() => {
                return imported::load_tflite_graph(p, req, &e);
            }
            Err(e) => return Err(e),
            Ok(w) if req.mean.is_none() && req.std.is_none() => {
                return from_weights(w, p.to_path_buf(), None, req);
            }
            Ok(_) => {}
        }
    }
    if req.mean.is_some() || req.std.is_some() {
        return Err(Error::argument(
            "--mean",
            "--mean and --std normalise an imported graph's input (--weights X.onnx); built-in networks normalise as their authors did",
        ));
    }
    let (path, default_arch) = match &req.weights {
        Some(p) => (p.clone(), None),
        None => {
            let arch = req.arch.unwrap_or(DEFAULT_ARCH);
            let p = bundled_weights_path(arch);
            if !p.exists() {
                return Err(Error::WeightsUnreadable {
                    file: p.display().to_string(),
                    reason: "the bundled weights are missing; recreate them with `wgdepth synth-weights`".into(),
                });
            }
            (p, Some(arch))
        }
    };
    let weights = load_weights(&path)?;
    from_weights(weights, path, default_arch, req)
}

/// [`load`] of a weights file already in memory (fetched by a web page, or embedded): a
/// `.tflite` file or a safetensors checkpoint, told apart by `name`'s extension, which also
/// names it in errors. `req.arch`, when given, is checked against what the file holds as
/// `--model` is; `req.weights` is not read.
pub fn load_bytes(bytes: &[u8], name: &str, req: &LoadRequest) -> Result<LoadedModel> {
    if let Some(net) = req.arch.and_then(imported::network) {
        return imported::load_network_bytes(net, bytes, name, req);
    }
    let weights = files::weights_from_bytes(bytes, name)?;
    from_weights(weights, PathBuf::from(name), None, req)
}

/// The rest of [`load`]: the architecture, the configuration and the graph.
fn from_weights(
    weights: WeightFile,
    path: PathBuf,
    default_arch: Option<Arch>,
    req: &LoadRequest,
) -> Result<LoadedModel> {
    let (arch, arch_source) = match (req.arch, default_arch) {
        (None, Some(a)) => (a, "default"),
        _ => detect_arch(&weights, req.arch)?,
    };
    let config = resolve_config(&weights, arch, req.size, req.head, req.upsample)?;
    let graph = arch.build(&weights, &config).map_err(|e| {
        // `--model` disagrees with what the file holds: say so rather than only naming the
        // first tensor that is missing.
        match detect_arch(&weights, None) {
            Ok((found, how)) if found != arch && e.is_checkpoint_mismatch() => Error::WrongModel {
                source: Box::new(e),
                found: found.name(),
                how,
            },
            _ => e,
        }
    })?;
    Ok(LoadedModel {
        config,
        graph,
        weights_path: path,
        arch_source,
        larger: req.larger.unwrap_or(arch.larger()),
        metric: arch.def().metric,
    })
}

#[cfg(test)]
mod tests {
    use super::Upsample;

    #[test]
    fn upsample_values_parse_with_an_error_naming_the_flag() {
        assert_eq!(Upsample::parse(" bilinear"), Ok(Upsample::Bilinear));
        let e = Upsample::parse("cubic").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.to_string(),
            "unknown upsample 'cubic': expected nearest or bilinear"
        );
        assert_eq!(Upsample::Nearest.to_string(), "nearest");
    }
}

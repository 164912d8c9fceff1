//! Graphs imported whole, run where a network runs: `--weights X.onnx` for `run`, `bench`,
//! `profile`, `stream` and the applications. An ONNX file is lowered op by op
//! ([`crate::import::onnx::lower`]); it has no builder and no bundled weights, so it is
//! described by [`GRAPH`], its size comes from the file or `--size`, and what its output
//! means from `--output-sense` (inverse depth by default, as MiDaS, MonoDepth2, Lite-Mono and
//! Depth Anything export).

use std::path::{Path, PathBuf};

use super::{Arch, Head, LoadRequest, LoadedModel, ModelConfig, ModelDef, Upsample};
use crate::error::{Error, Result};
use crate::graph::Graph;
use crate::import::onnx::{OnnxModel, lower};
use crate::sense::Larger;
use crate::tensor::Size;

const DEF: ModelDef = ModelDef {
    name: "onnx",
    default_size: Size::new(0, 0),
    size_multiple: 1,
    default_head: Head::None,
    has_upsample: false,
    output_meaning: "the graph's output",
    metric: false,
    larger: Larger::Nearer,
    trained_weights: None,
    synthetic_weights: None,
    signature_tensor: "",
    scope_separator: '/',
    build: |_, _| {
        Err(Error::argument(
            "--weights",
            "an imported graph is lowered from its file, not built",
        ))
    },
    synth_tensor: |_, _, _| Vec::new(),
    synth_metadata: &[],
    from_tflite: None,
};

/// What an imported graph is where a network would be: not in [`Arch::ALL`], so `--model`
/// never names it and no checkpoint is recognised as it.
pub const GRAPH: Arch = Arch::new(&DEF);

/// A network `--model` names whose authors publish files that cannot be bundled: the user
/// brings them, wgdepth knows how to read them, their preprocessing and their output.
pub struct GraphNetwork {
    /// The network (not in [`Arch::ALL`]: it has no builder and no bundled weights).
    pub arch: Arch,
    /// The per-channel mean and std of its input (the image in 0..1), as its authors'
    /// preprocessing applies them; `--mean`/`--std` override them.
    pub mean: [f32; 3],
    /// See `mean`.
    pub std: [f32; 3],
    /// Where the official file comes from and its licence, as its authors state them.
    pub source: &'static str,
    /// Where its default input size comes from, for `info --model`.
    pub size_rule: &'static str,
    /// Reads the official file (or folder) at the path `--weights` gives.
    pub read: fn(&Path) -> Result<FromFile>,
    /// Reads the official file from its bytes and name (the browser's file picker).
    pub parse: fn(&[u8], &str) -> Result<FromFile>,
    /// The size it runs a photo of this size at, as its authors' preprocessing picks it,
    /// where the file leaves the size free and no `--size` is given; `None`: the default size.
    pub size_for_photo: Option<fn(Size) -> Size>,
}

/// MiDaS's `Resize(256, 256, keep_aspect_ratio=True, ensure_multiple_of=32,
/// resize_method="upper_bound")`, as its `run.py` prepares a photo for the small model: the
/// photo scaled to fit 256x256, each side rounded to a multiple of 32 (ties to even, as
/// `np.round`), down where rounding passes 256; 32 at least, where MiDaS would give 0.
pub fn midas_size(photo: Size) -> Size {
    let (w, h) = (photo.w.max(1) as f64, photo.h.max(1) as f64);
    let scale = (256.0 / w).min(256.0 / h);
    let side = |x: f64| {
        let y = (x / 32.0).round_ties_even() * 32.0;
        let y = if y > 256.0 {
            (x / 32.0).floor() * 32.0
        } else {
            y
        };
        y.max(32.0) as usize
    };
    Size::new(side(scale * w), side(scale * h))
}

/// What a [`GraphNetwork`]'s file holds: the graph, and what the file says of itself.
pub struct FromFile {
    /// The network as ONNX (an exported graph, or one written from a checkpoint).
    pub model: OnnxModel,
    /// The size it was trained at, where the file says (MonoDepth2's encoder does).
    pub size: Option<Size>,
    /// True where this file's output is in metres (a stereo-trained MonoDepth2).
    pub metric: bool,
}

const MIDAS_SMALL_DEF: ModelDef = ModelDef {
    name: "midas-small",
    default_size: Size::new(256, 256),
    size_multiple: 32,
    output_meaning: "relative inverse depth (MiDaS: no scale or shift)",
    ..DEF
};

/// MiDaS v2.1 small (Ranftl et al., the seed's teacher): EfficientNet-Lite3 encoder, its
/// decoder; ImageNet normalisation; relative inverse depth, larger = nearer.
pub const MIDAS_SMALL: Arch = Arch::new(&MIDAS_SMALL_DEF);

const MONODEPTH2_DEF: ModelDef = ModelDef {
    name: "monodepth2",
    default_size: Size::new(640, 192),
    size_multiple: 32,
    output_meaning: "depth from disp_to_depth(0.1, 100): relative for mono models, metres (x5.4) for stereo-trained ones",
    larger: Larger::Farther,
    ..DEF
};

/// MonoDepth2 (Godard et al.): ResNet18 encoder and its depth decoder, from the release's
/// `encoder.pth` and `depth.pth` ([`super::monodepth2`]); depth, larger = farther.
pub const MONODEPTH2: Arch = Arch::new(&MONODEPTH2_DEF);

const DSNET_DEF: ModelDef = ModelDef {
    name: "dsnet",
    default_size: Size::new(640, 192),
    size_multiple: 32,
    output_meaning: "relative inverse depth (the finest disparity over its mean, as Omega-Net's prepare_disp)",
    ..DEF
};

/// DSNet (Tosi et al., Omega-Net's depth network): an image pyramid and five coarse-to-fine
/// disparity estimators, from the authors' TensorFlow checkpoint ([`super::dsnet`]);
/// relative inverse depth, larger = nearer.
pub const DSNET: Arch = Arch::new(&DSNET_DEF);

/// The networks run from their authors' files.
pub const NETWORKS: [GraphNetwork; 3] = [
    GraphNetwork {
        arch: MIDAS_SMALL,
        mean: [0.485, 0.456, 0.406],
        std: [0.229, 0.224, 0.225],
        source: "not bundled: bring the official midas_v21_small_256.onnx (model-small.onnx) or \
                 midas_v21_small_256.tflite (model_opt.tflite) from github.com/isl-org/MiDaS releases \
                 (v2_1); MIT License, Copyright (c) 2019 Intel ISL (Intel Intelligent Systems Lab)",
        size_rule: "the file's; where it leaves it free, the photo fitted to 256x256 in multiples \
                    of 32 (MiDaS's upper_bound resize), 256x256 without a photo",
        read: read_graph_file,
        parse: parse_graph_file,
        size_for_photo: Some(midas_size),
    },
    GraphNetwork {
        arch: MONODEPTH2,
        mean: [0.45; 3],
        std: [0.225; 3],
        source: "not bundled: bring an official release folder (or its .zip), e.g. mono_640x192 \
                 with encoder.pth and depth.pth, from github.com/nianticlabs/monodepth2 (README, \
                 \"Pretrained models\"); Monodepth2 licence, Copyright Niantic, Inc. 2019: \
                 non-commercial use only",
        size_rule: "the release's training size (encoder.pth's width and height: 640x192 or \
                    1024x320)",
        read: |path| release(super::monodepth2::read_release(path)?),
        parse: |bytes, name| release(super::monodepth2::release_from_zip(bytes, name)?),
        size_for_photo: None,
    },
    GraphNetwork {
        arch: DSNET,
        mean: [0.0; 3],
        std: [1.0; 3],
        source: "not bundled: bring the official Omega-Net TensorFlow checkpoint (its .index and \
                 .data-00000-of-00001, or a .zip of them) from github.com/CVLAB-Unibo/omeganet \
                 (README, pretrained models); Apache License 2.0, Copyright 2020 Fabio Tosi, \
                 Filippo Aleotti, Pierluigi Zama Ramirez, Matteo Poggi, Samuele Salti, Luigi Di \
                 Stefano, Stefano Mattoccia",
        size_rule: "640x192 (the authors' single_inference.py)",
        read: |path| checkpoint(crate::import::tf_checkpoint::Bundle::read(path)?),
        parse: |bytes, name| {
            checkpoint(crate::import::tf_checkpoint::Bundle::from_zip(bytes, name)?)
        },
        size_for_photo: None,
    },
];

/// A DSNet checkpoint as its graph.
fn checkpoint(b: crate::import::tf_checkpoint::Bundle) -> Result<FromFile> {
    Ok(FromFile {
        model: super::dsnet::graph(&b)?,
        size: None,
        metric: false,
    })
}

/// A MonoDepth2 release as its graph, training size and sense.
fn release(r: super::monodepth2::Release) -> Result<FromFile> {
    Ok(FromFile {
        model: super::monodepth2::graph(&r)?,
        size: Some(r.size),
        metric: r.stereo,
    })
}

/// [`read_graph_file`] from the file's bytes (`name` gives its kind; no external data).
fn parse_graph_file(bytes: &[u8], name: &str) -> Result<FromFile> {
    let ext = Path::new(name).extension().map(|e| e.to_ascii_lowercase());
    let model = match ext.as_ref().and_then(|e| e.to_str()) {
        Some("onnx") => OnnxModel::parse(bytes, name, None)?,
        Some("tflite") => crate::import::tflite::to_onnx::to_onnx(
            &crate::import::tflite::Graph::parse(bytes, name)?,
            None,
        )?,
        _ => {
            return Err(Error::argument(
                "--weights",
                format!("'{name}': the official file is an .onnx or .tflite file"),
            ));
        }
    };
    Ok(FromFile {
        model,
        size: None,
        metric: false,
    })
}

/// An official `.onnx` or `.tflite` file, as it is.
fn read_graph_file(path: &Path) -> Result<FromFile> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
    {
        // Its external data, if any, lies beside it.
        return Ok(FromFile {
            model: OnnxModel::read(path)?,
            size: None,
            metric: false,
        });
    }
    parse_graph_file(
        &crate::weights::read_file(path)?,
        &path.display().to_string(),
    )
}

/// `--head`/`--upsample` refused, and `--size` checked against `arch`'s rule, for a graph that
/// `what` (the file, or the network) names.
fn check_graph_request(req: &LoadRequest, arch: Arch, what: &str) -> Result<()> {
    if let Some(flag) = [
        (req.head.is_some(), "--head"),
        (req.upsample.is_some(), "--upsample"),
    ]
    .into_iter()
    .find_map(|(given, flag)| given.then_some(flag))
    {
        return Err(Error::argument(
            flag,
            format!("{what}: --head and --upsample choose a built-in network's layers"),
        ));
    }
    req.size.map_or(Ok(()), |s| arch.check_size(s))
}

/// The [`GraphNetwork`] of `arch`, if it is one.
pub fn network(arch: Arch) -> Option<&'static GraphNetwork> {
    NETWORKS.iter().find(|n| n.arch == arch)
}

/// True where `arch` runs from a graph file (an imported graph, or a [`GraphNetwork`]).
pub fn is_imported(arch: Arch) -> bool {
    arch == GRAPH || network(arch).is_some()
}

/// `--model NAME --weights FILE` for a [`GraphNetwork`]: the file (`.onnx` or `.tflite`)
/// lowered with the network's normalisation, at the file's size, `--size`, or the network's
/// default where the file leaves it free.
pub fn load_network(net: &GraphNetwork, req: &LoadRequest) -> Result<LoadedModel> {
    let arch = net.arch;
    let Some(path) = req.weights.as_deref() else {
        return Err(Error::argument(
            "--weights",
            format!("{arch} is {}", net.source),
        ));
    };
    check_graph_request(req, arch, &format!("{arch} runs its authors' graph"))?;
    finish_network(net, (net.read)(path)?, path, req)
}

/// [`load_network`] from the official file's bytes and name (the browser's file picker).
pub fn load_network_bytes(
    net: &GraphNetwork,
    bytes: &[u8],
    name: &str,
    req: &LoadRequest,
) -> Result<LoadedModel> {
    let arch = net.arch;
    check_graph_request(req, arch, &format!("{arch} runs its authors' graph"))?;
    finish_network(net, (net.parse)(bytes, name)?, Path::new(name), req)
}

/// `net`'s file lowered with its normalisation, at `req`'s size, the file's, or the
/// network's default where the file leaves it free.
fn finish_network(
    net: &GraphNetwork,
    from: FromFile,
    path: &Path,
    req: &LoadRequest,
) -> Result<LoadedModel> {
    let arch = net.arch;
    let FromFile {
        model,
        size,
        metric,
    } = from;
    let free = model.inputs.first().is_some_and(|p| {
        p.dims.len() == 4
            && p.dims[2..]
                .iter()
                .all(|d| matches!(d, crate::import::onnx::Dim::Free(_)))
    });
    let req = LoadRequest {
        size: req
            .size
            .or(size)
            .or(free.then(|| match (req.photo, net.size_for_photo) {
                (Some(photo), Some(rule)) => rule(photo),
                _ => arch.default_size(),
            })),
        mean: req.mean.or(Some(net.mean)),
        std: req.std.or(Some(net.std)),
        larger: req.larger.or(Some(arch.larger())),
        ..req.clone()
    };
    let mut loaded = load_model(&model, path, &req, "--model")?;
    arch.check_size(loaded.config.size)?;
    loaded.config.arch = arch;
    loaded.metric = metric;
    Ok(loaded)
}

/// True for the files [`load_graph`] reads (`.onnx`).
pub fn is_graph_file(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
}

/// Reads and lowers the ONNX file `path` for `req`: one image input of 3 channels, one output
/// of one channel, at the file's size or `req.size` (required where the file leaves it free).
pub fn load_graph(path: &Path, req: &LoadRequest) -> Result<LoadedModel> {
    let file = path.display().to_string();
    check_graph_request(req, GRAPH, &format!("'{file}' is a whole graph"))?;
    if let Some(a) = req.arch {
        return Err(Error::argument(
            "--model",
            format!("'{file}' is an ONNX graph, not a checkpoint of {a}; leave --model out"),
        ));
    }
    let model = OnnxModel::read(path)?;
    load_model(&model, path, req, "ONNX graph")
}

/// A `.tflite` file none of the built-in networks' mappings recognise (`known`, the closest
/// one's mismatch), lowered as a graph ([`crate::import::tflite::to_onnx`]) as
/// [`load_graph`] lowers an ONNX file; where that fails too, one error saying both.
pub fn load_tflite_graph(path: &Path, req: &LoadRequest, known: &Error) -> Result<LoadedModel> {
    let file = path.display().to_string();
    let as_graph = || -> Result<LoadedModel> {
        check_graph_request(req, GRAPH, &format!("'{file}' is not a built-in network"))?;
        load_model(
            &crate::import::tflite::to_onnx::read(path, None)?,
            path,
            req,
            "TFLite graph",
        )
    };
    // Each part without the file's name, which the error gives once.
    let problem = |e: &Error| match e {
        Error::Checkpoint { problem, .. } => problem.clone(),
        other => other.to_string(),
    };
    as_graph().map_err(|g| match g {
        Error::Argument { .. } => g,
        _ => Error::checkpoint(
            &file,
            format!(
                "not a built-in network ({}), and as a graph: {}",
                problem(known),
                problem(&g)
            ),
        ),
    })
}

/// An imported graph lowered for `req` (its normalisation, size) and checked as an image
/// network.
fn load_model(
    model: &OnnxModel,
    path: &Path,
    req: &LoadRequest,
    arch_source: &'static str,
) -> Result<LoadedModel> {
    let file = path.display().to_string();
    let normalise = match (&req.mean, &req.std) {
        (Some(_), Some(s)) if s.contains(&0.0) => {
            return Err(Error::argument(
                "--std",
                "--std values divide the input: they cannot be 0",
            ));
        }
        (Some(m), Some(s)) => Some((m.to_vec(), s.to_vec())),
        (None, None) => None,
        (Some(_), None) | (None, Some(_)) => {
            return Err(Error::argument("--mean", "--mean and --std go together"));
        }
    };
    let lowered = lower::lower_with(model, req.size, normalise)?;
    check_image_graph(&file, &lowered.graph, &lowered.input, &lowered.output)?;
    let s = lowered.graph.shape(Graph::INPUT);
    let size = Size::new(s.w, s.h);
    GRAPH.check_size(size)?;
    Ok(LoadedModel {
        config: ModelConfig {
            arch: GRAPH,
            size,
            head: Head::None,
            upsample: Upsample::Nearest,
        },
        graph: lowered.graph,
        weights_path: PathBuf::from(path),
        arch_source,
        larger: req.larger.unwrap_or(DEF.larger),
        metric: false,
    })
}

/// An image network's boundary: 3 input channels (RGB), one output channel.
fn check_image_graph(file: &str, g: &Graph, input: &str, output: &str) -> Result<()> {
    let (i, o) = (g.shape(Graph::INPUT), g.shape(g.output));
    if i.c != 3 {
        return Err(Error::checkpoint(
            file,
            format!(
                "input '{input}' has {} channels; run and bench feed RGB images (3 channels); use `wgdepth exec` for other inputs",
                i.c
            ),
        ));
    }
    if o.c != 1 {
        return Err(Error::checkpoint(
            file,
            format!(
                "output '{output}' has {} channels; a depth map has one; use `wgdepth exec` for other outputs",
                o.c
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Worked by hand from MiDaS's `Resize.get_size` (upper_bound, multiples of 32).
    #[test]
    fn midas_fits_the_photo_in_256_on_its_long_side() {
        let cases = [
            ((640, 320), (256, 128)),
            // 1080 * 256/1920 = 144 = 4.5 x 32: np.round takes the even 4.
            ((1920, 1080), (256, 128)),
            ((480, 640), (192, 256)),
            ((256, 256), (256, 256)),
            // 100 * 256/1000 = 25.6 rounds to 32; 10 * 0.256 to 0, kept at 32.
            ((1000, 100), (256, 32)),
            ((1000, 10), (256, 32)),
        ];
        for ((w, h), (ow, oh)) in cases {
            assert_eq!(midas_size(Size::new(w, h)), Size::new(ow, oh), "{w}x{h}");
        }
    }
}

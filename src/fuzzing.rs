//! The harnesses of the fuzz targets in `fuzz/`: each takes a file's bytes and runs them
//! through what wgdepth does with that kind of file, up to the point where GPU work would
//! start. They live in the library so that `cargo test` replays every committed crash and
//! seed through exactly the code the fuzzer ran (`tests/fuzz_regressions.rs`). An `Err` is
//! the expected outcome for most inputs; a panic, a hang or a huge allocation is the bug.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::import::Imported;
use crate::models;
use crate::ops::{Resize, ResizeMode};
use crate::scale::{self, FitKind, FitOptions};
use crate::tensor::{Size, Tensor};
use crate::weights::WeightFile;

const LABEL: &str = "fuzz-input";

/// A safetensors checkpoint: parsed, its network detected, its size resolved and the graph
/// built, as `wgdepth run --weights` does before creating GPU buffers.
pub fn checkpoint(bytes: &[u8]) -> Result<()> {
    let file = WeightFile::from_bytes(bytes, LABEL)?;
    build(&file)
}

/// Builds the graph of a checkpoint at its default size (as `run` and `import` do), then for
/// the file's arch at a second, small size: both sizes go through the size rule.
fn build(file: &WeightFile) -> Result<()> {
    let (arch, _) = models::detect_arch(file, None)?;
    let config = models::resolve_config(file, arch, None, None, None)?;
    arch.build(file, &config)?;
    let small = models::resolve_config(file, arch, Some(Size::new(64, 64)), None, None)?;
    arch.build(file, &small)?;
    Ok(())
}

fn build_imported(imported: Imported) -> Result<()> {
    build(&WeightFile::from_tensors(
        LABEL,
        imported.tensors,
        imported.metadata,
    ))
}

/// A `.tflite` file: rewritten as ONNX nodes and lowered (as `wgdepth exec` runs it), then
/// imported by structure and built (as `wgdepth import` checks it).
pub fn tflite(bytes: &[u8]) -> Result<()> {
    // The generic path first (rewritten as ONNX nodes and lowered, at its first output, at
    // the file's size and at another where its height and width may change), then the
    // networks' importers.
    if let Ok(g) = crate::import::tflite::Graph::parse(bytes, LABEL) {
        let first = g.outputs.first().map(|&t| g.tensors[t].name.clone());
        if let Ok(m) = crate::import::tflite::to_onnx::to_onnx(&g, first.as_deref()) {
            let _ = crate::import::onnx::lower::lower(&m, None);
            let _ = crate::import::onnx::lower::lower(&m, Some(Size::new(33, 17)));
        }
    }
    build_imported(models::import_tflite_bytes(bytes, LABEL, LABEL)?)
}

/// A TF.js `model.json` followed by a NUL byte and the bytes that every shard name reads (no
/// NUL: every shard is missing); imported, then built.
pub fn tfjs(bytes: &[u8]) -> Result<()> {
    let (json, shard) = match bytes.iter().position(|&b| b == 0) {
        Some(i) => (&bytes[..i], Some(&bytes[i + 1..])),
        None => (bytes, None),
    };
    let mut read_shard = |name: &str| match shard {
        Some(s) => Ok((PathBuf::from(name), s.to_vec())),
        None => Err(std::io::Error::from(std::io::ErrorKind::NotFound)),
    };
    build_imported(models::import_tfjs_from(
        json,
        LABEL,
        LABEL,
        &mut read_shard,
    )?)
}

/// An `.onnx` file (no external data): verified, written back as `wgdepth export` writes
/// (which must read back and write the same bytes again), then lowered to each output at 33x17
/// (where its input size is free) as `wgdepth exec` would, without running it.
pub fn onnx(bytes: &[u8]) -> Result<()> {
    use crate::import::onnx::{OnnxModel, lower, write};
    let model = OnnxModel::parse(bytes, LABEL, None)?;
    if let Ok(written) = write::encode(&model) {
        let mut back = OnnxModel::parse(&written, LABEL, None).expect("a written model reads back");
        // The producer read back is wgdepth itself; all else must be as it was, to the bit.
        back.producer = model.producer.clone();
        assert!(
            write::encode(&back).ok() == Some(written),
            "a written model writes again alike"
        );
    }
    // Every output lowered (the first error returned), at the file's own size where it fixes
    // one (the conformance seeds do), else 33x17.
    let size = Some(crate::tensor::Size { w: 33, h: 17 });
    let lowered: Vec<Result<()>> = model
        .outputs
        .iter()
        .map(|port| {
            lower::lower_output(&model, None, &port.name)
                .or_else(|_| lower::lower_output(&model, size, &port.name))
                .map(|_| ())
        })
        .collect();
    lowered.into_iter().collect()
}

/// A PyTorch checkpoint (`.pth`): verified and read, then taken as both halves of a
/// MonoDepth2 release and lowered at 64x32, as `--model monodepth2` would, without running it.
pub fn pth(bytes: &[u8]) -> Result<()> {
    use crate::import::pth::Checkpoint;
    use crate::models::monodepth2::{Release, graph};
    let ck = Checkpoint::parse(bytes, LABEL)?;
    let release = Release {
        encoder: ck.clone(),
        depth: ck,
        size: Size::new(64, 32),
        stereo: false,
        path: PathBuf::from(LABEL),
    };
    crate::import::onnx::lower::lower(&graph(&release)?, Some(release.size)).map(|_| ())
}

/// A TensorFlow checkpoint as one input: the `.index`'s length (u32, little-endian), the
/// `.index`, then its one data shard. Verified and read, every float tensor taken (CRCs
/// checked), then taken as DSNet's checkpoint and lowered at 64x32, as `--model dsnet` would,
/// without running it.
pub fn tf_checkpoint(bytes: &[u8]) -> Result<()> {
    use crate::import::tf_checkpoint::Bundle;
    let corrupt = || crate::error::Error::checkpoint(LABEL, "shorter than its index length");
    let n = bytes
        .get(..4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize)
        .ok_or_else(corrupt)?;
    let index = bytes.get(4..4usize.saturating_add(n)).ok_or_else(corrupt)?;
    let data = bytes[4 + n..].to_vec();
    // The one shard is shard 0; any others a header claims are empty (not copies of it).
    let bundle = Bundle::parse(index, LABEL, |i, _| {
        Ok(if i == 0 { data.clone() } else { Vec::new() })
    })?;
    for name in bundle.variables.keys() {
        let _ = bundle.tensor(name);
    }
    let model = crate::models::dsnet::graph(&bundle)?;
    crate::import::onnx::lower::lower(&model, Some(Size::new(64, 32))).map(|_| ())
}

/// A `.npy` file: read, then checked as a network input of its own size would be.
pub fn npy(bytes: &[u8]) -> Result<()> {
    let path = Path::new("fuzz-input.npy");
    let (shape, values) = crate::npy::parse_f32(bytes, path)?;
    if let [h, w, 3] | [1, h, w, 3] = shape.as_slice() {
        // A network input: the tensor the run would upload.
        let _ = Tensor::new(*h, *w, 3, values);
    }
    Ok(())
}

/// An input image: decoded, converted and resized to a network's size as `run` does.
pub fn image(bytes: &[u8]) -> Result<()> {
    let photo = crate::image_io::photo_from_bytes(bytes, Path::new("fuzz-input.png"))?;
    let out = Size::new(64, 32);
    crate::ops::reference::resize(
        &photo,
        &Resize {
            mode: ResizeMode::HalfPixel,
            out,
            add_skip: false,
        },
        None,
    );
    Ok(())
}

/// A points CSV: read (UTF-8, as `read_points` requires), then fitted to a small prediction
/// for both kinds of network and both fits, as `wgdepth scale` does.
pub fn points(bytes: &[u8]) -> Result<()> {
    let path = Path::new("fuzz-points.csv");
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Ok(());
    };
    let points = scale::parse_points(text, path)?;
    let pred = Tensor::new(3, 5, 1, (0..15).map(|i| 0.1 + i as f32 * 0.37).collect());
    let photo = Size::new(640, 320);
    for larger in [
        models::Larger::Nearer,
        models::Larger::Farther,
        models::Larger::NegatedNearer,
    ] {
        for kind in [FitKind::Scale, FitKind::ScaleShift] {
            let opts = FitOptions { kind, inlier: 0.1 };
            if let Ok(fit) = scale::fit_scale(&pred, photo, &points, larger, &opts) {
                fit.apply(&pred);
            }
        }
    }
    Ok(())
}

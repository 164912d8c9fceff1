//! Weights files of every format as checkpoints of the known networks: a safetensors file is
//! one already, while the readers of `import` yield what a TFLite or TF.js file holds, and
//! here it is decided which network that is and its checkpoint made. The format is told by
//! the file's extension.

use std::collections::HashMap;
use std::path::Path;

use super::{Arch, pydnet};
use crate::error::{Error, Result};
use crate::import::tfjs::{self, ShardReader, Wanted};
use crate::import::{self, Imported, tflite};
use crate::weights::{TensorMap, WeightFile, read_file};

/// Reads a file of one format (other than safetensors) as a checkpoint.
pub type Importer = fn(&Path) -> Result<Imported>;

/// The importer for `path`, by extension, or `None` for a safetensors file.
pub fn importer_for(path: &Path) -> Option<Importer> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "json" => Some(import_tfjs),
        "tflite" => Some(import_tflite),
        _ => None,
    }
}

/// Loads `path` as a checkpoint: safetensors as it is, other formats through their importer.
pub fn load_weights(path: &Path) -> Result<WeightFile> {
    match importer_for(path) {
        Some(import) => {
            let imported = import(path)?;
            Ok(WeightFile::from_tensors(
                &path.display().to_string(),
                imported.tensors,
                imported.metadata,
            ))
        }
        None => WeightFile::load(path),
    }
}

/// A weights file already in memory as a checkpoint: a `.tflite` file or a safetensors one,
/// told apart by `name`'s extension, which also names it in errors.
pub(super) fn weights_from_bytes(bytes: &[u8], name: &str) -> Result<WeightFile> {
    match Path::new(name).extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("tflite") => {
            let imported = import_tflite_bytes(bytes, name, name)?;
            Ok(WeightFile::from_tensors(
                name,
                imported.tensors,
                imported.metadata,
            ))
        }
        Some(e) if e.eq_ignore_ascii_case("safetensors") => WeightFile::from_bytes(bytes, name),
        _ => Err(Error::argument(
            "weights",
            format!("'{name}' must be a .tflite or .safetensors file to load from memory"),
        )),
    }
}

/// Imports a TF.js graph model of PyDNet mobile v2 (the one network its authors published
/// in that format): the tensors the network reads, in the names and HWIO layouts the
/// manifest stores them in, with `arch`, `source`, `source_sha256` (of `model.json`) and
/// `shards_sha256` (of all shards, in order) metadata.
pub fn import_tfjs(path: &Path) -> Result<Imported> {
    let tensors = pydnet::tensor_specs();
    tfjs::import(path, &tfjs_wanted(&tensors))
}

/// [`import_tfjs`] of a `model.json` already in memory (`label` names it in errors, `source`
/// goes in the metadata), its shards read through `read_shard`.
pub(crate) fn import_tfjs_from(
    json_bytes: &[u8],
    label: &str,
    source: &str,
    read_shard: &mut ShardReader,
) -> Result<Imported> {
    let tensors = pydnet::tensor_specs();
    tfjs::import_from(
        json_bytes,
        label,
        source,
        &tfjs_wanted(&tensors),
        read_shard,
    )
}

/// What a TF.js import of PyDNet fills, `tensors` being its tensor list.
fn tfjs_wanted(tensors: &[(String, Vec<usize>)]) -> Wanted<'_> {
    Wanted {
        network: "PyDNet",
        arch: pydnet::ARCH.name(),
        tensors,
    }
}

/// Imports a `.tflite` file: the network it holds is recognised by its structure (each
/// network that reads TFLite tries its mapping) and its weights converted, with `arch`,
/// `source` and `source_sha256` metadata.
pub fn import_tflite(path: &Path) -> Result<Imported> {
    let bytes = read_file(path)?;
    let label = path.display().to_string();
    import_tflite_bytes(&bytes, &label, &import::source_name(path))
}

/// [`import_tflite`] of a file's bytes already in memory: `label` names it in errors,
/// `source` goes in the metadata.
pub(crate) fn import_tflite_bytes(bytes: &[u8], label: &str, source: &str) -> Result<Imported> {
    let graph = tflite::Graph::parse(bytes, label)?;
    let (arch, tensors) = from_tflite(&graph)?;
    let metadata = HashMap::from([
        ("arch".to_string(), arch.name().to_string()),
        ("source".to_string(), source.to_string()),
        ("source_sha256".to_string(), import::sha256_hex(bytes)),
    ]);
    Ok(Imported { tensors, metadata })
}

/// Recognises the network a TFLite graph holds and maps it onto that network's tensors.
/// When none fits, the error is the mismatch of the network whose mapping got furthest
/// (the one it looked most like), which names the op or tensor at fault.
pub fn from_tflite(graph: &tflite::Graph) -> Result<(Arch, TensorMap)> {
    let mut mismatch = None;
    for arch in Arch::ALL {
        let Some(map) = arch.def().from_tflite else {
            continue;
        };
        match map(graph) {
            Ok(t) => return Ok((arch, t)),
            Err(e) if recognised(&e) => {
                mismatch.get_or_insert(e);
            }
            Err(_) => {}
        }
    }
    let names: Vec<&str> = Arch::ALL
        .iter()
        .filter(|a| a.def().from_tflite.is_some())
        .map(|a| a.name())
        .collect();
    Err(mismatch.unwrap_or_else(|| {
        Error::checkpoint(
            &graph.label,
            format!(
                "holds none of the networks wgdepth reads from TFLite ({})",
                names.join(", ")
            ),
        )
    }))
}

/// True when a mapping error got past recognising the network (so it names a real
/// mismatch rather than "this is another network").
fn recognised(e: &Error) -> bool {
    !matches!(e, Error::Checkpoint { problem, .. } if problem.starts_with("not "))
}

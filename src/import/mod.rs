//! Importing trained networks from the formats their authors published them in: TensorFlow
//! Lite flatbuffers ([`tflite`]) and TF.js graph models ([`tfjs`]). Each importer yields the tensors and metadata of a checkpoint the
//! network builders read, so `--weights model.json` and the safetensors file that
//! `wgdepth import` writes from it load the same tensors.

pub mod tfjs;
pub mod tflite;

use std::collections::HashMap;
use std::path::Path;

use crate::error::Result;
use crate::weights::{TensorMap, WeightFile};

/// What an importer read: a checkpoint's tensors (f32, in the layouts the builders expect)
/// and its `__metadata__` (`arch`, the source file and its SHA-256).
#[derive(Clone, Debug, PartialEq)]
pub struct Imported {
    /// name -> (shape, values).
    pub tensors: TensorMap,
    /// Metadata to store with them.
    pub metadata: HashMap<String, String>,
}

/// The importer for `path`, by extension, or `None` for a safetensors file.
pub fn importer_for(path: &Path) -> Option<fn(&Path) -> Result<Imported>> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "json" => Some(tfjs::import),
        "tflite" => Some(tflite::import),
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

/// The SHA-256 of `bytes` as lowercase hex, for provenance metadata.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

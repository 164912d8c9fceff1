//! Readers of the formats trained networks were published in: TensorFlow Lite flatbuffers
//! ([`tflite`]), TF.js graph-model files ([`tfjs`]), ONNX models ([`onnx`]) and PyTorch
//! checkpoints ([`pth`]). They know formats, not networks:
//! each verifies an untrusted file and yields what it holds (a TFLite graph, or the TF.js
//! tensors its caller names); which network that is, and its checkpoint, are decided where
//! the networks are defined.

pub mod onnx;
pub mod pth;
pub mod tf_checkpoint;
pub mod tfjs;
pub mod tflite;

use std::collections::HashMap;
use std::path::Path;

use crate::weights::TensorMap;

/// What an import read: a checkpoint's tensors (f32, in the layouts the builders expect)
/// and its `__metadata__` (`arch`, the source file and its SHA-256).
#[derive(Clone, Debug, PartialEq)]
pub struct Imported {
    /// name -> (shape, values).
    pub tensors: TensorMap,
    /// Metadata to store with them.
    pub metadata: HashMap<String, String>,
}

/// The SHA-256 of `bytes` as lowercase hex, for provenance metadata.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex(&sha2::Sha256::digest(bytes))
}

/// `bytes` as lowercase hex.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The `source` metadata of a file read from `path`: its name, or the whole path where it
/// has none.
pub(crate) fn source_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

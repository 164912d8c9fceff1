//! Reading and writing safetensors checkpoints. Tensors are converted to f32 on load (from
//! f32, f16 or bf16); every lookup checks the name and shape and fails with one line naming
//! the file and tensor, before any GPU work starts.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::error::{Error, Result};

enum Stored {
    F32(Vec<f32>),
    Unsupported(Dtype),
}

/// The tensors and metadata of one safetensors file.
pub struct WeightFile {
    label: String,
    tensors: HashMap<String, (Vec<usize>, Stored)>,
    metadata: HashMap<String, String>,
}

impl WeightFile {
    /// Reads and parses `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let label = path.display().to_string();
        let bytes = std::fs::read(path)
            .map_err(|e| Error::Weights(format!("cannot read weights file '{label}': {e}")))?;
        Self::from_bytes(&bytes, &label)
    }

    /// Parses an in-memory safetensors image; `label` names it in errors.
    pub fn from_bytes(bytes: &[u8], label: &str) -> Result<Self> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| {
            Error::Weights(format!(
                "weights file '{label}' is not a valid safetensors file: {}",
                describe(&e)
            ))
        })?;
        let (_, meta) = SafeTensors::read_metadata(bytes)
            .map_err(|e| Error::Weights(format!("weights file '{label}': {}", describe(&e))))?;
        let metadata = meta.metadata().clone().unwrap_or_default();
        let mut tensors = HashMap::new();
        for (name, view) in st.iter() {
            let data = view.data();
            let stored = match view.dtype() {
                Dtype::F32 => Stored::F32(
                    data.chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                        .collect(),
                ),
                Dtype::F16 => Stored::F32(
                    data.chunks_exact(2)
                        .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                        .collect(),
                ),
                Dtype::BF16 => Stored::F32(
                    data.chunks_exact(2)
                        .map(|b| half::bf16::from_le_bytes([b[0], b[1]]).to_f32())
                        .collect(),
                ),
                other => Stored::Unsupported(other),
            };
            tensors.insert(name.to_string(), (view.shape().to_vec(), stored));
        }
        Ok(WeightFile {
            label: label.to_string(),
            tensors,
            metadata,
        })
    }

    /// The file name used in errors.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// A metadata value from the file's `__metadata__`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// True when the file holds a tensor of that name (of any dtype).
    pub fn contains(&self, name: &str) -> bool {
        self.tensors.contains_key(name)
    }

    /// Every tensor name, sorted.
    pub fn names(&self) -> Vec<&str> {
        let mut v: Vec<&str> = self.tensors.keys().map(String::as_str).collect();
        v.sort_unstable();
        v
    }

    /// The shape of a tensor, or an error naming it when it is absent.
    pub fn shape(&self, name: &str) -> Result<&[usize]> {
        self.tensors
            .get(name)
            .map(|(s, _)| s.as_slice())
            .ok_or_else(|| {
                Error::Weights(format!(
                    "weights file '{}': missing tensor '{name}'",
                    self.label
                ))
            })
    }

    /// A tensor's values as f32, checked against `expected`, where `None` accepts any size
    /// on that axis (channel counts derived from the shapes). Returns the actual shape too.
    pub fn get(&self, name: &str, expected: &[Option<usize>]) -> Result<(Vec<usize>, &[f32])> {
        let shape = self.shape(name)?.to_vec();
        let (_, stored) = &self.tensors[name];
        let data = match stored {
            Stored::F32(v) => v.as_slice(),
            Stored::Unsupported(d) => {
                return Err(Error::Weights(format!(
                    "weights file '{}': tensor '{name}' has dtype {d:?}; expected F32, F16 or BF16",
                    self.label
                )));
            }
        };
        let fits = shape.len() == expected.len()
            && shape
                .iter()
                .zip(expected)
                .all(|(&s, e)| e.is_none_or(|e| e == s));
        if !fits {
            let want: Vec<String> = expected
                .iter()
                .map(|e| e.map_or("_".to_string(), |v| v.to_string()))
                .collect();
            return Err(Error::Weights(format!(
                "weights file '{}': tensor '{name}' has shape {shape:?}, expected [{}]",
                self.label,
                want.join(", ")
            )));
        }
        Ok((shape, data))
    }
}

fn describe(e: &safetensors::SafeTensorError) -> String {
    use safetensors::SafeTensorError as E;
    match e {
        E::HeaderTooSmall | E::HeaderTooLarge | E::InvalidHeaderLength => {
            "the header is truncated or its length is invalid".into()
        }
        E::MetadataIncompleteBuffer => "the file is truncated (tensor data ends early)".into(),
        E::InvalidHeader(_) | E::InvalidHeaderDeserialization(_) | E::JsonError(_) => {
            "the header is not valid JSON".into()
        }
        other => format!("{other:?}"),
    }
}

/// A set of tensors to write: name -> (shape, values). Sorted, so files are reproducible.
pub type TensorMap = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// On-disk precision of a written file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreDtype {
    /// 32-bit floats.
    F32,
    /// IEEE half floats.
    F16,
    /// bfloat16.
    BF16,
}

/// Serialises `tensors` with `metadata` as safetensors bytes.
pub fn to_bytes(
    tensors: &TensorMap,
    metadata: &HashMap<String, String>,
    dtype: StoreDtype,
) -> Result<Vec<u8>> {
    let encoded: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(name, (shape, values))| {
            let bytes: Vec<u8> = match dtype {
                StoreDtype::F32 => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
                StoreDtype::F16 => values
                    .iter()
                    .flat_map(|&v| half::f16::from_f32(v).to_le_bytes())
                    .collect(),
                StoreDtype::BF16 => values
                    .iter()
                    .flat_map(|&v| half::bf16::from_f32(v).to_le_bytes())
                    .collect(),
            };
            (name.clone(), shape.clone(), bytes)
        })
        .collect();
    let st_dtype = match dtype {
        StoreDtype::F32 => Dtype::F32,
        StoreDtype::F16 => Dtype::F16,
        StoreDtype::BF16 => Dtype::BF16,
    };
    let views: Vec<(String, safetensors::tensor::TensorView)> = encoded
        .iter()
        .map(|(n, s, b)| {
            let view = safetensors::tensor::TensorView::new(st_dtype, s.clone(), b)
                .map_err(|e| Error::Output(format!("tensor '{n}': {e:?}")));
            view.map(|v| (n.clone(), v))
        })
        .collect::<Result<_>>()?;
    safetensors::serialize(views, Some(metadata.clone()))
        .map_err(|e| Error::Output(format!("cannot serialise weights: {e:?}")))
}

/// Writes `bytes` to `path` through a temporary file, so a failure never leaves half a file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::Output(format!("cannot write '{}': {e}", path.display()))
        })
}

//! Safetensors checkpoints. Tensors are converted to f32 on load (from f32, f16 or bf16);
//! every lookup checks the name and shape and fails with one line naming the file and tensor,
//! before any GPU work starts. Model builders read them through [`Vars`], which can also
//! record what a builder asks for instead (the tensor list of a network). Writing is in
//! [`write`].

mod vars;
pub mod write;

pub use vars::{Dim, VarStore, Vars};
pub use write::{StoreDtype, TensorMap, to_bytes};

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::error::{Error, Result};

/// The bytes of the weights file at `path`, in any format; one that cannot be read is an
/// error naming it.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::WeightsUnreadable {
        file: path.display().to_string(),
        reason: e.to_string(),
    })
}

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
        Self::from_bytes(&read_file(path)?, &path.display().to_string())
    }

    /// Parses an in-memory safetensors image; `label` names it in errors.
    pub fn from_bytes(bytes: &[u8], label: &str) -> Result<Self> {
        let corrupt = |e: safetensors::SafeTensorError| Error::WeightsCorrupt {
            file: label.to_string(),
            format: "safetensors",
            problem: describe(&e),
        };
        let st = SafeTensors::deserialize(bytes).map_err(corrupt)?;
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(corrupt)?;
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

    /// A checkpoint held in memory (an imported file), named `label` in errors.
    pub fn from_tensors(
        label: &str,
        tensors: TensorMap,
        metadata: HashMap<String, String>,
    ) -> Self {
        WeightFile {
            label: label.to_string(),
            tensors: tensors
                .into_iter()
                .map(|(name, (shape, values))| (name, (shape, Stored::F32(values))))
                .collect(),
            metadata,
        }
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
            .ok_or_else(|| Error::MissingTensor {
                file: self.label.clone(),
                tensor: name.to_string(),
            })
    }

    /// A tensor's values as f32, checked against `expected`, where [`Dim::Any`] accepts any
    /// size on that axis (channel counts derived from the shapes). Returns the shape too.
    pub fn get(&self, name: &str, expected: &[Dim]) -> Result<(Vec<usize>, &[f32])> {
        let shape = self.shape(name)?.to_vec();
        let (_, stored) = &self.tensors[name];
        let data = match stored {
            Stored::F32(v) => v.as_slice(),
            Stored::Unsupported(d) => {
                return Err(Error::TensorDtype {
                    file: self.label.clone(),
                    tensor: name.to_string(),
                    dtype: format!("{d:?}"),
                });
            }
        };
        let fits =
            shape.len() == expected.len() && shape.iter().zip(expected).all(|(&s, e)| e.accepts(s));
        if !fits {
            let want: Vec<String> = expected.iter().map(Dim::to_string).collect();
            return Err(Error::TensorShape {
                file: self.label.clone(),
                tensor: name.to_string(),
                found: shape,
                expected: want.join(", "),
            });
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
        E::TensorInvalidInfo => {
            "a tensor's shape and dtype do not match the size of its data offsets".into()
        }
        E::ValidationOverflow => "a tensor's shape is too large to address".into(),
        E::InvalidOffset(name) => format!(
            "tensor '{}' has data offsets outside the file or overlapping another",
            name.chars().filter(|c| !c.is_control()).collect::<String>()
        ),
        other => format!("{other:?}"),
    }
}

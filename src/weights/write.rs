//! Writing safetensors checkpoints (what `wgdepth synth-weights` does).

use std::collections::{BTreeMap, HashMap};

use safetensors::Dtype;

use crate::error::{Error, Result};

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
            let view = safetensors::tensor::TensorView::new(st_dtype, s.clone(), b).map_err(|e| {
                Error::Serialize {
                    tensor: n.clone(),
                    problem: format!("{e:?}"),
                }
            });
            view.map(|v| (n.clone(), v))
        })
        .collect::<Result<_>>()?;
    safetensors::serialize(views, Some(metadata.clone())).map_err(|e| Error::Serialize {
        tensor: "*".into(),
        problem: format!("{e:?}"),
    })
}

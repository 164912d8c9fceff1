//! ONNX models: the protobuf decoded with types generated from the official `onnx.proto` (by
//! `build.rs`), then verified before anything uses it: the opset, every tensor's type, shape
//! and byte count, external data kept inside the model's folder and inside its file. What it
//! yields knows no network; [`lower`] turns the graph into wgdepth's.

pub mod build;
pub mod fold;
pub mod lower;
mod resize;
pub mod write;

use std::collections::HashMap;
use std::path::{Component, Path};

use prost::Message;

use crate::error::{Error, Result};

/// The message types of `onnx.proto`, generated at build time.
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/onnx.rs"));
}

/// The default domain's opsets this reader takes: PyTorch's exporters write 11 to 20; 22 to 28
/// changed none of the lowered or folded ops but their types (bfloat16, 4- and 2-bit) and
/// Range's `stash_type` (how a float Range accumulates; the folder computes in f64), and
/// ONNX 1.23's own node tests are written at 28.
pub const OPSETS: std::ops::RangeInclusive<i64> = 11..=28;

/// At most this many elements in one tensor (4 GiB of f32), so a forged shape cannot make the
/// reader allocate without bound.
const MAX_ELEMENTS: usize = 1 << 30;

/// A tensor's values: floats of every width become f32, integers and booleans i64.
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    /// FLOAT, FLOAT16, BFLOAT16, DOUBLE.
    F32(Vec<f32>),
    /// INT8/16/32/64, UINT8/16/32, BOOL.
    I64(Vec<i64>),
}

/// A constant tensor: an initializer, a `Constant` node's value or a folded result.
#[derive(Clone, Debug, PartialEq)]
pub struct Value {
    /// Dimensions, outermost first (empty for a scalar).
    pub dims: Vec<usize>,
    /// Its elements, row-major.
    pub data: Data,
}

impl Value {
    /// A 1-D i64 value.
    pub fn ints(v: Vec<i64>) -> Self {
        Value {
            dims: vec![v.len()],
            data: Data::I64(v),
        }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        match &self.data {
            Data::F32(v) => v.len(),
            Data::I64(v) => v.len(),
        }
    }

    /// True for a value of no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The elements as f32 (integers converted).
    pub fn floats(&self) -> Vec<f32> {
        match &self.data {
            Data::F32(v) => v.clone(),
            Data::I64(v) => v.iter().map(|&x| x as f32).collect(),
        }
    }

    /// The elements as i64 (floats truncated toward zero, as `Cast` does).
    pub fn to_ints(&self) -> Vec<i64> {
        match &self.data {
            Data::F32(v) => v.iter().map(|&x| x as i64).collect(),
            Data::I64(v) => v.clone(),
        }
    }
}

/// One dimension of a graph input or output as declared.
#[derive(Clone, Debug, PartialEq)]
pub enum Dim {
    /// A fixed size.
    Fixed(usize),
    /// A named free size (`dim_param`), or none given.
    Free(String),
    /// A size the file gives but a run may change (a TFLite graph's input height and width,
    /// as LiteRT's `resize_tensor_input` changes them).
    Resizable(usize),
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Fixed(n) | Dim::Resizable(n) => write!(f, "{n}"),
            Dim::Free(name) if name.is_empty() => write!(f, "?"),
            Dim::Free(name) => write!(f, "{name}"),
        }
    }
}

/// A graph input or output: its name, element type and declared dimensions.
#[derive(Clone, Debug, PartialEq)]
pub struct Port {
    /// The value's name.
    pub name: String,
    /// Its element type's ONNX name ("FLOAT").
    pub elem: String,
    /// Its dimensions (empty when the file declares no shape).
    pub dims: Vec<Dim>,
}

/// A verified ONNX model.
#[derive(Clone, Debug)]
pub struct OnnxModel {
    /// The file's name, for error lines.
    pub file: String,
    /// The default domain's opset.
    pub opset: i64,
    /// The nodes, in the file's (topological) order.
    pub nodes: Vec<proto::NodeProto>,
    /// Initializers by name, decoded.
    pub initializers: HashMap<String, Value>,
    /// The graph inputs that are not initializers.
    pub inputs: Vec<Port>,
    /// The graph outputs.
    pub outputs: Vec<Port>,
    /// The producer ("pytorch 2.5"), when the file names one.
    pub producer: String,
}

impl OnnxModel {
    /// Reads and verifies the model at `path` (external data relative to its folder).
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = crate::weights::read_file(path)?;
        Self::parse(&bytes, &path.display().to_string(), path.parent())
    }

    /// Verifies a model held in `bytes`, named `file` in errors; `dir` is where its external
    /// data lies (`None`: a model with external data is refused).
    pub fn parse(bytes: &[u8], file: &str, dir: Option<&Path>) -> Result<Self> {
        let corrupt = |problem: String| Error::WeightsCorrupt {
            file: file.to_string(),
            format: "ONNX",
            problem,
        };
        let model = proto::ModelProto::decode(bytes)
            .map_err(|e| corrupt(format!("not an ONNX protobuf ({e})")))?;
        let opset = model
            .opset_import
            .iter()
            .find(|o| matches!(o.domain(), "" | "ai.onnx"))
            .map(|o| o.version())
            .ok_or_else(|| corrupt("it imports no opset of the default domain".into()))?;
        if !OPSETS.contains(&opset) {
            return Err(Error::checkpoint(
                file,
                format!(
                    "opset {opset} is not supported (wgdepth reads opsets {} to {}; re-export \
                     with opset_version in that range)",
                    OPSETS.start(),
                    OPSETS.end()
                ),
            ));
        }
        let producer = format!("{} {}", model.producer_name(), model.producer_version())
            .trim()
            .to_string();
        let graph = model
            .graph
            .ok_or_else(|| corrupt("the model holds no graph".into()))?;
        let mut initializers = HashMap::new();
        for t in &graph.initializer {
            let value =
                tensor_value(t, dir).map_err(|m| corrupt(format!("tensor '{}': {m}", t.name())))?;
            initializers.insert(t.name().to_string(), value);
        }
        for node in &graph.node {
            for a in &node.attribute {
                if let Some(t) = &a.t {
                    tensor_value(t, dir).map_err(|m| {
                        corrupt(format!(
                            "node '{}' ({}) attribute '{}': {m}",
                            node.name(),
                            node.op_type(),
                            a.name()
                        ))
                    })?;
                }
            }
            if !matches!(node.domain(), "" | "ai.onnx") {
                return Err(Error::checkpoint(
                    file,
                    format!(
                        "node '{}' ({}) is in domain '{}'; wgdepth runs the default ONNX domain only",
                        node.name(),
                        node.op_type(),
                        node.domain()
                    ),
                ));
            }
        }
        let port = |v: &proto::ValueInfoProto| port(v);
        let inputs = graph
            .input
            .iter()
            .filter(|v| !initializers.contains_key(v.name()))
            .map(port)
            .collect();
        let outputs = graph.output.iter().map(port).collect();
        Ok(OnnxModel {
            file: file.to_string(),
            opset,
            nodes: graph.node,
            initializers,
            inputs,
            outputs,
            producer,
        })
    }

    /// How many nodes of each op type, most frequent first.
    pub fn op_counts(&self) -> Vec<(String, usize)> {
        let mut counts: HashMap<&str, usize> = HashMap::new();
        for n in &self.nodes {
            *counts.entry(n.op_type()).or_default() += 1;
        }
        let mut v: Vec<(String, usize)> = counts
            .into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }
}

/// A graph input or output as declared.
fn port(v: &proto::ValueInfoProto) -> Port {
    use proto::tensor_shape_proto::dimension::Value as D;
    use proto::type_proto::Value as T;
    let (elem, dims) = match v.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(T::TensorType(t)) => {
            let elem = proto::tensor_proto::DataType::try_from(t.elem_type()).map_or_else(
                |_| format!("type {}", t.elem_type()),
                |d| d.as_str_name().to_string(),
            );
            let dims = t.shape.as_ref().map_or_else(Vec::new, |s| {
                s.dim
                    .iter()
                    .map(|d| match &d.value {
                        Some(D::DimValue(n)) if *n >= 0 => Dim::Fixed(*n as usize),
                        Some(D::DimParam(p)) => Dim::Free(p.clone()),
                        _ => Dim::Free(String::new()),
                    })
                    .collect()
            });
            (elem, dims)
        }
        _ => ("not a tensor".to_string(), Vec::new()),
    };
    Port {
        name: v.name().to_string(),
        elem,
        dims,
    }
}

/// The element count of `dims`, or why it is not one.
fn element_count(dims: &[i64]) -> std::result::Result<usize, String> {
    let mut n = 1usize;
    for &d in dims {
        let d = usize::try_from(d).map_err(|_| format!("negative dimension in {dims:?}"))?;
        n = n
            .checked_mul(d)
            .filter(|&n| n <= MAX_ELEMENTS)
            .ok_or_else(|| format!("shape {dims:?} has more than {MAX_ELEMENTS} elements"))?;
    }
    Ok(n)
}

/// A tensor's values, checked against its type and shape; external data read from `dir`.
pub fn tensor_value(
    t: &proto::TensorProto,
    dir: Option<&Path>,
) -> std::result::Result<Value, String> {
    use proto::tensor_proto::{DataLocation, DataType};
    let n = element_count(&t.dims)?;
    let dims: Vec<usize> = t.dims.iter().map(|&d| d as usize).collect();
    let dtype = DataType::try_from(t.data_type())
        .map_err(|_| format!("unknown data type {}", t.data_type()))?;
    let external;
    let raw: Option<&[u8]> = if t.data_location() == DataLocation::External {
        external = external_data(t, dir)?;
        Some(&external)
    } else {
        t.raw_data.as_deref()
    };
    let width = match dtype {
        DataType::Float | DataType::Int32 | DataType::Uint32 => 4,
        DataType::Float16 | DataType::Bfloat16 | DataType::Int16 | DataType::Uint16 => 2,
        DataType::Double | DataType::Int64 => 8,
        DataType::Int8 | DataType::Uint8 | DataType::Bool => 1,
        other => {
            return Err(format!(
                "data type {} is not supported",
                other.as_str_name()
            ));
        }
    };
    let data = match raw {
        Some(raw) => raw_values(raw, dtype, width, n, &t.dims)?,
        None => typed_values(t, dtype, n)?,
    };
    Ok(Value { dims, data })
}

/// `n` elements of `dtype` from little-endian `raw` bytes of `width` each.
fn raw_values(
    raw: &[u8],
    dtype: proto::tensor_proto::DataType,
    width: usize,
    n: usize,
    shape: &[i64],
) -> std::result::Result<Data, String> {
    use proto::tensor_proto::DataType;
    if raw.len() != n * width {
        return Err(format!(
            "shape {:?} of {} needs {} bytes of data, it has {}",
            shape,
            dtype.as_str_name(),
            n * width,
            raw.len()
        ));
    }
    let words = raw.chunks_exact(width);
    Ok(match dtype {
        DataType::Float => Data::F32(
            words
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        ),
        DataType::Float16 => Data::F32(
            words
                .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
        ),
        DataType::Bfloat16 => Data::F32(
            words
                .map(|b| half::bf16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
        ),
        DataType::Double => Data::F32(
            words
                .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as f32)
                .collect(),
        ),
        DataType::Int64 => Data::I64(
            words
                .map(|b| i64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                .collect(),
        ),
        DataType::Int32 => Data::I64(
            words
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64)
                .collect(),
        ),
        DataType::Uint32 => Data::I64(
            words
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64)
                .collect(),
        ),
        DataType::Int16 => Data::I64(
            words
                .map(|b| i16::from_le_bytes([b[0], b[1]]) as i64)
                .collect(),
        ),
        DataType::Uint16 => Data::I64(
            words
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as i64)
                .collect(),
        ),
        DataType::Int8 => Data::I64(raw.iter().map(|&b| b as i8 as i64).collect()),
        _ => Data::I64(raw.iter().map(|&b| b as i64).collect()),
    })
}

/// `n` elements of `dtype` from the typed fields (`float_data`, `int64_data`, ...).
fn typed_values(
    t: &proto::TensorProto,
    dtype: proto::tensor_proto::DataType,
    n: usize,
) -> std::result::Result<Data, String> {
    use proto::tensor_proto::DataType;
    let count = |got: usize| {
        if got == n {
            Ok(())
        } else {
            Err(format!(
                "shape {:?} holds {n} elements but the data holds {got}",
                t.dims
            ))
        }
    };
    Ok(match dtype {
        DataType::Float => {
            count(t.float_data.len())?;
            Data::F32(t.float_data.clone())
        }
        DataType::Double => {
            count(t.double_data.len())?;
            Data::F32(t.double_data.iter().map(|&x| x as f32).collect())
        }
        DataType::Float16 | DataType::Bfloat16 => {
            count(t.int32_data.len())?;
            let bf = dtype == DataType::Bfloat16;
            Data::F32(
                t.int32_data
                    .iter()
                    .map(|&b| {
                        let bits = b as u16;
                        if bf {
                            half::bf16::from_bits(bits).to_f32()
                        } else {
                            half::f16::from_bits(bits).to_f32()
                        }
                    })
                    .collect(),
            )
        }
        DataType::Int64 => {
            count(t.int64_data.len())?;
            Data::I64(t.int64_data.clone())
        }
        DataType::Uint32 => {
            count(t.uint64_data.len())?;
            Data::I64(t.uint64_data.iter().map(|&x| x as i64).collect())
        }
        _ => {
            count(t.int32_data.len())?;
            Data::I64(t.int32_data.iter().map(|&x| x as i64).collect())
        }
    })
}

/// The bytes of an external tensor: `location` a relative path inside `dir` (no `..`, not
/// absolute), `offset` and `length` inside that file.
fn external_data(
    t: &proto::TensorProto,
    dir: Option<&Path>,
) -> std::result::Result<Vec<u8>, String> {
    let entry = |key: &str| {
        t.external_data
            .iter()
            .find(|e| e.key() == key)
            .map(|e| e.value())
    };
    let location = entry("location").ok_or("external data names no location")?;
    let rel = Path::new(location);
    if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(format!(
            "external data location '{location}' must be a relative path inside the model's folder"
        ));
    }
    let dir = dir.ok_or("external data needs the model's folder")?;
    let number = |key: &str| -> std::result::Result<Option<u64>, String> {
        entry(key)
            .map(|v| {
                v.parse::<u64>()
                    .map_err(|_| format!("external data {key} '{v}' is not a number"))
            })
            .transpose()
    };
    let (offset, length) = (number("offset")?.unwrap_or(0), number("length")?);
    let path = dir.join(rel);
    let bytes = std::fs::read(&path)
        .map_err(|e| format!("cannot read external data '{}': {e}", path.display()))?;
    let size = bytes.len() as u64;
    let end = match length {
        Some(l) => offset.checked_add(l).filter(|&e| e <= size),
        None => Some(size).filter(|&s| offset <= s),
    }
    .ok_or_else(|| {
        format!(
            "external data at offset {offset}, length {} lies outside '{}' ({size} bytes)",
            length.map_or("(rest)".to_string(), |l| l.to_string()),
            path.display()
        )
    })?;
    Ok(bytes[offset as usize..end as usize].to_vec())
}

/// An attribute of `node` by name.
pub fn attribute<'a>(node: &'a proto::NodeProto, name: &str) -> Option<&'a proto::AttributeProto> {
    node.attribute.iter().find(|a| a.name() == name)
}

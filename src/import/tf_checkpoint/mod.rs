//! TensorFlow checkpoints: what `tf.train.Saver` (and `tf.train.Checkpoint`) write, the
//! tensor-bundle format. `PREFIX.index` is a sorted table ([`table`]) whose entry `""` is a
//! `BundleHeaderProto` (the shard count and byte order) and whose other entries are
//! `BundleEntryProto`s, one per tensor: its dtype, shape, shard, offset, size and the masked
//! CRC-32C of its bytes; `PREFIX.data-SSSSS-of-NNNNN` are the shards, the tensors' raw
//! little-endian bytes. Every entry is checked against its shard when the bundle is read, and
//! a tensor's CRC when it is taken.

pub mod table;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// At most this many elements in one tensor (4 GiB of f32).
const MAX_ELEMENTS: u64 = 1 << 30;

/// `tensorflow.BundleHeaderProto`, the fields wgdepth reads.
#[derive(Clone, PartialEq, prost::Message)]
struct HeaderProto {
    #[prost(int32, tag = "1")]
    num_shards: i32,
    /// 0 little-endian, 1 big-endian.
    #[prost(int32, tag = "2")]
    endianness: i32,
}

/// `tensorflow.TensorShapeProto.Dim`.
#[derive(Clone, PartialEq, prost::Message)]
struct DimProto {
    #[prost(int64, tag = "1")]
    size: i64,
}

/// `tensorflow.TensorShapeProto`.
#[derive(Clone, PartialEq, prost::Message)]
struct ShapeProto {
    #[prost(message, repeated, tag = "2")]
    dim: Vec<DimProto>,
    #[prost(bool, tag = "3")]
    unknown_rank: bool,
}

/// `tensorflow.BundleEntryProto` (its slices kept as bytes: only their presence matters).
#[derive(Clone, PartialEq, prost::Message)]
struct EntryProto {
    #[prost(int32, tag = "1")]
    dtype: i32,
    #[prost(message, optional, tag = "2")]
    shape: Option<ShapeProto>,
    #[prost(int32, tag = "3")]
    shard_id: i32,
    #[prost(int64, tag = "4")]
    offset: i64,
    #[prost(int64, tag = "5")]
    size: i64,
    #[prost(fixed32, tag = "6")]
    crc32c: u32,
    #[prost(bytes = "vec", repeated, tag = "7")]
    slices: Vec<Vec<u8>>,
}

/// A tensor's element type, as `tensorflow.DataType` numbers it (those a weight can be).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `DT_FLOAT`.
    F32,
    /// `DT_DOUBLE`.
    F64,
    /// `DT_HALF`.
    F16,
    /// `DT_BFLOAT16`.
    BF16,
    /// Any other type (integers, strings, resources), by its number: kept by name only.
    Other(i32),
}

impl Dtype {
    fn of(number: i32) -> Self {
        match number {
            1 => Dtype::F32,
            2 => Dtype::F64,
            19 => Dtype::F16,
            14 => Dtype::BF16,
            n => Dtype::Other(n),
        }
    }

    /// Bytes per element of the float types.
    fn width(self) -> Option<u64> {
        match self {
            Dtype::F32 => Some(4),
            Dtype::F64 => Some(8),
            Dtype::F16 | Dtype::BF16 => Some(2),
            Dtype::Other(_) => None,
        }
    }
}

/// One tensor of a bundle: where its bytes are and what they are.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Element type.
    pub dtype: Dtype,
    /// Shape (empty for a scalar).
    pub shape: Vec<usize>,
    shard: usize,
    offset: usize,
    size: usize,
    crc: u32,
    sliced: bool,
}

/// A verified checkpoint: its tensors by name, and the shards holding their bytes.
#[derive(Clone, Debug)]
pub struct Bundle {
    /// What was read (the prefix, or the archive), for error lines.
    pub file: String,
    /// The tensors, in name order.
    pub variables: BTreeMap<String, Variable>,
    shards: Vec<Vec<u8>>,
}

impl Bundle {
    /// Reads the checkpoint `path` names: its prefix (as `tf.train.Saver.restore` takes it),
    /// its `.index` or a `.data-*` shard, a folder holding one checkpoint, or a `.zip` of one.
    pub fn read(path: &Path) -> Result<Self> {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_file() && name.to_ascii_lowercase().ends_with(".zip") {
            return Self::from_zip(
                &crate::weights::read_file(path)?,
                &path.display().to_string(),
            );
        }
        let prefix = if path.is_dir() {
            let indexes = index_files(path)?;
            let [index] = indexes.as_slice() else {
                return Err(Error::argument(
                    "--weights",
                    format!(
                        "'{}' holds {} TensorFlow checkpoints (.index files); name one by its prefix",
                        path.display(),
                        indexes.len()
                    ),
                ));
            };
            index.with_extension("")
        } else if let Some(stem) = name.strip_suffix(".index") {
            path.with_file_name(stem)
        } else if let Some(at) = name.find(".data-") {
            path.with_file_name(&name[..at])
        } else {
            path.to_path_buf()
        };
        let index_path = PathBuf::from(format!("{}.index", prefix.display()));
        if !index_path.is_file() {
            return Err(Error::argument(
                "--weights",
                format!(
                    "'{}': no TensorFlow checkpoint there ({} does not exist); give its prefix, \
                     its .index, its folder or a .zip of it",
                    path.display(),
                    index_path.display()
                ),
            ));
        }
        let index = crate::weights::read_file(&index_path)?;
        let file = prefix.display().to_string();
        Self::parse(&index, &file, |i, n| {
            crate::weights::read_file(Path::new(&shard_name(&file, i, n)))
        })
    }

    /// A checkpoint from the bytes of a `.zip` holding one (`file` names it): the one
    /// `.index` member and the shards beside it.
    pub fn from_zip(bytes: &[u8], file: &str) -> Result<Self> {
        let corrupt = |problem: String| Error::WeightsCorrupt {
            file: file.to_string(),
            format: "zip archive",
            problem,
        };
        let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes))
            .map_err(|e| corrupt(format!("not a zip archive: {e}")))?;
        let indexes: Vec<String> = z
            .file_names()
            .filter_map(|n| n.ok().map(String::from))
            .filter(|n| n.ends_with(".index"))
            .collect();
        let [index_name] = indexes.as_slice() else {
            return Err(Error::checkpoint(
                file,
                format!(
                    "holds {} TensorFlow checkpoint indexes (.index); one was expected",
                    indexes.len()
                ),
            ));
        };
        let prefix = index_name.trim_end_matches(".index").to_string();
        let mut member = |name: &str| -> Result<Vec<u8>> {
            let e = z
                .by_name(name)
                .map_err(|e| corrupt(format!("{name}: {e}")))?;
            let limit = 4u64 << 30;
            let mut out = Vec::new();
            e.take(limit + 1)
                .read_to_end(&mut out)
                .map_err(|e| corrupt(format!("{name}: {e}")))?;
            if out.len() as u64 > limit {
                return Err(corrupt(format!("{name} is over 4 GiB")));
            }
            Ok(out)
        };
        let index = member(index_name)?;
        let label = format!("{file}:{prefix}");
        Self::parse(&index, &label, |i, n| member(&shard_name(&prefix, i, n)))
    }

    /// Verifies an `.index`'s bytes and takes the shards it names from `shard(i, count)`;
    /// `file` names the checkpoint in errors.
    pub fn parse(
        index: &[u8],
        file: &str,
        mut shard: impl FnMut(usize, usize) -> Result<Vec<u8>>,
    ) -> Result<Self> {
        let corrupt = |problem: String| Error::WeightsCorrupt {
            file: format!("{file}.index"),
            format: "TensorFlow checkpoint",
            problem,
        };
        let entries = table::read(index).map_err(corrupt)?;
        let Some((b"", header)) = entries.first().map(|(k, v)| (k.as_slice(), *v)) else {
            return Err(corrupt(
                "no bundle header (the entry of the empty key)".into(),
            ));
        };
        let header = <HeaderProto as prost::Message>::decode(header)
            .map_err(|e| corrupt(format!("bundle header: {e}")))?;
        if header.endianness != 0 {
            return Err(corrupt(
                "written on a big-endian machine; wgdepth reads little-endian checkpoints".into(),
            ));
        }
        let n = usize::try_from(header.num_shards)
            .ok()
            .filter(|n| (1..=4096).contains(n))
            .ok_or_else(|| corrupt(format!("{} shards in the header", header.num_shards)))?;
        let shards = (0..n).map(|i| shard(i, n)).collect::<Result<Vec<_>>>()?;
        let mut variables = BTreeMap::new();
        for (key, value) in &entries[1..] {
            let name = String::from_utf8(key.clone())
                .map_err(|_| corrupt("a tensor name is not UTF-8".into()))?;
            let v =
                variable(value, &shards).map_err(|p| corrupt(format!("tensor '{name}': {p}")))?;
            variables.insert(name, v);
        }
        Ok(Bundle {
            file: file.to_string(),
            variables,
            shards,
        })
    }

    /// The float tensor `name` as f32 (widened or narrowed from its stored type), its CRC-32C
    /// checked: its shape and values.
    pub fn tensor(&self, name: &str) -> Result<(Vec<usize>, Vec<f32>)> {
        let v = self
            .variables
            .get(name)
            .ok_or_else(|| Error::MissingTensor {
                file: self.file.clone(),
                tensor: name.to_string(),
            })?;
        let bytes = &self.shards[v.shard][v.offset..v.offset + v.size];
        let corrupt = |problem: &str| Error::WeightsCorrupt {
            file: shard_name(&self.file, v.shard, self.shards.len()),
            format: "TensorFlow checkpoint",
            problem: format!("tensor '{name}': {problem}"),
        };
        if v.sliced {
            return Err(corrupt(
                "a partitioned variable (saved in slices); wgdepth reads whole tensors",
            ));
        }
        if table::masked(table::crc32c(bytes)) != v.crc {
            return Err(corrupt(
                "its bytes fail their CRC-32C (the file is damaged)",
            ));
        }
        let values = match v.dtype {
            Dtype::F32 => bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect(),
            Dtype::F64 => bytes
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()) as f32)
                .collect(),
            Dtype::F16 => bytes
                .chunks_exact(2)
                .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
            Dtype::BF16 => bytes
                .chunks_exact(2)
                .map(|b| half::bf16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
            Dtype::Other(n) => {
                return Err(Error::TensorDtype {
                    file: self.file.clone(),
                    tensor: name.to_string(),
                    dtype: format!("TensorFlow DataType {n}"),
                });
            }
        };
        Ok((v.shape.clone(), values))
    }
}

/// `PREFIX.data-0000i-of-0000n`, as TensorFlow names shard `i` of `n`.
fn shard_name(prefix: &str, i: usize, n: usize) -> String {
    format!("{prefix}.data-{i:05}-of-{n:05}")
}

/// The `.index` files in folder `dir`, sorted.
fn index_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let read = std::fs::read_dir(dir).map_err(|e| Error::WeightsUnreadable {
        file: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    let mut out: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "index") && p.is_file())
        .collect();
    out.sort();
    Ok(out)
}

/// An entry's `BundleEntryProto` checked against the shards it points into.
fn variable(value: &[u8], shards: &[Vec<u8>]) -> std::result::Result<Variable, String> {
    let e = <EntryProto as prost::Message>::decode(value).map_err(|e| e.to_string())?;
    let shape = e.shape.unwrap_or_default();
    if shape.unknown_rank {
        return Err("unknown rank".into());
    }
    let mut count = 1u64;
    let mut dims = Vec::with_capacity(shape.dim.len());
    for d in &shape.dim {
        let d = u64::try_from(d.size).map_err(|_| format!("dimension {}", d.size))?;
        count = count
            .checked_mul(d)
            .filter(|&c| c <= MAX_ELEMENTS)
            .ok_or_else(|| format!("more than {MAX_ELEMENTS} elements"))?;
        dims.push(d as usize);
    }
    let dtype = Dtype::of(e.dtype);
    let shard = usize::try_from(e.shard_id)
        .ok()
        .filter(|&s| s < shards.len())
        .ok_or_else(|| format!("shard {} of {}", e.shard_id, shards.len()))?;
    let (offset, size) = (
        u64::try_from(e.offset).map_err(|_| format!("offset {}", e.offset))?,
        u64::try_from(e.size).map_err(|_| format!("size {}", e.size))?,
    );
    let len = shards[shard].len() as u64;
    if offset.checked_add(size).is_none_or(|end| end > len) {
        return Err(format!(
            "bytes {offset}..{} lie past the end of shard {shard} ({len} bytes)",
            offset.saturating_add(size)
        ));
    }
    if let Some(w) = dtype.width().filter(|_| e.slices.is_empty())
        && count * w != size
    {
        return Err(format!(
            "{size} bytes for {count} elements of {dtype:?} (shape {dims:?})"
        ));
    }
    Ok(Variable {
        dtype,
        shape: dims,
        shard,
        offset: offset as usize,
        size: size as usize,
        crc: e.crc32c,
        sliced: !e.slices.is_empty(),
    })
}

//! A TF.js graph model: a `model.json` whose `weightsManifest` lists groups of weights, each
//! group stored as the concatenation of its `.bin` shards, the group's weights back to back
//! in manifest order (how the PyDNet authors published their mobile network). The reader
//! fills the tensor list its caller gives ([`Wanted`]); it does not know which network that is.
//!
//! Everything in `model.json` is untrusted: shapes, dtypes and shard names are checked and
//! every size is computed with checked arithmetic and compared with the bytes actually read
//! before anything is sliced or allocated from it, so a bad file ends in one error line that
//! names it, never in a panic or a huge allocation.
//!
//! Stored encodings read: `float32`, `float16`, and the converter's weight quantization
//! (`uint8`/`uint16` affine, dequantized as `q * scale + min` in f32, or `float16`). Weights
//! the network does not need (a graph model also carries int32 shape constants) are skipped
//! whatever their type, as long as their size is known.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::Digest;

use super::Imported;
use crate::error::{Error, Result};
use crate::weights::{TensorMap, read_file};

const FORMAT: &str = "TF.js";

/// What an import fills: the tensors one network reads from the manifest, and that network
/// (named in errors and in the `arch` metadata).
#[derive(Clone, Copy, Debug)]
pub struct Wanted<'a> {
    /// The network as errors name it ("PyDNet").
    pub network: &'a str,
    /// Its `arch` metadata.
    pub arch: &'a str,
    /// Every (name, shape) it reads, in the names and layouts the manifest stores them in.
    pub tensors: &'a [(String, Vec<usize>)],
}

/// The parts of `model.json` the importer reads; the topology is left alone, since the
/// network is built from its own definition and only the weights are taken from the file.
#[derive(Deserialize)]
struct ModelJson {
    #[serde(rename = "weightsManifest")]
    weights_manifest: Option<Vec<Group>>,
}

/// One `weightsManifest` entry: shards that concatenate into the group's weight bytes.
#[derive(Deserialize)]
struct Group {
    paths: Vec<String>,
    weights: Vec<Entry>,
}

/// One weight of a group.
#[derive(Deserialize)]
struct Entry {
    name: String,
    shape: Vec<usize>,
    dtype: String,
    #[serde(default)]
    quantization: Option<Quantization>,
}

/// The converter's weight quantization: `dtype` is how values are stored, the entry's own
/// `dtype` (or `original_dtype`, which newer converters also write) what they stand for.
#[derive(Deserialize)]
struct Quantization {
    dtype: String,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    scale: Option<f64>,
    #[serde(default)]
    original_dtype: Option<String>,
}

/// How a weight's values are stored in the shards.
#[derive(Clone, Copy, Debug)]
enum Encoding {
    F32,
    F16,
    /// `bytes`-wide little-endian unsigned integers, value = `q * scale + min`.
    Affine {
        bytes: usize,
        min: f32,
        scale: f32,
    },
    /// A type the network never reads, `bytes` wide: only its size matters.
    Other {
        bytes: usize,
    },
    /// TF.js strings: each a u32 byte length then the bytes, so the size is in the data.
    Strings,
}

/// A weight of the manifest, its size resolved as far as the manifest alone allows.
struct Layout {
    name: String,
    shape: Vec<usize>,
    count: usize,
    encoding: Encoding,
    /// Whether the network reads it (and so it must decode to f32).
    needed: bool,
}

/// A group's shards as read: the file of each and how many bytes it held.
struct Shards {
    files: Vec<(PathBuf, usize)>,
    bytes: Vec<u8>,
}

fn corrupt(label: &str, problem: String) -> Error {
    Error::WeightsCorrupt {
        file: label.to_string(),
        format: FORMAT,
        problem,
    }
}

/// Imports the TF.js graph model at `path`, its shards read from the files next to it: the
/// tensors of `wanted`, in the names and layouts the manifest stores them in, with `arch`,
/// `source`, `source_sha256` (of `model.json`) and `shards_sha256` (of all shards, in order)
/// metadata.
pub fn import(path: &Path, wanted: &Wanted) -> Result<Imported> {
    let json_bytes = read_file(path)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut read_shard = |name: &str| {
        let file = dir.join(name);
        match std::fs::read(&file) {
            Ok(bytes) => Ok((file, bytes)),
            Err(e) => Err(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", file.display()),
            )),
        }
    };
    let label = path.display().to_string();
    let source = super::source_name(path);
    import_from(&json_bytes, &label, &source, wanted, &mut read_shard)
}

/// Reads a shard by its manifest name: the path it stands for (named in errors) and its bytes.
pub type ShardReader<'a> = dyn FnMut(&str) -> std::io::Result<(PathBuf, Vec<u8>)> + 'a;

/// [`import`] of a `model.json` already in memory (`label` names it in errors, `source` goes
/// in the metadata), its shards read through `read_shard`: from files next to it, fetched
/// bytes, or a fuzzer's input.
pub fn import_from(
    json_bytes: &[u8],
    label: &str,
    source: &str,
    wanted: &Wanted,
    read_shard: &mut ShardReader,
) -> Result<Imported> {
    let groups = manifest(json_bytes, label)?;
    // Everything the manifest alone can get wrong is reported before any shard is read.
    let layouts = plan(&groups, label, wanted)?;
    let mut shard_hash = sha2::Sha256::new();
    let tensors = read_tensors(&groups, &layouts, label, read_shard, &mut shard_hash)?;
    let metadata = HashMap::from([
        ("arch".to_string(), wanted.arch.to_string()),
        ("source".to_string(), source.to_string()),
        ("source_sha256".to_string(), super::sha256_hex(json_bytes)),
        (
            "shards_sha256".to_string(),
            super::hex(&shard_hash.finalize()),
        ),
    ]);
    Ok(Imported { tensors, metadata })
}

/// The `weightsManifest` of `model.json`.
fn manifest(json_bytes: &[u8], label: &str) -> Result<Vec<Group>> {
    let model: ModelJson = serde_json::from_slice(json_bytes)
        .map_err(|e| corrupt(label, format!("invalid JSON: {}", one_line(&e.to_string()))))?;
    model.weights_manifest.ok_or_else(|| {
        corrupt(
            label,
            "it has no weightsManifest (not a TF.js model.json?)".into(),
        )
    })
}

/// The layout of every weight of every group, after checking the manifest against `wanted`:
/// each wanted tensor listed once, in its shape.
fn plan(groups: &[Group], label: &str, wanted: &Wanted) -> Result<Vec<Vec<Layout>>> {
    let shapes: HashMap<&str, &[usize]> = wanted
        .tensors
        .iter()
        .map(|(name, shape)| (name.as_str(), shape.as_slice()))
        .collect();
    let mut seen: HashSet<&str> = HashSet::new();
    let mut layouts: Vec<Vec<Layout>> = Vec::with_capacity(groups.len());
    for group in groups {
        let mut group_layouts = Vec::with_capacity(group.weights.len());
        for entry in &group.weights {
            let want = shapes.get(entry.name.as_str()).copied();
            if want.is_some() && !seen.insert(entry.name.as_str()) {
                return Err(corrupt(
                    label,
                    format!("tensor '{}' is listed twice in weightsManifest", entry.name),
                ));
            }
            group_layouts.push(layout(entry, want, label, wanted.network)?);
        }
        layouts.push(group_layouts);
    }
    if let Some((name, _)) = wanted
        .tensors
        .iter()
        .find(|(n, _)| !seen.contains(n.as_str()))
    {
        return Err(Error::MissingTensor {
            file: label.to_string(),
            tensor: name.clone(),
        });
    }
    Ok(layouts)
}

/// The layout of `entry`, which `network` reads in shape `want` when that is given.
fn layout(entry: &Entry, want: Option<&[usize]>, label: &str, network: &str) -> Result<Layout> {
    if let Some(want) = want.filter(|&want| entry.shape != want) {
        return Err(Error::tensor_shape(
            label,
            &entry.name,
            entry.shape.clone(),
            want,
        ));
    }
    let count = entry
        .shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| {
            corrupt(
                label,
                format!(
                    "tensor '{}' has shape {:?}, too many values to address",
                    one_line(&entry.name),
                    entry.shape
                ),
            )
        })?;
    let reader = want.map(|_| network);
    let encoding = encoding(entry, reader)
        .map_err(|p| corrupt(label, format!("tensor '{}' {p}", one_line(&entry.name))))?;
    Ok(Layout {
        name: entry.name.clone(),
        shape: entry.shape.clone(),
        count,
        encoding,
        needed: reader.is_some(),
    })
}

/// The wanted tensors of every group, its shards read through `read_shard` (and added to
/// `hash`) and checked against `layouts`.
fn read_tensors(
    groups: &[Group],
    layouts: &[Vec<Layout>],
    label: &str,
    read_shard: &mut ShardReader,
    hash: &mut sha2::Sha256,
) -> Result<TensorMap> {
    let mut tensors = TensorMap::new();
    for (g, (group, group_layouts)) in groups.iter().zip(layouts).enumerate() {
        let shards = read_shards(read_shard, label, g, &group.paths, hash)?;
        let offsets = locate(label, g, group_layouts, &shards)?;
        for (layout, &offset) in group_layouts.iter().zip(&offsets) {
            if !layout.needed {
                continue;
            }
            let values = decode(layout, &shards.bytes, offset).ok_or_else(|| {
                // `locate` checked every span against the bytes; reaching this means the
                // two disagree, which is still reported rather than trusted.
                corrupt(
                    label,
                    format!(
                        "tensor '{}' does not fit in the shards of weights group {}",
                        layout.name,
                        g + 1
                    ),
                )
            })?;
            tensors.insert(layout.name.clone(), (layout.shape.clone(), values));
        }
    }
    Ok(tensors)
}

/// How `entry` is stored, or why it cannot be read (as a predicate on the tensor). A weight
/// a network reads (`reader`, named in errors) must stand for float32 values; one no network
/// reads needs only a known size.
fn encoding(entry: &Entry, reader: Option<&str>) -> std::result::Result<Encoding, String> {
    let Some(q) = &entry.quantization else {
        return match entry.dtype.as_str() {
            "float32" => Ok(Encoding::F32),
            "float16" => Ok(Encoding::F16),
            other => unread(other, reader),
        };
    };
    let logical = q.original_dtype.as_deref().unwrap_or(&entry.dtype);
    if let Some(network) = reader.filter(|_| logical != "float32") {
        return Err(format!(
            "stands for {} values; {network} reads float32 weights",
            quoted(logical)
        ));
    }
    let bytes = match q.dtype.as_str() {
        "uint8" => 1,
        "uint16" => 2,
        "float16" if logical == "float32" => return Ok(Encoding::F16),
        "float16" => {
            return Err(format!(
                "has float16 quantization of {} values; only float32 can be stored as float16",
                quoted(logical)
            ));
        }
        other => return Err(format!("has unknown quantization dtype {}", quoted(other))),
    };
    if reader.is_none() {
        return Ok(Encoding::Other { bytes });
    }
    let (Some(min), Some(scale)) = (q.min, q.scale) else {
        return Err(format!(
            "has {} quantization without both min and scale",
            q.dtype
        ));
    };
    let (min, scale) = (min as f32, scale as f32);
    if !min.is_finite() || !scale.is_finite() {
        return Err(format!(
            "has {} quantization with min {min} and scale {scale}; both must be finite",
            q.dtype
        ));
    }
    Ok(Encoding::Affine { bytes, min, scale })
}

/// The encoding of an unquantized weight of a type other than float32/float16: skippable
/// when no network reads it (`reader`) and its size is known.
fn unread(dtype: &str, reader: Option<&str>) -> std::result::Result<Encoding, String> {
    if let Some(network) = reader {
        return Err(format!(
            "has dtype {}; {network} reads float32 weights (stored as float32, float16, or \
             uint8/uint16 quantized)",
            quoted(dtype)
        ));
    }
    let bytes = match dtype {
        "complex64" => 8,
        "int32" => 4,
        "uint16" => 2,
        "uint8" | "bool" => 1,
        "string" => return Ok(Encoding::Strings),
        other => {
            return Err(format!(
                "has unknown dtype {}, so the weights after it cannot be located",
                quoted(other)
            ));
        }
    };
    Ok(Encoding::Other { bytes })
}

/// Reads group `g`'s shards in order, adding their bytes to `hash`.
fn read_shards(
    read_shard: &mut ShardReader,
    label: &str,
    g: usize,
    paths: &[String],
    hash: &mut sha2::Sha256,
) -> Result<Shards> {
    let mut files = Vec::with_capacity(paths.len());
    let mut bytes = Vec::new();
    for (i, name) in paths.iter().enumerate() {
        let where_ = format!(
            "shard {} of {} of weights group {}",
            i + 1,
            paths.len(),
            g + 1
        );
        // Shard names are relative to model.json, as URLs are in a browser; an absolute one
        // would silently read some other file.
        if name.is_empty() || Path::new(name).is_absolute() {
            return Err(corrupt(
                label,
                format!(
                    "{where_} is named {}; shard names must be relative to model.json",
                    quoted(name)
                ),
            ));
        }
        let (file, data) = read_shard(name).map_err(|e| {
            corrupt(
                label,
                format!("{where_}, '{}', cannot be read: {e}", one_line(name)),
            )
        })?;
        hash.update(&data);
        bytes.extend_from_slice(&data);
        files.push((file, data.len()));
    }
    Ok(Shards { files, bytes })
}

/// The byte offset of each weight of group `g` in its shards, after checking that the
/// shards hold exactly what the weights take.
fn locate(label: &str, g: usize, layouts: &[Layout], shards: &Shards) -> Result<Vec<usize>> {
    let have = shards.bytes.len();
    let mut offsets = Vec::with_capacity(layouts.len());
    let mut end = 0usize;
    for layout in layouts {
        offsets.push(end);
        let span = match layout.encoding {
            Encoding::F32 => layout.count.checked_mul(4),
            Encoding::F16 => layout.count.checked_mul(2),
            Encoding::Affine { bytes, .. } | Encoding::Other { bytes } => {
                layout.count.checked_mul(bytes)
            }
            Encoding::Strings => match string_span(&shards.bytes, end, layout.count) {
                Some(span) => Some(span),
                // The lengths are in the data, which ends inside the strings: the group needs
                // more than the shards hold, by an amount the data can no longer say.
                None => return Err(size_mismatch(label, g, shards, Err(&layout.name))),
            },
        };
        end = span.and_then(|s| end.checked_add(s)).ok_or_else(|| {
            corrupt(
                label,
                format!(
                    "weights group {} is larger than memory can address (at tensor '{}')",
                    g + 1,
                    one_line(&layout.name)
                ),
            )
        })?;
    }
    if end != have {
        return Err(size_mismatch(label, g, shards, Ok(end)));
    }
    Ok(offsets)
}

/// Bytes taken by `count` TF.js strings at `offset`, or `None` when the data ends first.
fn string_span(data: &[u8], offset: usize, count: usize) -> Option<usize> {
    let mut at = offset;
    // Each string takes at least its 4-byte length, so a huge claimed count runs out of
    // data long before it runs out of iterations that matter.
    for _ in 0..count {
        let len = data.get(at..at.checked_add(4)?)?;
        let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
        at = at.checked_add(4)?.checked_add(len)?;
        if at > data.len() {
            return None;
        }
    }
    Some(at - offset)
}

/// The error for a group whose shards do not hold what its weights take: `need` bytes, or
/// `Err(tensor)` when the data ends inside that string tensor, whose size only the data
/// gives. The converter writes every shard but the last at its full shard size, so a
/// non-last shard smaller than another is the one cut short; otherwise the last is blamed.
fn size_mismatch(
    label: &str,
    g: usize,
    shards: &Shards,
    need: std::result::Result<usize, &str>,
) -> Error {
    let have = shards.bytes.len();
    let Some((i, file, found, expected)) = cut_short(shards, need) else {
        return corrupt(
            label,
            format!(
                "weights group {} lists no shards but its weights take {}",
                g + 1,
                need.map_or("some bytes".to_string(), |n| format!("{n} bytes"))
            ),
        );
    };
    let n = shards.files.len();
    let total = match need {
        Ok(need) => format!("{need} bytes"),
        Err(tensor) => format!(
            "more than {have} bytes (the data ends inside tensor '{}')",
            one_line(tensor)
        ),
    };
    Error::WeightsCorrupt {
        file: one_line(&file.display().to_string()),
        format: FORMAT,
        problem: format!(
            "shard {} of {n} of weights group {} holds {found} bytes, expected {expected} \
             (the group's weights in {label} take {total}; its shards hold {have})",
            i + 1,
            g + 1,
        ),
    }
}

/// The shard [`size_mismatch`] blames, `None` when there are none: its index, file, size
/// and what it should have held.
fn cut_short<'s>(
    shards: &'s Shards,
    need: std::result::Result<usize, &str>,
) -> Option<(usize, &'s PathBuf, usize, String)> {
    let ((last_file, last_len), earlier) = shards.files.split_last()?;
    let have = shards.bytes.len();
    let short = need.map_or(true, |need| need > have);
    let full = earlier.iter().map(|(_, len)| *len).max().unwrap_or(0);
    let cut = earlier
        .iter()
        .enumerate()
        .find(|(_, (_, len))| *len < full)
        .filter(|_| short);
    if let Some((i, (file, len))) = cut {
        return Some((i, file, *len, format!("{full} bytes like the others")));
    }
    let before = have - last_len;
    let expected = match need {
        Ok(need) if need >= before => format!("{} bytes", need - before),
        Ok(_) => "no bytes: the weights end in an earlier shard".to_string(),
        Err(_) => format!("more than {last_len} bytes"),
    };
    Some((earlier.len(), last_file, *last_len, expected))
}

/// The f32 values of `layout` at `offset`, or `None` when its bytes are not all there.
fn decode(layout: &Layout, data: &[u8], offset: usize) -> Option<Vec<f32>> {
    let width = match layout.encoding {
        Encoding::F32 => 4,
        Encoding::F16 => 2,
        Encoding::Affine { bytes, .. } => bytes,
        Encoding::Other { .. } | Encoding::Strings => return None,
    };
    let len = layout.count.checked_mul(width)?;
    let bytes = data.get(offset..offset.checked_add(len)?)?;
    let values = match layout.encoding {
        Encoding::F32 => bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
        Encoding::F16 => bytes
            .chunks_exact(2)
            .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
            .collect(),
        Encoding::Affine {
            bytes: 1,
            min,
            scale,
        } => bytes.iter().map(|&q| q as f32 * scale + min).collect(),
        Encoding::Affine { min, scale, .. } => bytes
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]) as f32 * scale + min)
            .collect(),
        Encoding::Other { .. } | Encoding::Strings => return None,
    };
    Some(values)
}

/// `s` in quotes with control characters escaped, for strings read from the manifest.
fn quoted(s: &str) -> String {
    format!("\"{}\"", one_line(s))
}

/// `s` with control characters escaped, so that a name read from a file cannot break an
/// error message over several lines.
fn one_line(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

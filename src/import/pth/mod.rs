//! PyTorch checkpoints: what `torch.save(state_dict, path)` writes, read without running
//! Python or any code from the file. Two containers: the zip archive of PyTorch 1.6 and later
//! (`NAME/data.pkl` and one stored entry per storage, `NAME/data/KEY`), read with the `zip`
//! crate, and the legacy stream earlier versions wrote (and `_use_new_zipfile_serialization=
//! False` still writes; MonoDepth2's releases were made by PyTorch 0.4.1): five pickles (a
//! magic number, the protocol version 1001, the writer's byte order, the object, its storage
//! keys) and then each storage as a little-endian element count and its bytes. The pickle is
//! read by [`pickle`]; every storage is checked against the sizes and strides of the tensors
//! that view it before a value is copied.

pub mod pickle;

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};
use pickle::{Dtype, Py, Storage, TensorView};

/// At most this many elements in one tensor (4 GiB of f32).
const MAX_ELEMENTS: usize = 1 << 30;

/// One entry of a state dict.
#[derive(Clone, Debug, PartialEq)]
pub enum Entry {
    /// A floating-point tensor (f32, f16, bf16 or f64), as f32: its shape and values.
    Tensor(Vec<usize>, Vec<f32>),
    /// An integer or bool tensor (`num_batches_tracked`): its shape and values.
    IntTensor(Vec<usize>, Vec<i64>),
    /// A plain int (MonoDepth2's `height` and `width`).
    Int(i64),
    /// A bool (MonoDepth2's `use_stereo`).
    Bool(bool),
    /// A float.
    Float(f64),
    /// A str.
    Str(String),
    /// Anything else (a list, `None`): kept by name only.
    Other,
}

/// A verified state dict: its entries by name, nested dicts flattened with `.`.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The file, for error lines.
    pub file: String,
    /// Its entries, in the file's order.
    pub entries: Vec<(String, Entry)>,
}

impl Checkpoint {
    /// Reads and verifies the checkpoint at `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = crate::weights::read_file(path)?;
        Self::parse(&bytes, &path.display().to_string())
    }

    /// Verifies and reads a checkpoint's bytes (`file` names it in errors).
    pub fn parse(bytes: &[u8], file: &str) -> Result<Self> {
        let corrupt = |problem: String| Error::WeightsCorrupt {
            file: file.to_string(),
            format: "PyTorch checkpoint",
            problem,
        };
        let (obj, storages) = if bytes.starts_with(b"PK\x03\x04") {
            read_zip(bytes).map_err(corrupt)?
        } else if bytes.get(257..262) == Some(b"ustar") {
            return Err(corrupt(
                "a tar archive, the format of PyTorch before 0.4: load it and save it again \
                 with a newer PyTorch"
                    .into(),
            ));
        } else if bytes.first() == Some(&0x80) {
            read_legacy(bytes).map_err(corrupt)?
        } else {
            return Err(corrupt(
                "neither a zip archive (PyTorch 1.6+) nor a legacy torch.save stream".into(),
            ));
        };
        let Py::Dict(items) = obj else {
            return Err(corrupt(format!(
                "the pickled object is {}, not a state dict",
                kind(&obj)
            )));
        };
        let mut entries = Vec::new();
        flatten("", items, &storages, &mut entries).map_err(corrupt)?;
        // A key set twice keeps its last value, in its first place (Python's dict).
        let mut slots: Vec<Option<(String, Entry)>> = entries.into_iter().map(Some).collect();
        let (mut first, mut order) = (HashMap::new(), Vec::new());
        for i in 0..slots.len() {
            let name = slots[i]
                .as_ref()
                .map(|(n, _)| n.clone())
                .unwrap_or_default();
            match first.get(&name) {
                Some(&j) => slots[j] = slots[i].take(),
                None => {
                    first.insert(name, i);
                    order.push(i);
                }
            }
        }
        let entries = order.into_iter().filter_map(|i| slots[i].take()).collect();
        Ok(Checkpoint {
            file: file.to_string(),
            entries,
        })
    }

    /// The entry `name`.
    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.iter().find(|(n, _)| n == name).map(|(_, e)| e)
    }

    /// The float tensor `name`: its shape and values.
    pub fn tensor(&self, name: &str) -> Result<(&[usize], &[f32])> {
        match self.get(name) {
            Some(Entry::Tensor(s, v)) => Ok((s, v)),
            Some(_) => Err(Error::checkpoint(
                &self.file,
                format!("entry '{name}' is not a floating-point tensor"),
            )),
            None => Err(Error::MissingTensor {
                file: self.file.clone(),
                tensor: name.to_string(),
            }),
        }
    }
}

fn kind(v: &Py) -> &'static str {
    match v {
        Py::None => "None",
        Py::Bool(_) => "a bool",
        Py::Int(_) | Py::BigInt(_) => "an int",
        Py::Float(_) => "a float",
        Py::Str(_) => "a str",
        Py::Bytes(_) => "bytes",
        Py::Tuple(_) => "a tuple",
        Py::List(_) => "a list",
        Py::Dict(_) => "a dict",
        Py::Global(_) => "a class",
        Py::Storage(_) => "a storage",
        Py::Tensor(_) => "a tensor",
    }
}

type R<T> = std::result::Result<T, String>;

/// Storage bytes by key.
type Storages = HashMap<String, Vec<u8>>;

/// Every storage the object refers to, by key (one dtype per key).
fn storages_of(v: &Py, out: &mut HashMap<String, Storage>) -> R<()> {
    match v {
        Py::Tensor(TensorView { storage: s, .. }) | Py::Storage(s) => {
            if let Some(prev) = out.insert(s.key.clone(), s.clone())
                && (prev.dtype != s.dtype || prev.numel != s.numel)
            {
                return Err(format!("storage '{}' is declared twice differently", s.key));
            }
            Ok(())
        }
        Py::Tuple(x) | Py::List(x) => x.iter().try_for_each(|e| storages_of(e, out)),
        Py::Dict(x) => x.iter().try_for_each(|(_, e)| storages_of(e, out)),
        _ => Ok(()),
    }
}

fn storage_bytes(s: &Storage) -> R<usize> {
    s.numel
        .checked_mul(s.dtype.size())
        .filter(|&n| n <= MAX_ELEMENTS.saturating_mul(8))
        .ok_or_else(|| format!("storage '{}' of {} elements is too large", s.key, s.numel))
}

fn read_zip(bytes: &[u8]) -> R<(Py, Storages)> {
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| e.to_string())?;
    let pkl: Vec<String> = z
        .file_names()
        .filter_map(|n| n.ok().map(String::from))
        .filter(|n| n.ends_with("data.pkl") && n.matches('/').count() <= 1)
        .collect();
    let [pkl] = pkl.as_slice() else {
        return Err(format!(
            "the archive holds {} data.pkl entries; a torch.save archive holds one",
            pkl.len()
        ));
    };
    let prefix = &pkl[..pkl.len() - "data.pkl".len()];
    if let Ok(mut e) = z.by_name(&format!("{prefix}byteorder")) {
        let mut order = String::new();
        e.by_ref()
            .take(16)
            .read_to_string(&mut order)
            .map_err(|e| e.to_string())?;
        if order != "little" {
            return Err(format!(
                "byte order '{order}'; wgdepth reads little-endian files"
            ));
        }
    }
    let data = read_entry(&mut z, pkl, 1 << 28)?;
    let (obj, _) = pickle::load(&data).map_err(|m| format!("{pkl}: {m}"))?;
    let mut refs = HashMap::new();
    storages_of(&obj, &mut refs)?;
    let mut out = Storages::new();
    for (key, s) in refs {
        let name = format!("{prefix}data/{key}");
        let want = storage_bytes(&s)?;
        let b = read_entry(&mut z, &name, want)?;
        if b.len() != want {
            return Err(format!(
                "{name} holds {} bytes; its storage of {} {:?} elements needs {want}",
                b.len(),
                s.numel,
                s.dtype
            ));
        }
        out.insert(key, b);
    }
    Ok((obj, out))
}

/// Entry `name`, at most `limit` bytes of it (one more, to tell a longer entry).
fn read_entry(
    z: &mut zip::ZipArchive<std::io::Cursor<&[u8]>>,
    name: &str,
    limit: usize,
) -> R<Vec<u8>> {
    let e = z
        .by_name(name)
        .map_err(|_| format!("the archive has no entry '{name}'"))?;
    let mut b = Vec::new();
    e.take(limit as u64 + 1)
        .read_to_end(&mut b)
        .map_err(|err| format!("{name}: {err}"))?;
    if b.len() > limit {
        return Err(format!("{name} is larger than {limit} bytes"));
    }
    Ok(b)
}

fn read_legacy(bytes: &[u8]) -> R<(Py, Storages)> {
    let mut pos = 0;
    let mut next = |what: &str| -> R<Py> {
        let (v, n) = pickle::load(&bytes[pos..]).map_err(|m| format!("{what}: {m}"))?;
        pos += n;
        Ok(v)
    };
    if next("the magic number")? != Py::BigInt(pickle::LEGACY_MAGIC) {
        return Err("the first pickle is not torch.save's magic number".into());
    }
    if next("the protocol version")? != Py::Int(1001) {
        return Err("protocol version is not 1001".into());
    }
    let Py::Dict(info) = next("the system information")? else {
        return Err("the system information is not a dict".into());
    };
    let little = info
        .iter()
        .any(|(k, v)| *k == Py::Str("little_endian".into()) && *v == Py::Bool(true));
    if !little {
        return Err("written big-endian; wgdepth reads little-endian files".into());
    }
    let obj = next("the object")?;
    let Py::List(keys) = next("the storage keys")? else {
        return Err("the storage keys are not a list".into());
    };
    let mut refs = HashMap::new();
    storages_of(&obj, &mut refs)?;
    let mut out = Storages::new();
    for key in keys {
        let Py::Str(key) = key else {
            return Err(format!("storage key {key:?} is not a str"));
        };
        let s = refs
            .get(&key)
            .ok_or_else(|| format!("storage '{key}' is stored but no tensor names it"))?;
        let count = bytes
            .get(pos..pos + 8)
            .ok_or_else(|| format!("the file ends before storage '{key}'"))?;
        let count = u64::from_le_bytes(count.try_into().expect("8 bytes"));
        if count != s.numel as u64 {
            return Err(format!(
                "storage '{key}' holds {count} elements; its persistent id says {}",
                s.numel
            ));
        }
        let start = pos + 8;
        let end = start
            .checked_add(storage_bytes(s)?)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| format!("the file ends inside storage '{key}'"))?;
        out.insert(key, bytes[start..end].to_vec());
        pos = end;
    }
    if let Some(k) = refs.keys().find(|k| !out.contains_key(*k)) {
        return Err(format!("storage '{k}' is named but not stored"));
    }
    Ok((obj, out))
}

fn flatten(
    prefix: &str,
    items: Vec<(Py, Py)>,
    storages: &Storages,
    out: &mut Vec<(String, Entry)>,
) -> R<()> {
    for (k, v) in items {
        let Py::Str(k) = k else {
            return Err(format!("a key {k:?} that is not a str"));
        };
        let name = format!("{prefix}{k}");
        let e = match v {
            Py::Dict(inner) => {
                flatten(&format!("{name}."), inner, storages, out)?;
                continue;
            }
            Py::Tensor(t) => tensor(&t, storages).map_err(|m| format!("tensor '{name}': {m}"))?,
            Py::Int(i) => Entry::Int(i),
            Py::Bool(b) => Entry::Bool(b),
            Py::Float(f) => Entry::Float(f),
            Py::Str(s) => Entry::Str(s),
            _ => Entry::Other,
        };
        out.push((name, e));
    }
    Ok(())
}

/// The storage index of each of `t`'s `count` elements, in row-major order.
fn strided_indices(t: &TensorView, count: usize) -> Vec<usize> {
    let mut index = Vec::with_capacity(count);
    let mut at = vec![0usize; t.size.len()];
    for _ in 0..count {
        index.push(
            t.offset
                + at.iter()
                    .zip(&t.stride)
                    .map(|(&i, &st)| i * st)
                    .sum::<usize>(),
        );
        for d in (0..at.len()).rev() {
            at[d] += 1;
            if at[d] < t.size[d] {
                break;
            }
            at[d] = 0;
        }
    }
    index
}

/// The elements `t` views, in row-major order, after checking they lie in its storage.
fn tensor(t: &TensorView, storages: &Storages) -> R<Entry> {
    let s = &t.storage;
    let count = t
        .size
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&n| n <= MAX_ELEMENTS)
        .ok_or_else(|| format!("size {:?} is too large", t.size))?;
    if count > 0 {
        let last = t
            .size
            .iter()
            .zip(&t.stride)
            .try_fold(t.offset, |a, (&d, &st)| {
                (d - 1).checked_mul(st).and_then(|x| x.checked_add(a))
            });
        if last.is_none_or(|l| l >= s.numel) {
            return Err(format!(
                "size {:?}, stride {:?} at offset {} reach past its storage of {} elements",
                t.size, t.stride, t.offset, s.numel
            ));
        }
    }
    let bytes = storages
        .get(&s.key)
        .ok_or_else(|| format!("storage '{}' is missing", s.key))?;
    let index = strided_indices(t, count);
    let n = s.dtype.size();
    let el = |i: usize| &bytes[i * n..(i + 1) * n];
    let shape = t.size.clone();
    // Each element's bytes, widened to f32.
    let floats = |f: fn(&[u8]) -> f32| {
        Entry::Tensor(t.size.clone(), index.iter().map(|&i| f(el(i))).collect())
    };
    Ok(match s.dtype {
        Dtype::F32 => floats(|b| f32::from_le_bytes(b.try_into().expect("4"))),
        Dtype::F16 => floats(|b| half::f16::from_le_bytes(b.try_into().expect("2")).to_f32()),
        Dtype::BF16 => floats(|b| half::bf16::from_le_bytes(b.try_into().expect("2")).to_f32()),
        Dtype::F64 => floats(|b| f64::from_le_bytes(b.try_into().expect("8")) as f32),
        int => Entry::IntTensor(
            shape,
            index
                .iter()
                .map(|&i| {
                    let b = el(i);
                    match int {
                        Dtype::I64 => i64::from_le_bytes(b.try_into().expect("8")),
                        Dtype::I32 => i64::from(i32::from_le_bytes(b.try_into().expect("4"))),
                        Dtype::I16 => i64::from(i16::from_le_bytes(b.try_into().expect("2"))),
                        Dtype::I8 => i64::from(b[0] as i8),
                        _ => i64::from(b[0]),
                    }
                })
                .collect(),
        ),
    })
}

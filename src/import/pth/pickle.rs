//! The pickle of a PyTorch state dict, read as data: a stack machine over the opcodes
//! `torch.save` writes (protocols 2 to 5) that builds values and never calls anything. The
//! only globals it accepts are the few a state dict names ([`ALLOWED`]); each REDUCE of one
//! is interpreted here (an `OrderedDict()`, a tensor rebuilt from its storage), and anything
//! else in a file is an error naming it and its byte offset. No well-kept crate reads these:
//! serde-pickle 1.2 has no persistent ids (torch's storages) and keeps no global's name, and
//! candle's reader comes with its whole tensor library (docs/design.md, "PyTorch checkpoints").

use std::collections::HashMap;

/// A value of the pickle.
#[derive(Clone, Debug, PartialEq)]
pub enum Py {
    /// `None`.
    None,
    /// `True`/`False`.
    Bool(bool),
    /// An int (to 64 bits).
    Int(i64),
    /// A wider int, to 128 bits.
    BigInt(i128),
    /// A float.
    Float(f64),
    /// A str.
    Str(String),
    /// bytes.
    Bytes(Vec<u8>),
    /// A tuple.
    Tuple(Vec<Py>),
    /// A list.
    List(Vec<Py>),
    /// A dict (an `OrderedDict` too): its items in insertion order, a key set twice listed
    /// twice (the later one is its value).
    Dict(Vec<(Py, Py)>),
    /// One of [`ALLOWED`], not called.
    Global(&'static str),
    /// A storage the pickle refers to by persistent id: its key, element type and length.
    Storage(Storage),
    /// A tensor: a strided view of a storage.
    Tensor(TensorView),
}

/// A storage named by a persistent id `('storage', torch.XStorage, key, location, numel)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Storage {
    /// Its key (the zip entry `data/KEY`, or the legacy stream's key).
    pub key: String,
    /// The element type.
    pub dtype: Dtype,
    /// Elements.
    pub numel: usize,
}

/// A tensor as `_rebuild_tensor_v2(storage, offset, size, stride, ...)` describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorView {
    /// The storage.
    pub storage: Storage,
    /// First element, in elements.
    pub offset: usize,
    /// Dimensions.
    pub size: Vec<usize>,
    /// Strides, in elements.
    pub stride: Vec<usize>,
}

/// The storage element types a state dict holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// float32.
    F32,
    /// float16.
    F16,
    /// bfloat16.
    BF16,
    /// float64.
    F64,
    /// int64.
    I64,
    /// int32.
    I32,
    /// int16.
    I16,
    /// int8.
    I8,
    /// uint8.
    U8,
    /// bool.
    Bool,
}

impl Dtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::F64 | Dtype::I64 => 8,
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::F16 | Dtype::BF16 | Dtype::I16 => 2,
            Dtype::I8 | Dtype::U8 | Dtype::Bool => 1,
        }
    }
}

/// The globals a state dict's pickle names, and the storage type each `torch.XStorage` is.
pub const ALLOWED: &[&str] = &[
    "collections.OrderedDict",
    "torch._utils._rebuild_tensor",
    "torch._utils._rebuild_tensor_v2",
    "torch._utils._rebuild_parameter",
    "torch.FloatStorage",
    "torch.HalfStorage",
    "torch.BFloat16Storage",
    "torch.DoubleStorage",
    "torch.LongStorage",
    "torch.IntStorage",
    "torch.ShortStorage",
    "torch.CharStorage",
    "torch.ByteStorage",
    "torch.BoolStorage",
];

fn storage_dtype(global: &str) -> Option<Dtype> {
    Some(match global {
        "torch.FloatStorage" => Dtype::F32,
        "torch.HalfStorage" => Dtype::F16,
        "torch.BFloat16Storage" => Dtype::BF16,
        "torch.DoubleStorage" => Dtype::F64,
        "torch.LongStorage" => Dtype::I64,
        "torch.IntStorage" => Dtype::I32,
        "torch.ShortStorage" => Dtype::I16,
        "torch.CharStorage" => Dtype::I8,
        "torch.ByteStorage" => Dtype::U8,
        "torch.BoolStorage" => Dtype::Bool,
        _ => return None,
    })
}

/// At most this many values are copied out of the memo in one pickle (each element of a
/// copied container counts), so a pickle of memo references to memo references cannot grow
/// without bound.
const COPY_BUDGET: usize = 1 << 22;

enum Item {
    Mark,
    Value(Py),
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    stack: Vec<Item>,
    memo: HashMap<u32, Py>,
    copied: usize,
}

type R<T> = std::result::Result<T, String>;

/// Reads the pickle at the start of `data`: its value and the bytes it took.
pub fn load(data: &[u8]) -> R<(Py, usize)> {
    let mut m = Machine {
        data,
        pos: 0,
        stack: Vec::new(),
        memo: HashMap::new(),
        copied: 0,
    };
    let value = m.run()?;
    Ok((value, m.pos))
}

fn cells(v: &Py) -> usize {
    match v {
        Py::Tuple(x) | Py::List(x) => 1 + x.iter().map(cells).sum::<usize>(),
        Py::Dict(x) => 1 + x.iter().map(|(k, v)| cells(k) + cells(v)).sum::<usize>(),
        _ => 1,
    }
}

impl Machine<'_> {
    fn take(&mut self, n: usize) -> R<&[u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| format!("pickle ends inside an argument at byte {}", self.pos))?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self) -> R<u8> {
        Ok(self.take(1)?[0])
    }

    fn le<const N: usize>(&mut self) -> R<[u8; N]> {
        Ok(self.take(N)?.try_into().expect("N bytes"))
    }

    fn len(&mut self, width: usize) -> R<usize> {
        let b = self.take(width)?;
        let mut v = [0u8; 8];
        v[..width].copy_from_slice(b);
        usize::try_from(u64::from_le_bytes(v)).map_err(|e| e.to_string())
    }

    fn line(&mut self) -> R<String> {
        let rest = &self.data[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| format!("pickle ends inside a line at byte {}", self.pos))?;
        let s = String::from_utf8(rest[..n].to_vec())
            .map_err(|_| format!("a line at byte {} is not UTF-8", self.pos))?;
        self.pos += n + 1;
        Ok(s)
    }

    fn text(&mut self, n: usize) -> R<Py> {
        let at = self.pos;
        let b = self.take(n)?.to_vec();
        String::from_utf8(b)
            .map(Py::Str)
            .map_err(|_| format!("a string at byte {at} is not UTF-8"))
    }

    fn push(&mut self, v: Py) {
        self.stack.push(Item::Value(v));
    }

    fn pop(&mut self) -> R<Py> {
        match self.stack.pop() {
            Some(Item::Value(v)) => Ok(v),
            Some(Item::Mark) => Err(format!(
                "a mark where a value was expected at byte {}",
                self.pos
            )),
            None => Err(format!("stack underflow at byte {}", self.pos)),
        }
    }

    fn top(&mut self) -> R<&mut Py> {
        let pos = self.pos;
        match self.stack.last_mut() {
            Some(Item::Value(v)) => Ok(v),
            _ => Err(format!("no value on the stack at byte {pos}")),
        }
    }

    /// The values above the topmost mark, the mark removed.
    fn pop_mark(&mut self) -> R<Vec<Py>> {
        let at = self
            .stack
            .iter()
            .rposition(|i| matches!(i, Item::Mark))
            .ok_or_else(|| format!("no mark on the stack at byte {}", self.pos))?;
        let items = self.stack.split_off(at + 1);
        self.stack.pop();
        Ok(items
            .into_iter()
            .map(|i| match i {
                Item::Value(v) => v,
                Item::Mark => unreachable!("marks above the topmost mark"),
            })
            .collect())
    }

    fn memo_put(&mut self, key: u32) -> R<()> {
        let v = self.top()?.clone();
        self.memo.insert(key, v);
        Ok(())
    }

    fn memo_get(&mut self, key: u32) -> R<()> {
        let v = self
            .memo
            .get(&key)
            .ok_or_else(|| format!("memo {key} read before it was written at byte {}", self.pos))?
            .clone();
        self.copied += cells(&v);
        if self.copied > COPY_BUDGET {
            return Err("the pickle copies more than 4M values out of its memo".into());
        }
        self.push(v);
        Ok(())
    }

    fn global(&mut self, module: &str, name: &str) -> R<()> {
        let full = format!("{module}.{name}");
        match ALLOWED.iter().find(|g| **g == full) {
            Some(g) => {
                self.push(Py::Global(g));
                Ok(())
            }
            None => Err(format!(
                "global '{full}' at byte {}: a state dict holds tensors and plain values, and \
                 wgdepth runs no code from a pickle",
                self.pos
            )),
        }
    }

    fn add_items(&mut self, items: Vec<Py>) -> R<()> {
        let pos = self.pos;
        if !items.len().is_multiple_of(2) {
            return Err(format!("SETITEMS of an odd count at byte {pos}"));
        }
        match self.top()? {
            Py::Dict(d) => {
                // In order, repeats kept: the reader of the dict lets the last one win (a
                // search here would make a dict of n items cost n^2).
                let mut it = items.into_iter();
                while let (Some(k), Some(v)) = (it.next(), it.next()) {
                    d.push((k, v));
                }
                Ok(())
            }
            _ => Err(format!(
                "SETITEM on a value that is not a dict at byte {pos}"
            )),
        }
    }

    fn run(&mut self) -> R<Py> {
        loop {
            let at = self.pos;
            let op = self.u8()?;
            if op == b'.' {
                return self.pop();
            }
            if !(self.frame_op(op)?
                || self.container_op(op, at)?
                || self.scalar_op(op, at)?
                || self.object_op(op, at)?)
            {
                return Err(format!(
                    "opcode 0x{op:02x} at byte {at} is not one a state dict's pickle uses"
                ));
            }
        }
    }

    /// The protocol header, framing, marks, stack and memo opcodes.
    fn frame_op(&mut self, op: u8) -> R<bool> {
        match op {
            0x80 => {
                let p = self.u8()?;
                if !(2..=5).contains(&p) {
                    return Err(format!("pickle protocol {p}; torch.save writes 2 to 5"));
                }
            }
            0x95 => {
                self.take(8)?;
            }
            b'(' => self.stack.push(Item::Mark),
            b'0' => {
                self.stack.pop();
            }
            b'1' => {
                self.pop_mark()?;
            }
            b'2' => {
                let v = self.top()?.clone();
                self.push(v);
            }
            b'q' => {
                let k = self.u8()?;
                self.memo_put(u32::from(k))?;
            }
            b'r' => {
                let k = u32::from_le_bytes(self.le()?);
                self.memo_put(k)?;
            }
            0x94 => {
                let k = u32::try_from(self.memo.len()).map_err(|e| e.to_string())?;
                self.memo_put(k)?;
            }
            b'h' => {
                let k = self.u8()?;
                self.memo_get(u32::from(k))?;
            }
            b'j' => {
                let k = u32::from_le_bytes(self.le()?);
                self.memo_get(k)?;
            }
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Tuples, lists and dicts.
    fn container_op(&mut self, op: u8, at: usize) -> R<bool> {
        match op {
            b')' => self.push(Py::Tuple(Vec::new())),
            b']' => self.push(Py::List(Vec::new())),
            b'}' => self.push(Py::Dict(Vec::new())),
            b't' => {
                let v = self.pop_mark()?;
                self.push(Py::Tuple(v));
            }
            0x85..=0x87 => {
                let n = usize::from(op - 0x84);
                if self.stack.len() < n {
                    return Err(format!("stack underflow at byte {at}"));
                }
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(self.pop()?);
                }
                v.reverse();
                self.push(Py::Tuple(v));
            }
            b'l' => {
                let v = self.pop_mark()?;
                self.push(Py::List(v));
            }
            b'd' => {
                let items = self.pop_mark()?;
                self.push(Py::Dict(Vec::new()));
                self.add_items(items)?;
            }
            b'a' | b'e' => {
                let items = if op == b'a' {
                    vec![self.pop()?]
                } else {
                    self.pop_mark()?
                };
                match self.top()? {
                    Py::List(l) => l.extend(items),
                    _ => {
                        return Err(format!("APPEND to a value that is not a list at byte {at}"));
                    }
                }
            }
            b's' => {
                let v = self.pop()?;
                let k = self.pop()?;
                self.add_items(vec![k, v])?;
            }
            b'u' => {
                let items = self.pop_mark()?;
                self.add_items(items)?;
            }
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Ints, floats, strings, bytes, None and bools.
    fn scalar_op(&mut self, op: u8, at: usize) -> R<bool> {
        match op {
            b'J' => {
                let v = i32::from_le_bytes(self.le()?);
                self.push(Py::Int(i64::from(v)));
            }
            b'K' => {
                let v = self.u8()?;
                self.push(Py::Int(i64::from(v)));
            }
            b'M' => {
                let v = u16::from_le_bytes(self.le()?);
                self.push(Py::Int(i64::from(v)));
            }
            0x8a => {
                let n = usize::from(self.u8()?);
                let b = self.take(n)?.to_vec();
                let v = long(&b, at)?;
                self.push(v);
            }
            b'N' => self.push(Py::None),
            0x88 => self.push(Py::Bool(true)),
            0x89 => self.push(Py::Bool(false)),
            b'G' => {
                let v = f64::from_be_bytes(self.le()?);
                self.push(Py::Float(v));
            }
            b'X' | 0x8c | 0x8d => {
                let n = self.len(match op {
                    0x8c => 1,
                    b'X' => 4,
                    _ => 8,
                })?;
                let s = self.text(n)?;
                self.push(s);
            }
            b'U' | b'T' => {
                // Python 2's str, as PyTorch 0.4 under Python 2 wrote keys.
                let n = self.len(if op == b'U' { 1 } else { 4 })?;
                let s = self.text(n)?;
                self.push(s);
            }
            b'C' | b'B' | 0x8e => {
                let n = self.len(match op {
                    b'C' => 1,
                    b'B' => 4,
                    _ => 8,
                })?;
                let b = self.take(n)?.to_vec();
                self.push(Py::Bytes(b));
            }
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Globals (the allow-list), REDUCE, BUILD and the storages' persistent ids.
    fn object_op(&mut self, op: u8, at: usize) -> R<bool> {
        match op {
            b'c' => {
                let module = self.line()?;
                let name = self.line()?;
                self.global(&module, &name)?;
            }
            0x93 => {
                let (Py::Str(name), Py::Str(module)) = (self.pop()?, self.pop()?) else {
                    return Err(format!(
                        "STACK_GLOBAL of values that are not strings at byte {at}"
                    ));
                };
                self.global(&module, &name)?;
            }
            b'R' => {
                let args = self.pop()?;
                let f = self.pop()?;
                let v = reduce(f, args).map_err(|m| format!("{m} (REDUCE at byte {at})"))?;
                self.push(v);
            }
            b'b' => {
                // An OrderedDict's state (its `_metadata`: module versions) is not needed.
                let _state = self.pop()?;
                if !matches!(self.top()?, Py::Dict(_)) {
                    return Err(format!("BUILD of a value that is not a dict at byte {at}"));
                }
            }
            b'Q' => {
                let id = self.pop()?;
                let s = persistent(id).map_err(|m| format!("{m} (at byte {at})"))?;
                self.push(Py::Storage(s));
            }

            _ => return Ok(false),
        }
        Ok(true)
    }
}

/// A little-endian two's complement integer of `b.len()` bytes (LONG1): an int to 64 bits, a
/// [`Py::BigInt`] to 128 (the legacy format's magic number is 80 bits).
fn long(b: &[u8], at: usize) -> R<Py> {
    if b.len() > 16 {
        return Err(format!("an integer of {} bytes at byte {at}", b.len()));
    }
    let neg = b.last().is_some_and(|x| x & 0x80 != 0);
    let mut v = [if neg { 0xff } else { 0 }; 16];
    v[..b.len()].copy_from_slice(b);
    let wide = i128::from_le_bytes(v);
    Ok(i64::try_from(wide).map_or(Py::BigInt(wide), Py::Int))
}

/// The first pickle of a legacy (pre-1.6) `torch.save` stream holds this number.
pub const LEGACY_MAGIC: i128 = 0x1950a86a20f9469cfc6c;

fn as_index(v: &Py, what: &str) -> R<usize> {
    match v {
        Py::Int(i) => usize::try_from(*i).map_err(|_| format!("{what} {i} is negative")),
        other => Err(format!("{what} is {other:?}, not an int")),
    }
}

fn as_indices(v: &Py, what: &str) -> R<Vec<usize>> {
    match v {
        Py::Tuple(x) | Py::List(x) => x.iter().map(|e| as_index(e, what)).collect(),
        other => Err(format!("{what} is {other:?}, not a tuple")),
    }
}

/// The storage of the persistent id `('storage', torch.XStorage, key, location, numel[,
/// view])`.
fn persistent(id: Py) -> R<Storage> {
    let Py::Tuple(t) = id else {
        return Err("a persistent id that is not a tuple".into());
    };
    match t.as_slice() {
        [
            Py::Str(kind),
            Py::Global(ty),
            Py::Str(key),
            Py::Str(_location),
            numel,
            rest @ ..,
        ] if kind == "storage" && rest.iter().all(|v| *v == Py::None) && rest.len() <= 1 => {
            let dtype = storage_dtype(ty)
                .ok_or_else(|| format!("persistent id of type {ty}, not a storage"))?;
            Ok(Storage {
                key: key.clone(),
                dtype,
                numel: as_index(numel, "a storage's size")?,
            })
        }
        _ => Err(format!(
            "persistent id {t:?}: expected ('storage', type, key, location, size)"
        )),
    }
}

/// What calling the allowed global `f` with `args` builds, without calling anything.
fn reduce(f: Py, args: Py) -> R<Py> {
    let (Py::Global(g), Py::Tuple(a)) = (&f, &args) else {
        return Err(format!("REDUCE of {f:?} with {args:?}"));
    };
    match (*g, a.as_slice()) {
        ("collections.OrderedDict", []) => Ok(Py::Dict(Vec::new())),
        ("torch._utils._rebuild_parameter", [t @ Py::Tensor(_), ..]) => Ok(t.clone()),
        (
            "torch._utils._rebuild_tensor_v2" | "torch._utils._rebuild_tensor",
            [Py::Storage(s), offset, size, stride, ..],
        ) => {
            let v = TensorView {
                storage: s.clone(),
                offset: as_index(offset, "a tensor's offset")?,
                size: as_indices(size, "a tensor's size")?,
                stride: as_indices(stride, "a tensor's stride")?,
            };
            if v.size.len() != v.stride.len() {
                return Err(format!(
                    "a tensor of size {:?} has strides {:?}",
                    v.size, v.stride
                ));
            }
            Ok(Py::Tensor(v))
        }
        _ => Err(format!("{g} called with {a:?}")),
    }
}

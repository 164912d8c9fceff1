//! The scoped tensor getter model builders read their weights through, in the style of
//! candle's `VarBuilder::pp("conv3")`. It either reads a checkpoint (checking every name and
//! shape) or records what the builder asks for, so one builder describes a network once: its
//! graph when given a file, its tensor list (for synthetic weights, and checks against the
//! authors' manifests) when recording.

use std::borrow::Cow;
use std::cell::RefCell;
use std::fmt;

use super::WeightFile;
use crate::error::Result;

/// One axis of a tensor shape a builder asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// Exactly this size.
    Is(usize),
    /// Any size (read off the file, e.g. a pruned channel count); when recording, the size
    /// of the reference network.
    Any(usize),
}

impl Dim {
    /// True when a stored size fits.
    pub fn accepts(self, size: usize) -> bool {
        match self {
            Dim::Is(n) => n == size,
            Dim::Any(_) => true,
        }
    }

    fn recorded(self) -> usize {
        match self {
            Dim::Is(n) | Dim::Any(n) => n,
        }
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Is(n) => write!(f, "{n}"),
            Dim::Any(_) => f.write_str("_"),
        }
    }
}

/// Where a builder's tensors come from.
pub enum VarStore<'a> {
    /// A checkpoint.
    File(&'a WeightFile),
    /// Nowhere: every request is recorded and answered with zeros of the asked shape.
    Recorder(RefCell<Vec<(String, Vec<usize>)>>),
}

impl<'a> VarStore<'a> {
    /// A store reading `file`.
    pub fn file(file: &'a WeightFile) -> Self {
        VarStore::File(file)
    }

    /// A store recording what is asked of it.
    pub fn recorder() -> Self {
        VarStore::Recorder(RefCell::new(Vec::new()))
    }

    /// The getter at the root scope; `sep` joins scopes (`/` for TensorFlow names, `.` for
    /// PyTorch's).
    pub fn root(&self, sep: char) -> Vars<'_> {
        Vars {
            store: self,
            prefix: String::new(),
            sep,
        }
    }

    /// Every (name, shape) asked for, in the order asked (empty when reading a file).
    pub fn recorded(self) -> Vec<(String, Vec<usize>)> {
        match self {
            VarStore::File(_) => Vec::new(),
            VarStore::Recorder(r) => r.into_inner(),
        }
    }
}

/// A tensor getter scoped to a name prefix.
#[derive(Clone)]
pub struct Vars<'a> {
    store: &'a VarStore<'a>,
    prefix: String,
    sep: char,
}

impl<'a> Vars<'a> {
    /// The getter one scope down: `pp("conv1")` under `encoder` reads `encoder/conv1/...`.
    pub fn pp(&self, scope: impl fmt::Display) -> Vars<'a> {
        Vars {
            store: self.store,
            prefix: self.path(&scope.to_string()),
            sep: self.sep,
        }
    }

    /// The scope itself (the layer name of what is built from it).
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The full name of `name` in this scope.
    pub fn path(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}{}{name}", self.prefix, self.sep)
        }
    }

    /// The file name used in errors.
    pub fn label(&self) -> &str {
        match self.store {
            VarStore::File(f) => f.label(),
            VarStore::Recorder(_) => "(tensor list)",
        }
    }

    /// True when a tensor of that name exists (always, when recording).
    pub fn contains(&self, name: &str) -> bool {
        match self.store {
            VarStore::File(f) => f.contains(&self.path(name)),
            VarStore::Recorder(_) => true,
        }
    }

    /// The tensor `name` in this scope, checked against `dims`, with its actual shape.
    pub fn get(&self, name: &str, dims: &[Dim]) -> Result<(Vec<usize>, Cow<'a, [f32]>)> {
        let full = self.path(name);
        match self.store {
            VarStore::File(f) => {
                let (shape, data) = f.get(&full, dims)?;
                Ok((shape, Cow::Borrowed(data)))
            }
            VarStore::Recorder(r) => {
                let shape: Vec<usize> = dims.iter().map(|d| d.recorded()).collect();
                let n = shape.iter().product();
                // A tensor several nodes share (one upsampler for every level) is one
                // entry of the list.
                let mut recorded = r.borrow_mut();
                if !recorded.iter().any(|(n, _)| *n == full) {
                    recorded.push((full, shape.clone()));
                }
                Ok((shape, Cow::Owned(vec![0.0; n])))
            }
        }
    }
}

//! The one error type of the crate. Each variant says what kind of thing went wrong and
//! carries the file, tensor, layer or argument at fault, so a caller can act on it and the
//! CLI can print it as one complete line.

use std::path::PathBuf;

/// What went wrong, with the thing at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A command-line argument or option value is invalid.
    #[error("{message}")]
    Argument {
        /// The flag (e.g. `--size`).
        arg: &'static str,
        /// The whole sentence, naming the value and what was expected.
        message: String,
    },
    /// An input image or array is missing, unreadable, or has the wrong shape or type.
    #[error("input '{}' {problem}", file.display())]
    Input {
        /// The input file.
        file: PathBuf,
        /// What is wrong with it, as a predicate ("does not exist").
        problem: String,
    },
    /// A tensor handed to a network does not have its input shape.
    #[error(
        "input is {}x{}x{} but the network expects {}x{}x{}",
        found[0], found[1], found[2], expected[0], expected[1], expected[2]
    )]
    InputShape {
        /// `[h, w, c]` given.
        found: [usize; 3],
        /// `[h, w, c]` expected.
        expected: [usize; 3],
    },
    /// A weights file cannot be read at all.
    #[error("cannot read weights file '{file}': {reason}")]
    WeightsUnreadable {
        /// The file.
        file: String,
        /// The operating system's reason.
        reason: String,
    },
    /// A weights file is not a well-formed file of its format.
    #[error("weights file '{file}' is not a valid {format} file: {problem}")]
    WeightsCorrupt {
        /// The file.
        file: String,
        /// "safetensors".
        format: &'static str,
        /// What is broken.
        problem: String,
    },
    /// The network needs a tensor the file does not hold.
    #[error("weights file '{file}': missing tensor '{tensor}'")]
    MissingTensor {
        /// The file.
        file: String,
        /// The tensor name.
        tensor: String,
    },
    /// A tensor's shape does not fit the network.
    #[error("weights file '{file}': tensor '{tensor}' has shape {found:?}, expected [{expected}]")]
    TensorShape {
        /// The file.
        file: String,
        /// The tensor name.
        tensor: String,
        /// Its shape.
        found: Vec<usize>,
        /// The shape wanted, `_` where any size goes.
        expected: String,
    },
    /// A tensor is stored in a type the engine does not read.
    #[error(
        "weights file '{file}': tensor '{tensor}' has dtype {dtype}; expected F32, F16 or BF16"
    )]
    TensorDtype {
        /// The file.
        file: String,
        /// The tensor name.
        tensor: String,
        /// Its stored type.
        dtype: String,
    },
    /// A checkpoint is well formed but does not describe a network the engine can build
    /// (metadata, inconsistent channel counts, invalid statistics).
    #[error("weights file '{file}': {problem}")]
    Checkpoint {
        /// The file.
        file: String,
        /// What does not fit.
        problem: String,
    },
    /// `--model` asked for one network and the file holds another.
    #[error(
        "{source} (the file looks like {found} by its {how}; drop --model or pass --model {found})"
    )]
    WrongModel {
        /// The first mismatch the requested network's builder met.
        source: Box<Error>,
        /// The network the file does hold.
        found: &'static str,
        /// How that was decided ("metadata", "tensor names").
        how: &'static str,
    },
    /// A graph cannot be built as asked: shapes of connected nodes disagree, or an op's
    /// parameters are out of range. A bug in a model builder, not in a user's file.
    #[error("{layer}: {problem}")]
    Graph {
        /// The layer being added.
        layer: String,
        /// What is inconsistent.
        problem: String,
    },
    /// Tensors to be written do not form a valid checkpoint (data that does not fit its
    /// shape): a bug in the caller.
    #[error("cannot serialise tensor '{tensor}': {problem}")]
    Serialize {
        /// The tensor, or `*` for the whole file.
        tensor: String,
        /// What the serialiser said.
        problem: String,
    },
    /// No usable GPU adapter, or the GPU reported an error.
    #[error("{0}")]
    Gpu(String),
    /// Writing an output file failed.
    #[error("cannot write '{}': {reason}", file.display())]
    Output {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
}

impl Error {
    /// An [`Error::Argument`] for `arg`.
    pub fn argument(arg: &'static str, message: impl Into<String>) -> Self {
        Error::Argument {
            arg,
            message: message.into(),
        }
    }

    /// `--output` named `name`, which the graph does not have; `names` are its outputs.
    pub fn no_such_output<S: AsRef<str>>(name: &str, names: &[S]) -> Self {
        let names: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
        Error::argument(
            "--output",
            format!(
                "the graph has no output '{name}'; its outputs are {}",
                names.join(", ")
            ),
        )
    }

    /// An [`Error::Input`] for `file`.
    pub fn input(file: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        Error::Input {
            file: file.into(),
            problem: problem.into(),
        }
    }

    /// An [`Error::Graph`] for `layer`.
    pub fn graph(layer: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::Graph {
            layer: layer.into(),
            problem: problem.into(),
        }
    }

    /// An [`Error::TensorShape`]: `tensor` of `file` is `found` where `want` was expected.
    pub fn tensor_shape(
        file: impl Into<String>,
        tensor: impl Into<String>,
        found: Vec<usize>,
        want: &[usize],
    ) -> Self {
        Error::TensorShape {
            file: file.into(),
            tensor: tensor.into(),
            found,
            expected: want
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// An [`Error::Checkpoint`] for `file`.
    pub fn checkpoint(file: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::Checkpoint {
            file: file.into(),
            problem: problem.into(),
        }
    }

    /// An [`Error::Output`] for `file`.
    pub fn output(file: impl Into<PathBuf>, reason: impl std::fmt::Display) -> Self {
        Error::Output {
            file: file.into(),
            reason: reason.to_string(),
        }
    }

    /// True for the errors a network's builder reports when a file does not hold it, so that
    /// a contradicting `--model` can be explained.
    pub fn is_checkpoint_mismatch(&self) -> bool {
        matches!(
            self,
            Error::MissingTensor { .. }
                | Error::TensorShape { .. }
                | Error::TensorDtype { .. }
                | Error::Checkpoint { .. }
        )
    }

    /// The process exit code the CLI uses: 2 for usage mistakes, as clap does, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Argument { .. } => 2,
            _ => 1,
        }
    }
}

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;

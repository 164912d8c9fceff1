//! The one error type of the crate. Every variant carries a complete, user-facing sentence
//! that names the file, tensor or argument at fault, so the CLI can print it as one line.

use std::fmt;

/// What went wrong, grouped by who can fix it.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A command-line argument or option value is invalid.
    Usage(String),
    /// An input image or array cannot be read or has the wrong shape or type.
    Input(String),
    /// A weights file is unreadable, corrupt, or does not match the network graph.
    Weights(String),
    /// No usable GPU adapter, or the GPU reported an error.
    Gpu(String),
    /// Writing an output file failed.
    Output(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Usage(m)
            | Error::Input(m)
            | Error::Weights(m)
            | Error::Gpu(m)
            | Error::Output(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Error {}

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;

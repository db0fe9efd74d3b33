//! The crate's error type: every fallible library function returns [`Result`]. Each variant
//! carries the context a user needs to fix the input (file, key or record, allowed values), and
//! formats as one line. Exit codes are decided by the binary from [`Error::exit_code`].

use std::path::{Path, PathBuf};

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// All errors of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A recipe or PDK input file is malformed or has a value out of range. The message names the
    /// file, the key and what is allowed.
    #[error("{}: {key}: {message}", file.display())]
    Input {
        file: PathBuf,
        key: String,
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A numerical method could not deliver the requested accuracy (for example an optimiser
    /// that did not converge, or a sampling that would alias).
    #[error("{stage}: {message}")]
    Numerical {
        stage: &'static str,
        message: String,
    },
    /// A check (design rule, regression tolerance) failed; the report has been written.
    #[error("{0}")]
    CheckFailed(String),
}

impl Error {
    /// Build an [`Error::Input`].
    pub fn input(
        file: impl AsRef<Path>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Input {
            file: file.as_ref().to_path_buf(),
            key: key.into(),
            message: message.into(),
        }
    }

    /// Build an [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// Build an [`Error::Numerical`].
    pub fn numerical(stage: &'static str, message: impl Into<String>) -> Self {
        Error::Numerical {
            stage,
            message: message.into(),
        }
    }

    /// Process exit code for this error: 2 for bad input, 3 for a failed check, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input { .. } => 2,
            Error::CheckFailed(_) => 3,
            Error::Io { .. } | Error::Numerical { .. } => 1,
        }
    }
}

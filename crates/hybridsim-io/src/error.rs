//! The I/O layer's one error: every way a load, a run into a directory, a
//! sweep or a merge can fail, so that a caller (the command) decides what
//! each means (an exit code, a message) in one match.

use crate::scenario::ScenarioError;
use hybridsim::SetupError;
use std::io;
use std::path::PathBuf;

/// A sweep that cannot be planned, with the field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: field `{field}`: {message}")]
pub struct SweepError {
    /// The sweep file.
    pub file: String,
    /// The field, as a path.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// Why an operation of this crate failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scenario file that cannot be used.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A sweep file that cannot be planned.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// A run that cannot start from what the scenario gives.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// A file that cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// An output that cannot be written (an all-or-none output: none of
    /// it was).
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// The caller's cancellation token stopped a write before it was
    /// complete: nothing of it was written.
    #[error("interrupted: no output was written")]
    Interrupted,
}

impl Error {
    /// The error of writing `path`: [`Error::Interrupted`] when the write
    /// was cancelled ([`crate::publish::Cancel`] and the CSV stream fail
    /// with [`io::ErrorKind::Interrupted`]; the standard library retries
    /// the operating system's own interruptions), else [`Error::Write`].
    pub fn write(path: impl Into<PathBuf>, source: io::Error) -> Self {
        if source.kind() == io::ErrorKind::Interrupted {
            Error::Interrupted
        } else {
            Error::Write {
                path: path.into(),
                source,
            }
        }
    }

    /// The error of reading `path`.
    pub fn read(path: impl Into<PathBuf>, source: io::Error) -> Self {
        Error::Read {
            path: path.into(),
            source,
        }
    }
}

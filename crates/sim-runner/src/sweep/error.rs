//! Why a sweep could not be planned, run or merged.
//!
//! A run that fails is not one of these: it is recorded as data (see [`super::RunStatus`]).

use std::path::PathBuf;

use thiserror::Error;

use crate::scenario::ScenarioError;

/// Why a sweep could not be planned, run or merged.
#[derive(Debug, Error)]
pub enum SweepError {
    /// The base scenario file could not be loaded.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A command-line argument (`--seeds`, `--shard`, `--set`, ...) is malformed.
    #[error("{0}")]
    Argument(String),
    /// An override path does not name a field of the scenario.
    #[error("--set {path}: {reason}")]
    BadPath {
        /// The dotted path as given.
        path: String,
        /// What is wrong, naming the segment and what exists there.
        reason: String,
    },
    /// An override value does not fit the field it is set on.
    #[error("--set {path}={value}: {reason}")]
    BadValue {
        /// The dotted path as given.
        path: String,
        /// The value as given.
        value: String,
        /// The deserialisation error.
        reason: String,
    },
    /// A file or directory could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A sweep file (manifest or run record) is not what this version writes.
    #[error("{}: {reason}", .path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// The parse error.
        reason: String,
    },
    /// Directories given to `merge` hold different sweeps.
    #[error("cannot merge {}: {reason}", .dir.display())]
    Mismatch {
        /// The directory that differs from the first one.
        dir: PathBuf,
        /// What differs.
        reason: String,
    },
    /// Writing a CSV table or an SVG plot failed.
    #[error("cannot write {}: {reason}", .path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// The worker thread pool could not be started.
    #[error("cannot start {jobs} worker threads: {reason}")]
    Pool {
        /// Threads asked for.
        jobs: usize,
        /// The error from rayon.
        reason: String,
    },
}

impl SweepError {
    /// An [`SweepError::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}

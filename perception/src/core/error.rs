//! Errors of the perception crate.

use std::path::PathBuf;

/// What went wrong reading, writing or preparing perception data.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file exists but does not hold what the format says.
    #[error("{}: {reason}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// An input cannot be used: an empty mask, a patch size of 0, a non-finite value.
    #[error("{0}")]
    Invalid(String),
}

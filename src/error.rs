//! Typed errors of the library.
//!
//! An [`InputError`] names the key of the case file (or CLI option) that is
//! wrong and why; the binary maps it to exit code 2. Everything else is an
//! [`Error`] with the context a user needs (the step, the time, the file).

use std::path::PathBuf;

/// A bad value in a case file or on the command line: `key: reason`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct InputError {
    /// Key path, e.g. `region[1].spacing`.
    pub key: String,
    /// Why the value is refused, e.g. `must be > 0, got -3`.
    pub reason: String,
}

impl InputError {
    /// Builds an error for `key` with `reason`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Every failure of the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The case or an option is invalid (exit code 2).
    #[error(transparent)]
    Input(#[from] InputError),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A factorization or solve failed.
    #[error("linear solver: {0}")]
    Solver(String),
    /// The time integration blew up (NaN or unbounded growth).
    #[error("diverged at step {step} (t = {time:.6e} s): {reason}")]
    Diverged {
        /// Step at which divergence was detected.
        step: usize,
        /// Simulated time of that step, s.
        time: f64,
        /// What was seen.
        reason: String,
    },
    /// The user interrupted the run (Ctrl-C).
    #[error("interrupted at step {step} (t = {time:.6e} s)")]
    Interrupted {
        /// Last completed step.
        step: usize,
        /// Its time, s.
        time: f64,
    },
    /// A result did not match a stored reference (regression).
    #[error("{0}")]
    Mismatch(String),
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    /// True when the error is the user's input (exit code 2).
    pub fn is_input(&self) -> bool {
        matches!(self, Self::Input(_))
    }
}

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

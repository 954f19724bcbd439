//! The trainer's errors: one enum for everything a training run, an export or a comparison can
//! fail on, each variant saying which step failed and why.
use std::path::PathBuf;

/// Why a trainer operation failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A TOML config (or a `--set KEY=VALUE`) does not parse as a [`crate::config::TrainConfig`].
    #[error("{what}: {message}")]
    Config {
        /// The file or the `--set` argument.
        what: String,
        /// The parser's message.
        message: String,
    },
    /// A config whose fields do not fit together (e.g. `rollout_steps` not a multiple of
    /// `chunk_len`).
    #[error("invalid config: {0}")]
    Invalid(String),
    /// A config key that may not change between legs of one run.
    #[error("`{0}` cannot change on resume (it shapes the buffers, the seeds or the world)")]
    FixedOnResume(String),
    /// A checkpoint file that is not one, is truncated or is inconsistent.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The simulator refused a scenario, a world, a belief or a step.
    #[error("simulator: {0}")]
    Sim(String),
    /// The runtime refused the weights (export, blob parse).
    #[error("runtime: {0}")]
    Runtime(String),
    /// A gradient became NaN or infinite.
    #[error("non-finite gradient at update {0}")]
    NonFinite(u64),
    /// A picture could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
    /// A bad command-line argument.
    #[error("{0}")]
    Usage(String),
}

impl TrainError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> TrainError {
        TrainError::Io {
            path: path.into(),
            source,
        }
    }

    /// A simulator error (any `Display`).
    pub fn sim(e: impl std::fmt::Display) -> TrainError {
        TrainError::Sim(e.to_string())
    }

    /// A runtime error (any `Display`).
    pub fn runtime(e: impl std::fmt::Display) -> TrainError {
        TrainError::Runtime(e.to_string())
    }
}

/// The trainer's result type.
pub type Result<T, E = TrainError> = std::result::Result<T, E>;

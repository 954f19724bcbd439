//! What the tests that read the committed runs share: the repository root and a run's
//! checkpoint.
use cisense_weights::checkpoint::{self, TrainState};
use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The committed checkpoint of `weights/runs/<name>`.
#[allow(dead_code)] // not every test crate that shares this module reads a run
pub fn run(name: &str) -> TrainState {
    checkpoint::load(
        &root()
            .join("weights/runs")
            .join(name)
            .join(checkpoint::FILE),
    )
    .unwrap_or_else(|e| panic!("runs/{name}: {e}"))
}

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

/// The committed `log.csv` of `weights/runs/<name>`.
#[allow(dead_code)]
pub fn log(name: &str) -> String {
    let p = root().join("weights/runs").join(name).join("log.csv");
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The leading columns (update, global step, wall time, phase, episode reward) of a log's
/// first `rows` rows: equal when one run's curve continues another's.
#[allow(dead_code)]
pub fn lead(log: &str, rows: usize) -> Vec<String> {
    log.lines()
        .skip(1)
        .take(rows)
        .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
        .collect()
}

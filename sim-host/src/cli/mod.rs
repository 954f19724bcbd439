//! The `cisense` command line: a thin layer over the library. Each subcommand lives in its own
//! file; errors print what was wrong and where, and exit non-zero.
mod bench;
mod eval;
mod hil;
mod reproduce;
mod run;
mod train;
mod world;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// cisense — cooperative informative sensing: worlds, episodes, baselines, evaluation.
#[derive(Debug, Parser)]
#[command(name = "cisense", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Generate a building, draw it and print its statistics.
    World(world::Args),
    /// Run one episode and print the tracking, occupancy and flow errors.
    Run(run::Args),
    /// Evaluate methods over a suite of scenarios (CSV, summary table, figure, manifest).
    Eval(eval::Args),
    /// Merge `eval --shard k/N` output directories into the unsharded outputs.
    Merge(eval::MergeArgs),
    /// Run every suite of the paper and write REPORT.md: the figures and the paper's claims,
    /// each checked on the data.
    Reproduce(reproduce::Args),
    /// Benchmarks (`bench sim`: environment steps per second).
    #[command(subcommand)]
    Bench(bench::Bench),
    /// Host-in-the-loop: the policies behind a child process or QEMU, compared bit for bit.
    Hil(hil::Args),
    /// Train a MARL policy (forwards to `cisense-train train`; build it with
    /// `cargo build --release -p cisense-weights`).
    Train(train::Args),
    /// Draw a training run's learning curves (forwards to `cisense-train plot-training`).
    PlotTraining(train::Args),
}

/// Runs the CLI.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::World(a) => world::run(a),
        Command::Run(a) => run::run(a),
        Command::Bench(b) => bench::run(b),
        Command::Hil(a) => hil::run(a),
        Command::Train(a) => train::run("train", a),
        Command::PlotTraining(a) => train::run("plot-training", a),
        Command::Eval(a) => eval::run(a),
        Command::Merge(a) => eval::run_merge(a),
        Command::Reproduce(a) => reproduce::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Loads `--scenario` or the built-in default (which equals `scenarios/default.toml`).
pub fn load_scenario(path: Option<&std::path::Path>) -> Result<crate::scenario::Scenario, String> {
    match path {
        Some(p) => crate::scenario::Scenario::load(p).map_err(|e| e.to_string()),
        None => Ok(crate::scenario::Scenario::default()),
    }
}

/// `--steps` within the scenario's horizon bound (`episode.horizon` ≤ 1 000 000).
pub fn check_steps(steps: Option<u32>) -> Result<(), String> {
    let most = crate::eval::check::MAX_HORIZON;
    match steps {
        Some(t) if t == 0 || t > most => Err(format!(
            "--steps {t} is outside 1..={most} (the horizon bound of `episode.horizon`)"
        )),
        _ => Ok(()),
    }
}

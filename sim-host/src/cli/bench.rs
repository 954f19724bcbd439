//! `cisense bench …`: benchmarks.
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// `cisense bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum Bench {
    /// Environment steps per second on one thread (default scenario: 5 robots, 20 humans,
    /// sensors and belief on), median of several runs.
    Sim(SimArgs),
    /// The quantised policy: MACs, host time, RAM and weight bytes per robot-step, for 0, 5 and
    /// 20 visible humans × team sizes 1, 5, 10 (default case: 5 robots, 5 humans).
    Policy(PolicyArgs),
}

/// Arguments of `cisense bench policy`.
#[derive(Debug, clap::Args)]
pub struct PolicyArgs {
    /// Print one JSON object (`macs`, `ns_per_step`, `ram_bytes`, `weight_bytes`, `cases`).
    #[arg(long)]
    json: bool,
    /// Dense kernels: `auto` (what `eval` and `run` use: AVX-512 VNNI where the CPU has it,
    /// else AVX2, on the host's packed weight copies), `avx2-packed`, or `rows` (the blob's
    /// own layout). The same bits on every one.
    #[arg(long, value_enum, default_value_t = crate::bench::policy::Kernel::Auto)]
    kernel: crate::bench::policy::Kernel,
}

/// Arguments of `cisense bench sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scenario file (default: the paper's setup).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Steps per run.
    #[arg(long, default_value_t = 20_000)]
    steps: u32,
    /// Print one JSON object (`steps_per_s`, …) instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(b: Bench) -> Result<(), String> {
    match b {
        Bench::Sim(a) => sim(a),
        Bench::Policy(a) => {
            let r = crate::bench::policy::bench_policy(a.kernel);
            if a.json {
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            } else {
                crate::bench::policy::print_human(&r);
            }
            Ok(())
        }
    }
}

fn sim(a: SimArgs) -> Result<(), String> {
    let scenario = super::load_scenario(a.scenario.as_deref())?;
    let runs = a.runs.max(1);
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template("bench sim {bar:30} {pos}/{len} runs {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let r = crate::bench::sim::bench_sim(&scenario, runs, a.steps.max(1), &mut |d, _| {
        bar.set_position(d as u64)
    })?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{:.0} environment steps/s ({:.2} µs/step), one thread, median of {} runs × {} steps",
            r.steps_per_s, r.us_per_step, runs, r.steps_per_run
        );
        if let Some(c) = r.cpu_steps_per_s {
            println!("{c:.0} steps per second of thread CPU time (robust to a busy machine)");
        }
        println!(
            "{} robots, {} humans, camera + LiDAR + noise + team belief",
            r.robots, r.humans
        );
        println!(
            "site {:.1} ms (map + goals + chain), {} routes in {:.0} ms",
            r.site_ms, r.routes, r.routes_ms
        );
    }
    Ok(())
}

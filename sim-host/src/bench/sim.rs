//! `cisense bench sim`: environment steps per second on one thread, default scenario (5
//! robots, 20 humans, camera + LiDAR + noise, the team belief and the ground-truth errors
//! updated every step: one [`Env::step`], as evaluation and training step it).
//!
//! Method: build the site (timed), compute every human route (timed, so route planning does not
//! pollute the step timing — in evaluation the cache is shared and warm after the first
//! episodes), then `runs` timed runs of `steps` steps each on one thread. A run is a sequence
//! of 500-step episodes (a fresh [`Env`] each, included in the time) under
//! uniformly random discrete actions drawn up front. The figure is the median run.
use crate::episode::{Env, Sensing};
use crate::robots::Command;
use crate::scenario::rng::stream;
use crate::scenario::Scenario;
use crate::world::Site;
use cisense_runtime::Action;
use rand_core::RngCore;
use serde::Serialize;
use std::time::Instant;

/// What the benchmark measured.
#[derive(Clone, Debug, Serialize)]
pub struct SimBench {
    /// Median environment steps per second (one thread).
    pub steps_per_s: f64,
    /// Median time per step, microseconds.
    pub us_per_step: f64,
    /// Steps per second of every run.
    pub runs: Vec<f64>,
    /// Median steps per second of this thread's *CPU* time (Linux `/proc/thread-self/schedstat`;
    /// `null` elsewhere): the figure to read on a machine shared with other work.
    pub cpu_steps_per_s: Option<f64>,
    /// Steps per run.
    pub steps_per_run: u32,
    /// Robots, humans.
    pub robots: usize,
    /// Humans.
    pub humans: usize,
    /// Map generation + site precompute (zone map, goals, chain), milliseconds.
    pub site_ms: f64,
    /// Computing every human route (rayon), milliseconds.
    pub routes_ms: f64,
    /// Routes cached.
    pub routes: usize,
}

/// Runs the benchmark; `progress` is called after each run with (done, total).
pub fn bench_sim(
    scenario: &Scenario,
    runs: usize,
    steps: u32,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SimBench, String> {
    let t = Instant::now();
    let site = Site::generate(scenario).map_err(|e| e.to_string())?;
    let site_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    site.warm_routes();
    let routes_ms = t.elapsed().as_secs_f64() * 1e3;
    let n = scenario.robots.count;
    let horizon = scenario.episode.horizon.max(1);
    let mut rng = stream(0, "bench.sim");
    let commands: Vec<Command> = (0..steps as usize * n)
        .map(|_| {
            Action::from_joint((rng.next_u32() % 9) as u8).map_or(Command::STILL, Command::Discrete)
        })
        .collect();
    let mut rates = Vec::with_capacity(runs);
    let mut cpu_rates = Vec::with_capacity(runs);
    let mut sink = 0.0f32;
    for r in 0..runs {
        let cpu0 = thread_cpu_ns();
        let t = Instant::now();
        let mut done = 0u32;
        let mut episode = 0u64;
        while done < steps {
            let seed = r as u64 * 1000 + episode;
            let mut env = Env::new(scenario, site.clone(), seed, vec![], Sensing::Team)
                .map_err(|e| e.to_string())?;
            let len = horizon.min(steps - done);
            for _ in 0..len {
                let k = done as usize * n;
                env.step(&commands[k..k + n]).map_err(|e| e.to_string())?;
                sink += env.reward().tracking;
                done += 1;
            }
            episode += 1;
        }
        rates.push(f64::from(steps) / t.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (cpu0, thread_cpu_ns()) {
            cpu_rates.push(f64::from(steps) / ((b - a) as f64 * 1e-9));
        }
        progress(r + 1, runs);
    }
    std::hint::black_box(sink);
    let mut sorted = rates.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    cpu_rates.sort_by(f64::total_cmp);
    let cpu_steps_per_s = (cpu_rates.len() == runs).then(|| cpu_rates[runs / 2]);
    Ok(SimBench {
        steps_per_s: median,
        us_per_step: 1e6 / median,
        runs: rates,
        cpu_steps_per_s,
        steps_per_run: steps,
        robots: n,
        humans: scenario.humans.count,
        site_ms,
        routes_ms,
        routes: site.humans.routes.cached(),
    })
}

/// This thread's CPU time in nanoseconds (Linux), for timing on shared machines.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

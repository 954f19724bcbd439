//! Evaluation: suites of episodes over methods × team sizes × scenarios, their CSVs, summary
//! tables, the main-results figure and a manifest; sharding and merging for clusters.
//!
//! ## The protocol (the paper's "Cooperative Informative Sensing Performance")
//!
//! One site (the scenario's canonical building and human model) for every episode. Episode
//! `(method, n, i)` runs scenario `i` — seed `seed_base + i`, so every method and team size
//! meets the same humans — for the scenario's horizon, and records the three tasks' mean
//! errors. FC is "no robots, `n` fixed cameras"; every other method drives `n` robots beside the
//! scenario's own `[fixed_cameras]` (none by default; the hybrid F+M experiments set them).
//!
//! **Seeds.** Evaluation seeds are `seed_base + i` with `seed_base ≥ EVAL_SEED_MIN`
//! (1 000 000 000); training draws its episode seeds below that, so the two never meet.
//!
//! **Order and shards.** Episodes are numbered `index = ((method · R) + size) · S + scenario` in
//! the order the methods and sizes were given. Shard `k/N` runs the indices with
//! `index % N == k − 1`. Rows are written in index order, so a run's CSVs are the same bytes
//! whatever `--threads` is, and merging all shards gives the unsharded files.
//!
//! **Files** (written to a temporary name and renamed, so no half-written file is left; the
//! manifest is written last and carries each CSV's row count and BLAKE3 digest, so `merge`
//! refuses anything incomplete or altered): `episodes.csv`, `timings.csv` (wall times — the one
//! output that is not reproducible), and for a complete run `summary.csv`, `summary.md`,
//! `main_results.png`, `main_results.svg`; `manifest.json` always.
pub mod check;
pub mod claims;
pub mod dwell;
pub mod hybrid;
pub mod methods;
pub mod ood;
pub mod output;
pub mod parts;
pub mod placement;
#[cfg(feature = "figures")]
pub mod plot;
pub mod reward;
pub mod scale;
pub mod summary;

use crate::episode::{run_episode_with, Env, EpisodeOptions, Sensing};
use crate::planners::marl::MarlModel;
use crate::scenario::Scenario;
use crate::world::Site;
use methods::{Baselines, Method};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;
use std::time::Instant;

/// The suites (`SuiteConfig::suite`): the main results, the scalability study ([`scale`]), the
/// robustness study over OOD variants ([`ood`]), the reward–error correlation ([`reward`]),
/// fixed cameras beside mobile robots ([`hybrid`]), where to put one camera ([`placement`])
/// and the flow error against dwell time ([`dwell`], not a figure of the paper).
pub const SUITES: &[&str] = &[
    "main",
    "scale",
    "ood",
    "reward",
    "hybrid",
    "placement",
    "dwell",
];

/// Smallest evaluation seed; training uses seeds below it.
pub const EVAL_SEED_MIN: u64 = 1_000_000_000;

/// What went wrong in an evaluation.
#[derive(Debug)]
pub enum EvalError {
    /// A method name nobody knows.
    UnknownMethod {
        /// The name given.
        name: String,
        /// Names that exist.
        known: Vec<&'static str>,
    },
    /// A bad argument.
    Usage(String),
    /// The world could not be built.
    World(String),
    /// A planner could not be prepared.
    Plan(String),
    /// An episode failed.
    Episode(String),
    /// File trouble (path and reason).
    Io(String),
    /// A shard directory is incomplete, altered or inconsistent.
    Shard(String),
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownMethod { name, known } => {
                write!(f, "unknown method `{name}` (known: {})", known.join(", "))
            }
            Self::Usage(m) => write!(f, "{m}"),
            Self::World(m) => write!(f, "world: {m}"),
            Self::Plan(m) => write!(f, "planner: {m}"),
            Self::Episode(m) => write!(f, "episode: {m}"),
            Self::Io(m) => write!(f, "{m}"),
            Self::Shard(m) => write!(f, "shard: {m}"),
        }
    }
}

impl std::error::Error for EvalError {}

/// A shard `k/N` (1-based `k`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 1..=count.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Parses `k/N`.
    pub fn parse(s: &str) -> Result<Shard, EvalError> {
        let bad = || {
            EvalError::Usage(format!(
                "--shard must be k/N with 1 ≤ k ≤ N ≤ {}, got `{s}`",
                check::MAX_SHARDS
            ))
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || n == 0 || k > n || n > check::MAX_SHARDS {
            return Err(bad());
        }
        Ok(Shard { index: k, count: n })
    }

    /// Whether episode `i` belongs to this shard.
    pub fn has(&self, i: usize) -> bool {
        // A forged 0/0 or k > N (refused by `check::check_shard`) selects nothing, never panics.
        self.count != 0 && i % self.count == self.index.wrapping_sub(1)
    }
}

/// A suite's configuration (everything that determines its rows).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteConfig {
    /// Suite name.
    pub suite: String,
    /// Methods in order.
    pub methods: Vec<String>,
    /// Team sizes in order.
    pub robots: Vec<usize>,
    /// Scenarios per (method, size).
    pub scenarios: usize,
    /// First seed.
    pub seed_base: u64,
    /// Steps per episode.
    pub horizon: u32,
    /// Digest of the scenario (every physical constant).
    pub scenario_digest: String,
    /// The crate version.
    pub version: String,
    /// The policy blob the `marl` method runs, and the BLAKE3 digest of its bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<PolicyRef>,
    /// The paper-observation blob the `marl-paper` ablation runs (absent otherwise, so the
    /// configurations and digests of suites without that row are what they were).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_policy: Option<PolicyRef>,
}

/// A policy blob by path and content digest (the digest is what binds results to weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyRef {
    /// Path as given.
    pub path: String,
    /// BLAKE3 of the blob's bytes.
    pub digest: String,
}

impl SuiteConfig {
    /// Digest of the configuration.
    pub fn digest(&self) -> String {
        let text = serde_json::to_string(self).unwrap_or_default();
        blake3::hash(text.as_bytes()).to_hex().to_string()
    }

    /// Total episodes.
    pub fn episodes(&self) -> usize {
        self.methods.len() * self.robots.len() * self.scenarios
    }

    /// `(method, robots, scenario)` of episode `index`.
    pub fn episode(&self, index: usize) -> (usize, usize, usize) {
        let s = self.scenarios.max(1);
        let r = self.robots.len().max(1);
        (index / (s * r), (index / s) % r, index % s)
    }

    /// `(episode seed, planner seed)` of scenario `si`. Every suite but `reward` runs episode
    /// seed `seed_base + si` with the planner seeded alike; the reward suite keeps one episode
    /// (`seed_base`: the same humans) and varies the planner's own seed, `seed_base + si`.
    pub fn seeds_of(&self, si: usize) -> (u64, u64) {
        let s = self.seed_base.saturating_add(si as u64);
        if self.suite == "reward" {
            (self.seed_base, s)
        } else {
            (s, s)
        }
    }

    /// The methods, parsed.
    pub fn parsed_methods(&self) -> Result<Vec<Method>, EvalError> {
        self.methods.iter().map(|m| Method::parse(m)).collect()
    }
}

/// One episode's row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Episode index.
    pub index: usize,
    /// Method name.
    pub method: String,
    /// Team size.
    pub robots: usize,
    /// Mobile robots actually driven.
    pub mobile: usize,
    /// Fixed cameras.
    pub fixed_cameras: usize,
    /// Scenario number.
    pub scenario: usize,
    /// Episode seed.
    pub seed: u64,
    /// Mean tracking error, metres.
    pub tracking_error: f64,
    /// Mean occupancy error, counts.
    pub occupancy_error: f64,
    /// Mean flow error, counts.
    pub flow_error: f64,
    /// Reward sums.
    pub reward_tracking: f64,
    /// Reward sums.
    pub reward_occupancy: f64,
    /// Reward sums.
    pub reward_flow: f64,
    /// Episode digest.
    pub digest: String,
}

impl Row {
    /// The episode's mean error on `task` (`tracking`, `occupancy` or `flow`: [`summary::TASKS`]).
    pub fn error(&self, task: &str) -> f64 {
        match task {
            "tracking" => self.tracking_error,
            "occupancy" => self.occupancy_error,
            _ => self.flow_error,
        }
    }

    /// The episode's reward sum on `task`.
    pub fn reward(&self, task: &str) -> f64 {
        match task {
            "tracking" => self.reward_tracking,
            "occupancy" => self.reward_occupancy,
            _ => self.reward_flow,
        }
    }
}

/// One episode's wall time.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    /// Episode index.
    pub index: usize,
    /// Method.
    pub method: String,
    /// Team size.
    pub robots: usize,
    /// Seed.
    pub seed: u64,
    /// Wall time, ms.
    pub wall_ms: f64,
}

/// Rounds to the CSV's 6 decimals (so summaries of a run and of its merged shards agree).
pub fn round6(x: f64) -> f64 {
    format!("{x:.6}").parse().unwrap_or(x)
}

/// Runs the episodes of `cfg` in `shard` on `threads` threads (0 = all cores), calling
/// `progress` after each.
pub fn run_suite(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    shard: Shard,
    threads: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<Row>, Vec<Timing>), EvalError> {
    thread_pool(threads)?.install(|| {
        let base = prepare(scenario, cfg)?;
        run_prepared(scenario, cfg, &base, shard, progress)
    })
}

/// A rayon pool of `threads` threads (0 = all cores).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, EvalError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| EvalError::Usage(format!("cannot start {threads} threads: {e}")))
}

/// The site of `scenario` with every human route computed, and what `cfg`'s methods need on
/// it (the policy blob from `cfg.policy`, checked against its digest).
pub fn prepare(scenario: &Scenario, cfg: &SuiteConfig) -> Result<Baselines, EvalError> {
    let methods = cfg.parsed_methods()?;
    let site = site_for(scenario)?;
    let mut base = Baselines::prepare(site, &methods, &cfg.robots)?;
    if methods.iter().any(|m| m.needs_policy()) {
        let p = cfg
            .policy
            .as_ref()
            .ok_or_else(|| EvalError::Usage("method marl needs --policy".into()))?;
        base.set_marl(load_checked(p)?)?;
    }
    if methods.iter().any(|m| m.needs_paper_policy()) {
        let p = cfg
            .paper_policy
            .as_ref()
            .ok_or_else(|| EvalError::Usage("method marl-paper needs --paper-policy".into()))?;
        base.set_marl_paper(load_checked(p)?)?;
    }
    Ok(base)
}

/// The blob `p` names, refused if its bytes are no longer the ones the suite was started with.
fn load_checked(p: &PolicyRef) -> Result<MarlModel, EvalError> {
    let model = MarlModel::load(std::path::Path::new(&p.path))
        .map_err(|e| EvalError::Plan(e.to_string()))?;
    if blake3::hash(model.bytes).to_hex().as_str() != p.digest {
        return Err(EvalError::Plan(format!(
            "policy blob {} changed during the run",
            p.path
        )));
    }
    Ok(model)
}

/// The site of `scenario` with every human route computed. The last site built is kept: the
/// parts of a composite suite that differ only in robots or fixed cameras share its map and
/// routes ([`Site::with_scenario`]) instead of computing them again (a route is a function of
/// the map and the human model alone, so the rows are the same bytes either way).
fn site_for(scenario: &Scenario) -> Result<Arc<Site>, EvalError> {
    static LAST: std::sync::Mutex<Option<Arc<Site>>> = std::sync::Mutex::new(None);
    let mut last = LAST.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(s) = last.as_ref() {
        if let Ok(site) = s.with_scenario(scenario) {
            return Ok(Arc::new(site));
        }
    }
    let site = Site::generate(scenario).map_err(|e| EvalError::World(e.to_string()))?;
    site.warm_routes();
    *last = Some(Arc::clone(&site));
    Ok(site)
}

/// Runs the episodes of `cfg` in `shard` over prepared baselines, on the current rayon pool
/// (the harness behind the trainer's `compare`, which needs every row): the rows of
/// [`run_prepared_all`], or an error naming every failed (method, team size) when any episode
/// failed.
pub fn run_prepared(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    base: &Baselines,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<Row>, Vec<Timing>), EvalError> {
    let out = run_prepared_all(scenario, cfg, base, shard, progress)?;
    if !out.failures.is_empty() {
        return Err(EvalError::Episode(failures_text(&out.failures)));
    }
    Ok((out.rows, out.timings))
}

/// One (method, team size) whose episodes failed (issue 17: PM's LP at n = 8 and 10 used to
/// stop the whole evaluation).
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// Method name.
    pub method: String,
    /// Team size.
    pub robots: usize,
    /// Episodes of this cell (in the shard) that failed.
    pub episodes: usize,
    /// The first failure's error (lowest episode index).
    pub error: String,
}

/// What a run produced: the finished episodes' rows and timings in index order, and the cells
/// whose episodes failed.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutput {
    /// Rows of the episodes that finished.
    pub rows: Vec<Row>,
    /// Their wall times.
    pub timings: Vec<Timing>,
    /// Failed (method, team size) cells, in episode order.
    pub failures: Vec<Failure>,
}

/// One line per failed cell.
pub fn failures_text(f: &[Failure]) -> String {
    f.iter()
        .map(|x| {
            format!(
                "{} n={}: {} episode(s) failed: {}",
                x.method, x.robots, x.episodes, x.error
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Runs the episodes of `cfg` in `shard` over prepared baselines, on the current rayon pool.
/// One method failing never loses the others' episodes: a failed episode (its planner could
/// not be prepared, or it failed while running) is counted in [`RunOutput::failures`] per
/// (method, team size), and every other episode is run and kept.
pub fn run_prepared_all(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    base: &Baselines,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<RunOutput, EvalError> {
    let methods = cfg.parsed_methods()?;
    let indices: Vec<usize> = (0..cfg.episodes()).filter(|&i| shard.has(i)).collect();
    let results: Vec<Result<(Row, Timing), EvalError>> = indices
        .par_iter()
        .map(|&i| {
            let r = episode(scenario, cfg, &methods, base, i);
            progress();
            r
        })
        .collect();
    let mut out = RunOutput {
        rows: Vec::with_capacity(results.len()),
        timings: Vec::with_capacity(results.len()),
        failures: Vec::new(),
    };
    for (&i, r) in indices.iter().zip(results) {
        match r {
            Ok((row, t)) => {
                out.rows.push(row);
                out.timings.push(t);
            }
            Err(e) => {
                let (mi, ri, _) = cfg.episode(i);
                let (method, robots) = (cfg.methods[mi].clone(), cfg.robots[ri]);
                match out
                    .failures
                    .iter_mut()
                    .find(|f| f.method == method && f.robots == robots)
                {
                    Some(f) => f.episodes += 1,
                    None => out.failures.push(Failure {
                        method,
                        robots,
                        episodes: 1,
                        error: e.to_string(),
                    }),
                }
            }
        }
    }
    Ok(out)
}

/// [`run_suite`] keeping every finished episode ([`run_prepared_all`]).
pub fn run_suite_all(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    shard: Shard,
    threads: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<RunOutput, EvalError> {
    thread_pool(threads)?.install(|| {
        let base = prepare(scenario, cfg)?;
        run_prepared_all(scenario, cfg, &base, shard, progress)
    })
}

/// Runs episode `index`.
pub fn episode(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    methods: &[Method],
    base: &Baselines,
    index: usize,
) -> Result<(Row, Timing), EvalError> {
    episode_observed(scenario, cfg, methods, base, index, &mut |_, _| {})
}

/// Runs episode `index`, calling `observer` at every step (the hybrid suite's visibility maps
/// watch the suite's own episodes this way).
pub fn episode_observed(
    scenario: &Scenario,
    cfg: &SuiteConfig,
    methods: &[Method],
    base: &Baselines,
    index: usize,
    observer: &mut dyn FnMut(&crate::world::World, &crate::episode::StepView),
) -> Result<(Row, Timing), EvalError> {
    let t0 = Instant::now();
    let (mi, ri, si) = cfg.episode(index);
    let method = methods[mi];
    let n = cfg.robots[ri];
    let (seed, planner_seed) = cfg.seeds_of(si);
    let team = base.team(method, n);
    let mut sc = scenario.clone();
    sc.robots.count = team.robots;
    sc.episode.horizon = cfg.horizon;
    let fixed = team.fixed_cameras.len();
    let mut env = Env::new(
        &sc,
        Arc::clone(base.site()),
        seed,
        team.fixed_cameras,
        Sensing::Team,
    )
    .map_err(|e| EvalError::World(e.to_string()))?;
    let mut planner = base.make_planner(method, n)?;
    let opts = EpisodeOptions {
        steps: Some(cfg.horizon),
        skip_validation: true,
        planner_seed: Some(planner_seed),
    };
    let res = run_episode_with(&mut env, planner.as_mut(), &opts, observer)
        .map_err(|e| EvalError::Episode(format!("{method} n={n} seed {seed}: {e}")))?;
    let row = Row {
        index,
        method: method.name().to_string(),
        robots: n,
        mobile: team.robots,
        fixed_cameras: fixed,
        scenario: si,
        seed,
        tracking_error: round6(res.tracking_error),
        occupancy_error: round6(res.occupancy_error),
        flow_error: round6(res.flow_error),
        reward_tracking: round6(res.rewards.tracking),
        reward_occupancy: round6(res.rewards.occupancy),
        reward_flow: round6(res.rewards.flow),
        digest: res.digest,
    };
    let timing = Timing {
        index,
        method: row.method.clone(),
        robots: n,
        seed,
        wall_ms: t0.elapsed().as_secs_f64() * 1e3,
    };
    Ok((row, timing))
}

#[cfg(test)]
mod tests;

//! Export (checkpoint → `.cisw`) and the comparison of the shipped policy with the baselines
//! (a thin use of `cisense eval`'s method registry and harness).
//!
//! Export is a mapping, not a guess: [`crate::params::ParamStore::to_float_weights`] hands the
//! actor's named tensors to the runtime's `FloatWeights`; calibration runs the runtime's f32
//! reference over recorded simulator episodes (greedy, on calibration seeds disjoint from
//! training, validation and evaluation); `cisense_runtime::policy::export::write_blob`
//! quantises and writes the blob; `check::agreement` measures float ≡ integer on other
//! episodes.
use crate::error::{Result, TrainError};
use cisense_runtime::policy::check::{agreement, team_steps, Agreement};
use cisense_runtime::policy::export::{calibrate, write_blob, RecordedFrames, RecordedStep};
use cisense_runtime::policy::float::FloatWeights;
use cisense_runtime::Weights;
use cisense_sim_host::episode::{run_episode_with, Env, EpisodeOptions, Sensing};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::eval::{run_prepared, Row, Shard, SuiteConfig};
use cisense_sim_host::planners::marl::{Acting, MarlModel, MarlPlanner, PolicyWeights};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// First calibration / agreement seed (below the training range, above validation).
pub const CALIB_SEED_BASE: u64 = 60_000_000;

/// Records the frames of `episodes` greedy float episodes with `robots` robots.
pub fn record_episodes(
    fw: &FloatWeights<Vec<f32>>,
    scenario: &Scenario,
    site: &Arc<Site>,
    robots: &[usize],
    episodes: usize,
    seed_base: u64,
    steps: Option<u32>,
) -> Result<Vec<RecordedFrames>> {
    let jobs: Vec<(usize, u64)> = (0..episodes)
        .map(|i| (robots[i % robots.len()], seed_base + i as u64))
        .collect();
    let cameras = cisense_sim_host::planners::fc::scenario_cameras(scenario, &site.map);
    let fw = &fw.clone().host_packed();
    jobs.par_iter()
        .map(|&(n, seed)| {
            let mut s = scenario.clone();
            s.robots.count = n;
            let mut env = Env::new(&s, site.clone(), seed, cameras.clone(), Sensing::Team)
                .map_err(TrainError::sim)?;
            let mut p = MarlPlanner::new(PolicyWeights::Float(fw), Acting::Greedy, None);
            let mut ep: RecordedFrames = Vec::new();
            let opts = EpisodeOptions {
                steps,
                ..EpisodeOptions::default()
            };
            // Each step's frames with the belief b(t−1) they were observed with.
            let mut prior = env.prior().clone();
            run_episode_with(&mut env, &mut p, &opts, &mut |_, v| {
                ep.push(RecordedStep {
                    frames: v.output.frames.clone(),
                    prior: prior.clone(),
                });
                prior = v.belief.clone();
            })
            .map_err(TrainError::sim)?;
            Ok(ep)
        })
        .collect()
}

/// What [`export_blob`] produced.
pub struct Exported {
    /// The blob.
    pub blob: Vec<u8>,
    /// Float ≡ integer agreement on held-out episodes.
    pub agreement: Agreement,
    /// Robot-steps calibrated on.
    pub calibration_steps: usize,
}

/// Calibrates on simulator episodes, writes the blob, measures the agreement.
pub fn export_blob(
    fw: &FloatWeights<Vec<f32>>,
    scenario: &Scenario,
    site: &Arc<Site>,
    episodes: usize,
    steps: Option<u32>,
) -> Result<Exported> {
    let sizes = [3, 4, 5];
    let cal_eps = record_episodes(fw, scenario, site, &sizes, episodes, CALIB_SEED_BASE, steps)?;
    let cal = calibrate(fw, &cal_eps);
    let blob = write_blob(fw, &cal).map_err(TrainError::runtime)?;
    let held = record_episodes(
        fw,
        scenario,
        site,
        &sizes,
        episodes.max(1),
        CALIB_SEED_BASE + 10_000,
        steps,
    )?;
    let qw = Weights::from_bytes(&blob).map_err(TrainError::runtime)?;
    let agreement = agreement(fw, &qw, team_steps(&held));
    Ok(Exported {
        blob,
        agreement,
        calibration_steps: cal.steps,
    })
}

/// Runs `methods` (names of `cisense eval`'s registry: the baselines, `marl` / `marl-raw` the
/// quantised blob behind the shield / raw, `marl-float` / `marl-float-raw` its f32 reference,
/// `marl-sampled`, `marl-paper` the same blob as the paper-observation ablation) on `episodes` evaluation seeds from `seed_base` per team size, through
/// eval's own harness; returns the suite's configuration and rows (summarise them with
/// `cisense_sim_host::eval::summary`).
#[allow(clippy::too_many_arguments)]
pub fn compare(
    scenario: &Scenario,
    site: &Arc<Site>,
    fw: &FloatWeights<Vec<f32>>,
    blob: (&Path, Vec<u8>),
    methods: &[String],
    sizes: &[usize],
    episodes: usize,
    seed_base: u64,
) -> Result<(SuiteConfig, Vec<Row>)> {
    let parsed = methods
        .iter()
        .map(|m| Method::parse(m))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(TrainError::sim)?;
    let cfg = SuiteConfig {
        suite: "compare".into(),
        methods: parsed.iter().map(|m| m.name().to_string()).collect(),
        robots: sizes.to_vec(),
        scenarios: episodes,
        seed_base,
        horizon: scenario.episode.horizon,
        scenario_digest: scenario.digest(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        policy: None,
        paper_policy: None,
    };
    let mut base = Baselines::prepare(site.clone(), &parsed, sizes).map_err(TrainError::sim)?;
    if parsed.iter().any(|m| m.needs_policy()) {
        let model = MarlModel::from_bytes(blob.0, blob.1.clone()).map_err(TrainError::sim)?;
        base.set_marl(model).map_err(TrainError::sim)?;
    }
    // `marl-paper` runs the same blob (then a paper-mode one: the ablation's checkpoints).
    if parsed.iter().any(|m| m.needs_paper_policy()) {
        let model = MarlModel::from_bytes(blob.0, blob.1).map_err(TrainError::sim)?;
        base.set_marl_paper(model).map_err(TrainError::sim)?;
    }
    if parsed.iter().any(|m| m.needs_float()) {
        base.set_float(fw.clone()).map_err(TrainError::sim)?;
    }
    let (rows, _) =
        run_prepared(scenario, &cfg, &base, Shard::ALL, &|| {}).map_err(TrainError::sim)?;
    Ok((cfg, rows))
}

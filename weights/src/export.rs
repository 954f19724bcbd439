//! Export (checkpoint → `.cisw`) and the comparison of the shipped policy with the baselines.
//!
//! Export is a mapping, not a guess: [`crate::params::ParamStore::to_float_weights`] hands the
//! actor's named tensors to the runtime's `FloatWeights`; calibration runs the runtime's f32
//! reference over recorded simulator episodes (greedy, on calibration seeds disjoint from
//! training, validation and evaluation); `cisense_runtime::policy::export::write_blob`
//! quantises and writes the blob; `check::agreement` measures float ≡ integer on other
//! episodes.
use crate::error::{Result, TrainError};
use crate::planner::{FloatPlanner, QuantPlanner};
use cisense_runtime::policy::check::{agreement, team_steps, Agreement};
use cisense_runtime::policy::export::{calibrate, write_blob, Episode};
use cisense_runtime::policy::float::FloatWeights;
use cisense_runtime::Weights;
use cisense_sim_host::episode::{run_episode, run_episode_with, EpisodeOptions, EpisodeResult};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::planners::Planner;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::{Site, World};
use rayon::prelude::*;
use std::sync::Arc;

/// First calibration / agreement seed (below the training range, above validation).
pub const CALIB_SEED_BASE: u64 = 60_000_000;

/// Records the frames of `episodes` greedy float episodes with `robots` robots.
pub fn record_episodes<T: AsRef<[f32]> + Sync>(
    fw: &FloatWeights<T>,
    scenario: &Scenario,
    site: &Arc<Site>,
    robots: &[usize],
    episodes: usize,
    seed_base: u64,
    steps: Option<u32>,
) -> Result<Vec<Episode>> {
    let jobs: Vec<(usize, u64)> = (0..episodes)
        .map(|i| (robots[i % robots.len()], seed_base + i as u64))
        .collect();
    jobs.par_iter()
        .map(|&(n, seed)| {
            let mut s = scenario.clone();
            s.robots.count = n;
            let mut w = World::new(&s, site.clone(), seed, vec![]).map_err(TrainError::sim)?;
            let mut p = FloatPlanner::new(fw);
            let mut ep: Episode = Vec::new();
            let opts = EpisodeOptions {
                steps,
                ..EpisodeOptions::default()
            };
            run_episode_with(&mut w, &mut p, &opts, &mut |_, v| {
                ep.push(v.output.frames.clone());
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
pub fn export_blob<T: AsRef<[f32]> + Sync>(
    fw: &FloatWeights<T>,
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

/// One method's scores on one (team size, seed).
#[derive(Clone, Debug)]
pub struct Row {
    /// Method name.
    pub method: String,
    /// Team size n.
    pub robots: usize,
    /// The episode's result.
    pub result: EpisodeResult,
}

/// Runs `methods` (baseline names, `marl` = quantised blob, `marl-float` = the float
/// reference, both greedy as they are; `marl-shielded` / `marl-float-shielded` = the same
/// behind the wall shield, as `cisense eval`'s `marl`) on `episodes` seeds from `seed_base`
/// for each team size.
#[allow(clippy::too_many_arguments)]
pub fn compare<T: AsRef<[f32]> + Sync>(
    scenario: &Scenario,
    site: &Arc<Site>,
    fw: &FloatWeights<T>,
    blob: &[u8],
    methods: &[String],
    sizes: &[usize],
    episodes: usize,
    seed_base: u64,
) -> Result<Vec<Row>> {
    let qw = Weights::from_bytes(blob).map_err(TrainError::runtime)?;
    let base: Vec<Method> = methods
        .iter()
        .filter(|m| !m.starts_with("marl"))
        .map(|m| Method::parse(m).map_err(TrainError::sim))
        .collect::<Result<_>>()?;
    let baselines = Baselines::prepare(site.clone(), &base, sizes).map_err(TrainError::sim)?;
    let shield = Arc::new(
        cisense_sim_host::planners::shield::for_site(&site.map.grid, scenario)
            .map_err(TrainError::sim)?,
    );
    let mut jobs = Vec::new();
    for m in methods {
        for &n in sizes {
            for i in 0..episodes {
                jobs.push((m.clone(), n, seed_base + i as u64));
            }
        }
    }
    jobs.par_iter()
        .map(|(m, n, seed)| {
            let mut s = scenario.clone();
            let (robots, fixed, mut planner): (usize, _, Box<dyn Planner + '_>) = match m.as_str() {
                "marl" => (*n, vec![], Box::new(QuantPlanner::new(&qw))),
                "marl-float" => (*n, vec![], Box::new(FloatPlanner::new(fw))),
                "marl-shielded" => (
                    *n,
                    vec![],
                    Box::new(QuantPlanner::shielded(&qw, shield.clone())),
                ),
                "marl-float-shielded" => (
                    *n,
                    vec![],
                    Box::new(FloatPlanner::shielded(fw, shield.clone())),
                ),
                "marl-sample" => (*n, vec![], Box::new(FloatPlanner::sampling(fw))),
                other => {
                    let meth = Method::parse(other).map_err(TrainError::sim)?;
                    let team = baselines.team(meth, *n);
                    let p = baselines.make_planner(meth, *n).map_err(TrainError::sim)?;
                    (team.robots, team.fixed_cameras, p)
                }
            };
            s.robots.count = robots;
            let mut w = World::new(&s, site.clone(), *seed, fixed).map_err(TrainError::sim)?;
            let result = run_episode(&mut w, planner.as_mut(), &EpisodeOptions::default())
                .map_err(TrainError::sim)?;
            Ok(Row {
                method: m.clone(),
                robots: *n,
                result,
            })
        })
        .collect()
}

/// Mean ± sample std (n − 1) per (method, n) as a Markdown table.
pub fn summary(rows: &[Row], methods: &[String], sizes: &[usize]) -> String {
    let mut out = String::from(
        "| method | n | episodes | tracking (m) | occupancy | flow |\n|---|---|---|---|---|---|\n",
    );
    for m in methods {
        for &n in sizes {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| &r.method == m && r.robots == n)
                .collect();
            if sel.is_empty() {
                continue;
            }
            let stat = |f: &dyn Fn(&EpisodeResult) -> f64| {
                let v: Vec<f64> = sel.iter().map(|r| f(&r.result)).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                // Sample standard deviation (n − 1), as `cisense eval`'s summary.
                let var =
                    v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64;
                format!("{mean:.3} ± {:.3}", var.sqrt())
            };
            out.push_str(&format!(
                "| {m} | {n} | {} | {} | {} | {} |\n",
                sel.len(),
                stat(&|r| r.tracking_error),
                stat(&|r| r.occupancy_error),
                stat(&|r| r.flow_error)
            ));
        }
    }
    out
}

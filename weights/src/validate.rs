//! Validation: the greedy float policy (or any planner) on the fixed validation seeds, scored
//! by sim-host's episode runner exactly as `cisense eval` scores a method (noisy detections,
//! the runtime's belief and metrics).
use crate::error::{Result, TrainError};
use crate::rollout::val_seed;
use cisense_runtime::policy::float::packed::HostF32;
use cisense_runtime::policy::float::FloatWeights;
use cisense_runtime::shield::Shield;
use cisense_sim_host::episode::{run_episode, Env, EpisodeOptions, Sensing};
use cisense_sim_host::planners::marl::{Acting, MarlPlanner, PolicyWeights};
use cisense_sim_host::planners::Planner;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use rayon::prelude::*;
use std::sync::Arc;

/// Mean errors and reward over the validation episodes.
#[derive(Clone, Copy, Debug, Default)]
pub struct ValResult {
    /// Mean tracking error, m.
    pub tracking: f64,
    /// Mean occupancy error.
    pub occupancy: f64,
    /// Mean flow error.
    pub flow: f64,
    /// Mean tracking reward sum (active improvement; noisy detections, as evaluated).
    pub reward: f64,
}

/// The greedy f32 reference of `fw` on `episodes` validation seeds, behind `shield` when
/// given (`cisense eval`'s `marl-float`), else raw.
pub fn validate(
    scenario: &Scenario,
    site: &Arc<Site>,
    episodes: usize,
    fw: &FloatWeights<HostF32>,
    shield: Option<Arc<Shield>>,
) -> Result<ValResult> {
    let acting = if shield.is_some() {
        Acting::Shielded
    } else {
        Acting::Greedy
    };
    let make = || -> Box<dyn Planner + '_> {
        Box::new(MarlPlanner::new(
            PolicyWeights::Float(fw),
            acting,
            shield.clone(),
        ))
    };
    validate_with(scenario, site, episodes, &make)
}

/// Runs `episodes` validation episodes (seeds [`val_seed`]) with a planner per episode.
pub fn validate_with<'a>(
    scenario: &Scenario,
    site: &Arc<Site>,
    episodes: usize,
    make: &(dyn Fn() -> Box<dyn Planner + 'a> + Sync),
) -> Result<ValResult> {
    // The scenario's fixed cameras, placed once for every episode.
    let cameras = cisense_sim_host::planners::fc::scenario_cameras(scenario, &site.map);
    let rs: Vec<Result<ValResult>> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let mut env = Env::new(
                scenario,
                site.clone(),
                val_seed(i),
                cameras.clone(),
                Sensing::Team,
            )
            .map_err(TrainError::sim)?;
            let mut p = make();
            let r = run_episode(&mut env, p.as_mut(), &EpisodeOptions::default())
                .map_err(TrainError::sim)?;
            Ok(ValResult {
                tracking: r.tracking_error,
                occupancy: r.occupancy_error,
                flow: r.flow_error,
                reward: r.rewards.tracking,
            })
        })
        .collect();
    let mut m = ValResult::default();
    let n = episodes.max(1) as f64;
    for r in rs {
        let r = r?;
        m.tracking += r.tracking / n;
        m.occupancy += r.occupancy / n;
        m.flow += r.flow / n;
        m.reward += r.reward / n;
    }
    Ok(m)
}

//! The worlds a run trains in: the buildings of the config's map-seed range (each generated
//! once, with its wall shield, shared by every world slot) and the draw of each episode's
//! building, team size and episode seed.
//!
//! Everything drawn is a function of (master seed, world slot, episode index) alone — stream
//! `"train.world"`, one substream per episode of each slot — so a run is the same whatever the
//! thread count, and resuming at an episode boundary draws what the uninterrupted run drew.
//! Human routes are built lazily per building (the route cache is content-addressed, so the
//! order in which worlds fill it changes no result).
use crate::config::{Span, TrainConfig};
use crate::error::{Result, TrainError};
use crate::rollout::train_seed;
use cisense_runtime::shield::Shield;
use cisense_sim_host::episode::{Env, Sensing};
use cisense_sim_host::planners::fc::scenario_cameras;
use cisense_sim_host::planners::shield::for_site;
use cisense_sim_host::scenario::rng::substream;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::sensors::camera::Pose;
use cisense_sim_host::world::Site;
use rand_core::RngCore;
use rayon::prelude::*;
use std::sync::Arc;

/// One training building: its scenario (the training scenario with this `map.seed`), its
/// site and, when the run trains behind the shield, the runtime's shield for its walls.
pub struct Building {
    /// The training scenario on this building.
    pub scenario: Scenario,
    /// The generated site.
    pub site: Arc<Site>,
    /// The wall shield of this building (`shield = true`).
    pub shield: Option<Arc<Shield>>,
    /// The scenario's fixed cameras on this building (`[fixed_cameras]`: explicit poses, or
    /// FC's first `count` greedy ones): beside the robots in every episode, their detections in
    /// the team belief, the reward and the critic's visibility flags.
    pub cameras: Vec<Pose>,
}

/// What one episode of one world slot runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Draw {
    /// Index into [`Worlds::buildings`].
    pub building: usize,
    /// Team size.
    pub robots: usize,
    /// Episode seed ([`train_seed`]).
    pub seed: u64,
}

/// The run's buildings and the per-episode draw.
pub struct Worlds {
    /// The buildings, in map-seed order.
    pub buildings: Vec<Building>,
    /// Team sizes drawn from.
    pub robots: Span<usize>,
    /// The share of episodes on the last building (the scenario's own map); 0 = none.
    own_share: f64,
    seed: u64,
    envs: usize,
}

impl Worlds {
    /// The buildings of `cfg` on the training scenario `scenario` (generated here, once; the
    /// scenario's own site is reused when the run trains on the scenario's own map).
    pub fn new(cfg: &TrainConfig, scenario: &Scenario, own: &Arc<Site>) -> Result<Worlds> {
        let mut seeds: Vec<Option<u64>> = match cfg.map_seeds {
            None => vec![None],
            Some(s) => (s.lo..=s.hi).map(Some).collect(),
        };
        // The scenario's own map goes last: `draw` picks it with probability `own_map_share`.
        if cfg.own_map_share > 0.0 {
            seeds.push(None);
        }
        // Generated in parallel (each building is a function of its map seed alone).
        let buildings = seeds
            .into_par_iter()
            .map(|s| -> Result<Building> {
                let mut sc = scenario.clone();
                let site = match s {
                    None => own.clone(),
                    Some(m) => {
                        sc.map.seed = m;
                        Site::generate(&sc).map_err(TrainError::sim)?
                    }
                };
                let shield = if cfg.shield {
                    let sh = for_site(&site.map.grid, &sc)
                        .map_err(|e| TrainError::Invalid(format!("shield: {e:?}")))?;
                    Some(Arc::new(sh))
                } else {
                    None
                };
                let cameras = scenario_cameras(&sc, &site.map);
                Ok(Building {
                    scenario: sc,
                    site,
                    shield,
                    cameras,
                })
            })
            .collect::<Result<Vec<Building>>>()?;
        Ok(Worlds {
            buildings,
            robots: cfg.robots,
            own_share: cfg.own_map_share,
            seed: cfg.seed,
            envs: cfg.num_envs,
        })
    }

    /// The building, team size and seed of episode `episode` of world slot `env`.
    pub fn draw(&self, env: usize, episode: u64) -> Draw {
        let k = episode * self.envs as u64 + env as u64;
        let mut rng = substream(self.seed, "train.world", k);
        let nb = self.buildings.len() as u64;
        let building = if self.own_share > 0.0 {
            // One draw more than a range-only run, so a share of 0 leaves old runs' draws as
            // they were. u < share on 53 uniform bits.
            let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            let range = nb - 1;
            let r = rng.next_u64() % range.max(1);
            if u < self.own_share {
                range as usize
            } else {
                r as usize
            }
        } else {
            (rng.next_u64() % nb.max(1)) as usize
        };
        let span = (self.robots.hi - self.robots.lo + 1) as u64;
        let robots = self.robots.lo + (rng.next_u64() % span) as usize;
        Draw {
            building,
            robots,
            seed: train_seed(self.seed, env, episode, self.envs),
        }
    }

    /// The environment of a draw, its belief fed as `sensing` says.
    pub fn env(&self, d: &Draw, sensing: Sensing) -> Result<Env> {
        let b = &self.buildings[d.building];
        let mut sc = b.scenario.clone();
        sc.robots.count = d.robots;
        Env::new(&sc, b.site.clone(), d.seed, b.cameras.clone(), sensing).map_err(TrainError::sim)
    }

    /// The shield of a draw's building (`None` when the run trains unshielded).
    pub fn shield(&self, d: &Draw) -> Option<Arc<Shield>> {
        self.buildings[d.building].shield.clone()
    }
}

impl Worlds {
    /// One building and one team size (`scenario.robots.count`): the worlds of a run without
    /// ranges, and of the tests' single-world rollouts.
    pub fn one(
        scenario: &Scenario,
        site: &Arc<Site>,
        shield: Option<Arc<Shield>>,
        seed: u64,
        envs: usize,
    ) -> Worlds {
        Worlds {
            buildings: vec![Building {
                scenario: scenario.clone(),
                site: site.clone(),
                shield,
                cameras: scenario_cameras(scenario, &site.map),
            }],
            robots: Span::one(scenario.robots.count),
            own_share: 0.0,
            seed,
            envs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The own map is the last building, drawn at about its share; without a share the draws
    /// are the range-only formula of older runs (so their logs stay as they were).
    #[test]
    fn own_map_share_draws_the_deployment_building_at_its_share() {
        let sc = Scenario::default();
        let own = Arc::new(Site::generate(&sc).unwrap());
        let range = TrainConfig {
            map_seeds: Some(Span { lo: 100, hi: 101 }),
            robots: Span { lo: 2, hi: 8 },
            ..TrainConfig::default()
        };
        let with = TrainConfig {
            own_map_share: 0.5,
            ..range.clone()
        };
        with.validate().unwrap();
        let a = Worlds::new(&range, &sc, &own).unwrap();
        let b = Worlds::new(&with, &sc, &own).unwrap();
        assert_eq!(a.buildings.len(), 2);
        assert_eq!(b.buildings.len(), 3);
        assert!(
            Arc::ptr_eq(&b.buildings[2].site, &own),
            "own map last, shared"
        );
        assert_eq!(b.buildings[0].scenario.map.seed, 100);
        let mut own_draws = 0;
        for ep in 0..500u64 {
            let d = a.draw(3, ep);
            let mut rng = substream(range.seed, "train.world", ep * 8 + 3);
            assert_eq!(
                d.building as u64,
                rng.next_u64() % 2,
                "range-only draw unchanged"
            );
            let e = b.draw(3, ep);
            assert!(e.building < 3 && (2..=8).contains(&e.robots));
            own_draws += usize::from(e.building == 2);
        }
        assert!(
            (200..=300).contains(&own_draws),
            "{own_draws} of 500 on the own map"
        );
        let bad = TrainConfig {
            own_map_share: 0.5,
            ..TrainConfig::default()
        };
        assert!(bad.validate().is_err(), "a share needs a range");
    }
}

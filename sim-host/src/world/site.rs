//! A [`Site`]: one map plus everything precomputed for it, shared by many worlds (behind an
//! `Arc`, across threads).
use crate::humans::HumanModel;
use crate::map::{generate, Map, MapError};
use crate::scenario::Scenario;
use cisense_runtime::ZoneMap;
use std::fmt;
use std::sync::Arc;

/// Why a site or world could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldError {
    /// The map generator failed.
    Map(MapError),
    /// A room has no cell with the human wall buffer in the main free region.
    NoGoals {
        /// Room index.
        room: usize,
    },
    /// The world's scenario differs from the site's in a key the site precomputed from.
    SiteMismatch(&'static str),
    /// No free start cell with the robot's clearance.
    NoStart,
    /// A fixed camera pose is not finite.
    FixedCamera(usize),
}

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Map(e) => write!(f, "map: {e}"),
            Self::NoGoals { room } => write!(
                f,
                "room {room} has no free cell with the humans' wall buffer (humans.wall_buffer)"
            ),
            Self::SiteMismatch(k) => write!(
                f,
                "scenario key `{k}` differs from the one the site was built with"
            ),
            Self::NoStart => write!(f, "no free start cell with the robot's radius"),
            Self::FixedCamera(i) => write!(f, "fixed camera {i} has a non-finite pose"),
        }
    }
}

impl std::error::Error for WorldError {}

impl From<MapError> for WorldError {
    fn from(e: MapError) -> Self {
        WorldError::Map(e)
    }
}

/// The map and what is precomputed per (map, scenario): the zone lookup, the human model
/// (room chain, goal points, routes cache).
///
/// Worlds built from one site may differ in every scenario key except those the site depends
/// on: `map.*` and `humans.{stay_probability, transition_concentration, skew_zone, skew_factor,
/// wall_buffer, goals_per_room}`. So one site serves every team size, the Sparse/Crowded
/// populations and Long Dwell; Skewed needs its own.
#[derive(Debug)]
pub struct Site {
    /// The scenario the site was built from.
    pub scenario: Scenario,
    /// The building.
    pub map: Arc<Map>,
    /// The runtime's zone lookup of the map.
    pub zone_map: ZoneMap,
    /// Human goal points, room chain and route cache.
    pub humans: HumanModel,
}

impl Site {
    /// Generates the map of `scenario.map` and precomputes the site.
    pub fn generate(scenario: &Scenario) -> Result<Arc<Site>, WorldError> {
        let map = generate(&scenario.map)?;
        Ok(Arc::new(Site::new(scenario, Arc::new(map))?))
    }

    /// A site for an existing map (which must be `scenario.map`'s).
    pub fn new(scenario: &Scenario, map: Arc<Map>) -> Result<Site, WorldError> {
        let humans = HumanModel::new(&map, scenario.map.seed, &scenario.humans)
            .map_err(|room| WorldError::NoGoals { room })?;
        Ok(Site {
            scenario: scenario.clone(),
            zone_map: map.zone_map(),
            map,
            humans,
        })
    }

    /// Checks that a world's scenario agrees with the site on every key the site depends on.
    pub fn check(&self, s: &Scenario) -> Result<(), WorldError> {
        let (a, b) = (&self.scenario.humans, &s.humans);
        let keys: [(&'static str, bool); 7] = [
            ("map", self.scenario.map == s.map),
            (
                "humans.stay_probability",
                a.stay_probability == b.stay_probability,
            ),
            (
                "humans.transition_concentration",
                a.transition_concentration == b.transition_concentration,
            ),
            ("humans.skew_zone", a.skew_zone == b.skew_zone),
            ("humans.skew_factor", a.skew_factor == b.skew_factor),
            ("humans.wall_buffer", a.wall_buffer == b.wall_buffer),
            (
                "humans.goals_per_room",
                a.goals_per_room == b.goals_per_room,
            ),
        ];
        match keys.iter().find(|(_, ok)| !ok) {
            Some((k, _)) => Err(WorldError::SiteMismatch(k)),
            None => Ok(()),
        }
    }

    /// This site for another scenario that builds the same map and human model (only keys
    /// outside [`Site::check`]'s list differ: robots, fixed cameras, horizon, …). The map and
    /// the route cache are shared, so computed routes are not computed again.
    pub fn with_scenario(&self, s: &Scenario) -> Result<Site, WorldError> {
        self.check(s)?;
        Ok(Site {
            scenario: s.clone(),
            map: Arc::clone(&self.map),
            zone_map: self.zone_map.clone(),
            humans: self.humans.clone(),
        })
    }

    /// Computes every human route now (in parallel); otherwise they are computed on first use.
    pub fn warm_routes(&self) {
        self.humans.routes.warm(&self.map.grid);
    }
}

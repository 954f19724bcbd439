//! Planners: what drives the robots. One trait fits decentralised policies (which read only
//! their own [`Frame`]s) and centralised classical planners (which may read the true robot
//! poses and the map).
//!
//! ## Contract
//!
//! * [`Planner::reset`] is called once per episode, before the first [`Planner::act`], with the
//!   map, scenario, initial robot poses, fixed cameras and the episode seed. A planner draws any
//!   randomness from `crate::scenario::rng::stream(ctx.seed, "planner.<name>")`.
//! * [`Planner::act`] is called at every step `t = 0, 1, …, T−1` with the observation of step
//!   `t` and writes one [`Command`] per robot into `out` (`out.len() == robots`; it arrives
//!   filled with [`Command::STILL`]). The world applies the commands to go from `t` to `t + 1`.
//! * A [`Command::Continuous`] is clamped to `[0, robots.max_speed]` and the scenario's turn
//!   range, then goes through the same low-level controller as a discrete action
//!   ([`crate::robots::Kinematics`]). Planners never move robots directly.
//! * Planners never see ground truth about humans; `Observation::robots` (true robot poses) is
//!   for centralised baselines, which would have localisation anyway.
//!
//! To add a planner: a module here (`pub mod fc;` …) and a line in [`by_name`].
pub mod fc;
pub mod marl;
pub mod mcpp;
pub mod nav;
pub mod pm;
pub mod shield;
pub mod ws;
pub mod wsd;

use crate::map::Map;
use crate::robots::RobotState;
use crate::scenario::rng::{stream, Rng};
use crate::scenario::Scenario;
use crate::sensors::camera::Pose;
use crate::world::Site;
use cisense_runtime::action::JOINT;
use cisense_runtime::{Action, Frame};
use rand_core::RngCore;

/// One robot's command for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// A discrete action of the paper's 3 × 3 set (indices into the scenario's speeds and
    /// turn rates).
    Discrete(Action),
    /// A continuous command, clamped to the scenario's limits.
    Continuous {
        /// Commanded speed, m/s.
        v_cmd: f64,
        /// Commanded turn rate, rad/s.
        delta_cmd: f64,
    },
}

impl Command {
    /// Stand still, no turn.
    pub const STILL: Command = Command::Discrete(Action::STILL);
}

/// What a planner is told once per episode.
pub struct EpisodeContext<'a> {
    /// The building.
    pub map: &'a Map,
    /// Everything precomputed for the map (goal points, routes, zones).
    pub site: &'a Site,
    /// The world's scenario (robot count, limits, sensors).
    pub scenario: &'a Scenario,
    /// Initial robot states.
    pub robots: &'a [RobotState],
    /// Fixed camera poses of this world.
    pub fixed_cameras: &'a [Pose],
    /// The episode seed.
    pub seed: u64,
}

/// What a planner sees at one step.
pub struct Observation<'a> {
    /// Step number `t`.
    pub step: u32,
    /// One frame per robot (ego pose, LiDAR, noisy detections).
    pub frames: &'a [Frame],
    /// True robot states (for centralised planners).
    pub robots: &'a [RobotState],
    /// The building.
    pub map: &'a Map,
    /// The world's scenario.
    pub scenario: &'a Scenario,
}

/// A planner drives all robots of a team.
pub trait Planner: Send {
    /// Short name (`random`, `still`, `fc`, …).
    fn name(&self) -> &str;
    /// Starts an episode.
    fn reset(&mut self, ctx: &EpisodeContext);
    /// Chooses this step's commands, one per robot.
    fn act(&mut self, obs: &Observation, out: &mut [Command]);
    /// Routes the planner intends to follow, for pictures (default: none).
    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        vec![]
    }
}

/// Every robot picks one of the 9 joint actions uniformly at random each step
/// (stream `"planner.random"` of the episode seed).
#[derive(Debug)]
pub struct RandomPlanner {
    rng: Rng,
}

impl Default for RandomPlanner {
    fn default() -> Self {
        RandomPlanner {
            rng: stream(0, "planner.random"),
        }
    }
}

impl Planner for RandomPlanner {
    fn name(&self) -> &str {
        "random"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.rng = stream(ctx.seed, "planner.random");
    }
    fn act(&mut self, _obs: &Observation, out: &mut [Command]) {
        for c in out {
            let j = (self.rng.next_u32() % JOINT as u32) as u8;
            *c = Action::from_joint(j).map_or(Command::STILL, Command::Discrete);
        }
    }
}

/// Robots stand still (a lower bound on mobility: the team is a set of fixed cameras at the
/// random start poses).
#[derive(Debug, Default)]
pub struct StillPlanner;

impl Planner for StillPlanner {
    fn name(&self) -> &str {
        "still"
    }
    fn reset(&mut self, _ctx: &EpisodeContext) {}
    fn act(&mut self, _obs: &Observation, out: &mut [Command]) {
        out.fill(Command::STILL);
    }
}

/// Names accepted by [`by_name`].
pub const NAMES: &[&str] = &["random", "still"];

/// A planner by name, or `None`.
pub fn by_name(name: &str) -> Option<Box<dyn Planner>> {
    match name {
        "random" => Some(Box::new(RandomPlanner::default())),
        "still" => Some(Box::new(StillPlanner)),
        _ => None,
    }
}

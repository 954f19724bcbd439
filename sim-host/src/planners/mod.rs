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
//! To add a planner: a module here (`pub mod fc;` …) and a method in the one registry,
//! `crate::eval::methods` (its name, team and constructor), which `cisense eval`, `cisense run`,
//! HIL and the trainer's `compare` all read.
pub mod fc;
pub mod goal_search;
pub mod landmarks;
pub mod marl;
pub mod mcpp;
pub mod nav;
pub mod pm;
pub mod sf;
pub mod shield;
pub mod ws;
pub mod wsd;

pub use crate::robots::Command;
pub use crate::world::{EpisodeContext, Observation};

use crate::scenario::rng::{stream, Rng};
use cisense_runtime::action::JOINT;
use cisense_runtime::Action;
use rand_core::RngCore;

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

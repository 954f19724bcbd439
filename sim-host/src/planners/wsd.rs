//! WS-D — waypoint sampling restricted to the learned policy's action set: WS's goals, routes
//! and pure-pursuit follower ([`super::ws`]), with each continuous command turned into one of
//! the 3 × 3 discrete actions by a rule that keeps the robot moving and off the walls.
//!
//! Why it exists: WS steers with continuous commands; rounding them to the nearest discrete
//! action loses most of what makes WS good (main-suite seeds, n = 5, 8 episodes: tracking
//! 4.66 m continuous vs 6.19 m rounded — the follower asks for < 0.5 m/s in turns, which rounds
//! to a stop, and robots touch walls on 7 % of steps). WS-D is the discrete counterpart; WS-DC
//! ([`WsdPlanner::coordinated`]) adds WS-C's coordinated waypoints; and
//! [`WsdPlanner::intent_teacher`] — WS-DC that gives a robot found off its track a new goal
//! ahead of it — is the behaviour-cloning teacher of the shipped policy (`weights/`,
//! `warmstart.rs`): it labels any state a student drives into (DAgger), not only its own.
//!
//! Discretisation: the turn is the discrete rate nearest the follower's; the speed is rounded
//! *up* (0 only when the follower asks for < 0.05 m/s, 1 m/s up to 1.2 m/s, else 2 m/s), then
//! lowered until the robot's own kinematics ([`Kinematics`]), holding that action one step and
//! then braking, stay clear of walls; if no speed is clear, the turn is tried at each rate.
use super::shield::safe;
use super::ws::{WsPlanner, WsSite};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::map::Grid;
use crate::robots::{Kinematics, RobotState};
use cisense_runtime::action::{Action, TURNS};
use std::sync::Arc;

/// Distance from its track (m) beyond which the teacher gives a robot a new goal.
pub const REPLAN: f64 = 1.5;

/// The discrete-action waypoint-sampling planner.
pub struct WsdPlanner {
    ws: WsPlanner,
    kin: Option<Kinematics>,
    map: Arc<crate::map::Map>,
    buf: Vec<Command>,
}

impl WsdPlanner {
    /// WS-D as a baseline (WS's routes, discrete actions).
    pub fn new(site: Arc<WsSite>) -> WsdPlanner {
        WsdPlanner {
            map: site.map.clone(),
            ws: WsPlanner::new(site),
            kin: None,
            buf: vec![],
        }
    }

    /// WS-DC: WS-D with coordinated waypoint selection ([`WsPlanner::coordinated`]).
    pub fn coordinated(site: Arc<WsSite>) -> WsdPlanner {
        WsdPlanner {
            map: site.map.clone(),
            ws: WsPlanner::new(site).coordinated(),
            kin: None,
            buf: vec![],
        }
    }

    /// WS-DC as a teacher whose goals follow the student's intent
    /// ([`WsPlanner::following_intent`] beyond [`REPLAN`] m off the track).
    pub fn intent_teacher(site: Arc<WsSite>) -> WsdPlanner {
        WsdPlanner {
            map: site.map.clone(),
            ws: WsPlanner::new(site).coordinated().following_intent(REPLAN),
            kin: None,
            buf: vec![],
        }
    }
}

/// The discrete action for a continuous command `(v, δ)` at state `s` (see the module docs).
pub fn discretise(kin: &Kinematics, grid: &Grid, s: RobotState, v: f64, delta: f64) -> Action {
    let turn = crate::robots::nearest_index(&kin.turn_rates, delta);
    let speed = if v < 0.05 {
        0
    } else if v <= 1.2 {
        1
    } else {
        2
    };
    let mut turns = vec![turn];
    turns.extend((0..TURNS).filter(|&t| t != turn));
    for &t in &turns {
        for sp in (1..=speed).rev() {
            if let Ok(a) = Action::new(sp as u8, t as u8) {
                if safe(kin, grid, s, a) {
                    return a;
                }
            }
        }
    }
    Action::new(0, turn as u8).unwrap_or(Action::STILL)
}

impl Planner for WsdPlanner {
    fn name(&self) -> &str {
        "wsd"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.kin = Some(Kinematics::new(
            &ctx.scenario.robots,
            ctx.scenario.episode.dt,
        ));
        self.ws.reset(ctx);
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let Some(kin) = self.kin else {
            return;
        };
        self.buf.clear();
        self.buf.resize(out.len(), Command::STILL);
        self.ws.act(obs, &mut self.buf);
        let grid = &self.map.grid;
        for ((o, c), s) in out.iter_mut().zip(&self.buf).zip(obs.robots) {
            let (v, d) = kin.resolve(c);
            *o = Command::Discrete(discretise(&kin, grid, *s, v, d));
        }
    }

    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        self.ws.planned_paths()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{run_episode, Env, EpisodeOptions, Sensing};
    use crate::math;
    use crate::scenario::Scenario;
    use crate::world::Site;

    /// WS-D on the canonical building keeps its robots off the walls and moving, and reaches
    /// goals: a behaviour check, not a score.
    #[test]
    fn drives_without_touching_walls() {
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let ws = Arc::new(WsSite::new(&site));
        let mut env = Env::new(&sc, site.clone(), 7, vec![], Sensing::Team).unwrap();
        let mut p = WsdPlanner::new(ws);
        let opts = EpisodeOptions {
            steps: Some(150),
            skip_validation: false,
            planner_seed: None,
        };
        let start: Vec<(f64, f64)> = env.world().robots().iter().map(|r| (r.x, r.y)).collect();
        run_episode(&mut env, &mut p, &opts).unwrap();
        let moved = env
            .world()
            .robots()
            .iter()
            .zip(&start)
            .filter(|(r, s)| math::hypot(r.x - s.0, r.y - s.1) > 3.0)
            .count();
        assert!(moved >= 4, "only {moved} robots moved > 3 m");
        assert!(env.world().robots().iter().all(|r| !r.contact));
    }

    /// The teacher labels states it did not drive to: with half of all steps taken by random
    /// actions (a DAgger mixture), its own steps still bring every robot across the building
    /// (each visits ≥ 2 zones).
    #[test]
    fn teacher_recovers_from_foreign_actions() {
        use crate::planners::RandomPlanner;
        use crate::scenario::rng::substream;
        use rand_core::RngCore;
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let mut env = Env::new(&sc, site.clone(), 11, vec![], Sensing::Team).unwrap();
        let mut teacher = WsdPlanner::intent_teacher(Arc::new(WsSite::new(&site)));
        let mut random = RandomPlanner::default();
        let ctx = env.episode_context();
        teacher.reset(&ctx);
        random.reset(&ctx);
        let n = env.world().robots().len();
        let mut coin = substream(11, "test.coin", 0);
        let mut zones: Vec<std::collections::BTreeSet<Option<u8>>> = vec![Default::default(); n];
        let (mut mine, mut foreign) = (vec![Command::STILL; n], vec![Command::STILL; n]);
        for _ in 0..300 {
            let obs = env.observation();
            teacher.act(&obs, &mut mine);
            random.act(&obs, &mut foreign);
            let cmds: Vec<Command> = (0..n)
                .map(|i| {
                    if coin.next_u64() % 2 == 0 {
                        mine[i]
                    } else {
                        foreign[i]
                    }
                })
                .collect();
            for (i, r) in obs.robots.iter().enumerate() {
                zones[i].insert(site.zone_map.zone_of(r.x as f32, r.y as f32));
            }
            env.step(&cmds).unwrap();
        }
        for (i, z) in zones.iter().enumerate() {
            assert!(z.len() >= 2, "robot {i} saw only {z:?}");
        }
    }
}

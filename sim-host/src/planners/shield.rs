//! The wall shield: a robot's local collision check between its policy and its wheels.
//!
//! A learned policy chooses among 9 discrete actions from LiDAR and memory; it has no notion
//! of the wall-contact rule the world enforces, and the shipped one drives into walls on ≈ 4 %
//! of robot-steps (each contact stops the robot dead; `examples/behaviour.rs` counts them).
//! The baselines never touch a wall: they plan on the building map. The shield gives the policy
//! the same map knowledge for one purpose only — safety — as a robot's navigation stack would:
//!
//! * an action is **safe** when holding it for one step and then braking for three keeps the
//!   robot clear of walls under the world's own kinematics and contact rule
//!   ([`Kinematics::step`] on the map's [`Grid`]) — the check the discrete WS teacher uses;
//! * [`Shield::choose`] keeps the policy's greedy action when it is safe (then the shielded
//!   policy *is* the policy), otherwise takes the safe joint action with the highest joint
//!   logit (speed logit + turn logit: the most likely safe action under the policy's two
//!   heads), and stands still when none is safe.
//!
//! The state the shield predicts from is the robot's own frame (pose and speed, precise from
//! localisation), not the world's truth, so a shielded robot uses only its own observation,
//! its team's messages and the building map. It is not learned and not in the weight blob;
//! the policy was trained without it.
use super::Command;
use crate::map::Grid;
use crate::robots::{Kinematics, RobotState};
use crate::scenario::Scenario;
use cisense_runtime::action::{SPEEDS, TURNS};
use cisense_runtime::policy::QLogits;
use cisense_runtime::{Action, Frame};

/// Steps of braking after the held action that must stay clear too (stopping distance from
/// 2 m/s at 1 m/s² with Δt = 1 s is two steps; one more for margin).
pub const BRAKE_STEPS: usize = 3;

/// The shield of one scenario (its kinematics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shield {
    kin: Kinematics,
}

impl Shield {
    /// The shield for a scenario's robots.
    pub fn new(scenario: &Scenario) -> Shield {
        Shield {
            kin: Kinematics::new(&scenario.robots, scenario.episode.dt),
        }
    }

    /// Whether holding `a` for one step and then braking keeps a robot in state `s` clear of
    /// walls.
    pub fn safe(&self, grid: &Grid, s: RobotState, a: Action) -> bool {
        safe(&self.kin, grid, s, a)
    }

    /// The action to execute for a robot whose frame is `f`, given its quantised policy's
    /// logits.
    pub fn choose(&self, grid: &Grid, f: &Frame, logits: &QLogits) -> Action {
        self.choose_by(
            grid,
            f,
            &logits.speed.map(i64::from),
            &logits.turn.map(i64::from),
        )
    }

    /// [`Self::choose`] for any head scores (the float reference's logits, or the integer
    /// ones widened so their sums cannot overflow). The greedy action is each head's first
    /// maximum, as the runtime's argmax.
    pub fn choose_by<T>(
        &self,
        grid: &Grid,
        f: &Frame,
        speed: &[T; SPEEDS],
        turn: &[T; TURNS],
    ) -> Action
    where
        T: Copy + PartialOrd + core::ops::Add<Output = T>,
    {
        let first_max = |v: &[T]| {
            let mut best = 0usize;
            for (i, x) in v.iter().enumerate() {
                if v.get(best).is_some_and(|b| *x > *b) {
                    best = i;
                }
            }
            best
        };
        let s = state_of(f);
        let greedy =
            Action::new(first_max(speed) as u8, first_max(turn) as u8).unwrap_or(Action::STILL);
        if self.safe(grid, s, greedy) {
            return greedy;
        }
        // Joint actions by joint score, highest first; ties in (speed, turn) index order, the
        // order the greedy argmax breaks its ties in (the sort is stable).
        let mut joint: Vec<(T, Action)> = Vec::with_capacity(SPEEDS * TURNS);
        for (si, &sv) in speed.iter().enumerate() {
            for (ti, &tv) in turn.iter().enumerate() {
                if let Ok(a) = Action::new(si as u8, ti as u8) {
                    joint.push((sv + tv, a));
                }
            }
        }
        joint.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(core::cmp::Ordering::Equal));
        joint
            .iter()
            .map(|&(_, a)| a)
            .find(|&a| a != greedy && self.safe(grid, s, a))
            .unwrap_or(Action::STILL)
    }
}

/// The robot state a frame describes (pose and speed; no contact yet).
pub fn state_of(f: &Frame) -> RobotState {
    RobotState {
        x: f64::from(f.x),
        y: f64::from(f.y),
        theta: f64::from(f.heading).rem_euclid(std::f64::consts::TAU),
        v: f64::from(f.speed),
        contact: false,
    }
}

/// Whether holding `a` for one step and then braking for [`BRAKE_STEPS`] keeps the robot
/// clear of walls (the world's step, so the world's contact rule).
pub fn safe(kin: &Kinematics, grid: &Grid, s: RobotState, a: Action) -> bool {
    let mut s = s;
    let (v, d) = kin.resolve(&Command::Discrete(a));
    kin.step(&mut s, v, d, grid);
    let (b, _) = kin.resolve(&Command::STILL);
    for _ in 0..BRAKE_STEPS {
        if s.contact {
            return false;
        }
        kin.step(&mut s, b, 0.0, grid);
    }
    !s.contact
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Site, World};

    fn logits(speed: [i32; 3], turn: [i32; 3]) -> QLogits {
        QLogits { speed, turn }
    }

    /// The default site and a frame of a robot heading east at 2 m/s with `gap` metres of free
    /// travel before its disc touches a wall (found from the robots' start positions).
    fn facing_wall(gap: f64) -> (std::sync::Arc<Site>, Frame) {
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let w = World::new(&sc, site.clone(), 3, vec![]).unwrap();
        let grid = &site.map.grid;
        let clear = |x: f64, y: f64| grid.wall_distance(x, y) >= sc.robots.radius;
        for r in w.robots() {
            let mut x = r.x;
            while clear(x + 0.05, r.y) {
                x += 0.05;
            }
            let x0 = x - gap;
            if x0 >= r.x && clear(x0, r.y) {
                let f = Frame {
                    x: x0 as f32,
                    y: r.y as f32,
                    heading: 0.0,
                    speed: 2.0,
                    ..Frame::default()
                };
                return (site, f);
            }
        }
        panic!("no robot start with {gap} m of free travel east");
    }

    #[test]
    fn a_safe_greedy_action_is_kept() {
        let sc = Scenario::default();
        let (site, mut f) = facing_wall(2.5);
        let grid = &site.map.grid;
        let sh = Shield::new(&sc);
        // At rest, "stop, no turn" moves nowhere: safe, so the shield keeps it.
        f.speed = 0.0;
        let l = logits([9, 1, 0], [0, 5, 0]);
        assert!(sh.safe(grid, state_of(&f), l.greedy()));
        assert_eq!(sh.choose(grid, &f, &l), l.greedy());
        // At rest 2.5 m from the wall, 1 m/s straight (then braking) stays clear: kept.
        let l = logits([0, 9, 1], [0, 5, 0]);
        assert_eq!(l.greedy(), Action::new(1, 1).unwrap());
        assert_eq!(sh.choose(grid, &f, &l), l.greedy());
    }

    #[test]
    fn full_speed_into_a_wall_is_replaced_by_a_safe_action() {
        let sc = Scenario::default();
        let (site, f) = facing_wall(2.5);
        let grid = &site.map.grid;
        let sh = Shield::new(&sc);
        // The policy wants 2 m/s straight on, 2.5 m before the wall at 2 m/s: that hits it.
        let l = logits([0, 3, 9], [0, 9, 2]);
        let g = l.greedy();
        assert_eq!(g, Action::new(2, 1).unwrap());
        assert!(!sh.safe(grid, state_of(&f), g));
        let a = sh.choose(grid, &f, &l);
        assert_ne!(a, g);
        assert!(a == Action::STILL || sh.safe(grid, state_of(&f), a));
        // And the world agrees: executing the shield's action and braking never touches.
        let kin = Kinematics::new(&sc.robots, sc.episode.dt);
        let mut s = state_of(&f);
        let (v, d) = kin.resolve(&Command::Discrete(a));
        kin.step(&mut s, v, d, grid);
        if a != Action::STILL {
            assert!(!s.contact);
        }
    }

    #[test]
    fn the_replacement_is_the_most_likely_safe_action() {
        let sc = Scenario::default();
        let (site, f) = facing_wall(2.5);
        let grid = &site.map.grid;
        let sh = Shield::new(&sc);
        let l = logits([1, 7, 9], [3, 9, 5]);
        let a = sh.choose(grid, &f, &l);
        let s = state_of(&f);
        let score = |a: Action| {
            l.speed[a.speed_index() as usize] as i64 + l.turn[a.turn_index() as usize] as i64
        };
        for si in 0..3u8 {
            for ti in 0..3u8 {
                let b = Action::new(si, ti).unwrap();
                if b != l.greedy() && sh.safe(grid, s, b) {
                    assert!(score(b) <= score(a), "{b:?} scores above the choice {a:?}");
                }
            }
        }
    }
}

//! The robots: the paper's unicycle with a rate-limited speed controller, and wall contact.
//!
//! One step of `Δt` from state `(p_t, θ_t, v_t)` under command `(v_cmd, δ_cmd)` (paper,
//! "Transition"):
//!
//! ```text
//! θ_{t+1} = θ_t + δ_cmd · Δt                      (then wrapped to [0, 2π))
//! p_{t+1} = p_t + v_t · (cos θ_t, sin θ_t) · Δt   (uses v_t and θ_t, before the update)
//! v_{t+1} = clamp(v_t + clamp(v_cmd − v_t, ±max_accel · Δt), 0, max_speed)
//! ```
//!
//! **Wall contact.** The robot is a disc of radius `robots.radius`, the walls are the closed
//! squares of the wall cells (and everything outside the grid). If the disc swept along the
//! straight move `p_t → p_{t+1}` would come closer than the radius to a wall, the robot stops at
//! the last clear point of the move — where the disc first touches the wall, computed exactly
//! ([`Grid::disc_contact`]) — its speed is set to 0 and `contact` is set for that step; the
//! heading is still updated. A disc already overlapping a wall (never from a valid start) may
//! move out of it but not deeper. Robots do not collide with each other or with humans (the paper's
//! model has no such contacts either).
//!
//! **Commands.** A [`Command::Discrete`] action indexes the scenario's
//! `robots.speeds` × `robots.turn_rates`; a continuous command is clamped to
//! `[0, max_speed] × [min turn_rate, max turn_rate]` and goes through the same controller.
use crate::map::Grid;
use crate::math;
use crate::scenario::RobotConfig;
use crate::sensors::camera::Pose;
use cisense_runtime::Action;
use std::f64::consts::TAU;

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

/// Index of the value nearest `x` (the first on ties; 0 for none or a NaN `x`).
pub fn nearest_index(values: &[f64], x: f64) -> usize {
    (0..values.len())
        .min_by(|&a, &b| (values[a] - x).abs().total_cmp(&(values[b] - x).abs()))
        .unwrap_or(0)
}

/// One robot's true state.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RobotState {
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading, radians in `[0, 2π)`.
    pub theta: f64,
    /// Linear speed, m/s.
    pub v: f64,
    /// Whether the last step ended in wall contact.
    pub contact: bool,
}

impl RobotState {
    /// The pose.
    pub fn pose(&self) -> Pose {
        Pose {
            x: self.x,
            y: self.y,
            theta: self.theta,
        }
    }
}

/// The kinematic model and controller of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Δt, seconds.
    pub dt: f64,
    /// Speed commands of the discrete action, m/s.
    pub speeds: [f64; 3],
    /// Turn-rate commands of the discrete action, rad/s.
    pub turn_rates: [f64; 3],
    /// Largest speed, m/s.
    pub max_speed: f64,
    /// Largest |Δv| per second, m/s².
    pub max_accel: f64,
    /// Disc radius kept clear of walls, metres.
    pub radius: f64,
}

impl Kinematics {
    /// From the scenario.
    pub fn new(cfg: &RobotConfig, dt: f64) -> Kinematics {
        Kinematics {
            dt,
            speeds: cfg.speeds,
            turn_rates: cfg.turn_rates,
            max_speed: cfg.max_speed,
            max_accel: cfg.max_accel,
            radius: cfg.radius,
        }
    }

    /// `(v_cmd, δ_cmd)` of a command, clamped to the scenario's limits.
    pub fn resolve(&self, c: &Command) -> (f64, f64) {
        let lo = self
            .turn_rates
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .turn_rates
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let (v, d) = match c {
            Command::Discrete(a) => (
                self.speeds[a.speed_index() as usize],
                self.turn_rates[a.turn_index() as usize],
            ),
            Command::Continuous { v_cmd, delta_cmd } => (*v_cmd, *delta_cmd),
        };
        let v = if v.is_finite() { v } else { 0.0 };
        let d = if d.is_finite() { d } else { 0.0 };
        (v.clamp(0.0, self.max_speed), d.clamp(lo, hi))
    }

    /// One step of the unicycle under `(v_cmd, δ_cmd)` (already resolved), with wall contact.
    pub fn step(&self, s: &mut RobotState, v_cmd: f64, delta_cmd: f64, grid: &Grid) {
        let dt = self.dt;
        let (sin, cos) = math::sin_cos(s.theta);
        let a = (s.x, s.y);
        let b = (s.x + s.v * cos * dt, s.y + s.v * sin * dt);
        let dv = (v_cmd - s.v).clamp(-self.max_accel * dt, self.max_accel * dt);
        let mut v_next = (s.v + dv).clamp(0.0, self.max_speed);
        let len = s.v * dt;
        // Fast path: wall distance (between cell centres, stored in f32) is 1-Lipschitz, and a
        // point lies within √2·cell/2 of its cell's centre as a wall cell's square does of its
        // centre, so every point of the move keeps at least wd(a) − len − √2·cell from walls.
        let far = grid.wall_distance(a.0, a.1) - len - std::f64::consts::SQRT_2 * grid.cell - 1e-3
            >= self.radius;
        let hit = if far {
            None
        } else {
            grid.disc_contact(a, b, self.radius)
        };
        s.contact = hit.is_some();
        match hit {
            None => (s.x, s.y) = b,
            Some(t) => {
                s.x = a.0 + t * (b.0 - a.0);
                s.y = a.1 + t * (b.1 - a.1);
                v_next = 0.0;
            }
        }
        s.v = v_next;
        s.theta = (s.theta + delta_cmd * dt).rem_euclid(TAU);
        if s.theta >= TAU {
            s.theta = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use cisense_runtime::Action;
    use std::f64::consts::FRAC_PI_8;

    /// 20 × 10 m, walls one cell thick all round.
    fn boxed() -> Grid {
        let (nx, ny) = (80usize, 40usize);
        let free = (0..nx * ny)
            .map(|i| {
                let (ix, iy) = (i % nx, i / nx);
                ix > 0 && iy > 0 && ix < nx - 1 && iy < ny - 1
            })
            .collect();
        Grid::from_free(nx, ny, 0.25, free)
    }

    fn kin() -> Kinematics {
        let s = Scenario::default();
        Kinematics::new(&s.robots, s.episode.dt)
    }

    #[test]
    fn unicycle_matches_the_paper() {
        let g = boxed();
        let k = kin();
        let mut s = RobotState {
            x: 5.0,
            y: 5.0,
            theta: 0.3,
            v: 1.5,
            contact: false,
        };
        let (v, d) = k.resolve(&Command::Discrete(Action::new(2, 2).unwrap()));
        assert_eq!((v, d), (2.0, FRAC_PI_8));
        k.step(&mut s, v, d, &g);
        // p uses v_t and θ_t before the update; θ adds δ·Δt; v moves toward v_cmd by ≤ 1 m/s.
        assert!((s.x - (5.0 + 1.5 * math::cos(0.3f64))).abs() < 1e-12);
        assert!((s.y - (5.0 + 1.5 * math::sin(0.3f64))).abs() < 1e-12);
        assert!((s.theta - (0.3 + FRAC_PI_8)).abs() < 1e-12);
        assert_eq!(s.v, 2.0);
        assert!(!s.contact);
        // Braking is rate-limited too: 2 → 1 → 0.
        let (v, d) = k.resolve(&Command::STILL);
        let before = s;
        k.step(&mut s, v, d, &g);
        assert_eq!(s.v, 1.0);
        assert!((s.x - (before.x + 2.0 * math::cos(before.theta))).abs() < 1e-12);
        k.step(&mut s, v, d, &g);
        assert_eq!(s.v, 0.0);
        // Heading wraps into [0, 2π).
        let mut t = RobotState {
            theta: 6.2,
            v: 0.0,
            ..s
        };
        k.step(&mut t, 0.0, FRAC_PI_8, &g);
        assert!((t.theta - (6.2 + FRAC_PI_8 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn continuous_commands_are_clamped() {
        let k = kin();
        let c = Command::Continuous {
            v_cmd: 7.0,
            delta_cmd: -3.0,
        };
        assert_eq!(k.resolve(&c), (2.0, -FRAC_PI_8));
        let c = Command::Continuous {
            v_cmd: f64::NAN,
            delta_cmd: 0.1,
        };
        assert_eq!(k.resolve(&c), (0.0, 0.1));
    }

    #[test]
    fn wall_contact_stops_at_the_last_clear_point() {
        let g = boxed();
        let k = kin();
        // 0.6 m from the right wall's face (x = 19.75), driving into it at 2 m/s.
        let mut s = RobotState {
            x: 19.15,
            y: 5.0,
            theta: 0.0,
            v: 2.0,
            contact: false,
        };
        k.step(&mut s, 2.0, FRAC_PI_8, &g);
        assert!(s.contact);
        assert_eq!(s.v, 0.0);
        assert!((s.theta - FRAC_PI_8).abs() < 1e-12, "heading still updated");
        assert_eq!(s.y, 5.0);
        assert!(
            s.x > 19.15 && s.x < 19.75,
            "stopped between start and wall: {}",
            s.x
        );
        assert!(g.wall_distance(s.x, s.y) >= k.radius);
        // Never through a wall, whatever the commands.
        let mut rng = crate::scenario::rng::stream(4, "test.robots");
        let mut r = RobotState {
            x: 10.0,
            y: 5.0,
            theta: 0.0,
            v: 0.0,
            contact: false,
        };
        for _ in 0..5000 {
            let j = (rand_core::RngCore::next_u32(&mut rng) % 9) as u8;
            let (v, d) = k.resolve(&Command::Discrete(Action::from_joint(j).unwrap()));
            k.step(&mut r, v, d, &g);
            assert!(g.wall_distance(r.x, r.y) >= k.radius, "{r:?}");
        }
    }
}

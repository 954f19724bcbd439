//! The wall shield: the robot's collision check between its policy and its wheels.
//!
//! The policy chooses among 9 discrete actions from 16 LiDAR beams and its memory; it was never
//! told the contact rule, and a door frame between two beams surprises it (the shipped policy
//! touched a wall on ≈ 4 % of robot-steps, and each contact stops the robot dead). The shield
//! gives the robot the building's occupancy map for one purpose — safety:
//!
//! * an action is **safe** when holding it for one step and then braking for [`BRAKE_STEPS`]
//!   keeps the robot's disc clear of walls, predicted with the robot's kinematics
//!   ([`Kinematics`]: the paper's unicycle with a rate-limited speed, positions moved with the
//!   speed and heading *before* the update) from its own frame (pose and speed);
//! * [`Shield::choose`] keeps the policy's greedy action when it is safe (so the shielded
//!   policy *is* the policy there), otherwise takes the safe joint action with the highest joint
//!   logit (speed logit + turn logit: the most likely safe action under the two heads), and
//!   stops when none is safe.
//!
//! The clearance rule is the simulator's: a point is clear when its cell is free and no wall
//! cell's centre lies closer than the radius to its cell's centre (cells outside the map are
//! walls); a move is clear when every point at quarter-cell steps along it is. The map is a
//! bitmap ([`WallMap`], one bit per cell, capacity a const generic as everywhere in the crate).
//!
//! Arithmetic is `f32` with `libm`'s software `sinf`/`cosf`/`sqrtf`/`floorf`/`ceilf` — the same
//! bits on every target — and every loop is bounded (non-finite or out-of-range speeds and
//! positions are clamped or read as walls), so no input makes it panic or spin.
use crate::action::{Action, SPEEDS, TURNS};
use crate::config::MAX_MAP_BYTES;
use crate::frame::Frame;
use crate::policy::QLogits;
use core::fmt;

/// Steps of braking after the held action that must stay clear too (from 2 m/s at 1 m/s² and
/// Δt = 1 s a robot stops within two; one more for margin).
pub const BRAKE_STEPS: usize = 3;

/// Most samples along one move (a 2 m move at 0.25 m cells takes 32).
const MAX_SAMPLES: u32 = 1024;

/// Why a shield could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShieldError {
    /// `nx × ny` cells exceed the bitmap's capacity (the number of cells asked for).
    MapTooLarge(u32),
    /// The cell size is not finite and positive, or a dimension is 0.
    BadGeometry,
    /// A cell index outside the map.
    CellIndex,
    /// A bitmap of the wrong length (bytes given).
    BitsLength(u32),
    /// A kinematic constant is not finite, or a limit not positive.
    BadKinematics,
}

impl fmt::Display for ShieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MapTooLarge(n) => write!(f, "wall map of {n} cells exceeds the capacity"),
            Self::BadGeometry => write!(f, "wall map needs a positive cell size and size"),
            Self::CellIndex => write!(f, "cell index outside the wall map"),
            Self::BitsLength(n) => write!(f, "wall bitmap of {n} bytes has the wrong length"),
            Self::BadKinematics => write!(f, "kinematic constants must be finite and positive"),
        }
    }
}

/// The robot's kinematics and controller, as the shield predicts them.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Kinematics {
    /// Δt, seconds.
    pub dt: f32,
    /// Speed of each speed index, m/s.
    pub speeds: [f32; SPEEDS],
    /// Turn rate of each turn index, rad/s.
    pub turns: [f32; TURNS],
    /// Largest speed, m/s.
    pub max_speed: f32,
    /// Largest |Δv| per second, m/s².
    pub max_accel: f32,
    /// Disc radius kept clear of walls, metres.
    pub radius: f32,
}

impl Kinematics {
    /// Checked constants: all finite; Δt, the limits and the radius positive.
    pub fn new(
        dt: f32,
        speeds: [f32; SPEEDS],
        turns: [f32; TURNS],
        max_speed: f32,
        max_accel: f32,
        radius: f32,
    ) -> Result<Kinematics, ShieldError> {
        let all_finite = speeds.iter().chain(turns.iter()).all(|v| v.is_finite());
        let positive = [dt, max_speed, max_accel, radius]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0);
        if !(all_finite && positive) {
            return Err(ShieldError::BadKinematics);
        }
        Ok(Kinematics {
            dt,
            speeds,
            turns,
            max_speed,
            max_accel,
            radius,
        })
    }
}

/// The building's occupancy grid as a bitmap: bit `iy · nx + ix` (LSB first in each byte) is 1
/// for a wall cell. `B` bytes of capacity ([`MAX_MAP_BYTES`] by default).
#[derive(Clone, Debug, PartialEq)]
pub struct WallMap<const B: usize = MAX_MAP_BYTES> {
    nx: u16,
    ny: u16,
    cell: f32,
    bits: [u8; B],
}

impl<const B: usize> WallMap<B> {
    /// An all-free map of `nx × ny` cells of `cell` metres, origin at (0, 0).
    pub fn new(nx: u16, ny: u16, cell: f32) -> Result<Self, ShieldError> {
        let cells = u32::from(nx) * u32::from(ny);
        if nx == 0 || ny == 0 || !(cell.is_finite() && cell > 0.0) {
            return Err(ShieldError::BadGeometry);
        }
        if cells as usize > B * 8 {
            return Err(ShieldError::MapTooLarge(cells));
        }
        Ok(WallMap {
            nx,
            ny,
            cell,
            bits: [0; B],
        })
    }

    /// A map from a bitmap of exactly `⌈nx · ny / 8⌉` bytes.
    pub fn from_bits(nx: u16, ny: u16, cell: f32, bits: &[u8]) -> Result<Self, ShieldError> {
        let mut m = Self::new(nx, ny, cell)?;
        let n = m.used_bytes();
        let dst = m
            .bits
            .get_mut(..n)
            .ok_or(ShieldError::BitsLength(n as u32))?;
        if bits.len() != n {
            return Err(ShieldError::BitsLength(bits.len() as u32));
        }
        dst.copy_from_slice(bits);
        Ok(m)
    }

    /// Overwrites bitmap bytes `offset..offset + bits.len()` (all within `⌈nx · ny / 8⌉`).
    pub fn write_bits(&mut self, offset: usize, bits: &[u8]) -> Result<(), ShieldError> {
        let used = self.used_bytes();
        let end = offset.checked_add(bits.len()).filter(|&e| e <= used);
        let dst = end
            .and_then(|e| self.bits.get_mut(offset..e))
            .ok_or(ShieldError::BitsLength(
                offset.saturating_add(bits.len()) as u32
            ))?;
        dst.copy_from_slice(bits);
        Ok(())
    }

    /// Marks one cell as wall.
    pub fn set_wall(&mut self, ix: u16, iy: u16) -> Result<(), ShieldError> {
        if ix >= self.nx || iy >= self.ny {
            return Err(ShieldError::CellIndex);
        }
        let i = usize::from(iy) * usize::from(self.nx) + usize::from(ix);
        let byte = self.bits.get_mut(i / 8).ok_or(ShieldError::CellIndex)?;
        *byte |= 1 << (i % 8);
        Ok(())
    }

    /// The bitmap's bytes in use (`⌈nx · ny / 8⌉`).
    pub fn bits(&self) -> &[u8] {
        self.bits.get(..self.used_bytes()).unwrap_or(&[])
    }

    /// Cells along x and y, and the cell size.
    pub fn size(&self) -> (u16, u16, f32) {
        (self.nx, self.ny, self.cell)
    }

    fn used_bytes(&self) -> usize {
        (usize::from(self.nx) * usize::from(self.ny)).div_ceil(8)
    }

    /// Whether cell `(ix, iy)` is a wall; every cell outside the map is.
    pub fn wall(&self, ix: i32, iy: i32) -> bool {
        if ix < 0 || iy < 0 || ix >= i32::from(self.nx) || iy >= i32::from(self.ny) {
            return true;
        }
        let i = iy as usize * usize::from(self.nx) + ix as usize;
        self.bits.get(i / 8).is_none_or(|b| b & (1 << (i % 8)) != 0)
    }

    /// Whether a disc of `radius` centred at `(x, y)` is clear: its cell is free and no wall
    /// cell's centre lies closer than `radius` to its cell's centre. Non-finite points are not.
    pub fn clear(&self, x: f32, y: f32, radius: f32) -> bool {
        if !(x.is_finite() && y.is_finite()) {
            return false;
        }
        // Far outside the map: a wall (and keeps the casts below in range).
        let lim = 1.0e6;
        if !(x > -lim && x < lim && y > -lim && y < lim) {
            return false;
        }
        let ix = libm::floorf(x / self.cell) as i32;
        let iy = libm::floorf(y / self.cell) as i32;
        let k = (libm::ceilf(radius / self.cell) as i32).clamp(0, 16);
        let r2 = radius * radius;
        let c2 = self.cell * self.cell;
        for dy in -k..=k {
            for dx in -k..=k {
                if ((dx * dx + dy * dy) as f32) * c2 < r2 && self.wall(ix + dx, iy + dy) {
                    return false;
                }
            }
        }
        true
    }

    /// Whether every point at quarter-cell steps along `a → b` is clear (`b` included).
    pub fn move_clear(&self, a: (f32, f32), b: (f32, f32), radius: f32) -> bool {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = libm::sqrtf(dx * dx + dy * dy);
        let steps = libm::ceilf(len / (0.25 * self.cell));
        let n = if steps.is_finite() && steps >= 1.0 {
            (steps as u32).min(MAX_SAMPLES)
        } else {
            1
        };
        (1..=n).all(|i| {
            let t = i as f32 / n as f32;
            self.clear(a.0 + t * dx, a.1 + t * dy, radius)
        })
    }
}

/// A robot's state as the shield predicts it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Position x, metres.
    pub x: f32,
    /// Position y, metres.
    pub y: f32,
    /// Heading, radians.
    pub heading: f32,
    /// Speed, m/s.
    pub speed: f32,
}

impl State {
    /// The state a frame describes.
    pub fn of(f: &Frame) -> State {
        State {
            x: f.x,
            y: f.y,
            heading: f.heading,
            speed: f.speed,
        }
    }
}

/// The wall map and the kinematics: everything the shield needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Shield<const B: usize = MAX_MAP_BYTES> {
    /// The building's walls.
    pub map: WallMap<B>,
    /// The robot's kinematics.
    pub kin: Kinematics,
}

impl<const B: usize> Shield<B> {
    /// One step of the unicycle under speed `v_cmd` and turn rate `d_cmd`; `false` when the
    /// move would touch a wall (the robot then stops short, as in the world).
    fn step(&self, s: &mut State, v_cmd: f32, d_cmd: f32) -> bool {
        let k = &self.kin;
        let v = if s.speed.is_finite() {
            s.speed.clamp(0.0, k.max_speed)
        } else {
            0.0
        };
        let a = (s.x, s.y);
        let b = (
            s.x + v * libm::cosf(s.heading) * k.dt,
            s.y + v * libm::sinf(s.heading) * k.dt,
        );
        let dv = (v_cmd - v).clamp(-k.max_accel * k.dt, k.max_accel * k.dt);
        let clear = self.map.move_clear(a, b, k.radius);
        if clear {
            (s.x, s.y) = b;
            s.speed = (v + dv).clamp(0.0, k.max_speed);
        } else {
            s.speed = 0.0;
        }
        s.heading += d_cmd * k.dt;
        clear
    }

    /// Whether holding `a` for one step and then braking for [`BRAKE_STEPS`] keeps a robot in
    /// state `s` clear of walls.
    pub fn safe(&self, s: State, a: Action) -> bool {
        let mut s = s;
        let v = self.kin.speeds.get(a.speed_index() as usize).copied();
        let d = self.kin.turns.get(a.turn_index() as usize).copied();
        let (Some(v), Some(d)) = (v, d) else {
            return false;
        };
        if !self.step(&mut s, v, d) {
            return false;
        }
        (0..BRAKE_STEPS).all(|_| self.step(&mut s, 0.0, 0.0))
    }

    /// The action to execute for a robot whose frame is `f`, given its policy's logits: the
    /// greedy action if safe, else the safe joint action with the highest joint logit (ties
    /// in (speed, turn) index order, as the greedy argmax breaks them), else stop.
    pub fn choose(&self, f: &Frame, logits: &QLogits) -> Action {
        self.choose_from(State::of(f), logits)
    }

    /// [`Self::choose`] from a state (a robot node keeps the state of its last frame).
    pub fn choose_from(&self, s: State, logits: &QLogits) -> Action {
        let greedy = logits.greedy();
        if self.safe(s, greedy) {
            return greedy;
        }
        // The 9 joint actions in (speed, turn) index order with their joint scores; then tried
        // highest score first, the first index winning ties.
        let mut joint = [(i64::MIN, Action::STILL, false); SPEEDS * TURNS];
        for (slot, k) in joint.iter_mut().zip(0..) {
            let (si, ti) = (k / TURNS, k % TURNS);
            let (Some(sv), Some(tv)) = (logits.speed.get(si), logits.turn.get(ti)) else {
                continue;
            };
            if let Ok(a) = Action::new(si as u8, ti as u8) {
                *slot = (i64::from(*sv) + i64::from(*tv), a, true);
            }
        }
        for _ in 0..joint.len() {
            let mut best: Option<&mut (i64, Action, bool)> = None;
            for j in joint.iter_mut().filter(|j| j.2) {
                if best.as_ref().is_none_or(|b| j.0 > b.0) {
                    best = Some(j);
                }
            }
            let Some(b) = best else {
                break;
            };
            b.2 = false;
            let a = b.1;
            if a != greedy && self.safe(s, a) {
                log::debug!("shield: greedy {greedy:?} unsafe, replaced by {a:?}");
                return a;
            }
        }
        log::debug!("shield: no safe action but stop, greedy {greedy:?} replaced");
        Action::STILL
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::{DEFAULT_SPEEDS, DEFAULT_TURNS};

    fn kin() -> Kinematics {
        Kinematics::new(1.0, DEFAULT_SPEEDS, DEFAULT_TURNS, 2.0, 1.0, 0.3).unwrap()
    }

    /// A 20 × 10 m room (0.25 m cells) with a wall column at x = 15 m.
    fn room() -> Shield<{ 80 * 40 / 8 }> {
        let mut map = WallMap::new(80, 40, 0.25).unwrap();
        for iy in 0..40 {
            map.set_wall(60, iy).unwrap();
        }
        Shield { map, kin: kin() }
    }

    fn frame(x: f32, speed: f32) -> Frame {
        Frame {
            x,
            y: 5.0,
            heading: 0.0,
            speed,
            ..Frame::default()
        }
    }

    fn logits(speed: [i32; 3], turn: [i32; 3]) -> QLogits {
        QLogits { speed, turn }
    }

    #[test]
    fn clearance_is_the_simulators_rule() {
        let s = room();
        // Wall cells span x ∈ [15, 15.25); a robot's cell centre must be > 0.3 m from a wall
        // cell's centre (15.125): centre 14.875 is 0.25 away (not clear), 14.625 0.5 (clear).
        assert!(!s.map.clear(14.8, 5.0, 0.3));
        assert!(s.map.clear(14.6, 5.0, 0.3));
        // Outside the map is wall; so is a non-finite point.
        assert!(!s.map.clear(0.1, 5.0, 0.3));
        assert!(!s.map.clear(-1.0, 5.0, 0.3));
        assert!(!s.map.clear(f32::NAN, 5.0, 0.3));
        assert!(s.map.clear(5.0, 5.0, 0.3));
    }

    #[test]
    fn a_safe_greedy_action_is_kept_and_an_unsafe_one_replaced_by_the_most_likely_safe_one() {
        let s = room();
        // Far from the wall at rest: 2 m/s straight on is safe and kept.
        let l = logits([0, 3, 9], [0, 9, 2]);
        assert_eq!(s.choose(&frame(5.0, 0.0), &l), l.greedy());
        // 4 m before the wall at 2 m/s: the fixed move (2 m) and 2 m/s more hit it.
        let f = frame(10.6, 2.0);
        assert!(!s.safe(State::of(&f), l.greedy()));
        let a = s.choose(&f, &l);
        assert_ne!(a, l.greedy());
        assert!(s.safe(State::of(&f), a));
        let score = |a: Action| {
            l.speed[a.speed_index() as usize] as i64 + l.turn[a.turn_index() as usize] as i64
        };
        for si in 0..3 {
            for ti in 0..3 {
                let b = Action::new(si, ti).unwrap();
                if b != l.greedy() && s.safe(State::of(&f), b) {
                    assert!(score(b) <= score(a), "{b:?} beats the choice {a:?}");
                }
            }
        }
    }

    #[test]
    fn nothing_safe_means_stop() {
        let s = room();
        // Against the wall at full speed: even stopping leaves the fixed 2 m move into it.
        let f = frame(14.0, 2.0);
        for si in 0..3 {
            for ti in 0..3 {
                assert!(!s.safe(State::of(&f), Action::new(si, ti).unwrap()));
            }
        }
        assert_eq!(s.choose(&f, &logits([0, 0, 9], [0, 9, 0])), Action::STILL);
    }

    #[test]
    fn bad_input_is_an_error_or_a_wall_never_a_panic() {
        assert_eq!(
            WallMap::<8>::new(100, 100, 0.25),
            Err(ShieldError::MapTooLarge(10_000))
        );
        assert_eq!(WallMap::<8>::new(0, 4, 0.25), Err(ShieldError::BadGeometry));
        assert_eq!(
            WallMap::<8>::new(4, 4, f32::NAN),
            Err(ShieldError::BadGeometry)
        );
        assert_eq!(
            WallMap::<8>::from_bits(8, 8, 0.25, &[0; 7]),
            Err(ShieldError::BitsLength(7))
        );
        let mut m = WallMap::<8>::new(8, 8, 0.25).unwrap();
        assert_eq!(m.set_wall(8, 0), Err(ShieldError::CellIndex));
        m.set_wall(3, 4).unwrap();
        assert_eq!(WallMap::<8>::from_bits(8, 8, 0.25, m.bits()).unwrap(), m);
        assert!(
            Kinematics::new(1.0, DEFAULT_SPEEDS, DEFAULT_TURNS, 2.0, f32::INFINITY, 0.3).is_err()
        );
        let s = room();
        for f in [
            frame(f32::NAN, 1.0),
            frame(5.0, f32::INFINITY),
            frame(1e30, 2.0),
            Frame {
                heading: f32::NAN,
                ..frame(5.0, 2.0)
            },
        ] {
            let _ = s.choose(
                &f,
                &logits([i32::MAX, i32::MIN, 0], [i32::MIN, 0, i32::MAX]),
            );
        }
    }
}

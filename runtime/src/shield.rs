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
//! The clearance rule is the simulator's: the robot is a disc, the walls are the closed squares
//! of the wall cells (cells outside the map are walls), and a move is clear when the disc swept
//! along it comes no closer than its radius to any wall, computed exactly
//! ([`WallMap::move_clear`]; a disc already overlapping a wall may leave it, not go deeper). The map is a
//! bitmap ([`WallMap`], one bit per cell, capacity a const generic as everywhere in the crate).
//!
//! Arithmetic is `f32` with `libm`'s software `sinf`/`cosf`/`sqrtf`/`floorf`/`ceilf` — the same
//! bits on every target — and every loop is bounded (non-finite or out-of-range speeds and
//! positions are clamped or read as walls), so no input makes it panic or spin.
use crate::action::{Action, SPEEDS, TURNS};
use crate::config::MAX_MAP_BYTES;
use crate::contact::disc_square_contact;
use crate::frame::Frame;
use crate::policy::QLogits;
use core::fmt;

/// Steps of braking after the held action that must stay clear too (from 2 m/s at 1 m/s² and
/// Δt = 1 s a robot stops within two; one more for margin).
pub const BRAKE_STEPS: usize = 3;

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

    /// Whether a disc of `radius` centred at `(x, y)` is clear: no wall cell's closed square
    /// (and nothing outside the map) lies closer than `radius`. Non-finite points are not.
    pub fn clear(&self, x: f32, y: f32, radius: f32) -> bool {
        if !(x.is_finite() && y.is_finite() && x.abs() < FAR && y.abs() < FAR) {
            return false;
        }
        if !self.inside(x, y) {
            return false;
        }
        let r = radius.max(0.0);
        let (ix0, ix1, iy0, iy1) = self.cells_near((x, y), (x, y), r);
        let c = self.cell;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                if !self.wall(ix, iy) {
                    continue;
                }
                let (x0, y0) = (ix as f32 * c, iy as f32 * c);
                let dx = (x0 - x).max(x - (x0 + c)).max(0.0);
                let dy = (y0 - y).max(y - (y0 + c)).max(0.0);
                if dx * dx + dy * dy < r * r {
                    return false;
                }
            }
        }
        true
    }

    /// Whether the disc of `radius` swept along `a → b` stays clear of the walls — the
    /// simulator's contact rule (`Grid::disc_contact` of the host), in `f32`: per wall cell,
    /// on the line's interval `(lo, hi)` inside the cell's square grown by the radius, contact
    /// when `0 ≤ lo < 1`, or when the disc already overlaps the cell (`lo < 0 < hi`) and the
    /// move goes deeper (`lo + hi > 0`); a move of length 0 is clear. A start off the map, or
    /// a non-finite point, is not.
    pub fn move_clear(&self, a: (f32, f32), b: (f32, f32), radius: f32) -> bool {
        let finite = [a.0, a.1, b.0, b.1]
            .iter()
            .all(|v| v.is_finite() && v.abs() < FAR);
        if !finite || !self.inside(a.0, a.1) {
            return false;
        }
        let d = (b.0 - a.0, b.1 - a.1);
        if d == (0.0, 0.0) {
            return true;
        }
        let r = radius.max(0.0);
        let (ix0, ix1, iy0, iy1) = self.cells_near(a, b, r);
        let c = self.cell;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                if !self.wall(ix, iy) {
                    continue;
                }
                let sq = (
                    ix as f32 * c,
                    iy as f32 * c,
                    (ix + 1) as f32 * c,
                    (iy + 1) as f32 * c,
                );
                if disc_square_contact(a, d, sq, r).is_some() {
                    return false;
                }
            }
        }
        true
    }

    /// Whether `(x, y)` lies on the map (a centre off it is inside the walls around it).
    fn inside(&self, x: f32, y: f32) -> bool {
        let c = self.cell;
        x >= 0.0 && y >= 0.0 && x < f32::from(self.nx) * c && y < f32::from(self.ny) * c
    }

    /// The cell range `(ix0, ix1, iy0, iy1)` that a disc of radius `r` along `a → b` can touch,
    /// clamped to the map and the ring of walls around it.
    fn cells_near(&self, a: (f32, f32), b: (f32, f32), r: f32) -> (i32, i32, i32, i32) {
        let c = self.cell;
        let lim = |v: f32, n: u16| libm::floorf(v / c).clamp(-1.0, f32::from(n)) as i32;
        (
            lim(a.0.min(b.0) - r, self.nx),
            lim(a.0.max(b.0) + r, self.nx),
            lim(a.1.min(b.1) - r, self.ny),
            lim(a.1.max(b.1) + r, self.ny),
        )
    }
}

/// Coordinates beyond this many metres are walls (and keep the casts in range).
const FAR: f32 = 1.0e6;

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
        let (sin, cos) = libm::sincosf(s.heading);
        let p = nalgebra::Point2::new(s.x, s.y) + nalgebra::Vector2::new(cos, sin) * v * k.dt;
        let b = (p.x, p.y);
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
        // Wall cells span x ∈ [15, 15.25]: the disc of 0.3 m is clear up to x = 14.7 exactly.
        assert!(!s.map.clear(14.8, 5.0, 0.3));
        assert!(!s.map.clear(14.71, 5.0, 0.3));
        assert!(s.map.clear(14.69, 5.0, 0.3));
        assert!(s.map.clear(14.6, 5.0, 0.3));
        // A move is clear up to touching; one that goes 1 cm further is not; a disc that
        // overlaps may back out but not go deeper; standing still is clear.
        assert!(s.map.move_clear((13.0, 5.0), (14.69, 5.0), 0.3));
        assert!(!s.map.move_clear((13.0, 5.0), (14.71, 5.0), 0.3));
        assert!(!s.map.move_clear((13.0, 5.0), (16.0, 5.0), 0.3));
        assert!(s.map.move_clear((14.8, 5.0), (14.0, 5.0), 0.3));
        assert!(!s.map.move_clear((14.8, 5.0), (14.85, 5.0), 0.3));
        assert!(s.map.move_clear((14.8, 5.0), (14.8, 5.0), 0.3));
        // Diagonal grazing of a wall cell's corner: the rounded corner, not the square.
        let mut m = WallMap::<{ 80 * 40 / 8 }>::new(80, 40, 0.25).unwrap();
        m.set_wall(40, 20).unwrap(); // [10, 10.25] × [5, 5.25]
        assert!(m.move_clear((9.0, 4.0), (10.5, 4.0), 0.3)); // passes 1 m below
        assert!(!m.move_clear((9.0, 4.8), (10.5, 4.8), 0.3)); // 0.2 m below the face
                                                              // Past the corner (10, 5) diagonally: x + y = 14.5 stays 0.5/√2 ≈ 0.354 m from the
                                                              // square (clear), x + y = 14.7 comes within 0.3/√2 ≈ 0.212 m (contact).
        assert!(m.move_clear((9.0, 5.5), (10.5, 4.0), 0.3));
        assert!(!m.move_clear((9.0, 5.7), (10.7, 4.0), 0.3));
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

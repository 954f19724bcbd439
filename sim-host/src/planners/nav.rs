//! Navigation shared by the classical baselines (WS, MCPP, PM): grid distance fields, paths
//! read off them, closed loops, and a pure-pursuit path follower that respects the robot's limits.
//!
//! * [`Field`] — a multi-source Dijkstra distance field on the occupancy grid (8-connected, no
//!   corner cutting, cells closer than `clearance` to a wall are impassable, a mild cost for
//!   hugging walls keeps paths near corridor centres). Reading a path off a field is a descent,
//!   O(path length), so a robot can be routed from anywhere without a search per episode.
//! * [`Follower`] — pure pursuit on a polyline (open or closed) that outputs continuous commands
//!   `(v_cmd, δ_cmd)` inside the robot's limits: `|δ| ≤ δ_max`, `0 ≤ v ≤ v_max`. A unicycle
//!   limited to π/8 rad/s at Δt = 1 s turns slowly, so the follower slows for heading errors and
//!   for sharp corners ahead, turns in place when the error is large, and never commands a speed
//!   whose stopping distance along the next heading would reach a wall.
use super::goal_search::GoalSearch;
use super::Command;
use crate::map::cells::Passage;
use crate::map::Grid;
use crate::math;
use crate::robots::RobotState;
use crate::sensors::camera::wrap_pi;
use std::sync::Arc;

/// The robot limits the baselines plan under (the learned policy's limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveLimits {
    /// Largest speed, m/s.
    pub v_max: f64,
    /// Largest |turn rate|, rad/s.
    pub turn_max: f64,
    /// Largest |Δv| per second of the speed controller, m/s².
    pub accel: f64,
    /// Time step, s.
    pub dt: f64,
    /// Robot radius, m.
    pub radius: f64,
}

impl DriveLimits {
    /// From the scenario (largest turn rate = the largest |turn-rate command|).
    pub fn from_scenario(s: &crate::scenario::Scenario) -> DriveLimits {
        DriveLimits {
            v_max: s.robots.max_speed,
            turn_max: s
                .robots
                .turn_rates
                .iter()
                .fold(0.0f64, |m, t| m.max(t.abs())),
            accel: s.robots.max_accel,
            dt: s.episode.dt,
            radius: s.robots.radius,
        }
    }

    /// Clearance kept by the baselines' paths: radius + 0.4 m.
    pub fn path_clearance(&self) -> f64 {
        self.radius + 0.4
    }
}

/// The value of a cell no source reaches.
pub(super) const UNREACHED: f32 = f32::INFINITY;

/// How far (cells, Chebyshev) [`Field::entry`] looks for a reachable cell when the point's own
/// is not: 1 m.
pub(super) fn entry_cells(grid: &Grid) -> i64 {
    (1.0 / grid.cell).ceil() as i64
}

/// A distance field to a set of source cells.
#[derive(Clone, Debug)]
pub struct Field {
    dist: Vec<f32>,
    clearance: f64,
}

pub use crate::map::cells::passable;

/// Step cost multiplier for a cell: 1 + a mild penalty within 1.5 m of a wall.
#[inline]
fn wall_penalty(grid: &Grid, idx: usize) -> f32 {
    let d = grid.wall_distance_at(idx);
    1.0 + (0.5 * (1.5 - d).max(0.0)) as f32
}

impl Field {
    /// Dijkstra from `sources` (cell indices; impassable ones are kept as sources anyway).
    pub fn new(grid: &Grid, sources: &[usize], clearance: f64) -> Field {
        let costs = Arc::new(NavCosts::new(grid, clearance));
        Field {
            dist: GoalSearch::new(grid, costs, None, sources).into_full(),
            clearance,
        }
    }

    /// Field value (weighted metres) of a cell; infinite when unreachable.
    #[inline]
    pub fn at(&self, idx: usize) -> f32 {
        self.dist.get(idx).copied().unwrap_or(UNREACHED)
    }

    /// Field value at a point (the nearest passable neighbour's when the point's own cell is
    /// impassable, e.g. a robot pressed against a wall).
    pub fn at_point(&self, grid: &Grid, p: (f64, f64)) -> f32 {
        self.entry(grid, p).map_or(UNREACHED, |i| self.dist[i])
    }

    /// The reachable cell to start a descent from: the point's own cell, or the best cell
    /// within 1 m.
    fn entry(&self, grid: &Grid, p: (f64, f64)) -> Option<usize> {
        let (cx, cy) = grid.cell_of(p.0, p.1)?;
        let own = cy * grid.nx + cx;
        if self.dist[own].is_finite() {
            return Some(own);
        }
        let r = entry_cells(grid);
        let mut best: Option<(f32, usize)> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                let (jx, jy) = (cx as i64 + dx, cy as i64 + dy);
                if !grid.free_cell(jx, jy) {
                    continue;
                }
                let j = jy as usize * grid.nx + jx as usize;
                let d = self.dist[j];
                if d.is_finite() && best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, j));
                }
            }
        }
        best.map(|(_, j)| j)
    }

    /// The path from `p` down the field to a source, as cell centres (starting at `p` itself).
    /// `None` if `p` cannot reach any source.
    pub fn descend(&self, grid: &Grid, p: (f64, f64)) -> Option<Vec<(f64, f64)>> {
        let entry = self.entry(grid, p)?;
        descend_from(&mut Full(self), grid, p, entry)
    }

    /// The clearance the field was built with.
    pub fn clearance(&self) -> f64 {
        self.clearance
    }
}

/// What a descent reads of a route field: each cell's value (finite: it has one), and, for
/// a field searched only in part, the chance to make a neighbour's value exact before it is
/// compared with `bound` ([`super::goal_search::GoalSearch`]).
pub(super) trait Descent {
    /// Cell `i`'s value.
    fn value(&self, i: usize) -> f32;
    /// Makes cell `j`'s value exact, or leaves one provably above `bound`.
    fn resolve(&mut self, _j: usize, _bound: f32) {}
}

/// A full field: every value exact.
struct Full<'a>(&'a Field);

impl Descent for Full<'_> {
    fn value(&self, i: usize) -> f32 {
        self.0.at(i)
    }
}

/// The descent rule, once for every kind of field: from `entry`, the steepest neighbour each
/// step (the first in neighbour order among equals; diagonals by the corner rule on cells
/// that hold a value) until a source; the path as cell centres after `p` itself, `None` if a
/// cell has no lower neighbour.
pub(super) fn descend_from(
    f: &mut impl Descent,
    grid: &Grid,
    p: (f64, f64),
    entry: usize,
) -> Option<Vec<(f64, f64)>> {
    let mut i = entry;
    let mut out = vec![p];
    for _ in 0..grid.nx * grid.ny {
        if f.value(i) == 0.0 {
            break;
        }
        out.push(grid.centre(i));
        let mut next = [0usize; 8];
        let mut k = 0;
        for (j, _) in grid.neighbours(i, |j| f.value(j).is_finite()) {
            next[k] = j;
            k += 1;
        }
        let mut best = (f.value(i), i);
        for &j in &next[..k] {
            f.resolve(j, best.0);
            if f.value(j) < best.0 {
                best = (f.value(j), j);
            }
        }
        if best.1 == i {
            return None;
        }
        i = best.1;
    }
    out.push(grid.centre(i));
    Some(out)
}

/// What a Dijkstra step reads of a cell at one clearance, read once per map instead of per
/// relaxation: the passage (passable cells and the moves between them) and each cell's step
/// costs.
#[derive(Debug)]
pub struct NavCosts {
    pub(super) passage: Passage,
    /// Per cell, the cost of stepping into it straight and diagonally: `step · cell · penalty`,
    /// as `Field` always evaluated it (left to right), bit for bit.
    pub(super) step: Vec<[f32; 2]>,
}

impl NavCosts {
    /// The costs of `grid` at `clearance`.
    pub fn new(grid: &Grid, clearance: f64) -> NavCosts {
        let scaled = [
            grid.cell as f32,
            std::f32::consts::SQRT_2 * grid.cell as f32,
        ];
        NavCosts {
            passage: Passage::new(grid, clearance),
            step: (0..grid.nx * grid.ny)
                .map(|i| {
                    let p = wall_penalty(grid, i);
                    [scaled[0] * p, scaled[1] * p]
                })
                .collect(),
        }
    }

    /// [`passable`] at the costs' clearance (false off the grid).
    #[inline]
    pub(super) fn passable(&self, i: usize) -> bool {
        self.passage.cells.contains(i)
    }
}

/// Removes collinear and near-duplicate vertices (keeps the shape exactly).
pub fn simplify(path: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(path.len());
    for &p in path {
        if let Some(&l) = out.last() {
            if dist(l, p) < 1e-9 {
                continue;
            }
        }
        if out.len() >= 2 {
            let a = out[out.len() - 2];
            let b = out[out.len() - 1];
            let cross = (b.0 - a.0) * (p.1 - b.1) - (b.1 - a.1) * (p.0 - b.0);
            let dot = (b.0 - a.0) * (p.0 - b.0) + (b.1 - a.1) * (p.1 - b.1);
            if cross.abs() < 1e-9 && dot > 0.0 {
                out.pop();
            }
        }
        out.push(p);
    }
    out
}

/// Euclidean distance.
#[inline]
pub fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

/// A polyline resampled at arc-length spacing for pursuit.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Points, metres; for a closed track the last point connects back to the first.
    pub points: Vec<(f64, f64)>,
    /// Cumulative arc length at each point.
    pub s: Vec<f64>,
    /// Whether the track is a loop.
    pub closed: bool,
    /// Total length (including the closing segment of a loop).
    pub length: f64,
}

impl Track {
    /// From a polyline, resampled to at most `step` metres between points.
    pub fn new(poly: &[(f64, f64)], closed: bool, step: f64) -> Track {
        let mut pts = Vec::new();
        let n = poly.len();
        let segs = if closed { n } else { n.saturating_sub(1) };
        for k in 0..segs {
            let a = poly[k];
            let b = poly[(k + 1) % n];
            let l = dist(a, b);
            let m = ((l / step).ceil() as usize).max(1);
            for i in 0..m {
                let t = i as f64 / m as f64;
                pts.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        if !closed {
            if let Some(&l) = poly.last() {
                pts.push(l);
            }
        }
        if pts.is_empty() {
            pts.extend(poly.first().copied());
        }
        let mut s = Vec::with_capacity(pts.len());
        let mut acc = 0.0;
        for i in 0..pts.len() {
            if i > 0 {
                acc += dist(pts[i - 1], pts[i]);
            }
            s.push(acc);
        }
        let length = if closed && pts.len() > 1 {
            acc + dist(pts[pts.len() - 1], pts[0])
        } else {
            acc
        };
        Track {
            points: pts,
            s,
            closed,
            length,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the track has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The point index `k` steps after `i` (wrapping on loops, saturating otherwise).
    #[inline]
    pub fn advance(&self, i: usize, k: usize) -> usize {
        if self.closed {
            (i + k) % self.points.len()
        } else {
            (i + k).min(self.points.len() - 1)
        }
    }

    /// Index of the point nearest to `p` (linear scan).
    pub fn nearest(&self, p: (f64, f64)) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, &q) in self.points.iter().enumerate() {
            let d = dist(p, q);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// Direction of travel at point `i`, radians.
    pub fn tangent(&self, i: usize) -> f64 {
        let j = self.advance(i, 1);
        let (a, b) = if j == i && i > 0 {
            (self.points[i - 1], self.points[i])
        } else {
            (self.points[i], self.points[j])
        };
        math::atan2(b.1 - a.1, b.0 - a.0)
    }
}

/// The pure-pursuit follower's state for one robot on one track.
#[derive(Clone, Debug)]
pub struct Follower {
    /// Progress: index of the track point the robot is at.
    pub index: usize,
    /// Lookahead distance, metres.
    pub lookahead: f64,
    /// Steps since progress last increased (stuck detection).
    pub stalled: u32,
}

/// One command of the follower.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steer {
    /// Speed command, m/s, in `[0, v_max]`.
    pub v: f64,
    /// Turn-rate command, rad/s, in `[−turn_max, turn_max]`.
    pub delta: f64,
}

/// The robot's pose and speed as the follower sees them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kin {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub theta: f64,
    /// Current speed, m/s.
    pub v: f64,
}

impl From<&RobotState> for Kin {
    fn from(s: &RobotState) -> Kin {
        Kin {
            x: s.x,
            y: s.y,
            theta: s.theta,
            v: s.v,
        }
    }
}

/// A robot's leg to its next goal, as WS's and SF's robots drive it: the route simplified to
/// a track (0.25 m spacing) and the pure-pursuit follower on it.
pub struct Leg {
    /// The track.
    pub track: Track,
    /// The follower's progress along it.
    pub follow: Follower,
}

impl Leg {
    /// The leg along the grid route `path` for a robot at `p`.
    pub fn along(path: &[(f64, f64)], p: (f64, f64)) -> Leg {
        let track = Track::new(&simplify(path), false, 0.25);
        let follow = Follower::new(&track, p);
        Leg { track, follow }
    }

    /// Whether a robot at `p` has reached the leg's end.
    pub fn done(&self, p: (f64, f64)) -> bool {
        self.follow.done(&self.track, p)
    }

    /// This step's continuous command along the leg for a robot in `state`, at most `lim`'s
    /// `v_max`.
    pub fn command(&mut self, grid: &Grid, lim: &DriveLimits, state: &RobotState) -> Command {
        let c = self
            .follow
            .steer(grid, lim, &self.track, Kin::from(state), lim.v_max);
        Command::Continuous {
            v_cmd: c.v,
            delta_cmd: c.delta,
        }
    }
}

/// Each robot's planned path for pictures: its leg's track points, empty without a leg.
pub fn leg_paths<'a>(legs: impl Iterator<Item = Option<&'a Leg>>) -> Vec<Vec<(f64, f64)>> {
    legs.map(|l| l.map(|l| l.track.points.clone()).unwrap_or_default())
        .collect()
}

impl Follower {
    /// Starting at the point nearest `p`.
    pub fn new(track: &Track, p: (f64, f64)) -> Follower {
        Follower {
            index: track.nearest(p),
            lookahead: 2.0,
            stalled: 0,
        }
    }

    /// Whether an open track's end is reached (within 0.75 m).
    pub fn done(&self, track: &Track, p: (f64, f64)) -> bool {
        !track.closed
            && self.index + 1 >= track.len()
            && dist(p, track.points[track.len() - 1]) < 0.75
    }

    /// Moves the progress index forward to the nearest point within a 6 m window ahead.
    fn progress(&mut self, track: &Track, p: (f64, f64)) {
        let n = track.len();
        let window = ((6.0 / track_step(track)).ceil() as usize).clamp(1, n);
        let mut best = (dist(p, track.points[self.index]), self.index, 0usize);
        for k in 1..=window {
            let j = track.advance(self.index, k);
            let d = dist(p, track.points[j]);
            if d < best.0 {
                best = (d, j, k);
            }
        }
        if best.2 > 0 {
            self.index = best.1;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
    }

    /// The command for this step. `speed_cap` limits the speed at the current progress point
    /// (PM's speed profile; `v_max` otherwise).
    pub fn steer(
        &mut self,
        grid: &Grid,
        lim: &DriveLimits,
        track: &Track,
        kin: Kin,
        speed_cap: f64,
    ) -> Steer {
        // The paper's update moves the robot this step with its current speed and heading, so
        // this command acts from the predicted next pose on.
        let (c, s) = (math::cos(kin.theta), math::sin(kin.theta));
        let mut p1 = (kin.x + kin.v * c * lim.dt, kin.y + kin.v * s * lim.dt);
        if grid.clear_fraction((kin.x, kin.y), p1, 0.0) < 1.0 {
            p1 = (kin.x, kin.y);
        }
        self.progress(track, (kin.x, kin.y));
        let step = track_step(track);
        // Lookahead point: the farthest track point ahead, within the lookahead distance of
        // the predicted pose, whose chord from that pose keeps the robot's radius from walls
        // (so corner cutting never aims into a wall); the progress point if none is.
        let max_k = ((12.0 / step).ceil() as usize).max(1);
        let mut reach = 0;
        for k in 0..=max_k {
            let j = track.advance(self.index, k);
            reach = k;
            if dist(p1, track.points[j]) >= self.lookahead
                || (!track.closed && j + 1 == track.len())
            {
                break;
            }
        }
        let mut target = self.index;
        for k in (0..=reach).rev() {
            let j = track.advance(self.index, k);
            if grid
                .disc_contact(p1, track.points[j], lim.radius + 0.05)
                .is_none()
            {
                target = j;
                break;
            }
        }
        let tp = track.points[target];
        let err = wrap_pi(math::atan2(tp.1 - p1.1, tp.0 - p1.0) - kin.theta);
        let delta = (err / lim.dt).clamp(-lim.turn_max, lim.turn_max);
        let theta1 = kin.theta + delta * lim.dt;
        let residual = wrap_pi(err - delta * lim.dt).abs();
        // Speed from the heading error left after this turn.
        let mut v = if residual > std::f64::consts::FRAC_PI_4 {
            0.0
        } else {
            lim.v_max * (1.0 - residual / std::f64::consts::FRAC_PI_4).max(0.0)
        };
        // Corners ahead: the largest turn of the track within the stopping distance.
        let ahead = self.turn_ahead(track, 3.0 + kin.v * lim.dt);
        if ahead > std::f64::consts::FRAC_PI_2 {
            v = v.min(0.75);
        } else if ahead > std::f64::consts::FRAC_PI_4 {
            v = v.min(1.0);
        } else if ahead > 0.2 {
            v = v.min(1.5);
        }
        let v = v.min(speed_cap).min(lim.v_max).max(0.0);
        // Reaching the end of an open track: stop there.
        let v = if track.closed {
            v
        } else {
            v.min(dist(p1, track.points[track.len() - 1]))
        };
        // Never command a speed whose stopping distance along the next heading reaches a wall.
        // The controller can only shed `accel·Δt` per step, so the next speed is at least
        // `v_lo`; if even that is unsafe along the new heading, keep the current heading, whose
        // braking line the previous step checked.
        let v_lo = (kin.v - lim.accel * lim.dt).max(0.0);
        let v_hi = (kin.v + lim.accel * lim.dt).min(lim.v_max);
        let mut v = v.clamp(v_lo, v_hi.max(v_lo));
        let mut delta = delta;
        let safe = |v: f64, th: f64| {
            let stop = stopping_distance(v, lim.accel, lim.dt);
            let q = (p1.0 + stop * math::cos(th), p1.1 + stop * math::sin(th));
            stop <= 0.0 || grid.disc_contact(p1, q, lim.radius).is_none()
        };
        // Bounded: 0.25 m/s steps (at most 8 within the paper's limits), then halving the gap
        // to `v_lo` (a 0.25 decrement no longer changes a huge f64), then `v_lo` itself.
        let mut tries = 0u32;
        loop {
            if safe(v, theta1) {
                break;
            }
            if v <= v_lo + 1e-9 || tries >= SPEED_TRIES {
                if tries >= SPEED_TRIES {
                    v = v_lo;
                }
                if v_lo > 0.0 {
                    delta = 0.0;
                }
                break;
            }
            tries += 1;
            let next = if tries <= SPEED_STEPS {
                (v - 0.25).max(v_lo)
            } else {
                v_lo + 0.5 * (v - v_lo)
            };
            v = if next < v { next } else { v_lo };
        }
        Steer { v, delta }
    }

    /// Largest heading change of the track between the progress point and `span` metres ahead.
    fn turn_ahead(&self, track: &Track, span: f64) -> f64 {
        let step = track_step(track);
        let k = ((span / step).ceil() as usize).max(1);
        let h0 = track.tangent(self.index);
        let mut worst: f64 = 0.0;
        for i in (1..=k).step_by(2) {
            let j = track.advance(self.index, i);
            worst = worst.max(wrap_pi(track.tangent(j) - h0).abs());
        }
        worst
    }
}

/// Distance covered while braking from `v` at `accel` with the paper's update (the current
/// speed moves the robot, then the speed changes).
///
/// Steps one by one (the bits the episode digests pin) when braking takes at most
/// [`BRAKE_STEPS`] steps, else the closed form of the same sum (a decrement that no longer
/// changes a huge `f64` cannot stall it).
pub fn stopping_distance(v: f64, accel: f64, dt: f64) -> f64 {
    let dv = accel * dt;
    if v.is_nan() || v <= 1e-9 {
        return 0.0;
    }
    if dv.is_nan() || dv <= 0.0 || !v.is_finite() {
        return f64::INFINITY;
    }
    let k = (v / dv).ceil();
    if k > BRAKE_STEPS {
        // Σ_{i<k} (v − i·dv)·dt over the k steps that start with a positive speed.
        return dt * (k * v - dv * k * (k - 1.0) / 2.0);
    }
    let mut d = 0.0;
    let mut u = v;
    while u > 1e-9 {
        d += u * dt;
        u = (u - dv).max(0.0);
    }
    d
}

/// Braking steps above which [`stopping_distance`] uses its closed form.
pub const BRAKE_STEPS: f64 = 4096.0;
/// Linear 0.25 m/s speed reductions the steer tries before halving.
const SPEED_STEPS: u32 = 64;
/// All speed reductions the steer tries before commanding `v_lo`.
const SPEED_TRIES: u32 = 128;

fn track_step(track: &Track) -> f64 {
    if track.len() < 2 {
        1.0
    } else {
        (track.length / track.len() as f64).max(0.05)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BinaryHeap;

    #[test]
    fn braking_is_bounded_for_huge_speeds() {
        // 1e16 − 1 == 1e16 in f64: stepping would never end.
        let d = stopping_distance(1e16, 1.0, 1.0);
        assert!(d.is_finite() && d > 1e31, "{d}");
        assert_eq!(stopping_distance(2.0, 1.0, 1.0), 3.0);
        assert_eq!(stopping_distance(1.0, 0.0, 1.0), f64::INFINITY);
        assert_eq!(stopping_distance(f64::NAN, 1.0, 1.0), 0.0);
    }

    fn open_box() -> Grid {
        let (nx, ny) = (80, 40);
        let mut free = vec![true; nx * ny];
        // A wall column at x ∈ [10, 10.25), y < 7.
        for iy in 0..28 {
            free[iy * nx + 40] = false;
        }
        Grid::from_free(nx, ny, 0.25, free)
    }

    #[test]
    fn field_descends_around_walls() {
        let g = open_box();
        let goal = g.index_of(15.0, 2.0).unwrap();
        let f = Field::new(&g, &[goal], 0.5);
        let p = f.descend(&g, (5.0, 2.0)).unwrap();
        assert!(p.iter().any(|&(_, y)| y > 7.0), "goes above the wall");
        assert!(dist(*p.last().unwrap(), g.centre(goal)) < 1e-9);
        for &(x, y) in &p[1..] {
            assert!(g.wall_distance(x, y) >= 0.5 - 1e-9);
        }
    }

    /// The goal-directed search answers every query as the full field, bit for bit: random
    /// source sets on the default map (near walls, in other components, off the grid), each
    /// queried at many points (`distance` and `descend`, interleaved, one scratch for all).
    #[test]
    fn goal_search_is_the_full_field() {
        let s = crate::scenario::Scenario::default();
        let g = crate::map::generate(&s.map).unwrap().grid;
        let clearance = DriveLimits::from_scenario(&s).path_clearance();
        let costs = Arc::new(NavCosts::new(&g, clearance));
        let mut rng = crate::scenario::rng::stream(11, "test.lazy_field");
        let point = |rng: &mut crate::scenario::rng::Rng| {
            (
                crate::humans::chain::uniform(rng, -1.0, s.map.width + 1.0),
                crate::humans::chain::uniform(rng, -1.0, s.map.height + 1.0),
            )
        };
        let lm = Arc::new(crate::planners::landmarks::Landmarks::new(&g, &costs));
        // Every other field reuses the previous one's buffers.
        let mut reused: Option<GoalSearch> = None;
        let (mut near_touched, mut reachable) = (0, 0);
        for round in 0..40 {
            let sources: Vec<usize> = (0..1 + crate::humans::chain::below(&mut rng, 4))
                .filter_map(|_| {
                    let p = point(&mut rng);
                    g.index_of(p.0, p.1)
                })
                .collect();
            // The first source a passable cell, as SF's are.
            let Some(first) = (0..)
                .map(|_| point(&mut rng))
                .find_map(|p| g.index_of(p.0, p.1).filter(|&i| costs.passable(i)))
            else {
                continue;
            };
            let sources = [vec![first], sources].concat();
            let full = Field::new(&g, &sources, clearance);
            if round < 4 {
                let want = textbook_field(&g, &sources, clearance);
                let got: Vec<u32> = full.dist.iter().map(|d| d.to_bits()).collect();
                assert_eq!(got, want, "Field::new is not the textbook Dijkstra");
            }
            let mut search = match reused.take() {
                Some(mut l) if round % 2 == 1 => {
                    l.reseed(&sources);
                    l
                }
                // Every fourth field without the landmark bound.
                _ => GoalSearch::new(
                    &g,
                    costs.clone(),
                    (round % 4 != 0).then(|| lm.clone()),
                    &sources,
                ),
            };
            let c = g.centre(first);
            for k in 0..60 {
                // Twenty queries within 1.5 m of a source first, then anywhere.
                let p = if k < 20 {
                    let r = crate::humans::chain::uniform(&mut rng, -1.5, 1.5);
                    (
                        c.0 + r,
                        c.1 + crate::humans::chain::uniform(&mut rng, -1.5, 1.5),
                    )
                } else {
                    point(&mut rng)
                };
                if k % 2 == 0 {
                    assert_eq!(
                        search.distance(&g, p).to_bits(),
                        full.at_point(&g, p).to_bits(),
                        "{p:?}"
                    );
                } else {
                    assert_eq!(search.descend(&g, p), full.descend(&g, p), "{p:?}");
                }
                if k == 19 {
                    near_touched += search.touched();
                    reachable += full.dist.iter().filter(|d| d.is_finite()).count();
                }
            }
            reused = Some(search);
        }
        // Twenty queries near the sources expand a small part of what the full field fills.
        assert!(
            near_touched * 4 < reachable,
            "near queries touched {near_touched} of {reachable} cells"
        );
    }

    /// The Dijkstra `Field` has always run, written plainly: `grid.neighbours` on the
    /// passability test, the step cost `step · cell · penalty` evaluated per relaxation, a
    /// heap of `(value, cell)` by `total_cmp`. Every cell's value, as bits.
    fn textbook_field(g: &Grid, sources: &[usize], clearance: f64) -> Vec<u32> {
        #[derive(PartialEq)]
        struct E(f32, usize);
        impl Eq for E {}
        impl PartialOrd for E {
            fn partial_cmp(&self, o: &E) -> Option<std::cmp::Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for E {
            fn cmp(&self, o: &E) -> std::cmp::Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        let mut dist = vec![UNREACHED; g.nx * g.ny];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            if dist[s] > 0.0 {
                dist[s] = 0.0;
                heap.push(E(0.0, s));
            }
        }
        while let Some(E(d, i)) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            for (j, diag) in g.neighbours(i, |j| passable(g, j, clearance)) {
                let step = if diag { std::f32::consts::SQRT_2 } else { 1.0 };
                let nd = d + step * g.cell as f32 * wall_penalty(g, j);
                if nd < dist[j] {
                    dist[j] = nd;
                    heap.push(E(nd, j));
                }
            }
        }
        dist.iter().map(|d| d.to_bits()).collect()
    }

    #[test]
    fn track_resamples_and_closes() {
        let sq = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)];
        let t = Track::new(&sq, true, 0.5);
        assert!((t.length - 16.0).abs() < 1e-9);
        assert_eq!(t.len(), 32);
        let o = Track::new(&sq, false, 0.5);
        assert!((o.length - 12.0).abs() < 1e-9);
        assert_eq!(
            simplify(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0)]).len(),
            3
        );
    }

    #[test]
    fn stopping() {
        assert_eq!(stopping_distance(2.0, 1.0, 1.0), 3.0);
        assert_eq!(stopping_distance(0.0, 1.0, 1.0), 0.0);
    }
}

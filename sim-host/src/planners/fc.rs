//! FC — fixed cameras: the robots' camera model (range, FoV, K-point occlusion) on static poses,
//! placed by greedy sequential coverage (the paper: "sensors are placed sequentially using a
//! greedy algorithm to maximize the area not yet covered by previously placed static sensors").
//!
//! * Candidates: cell centres on a `fixed_cameras.stride` lattice at least 0.25 m from a wall,
//!   each with `fixed_cameras.headings` evenly spaced headings.
//! * Coverage is measured on target points: free cell centres on a 0.5 m lattice (each stands
//!   for 0.25 m² of floor). A candidate covers the targets [`Camera::sees`] from its pose.
//! * Greedy: each camera in turn takes the candidate with the most targets not yet covered;
//!   ties go to the lowest candidate index (row-major cell, then heading), so placement is
//!   deterministic. Because each choice maximises *new* area, a camera overlaps earlier ones
//!   only where no candidate with the same new area avoids it.
//!
//! Greedy placement is prefix-consistent — the first `n` of a placement for `N ≥ n` cameras are
//! the placement for `n` — so one placement serves every team size.
//!
//! The FC method is "no robots, `n` fixed cameras"; the hybrid F+M experiments put fixed cameras
//! beside mobile robots through the scenario's `[fixed_cameras]` section ([`scenario_cameras`]).
use crate::map::Map;
use crate::scenario::Scenario;
use crate::sensors::camera::{Camera, Pose};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Target lattice spacing, metres.
pub const TARGET_SPACING: f64 = 0.5;

/// A greedy placement.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Camera poses in placement order.
    pub poses: Vec<Pose>,
    /// Targets covered by the first `k + 1` cameras, for each `k`.
    pub covered: Vec<usize>,
    /// Targets each camera sees (target indices, ascending).
    pub sees: Vec<Vec<u32>>,
    /// Number of target points (free area / 0.25 m²).
    pub targets: usize,
    /// Area per target point, m².
    pub target_area: f64,
}

impl Placement {
    /// Fraction of the target points covered by the first `n` cameras.
    pub fn coverage(&self, n: usize) -> f64 {
        if n == 0 || self.targets == 0 {
            return 0.0;
        }
        self.covered[n.min(self.covered.len()) - 1] as f64 / self.targets as f64
    }
}

/// Target points: free cell centres on the 0.5 m lattice.
pub fn targets(map: &Map) -> Vec<(f64, f64)> {
    let g = &map.grid;
    let k = ((TARGET_SPACING / g.cell).round() as usize).max(1);
    let mut out = Vec::new();
    for iy in (0..g.ny).step_by(k) {
        for ix in (0..g.nx).step_by(k) {
            let i = iy * g.nx + ix;
            if g.free_at(i) {
                out.push(g.centre(i));
            }
        }
    }
    out
}

/// Candidate poses: free cells at `stride` (≥ 0.25 m from walls) × `headings` headings.
pub fn candidates(map: &Map, headings: usize, stride: f64) -> Vec<Pose> {
    let g = &map.grid;
    let k = ((stride / g.cell).round() as usize).max(1);
    let headings = headings.max(1);
    let mut out = Vec::new();
    for iy in (k / 2..g.ny).step_by(k) {
        for ix in (k / 2..g.nx).step_by(k) {
            let i = iy * g.nx + ix;
            if !g.free_at(i) || g.wall_distance_at(i) < 0.25 {
                continue;
            }
            let (x, y) = g.centre(i);
            for h in 0..headings {
                out.push(Pose {
                    x,
                    y,
                    theta: TAU * h as f64 / headings as f64,
                });
            }
        }
    }
    out
}

/// Indices of `pts` that the camera sees from `pose`.
fn seen(map: &Map, cam: &Camera, pose: &Pose, pts: &[(f64, f64)], buckets: &Buckets) -> Vec<u32> {
    let mut out = Vec::new();
    buckets.around(pose.x, pose.y, cam.range, |i| {
        if cam.sees(&map.grid, pose, pts[i as usize]) {
            out.push(i);
        }
    });
    out.sort_unstable();
    out
}

/// The target points each pose sees (indices into `pts`, ascending), computed in parallel.
pub fn coverage_sets(map: &Map, cam: &Camera, poses: &[Pose], pts: &[(f64, f64)]) -> Vec<Vec<u32>> {
    let buckets = Buckets::new(pts, map.width, map.height, cam.range);
    poses
        .par_iter()
        .map(|p| seen(map, cam, p, pts, &buckets))
        .collect()
}

/// Greedy placement of `count` cameras.
pub fn greedy(map: &Map, cam: &Camera, count: usize, headings: usize, stride: f64) -> Placement {
    let pts = targets(map);
    let cands = candidates(map, headings, stride);
    let sets = coverage_sets(map, cam, &cands, &pts);
    let mut covered = vec![false; pts.len()];
    let mut out = Placement {
        poses: Vec::new(),
        covered: Vec::new(),
        sees: Vec::new(),
        targets: pts.len(),
        target_area: TARGET_SPACING * TARGET_SPACING,
    };
    let mut total = 0usize;
    for _ in 0..count {
        let mut best: Option<(usize, usize)> = None;
        for (c, set) in sets.iter().enumerate() {
            let gain = set.iter().filter(|&&t| !covered[t as usize]).count();
            if best.is_none_or(|(g, _)| gain > g) {
                best = Some((gain, c));
            }
        }
        let Some((gain, c)) = best else { break };
        for &t in &sets[c] {
            covered[t as usize] = true;
        }
        total += gain;
        out.poses.push(cands[c]);
        out.covered.push(total);
        out.sees.push(sets[c].clone());
    }
    out
}

/// The fixed cameras a scenario asks for: its explicit `poses`, or `count` greedy ones.
pub fn scenario_cameras(scenario: &Scenario, map: &Map) -> Vec<Pose> {
    let f = &scenario.fixed_cameras;
    if !f.poses.is_empty() {
        return f
            .poses
            .iter()
            .map(|p| Pose {
                x: p.x,
                y: p.y,
                theta: p.heading,
            })
            .collect();
    }
    if f.count == 0 {
        return Vec::new();
    }
    greedy(
        map,
        &Camera::new(&scenario.camera),
        f.count,
        f.headings,
        f.stride,
    )
    .poses
}

/// The FC planner: there are no robots to command (the fixed cameras are the world's).
#[derive(Debug, Default)]
pub struct FcPlanner {
    cameras: Vec<Pose>,
}

impl super::Planner for FcPlanner {
    fn name(&self) -> &str {
        "fc"
    }
    fn reset(&mut self, ctx: &super::EpisodeContext) {
        self.cameras = ctx.fixed_cameras.to_vec();
    }
    fn act(&mut self, _obs: &super::Observation, out: &mut [super::Command]) {
        out.fill(super::Command::STILL);
    }
}

/// Points bucketed on a square lattice for range queries.
struct Buckets {
    size: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl Buckets {
    fn new(pts: &[(f64, f64)], w: f64, h: f64, size: f64) -> Buckets {
        let size = size.max(1.0);
        let nx = (w / size).ceil() as usize + 1;
        let ny = (h / size).ceil() as usize + 1;
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, p) in pts.iter().enumerate() {
            let bx = ((p.0 / size) as usize).min(nx - 1);
            let by = ((p.1 / size) as usize).min(ny - 1);
            cells[by * nx + bx].push(i as u32);
        }
        Buckets {
            size,
            nx,
            ny,
            cells,
        }
    }

    fn around(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(u32)) {
        let b = |v: f64, n: usize| ((v / self.size).floor().max(0.0) as usize).min(n - 1);
        for by in b(y - r, self.ny)..=b(y + r, self.ny) {
            for bx in b(x - r, self.nx)..=b(x + r, self.nx) {
                for &i in &self.cells[by * self.nx + bx] {
                    f(i);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{generate, Grid, Rect, Room};
    use crate::scenario::CameraConfig;

    /// Two 8 × 8 m rooms joined by a 1 m-wide, 6 m-long corridor.
    fn two_rooms() -> Map {
        let (nx, ny, c) = (88, 40, 0.25);
        let mut free = vec![false; nx * ny];
        let mut carve = |x0: f64, y0: f64, x1: f64, y1: f64| {
            for iy in (y0 / c) as usize..(y1 / c) as usize {
                for ix in (x0 / c) as usize..(x1 / c) as usize {
                    free[iy * nx + ix] = true;
                }
            }
        };
        carve(1.0, 1.0, 9.0, 9.0);
        carve(13.0, 1.0, 21.0, 9.0);
        carve(9.0, 4.5, 13.0, 5.5);
        let room = |x0, x1| Room {
            rect: Rect {
                x0,
                y0: 1.0,
                x1,
                y1: 9.0,
            },
            zone: 0,
        };
        Map {
            width: 22.0,
            height: 10.0,
            rooms: vec![room(1.0, 9.0), room(13.0, 21.0)],
            zones: 1,
            corridors: vec![],
            grid: Grid::from_free(nx, ny, c, free),
        }
    }

    #[test]
    fn coverage_grows_and_cameras_do_not_overlap_when_avoidable() {
        let map = two_rooms();
        let cam = Camera::new(&CameraConfig::default());
        let p = greedy(&map, &cam, 4, 8, 1.0);
        assert_eq!(p.poses.len(), 4);
        for w in p.covered.windows(2) {
            assert!(w[1] > w[0], "coverage must grow: {:?}", p.covered);
        }
        // The first two cameras go to different rooms and see disjoint floor.
        let (a, b) = (&p.sees[0], &p.sees[1]);
        assert!(a.iter().all(|t| !b.contains(t)), "first two overlap");
        let room = |x: f64| if x < 11.0 { 0 } else { 1 };
        assert_ne!(room(p.poses[0].x), room(p.poses[1].x));
        // Prefix consistency.
        let q = greedy(&map, &cam, 2, 8, 1.0);
        assert_eq!(q.poses, p.poses[..2]);
    }

    #[test]
    fn default_world_placement() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        let cam = Camera::new(&s.camera);
        let p = greedy(
            &map,
            &cam,
            5,
            s.fixed_cameras.headings,
            s.fixed_cameras.stride,
        );
        assert_eq!(p.poses.len(), 5);
        for w in p.covered.windows(2) {
            assert!(w[1] > w[0]);
        }
        // Pairwise overlap stays small against each camera's own view.
        for i in 0..5 {
            for j in 0..i {
                let both = p.sees[i].iter().filter(|t| p.sees[j].contains(t)).count();
                assert!(
                    both * 10 <= p.sees[i].len(),
                    "cameras {j} and {i} overlap on {both} of {}",
                    p.sees[i].len()
                );
            }
        }
        assert!(p.coverage(5) > 0.1 && p.coverage(5) < 1.0);
    }
}

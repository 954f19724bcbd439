//! Merrell-style layout generation: overlapping rooms grouped into zones, joined by corridors.
//!
//! The paper "sequentially carve[s] randomly sized, overlapping rooms and connect[s] their
//! centroids with corridors", then groups physically overlapping rooms into zones. To give
//! *exactly* `rooms` rooms in *exactly* `zones` zones for every seed, the carving is constructive:
//!
//! 1. carve one anchor room per zone, each at least `wall` away from every other zone's rooms;
//! 2. carve the remaining rooms one by one, each overlapping (by ≥ 1.5 m in both axes) a room of
//!    a randomly chosen zone and staying `wall` away from all other zones' rooms;
//! 3. join room centroids by a Euclidean minimum spanning tree of L-shaped corridors
//!    (`corridor_width` wide, elbow side chosen at random), so the free space is connected.
//!
//! A placement that fails 200 times restarts the layout; after `max_attempts` layouts the
//! generator returns [`MapError::Exhausted`] — it never loops forever. Parameters that cannot
//! fit at all are rejected up front with [`MapError::Impossible`]. Coordinates are snapped to
//! the grid cell so rooms rasterise exactly.
use super::{Grid, Map, Rect, Room};
use crate::scenario::rng::{stream, Rng};
use crate::scenario::MapConfig;
use rand_core::RngCore;
use std::fmt;

const MIN_OVERLAP: f64 = 1.5;
const PLACEMENT_TRIES: usize = 200;

/// Why no map was produced.
#[derive(Clone, Debug, PartialEq)]
pub enum MapError {
    /// The parameters cannot produce a layout (names the reason).
    Impossible(String),
    /// Every attempt failed.
    Exhausted {
        /// Layouts tried.
        attempts: u32,
    },
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Impossible(why) => write!(f, "map parameters are impossible: {why}"),
            Self::Exhausted { attempts } => write!(
                f,
                "no layout with the requested rooms and zones after {attempts} attempts \
                 (try larger map.width/height, smaller rooms or fewer zones)"
            ),
        }
    }
}

impl std::error::Error for MapError {}

fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    // 53 random bits → [0, 1).
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

fn below(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n as u64) as usize
}

fn snap(v: f64, cell: f64) -> f64 {
    (v / cell).round() * cell
}

/// Generates the building for `cfg` (seed `cfg.seed`).
pub fn generate(cfg: &MapConfig) -> Result<Map, MapError> {
    check_feasible(cfg)?;
    let mut rng = stream(cfg.seed, "map");
    for _ in 0..cfg.max_attempts {
        if let Some(map) = try_layout(cfg, &mut rng) {
            return Ok(map);
        }
    }
    Err(MapError::Exhausted {
        attempts: cfg.max_attempts,
    })
}

fn check_feasible(cfg: &MapConfig) -> Result<(), MapError> {
    let inner_w = cfg.width - 2.0 * cfg.wall;
    let inner_h = cfg.height - 2.0 * cfg.wall;
    if cfg.room_width[0] > inner_w || cfg.room_height[0] > inner_h {
        return Err(MapError::Impossible(format!(
            "the smallest room ({} × {} m) does not fit inside the walls ({inner_w} × {inner_h} m)",
            cfg.room_width[0], cfg.room_height[0]
        )));
    }
    let need = cfg.zones as f64 * (cfg.room_width[0] + cfg.wall) * (cfg.room_height[0] + cfg.wall);
    if need > cfg.width * cfg.height {
        return Err(MapError::Impossible(format!(
            "{} separate zones of at least {} × {} m with {} m walls need {need:.0} m², the building has {:.0} m²",
            cfg.zones,
            cfg.room_width[0],
            cfg.room_height[0],
            cfg.wall,
            cfg.width * cfg.height
        )));
    }
    if cfg.corridor_width + 2.0 * cfg.cell > cfg.room_width[0].min(cfg.room_height[0]) {
        return Err(MapError::Impossible(
            "corridor_width is as wide as the smallest room".into(),
        ));
    }
    if cfg.zones >= cisense_runtime::config::MAX_ZONES
        || cfg.rooms > cisense_runtime::config::MAX_ZONE_RECTS
    {
        return Err(MapError::Impossible(
            "more zones or rooms than the runtime's zone map holds".into(),
        ));
    }
    Ok(())
}

fn try_layout(cfg: &MapConfig, rng: &mut Rng) -> Option<Map> {
    let c = cfg.cell;
    let (lo_x, hi_x) = (cfg.wall, cfg.width - cfg.wall);
    let (lo_y, hi_y) = (cfg.wall, cfg.height - cfg.wall);
    let mut rooms: Vec<Room> = Vec::with_capacity(cfg.rooms);
    let clear_of_other_zones = |rooms: &[Room], r: &Rect, zone: usize| {
        rooms
            .iter()
            .all(|o| o.zone == zone || !o.rect.grown(cfg.wall).overlaps(r))
    };
    let size = |rng: &mut Rng| {
        (
            snap(uniform(rng, cfg.room_width[0], cfg.room_width[1]), c),
            snap(uniform(rng, cfg.room_height[0], cfg.room_height[1]), c),
        )
    };
    // 1. Anchors.
    for zone in 0..cfg.zones {
        let placed = (0..PLACEMENT_TRIES).find_map(|_| {
            let (w, h) = size(rng);
            let x0 = snap(uniform(rng, lo_x, (hi_x - w).max(lo_x)), c);
            let y0 = snap(uniform(rng, lo_y, (hi_y - h).max(lo_y)), c);
            let r = Rect {
                x0,
                y0,
                x1: x0 + w,
                y1: y0 + h,
            };
            (r.x1 <= hi_x && r.y1 <= hi_y && clear_of_other_zones(&rooms, &r, zone)).then_some(r)
        })?;
        rooms.push(Room { rect: placed, zone });
    }
    // 2. Overlapping extensions.
    for _ in cfg.zones..cfg.rooms {
        let zone = below(rng, cfg.zones);
        let members: Vec<Rect> = rooms
            .iter()
            .filter(|r| r.zone == zone)
            .map(|r| r.rect)
            .collect();
        let placed = (0..PLACEMENT_TRIES).find_map(|_| {
            let p = members[below(rng, members.len())];
            let (w, h) = size(rng);
            let x0 = snap(uniform(rng, p.x0 - w + MIN_OVERLAP, p.x1 - MIN_OVERLAP), c);
            let y0 = snap(uniform(rng, p.y0 - h + MIN_OVERLAP, p.y1 - MIN_OVERLAP), c);
            let r = Rect {
                x0,
                y0,
                x1: x0 + w,
                y1: y0 + h,
            };
            let inside = r.x0 >= lo_x && r.y0 >= lo_y && r.x1 <= hi_x && r.y1 <= hi_y;
            let overlap_x = r.x1.min(p.x1) - r.x0.max(p.x0);
            let overlap_y = r.y1.min(p.y1) - r.y0.max(p.y0);
            let nested = rooms
                .iter()
                .any(|o| contains(&o.rect, &r) || contains(&r, &o.rect));
            (inside
                && overlap_x >= MIN_OVERLAP - 1e-9
                && overlap_y >= MIN_OVERLAP - 1e-9
                && !nested
                && clear_of_other_zones(&rooms, &r, zone))
            .then_some(r)
        })?;
        rooms.push(Room { rect: placed, zone });
    }
    // Zones must be exactly the overlap groups.
    if overlap_groups(&rooms) != rooms.iter().map(|r| r.zone).collect::<Vec<_>>() {
        return None;
    }
    // 3. Corridors along a minimum spanning tree of room centroids.
    let corridors = corridors(cfg, rng, &rooms);
    let grid = rasterise(cfg, &rooms, &corridors);
    if !connected(&grid) {
        return None;
    }
    Some(Map {
        width: cfg.width,
        height: cfg.height,
        rooms,
        zones: cfg.zones,
        corridors,
        grid,
    })
}

fn contains(outer: &Rect, inner: &Rect) -> bool {
    outer.x0 <= inner.x0 && outer.y0 <= inner.y0 && outer.x1 >= inner.x1 && outer.y1 >= inner.y1
}

/// Connected components of the room-overlap graph, labelled in order of first room — the same
/// labelling the constructive carving uses (anchor `z` is room `z`).
pub fn overlap_groups(rooms: &[Room]) -> Vec<usize> {
    let n = rooms.len();
    let mut label = vec![usize::MAX; n];
    let mut next = 0;
    for s in 0..n {
        if label[s] != usize::MAX {
            continue;
        }
        let mut stack = vec![s];
        label[s] = next;
        while let Some(i) = stack.pop() {
            for j in 0..n {
                if label[j] == usize::MAX && rooms[i].rect.overlaps(&rooms[j].rect) {
                    label[j] = next;
                    stack.push(j);
                }
            }
        }
        next += 1;
    }
    label
}

fn corridors(cfg: &MapConfig, rng: &mut Rng, rooms: &[Room]) -> Vec<Rect> {
    let n = rooms.len();
    let cent: Vec<(f64, f64)> = rooms
        .iter()
        .map(|r| r.rect.centre())
        .map(|(x, y)| (snap(x, cfg.cell), snap(y, cfg.cell)))
        .collect();
    let d = |a: usize, b: usize| {
        ((cent[a].0 - cent[b].0).powi(2) + (cent[a].1 - cent[b].1).powi(2)).sqrt()
    };
    // Prim's MST; ties broken by index for determinism.
    let mut in_tree = vec![false; n];
    let mut best = vec![(f64::INFINITY, 0usize); n];
    in_tree[0] = true;
    for (j, b) in best.iter_mut().enumerate().skip(1) {
        *b = (d(0, j), 0);
    }
    let hw = 0.5 * cfg.corridor_width;
    let mut out = Vec::new();
    for _ in 1..n {
        let Some(j) = (0..n)
            .filter(|&j| !in_tree[j])
            .min_by(|&a, &b| best[a].0.total_cmp(&best[b].0))
        else {
            break;
        };
        let i = best[j].1;
        in_tree[j] = true;
        for k in 0..n {
            if !in_tree[k] && d(j, k) < best[k].0 {
                best[k] = (d(j, k), j);
            }
        }
        // Skip corridors between rooms of one zone: they already overlap.
        if rooms[i].zone == rooms[j].zone {
            continue;
        }
        let (a, b) = (cent[i], cent[j]);
        let elbow = if rng.next_u32() & 1 == 0 {
            (b.0, a.1)
        } else {
            (a.0, b.1)
        };
        for (p, q) in [(a, elbow), (elbow, b)] {
            out.push(Rect {
                x0: p.0.min(q.0) - hw,
                y0: p.1.min(q.1) - hw,
                x1: p.0.max(q.0) + hw,
                y1: p.1.max(q.1) + hw,
            });
        }
    }
    out
}

fn rasterise(cfg: &MapConfig, rooms: &[Room], corridors: &[Rect]) -> Grid {
    let nx = (cfg.width / cfg.cell).round() as usize;
    let ny = (cfg.height / cfg.cell).round() as usize;
    let mut free = vec![false; nx * ny];
    for iy in 0..ny {
        let y = (iy as f64 + 0.5) * cfg.cell;
        for ix in 0..nx {
            let x = (ix as f64 + 0.5) * cfg.cell;
            free[iy * nx + ix] = rooms.iter().any(|r| r.rect.contains(x, y))
                || corridors.iter().any(|r| r.contains(x, y));
        }
    }
    Grid::from_free(nx, ny, cfg.cell, free)
}

/// Whether the free cells form one 4-connected component.
pub fn connected(grid: &Grid) -> bool {
    let n = grid.nx * grid.ny;
    let Some(s) = (0..n).find(|&i| grid.free_at(i)) else {
        return false;
    };
    let mut seen = vec![false; n];
    seen[s] = true;
    let mut stack = vec![s];
    let mut count = 1;
    while let Some(i) = stack.pop() {
        let (ix, iy) = ((i % grid.nx) as i64, (i / grid.nx) as i64);
        for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (jx, jy) = (ix + dx, iy + dy);
            if grid.free_cell(jx, jy) {
                let j = jy as usize * grid.nx + jx as usize;
                if !seen[j] {
                    seen[j] = true;
                    count += 1;
                    stack.push(j);
                }
            }
        }
    }
    count == grid.free_cells()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// The canonical default world's digest. If this changes, every experiment's world changed:
    /// update it only on purpose, and say so in the commit.
    const DEFAULT_WORLD_DIGEST: &str =
        "ed1b5595579521b295923167e3ad1305494d2228198d1d5f1e427a221190b70c";

    #[test]
    fn default_world_is_pinned() {
        let m = generate(&Scenario::default().map).unwrap();
        assert_eq!(m.digest(), DEFAULT_WORLD_DIGEST);
    }

    #[test]
    fn invariants_over_many_seeds() {
        let base = Scenario::default().map;
        for seed in 0..120 {
            let cfg = MapConfig {
                seed,
                ..base.clone()
            };
            let m = generate(&cfg).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            assert_eq!(m.rooms.len(), 12, "seed {seed}");
            assert_eq!(m.zones, 7, "seed {seed}");
            // Zones are exactly the overlap groups.
            let groups = overlap_groups(&m.rooms);
            assert_eq!(
                groups,
                m.rooms.iter().map(|r| r.zone).collect::<Vec<_>>(),
                "seed {seed}"
            );
            // Every zone has a room; rooms lie inside the walls.
            for z in 0..7 {
                assert!(m.zone_rooms(z).next().is_some(), "seed {seed} zone {z}");
            }
            for r in &m.rooms {
                assert!(
                    r.rect.x0 >= cfg.wall && r.rect.y0 >= cfg.wall,
                    "seed {seed}"
                );
                assert!(
                    r.rect.x1 <= cfg.width - cfg.wall && r.rect.y1 <= cfg.height - cfg.wall,
                    "seed {seed}"
                );
            }
            // Distinct zones keep a wall between them.
            for a in &m.rooms {
                for b in &m.rooms {
                    if a.zone != b.zone {
                        assert!(
                            !a.rect.grown(cfg.wall - 1e-9).overlaps(&b.rect),
                            "seed {seed}"
                        );
                    }
                }
            }
            assert!(connected(&m.grid), "seed {seed}");
            // The border is wall.
            assert!(!m.grid.is_free(0.1, 0.1) && !m.grid.is_free(79.9, 39.9));
            // The runtime's zone map agrees with room membership at room centres.
            let zm = m.zone_map();
            for r in &m.rooms {
                let (x, y) = r.rect.centre();
                assert_eq!(zm.zone_of(x as f32, y as f32), Some(r.zone as u8));
            }
        }
    }

    #[test]
    fn same_seed_same_map() {
        let cfg = Scenario::default().map;
        assert_eq!(
            generate(&cfg).unwrap().digest(),
            generate(&cfg).unwrap().digest()
        );
        let other = MapConfig {
            seed: 2,
            ..cfg.clone()
        };
        assert_ne!(
            generate(&cfg).unwrap().digest(),
            generate(&other).unwrap().digest()
        );
    }

    #[test]
    fn impossible_parameters_are_errors() {
        let base = Scenario::default().map;
        let tiny = MapConfig {
            width: 10.0,
            height: 10.0,
            ..base.clone()
        };
        assert!(matches!(generate(&tiny), Err(MapError::Impossible(_))));
        let crowded = MapConfig {
            zones: 12,
            room_width: [12.0, 14.0],
            room_height: [9.0, 10.0],
            max_attempts: 3,
            ..base
        };
        assert!(generate(&crowded).is_err());
    }
}

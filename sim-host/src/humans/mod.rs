//! The humans: a hierarchical model (paper, "Experimental Setup").
//!
//! * **High level** ([`chain`]): a Markov chain over rooms ([`RoomChain`], seeded from the map
//!   seed) picks the room of the next goal; the goal is one of the room's `goals_per_room` goal
//!   points ([`routes::goal_points`]), a different one than the current when the chain stays.
//!   At a goal the human dwells for a log-normal time ([`Dwell`]).
//! * **Low level**: the cached A* route between the two goal points, planned with clearance
//!   `humans.wall_buffer` ([`routes::RouteCache`]), followed by pure pursuit at a walking speed
//!   drawn uniformly from `humans.speed` per leg.
//!
//! ## Pure pursuit that never enters a wall
//!
//! Each step the walker has a budget of `speed · Δt` metres. It aims at the farthest waypoint
//! ahead within `humans.lookahead` whose chord from the current position is clear (samples
//! every half cell, each with wall distance ≥ min(wall_buffer, 1.5 cells)), and moves toward
//! it. If no chord is clear it falls back to the waypoint it last aimed at (the remaining part
//! of a chord already checked), or — when standing on it — to the next waypoint, which is an
//! A* neighbour cell and so joined by free space. Hence the walker is always on a checked
//! segment and never enters a wall cell (tested every step).
//!
//! ## Seeds and timing
//!
//! Human `j` of an episode draws from `substream(seed, "humans", j)`: its start (a random goal
//! point of a uniformly drawn room), its dwells, rooms, goals and speeds. A human starts
//! dwelling with a residual time `u · D`, `u ~ U[0, 1)`, so the population does not start in
//! lockstep. A dwell counts down by Δt per step; when it runs out the next leg starts and the
//! human walks that same step. Heading is the direction of the last motion; speed is the
//! distance moved in the step over Δt (0 while dwelling).
pub mod chain;
pub mod routes;

pub use chain::{Dwell, RoomChain};
pub use routes::{Route, RouteCache};

use crate::map::cells::{CellSet, Passage};
use crate::map::{Grid, Map};
use crate::math;
use crate::scenario::rng::{substream, Rng};
use crate::scenario::HumanConfig;
use chain::{below, u01, uniform};

/// Everything about the humans that is fixed per (map, scenario): the chain, the goal points,
/// the routes. Shared by all worlds of a [`crate::world::Site`].
#[derive(Clone, Debug)]
pub struct HumanModel {
    /// Room transition matrix.
    pub chain: RoomChain,
    /// Goal points per room.
    pub goals: Vec<Vec<(f64, f64)>>,
    /// Goal points per room (`goals_per_room`); goal `g` lies in room `g / per_room`.
    pub per_room: usize,
    /// A* routes between goal points (flattened index `room * per_room + k`).
    pub routes: RouteCache,
    /// Largest connected region of cells with wall distance ≥ `wall_buffer`.
    pub region: Vec<bool>,
    /// The clearance a pure-pursuit chord keeps: `min(wall_buffer, 1.5 cells)`.
    pub chord_clearance: f64,
    /// The cells a chord may cross (free, wall distance ≥ `chord_clearance`): the chord test
    /// reads one bit per sample.
    chord_cells: CellSet,
}

impl HumanModel {
    /// Builds the model; `Err(room)` names a room without admissible goal cells.
    pub fn new(map: &Map, map_seed: u64, cfg: &HumanConfig) -> Result<HumanModel, usize> {
        let passage = std::sync::Arc::new(Passage::new(&map.grid, cfg.wall_buffer));
        let region = routes::main_region(&map.grid, &passage);
        let goals = routes::goal_points(map, map_seed, &region, cfg.goals_per_room)?;
        let flat: Vec<(f64, f64)> = goals.iter().flatten().copied().collect();
        let grid = &map.grid;
        let chord_clearance = cfg.wall_buffer.min(1.5 * grid.cell);
        let chord_cells = CellSet::from_fn(grid.nx * grid.ny, |i| {
            grid.free_at(i) && grid.wall_distance_at(i) >= chord_clearance
        });
        Ok(HumanModel {
            chord_clearance,
            chord_cells,
            chain: RoomChain::new(map, map_seed, cfg),
            per_room: cfg.goals_per_room,
            routes: RouteCache::new(flat, passage),
            goals,
            region,
        })
    }
}

/// What a human is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// Standing at a goal; seconds left.
    Dwell {
        /// Seconds of dwell left.
        left: f64,
    },
    /// Walking a route.
    Walk {
        /// The route.
        route: Route,
        /// Index of the waypoint last aimed at.
        target: usize,
        /// Walking speed of this leg, m/s.
        speed: f64,
    },
}

/// One human's state.
#[derive(Clone, Debug)]
pub struct Human {
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading, radians in `(-π, π]` (direction of the last motion).
    pub heading: f64,
    /// Speed over the last step, m/s.
    pub speed: f64,
    /// Room of the current (or last reached) goal.
    pub room: usize,
    /// Current goal (flattened goal index).
    pub goal: usize,
    /// Walking or dwelling.
    pub phase: Phase,
    /// Legs started so far (a leg = one transition of the chain, possibly room → same room).
    pub legs: u32,
    /// The full dwell time drawn at the latest arrival, seconds (for tests and traces).
    pub last_dwell: f64,
    rng: Rng,
}

/// The humans of one world.
#[derive(Clone, Debug)]
pub struct Humans {
    /// States in id order.
    pub humans: Vec<Human>,
    dwell: Dwell,
    speed: [f64; 2],
    lookahead: f64,
}

impl Humans {
    /// `cfg.count` humans for episode `seed`.
    pub fn new(model: &HumanModel, cfg: &HumanConfig, seed: u64) -> Humans {
        let dwell = Dwell::new(cfg);
        let humans = (0..cfg.count)
            .map(|j| {
                let mut rng = substream(seed, "humans", j as u64);
                let room = below(&mut rng, model.goals.len());
                let k = below(&mut rng, model.per_room);
                let goal = room * model.per_room + k;
                let (x, y) = model.routes.goal(goal);
                let full = dwell.sample(&mut rng);
                let heading = uniform(&mut rng, -std::f64::consts::PI, std::f64::consts::PI);
                Human {
                    x,
                    y,
                    heading,
                    speed: 0.0,
                    room,
                    goal,
                    phase: Phase::Dwell {
                        left: u01(&mut rng) * full,
                    },
                    legs: 0,
                    last_dwell: full,
                    rng,
                }
            })
            .collect();
        Humans {
            humans,
            dwell,
            speed: cfg.speed,
            lookahead: cfg.lookahead,
        }
    }

    /// Number of humans.
    pub fn len(&self) -> usize {
        self.humans.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.humans.is_empty()
    }

    /// Advances every human by `dt` seconds.
    pub fn step(&mut self, model: &HumanModel, grid: &Grid, dt: f64) {
        for h in &mut self.humans {
            let (x0, y0) = (h.x, h.y);
            if let Phase::Dwell { left } = &mut h.phase {
                *left -= dt;
                if *left <= 0.0 {
                    start_leg(h, model, grid, self.speed);
                }
            }
            if matches!(h.phase, Phase::Walk { .. }) {
                walk(h, model, grid, dt, self.lookahead, &self.dwell);
            }
            let (dx, dy) = (h.x - x0, h.y - y0);
            let d2 = dx * dx + dy * dy;
            h.speed = d2.sqrt() / dt;
            if d2 > 0.0 {
                h.heading = math::atan2(dy, dx);
            }
        }
    }
}

fn start_leg(h: &mut Human, model: &HumanModel, grid: &Grid, speed: [f64; 2]) {
    let room = model.chain.next(h.room, &mut h.rng);
    let per = model.per_room;
    let mut k = below(&mut h.rng, per);
    let goal_same = room * per + k == h.goal;
    if goal_same && per > 1 {
        // Another goal point of the same room: shift by 1..per-1.
        k = (k + 1 + below(&mut h.rng, per - 1)) % per;
    }
    let goal = room * per + k;
    let leg_speed = uniform(&mut h.rng, speed[0], speed[1]);
    let route = model.routes.get(grid, h.goal, goal).clone();
    h.legs += 1;
    h.room = room;
    h.goal = goal;
    h.phase = Phase::Walk {
        route,
        target: 0,
        speed: leg_speed,
    };
}

/// Whether the chord a → b is clear: samples every half cell (b included) in cells with wall
/// distance ≥ the model's `chord_clearance`.
#[inline]
fn chord_clear(model: &HumanModel, grid: &Grid, a: (f64, f64), b: (f64, f64)) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    let n = ceil_count(len / (0.5 * grid.cell)).max(1);
    let inv = 1.0 / n as f64;
    (1..=n).all(|i| {
        let t = i as f64 * inv;
        let (x, y) = (a.0 + t * dx, a.1 + t * dy);
        grid.index_of(x, y)
            .is_some_and(|c| model.chord_cells.contains(c))
    })
}

/// `⌈v⌉` as a count for a finite `v ≥ 0` (0 for NaN): `f64::ceil` is a libm call on the
/// baseline x86_64 target, and chords take one per test.
#[inline]
fn ceil_count(v: f64) -> usize {
    let i = v as usize;
    i.saturating_add(usize::from((i as f64) < v))
}

fn walk(h: &mut Human, model: &HumanModel, grid: &Grid, dt: f64, lookahead: f64, dwell: &Dwell) {
    let clearance = model.chord_clearance;
    let Phase::Walk {
        route,
        target,
        speed,
    } = &mut h.phase
    else {
        return;
    };
    let n = route.len();
    let mut budget = *speed * dt;
    let mut arrived = n <= 1;
    let mut guard = 0;
    while !arrived && budget > 1e-12 && guard < 16 {
        guard += 1;
        let pos = (h.x, h.y);
        let last = *target;
        let at_last = {
            let p = route[last];
            (p.0 - pos.0).abs() < 1e-12 && (p.1 - pos.1).abs() < 1e-12
        };
        // Farthest waypoint ahead within the lookahead.
        let mut j = last;
        while j + 1 < n {
            let p = route[j + 1];
            let d2 = (p.0 - pos.0).powi(2) + (p.1 - pos.1).powi(2);
            if d2 > lookahead * lookahead {
                break;
            }
            j += 1;
        }
        // Back off to a clear chord. Fast path: wall distance is 1-Lipschitz over cell centres
        // and every chord point is within the lookahead of `pos`, so far from walls all are.
        let open =
            grid.wall_distance(pos.0, pos.1) - lookahead - std::f64::consts::SQRT_2 * grid.cell
                >= clearance;
        let mut chosen = (open && j > last).then_some(j);
        let mut c = if chosen.is_some() { last } else { j };
        while c > last {
            if chord_clear(model, grid, pos, route[c]) {
                chosen = Some(c);
                break;
            }
            c -= 1;
        }
        let c = match chosen {
            Some(c) => c,
            None if at_last => (last + 1).min(n - 1),
            None => last,
        };
        *target = c;
        let p = route[c];
        let (dx, dy) = (p.0 - pos.0, p.1 - pos.1);
        let d = (dx * dx + dy * dy).sqrt();
        if d <= budget {
            h.x = p.0;
            h.y = p.1;
            budget -= d;
            if c == n - 1 {
                arrived = true;
            }
        } else {
            let s = budget / d;
            h.x = pos.0 + s * dx;
            h.y = pos.1 + s * dy;
            budget = 0.0;
        }
    }
    if arrived {
        let full = dwell.sample(&mut h.rng);
        h.last_dwell = full;
        h.phase = Phase::Dwell { left: full };
    }
}

#[cfg(test)]
mod tests;

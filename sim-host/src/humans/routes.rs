//! Goal points per room and the shared, lazily filled cache of A* routes between them.
//!
//! Goal points are cell centres inside a room, at least `humans.wall_buffer` from walls and in
//! the largest connected region of such cells (so every pair is joined by an A* route with that
//! clearance). They are drawn once per site from the map seed (stream `"humans.goals"`, one
//! substream per room).
//!
//! [`RouteCache`] holds one `OnceLock<Arc<[(f64, f64)]>>` per ordered goal pair: the first world
//! that needs a route computes it (A* is deterministic, so whichever thread wins stores the same
//! path), every later world on any thread reuses it. [`RouteCache::warm`] fills it in parallel.
use crate::map::cells::Passage;
use crate::map::path::AStar;
use crate::map::{Grid, Map};
use crate::scenario::rng::substream;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::sync::{Arc, OnceLock};

/// A route: cell-centre waypoints from one goal point to another (both included).
pub type Route = Arc<[(f64, f64)]>;

/// Labels the 8-connected (no corner cutting, as [`AStar`]) regions of passable cells and
/// returns the mask of the largest one (ties: lowest first cell index).
pub fn main_region(grid: &Grid, passage: &Passage) -> Vec<bool> {
    let n = grid.nx * grid.ny;
    let mut label = vec![u32::MAX; n];
    let mut best = (0usize, u32::MAX);
    let mut next = 0u32;
    let mut queue = VecDeque::new();
    for s in 0..n {
        if label[s] != u32::MAX || !passage.cells.contains(s) {
            continue;
        }
        let mut size = 0usize;
        label[s] = next;
        queue.push_back(s);
        while let Some(i) = queue.pop_front() {
            size += 1;
            for (j, _) in passage.moves.from(i) {
                if label[j] != u32::MAX {
                    continue;
                }
                label[j] = next;
                queue.push_back(j);
            }
        }
        if size > best.0 {
            best = (size, next);
        }
        next += 1;
    }
    label.iter().map(|&l| l == best.1).collect()
}

/// Draws `k` goal points per room (cell centres in `region`, inside the room). Returns `None`
/// naming the first room with no admissible cell.
pub fn goal_points(
    map: &Map,
    map_seed: u64,
    region: &[bool],
    k: usize,
) -> Result<Vec<Vec<(f64, f64)>>, usize> {
    let g = &map.grid;
    let mut out = Vec::with_capacity(map.rooms.len());
    for (r, room) in map.rooms.iter().enumerate() {
        let cells: Vec<usize> = (0..g.nx * g.ny)
            .filter(|&i| region[i])
            .filter(|&i| {
                let (x, y) = g.centre(i);
                room.rect.contains(x, y)
            })
            .collect();
        if cells.is_empty() {
            return Err(r);
        }
        let mut rng = substream(map_seed, "humans.goals", r as u64);
        // Distinct cells while there are enough (partial Fisher–Yates), else with repetition.
        let mut pool = cells.clone();
        let pts = (0..k)
            .map(|i| {
                if i < pool.len() {
                    let j = i + super::chain::below(&mut rng, pool.len() - i);
                    pool.swap(i, j);
                    g.centre(pool[i])
                } else {
                    g.centre(cells[super::chain::below(&mut rng, cells.len())])
                }
            })
            .collect();
        out.push(pts);
    }
    Ok(out)
}

thread_local! {
    static ASTAR: RefCell<AStar> = RefCell::new(AStar::default());
}

/// Lazily computed A* routes between every ordered pair of goal points. Clones share the
/// routes (a route is a function of the grid, the goals and the clearance alone, so sites
/// that differ only in what does not shape them — fixed cameras, robots — share one cache).
#[derive(Clone, Debug)]
pub struct RouteCache {
    goals: Vec<(f64, f64)>,
    passage: Arc<Passage>,
    routes: std::sync::Arc<Vec<OnceLock<Route>>>,
}

impl RouteCache {
    /// An empty cache over the flattened goal list (`room * goals_per_room + k`).
    pub fn new(goals: Vec<(f64, f64)>, passage: Arc<Passage>) -> RouteCache {
        let n = goals.len();
        RouteCache {
            goals,
            passage,
            routes: std::sync::Arc::new((0..n * n).map(|_| OnceLock::new()).collect()),
        }
    }

    /// Number of goal points.
    pub fn goals(&self) -> usize {
        self.goals.len()
    }

    /// Goal point `g`.
    pub fn goal(&self, g: usize) -> (f64, f64) {
        self.goals[g]
    }

    /// The route from goal `a` to goal `b`, computing and caching it on first use. If A* finds
    /// no route (it cannot, goals share one region) the route is just `[a]`: the walker stays.
    pub fn get(&self, grid: &Grid, a: usize, b: usize) -> &Route {
        let n = self.goals.len();
        self.routes[a * n + b].get_or_init(|| self.compute(grid, a, b))
    }

    fn compute(&self, grid: &Grid, a: usize, b: usize) -> Route {
        let (pa, pb) = (self.goals[a], self.goals[b]);
        if a == b {
            return Arc::from(vec![pa]);
        }
        let path = ASTAR.with(|s| s.borrow_mut().find(grid, &self.passage, pa, pb));
        match path {
            Some(p) if !p.is_empty() => Arc::from(p),
            _ => Arc::from(vec![pa]),
        }
    }

    /// Computes every route now, in parallel (rayon), e.g. before timing or evaluation.
    pub fn warm(&self, grid: &Grid) {
        use rayon::prelude::*;
        let n = self.goals.len();
        (0..n * n).into_par_iter().for_each(|i| {
            self.get(grid, i / n, i % n);
        });
    }

    /// How many routes are cached.
    pub fn cached(&self) -> usize {
        self.routes.iter().filter(|r| r.get().is_some()).count()
    }
}

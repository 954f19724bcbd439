//! Exact reads of a route field by a goal-directed search: what the full
//! [`Field`](super::nav::Field) to a set of source cells says at one point (its value, and the
//! descent from there), found by an A* that expands the cells between the sources and the point
//! instead of the disc around the sources. SF reads its candidates' route fields this way.
//!
//! ## Why the answers are the full field's, bit for bit
//!
//! A field value is the least fixpoint of `d(v) = min_u fl(d(u) + c(u, v))` over the allowed
//! moves `u → v` (`f32` sums, `c` the cost of stepping into `v`), `d = 0` on the sources. Any
//! label-setting search that closes a cell only after the predecessor giving its least value
//! reaches the same fixpoint, whatever order it closes the others in. Dijkstra closes in order
//! of `d`; this search in order of the key `fl(d + h)`, with `h` the octile distance (the grid's
//! own metric without walls) to the target, in metres, times `1 − ε` (ε = 2⁻⁷). Along a move of
//! length `ℓ` the cost is ≥ `ℓ` (wall penalties are ≥ 1) and `h` falls by at most `(1 − ε) ℓ`,
//! so the key grows by at least `ε · ℓ ≥ ε · cell` (2 mm at 0.25 m cells) less a few `f32`
//! roundings of `d`, `h` and the key (≈ 10⁻⁵ m at 100 m): strictly, for any field value under
//! ≈ 4 km. So every cell is closed after its optimal predecessor, with its final value, and
//! after every key below `K` is popped, every cell whose key would be below `K` is closed: an
//! open cell has `d ≥ K − h` (up to one rounding of `K`). A query is answered as soon as what it
//! reads is closed or provably above what it is compared with.
//!
//! * [`GoalSearch::distance`] is [`Field::at_point`](super::nav::Field::at_point): the point's
//!   own cell when reachable, else the least value of a free cell within 1 m (first in scan
//!   order), searched towards that cell or box.
//! * [`GoalSearch::descend`] is [`Field::descend`](super::nav::Field::descend): from the entry
//!   cell, the steepest neighbour each step (first in neighbour order among equals), each
//!   neighbour closed, or shown to lie above the best so far, by continuing the same search a
//!   little past the entry. The corner rule's finiteness tests read as on the full field because
//!   a closed cell has had all its moves relaxed.
//!
//! The search is kept between queries, as a lazy Dijkstra would be: closed values are final
//! whatever the target, and an open cell whose optimal predecessor is closed already holds its
//! final value, so a query for another target re-keys the open cells (`aim`) and
//! goes on. SF reads one estimate's field from several robots over many steps, each a cell or
//! two from where it last read. With no target (`h = 0`) the search is Dijkstra, which
//! [`Field::new`](super::nav::Field::new) runs to the end.
//!
//! The octile bound is weak indoors (walls, doors facing away, corridor detours); with the
//! site's [`Landmarks`] the bound is the larger of the two, and reads of stale estimates
//! across the building expand a band along the route instead of most of the floor between.
//! Measured (n = 4, 60–100 scenarios, one thread, interleaved runs): SF ≈ 78 ms per episode with
//! the lazy Dijkstra this replaced, ≈ 70 with the octile bound alone, ≈ 46 with 3 landmarks.
use super::landmarks::Landmarks;
use super::nav::{descend_from, entry_cells, Descent, NavCosts, UNREACHED};
use crate::map::grid::NEIGHBOURS;
use crate::map::Grid;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;

/// The heuristic's slack: `h` is `1 − EPSILON` times the octile distance (module docs).
const EPSILON: f64 = 1.0 / 128.0;

/// The heap key of a cell at a value: the value's bits in the high half, the cell in the low
/// half, so that the integer order is least value, then least cell (values are ≥ 0, whose
/// `f32` bit patterns order as the values do).
#[inline]
fn key(f: f32, idx: usize) -> u64 {
    u64::from(f.to_bits()) << 32 | idx as u64
}

/// The cell of a key.
#[inline]
fn unkey(k: u64) -> usize {
    (k & 0xffff_ffff) as usize
}

/// A target box in cell coordinates, `(x0, y0, x1, y1)` inclusive.
type Target = (i64, i64, i64, i64);

/// The field to one set of sources on one map's [`NavCosts`], searched only as far as its
/// queries need (module docs).
#[derive(Clone, Debug)]
pub struct GoalSearch {
    costs: Arc<NavCosts>,
    nx: usize,
    /// `(1 − ε) · cell`, metres: the heuristic per octile cell step.
    unit: f64,
    dist: Vec<f32>,
    closed: Vec<bool>,
    /// Every cell given a value, so that [`GoalSearch::reseed`] resets those alone.
    touched: Vec<u32>,
    /// [`key`]s, least first.
    heap: BinaryHeap<Reverse<u64>>,
    /// What `h` aims at; `None`: nothing, `h = 0` (Dijkstra).
    target: Option<Target>,
    /// Landmark distances for a tighter bound ([`Landmarks`]), if given.
    landmarks: Option<Arc<Landmarks>>,
    /// The target's landmark constants ([`Landmarks::aim`]).
    aimed: Vec<(f32, f32)>,
}

impl GoalSearch {
    /// The field to `sources` (cell indices of `grid`; impassable ones are kept as sources
    /// anyway), nothing expanded yet; `costs` (and `landmarks`, which only speed the search up)
    /// must be of `grid`.
    pub fn new(
        grid: &Grid,
        costs: Arc<NavCosts>,
        landmarks: Option<Arc<Landmarks>>,
        sources: &[usize],
    ) -> GoalSearch {
        let n = grid.nx * grid.ny;
        let mut s = GoalSearch {
            costs,
            nx: grid.nx,
            unit: (1.0 - EPSILON) * grid.cell,
            dist: vec![UNREACHED; n],
            closed: vec![false; n],
            touched: Vec::new(),
            heap: BinaryHeap::new(),
            target: None,
            aimed: Vec::new(),
            landmarks,
        };
        s.reseed(sources);
        s
    }

    /// The field to new `sources`, as [`GoalSearch::new`] would start it, in this one's
    /// buffers (only the cells it touched are reset).
    pub fn reseed(&mut self, sources: &[usize]) {
        for &i in &self.touched {
            self.dist[i as usize] = UNREACHED;
            self.closed[i as usize] = false;
        }
        self.touched.clear();
        self.heap.clear();
        self.target = None;
        for &s in sources {
            if self.dist.get(s).is_some_and(|&d| d > 0.0) {
                self.dist[s] = 0.0;
                self.touched.push(s as u32);
                self.heap.push(Reverse(key(0.0, s)));
            }
        }
    }

    /// The whole field (Dijkstra to the end), as [`Field::new`](super::nav::Field::new)
    /// returns it.
    pub fn into_full(mut self) -> Vec<f32> {
        self.aim(None);
        while self.pop().is_some() {}
        self.dist
    }

    /// [`Field::at_point`](super::nav::Field::at_point) of the full field.
    pub fn distance(&mut self, grid: &Grid, p: (f64, f64)) -> f32 {
        self.entry(grid, p).map_or(UNREACHED, |i| self.dist[i])
    }

    /// [`Field::descend`](super::nav::Field::descend) of the full field: the path from `p`
    /// down to a source, as cell centres (starting at `p` itself); `None` if `p` cannot reach
    /// one.
    pub fn descend(&mut self, grid: &Grid, p: (f64, f64)) -> Option<Vec<(f64, f64)>> {
        let entry = self.entry(grid, p)?;
        // The entry is closed, and so is each cell the descent moves to, so their neighbours
        // read as on the full field (module docs).
        descend_from(self, grid, p, entry)
    }

    /// Searches until the cell `Field::entry` reads for `p` is known — the own cell when it is
    /// reachable, else the least free cell within 1 m (first in scan order) once no open cell
    /// there can be lower or equal — and returns it (closed); `None` when nothing within 1 m
    /// is reachable.
    fn entry(&mut self, grid: &Grid, p: (f64, f64)) -> Option<usize> {
        let (cx, cy) = grid.cell_of(p.0, p.1)?;
        let own = cy * grid.nx + cx;
        let (x, y) = (cx as i64, cy as i64);
        let k = entry_cells(grid);
        if self.costs.passable(own) || self.dist[own] == 0.0 {
            if !self.closed[own] {
                self.aim(Some((x, y, x, y)));
                while !self.closed[own] {
                    if self.pop().is_none() {
                        // Unreachable: the whole field is closed; the box decides.
                        return self.least_in_box(grid, (x, y), k);
                    }
                }
            }
            return Some(own);
        }
        // Aimed at the box, an open box cell's value is at least the least key (its `h` is 0):
        // pop until that key is above the least closed value in the box.
        self.aim(Some((x - k, y - k, x + k, y + k)));
        let mut m = self.least_in_box(grid, (x, y), k).map(|j| self.dist[j]);
        while let Some(f) = self.peek() {
            if m.is_some_and(|m| f > m) {
                break;
            }
            let Some(i) = self.pop() else { break };
            let (ix, iy) = (i % self.nx, i / self.nx);
            if (ix as i64 - x).abs() <= k && (iy as i64 - y).abs() <= k && grid.free_at(i) {
                let d = self.dist[i];
                m = Some(m.map_or(d, |m| m.min(d)));
            }
        }
        self.least_in_box(grid, (x, y), k)
    }

    /// The closed free cell of least value within `k` cells of `c`, first in scan order.
    fn least_in_box(&self, grid: &Grid, c: (i64, i64), k: i64) -> Option<usize> {
        let mut best: Option<(f32, usize)> = None;
        for jy in c.1 - k..=c.1 + k {
            for jx in c.0 - k..=c.0 + k {
                if !grid.free_cell(jx, jy) {
                    continue;
                }
                let j = jy as usize * grid.nx + jx as usize;
                let d = self.dist[j];
                if self.closed[j] && best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, j));
                }
            }
        }
        best.map(|(_, j)| j)
    }

    /// Continues the search until cell `j` is closed or provably above `bound`: every cell
    /// whose key `fl(d + h)` is below the least key `K` is closed, so an open `j` has
    /// `d ≥ K − h − ulp(K)` (checked with twice that slack, in `f64`).
    fn resolve(&mut self, j: usize, bound: f32) {
        let h = f64::from(self.h(j));
        while !self.closed[j] {
            match self.peek() {
                Some(f) if f64::from(f) * (1.0 - 2.5e-7) - h <= f64::from(bound) => {
                    self.pop();
                }
                _ => return,
            }
        }
    }

    /// Points `h` at `target`: every open cell re-keyed once, stale items dropped.
    fn aim(&mut self, target: Option<Target>) {
        if self.target == target {
            return;
        }
        self.target = target;
        if let (Some(lm), Some((x0, y0, x1, y1))) = (&self.landmarks, target) {
            let (nx, ny) = (self.nx as i64, (self.dist.len() / self.nx.max(1)) as i64);
            let cells = (y0.max(0)..=y1.min(ny - 1))
                .flat_map(|y| (x0.max(0)..=x1.min(nx - 1)).map(move |x| (y * nx + x) as usize));
            lm.aim(cells, &mut self.aimed);
        }
        let mut items = std::mem::take(&mut self.heap).into_vec();
        // Duplicates of an open cell get the same key: the second pops as stale.
        items.retain(|Reverse(k)| !self.closed[unkey(*k)]);
        for Reverse(k) in &mut items {
            let c = unkey(*k);
            *k = key(self.dist[c] + self.h(c), c);
        }
        self.heap = BinaryHeap::from(items);
    }

    /// The least key in the heap.
    #[inline]
    fn peek(&self) -> Option<f32> {
        self.heap
            .peek()
            .map(|Reverse(k)| f32::from_bits((k >> 32) as u32))
    }

    /// Pops the least item; unless its cell is already closed, closes it and relaxes its
    /// moves. The cell popped.
    #[inline]
    fn pop(&mut self) -> Option<usize> {
        let Reverse(k) = self.heap.pop()?;
        let i = unkey(k);
        if self.closed[i] {
            return Some(i);
        }
        self.closed[i] = true;
        let d = self.dist[i];
        let (ix, iy) = self.coords(i);
        let costs = &*self.costs;
        for (j, dir) in costs.passage.moves.from_dirs(i) {
            if self.closed[j] {
                continue;
            }
            let nd = d + costs.step[j][usize::from(dir >= 4)];
            let old = self.dist[j];
            if nd < old {
                if old == UNREACHED {
                    self.touched.push(j as u32);
                }
                self.dist[j] = nd;
                let (dx, dy) = NEIGHBOURS[dir];
                let h = self.h_at(j, ix + dx, iy + dy);
                self.heap.push(Reverse(key(nd + h, j)));
            }
        }
        Some(i)
    }

    /// The heuristic at cell `i` (module docs).
    #[inline]
    fn h(&self, i: usize) -> f32 {
        let (x, y) = self.coords(i);
        self.h_at(i, x, y)
    }

    /// The heuristic at cell `i` = `(x, y)`: `(1 − ε)` × the larger of the octile distance to
    /// the target box and the landmark bounds, metres (0 without a target).
    #[inline]
    fn h_at(&self, i: usize, x: i64, y: i64) -> f32 {
        let Some((x0, y0, x1, y1)) = self.target else {
            return 0.0;
        };
        let dx = (x0 - x).max(x - x1).max(0) as f64;
        let dy = (y0 - y).max(y - y1).max(0) as f64;
        let octile = dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy);
        let h = (self.unit * octile) as f32;
        match &self.landmarks {
            Some(lm) => h.max(lm.bound(i, &self.aimed) * (1.0 - EPSILON as f32)),
            None => h,
        }
    }

    /// `(x, y)` of cell `i`, by one 32-bit division where the grid allows.
    #[inline]
    fn coords(&self, i: usize) -> (i64, i64) {
        match (u32::try_from(i), u32::try_from(self.nx)) {
            (Ok(i), Ok(nx)) if nx > 0 => (i64::from(i % nx), i64::from(i / nx)),
            _ => ((i % self.nx) as i64, (i / self.nx) as i64),
        }
    }
}

impl Descent for GoalSearch {
    fn value(&self, i: usize) -> f32 {
        self.dist.get(i).copied().unwrap_or(UNREACHED)
    }

    fn resolve(&mut self, j: usize, bound: f32) {
        GoalSearch::resolve(self, j, bound);
    }
}

#[cfg(test)]
impl GoalSearch {
    /// Cells given a value so far (for the tests' cost checks).
    pub(crate) fn touched(&self) -> usize {
        self.touched.len()
    }
}

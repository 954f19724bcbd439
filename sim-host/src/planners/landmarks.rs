//! Landmark distances (ALT: A*, landmarks, triangle inequality) for [`GoalSearch`]'s bound:
//! for a few landmark cells `L`, every cell's route cost from `L` (`F_L`) and to `L` (`B_L`),
//! on the same costs the search sums. By the triangle inequality a route from `v` to a target
//! `t` costs at least `F_L(t) − F_L(v)` and `B_L(v) − B_L(t)`; inside a building those bounds
//! see the walls the octile distance ignores (a room whose door faces away, a corridor's
//! detour), so the search towards a far robot expands a band along the route instead of most
//! of the floor between.
//!
//! Exactness does not depend on the landmarks: the bound only has to be consistent along every
//! move up to `f32` rounding, which it is (`F_L(v) ≤ F_L(u) + c(u, v)` is how `F_L` was summed;
//! likewise `B_L`), and [`GoalSearch`] scales it by `1 − ε` like the octile bound, so its keys
//! still grow strictly along every optimal move (`goal_search.rs`'s module docs).
//!
//! Landmarks are picked by farthest-point sampling on `F` (the first the passable cell farthest
//! from the lowest-index passable cell, each next the one farthest from all chosen: ties to the
//! lower index), so they sit in the building's extremities, where ALT bounds are tightest. A
//! cell another landmark's component does not reach has no bound from it (its values are
//! infinite; moves never leave a component, so the bound stays consistent).
//!
//! [`GoalSearch`]: super::goal_search::GoalSearch
use super::goal_search::GoalSearch;
use super::nav::{NavCosts, UNREACHED};
use crate::map::Grid;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;

/// Landmarks per map: enough to bound most routes of a ten-room building tightly; each costs
/// two full Dijkstras once per site and 8 bytes per cell.
pub const LANDMARKS: usize = 3;

/// Every cell's route costs from and to each landmark.
#[derive(Debug)]
pub struct Landmarks {
    /// The landmark cells.
    cells: Vec<usize>,
    /// Per cell, `[F_0, B_0, F_1, B_1, …]`; where the landmark is not reachable `F = +∞` and
    /// `B = −∞`, so that both bounds read `−∞` there without a test ([`Landmarks::bound`]).
    table: Vec<f32>,
}

impl Landmarks {
    /// [`LANDMARKS`] landmarks (fewer on a map with fewer passable cells) on `costs` of `grid`.
    pub fn new(grid: &Grid, costs: &Arc<NavCosts>) -> Landmarks {
        let n = grid.nx * grid.ny;
        let k = LANDMARKS;
        let mut cells = Vec::with_capacity(k);
        let mut table = vec![UNREACHED; n * 2 * k];
        let Some(first) = (0..n).find(|&i| costs.passable(i)) else {
            return Landmarks {
                cells,
                table: Vec::new(),
            };
        };
        // The farthest-point distance: to the nearest landmark chosen so far.
        let mut near = GoalSearch::new(grid, costs.clone(), None, &[first]).into_full();
        for l in 0..k {
            let Some(next) = farthest(&near, costs) else {
                break;
            };
            let f = GoalSearch::new(grid, costs.clone(), None, &[next]).into_full();
            let b = backward(costs, next, n);
            for (i, (fv, bv)) in f.iter().zip(&b).enumerate() {
                table[i * 2 * k + 2 * l] = *fv;
                table[i * 2 * k + 2 * l + 1] = if bv.is_finite() { *bv } else { -UNREACHED };
            }
            for (m, fv) in near.iter_mut().zip(&f) {
                if l == 0 {
                    *m = *fv;
                } else {
                    *m = m.min(*fv);
                }
            }
            cells.push(next);
        }
        Landmarks { cells, table }
    }

    /// The landmark cells.
    pub fn cells(&self) -> &[usize] {
        &self.cells
    }

    /// `(F_L, B_L)` of cell `i` for landmark `l`, `(+∞, −∞)` where (or off the table) `L`
    /// is not reachable.
    #[inline]
    pub fn at(&self, i: usize, l: usize) -> (f32, f32) {
        let base = (i * LANDMARKS + l) * 2;
        match self.table.get(base..base + 2) {
            Some(&[f, b]) => (f, b),
            _ => (UNREACHED, -UNREACHED),
        }
    }

    /// A target's constants for [`Landmarks::bound`]: per landmark `(min F_L, max B_L)` over
    /// the target cells it reaches, `(−∞, +∞)` (no bound) if it reaches none.
    pub fn aim(&self, cells: impl Iterator<Item = usize>, out: &mut Vec<(f32, f32)>) {
        out.clear();
        out.resize(self.len(), (-UNREACHED, UNREACHED));
        let mut seen = vec![false; self.len()];
        for t in cells {
            for (l, o) in out.iter_mut().enumerate() {
                let (f, b) = self.at(t, l);
                if f.is_finite() {
                    *o = if seen[l] {
                        (o.0.min(f), o.1.max(b))
                    } else {
                        (f, b)
                    };
                    seen[l] = true;
                }
            }
        }
    }

    /// The landmark lower bound on the route cost from cell `i` to a target with constants
    /// `aimed` ([`Landmarks::aim`]): `max_L max(min F_L − F_L(i), B_L(i) − max B_L)`, `−∞`
    /// where no landmark bounds it. Branch-free: the infinities of unreachable cells and of
    /// unbounded landmarks make their terms `−∞`.
    #[inline]
    pub fn bound(&self, i: usize, aimed: &[(f32, f32)]) -> f32 {
        let base = i * LANDMARKS * 2;
        let Some(row) = self.table.get(base..base + 2 * aimed.len()) else {
            return -UNREACHED;
        };
        let mut h = -UNREACHED;
        for (fb, &(fmin, bmax)) in row.chunks_exact(2).zip(aimed) {
            h = h.max(fmin - fb[0]).max(fb[1] - bmax);
        }
        h
    }

    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether there are none (a map without passable cells).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// The passable cell with the largest finite value of `near` (ties: the lower index).
fn farthest(near: &[f32], costs: &NavCosts) -> Option<usize> {
    let mut best: Option<(f32, usize)> = None;
    for (i, &d) in near.iter().enumerate() {
        if d.is_finite() && costs.passable(i) && best.is_none_or(|(b, _)| d > b) {
            best = Some((d, i));
        }
    }
    best.map(|(_, i)| i)
}

/// Every cell's route cost *to* `target`: Dijkstra on the reversed moves (the passage's moves
/// are symmetric), a move `j → i` costing what stepping into `i` costs.
fn backward(costs: &NavCosts, target: usize, n: usize) -> Vec<f32> {
    let mut dist = vec![UNREACHED; n];
    let mut heap = BinaryHeap::new();
    dist[target] = 0.0;
    heap.push(Reverse((0f32.to_bits(), target)));
    while let Some(Reverse((bits, i))) = heap.pop() {
        let d = f32::from_bits(bits);
        if d > dist[i] {
            continue;
        }
        for (j, dir) in costs.passage.moves.from_dirs(i) {
            let nd = costs.step[i][usize::from(dir >= 4)] + d;
            if nd < dist[j] {
                dist[j] = nd;
                heap.push(Reverse((nd.to_bits(), j)));
            }
        }
    }
    dist
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planners::nav::DriveLimits;

    /// The bounds hold on the default building: for random pairs, the route cost from `v` to
    /// `t` (a full field from `v`) is at least both landmark bounds, and `B_L` is the cost to
    /// the landmark (the field from the cell read at the landmark, up to the order of the
    /// `f32` sums).
    #[test]
    fn landmark_bounds_hold() {
        let s = crate::scenario::Scenario::default();
        let g = crate::map::generate(&s.map).unwrap().grid;
        let costs = Arc::new(NavCosts::new(
            &g,
            DriveLimits::from_scenario(&s).path_clearance(),
        ));
        let lm = Landmarks::new(&g, &costs);
        assert_eq!(lm.len(), LANDMARKS);
        let passable: Vec<usize> = (0..g.nx * g.ny).filter(|&i| costs.passable(i)).collect();
        let mut rng = crate::scenario::rng::stream(5, "test.landmarks");
        for _ in 0..20 {
            let v = passable[crate::humans::chain::below(&mut rng, passable.len())];
            let from_v = GoalSearch::new(&g, costs.clone(), None, &[v]).into_full();
            for l in 0..lm.len() {
                let (_, b) = lm.at(v, l);
                let b = if b.is_finite() { b } else { UNREACHED };
                let want = from_v[lm.cells()[l]];
                assert!(
                    (b - want).abs() <= 1e-4 * want.max(1.0),
                    "B_{l}({v}): {b} vs {want}"
                );
            }
            for _ in 0..50 {
                let t = passable[crate::humans::chain::below(&mut rng, passable.len())];
                let d = from_v[t];
                for l in 0..lm.len() {
                    let ((fv, bv), (ft, bt)) = (lm.at(v, l), lm.at(t, l));
                    if d.is_finite() {
                        assert!(ft - fv <= d + 1e-3 && bv - bt <= d + 1e-3, "{v} → {t}");
                    }
                    let mut aimed = Vec::new();
                    lm.aim([t].into_iter(), &mut aimed);
                    assert!(lm.bound(v, &aimed) <= d + 1e-3);
                }
            }
        }
    }
}

//! A* on the occupancy grid with a wall clearance, 8-connected, no corner cutting.
//!
//! Humans plan with a clearance of `humans.wall_buffer` (the paper's shaded buffer region),
//! robots with their radius. The search is deterministic: ties on `f` are broken by `g` and
//! then by cell index, so the same query gives the same path on every run and thread.
use super::cells::Passage;
use super::grid::Grid;
use std::collections::BinaryHeap;

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// Reusable A* scratch (generation-stamped, so a search costs no clearing).
#[derive(Clone, Debug, Default)]
pub struct AStar {
    cells: Vec<Slot>,
    generation: u32,
    heap: BinaryHeap<Node>,
}

/// What the search keeps of a cell, together: a relaxation reads and writes one slot.
#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    /// Cost so far; valid when `stamp` is the current generation.
    g: f64,
    parent: u32,
    /// The generation that last reached the cell.
    stamp: u32,
    /// The generation that closed the cell.
    closed: u32,
}

/// A heap entry, ordered as the search pops: least `f`, then largest `g` (deeper), then least
/// cell. `f` and `g` are ≥ 0, whose `f64` bit patterns order as the values do, so the order is
/// one integer tuple compare instead of two float `total_cmp`s.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Node(std::cmp::Reverse<(u64, std::cmp::Reverse<u64>, u32)>);

impl Node {
    #[inline]
    fn new(f: f64, g: f64, idx: usize) -> Node {
        Node(std::cmp::Reverse((
            f.to_bits(),
            std::cmp::Reverse(g.to_bits()),
            idx as u32,
        )))
    }

    #[inline]
    fn g(self) -> f64 {
        f64::from_bits(self.0 .0 .1 .0)
    }

    #[inline]
    fn idx(self) -> usize {
        self.0 .0 .2 as usize
    }
}

impl AStar {
    /// Shortest 8-connected path between the cells of `start` and `goal` through the cells of
    /// `passage` (of `grid`: wall distance at least its clearance; the start and goal cells
    /// themselves only need to be free). Returns cell-centre waypoints from start to goal, or
    /// `None` if unreachable.
    pub fn find(
        &mut self,
        grid: &Grid,
        passage: &Passage,
        start: (f64, f64),
        goal: (f64, f64),
    ) -> Option<Vec<(f64, f64)>> {
        let s = grid.index_of(start.0, start.1)?;
        let t = grid.index_of(goal.0, goal.1)?;
        if !grid.free_at(s) || !grid.free_at(t) {
            return None;
        }
        let n = grid.nx * grid.ny;
        if self.cells.len() != n {
            self.cells = vec![Slot::default(); n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.cells.fill(Slot::default());
            self.generation = 1;
        }
        let gen = self.generation;
        let (tx, ty) = ((t % grid.nx) as f64, (t / grid.nx) as f64);
        let h = |i: usize| {
            let (ix, iy) = grid.coords(i);
            let dx = (ix as f64 - tx).abs();
            let dy = (iy as f64 - ty).abs();
            dx.max(dy) + (SQRT2 - 1.0) * dx.min(dy)
        };
        // The goal is passable whatever its wall distance: next to it (where it can be a
        // move's target or a diagonal's side cell) the moves are read with it included, the
        // passage's precomputed moves everywhere else.
        let passable = |i: usize| i == t || passage.cells.contains(i);
        let (tx_i, ty_i) = grid.coords(t);
        let near_goal = |i: usize| {
            let (ix, iy) = grid.coords(i);
            ix.abs_diff(tx_i) <= 1 && iy.abs_diff(ty_i) <= 1
        };
        self.heap.clear();
        self.cells[s] = Slot {
            g: 0.0,
            parent: s as u32,
            stamp: gen,
            closed: self.cells[s].closed,
        };
        self.heap.push(Node::new(h(s), 0.0, s));
        while let Some(node) = self.heap.pop() {
            let (g, i) = (node.g(), node.idx());
            if self.cells[i].closed == gen {
                continue;
            }
            self.cells[i].closed = gen;
            if i == t {
                return Some(self.unwind(grid, s, t));
            }
            let mut relax = |(j, diagonal): (usize, bool)| {
                let c = &mut self.cells[j];
                if c.closed == gen {
                    return;
                }
                let ng = g + if diagonal { SQRT2 } else { 1.0 };
                if c.stamp != gen || ng < c.g {
                    c.stamp = gen;
                    c.g = ng;
                    c.parent = i as u32;
                    self.heap.push(Node::new(ng + h(j), ng, j));
                }
            };
            if near_goal(i) {
                grid.neighbours(i, passable).for_each(&mut relax);
            } else {
                passage.moves.from(i).for_each(&mut relax);
            }
        }
        None
    }

    fn unwind(&self, grid: &Grid, s: usize, t: usize) -> Vec<(f64, f64)> {
        let mut cells = vec![t];
        let mut i = t;
        while i != s {
            i = self.cells[i].parent as usize;
            cells.push(i);
        }
        cells.reverse();
        cells.into_iter().map(|c| grid.centre(c)).collect()
    }
}

/// Length of a polyline, metres.
pub fn path_length(path: &[(f64, f64)]) -> f64 {
    path.windows(2)
        .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room_with_wall() -> Grid {
        // 10 × 6 m; a wall column at x ∈ [5, 5.25) for y < 4.5 (gap above).
        let (nx, ny, c) = (40, 24, 0.25);
        let mut free = vec![true; nx * ny];
        for iy in 0..18 {
            free[iy * nx + 20] = false;
        }
        Grid::from_free(nx, ny, c, free)
    }

    #[test]
    fn straight_line_when_open() {
        let g = room_with_wall();
        let p = AStar::default()
            .find(&g, &Passage::new(&g, 0.0), (1.1, 5.1), (3.1, 5.1))
            .unwrap();
        assert!((path_length(&p) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn goes_around_the_wall_and_keeps_clearance() {
        let g = room_with_wall();
        let mut a = AStar::default();
        let (half, open) = (Passage::new(&g, 0.5), Passage::new(&g, 0.0));
        let p = a.find(&g, &half, (2.1, 1.1), (8.1, 1.1)).unwrap();
        assert!(p.iter().all(|&(x, y)| g.is_free(x, y)));
        // Every interior waypoint keeps the clearance.
        for &(x, y) in &p[1..p.len() - 1] {
            assert!(g.wall_distance(x, y) >= 0.5, "({x},{y})");
        }
        // It must pass above the wall (y ≥ 4.5).
        assert!(p.iter().any(|&(_, y)| y > 4.5));
        // Same query, same path (scratch reuse).
        assert_eq!(a.find(&g, &half, (2.1, 1.1), (8.1, 1.1)).unwrap(), p);
        // Too much clearance: the 1.5 m gap can't hold 1.0 m on both sides.
        assert!(a
            .find(&g, &Passage::new(&g, 1.0), (2.1, 1.1), (8.1, 1.1))
            .is_none());
        // Walls and outside are not valid endpoints.
        assert!(a.find(&g, &open, (5.1, 1.0), (8.1, 1.1)).is_none());
        assert!(a.find(&g, &open, (-1.0, 1.0), (8.1, 1.1)).is_none());
    }
}

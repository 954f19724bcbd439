//! Sets of grid cells and the moves a grid search makes between them, computed once per map.
//!
//! The hot loops of the simulator and the planners — the LiDAR's cell walk, the humans' chord
//! test, a route field's or a route's expansion — each ask one question per cell many
//! millions of times an episode: is this cell in the set (free, or far enough from a wall)?
//! and which of its eight neighbours can a search step to? Both are answered here from tables
//! built once: a bit per cell ([`CellSet`], one word load and a shift; the default map's
//! 51 200 cells take 6.4 kB, at home in L1) and a byte per cell of allowed moves ([`Moves`]:
//! one load instead of up to twelve set tests for the eight neighbours and the corner rule).
use super::grid::{Grid, NEIGHBOURS};

/// Whether a disc keeping `clearance` from every wall may stand on cell `idx`: the cell is
/// free and its wall distance is at least `clearance` (the one definition of passable, for
/// the baselines' routes, the humans' routes and MCPP's).
#[inline]
pub fn passable(grid: &Grid, idx: usize, clearance: f64) -> bool {
    grid.free_at(idx) && grid.wall_distance_at(idx) >= clearance
}

/// A set of cell indices `0..len`, one bit each (bit `i % 64` of word `i / 64`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CellSet {
    words: Vec<u64>,
}

impl CellSet {
    /// The cells `i < len` for which `member(i)` holds.
    pub fn from_fn(len: usize, mut member: impl FnMut(usize) -> bool) -> CellSet {
        let mut words = vec![0u64; len.div_ceil(64)];
        for i in (0..len).filter(|&i| member(i)) {
            words[i / 64] |= 1 << (i % 64);
        }
        CellSet { words }
    }

    /// Whether cell `i` is in the set (false past the end).
    #[inline]
    pub fn contains(&self, i: usize) -> bool {
        self.words
            .get(i / 64)
            .is_some_and(|w| w >> (i % 64) & 1 != 0)
    }
}

/// The cells a disc keeping `clearance` from every wall may stand on (free, wall distance
/// ≥ `clearance`), and the 8-connected moves between them: what the baselines' route fields
/// and the humans' and MCPP's A* search on.
#[derive(Clone, Debug)]
pub struct Passage {
    /// The clearance the passage was built for, metres.
    pub clearance: f64,
    /// The passable cells.
    pub cells: CellSet,
    /// The moves between passable cells.
    pub moves: Moves,
}

impl Passage {
    /// The passage of `grid` at `clearance`.
    pub fn new(grid: &Grid, clearance: f64) -> Passage {
        let cells = CellSet::from_fn(grid.nx * grid.ny, |i| passable(grid, i, clearance));
        let moves = Moves::new(grid, &cells);
        Passage {
            clearance,
            cells,
            moves,
        }
    }
}

/// Per cell, the moves out of it that [`Grid::neighbours`] yields for a set of passable
/// cells (into a passable cell, a diagonal only when both side cells are passable): bit `k`
/// for [`NEIGHBOURS`]`[k]`, so bits 4–7 are the diagonals. A cell need not be passable
/// itself to have moves (a search may start on an impassable source).
#[derive(Clone, Debug)]
pub struct Moves {
    mask: Vec<u8>,
    /// The cell-index offset of each move.
    offset: [isize; 8],
}

impl Moves {
    /// The moves between the cells of `passable` on `grid`.
    pub fn new(grid: &Grid, passable: &CellSet) -> Moves {
        let nx = grid.nx as isize;
        let offset = NEIGHBOURS.map(|(dx, dy)| dy as isize * nx + dx as isize);
        let mask = (0..grid.nx * grid.ny)
            .map(|i| {
                grid.neighbours(i, |j| passable.contains(j))
                    .fold(0u8, |m, (j, _)| {
                        let d = j as isize - i as isize;
                        m | offset.iter().position(|&o| o == d).map_or(0, |k| 1 << k)
                    })
            })
            .collect();
        Moves { mask, offset }
    }

    /// The moves out of cell `i`: `(neighbour, diagonal)`, in [`NEIGHBOURS`] order (none for
    /// a cell off the grid).
    #[inline]
    pub fn from(&self, i: usize) -> impl Iterator<Item = (usize, bool)> + '_ {
        self.from_dirs(i).map(|(j, k)| (j, k >= 4))
    }

    /// [`Moves::from`] with each move's index `k` into [`NEIGHBOURS`] (its `(dx, dy)`;
    /// `k ≥ 4`: diagonal) instead of the diagonal flag.
    #[inline]
    pub fn from_dirs(&self, i: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let mut bits = self.mask.get(i).copied().unwrap_or(0);
        std::iter::from_fn(move || {
            if bits == 0 {
                return None;
            }
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            // The mask holds only neighbours inside the grid.
            Some((i.wrapping_add_signed(self.offset[k]), k))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The moves are exactly what `Grid::neighbours` yields, cell by cell, on the default map
    /// at the humans' and the robots' clearances and with everything passable.
    #[test]
    fn moves_are_the_grid_neighbours() {
        let s = crate::scenario::Scenario::default();
        let g = crate::map::generate(&s.map).unwrap().grid;
        for clearance in [0.0, 0.5, 0.7] {
            let p = Passage::new(&g, clearance);
            for i in 0..g.nx * g.ny {
                let want: Vec<_> = g.neighbours(i, |j| p.cells.contains(j)).collect();
                let got: Vec<_> = p.moves.from(i).collect();
                assert_eq!(got, want, "cell {i} at {clearance} m");
                assert_eq!(p.cells.contains(i), passable(&g, i, clearance));
            }
            assert!(!p.cells.contains(g.nx * g.ny + 64));
            assert_eq!(p.moves.from(g.nx * g.ny).count(), 0);
        }
    }
}

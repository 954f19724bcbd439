//! The occupancy grid: free/wall cells, the wall-distance field, and the geometric queries the
//! sensors and planners need.
//!
//! Cell `(ix, iy)` covers `[ix·c, (ix+1)·c) × [iy·c, (iy+1)·c)`; index `iy·nx + ix`. Everything
//! outside the grid is wall.
use super::cells::CellSet;
use crate::math;
use cisense_runtime::contact::disc_square_contact;

/// Occupancy grid with a Euclidean wall-distance field.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Cell size, metres.
    pub cell: f64,
    free: Vec<u8>,
    /// The free mask framed by one wall cell on every side (`(nx + 2) × (ny + 2)`, row-major),
    /// a bit per cell: a ray walk needs no bounds check of its own (the frame stops it) and
    /// the default map's mask is 6.5 kB, at home in L1.
    framed: CellSet,
    wall_dist: Vec<f32>,
    /// `1 / cell` when the cell is a power of two (then `v · inv_cell` is `v / cell` bit for
    /// bit: both are the correctly rounded `v · 2⁻ᵏ`), else 0.
    inv_cell: f64,
}

/// The 8 neighbour offsets `(dx, dy)`, in the order every grid search visits them: the four
/// straight moves, then the four diagonals.
pub const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl Grid {
    /// A grid from a free mask (`free[iy*nx+ix]`); computes the distance field.
    pub fn from_free(nx: usize, ny: usize, cell: f64, free: Vec<bool>) -> Grid {
        assert_eq!(free.len(), nx * ny, "free mask size");
        let free: Vec<u8> = free.into_iter().map(u8::from).collect();
        let wall_dist = distance_field(nx, ny, cell, &free);
        let framed = CellSet::from_fn((nx + 2) * (ny + 2), |at| {
            let (x, y) = (at % (nx + 2), at / (nx + 2));
            (1..=nx).contains(&x) && (1..=ny).contains(&y) && free[(y - 1) * nx + x - 1] != 0
        });
        Grid {
            nx,
            ny,
            cell,
            free,
            framed,
            wall_dist,
            inv_cell: if is_pow2(cell) { 1.0 / cell } else { 0.0 },
        }
    }

    /// Cell coordinates of a point, if inside the grid.
    #[inline]
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let ix = self.in_cells(x) as usize;
        let iy = self.in_cells(y) as usize;
        (ix < self.nx && iy < self.ny).then_some((ix, iy))
    }

    /// `v / cell`, by a multiplication where that is exact (a power-of-two cell, as the
    /// default 0.25 m): the grid's lookups run on every sample of every sensor.
    #[inline]
    pub fn in_cells(&self, v: f64) -> f64 {
        if self.inv_cell != 0.0 {
            v * self.inv_cell
        } else {
            v / self.cell
        }
    }

    /// Linear index of a point's cell.
    #[inline]
    pub fn index_of(&self, x: f64, y: f64) -> Option<usize> {
        self.cell_of(x, y).map(|(ix, iy)| iy * self.nx + ix)
    }

    /// `(ix, iy)` of a cell by linear index, in 32-bit arithmetic where the grid allows (a
    /// 64-bit division costs several times a 32-bit one, and every grid search divides per
    /// cell it visits).
    #[inline]
    pub fn coords(&self, i: usize) -> (usize, usize) {
        match (u32::try_from(i), u32::try_from(self.nx)) {
            (Ok(i), Ok(nx)) if nx > 0 => ((i % nx) as usize, (i / nx) as usize),
            _ => (i % self.nx, i / self.nx),
        }
    }

    /// Centre of a cell by linear index.
    #[inline]
    pub fn centre(&self, idx: usize) -> (f64, f64) {
        let ix = idx % self.nx;
        let iy = idx / self.nx;
        ((ix as f64 + 0.5) * self.cell, (iy as f64 + 0.5) * self.cell)
    }

    /// The 8-connected neighbours of cell `i` that `passable` admits, as `(index, diagonal)`,
    /// in one fixed order, with A*'s no-corner-cutting rule: a diagonal step also needs both
    /// orthogonal cells it passes admitted. Every grid search (A*, the route regions, the
    /// navigation fields and their descent) walks the grid through this one iterator.
    pub fn neighbours<'a>(
        &'a self,
        i: usize,
        passable: impl Fn(usize) -> bool + 'a,
    ) -> impl Iterator<Item = (usize, bool)> + 'a {
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let (ix, iy) = self.coords(i);
        let (ix, iy) = (ix as i64, iy as i64);
        let at = move |x: i64, y: i64| (y * nx + x) as usize;
        NEIGHBOURS.into_iter().filter_map(move |(dx, dy)| {
            let (jx, jy) = (ix + dx, iy + dy);
            if jx < 0 || jy < 0 || jx >= nx || jy >= ny || !passable(at(jx, jy)) {
                return None;
            }
            let diagonal = dx != 0 && dy != 0;
            if diagonal && !(passable(at(jx, iy)) && passable(at(ix, jy))) {
                return None;
            }
            Some((at(jx, jy), diagonal))
        })
    }

    /// Whether a cell of the framed mask is free.
    #[inline]
    fn framed_free(&self, i: usize) -> bool {
        self.framed.contains(i)
    }

    /// Whether a cell (by index) is free.
    #[inline]
    pub fn free_at(&self, idx: usize) -> bool {
        self.free.get(idx).is_some_and(|&f| f != 0)
    }

    /// Whether a cell (by coordinates) is free; outside is wall.
    #[inline]
    pub fn free_cell(&self, ix: i64, iy: i64) -> bool {
        ix >= 0
            && iy >= 0
            && (ix as usize) < self.nx
            && (iy as usize) < self.ny
            && self.free[iy as usize * self.nx + ix as usize] != 0
    }

    /// Whether a point lies in a free cell.
    #[inline]
    pub fn is_free(&self, x: f64, y: f64) -> bool {
        self.index_of(x, y).is_some_and(|i| self.free[i] != 0)
    }

    /// Distance from the point's cell centre to the nearest wall cell centre, metres
    /// (0 in walls and outside).
    #[inline]
    pub fn wall_distance(&self, x: f64, y: f64) -> f64 {
        self.index_of(x, y)
            .map_or(0.0, |i| f64::from(self.wall_dist[i]))
    }

    /// Wall distance of a cell by index.
    #[inline]
    pub fn wall_distance_at(&self, idx: usize) -> f64 {
        self.wall_dist.get(idx).map_or(0.0, |&d| f64::from(d))
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.free.iter().filter(|&&f| f != 0).count()
    }

    /// The free mask as bytes (1 = free), row-major.
    pub fn raw_free(&self) -> &[u8] {
        &self.free
    }

    /// The paper's K-point occlusion test: the `k` points at fractions `i/(k+1)`, `i = 1..=k`,
    /// strictly between `a` and `b` all lie in free cells. The endpoints are not tested (the
    /// observer and target stand in free space by construction).
    #[inline]
    pub fn sample_points_free(&self, a: (f64, f64), b: (f64, f64), k: usize) -> bool {
        let inv = 1.0 / (k as f64 + 1.0);
        (1..=k).all(|i| {
            let t = i as f64 * inv;
            self.is_free(a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
        })
    }

    /// Walks from `a` toward `b` in steps of at most a quarter cell and returns the fraction
    /// `t ∈ [0, 1]` of the way that stays at least `clearance` from walls (1 = all of it).
    pub fn clear_fraction(&self, a: (f64, f64), b: (f64, f64), clearance: f64) -> f64 {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let n = ((len / (0.25 * self.cell)).ceil() as usize).max(1);
        let mut last = 0.0;
        for i in 1..=n {
            let t = i as f64 / n as f64;
            let p = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if !self.is_free(p.0, p.1) || self.wall_distance(p.0, p.1) < clearance {
                return last;
            }
            last = t;
        }
        1.0
    }

    /// The exact wall contact of a disc of `radius` whose centre moves from `a` to `b`: the
    /// fraction `t ∈ [0, 1)` of the move at which the disc first touches a wall cell (the
    /// closed square of a wall cell, or anything outside the grid), or `None` when the whole
    /// move is clear (so is a move of length 0); a centre off the grid is in contact at 0. The
    /// rule per wall cell (a disc already overlapping a wall may leave it) is
    /// [`cisense_runtime::contact::disc_square_contact`], which the runtime's wall shield
    /// (`cisense_runtime::shield::WallMap::move_clear`) runs in `f32`.
    pub fn disc_contact(&self, a: (f64, f64), b: (f64, f64), radius: f64) -> Option<f64> {
        let d = (b.0 - a.0, b.1 - a.1);
        if self.cell_of(a.0, a.1).is_none() {
            return Some(0.0);
        }
        if !(b.0.is_finite() && b.1.is_finite()) {
            return Some(0.0);
        }
        if d == (0.0, 0.0) {
            return None;
        }
        let c = self.cell;
        let r = radius.max(0.0);
        // Far from walls no cell can be touched: every wall square lies at least `D − c√2` from
        // `a` (`D` the wall distance of `a`'s cell, centre to centre; each centre within `c/√2`
        // of its square's points) and the move stays within `|d|` of `a`. The margin covers
        // the field's `f32` rounding and the interval arithmetic's.
        let clear = self.wall_distance(a.0, a.1) - std::f64::consts::SQRT_2 * c;
        if clear - (d.0 * d.0 + d.1 * d.1).sqrt() > r + 1e-4 {
            return None;
        }
        self.disc_contact_cells(a, b, r)
    }

    /// [`Grid::disc_contact`] by testing every wall cell in the move's box grown by `r`
    /// (`a` on the grid, `b` finite, `a ≠ b`, `r ≥ 0`).
    fn disc_contact_cells(&self, a: (f64, f64), b: (f64, f64), r: f64) -> Option<f64> {
        let c = self.cell;
        let d = (b.0 - a.0, b.1 - a.1);
        let lim = |v: f64, n: usize| (v / c).floor().clamp(-1.0, n as f64) as i64;
        let (ix0, ix1) = (
            lim(a.0.min(b.0) - r, self.nx),
            lim(a.0.max(b.0) + r, self.nx),
        );
        let (iy0, iy1) = (
            lim(a.1.min(b.1) - r, self.ny),
            lim(a.1.max(b.1) + r, self.ny),
        );
        let mut hit: Option<f64> = None;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                if self.free_cell(ix, iy) {
                    continue;
                }
                let sq = (
                    ix as f64 * c,
                    iy as f64 * c,
                    (ix + 1) as f64 * c,
                    (iy + 1) as f64 * c,
                );
                if let Some(t) = disc_square_contact(a, d, sq, r) {
                    if hit.is_none_or(|h| t < h) {
                        hit = Some(t);
                    }
                }
            }
        }
        hit
    }

    /// The exact distance from `(x, y)` to the nearest wall (the closed squares of the wall
    /// cells and everything outside the grid), searched within `max` metres (`max` if none).
    pub fn exact_wall_distance(&self, x: f64, y: f64, max: f64) -> f64 {
        let c = self.cell;
        let k = (max / c).ceil() as i64 + 1;
        let (cx, cy) = ((x / c).floor() as i64, (y / c).floor() as i64);
        let mut best = max;
        for iy in cy - k..=cy + k {
            for ix in cx - k..=cx + k {
                if self.free_cell(ix, iy) {
                    continue;
                }
                let (x0, y0) = (ix as f64 * c, iy as f64 * c);
                let dx = (x0 - x).max(x - (x0 + c)).max(0.0);
                let dy = (y0 - y).max(y - (y0 + c)).max(0.0);
                best = best.min((dx * dx + dy * dy).sqrt());
            }
        }
        best
    }

    /// Exact ray cast on the grid (Amanatides–Woo): distance from `(x, y)` along `angle` to the
    /// boundary of the first wall cell (or the grid's edge), capped at `max_range`.
    pub fn raycast(&self, x: f64, y: f64, angle: f64, max_range: f64) -> f64 {
        self.raycast_dir(x, y, math::cos(angle), math::sin(angle), max_range)
    }

    /// [`Grid::raycast`] along a unit direction vector `(dx, dy)` (the LiDAR rotates its beam
    /// directions once per scan instead of calling `sin`/`cos` per beam).
    ///
    /// The cell walk (Amanatides–Woo) keeps its two crossing times in 24.40 fixed point (cell
    /// units) and picks each step's axis by selects, not a branch: an oblique ray's x/y pattern
    /// defeats the branch predictor, and an integer compare-select-add chain is three cycles.
    /// It runs on the framed bit mask, so no bounds checks: the frame of wall cells ends every
    /// ray that leaves the grid. The fixed point is exact arithmetic on rounded increments:
    /// the distance returned is within `steps · 2⁻⁴¹` cells of the exact crossing (< 10⁻¹⁰ m
    /// on any walk within the range validation allows).
    #[inline]
    pub fn raycast_dir(&self, x: f64, y: f64, dx: f64, dy: f64, max_range: f64) -> f64 {
        /// One cell in fixed point.
        const ONE: f64 = (1u64 << 40) as f64;
        /// Times beyond this many cells saturate (far past any grid's diagonal).
        const FAR: f64 = (1u64 << 20) as f64;
        let c = self.cell;
        let Some((ix0, iy0)) = self.cell_of(x, y) else {
            return 0.0;
        };
        let stride = self.nx as isize + 2;
        let mut idx = (iy0 as isize + 1) * stride + ix0 as isize + 1;
        if !self.framed_free(idx as usize) {
            return 0.0;
        }
        // Per axis: the step in the framed mask, the first crossing and the time between
        // crossings, in fixed-point cells, rounded to nearest.
        let axis = |d: f64, i: usize, p: f64, step: isize| -> (isize, i64, i64) {
            if d == 0.0 {
                return (step, (FAR * ONE) as i64, 0);
            }
            let next = if d > 0.0 { (i + 1) as f64 } else { i as f64 };
            let first = ((next - self.in_cells(p)) / d).clamp(0.0, FAR);
            let delta = (1.0 / d.abs()).min(FAR);
            let step = if d > 0.0 { step } else { -step };
            let fixed = |v: f64| (v * ONE + 0.5) as i64;
            (step, fixed(first), fixed(delta))
        };
        let (step_x, mut t_x, delta_x) = axis(dx, ix0, x, 1);
        let (step_y, mut t_y, delta_y) = axis(dy, iy0, y, stride);
        let stop = ((self.in_cells(max_range)).min(FAR) * ONE) as i64;
        let t = loop {
            let along_x = t_x < t_y;
            let t = if along_x { t_x } else { t_y };
            idx += if along_x { step_x } else { step_y };
            t_x += if along_x { delta_x } else { 0 };
            t_y += if along_x { 0 } else { delta_y };
            if t >= stop {
                return max_range;
            }
            // The frame keeps `idx` inside: the walk stops at the first frame cell it enters.
            if !self.framed_free(idx as usize) {
                break t;
            }
        };
        (t as f64 * (c / ONE)).min(max_range)
    }
}

/// Whether `v` is a (normal) power of two: its significand bits are all zero.
fn is_pow2(v: f64) -> bool {
    v.is_normal() && v.to_bits() & ((1u64 << 52) - 1) == 0
}

/// Exact Euclidean distance transform (Felzenszwalb & Huttenlocher) from each cell centre to
/// the nearest wall cell centre, with everything outside the grid counted as wall.
fn distance_field(nx: usize, ny: usize, cell: f64, free: &[u8]) -> Vec<f32> {
    // Pad by one wall cell on each side.
    let (px, py) = (nx + 2, ny + 2);
    const INF: f64 = 1e20;
    let mut f = vec![0.0f64; px * py];
    for iy in 0..ny {
        for ix in 0..nx {
            if free[iy * nx + ix] != 0 {
                f[(iy + 1) * px + ix + 1] = INF;
            }
        }
    }
    let mut buf_f = vec![0.0; px.max(py)];
    let mut buf_d = vec![0.0; px.max(py)];
    let mut v = vec![0usize; px.max(py)];
    let mut z = vec![0.0; px.max(py) + 1];
    // Columns, then rows.
    for x in 0..px {
        for y in 0..py {
            buf_f[y] = f[y * px + x];
        }
        edt_1d(&buf_f[..py], &mut buf_d[..py], &mut v, &mut z);
        for y in 0..py {
            f[y * px + x] = buf_d[y];
        }
    }
    for y in 0..py {
        buf_f[..px].copy_from_slice(&f[y * px..(y + 1) * px]);
        edt_1d(&buf_f[..px], &mut buf_d[..px], &mut v, &mut z);
        f[y * px..(y + 1) * px].copy_from_slice(&buf_d[..px]);
    }
    let mut out = vec![0.0f32; nx * ny];
    for iy in 0..ny {
        for ix in 0..nx {
            out[iy * nx + ix] = (f[(iy + 1) * px + ix + 1].sqrt() * cell) as f32;
        }
    }
    out
}

/// Squared distance transform of a 1D sampled function (lower envelope of parabolas).
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let sep = |q: usize, p: usize| {
        ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64))
    };
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let mut s = sep(q, v[k]);
        // z[0] = −∞, so the loop stops at k = 0 at the latest.
        while s <= z[k] {
            k -= 1;
            s = sep(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let diff = q as f64 - p as f64;
        *dq = diff * diff + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 6 m box (0.25 m cells) with one interior wall column at x ∈ [5, 5.25), y < 4.
    pub(crate) fn box_grid() -> Grid {
        let (nx, ny, c) = (40, 24, 0.25);
        let mut free = vec![true; nx * ny];
        for iy in 0..16 {
            free[iy * nx + 20] = false;
        }
        Grid::from_free(nx, ny, c, free)
    }

    #[test]
    fn lookups() {
        let g = box_grid();
        assert!(g.is_free(1.0, 1.0));
        assert!(!g.is_free(5.1, 1.0));
        assert!(g.is_free(5.1, 4.5));
        assert!(!g.is_free(-0.1, 1.0));
        assert!(!g.is_free(10.0, 1.0));
        assert!(!g.is_free(f64::NAN, 1.0));
    }

    #[test]
    fn distance_field_is_exact() {
        let g = box_grid();
        // Cell centre (0.125, 3.125): nearest wall = padding column at x = -0.125 → 0.25 m.
        assert!((g.wall_distance(0.1, 3.1) - 0.25).abs() < 1e-6);
        // (2.625, 2.875) → nearest: left padding 2.75, bottom padding 3.0, interior wall at
        // centre x = 5.125 → 2.5. So 2.5.
        assert!((g.wall_distance(2.6, 2.8) - 2.5).abs() < 1e-6);
        // Brute force check everywhere.
        for iy in 0..g.ny {
            for ix in 0..g.nx {
                let idx = iy * g.nx + ix;
                if !g.free_at(idx) {
                    assert_eq!(g.wall_distance_at(idx), 0.0);
                    continue;
                }
                let mut best = f64::INFINITY;
                for wy in -1..=g.ny as i64 {
                    for wx in -1..=g.nx as i64 {
                        if !g.free_cell(wx, wy) {
                            let d =
                                (((wx - ix as i64).pow(2) + (wy - iy as i64).pow(2)) as f64).sqrt();
                            best = best.min(d * g.cell);
                        }
                    }
                }
                assert!((g.wall_distance_at(idx) - best).abs() < 1e-5, "{ix},{iy}");
            }
        }
    }

    #[test]
    fn raycast_matches_analytic_distances() {
        let g = box_grid();
        let (x, y) = (2.0, 2.0);
        // East: interior wall face at x = 5.0 → 3.0.
        assert!((g.raycast(x, y, 0.0, 10.0) - 3.0).abs() < 1e-9);
        // West: outer wall at x = 0 → 2.0.
        assert!((g.raycast(x, y, std::f64::consts::PI, 10.0) - 2.0).abs() < 1e-9);
        // North: top at y = 6 → 4.0; South → 2.0.
        assert!((g.raycast(x, y, std::f64::consts::FRAC_PI_2, 10.0) - 4.0).abs() < 1e-9);
        assert!((g.raycast(x, y, -std::f64::consts::FRAC_PI_2, 10.0) - 2.0).abs() < 1e-9);
        // 45° toward south-west corner: hits x=0 and y=0 at the same time → 2√2.
        let d = g.raycast(x, y, -3.0 * std::f64::consts::FRAC_PI_4, 10.0);
        assert!((d - 2.0 * 2f64.sqrt()).abs() < 1e-9, "{d}");
        // Range cap.
        assert_eq!(g.raycast(x, y, std::f64::consts::FRAC_PI_2, 1.5), 1.5);
        // Oblique ray to the top wall: from (2,2) at angle a, hits y = 6 at 4/sin(a) unless the
        // interior wall (x ∈ [5,5.25), y < 4) is in the way.
        let a = 1.2f64;
        assert!((g.raycast(x, y, a, 10.0) - 4.0 / math::sin(a)).abs() < 1e-9);
    }

    /// The textbook Amanatides–Woo walk in `f64` with bounds checks: the reference the
    /// fixed-point walk of [`Grid::raycast_dir`] is held to.
    fn textbook_raycast(g: &Grid, x: f64, y: f64, dx: f64, dy: f64, max_range: f64) -> f64 {
        let c = g.cell;
        let Some((ix0, iy0)) = g.cell_of(x, y) else {
            return 0.0;
        };
        let (mut ix, mut iy) = (ix0 as i64, iy0 as i64);
        if !g.free_cell(ix, iy) {
            return 0.0;
        }
        let axis = |d: f64, i: i64, p: f64| {
            if d == 0.0 {
                return (f64::INFINITY, f64::INFINITY);
            }
            let next = if d > 0.0 {
                (i + 1) as f64 * c
            } else {
                i as f64 * c
            };
            ((next - p) / d, c / d.abs())
        };
        let (mut t_max_x, t_delta_x) = axis(dx, ix, x);
        let (mut t_max_y, t_delta_y) = axis(dy, iy, y);
        loop {
            let t = if t_max_x < t_max_y {
                ix += if dx > 0.0 { 1 } else { -1 };
                t_max_x += t_delta_x;
                t_max_x - t_delta_x
            } else {
                iy += if dy > 0.0 { 1 } else { -1 };
                t_max_y += t_delta_y;
                t_max_y - t_delta_y
            };
            if t >= max_range {
                return max_range;
            }
            if !g.free_cell(ix, iy) {
                return t.max(0.0);
            }
        }
    }

    /// The fixed-point walk against the textbook one and against brute force, on random rays
    /// of the default map (and of a map with a non-power-of-two cell): within 10⁻⁹ m of the
    /// textbook distance, the segment before the hit free (sampled every 1/64 cell) and the
    /// point just past it in a wall.
    #[test]
    fn raycast_is_the_textbook_walk() {
        let mut s = crate::scenario::Scenario::default();
        for cell in [0.25, 0.3] {
            s.map.cell = cell;
            let g = crate::map::generate(&s.map).unwrap().grid;
            let mut rng = crate::scenario::rng::stream(7, "test.raycast");
            let mut n = 0;
            while n < 20_000 {
                let (x, y) = (
                    crate::humans::chain::uniform(&mut rng, 0.0, s.map.width),
                    crate::humans::chain::uniform(&mut rng, 0.0, s.map.height),
                );
                if !g.is_free(x, y) {
                    continue;
                }
                n += 1;
                let a = crate::humans::chain::uniform(&mut rng, -4.0, 4.0);
                // Every 16th ray exactly along an axis.
                let a = if n % 16 == 0 {
                    (n / 16 % 4) as f64 * std::f64::consts::FRAC_PI_2
                } else {
                    a
                };
                let (dx, dy) = (math::cos(a), math::sin(a));
                let range = crate::humans::chain::uniform(&mut rng, 0.5, 30.0);
                let t = g.raycast_dir(x, y, dx, dy, range);
                let want = textbook_raycast(&g, x, y, dx, dy, range);
                assert!((t - want).abs() < 1e-9, "({x}, {y}) at {a}: {t} vs {want}");
                let k = (t / (g.cell / 64.0)) as usize;
                for i in 0..k {
                    let u = i as f64 * g.cell / 64.0;
                    assert!(
                        g.is_free(x + u * dx, y + u * dy),
                        "({x}, {y}) at {a}: wall at {u} < {t}"
                    );
                }
                if t < range {
                    let u = t + 1e-6;
                    assert!(
                        !g.is_free(x + u * dx, y + u * dy),
                        "({x}, {y}) at {a}: free past {t}"
                    );
                }
            }
        }
    }

    /// The wall-distance early-out of `disc_contact` never changes its answer: random moves
    /// on the default map, most near walls, against the cell-by-cell test alone.
    #[test]
    fn disc_contact_early_out_is_exact() {
        let s = crate::scenario::Scenario::default();
        let g = crate::map::generate(&s.map).unwrap().grid;
        let mut rng = crate::scenario::rng::stream(5, "test.disc_contact");
        let (mut skipped, mut hits) = (0, 0);
        for _ in 0..200_000 {
            let a = (
                crate::humans::chain::uniform(&mut rng, 0.0, s.map.width),
                crate::humans::chain::uniform(&mut rng, 0.0, s.map.height),
            );
            if !g.is_free(a.0, a.1) {
                continue;
            }
            let ang = crate::humans::chain::uniform(&mut rng, -3.2, 3.2);
            let len = crate::humans::chain::uniform(&mut rng, 0.0, 0.4);
            let b = (a.0 + len * math::cos(ang), a.1 + len * math::sin(ang));
            let r = crate::humans::chain::uniform(&mut rng, 0.0, 0.6);
            let fast = g.disc_contact(a, b, r);
            let full = g.disc_contact_cells(a, b, r);
            assert_eq!(
                fast.map(f64::to_bits),
                full.map(f64::to_bits),
                "{a:?} → {b:?}, r {r}"
            );
            hits += usize::from(full.is_some());
            skipped += usize::from(g.wall_distance(a.0, a.1) > r + len + 0.4);
        }
        assert!(hits > 1000 && skipped > 1000, "{hits} hits, {skipped} far");
    }

    #[test]
    fn occlusion_and_clearance() {
        let g = box_grid();
        // Dense samples always find the wall column [5, 5.25) × [0, 4).
        assert!(!g.sample_points_free((2.0, 2.0), (8.0, 2.0), 50));
        // With k = 5 the samples sit at x = 3, 4, 5, 6, 7: x = 5 lies in the wall.
        assert!(!g.sample_points_free((2.0, 2.0), (8.0, 2.0), 5));
        // From 2.0 to 7.9 they sit at 2.98, 3.97, 4.95, 5.93, 6.92: all miss the 0.25 m wall —
        // the paper's K-point approximation can see through walls thinner than the spacing.
        assert!(g.sample_points_free((2.0, 2.0), (7.9, 2.0), 5));
        assert!(g.sample_points_free((2.0, 5.0), (8.0, 5.0), 5));
        assert!(g.sample_points_free((2.0, 5.0), (8.0, 5.0), 500));
        assert_eq!(g.clear_fraction((1.0, 1.0), (3.0, 1.0), 0.0), 1.0);
        let t = g.clear_fraction((2.0, 2.0), (8.0, 2.0), 0.0);
        assert!((2.0 + 6.0 * t - 5.0).abs() < 0.1, "{t}");
    }
}

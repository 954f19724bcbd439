//! MCPP — multi-robot coverage path planning in the spanning-tree (STC / MSTC*) family, after
//! Tang et al. 2021, re-derived from its description (no code ported):
//!
//! 1. **Coarse grid.** The building is cut into square coarse cells of side
//!    `D = camera.range · min(1, tan(FoV/2)) / √2.5`, rounded down to the grid cell (6.25 m
//!    for the paper's 10 m, 90° camera). `D` is tied to the camera footprint: a robot at a
//!    cell's centre facing a neighbouring cell has that whole neighbour inside its FoV wedge
//!    (the near corners sit at ±45° when tan(FoV/2) ≥ 1) and within range (the far corners are
//!    `D·√2.5` away), so walking the tree from cell to cell looks over every cell. A coarse cell
//!    is *free* when at least 2 m² of it is passable at the robots' path clearance; its
//!    representative point is its passable grid cell farthest from walls (ties: nearest the
//!    coarse centre, then lowest index).
//! 2. **Graph and tree.** Neighbouring (8-connected) coarse cells are joined when an A* path
//!    between their representatives exists and is at most twice their straight-line distance;
//!    disconnected pieces are bridged by their shortest representative-to-representative A*
//!    path. The minimum spanning tree (Kruskal, weights = A* lengths, ties by index) spans the
//!    free coarse cells.
//! 3. **One closed coverage route.** The tree's circumnavigation: a depth-first walk around it
//!    (children in counter-clockwise order from the parent's direction), with every revisit
//!    shortcut by an A* path to the next new cell (by the triangle inequality no longer than the
//!    circumnavigation, twice the tree's weight). It visits every free coarse cell and returns
//!    to the root.
//! 4. **Split for makespan.** The route's cells are cut into `n` contiguous pieces, each closed
//!    into a loop by the shortest path from its last cell back to its first. A piece's cost is
//!    its loop length (route part + closing path), and the split minimises the largest loop
//!    (the makespan of one coverage round) over every rotation of the route and every cut, by
//!    binary search on the makespan with a greedy feasibility check — so pieces are balanced by
//!    their true loop length, not cut into equal route lengths. The lower bound is
//!    route length / n (the pieces partition the route).
//! 5. **Execution.** Robots are assigned to loops to minimise the total approach distance
//!    (exhaustively for n ≤ 7), drive to their loop down a distance field, then loop forever
//!    with [`Follower`] (continuous commands within the robot limits).
use super::nav::{dist, simplify, DriveLimits, Field, Follower, Kin, Steer, Track};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::map::cells::Passage;
use crate::map::path::{path_length, AStar};
use crate::map::Map;
use crate::math;
use crate::scenario::Scenario;
use std::sync::Arc;

/// One free coarse cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CoarseCell {
    /// Coarse column.
    pub cx: usize,
    /// Coarse row.
    pub cy: usize,
    /// Representative point (a grid cell centre), metres.
    pub rep: (f64, f64),
}

/// The coarse free-space graph and its spanning tree.
#[derive(Clone, Debug)]
pub struct Coarse {
    /// Coarse cell side, metres.
    pub size: f64,
    /// Free coarse cells.
    pub cells: Vec<CoarseCell>,
    /// Graph edges `(a, b, A* length)`.
    pub edges: Vec<(usize, usize, f64)>,
    /// Minimum spanning tree edges.
    pub tree: Vec<(usize, usize, f64)>,
    /// All-pairs shortest path lengths over the graph, row-major.
    pub apsp: Vec<f64>,
}

/// The closed coverage route.
#[derive(Clone, Debug)]
pub struct Route {
    /// Coarse cells in visiting order (each once).
    pub order: Vec<usize>,
    /// `legs[i]`: the path from `order[i]` to `order[(i + 1) % n]`.
    pub legs: Vec<Vec<(f64, f64)>>,
    /// Total length, metres.
    pub length: f64,
}

/// A split of the route into robot loops.
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// `(first position in the route order, number of cells)` per robot.
    pub pieces: Vec<(usize, usize)>,
    /// Loop length per robot (the estimate used while splitting), metres.
    pub loop_lengths: Vec<f64>,
    /// Largest loop, metres.
    pub makespan: f64,
    /// Route length / robots.
    pub lower_bound: f64,
}

/// Everything MCPP (and PM) precompute for a map and team size.
#[derive(Clone, Debug)]
pub struct McppPlan {
    /// The coarse graph and tree.
    pub coarse: Coarse,
    /// The route.
    pub route: Route,
    /// Its split.
    pub split: Split,
    /// Each robot's closed loop.
    pub loops: Vec<Track>,
    /// Distance field to each loop (for the approach).
    pub approach: Vec<Field>,
    /// The limits planned under.
    pub limits: DriveLimits,
}

/// The coarse cell side for a camera: `range · min(1, tan(FoV/2)) / √2.5`, on the grid.
pub fn cell_size(scenario: &Scenario) -> f64 {
    let half = 0.5 * scenario.camera.fov_deg.to_radians();
    let d = scenario.camera.range * math::tan(half).clamp(0.1, 1.0) / 2.5f64.sqrt();
    let c = scenario.map.cell;
    ((d / c).floor() * c).max(4.0 * c)
}

/// Builds the coarse graph and its minimum spanning tree.
pub fn coarse(map: &Map, size: f64, passage: &Passage) -> Result<Coarse, String> {
    let g = &map.grid;
    let ncx = (map.width / size).ceil() as usize;
    let ncy = (map.height / size).ceil() as usize;
    let min_cells = (2.0 / (g.cell * g.cell)).ceil() as usize;
    let mut cells = Vec::new();
    let mut id = vec![usize::MAX; ncx * ncy];
    for cy in 0..ncy {
        for cx in 0..ncx {
            let (x0, y0) = (cx as f64 * size, cy as f64 * size);
            let centre = (x0 + 0.5 * size, y0 + 0.5 * size);
            let ix0 = (x0 / g.cell).round() as usize;
            let iy0 = (y0 / g.cell).round() as usize;
            let ix1 = (((x0 + size) / g.cell).round() as usize).min(g.nx);
            let iy1 = (((y0 + size) / g.cell).round() as usize).min(g.ny);
            let mut count = 0usize;
            let mut best: Option<(f64, f64, usize)> = None;
            for iy in iy0..iy1 {
                for ix in ix0..ix1 {
                    let i = iy * g.nx + ix;
                    if !passage.cells.contains(i) {
                        continue;
                    }
                    let wd = g.wall_distance_at(i);
                    count += 1;
                    let dc = dist(g.centre(i), centre);
                    let better = match best {
                        None => true,
                        Some((bw, bd, _)) => wd > bw + 1e-9 || ((wd - bw).abs() <= 1e-9 && dc < bd),
                    };
                    if better {
                        best = Some((wd, dc, i));
                    }
                }
            }
            if count >= min_cells {
                if let Some((_, _, i)) = best {
                    id[cy * ncx + cx] = cells.len();
                    cells.push(CoarseCell {
                        cx,
                        cy,
                        rep: g.centre(i),
                    });
                }
            }
        }
    }
    if cells.is_empty() {
        return Err("MCPP: no free coarse cell (map too cramped for the robots)".into());
    }
    let mut astar = AStar::default();
    let mut edges = Vec::new();
    for (a, c) in cells.iter().enumerate() {
        for (dx, dy) in [(1i64, 0i64), (0, 1), (1, 1), (-1, 1)] {
            let (nx, ny) = (c.cx as i64 + dx, c.cy as i64 + dy);
            if nx < 0 || ny < 0 || nx as usize >= ncx || ny as usize >= ncy {
                continue;
            }
            let b = id[ny as usize * ncx + nx as usize];
            if b == usize::MAX {
                continue;
            }
            if let Some(p) = astar.find(g, passage, c.rep, cells[b].rep) {
                let l = path_length(&p);
                if l <= 2.0 * dist(c.rep, cells[b].rep) + 1e-9 {
                    edges.push((a.min(b), a.max(b), l));
                }
            }
        }
    }
    // Bridge disconnected pieces.
    loop {
        let comp = components(cells.len(), &edges);
        let k = comp.iter().copied().max().unwrap_or(0) + 1;
        if k <= 1 {
            break;
        }
        // Join component 0 to its nearest other piece (by straight line, then A*).
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for a in 0..cells.len() {
            for b in 0..cells.len() {
                if comp[a] == 0 && comp[b] != 0 {
                    pairs.push((dist(cells[a].rep, cells[b].rep), a, b));
                }
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut joined = false;
        for &(_, a, b) in pairs.iter().take(16) {
            if let Some(p) = astar.find(g, passage, cells[a].rep, cells[b].rep) {
                edges.push((a.min(b), a.max(b), path_length(&p)));
                joined = true;
                break;
            }
        }
        if !joined {
            // Unreachable pieces at this clearance: drop them.
            let keep: Vec<bool> = comp.iter().map(|&c| c == 0).collect();
            let mut remap = vec![usize::MAX; cells.len()];
            let mut kept = Vec::new();
            for (i, c) in cells.iter().enumerate() {
                if keep[i] {
                    remap[i] = kept.len();
                    kept.push(c.clone());
                }
            }
            edges = edges
                .into_iter()
                .filter(|e| keep[e.0] && keep[e.1])
                .map(|(a, b, l)| (remap[a], remap[b], l))
                .collect();
            cells = kept;
        }
    }
    // Kruskal.
    let mut sorted = edges.clone();
    sorted.sort_by(|x, y| x.2.total_cmp(&y.2).then(x.0.cmp(&y.0)).then(x.1.cmp(&y.1)));
    let mut uf: Vec<usize> = (0..cells.len()).collect();
    fn find(uf: &mut [usize], mut i: usize) -> usize {
        while uf[i] != i {
            uf[i] = uf[uf[i]];
            i = uf[i];
        }
        i
    }
    let mut tree = Vec::new();
    for &(a, b, l) in &sorted {
        let (ra, rb) = (find(&mut uf, a), find(&mut uf, b));
        if ra != rb {
            uf[ra] = rb;
            tree.push((a, b, l));
        }
    }
    // All-pairs shortest paths (Floyd–Warshall on ≤ a few hundred cells).
    let n = cells.len();
    let mut apsp = vec![f64::INFINITY; n * n];
    for i in 0..n {
        apsp[i * n + i] = 0.0;
    }
    for &(a, b, l) in &edges {
        apsp[a * n + b] = apsp[a * n + b].min(l);
        apsp[b * n + a] = apsp[b * n + a].min(l);
    }
    for k in 0..n {
        for i in 0..n {
            let dik = apsp[i * n + k];
            if !dik.is_finite() {
                continue;
            }
            for j in 0..n {
                let v = dik + apsp[k * n + j];
                if v < apsp[i * n + j] {
                    apsp[i * n + j] = v;
                }
            }
        }
    }
    Ok(Coarse {
        size,
        cells,
        edges,
        tree,
        apsp,
    })
}

fn components(n: usize, edges: &[(usize, usize, f64)]) -> Vec<usize> {
    let mut adj = vec![Vec::new(); n];
    for &(a, b, _) in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    let mut comp = vec![usize::MAX; n];
    let mut next = 0;
    for s in 0..n {
        if comp[s] != usize::MAX {
            continue;
        }
        let mut stack = vec![s];
        comp[s] = next;
        while let Some(u) = stack.pop() {
            for &v in &adj[u] {
                if comp[v] == usize::MAX {
                    comp[v] = next;
                    stack.push(v);
                }
            }
        }
        next += 1;
    }
    comp
}

/// The closed coverage route around the tree.
pub fn route(map: &Map, coarse: &Coarse, passage: &Passage) -> Result<Route, String> {
    let n = coarse.cells.len();
    let mut adj = vec![Vec::new(); n];
    for &(a, b, _) in &coarse.tree {
        adj[a].push(b);
        adj[b].push(a);
    }
    let pos = |i: usize| coarse.cells[i].rep;
    // Depth-first walk: children counter-clockwise from the direction back to the parent.
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    let mut stack: Vec<(usize, Option<usize>)> = vec![(0, None)];
    while let Some((u, parent)) = stack.pop() {
        if seen[u] {
            continue;
        }
        seen[u] = true;
        order.push(u);
        let back = parent.map_or(-std::f64::consts::PI, |p| {
            let (a, b) = (pos(u), pos(p));
            math::atan2(b.1 - a.1, b.0 - a.0)
        });
        let mut kids: Vec<(f64, usize)> = adj[u]
            .iter()
            .filter(|&&v| !seen[v])
            .map(|&v| {
                let (a, b) = (pos(u), pos(v));
                let ang =
                    (math::atan2(b.1 - a.1, b.0 - a.0) - back).rem_euclid(std::f64::consts::TAU);
                (ang, v)
            })
            .collect();
        kids.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        // Push in reverse so the smallest angle is walked first.
        for &(_, v) in kids.iter().rev() {
            stack.push((v, Some(u)));
        }
    }
    let mut astar = AStar::default();
    let mut legs = Vec::with_capacity(n);
    let mut length = 0.0;
    for i in 0..n {
        let (a, b) = (order[i], order[(i + 1) % n]);
        let leg = if a == b {
            vec![pos(a)]
        } else {
            astar
                .find(&map.grid, passage, pos(a), pos(b))
                .ok_or_else(|| format!("MCPP: no path between coarse cells {a} and {b}"))?
        };
        length += path_length(&leg);
        legs.push(leg);
    }
    Ok(Route {
        order,
        legs,
        length,
    })
}

/// Splits the route into `robots` loops minimising the largest loop.
pub fn split(coarse: &Coarse, route: &Route, robots: usize) -> Split {
    let n = route.order.len();
    let k = robots.max(1);
    let lower_bound = route.length / k as f64;
    let nc = coarse.cells.len();
    let leg: Vec<f64> = route.legs.iter().map(|l| path_length(l)).collect();
    let close = |a: usize, b: usize| coarse.apsp[route.order[b] * nc + route.order[a]];
    // Cost of the piece of `len` cells from route position `start`.
    let cost = |start: usize, len: usize| -> f64 {
        let mut c = 0.0;
        for i in 0..len.saturating_sub(1) {
            c += leg[(start + i) % n];
        }
        c + close(start, (start + len - 1) % n)
    };
    if k >= n || n < 2 * k {
        // Too few cells for pieces of two: one cell per robot while they last.
        let pieces: Vec<(usize, usize)> = (0..k).map(|i| (i % n, 1)).collect();
        let loop_lengths = vec![0.0; k];
        return Split {
            pieces,
            loop_lengths,
            makespan: 0.0,
            lower_bound,
        };
    }
    // Greedy cover with pieces of cost ≤ m from `start`; every piece has ≥ 2 cells.
    let greedy = |start: usize, m: f64| -> Option<Vec<(usize, usize)>> {
        let mut pieces = Vec::with_capacity(k);
        let mut at = 0usize;
        while at < n {
            if pieces.len() == k {
                return None;
            }
            let s = (start + at) % n;
            let left = n - at;
            let mut len = 2.min(left);
            if cost(s, len) > m {
                return None;
            }
            while len < left && cost(s, len + 1) <= m {
                len += 1;
            }
            // Never leave a lone cell behind: its piece would be a loop of length 0 (no route,
            // nothing for PM's LP to spread time over). The cell after this piece could not be
            // added within `m`, so leave two cells instead, or fail at this makespan.
            if left - len == 1 {
                if len <= 2 {
                    return None;
                }
                len -= 1;
            }
            pieces.push((s, len));
            at += len;
        }
        Some(pieces)
    };
    let hi0: f64 = route.length
        + coarse
            .apsp
            .iter()
            .filter(|v| v.is_finite())
            .fold(0.0f64, |a, &b| a.max(b));
    let mut best: Option<(f64, Vec<(usize, usize)>)> = None;
    for start in 0..n {
        let (mut lo, mut hi) = (lower_bound, hi0);
        let mut found = greedy(start, hi);
        if found.is_none() {
            continue;
        }
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            match greedy(start, mid) {
                Some(p) => {
                    hi = mid;
                    found = Some(p);
                }
                None => lo = mid,
            }
            if hi - lo < 1e-3 {
                break;
            }
        }
        let pieces = found.unwrap_or_default();
        let ms = pieces.iter().map(|&(s, l)| cost(s, l)).fold(0.0, f64::max);
        if best.as_ref().is_none_or(|(b, _)| ms < *b - 1e-9) {
            best = Some((ms, pieces));
        }
    }
    let (_, mut pieces) = best.unwrap_or((0.0, vec![(0, n)]));
    // Fewer pieces than robots (the greedy may finish early): split the largest loops further.
    while pieces.len() < k {
        let (i, _) = pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| p.1 >= 4)
            .map(|(i, &(s, l))| (i, cost(s, l)))
            .fold((usize::MAX, -1.0), |b, x| if x.1 > b.1 { x } else { b });
        if i == usize::MAX {
            break;
        }
        let (s, l) = pieces[i];
        let h = l / 2;
        pieces[i] = (s, h);
        pieces.insert(i + 1, ((s + h) % n, l - h));
    }
    let loop_lengths: Vec<f64> = pieces.iter().map(|&(s, l)| cost(s, l)).collect();
    let makespan = loop_lengths.iter().copied().fold(0.0, f64::max);
    Split {
        pieces,
        loop_lengths,
        makespan,
        lower_bound,
    }
}

/// Track resampling step, metres.
pub const TRACK_STEP: f64 = 0.25;

/// The full MCPP plan for a team of `robots`.
pub fn plan(map: &Map, scenario: &Scenario, robots: usize) -> Result<McppPlan, String> {
    let limits = DriveLimits::from_scenario(scenario);
    let clearance = limits.path_clearance();
    let passage = Passage::new(&map.grid, clearance);
    let coarse = coarse(map, cell_size(scenario), &passage)?;
    let route = route(map, &coarse, &passage)?;
    let split = split(&coarse, &route, robots);
    let n = route.order.len();
    let mut astar = AStar::default();
    let mut loops = Vec::with_capacity(robots);
    let mut approach = Vec::with_capacity(robots);
    for &(s, l) in &split.pieces {
        let mut poly: Vec<(f64, f64)> = Vec::new();
        for i in 0..l.saturating_sub(1) {
            let leg = &route.legs[(s + i) % n];
            poly.extend_from_slice(if poly.is_empty() { leg } else { &leg[1..] });
        }
        let first = coarse.cells[route.order[s]].rep;
        let last = coarse.cells[route.order[(s + l - 1) % n]].rep;
        if poly.is_empty() {
            poly.push(first);
        }
        if l >= 2 {
            let back = astar
                .find(&map.grid, &passage, last, first)
                .ok_or("MCPP: a loop cannot be closed")?;
            poly.extend_from_slice(&back[1..back.len().saturating_sub(1)]);
        }
        let poly = simplify(&poly);
        let track = Track::new(&poly, true, TRACK_STEP);
        let sources: Vec<usize> = track
            .points
            .iter()
            .filter_map(|p| map.grid.index_of(p.0, p.1))
            .collect();
        approach.push(Field::new(&map.grid, &sources, clearance));
        loops.push(track);
    }
    Ok(McppPlan {
        coarse,
        route,
        split,
        loops,
        approach,
        limits,
    })
}

/// Assigns robots (start points) to loops minimising the total approach distance.
pub fn assign(plan: &McppPlan, map: &Map, starts: &[(f64, f64)]) -> Vec<usize> {
    let k = starts.len().min(plan.loops.len());
    let cost: Vec<Vec<f64>> = starts
        .iter()
        .map(|&p| {
            plan.approach
                .iter()
                .map(|f| {
                    let d = f64::from(f.at_point(&map.grid, p));
                    if d.is_finite() {
                        d
                    } else {
                        1e9
                    }
                })
                .collect()
        })
        .collect();
    let m = plan.loops.len();
    if k <= 7 && m == k {
        let mut perm: Vec<usize> = (0..k).collect();
        let mut best = (f64::INFINITY, perm.clone());
        permute(&mut perm, 0, &mut |p| {
            let c: f64 = p.iter().enumerate().map(|(r, &l)| cost[r][l]).sum();
            if c < best.0 - 1e-9 {
                best = (c, p.to_vec());
            }
        });
        return best.1;
    }
    // Greedy for larger teams: each robot in order takes its nearest free loop.
    let mut taken = vec![false; m];
    (0..starts.len())
        .map(|r| {
            let l = (0..m)
                .filter(|&l| !taken[l] || starts.len() > m)
                .min_by(|&a, &b| cost[r][a].total_cmp(&cost[r][b]).then(a.cmp(&b)))
                .unwrap_or(r % m.max(1));
            if l < m {
                taken[l] = true;
            }
            l
        })
        .collect()
}

fn permute(p: &mut Vec<usize>, i: usize, f: &mut impl FnMut(&[usize])) {
    if i == p.len() {
        f(p);
        return;
    }
    for j in i..p.len() {
        p.swap(i, j);
        permute(p, i + 1, f);
        p.swap(i, j);
    }
}

/// One robot's state on its loop: approaching it, then looping.
#[derive(Clone, Debug)]
pub struct LoopRunner {
    /// The loop this robot runs.
    pub loop_id: usize,
    /// The approach track while not yet on the loop.
    pub approach: Option<Track>,
    approach_follow: Option<Follower>,
    /// Follower on the loop.
    pub follow: Option<Follower>,
}

impl LoopRunner {
    /// A runner from `start` to loop `loop_id`.
    pub fn new(plan: &McppPlan, map: &Map, loop_id: usize, start: (f64, f64)) -> LoopRunner {
        let track = &plan.loops[loop_id];
        let on_loop = dist(track.points[track.nearest(start)], start) < 1.0;
        let approach = if on_loop {
            None
        } else {
            plan.approach[loop_id]
                .descend(&map.grid, start)
                .map(|p| Track::new(&simplify(&p), false, TRACK_STEP))
        };
        let approach_follow = approach.as_ref().map(|t| Follower::new(t, start));
        LoopRunner {
            loop_id,
            approach,
            approach_follow,
            follow: None,
        }
    }

    /// Whether the robot is on its loop.
    pub fn looping(&self) -> bool {
        self.follow.is_some()
    }

    /// The command; `cap(index)` is the speed cap at a loop point (PM's profile).
    pub fn steer(
        &mut self,
        plan: &McppPlan,
        map: &Map,
        kin: Kin,
        cap: impl Fn(usize) -> f64,
    ) -> Steer {
        let lim = plan.limits;
        let p = (kin.x, kin.y);
        if let (Some(t), Some(f)) = (&self.approach, &mut self.approach_follow) {
            if !f.done(t, p) && f.stalled < 40 {
                return f.steer(&map.grid, &lim, t, kin, lim.v_max);
            }
            self.approach = None;
            self.approach_follow = None;
        }
        let track = &plan.loops[self.loop_id];
        let f = self.follow.get_or_insert_with(|| Follower::new(track, p));
        if f.stalled > 40 {
            // Stuck (e.g. blocked at a corner): rejoin at the nearest loop point.
            f.index = track.nearest(p);
            f.stalled = 0;
        }
        let c = cap(f.index);
        f.steer(&map.grid, &lim, track, kin, c)
    }

    /// The path this robot will drive (approach then loop), for pictures.
    pub fn path(&self, plan: &McppPlan) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        if let Some(t) = &self.approach {
            out.extend_from_slice(&t.points);
        }
        let l = &plan.loops[self.loop_id];
        out.extend_from_slice(&l.points);
        if let Some(&f) = l.points.first() {
            out.push(f);
        }
        out
    }
}

/// The MCPP planner: each robot loops its piece of the coverage route at full speed.
pub struct McppPlanner {
    plan: Arc<McppPlan>,
    map: Arc<Map>,
    runners: Vec<LoopRunner>,
}

impl McppPlanner {
    /// A planner over a precomputed plan.
    pub fn new(plan: Arc<McppPlan>, map: Arc<Map>) -> McppPlanner {
        McppPlanner {
            plan,
            map,
            runners: Vec::new(),
        }
    }
}

impl Planner for McppPlanner {
    fn name(&self) -> &str {
        "mcpp"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        let starts: Vec<(f64, f64)> = ctx.robots.iter().map(|s| (s.x, s.y)).collect();
        let a = assign(&self.plan, &self.map, &starts);
        self.runners = starts
            .iter()
            .enumerate()
            .map(|(r, &p)| {
                let l = a
                    .get(r)
                    .copied()
                    .unwrap_or(r % self.plan.loops.len().max(1));
                LoopRunner::new(&self.plan, &self.map, l, p)
            })
            .collect();
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let v_max = self.plan.limits.v_max;
        for (r, s) in obs.robots.iter().enumerate().take(out.len()) {
            let Some(run) = self.runners.get_mut(r) else {
                continue;
            };
            let kin = Kin::from(s);
            let c = run.steer(&self.plan, &self.map, kin, |_| v_max);
            out[r] = Command::Continuous {
                v_cmd: c.v,
                delta_cmd: c.delta,
            };
        }
    }
    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        self.runners.iter().map(|r| r.path(&self.plan)).collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::map::generate;

    /// A tiny unicycle with the paper's update and a speed controller; a move into a wall is
    /// refused (the robot stops). Used to check the baselines' routes are drivable.
    pub(crate) fn drive(map: &Map, lim: &DriveLimits, kin: &mut Kin, cmd: Steer) -> bool {
        assert!(cmd.v >= 0.0 && cmd.v <= lim.v_max + 1e-9, "speed {}", cmd.v);
        assert!(cmd.delta.abs() <= lim.turn_max + 1e-9, "turn {}", cmd.delta);
        let (nx, ny) = (
            kin.x + kin.v * math::cos(kin.theta) * lim.dt,
            kin.y + kin.v * math::sin(kin.theta) * lim.dt,
        );
        let ok = map
            .grid
            .disc_contact((kin.x, kin.y), (nx, ny), lim.radius)
            .is_none();
        if ok {
            kin.x = nx;
            kin.y = ny;
        }
        kin.theta = crate::sensors::camera::wrap_pi(kin.theta + cmd.delta * lim.dt);
        let dv = (cmd.v - kin.v).clamp(-lim.accel * lim.dt, lim.accel * lim.dt);
        kin.v = if ok { (kin.v + dv).max(0.0) } else { 0.0 };
        ok
    }

    #[test]
    fn route_covers_every_cell_and_split_is_balanced() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        assert_eq!(cell_size(&s), 6.25);
        for robots in [3, 4, 5] {
            let p = plan(&map, &s, robots).unwrap();
            let n = p.coarse.cells.len();
            assert!(n > 10, "{n} coarse cells");
            assert_eq!(p.coarse.tree.len(), n - 1, "spanning tree");
            let mut seen = p.route.order.clone();
            seen.sort_unstable();
            assert_eq!(
                seen,
                (0..n).collect::<Vec<_>>(),
                "route visits every cell once"
            );
            // Every coarse cell's representative lies on some robot's loop.
            for c in &p.coarse.cells {
                let near = p
                    .loops
                    .iter()
                    .any(|l| l.points.iter().any(|&q| dist(q, c.rep) < 0.3));
                assert!(near, "cell at {:?} not on any loop", c.rep);
            }
            assert_eq!(p.loops.len(), robots);
            // Makespan within 1.6 × the lower bound (route length / robots).
            let actual = p.loops.iter().map(|l| l.length).fold(0.0, f64::max);
            assert!(
                actual <= 1.6 * p.split.lower_bound,
                "n={robots}: makespan {actual:.1} vs bound {:.1}",
                p.split.lower_bound
            );
            for l in &p.loops {
                assert!(l.closed);
                assert!(dist(l.points[0], *l.points.last().unwrap()) <= 2.0 * TRACK_STEP);
                for &(x, y) in &l.points {
                    assert!(map.grid.wall_distance(x, y) >= p.limits.radius);
                }
            }
        }
    }

    /// Every team size of the scale suite (1…10) gets one closed loop per robot, each made of
    /// at least two coarse cells and of positive length (a one-cell piece is a loop of length
    /// 0, which made PM's LP infeasible at n = 8 and 10), and the pieces still partition the
    /// route.
    #[test]
    fn every_team_size_gets_real_loops() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        for robots in 1..=10 {
            let p = plan(&map, &s, robots).unwrap();
            assert_eq!(p.loops.len(), robots);
            let cells: usize = p.split.pieces.iter().map(|x| x.1).sum();
            assert_eq!(
                cells,
                p.route.order.len(),
                "n={robots}: {:?}",
                p.split.pieces
            );
            for (r, (&(_, l), track)) in p.split.pieces.iter().zip(&p.loops).enumerate() {
                assert!(l >= 2, "n={robots} robot {r}: a piece of {l} cell(s)");
                assert!(
                    track.length > 1.0,
                    "n={robots} robot {r}: loop {:.2} m",
                    track.length
                );
            }
        }
    }

    #[test]
    fn robots_drive_their_loops_under_the_limits() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        let p = plan(&map, &s, 4).unwrap();
        let lim = p.limits;
        for (r, l) in p.loops.iter().enumerate() {
            // Start on the loop, heading along it, and drive two rounds' worth of time.
            let mut kin = Kin {
                x: l.points[0].0,
                y: l.points[0].1,
                theta: l.tangent(0),
                v: 0.0,
            };
            let mut run = LoopRunner::new(&p, &map, r, (kin.x, kin.y));
            let mut travelled = 0.0;
            let mut blocked = 0;
            let steps = (2.0 * l.length / 0.6) as usize + 50;
            for _ in 0..steps {
                let before = (kin.x, kin.y);
                let cmd = run.steer(&p, &map, kin, |_| lim.v_max);
                if !drive(&map, &lim, &mut kin, cmd) {
                    blocked += 1;
                }
                travelled += dist(before, (kin.x, kin.y));
            }
            assert_eq!(blocked, 0, "robot {r} bumped into walls");
            assert!(
                travelled >= 1.5 * l.length,
                "robot {r}: {travelled:.0} m in {steps} steps on a {:.0} m loop",
                l.length
            );
        }
    }
}

//! SF — stalest first: the honest heuristic that reads what the learned policy reads (issue
//! 19). Its only inputs are the robots' own team belief ([`Observation::belief`]: the estimated
//! positions and the step each human was last seen), the robots' poses and the map; it never
//! sees the humans' true state.
//!
//! ## The rule
//!
//! * **Age.** The information about estimate `j` is as old as the later of two events: the
//!   step the team last saw human `j` (`last_seen`), and the step a robot last stood at the
//!   estimate and did not find the human there (`checked`; without it a robot would return to
//!   an empty spot forever, since an estimate does not move until its human is seen). A human
//!   never seen has age `t + 1` (as if seen just before the episode).
//! * **Score.** A robot `r` going to look at `j` scores `age_j − λ · travel_rj` (seconds),
//!   with `travel_rj` the route to the estimate at full speed: the navigation's distance field
//!   ([`Field`](nav::Field), the one WS and MCPP descend, in its wall-weighted metres) to the cells within
//!   [`REACH`] of the estimate, read at the robot, over `v_max`. λ is [`TRAVEL_WEIGHT`].
//!   An estimate's field is kept while the estimate stays in its grid cell (estimates move
//!   only while their human is seen), and it is computed only for estimates that can still win:
//!   the straight line bounds the route from below, so `age_j − λ · (‖p_r − e_j‖ − REACH −
//!   [`ENTRY_SLACK`]) / v_max` bounds the score from above, and candidates are read in the
//!   order of that bound until it falls below the best score found. The result is the exact
//!   greedy assignment over every pair's route. Cost: a field for each estimate that moved
//!   and can still win — about one per assignment (≈ 220 in a 500-step episode at n = 4: the
//!   pruning leaves few losers); each is a [`GoalSearch`] (reusing the estimate's previous
//!   buffers) bounded by the site's landmark distances ([`SfSite`]), expanded only between
//!   the sources and the robots that read it: ≈ 44 ms per episode at n = 4 on one core
//!   against WS's 15 ms.
//! * **Assignment.** Greedy ([`greedy_assign`]): among the robots that need a target and the
//!   estimates no robot holds, the pair with the highest score is assigned first, then the
//!   next, … (ties: lower robot index, then lower estimate index), so no two robots ever hold
//!   one estimate. An estimate of age 0 (seen, or checked, at this very step) or unreachable is
//!   never a target.
//! * **Re-assignment.** A robot needs a new target when the team sees its target again (its
//!   `last_seen` becomes the current step), when it reaches the estimate (it is then marked
//!   `checked`), or when it makes no progress for [`STALL_STEPS`] steps (marked `checked` too,
//!   so it is not chosen again at once). Robots that keep their target keep it: targets are not
//!   shuffled when another robot re-plans.
//! * **Driving.** The route is read off the robot's distance field (a descent from the
//!   estimate, reversed) and followed by the same [`Follower`] and continuous controller as WS.
//!   A robot with no target (every estimate held or unreachable) stands still.
//!
//! Everything is a function of the observation sequence (no randomness): the planner is
//! deterministic.
use super::goal_search::GoalSearch;
use super::landmarks::Landmarks;
use super::nav::{self, DriveLimits, NavCosts};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::map::Map;
use cisense_runtime::belief::NEVER;
use std::sync::Arc;

/// λ, seconds of information age one second of travel costs. Chosen on selection seeds
/// (1.1·10⁹ + 0…19, n = 4, 500 steps) over {0, 0.25, 0.5, 1, 2}: 0.5 gave the lowest tracking
/// (5.82 m vs 5.92 at 1 and 6.00 at 2, 6.17 at 0.25, 6.38 at 0) and occupancy error (9.72;
/// 10.19–10.53 elsewhere); λ = 0 (pure stalest first, any distance) had the lowest flow error
/// (15.07 vs 16.55). A larger λ chases humans just lost nearby; a smaller one crosses the
/// building for an estimate hardly staler than a near one.
pub const TRAVEL_WEIGHT: f64 = 0.5;

/// Steps without progress on a route after which a robot gives its target up (the value WS
/// uses for the same follower).
pub const STALL_STEPS: u32 = 40;

/// A robot is at an estimate when within this many metres of it: the goal cells of its route
/// are the passable cells whose centres lie this close. One metre reaches an estimate pressed
/// against a wall (humans keep 0.5 m, robot routes the larger path clearance) and is well
/// inside the camera's 10 m range, so standing there the robot would see its human.
pub const REACH: f64 = 1.0;

/// How much shorter than the straight line a field value can read, metres: a descent may start
/// from a passable cell up to 1 m from the robot (`Field::at_point`, ≤ √2 m diagonally) and
/// cell centres sit up to ½·√2·cell from their points. Only used to bound scores from above.
pub const ENTRY_SLACK: f64 = 2.0;

/// Why a robot's current target ended (for tests and pictures).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The team saw the human again.
    Seen,
    /// The robot reached the estimate.
    Reached,
    /// The robot made no progress for [`STALL_STEPS`].
    Stalled,
}

struct Leg {
    target: usize,
    /// The estimate's age (steps) when it was assigned.
    age: u64,
    route: nav::Leg,
}

/// An estimate's route field, for the grid cell the estimate was in.
struct Goal {
    cell: usize,
    field: GoalSearch,
}

/// A finished target: `(robot, estimate, its age in steps when assigned, how it ended)`.
pub type Finished = (usize, usize, u64, Outcome);

/// What every SF planner on one site shares, computed once: the map's navigation costs at the
/// path clearance and their landmark distances (the route fields' search bound).
#[derive(Debug)]
pub struct SfSite {
    map: Arc<Map>,
    limits: DriveLimits,
    costs: Arc<NavCosts>,
    landmarks: Arc<Landmarks>,
}

impl SfSite {
    /// The site of `map` under the robot limits `limits`.
    pub fn new(map: Arc<Map>, limits: DriveLimits) -> SfSite {
        let costs = Arc::new(NavCosts::new(&map.grid, limits.path_clearance()));
        SfSite {
            landmarks: Arc::new(Landmarks::new(&map.grid, &costs)),
            costs,
            map,
            limits,
        }
    }
}

/// The SF planner.
pub struct SfPlanner {
    map: Arc<Map>,
    limits: DriveLimits,
    site: Arc<SfSite>,
    legs: Vec<Option<Leg>>,
    /// Per estimate, its route field (see the module docs), `None` until first needed.
    goals: Vec<Option<Goal>>,
    /// Per estimate, the step a robot reached it without seeing the human ([`NEVER`]: not yet).
    checked: Vec<u32>,
    /// How every finished target ended, in order.
    outcomes: Vec<Finished>,
}

impl SfPlanner {
    /// A planner on a prepared site.
    pub fn new(site: Arc<SfSite>) -> SfPlanner {
        SfPlanner {
            map: site.map.clone(),
            limits: site.limits,
            site,
            legs: Vec::new(),
            goals: Vec::new(),
            checked: Vec::new(),
            outcomes: Vec::new(),
        }
    }

    /// Each robot's current target (estimate index), `None` if it has none.
    pub fn targets(&self) -> Vec<Option<usize>> {
        self.legs
            .iter()
            .map(|l| l.as_ref().map(|l| l.target))
            .collect()
    }

    /// How every finished target ended so far this episode.
    pub fn outcomes(&self) -> &[Finished] {
        &self.outcomes
    }

    /// The age (steps) of estimate `j` at step `t` (module docs: the later of last seen and
    /// checked; never seen counts as seen at step −1).
    fn age(&self, last_seen: u32, j: usize, t: u32) -> u64 {
        let info = |s: u32| if s == NEVER { None } else { Some(s) };
        let latest = info(last_seen).max(self.checked.get(j).copied().and_then(info));
        latest.map_or(u64::from(t) + 1, |s| u64::from(t.saturating_sub(s)))
    }
}

/// Greedy assignment for the robots in `needing`: `best(r, held)` is robot `r`'s best
/// `(score, estimate)` among the estimates not `held` (ties broken by the lower estimate), or
/// `None`. Repeatedly assigns the highest-scoring robot's best (ties: the lower robot), marks
/// that estimate held and asks the rest again. `held` starts with the estimates of robots
/// that keep their target. Returns `(robot, estimate)` pairs; a robot left without a free
/// estimate is absent.
pub fn greedy_assign(
    needing: &[usize],
    held: &mut [bool],
    mut best: impl FnMut(usize, &[bool]) -> Option<(f64, usize)>,
) -> Vec<(usize, usize)> {
    let mut open: Vec<usize> = needing.to_vec();
    open.sort_unstable();
    open.dedup();
    let mut out = Vec::with_capacity(open.len());
    loop {
        let mut top: Option<(f64, usize, usize)> = None;
        for (k, &r) in open.iter().enumerate() {
            if let Some((s, j)) = best(r, held) {
                // Strictly greater: the lowest robot of equals wins.
                if top.is_none_or(|(b, _, _)| s > b) {
                    top = Some((s, k, j));
                }
            }
        }
        let Some((_, k, j)) = top else { break };
        out.push((open.remove(k), j));
        if let Some(h) = held.get_mut(j) {
            *h = true;
        }
    }
    out
}

/// The best `(score, estimate)` over a row of scores, skipping held ones (ties: lower index).
pub fn best_of(row: &[Option<f64>], held: &[bool]) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for (j, s) in row.iter().enumerate() {
        if let (Some(s), false) = (*s, held.get(j).copied().unwrap_or(true)) {
            if best.is_none_or(|(b, _)| s > b) {
                best = Some((s, j));
            }
        }
    }
    best
}

impl Planner for SfPlanner {
    fn name(&self) -> &str {
        "sf"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.legs = (0..ctx.robots.len()).map(|_| None).collect();
        self.checked = vec![NEVER; ctx.initial_belief.len()];
        self.goals.clear();
        self.outcomes.clear();
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let t = obs.step;
        let est = obs.belief.positions();
        let seen = obs.belief.last_seen();
        let m = est.len();
        if self.checked.len() != m {
            self.checked = vec![NEVER; m];
        }
        let n = obs.robots.len().min(out.len());
        self.legs.resize_with(n, || None);
        // Targets that ended this step.
        let mut needing = Vec::new();
        for (r, s) in obs.robots.iter().enumerate().take(n) {
            let p = (s.x, s.y);
            let ended = match &self.legs[r] {
                None => None,
                Some(l) if seen.get(l.target) == Some(&t) => Some(Outcome::Seen),
                Some(l) if l.route.done(p) => Some(Outcome::Reached),
                Some(l) if l.route.follow.stalled > STALL_STEPS => Some(Outcome::Stalled),
                Some(_) => continue,
            };
            if let (Some(o), Some(l)) = (ended, self.legs[r].take()) {
                if o != Outcome::Seen {
                    if let Some(c) = self.checked.get_mut(l.target) {
                        *c = t;
                    }
                }
                self.outcomes.push((r, l.target, l.age, o));
            }
            needing.push(r);
        }
        if !needing.is_empty() {
            self.plan(obs, &needing);
        }
        for (r, s) in obs.robots.iter().enumerate().take(n) {
            if let Some(l) = &mut self.legs[r] {
                out[r] = l.route.command(&self.map.grid, &self.limits, s);
            }
        }
    }

    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        nav::leg_paths(self.legs.iter().map(|l| l.as_ref().map(|l| &l.route)))
    }
}

impl SfPlanner {
    /// The route field of estimate `j` at `e` (cached while the estimate stays in its cell):
    /// to the passable cells within [`REACH`] of it.
    fn goal(&mut self, j: usize, e: (f64, f64)) -> Option<&mut GoalSearch> {
        let grid = &self.map.grid;
        let cell = grid.index_of(e.0, e.1)?;
        if self.goals.len() <= j {
            self.goals.resize_with(j + 1, || None);
        }
        if self.goals[j].as_ref().is_none_or(|g| g.cell != cell) {
            let c = self.limits.path_clearance();
            let k = (REACH / grid.cell).ceil() as i64;
            let (cx, cy) = ((cell % grid.nx) as i64, (cell / grid.nx) as i64);
            let mut src = Vec::new();
            for dy in -k..=k {
                for dx in -k..=k {
                    let (x, y) = (cx + dx, cy + dy);
                    if !grid.free_cell(x, y) {
                        continue;
                    }
                    let i = y as usize * grid.nx + x as usize;
                    if nav::dist(grid.centre(i), e) <= REACH && nav::passable(grid, i, c) {
                        src.push(i);
                    }
                }
            }
            match &mut self.goals[j] {
                Some(g) => {
                    g.cell = cell;
                    g.field.reseed(&src);
                }
                None => {
                    let site = &self.site;
                    let field = GoalSearch::new(
                        grid,
                        site.costs.clone(),
                        Some(site.landmarks.clone()),
                        &src,
                    );
                    self.goals[j] = Some(Goal { cell, field });
                }
            }
        }
        self.goals[j].as_mut().map(|g| &mut g.field)
    }

    /// Robot `r`'s exact score for estimate `j` (module docs), `None` if `j` was seen at this
    /// step or cannot be reached.
    fn score(&mut self, obs: &Observation, r: usize, j: usize) -> Option<f64> {
        let t = obs.step;
        let last = obs.belief.last_seen().get(j).copied()?;
        let e = obs.belief.positions().get(j)?;
        let age = self.age(last, j, t);
        if age == 0 {
            return None;
        }
        let s = obs.robots.get(r)?;
        let age = age as f64 * obs.scenario.episode.dt;
        let v = self.limits.v_max.max(1e-6);
        let map = self.map.clone();
        let f = self.goal(j, (f64::from(e[0]), f64::from(e[1])))?;
        let d = f64::from(f.distance(&map.grid, (s.x, s.y)));
        d.is_finite().then(|| age - TRAVEL_WEIGHT * d / v)
    }

    /// Robot `r`'s best free estimate: candidates in the order of their score bound (module
    /// docs), exact scores until the bound falls below the best.
    fn best(&mut self, obs: &Observation, r: usize, held: &[bool]) -> Option<(f64, usize)> {
        let t = obs.step;
        let s = obs.robots.get(r)?;
        let v = self.limits.v_max.max(1e-6);
        let seen = obs.belief.last_seen();
        let mut cand: Vec<(f64, usize)> = obs
            .belief
            .positions()
            .iter()
            .enumerate()
            .filter(|&(j, _)| !held.get(j).copied().unwrap_or(true) && self.age(seen[j], j, t) > 0)
            .map(|(j, e)| {
                let line = nav::dist((s.x, s.y), (f64::from(e[0]), f64::from(e[1])));
                let age = self.age(seen[j], j, t) as f64 * obs.scenario.episode.dt;
                let lower = (line - REACH - ENTRY_SLACK).max(0.0);
                (age - TRAVEL_WEIGHT * lower / v, j)
            })
            .collect();
        cand.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut best: Option<(f64, usize)> = None;
        for (bound, j) in cand {
            if best.is_some_and(|(b, _)| bound < b) {
                break;
            }
            if let Some(sc) = self.score(obs, r, j) {
                let better = best.is_none_or(|(b, bj)| sc > b || (sc == b && j < bj));
                if better {
                    best = Some((sc, j));
                }
            }
        }
        best
    }

    /// New targets for the robots in `needing` (module docs: score, greedy assignment, route).
    fn plan(&mut self, obs: &Observation, needing: &[usize]) {
        let mut held = vec![false; obs.belief.positions().len()];
        for l in self.legs.iter().flatten() {
            if let Some(h) = held.get_mut(l.target) {
                *h = true;
            }
        }
        let pairs = greedy_assign(needing, &mut held, |r, h| self.best(obs, r, h));
        let map = self.map.clone();
        for (r, j) in pairs {
            let Some(e) = obs.belief.positions().get(j).copied() else {
                continue;
            };
            let s = &obs.robots[r];
            let p = (s.x, s.y);
            let Some(f) = self.goal(j, (f64::from(e[0]), f64::from(e[1]))) else {
                continue;
            };
            let Some(path) = f.descend(&map.grid, p) else {
                continue;
            };
            let last = obs.belief.last_seen().get(j).copied().unwrap_or(NEVER);
            self.legs[r] = Some(Leg {
                age: self.age(last, j, obs.step),
                target: j,
                route: nav::Leg::along(&path, p),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{run_episode, Env, EpisodeOptions, Sensing};
    use crate::scenario::Scenario;
    use crate::world::Site;

    fn planner(site: &Site) -> SfPlanner {
        SfPlanner::new(Arc::new(SfSite::new(
            site.map.clone(),
            DriveLimits::from_scenario(&site.scenario),
        )))
    }

    fn matrix(s: &[Vec<Option<f64>>], needing: &[usize], held: &[bool]) -> Vec<(usize, usize)> {
        let mut held = held.to_vec();
        greedy_assign(needing, &mut held, |r, h| best_of(&s[r], h))
    }

    #[test]
    fn greedy_takes_the_best_pair_first_and_never_shares() {
        // Robot 0 prefers estimate 1 (9) over 0 (5); robot 1 also prefers 1 (8): robot 0 gets
        // 1, robot 1 the best left (2: 4 > 0: 3). Estimate 3 is held by a robot that keeps it.
        let s = vec![
            vec![Some(5.0), Some(9.0), Some(1.0), Some(100.0)],
            vec![Some(3.0), Some(8.0), Some(4.0), Some(100.0)],
        ];
        assert_eq!(
            matrix(&s, &[0, 1], &[false, false, false, true]),
            vec![(0, 1), (1, 2)]
        );
        // Ties: the lower robot, then the lower estimate.
        let t = vec![vec![Some(1.0), Some(1.0)], vec![Some(1.0), Some(1.0)]];
        assert_eq!(matrix(&t, &[1, 0], &[false; 2]), vec![(0, 0), (1, 1)]);
        // More robots than free estimates, and forbidden pairs.
        let u = vec![
            vec![None, Some(2.0)],
            vec![None, Some(3.0)],
            vec![None, None],
        ];
        assert_eq!(matrix(&u, &[0, 1, 2], &[false; 2]), vec![(1, 1)]);
    }

    /// In a real episode no two robots ever hold one estimate, no target is an estimate seen
    /// at that step, and robots do get to stale estimates: most targets end with the human
    /// seen again or the estimate reached, few by stalling.
    #[test]
    fn robots_split_the_estimates_and_visit_stale_ones() {
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let mut env = Env::new(&sc, site.clone(), 1_100_000_003, vec![], Sensing::Team).unwrap();
        let mut p = planner(&site);
        p.reset(&env.episode_context());
        let n = env.world().robots().len();
        let mut cmds = vec![Command::STILL; n];
        for _ in 0..300 {
            let obs = env.observation();
            cmds.fill(Command::STILL);
            p.act(&obs, &mut cmds);
            let held: Vec<usize> = p.targets().into_iter().flatten().collect();
            let distinct: std::collections::BTreeSet<_> = held.iter().collect();
            assert_eq!(distinct.len(), held.len(), "step {}: {held:?}", obs.step);
            for &j in &held {
                assert_ne!(
                    obs.belief.last_seen()[j],
                    obs.step,
                    "a fresh estimate targeted"
                );
            }
            assert!(
                cmds.iter().any(|c| *c != Command::STILL),
                "step {}",
                obs.step
            );
            env.step(&cmds).unwrap();
        }
        let o = p.outcomes();
        let count = |k: Outcome| o.iter().filter(|x| x.3 == k).count();
        let (seen, reached, stalled) = (
            count(Outcome::Seen),
            count(Outcome::Reached),
            count(Outcome::Stalled),
        );
        assert!(o.len() >= 2 * n, "only {} targets finished", o.len());
        assert!(
            seen >= 1 && seen + reached >= 4 * stalled,
            "seen {seen} reached {reached} stalled {stalled}"
        );
        // Stale estimates are visited: targets assigned at least 15 s old are found again or
        // reached (with five robots most estimates are seen again well within that).
        let stale = o
            .iter()
            .filter(|x| x.2 >= 15 && x.3 != Outcome::Stalled)
            .count();
        assert!(stale >= n, "{stale} stale targets visited: {o:?}");
    }

    /// The pruned search gives the exact greedy assignment: after 80 still steps (stale
    /// estimates everywhere), three robots' targets equal the greedy over the full matrix of
    /// exact scores (every estimate's field computed), and they are stale.
    #[test]
    fn pruned_search_equals_the_full_greedy() {
        let mut sc = Scenario::default();
        sc.robots.count = 3;
        let site = Site::generate(&sc).unwrap();
        let mut env = Env::new(&sc, site.clone(), 1_100_000_001, vec![], Sensing::Team).unwrap();
        let mut p = planner(&site);
        p.reset(&env.episode_context());
        let mut cmds = vec![Command::STILL; 3];
        for _ in 0..80 {
            env.step(&cmds).unwrap();
        }
        let obs = env.observation();
        let m = obs.belief.positions().len();
        let mut full = planner(&site);
        full.reset(&env.episode_context());
        let scores: Vec<Vec<Option<f64>>> = (0..3)
            .map(|r| (0..m).map(|j| full.score(&obs, r, j)).collect())
            .collect();
        let expected = matrix(&scores, &[0, 1, 2], &vec![false; m]);
        p.act(&obs, &mut cmds);
        let mut got: Vec<(usize, usize)> = p
            .targets()
            .iter()
            .enumerate()
            .filter_map(|(r, t)| t.map(|j| (r, j)))
            .collect();
        let mut want = expected.clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "scores {scores:?}");
        assert_eq!(got.len(), 3);
        // The pruning skipped some fields.
        let computed = p.goals.iter().flatten().count();
        assert!(computed < m, "{computed} of {m} fields computed");
        for (_, j) in got {
            assert!(p.age(obs.belief.last_seen()[j], j, obs.step) >= 60);
        }
    }

    #[test]
    fn deterministic() {
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let run = || {
            let mut env =
                Env::new(&sc, site.clone(), 1_100_000_002, vec![], Sensing::Team).unwrap();
            let mut p = planner(&site);
            let opts = EpisodeOptions {
                steps: Some(200),
                skip_validation: true,
                planner_seed: None,
            };
            run_episode(&mut env, &mut p, &opts).unwrap().digest
        };
        let a = run();
        assert_eq!(a, run());
        let b = std::thread::scope(|t| t.spawn(run).join().unwrap());
        assert_eq!(a, b);
    }
}

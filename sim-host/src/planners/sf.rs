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
//! * **Score.** A robot `r` going to look at `j` scores `age_j − λ · travel_rj`, with
//!   `travel_rj` the route to the estimate in seconds at full speed: the navigation's distance
//!   field from the robot ([`Field`], the one WS and MCPP descend, in its wall-weighted metres)
//!   over `v_max`. λ is [`TRAVEL_WEIGHT`].
//! * **Assignment.** Greedy ([`greedy_assign`]): among the robots that need a target and the
//!   estimates no robot holds, the pair with the highest score is assigned first, then the
//!   next, … (ties: lower robot index, then lower estimate index), so no two robots ever hold
//!   one estimate. An estimate seen at this very step (age 0) or unreachable is never a target.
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
use super::nav::{simplify, DriveLimits, Field, Follower, Kin, Track};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::map::Map;
use cisense_runtime::belief::NEVER;
use std::sync::Arc;

/// λ, seconds of information age one second of travel is worth. At 1 a robot prefers a closer
/// estimate unless a farther one is staler by more than the extra drive: the time spent
/// driving is time the nearer human's estimate ages as well, so an estimate is worth going to
/// while it is older than the trip. Chosen on selection seeds (see the report in the commit
/// that set it).
pub const TRAVEL_WEIGHT: f64 = 1.0;

/// Steps without progress on a route after which a robot gives its target up (the value WS
/// uses for the same follower).
pub const STALL_STEPS: u32 = 40;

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
    track: Track,
    follow: Follower,
}

/// The SF planner.
pub struct SfPlanner {
    map: Arc<Map>,
    limits: DriveLimits,
    legs: Vec<Option<Leg>>,
    /// Per estimate, the step a robot reached it without seeing the human ([`NEVER`]: not yet).
    checked: Vec<u32>,
    /// How every finished target ended, in order (`(robot, estimate, outcome)`).
    outcomes: Vec<(usize, usize, Outcome)>,
}

impl SfPlanner {
    /// A planner on `map` under the robot limits `limits`.
    pub fn new(map: Arc<Map>, limits: DriveLimits) -> SfPlanner {
        SfPlanner {
            map,
            limits,
            legs: Vec::new(),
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
    pub fn outcomes(&self) -> &[(usize, usize, Outcome)] {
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

/// Greedy assignment: `score[r][j]` (`None`: robot `r` may not take `j`) for the robots in
/// `needing`; estimates with `held[j]` are taken by a robot that keeps its target. Repeatedly
/// assigns the highest-scoring free pair (ties: lower robot, then lower estimate). Returns
/// `(robot, estimate)` pairs; a robot left without a free estimate is absent.
pub fn greedy_assign(
    score: &[Vec<Option<f64>>],
    needing: &[usize],
    held: &[bool],
) -> Vec<(usize, usize)> {
    let mut held = held.to_vec();
    let mut open: Vec<usize> = needing.to_vec();
    open.sort_unstable();
    open.dedup();
    let mut out = Vec::with_capacity(open.len());
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for (k, &r) in open.iter().enumerate() {
            let Some(row) = score.get(r) else { continue };
            for (j, s) in row.iter().enumerate() {
                let (Some(s), false) = (*s, held.get(j).copied().unwrap_or(true)) else {
                    continue;
                };
                // Strictly greater: the first (lowest robot, then estimate) of equals wins.
                if best.is_none_or(|(b, _, _)| s > b) {
                    best = Some((s, k, j));
                }
            }
        }
        let Some((_, k, j)) = best else { break };
        out.push((open.remove(k), j));
        held[j] = true;
    }
    out
}

impl Planner for SfPlanner {
    fn name(&self) -> &str {
        "sf"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.legs = (0..ctx.robots.len()).map(|_| None).collect();
        self.checked = vec![NEVER; ctx.initial_belief.len()];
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
                Some(l) if l.follow.done(&l.track, p) => Some(Outcome::Reached),
                Some(l) if l.follow.stalled > STALL_STEPS => Some(Outcome::Stalled),
                Some(_) => continue,
            };
            if let (Some(o), Some(l)) = (ended, self.legs[r].take()) {
                if o != Outcome::Seen {
                    if let Some(c) = self.checked.get_mut(l.target) {
                        *c = t;
                    }
                }
                self.outcomes.push((r, l.target, o));
            }
            needing.push(r);
        }
        if !needing.is_empty() {
            self.plan(obs, &needing);
        }
        for (r, s) in obs.robots.iter().enumerate().take(n) {
            if let Some(l) = &mut self.legs[r] {
                let kin = Kin {
                    x: s.x,
                    y: s.y,
                    theta: s.theta,
                    v: s.v,
                };
                let lim = self.limits;
                let c = l
                    .follow
                    .steer(&self.map.grid, &lim, &l.track, kin, lim.v_max);
                out[r] = Command::Continuous {
                    v_cmd: c.v,
                    delta_cmd: c.delta,
                };
            }
        }
    }

    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        self.legs
            .iter()
            .map(|l| {
                l.as_ref()
                    .map(|l| l.track.points.clone())
                    .unwrap_or_default()
            })
            .collect()
    }
}

impl SfPlanner {
    /// New targets for the robots in `needing` (module docs: score, greedy assignment, route).
    fn plan(&mut self, obs: &Observation, needing: &[usize]) {
        let t = obs.step;
        let grid = &self.map.grid;
        let est = obs.belief.positions();
        let seen = obs.belief.last_seen();
        let clearance = self.limits.path_clearance();
        let v_max = self.limits.v_max.max(1e-6);
        let mut held = vec![false; est.len()];
        for l in self.legs.iter().flatten() {
            if let Some(h) = held.get_mut(l.target) {
                *h = true;
            }
        }
        // One distance field per robot that needs a target: its route cost to every estimate.
        let mut fields: Vec<Option<Field>> = (0..self.legs.len()).map(|_| None).collect();
        let mut score = vec![Vec::new(); self.legs.len()];
        for &r in needing {
            let s = &obs.robots[r];
            let Some(src) = grid.index_of(s.x, s.y) else {
                continue;
            };
            let f = Field::new(grid, &[src], clearance);
            score[r] = est
                .iter()
                .enumerate()
                .map(|(j, e)| {
                    let last = seen.get(j).copied().unwrap_or(NEVER);
                    if last == t {
                        return None;
                    }
                    let d = f64::from(f.at_point(grid, (f64::from(e[0]), f64::from(e[1]))));
                    d.is_finite().then(|| {
                        self.age(last, j, t) as f64 * obs.scenario.episode.dt
                            - TRAVEL_WEIGHT * d / v_max
                    })
                })
                .collect();
            fields[r] = Some(f);
        }
        for (r, j) in greedy_assign(&score, needing, &held) {
            let (Some(f), Some(e)) = (&fields[r], est.get(j)) else {
                continue;
            };
            let s = &obs.robots[r];
            let p = (s.x, s.y);
            let goal = (f64::from(e[0]), f64::from(e[1]));
            // Descent from the estimate to the robot, reversed; it ends at the estimate's
            // entry cell (the estimate itself may lie closer to a wall than the clearance).
            let Some(mut path) = f.descend(grid, goal) else {
                continue;
            };
            if path.len() > 1 {
                path.remove(0);
            }
            path.reverse();
            path.insert(0, p);
            let track = Track::new(&simplify(&path), false, 0.25);
            let follow = Follower::new(&track, p);
            self.legs[r] = Some(Leg {
                target: j,
                track,
                follow,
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
        SfPlanner::new(site.map.clone(), DriveLimits::from_scenario(&site.scenario))
    }

    #[test]
    fn greedy_takes_the_best_pair_first_and_never_shares() {
        // Robot 0 prefers estimate 1 (9) over 0 (5); robot 1 also prefers 1 (8): robot 0 gets
        // 1, robot 1 the best left (2: 4 > 0: 3). Estimate 3 is held by a robot that keeps it.
        let s = vec![
            vec![Some(5.0), Some(9.0), Some(1.0), Some(100.0)],
            vec![Some(3.0), Some(8.0), Some(4.0), Some(100.0)],
        ];
        let a = greedy_assign(&s, &[0, 1], &[false, false, false, true]);
        assert_eq!(a, vec![(0, 1), (1, 2)]);
        // Ties: the lower robot, then the lower estimate.
        let t = vec![vec![Some(1.0), Some(1.0)], vec![Some(1.0), Some(1.0)]];
        assert_eq!(
            greedy_assign(&t, &[1, 0], &[false; 2]),
            vec![(0, 0), (1, 1)]
        );
        // More robots than free estimates, and forbidden pairs.
        let u = vec![
            vec![None, Some(2.0)],
            vec![None, Some(3.0)],
            vec![None, None],
        ];
        assert_eq!(greedy_assign(&u, &[0, 1, 2], &[false; 2]), vec![(1, 1)]);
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
        let mut max_age_targeted = 0u64;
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
                max_age_targeted =
                    max_age_targeted.max(p.age(obs.belief.last_seen()[j], j, obs.step));
            }
            assert!(
                cmds.iter().any(|c| *c != Command::STILL),
                "step {}",
                obs.step
            );
            env.step(&cmds).unwrap();
        }
        let o = p.outcomes();
        let count = |k: Outcome| o.iter().filter(|x| x.2 == k).count();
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
        assert!(
            max_age_targeted >= 60,
            "the stalest target was {max_age_targeted} steps old"
        );
    }

    /// The stalest reachable estimate is the first target of a lone robot when the others are
    /// equally far (λ = 0 reading of the score): here, with one robot, the chosen target's age
    /// minus travel is the best of all estimates.
    #[test]
    fn a_lone_robot_takes_the_best_scoring_estimate() {
        let mut sc = Scenario::default();
        sc.robots.count = 1;
        let site = Site::generate(&sc).unwrap();
        let mut env = Env::new(&sc, site.clone(), 1_100_000_001, vec![], Sensing::Team).unwrap();
        let mut p = planner(&site);
        p.reset(&env.episode_context());
        let mut cmds = vec![Command::STILL; 1];
        for _ in 0..80 {
            env.step(&cmds).unwrap();
        }
        let obs = env.observation();
        p.act(&obs, &mut cmds);
        let j = p.targets()[0].expect("a target");
        let s = &obs.robots[0];
        let grid = &site.map.grid;
        let f = Field::new(
            grid,
            &[grid.index_of(s.x, s.y).unwrap()],
            p.limits.path_clearance(),
        );
        let score = |k: usize| {
            let e = obs.belief.positions()[k];
            let d = f64::from(f.at_point(grid, (f64::from(e[0]), f64::from(e[1]))));
            p.age(obs.belief.last_seen()[k], k, obs.step) as f64
                - TRAVEL_WEIGHT * d / p.limits.v_max
        };
        for k in 0..obs.belief.positions().len() {
            if obs.belief.last_seen()[k] != obs.step {
                assert!(
                    score(j) >= score(k),
                    "target {j} ({}) < {k} ({})",
                    score(j),
                    score(k)
                );
            }
        }
        // Still robots for 80 steps: the target is staler than 60 s.
        assert!(p.age(obs.belief.last_seen()[j], j, obs.step) >= 60);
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
            };
            run_episode(&mut env, &mut p, &opts).unwrap().digest
        };
        let a = run();
        assert_eq!(a, run());
        let b = std::thread::scope(|t| t.spawn(run).join().unwrap());
        assert_eq!(a, b);
    }
}

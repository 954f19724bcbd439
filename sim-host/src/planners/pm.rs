//! PM — persistent monitoring after Smith, Schwager & Rus (T-RO 2012, arXiv:1102.0603): robots
//! on fixed closed paths (here: the MCPP loops of the same team size), each with a speed
//! profile from a linear program.
//!
//! ## The model and the LP
//!
//! A robot's loop is cut into segments `j` of length `ℓ_j` (≈ 4 m); the controller is
//! piecewise constant, parameterised — as in the paper — by the *rate* `α_j = 1/v_j` (seconds
//! per metre), in which every quantity below is linear. Monitored points `q` lie on a 2 m
//! lattice of free space; `K_qj` is the length of segment `j` from which the robot's camera
//! (heading along the path) sees `q` (the paper's footprint). Each point is monitored by the
//! robot that sees it along the most path. Per robot:
//!
//! * period `T = Σ_j ℓ_j α_j`; time `q` is in view per cycle `τ_q = Σ_j K_qj α_j`;
//! * the paper's field at `q` grows at rate `p` and is consumed at rate `c > p` while in view;
//!   it stays bounded iff `c·τ_q > p·T`, and the *stability margin* of a controller is
//!   `min_q τ_q / T` (uniform `p`, `c`): the least fraction of each cycle a point is watched.
//!
//! A naive objective — minimise the worst unobserved time `max_q (T − τ_q)` — is degenerate:
//! every coefficient `ℓ_j − K_qj` is ≥ 0, so it is solved by driving at top speed everywhere
//! and never uses the LP. The paper's objective is the stability margin, a linear-fractional
//! program made linear by the Charnes–Cooper substitution `y_j = α_j / T`, `s = 1/T`:
//!
//! ```text
//! stage 1:  max ρ   s.t.  Σ_j K_qj y_j ≥ ρ  ∀q,   Σ_j ℓ_j y_j = 1,
//!                         s / v_max,j ≤ y_j ≤ s / v_min,   s ≥ 0
//! stage 2:  max s   s.t.  the same with ρ fixed at 0.9 ρ*          (shortest period)
//! ```
//!
//! Stage 1 spreads the robot's time so the least-watched point is watched as much as possible;
//! stage 2 then takes the shortest period that keeps 90 % of that margin, which bounds every
//! monitored point's staleness (time since last seen) by `T (1 − f_q)`, `f_q = Σ_j K_qj y_j`.
//! `v_max,j` is the follower's corner-limited speed on segment `j` (so the LP respects the
//! robot limits), `v_min = 0.25 m/s`. The speeds `v_j = s / y_j` cap the [`Follower`].
use super::mcpp::{self, LoopRunner, McppPlan};
use super::nav::{Kin, Track};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::map::Map;
use crate::scenario::Scenario;
use crate::sensors::camera::{wrap_pi, Camera, Pose};
use good_lp::{microlp, variable, Expression, ProblemVariables, Solution, SolverModel};
use std::sync::Arc;

/// Segment length, metres.
pub const SEGMENT: f64 = 4.0;
/// Monitored-point lattice spacing, metres.
pub const POINT_SPACING: f64 = 2.0;
/// A point counts as monitored when its robot sees it from at least this much path, metres
/// (points glimpsed from less are too sensitive to the exact heading to bound).
pub const MIN_VIEW: f64 = 2.0;
/// Slowest speed the LP may choose, m/s.
pub const V_MIN: f64 = 0.25;

/// One robot's LP solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Speed per track point, m/s.
    pub speed: Vec<f64>,
    /// Speed per segment, m/s.
    pub segment_speed: Vec<f64>,
    /// Period `T`, seconds.
    pub period: f64,
    /// Stability margin achieved (least watched fraction of the cycle).
    pub margin: f64,
    /// Monitored points of this robot with their staleness bound `T(1 − f_q)`, seconds.
    pub points: Vec<((f64, f64), f64)>,
    /// `Some(reason)` when the LP had no solution for this loop (a loop of length 0, or an
    /// infeasible or degenerate LP) and the profile is the fallback: the follower's own
    /// corner-limited top speed everywhere (MCPP's driving), margin 0, every owned point
    /// bounded by the period. `None`: the LP's profile.
    pub fallback: Option<String>,
}

/// PM's plan: the MCPP loops and one speed profile per robot.
#[derive(Clone, Debug)]
pub struct PmPlan {
    /// The loops.
    pub mcpp: Arc<McppPlan>,
    /// Profiles, one per loop.
    pub profiles: Vec<Profile>,
    /// Lattice points no robot ever sees from its loop (not monitored).
    pub unmonitored: usize,
}

impl PmPlan {
    /// The robots (loops) whose profile is the fallback, with the reason.
    pub fn fallbacks(&self) -> Vec<(usize, &str)> {
        self.profiles
            .iter()
            .enumerate()
            .filter_map(|(r, p)| p.fallback.as_deref().map(|e| (r, e)))
            .collect()
    }

    /// The worst staleness bound over all monitored points, seconds.
    pub fn worst_bound(&self) -> f64 {
        self.profiles
            .iter()
            .flat_map(|p| p.points.iter().map(|x| x.1))
            .fold(0.0, f64::max)
    }
}

/// Corner-limited top speed at each track point (the [`Follower`]'s rule).
fn corner_speed(track: &Track, v_max: f64) -> Vec<f64> {
    let n = track.len();
    let step = (track.length / n.max(1) as f64).max(0.05);
    let k = ((3.0 / step).ceil() as usize).max(1);
    (0..n)
        .map(|i| {
            let h0 = track.tangent(i);
            let worst = (1..=k)
                .map(|d| wrap_pi(track.tangent(track.advance(i, d)) - h0).abs())
                .fold(0.0, f64::max);
            let v: f64 = if worst > std::f64::consts::FRAC_PI_2 {
                0.75
            } else if worst > std::f64::consts::FRAC_PI_4 {
                1.0
            } else if worst > 0.2 {
                1.5
            } else {
                v_max
            };
            v.min(v_max)
        })
        .collect()
}

/// Solves PM for a team (the MCPP plan of the same size).
pub fn plan(map: &Map, scenario: &Scenario, mcpp: Arc<McppPlan>) -> Result<PmPlan, String> {
    let cam = Camera::new(&scenario.camera);
    let g = &map.grid;
    // Monitored points.
    let k = ((POINT_SPACING / g.cell).round() as usize).max(1);
    let mut pts = Vec::new();
    for iy in (k / 2..g.ny).step_by(k) {
        for ix in (k / 2..g.nx).step_by(k) {
            let i = iy * g.nx + ix;
            if g.free_at(i) {
                pts.push(g.centre(i));
            }
        }
    }
    // Segments per loop and visibility lengths K[r][q][j].
    let nr = mcpp.loops.len();
    let mut seg_of: Vec<Vec<usize>> = Vec::with_capacity(nr);
    let mut seg_len: Vec<Vec<f64>> = Vec::with_capacity(nr);
    let mut vis: Vec<Vec<Vec<(usize, f64)>>> = Vec::with_capacity(nr); // [r][q] -> (j, K)
    for track in &mcpp.loops {
        let n = track.len();
        let m = ((track.length / SEGMENT).round() as usize).clamp(1, n.max(1));
        let so: Vec<usize> = (0..n).map(|i| (i * m / n.max(1)).min(m - 1)).collect();
        let mut sl = vec![0.0; m];
        let mut kq: Vec<Vec<(usize, f64)>> = vec![Vec::new(); pts.len()];
        for i in 0..n {
            let a = track.points[i];
            let b = track.points[track.advance(i, 1)];
            let l = super::nav::dist(a, b);
            sl[so[i]] += l;
            if l <= 0.0 {
                continue;
            }
            let pose = Pose {
                x: a.0,
                y: a.1,
                theta: track.tangent(i),
            };
            for (q, &p) in pts.iter().enumerate() {
                let (dx, dy) = (p.0 - a.0, p.1 - a.1);
                if dx * dx + dy * dy > cam.range * cam.range {
                    continue;
                }
                if cam.sees(g, &pose, p) {
                    match kq[q].last_mut() {
                        Some(e) if e.0 == so[i] => e.1 += l,
                        _ => kq[q].push((so[i], l)),
                    }
                }
            }
        }
        seg_of.push(so);
        seg_len.push(sl);
        vis.push(kq);
    }
    // Owner of each point: the robot that sees it along the most path.
    let mut owned: Vec<Vec<usize>> = vec![Vec::new(); nr];
    let mut unmonitored = 0;
    // `q` indexes a column of `vis` (robot × point), not one sequence: a range reads plainest.
    #[allow(clippy::needless_range_loop)]
    for q in 0..pts.len() {
        let best = (0..nr)
            .map(|r| (vis[r][q].iter().map(|e| e.1).sum::<f64>(), r))
            .fold((0.0, usize::MAX), |b, x| if x.0 > b.0 { x } else { b });
        if best.1 == usize::MAX || best.0 < MIN_VIEW {
            unmonitored += 1;
        } else {
            owned[best.1].push(q);
        }
    }
    let v_max = mcpp.limits.v_max;
    let mut profiles = Vec::with_capacity(nr);
    for r in 0..nr {
        let track = &mcpp.loops[r];
        let cs = corner_speed(track, v_max);
        let m = seg_len[r].len();
        let mut seg_vmax = vec![v_max; m];
        for (i, &v) in cs.iter().enumerate() {
            let j = seg_of[r][i];
            seg_vmax[j] = seg_vmax[j].min(v);
        }
        let rows: Vec<&Vec<(usize, f64)>> = owned[r].iter().map(|&q| &vis[r][q]).collect();
        let solved = if track.length > MIN_LOOP {
            solve(&seg_len[r], &seg_vmax, &rows)
        } else {
            Err(format!("loop of {:.2} m", track.length))
        };
        let (y, s, margin) = match solved {
            Ok(v) => v,
            Err(e) => {
                profiles.push(fallback(track, &cs, &seg_vmax, &owned[r], &pts, e));
                continue;
            }
        };
        let period = 1.0 / s;
        let segment_speed: Vec<f64> = y
            .iter()
            .zip(&seg_vmax)
            .map(|(&yj, &vm)| (s / yj.max(1e-12)).clamp(V_MIN, vm))
            .collect();
        let speed = (0..track.len())
            .map(|i| segment_speed[seg_of[r][i]])
            .collect();
        let points = owned[r]
            .iter()
            .map(|&q| {
                let f: f64 = vis[r][q].iter().map(|&(j, kk)| kk * y[j]).sum();
                (pts[q], period * (1.0 - f).max(0.0))
            })
            .collect();
        profiles.push(Profile {
            speed,
            segment_speed,
            period,
            margin,
            points,
            fallback: None,
        });
    }
    Ok(PmPlan {
        mcpp,
        profiles,
        unmonitored,
    })
}

/// Shortest loop the LP is solved for, metres: below it the loop is one coarse cell (a robot
/// parked at one point), with no path to spread time over (`Σ ℓ_j y_j = 1` has no solution).
pub const MIN_LOOP: f64 = 0.5;

/// The stated rule when a loop has no LP profile ([`Profile::fallback`]): the corner-limited
/// top speed `cs` at every track point (`seg` per segment), margin 0, each owned point bounded
/// by the period.
fn fallback(
    track: &Track,
    cs: &[f64],
    seg: &[f64],
    owned: &[usize],
    pts: &[(f64, f64)],
    why: String,
) -> Profile {
    let period: f64 = (0..track.len())
        .map(|i| {
            super::nav::dist(track.points[i], track.points[track.advance(i, 1)]) / cs[i].max(V_MIN)
        })
        .sum::<f64>()
        .max(1.0);
    Profile {
        speed: cs.to_vec(),
        segment_speed: seg.to_vec(),
        period,
        margin: 0.0,
        points: owned.iter().map(|&q| (pts[q], period)).collect(),
        fallback: Some(why),
    }
}

/// The two-stage LP for one robot: returns `(y, s, ρ)`.
fn solve(
    len: &[f64],
    vmax: &[f64],
    rows: &[&Vec<(usize, f64)>],
) -> Result<(Vec<f64>, f64, f64), String> {
    let m = len.len();
    let build = |vars: &mut ProblemVariables| {
        let y: Vec<_> = (0..m).map(|_| vars.add(variable().min(0.0))).collect();
        let s = vars.add(variable().min(0.0));
        (y, s)
    };
    let base = |y: &[good_lp::Variable], s: good_lp::Variable| {
        let mut cons = Vec::new();
        let total: Expression = y.iter().zip(len).map(|(&v, &l)| l * v).sum();
        cons.push(total.eq(1.0));
        for j in 0..m {
            cons.push((y[j] - s * (1.0 / vmax[j])).geq(0.0));
            cons.push((s * (1.0 / V_MIN) - y[j]).geq(0.0));
        }
        cons
    };
    let watched = |y: &[good_lp::Variable], row: &Vec<(usize, f64)>| -> Expression {
        row.iter().map(|&(j, k)| k * y[j]).sum()
    };
    // Stage 1: the stability margin.
    let mut vars = ProblemVariables::new();
    let (y, s) = build(&mut vars);
    let rho = vars.add(variable().min(0.0));
    let mut p1 = vars.maximise(rho).using(microlp);
    for c in base(&y, s) {
        p1 = p1.with(c);
    }
    for row in rows {
        p1 = p1.with((watched(&y, row) - rho).geq(0.0));
    }
    let sol = p1.solve().map_err(|e| format!("PM stage-1 LP: {e}"))?;
    let rho_star = if rows.is_empty() { 0.0 } else { sol.value(rho) };
    // Stage 2: the shortest period that keeps 90 % of the margin.
    let mut vars = ProblemVariables::new();
    let (y2, s2) = build(&mut vars);
    let mut p2 = vars.maximise(s2).using(microlp);
    for c in base(&y2, s2) {
        p2 = p2.with(c);
    }
    for row in rows {
        p2 = p2.with(watched(&y2, row).geq(0.9 * rho_star));
    }
    let sol2 = p2.solve().map_err(|e| format!("PM stage-2 LP: {e}"))?;
    let yv: Vec<f64> = y2.iter().map(|&v| sol2.value(v)).collect();
    let sv = sol2.value(s2);
    if !(sv > 0.0 && sv.is_finite()) {
        return Err("PM LP: degenerate period".into());
    }
    let margin = rows
        .iter()
        .map(|row| row.iter().map(|&(j, k)| k * yv[j]).sum::<f64>())
        .fold(f64::INFINITY, f64::min);
    Ok((yv, sv, if margin.is_finite() { margin } else { 0.0 }))
}

/// The PM planner: MCPP's loops at the LP's speeds.
pub struct PmPlanner {
    plan: Arc<PmPlan>,
    map: Arc<Map>,
    runners: Vec<LoopRunner>,
}

impl PmPlanner {
    /// A planner over a solved plan.
    pub fn new(plan: Arc<PmPlan>, map: Arc<Map>) -> PmPlanner {
        PmPlanner {
            plan,
            map,
            runners: Vec::new(),
        }
    }
}

impl Planner for PmPlanner {
    fn name(&self) -> &str {
        "pm"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        let starts: Vec<(f64, f64)> = ctx.robots.iter().map(|s| (s.x, s.y)).collect();
        let m = &self.plan.mcpp;
        let a = mcpp::assign(m, &self.map, &starts);
        self.runners = starts
            .iter()
            .enumerate()
            .map(|(r, &p)| LoopRunner::new(m, &self.map, a.get(r).copied().unwrap_or(0), p))
            .collect();
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let m = &self.plan.mcpp;
        for (r, s) in obs.robots.iter().enumerate().take(out.len()) {
            let Some(run) = self.runners.get_mut(r) else {
                continue;
            };
            let prof = &self.plan.profiles[run.loop_id];
            let kin = Kin::from(s);
            let c = run.steer(m, &self.map, kin, |i| {
                prof.speed.get(i).copied().unwrap_or(1.0)
            });
            out[r] = Command::Continuous {
                v_cmd: c.v,
                delta_cmd: c.delta,
            };
        }
    }
    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        self.runners
            .iter()
            .map(|r| r.path(&self.plan.mcpp))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::generate;
    use crate::planners::mcpp::tests::drive;

    /// PM has an LP profile for every robot at every team size 1…10 of the scale suite (issue
    /// 17: the stage-1 LP was infeasible at n = 8 and 10), and the fallback is taken, and
    /// marked, only where a loop truly has no path: with more robots than coarse cells, every
    /// loop is one cell.
    #[test]
    fn pm_plans_every_team_size() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        for n in 1..=10 {
            let m = Arc::new(mcpp::plan(&map, &s, n).unwrap());
            let pm = plan(&map, &s, m).unwrap_or_else(|e| panic!("n={n}: {e}"));
            assert_eq!(pm.profiles.len(), n);
            assert!(pm.fallbacks().is_empty(), "n={n}: {:?}", pm.fallbacks());
            for (r, p) in pm.profiles.iter().enumerate() {
                assert!(
                    p.margin > 0.0 && p.period.is_finite(),
                    "n={n} robot {r}: {p:?}"
                );
            }
        }
        let cells = mcpp::plan(&map, &s, 1).unwrap().route.order.len();
        let m = Arc::new(mcpp::plan(&map, &s, cells + 1).unwrap());
        let pm = plan(&map, &s, m).unwrap();
        assert_eq!(pm.fallbacks().len(), cells + 1);
        assert!(pm
            .profiles
            .iter()
            .all(|p| p.margin == 0.0 && p.period >= 1.0));
    }

    #[test]
    fn lp_is_feasible_and_staleness_stays_within_its_bound() {
        let s = Scenario::default();
        let map = generate(&s.map).unwrap();
        let m = Arc::new(mcpp::plan(&map, &s, 3).unwrap());
        let pm = plan(&map, &s, m.clone()).unwrap();
        assert_eq!(pm.profiles.len(), 3);
        let cam = Camera::new(&s.camera);
        for (r, prof) in pm.profiles.iter().enumerate() {
            assert!(prof.margin > 0.0, "robot {r}: margin {}", prof.margin);
            assert!(prof
                .speed
                .iter()
                .all(|&v| (V_MIN - 1e-9..=2.0 + 1e-9).contains(&v)));
            // Drive the loop with the profile and record each point's largest gap.
            let l = &m.loops[r];
            let lim = m.limits;
            let mut kin = Kin {
                x: l.points[0].0,
                y: l.points[0].1,
                theta: l.tangent(0),
                v: 0.0,
            };
            let mut run = LoopRunner::new(&m, &map, r, (kin.x, kin.y));
            let warm = (1.5 * prof.period) as usize;
            let steps = warm + (2.5 * prof.period) as usize;
            let mut last = vec![None::<usize>; prof.points.len()];
            let mut gap = vec![0usize; prof.points.len()];
            let mut moved = 0.0;
            for t in 0..steps {
                let cmd = run.steer(&m, &map, kin, |i| prof.speed[i]);
                let before = (kin.x, kin.y);
                drive(&map, &lim, &mut kin, cmd);
                moved += super::super::nav::dist(before, (kin.x, kin.y));
                let pose = Pose {
                    x: kin.x,
                    y: kin.y,
                    theta: kin.theta,
                };
                for (q, &(p, _)) in prof.points.iter().enumerate() {
                    if cam.sees(&map.grid, &pose, p) {
                        if let Some(t0) = last[q] {
                            if t0 >= warm {
                                gap[q] = gap[q].max(t - t0);
                            }
                        }
                        last[q] = Some(t);
                    }
                }
            }
            // Monitored points are seen again within their bound, allowing for the
            // discretisation (4 m segments, headings along the path vs. the robot's real
            // heading, corners turned in place, acceleration): 1.5 × bound + 30 s. The K-point
            // camera makes a few glimpsed points sensitive to the exact heading, so 95 % of
            // the points must meet it (the rest are reported).
            let mut worst = 0.0f64;
            let mut bad = Vec::new();
            for (q, &(p, bound)) in prof.points.iter().enumerate() {
                let seen_after_warm = last[q].is_some_and(|t| t >= warm);
                let g = gap[q] as f64;
                if !seen_after_warm || g > 1.5 * bound + 30.0 {
                    bad.push((p, g, bound));
                } else {
                    worst = worst.max(g / bound.max(1.0));
                }
            }
            assert!(
                bad.len() * 20 <= prof.points.len(),
                "robot {r}: {} of {} points beyond their bound ({moved:.0} m driven): {bad:?}",
                bad.len(),
                prof.points.len()
            );
            eprintln!(
                "robot {r}: T {:.0} s, margin {:.3}, worst gap/bound {worst:.2}, {} of {} beyond",
                prof.period,
                prof.margin,
                bad.len(),
                prof.points.len()
            );
        }
    }
}

//! The placement suite (the paper's "Impact of Fixed Camera Placement in the Hybrid Setting"):
//! F1+M4 with the one fixed camera at each of seven candidate poses.
//!
//! * **Candidates, by a rule that any building admits**: one per zone — among FC's candidate
//!   poses (`fixed_cameras.stride` lattice × `headings`), the pose that sees the most of that
//!   zone's floor (FC's target points inside the zone's rooms; ties to the lowest candidate
//!   index). The canonical building has seven zones, hence the paper's seven candidates;
//!   candidate `z + 1` covers zone `z`. Each candidate's distance from the building's centre
//!   (the centroid of its free floor) is reported so that "outer placements beat central ones"
//!   can be checked.
//! * **Parts**: `c1` … `c7` (the plan's methods, default MARL and WS, with `n` = 4 robots beside
//!   the camera) and `none` (F0+M4, the same robots without a camera: what a camera adds is a
//!   paired difference over the same seeds). Combined: `placement.csv`, `placement.md` (the
//!   paper's Table II: mean and std of the tracking error per candidate), `placement.png/svg`
//!   and `candidates.png/svg` (the candidates' fields of view on the map).
//! * **Search, beyond the paper** (unsharded runs only: its second stage depends on its first):
//!   a coarse stage scores every pose of a 4 m lattice (each cell's best-covering heading) by
//!   [`SEARCH_EPISODES`] episodes of the first method on *selection* seeds
//!   ([`SELECTION_SEED`]…, never the reported ones); the [`SEARCH_KEEP`] best then run the
//!   suite's full episodes as parts `best1` … (`search.csv` holds every coarse score).
use super::methods::Method;
use super::output::write_atomic;
use super::parts::{paired_between, read_parts, Done, Part, Plan};
use super::summary::{summarise, TASKS};
use super::EvalError;
use crate::episode::{run_episode, Env, EpisodeOptions, Sensing};
use crate::map::Map;
use crate::planners::fc;
use crate::scenario::{CameraPose, Scenario};
use crate::sensors::camera::{Camera, Pose};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

/// Mobile robots beside the camera (F1+M4) when the plan names none.
pub const ROBOTS: usize = 4;

/// The methods when the plan names none: the shipped policy, and WS for reference.
pub const DEFAULT_METHODS: &[Method] = &[Method::Marl, Method::Ws];

/// Lattice spacing of the search's coarse stage, metres.
pub const SEARCH_STRIDE: f64 = 4.0;
/// Episodes per pose in the coarse stage.
pub const SEARCH_EPISODES: usize = 4;
/// Poses of the coarse stage that get the suite's full episodes.
pub const SEARCH_KEEP: usize = 3;
/// First selection seed of the coarse stage (an evaluation seed, ≥ `EVAL_SEED_MIN`, far from
/// the suites' reported seeds `10⁹ + i`).
pub const SELECTION_SEED: u64 = 1_100_000_000;

/// One candidate pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The zone it was chosen for.
    pub zone: usize,
    /// The pose.
    pub pose: Pose,
    /// Target points (0.25 m² each) it sees inside its zone.
    pub zone_targets: usize,
    /// Target points it sees in all.
    pub targets: usize,
    /// Distance from the centroid of the free floor, metres.
    pub from_centre: f64,
}

/// Centroid of the free floor.
pub fn floor_centre(map: &Map) -> (f64, f64) {
    let pts = fc::targets(map);
    let k = pts.len().max(1) as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    (sx / k, sy / k)
}

/// The candidates of `scenario`'s building: for each zone, FC's candidate pose that sees the
/// most target points inside that zone.
pub fn candidates(scenario: &Scenario, map: &Map) -> Vec<Candidate> {
    let f = &scenario.fixed_cameras;
    let cam = Camera::new(&scenario.camera);
    let pts = fc::targets(map);
    let zm = map.zone_map();
    let zone: Vec<Option<usize>> = pts
        .iter()
        .map(|p| zm.zone_of(p.0 as f32, p.1 as f32).map(usize::from))
        .collect();
    let poses = fc::candidates(map, f.headings, f.stride);
    let sets = fc::coverage_sets(map, &cam, &poses, &pts);
    let centre = floor_centre(map);
    let mut out = Vec::new();
    for z in 0..map.zones {
        let mut best: Option<(usize, usize)> = None;
        for (c, set) in sets.iter().enumerate() {
            let inside = set.iter().filter(|&&t| zone[t as usize] == Some(z)).count();
            if inside > 0 && best.is_none_or(|(b, _)| inside > b) {
                best = Some((inside, c));
            }
        }
        if let Some((inside, c)) = best {
            let p = poses[c];
            out.push(Candidate {
                zone: z,
                pose: p,
                zone_targets: inside,
                targets: sets[c].len(),
                from_centre: (p.x - centre.0).hypot(p.y - centre.1),
            });
        }
    }
    out
}

/// The base scenario with one fixed camera at `pose`.
pub fn with_camera(base: &Scenario, pose: Pose) -> Scenario {
    let mut s = base.clone();
    s.fixed_cameras.count = 0;
    s.fixed_cameras.poses = vec![CameraPose {
        x: pose.x,
        y: pose.y,
        heading: pose.theta,
    }];
    s
}

/// The plan's methods and team size (defaults: [`DEFAULT_METHODS`], [`ROBOTS`]).
fn team(plan: &Plan) -> Result<(Vec<Method>, Vec<usize>), EvalError> {
    let methods = plan.parsed_methods()?;
    if methods.contains(&Method::Fc) {
        return Err(EvalError::Usage(
            "the placement suite drives mobile robots beside one camera: FC has none (--methods)"
                .into(),
        ));
    }
    Ok((methods, plan.robots.clone()))
}

/// The parts: `none` (no camera), then `c1` … `c7`.
pub fn parts(plan: &Plan) -> Result<Vec<Part>, EvalError> {
    let base = plan.base()?;
    let (methods, robots) = team(plan)?;
    let map = crate::map::generate(&base.map).map_err(|e| EvalError::World(e.to_string()))?;
    let mut none = base.clone();
    none.fixed_cameras.count = 0;
    none.fixed_cameras.poses.clear();
    let mut out = vec![Part {
        name: "none".into(),
        label: "none".into(),
        scenario: none,
        methods: methods.clone(),
        robots: robots.clone(),
        policy: None,
    }];
    for (i, c) in candidates(&base, &map).iter().enumerate() {
        out.push(Part {
            name: format!("c{}", i + 1),
            label: format!("{}", i + 1),
            scenario: with_camera(&base, c.pose),
            methods: methods.clone(),
            robots: robots.clone(),
            policy: None,
        });
    }
    Ok(out)
}

/// One coarse-stage score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    /// The pose.
    pub pose: Pose,
    /// Mean tracking error over the selection episodes.
    pub tracking: f64,
}

/// The search's coarse stage: every pose of the [`SEARCH_STRIDE`] lattice (each cell's
/// best-covering heading) scored by [`SEARCH_EPISODES`] selection episodes of the plan's first
/// method; writes `out/search.csv` (best first) and returns the parts `best1` … for the
/// [`SEARCH_KEEP`] best, to run with the suite's own episodes.
pub fn search(
    out: &Path,
    plan: &Plan,
    policy: Option<&super::PolicyRef>,
    horizon: u32,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Part>, EvalError> {
    let base = plan.base()?;
    let (methods, robots) = team(plan)?;
    let method = methods[0];
    let n = robots[0];
    let cfg = super::SuiteConfig {
        suite: "placement-search".into(),
        methods: vec![method.name().to_string()],
        robots: vec![n],
        scenarios: SEARCH_EPISODES,
        seed_base: SELECTION_SEED,
        horizon,
        scenario_digest: base.digest(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        policy: policy.cloned(),
        paper_policy: None,
    };
    let b = super::prepare(&base, &cfg)?;
    let map = &b.site().map;
    let cam = Camera::new(&base.camera);
    let pts = fc::targets(map);
    let heads = fc::candidates(map, base.fixed_cameras.headings, SEARCH_STRIDE);
    let sets = fc::coverage_sets(map, &cam, &heads, &pts);
    let per = base.fixed_cameras.headings.max(1);
    let poses: Vec<Pose> = heads
        .chunks(per)
        .zip(sets.chunks(per))
        .map(|(p, s)| {
            let best = (0..p.len()).fold(0, |b, i| if s[i].len() > s[b].len() { i } else { b });
            p[best]
        })
        .collect();
    let total = poses.len() * SEARCH_EPISODES;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut sc = base.clone();
    sc.robots.count = n;
    sc.episode.horizon = horizon;
    let jobs: Vec<(usize, usize)> = (0..poses.len())
        .flat_map(|p| (0..SEARCH_EPISODES).map(move |e| (p, e)))
        .collect();
    let errs: Vec<Result<f64, EvalError>> = jobs
        .par_iter()
        .map(|&(p, e)| {
            let seed = SELECTION_SEED + e as u64;
            let mut env = Env::new(
                &sc,
                Arc::clone(b.site()),
                seed,
                vec![poses[p]],
                Sensing::Team,
            )
            .map_err(|x| EvalError::World(x.to_string()))?;
            let mut planner = b.make_planner(method, n)?;
            let opts = EpisodeOptions {
                steps: Some(horizon),
                skip_validation: true,
                planner_seed: Some(seed),
            };
            let r = run_episode(&mut env, planner.as_mut(), &opts)
                .map_err(|x| EvalError::Episode(x.to_string()))?;
            progress(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                total,
            );
            Ok(r.tracking_error)
        })
        .collect();
    let mut scored: Vec<Scored> = Vec::with_capacity(poses.len());
    let mut it = errs.into_iter();
    for &pose in &poses {
        let mut sum = 0.0;
        for _ in 0..SEARCH_EPISODES {
            sum += it
                .next()
                .ok_or_else(|| EvalError::Episode("search: lost an episode".into()))??;
        }
        scored.push(Scored {
            pose,
            tracking: sum / SEARCH_EPISODES as f64,
        });
    }
    // Best first; ties keep lattice order (the sort is stable), so the ranking is a function
    // of the scores alone.
    scored.sort_by(|a, b| a.tracking.total_cmp(&b.tracking));
    let centre = floor_centre(map);
    // Poses at full precision (Rust's shortest round-trip form): the parts are rebuilt from
    // this file and checked against their scenario digests.
    let mut s = String::from("rank,x,y,heading,from_centre,coarse_tracking\n");
    for (i, c) in scored.iter().enumerate() {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.3},{:.6}",
            i + 1,
            c.pose.x,
            c.pose.y,
            c.pose.theta,
            (c.pose.x - centre.0).hypot(c.pose.y - centre.1),
            c.tracking
        );
    }
    write_atomic(out, "search.csv", s.as_bytes())?;
    Ok(best_parts(&base, &methods, &robots, &scored))
}

fn best_parts(
    base: &Scenario,
    methods: &[Method],
    robots: &[usize],
    scored: &[Scored],
) -> Vec<Part> {
    scored
        .iter()
        .take(SEARCH_KEEP)
        .enumerate()
        .map(|(i, c)| Part {
            name: format!("best{}", i + 1),
            label: format!("S{}", i + 1),
            scenario: with_camera(base, c.pose),
            methods: methods.to_vec(),
            robots: robots.to_vec(),
            policy: None,
        })
        .collect()
}

/// The search's parts, read back from `out/search.csv` (none when the search did not run).
fn searched(out: &Path, plan: &Plan) -> Result<Vec<Part>, EvalError> {
    let Ok(text) = std::fs::read_to_string(out.join("search.csv")) else {
        return Ok(vec![]);
    };
    let bad = |l: usize| EvalError::Shard(format!("search.csv line {l} is malformed"));
    let mut scored = Vec::new();
    for (l, line) in text.lines().enumerate().skip(1).take(SEARCH_KEEP) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64, EvalError> {
            f.get(i)
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| bad(l + 1))
        };
        scored.push(Scored {
            pose: Pose {
                x: num(1)?,
                y: num(2)?,
                theta: num(3)?,
            },
            tracking: num(5)?,
        });
    }
    let (methods, robots) = team(plan)?;
    Ok(best_parts(&plan.base()?, &methods, &robots, &scored))
}

/// Reads the parts in `out` and writes the combined table and figures.
pub fn combine(out: &Path, plan: &Plan) -> Result<(), EvalError> {
    let mut all = parts(plan)?;
    let found = searched(out, plan)?;
    let searched_n = found.len();
    all.extend(found);
    let done = read_parts(out, "placement", &all)?;
    let base = plan.base()?;
    let map = crate::map::generate(&base.map).map_err(|e| EvalError::World(e.to_string()))?;
    let cands = candidates(&base, &map);
    let centre = floor_centre(&map);
    write_atomic(out, "placement.csv", csv(&done, centre).as_bytes())?;
    write_atomic(
        out,
        "placement.md",
        markdown(&done, &cands, searched_n).as_bytes(),
    )?;
    #[cfg(feature = "figures")]
    {
        let camera = Camera::new(&base.camera);
        super::output::save_figure(
            out,
            "candidates",
            &crate::render::map::CandidatesPicture {
                map: &map,
                camera: &camera,
                poses: cands.iter().map(|c| c.pose).collect(),
                title: "Fixed-camera candidates (one per zone: most of its floor in view)".into(),
            },
        )?;
        super::output::save_figure(out, "placement", &figure(&done))?;
    }
    Ok(())
}

/// The fixed camera of a part (`None` for `none`).
fn pose_of(d: &Done) -> Option<Pose> {
    d.part.scenario.fixed_cameras.poses.first().map(|p| Pose {
        x: p.x,
        y: p.y,
        theta: p.heading,
    })
}

fn csv(done: &[Done], centre: (f64, f64)) -> String {
    let none = done.iter().find(|d| d.part.name == "none");
    let mut s = String::from(
        "part,x,y,heading,from_centre,method,robots,task,episodes,mean,std,vs_none,vs_none_se\n",
    );
    for d in done {
        let (x, y, h, dc) = pose_of(d).map_or(
            (String::new(), String::new(), String::new(), String::new()),
            |p| {
                (
                    format!("{:.3}", p.x),
                    format!("{:.3}", p.y),
                    format!("{:.6}", p.theta),
                    format!("{:.3}", (p.x - centre.0).hypot(p.y - centre.1)),
                )
            },
        );
        for st in summarise(&d.config, &d.rows) {
            let pair = none
                .filter(|n| n.part.name != d.part.name)
                .and_then(|n| {
                    paired_between(
                        (&d.rows, &st.method, st.robots),
                        (&n.rows, &st.method, st.robots),
                        st.task,
                    )
                })
                .map_or(",".to_string(), |(c, se)| format!("{c:.6},{se:.6}"));
            let _ = writeln!(
                s,
                "{},{x},{y},{h},{dc},{},{},{},{},{:.6},{:.6},{pair}",
                d.part.name, st.method, st.robots, st.task, st.n, st.mean, st.std
            );
        }
    }
    s
}

fn markdown(done: &[Done], cands: &[Candidate], searched: usize) -> String {
    let cfg = &done[0].config;
    let none = done.iter().find(|d| d.part.name == "none");
    let mut s = format!(
        "# placement suite — F1+M{} , {} scenarios per candidate, seeds {}..{}, T = {}\n\n\
         Candidates: one per zone, FC's candidate pose that sees most of that zone's floor. \
         Distance: from the centroid of the free floor. Mean ± std of the episode errors over \
         scenarios (the paper's Table II); \"− none\": paired difference against the same \
         robots without a camera (± SE, same seeds).\n",
        cfg.robots[0],
        cfg.scenarios,
        cfg.seed_base,
        cfg.seed_base + cfg.scenarios as u64,
        cfg.horizon
    );
    s.push_str("\n| candidate | zone | x, y (m) | from centre (m) | zone floor seen (m²) |\n|---:|---:|---|---:|---:|\n");
    for (i, c) in cands.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {:.1}, {:.1} | {:.1} | {:.1} |",
            i + 1,
            c.zone,
            c.pose.x,
            c.pose.y,
            c.from_centre,
            c.zone_targets as f64 * fc::TARGET_SPACING * fc::TARGET_SPACING
        );
    }
    for task in TASKS {
        for m in &cfg.methods {
            let lbl = Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
            let _ = write!(s, "\n## {task} error, {lbl}\n\n| part |");
            for d in done {
                let _ = write!(s, " {} |", d.part.label);
            }
            s.push_str("\n|---|");
            for _ in done {
                s.push_str("---:|");
            }
            for (row, what) in ["mean", "std", "− none"].iter().enumerate() {
                let _ = write!(s, "\n| {what} |");
                for d in done {
                    let st = summarise(&d.config, &d.rows);
                    let x = st.iter().find(|x| &x.method == m && x.task == task);
                    let cell = match (row, x) {
                        (0, Some(x)) => format!("{:.2}", x.mean),
                        (1, Some(x)) => format!("{:.2}", x.std),
                        (2, Some(x)) => none
                            .filter(|n| n.part.name != d.part.name)
                            .and_then(|n| {
                                paired_between((&d.rows, m, x.robots), (&n.rows, m, x.robots), task)
                            })
                            .map_or("–".into(), |(c, se)| format!("{c:+.2} ± {se:.2}")),
                        _ => "–".into(),
                    };
                    let _ = write!(s, " {cell} |");
                }
            }
            s.push('\n');
        }
    }
    if searched == 0 {
        s.push_str("\nSearch: not run (it runs only in an unsharded `eval --suite placement`).\n");
    } else {
        let _ = writeln!(
            s,
            "\nSearch: S1…S{searched} are the best of a {SEARCH_STRIDE} m lattice of poses by {SEARCH_EPISODES} \
             selection episodes each (seeds {SELECTION_SEED}…; `search.csv`), then run on the suite's seeds."
        );
    }
    s
}

#[cfg(feature = "figures")]
fn figure(done: &[Done]) -> super::plot::Bars {
    let methods = done[0].config.methods.clone();
    let mut cells = Vec::new();
    for (g, d) in done.iter().enumerate() {
        for x in summarise(&d.config, &d.rows) {
            if let Some(m) = methods.iter().position(|m| *m == x.method) {
                cells.extend(super::plot::Cell::of(m, g, &x));
            }
        }
    }
    super::plot::Bars {
        methods,
        groups: done.iter().map(|d| d.part.label.clone()).collect(),
        highlight: done
            .iter()
            .map(|d| d.part.name.starts_with("best"))
            .collect(),
        x_desc: format!(
            "fixed-camera candidate (S: found by the search), {} robots",
            done[0].config.robots[0]
        ),
        cells,
        lines: vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_candidate_per_zone_each_seeing_its_zone() {
        let s = Scenario::default();
        let map = crate::map::generate(&s.map).unwrap();
        let c = candidates(&s, &map);
        assert_eq!(c.len(), map.zones);
        for (z, c) in c.iter().enumerate() {
            assert_eq!(c.zone, z);
            assert!(c.zone_targets > 0 && c.targets >= c.zone_targets);
            // The pose is a free cell of the building (a camera can be mounted there).
            let i = map.grid.index_of(c.pose.x, c.pose.y).unwrap();
            assert!(map.grid.free_at(i));
        }
        let plan = Plan::new("placement", &s, DEFAULT_METHODS, &[ROBOTS]);
        let p = parts(&plan).unwrap();
        let names: Vec<&str> = p.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["none", "c1", "c2", "c3", "c4", "c5", "c6", "c7"]);
        assert!(p[0].scenario.fixed_cameras.poses.is_empty());
        assert_eq!(p[0].scenario.fixed_cameras.count, 0);
        for part in &p[1..] {
            assert_eq!(part.scenario.fixed_cameras.poses.len(), 1);
            assert_eq!(part.robots, [ROBOTS]);
        }
    }
}

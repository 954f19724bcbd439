//! The hybrid suite (the paper's "Cooperation with Existing Sensing Systems"): a budget of
//! five sensors split between fixed cameras and mobile robots, F5+M0, F4+M1, …, F0+M5.
//!
//! * The `k` fixed cameras are the first `k` of FC's greedy sequence (the scenario's
//!   `fixed_cameras.count = k`; greedy placement is prefix-consistent, so they are the cameras
//!   FC itself places first). Their detections feed the same team belief the robots share.
//! * F5+M0 is FC with five cameras; every other mix runs the plan's mobile methods (default
//!   WS and the shipped MARL policy, zero-shot: trained with five robots and no fixed camera)
//!   with `5 − k` robots beside the `k` cameras. Standalone FC (F5+M0) and each method's
//!   standalone team (F0+M5) are the figure's horizontal lines, as in the paper.
//! * Each mix is a part ([`super::parts`]): `OUT/f{k}m{5−k}/`, shardable and mergeable.
//!   Combined: `hybrid.csv`, `hybrid.md` (mean ± std, paired differences against F0+M5 and
//!   F5+M0 over the same seeds), `hybrid.png/svg`, and the visibility maps of F0+M5 and F1+M4
//!   (`visibility.png/svg`, `visibility.csv`: per free cell, the steps some mobile robot saw it,
//!   accumulated over that part's episodes of MARL (else the first mobile method), and whether a fixed
//!   camera sees it).
//!
//! Not here yet: a policy trained per mix with its fixed cameras present (the trainer has no
//! fixed cameras in its worlds); the MARL rows are the zero-shot n = 5 policy.
use super::methods::Method;
use super::output::write_atomic;
use super::parts::{paired_between, read_parts, Done, Part, Plan};
use super::summary::{summarise, TASKS};
use super::EvalError;
use crate::scenario::Scenario;
use crate::sensors::camera::Camera;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// Sensors per configuration.
pub const BUDGET: usize = 5;

/// The mobile methods when the plan names none: WS and the shipped policy.
pub const DEFAULT_MOBILE: &[Method] = &[Method::Ws, Method::Marl];

/// The mixes whose visibility is mapped (the paper's figure: F0+M5 and F1+M4).
pub const VISIBILITY: &[usize] = &[0, 1];

/// Part name of the mix with `k` fixed cameras.
pub fn name(k: usize) -> String {
    format!("f{k}m{}", BUDGET - k)
}

/// Label of the mix with `k` fixed cameras.
pub fn label(k: usize) -> String {
    format!("F{k}+M{}", BUDGET - k)
}

/// The base scenario with `k` greedily placed fixed cameras (explicit poses cleared).
pub fn with_cameras(base: &Scenario, k: usize) -> Scenario {
    let mut s = base.clone();
    s.fixed_cameras.count = k;
    s.fixed_cameras.poses.clear();
    s
}

/// The parts: F5+M0 (FC with five cameras), then F4+M1 … F0+M5 with the plan's mobile methods.
pub fn parts(plan: &Plan) -> Result<Vec<Part>, EvalError> {
    let base = plan.base()?;
    let mobile: Vec<Method> = plan
        .parsed_methods()?
        .into_iter()
        .filter(|m| *m != Method::Fc)
        .collect();
    if mobile.is_empty() {
        return Err(EvalError::Usage(
            "the hybrid suite needs a mobile method (--methods ws,marl, …)".into(),
        ));
    }
    let mut out = vec![Part {
        name: name(BUDGET),
        label: label(BUDGET),
        scenario: with_cameras(&base, 0),
        methods: vec![Method::Fc],
        robots: vec![BUDGET],
        policy: None,
    }];
    for k in (0..BUDGET).rev() {
        out.push(Part {
            name: name(k),
            label: label(k),
            scenario: with_cameras(&base, k),
            methods: mobile.clone(),
            robots: vec![BUDGET - k],
            policy: None,
        });
    }
    // The policies fine-tuned per mix, where the plan found them.
    for k in (1..BUDGET).rev() {
        if let Some((_, path)) = plan.tuned.iter().find(|(p, _)| *p == tuned_name(k)) {
            out.push(Part {
                name: tuned_name(k),
                label: label(k),
                scenario: with_cameras(&base, k),
                methods: vec![Method::Marl],
                robots: vec![BUDGET - k],
                policy: Some(path.clone()),
            });
        }
    }
    Ok(out)
}

/// Part name of the mix with `k` fixed cameras run by its own fine-tuned policy.
pub fn tuned_name(k: usize) -> String {
    format!("{}-tuned", name(k))
}

/// The shipped blob of the policy fine-tuned for the mix with `k` fixed cameras
/// (`weights/configs/marl-f{k}m{5−k}.toml`).
pub fn tuned_blob(k: usize) -> String {
    format!("weights/policies/marl-{}.cisw", name(k))
}

/// The per-mix policies that exist under `root` (what a plan records), for mixes 4…1.
pub fn find_tuned(root: &Path) -> Vec<(String, String)> {
    (1..BUDGET)
        .rev()
        .filter(|&k| root.join(tuned_blob(k)).exists())
        .map(|k| (tuned_name(k), tuned_blob(k)))
        .collect()
}

/// A row's method as tables and figures show it: a per-mix policy's rows are "MARL (per mix)".
fn shown(d: &Done, method: &str) -> String {
    if d.part.policy.is_some() {
        "MARL (per mix)".into()
    } else {
        Method::parse(method).map_or(method.to_string(), |m| m.label().to_string())
    }
}

/// The fixed cameras of a finished part's mix (F5+M0 is FC's own five).
fn mix(d: &Done) -> usize {
    if d.part.methods == [Method::Fc] {
        BUDGET
    } else {
        d.part.scenario.fixed_cameras.count
    }
}

/// Reads the parts in `out` and writes the combined tables and figures.
pub fn combine(out: &Path, plan: &Plan) -> Result<(), EvalError> {
    let done = read_parts(out, "hybrid", &parts(plan)?)?;
    write_atomic(out, "hybrid.csv", csv(&done).as_bytes())?;
    write_atomic(out, "hybrid.md", markdown(&done).as_bytes())?;
    let maps = visibility(&done)?;
    write_atomic(out, "visibility.csv", visibility_csv(&maps).as_bytes())?;
    #[cfg(feature = "figures")]
    {
        super::output::save_figure(out, "hybrid", &figure(&done))?;
        let site = crate::world::Site::generate(&done[0].part.scenario)
            .map_err(|e| EvalError::World(e.to_string()))?;
        super::output::save_figure(
            out,
            "visibility",
            &super::plot::Visibility {
                map: &site.map,
                maps: &maps,
            },
        )?;
    }
    Ok(())
}

/// The reference parts of a method's paired differences: its own F0+M5 and FC's F5+M0.
fn refs(done: &[Done]) -> (Option<&Done>, Option<&Done>) {
    (
        done.iter().find(|d| mix(d) == 0),
        done.iter().find(|d| mix(d) == BUDGET),
    )
}

fn csv(done: &[Done]) -> String {
    let (m5, f5) = refs(done);
    let mut s = String::from(
        "mix,fixed_cameras,mobile_robots,method,task,episodes,mean,std,\
         vs_f0m5,vs_f0m5_se,vs_f5m0,vs_f5m0_se\n",
    );
    for d in done {
        let k = mix(d);
        for x in summarise(&d.config, &d.rows) {
            let pair = |r: Option<&Done>, rm: &str, rn: usize| {
                r.filter(|r| r.part.name != d.part.name)
                    .and_then(|r| {
                        paired_between((&d.rows, &x.method, x.robots), (&r.rows, rm, rn), x.task)
                    })
                    .map_or(",".to_string(), |(c, se)| format!("{c:.6},{se:.6}"))
            };
            let a = pair(m5, &x.method, BUDGET);
            let b = pair(f5, "fc", BUDGET);
            let _ = writeln!(
                s,
                "{},{k},{},{},{},{},{:.6},{:.6},{a},{b}",
                d.part.name,
                BUDGET - k,
                x.method,
                x.task,
                x.n,
                x.mean,
                x.std
            );
        }
    }
    s
}

fn markdown(done: &[Done]) -> String {
    let cfg = &done[0].config;
    let (m5, f5) = refs(done);
    let mut s = format!(
        "# hybrid suite — budget {BUDGET} sensors, {} scenarios per mix, seeds {}..{}, T = {}\n\n\
         Fixed cameras: the first k of FC's greedy placement. Mean ± std over scenarios; in \
         brackets the paired difference (± SE, same seeds) against the same method's F0+M5 and \
         against F5+M0 (FC). The MARL rows run the shipped n = 5 policy zero-shot, the \
         MARL (per mix) rows, where shipped, the mix's own fine-tuned policy \
         (`weights/policies/marl-f{{k}}m{{5−k}}.cisw`).\n",
        cfg.scenarios,
        cfg.seed_base,
        cfg.seed_base + cfg.scenarios as u64,
        cfg.horizon
    );
    for task in TASKS {
        let _ = write!(
            s,
            "\n## {task} error\n\n| mix | method | mean ± std | − F0+M5 | − F5+M0 |\n|---|---|---:|---:|---:|\n"
        );
        for d in done {
            for m in &d.config.methods {
                let st = summarise(&d.config, &d.rows);
                let Some(x) = st.iter().find(|x| &x.method == m && x.task == task) else {
                    continue;
                };
                let fmt = |p: Option<(f64, f64)>| {
                    p.map_or("–".into(), |(c, se)| format!("{c:+.2} ± {se:.2}"))
                };
                let other = |r: &&Done| r.part.name != d.part.name;
                let a = m5.filter(other).and_then(|r| {
                    paired_between((&d.rows, m, x.robots), (&r.rows, m, BUDGET), task)
                });
                let b = f5.filter(other).and_then(|r| {
                    paired_between((&d.rows, m, x.robots), (&r.rows, "fc", BUDGET), task)
                });
                let lbl = shown(d, m);
                let _ = writeln!(
                    s,
                    "| {} | {lbl} | {:.2} ± {:.2} | {} | {} |",
                    d.part.label,
                    x.mean,
                    x.std,
                    fmt(a),
                    fmt(b)
                );
            }
        }
    }
    s
}

/// One mix's visibility map.
#[derive(Clone, Debug, PartialEq)]
pub struct VisibilityMap {
    /// Part label.
    pub label: String,
    /// Method whose robots were watched.
    pub method: String,
    /// Episodes accumulated.
    pub episodes: usize,
    /// Steps accumulated (episodes × (T + 1)).
    pub steps: u64,
    /// Per grid cell: robot-steps in which some mobile robot saw the cell's centre.
    pub robot_seen: Vec<u32>,
    /// Per grid cell: whether a fixed camera sees it.
    pub fixed_seen: Vec<bool>,
}

/// Re-runs the episodes of MARL (else the first mobile method) in the [`VISIBILITY`] mixes, counting per
/// grid cell the steps some robot's camera saw it (the same episodes as the rows: same index,
/// same seeds, so the digests are those of `episodes.csv`, checked).
fn visibility(done: &[Done]) -> Result<Vec<VisibilityMap>, EvalError> {
    let mut out = Vec::new();
    for &k in VISIBILITY {
        // The mix's own fine-tuned policy where there is one (the paper's maps are of the
        // policy trained for the mix), else the shipped one.
        let found = done
            .iter()
            .find(|d| mix(d) == k && d.part.policy.is_some())
            .or_else(|| done.iter().find(|d| mix(d) == k));
        let Some(d) = found else {
            continue;
        };
        let cfg = &d.config;
        let sc = &d.part.scenario;
        let base = super::prepare(sc, cfg)?;
        let methods = cfg.parsed_methods()?;
        // The paper maps the learned team's visibility: MARL's when it ran, else the first.
        let mi = methods.iter().position(|m| *m == Method::Marl).unwrap_or(0);
        let method = methods[mi];
        let map = &base.site().map;
        let cam = Camera::new(&sc.camera);
        let cells = map.grid.nx * map.grid.ny;
        let fixed = crate::planners::fc::scenario_cameras(sc, map);
        let mut fixed_seen = vec![false; cells];
        for p in &fixed {
            for c in cam.visible_cells(&map.grid, p) {
                fixed_seen[c] = true;
            }
        }
        let indices: Vec<usize> = (0..cfg.scenarios).map(|s| mi * cfg.scenarios + s).collect();
        let per: Vec<Result<(Vec<u32>, u64), EvalError>> = indices
            .par_iter()
            .map(|&i| {
                let mut seen = vec![0u32; cells];
                let mut steps = 0u64;
                let mut stamp = vec![u32::MAX; cells];
                let (row, _) =
                    super::episode_observed(sc, cfg, &methods, &base, i, &mut |w, v| {
                        let t = v.output.step;
                        steps += 1;
                        for r in w.robots() {
                            let pose = crate::sensors::camera::Pose {
                                x: r.x,
                                y: r.y,
                                theta: r.theta,
                            };
                            for c in cam.visible_cells(&map.grid, &pose) {
                                if stamp[c] != t {
                                    stamp[c] = t;
                                    seen[c] += 1;
                                }
                            }
                        }
                    })?;
                let expect = d.rows.iter().find(|r| r.index == row.index);
                if expect.map(|r| &r.digest) != Some(&row.digest) {
                    return Err(EvalError::Shard(format!(
                        "{}: episode {} replays to another digest than episodes.csv records",
                        d.part.name, row.index
                    )));
                }
                Ok((seen, steps))
            })
            .collect();
        let mut robot_seen = vec![0u32; cells];
        let mut steps = 0;
        for r in per {
            let (s, n) = r?;
            for (a, b) in robot_seen.iter_mut().zip(s) {
                *a = a.saturating_add(b);
            }
            steps += n;
        }
        out.push(VisibilityMap {
            label: d.part.label.clone(),
            method: method.name().to_string(),
            episodes: cfg.scenarios,
            steps,
            robot_seen,
            fixed_seen,
        });
    }
    Ok(out)
}

fn visibility_csv(maps: &[VisibilityMap]) -> String {
    let mut s = String::from("mix,method,episodes,steps,cell,robot_seen_steps,fixed_camera\n");
    for m in maps {
        for (c, (&r, &f)) in m.robot_seen.iter().zip(&m.fixed_seen).enumerate() {
            if r > 0 || f {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{c},{r},{}",
                    m.label,
                    m.method,
                    m.episodes,
                    m.steps,
                    u8::from(f)
                );
            }
        }
    }
    s
}

#[cfg(feature = "figures")]
fn figure(done: &[Done]) -> super::plot::Bars {
    // Series by what the reader sees (a per-mix policy is its own series), groups by mix.
    let (mut methods, mut groups) = (Vec::<String>::new(), Vec::<String>::new());
    let mut cells = Vec::new();
    let mut lines = Vec::new();
    for d in done {
        if !groups.contains(&d.part.label) {
            groups.push(d.part.label.clone());
        }
        let g = groups.iter().position(|l| *l == d.part.label).unwrap_or(0);
        for x in summarise(&d.config, &d.rows) {
            let key = shown(d, &x.method);
            if !methods.contains(&key) {
                methods.push(key.clone());
            }
            let m = methods.iter().position(|m| *m == key).unwrap_or(0);
            let Some(cell) = super::plot::Cell::of(m, g, &x) else {
                continue;
            };
            cells.push(cell);
            let k = mix(d);
            if k == 0 || k == BUDGET {
                lines.push(super::plot::RefLine {
                    method: m,
                    task: cell.task,
                    value: x.mean,
                    label: format!("{key} alone ({})", d.part.label),
                });
            }
        }
    }
    super::plot::Bars {
        methods,
        groups,
        highlight: vec![],
        x_desc: format!("fixed cameras + mobile robots (budget {BUDGET})"),
        cells,
        lines,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mixes_are_the_budget_split_and_fc_s_first_cameras() {
        let base = Scenario::default();
        let plan = Plan::new("hybrid", &base, DEFAULT_MOBILE, &[BUDGET]);
        let p = parts(&plan).unwrap();
        let names: Vec<&str> = p.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["f5m0", "f4m1", "f3m2", "f2m3", "f1m4", "f0m5"]);
        assert_eq!(p[0].methods, [Method::Fc]);
        assert_eq!(p[0].robots, [5]);
        for (i, part) in p.iter().enumerate().skip(1) {
            let k = BUDGET - i;
            assert_eq!(part.robots, [BUDGET - k]);
            assert_eq!(part.methods, DEFAULT_MOBILE);
            assert_eq!(part.scenario.fixed_cameras.count, k);
        }
        // The k cameras beside the robots are the first k that FC places.
        let map = crate::map::generate(&base.map).unwrap();
        let f = &base.fixed_cameras;
        let fc = crate::planners::fc::greedy(
            &map,
            &Camera::new(&base.camera),
            BUDGET,
            f.headings,
            f.stride,
        );
        for k in 1..BUDGET {
            let cams = crate::planners::fc::scenario_cameras(&with_cameras(&base, k), &map);
            assert_eq!(cams, fc.poses[..k]);
        }
    }
}

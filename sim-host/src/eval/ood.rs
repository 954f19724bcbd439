//! The robustness suite (the paper's "Robustness under Out-of-Distribution (OOD) Scenario"):
//! the default scenario and four variants — Sparse, Crowded, Long Dwell, Skewed — each run as
//! an ordinary suite of its own (`OUT/<variant>/`, with its manifest, shardable and mergeable
//! like any other), then combined into `OUT/ood.{csv,md,png,svg}`.
//!
//! The variants are the readable files `scenarios/ood-*.toml` (a user copies and edits them):
//! each sets only the keys it changes, on top of the default scenario. They are compiled into
//! the binary, so the suite runs the same variants wherever it is started from.
//!
//! Every variant runs the same evaluation seeds, so a method's change from the default is a
//! paired difference over scenario seeds (the seed fixes the episode's draws; the variant
//! changes what is drawn), reported with its standard error.
use super::output::write_atomic;
use super::parts::{paired_between, read_parts, Done, Part, Plan};
use super::summary::{summarise, TASKS};
use super::{EvalError, Row};
use crate::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;

/// One scenario of the suite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    /// Folder and CSV name.
    pub name: &'static str,
    /// Label in tables and figures.
    pub label: &'static str,
    /// Whether it is out of the training distribution (marked red, as in the paper).
    pub ood: bool,
    /// The variant file's text (keys over the default scenario), `None` for the default.
    pub toml: Option<&'static str>,
}

/// The default and the paper's four OOD variants, in the figure's order.
pub const VARIANTS: [Variant; 5] = [
    Variant {
        name: "default",
        label: "Default",
        ood: false,
        toml: None,
    },
    Variant {
        name: "sparse",
        label: "Sparse",
        ood: true,
        toml: Some(include_str!("../../../scenarios/ood-sparse.toml")),
    },
    Variant {
        name: "crowded",
        label: "Crowded",
        ood: true,
        toml: Some(include_str!("../../../scenarios/ood-crowded.toml")),
    },
    Variant {
        name: "long-dwell",
        label: "Long Dwell",
        ood: true,
        toml: Some(include_str!("../../../scenarios/ood-long-dwell.toml")),
    },
    Variant {
        name: "skewed",
        label: "Skewed",
        ood: true,
        toml: Some(include_str!("../../../scenarios/ood-skewed.toml")),
    },
];

impl Variant {
    /// The variant's scenario (validated).
    pub fn scenario(&self) -> Result<Scenario, EvalError> {
        match self.toml {
            None => Ok(Scenario::default()),
            Some(t) => Scenario::from_toml(t, &format!("scenarios/ood-{}.toml", self.name))
                .map_err(|e| EvalError::Usage(e.to_string())),
        }
    }
}

/// The suite's parts: every variant, with the plan's methods and team sizes (the variants
/// are over the default scenario: the plan's own scenario must be it).
pub fn parts(plan: &Plan) -> Result<Vec<Part>, EvalError> {
    if plan.base()? != Scenario::default() {
        return Err(EvalError::Usage(
            "the ood suite runs its own variants over the default scenario \
             (scenarios/ood-*.toml): edit those files to change them"
                .into(),
        ));
    }
    let methods = plan.parsed_methods()?;
    VARIANTS
        .iter()
        .map(|v| {
            Ok(Part {
                name: v.name.into(),
                label: v.label.into(),
                scenario: v.scenario()?,
                methods: methods.clone(),
                robots: plan.robots.clone(),
                policy: None,
            })
        })
        .collect()
}

/// Whether part `name` is an OOD variant (marked red, as in the paper).
fn is_ood(name: &str) -> bool {
    VARIANTS.iter().any(|v| v.name == name && v.ood)
}

/// Paired change from the default: `variant − default` over the seeds both ran.
fn paired_change(
    base: &[Row],
    var: &[Row],
    method: &str,
    n: usize,
    task: &str,
) -> Option<(f64, f64)> {
    paired_between((var, method, n), (base, method, n), task)
}

/// Reads every variant's suite from `out/<variant>/` (each complete and checked against its
/// manifest and the variant's scenario, all with the same scenarios, seeds and policy) and
/// writes the combined `ood.csv`, `ood.md` and figure.
pub fn combine(out: &Path, plan: &Plan) -> Result<(), EvalError> {
    let done = read_parts(out, "ood", &parts(plan)?)?;
    write_atomic(out, "ood.csv", csv(&done).as_bytes())?;
    write_atomic(out, "ood.md", markdown(&done).as_bytes())?;
    #[cfg(feature = "figures")]
    super::output::save_figure(out, "ood", &figure(&done))?;
    Ok(())
}

fn csv(done: &[Done]) -> String {
    let base = &done[0].rows;
    let mut s =
        String::from("variant,method,robots,task,episodes,mean,std,change_vs_default,change_se\n");
    for d in done {
        for x in &summarise(&d.config, &d.rows) {
            let (c, se) = paired_change(base, &d.rows, &x.method, x.robots, x.task)
                .map_or((String::new(), String::new()), |(c, se)| {
                    (format!("{c:.6}"), format!("{se:.6}"))
                });
            let _ = writeln!(
                s,
                "{},{},{},{},{},{:.6},{:.6},{c},{se}",
                d.part.name, x.method, x.robots, x.task, x.n, x.mean, x.std
            );
        }
    }
    s
}

fn markdown(done: &[Done]) -> String {
    let cfg = &done[0].config;
    let base = &done[0].rows;
    let mut s = format!(
        "# ood suite — {} scenarios per cell, seeds {}..{}, T = {}\n\n\
         Mean ± std per variant; in brackets the paired change from the default (± SE) over the \
         same seeds.\n",
        cfg.scenarios,
        cfg.seed_base,
        cfg.seed_base + cfg.scenarios as u64,
        cfg.horizon
    );
    let stats: Vec<_> = done.iter().map(|d| summarise(&d.config, &d.rows)).collect();
    for task in TASKS {
        let _ = write!(s, "\n## {task} error\n\n| method | n |");
        for d in done {
            let mark = if is_ood(&d.part.name) { " (OOD)" } else { "" };
            let _ = write!(s, " {}{mark} |", d.part.label);
        }
        s.push_str("\n|---|---:|");
        for _ in done {
            s.push_str("---:|");
        }
        s.push('\n');
        for m in &cfg.methods {
            let label =
                super::methods::Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
            for &n in &cfg.robots {
                let _ = write!(s, "| {label} | {n} |");
                for (d, st) in done.iter().zip(&stats) {
                    let cell = st
                        .iter()
                        .find(|x| &x.method == m && x.robots == n && x.task == task);
                    match cell {
                        Some(x) => {
                            let _ = write!(s, " {:.2} ± {:.2}", x.mean, x.std);
                            if is_ood(&d.part.name) {
                                if let Some((c, se)) = paired_change(base, &d.rows, m, n, task) {
                                    let _ = write!(s, " ({c:+.2} ± {se:.2})");
                                }
                            }
                            s.push_str(" |");
                        }
                        None => s.push_str(" – |"),
                    }
                }
                s.push('\n');
            }
        }
    }
    s
}

#[cfg(feature = "figures")]
fn figure(done: &[Done]) -> super::plot::Bars {
    let cfg = &done[0].config;
    let several = cfg.robots.len() > 1;
    let mut groups = Vec::new();
    let mut highlight = Vec::new();
    let mut cells = Vec::new();
    for d in done {
        for &n in &cfg.robots {
            let g = groups.len();
            groups.push(if several {
                format!("{} n={n}", d.part.label)
            } else {
                d.part.label.to_string()
            });
            highlight.push(is_ood(&d.part.name));
            for x in summarise(&d.config, &d.rows)
                .iter()
                .filter(|x| x.robots == n)
            {
                if let Some(m) = cfg.methods.iter().position(|m| *m == x.method) {
                    cells.extend(super::plot::Cell::of(m, g, x));
                }
            }
        }
    }
    super::plot::Bars {
        methods: cfg.methods.clone(),
        groups,
        highlight,
        x_desc: format!(
            "scenario (OOD variants in red), team size {}",
            cfg.robots
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        cells,
        lines: vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variants_are_what_their_files_say() {
        let d = Scenario::default();
        let get = |name: &str| {
            VARIANTS
                .iter()
                .find(|v| v.name == name)
                .unwrap()
                .scenario()
                .unwrap()
        };
        assert_eq!(get("default"), d);
        assert_eq!(get("sparse").humans.count, 10);
        assert_eq!(get("crowded").humans.count, 30);
        assert_eq!(get("long-dwell").humans.dwell_scale, 3.0);
        let sk = get("skewed");
        assert_eq!(
            sk.humans.skew_zone,
            Some(crate::scenario::SkewZone::Rule(
                crate::scenario::ZoneRule::Isolated
            ))
        );
        assert_eq!(sk.humans.skew_factor, 2.0);
        // The canonical building's most isolated zone is its right-side dead end (zone 6,
        // off zone 2): the paper's "isolated right-side zone".
        let map = crate::map::generate(&d.map).unwrap();
        let iso = crate::map::isolation::most_isolated(&map);
        assert_eq!(iso, 6);
        let right = |z: usize| {
            map.zone_rooms(z)
                .map(|(_, r)| r.rect.centre().0)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        assert!((0..map.zones).all(|z| right(z) <= right(iso)));
        // Each variant changes only its own keys.
        for name in ["sparse", "crowded", "long-dwell", "skewed"] {
            let v = get(name);
            assert_eq!(v.map, d.map, "{name}");
            assert_eq!(v.robots, d.robots, "{name}");
            assert_eq!(v.camera, d.camera, "{name}");
            assert_ne!(v.humans, d.humans, "{name}");
        }
    }
}

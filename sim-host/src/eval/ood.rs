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
use super::output::{read_shard, write_atomic};
use super::summary::{paired, summarise, Stat, TASKS};
use super::{EvalError, Row, Shard, SuiteConfig};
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

/// A variant's finished, checked suite.
struct Done {
    variant: Variant,
    config: SuiteConfig,
    rows: Vec<Row>,
    stats: Vec<Stat>,
}

/// Paired change from the default: mean and standard error of `variant − default` over the
/// scenario seeds both ran, for one method × size × task.
fn paired_change(
    base: &[Row],
    var: &[Row],
    method: &str,
    n: usize,
    task: &str,
) -> Option<(f64, f64)> {
    let d: Vec<f64> = var
        .iter()
        .filter(|r| r.method == method && r.robots == n)
        .filter_map(|r| {
            base.iter()
                .find(|b| b.method == method && b.robots == n && b.seed == r.seed)
                .map(|b| r.error(task) - b.error(task))
        })
        .collect();
    match paired(&d) {
        Some((mu, Some(se))) => Some((mu, se)),
        _ => None,
    }
}

/// Reads every variant's suite from `out/<variant>/` (each complete and checked against its
/// manifest, all with the same methods, sizes, scenarios and seeds) and writes the combined
/// `ood.csv`, `ood.md` and figure.
pub fn combine(out: &Path) -> Result<(), EvalError> {
    let mut done = Vec::new();
    for v in VARIANTS {
        let dir = out.join(v.name);
        let d = read_shard(&dir)?;
        if d.manifest.shard != Shard::ALL {
            return Err(EvalError::Shard(format!(
                "{} is shard {}/{}: merge the variant's shards first",
                dir.display(),
                d.manifest.shard.index,
                d.manifest.shard.count
            )));
        }
        let cfg = d.manifest.config.clone();
        if d.rows.len() != cfg.episodes() {
            return Err(EvalError::Shard(format!(
                "{} has {} of {} episodes",
                dir.display(),
                d.rows.len(),
                cfg.episodes()
            )));
        }
        done.push(Done {
            variant: v,
            stats: summarise(&cfg, &d.rows),
            config: cfg,
            rows: d.rows,
        });
    }
    let first = &done[0].config;
    for d in &done[1..] {
        let c = &d.config;
        if c.suite != "ood"
            || c.methods != first.methods
            || c.robots != first.robots
            || c.scenarios != first.scenarios
            || c.seed_base != first.seed_base
            || c.horizon != first.horizon
            || c.policy != first.policy
        {
            return Err(EvalError::Shard(format!(
                "variant `{}` was run with another configuration than `default`",
                d.variant.name
            )));
        }
    }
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
        for x in &d.stats {
            let (c, se) = paired_change(base, &d.rows, &x.method, x.robots, x.task)
                .map_or((String::new(), String::new()), |(c, se)| {
                    (format!("{c:.6}"), format!("{se:.6}"))
                });
            let _ = writeln!(
                s,
                "{},{},{},{},{},{:.6},{:.6},{c},{se}",
                d.variant.name, x.method, x.robots, x.task, x.n, x.mean, x.std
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
    for task in TASKS {
        let _ = write!(s, "\n## {task} error\n\n| method | n |");
        for d in done {
            let mark = if d.variant.ood { " (OOD)" } else { "" };
            let _ = write!(s, " {}{mark} |", d.variant.label);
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
                for d in done {
                    let cell = d
                        .stats
                        .iter()
                        .find(|x| &x.method == m && x.robots == n && x.task == task);
                    match cell {
                        Some(x) => {
                            let _ = write!(s, " {:.2} ± {:.2}", x.mean, x.std);
                            if d.variant.ood {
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
                format!("{} n={n}", d.variant.label)
            } else {
                d.variant.label.to_string()
            });
            highlight.push(d.variant.ood);
            for x in d.stats.iter().filter(|x| x.robots == n) {
                let (Some(m), Some(t)) = (
                    cfg.methods.iter().position(|m| *m == x.method),
                    TASKS.iter().position(|t| *t == x.task),
                ) else {
                    continue;
                };
                cells.push(super::plot::Cell {
                    method: m,
                    group: g,
                    task: t,
                    mean: x.mean,
                    std: x.std,
                });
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

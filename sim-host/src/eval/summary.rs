//! Summary statistics of a suite's rows: mean, sample standard deviation (n − 1), min and max
//! per method × team size × task, as `summary.csv` and `summary.md` (the one formula every
//! report uses, `cisense eval` and the trainer's `compare` alike).
use super::{Row, SuiteConfig};
use serde::Serialize;
use std::fmt::Write as _;

/// One summary line: a method × team size × task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// Method name.
    pub method: String,
    /// Team size.
    pub robots: usize,
    /// `tracking`, `occupancy` or `flow`.
    pub task: &'static str,
    /// Episodes.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1), 0 for one episode.
    pub std: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

/// The three tasks.
pub const TASKS: [&str; 3] = ["tracking", "occupancy", "flow"];

/// Summary statistics per method × size × task, in the configuration's order.
pub fn summarise(cfg: &SuiteConfig, rows: &[Row]) -> Vec<Stat> {
    let mut out = Vec::new();
    for m in &cfg.methods {
        for &n in &cfg.robots {
            for task in TASKS {
                out.push(stat(rows, m, n, task));
            }
        }
    }
    out
}

/// The summary line of (method, team size, task) over `rows` (the claims check uses it too).
pub fn stat(rows: &[Row], method: &str, n: usize, task: &'static str) -> Stat {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r.method == method && r.robots == n)
        .map(|r| r.error(task))
        .collect();
    let k = v.len();
    let mean = if k > 0 {
        v.iter().sum::<f64>() / k as f64
    } else {
        0.0
    };
    let std = if k > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1) as f64).sqrt()
    } else {
        0.0
    };
    Stat {
        method: method.to_string(),
        robots: n,
        task,
        n: k,
        mean,
        std,
        min: v
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .min(if k > 0 { f64::INFINITY } else { 0.0 }),
        max: v
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(if k > 0 { f64::NEG_INFINITY } else { 0.0 }),
    }
}

/// Mean and standard error of paired differences `d` (`None` when empty; the SE is `None`
/// below two pairs). The suites' comparisons over shared seeds (Δ(n), OOD changes) use it.
pub fn paired(d: &[f64]) -> Option<(f64, Option<f64>)> {
    let k = d.len();
    if k == 0 {
        return None;
    }
    let mu = d.iter().sum::<f64>() / k as f64;
    let se = (k > 1).then(|| {
        let var = d.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (k - 1) as f64;
        (var / k as f64).sqrt()
    });
    Some((mu, se))
}

/// `summary.csv` text.
pub fn summary_csv(stats: &[Stat]) -> String {
    let mut s = String::from("method,robots,task,episodes,mean,std,min,max\n");
    for x in stats {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.6},{:.6},{:.6},{:.6}",
            x.method, x.robots, x.task, x.n, x.mean, x.std, x.min, x.max
        );
    }
    s
}

/// `summary.md` text: one row per method × size, mean ± std per task.
pub fn summary_md(cfg: &SuiteConfig, stats: &[Stat]) -> String {
    let mut s = format!(
        "# {} suite — {} scenarios per cell, seeds {}..{}, T = {}\n\n\
         | method | robots | tracking error (m) | occupancy error | flow error |\n\
         |---|---:|---:|---:|---:|\n",
        cfg.suite,
        cfg.scenarios,
        cfg.seed_base,
        cfg.seed_base + cfg.scenarios as u64,
        cfg.horizon
    );
    for m in &cfg.methods {
        for &n in &cfg.robots {
            let cell = |task: &str| {
                stats
                    .iter()
                    .find(|x| &x.method == m && x.robots == n && x.task == task)
                    .map_or("–".to_string(), |x| {
                        format!("{:.2} ± {:.2}", x.mean, x.std)
                    })
            };
            let label =
                super::methods::Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
            let _ = writeln!(
                s,
                "| {label} | {n} | {} | {} | {} |",
                cell("tracking"),
                cell("occupancy"),
                cell("flow")
            );
        }
    }
    s
}

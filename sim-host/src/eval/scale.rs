//! The scalability suite (the paper's "Scalability and Marginal Utility Analysis"): every method
//! at team sizes 1…10 on the main suite's scenarios, the mean error E(n) per task and the
//! marginal utility Δ(n) = E(n − 1) − E(n).
//!
//! Every team size meets the same scenario seeds, so Δ(n) is a paired difference: its standard
//! error is that of the per-scenario differences `e_i(n − 1) − e_i(n)`, not the two means'
//! spreads combined (which would hide a small, consistent gain under the scenarios' variance).
use super::summary::{paired, TASKS};
use super::{Row, SuiteConfig};
use serde::Serialize;
use std::fmt::Write as _;

/// Team sizes of the suite (the paper's 1 to 10).
pub const SIZES: [usize; 10] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10];

/// One method × task × team size of the scalability table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Marginal {
    /// Method name.
    pub method: String,
    /// `tracking`, `occupancy` or `flow`.
    pub task: &'static str,
    /// Team size n.
    pub robots: usize,
    /// Episodes at n.
    pub episodes: usize,
    /// E(n): the mean error at n.
    pub mean: f64,
    /// Δ(n) = E(n − 1) − E(n) over the scenarios run at both sizes (`None` at the smallest
    /// size, or when n − 1 is not in the suite).
    pub delta: Option<f64>,
    /// Standard error of Δ(n) from the paired per-scenario differences (`None` below two
    /// pairs).
    pub delta_se: Option<f64>,
}

/// E(n) and Δ(n) per method × task × size, in the configuration's order.
pub fn marginals(cfg: &SuiteConfig, rows: &[Row]) -> Vec<Marginal> {
    let mut out = Vec::new();
    for m in &cfg.methods {
        for task in TASKS {
            for &n in &cfg.robots {
                let at = |k: usize| -> Vec<(usize, f64)> {
                    rows.iter()
                        .filter(|r| &r.method == m && r.robots == k)
                        .map(|r| (r.scenario, r.error(task)))
                        .collect()
                };
                let cur = at(n);
                let mean = if cur.is_empty() {
                    0.0
                } else {
                    cur.iter().map(|x| x.1).sum::<f64>() / cur.len() as f64
                };
                let (mut delta, mut delta_se) = (None, None);
                if n > 1 && cfg.robots.contains(&(n - 1)) {
                    let prev = at(n - 1);
                    let d: Vec<f64> = cur
                        .iter()
                        .filter_map(|(s, e)| prev.iter().find(|p| p.0 == *s).map(|p| p.1 - e))
                        .collect();
                    if let Some((mu, se)) = paired(&d) {
                        (delta, delta_se) = (Some(mu), se);
                    }
                }
                out.push(Marginal {
                    method: m.clone(),
                    task,
                    robots: n,
                    episodes: cur.len(),
                    mean,
                    delta,
                    delta_se,
                });
            }
        }
    }
    out
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6}"))
}

/// `marginal.csv` text (empty cells where Δ is undefined).
pub fn marginals_csv(m: &[Marginal]) -> String {
    let mut s = String::from("method,task,robots,episodes,mean,delta,delta_se\n");
    for x in m {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.6},{},{}",
            x.method,
            x.task,
            x.robots,
            x.episodes,
            x.mean,
            opt(x.delta),
            opt(x.delta_se)
        );
    }
    s
}

/// The Markdown table appended to the suite's `summary.md`: per method and task, Δ(n) ± SE at
/// every size, and the largest n whose gain is still more than two standard errors above zero.
pub fn marginals_md(cfg: &SuiteConfig, m: &[Marginal]) -> String {
    let mut s = String::from(
        "\n## Marginal utility Δ(n) = E(n−1) − E(n) (paired over scenarios, ± SE)\n\n",
    );
    let _ = write!(s, "| method | task |");
    for &n in cfg.robots.iter().filter(|&&n| n > 1) {
        let _ = write!(s, " Δ({n}) |");
    }
    s.push_str(" last n with Δ > 2 SE |\n|---|---|");
    for _ in cfg.robots.iter().filter(|&&n| n > 1) {
        s.push_str("---:|");
    }
    s.push_str("---:|\n");
    for method in &cfg.methods {
        let label =
            super::methods::Method::parse(method).map_or(method.clone(), |x| x.label().to_string());
        for task in TASKS {
            let _ = write!(s, "| {label} | {task} |");
            let mut last = None;
            for x in m
                .iter()
                .filter(|x| &x.method == method && x.task == task && x.robots > 1)
            {
                match (x.delta, x.delta_se) {
                    (Some(d), Some(se)) => {
                        let _ = write!(s, " {d:.2} ± {se:.2} |");
                        if d > 2.0 * se {
                            last = Some(x.robots);
                        }
                    }
                    (Some(d), None) => {
                        let _ = write!(s, " {d:.2} |");
                    }
                    _ => s.push_str(" – |"),
                }
            }
            let _ = writeln!(s, " {} |", last.map_or("–".into(), |n| n.to_string()));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, robots: usize, scenario: usize, e: f64) -> Row {
        Row {
            index: 0,
            method: method.into(),
            robots,
            mobile: robots,
            fixed_cameras: 0,
            scenario,
            seed: 0,
            tracking_error: e,
            occupancy_error: 2.0 * e,
            flow_error: 0.0,
            reward_tracking: 0.0,
            reward_occupancy: 0.0,
            reward_flow: 0.0,
            digest: String::new(),
        }
    }

    fn cfg() -> SuiteConfig {
        SuiteConfig {
            suite: "scale".into(),
            methods: vec!["ws".into()],
            robots: vec![1, 2, 4],
            scenarios: 3,
            seed_base: 0,
            horizon: 1,
            scenario_digest: String::new(),
            version: String::new(),
            policy: None,
            paper_policy: None,
        }
    }

    #[test]
    fn delta_is_the_paired_mean_difference_with_its_standard_error() {
        // n = 1: 5, 6, 7; n = 2: 4, 4, 6 → differences 1, 2, 1: mean 4/3, sd √(1/3), se 1/3.
        let rows = vec![
            row("ws", 1, 0, 5.0),
            row("ws", 1, 1, 6.0),
            row("ws", 1, 2, 7.0),
            row("ws", 2, 0, 4.0),
            row("ws", 2, 1, 4.0),
            row("ws", 2, 2, 6.0),
            row("ws", 4, 0, 1.0),
        ];
        let m = marginals(&cfg(), &rows);
        let at = |task: &str, n: usize| {
            m.iter()
                .find(|x| x.task == task && x.robots == n)
                .cloned()
                .unwrap()
        };
        assert_eq!(at("tracking", 1).delta, None);
        let t2 = at("tracking", 2);
        assert!((t2.mean - 14.0 / 3.0).abs() < 1e-12);
        assert!((t2.delta.unwrap() - 4.0 / 3.0).abs() < 1e-12);
        assert!((t2.delta_se.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert!((at("occupancy", 2).delta.unwrap() - 8.0 / 3.0).abs() < 1e-12);
        // n − 1 = 3 is not in the suite: no Δ(4).
        assert_eq!(at("tracking", 4).delta, None);
        let md = marginals_md(&cfg(), &m);
        assert!(md.contains("| 1.33 ± 0.33 |"), "{md}");
        assert!(marginals_csv(&m).contains("ws,tracking,1,3,6.000000,,\n"));
    }
}

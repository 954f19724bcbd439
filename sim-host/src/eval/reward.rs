//! The reward suite (the paper's "Reward Analysis"): does a higher episode reward mean a lower
//! error? One fixed scenario (episode seed `seed_base`: the same building, humans and starts)
//! meets varied behaviour — WS under different planner seeds (its own random stream, not the
//! episode's), the learned policy sampled stochastically under different seeds, and the
//! deterministic FC, MCPP and PM, which give one point each — and each task's episode reward is
//! set against that task's episode error.
//!
//! The reward is the trainer's: the active-improvement reward of each task, summed over the
//! episode (`Row::reward_*`), computed on the **team belief** (the robots' own detections, what
//! a robot can compute; the from-scratch recipe trains on the exact-detection belief,
//! `reward_detections = "truth"`, which differs only by the detection noise). Episodes with the
//! same digest are one behaviour and count once (a deterministic method's repeated seeds).
use super::summary::TASKS;
use super::{Row, SuiteConfig};
use serde::Serialize;
use std::fmt::Write as _;

/// One point of a scatter: an episode's reward and error on one task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// Method name.
    pub method: String,
    /// Index of the planner seed (`seed_base + scenario`).
    pub scenario: usize,
    /// Task.
    pub task: &'static str,
    /// Episode reward of the task.
    pub reward: f64,
    /// Episode (mean) error of the task.
    pub error: f64,
}

/// The correlation of one task's reward and error over all distinct episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Correlation {
    /// Task.
    pub task: &'static str,
    /// Distinct episodes.
    pub points: usize,
    /// Pearson's R (NaN below three points or with no spread).
    pub r: f64,
    /// Least-squares line `error = intercept + slope × reward`.
    pub slope: f64,
    /// Its intercept.
    pub intercept: f64,
}

/// The distinct episodes' points (first of each digest, in row order).
pub fn points(rows: &[Row]) -> Vec<Point> {
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for r in rows {
        if !seen.insert(r.digest.as_str()) {
            continue;
        }
        for task in TASKS {
            out.push(Point {
                method: r.method.clone(),
                scenario: r.scenario,
                task,
                reward: r.reward(task),
                error: r.error(task),
            });
        }
    }
    out
}

/// Pearson's R and the regression line per task.
pub fn correlations(points: &[Point]) -> Vec<Correlation> {
    TASKS
        .iter()
        .map(|&task| {
            let p: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.task == task)
                .map(|p| (p.reward, p.error))
                .collect();
            let k = p.len() as f64;
            let (mx, my) = (
                p.iter().map(|v| v.0).sum::<f64>() / k,
                p.iter().map(|v| v.1).sum::<f64>() / k,
            );
            let sxx: f64 = p.iter().map(|v| (v.0 - mx).powi(2)).sum();
            let syy: f64 = p.iter().map(|v| (v.1 - my).powi(2)).sum();
            let sxy: f64 = p.iter().map(|v| (v.0 - mx) * (v.1 - my)).sum();
            let ok = p.len() >= 3 && sxx > 0.0 && syy > 0.0;
            let slope = if sxx > 0.0 { sxy / sxx } else { f64::NAN };
            Correlation {
                task,
                points: p.len(),
                r: if ok {
                    sxy / (sxx * syy).sqrt()
                } else {
                    f64::NAN
                },
                slope,
                intercept: my - slope * mx,
            }
        })
        .collect()
}

/// `reward.csv`: every distinct episode's reward and error per task.
pub fn points_csv(p: &[Point]) -> String {
    let mut s = String::from("method,scenario,task,reward,error\n");
    for x in p {
        let _ = writeln!(
            s,
            "{},{},{},{:.6},{:.6}",
            x.method, x.scenario, x.task, x.reward, x.error
        );
    }
    s
}

/// The table appended to `summary.md`.
pub fn correlations_md(cfg: &SuiteConfig, c: &[Correlation]) -> String {
    let mut s = format!(
        "\n## Reward vs error (one episode seed {}, {} planner seeds; the paper: R = −0.653 / \
         −0.80 / −0.89)\n\n| task | distinct episodes | Pearson R | error ≈ a + b · reward |\n\
         |---|---:|---:|---|\n",
        cfg.seed_base, cfg.scenarios
    );
    for x in c {
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} {:+.5} · reward |",
            x.task, x.points, x.r, x.intercept, x.slope
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, s: usize, digest: &str, rt: f64, et: f64) -> Row {
        Row {
            index: 0,
            method: method.into(),
            robots: 5,
            mobile: 5,
            fixed_cameras: 0,
            scenario: s,
            seed: 0,
            tracking_error: et,
            occupancy_error: 1.0,
            flow_error: 2.0 * et,
            reward_tracking: rt,
            reward_occupancy: 0.0,
            reward_flow: rt,
            digest: digest.into(),
        }
    }

    #[test]
    fn a_perfect_line_gives_r_minus_one_and_repeats_count_once() {
        let rows = vec![
            row("ws", 0, "a", 1.0, 9.0),
            row("ws", 1, "b", 2.0, 7.0),
            row("ws", 2, "c", 3.0, 5.0),
            row("fc", 0, "d", 4.0, 3.0),
            row("fc", 1, "d", 4.0, 3.0),
        ];
        let p = points(&rows);
        assert_eq!(p.len(), 4 * 3, "the repeated digest counts once");
        let c = correlations(&p);
        let t = &c[0];
        assert_eq!((t.task, t.points), ("tracking", 4));
        assert!((t.r + 1.0).abs() < 1e-12, "{t:?}");
        assert!((t.slope + 2.0).abs() < 1e-12 && (t.intercept - 11.0).abs() < 1e-12);
        assert!(c[1].r.is_nan(), "no spread in occupancy: R undefined");
        assert!((c[2].r + 1.0).abs() < 1e-12);
    }
}

//! `log.csv`: one row per update, CleanRL's namespaced metric keys (`charts/…`, `losses/…`,
//! `val/…`, `perf/…`) as columns.
use crate::checkpoint;
use std::path::Path;

/// Columns of `log.csv`, namespaced as CleanRL's metric keys.
pub const LOG_COLUMNS: &[&str] = &[
    "update",
    "global_step",
    "wall_s",
    "charts/phase",
    "charts/episode_reward",
    "charts/episodes",
    "charts/reward_tracking",
    "charts/reward_occupancy",
    "charts/reward_flow",
    "charts/team_size",
    "charts/shielded_frac",
    "val/tracking_error",
    "val/occupancy_error",
    "val/flow_error",
    "val/episode_reward",
    "losses/policy_loss",
    "losses/value_loss",
    "losses/bc_loss",
    "losses/entropy_speed",
    "losses/entropy_turn",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/grad_norm_actor",
    "losses/grad_norm_critic",
    "perf/rollout_samples_per_s",
    "perf/update_samples_per_s",
    "perf/samples_per_s",
    "perf/rollout_s",
    "perf/values_s",
    "perf/update_s",
];

/// Columns that depend on the machine's speed (left out of reproducibility checks).
pub fn is_timing_column(name: &str) -> bool {
    name == "wall_s" || name.starts_with("perf/")
}

/// One update's metrics.
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    /// name → value (NaN = not measured this update).
    pub values: Vec<(String, f64)>,
}

impl Metrics {
    /// Sets a metric (added on first use).
    pub fn set(&mut self, k: &str, v: f64) {
        if let Some(e) = self.values.iter_mut().find(|(n, _)| n == k) {
            e.1 = v;
        } else {
            self.values.push((k.to_string(), v));
        }
    }
    /// A metric by name (NaN when absent).
    pub fn get(&self, k: &str) -> f64 {
        self.values
            .iter()
            .find(|(n, _)| n == k)
            .map_or(f64::NAN, |e| e.1)
    }
}

/// Writes one CSV row (header order).
pub fn csv_row(m: &Metrics) -> String {
    LOG_COLUMNS
        .iter()
        .map(|k| {
            let v = m.get(k);
            if v.is_nan() {
                String::new()
            } else if *k == "update" || *k == "global_step" || *k == "charts/episodes" {
                format!("{}", v as u64)
            } else {
                format!("{v:.6}")
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Keeps the header and the rows with `update ≤ upto` (a resumed run rewrites what came after
/// its checkpoint, so the curve continues exactly). A log written before a column was added is
/// rewritten under the current header, its values moved by column name (new columns empty).
pub fn truncate_log(path: &Path, upto: u64) -> std::io::Result<()> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let mut lines = text.lines();
    let old: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let map: Vec<Option<usize>> = LOG_COLUMNS
        .iter()
        .map(|c| old.iter().position(|o| o == c))
        .collect();
    let mut out = format!("{}\n", LOG_COLUMNS.join(","));
    for line in lines {
        let keep = line
            .split(',')
            .next()
            .and_then(|u| u.parse::<u64>().ok())
            .is_some_and(|u| u <= upto);
        if keep {
            let f: Vec<&str> = line.split(',').collect();
            let row: Vec<&str> = map
                .iter()
                .map(|m| m.and_then(|i| f.get(i).copied()).unwrap_or(""))
                .collect();
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    checkpoint::write_atomic(path, out.as_bytes())
}

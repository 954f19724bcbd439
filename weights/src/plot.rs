//! `plot-training`: learning curves from a run's `log.csv` (PNG): episode reward, the three
//! validation errors, the losses and the throughput, each against environment steps.
use crate::error::{Result, TrainError};
use cisense_sim_host::render::{de, save, Picture};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A parsed log: column names and rows (NaN where a cell is empty).
pub struct Log {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<f64>>,
}

impl Log {
    /// Reads `log.csv`.
    pub fn read(path: &Path) -> Result<Log> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .ok_or_else(|| TrainError::Plot(format!("{}: empty log", path.display())))?
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        Ok(Log { columns, rows })
    }

    /// (global_step, value) pairs of a column, NaNs skipped.
    pub fn series(&self, name: &str) -> Vec<(f64, f64)> {
        let (Some(x), Some(y)) = (
            self.columns.iter().position(|c| c == "global_step"),
            self.columns.iter().position(|c| c == name),
        ) else {
            return vec![];
        };
        self.rows
            .iter()
            .filter_map(|r| Some((*r.get(x)?, *r.get(y)?)))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect()
    }
}

struct Curves<'a> {
    log: &'a Log,
    title: String,
}

const PANELS: &[(&str, &[&str])] = &[
    (
        "episode reward (train; the config's reward)",
        &["charts/episode_reward"],
    ),
    ("validation tracking error (m)", &["val/tracking_error"]),
    (
        "validation occupancy / flow error",
        &["val/occupancy_error", "val/flow_error"],
    ),
    (
        "losses",
        &["losses/policy_loss", "losses/value_loss", "losses/bc_loss"],
    ),
    ("entropy", &["losses/entropy_speed", "losses/entropy_turn"]),
    (
        "samples/s",
        &[
            "perf/rollout_samples_per_s",
            "perf/update_samples_per_s",
            "perf/samples_per_s",
        ],
    ),
];

impl Picture for Curves<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 760)
    }
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let (top, rest) = area.split_vertically(36);
        top.titled(&self.title, ("sans-serif", 20)).map_err(de)?;
        let panels = rest.split_evenly((2, 3));
        let colours = [BLUE, RED, GREEN];
        for (p, (title, cols)) in panels.iter().zip(PANELS) {
            let series: Vec<Vec<(f64, f64)>> = cols.iter().map(|c| self.log.series(c)).collect();
            let pts = series.iter().flatten();
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for (x, y) in pts {
                x0 = x0.min(*x);
                x1 = x1.max(*x);
                y0 = y0.min(*y);
                y1 = y1.max(*y);
            }
            if x0 > x1 {
                (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
            }
            if x1 - x0 < 1e-9 {
                x1 = x0 + 1.0;
            }
            let pad = ((y1 - y0) * 0.08).max(1e-6);
            let mut chart = ChartBuilder::on(p)
                .caption(*title, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                .map_err(de)?;
            chart
                .configure_mesh()
                .x_desc("env steps")
                .x_label_formatter(&|v| format!("{:.0}k", v / 1000.0))
                .label_style(("sans-serif", 11))
                .draw()
                .map_err(de)?;
            for ((s, c), name) in series.iter().zip(colours).zip(cols.iter()) {
                if s.is_empty() {
                    continue;
                }
                chart
                    .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(2)))
                    .map_err(de)?
                    .label(name.rsplit('/').next().unwrap_or(name))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c));
                if s.len() < 40 {
                    chart
                        .draw_series(s.iter().map(|&(x, y)| Circle::new((x, y), 2, c.filled())))
                        .map_err(de)?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .draw()
                .map_err(de)?;
        }
        Ok(())
    }
}

/// Draws `dir/log.csv` to `out` (PNG, or SVG by extension).
pub fn plot_training(dir: &Path, out: &Path) -> Result<()> {
    let log = Log::read(&dir.join("log.csv"))?;
    let title = format!(
        "{} — {} updates",
        dir.file_name().and_then(|s| s.to_str()).unwrap_or("run"),
        log.rows.len()
    );
    save(out, &Curves { log: &log, title }).map_err(TrainError::Plot)
}

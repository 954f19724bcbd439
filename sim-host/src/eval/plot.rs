//! The main-results figure (the paper's Fig. "Cooperative informative sensing performance"):
//! three panels — tracking, occupancy, flow — with team size on x and one bar per method,
//! error bars at ± one standard deviation.
use super::summary::{Stat, TASKS};
use super::SuiteConfig;
use crate::render::{de, zone_colour, Picture};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The figure.
pub struct MainResults<'a> {
    /// The suite.
    pub config: &'a SuiteConfig,
    /// Its statistics.
    pub stats: &'a [Stat],
}

const PANEL_W: u32 = 420;
const H: u32 = 360;

impl Picture for MainResults<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * 3, H)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let panels = area.split_evenly((1, 3));
        let cfg = self.config;
        let nm = cfg.methods.len().max(1);
        let nr = cfg.robots.len().max(1);
        let titles = ["Human tracking (m)", "Zone occupancy", "Human flow"];
        for (p, (task, title)) in panels.iter().zip(TASKS.iter().zip(titles)) {
            let sel: Vec<&Stat> = self.stats.iter().filter(|s| s.task == *task).collect();
            let ymax = sel
                .iter()
                .map(|s| s.mean + s.std)
                .fold(0.0f64, f64::max)
                .max(1e-3)
                * 1.15;
            let mut chart = ChartBuilder::on(p)
                .caption(title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(44)
                .build_cartesian_2d(0f64..nr as f64, 0f64..ymax)
                .map_err(de)?;
            let robots = cfg.robots.clone();
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(nr)
                .x_label_formatter(&|x| {
                    let i = x.floor() as usize;
                    if (x - i as f64 - 0.5).abs() < 0.26 && i < robots.len() {
                        format!("n = {}", robots[i])
                    } else {
                        String::new()
                    }
                })
                .x_desc(format!(
                    "team size: {}",
                    cfg.robots
                        .iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join("  |  ")
                ))
                .axis_desc_style(("sans-serif", 13))
                .y_label_style(("sans-serif", 12))
                .x_label_style(("sans-serif", 13))
                .draw()
                .map_err(de)?;
            let group = 0.8;
            let w = group / nm as f64;
            for (mi, m) in cfg.methods.iter().enumerate() {
                let colour = zone_colour(mi);
                for (ri, &n) in cfg.robots.iter().enumerate() {
                    let Some(s) = sel.iter().find(|s| &s.method == m && s.robots == n) else {
                        continue;
                    };
                    let x0 = ri as f64 + 0.1 + mi as f64 * w;
                    let x1 = x0 + w * 0.9;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x0, 0.0), (x1, s.mean)],
                            colour.filled(),
                        )))
                        .map_err(de)?;
                    let xc = 0.5 * (x0 + x1);
                    let lo = (s.mean - s.std).max(0.0);
                    let hi = s.mean + s.std;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(xc, lo), (xc, hi)],
                            BLACK.stroke_width(1),
                        )))
                        .map_err(de)?;
                    for y in [lo, hi] {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                vec![(xc - w * 0.2, y), (xc + w * 0.2, y)],
                                BLACK.stroke_width(1),
                            )))
                            .map_err(de)?;
                    }
                }
                let label =
                    super::methods::Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
                chart
                    .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                    .map_err(de)?
                    .label(label)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.3))
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(de)?;
        }
        Ok(())
    }
}

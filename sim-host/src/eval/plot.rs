//! The suites' figures. [`MainResults`] (the paper's Fig. "Cooperative informative sensing
//! performance"): three panels — tracking, occupancy, flow — with team size on x and one bar
//! per method, error bars at ± one standard deviation. [`Scalability`] (the paper's
//! scalability figure): E(n) on top and the marginal utility Δ(n) below, per task.
//! [`RewardScatter`] (the paper's reward analysis): reward against error per task, with R.
use super::reward::{Correlation, Point};
use super::scale::Marginal;
use super::summary::{Stat, TASKS};
use super::SuiteConfig;
use crate::render::{de, zone_colour, Picture};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The main-results figure: [`Bars`] with the team sizes as groups.
pub struct MainResults<'a> {
    /// The suite.
    pub config: &'a SuiteConfig,
    /// Its statistics.
    pub stats: &'a [Stat],
}

const PANEL_W: u32 = 420;
const H: u32 = 360;

impl MainResults<'_> {
    fn bars(&self) -> Bars {
        let cfg = self.config;
        let mut cells = Vec::new();
        for s in self.stats {
            let (Some(m), Some(g), Some(t)) = (
                cfg.methods.iter().position(|m| *m == s.method),
                cfg.robots.iter().position(|&n| n == s.robots),
                TASKS.iter().position(|t| *t == s.task),
            ) else {
                continue;
            };
            cells.push(Cell {
                method: m,
                group: g,
                task: t,
                mean: s.mean,
                std: s.std,
            });
        }
        Bars {
            methods: cfg.methods.clone(),
            groups: cfg.robots.iter().map(|n| format!("n = {n}")).collect(),
            highlight: vec![false; cfg.robots.len()],
            x_desc: format!(
                "team size: {}",
                cfg.robots
                    .iter()
                    .map(|n| n.to_string())
                    .collect::<Vec<_>>()
                    .join("  |  ")
            ),
            cells,
            lines: vec![],
        }
    }
}

impl Picture for MainResults<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * 3, H)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        self.bars().draw(area)
    }
}

/// The legend of every suite figure: upper right, on a light box.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(de)
}

/// One bar: method × group × task, mean and standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// Index into [`Bars::methods`].
    pub method: usize,
    /// Index into [`Bars::groups`].
    pub group: usize,
    /// Index into [`TASKS`].
    pub task: usize,
    /// Bar height.
    pub mean: f64,
    /// Error bar half-length.
    pub std: f64,
}

impl Cell {
    /// The bar of summary line `x` as series `method` of group `group` (`None` for a task
    /// outside [`TASKS`]).
    pub fn of(method: usize, group: usize, x: &Stat) -> Option<Cell> {
        TASKS.iter().position(|t| *t == x.task).map(|task| Cell {
            method,
            group,
            task,
            mean: x.mean,
            std: x.std,
        })
    }
}

/// Three panels (tracking, occupancy, flow) of grouped bars, one bar per method in each
/// group, error bars at ± one standard deviation; highlighted groups get red labels (the
/// paper's OOD figure marks its OOD variants so).
pub struct Bars {
    /// Method names (legend, colours in this order).
    pub methods: Vec<String>,
    /// Group labels on x.
    pub groups: Vec<String>,
    /// Which groups' labels are red.
    pub highlight: Vec<bool>,
    /// The x axis' description.
    pub x_desc: String,
    /// The bars.
    pub cells: Vec<Cell>,
    /// Horizontal reference lines (the hybrid figure's standalone FC and MARL).
    pub lines: Vec<RefLine>,
}

/// A dashed horizontal line across one panel, in a method's colour.
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    /// Index into [`Bars::methods`] (its colour).
    pub method: usize,
    /// Index into [`TASKS`].
    pub task: usize,
    /// Height.
    pub value: f64,
    /// Legend text.
    pub label: String,
}

impl Picture for Bars {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * 3, H)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let panels = area.split_evenly((1, 3));
        let nm = self.methods.len().max(1);
        let ng = self.groups.len().max(1);
        let titles = ["Human tracking (m)", "Zone occupancy", "Human flow"];
        for (ti, (p, title)) in panels.iter().zip(titles).enumerate() {
            let sel: Vec<&Cell> = self.cells.iter().filter(|c| c.task == ti).collect();
            let lines: Vec<&RefLine> = self.lines.iter().filter(|l| l.task == ti).collect();
            let ymax = sel
                .iter()
                .map(|s| s.mean + s.std)
                .chain(lines.iter().map(|l| l.value))
                .fold(0.0f64, f64::max)
                .max(1e-3)
                // Headroom for the legend, longer with reference lines.
                * if lines.is_empty() { 1.15 } else { 1.7 };
            let mut chart = ChartBuilder::on(p)
                .caption(title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(44)
                .build_cartesian_2d(0f64..ng as f64, 0f64..ymax)
                .map_err(de)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .x_desc(self.x_desc.as_str())
                .axis_desc_style(("sans-serif", 13))
                .y_label_style(("sans-serif", 12))
                .draw()
                .map_err(de)?;
            for (gi, g) in self.groups.iter().enumerate() {
                let colour = if self.highlight.get(gi).copied().unwrap_or(false) {
                    RED
                } else {
                    BLACK
                };
                // Backend pixels are the whole picture's; the panel draws relative to its corner.
                let (px, py) = chart.backend_coord(&(gi as f64 + 0.5, 0.0));
                let (bx, by) = p.get_base_pixel();
                let w = 7 * g.chars().count() as i32 / 2;
                p.draw(&Text::new(
                    g.clone(),
                    (px - bx - w, py - by + 4),
                    ("sans-serif", 13).into_font().color(&colour),
                ))
                .map_err(de)?;
            }
            let group = 0.8;
            let w = group / nm as f64;
            for (mi, m) in self.methods.iter().enumerate() {
                let colour = zone_colour(mi);
                for s in sel.iter().filter(|c| c.method == mi) {
                    let x0 = s.group as f64 + 0.1 + mi as f64 * w;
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
            for l in lines {
                let colour = zone_colour(l.method);
                let dashes = (0..2 * ng).map(|i| {
                    let x0 = i as f64 * 0.5;
                    PathElement::new(
                        vec![(x0, l.value), (x0 + 0.3, l.value)],
                        colour.stroke_width(2),
                    )
                });
                chart
                    .draw_series(dashes)
                    .map_err(de)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 12, y)], colour.stroke_width(2))
                    });
            }
            legend(&mut chart)?;
        }
        Ok(())
    }
}

/// The hybrid suite's visibility maps, one panel per mix: cells some mobile robot saw in
/// red (darker: seen in more steps, relative to the panel's most-seen cell), fixed-camera
/// fields of view in blue (the paper's visibility figure).
pub struct Visibility<'a> {
    /// The building.
    pub map: &'a crate::map::Map,
    /// The mixes' maps.
    pub maps: &'a [super::hybrid::VisibilityMap],
}

impl Picture for Visibility<'_> {
    fn size(&self) -> (u32, u32) {
        let w = (self.map.width * crate::render::PX_PER_M).ceil() as u32;
        let h = (self.map.height * crate::render::PX_PER_M).ceil() as u32 + 30;
        (w * self.maps.len().max(1) as u32, h)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let panels = area.split_evenly((1, self.maps.len().max(1)));
        let g = &self.map.grid;
        let v = crate::render::map::View {
            scale: crate::render::PX_PER_M,
            height: self.map.height,
        };
        let cpx = (g.cell * v.scale).ceil() as i32;
        for (p, m) in panels.iter().zip(self.maps) {
            let (title, body) = p.split_vertically(30);
            title
                .draw(&Text::new(
                    format!(
                        "{} ({}, {} episodes): red = seen by robots, blue = fixed cameras",
                        m.label, m.method, m.episodes
                    ),
                    (6, 8),
                    ("sans-serif", 14).into_font(),
                ))
                .map_err(de)?;
            body.fill(&RGBColor(60, 60, 60)).map_err(de)?;
            let top = m.robot_seen.iter().copied().max().unwrap_or(0).max(1) as f64;
            for i in 0..g.nx * g.ny {
                if !g.free_at(i) {
                    continue;
                }
                let (cx, cy) = g.centre(i);
                let (x0, y1) = v.px(cx - 0.5 * g.cell, cy - 0.5 * g.cell);
                let f = (f64::from(m.robot_seen.get(i).copied().unwrap_or(0)) / top).sqrt();
                let mut c = (
                    235.0 - 20.0 * f,
                    235.0 * (1.0 - f) + 40.0 * f,
                    235.0 * (1.0 - f) + 40.0 * f,
                );
                if m.fixed_seen.get(i).copied().unwrap_or(false) {
                    c = (0.5 * c.0 + 20.0, 0.5 * c.1 + 60.0, 0.5 * c.2 + 120.0);
                }
                let colour = RGBColor(c.0 as u8, c.1 as u8, c.2 as u8);
                body.draw(&Rectangle::new(
                    [(x0, y1 - cpx), (x0 + cpx, y1)],
                    colour.filled(),
                ))
                .map_err(de)?;
            }
        }
        Ok(())
    }
}

/// The scalability figure: for each task, E(n) (top) and Δ(n) ± one paired standard error
/// (bottom), one line per method, team size on x.
pub struct Scalability<'a> {
    /// The suite.
    pub config: &'a SuiteConfig,
    /// Its E(n) and Δ(n).
    pub marginals: &'a [Marginal],
}

impl Picture for Scalability<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * 3, H * 2)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let panels = area.split_evenly((2, 3));
        let cfg = self.config;
        let nmax = cfg.robots.iter().copied().max().unwrap_or(1) as f64;
        let titles = ["Human tracking (m)", "Zone occupancy", "Human flow"];
        for (row, what) in ["E(n)", "Δ(n) = E(n−1) − E(n)"].iter().enumerate() {
            for (col, (task, title)) in TASKS.iter().zip(titles).enumerate() {
                let Some(p) = panels.get(row * 3 + col) else {
                    continue;
                };
                let sel: Vec<&Marginal> =
                    self.marginals.iter().filter(|m| m.task == *task).collect();
                let val = |m: &Marginal| if row == 0 { Some(m.mean) } else { m.delta };
                let se = |m: &Marginal| {
                    if row == 0 {
                        0.0
                    } else {
                        m.delta_se.unwrap_or(0.0)
                    }
                };
                let hi = sel
                    .iter()
                    .filter_map(|m| val(m).map(|v| v + se(m)))
                    .fold(0.0f64, f64::max)
                    .max(1e-3)
                    * 1.1;
                let lo = sel
                    .iter()
                    .filter_map(|m| val(m).map(|v| v - se(m)))
                    .fold(0.0f64, f64::min)
                    * 1.1;
                let mut chart = ChartBuilder::on(p)
                    .caption(format!("{title}: {what}"), ("sans-serif", 16))
                    .margin(8)
                    .x_label_area_size(36)
                    .y_label_area_size(44)
                    .build_cartesian_2d(0.5f64..nmax + 0.5, lo..hi)
                    .map_err(de)?;
                chart
                    .configure_mesh()
                    .x_labels(cfg.robots.len().max(1))
                    .x_label_formatter(&|x| format!("{x:.0}"))
                    .x_desc("team size n")
                    .axis_desc_style(("sans-serif", 13))
                    .label_style(("sans-serif", 12))
                    .draw()
                    .map_err(de)?;
                if row == 1 {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(0.5, 0.0), (nmax + 0.5, 0.0)],
                            BLACK.mix(0.4).stroke_width(1),
                        )))
                        .map_err(de)?;
                }
                for (mi, method) in cfg.methods.iter().enumerate() {
                    let colour = zone_colour(mi);
                    let pts: Vec<(f64, f64, f64)> = sel
                        .iter()
                        .filter(|m| &m.method == method)
                        .filter_map(|m| val(m).map(|v| (m.robots as f64, v, se(m))))
                        .collect();
                    let label = super::methods::Method::parse(method)
                        .map_or(method.clone(), |x| x.label().to_string());
                    chart
                        .draw_series(LineSeries::new(
                            pts.iter().map(|p| (p.0, p.1)),
                            colour.stroke_width(2),
                        ))
                        .map_err(de)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                        });
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
                        )
                        .map_err(de)?;
                    for &(x, y, e) in pts.iter().filter(|p| p.2 > 0.0) {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                vec![(x, y - e), (x, y + e)],
                                colour.stroke_width(1),
                            )))
                            .map_err(de)?;
                    }
                }
                if row == 0 && col == 0 {
                    legend(&mut chart)?;
                }
            }
        }
        Ok(())
    }
}

/// The reward-analysis figure: per task, every distinct episode's reward (x) against its error
/// (y), coloured by method, with the least-squares line and Pearson's R in the title.
pub struct RewardScatter<'a> {
    /// The suite.
    pub config: &'a SuiteConfig,
    /// The points.
    pub points: &'a [Point],
    /// R and the line per task.
    pub correlations: &'a [Correlation],
}

impl Picture for RewardScatter<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * 3, H)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        area.fill(&WHITE).map_err(de)?;
        let panels = area.split_evenly((1, 3));
        let titles = ["Human tracking", "Zone occupancy", "Human flow"];
        for ((p, task), title) in panels.iter().zip(TASKS).zip(titles) {
            let pts: Vec<&Point> = self.points.iter().filter(|x| x.task == task).collect();
            let span = |f: &dyn Fn(&Point) -> f64| {
                let lo = pts.iter().map(|x| f(x)).fold(f64::INFINITY, f64::min);
                let hi = pts.iter().map(|x| f(x)).fold(f64::NEG_INFINITY, f64::max);
                if lo.is_finite() && hi > lo {
                    let m = 0.05 * (hi - lo);
                    (lo - m, hi + m)
                } else if lo.is_finite() {
                    (lo - 1.0, lo + 1.0)
                } else {
                    (0.0, 1.0)
                }
            };
            let (x0, x1) = span(&|x| x.reward);
            let (y0, y1) = span(&|x| x.error);
            let c = self.correlations.iter().find(|c| c.task == task);
            let caption = match c {
                Some(c) => format!("{title}: R = {:.3}", c.r),
                None => title.to_string(),
            };
            let mut chart = ChartBuilder::on(p)
                .caption(caption, ("sans-serif", 17))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(de)?;
            chart
                .configure_mesh()
                .x_labels(5)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .x_desc("episode reward (active improvement, team belief)")
                .y_desc("episode error")
                .axis_desc_style(("sans-serif", 12))
                .label_style(("sans-serif", 11))
                .draw()
                .map_err(de)?;
            for (mi, m) in self.config.methods.iter().enumerate() {
                let colour = zone_colour(mi);
                let label =
                    super::methods::Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
                chart
                    .draw_series(
                        pts.iter()
                            .filter(|x| &x.method == m)
                            .map(|x| Circle::new((x.reward, x.error), 3, colour.filled())),
                    )
                    .map_err(de)?
                    .label(label)
                    .legend(move |(x, y)| Circle::new((x + 6, y), 4, colour.filled()));
            }
            if let Some(c) = c.filter(|c| c.slope.is_finite()) {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![
                            (x0, c.intercept + c.slope * x0),
                            (x1, c.intercept + c.slope * x1),
                        ],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(de)?;
            }
            legend(&mut chart)?;
        }
        Ok(())
    }
}

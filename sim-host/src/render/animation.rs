//! The animated episode (`cisense run … --out episode.gif`): what a person looks at first. Per
//! frame: the floor plan, the fixed cameras' and robots' fields of view (cut at walls), the
//! humans (filled green = seen by some sensor now, hollow = unseen), the team belief's estimate
//! of each human as a grey ghost joined to the human by a thin line (its error), the robots
//! with their headings, and below the map the three errors over time up to the frame.
//!
//! The static floor is drawn once and copied into every frame; frames are quantised to GIF's
//! 256 colours per frame (NeuQuant, `gif`'s encoder) — the one lossy step.
use super::episode::{draw_camera, draw_robot};
use super::map::{draw_floor, draw_zone_labels, View};
use super::{de, register_fonts};
use crate::episode::record::{Recorder, Snapshot};
use crate::map::Map;
use crate::sensors::camera::{Camera, Pose};
use plotters::prelude::*;
use std::path::Path;

/// Pixels per metre of the animation.
pub const PX_PER_M: f64 = 8.0;
/// Height of the errors strip, pixels.
const STRIP_H: u32 = 130;

/// An episode to animate.
pub struct Animation<'a> {
    /// The building.
    pub map: &'a Map,
    /// The camera model.
    pub camera: Camera,
    /// The recorded episode ([`Recorder::animated`]).
    pub record: &'a Recorder,
    /// Fixed cameras.
    pub fixed_cameras: &'a [Pose],
    /// Title (planner, team, seed).
    pub title: String,
    /// Record every `every`-th step as a frame.
    pub every: usize,
    /// Frame delay, hundredths of a second.
    pub delay_cs: u16,
}

impl Animation<'_> {
    fn size(&self) -> (u32, u32) {
        let w = (self.map.width * PX_PER_M).ceil() as u32;
        let h = (self.map.height * PX_PER_M).ceil() as u32;
        (w, h + STRIP_H)
    }

    /// Writes the GIF to `path` (through a temporary name, renamed when complete).
    pub fn save(&self, path: &Path) -> Result<(), String> {
        register_fonts();
        let (w, h) = self.size();
        let map_h = h - STRIP_H;
        let v = View {
            scale: PX_PER_M,
            height: self.map.height,
        };
        // The floor, once.
        let mut floor = vec![0u8; (w * map_h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut floor, (w, map_h)).into_drawing_area();
            draw_floor(&area, self.map, v)?;
            draw_zone_labels(&area, self.map, v, None)?;
            area.present().map_err(de)?;
        }
        let frames: Vec<&Snapshot> = self
            .record
            .frames
            .iter()
            .step_by(self.every.max(1))
            .collect();
        if frames.is_empty() {
            return Err("the episode recorded no frame".into());
        }
        let top = self
            .record
            .frames
            .iter()
            .fold((1e-9f64, 1e-9f64, 1e-9f64), |a, s| {
                (
                    a.0.max(s.errors.0),
                    a.1.max(s.errors.1),
                    a.2.max(s.errors.2),
                )
            });
        let tmp = path.with_extension(format!("tmp-{}.gif", std::process::id()));
        let file = std::fs::File::create(&tmp)
            .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[])
            .map_err(|e| format!("gif: {e}"))?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| format!("gif: {e}"))?;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        for snap in frames {
            buf[..floor.len()].copy_from_slice(&floor);
            buf[floor.len()..].fill(255);
            {
                let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                let (map_area, strip) = area.split_vertically(map_h);
                self.draw_step(&map_area, v, snap)?;
                self.draw_errors(&strip, snap.step, top)?;
                area.present().map_err(de)?;
            }
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &buf, 20);
            frame.delay = self.delay_cs;
            enc.write_frame(&frame).map_err(|e| format!("gif: {e}"))?;
        }
        drop(enc);
        std::fs::rename(&tmp, path).map_err(|e| format!("cannot rename to {}: {e}", path.display()))
    }

    fn draw_step<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
        v: View,
        s: &Snapshot,
    ) -> Result<(), String> {
        let grid = &self.map.grid;
        let px = |pts: &[(f64, f64)]| pts.iter().map(|p| v.px(p.0, p.1)).collect::<Vec<_>>();
        for p in self.fixed_cameras {
            let poly = self.camera.fov_polygon(grid, p, 25);
            area.draw(&Polygon::new(px(&poly), RGBColor(30, 70, 200).mix(0.3)))
                .map_err(de)?;
        }
        for (i, p) in s.robots.iter().enumerate() {
            let poly = self.camera.fov_polygon(grid, p, 25);
            area.draw(&Polygon::new(
                px(&poly),
                super::episode::robot_colour(i).mix(0.25),
            ))
            .map_err(de)?;
        }
        // Belief ghosts, joined to their human.
        for (h, e) in s.humans.iter().zip(&s.estimates) {
            let (a, b) = (v.px(h.0, h.1), v.px(e.0, e.1));
            area.draw(&PathElement::new(vec![a, b], RGBColor(90, 90, 90).mix(0.6)))
                .map_err(de)?;
            area.draw(&Circle::new(
                b,
                4,
                RGBColor(120, 120, 120).mix(0.7).filled(),
            ))
            .map_err(de)?;
        }
        for &(x, y, seen) in &s.humans {
            let c = v.px(x, y);
            if seen {
                area.draw(&Circle::new(c, 4, RGBColor(0, 160, 0).filled()))
                    .map_err(de)?;
            } else {
                area.draw(&Circle::new(c, 4, RGBColor(30, 30, 30).stroke_width(2)))
                    .map_err(de)?;
            }
        }
        for (i, p) in s.robots.iter().enumerate() {
            draw_robot(area, v, i, p, 5)?;
        }
        for p in self.fixed_cameras {
            draw_camera(area, v, p, 4, RGBColor(20, 40, 140))?;
        }
        let style = ("sans-serif", 14).into_font().color(&WHITE);
        area.draw(&Text::new(
            format!("{} · t = {}", self.title, s.step),
            (6, 4),
            style,
        ))
        .map_err(de)?;
        Ok(())
    }

    /// The three errors from step 0 to `step`, each on its own scale (its episode maximum).
    fn draw_errors<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
        step: u32,
        top: (f64, f64, f64),
    ) -> Result<(), String> {
        let panels = area.split_evenly((1, 3));
        let last = self.record.frames.last().map_or(1, |s| s.step.max(1));
        type Series<'a> = (&'a str, f64, fn(&Snapshot) -> f64);
        let series: [Series; 3] = [
            ("tracking (m)", top.0, |s| s.errors.0),
            ("occupancy", top.1, |s| s.errors.1),
            ("flow", top.2, |s| s.errors.2),
        ];
        for (p, (name, ymax, get)) in panels.iter().zip(series) {
            let mut chart = ChartBuilder::on(p)
                .caption(name, ("sans-serif", 13))
                .margin(6)
                .x_label_area_size(18)
                .y_label_area_size(34)
                .build_cartesian_2d(0u32..last, 0f64..ymax * 1.05)
                .map_err(de)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(3)
                .y_labels(3)
                .label_style(("sans-serif", 10))
                .draw()
                .map_err(de)?;
            let pts = self
                .record
                .frames
                .iter()
                .take_while(|s| s.step <= step)
                .map(|s| (s.step, get(s)));
            chart
                .draw_series(LineSeries::new(pts, RGBColor(200, 30, 30).stroke_width(1)))
                .map_err(de)?;
        }
        Ok(())
    }
}

//! The episode picture (paper Fig. 2b/2c): the floor plan, human trajectories, robot
//! trajectories, the FoV polygons of robots and fixed cameras at the last step (cut at walls),
//! humans at the last step (filled = seen by some sensor, hollow = unseen) and robots with
//! their heading.
//!
//! Hooks for planners: [`EpisodePicture::extra_paths`] (e.g. planned routes, drawn dashed-dark)
//! and [`EpisodePicture::extra_fovs`] (any extra polygons, e.g. candidate camera views).
use super::map::{draw_floor, draw_zone_labels, View};
use super::{de, Picture, PX_PER_M};
use crate::episode::record::Recorder;
use crate::map::Map;
use crate::math;
use crate::sensors::camera::{Camera, Pose};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colour of robot `i`.
pub fn robot_colour(i: usize) -> RGBColor {
    const P: [(u8, u8, u8); 5] = [
        (200, 30, 30),
        (30, 90, 200),
        (20, 140, 60),
        (150, 40, 170),
        (210, 120, 0),
    ];
    let (r, g, b) = P[i % P.len()];
    RGBColor(r, g, b)
}

/// Robot `i` at `p`: a disc of `radius` pixels in its colour and a 1.2 m heading stroke.
pub fn draw_robot<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    v: View,
    i: usize,
    p: &Pose,
    radius: i32,
) -> Result<(), String> {
    let c = v.px(p.x, p.y);
    let tip = v.px(
        p.x + 1.2 * math::cos(p.theta),
        p.y + 1.2 * math::sin(p.theta),
    );
    area.draw(&Circle::new(c, radius, robot_colour(i).filled()))
        .map_err(de)?;
    area.draw(&PathElement::new(vec![c, tip], BLACK.stroke_width(2)))
        .map_err(de)
}

/// A fixed camera at `p`: a filled square of half-side `half` pixels; returns its pixel.
pub fn draw_camera<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    v: View,
    p: &Pose,
    half: i32,
    colour: RGBColor,
) -> Result<(i32, i32), String> {
    let (x, y) = v.px(p.x, p.y);
    area.draw(&Rectangle::new(
        [(x - half, y - half), (x + half, y + half)],
        colour.filled(),
    ))
    .map_err(de)?;
    Ok((x, y))
}

/// An episode picture.
pub struct EpisodePicture<'a> {
    /// The building.
    pub map: &'a Map,
    /// The camera model (for the FoV polygons).
    pub camera: Camera,
    /// The recorded episode.
    pub record: &'a Recorder,
    /// Fixed cameras.
    pub fixed_cameras: &'a [Pose],
    /// Extra polylines (planned routes …), metres.
    pub extra_paths: Vec<Vec<(f64, f64)>>,
    /// Extra polygons (extra camera views …), metres.
    pub extra_fovs: Vec<Vec<(f64, f64)>>,
    /// Caption drawn at the top left.
    pub title: String,
}

impl EpisodePicture<'_> {
    fn view(&self) -> View {
        View {
            scale: PX_PER_M,
            height: self.map.height,
        }
    }
}

impl Picture for EpisodePicture<'_> {
    fn size(&self) -> (u32, u32) {
        (
            (self.map.width * PX_PER_M).ceil() as u32,
            (self.map.height * PX_PER_M).ceil() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let v = self.view();
        let px = |pts: &[(f64, f64)]| pts.iter().map(|p| v.px(p.0, p.1)).collect::<Vec<_>>();
        draw_floor(area, self.map, v)?;
        draw_zone_labels(area, self.map, v, None)?;
        let grid = &self.map.grid;
        // FoV polygons: fixed cameras, robots, extras.
        let fov = |pose: &Pose| self.camera.fov_polygon(grid, pose, 31);
        for p in self.fixed_cameras {
            area.draw(&Polygon::new(px(&fov(p)), RGBColor(90, 90, 90).mix(0.25)))
                .map_err(de)?;
        }
        for (i, p) in self.record.last.robots.iter().enumerate() {
            area.draw(&Polygon::new(px(&fov(p)), robot_colour(i).mix(0.2)))
                .map_err(de)?;
        }
        for poly in &self.extra_fovs {
            area.draw(&Polygon::new(px(poly), RGBColor(0, 150, 150).mix(0.2)))
                .map_err(de)?;
        }
        // Trajectories.
        for tr in &self.record.humans {
            area.draw(&PathElement::new(
                px(tr),
                RGBColor(110, 110, 110).mix(0.5).stroke_width(1),
            ))
            .map_err(de)?;
        }
        for path in &self.extra_paths {
            area.draw(&PathElement::new(
                px(path),
                RGBColor(20, 20, 20).mix(0.7).stroke_width(1),
            ))
            .map_err(de)?;
        }
        for (i, tr) in self.record.robots.iter().enumerate() {
            area.draw(&PathElement::new(px(tr), robot_colour(i).stroke_width(2)))
                .map_err(de)?;
        }
        // Humans at the last step.
        for &(x, y, seen) in &self.record.last.humans {
            let c = v.px(x, y);
            if seen {
                area.draw(&Circle::new(c, 5, RGBColor(0, 160, 0).filled()))
                    .map_err(de)?;
            } else {
                area.draw(&Circle::new(c, 5, RGBColor(40, 40, 40).stroke_width(2)))
                    .map_err(de)?;
            }
        }
        // Robots and headings; fixed cameras as squares.
        for (i, p) in self.record.last.robots.iter().enumerate() {
            draw_robot(area, v, i, p, 6)?;
        }
        for p in self.fixed_cameras {
            draw_camera(area, v, p, 5, RGBColor(50, 50, 50))?;
        }
        if !self.title.is_empty() {
            let style = ("sans-serif", 16).into_font().color(&WHITE);
            area.draw(&Text::new(self.title.clone(), (8, 6), style))
                .map_err(de)?;
        }
        Ok(())
    }
}

//! The map picture: rooms coloured by zone, corridors, walls, zone labels.
use super::{de, lighten, zone_colour, Picture, PX_PER_M};
use crate::map::Map;
use plotters::coord::Shift;
use plotters::prelude::*;

/// World → pixel transform (y up in the world, down in the picture).
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// Pixels per metre.
    pub scale: f64,
    /// Building height, metres.
    pub height: f64,
}

impl View {
    /// Pixel of a world point.
    pub fn px(&self, x: f64, y: f64) -> (i32, i32) {
        (
            (x * self.scale).round() as i32,
            ((self.height - y) * self.scale).round() as i32,
        )
    }
}

/// Draws the floor plan: walls dark, corridors light grey, rooms in their zone's colour.
pub fn draw_floor<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &Map,
    view: View,
) -> Result<(), String> {
    area.fill(&RGBColor(60, 60, 60)).map_err(de)?;
    let zm = map.zone_map();
    let g = &map.grid;
    let cpx = (g.cell * view.scale).max(1.0);
    for iy in 0..g.ny {
        for ix in 0..g.nx {
            let idx = iy * g.nx + ix;
            if !g.free_at(idx) {
                continue;
            }
            let (cx, cy) = g.centre(idx);
            let colour = match zm.zone_of(cx as f32, cy as f32) {
                Some(z) => lighten(zone_colour(z as usize), 0.55),
                None => RGBColor(225, 225, 225),
            };
            let (x0, y1) = view.px(cx - 0.5 * g.cell, cy - 0.5 * g.cell);
            let (x1, y0) = (x0 + cpx.ceil() as i32, y1 - cpx.ceil() as i32);
            area.draw(&Rectangle::new([(x0, y0), (x1, y1)], colour.filled()))
                .map_err(de)?;
        }
    }
    for r in &map.rooms {
        let a = view.px(r.rect.x0, r.rect.y1);
        let b = view.px(r.rect.x1, r.rect.y0);
        area.draw(&Rectangle::new([a, b], zone_colour(r.zone).stroke_width(1)))
            .map_err(de)?;
    }
    Ok(())
}

/// Labels each zone at its first room's centre; `isolated` adds "(isolated)" to that zone's
/// label (the OOD Skewed variant's zone, [`crate::map::isolation`]).
pub fn draw_zone_labels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &Map,
    view: View,
    isolated: Option<usize>,
) -> Result<(), String> {
    for z in 0..map.zones {
        if let Some((_, r)) = map.zone_rooms(z).next() {
            let (x, y) = r.rect.centre();
            let p = view.px(x, y);
            let style = ("sans-serif", 16)
                .into_font()
                .color(&zone_colour(z).mix(1.0));
            let label = if isolated == Some(z) {
                format!("zone {z} (isolated)")
            } else {
                format!("zone {z}")
            };
            area.draw(&Text::new(label, (p.0 - 24, p.1 - 8), style))
                .map_err(de)?;
        }
    }
    Ok(())
}

/// The map picture of `cisense world`.
pub struct MapPicture<'a> {
    /// The map.
    pub map: &'a Map,
}

impl MapPicture<'_> {
    /// The picture's view.
    pub fn view(&self) -> View {
        View {
            scale: PX_PER_M,
            height: self.map.height,
        }
    }
}

impl Picture for MapPicture<'_> {
    fn size(&self) -> (u32, u32) {
        (
            (self.map.width * PX_PER_M).ceil() as u32,
            (self.map.height * PX_PER_M).ceil() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw_floor(area, self.map, self.view())?;
        let isolated = crate::map::isolation::most_isolated(self.map);
        draw_zone_labels(area, self.map, self.view(), Some(isolated))
    }
}

/// Fixed-camera candidates on the map (the placement suite's figure): each pose's field of
/// view shaded, its number beside it.
pub struct CandidatesPicture<'a> {
    /// The map.
    pub map: &'a Map,
    /// The camera model.
    pub camera: &'a crate::sensors::camera::Camera,
    /// The candidates, numbered from 1.
    pub poses: Vec<crate::sensors::camera::Pose>,
    /// Title.
    pub title: String,
}

impl Picture for CandidatesPicture<'_> {
    fn size(&self) -> (u32, u32) {
        MapPicture { map: self.map }.size()
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let v = MapPicture { map: self.map }.view();
        draw_floor(area, self.map, v)?;
        for (i, p) in self.poses.iter().enumerate() {
            let poly: Vec<(i32, i32)> = self
                .camera
                .fov_polygon(&self.map.grid, p, 41)
                .iter()
                .map(|q| v.px(q.0, q.1))
                .collect();
            area.draw(&Polygon::new(poly, RGBColor(30, 70, 200).mix(0.35)))
                .map_err(de)?;
            let (x, y) = super::episode::draw_camera(area, v, p, 5, RGBColor(20, 40, 140))?;
            let style = ("sans-serif", 18).into_font().color(&BLACK);
            let ty = if y < 24 { y + 6 } else { y - 20 };
            area.draw(&Text::new(format!("{}", i + 1), (x + 7, ty), style))
                .map_err(de)?;
        }
        if !self.title.is_empty() {
            let style = ("sans-serif", 16).into_font().color(&WHITE);
            area.draw(&Text::new(self.title.clone(), (8, 6), style))
                .map_err(de)?;
        }
        Ok(())
    }
}

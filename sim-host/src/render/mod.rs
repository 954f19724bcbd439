//! Pictures: the map (the paper's Fig. 2a) and, in [`episode`], an episode with humans,
//! robots, FoV polygons and trajectories (Fig. 2b/2c).
//!
//! Every drawing function is generic over the plotters backend, and [`save`] picks PNG or SVG
//! by the file extension. Text uses the DejaVu Sans font shipped in `assets/` (no system fonts
//! are needed, so pictures look the same on every machine).
pub mod animation;
pub mod episode;
pub mod map;

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// Pixels per metre of the map pictures.
pub const PX_PER_M: f64 = 12.0;

/// Registers the shipped font under "sans-serif" (idempotent).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        // The font is shipped with the crate; failure here would be a build defect.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Something that draws onto any backend.
pub trait Picture {
    /// Size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws onto the area.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Writes a picture to `path` as PNG, or SVG when the extension is `.svg`.
pub fn save(path: &Path, picture: &impl Picture) -> Result<(), String> {
    register_fonts();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let size = picture.size();
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg {
        let area = SVGBackend::new(path, size).into_drawing_area();
        picture.draw(&area)?;
        area.present()
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    } else {
        let area = BitMapBackend::new(path, size).into_drawing_area();
        picture.draw(&area)?;
        area.present()
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

/// A distinct colour per zone (tab20-like).
pub fn zone_colour(z: usize) -> RGBColor {
    const P: [(u8, u8, u8); 12] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (188, 189, 34),
        (23, 190, 207),
        (127, 127, 127),
        (174, 199, 232),
        (255, 187, 120),
    ];
    let (r, g, b) = P[z % P.len()];
    RGBColor(r, g, b)
}

/// Mixes a colour toward white by `t ∈ [0, 1]`.
pub fn lighten(c: RGBColor, t: f64) -> RGBColor {
    let f = |v: u8| (f64::from(v) + (255.0 - f64::from(v)) * t).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// Error mapping for plotters' drawing errors.
pub fn de<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing failed: {e:?}")
}

//! The building: a Merrell-style layout of overlapping rooms and corridors on an occupancy grid.
//!
//! * [`generate`] — carves rooms and corridors from a [`MapConfig`] and a seed;
//! * [`grid`] — the occupancy grid, its wall-distance field, segment and ray queries;
//! * [`cells`] — cell sets as bit masks and the moves a grid search makes, built once per map;
//! * [`path`] — A* on the grid with a wall clearance;
//! * [`isolation`] — grid-path distances between zones and the most isolated zone.
//!
//! A [`Map`] is immutable once built; worlds share it behind an `Arc`.
pub mod cells;
pub mod generate;
pub mod grid;
pub mod isolation;
pub mod path;

pub use generate::{generate, MapError};
pub use grid::Grid;

use cisense_runtime::{ZoneMap, ZoneRect};
use serde::Serialize;

/// An axis-aligned rectangle in metres, half-open `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Bottom.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Top.
    pub y1: f64,
}

impl Rect {
    /// Whether the point lies inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
    /// Whether the interiors intersect.
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// Grown by `d` on every side.
    pub fn grown(&self, d: f64) -> Rect {
        Rect {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
    /// Centre point.
    pub fn centre(&self) -> (f64, f64) {
        (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))
    }
    /// Area, m².
    pub fn area(&self) -> f64 {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
}

/// A room and the zone it belongs to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Room {
    /// Extent.
    pub rect: Rect,
    /// Zone index.
    pub zone: usize,
}

/// The generated building.
#[derive(Clone, Debug, Serialize)]
pub struct Map {
    /// Building width, metres.
    pub width: f64,
    /// Building height, metres.
    pub height: f64,
    /// Rooms in carving order.
    pub rooms: Vec<Room>,
    /// Number of zones (groups of overlapping rooms).
    pub zones: usize,
    /// Corridor rectangles (each L-shaped corridor is two).
    pub corridors: Vec<Rect>,
    /// Occupancy grid.
    #[serde(skip)]
    pub grid: Grid,
}

impl Map {
    /// The runtime's compact zone lookup (one rectangle per room).
    pub fn zone_map(&self) -> ZoneMap {
        let rects: Vec<ZoneRect> = self
            .rooms
            .iter()
            .map(|r| ZoneRect {
                x0: r.rect.x0 as f32,
                y0: r.rect.y0 as f32,
                x1: r.rect.x1 as f32,
                y1: r.rect.y1 as f32,
                zone: r.zone as u8,
            })
            .collect();
        // The generator guarantees the zone map's invariants (≤ 15 zones, ≤ 32 rooms, no overlap
        // across zones); `generate` checks this before returning a map.
        ZoneMap::new(self.zones as u8, &rects).unwrap_or_else(|e| unreachable!("zone map: {e}"))
    }

    /// Rooms of zone `z`.
    pub fn zone_rooms(&self, z: usize) -> impl Iterator<Item = (usize, &Room)> {
        self.rooms
            .iter()
            .enumerate()
            .filter(move |(_, r)| r.zone == z)
    }

    /// Index of the room containing a point (first match), if any.
    pub fn room_of(&self, x: f64, y: f64) -> Option<usize> {
        self.rooms.iter().position(|r| r.rect.contains(x, y))
    }

    /// Free area, m².
    pub fn free_area(&self) -> f64 {
        self.grid.free_cells() as f64 * self.grid.cell * self.grid.cell
    }

    /// Digest of the layout and grid (pins the canonical world in tests).
    pub fn digest(&self) -> String {
        let mut h = blake3::Hasher::new();
        h.update(b"cisense.map.v1");
        for v in [self.width, self.height, self.grid.cell] {
            h.update(&v.to_le_bytes());
        }
        for r in &self.rooms {
            for v in [r.rect.x0, r.rect.y0, r.rect.x1, r.rect.y1] {
                h.update(&v.to_le_bytes());
            }
            h.update(&(r.zone as u64).to_le_bytes());
        }
        for c in &self.corridors {
            for v in [c.x0, c.y0, c.x1, c.y1] {
                h.update(&v.to_le_bytes());
            }
        }
        h.update(self.grid.raw_free());
        h.finalize().to_hex().to_string()
    }
}

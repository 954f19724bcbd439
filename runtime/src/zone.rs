//! Point → zone lookup that fits a robot: the zones as a short list of rectangles.
//!
//! The host's map generator groups overlapping rooms into zones; each room is an axis-aligned
//! rectangle, so a zone is a union of rectangles and the whole lookup is a few comparisons per
//! rectangle. A point inside no rectangle is in the corridor: [`ZoneMap::zone_of`] returns
//! `None` and counting code puts it in the corridor bin, index [`ZoneMap::zones`].
//!
//! Rectangles are half-open `[x0, x1) × [y0, y1)` so that a point on a shared edge belongs to
//! exactly one rectangle. Rectangles of different zones never overlap (the generator guarantees
//! it; [`ZoneMap::new`] rejects overlaps across zones), so the first match is the only match.
use crate::config::{MAX_ZONES, MAX_ZONE_RECTS};
use core::fmt;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// One rectangle of a zone, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct ZoneRect {
    /// Left edge (inclusive).
    pub x0: f32,
    /// Bottom edge (inclusive).
    pub y0: f32,
    /// Right edge (exclusive).
    pub x1: f32,
    /// Top edge (exclusive).
    pub y1: f32,
    /// Zone index, `0..zones`.
    pub zone: u8,
}

impl ZoneRect {
    /// Whether the half-open rectangle contains the point.
    #[inline]
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    fn overlaps(&self, o: &ZoneRect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// Why a zone map could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ZoneMapError {
    /// More zones than bins allow (`zones + 1 > Z`, the `+ 1` being the corridor bin).
    TooManyZones(u8),
    /// More rectangles than capacity.
    TooManyRects,
    /// A rectangle's zone index is not below `zones` (rectangle index).
    ZoneIndex(u8),
    /// A rectangle has a non-finite or empty extent (rectangle index).
    BadRect(u8),
    /// Rectangles of two different zones overlap (the two rectangle indices).
    ZonesOverlap(u8, u8),
}

impl fmt::Display for ZoneMapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooManyZones(z) => write!(f, "{z} zones do not fit the zone capacity"),
            Self::TooManyRects => write!(f, "too many zone rectangles"),
            Self::ZoneIndex(i) => write!(f, "rectangle {i} names a zone out of range"),
            Self::BadRect(i) => write!(f, "rectangle {i} is empty or not finite"),
            Self::ZonesOverlap(a, b) => {
                write!(f, "rectangles {a} and {b} of different zones overlap")
            }
        }
    }
}

/// Zones as rectangles. `R` is the rectangle capacity, `Z` the bin capacity (zones + corridor).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZoneMap<const R: usize = MAX_ZONE_RECTS, const Z: usize = MAX_ZONES> {
    zones: u8,
    rects: Vec<ZoneRect, R>,
}

impl<const R: usize, const Z: usize> ZoneMap<R, Z> {
    /// Validates and copies the rectangles.
    pub fn new(zones: u8, rects: &[ZoneRect]) -> Result<Self, ZoneMapError> {
        if zones as usize + 1 > Z {
            return Err(ZoneMapError::TooManyZones(zones));
        }
        let mut v: Vec<ZoneRect, R> = Vec::new();
        for (i, r) in rects.iter().enumerate() {
            let i8 = i as u8;
            let finite =
                r.x0.is_finite() && r.x1.is_finite() && r.y0.is_finite() && r.y1.is_finite();
            if !(finite && r.x0 < r.x1 && r.y0 < r.y1) {
                return Err(ZoneMapError::BadRect(i8));
            }
            if r.zone >= zones {
                return Err(ZoneMapError::ZoneIndex(i8));
            }
            for (j, o) in v.iter().enumerate() {
                if o.zone != r.zone && o.overlaps(r) {
                    return Err(ZoneMapError::ZonesOverlap(j as u8, i8));
                }
            }
            v.push(*r).map_err(|_| ZoneMapError::TooManyRects)?;
        }
        Ok(ZoneMap { zones, rects: v })
    }

    /// Number of real zones; also the index of the corridor bin.
    pub fn zones(&self) -> u8 {
        self.zones
    }

    /// Number of bins: zones plus the corridor bin.
    pub fn bins(&self) -> usize {
        self.zones as usize + 1
    }

    /// The rectangles.
    pub fn rects(&self) -> &[ZoneRect] {
        &self.rects
    }

    /// The zone containing the point, or `None` for corridors and outside.
    #[inline]
    pub fn zone_of(&self, x: f32, y: f32) -> Option<u8> {
        self.rects.iter().find(|r| r.contains(x, y)).map(|r| r.zone)
    }

    /// The bin of a point: its zone, or the corridor bin.
    #[inline]
    pub fn bin_of(&self, x: f32, y: f32) -> usize {
        self.bin_of_zone(self.zone_of(x, y))
    }

    /// The bin of a [`zone_of`](Self::zone_of) result (so one lookup serves the flow tracker,
    /// which takes the zone, and the occupancy count, which takes the bin).
    #[inline]
    pub fn bin_of_zone(&self, zone: Option<u8>) -> usize {
        zone.map_or(self.zones as usize, usize::from)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Two zones: zone 0 = two overlapping rooms, zone 1 = one room; corridor between.
    pub fn fixture() -> ZoneMap {
        ZoneMap::new(
            2,
            &[
                ZoneRect {
                    x0: 0.0,
                    y0: 0.0,
                    x1: 10.0,
                    y1: 10.0,
                    zone: 0,
                },
                ZoneRect {
                    x0: 8.0,
                    y0: 5.0,
                    x1: 14.0,
                    y1: 12.0,
                    zone: 0,
                },
                ZoneRect {
                    x0: 20.0,
                    y0: 0.0,
                    x1: 30.0,
                    y1: 10.0,
                    zone: 1,
                },
            ],
        )
        .unwrap()
    }

    #[test]
    fn lookup() {
        let m = fixture();
        assert_eq!(m.zone_of(1.0, 1.0), Some(0));
        assert_eq!(m.zone_of(13.0, 11.0), Some(0));
        assert_eq!(m.zone_of(25.0, 5.0), Some(1));
        assert_eq!(m.zone_of(17.0, 5.0), None);
        assert_eq!(m.bin_of(17.0, 5.0), 2);
        // half-open edges
        assert_eq!(m.zone_of(0.0, 0.0), Some(0));
        assert_eq!(m.zone_of(30.0, 5.0), None);
        assert_eq!(m.zone_of(f32::NAN, 5.0), None);
    }

    #[test]
    fn rejects_bad_maps() {
        let r = ZoneRect {
            x0: 0.0,
            y0: 0.0,
            x1: 1.0,
            y1: 1.0,
            zone: 0,
        };
        assert_eq!(
            ZoneMap::<4, 3>::new(3, &[r]).unwrap_err(),
            ZoneMapError::TooManyZones(3)
        );
        assert_eq!(
            ZoneMap::<1, 4>::new(1, &[r, r]).unwrap_err(),
            ZoneMapError::TooManyRects
        );
        let bad = ZoneRect { x1: f32::NAN, ..r };
        assert_eq!(
            ZoneMap::<4, 4>::new(1, &[bad]).unwrap_err(),
            ZoneMapError::BadRect(0)
        );
        let other = ZoneRect {
            zone: 1,
            x0: 0.5,
            ..r
        };
        assert_eq!(
            ZoneMap::<4, 4>::new(2, &[r, other]).unwrap_err(),
            ZoneMapError::ZonesOverlap(0, 1)
        );
        assert_eq!(
            ZoneMap::<4, 4>::new(1, &[other]).unwrap_err(),
            ZoneMapError::ZoneIndex(0)
        );
    }
}

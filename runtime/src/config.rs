//! Compile-time capacities and architecture constants.
//!
//! These are the defaults every generic type in the crate uses; each type takes its capacity as
//! a const generic so a build for a smaller robot can shrink them (heapless style).
//!
//! | constant | default | what it bounds |
//! |---|---|---|
//! | [`MAX_HUMANS`] | 32 | humans tracked by the belief, and detections in one frame |
//! | [`MAX_ROBOTS`] | 10 | robots in a team (messages attended over) |
//! | [`MAX_ZONES`] | 16 | zone bins, *including* the corridor bin (so ≤ 15 real zones) |
//! | [`MAX_ZONE_RECTS`] | 32 | rectangles describing the zones |
//! | [`LIDAR_RAYS`] | 16 | LiDAR beams per frame (part of the network's input) |
//! | [`HIDDEN`] | 64 | hidden width of the network and of a [`crate::Message`] |
//! | [`MAX_MAP_CELLS`] | 65 536 | cells of the wall shield's occupancy bitmap ([`crate::shield`]) |

/// Humans the belief can track and detections a frame can carry.
pub const MAX_HUMANS: usize = 32;
/// Robots in a team.
pub const MAX_ROBOTS: usize = 10;
/// Zone bins including the corridor bin.
pub const MAX_ZONES: usize = 16;
/// Rectangles in a [`crate::ZoneMap`].
pub const MAX_ZONE_RECTS: usize = 32;
/// LiDAR beams per frame, evenly spaced over 360°, beam 0 along the robot's heading,
/// counter-clockwise.
pub const LIDAR_RAYS: usize = 16;
/// Hidden width of the network.
pub const HIDDEN: usize = 64;
/// Cells of the wall shield's occupancy bitmap (the default 80 × 40 m building at 0.25 m has
/// 51 200); one bit each, so a [`crate::shield::WallMap`] holds `MAX_MAP_CELLS / 8` bytes.
pub const MAX_MAP_CELLS: usize = 65_536;
/// Bytes of the wall shield's bitmap.
pub const MAX_MAP_BYTES: usize = MAX_MAP_CELLS / 8;

//! One robot's observation for one step, as its perception stack would hand it over.
//!
//! A [`Frame`] carries the robot's own pose and speed (precise, from localisation), its LiDAR
//! ranges, and the humans its camera detected this step: a re-identification id and a noisy
//! position, heading and speed for each. All coordinates are in the building frame, metres and
//! radians; headings are in `[0, 2π)` after validation is not required — any finite heading is
//! accepted and wrapped by consumers.
//!
//! Frames arrive from outside (a simulator, a serial link, a perception stack), so
//! [`Frame::validate`] is the one checked door: it rejects NaN/∞, out-of-range poses, speeds
//! and ranges, and duplicate or unknown ids with a typed [`FrameError`]. Code past that door
//! may assume every value is finite and in range.
use crate::config::{LIDAR_RAYS, MAX_HUMANS};
use core::fmt;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// One detected human, in the building frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Detection {
    /// Re-identification id (the human's index in the scenario, `0..humans`).
    pub id: u16,
    /// Position x, metres.
    pub x: f32,
    /// Position y, metres.
    pub y: f32,
    /// Heading, radians.
    pub heading: f32,
    /// Speed, m/s.
    pub speed: f32,
}

/// One robot's observation for one step. `H` is the detection capacity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame<const H: usize = MAX_HUMANS> {
    /// Robot index in the team.
    pub robot: u8,
    /// Step number.
    pub step: u32,
    /// Ego position x, metres.
    pub x: f32,
    /// Ego position y, metres.
    pub y: f32,
    /// Ego heading, radians.
    pub heading: f32,
    /// Ego linear speed, m/s.
    pub speed: f32,
    /// LiDAR ranges in metres, beam k at heading + 2πk/LIDAR_RAYS; a beam that hits nothing
    /// reads the sensor's maximum range.
    pub lidar: [f32; LIDAR_RAYS],
    /// Humans detected this step.
    pub detections: Vec<Detection, H>,
}

impl<const H: usize> Default for Frame<H> {
    fn default() -> Self {
        Frame {
            robot: 0,
            step: 0,
            x: 0.0,
            y: 0.0,
            heading: 0.0,
            speed: 0.0,
            lidar: [0.0; LIDAR_RAYS],
            detections: Vec::new(),
        }
    }
}

/// The physical ranges a valid frame lies in (from the scenario: map size, robot and human
/// speed limits, sensor range); a robot receives them in its `Reset` (postcard, field order).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameLimits {
    /// Map width, metres: valid x in `[-margin, width + margin]`.
    pub width: f32,
    /// Map height, metres.
    pub height: f32,
    /// Slack around the map for noisy detections, metres.
    pub margin: f32,
    /// Largest robot speed, m/s.
    pub max_robot_speed: f32,
    /// Largest plausible detected human speed (after noise), m/s.
    pub max_human_speed: f32,
    /// LiDAR maximum range, metres.
    pub lidar_range: f32,
    /// Humans in the scenario: detection ids must be below this.
    pub humans: u16,
    /// Robots in the team: frame robot index must be below this.
    pub robots: u8,
    /// Largest |heading|, radians (headings are finite and bounded so wrapping is exact).
    pub max_abs_heading: f32,
}

impl FrameLimits {
    /// The paper's default setup: 80 × 40 m, 2 m/s robots, 10 m LiDAR, 20 humans, 5 robots.
    pub const DEFAULT: FrameLimits = FrameLimits {
        width: 80.0,
        height: 40.0,
        margin: 2.0,
        max_robot_speed: 2.0,
        max_human_speed: 5.0,
        lidar_range: 10.0,
        humans: 20,
        robots: 5,
        max_abs_heading: 64.0,
    };
}

/// Which part of a frame failed validation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// A value is NaN or infinite; the field is named.
    NonFinite(&'static str),
    /// The robot index is not below the team size.
    RobotIndex(u8),
    /// The ego position lies outside the map.
    PoseOutOfBounds,
    /// |heading| is larger than the limit (ego, or detection index).
    HeadingOutOfRange(Option<u8>),
    /// The ego speed is negative or above the robot's maximum.
    SpeedOutOfRange,
    /// A LiDAR range is negative or beyond the sensor's range (beam index).
    LidarOutOfRange(u8),
    /// A detection lies outside the map (detection index).
    DetectionOutOfBounds(u8),
    /// A detection's speed is negative or implausibly large (detection index).
    DetectionSpeedOutOfRange(u8),
    /// A detection's id is not below the number of humans.
    UnknownId(u16),
    /// Two detections in one frame share an id.
    DuplicateId(u16),
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite(field) => write!(f, "frame field `{field}` is NaN or infinite"),
            Self::RobotIndex(r) => write!(f, "robot index {r} is not below the team size"),
            Self::PoseOutOfBounds => write!(f, "ego position lies outside the map"),
            Self::HeadingOutOfRange(None) => write!(f, "ego heading is out of range"),
            Self::HeadingOutOfRange(Some(i)) => write!(f, "detection {i}: heading out of range"),
            Self::SpeedOutOfRange => write!(f, "ego speed is negative or above the maximum"),
            Self::LidarOutOfRange(k) => write!(f, "LiDAR beam {k} is negative or beyond range"),
            Self::DetectionOutOfBounds(i) => write!(f, "detection {i} lies outside the map"),
            Self::DetectionSpeedOutOfRange(i) => write!(f, "detection {i}: speed out of range"),
            Self::UnknownId(id) => write!(f, "detection id {id} is not a known human"),
            Self::DuplicateId(id) => write!(f, "detection id {id} appears twice"),
        }
    }
}

fn finite(v: f32, field: &'static str) -> Result<(), FrameError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FrameError::NonFinite(field))
    }
}

impl Detection {
    /// Checks one detection against the limits; `index` names it in the error.
    pub fn validate(&self, limits: &FrameLimits, index: u8) -> Result<(), FrameError> {
        finite(self.x, "detections.x")?;
        finite(self.y, "detections.y")?;
        finite(self.heading, "detections.heading")?;
        finite(self.speed, "detections.speed")?;
        if self.id >= limits.humans {
            return Err(FrameError::UnknownId(self.id));
        }
        let m = limits.margin;
        if !(self.x >= -m
            && self.x <= limits.width + m
            && self.y >= -m
            && self.y <= limits.height + m)
        {
            return Err(FrameError::DetectionOutOfBounds(index));
        }
        if !(self.heading.abs() <= limits.max_abs_heading) {
            return Err(FrameError::HeadingOutOfRange(Some(index)));
        }
        if !(self.speed >= 0.0 && self.speed <= limits.max_human_speed) {
            return Err(FrameError::DetectionSpeedOutOfRange(index));
        }
        Ok(())
    }
}

impl<const H: usize> Frame<H> {
    /// The checked door: every value finite and in range, ids known and unique.
    pub fn validate(&self, limits: &FrameLimits) -> Result<(), FrameError> {
        finite(self.x, "x")?;
        finite(self.y, "y")?;
        finite(self.heading, "heading")?;
        finite(self.speed, "speed")?;
        for r in &self.lidar {
            finite(*r, "lidar")?;
        }
        if self.robot >= limits.robots {
            return Err(FrameError::RobotIndex(self.robot));
        }
        if !(self.x >= 0.0 && self.x <= limits.width && self.y >= 0.0 && self.y <= limits.height) {
            return Err(FrameError::PoseOutOfBounds);
        }
        if !(self.heading.abs() <= limits.max_abs_heading) {
            return Err(FrameError::HeadingOutOfRange(None));
        }
        if !(self.speed >= 0.0 && self.speed <= limits.max_robot_speed) {
            return Err(FrameError::SpeedOutOfRange);
        }
        for (k, r) in self.lidar.iter().enumerate() {
            if !(*r >= 0.0 && *r <= limits.lidar_range) {
                return Err(FrameError::LidarOutOfRange(k as u8));
            }
        }
        for (i, d) in self.detections.iter().enumerate() {
            d.validate(limits, i as u8)?;
            if self.detections.iter().take(i).any(|e| e.id == d.id) {
                return Err(FrameError::DuplicateId(d.id));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Frame {
        let mut f = Frame {
            robot: 1,
            step: 5,
            x: 10.0,
            y: 20.0,
            heading: 1.0,
            speed: 1.5,
            lidar: [3.0; LIDAR_RAYS],
            detections: Vec::new(),
        };
        f.detections
            .push(Detection {
                id: 3,
                x: 12.0,
                y: 21.0,
                heading: 0.5,
                speed: 1.2,
            })
            .unwrap();
        f
    }

    #[test]
    fn accepts_good_frame() {
        assert_eq!(good().validate(&FrameLimits::DEFAULT), Ok(()));
    }

    #[test]
    fn rejects_bad_values() {
        let l = FrameLimits::DEFAULT;
        let mut f = good();
        f.x = f32::NAN;
        assert_eq!(f.validate(&l), Err(FrameError::NonFinite("x")));
        let mut f = good();
        f.lidar[4] = f32::INFINITY;
        assert_eq!(f.validate(&l), Err(FrameError::NonFinite("lidar")));
        let mut f = good();
        f.lidar[4] = 10.5;
        assert_eq!(f.validate(&l), Err(FrameError::LidarOutOfRange(4)));
        let mut f = good();
        f.x = 81.0;
        assert_eq!(f.validate(&l), Err(FrameError::PoseOutOfBounds));
        let mut f = good();
        f.speed = 2.5;
        assert_eq!(f.validate(&l), Err(FrameError::SpeedOutOfRange));
        let mut f = good();
        f.robot = 5;
        assert_eq!(f.validate(&l), Err(FrameError::RobotIndex(5)));
        let mut f = good();
        f.detections[0].id = 20;
        assert_eq!(f.validate(&l), Err(FrameError::UnknownId(20)));
        let mut f = good();
        let d = f.detections[0];
        f.detections.push(d).unwrap();
        assert_eq!(f.validate(&l), Err(FrameError::DuplicateId(3)));
        let mut f = good();
        f.detections[0].y = f32::NEG_INFINITY;
        assert_eq!(f.validate(&l), Err(FrameError::NonFinite("detections.y")));
        let mut f = good();
        f.detections[0].x = -5.0;
        assert_eq!(f.validate(&l), Err(FrameError::DetectionOutOfBounds(0)));
    }

    #[test]
    fn capacity_is_an_error_not_a_panic() {
        let mut f: Frame<2> = Frame::default();
        assert!(f.detections.push(Detection::default()).is_ok());
        assert!(f.detections.push(Detection::default()).is_ok());
        assert!(f.detections.push(Detection::default()).is_err());
    }

    #[test]
    fn postcard_round_trip_and_truncation() {
        let f = good();
        let mut buf = [0u8; 1024];
        let bytes = postcard::to_slice(&f, &mut buf).unwrap();
        let back: Frame = postcard::from_bytes(bytes).unwrap();
        assert_eq!(back, f);
        for n in 0..bytes.len() {
            assert!(postcard::from_bytes::<Frame>(&bytes[..n]).is_err());
        }
    }

    #[test]
    fn decoding_more_detections_than_capacity_fails() {
        let mut f: Frame<4> = Frame::default();
        for i in 0..4 {
            f.detections
                .push(Detection {
                    id: i,
                    ..Detection::default()
                })
                .unwrap();
        }
        let mut buf = [0u8; 1024];
        let bytes = postcard::to_slice(&f, &mut buf).unwrap();
        assert!(postcard::from_bytes::<Frame<3>>(bytes).is_err());
    }
}

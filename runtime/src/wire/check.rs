//! The one rule for an episode's physical limits and reward clipping: a robot's
//! [`super::node::Node`] applies it to every [`super::Reset`], and the host applies it to a
//! scenario before it runs anything (`cisense-sim-host`'s `Scenario::validate`), so a scenario
//! that runs in process is never one a robot rejects over the wire.
//!
//! The values are checked as the robot holds them: `f32`. A host value that is finite in `f64`
//! but not in `f32` (`1e300`) fails here, naming the field.
use crate::belief::BeliefConfig;
use crate::config::{MAX_HUMANS, MAX_ROBOTS};
use crate::frame::FrameLimits;
use core::fmt;

/// The field of [`FrameLimits`] or [`BeliefConfig`] that a robot rejects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResetField {
    /// `limits.width`: not finite or not > 0.
    Width,
    /// `limits.height`: not finite or not > 0.
    Height,
    /// `limits.margin`: not finite or < 0.
    Margin,
    /// `limits.max_robot_speed`: not finite or not > 0.
    MaxRobotSpeed,
    /// `limits.max_human_speed`: not finite or not > 0.
    MaxHumanSpeed,
    /// `limits.lidar_range`: not finite or not > 0.
    LidarRange,
    /// `limits.max_abs_heading`: not finite or not > 0.
    MaxAbsHeading,
    /// `limits.robots`: 0 or above `MAX_ROBOTS`.
    Robots,
    /// `limits.humans`: above `MAX_HUMANS`.
    Humans,
    /// `config.r_max_tracking`: not finite or < 0.
    RMaxTracking,
    /// `config.r_max_occupancy`: not finite or < 0.
    RMaxOccupancy,
    /// `config.r_max_flow`: not finite or < 0.
    RMaxFlow,
}

impl ResetField {
    /// Whether the field is one of the floating-point limits (the node's Reset variant 2).
    pub fn is_float_limit(self) -> bool {
        matches!(
            self,
            Self::Width
                | Self::Height
                | Self::Margin
                | Self::MaxRobotSpeed
                | Self::MaxHumanSpeed
                | Self::LidarRange
                | Self::MaxAbsHeading
        )
    }

    /// What the rule asks of the field.
    pub fn rule(self) -> &'static str {
        match self {
            Self::Margin | Self::RMaxTracking | Self::RMaxOccupancy | Self::RMaxFlow => {
                "must be finite as f32 (|v| < 3.4e38) and >= 0"
            }
            Self::Robots => "must be in 1..=MAX_ROBOTS",
            Self::Humans => "must be at most MAX_HUMANS",
            _ => "must be finite as f32 (|v| < 3.4e38) and > 0",
        }
    }
}

impl fmt::Display for ResetField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Self::Width => "limits.width",
            Self::Height => "limits.height",
            Self::Margin => "limits.margin",
            Self::MaxRobotSpeed => "limits.max_robot_speed",
            Self::MaxHumanSpeed => "limits.max_human_speed",
            Self::LidarRange => "limits.lidar_range",
            Self::MaxAbsHeading => "limits.max_abs_heading",
            Self::Robots => "limits.robots",
            Self::Humans => "limits.humans",
            Self::RMaxTracking => "config.r_max_tracking",
            Self::RMaxOccupancy => "config.r_max_occupancy",
            Self::RMaxFlow => "config.r_max_flow",
        };
        write!(f, "{name} {}", self.rule())
    }
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

fn non_negative(v: f32) -> bool {
    v.is_finite() && v >= 0.0
}

/// Checks an episode's limits; the first failing field, in declaration order (floats first).
pub fn check_limits(l: &FrameLimits) -> Result<(), ResetField> {
    let floats = [
        (positive(l.width), ResetField::Width),
        (positive(l.height), ResetField::Height),
        (non_negative(l.margin), ResetField::Margin),
        (positive(l.max_robot_speed), ResetField::MaxRobotSpeed),
        (positive(l.max_human_speed), ResetField::MaxHumanSpeed),
        (positive(l.lidar_range), ResetField::LidarRange),
        (positive(l.max_abs_heading), ResetField::MaxAbsHeading),
    ];
    for (ok, field) in floats {
        if !ok {
            return Err(field);
        }
    }
    if l.robots == 0 || usize::from(l.robots) > MAX_ROBOTS {
        return Err(ResetField::Robots);
    }
    if usize::from(l.humans) > MAX_HUMANS {
        return Err(ResetField::Humans);
    }
    Ok(())
}

/// Checks the reward clipping of a belief configuration.
pub fn check_belief_config(c: &BeliefConfig) -> Result<(), ResetField> {
    for (v, field) in [
        (c.r_max_tracking, ResetField::RMaxTracking),
        (c.r_max_occupancy, ResetField::RMaxOccupancy),
        (c.r_max_flow, ResetField::RMaxFlow),
    ] {
        if !non_negative(v) {
            return Err(field);
        }
    }
    Ok(())
}

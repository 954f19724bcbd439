use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// A whole scenario. Every field has the paper's default (see `scenarios/default.toml`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Building layout.
    pub map: MapConfig,
    /// Occupants.
    pub humans: HumanConfig,
    /// Mobile robots.
    pub robots: RobotConfig,
    /// The tracking camera (robots and fixed cameras alike).
    pub camera: CameraConfig,
    /// The 2D LiDAR.
    pub lidar: LidarConfig,
    /// Detection noise.
    pub noise: NoiseConfig,
    /// Time.
    pub episode: EpisodeConfig,
    /// Team belief and reward.
    pub belief: BeliefSection,
    /// Fixed cameras placed beside (or instead of) the mobile robots.
    pub fixed_cameras: FixedCameraConfig,
}

/// Map generator parameters (Merrell-style rooms and corridors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Seed of the canonical world (episodes vary humans and robots, not the building).
    pub seed: u64,
    /// Building width, metres.
    pub width: f64,
    /// Building height, metres.
    pub height: f64,
    /// Occupancy-grid cell size, metres (0.25–0.5).
    pub cell: f64,
    /// Number of rooms.
    pub rooms: usize,
    /// Number of zones (groups of overlapping rooms).
    pub zones: usize,
    /// Room width range `[min, max]`, metres.
    #[serde(deserialize_with = "crate::scenario::validate::exact")]
    pub room_width: [f64; 2],
    /// Room height range `[min, max]`, metres.
    #[serde(deserialize_with = "crate::scenario::validate::exact")]
    pub room_height: [f64; 2],
    /// Corridor width, metres.
    pub corridor_width: f64,
    /// Least wall thickness between rooms of different zones, and around the building, metres.
    pub wall: f64,
    /// Attempts at a layout before giving up with an error.
    pub max_attempts: u32,
}

/// `humans.skew_zone`: a zone by index, or by a rule on the building's geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SkewZone {
    /// Zone `k`.
    Index(usize),
    /// A zone chosen from the building.
    Rule(ZoneRule),
}

/// Rules that pick a zone from the building.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZoneRule {
    /// The zone with the largest mean grid-path distance to the others.
    Isolated,
}

impl SkewZone {
    /// The zone index on `map`.
    pub fn resolve(self, map: &crate::map::Map) -> usize {
        match self {
            SkewZone::Index(k) => k,
            SkewZone::Rule(ZoneRule::Isolated) => crate::map::isolation::most_isolated(map),
        }
    }
}

/// Human behaviour: Markov chain over rooms, log-normal dwell, A* + pure pursuit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Number of humans, M.
    pub count: usize,
    /// Walking speed range `[min, max]`, m/s, drawn uniformly per leg.
    #[serde(deserialize_with = "crate::scenario::validate::exact")]
    pub speed: [f64; 2],
    /// Median dwell time at a goal, seconds (log-normal μ = ln median).
    pub dwell_median: f64,
    /// Log-normal σ of the dwell time.
    pub dwell_sigma: f64,
    /// Multiplier on dwell times (OOD "Long Dwell").
    pub dwell_scale: f64,
    /// Probability mass of staying in the same room (a new goal inside it).
    pub stay_probability: f64,
    /// Dirichlet-like concentration of the seeded room transition matrix (higher = more uniform).
    pub transition_concentration: f64,
    /// Zone whose rooms get their incoming transition weight multiplied (OOD "Skewed"): a zone
    /// index, or `"isolated"` for the building's most isolated zone
    /// ([`crate::map::isolation`]).
    pub skew_zone: Option<SkewZone>,
    /// The multiplier for `skew_zone` (1 = no skew; the paper's Skewed is 2).
    pub skew_factor: f64,
    /// Clearance from walls kept by human paths, metres.
    pub wall_buffer: f64,
    /// Pure-pursuit lookahead, metres.
    pub lookahead: f64,
    /// Candidate goal points per room.
    pub goals_per_room: usize,
}

/// Mobile robots: unicycle with a speed controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Number of robots, N.
    pub count: usize,
    /// Speed commands, m/s (the speed head's three choices).
    #[serde(deserialize_with = "crate::scenario::validate::exact")]
    pub speeds: [f64; 3],
    /// Turn-rate commands, rad/s (the turn head's three choices).
    #[serde(deserialize_with = "crate::scenario::validate::exact")]
    pub turn_rates: [f64; 3],
    /// Largest speed, m/s.
    pub max_speed: f64,
    /// Speed controller's largest |Δv| per second, m/s².
    pub max_accel: f64,
    /// Robot radius kept clear of walls, metres.
    pub radius: f64,
}

/// The tracking camera f_vis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Range, metres.
    pub range: f64,
    /// Field of view, degrees.
    pub fov_deg: f64,
    /// Occlusion sample points K on the robot → human segment.
    pub occlusion_samples: usize,
}

/// The 2D LiDAR.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Range, metres.
    pub range: f64,
    /// Beams over 360° (must equal the runtime's `LIDAR_RAYS`).
    pub rays: usize,
}

/// Detection noise: additive Gaussian on position, heading and speed (speed clamped at 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// σ_p, metres, per axis.
    pub position_sigma: f64,
    /// σ_θ, radians.
    pub heading_sigma: f64,
    /// σ_v, m/s.
    pub speed_sigma: f64,
}

/// Time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Δt, seconds.
    pub dt: f64,
    /// Horizon T, steps.
    pub horizon: u32,
}

/// Initial belief.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialBelief {
    /// Every human's true start position (an initial census).
    Census,
    /// Every human at the building's centre (no prior knowledge).
    Centre,
}

/// Team belief and reward clipping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeliefSection {
    /// Initial belief.
    pub initial: InitialBelief,
    /// r_max for tracking, metres.
    pub r_max_tracking: f64,
    /// r_max for occupancy, counts.
    pub r_max_occupancy: f64,
    /// r_max for flow, counts.
    pub r_max_flow: f64,
}

/// A fixed camera pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians.
    pub heading: f64,
}

/// Fixed cameras (FC baseline, hybrid F+M).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedCameraConfig {
    /// Number of fixed cameras placed greedily (ignored when `poses` is given).
    pub count: usize,
    /// Explicit poses instead of greedy placement.
    #[serde(deserialize_with = "crate::scenario::validate::capped_poses")]
    pub poses: Vec<CameraPose>,
    /// Candidate headings per free cell in greedy placement.
    pub headings: usize,
    /// Candidate cell stride of greedy placement, metres.
    pub stride: f64,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            seed: 1,
            width: 80.0,
            height: 40.0,
            cell: 0.25,
            rooms: 12,
            zones: 7,
            room_width: [8.0, 16.0],
            room_height: [6.0, 12.0],
            corridor_width: 2.0,
            wall: 1.0,
            max_attempts: 500,
        }
    }
}

impl Default for HumanConfig {
    fn default() -> Self {
        HumanConfig {
            count: 20,
            speed: [1.0, 1.4],
            dwell_median: 30.0,
            dwell_sigma: 0.8,
            dwell_scale: 1.0,
            stay_probability: 0.2,
            transition_concentration: 1.0,
            skew_zone: None,
            skew_factor: 1.0,
            wall_buffer: 0.5,
            lookahead: 1.5,
            goals_per_room: 6,
        }
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        let t = std::f64::consts::FRAC_PI_8;
        RobotConfig {
            count: 5,
            speeds: [0.0, 1.0, 2.0],
            turn_rates: [-t, 0.0, t],
            max_speed: 2.0,
            max_accel: 1.0,
            radius: 0.3,
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            range: 10.0,
            fov_deg: 90.0,
            occlusion_samples: 5,
        }
    }
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig {
            range: 10.0,
            rays: cisense_runtime::config::LIDAR_RAYS,
        }
    }
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            position_sigma: 0.2,
            heading_sigma: 0.1,
            speed_sigma: 0.1,
        }
    }
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            dt: 1.0,
            horizon: 500,
        }
    }
}

impl Default for BeliefSection {
    fn default() -> Self {
        let b = cisense_runtime::BeliefConfig::default();
        BeliefSection {
            initial: InitialBelief::Census,
            r_max_tracking: f64::from(b.r_max_tracking),
            r_max_occupancy: f64::from(b.r_max_occupancy),
            r_max_flow: f64::from(b.r_max_flow),
        }
    }
}

impl Default for FixedCameraConfig {
    fn default() -> Self {
        FixedCameraConfig {
            count: 0,
            poses: Vec::new(),
            headings: 8,
            stride: 1.0,
        }
    }
}

/// What was wrong with a scenario, naming the key.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    Io { path: String, message: String },
    /// TOML syntax, a wrong type or an unknown key (the parser's message names line and key).
    Parse { path: String, message: String },
    /// A value out of range.
    Invalid { key: &'static str, message: String },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, message } => write!(f, "cannot read scenario {path}: {message}"),
            Self::Parse { path, message } => write!(f, "scenario {path}: {message}"),
            Self::Invalid { key, message } => write!(f, "scenario key `{key}`: {message}"),
        }
    }
}

impl std::error::Error for ScenarioError {}

fn check(
    ok: bool,
    key: &'static str,
    message: impl FnOnce() -> String,
) -> Result<(), ScenarioError> {
    if ok {
        Ok(())
    } else {
        Err(ScenarioError::Invalid {
            key,
            message: message(),
        })
    }
}

fn positive(v: f64, key: &'static str) -> Result<(), ScenarioError> {
    check(v.is_finite() && v > 0.0, key, || {
        format!("must be a finite number > 0, got {v}")
    })
}

fn range(v: [f64; 2], key: &'static str) -> Result<(), ScenarioError> {
    check(
        v[0].is_finite() && v[1].is_finite() && 0.0 < v[0] && v[0] <= v[1],
        key,
        || format!("must be [min, max] with 0 < min <= max, got {v:?}"),
    )
}

impl Scenario {
    /// Parses and validates TOML text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ScenarioError> {
        let max = crate::scenario::validate::MAX_FILE_BYTES;
        if text.len() > max {
            return Err(ScenarioError::Parse {
                path: path.to_string(),
                message: format!(
                    "{} bytes, larger than any scenario needs (at most {max}); refused before parsing",
                    text.len()
                ),
            });
        }
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let p = path.display().to_string();
        let max = crate::scenario::validate::MAX_FILE_BYTES as u64;
        if let Ok(meta) = std::fs::metadata(path) {
            if meta.len() > max {
                return Err(ScenarioError::Parse {
                    path: p,
                    message: format!(
                        "{} bytes, larger than any scenario needs (at most {max}); refused before reading",
                        meta.len()
                    ),
                });
            }
        }
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: p.clone(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text, &p)
    }

    /// The scenario as TOML (round-trips through [`Scenario::from_toml`]).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// A digest of the scenario's every value (for manifests and caches).
    pub fn digest(&self) -> String {
        blake3::hash(self.to_toml().as_bytes()).to_hex().to_string()
    }

    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use cisense_runtime::config::{LIDAR_RAYS, MAX_HUMANS, MAX_ROBOTS, MAX_ZONES};
        let m = &self.map;
        positive(m.width, "map.width")?;
        positive(m.height, "map.height")?;
        check(m.width <= 1000.0 && m.height <= 1000.0, "map.width", || {
            "building larger than 1 km".into()
        })?;
        check(
            m.cell.is_finite() && (0.1..=1.0).contains(&m.cell),
            "map.cell",
            || format!("must be in [0.1, 1.0] m, got {}", m.cell),
        )?;
        check(m.rooms >= 1 && m.rooms <= 64, "map.rooms", || {
            format!("must be in 1..=64, got {}", m.rooms)
        })?;
        check(m.zones >= 1 && m.zones <= m.rooms, "map.zones", || {
            format!("must be in 1..=map.rooms ({}), got {}", m.rooms, m.zones)
        })?;
        check(m.zones < MAX_ZONES, "map.zones", || {
            format!("must be below the runtime's MAX_ZONES ({MAX_ZONES}, one bin is the corridor)")
        })?;
        range(m.room_width, "map.room_width")?;
        range(m.room_height, "map.room_height")?;
        positive(m.corridor_width, "map.corridor_width")?;
        positive(m.wall, "map.wall")?;
        check(m.max_attempts >= 1, "map.max_attempts", || {
            "must be at least 1".into()
        })?;

        let h = &self.humans;
        check(h.count <= MAX_HUMANS, "humans.count", || {
            format!(
                "must be at most the runtime's MAX_HUMANS ({MAX_HUMANS}), got {}",
                h.count
            )
        })?;
        range(h.speed, "humans.speed")?;
        positive(h.dwell_median, "humans.dwell_median")?;
        check(
            h.dwell_sigma.is_finite() && h.dwell_sigma >= 0.0,
            "humans.dwell_sigma",
            || format!("must be finite and >= 0, got {}", h.dwell_sigma),
        )?;
        positive(h.dwell_scale, "humans.dwell_scale")?;
        check(
            (0.0..=1.0).contains(&h.stay_probability),
            "humans.stay_probability",
            || format!("must be in [0, 1], got {}", h.stay_probability),
        )?;
        positive(
            h.transition_concentration,
            "humans.transition_concentration",
        )?;
        if let Some(SkewZone::Index(z)) = h.skew_zone {
            check(z < m.zones, "humans.skew_zone", || {
                format!("zone {z} does not exist ({} zones)", m.zones)
            })?;
        }
        positive(h.skew_factor, "humans.skew_factor")?;
        check(
            h.wall_buffer.is_finite() && h.wall_buffer >= 0.0,
            "humans.wall_buffer",
            || format!("must be finite and >= 0, got {}", h.wall_buffer),
        )?;
        positive(h.lookahead, "humans.lookahead")?;
        check(h.goals_per_room >= 1, "humans.goals_per_room", || {
            "must be at least 1".into()
        })?;

        let r = &self.robots;
        check(r.count <= MAX_ROBOTS, "robots.count", || {
            format!(
                "must be at most the runtime's MAX_ROBOTS ({MAX_ROBOTS}), got {}",
                r.count
            )
        })?;
        positive(r.max_speed, "robots.max_speed")?;
        check(
            r.speeds
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0 && *v <= r.max_speed),
            "robots.speeds",
            || format!("must lie in [0, robots.max_speed], got {:?}", r.speeds),
        )?;
        check(
            r.turn_rates
                .iter()
                .all(|v| v.is_finite() && v.abs() <= std::f64::consts::PI),
            "robots.turn_rates",
            || format!("must lie in [-π, π] rad/s, got {:?}", r.turn_rates),
        )?;
        positive(r.max_accel, "robots.max_accel")?;
        positive(r.radius, "robots.radius")?;

        let c = &self.camera;
        positive(c.range, "camera.range")?;
        check(
            c.fov_deg.is_finite() && c.fov_deg > 0.0 && c.fov_deg <= 360.0,
            "camera.fov_deg",
            || format!("must be in (0, 360], got {}", c.fov_deg),
        )?;
        check(
            c.occlusion_samples >= 1 && c.occlusion_samples <= 1000,
            "camera.occlusion_samples",
            || format!("must be in 1..=1000, got {}", c.occlusion_samples),
        )?;
        positive(self.lidar.range, "lidar.range")?;
        check(self.lidar.rays == LIDAR_RAYS, "lidar.rays", || {
            format!(
                "must equal the runtime's LIDAR_RAYS ({LIDAR_RAYS}), got {}",
                self.lidar.rays
            )
        })?;
        let n = &self.noise;
        for (v, key) in [
            (n.position_sigma, "noise.position_sigma"),
            (n.heading_sigma, "noise.heading_sigma"),
            (n.speed_sigma, "noise.speed_sigma"),
        ] {
            check(v.is_finite() && v >= 0.0, key, || {
                format!("must be finite and >= 0, got {v}")
            })?;
        }
        positive(self.episode.dt, "episode.dt")?;
        check(
            self.episode.horizon >= 1 && self.episode.horizon <= 1_000_000,
            "episode.horizon",
            || format!("must be in 1..=1000000, got {}", self.episode.horizon),
        )?;
        positive(self.belief.r_max_tracking, "belief.r_max_tracking")?;
        positive(self.belief.r_max_occupancy, "belief.r_max_occupancy")?;
        positive(self.belief.r_max_flow, "belief.r_max_flow")?;
        let f = &self.fixed_cameras;
        let most = crate::scenario::validate::MAX_FIXED_CAMERAS;
        check(f.count <= most, "fixed_cameras.count", || {
            format!("at most {most} cameras, got {}", f.count)
        })?;
        check(f.poses.len() <= most, "fixed_cameras.poses", || {
            format!("at most {most} cameras, got {}", f.poses.len())
        })?;
        check(
            f.headings >= 1 && f.headings <= 64,
            "fixed_cameras.headings",
            || "must be in 1..=64".into(),
        )?;
        positive(f.stride, "fixed_cameras.stride")?;
        for p in &f.poses {
            check(
                p.x.is_finite()
                    && p.y.is_finite()
                    && p.heading.is_finite()
                    && (0.0..=m.width).contains(&p.x)
                    && (0.0..=m.height).contains(&p.y),
                "fixed_cameras.poses",
                || format!("pose {p:?} lies outside the building or is not finite"),
            )?;
        }
        crate::scenario::validate::consistency(self)?;
        crate::scenario::validate::robot_rule(self)?;
        crate::scenario::validate::resources(self)?;
        Ok(())
    }

    /// The runtime's belief configuration.
    pub fn belief_config(&self) -> cisense_runtime::BeliefConfig {
        cisense_runtime::BeliefConfig {
            r_max_tracking: self.belief.r_max_tracking as f32,
            r_max_occupancy: self.belief.r_max_occupancy as f32,
            r_max_flow: self.belief.r_max_flow as f32,
        }
    }

    /// The runtime's frame limits for this scenario.
    pub fn frame_limits(&self) -> cisense_runtime::FrameLimits {
        cisense_runtime::FrameLimits {
            width: self.map.width as f32,
            height: self.map.height as f32,
            margin: (4.0 * self.noise.position_sigma + 1.0) as f32,
            max_robot_speed: self.robots.max_speed as f32,
            max_human_speed: (self.humans.speed[1] + 6.0 * self.noise.speed_sigma + 1.0) as f32,
            lidar_range: self.lidar.range as f32,
            humans: self.humans.count as u16,
            robots: self.robots.count.max(1) as u8,
            max_abs_heading: cisense_runtime::FrameLimits::DEFAULT.max_abs_heading,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_is_the_default() {
        let text = include_str!("../../../scenarios/default.toml");
        let s = Scenario::from_toml(text, "default.toml").unwrap();
        assert_eq!(s, Scenario::default());
    }

    #[test]
    fn round_trip() {
        let s = Scenario::default();
        assert_eq!(Scenario::from_toml(&s.to_toml(), "x").unwrap(), s);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Scenario::from_toml("[humans]\ncout = 3\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("cout"), "{e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Scenario::from_toml("[camera]\nrange = \"far\"\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("range"), "{e}");
    }

    #[test]
    fn out_of_range_is_named() {
        for (text, key) in [
            ("[humans]\nspeed = [1.4, 1.0]\n", "humans.speed"),
            ("[map]\ncell = 5.0\n", "map.cell"),
            ("[camera]\nfov_deg = -1.0\n", "camera.fov_deg"),
            ("[robots]\ncount = 11\n", "robots.count"),
            ("[humans]\ncount = 33\n", "humans.count"),
            ("[lidar]\nrays = 8\n", "lidar.rays"),
            ("[map]\nzones = 13\n", "map.zones"),
            ("[noise]\nposition_sigma = nan\n", "noise.position_sigma"),
        ] {
            match Scenario::from_toml(text, "f.toml") {
                Err(ScenarioError::Invalid { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("{text}: expected Invalid({key}), got {other:?}"),
            }
        }
    }
}

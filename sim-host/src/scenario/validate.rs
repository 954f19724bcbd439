//! The checks of a scenario beyond each key's own range (called by [`Scenario::validate`]):
//!
//! * **The robot's rule.** The episode limits and reward clipping a robot receives in its
//!   wire `Reset` are checked with the runtime's own rule ([`cisense_runtime::wire::check`]),
//!   as the `f32` values the robot will hold, so a scenario that runs in process is never one a
//!   robot rejects (`belief.r_max_tracking = 1e300` is finite in `f64`, infinite in `f32`).
//! * **Consistency.** Values that each lie in range but cannot build a world together (rooms
//!   wider than the building, a robot wider than a corridor, …) are refused naming the key,
//!   before the map generator or the belief fails with a message that does not.
//! * **Resources.** Memory and work are estimated from the map size, rooms, goals and camera
//!   *before* anything is allocated ([`Resources::estimate`]) and refused above
//!   [`MEMORY_BUDGET`] / [`WORK_BUDGET`], naming the key and the estimate. The estimate is for
//!   the costliest method (a scenario is shared by every method of an evaluation): the route
//!   cache, WS's goal fields, MCPP's coarse all-pairs table and FC's greedy placement.
use super::{Scenario, ScenarioError};
use cisense_runtime::wire::check::{check_belief_config, check_limits, ResetField};
use serde::{Deserialize, Deserializer};

/// Largest memory a scenario may need, bytes (4 GiB: "a few GiB" on any workstation).
pub const MEMORY_BUDGET: u64 = 4 << 30;
/// Largest precomputation work a scenario may need, in elementary steps (cell visits,
/// occlusion samples, relaxations); ≈ a few minutes on one core.
pub const WORK_BUDGET: u64 = 200_000_000_000;
/// Largest scenario file, bytes, checked before it is parsed (the default is < 4 KiB; a
/// million `[[fixed_cameras.poses]]` would be tens of MB).
pub const MAX_FILE_BYTES: usize = 1 << 20;
/// Most fixed cameras (explicit poses or a greedy count).
pub const MAX_FIXED_CAMERAS: usize = 64;

fn invalid(key: &'static str, message: String) -> ScenarioError {
    ScenarioError::Invalid { key, message }
}

/// The scenario key behind each field of the robot's `Reset`.
fn key_of(f: ResetField) -> &'static str {
    match f {
        ResetField::Width => "map.width",
        ResetField::Height => "map.height",
        ResetField::Margin => "noise.position_sigma",
        ResetField::MaxRobotSpeed => "robots.max_speed",
        ResetField::MaxHumanSpeed => "humans.speed",
        ResetField::LidarRange => "lidar.range",
        ResetField::MaxAbsHeading => "robots.turn_rates",
        ResetField::Robots => "robots.count",
        ResetField::Humans => "humans.count",
        ResetField::RMaxTracking => "belief.r_max_tracking",
        ResetField::RMaxOccupancy => "belief.r_max_occupancy",
        ResetField::RMaxFlow => "belief.r_max_flow",
    }
}

/// The robot's rule on what this scenario sends in a `Reset`.
pub fn robot_rule(s: &Scenario) -> Result<(), ScenarioError> {
    let limits = s.frame_limits();
    let config = s.belief_config();
    check_limits(&limits)
        .and_then(|()| check_belief_config(&config))
        .map_err(|f| {
            invalid(
                key_of(f),
                format!(
                    "a robot rejects this scenario's Reset: {f} (sent as {limits:?}, {config:?})"
                ),
            )
        })
}

fn at_most(v: f64, max: f64, key: &'static str) -> Result<(), ScenarioError> {
    if v <= max {
        Ok(())
    } else {
        Err(invalid(key, format!("must be at most {max}, got {v}")))
    }
}

/// Values in range one by one that cannot make a world together, and physical caps that keep
/// every product of them finite.
pub fn consistency(s: &Scenario) -> Result<(), ScenarioError> {
    let m = &s.map;
    let inner_w = m.width - 2.0 * m.wall;
    let inner_h = m.height - 2.0 * m.wall;
    if m.room_width[1] > inner_w {
        return Err(invalid(
            "map.room_width",
            format!(
                "largest room width {} does not fit in the building ({} m wide with {} m walls)",
                m.room_width[1], m.width, m.wall
            ),
        ));
    }
    if m.room_height[1] > inner_h {
        return Err(invalid(
            "map.room_height",
            format!(
                "largest room height {} does not fit in the building ({} m high with {} m walls)",
                m.room_height[1], m.height, m.wall
            ),
        ));
    }
    let rects = cisense_runtime::config::MAX_ZONE_RECTS;
    if m.rooms > rects {
        return Err(invalid(
            "map.rooms",
            format!(
                "must be at most the runtime's MAX_ZONE_RECTS ({rects}: one zone rectangle per room), got {}",
                m.rooms
            ),
        ));
    }
    let need = m.zones as f64 * (m.room_width[0] + m.wall) * (m.room_height[0] + m.wall);
    if need > m.width * m.height {
        return Err(invalid(
            "map.zones",
            format!(
                "{} separate zones of at least {} × {} m rooms with {} m walls need {need:.0} m², the building has {:.0} m²",
                m.zones,
                m.room_width[0],
                m.room_height[0],
                m.wall,
                m.width * m.height
            ),
        ));
    }
    let smallest_room = m.room_width[0].min(m.room_height[0]);
    if m.cell * 4.0 > smallest_room {
        return Err(invalid(
            "map.cell",
            format!(
                "{} m cells leave fewer than 4 cells across the smallest room ({smallest_room} m)",
                m.cell
            ),
        ));
    }
    if m.corridor_width + 2.0 * m.cell > smallest_room {
        return Err(invalid(
            "map.corridor_width",
            format!(
                "must be at most the smallest room side less two cells ({} m), got {}",
                smallest_room - 2.0 * m.cell,
                m.corridor_width
            ),
        ));
    }
    if m.corridor_width < 2.0 * m.cell {
        return Err(invalid(
            "map.corridor_width",
            format!(
                "must be at least two cells (2 × map.cell = {} m), got {}",
                2.0 * m.cell,
                m.corridor_width
            ),
        ));
    }
    at_most(m.wall, 0.25 * m.width.min(m.height), "map.wall")?;
    let h = &s.humans;
    at_most(h.speed[1], 20.0, "humans.speed")?;
    at_most(h.dwell_median, 1e6, "humans.dwell_median")?;
    at_most(h.dwell_sigma, 10.0, "humans.dwell_sigma")?;
    at_most(h.dwell_scale, 1e3, "humans.dwell_scale")?;
    at_most(
        h.transition_concentration,
        1e6,
        "humans.transition_concentration",
    )?;
    at_most(h.skew_factor, 1e6, "humans.skew_factor")?;
    at_most(h.lookahead, m.width.max(m.height), "humans.lookahead")?;
    if 2.0 * h.wall_buffer >= m.corridor_width {
        return Err(invalid(
            "humans.wall_buffer",
            format!(
                "must be below half the corridor width ({} m), got {}",
                0.5 * m.corridor_width,
                h.wall_buffer
            ),
        ));
    }
    check_count(h.goals_per_room, 1000, "humans.goals_per_room")?;
    let r = &s.robots;
    at_most(r.max_speed, 100.0, "robots.max_speed")?;
    at_most(r.max_accel, 1000.0, "robots.max_accel")?;
    if 2.0 * r.radius >= m.corridor_width {
        return Err(invalid(
            "robots.radius",
            format!(
                "must be below half the corridor width ({} m), got {}",
                0.5 * m.corridor_width,
                r.radius
            ),
        ));
    }
    at_most(s.camera.range, 1000.0, "camera.range")?;
    at_most(s.lidar.range, 1000.0, "lidar.range")?;
    let n = &s.noise;
    at_most(n.position_sigma, 100.0, "noise.position_sigma")?;
    at_most(n.heading_sigma, 100.0, "noise.heading_sigma")?;
    at_most(n.speed_sigma, 100.0, "noise.speed_sigma")?;
    at_most(s.episode.dt, 60.0, "episode.dt")?;
    Ok(())
}

fn check_count(v: usize, max: usize, key: &'static str) -> Result<(), ScenarioError> {
    if v <= max {
        Ok(())
    } else {
        Err(invalid(key, format!("must be at most {max}, got {v}")))
    }
}

/// What a scenario's world and planners need, estimated from its keys alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resources {
    /// Occupancy-grid cells.
    pub cells: f64,
    /// Site: grid, wall distances, zone map, per-cell precompute; bytes.
    pub site_bytes: f64,
    /// The humans' route cache: (rooms × goals)² entries plus the paths; bytes.
    pub route_bytes: f64,
    /// Warming the route cache: one A* per entry over the grid; cell visits.
    pub route_work: f64,
    /// WS's distance field per goal point; bytes.
    pub ws_bytes: f64,
    /// MCPP's coarse cells.
    pub coarse_cells: f64,
    /// MCPP: all-pairs table of the coarse cells plus its approach fields; bytes.
    pub mcpp_bytes: f64,
    /// MCPP: Floyd–Warshall over the coarse cells; relaxations.
    pub mcpp_work: f64,
    /// FC's greedy placement: candidate poses.
    pub fc_candidates: f64,
    /// FC: each candidate's visible target set; bytes.
    pub fc_bytes: f64,
    /// FC: visibility tests × occlusion samples.
    pub fc_work: f64,
}

/// Bytes per grid cell of the site (free flag, wall distance, distance-field scratch, zone
/// lookup), a deliberate over-estimate.
const SITE_BYTES_PER_CELL: f64 = 64.0;
/// Bytes per route-cache entry (`OnceLock<Route>`) before its path.
const ROUTE_ENTRY_BYTES: f64 = 48.0;

impl Resources {
    /// Estimates from the scenario's keys (no allocation; every factor is already validated
    /// as finite and positive).
    pub fn estimate(s: &Scenario) -> Resources {
        let m = &s.map;
        let cells = (m.width / m.cell).ceil() * (m.height / m.cell).ceil();
        let goals = m.rooms as f64 * s.humans.goals_per_room as f64;
        let pairs = goals * goals;
        // A route's points: on average about a quarter of the building's perimeter in cells
        // (16 B each). The default building: ≈ 38 MB estimated for site + routes + WS, 37 MB
        // peak RSS measured for `eval --methods ws,mcpp,fc --robots 5` (routes warmed).
        let path_points = 0.5 * (m.width + m.height) / m.cell;
        let route_bytes = pairs * (ROUTE_ENTRY_BYTES + 16.0 * path_points);
        let route_work = pairs * cells;
        let ws_bytes = goals * cells * 4.0;
        let size = crate::planners::mcpp::cell_size(s);
        let coarse_cells = (m.width / size).ceil() * (m.height / size).ceil();
        let mcpp_bytes = coarse_cells * coarse_cells * 8.0
            + cisense_runtime::config::MAX_ROBOTS as f64 * cells * 4.0;
        let mcpp_work = coarse_cells * coarse_cells * coarse_cells;
        let f = &s.fixed_cameras;
        let area = m.width * m.height;
        let fc_candidates =
            (area / (f.stride.max(m.cell) * f.stride.max(m.cell))).ceil() * f.headings as f64;
        let targets = area / (crate::planners::fc::TARGET_SPACING.max(m.cell)).powi(2);
        let r = s.camera.range;
        let in_range = (std::f64::consts::PI * r * r / 0.25).min(targets);
        let in_view = in_range * (s.camera.fov_deg / 360.0).min(1.0);
        let fc_bytes = fc_candidates * in_view * 4.0;
        let fc_work = fc_candidates * (in_range + in_view * s.camera.occlusion_samples as f64);
        Resources {
            cells,
            site_bytes: cells * SITE_BYTES_PER_CELL,
            route_bytes,
            route_work,
            ws_bytes,
            coarse_cells,
            mcpp_bytes,
            mcpp_work,
            fc_candidates,
            fc_bytes,
            fc_work,
        }
    }

    /// The largest memory any one method needs (site + routes + its own structures), bytes.
    pub fn peak_bytes(&self) -> f64 {
        self.site_bytes + self.route_bytes + self.ws_bytes.max(self.mcpp_bytes).max(self.fc_bytes)
    }
}

fn gib(b: f64) -> String {
    format!("{:.2} GiB", b / (1u64 << 30) as f64)
}

/// Refuses a scenario whose estimated memory or work is above the budgets, naming the key that
/// drives the largest term and the estimate.
pub fn resources(s: &Scenario) -> Result<Resources, ScenarioError> {
    let e = Resources::estimate(s);
    let mem = MEMORY_BUDGET as f64;
    let work = WORK_BUDGET as f64;
    let over_mem = |what: &str, b: f64| {
        format!(
            "{what} needs about {} (estimated before allocating), above the {} budget",
            gib(b),
            gib(mem)
        )
    };
    let over_work = |what: &str, w: f64| {
        format!("{what} needs about {w:.3e} steps (estimated), above the budget of {work:.1e}")
    };
    if e.site_bytes + e.route_bytes > mem {
        let key = if e.route_bytes > e.site_bytes {
            "humans.goals_per_room"
        } else {
            "map.cell"
        };
        return Err(invalid(
            key,
            over_mem(
                &format!(
                    "the site ({:.3e} cells) and its route cache ((map.rooms × humans.goals_per_room)² = {:.3e} routes)",
                    e.cells,
                    (s.map.rooms as f64 * s.humans.goals_per_room as f64).powi(2)
                ),
                e.site_bytes + e.route_bytes,
            ),
        ));
    }
    if e.route_work > work {
        return Err(invalid(
            "humans.goals_per_room",
            over_work("the route cache (one A* per goal pair)", e.route_work),
        ));
    }
    let base = e.site_bytes + e.route_bytes;
    if base + e.ws_bytes > mem {
        return Err(invalid(
            "map.cell",
            over_mem(
                &format!(
                    "WS's goal fields (map.rooms × humans.goals_per_room × {:.3e} cells × 4 B)",
                    e.cells
                ),
                base + e.ws_bytes,
            ),
        ));
    }
    if base + e.mcpp_bytes > mem {
        return Err(invalid(
            "camera.range",
            over_mem(
                &format!(
                    "MCPP's all-pairs table of {:.3e} coarse cells (side from camera.range, camera.fov_deg, map.cell)",
                    e.coarse_cells
                ),
                base + e.mcpp_bytes,
            ),
        ));
    }
    if e.mcpp_work > work {
        return Err(invalid(
            "camera.range",
            over_work(
                &format!(
                    "MCPP's all-pairs paths over {:.3e} coarse cells",
                    e.coarse_cells
                ),
                e.mcpp_work,
            ),
        ));
    }
    if base + e.fc_bytes > mem {
        return Err(invalid(
            "camera.range",
            over_mem(
                &format!(
                    "FC's greedy placement ({:.3e} candidates from fixed_cameras.stride and .headings, each with its visible targets)",
                    e.fc_candidates
                ),
                base + e.fc_bytes,
            ),
        ));
    }
    if e.fc_work > work {
        return Err(invalid(
            "camera.occlusion_samples",
            over_work(
                &format!(
                    "FC's greedy placement ({:.3e} candidates × targets in camera.range × camera.occlusion_samples)",
                    e.fc_candidates
                ),
                e.fc_work,
            ),
        ));
    }
    Ok(e)
}

/// Deserialises a fixed-size array, refusing extra (or missing) elements instead of dropping
/// them (`room_width = [10, 12, 99]`).
pub fn exact<'de, D, const N: usize>(d: D) -> Result<[f64; N], D::Error>
where
    D: Deserializer<'de>,
{
    let v: Vec<f64> = Vec::deserialize(d)?;
    let n = v.len();
    <[f64; N]>::try_from(v).map_err(|_| {
        serde::de::Error::custom(format!("expected exactly {N} numbers, got {n} elements"))
    })
}

/// Deserialises `fixed_cameras.poses`, refusing more than [`MAX_FIXED_CAMERAS`] while reading
/// (the file size bound, [`MAX_FILE_BYTES`], has already kept the document small).
pub fn capped_poses<'de, D>(d: D) -> Result<Vec<super::CameraPose>, D::Error>
where
    D: Deserializer<'de>,
{
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Vec<super::CameraPose>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "at most {MAX_FIXED_CAMERAS} camera poses")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(p) = seq.next_element()? {
                if out.len() == MAX_FIXED_CAMERAS {
                    return Err(serde::de::Error::custom(format!(
                        "more than {MAX_FIXED_CAMERAS} poses"
                    )));
                }
                out.push(p);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(V)
}

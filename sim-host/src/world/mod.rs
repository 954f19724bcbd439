//! The world: humans, robots, fixed cameras and sensors as plain typed collections, advanced by
//! one explicit [`World::step`].
//!
//! ## Contract
//!
//! ```text
//! let site = Site::generate(&scenario)?;                       // once per map (Arc, shared)
//! let mut world = World::new(&scenario, site, seed, fixed)?;   // once per episode
//! let out0 = world.observe();                                  // step 0: frames + truth
//! let out1 = world.step(&commands);                            // commands[i] for robot i
//! ```
//!
//! * `World::step(&[Command])` takes one command per robot (`scenario.robots.count`, 0 allowed:
//!   fixed cameras only). It moves the robots (kinematics of `crate::robots`, using the state
//!   *before* the step), then the humans (`crate::humans`), then senses, and returns the
//!   [`StepOutput`] of step `t + 1`. The output lives in the world and is overwritten in place
//!   by the next step (no per-step allocation).
//! * [`StepOutput::frames`]: one runtime [`Frame`] per robot — exact ego pose and speed
//!   (`f32`), 16 LiDAR ranges, and one noisy [`Detection`] per visible human (`id` = human
//!   index), positions in the building frame. Every frame passes
//!   [`Frame::validate`] against `scenario.frame_limits()` (noise is clamped into it,
//!   `crate::sensors::noise`).
//! * [`StepOutput::fixed`]: the same for each fixed camera (same `Camera`, same noise), its
//!   detections only. [`StepOutput::team`] is every detection of the step in one list (robots
//!   in index order, then fixed cameras) — what the team belief is fed.
//! * [`StepOutput::truth`]: true human positions, headings and speeds, which sensors saw
//!   each human, and the true robot states (a human's zone is looked up once, by the episode's
//!   `GroundTruth`: `human_zones`).
//!
//! ## Randomness
//!
//! The map is `scenario.map.seed`'s (in the site). An episode's streams derive from `seed`:
//! `"humans"` (one substream per human), `"robots.start"`, `"noise"`. The same
//! (scenario, seed, fixed cameras, commands) give the same outputs bit for bit.
pub mod site;

pub use site::{Site, WorldError};

use crate::humans::chain::{u01, uniform};
use crate::humans::Humans;
use crate::map::Map;
use crate::math;
use crate::robots::{Command, Kinematics, RobotState};
use crate::scenario::rng::{stream, Rng};
use crate::scenario::Scenario;
use crate::sensors::camera::{Camera, Pose};
use crate::sensors::lidar::Lidar;
use crate::sensors::noise::Noise;
use cisense_runtime::config::MAX_HUMANS;
use cisense_runtime::{Detection, Frame, FrameLimits, TeamBelief};
use std::sync::Arc;

/// What a planner is told (`Planner::reset`) once per episode.
pub struct EpisodeContext<'a> {
    /// The building.
    pub map: &'a Map,
    /// Everything precomputed for the map (goal points, routes, zones).
    pub site: &'a Site,
    /// The world's scenario (robot count, limits, sensors).
    pub scenario: &'a Scenario,
    /// Initial robot states.
    pub robots: &'a [RobotState],
    /// Fixed camera poses of this world.
    pub fixed_cameras: &'a [Pose],
    /// The episode seed.
    pub seed: u64,
    /// The team belief's prior before step 0's detections (what every robot's belief starts
    /// from: the scenario's `belief.initial`).
    pub initial_belief: &'a [[f32; 2]],
}

/// What a planner sees at one step (`Planner::act`).
pub struct Observation<'a> {
    /// Step number `t`.
    pub step: u32,
    /// One frame per robot (ego pose, LiDAR, noisy detections).
    pub frames: &'a [Frame],
    /// True robot states (for centralised planners).
    pub robots: &'a [RobotState],
    /// The building.
    pub map: &'a Map,
    /// The world's scenario.
    pub scenario: &'a Scenario,
    /// The team belief after this step's detections: the robots' shared belief (every robot
    /// fuses the team's detections in robot order), the one evaluation scores.
    pub belief: &'a TeamBelief,
    /// The team belief before this step's detections (`b_{t−1}`; at step 0 the prior): what a
    /// robot holds when it observes step t, before the team's messages of t have arrived.
    pub prior: &'a TeamBelief,
}

/// The true state of one human at a step.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize)]
pub struct HumanTruth {
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading, radians.
    pub heading: f64,
    /// Speed, m/s.
    pub speed: f64,
}

/// Ground truth of one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Truth {
    /// Humans in id order.
    pub humans: Vec<HumanTruth>,
    /// The same positions as `f32` pairs (what `cisense_runtime::metrics::GroundTruth` takes).
    pub positions: Vec<[f32; 2]>,
    /// Per human, which sensors saw it: bit `i` = robot `i`, bit `robots + c` = fixed camera c.
    pub seen_by: Vec<u128>,
    /// Robot states in index order.
    pub robots: Vec<RobotState>,
}

impl Truth {
    /// Whether any sensor saw human `j`.
    pub fn visible(&self, j: usize) -> bool {
        self.seen_by.get(j).is_some_and(|&b| b != 0)
    }
}

/// What one step produces (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutput {
    /// Step number (0 for [`World::observe`] after [`World::new`]).
    pub step: u32,
    /// One frame per robot.
    pub frames: Vec<Frame>,
    /// Per fixed camera, its detections.
    pub fixed: Vec<heapless::Vec<Detection, MAX_HUMANS>>,
    /// Every detection of the step (robots in order, then fixed cameras).
    pub team: Vec<Detection>,
    /// Ground truth.
    pub truth: Truth,
}

/// One simulated episode's world.
#[derive(Clone, Debug)]
pub struct World {
    site: Arc<Site>,
    scenario: Scenario,
    seed: u64,
    kinematics: Kinematics,
    camera: Camera,
    lidar: Lidar,
    noise: Noise,
    limits: FrameLimits,
    noise_rng: Rng,
    humans: Humans,
    robots: Vec<RobotState>,
    fixed_cameras: Vec<Pose>,
    out: StepOutput,
    initial_belief: Vec<[f32; 2]>,
}

/// Least distance between robot starts, metres (relaxed if the map is too crowded).
const START_SEPARATION: f64 = 1.0;

impl World {
    /// A world for episode `seed` on `site` with `scenario.robots.count` robots and the given
    /// fixed cameras.
    pub fn new(
        scenario: &Scenario,
        site: Arc<Site>,
        seed: u64,
        fixed_cameras: Vec<Pose>,
    ) -> Result<World, WorldError> {
        site.check(scenario)?;
        if let Some(i) = fixed_cameras
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()))
        {
            return Err(WorldError::FixedCamera(i));
        }
        let limits = scenario.frame_limits();
        let kinematics = Kinematics::new(&scenario.robots, scenario.episode.dt);
        let robots = start_poses(&site, scenario, seed)?;
        let humans = Humans::new(&site.humans, &scenario.humans, seed);
        let n = robots.len();
        let m = humans.len();
        let out = StepOutput {
            step: 0,
            frames: (0..n)
                .map(|i| Frame {
                    robot: i as u8,
                    ..Frame::default()
                })
                .collect(),
            fixed: vec![heapless::Vec::new(); fixed_cameras.len()],
            team: Vec::with_capacity(m * (n + fixed_cameras.len())),
            truth: Truth {
                humans: vec![HumanTruth::default(); m],
                positions: vec![[0.0; 2]; m],
                seen_by: vec![0; m],
                robots: robots.clone(),
            },
        };
        let mut w = World {
            camera: Camera::new(&scenario.camera),
            lidar: Lidar::new(&scenario.lidar),
            noise: Noise::new(&scenario.noise, limits),
            limits,
            noise_rng: stream(seed, "noise"),
            kinematics,
            scenario: scenario.clone(),
            seed,
            humans,
            robots,
            fixed_cameras,
            out,
            site,
            initial_belief: Vec::new(),
        };
        w.sense();
        w.initial_belief = w.prior();
        Ok(w)
    }

    /// What a planner's [`Planner::reset`](crate::planners::Planner::reset) sees at this
    /// episode's start (the one place it is assembled).
    pub fn episode_context(&self) -> EpisodeContext<'_> {
        EpisodeContext {
            map: &self.site.map,
            site: &self.site,
            scenario: &self.scenario,
            robots: &self.robots,
            fixed_cameras: &self.fixed_cameras,
            seed: self.seed,
            initial_belief: &self.initial_belief,
        }
    }

    /// What a planner's [`Planner::act`](crate::planners::Planner::act) sees at the latest
    /// step.
    pub fn observation<'a>(
        &'a self,
        belief: &'a TeamBelief,
        prior: &'a TeamBelief,
    ) -> Observation<'a> {
        let out = self.observe();
        Observation {
            step: out.step,
            frames: &out.frames,
            robots: &out.truth.robots,
            map: &self.site.map,
            scenario: &self.scenario,
            belief,
            prior,
        }
    }

    /// The latest output (step 0 right after [`World::new`]).
    pub fn observe(&self) -> &StepOutput {
        &self.out
    }

    /// Advances one step under one command per robot (missing commands mean
    /// [`Command::STILL`], extra ones are ignored) and returns the new output.
    pub fn step(&mut self, commands: &[Command]) -> &StepOutput {
        let grid = &self.site.map.grid;
        for (i, r) in self.robots.iter_mut().enumerate() {
            let c = commands.get(i).unwrap_or(&Command::STILL);
            let (v, d) = self.kinematics.resolve(c);
            self.kinematics.step(r, v, d, grid);
        }
        self.humans
            .step(&self.site.humans, grid, self.scenario.episode.dt);
        self.out.step += 1;
        self.sense();
        &self.out
    }

    fn sense(&mut self) {
        let grid = &self.site.map.grid;
        let out = &mut self.out;
        let step = out.step;
        // Truth first (positions are what the cameras look at).
        for ((t, p), h) in out
            .truth
            .humans
            .iter_mut()
            .zip(out.truth.positions.iter_mut())
            .zip(&self.humans.humans)
        {
            let (xf, yf) = (h.x as f32, h.y as f32);
            *t = HumanTruth {
                x: h.x,
                y: h.y,
                heading: h.heading,
                speed: h.speed,
            };
            *p = [xf, yf];
        }
        out.truth.seen_by.fill(0);
        out.truth.robots.clone_from(&self.robots);
        out.team.clear();
        let n = self.robots.len();
        let l = &self.limits;
        for (i, (r, f)) in self.robots.iter().zip(out.frames.iter_mut()).enumerate() {
            f.step = step;
            f.x = (r.x as f32).clamp(0.0, l.width);
            f.y = (r.y as f32).clamp(0.0, l.height);
            f.heading = r.theta as f32;
            f.speed = (r.v as f32).clamp(0.0, l.max_robot_speed);
            let pose = r.pose();
            self.lidar.scan(grid, &pose, &mut f.lidar);
            f.detections.clear();
            detect(
                &self.camera,
                &self.noise,
                &mut self.noise_rng,
                grid,
                &pose,
                &out.truth.humans,
                &mut out.truth.seen_by,
                1u128 << i,
                &mut f.detections,
                &mut out.team,
            );
        }
        for (c, (pose, dets)) in self
            .fixed_cameras
            .iter()
            .zip(out.fixed.iter_mut())
            .enumerate()
        {
            dets.clear();
            let bit = if n + c < 128 { 1u128 << (n + c) } else { 0 };
            detect(
                &self.camera,
                &self.noise,
                &mut self.noise_rng,
                grid,
                pose,
                &out.truth.humans,
                &mut out.truth.seen_by,
                bit,
                dets,
                &mut out.team,
            );
        }
    }

    /// The site.
    pub fn site(&self) -> &Arc<Site> {
        &self.site
    }

    /// The world's scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The episode seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// True robot states.
    pub fn robots(&self) -> &[RobotState] {
        &self.robots
    }

    /// The humans (full state, for tests and pictures).
    pub fn humans(&self) -> &Humans {
        &self.humans
    }

    /// Fixed camera poses.
    pub fn fixed_cameras(&self) -> &[Pose] {
        &self.fixed_cameras
    }

    /// The camera model.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The LiDAR model.
    pub fn lidar(&self) -> &Lidar {
        &self.lidar
    }

    /// The kinematic model.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The frame limits every produced frame satisfies.
    pub fn frame_limits(&self) -> &FrameLimits {
        &self.limits
    }

    /// Initial belief positions per `scenario.belief.initial` (the true positions at step 0:
    /// a census, or the building's centre), the prior of every belief of the episode.
    pub fn initial_belief(&self) -> &[[f32; 2]] {
        &self.initial_belief
    }

    fn prior(&self) -> Vec<[f32; 2]> {
        match self.scenario.belief.initial {
            crate::scenario::InitialBelief::Census => self.out.truth.positions.clone(),
            crate::scenario::InitialBelief::Centre => {
                let c = [
                    (0.5 * self.scenario.map.width) as f32,
                    (0.5 * self.scenario.map.height) as f32,
                ];
                vec![c; self.humans.len()]
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn detect<const H: usize>(
    camera: &Camera,
    noise: &Noise,
    rng: &mut Rng,
    grid: &crate::map::Grid,
    pose: &Pose,
    humans: &[HumanTruth],
    seen_by: &mut [u128],
    bit: u128,
    out: &mut heapless::Vec<Detection, H>,
    team: &mut Vec<Detection>,
) {
    let r2 = camera.range * camera.range;
    // Cheap rejection before f_vis (which repeats range and angle exactly, then the K points):
    // out of range, or clearly outside the FoV cone (dot product test with a safety margin,
    // only for FoVs under 180°, where the cone is convex).
    let (sin, cos) = math::sin_cos(pose.theta);
    let cone = camera.half_fov < 0.5 * std::f64::consts::PI - 1e-6;
    let cos2 = math::cos(camera.half_fov).powi(2) * (1.0 - 1e-9);
    for (j, (h, s)) in humans.iter().zip(seen_by.iter_mut()).enumerate() {
        let (dx, dy) = (h.x - pose.x, h.y - pose.y);
        let d2 = dx * dx + dy * dy;
        if d2 > r2 {
            continue;
        }
        if cone && d2 > 1e-12 {
            let dot = dx * cos + dy * sin;
            if dot < 0.0 || dot * dot < cos2 * d2 {
                continue;
            }
        }
        if !camera.sees(grid, pose, (h.x, h.y)) {
            continue;
        }
        let d = noise.detect(rng, j as u16, h.x, h.y, h.heading, h.speed);
        if out.push(d).is_ok() {
            team.push(d);
            *s |= bit;
        }
    }
}

fn start_poses(site: &Site, s: &Scenario, seed: u64) -> Result<Vec<RobotState>, WorldError> {
    let g = &site.map.grid;
    let clearance = s.robots.radius + g.cell;
    let cells: Vec<usize> = (0..g.nx * g.ny)
        .filter(|&i| site.humans.region[i] && g.wall_distance_at(i) >= clearance)
        .collect();
    if cells.is_empty() && s.robots.count > 0 {
        return Err(WorldError::NoStart);
    }
    let mut rng = stream(seed, "robots.start");
    let mut out: Vec<RobotState> = Vec::with_capacity(s.robots.count);
    for _ in 0..s.robots.count {
        let mut pick = (0.0, 0.0);
        for attempt in 0..1000 {
            let i = cells[((u01(&mut rng) * cells.len() as f64) as usize).min(cells.len() - 1)];
            pick = g.centre(i);
            let ok = out.iter().all(|r| {
                (r.x - pick.0).powi(2) + (r.y - pick.1).powi(2)
                    >= START_SEPARATION * START_SEPARATION
            });
            if ok || attempt == 999 {
                break;
            }
        }
        out.push(RobotState {
            x: pick.0,
            y: pick.1,
            theta: uniform(&mut rng, 0.0, std::f64::consts::TAU),
            v: 0.0,
            contact: false,
        });
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests;

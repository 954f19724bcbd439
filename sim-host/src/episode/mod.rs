//! Episodes: the runner, the scorer, the trace writer ([`trace`]) and the recorder for pictures
//! ([`record`]).
//!
//! ## One episode
//!
//! ```text
//! t = 0:       out₀ = world.observe();  b₀ = TeamBelief(initial);  b₀.update(0, out₀.team)
//! t = 0..T−1:  commands = planner.act(out_t);  out_{t+1} = world.step(commands);
//!              r_{t+1} = b.update(t+1, out_{t+1}.team);  truth.update(t+1, true positions);
//!              e_{t+1} = truth.errors(b)
//! score:       mean of e_t over t = 1..=T;  reward sums over t = 1..=T
//! ```
//!
//! The world, the belief and the truth are one [`Env`] (the same environment the trainer and
//! host-in-the-loop step): the belief is the runtime's [`TeamBelief`] fed with every detection
//! of the team (robots and fixed cameras), the truth the runtime's [`GroundTruth`], and the
//! errors its [`GroundTruth::errors`] — the scorer only averages. The initial belief follows
//! `scenario.belief.initial` ([`World::initial_belief`]). The step-0 detections update the
//! belief (so a robot that starts looking at someone knows it) but step 0 is not scored.
//!
//! The [`EpisodeResult::digest`] is BLAKE3 over every step's frames, fixed-camera detections,
//! truth, belief estimates and rewards, bit for bit: two runs agree on it iff they agree on
//! everything.
pub mod env;
pub mod record;
pub mod trace;

pub use env::{Env, EnvError, Sensing};

use crate::planners::{Command, Planner};
use crate::world::{StepOutput, World};
use cisense_runtime::metrics::{GroundTruth, StepErrors};
use cisense_runtime::{FrameError, StepReward, TeamBelief};
use serde::Serialize;
use std::fmt;

/// Options of [`run_episode`].
#[derive(Clone, Debug, Default)]
pub struct EpisodeOptions {
    /// Steps to run (default: `scenario.episode.horizon`).
    pub steps: Option<u32>,
    /// Skip the per-step `Frame::validate` check (on by default; benchmarks turn it off).
    pub skip_validation: bool,
    /// The seed of the planner's own random streams (`EpisodeContext::seed` as the planner
    /// sees it; default: the episode seed). The reward suite varies it on one fixed episode
    /// seed, so the same humans meet different behaviour.
    pub planner_seed: Option<u64>,
}

/// Why an episode stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum EpisodeError {
    /// The environment failed (world or belief: a simulator defect or a bad scenario).
    Env(EnvError),
    /// A produced frame failed validation (a simulator defect).
    Frame {
        /// Step.
        step: u32,
        /// Robot.
        robot: u8,
        /// What failed.
        error: FrameError,
    },
}

impl fmt::Display for EpisodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Env(e) => write!(f, "{e}"),
            Self::Frame { step, robot, error } => {
                write!(f, "step {step}, robot {robot}: invalid frame: {error}")
            }
        }
    }
}

impl std::error::Error for EpisodeError {}

impl From<EnvError> for EpisodeError {
    fn from(e: EnvError) -> Self {
        EpisodeError::Env(e)
    }
}

/// Reward sums per task.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RewardSums {
    /// Σ tracking reward.
    pub tracking: f64,
    /// Σ occupancy reward.
    pub occupancy: f64,
    /// Σ flow reward.
    pub flow: f64,
}

/// An episode's score and digest.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// Planner name.
    pub planner: String,
    /// Episode seed.
    pub seed: u64,
    /// Steps run, T.
    pub steps: u32,
    /// Mean tracking error over t = 1..=T, metres.
    pub tracking_error: f64,
    /// Mean occupancy error, counts.
    pub occupancy_error: f64,
    /// Mean flow error, counts.
    pub flow_error: f64,
    /// Reward sums over t = 1..=T.
    pub rewards: RewardSums,
    /// BLAKE3 over everything every step produced (hex).
    pub digest: String,
}

/// Averages per-step errors (the scorer; the errors themselves are the runtime's).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Scorer {
    steps: u32,
    tracking: f64,
    occupancy: f64,
    flow: f64,
}

impl Scorer {
    /// Adds one step's errors.
    pub fn add(&mut self, e: &StepErrors) {
        self.steps += 1;
        self.tracking += e.tracking;
        self.occupancy += f64::from(e.occupancy);
        self.flow += f64::from(e.flow);
    }
    /// Steps added.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// Means `(tracking, occupancy, flow)` (0 for no steps).
    pub fn means(&self) -> (f64, f64, f64) {
        if self.steps == 0 {
            return (0.0, 0.0, 0.0);
        }
        let n = f64::from(self.steps);
        (self.tracking / n, self.occupancy / n, self.flow / n)
    }
}

/// Everything an observer sees at one step.
pub struct StepView<'a> {
    /// The world's output of this step.
    pub output: &'a StepOutput,
    /// The commands chosen at this step (applied to go to the next), `None` at the last step.
    pub commands: Option<&'a [Command]>,
    /// The team belief after this step's update.
    pub belief: &'a TeamBelief,
    /// The ground truth of this step.
    pub truth: &'a GroundTruth,
    /// This step's errors.
    pub errors: StepErrors,
    /// This step's rewards (the step-0 update's at step 0, not counted in the sums).
    pub reward: StepReward,
}

/// Runs one episode of `env` from its current step 0 (see the module docs).
pub fn run_episode(
    env: &mut Env,
    planner: &mut dyn Planner,
    opts: &EpisodeOptions,
) -> Result<EpisodeResult, EpisodeError> {
    run_episode_with(env, planner, opts, &mut |_, _| {})
}

/// Runs one episode, calling `observer` at every step `t = 0..=T` (after the planner chose the
/// step's commands, before the environment applies them).
pub fn run_episode_with(
    env: &mut Env,
    planner: &mut dyn Planner,
    opts: &EpisodeOptions,
    observer: &mut dyn FnMut(&World, &StepView),
) -> Result<EpisodeResult, EpisodeError> {
    let steps = opts.steps.unwrap_or(env.horizon());
    let mut ctx = env.episode_context();
    if let Some(seed) = opts.planner_seed {
        ctx.seed = seed;
    }
    planner.reset(&ctx);
    let mut commands = vec![Command::STILL; env.world().robots().len()];
    let mut scorer = Scorer::default();
    let mut sums = RewardSums::default();
    let mut hasher = blake3::Hasher::new();
    hasher.update(b"cisense.episode.v1");
    let mut step_bytes = Vec::new();
    for t in 0..=steps {
        let out = env.output();
        if !opts.skip_validation {
            validate(out, env.world().frame_limits())?;
        }
        digest_step(
            &mut step_bytes,
            out,
            env.truth(),
            env.belief(),
            &env.reward(),
        );
        if step_bytes.len() >= DIGEST_FLUSH {
            hasher.update(&step_bytes);
            step_bytes.clear();
        }
        let last = t == steps;
        if !last {
            commands.fill(Command::STILL);
            planner.act(&env.observation(), &mut commands);
        }
        observer(
            env.world(),
            &StepView {
                output: out,
                commands: (!last).then_some(&commands[..]),
                belief: env.belief(),
                truth: env.truth(),
                errors: env.errors(),
                reward: env.reward(),
            },
        );
        if last {
            break;
        }
        env.step(&commands)?;
        scorer.add(&env.errors());
        let reward = env.reward();
        sums.tracking += f64::from(reward.tracking);
        sums.occupancy += f64::from(reward.occupancy);
        sums.flow += f64::from(reward.flow);
    }
    let (tracking_error, occupancy_error, flow_error) = scorer.means();
    Ok(EpisodeResult {
        planner: planner.name().to_string(),
        seed: env.world().seed(),
        steps,
        tracking_error,
        occupancy_error,
        flow_error,
        rewards: sums,
        digest: hasher.update(&step_bytes).finalize().to_hex().to_string(),
    })
}

fn validate(out: &StepOutput, limits: &cisense_runtime::FrameLimits) -> Result<(), EpisodeError> {
    for f in &out.frames {
        f.validate(limits).map_err(|error| EpisodeError::Frame {
            step: out.step,
            robot: f.robot,
            error,
        })?;
    }
    for (c, dets) in out.fixed.iter().enumerate() {
        for (i, d) in dets.iter().enumerate() {
            d.validate(limits, i as u8)
                .map_err(|error| EpisodeError::Frame {
                    step: out.step,
                    robot: u8::MAX - c as u8,
                    error,
                })?;
        }
    }
    Ok(())
}

/// Bytes of digest input gathered before they are hashed: BLAKE3 hashes many 1 KiB chunks at
/// once with SIMD, one step's kilobyte or so one block at a time. The digest is of the byte
/// stream, however it is split.
const DIGEST_FLUSH: usize = 64 * 1024;

/// Appends one step's digest bytes to `h` (the same byte stream as hashing each field, without
/// a hasher call per field).
fn digest_step(
    h: &mut Vec<u8>,
    out: &StepOutput,
    truth: &GroundTruth,
    b: &TeamBelief,
    r: &StepReward,
) {
    h.extend_from_slice(&out.step.to_le_bytes());
    let det = |h: &mut Vec<u8>, d: &cisense_runtime::Detection| {
        h.extend_from_slice(&d.id.to_le_bytes());
        for v in [d.x, d.y, d.heading, d.speed] {
            h.extend_from_slice(&v.to_le_bytes());
        }
    };
    for f in &out.frames {
        h.extend_from_slice(&[f.robot]);
        for v in [f.x, f.y, f.heading, f.speed] {
            h.extend_from_slice(&v.to_le_bytes());
        }
        for v in &f.lidar {
            h.extend_from_slice(&v.to_le_bytes());
        }
        h.extend_from_slice(&(f.detections.len() as u32).to_le_bytes());
        for d in &f.detections {
            det(h, d);
        }
    }
    for dets in &out.fixed {
        h.extend_from_slice(&(dets.len() as u32).to_le_bytes());
        for d in dets {
            det(h, d);
        }
    }
    let zones = truth.human_zones();
    for ((t, s), z) in out.truth.humans.iter().zip(&out.truth.seen_by).zip(zones) {
        for v in [t.x, t.y, t.heading, t.speed] {
            h.extend_from_slice(&v.to_le_bytes());
        }
        h.extend_from_slice(&[z.unwrap_or(u8::MAX)]);
        h.extend_from_slice(&s.to_le_bytes());
    }
    for r in &out.truth.robots {
        for v in [r.x, r.y, r.theta, r.v] {
            h.extend_from_slice(&v.to_le_bytes());
        }
    }
    for p in b.positions() {
        h.extend_from_slice(&p[0].to_le_bytes());
        h.extend_from_slice(&p[1].to_le_bytes());
    }
    for c in b.occupancy() {
        h.extend_from_slice(&c.to_le_bytes());
    }
    for row in b.flow().counts() {
        for c in row {
            h.extend_from_slice(&c.to_le_bytes());
        }
    }
    for v in [r.tracking, r.occupancy, r.flow] {
        h.extend_from_slice(&v.to_le_bytes());
    }
}

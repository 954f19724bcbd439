//! Host-in-the-loop: every robot's policy (and the team belief) behind a [`Transport`].
//!
//! ## The layers
//!
//! * **The transport** ([`Transport`]): the robot-side requests of the wire protocol
//!   (`cisense_runtime::wire`) as typed calls — `reset`, `observe`, `act`, `belief`,
//!   `shutdown` — each answered with a typed value or a [`HilError`] that names the robot, the
//!   step and the request. Three implementations:
//!   * [`InProcess`] — the runtime's [`Policy`](cisense_runtime::policy::Policy) per robot and a
//!     [`TeamBelief`](cisense_runtime::TeamBelief), called directly, no bytes (a check of the
//!     HIL plumbing without processes: `cisense hil --target inprocess`);
//!   * [`StreamTransport::child_process`] — the `cisense-robot` program (a std program
//!     around the runtime's wire [`Node`](cisense_runtime::wire::node::Node)), COBS + CRC-32
//!     frames over its stdin/stdout;
//!   * [`StreamTransport::qemu`] — `qemu-system-arm -machine mps2-an386` running the
//!     firmware's `serve` mode, the same frames over its emulated UART0 (`-serial stdio`).
//!
//!   Both byte-stream transports share one implementation ([`stream`]): a writer on the
//!   child's stdin, a reader thread that turns its stdout into decoded responses on a channel,
//!   and a receive with a deadline, so a hung robot becomes [`HilError::Timeout`], a dead one
//!   [`HilError::Dead`] and a garbled or truncated frame [`HilError::Wire`].
//! * **The planner** ([`HilPlanner`]): the MARL two-phase step (every robot `observe`s → the
//!   team's messages; every robot `act`s on them) through a transport, recording each step's
//!   messages and actions. The `Act`s carry the team's messages, detections included, so the
//!   robots fuse their shared belief themselves; the episode runner's observer then sends each
//!   step's team detections through the transport's `belief`, which answers the robots' belief
//!   of that step (the robot checks the detections are those it fused; the last step, with no
//!   `Act`, is fused from them) and is compared with the host's `Env::belief()` bit for bit
//!   ([`TransportedRun::belief_divergence`]). Fixed cameras send no messages, so a scenario
//!   with them is refused ([`run_transported`]).
//! * **The reference** ([`run_reference`]): the policy exactly as `cisense eval` runs it — the
//!   one `MarlPlanner` and the environment's own team belief — with each step recorded.
//! * **The comparison** ([`compare`], [`run_hil`]): the in-process reference and the
//!   transported run side by side, step by step — messages (every bit of `h_ego`), actions,
//!   belief estimates (position bits, last-seen steps, occupancy, flow, reward bits) — with the
//!   first divergence and the round-trip time of each request.
//!
//! ## Faults
//!
//! After the first transport error the planner stops calling the transport (the world goes on
//! with "stand still" commands) and the run returns that error: nothing a failed transport
//! produced is ever reported as a result.
//!
//! ## Addressing
//!
//! By default one process serves the whole team ([`stream::Routing::Team`]: one
//! `Reset { robot: TEAM }`, `Observe` routed by the frame's robot, `Act` by its first message,
//! which the transport puts first), as the firmware emulates a team's computers in one
//! emulator; requests are then strictly one at a time, so each round trip is timed alone.
//! [`stream::Routing::PerRobot`] starts one process per robot (`Reset.robot = i`) and sends
//! each phase to every robot before reading the answers. The team belief is asked of robot 0's
//! process.
pub mod board;
pub mod inprocess;
mod reap;
pub mod robot;
pub mod stream;

pub use inprocess::InProcess;
pub use stream::{StreamTransport, TransportConfig};

use crate::episode::{run_episode_with, Env, EpisodeError, EpisodeOptions, EpisodeResult, Sensing};
use crate::planners::marl::{Acting, MarlModel, MarlPlanner, PolicyWeights};
use crate::planners::{Command, EpisodeContext, Observation, Planner};
use crate::scenario::Scenario;
use crate::world::{Site, World};
use cisense_runtime::config::MAX_HUMANS;
use cisense_runtime::shield::Shield;
use cisense_runtime::wire::{BeliefEstimates, DecodeError, ErrorReply, Reset, PROTOCOL_VERSION};
use cisense_runtime::{Action, Detection, Frame, Message};
use serde::Serialize;
use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Which request was in flight.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Op {
    /// `Reset` → `Ready`.
    Reset,
    /// `Observe` → `Message`.
    Observe,
    /// `Act` → `Action`.
    Act,
    /// `Belief` → `BeliefEstimates`.
    Belief,
    /// `Shutdown` → `Stats`.
    Shutdown,
    /// `Shield` (one chunk of the wall map) → `ShieldAck`.
    Shield,
}

impl fmt::Display for Op {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Op::Reset => "reset",
            Op::Observe => "observe",
            Op::Act => "act",
            Op::Belief => "belief",
            Op::Shutdown => "shutdown",
            Op::Shield => "shield",
        })
    }
}

/// Why a transport call failed. Every variant names the robot, the step and the request.
#[derive(Clone, Debug, PartialEq)]
pub enum HilError {
    /// No response within the timeout (the robot was killed).
    Timeout {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// The timeout.
        after: Duration,
    },
    /// The robot's process ended (or closed its output) before answering.
    Dead {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// Exit status as text (`exit status: 3`, `signal: 9`, `still running`).
        status: String,
        /// The last lines the process wrote on stderr.
        stderr: String,
    },
    /// The bytes that came back are not a valid frame (garbled, truncated, CRC, postcard).
    Wire {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// What the decoder said.
        error: DecodeError,
    },
    /// The robot answered with `Response::Error`.
    Rejected {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// Its error reply.
        reply: ErrorReply,
    },
    /// A well-formed response that does not answer the request (wrong kind, robot or step,
    /// or a robot without a policy).
    Unexpected {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// What was wrong.
        what: String,
    },
    /// The request could not be sent: encoding (capacity) or a broken pipe.
    Send {
        /// Robot.
        robot: u8,
        /// Step of the request.
        step: u32,
        /// Request.
        op: Op,
        /// What failed.
        what: String,
    },
    /// The transport could not be started (spawn failed, bad blob, bad setup).
    Setup(String),
}

impl HilError {
    /// `(robot, step)` of the failed request (`None` for [`HilError::Setup`]).
    pub fn at(&self) -> Option<(u8, u32)> {
        match self {
            Self::Timeout { robot, step, .. }
            | Self::Dead { robot, step, .. }
            | Self::Wire { robot, step, .. }
            | Self::Rejected { robot, step, .. }
            | Self::Unexpected { robot, step, .. }
            | Self::Send { robot, step, .. } => Some((*robot, *step)),
            Self::Setup(_) => None,
        }
    }
}

impl fmt::Display for HilError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Timeout {
                robot,
                step,
                op,
                after,
            } => write!(
                f,
                "robot {robot}, step {step}, {op}: no response within {} ms (robot killed)",
                after.as_millis()
            ),
            Self::Dead {
                robot,
                step,
                op,
                status,
                stderr,
            } => {
                write!(
                    f,
                    "robot {robot}, step {step}, {op}: robot process died ({status})"
                )?;
                if !stderr.trim().is_empty() {
                    write!(f, "; its stderr ends: {}", stderr.trim())?;
                }
                Ok(())
            }
            Self::Wire {
                robot,
                step,
                op,
                error,
            } => write!(
                f,
                "robot {robot}, step {step}, {op}: bad frame from the robot: {error}"
            ),
            Self::Rejected {
                robot,
                step,
                op,
                reply,
            } => write!(
                f,
                "robot {robot}, step {step}, {op}: robot rejected the request: {:?} (detail 0x{:08x})",
                reply.class, reply.detail
            ),
            Self::Unexpected {
                robot,
                step,
                op,
                what,
            } => write!(f, "robot {robot}, step {step}, {op}: unexpected response: {what}"),
            Self::Send {
                robot,
                step,
                op,
                what,
            } => write!(f, "robot {robot}, step {step}, {op}: cannot send: {what}"),
            Self::Setup(why) => write!(f, "transport setup: {why}"),
        }
    }
}

impl std::error::Error for HilError {}

/// The robot side of one episode, request by request.
///
/// `reset` starts an episode for robots `0..robots` (one `Reset` each, `reset.robot` set to
/// the robot's index). `observe`/`act` are the policy's two phases, `belief` folds the team's
/// detections into the belief (robot 0's). The `*_team` methods do one phase for the whole
/// team; byte-stream transports override them to have all robots compute at once.
pub trait Transport: Send {
    /// Short name (`inprocess`, `process`, `qemu`).
    fn name(&self) -> &str;
    /// Starts an episode; with `shield`, also sends the wall shield's map (in
    /// [`ShieldChunk`]s, after the `Reset`) so the robots act behind it.
    fn reset(&mut self, robots: u8, reset: &Reset, shield: Option<&Shield>)
        -> Result<(), HilError>;
    /// Phase one for `robot`: its frame → its message.
    fn observe(&mut self, robot: u8, frame: &Frame) -> Result<Message, HilError>;
    /// Phase two for `robot`: the team's messages of `step` → its action.
    fn act(&mut self, robot: u8, step: u32, messages: &[Message]) -> Result<Action, HilError>;
    /// The team's detections of `step` → the belief's estimates.
    fn belief(&mut self, step: u32, detections: &[Detection]) -> Result<BeliefEstimates, HilError>;
    /// Ends the episode (robot processes exit).
    fn shutdown(&mut self) -> Result<(), HilError> {
        Ok(())
    }
    /// Round-trip times of every request so far, microseconds (empty in process).
    fn rtts_us(&self) -> &[u32] {
        &[]
    }
    /// The request kind of each entry of [`Self::rtts_us`].
    fn rtt_ops(&self) -> &[Op] {
        &[]
    }
    /// Phase one for the whole team (`frames[i]` is robot `i`'s).
    fn observe_team(&mut self, frames: &[Frame]) -> Result<Vec<Message>, HilError> {
        frames
            .iter()
            .enumerate()
            .map(|(i, f)| self.observe(i as u8, f))
            .collect()
    }
    /// Phase two for the whole team.
    fn act_team(&mut self, step: u32, messages: &[Message]) -> Result<Vec<Action>, HilError> {
        (0..messages.len())
            .map(|i| self.act(i as u8, step, messages))
            .collect()
    }
}

/// The `Reset` template of an episode (robot 0; transports set `robot`).
pub fn reset_for(world: &World) -> Result<Reset, HilError> {
    let site = world.site();
    let zm = &site.zone_map;
    let mut rects = heapless::Vec::new();
    for r in zm.rects() {
        rects
            .push(*r)
            .map_err(|_| HilError::Setup("too many zone rectangles for the wire".into()))?;
    }
    let mut initial: heapless::Vec<[f32; 2], MAX_HUMANS> = heapless::Vec::new();
    for p in world.initial_belief() {
        initial
            .push(*p)
            .map_err(|_| HilError::Setup("more humans than the wire carries".into()))?;
    }
    Ok(Reset {
        version: PROTOCOL_VERSION,
        robot: 0,
        config: world.scenario().belief_config(),
        limits: *world.frame_limits(),
        zones: zm.zones(),
        rects,
        initial,
    })
}

/// One step as the robots answered it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepRecord {
    /// Step `t`.
    pub step: u32,
    /// The team's messages (robot order); empty at the last step (no policy step).
    pub messages: Vec<Message>,
    /// The team's actions; empty at the last step.
    pub actions: Vec<Action>,
    /// The belief's estimates after step `t`'s update.
    pub belief: Option<BeliefEstimates>,
}

/// What a transported episode shares between the planner and the episode's observer.
pub struct Session {
    transport: Box<dyn Transport>,
    /// One record per step.
    pub records: Vec<StepRecord>,
    /// The first transport error; once set, the transport is not called again.
    pub error: Option<HilError>,
    /// The first step where the robots' belief differs from the host's `Env::belief()`.
    pub belief_divergence: Option<Divergence>,
    reset: Option<Reset>,
    shield: Option<Arc<Shield>>,
}

impl Session {
    /// A session over `transport`.
    pub fn new(transport: Box<dyn Transport>) -> Self {
        Session {
            transport,
            records: Vec::new(),
            error: None,
            belief_divergence: None,
            reset: None,
            shield: None,
        }
    }

    /// The transport.
    pub fn transport(&mut self) -> &mut dyn Transport {
        self.transport.as_mut()
    }

    fn record(&mut self, step: u32) -> &mut StepRecord {
        if self.records.last().is_none_or(|r| r.step != step) {
            self.records.push(StepRecord {
                step,
                ..Default::default()
            });
        }
        let i = self.records.len() - 1;
        &mut self.records[i]
    }

    fn fail(&mut self, e: HilError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
    }
}

/// A [`Session`] shared by the planner and the observer.
pub type SharedSession = Arc<Mutex<Session>>;

fn lock(s: &SharedSession) -> MutexGuard<'_, Session> {
    s.lock().unwrap_or_else(|e| e.into_inner())
}

/// The MARL two-phase step through a [`Transport`]: greedy actions, as `MarlPlanner`.
pub struct HilPlanner {
    session: SharedSession,
}

impl HilPlanner {
    /// A planner over `session` (whose `reset` template must be set: [`run_transported`]).
    pub fn new(session: SharedSession) -> Self {
        HilPlanner { session }
    }
}

impl Planner for HilPlanner {
    fn name(&self) -> &str {
        "hil"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let mut s = lock(&self.session);
        s.records.clear();
        let Some(reset) = s.reset.clone() else {
            s.fail(HilError::Setup("no reset template".into()));
            return;
        };
        let robots = ctx.robots.len() as u8;
        let shield = s.shield.clone();
        if let Err(e) = s.transport().reset(robots, &reset, shield.as_deref()) {
            s.fail(e);
        }
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let mut s = lock(&self.session);
        if s.error.is_some() {
            out.fill(Command::STILL);
            return;
        }
        let result = s.transport().observe_team(obs.frames).and_then(|m| {
            let a = s.transport().act_team(obs.step, &m)?;
            Ok((m, a))
        });
        match result {
            Ok((messages, actions)) => {
                for (c, a) in out.iter_mut().zip(&actions) {
                    *c = Command::Discrete(*a);
                }
                let r = s.record(obs.step);
                r.messages = messages;
                r.actions = actions;
            }
            Err(e) => {
                out.fill(Command::STILL);
                s.fail(e);
            }
        }
    }
}

/// A transported episode's outcome.
pub struct TransportedRun {
    /// The episode's result (scores, digest).
    pub result: EpisodeResult,
    /// One record per step `0..=T`.
    pub records: Vec<StepRecord>,
    /// Round-trip time of every request, microseconds.
    pub rtts_us: Vec<u32>,
    /// The request kind of each entry of `rtts_us`.
    pub rtt_ops: Vec<Op>,
    /// The first step where the robots' belief (what the transport answered) differs from
    /// the host's `Env::belief()`, bit for bit; `None` when it never does.
    pub belief_divergence: Option<Divergence>,
    /// Wall time of the episode.
    pub wall: Duration,
}

/// Why a HIL run failed.
#[derive(Debug)]
pub enum RunError {
    /// The transport failed (the run's outputs are discarded).
    Transport(HilError),
    /// The episode itself failed (a simulator defect).
    Episode(EpisodeError),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Transport(e) => write!(f, "{e}"),
            Self::Episode(e) => write!(f, "episode: {e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<HilError> for RunError {
    fn from(e: HilError) -> Self {
        RunError::Transport(e)
    }
}

/// Runs one episode of `world` with every policy step and every belief update through
/// `transport`. Returns the first transport error if there was one (and nothing else).
pub fn run_transported(
    env: &mut Env,
    transport: Box<dyn Transport>,
    shield: Option<Arc<Shield>>,
    opts: &EpisodeOptions,
) -> Result<TransportedRun, RunError> {
    if !env.world().fixed_cameras().is_empty() {
        // The robots' belief is fused from the robots' messages; a fixed camera sends none.
        return Err(RunError::Transport(HilError::Setup(
            "fixed cameras send no messages, so the robots' belief cannot hold their detections"
                .into(),
        )));
    }
    let mut session = Session::new(transport);
    session.reset = Some(reset_for(env.world())?);
    session.shield = shield;
    let session = Arc::new(Mutex::new(session));
    let mut planner = HilPlanner::new(session.clone());
    let t0 = Instant::now();
    let obs_session = session.clone();
    let mut observer = |_w: &World, v: &crate::episode::StepView| {
        let mut s = lock(&obs_session);
        if s.error.is_some() {
            return;
        }
        let step = v.output.step;
        match s.transport().belief(step, &v.output.team) {
            Ok(b) => {
                // The robots' belief (fused from their messages) against the host's own.
                let host = BeliefEstimates::of(v.belief, step, v.reward);
                if s.belief_divergence.is_none() {
                    if let Some(what) = belief_diff(&host, &b) {
                        s.belief_divergence = Some(Divergence {
                            step,
                            robot: None,
                            what: what.to_string(),
                        });
                    }
                }
                s.record(step).belief = Some(b);
            }
            Err(e) => s.fail(e),
        }
    };
    let result = run_episode_with(env, &mut planner, opts, &mut observer);
    drop(planner);
    let mut s = lock(&session);
    if let Some(e) = s.error.take() {
        return Err(RunError::Transport(e));
    }
    let result = result.map_err(RunError::Episode)?;
    s.transport().shutdown()?;
    let wall = t0.elapsed();
    Ok(TransportedRun {
        result,
        records: std::mem::take(&mut s.records),
        rtts_us: s.transport().rtts_us().to_vec(),
        rtt_ops: s.transport().rtt_ops().to_vec(),
        belief_divergence: s.belief_divergence.take(),
        wall,
    })
}

/// Runs the in-process reference: the learned policy as `cisense eval` runs it (the one
/// [`MarlPlanner`], quantised, behind `shield` when given) and the episode's own team belief,
/// with each step's messages, actions and belief estimates recorded.
pub fn run_reference(
    env: &mut Env,
    model: MarlModel,
    shield: Option<Arc<Shield>>,
    opts: &EpisodeOptions,
) -> Result<TransportedRun, RunError> {
    let acting = if shield.is_some() {
        Acting::Shielded
    } else {
        Acting::Greedy
    };
    let mut planner = Recording {
        inner: MarlPlanner::new(PolicyWeights::Quantised(model.weights), acting, shield),
        records: Vec::new(),
    };
    let t0 = Instant::now();
    let mut beliefs = Vec::new();
    let mut observer = |_w: &World, v: &crate::episode::StepView| {
        let step = v.output.step;
        beliefs.push(BeliefEstimates::of(v.belief, step, v.reward));
    };
    let result =
        run_episode_with(env, &mut planner, opts, &mut observer).map_err(RunError::Episode)?;
    let mut acted = planner.records.into_iter().peekable();
    let records = beliefs
        .into_iter()
        .map(|b| match acted.next_if(|r| r.step == b.step) {
            Some(r) => StepRecord {
                belief: Some(b),
                ..r
            },
            None => StepRecord {
                step: b.step,
                belief: Some(b),
                ..Default::default()
            },
        })
        .collect();
    Ok(TransportedRun {
        result,
        records,
        rtts_us: Vec::new(),
        rtt_ops: Vec::new(),
        belief_divergence: None,
        wall: t0.elapsed(),
    })
}

/// The MARL planner with each step's messages and actions recorded (the reference side of
/// the comparison).
struct Recording<'w> {
    inner: MarlPlanner<'w>,
    records: Vec<StepRecord>,
}

impl Planner for Recording<'_> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.records.clear();
        self.inner.reset(ctx);
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        self.inner.act(obs, out);
        self.records.push(StepRecord {
            step: obs.step,
            messages: self.inner.messages().to_vec(),
            actions: out
                .iter()
                .map(|c| match c {
                    Command::Discrete(a) => *a,
                    Command::Continuous { .. } => Action::STILL,
                })
                .collect(),
            belief: None,
        });
    }
}

/// Where two runs first differ.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Divergence {
    /// Step.
    pub step: u32,
    /// Robot (`None` for the belief, which is the team's).
    pub robot: Option<u8>,
    /// What differs (`message`, `action`, `belief.positions`, …).
    pub what: String,
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.robot {
            Some(r) => write!(f, "step {}, robot {}: {}", self.step, r, self.what),
            None => write!(f, "step {}: {}", self.step, self.what),
        }
    }
}

fn f32_bits(v: &[[f32; 2]]) -> Vec<u64> {
    v.iter()
        .map(|p| (u64::from(p[0].to_bits()) << 32) | u64::from(p[1].to_bits()))
        .collect()
}

fn belief_diff(a: &BeliefEstimates, b: &BeliefEstimates) -> Option<&'static str> {
    if a.step != b.step {
        return Some("belief.step");
    }
    if f32_bits(&a.positions) != f32_bits(&b.positions) {
        return Some("belief.positions");
    }
    if a.last_seen != b.last_seen {
        return Some("belief.last_seen");
    }
    if a.occupancy != b.occupancy {
        return Some("belief.occupancy");
    }
    if a.flow != b.flow {
        return Some("belief.flow");
    }
    let r = |x: &BeliefEstimates| {
        [
            x.rewards.tracking.to_bits(),
            x.rewards.occupancy.to_bits(),
            x.rewards.flow.to_bits(),
        ]
    };
    if r(a) != r(b) {
        return Some("belief.rewards");
    }
    None
}

/// The first step (in order: messages by robot, actions by robot, belief) where `got`
/// differs from `want`; `None` when every record is bit-identical.
pub fn compare(want: &[StepRecord], got: &[StepRecord]) -> Option<Divergence> {
    let d = |step, robot, what: &str| {
        Some(Divergence {
            step,
            robot,
            what: what.to_string(),
        })
    };
    for (i, w) in want.iter().enumerate() {
        let Some(g) = got.get(i) else {
            return d(w.step, None, "missing step");
        };
        if g.step != w.step {
            return d(w.step, None, "step number");
        }
        for r in 0..w.messages.len().max(g.messages.len()) {
            if w.messages.get(r) != g.messages.get(r) {
                return d(w.step, Some(r as u8), "message");
            }
        }
        for r in 0..w.actions.len().max(g.actions.len()) {
            if w.actions.get(r) != g.actions.get(r) {
                return d(w.step, Some(r as u8), "action");
            }
        }
        match (&w.belief, &g.belief) {
            (Some(a), Some(b)) => {
                if let Some(what) = belief_diff(a, b) {
                    return d(w.step, None, what);
                }
            }
            (None, None) => {}
            _ => return d(w.step, None, "belief missing"),
        }
    }
    if got.len() > want.len() {
        return d(got[want.len()].step, None, "extra step");
    }
    None
}

/// Median of round-trip times (0 for none).
pub fn median_us(v: &[u32]) -> u32 {
    if v.is_empty() {
        return 0;
    }
    let mut s = v.to_vec();
    s.sort_unstable();
    s[s.len() / 2]
}

/// The outcome of `cisense hil`.
#[derive(Clone, Debug, Serialize)]
pub struct HilReport {
    /// Transport (`process`, `qemu`, `inprocess`).
    pub target: String,
    /// Team size.
    pub robots: usize,
    /// Episode seed.
    pub seed: u64,
    /// Steps T.
    pub steps: u32,
    /// Whether messages, actions and belief estimates were bit-identical at every step.
    pub identical: bool,
    /// The first difference, if any.
    pub first_divergence: Option<Divergence>,
    /// Median round trip of one request (send → decoded response), microseconds.
    pub rtt_us_median: u32,
    /// Median round trip per request kind (`observe`, `act`, `belief`), microseconds.
    pub rtt_us_median_by_op: std::collections::BTreeMap<String, u32>,
    /// Requests timed.
    pub requests: usize,
    /// Episode digests equal (same world trajectory and belief).
    pub digest_equal: bool,
    /// Whether the robots' belief — fused on the robot from the team's messages — equalled
    /// the host's `Env::belief()` bit for bit at every step of the transported episode.
    pub belief_equal: bool,
    /// The first step where it did not.
    pub belief_divergence: Option<Divergence>,
    /// The reference episode's digest.
    pub reference_digest: String,
    /// Wall time of the transported episode, seconds.
    pub wall_s: f64,
    /// Wall time of the in-process reference, seconds.
    pub reference_wall_s: f64,
}

/// Runs the reference and the transported episode of (`scenario`, `seed`) and compares them;
/// with `shield`, both act behind the wall shield (the robots get its map over the wire).
pub fn run_hil(
    scenario: &Scenario,
    site: Arc<Site>,
    seed: u64,
    model: MarlModel,
    transport: Box<dyn Transport>,
    shield: Option<Arc<Shield>>,
    opts: &EpisodeOptions,
) -> Result<HilReport, RunError> {
    let target = transport.name().to_string();
    // The scenario's fixed cameras, as `cisense run` and `cisense eval` place them.
    let fixed = crate::planners::fc::scenario_cameras(scenario, &site.map);
    let mk = || {
        Env::new(scenario, site.clone(), seed, fixed.clone(), Sensing::Team)
            .map_err(|e| RunError::Transport(HilError::Setup(e.to_string())))
    };
    let reference = run_reference(&mut mk()?, model, shield.clone(), opts)?;
    let got = run_transported(&mut mk()?, transport, shield, opts)?;
    let first_divergence = compare(&reference.records, &got.records);
    Ok(HilReport {
        target,
        robots: scenario.robots.count,
        seed,
        steps: got.result.steps,
        identical: first_divergence.is_none(),
        first_divergence,
        rtt_us_median: median_us(&got.rtts_us),
        rtt_us_median_by_op: [Op::Observe, Op::Act, Op::Belief]
            .into_iter()
            .filter_map(|op| {
                let v: Vec<u32> = got
                    .rtts_us
                    .iter()
                    .zip(&got.rtt_ops)
                    .filter(|(_, o)| **o == op)
                    .map(|(t, _)| *t)
                    .collect();
                (!v.is_empty()).then(|| (op.to_string(), median_us(&v)))
            })
            .collect(),
        requests: got.rtts_us.len(),
        digest_equal: reference.result.digest == got.result.digest,
        belief_equal: got.belief_divergence.is_none(),
        belief_divergence: got.belief_divergence.clone(),
        reference_digest: reference.result.digest,
        wall_s: got.wall.as_secs_f64(),
        reference_wall_s: reference.wall.as_secs_f64(),
    })
}

//! The robot's side of the [wire](super) conversation: one request in, one response out.
//!
//! [`Node`] owns what a robot holds between requests — the episode's limits, the team belief,
//! and a policy behind the [`PolicyPort`] trait — and answers each [`Request`] with one
//! [`Response`]. The firmware (`firmware`) and host-side robot processes wrap it in a
//! byte loop; the host can run the very same `Node` in process, so "host ≡ target" compares
//! one implementation compiled for two machines.
//!
//! Every request is validated whole before any state changes: a rejected request gets
//! [`Response::Error`] and leaves the belief and the policy exactly as they were (only the
//! [`Stats`] counters move).
//!
//! # One robot, or a whole team in one process
//!
//! A [`Reset`] with `robot < limits.robots` makes the node *one robot's computer*: it accepts
//! only that robot's frames, and every `Act` is that robot's. A [`Reset`] with
//! `robot ==` [`TEAM`] makes it *the whole team's computers in one process* (the firmware's
//! `serve` mode, a host-in-the-loop run): the port must hold at least `limits.robots`
//! policies ([`PolicyPort::capacity`]; `[P]`/`[P; N]` of single-robot ports hold one per
//! element, robot index = element index), every robot's policy is reset, `Observe(frame)` goes
//! to the policy of `frame.robot`, and **`Act` goes to the robot of its first message**
//! (`messages[0]`, that robot's own message; the rest any order). The [`ActionReply`] names the
//! robot it answered for, so a host can check the addressing. The team belief is one either way
//! (every robot folds the same team detections, so one copy serves them all).
//!
//! # The shared belief
//!
//! The episode's [`TeamBelief`] is the robots' shared belief. At step t a robot observes with
//! `b(t−1)` (the node hands it to [`PolicyPort::observe`]), broadcasts its message — `h_ego`
//! and its detections of t —, and the `Act` of step t carries the team's messages: the node
//! fuses their detections in robot-id order ([`TeamBelief::fuse`]) after the policy has acted,
//! giving `b(t)` for the next `Observe`. A team node answers one `Act` per robot with the same
//! messages; only the first fuses, and the others must carry the same detections
//! ([`Fused::crc`]), else `Team` error 6. A step older than the latest fused is refused
//! (`Team` 7). A rejected `Act` (its messages fail [`TeamBelief::check_messages`] or the frame
//! checks on their detections) changes neither the belief nor the policy.
//!
//! `Belief` (the host-fed step, [`BeliefStep`]) is the host's view of the same belief: for the
//! step the messages already fused it fuses nothing and answers the belief's estimates (with
//! that fusion's rewards), provided its detections are the ones fused, in the same order —
//! which is how the host checks that the robots' belief equals its own; a step not yet fused
//! (a node without a policy, or the episode's last step, which has no `Act`) it fuses. No
//! step is ever fused twice.
//!
//! # The wall shield
//!
//! A [`Request::Shield`] chunk at a time, the node assembles the building's wall map
//! ([`ShieldAssembly`]); it outlives resets. Once it is whole, every `Act` goes through
//! [`crate::shield::Shield::choose_from`] with the pose and speed of that robot's last frame
//! this episode: the policy's greedy action when it is safe, else the most likely safe one. A
//! node that never got a map (or a robot without a frame yet) acts on the greedy action alone.
//!
//! # Error details
//!
//! [`ErrorReply::detail`] is `variant << 16 | argument`:
//!
//! | class | variants (1-based) |
//! |---|---|
//! | `Decode` | [`DecodeError`] in declaration order; argument = kind byte for `UnknownKind` |
//! | `Reset` | 1 version, 2 limits not finite/positive, 3 team size 0 or > `MAX_ROBOTS` (arg robots), 4 humans > `MAX_HUMANS`, 5 ego robot ≥ team and ≠ [`TEAM`], 6 initial positions ≠ humans (arg count), 7 reward clip not finite/negative, 8 [`TEAM`] reset but the port holds fewer policies than the team (arg its capacity), `0x10 +` [`crate::ZoneMapError`] variant, `0x20 +` [`crate::BeliefError`] variant |
//! | `Frame` | [`crate::FrameError`] in declaration order; argument = index or id |
//! | `Belief` | [`crate::BeliefError`] in declaration order |
//! | `Team` | 1 frame of another robot (arg robot), 2 message count ≠ team (arg count), 3 unknown robot (arg robot), 4 duplicate robot (arg robot), 5 message of another step (arg robot), 6 detections differ from those already fused for this step (arg step), 7 step older than the latest fused (arg step) |
//! | `Shield` | [`chunk_detail`]: 1–5 the header's [`ShieldError`], 6 chunk out of order (arg offset), 7 header differs from the map being assembled |
//! | `Policy` | the policy's own code; the quantised policy's: 1 [`PolicyError::TooManyRobots`] (arg capacity), 2 no policy for that robot index in a team port (arg robot) |
use super::shield::{ChunkError, ShieldAssembly, ShieldChunk};
use super::{
    Act, ActionReply, BeliefEstimates, BeliefStep, DecodeError, ErrorClass, ErrorReply, Ready,
    Request, Reset, Response, Stats, PROTOCOL_VERSION,
};
use crate::action::Action;
use crate::belief::{team_detections, BeliefError, StepReward, TeamBelief};
use crate::config::{MAX_HUMANS, MAX_ROBOTS};
use crate::frame::{Detection, Frame, FrameError, FrameLimits};
use crate::message::Message;
use crate::policy::{Policy, PolicyError, QLogits, RecurrentState, Weights};
use crate::shield::{self, ShieldError};
use crate::zone::{ZoneMap, ZoneMapError};

/// [`Reset::robot`] value that makes the node serve the whole team (see the module docs).
pub const TEAM: u8 = u8::MAX;

/// The two-phase policy as the node sees it. The quantised [`Policy`] implements this for one
/// robot; `[P]` and `[P; N]` of single-robot ports implement it for a team (element `i` is
/// robot `i`'s policy), and `&mut P` forwards, so a team can live in a `static` while the
/// [`Node`] holds a reference. Until a policy is loaded, [`NoPolicy`] answers `NoPolicy`.
///
/// Contract: on `Err` the policy's state is unchanged (its recurrent state advances only on
/// success). Inputs are already validated by the node: the frame passed
/// [`Frame::validate`] and is a robot the node serves, `robot` is such a robot, and the
/// messages are exactly one per robot of the team, all of the same step.
pub trait PolicyPort {
    /// Whether a policy is loaded (`false` makes `Observe`/`Act` answer `NoPolicy`).
    fn loaded(&self) -> bool {
        true
    }
    /// How many robots' policies the port holds: 1 for one robot's computer (the default),
    /// the element count for a team port. A [`TEAM`] reset needs at least the team size.
    fn capacity(&self) -> usize {
        1
    }
    /// A new episode for robot `robot` in a team of `robots`: clear its recurrent state.
    fn reset(&mut self, robot: u8, robots: u8);
    /// Phase one: robot `frame.robot`'s frame and the team belief it holds (`b(t−1)`: every
    /// step fused through the previous one) → its message.
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32>;
    /// Phase two: the team's messages → robot `robot`'s action. A single-robot port may
    /// ignore `robot` (the node only passes the robot it serves).
    fn act(&mut self, robot: u8, messages: &[Message]) -> Result<Action, u32>;
    /// Phase two with the action picked from the policy's logits by `pick` (the wall shield).
    /// A port without logits acts as [`Self::act`] (the default).
    fn act_with(
        &mut self,
        robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        let _ = pick;
        self.act(robot, messages)
    }
}

/// [`PolicyError`] as a `Policy` error detail.
pub fn policy_detail(e: PolicyError) -> u32 {
    match e {
        PolicyError::TooManyRobots { capacity } => code(1, capacity as u32),
    }
}

/// The quantised policy as one robot's port (wire frames carry up to `MAX_HUMANS` detections).
impl<const R: usize> PolicyPort for Policy<'_, MAX_HUMANS, R> {
    fn reset(&mut self, _robot: u8, _robots: u8) {
        Policy::reset(self);
    }
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32> {
        Ok(Policy::observe(self, frame, belief))
    }
    fn act(&mut self, _robot: u8, messages: &[Message]) -> Result<Action, u32> {
        Policy::act(self, messages).map_err(policy_detail)
    }
    fn act_with(
        &mut self,
        _robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        Policy::act_logits(self, messages)
            .map(|l| pick(&l))
            .map_err(policy_detail)
    }
}

/// A forwarding port: the [`Node`] may hold `&mut` a port that lives elsewhere (a `static`).
impl<P: PolicyPort + ?Sized> PolicyPort for &mut P {
    fn loaded(&self) -> bool {
        (**self).loaded()
    }
    fn capacity(&self) -> usize {
        (**self).capacity()
    }
    fn reset(&mut self, robot: u8, robots: u8) {
        (**self).reset(robot, robots);
    }
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32> {
        (**self).observe(frame, belief)
    }
    fn act(&mut self, robot: u8, messages: &[Message]) -> Result<Action, u32> {
        (**self).act(robot, messages)
    }
    fn act_with(
        &mut self,
        robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        (**self).act_with(robot, messages, pick)
    }
}

/// A team port: element `i` is robot `i`'s (single-robot) policy, with its own recurrent
/// state. A robot index without an element answers `Policy` error `code(2, robot)`.
impl<P: PolicyPort> PolicyPort for [P] {
    fn loaded(&self) -> bool {
        !self.is_empty() && self.iter().all(P::loaded)
    }
    fn capacity(&self) -> usize {
        self.len()
    }
    fn reset(&mut self, robot: u8, robots: u8) {
        if let Some(p) = self.get_mut(usize::from(robot)) {
            p.reset(robot, robots);
        }
    }
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32> {
        let p = self
            .get_mut(usize::from(frame.robot))
            .ok_or(code(2, u32::from(frame.robot)))?;
        p.observe(frame, belief)
    }
    fn act(&mut self, robot: u8, messages: &[Message]) -> Result<Action, u32> {
        let p = self
            .get_mut(usize::from(robot))
            .ok_or(code(2, u32::from(robot)))?;
        p.act(robot, messages)
    }
    fn act_with(
        &mut self,
        robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        let p = self
            .get_mut(usize::from(robot))
            .ok_or(code(2, u32::from(robot)))?;
        p.act_with(robot, messages, pick)
    }
}

/// A whole team's policies in one value: one quantised [`Policy`] (weights view + one
/// scratch) and one [`RecurrentState`] per robot index `0..N`; each call runs the policy on
/// that robot's state ([`Policy::set_state`]), which gives the same bits as `N` separate
/// policies in ≈ 9.3 KB + `N` × 264 B instead of `N` × 9.3 KB. What the firmware's `serve`
/// mode uses to emulate a team's computers in one process.
#[derive(Clone, Debug)]
pub struct Team<'w, const N: usize = MAX_ROBOTS> {
    policy: Policy<'w>,
    states: [RecurrentState; N],
}

impl<'w, const N: usize> Team<'w, N> {
    /// `N` robots, all with zero state.
    pub fn new(w: &'w Weights<'w>) -> Self {
        Team {
            policy: Policy::new(w),
            states: [RecurrentState::default(); N],
        }
    }

    /// Robot `robot`'s recurrent state.
    pub fn state(&self, robot: u8) -> Option<&RecurrentState> {
        self.states.get(usize::from(robot))
    }

    fn run<T>(
        &mut self,
        robot: u8,
        f: impl FnOnce(&mut Policy<'w>) -> Result<T, u32>,
    ) -> Result<T, u32> {
        let s = self
            .states
            .get_mut(usize::from(robot))
            .ok_or(code(2, u32::from(robot)))?;
        self.policy.set_state(*s);
        let r = f(&mut self.policy)?;
        *s = *self.policy.state();
        Ok(r)
    }
}

impl<const N: usize> PolicyPort for Team<'_, N> {
    fn capacity(&self) -> usize {
        N
    }
    fn reset(&mut self, robot: u8, _robots: u8) {
        if let Some(s) = self.states.get_mut(usize::from(robot)) {
            *s = RecurrentState::default();
        }
    }
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32> {
        self.run(frame.robot, |p| Ok(p.observe(frame, belief)))
    }
    fn act(&mut self, robot: u8, messages: &[Message]) -> Result<Action, u32> {
        self.run(robot, |p| p.act(messages).map_err(policy_detail))
    }
    fn act_with(
        &mut self,
        robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        self.run(robot, |p| {
            p.act_logits(messages)
                .map(|l| pick(&l))
                .map_err(policy_detail)
        })
    }
}

/// A team port in an array (see `[P]`).
impl<P: PolicyPort, const N: usize> PolicyPort for [P; N] {
    fn loaded(&self) -> bool {
        self.as_slice().loaded()
    }
    fn capacity(&self) -> usize {
        N
    }
    fn reset(&mut self, robot: u8, robots: u8) {
        self.as_mut_slice().reset(robot, robots);
    }
    fn observe(&mut self, frame: &Frame, belief: &TeamBelief) -> Result<Message, u32> {
        self.as_mut_slice().observe(frame, belief)
    }
    fn act(&mut self, robot: u8, messages: &[Message]) -> Result<Action, u32> {
        self.as_mut_slice().act(robot, messages)
    }
    fn act_with(
        &mut self,
        robot: u8,
        messages: &[Message],
        pick: &dyn Fn(&QLogits) -> Action,
    ) -> Result<Action, u32> {
        self.as_mut_slice().act_with(robot, messages, pick)
    }
}

/// No policy loaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoPolicy;

impl PolicyPort for NoPolicy {
    fn loaded(&self) -> bool {
        false
    }
    fn reset(&mut self, _robot: u8, _robots: u8) {}
    fn observe(&mut self, _frame: &Frame, _belief: &TeamBelief) -> Result<Message, u32> {
        Err(0)
    }
    fn act(&mut self, _robot: u8, _messages: &[Message]) -> Result<Action, u32> {
        Err(0)
    }
}

/// One episode's state.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// Ego robot index, or [`TEAM`] when the node serves the whole team.
    pub robot: u8,
    /// Validation limits.
    pub limits: FrameLimits,
    /// The team belief: every step fused through [`Self::fused`].
    pub belief: TeamBelief,
    /// The latest step fused into the belief (by an `Act`'s messages or a `Belief` request).
    pub fused: Option<Fused>,
}

/// What the node remembers of the latest fused step, so that no step is fused twice and a
/// second request of that step must carry the same detections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fused {
    /// The step.
    pub step: u32,
    /// CRC-32 of its detections in fusion order ([`detections_crc`]).
    pub crc: u32,
    /// The rewards of its fusion.
    pub rewards: StepReward,
}

/// CRC-32 (the wire's) over detections in order: id, then the bits of x, y, heading, speed,
/// little-endian. Equal lists of equal bits, equal CRC.
pub fn detections_crc(dets: impl Iterator<Item = Detection>) -> u32 {
    let mut c = super::CRC.digest();
    for d in dets {
        c.update(&d.id.to_le_bytes());
        for v in [d.x, d.y, d.heading, d.speed] {
            c.update(&v.to_bits().to_le_bytes());
        }
    }
    c.finalize()
}

/// Whether a request of `step` fuses, answers the step already fused, or is refused.
fn fusion_of(ep: &Episode, step: u32, crc: u32) -> Result<bool, ErrorReply> {
    match ep.fused {
        None => Ok(true),
        Some(f) if step > f.step => Ok(true),
        Some(f) if step == f.step && crc == f.crc => Ok(false),
        Some(f) if step == f.step => Err(err(ErrorClass::Team, code(6, step))),
        Some(_) => Err(err(ErrorClass::Team, code(7, step))),
    }
}

/// The robot side of the conversation.
pub struct Node<P: PolicyPort = NoPolicy> {
    policy: P,
    episode: Option<Episode>,
    stats: Stats,
    /// The wall shield's map as it arrives; it outlives resets (one building, many episodes).
    shield: ShieldAssembly,
    /// Each robot's pose and speed from its last frame this episode (what the shield predicts
    /// from when that robot acts).
    last: [Option<shield::State>; MAX_ROBOTS],
}

fn code(variant: u32, arg: u32) -> u32 {
    (variant << 16) | (arg & 0xFFFF)
}

fn err(class: ErrorClass, detail: u32) -> ErrorReply {
    ErrorReply { class, detail }
}

/// [`DecodeError`] as an error detail.
pub fn decode_detail(e: DecodeError) -> u32 {
    match e {
        DecodeError::Truncated => code(1, 0),
        DecodeError::BadCobs => code(2, 0),
        DecodeError::BadCrc => code(3, 0),
        DecodeError::UnknownKind(k) => code(4, u32::from(k)),
        DecodeError::Postcard => code(5, 0),
        DecodeError::TrailingBytes => code(6, 0),
        DecodeError::Overflow => code(7, 0),
        DecodeError::Invalid => code(8, 0),
        DecodeError::Refused => code(9, 0),
    }
}

/// [`FrameError`] as an error detail.
pub fn frame_detail(e: FrameError) -> u32 {
    match e {
        FrameError::NonFinite(_) => code(1, 0),
        FrameError::RobotIndex(r) => code(2, u32::from(r)),
        FrameError::PoseOutOfBounds => code(3, 0),
        FrameError::HeadingOutOfRange(i) => code(4, i.map_or(0xFFFF, u32::from)),
        FrameError::SpeedOutOfRange => code(5, 0),
        FrameError::LidarOutOfRange(k) => code(6, u32::from(k)),
        FrameError::DetectionOutOfBounds(i) => code(7, u32::from(i)),
        FrameError::DetectionSpeedOutOfRange(i) => code(8, u32::from(i)),
        FrameError::UnknownId(id) => code(9, u32::from(id)),
        FrameError::DuplicateId(id) => code(10, u32::from(id)),
    }
}

/// [`BeliefError`] as an error detail.
pub fn belief_detail(e: BeliefError) -> u32 {
    match e {
        BeliefError::TooManyHumans(n) => code(1, n as u32),
        BeliefError::InitialLength => code(2, 0),
        BeliefError::NonFinite(i) => code(3, i as u32),
        BeliefError::UnknownId(id) => code(4, u32::from(id)),
        BeliefError::TooManyZones => code(5, 0),
        BeliefError::OutOfRange(i) => code(6, i as u32),
        BeliefError::RobotIndex(r) => code(7, u32::from(r)),
        BeliefError::DuplicateRobot(r) => code(8, u32::from(r)),
        BeliefError::WrongStep { robot, .. } => code(9, u32::from(robot)),
    }
}

/// [`ChunkError`] as a `Shield` error detail: 1–5 a [`ShieldError`] of the header (in
/// declaration order), 6 out of order (arg the chunk's offset, low 16 bits), 7 header changed.
pub fn chunk_detail(e: ChunkError) -> u32 {
    match e {
        ChunkError::Shield(s) => code(
            match s {
                ShieldError::MapTooLarge(_) => 1,
                ShieldError::BadGeometry => 2,
                ShieldError::CellIndex => 3,
                ShieldError::BitsLength(_) => 4,
                ShieldError::BadKinematics => 5,
            },
            0,
        ),
        ChunkError::OutOfOrder(o) => code(6, o),
        ChunkError::HeaderChanged => code(7, 0),
    }
}

fn zone_variant(e: ZoneMapError) -> u32 {
    match e {
        ZoneMapError::TooManyZones(_) => 1,
        ZoneMapError::TooManyRects => 2,
        ZoneMapError::ZoneIndex(_) => 3,
        ZoneMapError::BadRect(_) => 4,
        ZoneMapError::ZonesOverlap(_, _) => 5,
    }
}

fn check_reset(r: &Reset) -> Result<Episode, ErrorReply> {
    let e = |v: u32, a: u32| err(ErrorClass::Reset, code(v, a));
    if r.version != PROTOCOL_VERSION {
        return Err(e(1, u32::from(r.version)));
    }
    let l = &r.limits;
    // The shared rule (`check.rs`), also applied by the host to a scenario before it runs.
    match super::check::check_limits(l) {
        Ok(()) => {}
        Err(f) if f.is_float_limit() => return Err(e(2, 0)),
        Err(super::check::ResetField::Robots) => return Err(e(3, u32::from(l.robots))),
        Err(_) => return Err(e(4, u32::from(l.humans))),
    }
    if r.robot >= l.robots && r.robot != TEAM {
        return Err(e(5, u32::from(r.robot)));
    }
    if r.initial.len() != usize::from(l.humans) {
        return Err(e(6, r.initial.len() as u32));
    }
    if super::check::check_belief_config(&r.config).is_err() {
        return Err(e(7, 0));
    }
    let zones = ZoneMap::new(r.zones, &r.rects).map_err(|z| e(0x10 + zone_variant(z), 0))?;
    let belief = TeamBelief::new(r.config, zones, &r.initial)
        .map_err(|b| e(0x20 + (belief_detail(b) >> 16), 0))?;
    Ok(Episode {
        robot: r.robot,
        limits: r.limits,
        belief,
        fused: None,
    })
}

fn check_team(ep: &Episode, act: &Act) -> Result<(), ErrorReply> {
    let e = |v: u32, a: u32| err(ErrorClass::Team, code(v, a));
    let robots = ep.limits.robots;
    if act.messages.len() != usize::from(robots) {
        return Err(e(2, act.messages.len() as u32));
    }
    for (i, m) in act.messages.iter().enumerate() {
        if m.robot >= robots {
            return Err(e(3, u32::from(m.robot)));
        }
        if act.messages.iter().take(i).any(|o| o.robot == m.robot) {
            return Err(e(4, u32::from(m.robot)));
        }
        if m.step != act.step {
            return Err(e(5, u32::from(m.robot)));
        }
    }
    Ok(())
}

impl Default for Node<NoPolicy> {
    fn default() -> Self {
        Node::new(NoPolicy)
    }
}

impl<P: PolicyPort> Node<P> {
    /// A node with no episode yet.
    pub fn new(policy: P) -> Self {
        Node {
            policy,
            episode: None,
            stats: Stats::default(),
            shield: ShieldAssembly::new(),
            last: [None; MAX_ROBOTS],
        }
    }

    /// The current episode, if reset.
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref()
    }

    /// The policy.
    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// The counters.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Records the stack measurement reported in [`Stats`] (the firmware's painted stack).
    pub fn set_stack(&mut self, used: u32, size: u32) {
        self.stats.stack_used = used;
        self.stats.stack_size = size;
    }

    /// Answers one received frame body (as [`super::FrameReader::push`] yields it).
    pub fn handle_body(&mut self, body: Result<&[u8], DecodeError>) -> Response {
        match body.and_then(Request::decode) {
            Ok(req) => self.handle(&req),
            Err(e) => {
                if matches!(
                    e,
                    DecodeError::BadCobs | DecodeError::BadCrc | DecodeError::Overflow
                ) {
                    self.stats.dropped = self.stats.dropped.wrapping_add(1);
                }
                self.stats.requests = self.stats.requests.wrapping_add(1);
                self.stats.errors = self.stats.errors.wrapping_add(1);
                log::warn!("frame rejected: {e:?}");
                Response::Error(err(ErrorClass::Decode, decode_detail(e)))
            }
        }
    }

    /// Answers one request.
    pub fn handle(&mut self, req: &Request) -> Response {
        self.stats.requests = self.stats.requests.wrapping_add(1);
        let r = self.dispatch(req);
        if let Response::Error(e) = &r {
            self.stats.errors = self.stats.errors.wrapping_add(1);
            log::warn!(
                "{} rejected: {:?}, detail {:#x} (variant {}, argument {})",
                req.name(),
                e.class,
                e.detail,
                e.detail >> 16,
                e.detail & 0xFFFF
            );
        }
        r
    }

    fn dispatch(&mut self, req: &Request) -> Response {
        let res = match req {
            Request::Reset(r) => self.reset(r),
            Request::Observe(f) => self.observe(f),
            Request::Act(a) => self.act(a),
            Request::Belief(b) => self.belief(b),
            Request::Stats | Request::Shutdown(_) => Ok(Response::Stats(self.stats)),
            Request::Shield(c) => self.shield_chunk(c),
        };
        res.unwrap_or_else(Response::Error)
    }

    fn reset(&mut self, r: &Reset) -> Result<Response, ErrorReply> {
        let ep = check_reset(r)?;
        let cap = self.policy.capacity();
        if ep.robot == TEAM && self.policy.loaded() && cap < usize::from(ep.limits.robots) {
            return Err(err(ErrorClass::Reset, code(8, cap as u32)));
        }
        let ready = Ready {
            version: PROTOCOL_VERSION,
            humans: ep.limits.humans,
            bins: ep.belief.zone_map().bins() as u8,
            policy: self.policy.loaded(),
        };
        if ep.robot == TEAM {
            for robot in 0..ep.limits.robots {
                self.policy.reset(robot, ep.limits.robots);
            }
        } else {
            self.policy.reset(ep.robot, ep.limits.robots);
        }
        self.episode = Some(ep);
        self.last = [None; MAX_ROBOTS];
        Ok(Response::Ready(ready))
    }

    /// Whether the wall shield is active (its whole map has arrived).
    pub fn shielded(&self) -> bool {
        self.shield.active().is_some()
    }

    fn shield_chunk(&mut self, c: &ShieldChunk) -> Result<Response, ErrorReply> {
        self.shield
            .push(c)
            .map(Response::ShieldAck)
            .map_err(|e| err(ErrorClass::Shield, chunk_detail(e)))
    }

    fn observe(&mut self, f: &Frame) -> Result<Response, ErrorReply> {
        let ep = self.episode.as_ref().ok_or(err(ErrorClass::NotReset, 0))?;
        f.validate(&ep.limits)
            .map_err(|e| err(ErrorClass::Frame, frame_detail(e)))?;
        if f.robot != ep.robot && ep.robot != TEAM {
            return Err(err(ErrorClass::Team, code(1, u32::from(f.robot))));
        }
        if !self.policy.loaded() {
            return Err(err(ErrorClass::NoPolicy, 0));
        }
        let m = self
            .policy
            .observe(f, &ep.belief)
            .map_err(|c| err(ErrorClass::Policy, c))?;
        if let Some(slot) = self.last.get_mut(usize::from(f.robot)) {
            *slot = Some(shield::State::of(f));
        }
        Ok(Response::Message(m))
    }

    fn act(&mut self, a: &Act) -> Result<Response, ErrorReply> {
        let ep = self.episode.as_mut().ok_or(err(ErrorClass::NotReset, 0))?;
        check_team(ep, a)?;
        // A team node answers for the robot of the first message (check_team: it exists).
        let robot = match (ep.robot, a.messages.first()) {
            (TEAM, Some(m)) => m.robot,
            (r, _) => r,
        };
        if !self.policy.loaded() {
            return Err(err(ErrorClass::NoPolicy, 0));
        }
        // The messages' detections become the belief's step `a.step` — once: a team node
        // answers one Act per robot with the same messages, and only the first fuses.
        let robots = ep.limits.robots;
        let crc = detections_crc(team_detections(robots, &a.messages));
        let fuse = fusion_of(ep, a.step, crc)?;
        if fuse {
            check_detections(&ep.limits, team_detections(robots, &a.messages))?;
            ep.belief
                .check_messages(a.step, robots, &a.messages)
                .map_err(|e| err(ErrorClass::Belief, belief_detail(e)))?;
        }
        // Behind the wall shield once its map is whole and this robot has a frame this
        // episode; otherwise the policy's greedy action as is.
        let state = self.last.get(usize::from(robot)).copied().flatten();
        let action = match (self.shield.active(), state) {
            (Some(sh), Some(st)) => self
                .policy
                .act_with(robot, &a.messages, &|l| sh.choose_from(st, l)),
            _ => self.policy.act(robot, &a.messages),
        }
        .map_err(|c| err(ErrorClass::Policy, c))?;
        if fuse {
            // Checked above, so this cannot fail; were it to, the belief is unchanged.
            let rewards = ep
                .belief
                .fuse(a.step, robots, &a.messages)
                .map_err(|e| err(ErrorClass::Belief, belief_detail(e)))?;
            ep.fused = Some(Fused {
                step: a.step,
                crc,
                rewards,
            });
        }
        Ok(Response::Action(ActionReply {
            robot,
            step: a.step,
            action,
        }))
    }

    /// The host-fed belief step. A step not yet fused (a node without a policy, or the
    /// episode's last step, which has no `Act`) is fused from the request's detections; the
    /// step the team's messages already fused is answered with the belief's estimates as they
    /// are (the host's scoring path reads the robots' belief), provided the request carries
    /// the same detections in the same order; an older step is refused. So nothing fuses a
    /// step twice.
    fn belief(&mut self, b: &BeliefStep) -> Result<Response, ErrorReply> {
        let ep = self.episode.as_mut().ok_or(err(ErrorClass::NotReset, 0))?;
        check_detections(&ep.limits, b.detections.iter().copied())?;
        let crc = detections_crc(b.detections.iter().copied());
        let rewards = if fusion_of(ep, b.step, crc)? {
            let rewards = ep
                .belief
                .update(b.step, &b.detections)
                .map_err(|e| err(ErrorClass::Belief, belief_detail(e)))?;
            ep.fused = Some(Fused {
                step: b.step,
                crc,
                rewards,
            });
            rewards
        } else {
            ep.fused.map(|f| f.rewards).unwrap_or_default()
        };
        Ok(Response::BeliefEstimates(BeliefEstimates::of(
            &ep.belief, b.step, rewards,
        )))
    }
}

/// The frame checks on team detections (an id may repeat: two robots see one human). The
/// index argument saturates at 255.
fn check_detections(
    limits: &FrameLimits,
    dets: impl Iterator<Item = Detection>,
) -> Result<(), ErrorReply> {
    for (i, d) in dets.enumerate() {
        d.validate(limits, i.min(255) as u8)
            .map_err(|e| err(ErrorClass::Frame, frame_detail(e)))?;
    }
    Ok(())
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::policy::synth;
    use crate::wire::{golden, Response};
    extern crate std;
    use std::vec::Vec;

    /// The belief a node holds after `reset` (and no Belief request).
    fn reset_prior(reset: &Request) -> TeamBelief {
        match reset {
            Request::Reset(r) => check_reset(r).expect("reset").belief,
            _ => panic!("not a reset"),
        }
    }

    fn team_reset(robots: u8, robot: u8) -> Request {
        let mut r = golden::GoldenEpisode::new(3).reset(robot);
        r.limits.robots = robots;
        r.limits.humans = 12;
        r.initial.truncate(12);
        Request::Reset(r)
    }

    /// A team node (shared-scratch `Team` and an array of policies) answers every robot's
    /// Observe/Act exactly as independent policies do, addressed by the Act's first message.
    #[test]
    fn team_node_equals_independent_policies() {
        let (_, blob) = synth::random_blob(7);
        let w = Weights::from_bytes(&blob).expect("blob");
        let robots = 4usize;
        let ep = synth::episode(11, robots, 12, 12);
        let mut solo: Vec<Policy> = (0..robots).map(|_| Policy::new(&w)).collect();
        let mut shared = Node::new(Team::<10>::new(&w));
        let mut array = Node::new([(); 10].map(|_| Policy::<'_, MAX_HUMANS, MAX_ROBOTS>::new(&w)));
        let mut handle = |req: &Request| {
            let a = shared.handle(req);
            let b = array.handle(req);
            assert_eq!(a, b);
            a
        };
        assert!(matches!(
            handle(&team_reset(robots as u8, TEAM)),
            Response::Ready(_)
        ));
        // The independent robots' belief b(t−1): the reset's prior, then each step's
        // messages fused, as the node fuses each step's first Act (no Belief request is sent).
        let mut direct = reset_prior(&team_reset(robots as u8, TEAM));
        for step in ep.iter().map(|s| &s.frames) {
            let msgs: Vec<Message> = solo
                .iter_mut()
                .zip(step)
                .map(|(p, f)| p.observe(f, &direct))
                .collect();
            let mut act = Act {
                step: step[0].step,
                messages: heapless::Vec::new(),
            };
            for (f, m) in step.iter().zip(&msgs) {
                assert_eq!(
                    handle(&Request::Observe(f.clone())),
                    Response::Message(m.clone())
                );
                act.messages.push(m.clone()).expect("fits");
            }
            for (r, p) in solo.iter_mut().enumerate() {
                let want = p.act(&msgs).expect("act");
                let mut a = act.clone();
                a.messages.swap(0, r);
                assert_eq!(
                    handle(&Request::Act(a)),
                    Response::Action(ActionReply {
                        robot: r as u8,
                        step: act.step,
                        action: want
                    })
                );
            }
            direct
                .fuse(step[0].step, robots as u8, &msgs)
                .expect("fuse");
        }
        // The node's belief is the team's messages fused step by step, once per step although
        // every robot's Act carried them.
        assert_eq!(shared.episode().expect("reset").belief, direct);
        assert_eq!(array.episode().expect("reset").belief, direct);
        // A rejected Act leaves every robot's state as it was.
        let before: Vec<RecurrentState> = (0..robots as u8)
            .map(|r| *shared.policy().state(r).expect("robot"))
            .collect();
        let mut short = Act {
            step: 0,
            messages: heapless::Vec::new(),
        };
        short.messages.push(Message::default()).expect("fits");
        assert!(matches!(
            shared.handle(&Request::Act(short)),
            Response::Error(ErrorReply {
                class: ErrorClass::Team,
                ..
            })
        ));
        let after: Vec<RecurrentState> = (0..robots as u8)
            .map(|r| *shared.policy().state(r).expect("robot"))
            .collect();
        assert_eq!(before, after);
    }

    /// The shared belief over the wire: an Act fuses its messages once (the host's Belief of
    /// that step answers the same estimates, fusing nothing), a conflicting or older step is
    /// refused, and an Act whose messages fail the belief's checks changes nothing.
    #[test]
    fn act_fuses_once_and_belief_answers_the_fused_step() {
        let (_, blob) = synth::random_blob(7);
        let w = Weights::from_bytes(&blob).expect("blob");
        let robots = 3usize;
        let ep = synth::episode(5, robots, 12, 6);
        let mut node = Node::new(Team::<10>::new(&w));
        let Request::Reset(reset) = team_reset(robots as u8, TEAM) else {
            panic!("a reset");
        };
        let mut direct = check_reset(&reset).expect("reset").belief;
        assert!(matches!(
            node.handle(&Request::Reset(reset)),
            Response::Ready(_)
        ));
        let mut seen = 0;
        for (t, step) in ep.iter().map(|s| &s.frames).enumerate() {
            let mut act = Act {
                step: step[0].step,
                messages: heapless::Vec::new(),
            };
            for f in step {
                let Response::Message(m) = node.handle(&Request::Observe(f.clone())) else {
                    panic!("observe");
                };
                act.messages.push(m).expect("fits");
            }
            seen += act
                .messages
                .iter()
                .map(|m| m.detections.len())
                .sum::<usize>();
            let want = direct
                .fuse(act.step, robots as u8, &act.messages)
                .expect("fuse");
            for r in 0..robots {
                let mut a = act.clone();
                a.messages.swap(0, r);
                assert!(matches!(node.handle(&Request::Act(a)), Response::Action(_)));
                assert_eq!(
                    node.episode().expect("ep").belief,
                    direct,
                    "step {t}, robot {r}"
                );
            }
            // The host's Belief of the fused step: the same detections in robot order.
            let mut bs = BeliefStep {
                step: act.step,
                detections: heapless::Vec::new(),
            };
            for d in team_detections(robots as u8, &act.messages) {
                bs.detections.push(d).expect("fits");
            }
            assert_eq!(
                node.handle(&Request::Belief(bs.clone())),
                Response::BeliefEstimates(BeliefEstimates::of(&direct, act.step, want))
            );
            assert_eq!(node.episode().expect("ep").belief, direct);
            if let Some(d) = bs.detections.first_mut() {
                d.x += 0.5;
                assert_eq!(
                    node.handle(&Request::Belief(bs)),
                    Response::Error(err(ErrorClass::Team, code(6, act.step)))
                );
            }
        }
        assert!(seen > 0, "the synthetic robots should see someone");
        // An older step is refused, whatever it carries.
        let old = BeliefStep {
            step: 0,
            detections: heapless::Vec::new(),
        };
        assert_eq!(
            node.handle(&Request::Belief(old)),
            Response::Error(err(ErrorClass::Team, code(7, 0)))
        );
        // Bad messages of the next step: the belief and every robot's state unchanged.
        let next = ep.len() as u32;
        let good = |r: u8| Message {
            robot: r,
            step: next,
            ..Message::default()
        };
        let with = |m: Message, d: crate::message::WireDetection| {
            let mut m = m;
            m.detections.push(d).expect("fits");
            m
        };
        let wd = |id: u16, x_mm: i32| crate::message::WireDetection {
            id,
            x_mm,
            y_mm: 1_000,
            heading: 0,
            speed_mm_s: 0,
        };
        let before_b = node.episode().cloned();
        let before_s: Vec<RecurrentState> = (0..robots as u8)
            .map(|r| *node.policy().state(r).expect("robot"))
            .collect();
        let cases = [
            (with(good(1), wd(12, 1_000)), ErrorClass::Frame, code(9, 12)),
            (with(good(1), wd(3, 900_000)), ErrorClass::Frame, code(7, 0)),
        ];
        for (bad, class, detail) in cases {
            let mut a = Act {
                step: next,
                messages: heapless::Vec::new(),
            };
            for m in [good(0), bad, good(2)] {
                a.messages.push(m).expect("fits");
            }
            assert_eq!(
                node.handle(&Request::Act(a)),
                Response::Error(err(class, detail))
            );
            assert_eq!(node.episode().cloned(), before_b);
            let after: Vec<RecurrentState> = (0..robots as u8)
                .map(|r| *node.policy().state(r).expect("robot"))
                .collect();
            assert_eq!(after, before_s);
        }
    }

    /// A default-size map (320 × 160 cells of 0.25 m) with a wall every 5 m along x, and the
    /// default kinematics: four chunks on the wire.
    fn striped_shield() -> crate::shield::Shield {
        use crate::action::{DEFAULT_SPEEDS, DEFAULT_TURNS};
        let mut map = crate::shield::WallMap::new(320, 160, 0.25).expect("map");
        for ix in (0..320).step_by(20) {
            for iy in 0..160 {
                map.set_wall(ix, iy).expect("cell");
            }
        }
        let kin = crate::shield::Kinematics::new(1.0, DEFAULT_SPEEDS, DEFAULT_TURNS, 2.0, 1.0, 0.3)
            .expect("kinematics");
        crate::shield::Shield { map, kin }
    }

    /// The wall shield over the wire: chunks in order make it active, a chunk out of order or
    /// with another header is rejected and changes nothing, and a shielded team node answers
    /// every Act as the policy's logits through `Shield::choose` would.
    #[test]
    fn shielded_node_equals_policy_then_shield() {
        let (_, blob) = synth::random_blob(7);
        let w = Weights::from_bytes(&blob).expect("blob");
        let robots = 4usize;
        let sh = striped_shield();
        let chunks: Vec<ShieldChunk> = ShieldChunk::split(&sh).collect();
        assert_eq!(chunks.len(), 4);
        let mut node = Node::new(Team::<10>::new(&w));
        assert!(matches!(
            node.handle(&Request::Shield(chunks[1].clone())),
            Response::Error(ErrorReply {
                class: ErrorClass::Shield,
                ..
            })
        ));
        for (i, c) in chunks.iter().enumerate() {
            assert!(!node.shielded());
            let Response::ShieldAck(ack) = node.handle(&Request::Shield(c.clone())) else {
                panic!("chunk {i} rejected");
            };
            assert_eq!(ack.total, 6400);
            if i == 1 {
                let mut other = chunks[2].clone();
                other.kin.radius = 0.5;
                let r = node.handle(&Request::Shield(other));
                assert_eq!(
                    r,
                    Response::Error(ErrorReply {
                        class: ErrorClass::Shield,
                        detail: code(7, 0)
                    })
                );
            }
        }
        assert!(node.shielded());
        assert!(matches!(
            node.handle(&team_reset(robots as u8, TEAM)),
            Response::Ready(_)
        ));
        assert!(node.shielded(), "the map outlives a reset");
        let ep = synth::episode(11, robots, 12, 40);
        let mut solo: Vec<Policy> = (0..robots).map(|_| Policy::new(&w)).collect();
        let mut replaced = 0;
        // b(t−1): the reset's prior, then each step's messages fused (as the node's first Act).
        let mut belief = reset_prior(&team_reset(robots as u8, TEAM));
        for step in ep.iter().map(|s| &s.frames) {
            let msgs: Vec<Message> = solo
                .iter_mut()
                .zip(step)
                .map(|(p, f)| p.observe(f, &belief))
                .collect();
            let mut act = Act {
                step: step[0].step,
                messages: heapless::Vec::new(),
            };
            for (f, m) in step.iter().zip(&msgs) {
                assert_eq!(
                    node.handle(&Request::Observe(f.clone())),
                    Response::Message(m.clone())
                );
                act.messages.push(m.clone()).expect("fits");
            }
            for (r, p) in solo.iter_mut().enumerate() {
                let l = p.act_logits(&msgs).expect("act");
                let want = sh.choose(&step[r], &l);
                replaced += usize::from(want != l.greedy());
                let mut a = act.clone();
                a.messages.swap(0, r);
                assert_eq!(
                    node.handle(&Request::Act(a)),
                    Response::Action(ActionReply {
                        robot: r as u8,
                        step: act.step,
                        action: want
                    })
                );
            }
            belief
                .fuse(step[0].step, robots as u8, &msgs)
                .expect("fuse");
        }
        assert!(
            replaced > 0,
            "the walls should make the shield replace some action"
        );
    }

    #[test]
    fn team_reset_needs_capacity_and_single_node_refuses_others() {
        let (_, blob) = synth::random_blob(7);
        let w = Weights::from_bytes(&blob).expect("blob");
        let mut small = Node::new(Team::<2>::new(&w));
        assert_eq!(
            small.handle(&team_reset(3, TEAM)),
            Response::Error(ErrorReply {
                class: ErrorClass::Reset,
                detail: code(8, 2)
            })
        );
        let mut one = Node::new(Policy::<'_, MAX_HUMANS, MAX_ROBOTS>::new(&w));
        assert_eq!(
            one.handle(&team_reset(3, TEAM)),
            Response::Error(ErrorReply {
                class: ErrorClass::Reset,
                detail: code(8, 1)
            })
        );
        assert!(matches!(one.handle(&team_reset(3, 1)), Response::Ready(_)));
        let f = Frame {
            robot: 0,
            x: 5.0,
            y: 5.0,
            ..Frame::default()
        };
        assert_eq!(
            one.handle(&Request::Observe(f)),
            Response::Error(ErrorReply {
                class: ErrorClass::Team,
                detail: code(1, 0)
            })
        );
    }
}

//! The byte protocol between a robot and whatever feeds it: a serial link, an emulated target,
//! a child process's stdin/stdout, or the host's transport.
//!
//! # Framing
//!
//! Every frame on the byte stream is
//!
//! ```text
//! frame = COBS(body) 0x00
//! body  = kind:u8 ‖ payload ‖ crc:u32-le
//! crc   = CRC-32/ISO-HDLC (the zlib/Ethernet CRC) over kind ‖ payload
//! ```
//!
//! * `0x00` appears only as the delimiter ([`cobs`]), so a receiver resynchronises at the next
//!   `0x00` after any corruption; empty frames (two delimiters in a row) are ignored, so a sender
//!   may open with a `0x00` to flush a half-received frame.
//! * `kind` names the payload type ([`kind`]): requests are `0x01..=0x7F`, responses
//!   `0x80..=0xFF`. A non-Rust peer can dispatch on it without decoding the payload.
//! * `payload` is the postcard encoding of that kind's body, which must be consumed exactly
//!   (trailing bytes are an error, so a frame has one meaning).
//! * The CRC detects every single-bit and every burst error up to 32 bits in the body; a flip
//!   in the COBS layer becomes a COBS error, a truncation or a CRC mismatch.
//!
//! Sizes are fixed by the runtime's default capacities ([`crate::config`]): a body never
//! exceeds [`MAX_BODY`] bytes and a frame on the wire never exceeds [`MAX_FRAME`] bytes, so a
//! receiver needs one [`FrameReader`] (≈ 8 KiB) and a sender one `[u8; MAX_FRAME]`.
//!
//! # Conversation
//!
//! The host speaks first and the robot answers every request with exactly one response, in
//! order: [`Request::Reset`] → [`Response::Ready`] (or `Error`), then any number of
//! `Observe` → `Message`, `Act` → `Action`, `Belief` → `BeliefEstimates`, `Stats` → `Stats`,
//! `Shield` → `ShieldAck` (the wall map, in chunks, any time; it outlives resets), and
//! `Shutdown` → `Stats` (after which the robot stops). A request the robot rejects gets
//! [`Response::Error`] and leaves its policy and belief state unchanged. [`node::Node`] is
//! the robot side of this conversation, shared by the firmware and host-side robots.
//!
//! # The shared belief
//!
//! A [`Message`] carries its sender's detections of the step (quantised: 1 mm, 1 mm/s, a
//! 16-bit heading circle; [`crate::message::WireDetection`]), an `Act` carries the team's
//! messages, and the robot fuses them into its [`TeamBelief`] in robot-id order — once per
//! step; a `Belief` of that step answers the fused belief (see [`node`], "The shared belief").
//!
//! # Bytes (postcard, before framing)
//!
//! Bounds from the types ([`crate::message::MESSAGE_MAX_BYTES`], [`ACT_MAX_BYTES`]): a
//! message is at most 807 bytes (199 without detections + 19 per detection at capacity 32).
//! Measured (`tests/hil.rs` `robots_belief_is_env_belief_at_every_step`: the shipped `marl`
//! behind the shield, default scenario, n = 5, seed 4, 200 steps, 1 000 messages):
//!
//! | message | bytes |
//! |---|---:|
//! | 0 detections | 182.3 (mean of 368) |
//! | 1 detection | 195.4 (mean of 326) |
//! | 2 detections | 207.4 (mean of 178) |
//! | typical (mean 1.14 detections per robot-step) | 196.6 |
//! | capacity (32 detections, worst values) | 807 |
//!
//! A measured detection costs ≈ 12.6 bytes ((207.4 − 182.3) / 2: ids < 128, positions inside
//! ±1 048 m, speeds below 16.4 m/s), so a message at capacity with in-building values is
//! ≈ 585 bytes.
//!
//! Per team step at n = 5 the radio carries five messages: ≈ 983 bytes on average
//! (5 × 199 + 5 × 32 × 19 = 4 035 at most); on the host link one `Act` frame of a step is
//! 966 bytes (step 100 of that run, COBS + kind + CRC included), and a team node
//! receives it once per robot. [`MAX_BODY`] (8 081 bytes) is the largest `Act` from the types
//! (10 messages at capacity), so a [`FrameReader`] and a send buffer are ≈ 8.2 KiB each.
//!
//! # Promises
//!
//! No heap, no panics on any input (the decoder is fuzzed: `fuzz/fuzz_targets/wire_decode.rs`),
//! and the same value encodes to the same bytes on every target.
pub mod check;
pub mod cobs;
pub mod golden;
pub mod node;
pub mod shield;

pub use shield::{ShieldAck, ShieldChunk, SHIELD_CHUNK};

use crate::action::{Action, ActionError};
use crate::belief::{BeliefConfig, StepReward, TeamBelief};
use crate::config::{MAX_HUMANS, MAX_ROBOTS, MAX_ZONES, MAX_ZONE_RECTS};
use crate::frame::{Detection, Frame, FrameLimits};
use crate::message::{bits_of, varint_max, Message, MESSAGE_MAX_BYTES};
use crate::zone::ZoneRect;
use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Protocol version, carried by [`Reset`] and [`Ready`]; a robot rejects other versions.
/// Version 3: a [`Message`] carries its sender's detections, the node fuses the team's.
pub const PROTOCOL_VERSION: u8 = 3;

/// Detections one [`BeliefStep`] can carry: every robot seeing every human.
pub const MAX_TEAM_DETECTIONS: usize = MAX_ROBOTS * MAX_HUMANS;

/// Largest postcard [`Detection`]: the id's varint and four `f32`.
pub const DETECTION_MAX_BYTES: usize = varint_max(16) + 4 * 4;

/// Largest postcard [`Act`]: step, message count, [`MAX_ROBOTS`] messages at capacity.
pub const ACT_MAX_BYTES: usize =
    varint_max(32) + varint_max(bits_of(MAX_ROBOTS)) + MAX_ROBOTS * MESSAGE_MAX_BYTES;

/// Largest postcard [`BeliefStep`]: step, count, [`MAX_TEAM_DETECTIONS`] detections.
pub const BELIEF_STEP_MAX_BYTES: usize = varint_max(32)
    + varint_max(bits_of(MAX_TEAM_DETECTIONS))
    + MAX_TEAM_DETECTIONS * DETECTION_MAX_BYTES;

/// Largest body (`kind ‖ payload ‖ crc`), from the types: the larger of an [`Act`] and a
/// [`BeliefStep`] at capacity (every other kind is smaller; the unit test
/// `largest_messages_fit` encodes every kind at capacity against it).
pub const MAX_BODY: usize = 1 + max(ACT_MAX_BYTES, BELIEF_STEP_MAX_BYTES) + 4;

const fn max(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}

/// Largest frame on the wire: COBS of [`MAX_BODY`] plus the delimiter.
pub const MAX_FRAME: usize = cobs::max_encoded_len(MAX_BODY) + 1;

pub(crate) const CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// The `kind` byte of each body type.
pub mod kind {
    /// [`super::Request::Reset`]
    pub const RESET: u8 = 0x01;
    /// [`super::Request::Observe`]
    pub const OBSERVE: u8 = 0x02;
    /// [`super::Request::Act`]
    pub const ACT: u8 = 0x03;
    /// [`super::Request::Belief`]
    pub const BELIEF: u8 = 0x04;
    /// [`super::Request::Stats`]
    pub const STATS: u8 = 0x05;
    /// [`super::Request::Shutdown`]
    pub const SHUTDOWN: u8 = 0x06;
    /// [`super::Request::Shield`]
    pub const SHIELD: u8 = 0x07;
    /// [`super::Response::Ready`]
    pub const READY: u8 = 0x81;
    /// [`super::Response::Message`]
    pub const MESSAGE: u8 = 0x82;
    /// [`super::Response::Action`]
    pub const ACTION: u8 = 0x83;
    /// [`super::Response::BeliefEstimates`]
    pub const BELIEF_ESTIMATES: u8 = 0x84;
    /// [`super::Response::Stats`]
    pub const STATS_REPLY: u8 = 0x85;
    /// [`super::Response::ShieldAck`]
    pub const SHIELD_ACK: u8 = 0x86;
    /// [`super::Response::Error`]
    pub const ERROR: u8 = 0xEE;
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Why bytes did not decode to a request or response.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DecodeError {
    /// The frame is too short for `kind ‖ crc`, or the payload ended early.
    Truncated,
    /// The COBS layer is malformed.
    BadCobs,
    /// The CRC does not match.
    BadCrc,
    /// The kind byte names no body type (or one of the wrong direction).
    UnknownKind(u8),
    /// The payload is not a valid postcard encoding of the kind's body.
    Postcard,
    /// The payload decoded but bytes were left over.
    TrailingBytes,
    /// The frame is longer than the receiver's buffer (it was dropped up to the next `0x00`).
    Overflow,
    /// A decoded value is out of its type's domain (e.g. an action index).
    Invalid,
    /// The payload's type refused a decoded value: a collection longer than its fixed
    /// capacity (a [`Message`] with more than `MAX_HUMANS` detections, a [`BeliefStep`]
    /// beyond [`MAX_TEAM_DETECTIONS`]) or an enum index that names no variant (postcard's
    /// `SerdeDeCustom`: the only custom errors our types' deserialisers raise).
    Refused,
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated => write!(f, "frame truncated"),
            Self::BadCobs => write!(f, "malformed COBS"),
            Self::BadCrc => write!(f, "CRC mismatch"),
            Self::UnknownKind(k) => write!(f, "unknown message kind 0x{k:02x}"),
            Self::Postcard => write!(f, "malformed payload"),
            Self::TrailingBytes => write!(f, "trailing bytes after the payload"),
            Self::Overflow => write!(f, "frame longer than the receive buffer"),
            Self::Invalid => write!(f, "value out of range"),
            Self::Refused => write!(f, "value refused (over capacity, or no such variant)"),
        }
    }
}

/// Why a value could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is too small (use `[u8; MAX_FRAME]`).
    BufferFull,
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "output buffer too small")
    }
}

// ---------------------------------------------------------------------------------------------
// Bodies
// ---------------------------------------------------------------------------------------------

/// Start an episode: the belief's configuration, zones and initial census, and the limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reset {
    /// Must equal [`PROTOCOL_VERSION`].
    pub version: u8,
    /// Index of this robot in the team (the policy's ego robot).
    pub robot: u8,
    /// Reward clipping.
    pub config: BeliefConfig,
    /// Validation limits (team size, humans, map).
    pub limits: FrameLimits,
    /// Number of real zones.
    pub zones: u8,
    /// The zones' rectangles.
    pub rects: Vec<ZoneRect, MAX_ZONE_RECTS>,
    /// Initial belief: one position per human (`limits.humans` of them).
    pub initial: Vec<[f32; 2], MAX_HUMANS>,
}

/// Phase two of a policy step: the team's messages of this step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Act {
    /// Step the messages belong to.
    pub step: u32,
    /// One message per robot of the team, any order.
    pub messages: Vec<Message, MAX_ROBOTS>,
}

/// One step of the team belief: the whole team's detections.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeliefStep {
    /// Step number.
    pub step: u32,
    /// The team's detections, in the order the robots reported them.
    pub detections: Vec<Detection, MAX_TEAM_DETECTIONS>,
}

/// A request from the host to a robot.
// No heap to box into: the large variants are the point (one request is decoded at a time).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// Start an episode.
    Reset(Reset),
    /// Phase one of a policy step: the robot's frame → its [`Message`].
    Observe(Frame),
    /// Phase two: the team's messages → the robot's [`Action`].
    Act(Act),
    /// Fold the team's detections into the belief → [`BeliefEstimates`].
    Belief(BeliefStep),
    /// Ask for [`Stats`].
    Stats,
    /// Stop; the robot answers with [`Stats`] and exits with `code`.
    Shutdown(u8),
    /// Part of the wall shield's map → [`ShieldAck`] ([`shield`]).
    Shield(ShieldChunk),
}

impl Request {
    /// The request's kind in words (log records).
    pub fn name(&self) -> &'static str {
        match self {
            Request::Reset(_) => "Reset",
            Request::Observe(_) => "Observe",
            Request::Act(_) => "Act",
            Request::Belief(_) => "Belief",
            Request::Stats => "Stats",
            Request::Shutdown(_) => "Shutdown",
            Request::Shield(_) => "Shield",
        }
    }
}

/// Reply to [`Reset`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ready {
    /// The robot's [`PROTOCOL_VERSION`].
    pub version: u8,
    /// Humans the belief tracks.
    pub humans: u16,
    /// Zone bins (zones + corridor).
    pub bins: u8,
    /// Whether a policy is loaded (`Observe`/`Act` are served).
    pub policy: bool,
}

/// The robot's action for one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionReply {
    /// Robot index.
    pub robot: u8,
    /// Step.
    pub step: u32,
    /// The action.
    pub action: Action,
}

/// The belief's estimates after one [`BeliefStep`]: m_t for all three tasks and the rewards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeliefEstimates {
    /// Step.
    pub step: u32,
    /// Per-task rewards of this step.
    pub rewards: StepReward,
    /// Tracking estimate, one position per human.
    pub positions: Vec<[f32; 2], MAX_HUMANS>,
    /// Step each human was last seen, or [`crate::belief::NEVER`].
    pub last_seen: Vec<u32, MAX_HUMANS>,
    /// Occupancy estimate: zones, then the corridor bin.
    pub occupancy: Vec<u16, MAX_ZONES>,
    /// Flow matrix over the bins, row-major `[from * bins + to]`.
    pub flow: Vec<u16, { MAX_ZONES * MAX_ZONES }>,
}

impl BeliefEstimates {
    /// The estimates of a belief (its state after the update that produced `rewards`).
    pub fn of<const M: usize, const Z: usize>(
        belief: &TeamBelief<M, Z>,
        step: u32,
        rewards: StepReward,
    ) -> Self {
        let bins = belief.zone_map().bins();
        let mut e = BeliefEstimates {
            step,
            rewards,
            positions: Vec::new(),
            last_seen: Vec::new(),
            occupancy: Vec::new(),
            flow: Vec::new(),
        };
        // Capacities match the belief's defaults; a larger generic belief is truncated.
        for p in belief.positions() {
            let _ = e.positions.push(*p);
        }
        for s in belief.last_seen() {
            let _ = e.last_seen.push(*s);
        }
        for o in belief.occupancy() {
            let _ = e.occupancy.push(*o);
        }
        for row in belief.flow().counts().iter().take(bins) {
            for n in row.iter().take(bins) {
                let _ = e.flow.push(*n);
            }
        }
        e
    }
}

/// Counters and the stack high-water mark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Stats {
    /// Requests handled.
    pub requests: u32,
    /// Requests answered with an error.
    pub errors: u32,
    /// Frames dropped by the receiver (COBS, CRC or overflow errors).
    pub dropped: u32,
    /// Stack bytes ever used (painted-stack high-water mark); 0 where not measured.
    pub stack_used: u32,
    /// Stack bytes available.
    pub stack_size: u32,
}

/// Which layer rejected a request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ErrorClass {
    /// The frame did not decode; `detail` is the [`DecodeError`] index.
    Decode,
    /// The request needs a [`Reset`] first.
    NotReset,
    /// The [`Reset`] was rejected; `detail` says why (see [`node`]).
    Reset,
    /// A frame or detection failed validation; `detail` is the [`crate::FrameError`] code.
    Frame,
    /// The belief rejected the update; `detail` is the [`crate::BeliefError`] code.
    Belief,
    /// The team's messages do not match the team (size, duplicate or unknown robot, step).
    Team,
    /// No policy is loaded on this robot.
    NoPolicy,
    /// The policy rejected the input; `detail` is the policy's own code.
    Policy,
    /// The request was a response kind or is not served here.
    Unsupported,
    /// A [`ShieldChunk`] was rejected; `detail` says why (see [`node`]).
    Shield,
}

/// A rejected request. `detail` is `variant << 16 | argument` of the underlying error enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    /// Which layer said no.
    pub class: ErrorClass,
    /// The error's variant and argument.
    pub detail: u32,
}

/// A response from a robot.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Response {
    /// Reply to [`Request::Reset`].
    Ready(Ready),
    /// Reply to [`Request::Observe`].
    Message(Message),
    /// Reply to [`Request::Act`].
    Action(ActionReply),
    /// Reply to [`Request::Belief`].
    BeliefEstimates(BeliefEstimates),
    /// Reply to [`Request::Stats`] and [`Request::Shutdown`].
    Stats(Stats),
    /// Any rejected request.
    Error(ErrorReply),
    /// Reply to [`Request::Shield`].
    ShieldAck(ShieldAck),
}

// ---------------------------------------------------------------------------------------------
// Encoding
// ---------------------------------------------------------------------------------------------

/// Writes `frame = COBS(kind ‖ postcard(body) ‖ crc) 0x00` into `out`; returns the frame.
fn encode_body<'a, T: Serialize>(
    kind: u8,
    body: &T,
    out: &'a mut [u8],
) -> Result<&'a [u8], EncodeError> {
    let off = cobs::headroom(out.len()) + 1;
    let (payload_len, body_len) = {
        let region = out.get_mut(off..).ok_or(EncodeError::BufferFull)?;
        let (k, rest) = region.split_first_mut().ok_or(EncodeError::BufferFull)?;
        *k = kind;
        let payload_len = postcard::to_slice(body, rest)
            .map_err(|_| EncodeError::BufferFull)?
            .len();
        let body_len = 1 + payload_len;
        let crc = CRC.checksum(region.get(..body_len).ok_or(EncodeError::BufferFull)?);
        region
            .get_mut(body_len..body_len + 4)
            .ok_or(EncodeError::BufferFull)?
            .copy_from_slice(&crc.to_le_bytes());
        (payload_len, body_len + 4)
    };
    let _ = payload_len;
    let n = cobs::encode_in_place(out, off, body_len).ok_or(EncodeError::BufferFull)?;
    *out.get_mut(n).ok_or(EncodeError::BufferFull)? = 0;
    out.get(..n + 1).ok_or(EncodeError::BufferFull)
}

impl Request {
    /// The kind byte.
    pub fn kind(&self) -> u8 {
        match self {
            Self::Reset(_) => kind::RESET,
            Self::Observe(_) => kind::OBSERVE,
            Self::Act(_) => kind::ACT,
            Self::Belief(_) => kind::BELIEF,
            Self::Stats => kind::STATS,
            Self::Shutdown(_) => kind::SHUTDOWN,
            Self::Shield(_) => kind::SHIELD,
        }
    }

    /// Encodes the request as one wire frame (delimiter included) into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8]) -> Result<&'a [u8], EncodeError> {
        let k = self.kind();
        match self {
            Self::Reset(b) => encode_body(k, b, out),
            Self::Observe(b) => encode_body(k, b, out),
            Self::Act(b) => encode_body(k, b, out),
            Self::Belief(b) => encode_body(k, b, out),
            Self::Stats => encode_body(k, &(), out),
            Self::Shutdown(c) => encode_body(k, c, out),
            Self::Shield(b) => encode_body(k, b, out),
        }
    }

    /// Decodes a body (the COBS-decoded frame: `kind ‖ payload ‖ crc`).
    pub fn decode(body: &[u8]) -> Result<Self, DecodeError> {
        let (k, payload) = split_body(body)?;
        Ok(match k {
            kind::RESET => Self::Reset(payload_of(payload)?),
            kind::OBSERVE => Self::Observe(payload_of(payload)?),
            kind::ACT => Self::Act(payload_of(payload)?),
            kind::BELIEF => Self::Belief(payload_of(payload)?),
            kind::STATS => {
                payload_of::<()>(payload)?;
                Self::Stats
            }
            kind::SHUTDOWN => Self::Shutdown(payload_of(payload)?),
            kind::SHIELD => Self::Shield(payload_of(payload)?),
            other => return Err(DecodeError::UnknownKind(other)),
        })
    }

    /// Decodes one whole frame (with or without its trailing `0x00`), using `scratch` for the
    /// COBS layer (`scratch.len() >= frame.len()`).
    pub fn decode_frame(frame: &[u8], scratch: &mut [u8]) -> Result<Self, DecodeError> {
        Self::decode(unframe(frame, scratch)?)
    }
}

impl Response {
    /// The kind byte.
    pub fn kind(&self) -> u8 {
        match self {
            Self::Ready(_) => kind::READY,
            Self::Message(_) => kind::MESSAGE,
            Self::Action(_) => kind::ACTION,
            Self::BeliefEstimates(_) => kind::BELIEF_ESTIMATES,
            Self::Stats(_) => kind::STATS_REPLY,
            Self::Error(_) => kind::ERROR,
            Self::ShieldAck(_) => kind::SHIELD_ACK,
        }
    }

    /// Encodes the response as one wire frame (delimiter included) into `out`.
    pub fn encode<'a>(&self, out: &'a mut [u8]) -> Result<&'a [u8], EncodeError> {
        let k = self.kind();
        match self {
            Self::Ready(b) => encode_body(k, b, out),
            Self::Message(b) => encode_body(k, b, out),
            Self::Action(b) => encode_body(k, b, out),
            Self::BeliefEstimates(b) => encode_body(k, b, out),
            Self::Stats(b) => encode_body(k, b, out),
            Self::Error(b) => encode_body(k, b, out),
            Self::ShieldAck(b) => encode_body(k, b, out),
        }
    }

    /// Decodes a body (the COBS-decoded frame: `kind ‖ payload ‖ crc`).
    pub fn decode(body: &[u8]) -> Result<Self, DecodeError> {
        let (k, payload) = split_body(body)?;
        Ok(match k {
            kind::READY => Self::Ready(payload_of(payload)?),
            kind::MESSAGE => Self::Message(payload_of(payload)?),
            kind::ACTION => {
                let a: ActionReply = payload_of(payload)?;
                // `Action`'s derive does not range-check; re-check through its constructor.
                Action::new(a.action.speed_index(), a.action.turn_index())
                    .map_err(|_: ActionError| DecodeError::Invalid)?;
                Self::Action(a)
            }
            kind::BELIEF_ESTIMATES => Self::BeliefEstimates(payload_of(payload)?),
            kind::STATS_REPLY => Self::Stats(payload_of(payload)?),
            kind::ERROR => Self::Error(payload_of(payload)?),
            kind::SHIELD_ACK => Self::ShieldAck(payload_of(payload)?),
            other => return Err(DecodeError::UnknownKind(other)),
        })
    }

    /// Decodes one whole frame (with or without its trailing `0x00`), using `scratch` for the
    /// COBS layer (`scratch.len() >= frame.len()`).
    pub fn decode_frame(frame: &[u8], scratch: &mut [u8]) -> Result<Self, DecodeError> {
        Self::decode(unframe(frame, scratch)?)
    }
}

/// Checks the CRC and splits a body into `(kind, payload)`.
pub fn split_body(body: &[u8]) -> Result<(u8, &[u8]), DecodeError> {
    if body.len() < 5 {
        return Err(DecodeError::Truncated);
    }
    let (data, crc) = body.split_at(body.len() - 4);
    let mut c = [0u8; 4];
    c.copy_from_slice(crc);
    if CRC.checksum(data) != u32::from_le_bytes(c) {
        return Err(DecodeError::BadCrc);
    }
    let (k, payload) = data.split_first().ok_or(DecodeError::Truncated)?;
    Ok((*k, payload))
}

fn payload_of<'de, T: Deserialize<'de>>(payload: &'de [u8]) -> Result<T, DecodeError> {
    match postcard::take_from_bytes::<T>(payload) {
        Ok((v, [])) => Ok(v),
        Ok(_) => Err(DecodeError::TrailingBytes),
        Err(postcard::Error::DeserializeUnexpectedEnd) => Err(DecodeError::Truncated),
        Err(postcard::Error::SerdeDeCustom) => Err(DecodeError::Refused),
        Err(_) => Err(DecodeError::Postcard),
    }
}

/// COBS-decodes one frame (an optional trailing `0x00` is stripped) into `scratch`.
pub fn unframe<'a>(frame: &[u8], scratch: &'a mut [u8]) -> Result<&'a [u8], DecodeError> {
    let frame = match frame.split_last() {
        Some((0, rest)) => rest,
        _ => frame,
    };
    let s = scratch
        .get_mut(..frame.len())
        .ok_or(DecodeError::Overflow)?;
    s.copy_from_slice(frame);
    let n = cobs::decode_in_place(s).map_err(|_| DecodeError::BadCobs)?;
    s.get(..n).ok_or(DecodeError::BadCobs)
}

// ---------------------------------------------------------------------------------------------
// Streaming receiver
// ---------------------------------------------------------------------------------------------

/// Collects bytes from a stream into frames and COBS-decodes them in place. `N` is the buffer
/// size; the default holds the largest frame.
pub struct FrameReader<const N: usize = MAX_FRAME> {
    buf: [u8; N],
    len: usize,
    overflow: bool,
}

impl<const N: usize> Default for FrameReader<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameReader<N> {
    /// An empty reader.
    pub const fn new() -> Self {
        FrameReader {
            buf: [0; N],
            len: 0,
            overflow: false,
        }
    }

    /// Feeds one byte. At a delimiter, returns the COBS-decoded body of the frame it closed
    /// (`kind ‖ payload ‖ crc`: pass it to [`Request::decode`] or [`Response::decode`]), or
    /// the reason it was dropped. Empty frames are skipped (`None`).
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], DecodeError>> {
        if byte != 0 {
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overflow = true,
            }
            return None;
        }
        let len = core::mem::take(&mut self.len);
        if core::mem::take(&mut self.overflow) {
            return Some(Err(DecodeError::Overflow));
        }
        if len == 0 {
            return None;
        }
        let frame = self.buf.get_mut(..len)?;
        Some(match cobs::decode_in_place(frame) {
            Ok(n) => frame.get(..n).ok_or(DecodeError::BadCobs),
            Err(_) => Err(DecodeError::BadCobs),
        })
    }

    /// Bytes of the frame being collected.
    pub fn pending(&self) -> usize {
        self.len
    }
}

#[cfg(test)]
mod tests;

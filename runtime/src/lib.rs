//! # cisense-runtime
//!
//! What a robot runs: the observation it is handed each step ([`Frame`]), the message it
//! broadcasts to its team ([`Message`]), the action it takes ([`Action`]), and the team's belief
//! about the building's occupants ([`TeamBelief`]) with the three monitoring tasks' estimators,
//! the active-improvement reward and the error metrics. The quantised policy lives in
//! [`policy`] (see its module docs).
//!
//! ## Layers
//!
//! * **The wire layer** ([`frame`], [`message`], [`action`]): plain `Copy`/`Clone` data with
//!   `serde` derives, encoded with postcard. Untrusted values go through one checked door
//!   ([`Frame::validate`]); after it, nothing that reads a frame can fail.
//! * **The geometry layer** ([`zone`], [`contact`]): a compact point → zone lookup built from
//!   rectangles, handed in by the host (no heap; the belief needs no grid map — only the shield
//!   holds one), and the one contact rule of a moving disc with a wall cell, which the shield
//!   runs in `f32` and the simulator's world in `f64`.
//! * **The belief layer** ([`belief`]): the team belief, the task estimates m_t = Φ(b_t) and the
//!   reward r_t = clip(‖m_t − m_{t−1}‖₁, 0, r_max), exactly as `DESIGN.md` defines them.
//! * **The safety layer** ([`shield`]): the wall shield between the policy's logits and the
//!   wheels — the building's occupancy bitmap and the robot's kinematics, so a robot never
//!   executes an action that would run it into a wall (the map reaches a robot over the
//!   [`wire`] in chunks).
//! * **The metrics layer** ([`metrics`]): per-step errors against ground truth. They live here,
//!   beside the belief, so that training, evaluation and the robot agree on every definition.
//!
//! ## Promises
//!
//! * **No heap, no `std`.** Every capacity is a const generic with a default listed in
//!   [`config`]; a full container is an error value, never a reallocation.
//! * **No panics on any input.** The crate denies `unwrap`, `expect`, `panic!` and indexing that
//!   input can drive; every fallible operation returns a small `Copy` error enum.
//! * **State is unchanged on error.** Each mutating operation validates its whole input before
//!   touching state.
//! * **Determinism.** The belief uses only IEEE-754 `+ − × ÷`, comparisons and `libm`
//!   (software, bit-exact) — never a platform `sin`/`cos` — so the same inputs give the same bits
//!   on x86_64, aarch64 and thumbv7em. The policy's inference path is integer-only.
//! * **Time and randomness come in from outside**: step numbers are arguments, and sampling
//!   takes a caller-supplied `rand_core` generator.
#![no_std]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable
    )
)]
#![warn(missing_docs)]
// `!(x >= lo && x <= hi)` is deliberate: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod action;
pub mod belief;
pub mod config;
pub mod contact;
pub mod frame;
pub mod message;
pub mod metrics;
pub mod policy;
pub mod q;
mod serde_array;
pub mod shield;
pub mod wire;
pub mod zone;

pub use action::{Action, ActionError};
pub use belief::{BeliefConfig, BeliefError, StepReward, TeamBelief};
pub use frame::{Detection, Frame, FrameError, FrameLimits};
pub use message::Message;
pub use policy::{BlobError, Policy, PolicyError, Weights};
pub use zone::{ZoneMap, ZoneMapError, ZoneRect};

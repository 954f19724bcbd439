//! # The cooperative-sensing policy, quantised, in fixed memory
//!
//! The paper's actor (hidden width 64) as a robot runs it: integer arithmetic only, no heap,
//! the same bits on x86_64, aarch64 and thumbv7em, and an f32 reference of the same network
//! beside it.
//!
//! ## The layers
//!
//! * **The architecture layer** ([`arch`]): the one description of widths, named tensors,
//!   fixed-point formats and the MAC count; both paths are written against it.
//! * **The feature layer** ([`features`]): `Frame` and team belief → normalised inputs (the
//!   blob's observation mode, [`arch::Obs`], picks the human tokens), the only `f32` on the
//!   inference path, quantised at the door to int8 (`libm` only, so bit-exact everywhere).
//! * **The format layer** ([`blob`]): the `.cisw` weight blob. One checked door,
//!   [`Weights::from_bytes`], validates everything (magic, version, scheme, dimensions,
//!   lengths, CRC-32, every tensor shape, every requantisation, the tables); once it returns
//!   `Ok`, no kernel and no accessor can fail. Zero-copy: weights are read in place from flash.
//! * **The kernel layer** ([`kernels`]): int8 weights × int8/int16 activations → int32 dense layers with one Q15
//!   multiplier + shift requantisation per output row, int16 GRU gates and state, masked
//!   multi-head attention with a table softmax, sigmoid/tanh/exp tables from the blob.
//! * **The policy layer** ([`Policy`]): the two-phase step of robots sharing a radio —
//!   [`Policy::observe`]`(&Frame, &TeamBelief) -> Message` (the belief is b(t−1), what the
//!   team knew before this step), then [`Policy::act`]`(&[Message]) -> Action`
//!   (greedy) or [`Policy::act_sampled`] (with a caller-supplied seeded `rand_core` generator).
//!   Recurrent state persists in the policy; [`Policy::reset`] starts an episode.
//! * **The reference layer** ([`float`]): the same network in f32 (`no_std`, `libm`), the
//!   definition the integer policy is tested against and what export calibrates on.
//! * **Host tooling** (feature `std`): [`export`] — deterministic random init, calibration of
//!   activation ranges on recorded frame sequences, quantisation, the blob writer — plus
//!   [`synth`] (synthetic frame sequences until the simulator exists) and [`check`] (the
//!   float ≡ integer agreement measurement, fed any iterator of team steps).
//!
//! ## The network (per robot, per step)
//!
//! | stage | shape | integer form (weights always int8, per-row scales) |
//! |---|---|---|
//! | ego MLP | 22 → 64 → 64, ReLU | int8 inputs (1/127), int16 activations |
//! | human MLP (shared, per human token) | 10 → 64 → 64, ReLU | int8 inputs, int16 tokens |
//! | dummy token | 64 | int16 at the token scale, from the blob |
//! | cross-attention, 4 heads, query h_rob | K, V over live tokens | 12-bit q/k (in i16), int16 v, Q.12 scores, Q0.15 weights |
//! | GRU_ego over h_rob ∥ c_hum | 128 → 64 | int16 in, Q3.12 gates, Q0.15 state = the [`Message`] |
//! | team attention, 4 heads, query h_ego | K, V over team (1…R) | Q0.15 in, 12-bit q/k, int16 v |
//! | GRU_int over h_ego ∥ c_ego | 128 → 64 | as GRU_ego |
//! | heads | 64 → 3 (speed), 64 → 3 (turn) | Q.12 int32 logits |
//!
//! ## Promises
//!
//! * **No panic on any input.** Frames are read with iterators and clamps (NaN → 0 at the
//!   door); the message slice is bounded by the team capacity `R` (more distinct robots is a
//!   [`PolicyError`], state unchanged); blobs go through the checked door. The crate denies
//!   `unwrap`/`expect`/`panic`/indexing lints.
//! * **No heap.** Capacities are const generics (`H` detections and belief humans, `R`
//!   robots); the policy is a fixed-size value. Its `size_of` with the [`Weights`] view and
//!   the team belief is checked by a test against 24 KiB, the blob against 128 KiB of flash
//!   (`memory_budgets` prints the figures). Stack use per call is a few
//!   hundred bytes of locals (feature vectors, one token, the GRU input).
//! * **Determinism.** Integer arithmetic with explicit widening, wrapping and saturation; the
//!   only float is the feature computation at the door (IEEE-754 basic ops and `libm`). Every
//!   sum over tokens is an exact integer sum, so detections in any order give the same bits.
//! * **Randomness comes from outside**: sampling takes a `rand_core::RngCore`.
pub mod arch;
pub mod blob;
pub mod features;
pub mod float;
pub mod kernels;
pub mod qpolicy;

#[cfg(feature = "std")]
pub mod check;
#[cfg(feature = "std")]
pub mod export;
#[cfg(feature = "std")]
pub mod synth;

pub use blob::{BlobError, Weights};
pub use float::{FloatLogits, FloatMessage, FloatPolicy, FloatWeights};
#[cfg(all(feature = "std", target_arch = "x86_64"))]
pub use kernels::linear::packed::{HostPack, LayerPack};
pub use qpolicy::{Policy, PolicyError, QLogits, QProbe, QVals, RecurrentState, TeamKv};

//! The one architecture description both the float reference ([`super::float`]) and the
//! integer policy ([`super::qpolicy`]) are built from: widths, the named tensors, fixed-point
//! formats and the MAC count.
//!
//! ```text
//! ego features (EGO_IN) ─ Linear+ReLU ─ Linear+ReLU ─► h_rob (D) ───────────────┐ query
//! each human token (HUM_IN) ─ Linear+ReLU ─ Linear+ReLU ─► token (D) ┐           │
//!                                        learnable dummy token (D) ┴► keys/values ┴► MHA ─► c_hum
//! GRU_ego(h_ego, h_rob ∥ c_hum) ─► h_ego ─► Message (broadcast)
//! MHA(query h_ego, keys/values = team's h_ego, own included) ─► c_ego
//! GRU_int(h_int, h_ego ∥ c_ego) ─► h_int ─► Linear ─► speed logits (3), Linear ─► turn logits (3)
//! ```
//!
//! ## The human tokens: two observation modes, one layout
//!
//! The blob says which set of human tokens the network reads ([`Obs`], stored in the payload);
//! everything downstream of the token MLP is the same network.
//!
//! * [`Obs::Belief`] (the shipped mode): at step t a robot observes with the team belief
//!   b(t−1) — every team detection fused through step t−1, at t = 0 the prior — plus its own
//!   frame of t. One token per human of the belief, in id order; a human in the robot's own
//!   frame now is encoded from that detection (seen = 1, age 0), every other from the
//!   belief's estimate (seen = 0, heading/speed 0, age since last seen). The belief's
//!   staleness is what the reward pays for, so the policy reads it instead of having to
//!   memorise it in its GRUs.
//! * [`Obs::Paper`] (the paper's observation, the `marl-paper` ablation): one token per
//!   detection of this frame (seen = 1, age 0); the belief is not read.
//!
//! Both fill the same [`HUM_IN`] features ([`super::features::human_tokens`]): the modes
//! differ only in which tokens exist, so one trainer, one exporter and one integer path serve
//! both, and the `marl-paper` row differs from `marl` in its input alone.
use crate::action::{SPEEDS, TURNS};
use crate::config::{HIDDEN, LIDAR_RAYS};

/// Hidden width `d` (the paper's 64).
pub const D: usize = HIDDEN;
/// Attention heads in both MHA blocks.
pub const HEADS: usize = 4;
/// Width of one head.
pub const HEAD_DIM: usize = D / HEADS;
/// Ego features: x, y, sin θ, cos θ, speed, LiDAR beams, visible-count (see [`super::features`]).
pub const EGO_IN: usize = 5 + LIDAR_RAYS + 1;
/// Per-human-token features (see [`super::features`]): near field — ego-frame forward, left
/// and distance over the camera range (clamped), sin/cos of the relative heading, speed — then
/// far field — forward and left over the map diagonal — then age since last seen and the
/// seen-now flag. The first six are the format-1 (paper) features, in the same order.
pub const HUM_IN: usize = 10;

/// Which human tokens the network reads (stored in the blob; see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Obs {
    /// One token per human of the team belief b(t−1), this frame's detections overriding.
    Belief,
    /// The paper's: one token per detection of this frame.
    Paper,
}

impl Obs {
    /// The name used in configs, reports and method names.
    pub const fn name(self) -> &'static str {
        match self {
            Obs::Belief => "belief",
            Obs::Paper => "paper",
        }
    }
}
/// GRU gate rows (r, z, n — PyTorch order).
pub const GATES: usize = 3 * D;
/// GRU input width (`h_rob ∥ c_hum`, and `h_ego ∥ c_ego`).
pub const GRU_IN: usize = 2 * D;
/// Entries of every activation table (256 linear segments).
pub const TABLE_LEN: usize = 257;
/// Width of the speed head.
pub const N_SPEEDS: usize = SPEEDS;
/// Width of the turn head.
pub const N_TURNS: usize = TURNS;

/// Fractional bits of GRU gate pre-activations (Q3.12, range ±8) — the sigmoid/tanh input.
pub const GATE_FRAC: u32 = 12;
/// Fractional bits of GRU hidden states and of every table output (Q0.15).
pub const STATE_FRAC: u32 = 15;
/// Fractional bits of attention scores and logits (Q.12 in an i32).
pub const SCORE_FRAC: u32 = 12;
/// Domain of the sigmoid/tanh tables: [−8, 8).
pub const GATE_RANGE: f64 = 8.0;
/// Domain of the exp table: [−16, 0].
pub const EXP_RANGE: f64 = 16.0;

/// Every named activation tensor. The float reference reports each to a probe (calibration),
/// the integer policy reports its integer values (per-layer error tests); the blob stores one
/// diagnostic scale per tensor in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Tensor {
    /// Ego features after normalisation (int8, scale 1/127).
    EgoIn = 0,
    /// Ego MLP hidden layer.
    Ego1,
    /// Ego embedding `h_rob` (cross-attention query input, first half of GRU_ego input).
    HRob,
    /// One detection's features (int8, scale 1/127).
    HumIn,
    /// Human MLP hidden layer.
    Hum1,
    /// Human token (human MLP output and the dummy token).
    Token,
    /// Cross-attention query.
    CrossQ,
    /// Cross-attention keys.
    CrossK,
    /// Cross-attention values (and, by convexity, the pre-projection attention output).
    CrossV,
    /// Human context `c_hum` (second half of GRU_ego input; shares HRob's scale).
    CHum,
    /// Ego GRU state `h_ego` (Q0.15).
    HEgo,
    /// Team-attention query.
    TeamQ,
    /// Team-attention keys.
    TeamK,
    /// Team-attention values.
    TeamV,
    /// Team context `c_ego` (second half of GRU_int input).
    CEgo,
    /// Interaction GRU state `h_int` (Q0.15).
    HInt,
    /// Speed logits (Q.12).
    SpeedLogits,
    /// Turn logits (Q.12).
    TurnLogits,
}

/// Number of [`Tensor`]s.
pub const N_TENSORS: usize = 18;

impl Tensor {
    /// All tensors, in blob order.
    pub const ALL: [Tensor; N_TENSORS] = [
        Tensor::EgoIn,
        Tensor::Ego1,
        Tensor::HRob,
        Tensor::HumIn,
        Tensor::Hum1,
        Tensor::Token,
        Tensor::CrossQ,
        Tensor::CrossK,
        Tensor::CrossV,
        Tensor::CHum,
        Tensor::HEgo,
        Tensor::TeamQ,
        Tensor::TeamK,
        Tensor::TeamV,
        Tensor::CEgo,
        Tensor::HInt,
        Tensor::SpeedLogits,
        Tensor::TurnLogits,
    ];

    /// Index into per-tensor tables.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// The vector each dense layer multiplies, one entry per distinct input (the attention keys
/// and values read the same vector, so do the two heads). The float reference reports each to
/// a probe ([`super::float::Probe::input`]); the exporter's error-compensating rounding needs
/// their second moments (`export::rounding`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum LayerInput {
    /// Ego MLP layer 1: the ego features.
    EgoIn = 0,
    /// Ego MLP layer 2: its hidden layer.
    Ego1,
    /// Human MLP layer 1: one token's features.
    HumIn,
    /// Human MLP layer 2: its hidden layer.
    Hum1,
    /// Cross-attention keys and values: each human token and the dummy token.
    CrossKv,
    /// Cross-attention query: `h_rob`.
    CrossQ,
    /// Cross-attention output projection: the attention-weighted values.
    CrossO,
    /// GRU_ego, input side: `h_rob ∥ c_hum`.
    GruEgoX,
    /// GRU_ego, hidden side: `h_ego` before the step.
    GruEgoH,
    /// Team-attention keys and values: each message's `h_ego`.
    TeamKv,
    /// Team-attention query: the robot's own `h_ego`.
    TeamQ,
    /// Team-attention output projection: the attention-weighted values.
    TeamO,
    /// GRU_int, input side: `h_ego ∥ c_ego`.
    GruIntX,
    /// GRU_int, hidden side: `h_int` before the step.
    GruIntH,
    /// Both heads: `h_int` after the step.
    Heads,
}

/// Number of [`LayerInput`]s.
pub const N_LAYER_INPUTS: usize = 15;

impl LayerInput {
    /// All layer inputs, in index order.
    pub const ALL: [LayerInput; N_LAYER_INPUTS] = [
        LayerInput::EgoIn,
        LayerInput::Ego1,
        LayerInput::HumIn,
        LayerInput::Hum1,
        LayerInput::CrossKv,
        LayerInput::CrossQ,
        LayerInput::CrossO,
        LayerInput::GruEgoX,
        LayerInput::GruEgoH,
        LayerInput::TeamKv,
        LayerInput::TeamQ,
        LayerInput::TeamO,
        LayerInput::GruIntX,
        LayerInput::GruIntH,
        LayerInput::Heads,
    ];

    /// Index into per-input tables.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The vector's length.
    pub const fn width(self) -> usize {
        match self {
            LayerInput::EgoIn => EGO_IN,
            LayerInput::HumIn => HUM_IN,
            LayerInput::GruEgoX | LayerInput::GruIntX => GRU_IN,
            _ => D,
        }
    }
}

/// Multiply-accumulates of one robot-step (observe + act) with `humans` human tokens — in
/// [`Obs::Belief`] every human of the belief, in [`Obs::Paper`] the visible detections — and
/// `team` robots attending (own included): the dense layers' ([`dense_macs`]) plus the
/// attention dot products (twice: the kernel's max pass and weight pass recompute them rather
/// than buffer scores) and the attention-weighted sums; not the table look-ups or requants
/// nor the feature computation (a few hundred float operations per token).
pub const fn macs(humans: usize, team: usize) -> u64 {
    let tokens = humans + 1; // + dummy
    let attention = tokens * 3 * D /* qk ×2, av */ + team * 3 * D;
    dense_macs(humans, team) + attention as u64
}

/// The dense layers' share of [`macs`]: every weight × activation product. The dummy token's
/// key and value are constants of the weights (computed once when the policy is built), so
/// they do not count.
pub const fn dense_macs(humans: usize, team: usize) -> u64 {
    let ego = EGO_IN * D + D * D;
    let human = humans * (HUM_IN * D + D * D);
    let cross = D * D /* q */ + humans * 2 * D * D /* k, v */ + D * D /* o */;
    let gru = GATES * GRU_IN + GATES * D;
    let team_attn = D * D + team * 2 * D * D + D * D;
    let heads = D * (N_SPEEDS + N_TURNS);
    (ego + human + cross + gru + team_attn + gru + heads) as u64
}

//! The f32 reference of the network: the definition the integer policy is measured against,
//! and what training's export calibrates on. `no_std` (math from `libm`), no heap: weights are
//! held in any `T: `[`Store`] (`Vec<f32>` from a trainer, `&'static [f32]` on a target).
//!
//! ## Weight layout (PyTorch's, so a trainer hands tensors over unchanged)
//! * [`Linear`]: `w` is `[rows × cols]` row-major (`nn.Linear.weight`, out × in), `b` is
//!   `[rows]`; y = W x + b.
//! * [`Mha`]: `nn.MultiheadAttention` with `in_proj_weight = [wq; wk; wv]` split into three
//!   `D × D` linears and `out_proj` as `wo`; per head h (dims 16h..16h+16):
//!   softmax(q_h·k_h / √16) weights over the live tokens, o = Wo concat(heads) + bo.
//! * [`Gru`]: `nn.GRUCell`: `w_ih` is `[3D × in]`, `w_hh` `[3D × D]`, rows in gate order
//!   r, z, n; r = σ(W_ir x + b_ir + W_hr h + b_hr), z = σ(… z …),
//!   n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn)), h' = (1 − z) ⊙ n + z ⊙ h.
//!
//! The MLPs apply ReLU after both layers (MAPPO's `MLPBase` habit); there is no LayerNorm (the
//! paper names none, and an integer LayerNorm would cost a square root per token).
//!
//! A tensor's storage is any [`Store`]; a host may use [`packed::HostF32`], which also carries
//! a copy of each weight matrix laid out for a vector kernel that keeps [`dot_f32`]'s order
//! (the same bits, faster: the trainer's rollout runs every robot-step here).
use super::arch::Obs;
use super::arch::{
    LayerInput, Tensor, D, EGO_IN, GATES, GRU_IN, HEADS, HEAD_DIM, HUM_IN, N_SPEEDS, N_TURNS,
};
use super::features::{dequantised, ego_features, human_tokens, Norm};
use crate::belief::TeamBelief;
use crate::config::{MAX_HUMANS, MAX_ROBOTS};
use crate::frame::Frame;

#[cfg(feature = "std")]
pub mod packed;

/// The storage of one float tensor: its values, and where a host made one, a copy of a weight
/// matrix in [`packed`]'s layout (only ever a second layout of the same values).
pub trait Store: AsRef<[f32]> {
    /// The packed copy of this matrix, if this storage carries one.
    #[inline]
    fn packed(&self) -> Option<&[f32]> {
        None
    }
}

impl Store for &[f32] {}

impl<const N: usize> Store for [f32; N] {}

#[cfg(feature = "std")]
impl Store for std::vec::Vec<f32> {}

/// A dense layer: `w` row-major `[rows × cols]`, `b` `[rows]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear<T> {
    /// Output width.
    pub rows: usize,
    /// Input width.
    pub cols: usize,
    /// Weights, row-major.
    pub w: T,
    /// Bias.
    pub b: T,
}

/// Multi-head attention projections (PyTorch `nn.MultiheadAttention`, embed = kdim = vdim = D).
#[derive(Clone, Debug, PartialEq)]
pub struct Mha<T> {
    /// Query projection.
    pub wq: Linear<T>,
    /// Key projection.
    pub wk: Linear<T>,
    /// Value projection.
    pub wv: Linear<T>,
    /// Output projection.
    pub wo: Linear<T>,
}

/// A GRU cell (PyTorch `nn.GRUCell`, gate order r, z, n).
#[derive(Clone, Debug, PartialEq)]
pub struct Gru<T> {
    /// Input width.
    pub input: usize,
    /// `[3D × input]`.
    pub w_ih: T,
    /// `[3D × D]`.
    pub w_hh: T,
    /// `[3D]`.
    pub b_ih: T,
    /// `[3D]`.
    pub b_hh: T,
}

/// Every float tensor of the actor, by name. This is the hand-over struct between a trainer
/// and the blob writer.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatWeights<T> {
    /// Which human tokens the network reads (see [`super::arch`]).
    pub obs: Obs,
    /// Feature normalisation constants.
    pub norm: Norm,
    /// Ego MLP: `EGO_IN → D → D`.
    pub ego_mlp: [Linear<T>; 2],
    /// Shared human MLP: `HUM_IN → D → D`.
    pub human_mlp: [Linear<T>; 2],
    /// The learnable dummy token, `[D]`, in token space (after the human MLP).
    pub dummy_token: T,
    /// Ego-query cross-attention over human tokens.
    pub cross_attn: Mha<T>,
    /// `GRU_ego` over `h_rob ∥ c_hum`.
    pub gru_ego: Gru<T>,
    /// Attention over the team's `h_ego`.
    pub team_attn: Mha<T>,
    /// `GRU_int` over `h_ego ∥ c_ego`.
    pub gru_int: Gru<T>,
    /// Speed head `D → 3`.
    pub head_speed: Linear<T>,
    /// Turn head `D → 3`.
    pub head_turn: Linear<T>,
}

/// Which tensor has the wrong shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShapeError(pub &'static str);

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "float tensor `{}` has the wrong shape", self.0)
    }
}

fn lin_ok<T: Store>(
    l: &Linear<T>,
    rows: usize,
    cols: usize,
    name: &'static str,
) -> Result<(), ShapeError> {
    if l.rows == rows
        && l.cols == cols
        && l.w.as_ref().len() == rows * cols
        && l.b.as_ref().len() == rows
    {
        Ok(())
    } else {
        Err(ShapeError(name))
    }
}

fn gru_ok<T: Store>(g: &Gru<T>, name: &'static str) -> Result<(), ShapeError> {
    if g.input == GRU_IN
        && g.w_ih.as_ref().len() == GATES * GRU_IN
        && g.w_hh.as_ref().len() == GATES * D
        && g.b_ih.as_ref().len() == GATES
        && g.b_hh.as_ref().len() == GATES
    {
        Ok(())
    } else {
        Err(ShapeError(name))
    }
}

impl<T: Store> FloatWeights<T> {
    /// Checks every tensor's shape against the architecture (and that all values are finite).
    pub fn check(&self) -> Result<(), ShapeError> {
        lin_ok(&self.ego_mlp[0], D, EGO_IN, "ego_mlp[0]")?;
        lin_ok(&self.ego_mlp[1], D, D, "ego_mlp[1]")?;
        lin_ok(&self.human_mlp[0], D, HUM_IN, "human_mlp[0]")?;
        lin_ok(&self.human_mlp[1], D, D, "human_mlp[1]")?;
        if self.dummy_token.as_ref().len() != D {
            return Err(ShapeError("dummy_token"));
        }
        for (m, n) in [
            (&self.cross_attn, "cross_attn"),
            (&self.team_attn, "team_attn"),
        ] {
            lin_ok(&m.wq, D, D, n)?;
            lin_ok(&m.wk, D, D, n)?;
            lin_ok(&m.wv, D, D, n)?;
            lin_ok(&m.wo, D, D, n)?;
        }
        gru_ok(&self.gru_ego, "gru_ego")?;
        gru_ok(&self.gru_int, "gru_int")?;
        lin_ok(&self.head_speed, N_SPEEDS, D, "head_speed")?;
        lin_ok(&self.head_turn, N_TURNS, D, "head_turn")?;
        if !self.norm.is_valid() {
            return Err(ShapeError("norm"));
        }
        let mut finite = true;
        self.for_each_tensor(|_, t| finite &= t.iter().all(|v| v.is_finite()));
        if finite {
            Ok(())
        } else {
            Err(ShapeError("non-finite value"))
        }
    }

    /// Visits every tensor with a stable name (for init, export and statistics).
    pub fn for_each_tensor(&self, mut f: impl FnMut(&'static str, &[f32])) {
        let lin = |f: &mut dyn FnMut(&'static str, &[f32]), n: [&'static str; 2], l: &Linear<T>| {
            f(n[0], l.w.as_ref());
            f(n[1], l.b.as_ref());
        };
        lin(&mut f, ["ego_mlp.0.w", "ego_mlp.0.b"], &self.ego_mlp[0]);
        lin(&mut f, ["ego_mlp.1.w", "ego_mlp.1.b"], &self.ego_mlp[1]);
        lin(
            &mut f,
            ["human_mlp.0.w", "human_mlp.0.b"],
            &self.human_mlp[0],
        );
        lin(
            &mut f,
            ["human_mlp.1.w", "human_mlp.1.b"],
            &self.human_mlp[1],
        );
        f("dummy_token", self.dummy_token.as_ref());
        for (m, n) in [(&self.cross_attn, 0), (&self.team_attn, 1)] {
            let names: [[&'static str; 2]; 4] = if n == 0 {
                [
                    ["cross.wq.w", "cross.wq.b"],
                    ["cross.wk.w", "cross.wk.b"],
                    ["cross.wv.w", "cross.wv.b"],
                    ["cross.wo.w", "cross.wo.b"],
                ]
            } else {
                [
                    ["team.wq.w", "team.wq.b"],
                    ["team.wk.w", "team.wk.b"],
                    ["team.wv.w", "team.wv.b"],
                    ["team.wo.w", "team.wo.b"],
                ]
            };
            for (l, nm) in [&m.wq, &m.wk, &m.wv, &m.wo].into_iter().zip(names) {
                lin(&mut f, nm, l);
            }
        }
        for (g, n) in [(&self.gru_ego, "gru_ego"), (&self.gru_int, "gru_int")] {
            let _ = n;
            let names = if n == "gru_ego" {
                [
                    "gru_ego.w_ih",
                    "gru_ego.w_hh",
                    "gru_ego.b_ih",
                    "gru_ego.b_hh",
                ]
            } else {
                [
                    "gru_int.w_ih",
                    "gru_int.w_hh",
                    "gru_int.b_ih",
                    "gru_int.b_hh",
                ]
            };
            f(names[0], g.w_ih.as_ref());
            f(names[1], g.w_hh.as_ref());
            f(names[2], g.b_ih.as_ref());
            f(names[3], g.b_hh.as_ref());
        }
        lin(&mut f, ["head_speed.w", "head_speed.b"], &self.head_speed);
        lin(&mut f, ["head_turn.w", "head_turn.b"], &self.head_turn);
    }
}

/// Receives every named activation of a forward pass (calibration, diagnostics).
pub trait Probe {
    /// One tensor's values (a token tensor is reported once per token).
    fn record(&mut self, t: Tensor, v: &[f32]);

    /// The vector a dense layer is about to multiply (the exporter's rounding statistics);
    /// ignored unless overridden.
    #[inline]
    fn input(&mut self, _l: LayerInput, _x: &[f32]) {}
}

/// A probe that ignores everything.
pub struct NoProbe;

impl Probe for NoProbe {
    #[inline]
    fn record(&mut self, _: Tensor, _: &[f32]) {}
}

/// Partial sums kept by [`dot_f32`].
const LANES: usize = 8;

/// `Σ wᵢ xᵢ` over the shorter of the two slices, in one fixed order on every target: lane `j`
/// sums elements `j, j + 8, …`, the eight lanes are folded pairwise, then the tail is added in
/// order. The independent lanes let the compiler keep the sums in SIMD registers (a serial fold
/// is bound by the add latency: the trainer's rollout spent a quarter of its time there), and
/// since Rust never reassociates or fuses float operations, the bits are the same everywhere.
#[inline(always)]
pub fn dot_f32(w: &[f32], x: &[f32]) -> f32 {
    let n = w.len().min(x.len());
    let (w, x) = (w.get(..n).unwrap_or(&[]), x.get(..n).unwrap_or(&[]));
    let (wc, xc) = (w.chunks_exact(LANES), x.chunks_exact(LANES));
    let (wt, xt) = (wc.remainder(), xc.remainder());
    let mut acc = [0.0f32; LANES];
    for (a, b) in wc.zip(xc) {
        for ((s, p), q) in acc.iter_mut().zip(a).zip(b) {
            *s += p * q;
        }
    }
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    let mut s = ((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7));
    for (p, q) in wt.iter().zip(xt) {
        s += p * q;
    }
    s
}

/// y = W x + b over slices (lengths from the weights; short inputs read as missing terms).
pub fn linear_f32<T: Store>(l: &Linear<T>, x: &[f32], y: &mut [f32], relu: bool) {
    let written = affine_f32(l.w.as_ref(), l.w.packed(), l.cols, l.b.as_ref(), x, y);
    if relu {
        for o in y.iter_mut().take(written) {
            *o = o.max(0.0);
        }
    }
}

/// `y_o = b_o + dot_f32(W_o, x)` for the rows of `w` (`cols` wide). With `w`'s packed copy
/// ([`packed`]) on a host whose CPU has the vector kernel, that kernel; else, on x86-64 hosts
/// with AVX2, this loop compiled for it: the eight lanes of [`dot_f32`] then fill one 256-bit
/// register instead of two 128-bit ones. The same operations in the same order (Rust neither
/// fuses nor reassociates), so the same bits; the trainer's rollouts and the `marl-float`
/// methods run every robot-step through here. Returns the outputs written.
#[inline]
fn affine_f32(
    w: &[f32],
    packed: Option<&[f32]>,
    cols: usize,
    b: &[f32],
    x: &[f32],
    y: &mut [f32],
) -> usize {
    #[cfg(feature = "std")]
    if let Some(p) = packed {
        if let Some(written) = packed::affine(p, w.len() / cols.max(1), cols, b, x, y) {
            return written;
        }
    }
    #[cfg(not(feature = "std"))]
    let _ = packed;
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { affine_f32_avx2(w, cols, b, x, y) };
        }
    }
    affine_f32_body(w, cols, b, x, y)
}

/// [`affine_f32`] with AVX2 enabled; callers check for it first.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
fn affine_f32_avx2(w: &[f32], cols: usize, b: &[f32], x: &[f32], y: &mut [f32]) -> usize {
    affine_f32_body(w, cols, b, x, y)
}

/// [`affine_f32`]'s body, always inlined (so the AVX2 caller compiles it with AVX2).
#[inline(always)]
fn affine_f32_body(w: &[f32], cols: usize, b: &[f32], x: &[f32], y: &mut [f32]) -> usize {
    let mut written = 0;
    for ((o, row), b) in y.iter_mut().zip(w.chunks_exact(cols.max(1))).zip(b) {
        *o = *b + dot_f32(row, x);
        written += 1;
    }
    written
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + libm::expf(-x))
}

/// One PyTorch `GRUCell` step: `h ← GRU(h, x)`.
pub fn gru_f32<T: Store>(g: &Gru<T>, x: &[f32], h: &mut [f32; D]) {
    let mut gi = [0.0f32; GATES];
    let mut gh = [0.0f32; GATES];
    affine_f32(
        g.w_ih.as_ref(),
        g.w_ih.packed(),
        g.input,
        g.b_ih.as_ref(),
        x,
        &mut gi,
    );
    affine_f32(
        g.w_hh.as_ref(),
        g.w_hh.packed(),
        D,
        g.b_hh.as_ref(),
        &h[..],
        &mut gh,
    );
    let (gi_r, rest) = gi.split_at(D);
    let (gi_z, gi_n) = rest.split_at(D);
    let (gh_r, rest) = gh.split_at(D);
    let (gh_z, gh_n) = rest.split_at(D);
    for (k, hv) in h.iter_mut().enumerate() {
        let g = |s: &[f32]| s.get(k).copied().unwrap_or(0.0);
        let r = sigmoid(g(gi_r) + g(gh_r));
        let z = sigmoid(g(gi_z) + g(gh_z));
        let n = libm::tanhf(g(gi_n) + r * g(gh_n));
        *hv = (1.0 - z) * n + z * *hv;
    }
}

/// Multi-head attention of one query over `n` key/value rows (already projected).
/// Writes the concatenated head outputs (before `wo`) to `out`.
pub fn attend_f32(q: &[f32; D], keys: &[[f32; D]], values: &[[f32; D]], out: &mut [f32; D]) {
    let scale = 1.0 / libm::sqrtf(HEAD_DIM as f32);
    for h in 0..HEADS {
        let lo = h * HEAD_DIM;
        let hi = lo + HEAD_DIM;
        let (Some(qh), Some(oh)) = (q.get(lo..hi), out.get_mut(lo..hi)) else {
            continue;
        };
        let mut scores = [0.0f32; MAX_HUMANS + MAX_ROBOTS + 1];
        let mut max = f32::NEG_INFINITY;
        for (s, k) in scores.iter_mut().zip(keys) {
            let kh = k.get(lo..hi).unwrap_or(&[]);
            *s = dot_f32(qh, kh) * scale;
            max = max.max(*s);
        }
        let n = keys.len().min(scores.len());
        let mut sum = 0.0f32;
        for s in scores.iter_mut().take(n) {
            *s = libm::expf(*s - max);
            sum += *s;
        }
        for o in oh.iter_mut() {
            *o = 0.0;
        }
        for (s, v) in scores.iter().take(n).zip(values) {
            let p = s / sum;
            for (o, vv) in oh.iter_mut().zip(v.get(lo..hi).unwrap_or(&[])) {
                *o += p * vv;
            }
        }
    }
}

/// A float robot's broadcast: `h_ego` in f32.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatMessage {
    /// Sender's index.
    pub robot: u8,
    /// Ego GRU state.
    pub h_ego: [f32; D],
}

/// Float logits of one step.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FloatLogits {
    /// Speed head.
    pub speed: [f32; N_SPEEDS],
    /// Turn head.
    pub turn: [f32; N_TURNS],
}

/// The float reference policy: the same two-phase contract as [`super::Policy`].
#[derive(Clone, Debug)]
pub struct FloatPolicy<'w, T> {
    w: &'w FloatWeights<T>,
    robot: u8,
    h_ego: [f32; D],
    h_int: [f32; D],
}

impl<'w, T: Store> FloatPolicy<'w, T> {
    /// A fresh policy (zero recurrent state). Call [`FloatWeights::check`] first; wrong shapes
    /// give wrong numbers, never a panic.
    pub fn new(w: &'w FloatWeights<T>) -> Self {
        FloatPolicy {
            w,
            robot: 0,
            h_ego: [0.0; D],
            h_int: [0.0; D],
        }
    }

    /// Zeroes the recurrent state for a new episode.
    pub fn reset(&mut self) {
        self.h_ego = [0.0; D];
        self.h_int = [0.0; D];
    }

    /// Phase 1: encode the frame and the team belief b(t−1) (read in [`Obs::Belief`] mode
    /// only), update `h_ego`, return the broadcast.
    pub fn observe<const H: usize, const Z: usize>(
        &mut self,
        f: &Frame<H>,
        belief: &TeamBelief<H, Z>,
    ) -> FloatMessage {
        self.observe_probed(f, belief, &mut NoProbe)
    }

    /// [`Self::observe`], reporting every activation to `p`.
    pub fn observe_probed<const H: usize, const Z: usize>(
        &mut self,
        f: &Frame<H>,
        belief: &TeamBelief<H, Z>,
        p: &mut impl Probe,
    ) -> FloatMessage {
        let w = self.w;
        self.robot = f.robot;
        let xe = dequantised(&ego_features(f, &w.norm));
        p.record(Tensor::EgoIn, &xe);
        let mut e1 = [0.0f32; D];
        p.input(LayerInput::EgoIn, &xe);
        linear_f32(&w.ego_mlp[0], &xe, &mut e1, true);
        p.record(Tensor::Ego1, &e1);
        let mut h_rob = [0.0f32; D];
        p.input(LayerInput::Ego1, &e1);
        linear_f32(&w.ego_mlp[1], &e1, &mut h_rob, true);
        p.record(Tensor::HRob, &h_rob);

        let mut keys = [[0.0f32; D]; MAX_HUMANS + 1];
        let mut values = [[0.0f32; D]; MAX_HUMANS + 1];
        let mut n = 0usize;
        human_tokens(f, belief, w.obs, &w.norm, |x| {
            let (Some(k), Some(v)) = (keys.get_mut(n), values.get_mut(n)) else {
                return;
            };
            if n >= MAX_HUMANS {
                return;
            }
            let xh = dequantised(&x);
            p.record(Tensor::HumIn, &xh);
            let mut t1 = [0.0f32; D];
            p.input(LayerInput::HumIn, &xh);
            linear_f32(&w.human_mlp[0], &xh, &mut t1, true);
            p.record(Tensor::Hum1, &t1);
            let mut tok = [0.0f32; D];
            p.input(LayerInput::Hum1, &t1);
            linear_f32(&w.human_mlp[1], &t1, &mut tok, true);
            p.record(Tensor::Token, &tok);
            p.input(LayerInput::CrossKv, &tok);
            linear_f32(&w.cross_attn.wk, &tok, k, false);
            linear_f32(&w.cross_attn.wv, &tok, v, false);
            p.record(Tensor::CrossK, k);
            p.record(Tensor::CrossV, v);
            n += 1;
        });
        let mut dummy = [0.0f32; D];
        for (o, v) in dummy.iter_mut().zip(w.dummy_token.as_ref()) {
            *o = *v;
        }
        p.record(Tensor::Token, &dummy);
        if let (Some(k), Some(v)) = (keys.get_mut(n), values.get_mut(n)) {
            p.input(LayerInput::CrossKv, &dummy);
            linear_f32(&w.cross_attn.wk, &dummy, k, false);
            linear_f32(&w.cross_attn.wv, &dummy, v, false);
            p.record(Tensor::CrossK, k);
            p.record(Tensor::CrossV, v);
        }
        let live = n + 1;
        let mut q = [0.0f32; D];
        p.input(LayerInput::CrossQ, &h_rob);
        linear_f32(&w.cross_attn.wq, &h_rob, &mut q, false);
        p.record(Tensor::CrossQ, &q);
        let mut a = [0.0f32; D];
        attend_f32(
            &q,
            keys.get(..live).unwrap_or(&[]),
            values.get(..live).unwrap_or(&[]),
            &mut a,
        );
        let mut c_hum = [0.0f32; D];
        p.input(LayerInput::CrossO, &a);
        linear_f32(&w.cross_attn.wo, &a, &mut c_hum, false);
        p.record(Tensor::CHum, &c_hum);

        let mut x = [0.0f32; GRU_IN];
        let (x0, x1) = x.split_at_mut(D);
        x0.copy_from_slice(&h_rob);
        x1.copy_from_slice(&c_hum);
        p.input(LayerInput::GruEgoX, &x);
        p.input(LayerInput::GruEgoH, &self.h_ego);
        gru_f32(&w.gru_ego, &x, &mut self.h_ego);
        p.record(Tensor::HEgo, &self.h_ego);
        FloatMessage {
            robot: f.robot,
            h_ego: self.h_ego,
        }
    }

    /// Phase 2: attend over the team's messages (own included or not; the first message per
    /// teammate counts), update `h_int`, return the logits. `None` if more than `MAX_ROBOTS − 1`
    /// distinct teammates are given.
    pub fn act(&mut self, msgs: &[FloatMessage]) -> Option<FloatLogits> {
        self.act_probed(msgs, &mut NoProbe)
    }

    /// [`Self::act`], reporting every activation to `p`.
    pub fn act_probed(&mut self, msgs: &[FloatMessage], p: &mut impl Probe) -> Option<FloatLogits> {
        let w = self.w;
        let mut keys = [[0.0f32; D]; MAX_ROBOTS];
        let mut values = [[0.0f32; D]; MAX_ROBOTS];
        let mut ids = [0u8; MAX_ROBOTS];
        let mut n = 0usize;
        let own = FloatMessage {
            robot: self.robot,
            h_ego: self.h_ego,
        };
        for m in core::iter::once(&own).chain(msgs) {
            if ids.iter().take(n).any(|r| *r == m.robot) {
                continue;
            }
            let (Some(id), Some(k), Some(v)) = (ids.get_mut(n), keys.get_mut(n), values.get_mut(n))
            else {
                return None;
            };
            *id = m.robot;
            p.input(LayerInput::TeamKv, &m.h_ego);
            linear_f32(&w.team_attn.wk, &m.h_ego, k, false);
            linear_f32(&w.team_attn.wv, &m.h_ego, v, false);
            p.record(Tensor::TeamK, k);
            p.record(Tensor::TeamV, v);
            n += 1;
        }
        let mut q = [0.0f32; D];
        p.input(LayerInput::TeamQ, &self.h_ego);
        linear_f32(&w.team_attn.wq, &self.h_ego, &mut q, false);
        p.record(Tensor::TeamQ, &q);
        let mut a = [0.0f32; D];
        attend_f32(
            &q,
            keys.get(..n).unwrap_or(&[]),
            values.get(..n).unwrap_or(&[]),
            &mut a,
        );
        let mut c_ego = [0.0f32; D];
        p.input(LayerInput::TeamO, &a);
        linear_f32(&w.team_attn.wo, &a, &mut c_ego, false);
        p.record(Tensor::CEgo, &c_ego);
        let mut x = [0.0f32; GRU_IN];
        let (x0, x1) = x.split_at_mut(D);
        x0.copy_from_slice(&self.h_ego);
        x1.copy_from_slice(&c_ego);
        p.input(LayerInput::GruIntX, &x);
        p.input(LayerInput::GruIntH, &self.h_int);
        gru_f32(&w.gru_int, &x, &mut self.h_int);
        p.record(Tensor::HInt, &self.h_int);
        let mut out = FloatLogits::default();
        p.input(LayerInput::Heads, &self.h_int);
        linear_f32(&w.head_speed, &self.h_int, &mut out.speed, false);
        linear_f32(&w.head_turn, &self.h_int, &mut out.turn, false);
        p.record(Tensor::SpeedLogits, &out.speed);
        p.record(Tensor::TurnLogits, &out.turn);
        Some(out)
    }

    /// The ego GRU state.
    pub fn h_ego(&self) -> &[f32; D] {
        &self.h_ego
    }

    /// The interaction GRU state (a trainer stores it at recurrent-chunk starts).
    pub fn h_int(&self) -> &[f32; D] {
        &self.h_int
    }

    /// Sets both recurrent states (a trainer carries them across weight updates).
    pub fn set_state(&mut self, h_ego: [f32; D], h_int: [f32; D]) {
        self.h_ego = h_ego;
        self.h_int = h_int;
    }
}

/// Index of the largest value, first on ties (the greedy action of a head).
pub fn argmax_f32(v: &[f32]) -> u8 {
    let mut best = 0usize;
    for (i, x) in v.iter().enumerate() {
        if v.get(best).is_some_and(|b| *x > *b) {
            best = i;
        }
    }
    best as u8
}

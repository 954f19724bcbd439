//! The integer policy: what a robot runs.
use super::arch::{Tensor, D, EGO_IN, GATES, GRU_IN, HUM_IN, N_SPEEDS, N_TURNS};
use super::blob::Weights;
use super::features::{ego_features, human_tokens, quantise_features};
use super::kernels::{
    attention, gru_cell, linear, linear_tokens, relu_i16, sat_i16, sat_i32, sat_qk, softmax_q15, Kv,
};
use crate::action::Action;
use crate::belief::TeamBelief;
use crate::config::{MAX_HUMANS, MAX_ROBOTS};
use crate::frame::Frame;
use crate::message::Message;
use crate::q::{bits, bits_mut, Q15};
use core::fmt;
use rand_core::RngCore;

/// Why `act` refused its messages (the policy's state is unchanged).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyError {
    /// More distinct robots (own included) than the team capacity `R`.
    TooManyRobots {
        /// The capacity.
        capacity: usize,
    },
}

impl fmt::Display for PolicyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooManyRobots { capacity } => {
                write!(
                    f,
                    "more than {capacity} distinct robots in the team's messages"
                )
            }
        }
    }
}

/// Integer logits, Q.12 (value = raw / 4096).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct QLogits {
    /// Speed head.
    pub speed: [i32; N_SPEEDS],
    /// Turn head.
    pub turn: [i32; N_TURNS],
}

fn argmax(v: &[i32]) -> u8 {
    let mut best = 0usize;
    for (i, x) in v.iter().enumerate() {
        if v.get(best).is_some_and(|b| *x > *b) {
            best = i;
        }
    }
    best as u8
}

fn sample(v: &[i32], exp: &super::kernels::Table<'_>, rng: &mut impl RngCore) -> u8 {
    let mut e = [0i32; 4];
    let n = v.len().min(e.len());
    for (d, s) in e.iter_mut().zip(v) {
        *d = *s;
    }
    let sm = softmax_q15(e.get_mut(..n).unwrap_or(&mut []), exp);
    // Uniform integer in [0, sum) by multiply-shift: exact, no float, no modulo bias worth
    // naming (sum < 2^17).
    let target = ((u64::from(rng.next_u32()) * sm.sum.max(1) as u64) >> 32) as i32;
    let mut cum = 0i32;
    for (i, w) in e.iter().take(n).enumerate() {
        cum += *w;
        if target < cum {
            return i as u8;
        }
    }
    argmax(v)
}

impl QLogits {
    /// The greedy action (first maximum on ties, in index order).
    pub fn greedy(&self) -> Action {
        Action::new(argmax(&self.speed), argmax(&self.turn)).unwrap_or(Action::STILL)
    }

    /// An action sampled from the two categorical heads with the blob's exp table.
    pub fn sample(&self, w: &Weights<'_>, rng: &mut impl RngCore) -> Action {
        let s = sample(&self.speed, &w.exp, rng);
        let t = sample(&self.turn, &w.exp, rng);
        Action::new(s, t).unwrap_or(Action::STILL)
    }

    /// Dequantised logits (tests, diagnostics).
    pub fn to_f32(&self) -> ([f32; N_SPEEDS], [f32; N_TURNS]) {
        (
            self.speed.map(|v| v as f32 / 4096.0),
            self.turn.map(|v| v as f32 / 4096.0),
        )
    }
}

/// Integer values of one named activation, as the integer policy holds them.
#[derive(Clone, Copy, Debug)]
pub enum QVals<'a> {
    /// int8 activations.
    I8(&'a [i8]),
    /// int16 (Q0.15) state.
    I16(&'a [i16]),
    /// int32 (Q.12) logits.
    I32(&'a [i32]),
}

/// Receives the integer activations of a step (per-layer error tests).
pub trait QProbe {
    /// One tensor (token tensors once per token).
    fn record(&mut self, t: Tensor, v: QVals<'_>);
}

/// A probe that ignores everything (compiled away).
pub struct NoQProbe;

impl QProbe for NoQProbe {
    #[inline]
    fn record(&mut self, _: Tensor, _: QVals<'_>) {}
}

/// Runs `group(i, g)` over `0..n` in groups of `g` = 5 (the last of 1 to 4: the most inputs
/// `linear_tokens` shares weight loads between), from `i`; each call returns how many it
/// consumed (a short one is not repeated).
fn in_groups(n: usize, mut group: impl FnMut(usize, usize) -> usize) {
    let mut i = 0;
    while i < n {
        i += group(i, (n - i).min(5)).max(1);
    }
}

/// The first `G` human tokens of `xs` through the token MLP and the cross-attention keys and
/// values into `kvs`, as one group (`linear_tokens`); each token's activations then go to the
/// probe in the per-token order. Returns how many tokens it encoded (`G`, or 0 if either
/// slice is shorter).
fn human_group<const G: usize>(
    w: &Weights<'_>,
    xs: &[[i8; HUM_IN]],
    kvs: &mut [Kv],
    p: &mut impl QProbe,
) -> usize {
    let (Some(xs), Some(kvs)) = (
        xs.get(..G)
            .and_then(|x| <&[[i8; HUM_IN]; G]>::try_from(x).ok()),
        kvs.get_mut(..G)
            .and_then(|k| <&mut [Kv; G]>::try_from(k).ok()),
    ) else {
        return 0;
    };
    let mut t1 = [[0i16; D]; G];
    let xr = xs.each_ref().map(|x| &x[..]);
    linear_tokens(&w.human[0], xr, t1.each_mut().map(|t| &mut t[..]), relu_i16);
    let mut tok = [[0i16; D]; G];
    let t1r = t1.each_ref().map(|t| &t[..]);
    linear_tokens(
        &w.human[1],
        t1r,
        tok.each_mut().map(|t| &mut t[..]),
        relu_i16,
    );
    let tr = tok.each_ref().map(|t| &t[..]);
    linear_tokens(
        &w.cross.k,
        tr,
        kvs.each_mut().map(|kv| &mut kv.k[..]),
        sat_qk,
    );
    linear_tokens(
        &w.cross.v,
        tr,
        kvs.each_mut().map(|kv| &mut kv.v[..]),
        sat_i16,
    );
    for (((x, t1), tok), kv) in xs.iter().zip(&t1).zip(&tok).zip(kvs.iter()) {
        p.record(Tensor::HumIn, QVals::I8(x));
        p.record(Tensor::Hum1, QVals::I16(t1));
        p.record(Tensor::Token, QVals::I16(tok));
        p.record(Tensor::CrossK, QVals::I16(&kv.k));
        p.record(Tensor::CrossV, QVals::I16(&kv.v));
    }
    G
}

/// The first `G` team states through the team-attention keys and values into `kvs`, as one
/// group; returns `G` (0 if either slice is shorter).
fn team_group<const G: usize>(
    w: &Weights<'_>,
    hs: &[&[i16; D]],
    kvs: &mut [Kv],
    p: &mut impl QProbe,
) -> usize {
    let (Some(hs), Some(kvs)) = (
        hs.get(..G)
            .and_then(|h| <&[&[i16; D]; G]>::try_from(h).ok()),
        kvs.get_mut(..G)
            .and_then(|k| <&mut [Kv; G]>::try_from(k).ok()),
    ) else {
        return 0;
    };
    let hr = hs.map(|h| &h[..]);
    linear_tokens(
        &w.team.k,
        hr,
        kvs.each_mut().map(|kv| &mut kv.k[..]),
        sat_qk,
    );
    linear_tokens(
        &w.team.v,
        hr,
        kvs.each_mut().map(|kv| &mut kv.v[..]),
        sat_i16,
    );
    for kv in kvs.iter() {
        p.record(Tensor::TeamK, QVals::I16(&kv.k));
        p.record(Tensor::TeamV, QVals::I16(&kv.v));
    }
    G
}

/// The blob's dummy token and its cross-attention key and value (what every `observe` attends
/// to beside the humans).
fn dummy_kv(w: &Weights<'_>) -> ([i16; D], Kv) {
    let mut dummy = [0i16; D];
    for (o, b) in dummy.iter_mut().zip(w.dummy.chunks_exact(2)) {
        *o = match b {
            [lo, hi] => i16::from_le_bytes([*lo, *hi]),
            _ => 0,
        };
    }
    let mut kv = Kv::default();
    linear(&w.cross.k, &dummy, &mut kv.k, sat_qk);
    linear(&w.cross.v, &dummy, &mut kv.v, sat_i16);
    (dummy, kv)
}

/// A team's attention keys and values, one row per robot id ([`Policy::team_kv`]).
#[derive(Clone, Debug)]
pub struct TeamKv<const R: usize> {
    n: usize,
    ids: [u8; R],
    /// Each row's `h_ego` bits (to recognise a robot's own row).
    h: [[i16; D]; R],
    kv: [Kv; R],
}

/// The first message of each robot id in `msgs` into `ids` / `h` (its state, in order); the
/// row count. Counts first, so on error (more than `R` ids) no row is written.
fn team_rows<'m, const R: usize>(
    msgs: impl Iterator<Item = &'m Message> + Clone,
    ids: &mut [u8; R],
    h: &mut [&'m [i16; D]; R],
) -> Result<usize, PolicyError> {
    let mut n = 0usize;
    for m in msgs.clone() {
        if ids.iter().take(n).any(|r| *r == m.robot) {
            continue;
        }
        let Some(id) = ids.get_mut(n) else {
            return Err(PolicyError::TooManyRobots { capacity: R });
        };
        *id = m.robot;
        n += 1;
    }
    let mut seen = 0usize;
    for m in msgs {
        let first = ids.iter().take(n).position(|r| *r == m.robot);
        if first != Some(seen) {
            continue;
        }
        if let Some(row) = h.get_mut(seen) {
            *row = bits(&m.h_ego);
        }
        seen += 1;
    }
    Ok(n)
}

/// The team attention's keys and values of the states `hs` into `kvs`, in groups of up to five
/// rows (`linear_tokens`).
fn team_kv_rows(w: &Weights<'_>, hs: &[&[i16; D]], kvs: &mut [Kv], p: &mut impl QProbe) {
    let n = hs.len().min(kvs.len());
    in_groups(n, |i, g| {
        let (xs, kvs) = (
            hs.get(i..n).unwrap_or(&[]),
            kvs.get_mut(i..).unwrap_or(&mut []),
        );
        match g {
            1 => team_group::<1>(w, xs, kvs, p),
            2 => team_group::<2>(w, xs, kvs, p),
            3 => team_group::<3>(w, xs, kvs, p),
            4 => team_group::<4>(w, xs, kvs, p),
            _ => team_group::<5>(w, xs, kvs, p),
        }
    });
}

/// The recurrent state that persists between steps (what `reset` clears).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecurrentState {
    /// Robot index of the last observed frame.
    pub robot: u8,
    /// Step of the last observed frame.
    pub step: u32,
    /// Ego GRU state, Q0.15.
    pub h_ego: [Q15; D],
    /// Interaction GRU state, Q0.15.
    pub h_int: [Q15; D],
}

impl Default for RecurrentState {
    fn default() -> Self {
        RecurrentState {
            robot: 0,
            step: 0,
            h_ego: [Q15::ZERO; D],
            h_int: [Q15::ZERO; D],
        }
    }
}

/// Working memory of one step, kept in the policy so the stack stays small and the total is a
/// `size_of` (no hidden per-call arrays beyond a few hundred bytes of locals).
#[derive(Clone, Debug)]
struct Scratch<const H: usize, const R: usize> {
    humans: [Kv; H],
    team: [Kv; R],
    team_ids: [u8; R],
    gates: [[i16; GATES]; 2],
}

/// The quantised policy of one robot, over validated [`Weights`].
///
/// `H` is the frame's detection capacity, `R` the team capacity (own robot included).
#[derive(Clone, Debug)]
pub struct Policy<'w, const H: usize = MAX_HUMANS, const R: usize = MAX_ROBOTS> {
    w: &'w Weights<'w>,
    /// The dummy token (int16, from the blob) and its cross-attention key and value: constants
    /// of the weights, so computed once here instead of in every `observe` (8 192 MACs).
    dummy: ([i16; D], Kv),
    state: RecurrentState,
    scratch: Scratch<H, R>,
}

impl<'w, const H: usize, const R: usize> Policy<'w, H, R> {
    /// A fresh policy (zero recurrent state).
    pub fn new(w: &'w Weights<'w>) -> Self {
        Policy {
            w,
            dummy: dummy_kv(w),
            state: RecurrentState::default(),
            scratch: Scratch {
                humans: [Kv::default(); H],
                team: [Kv::default(); R],
                team_ids: [0; R],
                gates: [[0; GATES]; 2],
            },
        }
    }

    /// Zeroes the recurrent state for a new episode.
    pub fn reset(&mut self) {
        self.state = RecurrentState::default();
    }

    /// The recurrent state.
    pub fn state(&self) -> &RecurrentState {
        &self.state
    }

    /// Replaces the recurrent state. The scratch is per-call working memory (every byte a call
    /// reads it wrote first), so one `Policy` serving several robots in turn — each robot's
    /// [`RecurrentState`] kept by the caller and set before its call — gives the same bits as one
    /// `Policy` per robot, in one scratch instead of N (`wire::node::Team`).
    pub fn set_state(&mut self, state: RecurrentState) {
        self.state = state;
    }

    /// The weights.
    pub fn weights(&self) -> &'w Weights<'w> {
        self.w
    }

    /// Phase 1: encode the frame and the team belief b(t−1) (every team detection fused
    /// through step t−1; read in [`super::arch::Obs::Belief`] mode only), update `h_ego`,
    /// return the message to broadcast. Infallible: any frame and belief (validated or not;
    /// NaN reads as 0) give a message.
    pub fn observe<const Z: usize>(&mut self, f: &Frame<H>, belief: &TeamBelief<H, Z>) -> Message {
        self.observe_probed(f, belief, &mut NoQProbe)
    }

    /// Phase 1 behind the checked door: the frame is validated against `limits` first
    /// ([`Frame::validate`]); a rejected frame returns its typed error and leaves the policy's
    /// state unchanged. This is what a robot fed by an untrusted perception stack should call.
    pub fn observe_checked<const Z: usize>(
        &mut self,
        f: &Frame<H>,
        belief: &TeamBelief<H, Z>,
        limits: &crate::frame::FrameLimits,
    ) -> Result<Message, crate::frame::FrameError> {
        f.validate(limits)?;
        Ok(self.observe(f, belief))
    }

    /// [`Self::observe`], reporting every integer activation to `p`.
    pub fn observe_probed<const Z: usize>(
        &mut self,
        f: &Frame<H>,
        belief: &TeamBelief<H, Z>,
        p: &mut impl QProbe,
    ) -> Message {
        let w = self.w;
        let s = &mut self.scratch;
        let xe: [i8; EGO_IN] = quantise_features(&ego_features(f, &w.norm));
        p.record(Tensor::EgoIn, QVals::I8(&xe));
        let mut e1 = [0i16; D];
        linear(&w.ego[0], &xe, &mut e1, relu_i16);
        p.record(Tensor::Ego1, QVals::I16(&e1));
        let mut h_rob = [0i16; D];
        linear(&w.ego[1], &e1, &mut h_rob, relu_i16);
        p.record(Tensor::HRob, QVals::I16(&h_rob));

        // The tokens' features first, then the token MLP and the keys/values in groups of up to
        // five tokens (`linear_tokens`: one weight load for the group on DSP cores).
        let mut xs = [[0i8; HUM_IN]; H];
        let mut n = 0usize;
        human_tokens(f, belief, w.obs, &w.norm, |x| {
            if let Some(slot) = xs.get_mut(n) {
                *slot = quantise_features(&x);
                n += 1;
            }
        });
        in_groups(n, |i, g| {
            let (xs, kvs) = (
                xs.get(i..n).unwrap_or(&[]),
                s.humans.get_mut(i..).unwrap_or(&mut []),
            );
            match g {
                1 => human_group::<1>(w, xs, kvs, p),
                2 => human_group::<2>(w, xs, kvs, p),
                3 => human_group::<3>(w, xs, kvs, p),
                4 => human_group::<4>(w, xs, kvs, p),
                _ => human_group::<5>(w, xs, kvs, p),
            }
        });
        let (dummy, dummy_kv) = &self.dummy;
        p.record(Tensor::Token, QVals::I16(dummy));
        p.record(Tensor::CrossK, QVals::I16(&dummy_kv.k));
        p.record(Tensor::CrossV, QVals::I16(&dummy_kv.v));

        let mut q = [0i16; D];
        linear(&w.cross.q, &h_rob, &mut q, sat_qk);
        p.record(Tensor::CrossQ, QVals::I16(&q));
        let tokens = s.humans.iter().take(n).chain(core::iter::once(dummy_kv));
        let mut a = [0i16; D];
        attention(&q, tokens, w.cross.score, &w.exp, &mut a);
        let mut x = [0i16; GRU_IN];
        let (x0, x1) = x.split_at_mut(D);
        x0.copy_from_slice(&h_rob);
        linear(&w.cross.o, &a, x1, sat_i16);
        p.record(Tensor::CHum, QVals::I16(x1));

        let h = bits_mut(&mut self.state.h_ego);
        gru_cell(
            &w.gru_ego.ih,
            &w.gru_ego.hh,
            &x,
            h,
            &w.sigmoid,
            &w.tanh,
            &mut s.gates,
        );
        p.record(Tensor::HEgo, QVals::I16(h));
        self.state.robot = f.robot;
        self.state.step = f.step;
        Message {
            robot: f.robot,
            step: f.step,
            h_ego: self.state.h_ego,
            detections: crate::message::wire_detections(&f.detections),
        }
    }

    /// Phase 2 (greedy): attend over the team's messages, update `h_int`, pick the argmax of
    /// each head. See [`Self::act_logits`] for the message rules.
    pub fn act(&mut self, msgs: &[Message]) -> Result<Action, PolicyError> {
        Ok(self.act_logits(msgs)?.greedy())
    }

    /// Phase 2 (sampled from the heads' categorical distributions with `rng`).
    pub fn act_sampled(
        &mut self,
        msgs: &[Message],
        rng: &mut impl RngCore,
    ) -> Result<Action, PolicyError> {
        let w = self.w;
        Ok(self.act_logits(msgs)?.sample(w, rng))
    }

    /// Phase 2, returning the logits. The team is this robot's own state plus the first
    /// message of every other robot id in `msgs` (own message included or not, any order: the
    /// result is the same bits). More than `R` distinct robots → error, state unchanged.
    pub fn act_logits(&mut self, msgs: &[Message]) -> Result<QLogits, PolicyError> {
        self.act_probed(msgs, &mut NoQProbe)
    }

    /// [`Self::act_logits`], reporting every integer activation to `p`.
    pub fn act_probed(
        &mut self,
        msgs: &[Message],
        p: &mut impl QProbe,
    ) -> Result<QLogits, PolicyError> {
        let own = self.own_message();
        let s = &mut self.scratch;
        let mut states: [&[i16; D]; R] = [bits(&own.h_ego); R];
        let n = team_rows(
            core::iter::once(&own).chain(msgs),
            &mut s.team_ids,
            &mut states,
        )?;
        team_kv_rows(self.w, &states[..n], &mut s.team, p);
        Ok(self.attend_team(n, p))
    }

    /// The team's keys and values for `msgs` (the first message of each robot id, in order),
    /// as every robot's `act` computes them: a host that runs the whole team computes them once
    /// per step and gives them to each robot's [`Self::act_logits_shared`]. More than `R`
    /// distinct robots → error.
    pub fn team_kv(&self, msgs: &[Message]) -> Result<TeamKv<R>, PolicyError> {
        let mut t = TeamKv {
            n: 0,
            ids: [0; R],
            h: [[0; D]; R],
            kv: [Kv::default(); R],
        };
        let zero = [0i16; D];
        let mut states: [&[i16; D]; R] = [&zero; R];
        t.n = team_rows(msgs.iter(), &mut t.ids, &mut states)?;
        let states = states.get(..t.n).unwrap_or(&[]);
        for (h, st) in t.h.iter_mut().zip(states) {
            *h = **st;
        }
        team_kv_rows(self.w, states, &mut t.kv, &mut NoQProbe);
        Ok(t)
    }

    /// [`Self::act_logits`] from the team's keys and values computed once ([`Self::team_kv`]
    /// of the same messages): the same logits bit for bit. The team attention's result does not
    /// depend on the rows' order, and this robot's own row is its state, as in `act`: a row of
    /// its id that holds another state (a stale message) is recomputed from the state, a
    /// missing one appended (more than `R` robots → error, state unchanged).
    pub fn act_logits_shared(&mut self, team: &TeamKv<R>) -> Result<QLogits, PolicyError> {
        let own = self.own_message();
        let s = &mut self.scratch;
        let n = team.n.min(R);
        for (d, k) in s.team.iter_mut().zip(&team.kv).take(n) {
            *d = *k;
        }
        let h = bits(&own.h_ego);
        let own_row = team.ids.iter().take(n).position(|r| *r == own.robot);
        let (row, rows) = match own_row {
            Some(i) if team.h.get(i) == Some(h) => (None, n),
            Some(i) => (Some(i), n),
            None if n < R => (Some(n), n + 1),
            None => return Err(PolicyError::TooManyRobots { capacity: R }),
        };
        if let Some(kv) = row.and_then(|i| s.team.get_mut(i..=i)) {
            team_kv_rows(self.w, &[h], kv, &mut NoQProbe);
        }
        Ok(self.attend_team(rows, &mut NoQProbe))
    }

    /// This robot's message as the team attention reads it (the state; no detections).
    fn own_message(&self) -> Message {
        Message {
            robot: self.state.robot,
            step: self.state.step,
            h_ego: self.state.h_ego,
            // Attention reads only the state; the own detections are not needed here.
            detections: heapless::Vec::new(),
        }
    }

    /// The rest of phase 2 over the first `n` rows of the scratch's team keys and values:
    /// the query from `h_ego`, team attention, `GRU_int`, the two heads.
    fn attend_team(&mut self, n: usize, p: &mut impl QProbe) -> QLogits {
        let w = self.w;
        let s = &mut self.scratch;
        let h_ego = bits(&self.state.h_ego);
        let mut q = [0i16; D];
        linear(&w.team.q, h_ego, &mut q, sat_qk);
        p.record(Tensor::TeamQ, QVals::I16(&q));
        let mut a = [0i16; D];
        attention(&q, s.team.iter().take(n), w.team.score, &w.exp, &mut a);
        let mut x = [0i16; GRU_IN];
        let (x0, x1) = x.split_at_mut(D);
        for (o, h) in x0.iter_mut().zip(h_ego) {
            *o = sat_i16(w.h_to_x2.apply(i32::from(*h)));
        }
        linear(&w.team.o, &a, x1, sat_i16);
        p.record(Tensor::CEgo, QVals::I16(x1));
        let h = bits_mut(&mut self.state.h_int);
        gru_cell(
            &w.gru_int.ih,
            &w.gru_int.hh,
            &x,
            h,
            &w.sigmoid,
            &w.tanh,
            &mut s.gates,
        );
        p.record(Tensor::HInt, QVals::I16(h));
        let mut out = QLogits::default();
        linear(&w.head_speed, &h[..], &mut out.speed, sat_i32);
        linear(&w.head_turn, &h[..], &mut out.turn, sat_i32);
        p.record(Tensor::SpeedLogits, QVals::I32(&out.speed));
        p.record(Tensor::TurnLogits, QVals::I32(&out.turn));
        out
    }
}

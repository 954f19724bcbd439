//! Float ≡ integer agreement (feature `std`): runs the f32 reference and the integer policy
//! side by side — each with its own recurrent state, robots exchanging their own messages, as
//! two separate deployments would — over any sequence of team steps, and measures how often
//! the greedy actions agree and how far the logits are apart.
//!
//! Feed it [`super::synth`] episodes today and simulator recordings tomorrow: anything that
//! yields [`TeamStep`]s.
use super::arch::Tensor;
use super::float::{argmax_f32, FloatMessage, FloatPolicy, FloatWeights, Probe, Store};
use super::qpolicy::{Policy, QProbe, QVals};
use super::Weights;
use crate::action::Action;
use crate::belief::TeamBelief;
use crate::frame::Frame;
use crate::message::Message;
use std::vec::Vec;

/// Every tensor the f32 reference computes in a step, in order (a [`Probe`]): with
/// [`QuantTrace`] over the same frames, a per-layer comparison of the two paths.
#[derive(Clone, Debug, Default)]
pub struct FloatTrace(pub Vec<(Tensor, Vec<f32>)>);

impl Probe for FloatTrace {
    fn record(&mut self, t: Tensor, v: &[f32]) {
        self.0.push((t, v.to_vec()));
    }
}

/// Every tensor the integer policy computes in a step, dequantised with the blob's scales, in
/// the same order as [`FloatTrace`] (a [`QProbe`]).
pub struct QuantTrace<'a>(pub Vec<(Tensor, Vec<f32>)>, pub &'a Weights<'a>);

impl<'a> QuantTrace<'a> {
    /// An empty trace dequantising with `w`'s scales.
    pub fn new(w: &'a Weights<'a>) -> Self {
        QuantTrace(Vec::new(), w)
    }
}

impl QProbe for QuantTrace<'_> {
    fn record(&mut self, t: Tensor, v: QVals<'_>) {
        let s = self.1.scale(t);
        let v: Vec<f32> = match v {
            QVals::I8(x) => x.iter().map(|a| f32::from(*a) * s).collect(),
            QVals::I16(x) => x.iter().map(|a| f32::from(*a) * s).collect(),
            QVals::I32(x) => x.iter().map(|a| *a as f32 * s).collect(),
        };
        self.0.push((t, v));
    }
}

/// One step of a team: every robot's frame (robot index in `Frame::robot`).
#[derive(Clone, Copy, Debug)]
pub struct TeamStep<'a> {
    /// True at an episode's first step: both policies reset.
    pub new_episode: bool,
    /// The team's frames this step.
    pub frames: &'a [Frame],
    /// The team belief b(t−1) every robot observes with.
    pub prior: &'a TeamBelief,
}

/// The measurement.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Agreement {
    /// Robot-steps compared.
    pub frames: usize,
    /// Both heads' greedy choices equal.
    pub agree: usize,
    /// Speed heads equal.
    pub speed_agree: usize,
    /// Turn heads equal.
    pub turn_agree: usize,
    /// Largest |integer logit − float logit| over all logits.
    pub max_logit_err: f32,
    /// Mean |integer logit − float logit|.
    pub mean_logit_err: f32,
    /// Largest |float logit| (for scale).
    pub max_abs_logit: f32,
    /// Robot-steps where the float policy's top two logits of some head were within the
    /// largest logit error of each other (where disagreement is expected).
    pub near_ties: usize,
}

impl Agreement {
    /// Fraction of robot-steps with identical greedy joint actions.
    pub fn rate(&self) -> f64 {
        if self.frames == 0 {
            1.0
        } else {
            self.agree as f64 / self.frames as f64
        }
    }
}

fn margin(v: &[f32]) -> f32 {
    let mut s: Vec<f32> = v.to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    match (s.first(), s.get(1)) {
        (Some(a), Some(b)) => a - b,
        _ => f32::INFINITY,
    }
}

/// Runs both policies over `steps` and compares greedy actions and logits.
pub fn agreement<'a, T: Store>(
    fw: &FloatWeights<T>,
    qw: &Weights<'_>,
    steps: impl IntoIterator<Item = TeamStep<'a>>,
) -> Agreement {
    let mut fp: Vec<FloatPolicy<'_, T>> = Vec::new();
    let mut qp: Vec<Policy<'_>> = Vec::new();
    let mut a = Agreement::default();
    let mut err_sum = 0.0f64;
    let mut n_logits = 0usize;
    for st in steps {
        let need = st
            .frames
            .iter()
            .map(|f| usize::from(f.robot) + 1)
            .max()
            .unwrap_or(0);
        while fp.len() < need {
            fp.push(FloatPolicy::new(fw));
            qp.push(Policy::new(qw));
        }
        if st.new_episode {
            fp.iter_mut().for_each(|p| p.reset());
            qp.iter_mut().for_each(|p| p.reset());
        }
        let mut fm: Vec<FloatMessage> = Vec::new();
        let mut qm: Vec<Message> = Vec::new();
        for f in st.frames {
            let i = usize::from(f.robot);
            if let (Some(p), Some(q)) = (fp.get_mut(i), qp.get_mut(i)) {
                fm.push(p.observe(f, st.prior));
                qm.push(q.observe(f, st.prior));
            }
        }
        for f in st.frames {
            let i = usize::from(f.robot);
            let (Some(p), Some(q)) = (fp.get_mut(i), qp.get_mut(i)) else {
                continue;
            };
            let (Some(fl), Ok(ql)) = (p.act(&fm), q.act_logits(&qm)) else {
                continue;
            };
            let (qs, qt) = ql.to_f32();
            let fa =
                Action::new(argmax_f32(&fl.speed), argmax_f32(&fl.turn)).unwrap_or(Action::STILL);
            let qa = ql.greedy();
            a.frames += 1;
            a.agree += usize::from(fa == qa);
            a.speed_agree += usize::from(fa.speed_index() == qa.speed_index());
            a.turn_agree += usize::from(fa.turn_index() == qa.turn_index());
            let mut step_err = 0.0f32;
            for (x, y) in fl.speed.iter().chain(&fl.turn).zip(qs.iter().chain(&qt)) {
                let e = (x - y).abs();
                step_err = step_err.max(e);
                a.max_abs_logit = a.max_abs_logit.max(x.abs());
                err_sum += f64::from(e);
                n_logits += 1;
            }
            a.max_logit_err = a.max_logit_err.max(step_err);
            if margin(&fl.speed).min(margin(&fl.turn)) <= 2.0 * step_err {
                a.near_ties += 1;
            }
        }
    }
    a.mean_logit_err = if n_logits == 0 {
        0.0
    } else {
        (err_sum / n_logits as f64) as f32
    };
    a
}

/// Team steps of recorded episodes, resetting at each episode's start.
pub fn team_steps(
    episodes: &[super::export::RecordedFrames],
) -> impl Iterator<Item = TeamStep<'_>> {
    episodes.iter().flat_map(|ep| {
        ep.iter().enumerate().map(|(t, s)| TeamStep {
            new_episode: t == 0,
            frames: &s.frames,
            prior: &s.prior,
        })
    })
}

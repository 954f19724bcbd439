//! Host tooling (feature `std`): float weights → calibrated, quantised `.cisw` blob.
//!
//! A trainer hands over a [`FloatWeights`] (named tensors in PyTorch layout, see
//! [`crate::policy::float`]) and a set of recorded frame sequences; [`calibrate`] runs the
//! float reference over them (recurrently, as deployed) and records each named activation's
//! largest magnitude; [`write_blob`] quantises every layer against those ranges and writes the
//! blob. (`super::synth` makes deterministic stand-in weights and frames for tests.)
//!
//! Scales (symmetric, zero-point 0): weights per output row `max|w_row| / 127`, each weight's
//! grid point chosen by error-compensating rounding against its layer's input statistics
//! ([`rounding`], GPTQ) rather than to nearest; activations
//! `max|a| / 32767` (int16) or `/ 2047` (the 12-bit queries and keys) over the calibration set; inputs 1/127; recurrent state 2^-15; gates 2^-12;
//! logits 2^-12. Tensors that are concatenated into one GRU input share one scale (the larger
//! of the two ranges), so their producers requantise straight into it and the GRU sees a
//! single int16 vector.
pub mod rounding;

use super::arch::{LayerInput, Tensor, D, GATES, HEAD_DIM, N_TENSORS};
use super::blob::format::{header, AttnRepr, GruRepr, LinearRepr, PayloadRepr};
use super::float::{FloatMessage, FloatPolicy, FloatWeights, Gru, Linear, Mha, Probe, Store};
use super::kernels::{Requant, TableKind};
use crate::belief::TeamBelief;
use crate::frame::Frame;
use rounding::{round_rows, Moments};
use std::vec;
use std::vec::Vec;

/// Owned float weights, as a trainer would hand them over.
pub type OwnedWeights = FloatWeights<Vec<f32>>;

/// What the calibration set showed: the largest magnitude per [`Tensor`] (the activation
/// scales) and each dense layer's input moments (the weights' rounding).
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// max |a| per tensor, [`Tensor::index`] order.
    pub max_abs: [f32; N_TENSORS],
    /// Input second moments per [`LayerInput`], [`LayerInput::index`] order.
    pub inputs: Vec<Moments>,
    /// Robot-steps seen.
    pub steps: usize,
}

impl Calibration {
    /// Nothing seen yet.
    pub fn empty() -> Self {
        Calibration {
            max_abs: [0.0; N_TENSORS],
            inputs: LayerInput::ALL.iter().map(|l| Moments::new(*l)).collect(),
            steps: 0,
        }
    }

    fn moments(&self, l: LayerInput) -> Moments {
        self.inputs
            .get(l.index())
            .cloned()
            .unwrap_or_else(|| Moments::new(l))
    }
}

impl Probe for Calibration {
    fn record(&mut self, t: Tensor, v: &[f32]) {
        if let Some(m) = self.max_abs.get_mut(t.index()) {
            *m = v.iter().fold(*m, |a, x| a.max(x.abs()));
        }
    }

    fn input(&mut self, l: LayerInput, x: &[f32]) {
        if let Some(m) = self.inputs.get_mut(l.index()) {
            m.add(x);
        }
    }
}

/// One recorded team step: every robot's frame (robot `i`'s at `[i]`) and the team belief
/// b(t−1) they observed with (what [`super::arch::Obs::Belief`] reads).
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedStep {
    /// The team's frames.
    pub frames: Vec<Frame>,
    /// The team belief before this step's detections.
    pub prior: TeamBelief,
}

/// One recorded episode, step by step.
pub type RecordedFrames = Vec<RecordedStep>;

/// Runs the float reference over episodes (reset at each start, all robots observing, then
/// acting on the team's messages — the deployed order) and records activation ranges.
pub fn calibrate<T: Store>(fw: &FloatWeights<T>, episodes: &[RecordedFrames]) -> Calibration {
    let mut cal = Calibration::empty();
    for ep in episodes {
        let robots = ep.first().map_or(0, |s| s.frames.len());
        let mut pols: Vec<FloatPolicy<'_, T>> = (0..robots).map(|_| FloatPolicy::new(fw)).collect();
        for step in ep {
            let msgs: Vec<FloatMessage> = pols
                .iter_mut()
                .zip(&step.frames)
                .map(|(p, f)| p.observe_probed(f, &step.prior, &mut cal))
                .collect();
            for p in pols.iter_mut() {
                let _ = p.act_probed(&msgs, &mut cal);
                cal.steps += 1;
            }
        }
    }
    cal
}

/// The real scale of every tensor given a calibration (see the module docs for the rules).
pub fn scales(cal: &Calibration) -> [f32; N_TENSORS] {
    let m = |t: Tensor| cal.max_abs.get(t.index()).copied().unwrap_or(1.0).max(1e-4);
    let mut s = [0.0f32; N_TENSORS];
    // int16 activations use ±32767, the int8 inputs ±127, the 12-bit queries and keys ±2047.
    let x1 = m(Tensor::HRob).max(m(Tensor::CHum)) / 32767.0;
    let x2 = 1.0f32.max(m(Tensor::CEgo)) / 32767.0;
    for t in Tensor::ALL {
        let v = match t {
            Tensor::EgoIn | Tensor::HumIn => 1.0 / 127.0,
            Tensor::HRob | Tensor::CHum => x1,
            Tensor::CEgo => x2,
            Tensor::HEgo | Tensor::HInt => 1.0 / 32768.0,
            Tensor::SpeedLogits | Tensor::TurnLogits => 1.0 / 4096.0,
            Tensor::CrossQ | Tensor::CrossK | Tensor::TeamQ | Tensor::TeamK => {
                m(t) / f32::from(crate::policy::kernels::QK_MAX)
            }
            other => m(other) / 32767.0,
        };
        if let Some(d) = s.get_mut(t.index()) {
            *d = v;
        }
    }
    s
}

/// Scale of the GRU_int input vector (h_ego requantised ∥ c_ego).
fn x2_scale(s: &[f32; N_TENSORS]) -> f64 {
    f64::from(s.get(Tensor::CEgo.index()).copied().unwrap_or(1.0))
}

struct OwnedLinear {
    rows: u16,
    cols: u16,
    w: Vec<u8>,
    bias: Vec<u8>,
    mult: Vec<u8>,
    shift: Vec<u8>,
}

impl OwnedLinear {
    fn repr(&self) -> LinearRepr<'_> {
        LinearRepr {
            rows: self.rows,
            cols: self.cols,
            w: &self.w,
            bias: &self.bias,
            mult: &self.mult,
            shift: &self.shift,
        }
    }
}

/// Quantises `y = W x + b` with input scale `s_in` and output scale `s_out`, the weights
/// rounded against the input moments `m`.
fn qlinear(
    w: &[f32],
    b: &[f32],
    (rows, cols): (usize, usize),
    (s_in, s_out): (f64, f64),
    m: &Moments,
) -> OwnedLinear {
    let mut out = OwnedLinear {
        rows: rows as u16,
        cols: cols as u16,
        w: Vec::with_capacity(rows * cols),
        bias: Vec::with_capacity(rows * 4),
        mult: Vec::with_capacity(rows * 2),
        shift: Vec::with_capacity(rows),
    };
    let r = round_rows(w, cols, m);
    for ((row, bv), s_w) in r.q.chunks_exact(cols).zip(b).zip(&r.scale) {
        let s_w = *s_w;
        out.w.extend(row.iter().map(|q| *q as u8));
        let bq = libm::round(f64::from(*bv) / (s_in * s_w))
            .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        out.bias.extend_from_slice(&bq.to_le_bytes());
        let rq = Requant::from_real(s_in * s_w / s_out);
        out.mult.extend_from_slice(&rq.m.to_le_bytes());
        out.shift.push(rq.shift);
    }
    out
}

fn ql<T: Store>(l: &Linear<T>, s_in: f64, s_out: f64, m: &Moments) -> OwnedLinear {
    qlinear(
        l.w.as_ref(),
        l.b.as_ref(),
        (l.rows, l.cols),
        (s_in, s_out),
        m,
    )
}

struct OwnedAttn {
    q: OwnedLinear,
    k: OwnedLinear,
    v: OwnedLinear,
    o: OwnedLinear,
    score: Requant,
}

/// An attention block's inputs, for the rounding: query, keys/values, output projection.
struct AttnInputs {
    q: Moments,
    kv: Moments,
    o: Moments,
}

fn qattn<T: Store>(
    m: &Mha<T>,
    s_q_in: f64,
    s_kv_in: f64,
    s: [f64; 3],
    s_out: f64,
    x: &AttnInputs,
) -> OwnedAttn {
    let [sq, sk, sv] = s;
    OwnedAttn {
        q: ql(&m.wq, s_q_in, sq, &x.q),
        k: ql(&m.wk, s_kv_in, sk, &x.kv),
        v: ql(&m.wv, s_kv_in, sv, &x.kv),
        // The attention output is a convex combination of values: the value scale.
        o: ql(&m.wo, sv, s_out, &x.o),
        score: Requant::from_real(sq * sk / libm::sqrt(HEAD_DIM as f64) * 4096.0),
    }
}

fn attn_repr(a: &OwnedAttn) -> AttnRepr<'_> {
    AttnRepr {
        q: a.q.repr(),
        k: a.k.repr(),
        v: a.v.repr(),
        o: a.o.repr(),
        score: a.score,
    }
}

/// GRU → (ih, hh) with `b_hr`, `b_hz` folded into the input bias and `b_hn` kept on the hidden
/// side, both halves producing Q3.12 gate pre-activations.
fn qgru<T: Store>(
    g: &Gru<T>,
    s_x: f64,
    (mx, mh): (&Moments, &Moments),
) -> (OwnedLinear, OwnedLinear) {
    let gate = 1.0 / 4096.0;
    let b_ih = g.b_ih.as_ref();
    let b_hh = g.b_hh.as_ref();
    let bi: Vec<f32> = b_ih
        .iter()
        .zip(b_hh)
        .enumerate()
        .map(|(i, (a, b))| if i < 2 * D { a + b } else { *a })
        .collect();
    let bh: Vec<f32> = b_hh
        .iter()
        .enumerate()
        .map(|(i, b)| if i < 2 * D { 0.0 } else { *b })
        .collect();
    (
        qlinear(g.w_ih.as_ref(), &bi, (GATES, g.input), (s_x, gate), mx),
        qlinear(g.w_hh.as_ref(), &bh, (GATES, D), (1.0 / 32768.0, gate), mh),
    )
}

fn table_bytes(k: TableKind) -> Vec<u8> {
    k.generate().iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Why export failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportError {
    /// A float tensor has the wrong shape or a non-finite value.
    Shape(super::float::ShapeError),
    /// postcard could not encode (cannot happen with a correct size bound).
    Encode,
}

impl core::fmt::Display for ExportError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Shape(e) => write!(f, "{e}"),
            Self::Encode => write!(f, "payload encoding failed"),
        }
    }
}

impl std::error::Error for ExportError {}

/// Quantises float weights against a calibration and writes a complete `.cisw` blob.
pub fn write_blob<T: Store>(
    fw: &FloatWeights<T>,
    cal: &Calibration,
) -> Result<Vec<u8>, ExportError> {
    fw.check().map_err(ExportError::Shape)?;
    let s = scales(cal);
    let sc = |t: Tensor| f64::from(s.get(t.index()).copied().unwrap_or(1.0));
    let x1 = sc(Tensor::HRob);
    let x2 = x2_scale(&s);
    let m = |l: LayerInput| cal.moments(l);
    let ego = [
        ql(
            &fw.ego_mlp[0],
            sc(Tensor::EgoIn),
            sc(Tensor::Ego1),
            &m(LayerInput::EgoIn),
        ),
        ql(&fw.ego_mlp[1], sc(Tensor::Ego1), x1, &m(LayerInput::Ego1)),
    ];
    let human = [
        ql(
            &fw.human_mlp[0],
            sc(Tensor::HumIn),
            sc(Tensor::Hum1),
            &m(LayerInput::HumIn),
        ),
        ql(
            &fw.human_mlp[1],
            sc(Tensor::Hum1),
            sc(Tensor::Token),
            &m(LayerInput::Hum1),
        ),
    ];
    let dummy: Vec<u8> = fw
        .dummy_token
        .as_ref()
        .iter()
        .flat_map(|v| {
            (libm::round(f64::from(*v) / sc(Tensor::Token)).clamp(-32767.0, 32767.0) as i16)
                .to_le_bytes()
        })
        .collect();
    let cross = qattn(
        &fw.cross_attn,
        x1,
        sc(Tensor::Token),
        [sc(Tensor::CrossQ), sc(Tensor::CrossK), sc(Tensor::CrossV)],
        x1,
        &AttnInputs {
            q: m(LayerInput::CrossQ),
            kv: m(LayerInput::CrossKv),
            o: m(LayerInput::CrossO),
        },
    );
    let gru_ego = qgru(
        &fw.gru_ego,
        x1,
        (&m(LayerInput::GruEgoX), &m(LayerInput::GruEgoH)),
    );
    let h = 1.0 / 32768.0;
    let team = qattn(
        &fw.team_attn,
        h,
        h,
        [sc(Tensor::TeamQ), sc(Tensor::TeamK), sc(Tensor::TeamV)],
        x2,
        &AttnInputs {
            q: m(LayerInput::TeamQ),
            kv: m(LayerInput::TeamKv),
            o: m(LayerInput::TeamO),
        },
    );
    let gru_int = qgru(
        &fw.gru_int,
        x2,
        (&m(LayerInput::GruIntX), &m(LayerInput::GruIntH)),
    );
    let logit = 1.0 / 4096.0;
    let heads = m(LayerInput::Heads);
    let head_speed = ql(&fw.head_speed, h, logit, &heads);
    let head_turn = ql(&fw.head_turn, h, logit, &heads);
    let (sig, tanh, exp) = (
        table_bytes(TableKind::Sigmoid),
        table_bytes(TableKind::Tanh),
        table_bytes(TableKind::Exp),
    );
    let repr = PayloadRepr {
        obs: fw.obs,
        norm: fw.norm,
        scales: s,
        ego: [ego[0].repr(), ego[1].repr()],
        human: [human[0].repr(), human[1].repr()],
        dummy: &dummy,
        cross: attn_repr(&cross),
        gru_ego: GruRepr {
            ih: gru_ego.0.repr(),
            hh: gru_ego.1.repr(),
        },
        h_to_x2: Requant::from_real(h / x2),
        team: attn_repr(&team),
        gru_int: GruRepr {
            ih: gru_int.0.repr(),
            hh: gru_int.1.repr(),
        },
        head_speed: head_speed.repr(),
        head_turn: head_turn.repr(),
        sigmoid: &sig,
        tanh: &tanh,
        exp: &exp,
    };
    let mut buf = vec![0u8; 512 * 1024];
    let used = postcard::to_slice(&repr, &mut buf)
        .map_err(|_| ExportError::Encode)?
        .len();
    buf.truncate(used);
    let mut blob = header(&buf).to_vec();
    blob.extend_from_slice(&buf);
    Ok(blob)
}

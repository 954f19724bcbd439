//! Frame → network input features, the one place where the policy touches `f32`.
//!
//! Both paths use exactly these functions: the float reference feeds the values on, the integer
//! policy quantises them at the door (`round(clamp(f, −1, 1) · 127)`, a fixed scale of 1/127,
//! so inputs need no calibration). Every feature is normalised into [−1, 1] by constants stored
//! in the blob ([`Norm`]), so a blob trained for one building size carries its own scaling.
//!
//! Determinism: only IEEE-754 `+ − × ÷`, comparisons and `libm` (`sincosf`, `sqrtf`; the ego
//! frame is nalgebra's `Rotation2`, whose `libm-force` feature keeps it on `libm`) —
//! `libm` is software, so the bits are the same on every target; NaN inputs map to 0 at the
//! door (`as i8` saturates and sends NaN to 0), so no input can make inference fail.
//!
//! **Ego features** ([`EGO_IN`] = 22): position x and y mapped to [−1, 1] over the map, sin θ
//! and cos θ (no wrap discontinuity), speed / max speed, the 16 LiDAR ranges / LiDAR range,
//! and the number of visible humans / 8 (clamped to 1). The count is there because softmax
//! attention is a weighted *average* and cannot tell one detection from five identical ones;
//! the count restores that at the cost of one input. Teammates' poses are *not* an ego input:
//! each teammate's `h_ego` (its message) is computed from its own pose, so team attention can
//! read them from the messages, and the message stays the paper's `h_ego` alone.
//!
//! **Human tokens** ([`HUM_IN`] = 10 features each, in the robot's ego frame; which tokens
//! exist is the blob's [`Obs`], see [`super::arch`]):
//!
//! | # | feature | seen now | from the belief |
//! |---|---|---|---|
//! | 0, 1 | forward, left / camera range (clamped: near-field detail) | detection | estimate |
//! | 2 | distance / camera range (clamped) | detection | estimate |
//! | 3, 4 | sin, cos of the heading relative to the robot's | detection | 0, 0 |
//! | 5 | speed / max human speed | detection | 0 |
//! | 6, 7 | forward, left / map diagonal (far field, never clamped inside the map) | detection | estimate |
//! | 8 | age since last seen / [`Norm::age_scale`] (clamped to 1) | 0 | t − last seen |
//! | 9 | seen-now flag | 1 | 0 |
//!
//! Features 0–5 are the format-1 (paper) layout unchanged. The near-field features saturate at
//! the camera range, which keeps their resolution for what the camera sees; the far-field pair
//! says where a remembered human is anywhere in the building (scaled by the diagonal rather
//! than the larger side, so no in-map offset saturates). Age counts steps: at step t a human
//! last seen at s has age t − s, one never seen counts from step 0 (age t). Nothing
//! identity-bearing (the re-id id only orders the tokens), and every sum over tokens is
//! order-independent, so the encoding stays permutation-invariant.
pub use super::arch::Obs;
use super::arch::{EGO_IN, HUM_IN};
use crate::belief::{TeamBelief, NEVER};
use crate::config::LIDAR_RAYS;
use crate::frame::{Detection, Frame};
use serde::{Deserialize, Serialize};

/// Normalisation constants, stored in the blob.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Norm {
    /// Map width, metres.
    pub width: f32,
    /// Map height, metres.
    pub height: f32,
    /// Largest robot speed, m/s.
    pub max_robot_speed: f32,
    /// LiDAR range, metres.
    pub lidar_range: f32,
    /// Camera range, metres.
    pub camera_range: f32,
    /// Largest human speed, m/s.
    pub max_human_speed: f32,
    /// Age (steps since a human was last seen) at which the age feature saturates.
    pub age_scale: f32,
}

impl Norm {
    /// The paper's setup: 80 × 40 m, 2 m/s robots, 10 m LiDAR and camera, 2 m/s humans; ages
    /// saturate at 200 steps (at 1 m/s a human has walked further than a room by then, so
    /// older estimates are equally worthless).
    pub const DEFAULT: Norm = Norm {
        width: 80.0,
        height: 40.0,
        max_robot_speed: 2.0,
        lidar_range: 10.0,
        camera_range: 10.0,
        max_human_speed: 2.0,
        age_scale: 200.0,
    };

    /// Every constant finite and positive (checked by the blob parser).
    pub fn is_valid(&self) -> bool {
        [
            self.width,
            self.height,
            self.max_robot_speed,
            self.lidar_range,
            self.camera_range,
            self.max_human_speed,
            self.age_scale,
        ]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Number of visible humans at which the count feature saturates.
pub const COUNT_SATURATION: f32 = 8.0;

fn clamp1(v: f32) -> f32 {
    // `f32::clamp` keeps NaN; the door's `as i8` turns NaN into 0.
    v.clamp(-1.0, 1.0)
}

/// The ego feature vector of a frame.
pub fn ego_features<const H: usize>(f: &Frame<H>, n: &Norm) -> [f32; EGO_IN] {
    let mut out = [0.0f32; EGO_IN];
    let (sin, cos) = libm::sincosf(f.heading);
    let head = [
        2.0 * f.x / n.width - 1.0,
        2.0 * f.y / n.height - 1.0,
        sin,
        cos,
        f.speed / n.max_robot_speed,
    ];
    let count = f.detections.len() as f32 / COUNT_SATURATION;
    let values = head
        .iter()
        .copied()
        .chain(f.lidar.iter().map(|r| r / n.lidar_range))
        .chain(core::iter::once(count));
    for (o, v) in out.iter_mut().zip(values) {
        *o = clamp1(v);
    }
    debug_assert_eq!(5 + LIDAR_RAYS + 1, EGO_IN);
    out
}

/// What is known of one human for its token: where, and — when seen now — its motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HumanView {
    /// Position x, metres (the detection's, or the belief's estimate).
    pub x: f32,
    /// Position y, metres.
    pub y: f32,
    /// Heading and speed of this frame's detection; `None` when not seen now.
    pub motion: Option<(f32, f32)>,
    /// Steps since last seen (0 when seen now).
    pub age: u32,
}

impl HumanView {
    /// A detection of this frame.
    pub fn seen(d: &Detection) -> Self {
        HumanView {
            x: d.x,
            y: d.y,
            motion: Some((d.heading, d.speed)),
            age: 0,
        }
    }
}

/// What every human token of one frame shares: the robot's heading as a rotation (its sine
/// and cosine) and the map's diagonal. Computed once per frame by [`human_tokens`] — each is a `libm` call
/// (~1–2 k instructions on a Cortex-M4F, whose FPU is single-precision) that the tokens would
/// otherwise repeat; the same calls on the same inputs, so the same bits.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TokenFrame {
    rot: nalgebra::Rotation2<f32>,
    diag: f32,
}

impl TokenFrame {
    fn of<const H: usize>(f: &Frame<H>, n: &Norm) -> Self {
        TokenFrame {
            rot: nalgebra::Rotation2::new(f.heading),
            diag: libm::sqrtf(n.width * n.width + n.height * n.height),
        }
    }
}

/// The feature vector of one human token as seen from the frame's robot (the table above).
pub fn human_token<const H: usize>(f: &Frame<H>, h: &HumanView, n: &Norm) -> [f32; HUM_IN] {
    human_token_at(&TokenFrame::of(f, n), f, h, n)
}

fn human_token_at<const H: usize>(
    t: &TokenFrame,
    f: &Frame<H>,
    h: &HumanView,
    n: &Norm,
) -> [f32; HUM_IN] {
    let diag = t.diag;
    let rel = nalgebra::Vector2::new(h.x - f.x, h.y - f.y);
    let ego = t.rot.inverse_transform_vector(&rel);
    let (fwd, left) = (ego.x, ego.y);
    let dist = rel.norm();
    let (sin_rel, cos_rel, speed, seen) = match h.motion {
        Some((heading, speed)) => {
            let (sin, cos) = libm::sincosf(heading - f.heading);
            (sin, cos, speed / n.max_human_speed, 1.0)
        }
        None => (0.0, 0.0, 0.0, 0.0),
    };
    let v = [
        fwd / n.camera_range,
        left / n.camera_range,
        dist / n.camera_range,
        sin_rel,
        cos_rel,
        speed,
        fwd / diag,
        left / diag,
        h.age as f32 / n.age_scale,
        seen,
    ];
    let mut out = [0.0f32; HUM_IN];
    for (o, x) in out.iter_mut().zip(v) {
        *o = clamp1(x);
    }
    out
}

/// The human tokens of one observation, in token order, each passed to `each` — the one
/// definition both paths and the trainer use. [`Obs::Paper`]: one per detection (the belief is
/// not read). [`Obs::Belief`]: one per human of `belief` (b(t−1)), in id order; a human with a
/// detection in `f` uses it (the first, if an unvalidated frame repeats an id), every other its
/// estimate and age `f.step − last seen` (never seen: `f.step`). Detections of ids the belief
/// does not know add no token. At most `H` tokens either way.
pub fn human_tokens<const H: usize, const Z: usize>(
    f: &Frame<H>,
    belief: &TeamBelief<H, Z>,
    obs: Obs,
    n: &Norm,
    mut each: impl FnMut([f32; HUM_IN]),
) {
    let t = TokenFrame::of(f, n);
    match obs {
        Obs::Paper => {
            for d in f.detections.iter().take(H) {
                each(human_token_at(&t, f, &HumanView::seen(d), n));
            }
        }
        Obs::Belief => {
            let est = belief.positions().iter().zip(belief.last_seen());
            for (j, (p, last)) in est.enumerate().take(H) {
                let view = match f.detections.iter().find(|d| usize::from(d.id) == j) {
                    Some(d) => HumanView::seen(d),
                    None => HumanView {
                        x: p[0],
                        y: p[1],
                        motion: None,
                        age: if *last == NEVER {
                            f.step
                        } else {
                            f.step.saturating_sub(*last)
                        },
                    },
                };
                each(human_token_at(&t, f, &view, n));
            }
        }
    }
}

/// The door: a normalised feature to int8 at scale 1/127 (NaN → 0, saturating).
pub fn quantise_feature(v: f32) -> i8 {
    // `as` from float saturates and maps NaN to 0: defined behaviour, never a panic.
    libm::roundf(clamp1(v) * 127.0) as i8
}

/// Quantises a whole feature vector at the door.
pub fn quantise_features<const N: usize>(v: &[f32; N]) -> [i8; N] {
    let mut out = [0i8; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = quantise_feature(*x);
    }
    out
}

/// The float path's view of the door: the value the integer path actually sees, so the float
/// reference and the integer policy start from the same inputs.
pub fn dequantised<const N: usize>(v: &[f32; N]) -> [f32; N] {
    let mut out = [0.0f32; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = quantise_feature(*x) as f32 / 127.0;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::BeliefConfig;
    use crate::zone::tests::fixture;

    fn close(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
    }

    fn det(id: u16, x: f32, y: f32, heading: f32, speed: f32) -> Detection {
        Detection {
            id,
            x,
            y,
            heading,
            speed,
        }
    }

    /// Robot 0 at (10, 10) facing +x at step 50 on the default 80 × 40 m map (diagonal
    /// √8000 = 89.4427 m, camera 10 m, humans ≤ 2 m/s, ages over 200 steps). Belief b(49):
    /// human 0 anywhere (seen now at (13, 14), heading π/2, 1 m/s), human 1 last seen at step
    /// 10 at (12, 10), human 2 never seen (prior (20, 10)), human 3 last seen at step 40 far
    /// away at (70, 30). Frame: human 0 and an id the belief does not know (7).
    fn case() -> (Frame, TeamBelief<32, 16>) {
        let init = [[0.0, 0.0], [5.0, 5.0], [20.0, 10.0], [60.0, 20.0]];
        let mut b = TeamBelief::<32, 16>::new(BeliefConfig::default(), fixture(), &init).unwrap();
        b.update(10, &[det(1, 12.0, 10.0, 0.0, 0.0)]).unwrap();
        b.update(40, &[det(3, 70.0, 30.0, 0.0, 0.0)]).unwrap();
        let mut f = Frame::<32> {
            x: 10.0,
            y: 10.0,
            step: 50,
            ..Frame::default()
        };
        let half_pi = core::f32::consts::FRAC_PI_2;
        f.detections.push(det(0, 13.0, 14.0, half_pi, 1.0)).unwrap();
        f.detections.push(det(7, 11.0, 10.0, 0.0, 0.5)).unwrap();
        (f, b)
    }

    fn tokens(f: &Frame, b: &TeamBelief<32, 16>, obs: Obs) -> std::vec::Vec<[f32; HUM_IN]> {
        let mut v = std::vec::Vec::new();
        human_tokens(f, b, obs, &Norm::DEFAULT, |t| v.push(t));
        v
    }

    const DIAG: f32 = 89.442_72;

    #[test]
    fn belief_tokens_hand_worked() {
        let (f, b) = case();
        let t = tokens(&f, &b, Obs::Belief);
        assert_eq!(t.len(), 4, "one token per belief human; id 7 adds none");
        // Seen now: the detection's position and motion, age 0, flag 1.
        let seen = [
            0.3,
            0.4,
            0.5,
            1.0,
            0.0,
            0.5,
            3.0 / DIAG,
            4.0 / DIAG,
            0.0,
            1.0,
        ];
        assert!(close(&t[0], &seen), "{:?}", t[0]);
        // Seen 40 steps ago: the estimate, no motion, age 40 / 200.
        let stale = [0.2, 0.0, 0.2, 0.0, 0.0, 0.0, 2.0 / DIAG, 0.0, 0.2, 0.0];
        assert!(close(&t[1], &stale), "{:?}", t[1]);
        // Never seen: the prior, age counted from step 0 (50 / 200).
        let never = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 10.0 / DIAG, 0.0, 0.25, 0.0];
        assert!(close(&t[2], &never), "{:?}", t[2]);
        // Far (60 m ahead, 20 m left, seen at 40): near field clamped, far field not.
        let far = [
            1.0,
            1.0,
            1.0,
            0.0,
            0.0,
            0.0,
            60.0 / DIAG,
            20.0 / DIAG,
            0.05,
            0.0,
        ];
        assert!(close(&t[3], &far), "{:?}", t[3]);
        assert!(t[3][6] < 1.0 && t[3][7] < 1.0);
    }

    #[test]
    fn paper_tokens_are_the_detections() {
        let (f, b) = case();
        let t = tokens(&f, &b, Obs::Paper);
        assert_eq!(t.len(), 2, "one per detection, known id or not");
        assert!(close(&t[0], &tokens(&f, &b, Obs::Belief)[0]));
        let unknown = [0.1, 0.0, 0.1, 0.0, 1.0, 0.25, 1.0 / DIAG, 0.0, 0.0, 1.0];
        assert!(close(&t[1], &unknown), "{:?}", t[1]);
    }

    #[test]
    fn rotation_and_age_saturation() {
        let (mut f, b) = case();
        f.heading = core::f32::consts::FRAC_PI_2; // facing +y: forward = dy, left = −dx
        f.step = 1000;
        let t = tokens(&f, &b, Obs::Belief);
        assert!(close(&t[0][..3], &[0.4, -0.3, 0.5]), "{:?}", t[0]);
        assert!(
            close(&t[0][3..5], &[0.0, 1.0]),
            "heading now along the robot's"
        );
        assert_eq!(t[1][8], 1.0, "age 990 saturates");
        assert_eq!(t[2][8], 1.0, "never seen, step 1000 saturates");
    }

    #[test]
    fn nan_reads_zero_at_the_door() {
        let (mut f, b) = case();
        f.detections[0].x = f32::NAN;
        f.detections[0].speed = f32::NAN;
        let t = tokens(&f, &b, Obs::Belief);
        let q = quantise_features(&t[0]);
        // Position-derived features and speed are NaN → 0; heading and the flag survive.
        assert_eq!(q, [0, 0, 0, 127, 0, 0, 0, 0, 0, 127]);
        assert!(dequantised(&t[0]).iter().all(|v| v.is_finite()));
        f.x = f32::NAN;
        let q = quantise_features(&tokens(&f, &b, Obs::Belief)[1]);
        assert_eq!(&q[..3], &[0, 0, 0]);
        assert_eq!(&q[6..8], &[0, 0]);
    }
}

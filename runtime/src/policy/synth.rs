//! Synthetic frame sequences (feature `std`): plausible stand-ins for simulator recordings,
//! used for calibration, the agreement test and the benchmark until `sim-host` can feed real
//! episodes (the consumers take any [`RecordedFrames`]s / team-step iterators, so swapping the source
//! is a one-line change).
//!
//! The world: the paper's 80 × 40 m map split by internal walls with door gaps (a 4 × 2 grid of
//! rooms), robots doing a persistent random walk over the action set, humans walking at
//! 0.8–1.4 m/s with dwell pauses and reflecting off the border; detections are humans within
//! 10 m and ±45° of the robot's heading, with σ_p = 0.2 m and σ_θ = 0.1 rad noise; LiDAR is a
//! ray cast against the walls and the border (10 m cap). No occlusion, walls don't block
//! motion — plausibility, not physics. The team belief beside every step is the robots' rule:
//! an initial census, then each step's team detections fused in robot order, so step t carries
//! b(t−1); its zones are the eight rooms.
use super::arch::Obs;
use super::arch::{D, GATES, GRU_IN};
use super::export::{calibrate, write_blob, OwnedWeights, RecordedFrames, RecordedStep};
use super::float::{FloatWeights, Gru, Linear, Mha};
use crate::action::{DEFAULT_SPEEDS, DEFAULT_TURNS};
use crate::belief::{BeliefConfig, TeamBelief};
use crate::config::LIDAR_RAYS;
use crate::frame::{Detection, Frame};
use crate::zone::{ZoneMap, ZoneRect};
use std::vec;
use std::vec::Vec;

const W: f32 = 80.0;
const HGT: f32 = 40.0;
const RANGE: f32 = 10.0;

/// Axis-aligned wall segments: (x0, y0, x1, y1).
fn walls() -> Vec<[f32; 4]> {
    let mut v = vec![
        [0.0, 0.0, W, 0.0],
        [W, 0.0, W, HGT],
        [W, HGT, 0.0, HGT],
        [0.0, HGT, 0.0, 0.0],
    ];
    for x in [20.0, 40.0, 60.0] {
        // vertical wall with a 2 m door in each half
        v.push([x, 0.0, x, 9.0]);
        v.push([x, 11.0, x, 29.0]);
        v.push([x, 31.0, x, HGT]);
    }
    for (a, b) in [
        (0.0, 9.0),
        (11.0, 29.0),
        (31.0, 49.0),
        (51.0, 69.0),
        (71.0, W),
    ] {
        v.push([a, 20.0, b, 20.0]);
    }
    v
}

fn cast(walls: &[[f32; 4]], x: f32, y: f32, ang: f32) -> f32 {
    let (dx, dy) = (libm::cosf(ang), libm::sinf(ang));
    let mut best = RANGE;
    for [x0, y0, x1, y1] in walls {
        let (ex, ey) = (x1 - x0, y1 - y0);
        let den = dx * ey - dy * ex;
        if den.abs() < 1e-9 {
            continue;
        }
        let (wx, wy) = (x0 - x, y0 - y);
        let t = (wx * ey - wy * ex) / den;
        let u = (wx * dy - wy * dx) / den;
        if t >= 0.0 && (0.0..=1.0).contains(&u) && t < best {
            best = t;
        }
    }
    best
}

#[derive(Clone, Copy)]
struct Body {
    x: f32,
    y: f32,
    h: f32,
    v: f32,
    dwell: u32,
}

fn reflect(b: &mut Body) {
    if b.x < 0.5 || b.x > W - 0.5 {
        b.h = core::f32::consts::PI - b.h;
        b.x = b.x.clamp(0.5, W - 0.5);
    }
    if b.y < 0.5 || b.y > HGT - 0.5 {
        b.h = -b.h;
        b.y = b.y.clamp(0.5, HGT - 0.5);
    }
    b.h = libm::remainderf(b.h, 2.0 * core::f32::consts::PI);
}

/// The eight 20 × 20 m rooms as zones.
fn rooms() -> Option<ZoneMap> {
    let mut rects = Vec::new();
    for (k, (x, y)) in (0..4).flat_map(|i| (0..2).map(move |j| (i, j))).enumerate() {
        rects.push(ZoneRect {
            x0: 20.0 * x as f32,
            y0: 20.0 * y as f32,
            x1: 20.0 * (x + 1) as f32,
            y1: 20.0 * (y + 1) as f32,
            zone: k as u8,
        });
    }
    ZoneMap::new(8, &rects).ok()
}

/// The robots' rule: one step's team detections, robot by robot in frame order, fused into
/// `belief` (a step the belief refuses — an unknown id — leaves it unchanged, as on a robot).
pub fn fuse(belief: &mut TeamBelief, frames: &[Frame]) {
    let team: Vec<Detection> = frames.iter().flat_map(|f| f.detections.clone()).collect();
    if let Some(t) = frames.first().map(|f| f.step) {
        let _ = belief.update(t, &team);
    }
}

/// The beliefs b(t−1) of frames recorded without them (the golden files): from `humans`
/// humans all believed at the map's centre (the prior when nothing is known), over the rooms.
pub fn priors(humans: usize, steps: &[Vec<Frame>]) -> Vec<TeamBelief> {
    let centre = vec![[W / 2.0, HGT / 2.0]; humans];
    let Some(mut b) =
        rooms().and_then(|z| TeamBelief::new(BeliefConfig::default(), z, &centre).ok())
    else {
        return Vec::new();
    };
    steps
        .iter()
        .map(|frames| {
            let prior = b.clone();
            fuse(&mut b, frames);
            prior
        })
        .collect()
}

/// One episode of `steps` team steps with `robots` robots and `humans` (≤ `MAX_HUMANS`) humans.
pub fn episode(seed: u64, robots: usize, humans: usize, steps: usize) -> RecordedFrames {
    let mut rng = SplitMix64(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x5eed);
    let walls = walls();
    let body = |rng: &mut SplitMix64, v: f32| Body {
        x: 1.0 + rng.unit() as f32 * (W - 2.0),
        y: 1.0 + rng.unit() as f32 * (HGT - 2.0),
        h: rng.sym(core::f64::consts::PI),
        v,
        dwell: 0,
    };
    let mut rb: Vec<Body> = (0..robots).map(|_| body(&mut rng, 0.0)).collect();
    let mut hb: Vec<Body> = (0..humans).map(|_| body(&mut rng, 1.1)).collect();
    // Robots start at a shared base sometimes (a common deployment), else scattered.
    if rng.unit() < 0.3 {
        let (bx, by) = (
            rb.first().map_or(5.0, |b| b.x),
            rb.first().map_or(5.0, |b| b.y),
        );
        for b in rb.iter_mut() {
            b.x = (bx + rng.sym(1.0)).clamp(0.5, W - 0.5);
            b.y = (by + rng.sym(1.0)).clamp(0.5, HGT - 0.5);
        }
    }
    let mut cmd: Vec<(usize, usize)> = vec![(1, 1); robots];
    let mut out = Vec::with_capacity(steps);
    let census: Vec<[f32; 2]> = hb.iter().map(|h| [h.x, h.y]).collect();
    // More humans than the belief holds (or a bad zone map) gives no episode.
    let Some(mut belief) =
        rooms().and_then(|z| TeamBelief::new(BeliefConfig::default(), z, &census).ok())
    else {
        return Vec::new();
    };
    for t in 0..steps {
        let mut frames = Vec::with_capacity(robots);
        for (i, r) in rb.iter().enumerate() {
            let mut f = Frame {
                robot: i as u8,
                step: t as u32,
                x: r.x,
                y: r.y,
                heading: r.h,
                speed: r.v,
                ..Frame::default()
            };
            for (k, l) in f.lidar.iter_mut().enumerate() {
                let ang = r.h + 2.0 * core::f32::consts::PI * k as f32 / LIDAR_RAYS as f32;
                *l = cast(&walls, r.x, r.y, ang);
            }
            for (j, h) in hb.iter().enumerate() {
                let (dx, dy) = (h.x - r.x, h.y - r.y);
                let dist = libm::sqrtf(dx * dx + dy * dy);
                let bearing =
                    libm::remainderf(libm::atan2f(dy, dx) - r.h, 2.0 * core::f32::consts::PI);
                if dist <= RANGE && bearing.abs() <= core::f32::consts::FRAC_PI_4 {
                    let d = Detection {
                        id: j as u16,
                        x: h.x + 0.2 * rng.normal() as f32,
                        y: h.y + 0.2 * rng.normal() as f32,
                        heading: h.h + 0.1 * rng.normal() as f32,
                        speed: (h.v + 0.1 * rng.normal() as f32).max(0.0),
                    };
                    let _ = f.detections.push(d);
                }
            }
            frames.push(f);
        }
        let prior = belief.clone();
        fuse(&mut belief, &frames);
        out.push(RecordedStep { frames, prior });
        for (r, c) in rb.iter_mut().zip(cmd.iter_mut()) {
            if rng.unit() < 0.2 {
                *c = ((rng.next_u64() % 3) as usize, (rng.next_u64() % 3) as usize);
            }
            let v_cmd = DEFAULT_SPEEDS.get(c.0).copied().unwrap_or(1.0);
            let d_cmd = DEFAULT_TURNS.get(c.1).copied().unwrap_or(0.0);
            r.x += r.v * libm::cosf(r.h);
            r.y += r.v * libm::sinf(r.h);
            r.h += d_cmd;
            r.v += (v_cmd - r.v).clamp(-1.0, 1.0);
            reflect(r);
        }
        for h in hb.iter_mut() {
            if h.dwell > 0 {
                h.dwell -= 1;
                h.v = 0.0;
                continue;
            }
            if rng.unit() < 0.03 {
                h.dwell = 5 + (rng.next_u64() % 30) as u32;
            }
            h.v = 0.8 + rng.unit() as f32 * 0.6;
            h.h += rng.sym(0.3);
            h.x += h.v * libm::cosf(h.h);
            h.y += h.v * libm::sinf(h.h);
            reflect(h);
        }
    }
    out
}

/// Episodes with varied team sizes (1–10) and crowd sizes (0–30).
pub fn episodes(seed: u64, count: usize, steps: usize) -> Vec<RecordedFrames> {
    let mut rng = SplitMix64(seed);
    (0..count)
        .map(|_| {
            let robots = 1 + (rng.next_u64() % 10) as usize;
            let humans = (rng.next_u64() % 31) as usize;
            episode(rng.next_u64(), robots, humans, steps)
        })
        .collect()
}

/// The calibration set the test blob is built from: 12 episodes × 60 steps.
pub fn calibration_set(seed: u64) -> Vec<RecordedFrames> {
    episodes(seed ^ 0xca1, 12, 60)
}

/// A small deterministic generator (SplitMix64) so host tooling needs no extra dependency and
/// gives the same weights for the same seed on every machine.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [−a, a).
    pub fn sym(&mut self, a: f64) -> f32 {
        ((2.0 * self.unit() - 1.0) * a) as f32
    }

    /// Standard normal (Box–Muller, `libm`).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(1e-300);
        let u2 = self.unit();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
    }
}

fn rand_linear(rng: &mut SplitMix64, rows: usize, cols: usize, gain: f64) -> Linear<Vec<f32>> {
    // Scaled uniform with variance gain²/fan_in (Kaiming-uniform for gain √2).
    let a = gain * libm::sqrt(3.0 / cols as f64);
    Linear {
        rows,
        cols,
        w: (0..rows * cols).map(|_| rng.sym(a)).collect(),
        b: (0..rows).map(|_| rng.sym(0.1)).collect(),
    }
}

fn rand_gru(rng: &mut SplitMix64, input: usize) -> Gru<Vec<f32>> {
    // PyTorch's GRU init, U(±1/√hidden), scaled up a little so a random policy has a memory
    // that moves.
    let a = 1.5 / libm::sqrt(D as f64);
    Gru {
        input,
        w_ih: (0..GATES * input).map(|_| rng.sym(a)).collect(),
        w_hh: (0..GATES * D).map(|_| rng.sym(a)).collect(),
        b_ih: (0..GATES).map(|_| rng.sym(a)).collect(),
        b_hh: (0..GATES).map(|_| rng.sym(a)).collect(),
    }
}

fn rand_mha(rng: &mut SplitMix64) -> Mha<Vec<f32>> {
    Mha {
        wq: rand_linear(rng, D, D, 2.0),
        wk: rand_linear(rng, D, D, 2.0),
        wv: rand_linear(rng, D, D, 1.0),
        wo: rand_linear(rng, D, D, 1.0),
    }
}

/// Deterministic random weights for tests and benchmarks until trained weights exist: scaled
/// uniform (Kaiming-uniform for ReLU layers, gain 2 on q/k so attention is not uniform, gain 3
/// on the heads so greedy actions are decided rather than near-ties).
/// In the shipped mode ([`Obs::Belief`]); [`random_weights_obs`] for either.
pub fn random_weights(seed: u64) -> OwnedWeights {
    random_weights_obs(seed, Obs::Belief)
}

/// [`random_weights`] reading the human tokens of `obs` (same tensors for the same seed).
pub fn random_weights_obs(seed: u64, obs: Obs) -> OwnedWeights {
    let mut rng = SplitMix64(seed ^ 0x6369_7365_6e73_6521);
    let sq2 = core::f64::consts::SQRT_2;
    FloatWeights {
        obs,
        norm: super::features::Norm::DEFAULT,
        ego_mlp: [
            rand_linear(&mut rng, D, super::arch::EGO_IN, sq2),
            rand_linear(&mut rng, D, D, sq2),
        ],
        human_mlp: [
            rand_linear(&mut rng, D, super::arch::HUM_IN, sq2),
            rand_linear(&mut rng, D, D, sq2),
        ],
        dummy_token: (0..D).map(|_| rng.sym(1.0).abs()).collect(),
        cross_attn: rand_mha(&mut rng),
        gru_ego: rand_gru(&mut rng, GRU_IN),
        team_attn: rand_mha(&mut rng),
        gru_int: rand_gru(&mut rng, GRU_IN),
        head_speed: rand_linear(&mut rng, super::arch::N_SPEEDS, D, 3.0),
        head_turn: rand_linear(&mut rng, super::arch::N_TURNS, D, 3.0),
    }
}

/// The deterministic test blob: [`random_weights`]`(seed)` calibrated on
/// [`calibration_set`]`(seed)`. Same seed → same bytes on every machine.
pub fn random_blob(seed: u64) -> (OwnedWeights, Vec<u8>) {
    random_blob_obs(seed, Obs::Belief)
}

/// [`random_blob`] in observation mode `obs`.
pub fn random_blob_obs(seed: u64, obs: Obs) -> (OwnedWeights, Vec<u8>) {
    let fw = random_weights_obs(seed, obs);
    let cal = calibrate(&fw, &calibration_set(seed));
    let blob = write_blob(&fw, &cal).unwrap_or_default();
    (fw, blob)
}

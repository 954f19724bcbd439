//! The detection noise model, and the clamping that keeps every frame valid.
//!
//! A camera that sees human `j` with true `(x, y, θ, v)` reports
//!
//! ```text
//! x̃ = x + σ_p·n₁,  ỹ = y + σ_p·n₂,  θ̃ = wrap(θ + σ_θ·n₃),  ṽ = max(0, v + σ_v·n₄)
//! ```
//!
//! with independent standard normals `nᵢ` (`noise.position_sigma`, `heading_sigma`,
//! `speed_sigma`): additive Gaussian on every quantity, the speed clamped at 0 (a speed is never
//! negative). θ̃ is wrapped to `[0, 2π)`. Then the values are clamped, deterministically and in
//! `f32`, into the scenario's [`FrameLimits`]: x̃ into `[−margin, width + margin]`, ỹ likewise,
//! ṽ into `[0, max_human_speed]`. With the scenario's margin (`4σ_p + 1` m) the clamp almost
//! never binds; it exists so that no draw, however far in the tail, can produce a frame that
//! [`cisense_runtime::Frame::validate`] rejects.
//!
//! Last, each detection is put on the wire's grid (1 mm, 1 mm/s, 2π/65 536 rad; [`Noise::on_grid`]):
//! a robot broadcasts its detections quantised so, and every robot fuses the team's into its
//! belief, so the belief the host scores is built from the very bits the robots exchange.
//!
//! The draws come from the episode's `"noise"` stream in a fixed order (robots in index order,
//! then fixed cameras; within a sensor, humans in id order; per detection n₁…n₄).
use crate::humans::chain::normal;
use crate::scenario::rng::Rng;
use crate::scenario::NoiseConfig;
use cisense_runtime::message::{on_wire_grid, WireDetection};
use cisense_runtime::{Detection, FrameLimits};
use std::f64::consts::TAU;

/// The noise model with the frame limits it clamps into.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    /// σ_p, metres.
    pub position: f64,
    /// σ_θ, radians.
    pub heading: f64,
    /// σ_v, m/s.
    pub speed: f64,
    /// The limits every detection is clamped into.
    pub limits: FrameLimits,
}

impl Noise {
    /// From the scenario's noise section and frame limits.
    pub fn new(cfg: &NoiseConfig, limits: FrameLimits) -> Noise {
        Noise {
            position: cfg.position_sigma,
            heading: cfg.heading_sigma,
            speed: cfg.speed_sigma,
            limits,
        }
    }

    /// A noisy detection of human `id` with true `(x, y, heading, speed)`.
    #[inline]
    pub fn detect(
        &self,
        rng: &mut Rng,
        id: u16,
        x: f64,
        y: f64,
        heading: f64,
        v: f64,
    ) -> Detection {
        let nx = x + self.position * normal(rng);
        let ny = y + self.position * normal(rng);
        let nh = (heading + self.heading * normal(rng)).rem_euclid(TAU);
        let nv = (v + self.speed * normal(rng)).max(0.0);
        self.on_grid(self.clamp(Detection {
            id,
            x: nx as f32,
            y: ny as f32,
            heading: nh as f32,
            speed: nv as f32,
        }))
    }

    /// The clamped detection on the wire's grid (mm, mm/s, 2π/65 536 rad:
    /// [`cisense_runtime::message::on_wire_grid`]), so what a robot broadcasts in its message
    /// is exactly this detection and the host's belief and the robots' are one. Where rounding
    /// to the grid would step over a limit that is not itself on the grid, the value moves one
    /// grid step back inside (still on the grid, still valid).
    #[inline]
    pub fn on_grid(&self, d: Detection) -> Detection {
        let l = &self.limits;
        let mut w = WireDetection::from(&d);
        let inside = |v: f32, lo: f32, hi: f32| v >= lo && v <= hi;
        let back = |v: f32, hi: f32| if v > hi { -1 } else { 1 };
        for _ in 0..2 {
            let g = Detection::from(&w);
            if !inside(g.x, -l.margin, l.width + l.margin) {
                w.x_mm += back(g.x, l.width + l.margin);
            }
            if !inside(g.y, -l.margin, l.height + l.margin) {
                w.y_mm += back(g.y, l.height + l.margin);
            }
            if g.heading > l.max_abs_heading {
                w.heading -= 1;
            }
            if g.speed > l.max_human_speed {
                w.speed_mm_s -= 1;
            }
        }
        let g = Detection::from(&w);
        debug_assert_eq!(g, on_wire_grid(&g), "on the grid");
        g
    }

    /// Clamps a detection into the limits (NaN becomes the lower bound).
    #[inline]
    pub fn clamp(&self, mut d: Detection) -> Detection {
        let l = &self.limits;
        let fix = |v: f32, lo: f32, hi: f32| if v.is_nan() { lo } else { v.clamp(lo, hi) };
        d.x = fix(d.x, -l.margin, l.width + l.margin);
        d.y = fix(d.y, -l.margin, l.height + l.margin);
        d.heading = fix(d.heading, 0.0, (TAU as f32).min(l.max_abs_heading));
        d.speed = fix(d.speed, 0.0, l.max_human_speed);
        d
    }
}

//! The humans' high level: a Markov chain over rooms and log-normal dwell times.
//!
//! Row `i` of the transition matrix is built once per site from the map seed:
//! `P[i][i] = humans.stay_probability`; the remaining mass `1 − stay` is split over the other
//! rooms in proportion to Dirichlet weights (`Gamma(transition_concentration, 1)` draws, stream
//! `"humans.transitions"` of the map seed). The OOD "Skewed" variant multiplies the weight of
//! every room of `humans.skew_zone` by `humans.skew_factor` *after* the draw and renormalises,
//! so a skewed chain differs from the plain one only by that factor.
//!
//! Dwell times: `D = exp(ln(dwell_median) + dwell_sigma · N(0, 1)) · dwell_scale` seconds.
use crate::map::Map;
use crate::math;
use crate::scenario::rng::{gamma, standard_normal, stream, Rng};
use crate::scenario::HumanConfig;
use rand_core::RngCore;

pub use crate::scenario::rng::u01;

/// Uniform in `[lo, hi)` (`lo` when the range is empty).
#[inline]
pub fn uniform(rng: &mut impl RngCore, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * u01(rng)
}

/// Uniform index below `n` (`n ≥ 1`).
#[inline]
pub fn below(rng: &mut impl RngCore, n: usize) -> usize {
    ((u01(rng) * n as f64) as usize).min(n.saturating_sub(1))
}

/// A standard normal draw.
#[inline]
pub fn normal(rng: &mut Rng) -> f64 {
    standard_normal(rng)
}

/// The room transition matrix, rows sum to 1, with cumulative rows for sampling.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomChain {
    /// `p[i][j]`: probability that the next goal lies in room `j` given the current room `i`.
    pub p: Vec<Vec<f64>>,
    cumulative: Vec<Vec<f64>>,
}

impl RoomChain {
    /// The seeded chain for a map and human configuration.
    pub fn new(map: &Map, map_seed: u64, cfg: &HumanConfig) -> RoomChain {
        let n = map.rooms.len();
        let mut rng = stream(map_seed, "humans.transitions");
        let shape = cfg.transition_concentration;
        let skew_zone = cfg.skew_zone.map(|z| z.resolve(map));
        let mut p = vec![vec![0.0; n]; n];
        for (i, row) in p.iter_mut().enumerate() {
            if n == 1 {
                row[0] = 1.0;
                continue;
            }
            let mut w: Vec<f64> = (0..n)
                .map(|j| {
                    if j == i {
                        return 0.0;
                    }
                    // Gamma draws can underflow to 0 for tiny concentrations; keep a floor.
                    let g = if shape > 0.0 {
                        gamma(&mut rng, shape)
                    } else {
                        1.0
                    }
                    .max(1e-12);
                    let skew = match skew_zone {
                        Some(z) if map.rooms[j].zone == z => cfg.skew_factor,
                        _ => 1.0,
                    };
                    g * skew
                })
                .collect();
            let total: f64 = w.iter().sum();
            for v in &mut w {
                *v *= (1.0 - cfg.stay_probability) / total;
            }
            w[i] = cfg.stay_probability;
            *row = w;
        }
        let cumulative = p
            .iter()
            .map(|row| {
                let mut acc = 0.0;
                row.iter()
                    .map(|v| {
                        acc += v;
                        acc
                    })
                    .collect()
            })
            .collect();
        RoomChain { p, cumulative }
    }

    /// Number of rooms.
    pub fn rooms(&self) -> usize {
        self.p.len()
    }

    /// Draws the next room from row `from`.
    pub fn next(&self, from: usize, rng: &mut impl RngCore) -> usize {
        let row = &self.cumulative[from];
        let u = u01(rng) * row.last().copied().unwrap_or(1.0);
        row.iter().position(|&c| u < c).unwrap_or(row.len() - 1)
    }
}

/// The dwell-time distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dwell {
    /// μ of ln(D / dwell_scale).
    pub mu: f64,
    /// σ of ln(D / dwell_scale).
    pub sigma: f64,
    /// Multiplier (OOD "Long Dwell").
    pub scale: f64,
}

impl Dwell {
    /// From the scenario's human section.
    pub fn new(cfg: &HumanConfig) -> Dwell {
        Dwell {
            mu: math::ln(cfg.dwell_median),
            sigma: cfg.dwell_sigma,
            scale: cfg.dwell_scale,
        }
    }

    /// One dwell time, seconds.
    pub fn sample(&self, rng: &mut Rng) -> f64 {
        math::exp(self.mu + self.sigma * normal(rng)) * self.scale
    }
}

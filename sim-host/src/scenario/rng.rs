//! Named, seedable random streams.
//!
//! Every stream of randomness is derived from a seed and a name (`"map"`, `"humans"`,
//! `"robots.start"`, `"noise"`, …) by hashing them with BLAKE3 into a PCG64 seed, so streams are
//! independent, adding a stream never shifts another, and a run is a function of its seed.
use super::ziggurat_tables::{ZIG_NORM_F, ZIG_NORM_R, ZIG_NORM_X};
use crate::math;
use rand_core::{RngCore, SeedableRng};
pub use rand_pcg::Pcg64 as Rng;

/// The generator for stream `name` under `seed`.
pub fn stream(seed: u64, name: &str) -> Rng {
    let mut h = blake3::Hasher::new();
    h.update(b"cisense.rng.v1");
    h.update(&seed.to_le_bytes());
    h.update(name.as_bytes());
    Rng::from_seed(*h.finalize().as_bytes())
}

/// The generator for stream `name`, item `index` (e.g. one per human) under `seed`.
pub fn substream(seed: u64, name: &str, index: u64) -> Rng {
    let mut h = blake3::Hasher::new();
    h.update(b"cisense.rng.v1");
    h.update(&seed.to_le_bytes());
    h.update(name.as_bytes());
    h.update(&index.to_le_bytes());
    Rng::from_seed(*h.finalize().as_bytes())
}

/// Uniform in `[0, 1)` with 53 random bits.
#[inline]
pub fn u01(rng: &mut impl RngCore) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform in the open interval `(0, 1)` (52 random bits, offset by half an ulp of 1).
#[inline]
pub fn open01(rng: &mut impl RngCore) -> f64 {
    f64::from_bits((1023u64 << 52) | (rng.next_u64() >> 12)) - (1.0 - f64::EPSILON / 2.0)
}

/// A standard normal draw: the ZIGNOR ziggurat of `rand_distr`'s `StandardNormal` (same tables,
/// same use of the random bits), with its `exp`/`ln` from [`crate::math`] so that the draws are
/// the same bits on every target.
#[inline]
pub fn standard_normal(rng: &mut impl RngCore) -> f64 {
    loop {
        let bits = rng.next_u64();
        let i = bits as usize & 0xff;
        // [2, 4) − 3 = [−1, 1) from the top 52 bits.
        let u = f64::from_bits((1024u64 << 52) | (bits >> 12)) - 3.0;
        let x = u * ZIG_NORM_X[i];
        if x.abs() < ZIG_NORM_X[i + 1] {
            return x;
        }
        if i == 0 {
            // The tail beyond R (Marsaglia's method).
            let (mut tx, mut ty) = (1.0f64, 0.0f64);
            while -2.0 * ty < tx * tx {
                tx = math::ln(open01(rng)) / ZIG_NORM_R;
                ty = math::ln(open01(rng));
            }
            return if u < 0.0 {
                tx - ZIG_NORM_R
            } else {
                ZIG_NORM_R - tx
            };
        }
        let f = ZIG_NORM_F[i + 1] + (ZIG_NORM_F[i] - ZIG_NORM_F[i + 1]) * u01(rng);
        if f < math::exp(-x * x / 2.0) {
            return x;
        }
    }
}

/// A `Gamma(shape, 1)` draw (`shape > 0`): Marsaglia & Tsang (2000), with the `u^(1/shape)`
/// boost below 1 (the same method as `rand_distr`'s `Gamma`, on [`standard_normal`] and
/// [`crate::math`]).
pub fn gamma(rng: &mut impl RngCore, shape: f64) -> f64 {
    if shape < 1.0 {
        let g = gamma(rng, shape + 1.0);
        return g * math::powf(open01(rng), 1.0 / shape);
    }
    let d = shape - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = standard_normal(rng);
        let v = 1.0 + c * x;
        if v <= 0.0 {
            continue;
        }
        let v = v * v * v;
        let u = open01(rng);
        let x2 = x * x;
        if u < 1.0 - 0.0331 * x2 * x2 || math::ln(u) < 0.5 * x2 + d * (1.0 - v + math::ln(v)) {
            return d * v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::RngCore;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        assert_eq!(stream(1, "a").next_u64(), stream(1, "a").next_u64());
        assert_ne!(stream(1, "a").next_u64(), stream(1, "b").next_u64());
        assert_ne!(stream(1, "a").next_u64(), stream(2, "a").next_u64());
        assert_ne!(
            substream(1, "a", 0).next_u64(),
            substream(1, "a", 1).next_u64()
        );
    }

    #[test]
    fn normal_and_gamma_moments() {
        let mut rng = stream(3, "test");
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        let tail = xs.iter().filter(|x| x.abs() > 3.0).count() as f64 / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
        assert!((tail - 0.0027).abs() < 0.0006, "{tail}");
        assert!(
            xs.iter().any(|x| x.abs() > ZIG_NORM_R),
            "the tail is reached"
        );
        for shape in [0.3, 1.0, 2.5] {
            let g: Vec<f64> = (0..n).map(|_| gamma(&mut rng, shape)).collect();
            let m = g.iter().sum::<f64>() / n as f64;
            let v = g.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n as f64;
            assert!(g.iter().all(|&x| x >= 0.0));
            assert!((m - shape).abs() < 0.02 * shape.max(1.0), "{shape}: {m}");
            assert!((v - shape).abs() < 0.05 * shape.max(1.0), "{shape}: {v}");
        }
    }
}

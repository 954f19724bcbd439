//! The simulation's one math library: every transcendental of the simulation goes through here.
//!
//! `std`'s `sin`, `cos`, `atan2`, `exp`, `ln`, `tan`, `powf`, `hypot` call the platform's C
//! library, whose last bits differ between hosts (glibc on x86_64 even picks FMA variants at
//! run time). These wrappers call the `libm` crate instead — a pure-Rust port of musl's libm,
//! the library the runtime already uses — so the same inputs give the same bits on x86_64,
//! aarch64 and every other target, and an episode digest is a property of the episode, not of
//! the machine. (`sqrt`, `+ − × ÷`, `floor`, `%`/`rem_euclid`, `abs` and `powi(2)` are exact
//! IEEE operations and stay as they are; Rust never fuses a multiply and an add on its own.)
//!
//! `tests/determinism.rs` pins the episode digests, and CI runs it under `qemu-aarch64` too.

/// sin x.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos x.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// (sin x, cos x), the same bits as [`sin`] and [`cos`] apart, with one argument reduction:
/// musl's `sincos` runs the same kernels on the same reduced argument (its one difference,
/// `k_sin` instead of `x` itself for 2⁻²⁷·√2 ≤ |x| < 2⁻²⁶, rounds to `x`: the cubic term is
/// below half an ulp; test `sin_cos_is_sin_and_cos`).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// tan x.
#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// atan2(y, x) (`y.atan2(x)` in `std`'s notation).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// eˣ.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// ln x.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// xʸ.
#[inline]
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// √(x² + y²) without undue overflow.
#[inline]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// sin x in `f32`.
#[inline]
pub fn sinf(x: f32) -> f32 {
    libm::sinf(x)
}

/// cos x in `f32`.
#[inline]
pub fn cosf(x: f32) -> f32 {
    libm::cosf(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_std_to_an_ulp_or_two() {
        for k in -2000..2000 {
            let x = k as f64 * 0.0137;
            let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(1.0);
            assert!(close(sin(x), x.sin()));
            assert!(close(cos(x), x.cos()));
            assert!(close(atan2(x, 1.3), x.atan2(1.3)));
            assert!(close(exp(x * 0.01), (x * 0.01).exp()));
            assert!(close(hypot(x, 2.0), x.hypot(2.0)));
            if x > 0.0 {
                assert!(close(ln(x), x.ln()));
                assert!(close(powf(x, 1.7), x.powf(1.7)));
            }
            if x.abs() < 1.5 {
                assert!(close(tan(x), x.tan()));
            }
        }
    }

    /// `sin_cos` is `(sin, cos)` bit for bit: every exponent's range (random significands),
    /// the tiny band where `sincos` takes `k_sin`, multiples of π/4 and their neighbours,
    /// huge arguments, and the non-finite ones.
    #[test]
    fn sin_cos_is_sin_and_cos() {
        let mut rng = crate::scenario::rng::stream(13, "test.sin_cos");
        let check = |x: f64| {
            let (s, c) = sin_cos(x);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (sin(x).to_bits(), cos(x).to_bits()),
                "{x:e}"
            );
        };
        for exp in 0..2047u64 {
            for _ in 0..500 {
                let bits = exp << 52 | rand_core::RngCore::next_u64(&mut rng) >> 12;
                check(f64::from_bits(bits));
                check(-f64::from_bits(bits));
            }
        }
        let (lo, hi) = (
            (2f64.powi(-27) * 2f64.sqrt()).to_bits(),
            2f64.powi(-26).to_bits(),
        );
        for _ in 0..1_000_000 {
            check(f64::from_bits(
                lo + rand_core::RngCore::next_u64(&mut rng) % (hi - lo),
            ));
        }
        for k in -4000i32..4000 {
            let x = f64::from(k) * std::f64::consts::FRAC_PI_4;
            for d in -2i64..=2 {
                check(f64::from_bits((x.to_bits() as i64 + d) as u64));
            }
        }
        for x in [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            1e300,
        ] {
            let (s, c) = sin_cos(x);
            assert_eq!(s.is_nan(), sin(x).is_nan());
            assert_eq!(c.is_nan(), cos(x).is_nan());
            if !s.is_nan() {
                check(x);
            }
        }
    }

    /// A few bits pinned, so a change of the math library shows up here before the digests.
    #[test]
    fn pinned_bits() {
        assert_eq!(sin(1.0).to_bits(), 0x3FEA_ED54_8F09_0CEE);
        // One ulp above the correctly rounded e: musl's `exp`, whatever the host's C library says.
        assert_eq!(exp(1.0).to_bits(), 0x4005_BF0A_8B14_576A);
        assert_eq!(exp(1.0).to_bits(), std::f64::consts::E.to_bits() + 1);
    }
}

//! Integer softmax over Q.12 scores: `e_j = exp(s_j − max)` from the exp table (Q0.15).
use super::table::Table;

/// Unnormalised softmax weights and their sum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Softmax {
    /// Σ e_j; ≥ 32767 for a non-empty input (the max scores e⁰), so dividing by it is safe.
    pub sum: i32,
}

/// Replaces each Q.12 score by its Q0.15 weight `exp(s − max)` and returns the sum.
/// Order-independent (max and integer sum), so a permutation of the scores permutes the
/// weights and leaves the sum bit-identical. At most 2^16 weights ≤ 2^15 sum without overflow.
#[inline]
pub fn softmax_q15(scores: &mut [i32], exp: &Table<'_>) -> Softmax {
    let max = scores.iter().copied().max().unwrap_or(0);
    let mut sum: i32 = 0;
    for s in scores.iter_mut() {
        *s = exp.exp(s.saturating_sub(max));
        sum = sum.saturating_add(*s);
    }
    Softmax { sum }
}

/// `round(a / b)` (half up) for `b > 0`; `b ≤ 0` reads as 1.
///
/// `floor((2a + b) / 2b)`. Attention's divisions (|a| < 2³⁷, b < 2²¹) take a path of two
/// 32-bit divisions — long division in 10-bit and 32-bit digits — instead of a 64-bit one,
/// which 32-bit cores run in software (`__aeabi_ldivmod`, ~150 instructions on the M4). Same
/// result for every input (proptest against the 64-bit formula); other inputs take that one.
#[inline]
pub fn div_round(a: i64, b: i64) -> i64 {
    let b = b.max(1);
    let (n, d) = (2 * a + b, 2 * b);
    let na = n.unsigned_abs();
    if d < 1 << 22 && na < 1 << 42 {
        let d = d as u32;
        let (hi, lo) = ((na >> 10) as u32, (na & 0x3ff) as u32); // hi < 2^32
        let (q1, r1) = (hi / d, hi % d);
        let t = (r1 << 10) | lo; // r1 < 2^22: fits
        let (q2, r2) = (t / d, t % d);
        let q = (i64::from(q1) << 10) + i64::from(q2); // floor(|n| / d)
        return if n >= 0 {
            q
        } else if r2 == 0 {
            -q
        } else {
            -q - 1
        };
    }
    n.div_euclid(d)
}

#[cfg(test)]
mod tests {
    use super::div_round;
    use proptest::prelude::*;

    fn reference(a: i64, b: i64) -> i64 {
        let b = b.max(1);
        (2 * a + b).div_euclid(2 * b)
    }

    proptest! {
        #[test]
        fn div_round_is_the_64_bit_formula(a in -(1i64 << 45)..(1i64 << 45), b in -4i64..(1 << 23)) {
            prop_assert_eq!(div_round(a, b), reference(a, b));
        }
    }

    #[test]
    fn div_round_edges() {
        for b in [
            1i64,
            2,
            3,
            32767,
            32768,
            (1 << 21) - 1,
            1 << 21,
            (1 << 22) - 1,
            0,
            -5,
        ] {
            for a in [
                0i64,
                1,
                -1,
                b / 2,
                -(b / 2),
                b,
                -b,
                (1 << 36) - 1,
                -(1 << 36),
                (1 << 41),
                -(1 << 41),
                (1 << 44),
                -(1 << 44),
            ] {
                assert_eq!(div_round(a, b), reference(a, b), "a {a} b {b}");
            }
        }
    }
}

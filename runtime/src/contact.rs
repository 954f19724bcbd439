//! The contact rule of a disc swept along a segment against a wall cell, once for both of its
//! users: the simulator's world moves robots by it in `f64` (`Grid::disc_contact` of the
//! host), and the wall shield predicts a move by it in `f32` ([`crate::shield`]). One rule in
//! two precisions, so that the shield and the world can disagree only by rounding.
//!
//! A disc of radius `r` centred at `a + t·d` meets the axis-aligned square `(x0, y0, x1, y1)`
//! exactly when its centre is inside the square grown by `r`: the union of two grown slabs and
//! four corner discs, a convex set, so the line meets it in one open interval `(lo, hi)` — the
//! smallest entry and the largest exit of the six pieces. The move `t ∈ [0, 1)` makes contact
//! at `lo` when `0 ≤ lo < 1`; a disc that already overlaps the square (`lo < 0 < hi`) makes
//! contact at 0 only when the move goes deeper (`lo + hi > 0`, the centre of the interval
//! ahead), so a robot touching a wall may always back away from it.
use core::ops::{Add, Div, Mul, Neg, Sub};

/// The float types the rule runs in (`f32` on the robot, `f64` in the simulator). Sealed: the
/// rule's exactness argument is about IEEE-754 binary floats.
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + private::Sealed
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// +∞.
    const INFINITY: Self;
    /// −∞.
    const NEG_INFINITY: Self;
    /// The IEEE minimum (the other operand when one is NaN).
    fn min(self, other: Self) -> Self;
    /// The IEEE maximum (the other operand when one is NaN).
    fn max(self, other: Self) -> Self;
    /// The correctly rounded square root (`libm`'s, the same bits as the instruction's).
    fn sqrt(self) -> Self;
}

mod private {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// `Real` for a float type whose square root is `libm::$sqrt`.
macro_rules! real {
    ($t:ty, $sqrt:ident) => {
        impl Real for $t {
            const ZERO: $t = 0.0;
            const ONE: $t = 1.0;
            const INFINITY: $t = <$t>::INFINITY;
            const NEG_INFINITY: $t = <$t>::NEG_INFINITY;
            #[inline]
            fn min(self, other: $t) -> $t {
                <$t>::min(self, other)
            }
            #[inline]
            fn max(self, other: $t) -> $t {
                <$t>::max(self, other)
            }
            #[inline]
            fn sqrt(self) -> $t {
                libm::$sqrt(self)
            }
        }
    };
}
real!(f32, sqrtf);
real!(f64, sqrt);

/// The contact time `t ∈ [0, 1)` of a disc of radius `r` centred at `a + t·d` with the square
/// `sq = (x0, y0, x1, y1)`, under the rule of the module docs; `None` when the move is clear
/// of it (or any input is NaN).
#[inline]
pub fn disc_square_contact<T: Real>(a: (T, T), d: (T, T), sq: (T, T, T, T), r: T) -> Option<T> {
    let (x0, y0, x1, y1) = sq;
    let (mut lo, mut hi) = (T::INFINITY, T::NEG_INFINITY);
    let mut add = |iv: Option<(T, T)>| {
        if let Some((l, h)) = iv {
            lo = lo.min(l);
            hi = hi.max(h);
        }
    };
    add(box_interval(a, d, (x0 - r, y0, x1 + r, y1)));
    add(box_interval(a, d, (x0, y0 - r, x1, y1 + r)));
    for corner in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
        add(disc_interval(a, d, corner, r));
    }
    if !(lo < hi) || hi <= T::ZERO || lo >= T::ONE {
        return None;
    }
    if lo >= T::ZERO {
        return Some(lo);
    }
    (lo + hi > T::ZERO).then_some(T::ZERO)
}

/// The open interval of `t` with `a + t·d` strictly inside the box `(x0, y0, x1, y1)`.
#[inline]
fn box_interval<T: Real>(a: (T, T), d: (T, T), b: (T, T, T, T)) -> Option<(T, T)> {
    let (mut lo, mut hi) = (T::NEG_INFINITY, T::INFINITY);
    for (p, v, l, h) in [(a.0, d.0, b.0, b.2), (a.1, d.1, b.1, b.3)] {
        if v == T::ZERO {
            if !(p > l && p < h) {
                return None;
            }
        } else {
            let (t1, t2) = ((l - p) / v, (h - p) / v);
            lo = lo.max(t1.min(t2));
            hi = hi.min(t1.max(t2));
        }
    }
    (lo < hi).then_some((lo, hi))
}

/// The open interval of `t` with `a + t·d` strictly inside the disc of radius `r` around `c`.
#[inline]
fn disc_interval<T: Real>(a: (T, T), d: (T, T), c: (T, T), r: T) -> Option<(T, T)> {
    let f = (a.0 - c.0, a.1 - c.1);
    let qa = d.0 * d.0 + d.1 * d.1;
    let qb = f.0 * d.0 + f.1 * d.1;
    let qc = f.0 * f.0 + f.1 * f.1 - r * r;
    let disc = qb * qb - qa * qc;
    if !(qa > T::ZERO && disc > T::ZERO) {
        return None;
    }
    let s = disc.sqrt();
    Some(((-qb - s) / qa, (-qb + s) / qa))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-worked cases on the unit square grown by 0.5, in both precisions.
    #[test]
    fn hand_worked() {
        fn check<T: Real + core::fmt::Debug + From<f32>>() {
            let v = |x: f32| T::from(x);
            let sq = (v(0.0), v(0.0), v(1.0), v(1.0));
            let r = v(0.5);
            // Head-on from the left: the grown face x = −0.5 at t = 0.5 of a 2 m move.
            let hit = disc_square_contact((v(-1.5), v(0.5)), (v(2.0), v(0.0)), sq, r);
            assert_eq!(hit, Some(v(0.5)));
            // Parallel, passing 0.5 above the grown top face: clear.
            let miss = disc_square_contact((v(-1.5), v(2.0)), (v(3.0), v(0.0)), sq, r);
            assert_eq!(miss, None);
            // Towards the corner (0, 0) along the diagonal: the corner disc at distance 0.5.
            let s = v(core::f32::consts::FRAC_1_SQRT_2);
            let a = (v(-1.0), v(-1.0));
            let t = disc_square_contact(a, (s, s), sq, r).unwrap();
            let want = v(2.0f32.sqrt() - 0.5);
            assert!((t - want).max(want - t) < v(1e-6), "{t:?}");
            // Short of the square: clear.
            assert_eq!(
                disc_square_contact((v(-1.5), v(0.5)), (v(0.9), v(0.0)), sq, r),
                None
            );
            // Overlapping already: moving deeper is contact at 0, backing away is clear.
            let inside = (v(-0.25), v(0.5));
            assert_eq!(
                disc_square_contact(inside, (v(0.1), v(0.0)), sq, r),
                Some(v(0.0))
            );
            assert_eq!(disc_square_contact(inside, (v(-0.1), v(0.0)), sq, r), None);
            // NaN is never contact.
            let nan = v(f32::NAN);
            assert_eq!(
                disc_square_contact((nan, v(0.5)), (v(1.0), v(0.0)), sq, r),
                None
            );
        }
        check::<f32>();
        check::<f64>();
    }
}

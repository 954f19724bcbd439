//! Multi-head dot-product attention of one query over keys (both 12-bit, in i16:
//! [`super::QK_MAX`]) and int16 values.
use super::super::arch::{D, HEADS, HEAD_DIM};
use super::linear::Requant;
use super::sat_i32;
use super::softmax::div_round;
use super::table::Table;

/// One token's projected key (12-bit, in i16) and value (int16).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kv {
    /// Key row (|k| ≤ [`super::QK_MAX`]).
    pub k: [i16; D],
    /// Value row (int16).
    pub v: [i16; D],
}

impl Default for Kv {
    fn default() -> Self {
        Kv {
            k: [0; D],
            v: [0; D],
        }
    }
}

/// `q · k` over one head; for entries within ±[`super::QK_MAX`] every partial sum stays
/// below 2^26 (wrapping, defined, if a caller broke that bound).
#[inline]
fn dot(a: &[i16], b: &[i16]) -> i32 {
    let mut acc: i32 = 0;
    for (x, y) in a.iter().zip(b) {
        acc = acc.wrapping_add(i32::from(*x).wrapping_mul(i32::from(*y)));
    }
    acc
}

/// For each head h: scores `s_j = requant(q_h · k_jh)` in Q.12 (the multiplier folds
/// `s_q·s_k/√HEAD_DIM·2^12`), weights `e_j = exp(s_j − max)` (Q0.15, table), output
/// `o_h = round(Σ_j e_j v_jh / Σ_j e_j)` — a convex combination, so it stays at the values'
/// scale and in int16 range.
///
/// `tokens` are the live tokens only — that *is* the mask, and it is why the kernel takes an
/// iterator (the dummy token is chained after the humans without a `H + 1` array). Two passes
/// (max, then weights) recompute the 16-wide dot products instead of keeping a score buffer.
/// Every sum is an exact integer sum and the max is order-free, so permuting the tokens gives
/// the same bits. With no tokens the output is zero.
#[inline]
pub fn attention<'t, I>(
    q: &[i16; D],
    tokens: I,
    score: Requant,
    exp: &Table<'_>,
    out: &mut [i16; D],
) where
    I: Iterator<Item = &'t Kv> + Clone,
{
    for ((qh, oh), h) in q
        .chunks_exact(HEAD_DIM)
        .zip(out.chunks_exact_mut(HEAD_DIM))
        .zip(0..HEADS)
    {
        let lo = h * HEAD_DIM;
        let s = |t: &Kv| sat_i32(score.apply(dot(qh, t.k.get(lo..lo + HEAD_DIM).unwrap_or(&[]))));
        let max = tokens.clone().map(s).max().unwrap_or(0);
        let mut sum: i64 = 0;
        let mut acc = [0i64; HEAD_DIM];
        for t in tokens.clone() {
            let e = i64::from(exp.exp(s(t).saturating_sub(max)));
            sum += e;
            for (a, v) in acc
                .iter_mut()
                .zip(t.v.get(lo..lo + HEAD_DIM).unwrap_or(&[]))
            {
                *a += e * i64::from(*v);
            }
        }
        for (o, a) in oh.iter_mut().zip(acc) {
            *o = div_round(a, sum).clamp(-32768, 32767) as i16;
        }
    }
}

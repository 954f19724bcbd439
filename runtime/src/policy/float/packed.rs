//! The f32 reference's dense layers on a host, from a second copy of each weight matrix laid
//! out for wide vectors — with [`super::dot_f32`]'s order kept, so the same bits.
//!
//! [`super::dot_f32`] gives each row eight partial sums (lane j sums columns j, j + 8, …),
//! folds them pairwise and adds the tail columns in order. The row kernel computes one row at a
//! time and must fold its lanes horizontally. Here the rows lie in the vector lanes instead:
//!
//! * **Layout** ([`pack`]): rows in blocks of [`BLOCK`] (the last padded with zero rows); per
//!   block, column by column, the block's weights: `p[(blk·cols + c)·16 + r] = W[16·blk + r][c]`.
//! * **Kernel** (AVX-512F, sixteen rows per vector; AVX2, the two halves of a block): per block
//!   eight accumulators, accumulator j summing columns j, j + 8, … of all sixteen rows — lane r
//!   of accumulator j *is* row r's `dot_f32` lane j. Product then sum, never fused (as Rust
//!   compiles `dot_f32`); then `((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7))`, the tail
//!   columns in order, and the bias in front (`b + s`), all lane-wise. Every row sees
//!   `dot_f32`'s operations in `dot_f32`'s order; only which row sits where changed.
//!
//! The trainer's rollout runs every robot-step of every world through these layers; it makes
//! the copy once per update ([`FloatWeights::host_packed`]). Elsewhere (no such CPU, not
//! x86-64) [`HostF32`] carries no copy and the row kernel runs.
use super::{FloatWeights, Gru, Linear, Mha, Store};
use std::vec;
use std::vec::Vec;

/// Rows per block of the packed layout (one AVX-512 vector of f32).
pub const BLOCK: usize = 16;

/// `w` (row-major, `cols` wide) in the packed layout; rows padded to whole blocks with zeros.
pub fn pack(w: &[f32], cols: usize) -> Vec<f32> {
    let cols = cols.max(1);
    let rows = w.len() / cols;
    let blocks = rows.div_ceil(BLOCK);
    let mut p = vec![0.0f32; blocks * cols * BLOCK];
    for (r, row) in w.chunks_exact(cols).enumerate() {
        let (blk, lane) = (r / BLOCK, r % BLOCK);
        for (c, v) in row.iter().enumerate() {
            if let Some(slot) = p.get_mut((blk * cols + c) * BLOCK + lane) {
                *slot = *v;
            }
        }
    }
    p
}

/// Whether this CPU runs the packed kernel (AVX-512F or AVX2 on x86-64).
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f") || std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// A host tensor: its values and, for a weight matrix on a CPU with the kernel, the packed copy.
#[derive(Clone, Debug, PartialEq)]
pub struct HostF32 {
    values: Vec<f32>,
    packed: Vec<f32>,
}

impl HostF32 {
    /// A weight matrix `cols` wide, packed where the CPU has the kernel.
    pub fn matrix(values: Vec<f32>, cols: usize) -> HostF32 {
        let packed = if available() {
            pack(&values, cols)
        } else {
            Vec::new()
        };
        HostF32 { values, packed }
    }

    /// A tensor without a packed copy (biases, the dummy token).
    pub fn plain(values: Vec<f32>) -> HostF32 {
        HostF32 {
            values,
            packed: Vec::new(),
        }
    }
}

impl AsRef<[f32]> for HostF32 {
    fn as_ref(&self) -> &[f32] {
        &self.values
    }
}

impl Store for HostF32 {
    #[inline]
    fn packed(&self) -> Option<&[f32]> {
        (!self.packed.is_empty()).then_some(&self.packed[..])
    }
}

fn linear(l: Linear<Vec<f32>>) -> Linear<HostF32> {
    Linear {
        rows: l.rows,
        cols: l.cols,
        w: HostF32::matrix(l.w, l.cols),
        b: HostF32::plain(l.b),
    }
}

fn mha(m: Mha<Vec<f32>>) -> Mha<HostF32> {
    Mha {
        wq: linear(m.wq),
        wk: linear(m.wk),
        wv: linear(m.wv),
        wo: linear(m.wo),
    }
}

fn gru(g: Gru<Vec<f32>>) -> Gru<HostF32> {
    Gru {
        input: g.input,
        w_ih: HostF32::matrix(g.w_ih, g.input),
        w_hh: HostF32::matrix(g.w_hh, super::D),
        b_ih: HostF32::plain(g.b_ih),
        b_hh: HostF32::plain(g.b_hh),
    }
}

impl FloatWeights<Vec<f32>> {
    /// The same weights with every matrix's packed copy (where the CPU has the kernel): the
    /// same outputs bit for bit, computed faster.
    pub fn host_packed(self) -> FloatWeights<HostF32> {
        let [e0, e1] = self.ego_mlp;
        let [h0, h1] = self.human_mlp;
        FloatWeights {
            obs: self.obs,
            norm: self.norm,
            ego_mlp: [linear(e0), linear(e1)],
            human_mlp: [linear(h0), linear(h1)],
            dummy_token: HostF32::plain(self.dummy_token),
            cross_attn: mha(self.cross_attn),
            gru_ego: gru(self.gru_ego),
            team_attn: mha(self.team_attn),
            gru_int: gru(self.gru_int),
            head_speed: linear(self.head_speed),
            head_turn: linear(self.head_turn),
        }
    }
}

/// `y_o = b_o + dot_f32(W_o, x)` from the packed copy `p` of a `rows × cols` matrix; `None`
/// (the caller runs the row kernel) without the CPU feature or for a copy of the wrong size.
/// Returns the outputs written: as the row kernel, `min(|y|, rows, |b|)`.
#[inline]
pub(super) fn affine(
    p: &[f32],
    rows: usize,
    cols: usize,
    b: &[f32],
    x: &[f32],
    y: &mut [f32],
) -> Option<usize> {
    let out = y.len().min(rows).min(b.len());
    if cols == 0 || p.len() != rows.div_ceil(BLOCK) * cols * BLOCK {
        return None;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F; `p` holds every block (checked above), `x` is read
            // below `min(cols, |x|)`, `b` and `y` below `out`.
            unsafe { x86::avx512(p, cols, b, x, y, out) };
            return Some(out);
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: as above, with AVX2.
            unsafe { x86::avx2(p, cols, b, x, y, out) };
            return Some(out);
        }
    }
    let _ = (x, out);
    None
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::BLOCK;
    use core::arch::x86_64::*;

    /// Sixteen rows per vector. Safety: AVX-512F; `p` holds `⌈out/16⌉` blocks of `cols`
    /// columns; `b` and `y` at least `out` long.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn avx512(
        p: &[f32],
        cols: usize,
        b: &[f32],
        x: &[f32],
        y: &mut [f32],
        out: usize,
    ) {
        let n = cols.min(x.len());
        let full = n - n % 8;
        for r0 in (0..out).step_by(BLOCK) {
            let base = p.as_ptr().add(r0 * cols);
            let col = |c: usize| _mm512_loadu_ps(base.add(c * BLOCK));
            let xs = |c: usize| _mm512_set1_ps(*x.get_unchecked(c));
            let mut a = [_mm512_setzero_ps(); 8];
            for c in (0..full).step_by(8) {
                for (j, acc) in a.iter_mut().enumerate() {
                    *acc = _mm512_add_ps(*acc, _mm512_mul_ps(col(c + j), xs(c + j)));
                }
            }
            let add = |u, v| _mm512_add_ps(u, v);
            let mut s = add(
                add(add(a[0], a[4]), add(a[2], a[6])),
                add(add(a[1], a[5]), add(a[3], a[7])),
            );
            for c in full..n {
                s = _mm512_add_ps(s, _mm512_mul_ps(col(c), xs(c)));
            }
            let k = (out - r0).min(BLOCK);
            let mask: __mmask16 = if k == BLOCK { 0xFFFF } else { (1u16 << k) - 1 };
            let bias = _mm512_maskz_loadu_ps(mask, b.as_ptr().add(r0));
            _mm512_mask_storeu_ps(y.as_mut_ptr().add(r0), mask, _mm512_add_ps(bias, s));
        }
    }

    /// Eight rows per vector, the two halves of each block. Safety: AVX2; as [`avx512`].
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn avx2(
        p: &[f32],
        cols: usize,
        b: &[f32],
        x: &[f32],
        y: &mut [f32],
        out: usize,
    ) {
        const HALF: usize = BLOCK / 2;
        let n = cols.min(x.len());
        let full = n - n % 8;
        for r0 in (0..out).step_by(HALF) {
            let (blk, half) = (r0 / BLOCK, (r0 % BLOCK) / HALF);
            let base = p.as_ptr().add(blk * cols * BLOCK + half * HALF);
            let col = |c: usize| _mm256_loadu_ps(base.add(c * BLOCK));
            let xs = |c: usize| _mm256_set1_ps(*x.get_unchecked(c));
            let mut a = [_mm256_setzero_ps(); 8];
            for c in (0..full).step_by(8) {
                for (j, acc) in a.iter_mut().enumerate() {
                    *acc = _mm256_add_ps(*acc, _mm256_mul_ps(col(c + j), xs(c + j)));
                }
            }
            let add = |u, v| _mm256_add_ps(u, v);
            let mut s = add(
                add(add(a[0], a[4]), add(a[2], a[6])),
                add(add(a[1], a[5]), add(a[3], a[7])),
            );
            for c in full..n {
                s = _mm256_add_ps(s, _mm256_mul_ps(col(c), xs(c)));
            }
            let mut lanes = [0.0f32; HALF];
            _mm256_storeu_ps(lanes.as_mut_ptr(), s);
            let k = (out - r0).min(HALF);
            for (i, v) in lanes.iter().enumerate().take(k) {
                *y.get_unchecked_mut(r0 + i) = *b.get_unchecked(r0 + i) + v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::float::{affine_f32, FloatPolicy};
    use crate::policy::synth;
    use proptest::prelude::*;

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The row kernel (no packed copy) and the packed one, on the same layer and input; on
    /// an AVX-512 CPU also the AVX2 kernel (which the dispatcher would not pick there), whose
    /// output must equal the others'.
    fn both(w: &[f32], cols: usize, b: &[f32], x: &[f32], ylen: usize) -> (Vec<f32>, Vec<f32>) {
        let (mut want, mut got) = (vec![7.0f32; ylen], vec![7.0f32; ylen]);
        let p = pack(w, cols);
        let n1 = affine_f32(w, None, cols, b, x, &mut want);
        let n2 = affine_f32(w, Some(&p), cols, b, x, &mut got);
        assert_eq!(n1, n2);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let mut y2 = vec![7.0f32; ylen];
            let out = ylen.min(w.len() / cols).min(b.len());
            // SAFETY: AVX2 checked; `p` is the packed copy of `w`, `out` bounds `b` and `y2`.
            unsafe { x86::avx2(&p, cols, b, x, &mut y2, out) };
            assert_eq!(bits(&y2), bits(&want), "the AVX2 kernel");
        }
        (want, got)
    }

    proptest! {
        /// Same bits as the row kernel: any shape (rows not a multiple of 16, columns not a
        /// multiple of 8, fewer than 8), inputs shorter than a row, outputs or biases shorter
        /// than the layer, values across many magnitudes (so rounding order shows).
        #[test]
        fn packed_affine_equals_the_row_kernel(
            rows in 1usize..70, cols in 1usize..150, xcut in 0usize..12, ycut in 0usize..20,
            bcut in 0usize..3, seed in any::<u64>(),
        ) {
            let mut s = seed | 1;
            let mut next = || {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                let m = (s >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
                m * [1e-3f32, 1.0, 1e3][(s % 3) as usize]
            };
            let w: Vec<f32> = (0..rows * cols).map(|_| next()).collect();
            let b: Vec<f32> = (0..rows.saturating_sub(bcut)).map(|_| next()).collect();
            let x: Vec<f32> = (0..cols.saturating_sub(xcut)).map(|_| next()).collect();
            let (want, got) = both(&w, cols, &b, &x, rows.saturating_sub(ycut));
            prop_assert_eq!(bits(&want), bits(&got));
        }
    }

    /// Non-finite values propagate alike (NaN and infinities in weights and inputs).
    #[test]
    fn non_finite_values_propagate_alike() {
        let (rows, cols) = (20, 19);
        let mut w: Vec<f32> = (0..rows * cols).map(|i| (i as f32 * 0.37).sin()).collect();
        w[5] = f32::NAN;
        w[cols * 17 + 3] = f32::INFINITY;
        let b = vec![0.5f32; rows];
        let mut x: Vec<f32> = (0..cols).map(|i| i as f32 - 9.0).collect();
        x[11] = f32::NEG_INFINITY;
        let (want, got) = both(&w, cols, &b, &x, rows);
        assert_eq!(bits(&want), bits(&got));
    }

    fn observe<T: Store>(
        ps: &mut [FloatPolicy<'_, T>],
        step: &crate::policy::export::RecordedStep,
    ) -> Vec<crate::policy::float::FloatMessage> {
        ps.iter_mut()
            .zip(&step.frames)
            .map(|(p, f)| p.observe(f, &step.prior))
            .collect()
    }

    /// A whole policy on host-packed weights gives the same messages and logits bit for bit
    /// as on the plain ones, over synthetic episodes in both observation modes.
    #[test]
    fn host_packed_weights_give_the_same_logits() {
        use crate::policy::arch::Obs;
        for obs in [Obs::Belief, Obs::Paper] {
            let plain = synth::random_weights_obs(3, obs);
            let host = plain.clone().host_packed();
            assert_eq!(host.gru_ego.w_ih.packed().is_some(), available());
            let ep = synth::episode(11, 4, 12, 60);
            let mut a: Vec<_> = (0..4).map(|_| FloatPolicy::new(&plain)).collect();
            let mut b: Vec<_> = (0..4).map(|_| FloatPolicy::new(&host)).collect();
            let mut acted = 0;
            for step in &ep {
                let (ma, mb) = (observe(&mut a, step), observe(&mut b, step));
                for (x, y) in ma.iter().zip(&mb) {
                    assert_eq!(bits(&x.h_ego), bits(&y.h_ego), "{obs:?}");
                }
                for (p, q) in a.iter_mut().zip(b.iter_mut()) {
                    let (la, lb) = (p.act(&ma).unwrap(), q.act(&mb).unwrap());
                    assert_eq!(bits(&la.speed), bits(&lb.speed), "{obs:?}");
                    assert_eq!(bits(&la.turn), bits(&lb.turn), "{obs:?}");
                    acted += 1;
                }
            }
            assert_eq!(acted, 4 * 60);
        }
    }
}

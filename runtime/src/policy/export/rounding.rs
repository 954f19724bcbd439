//! Error-compensating weight rounding (GPTQ: Frantar et al., "GPTQ: Accurate Post-Training
//! Quantization for Generative Pre-trained Transformers", ICLR 2023, §3).
//!
//! Rounding each weight to its nearest int8 step (what the exporter did before) minimises
//! every weight's own error but lets a layer's output errors add up. Given the second moments
//! `H = E[x xᵀ]` of the layer's input over the calibration set, GPTQ rounds one column at a
//! time and moves each rounding error onto the columns not yet rounded, in the direction
//! `H⁻¹` says hurts the output least: it minimises `E‖(W − Q) x‖²` column by column instead of
//! `‖W − Q‖²`. The grid is the same (int8, per-row scale `max|w_row| / 127`), so the blob's
//! format and the integer kernels do not change; only which grid point each weight takes.
//!
//! Measured on the from-scratch policy (`weights/runs/marl-scratch-credit-lr3e5`, u1354,
//! 12 024 held-out robot-steps): the float reference with only its weights rounded agrees with
//! the unrounded one on 98.57 % of greedy actions by nearest rounding, 99.51 % by this.
//!
//! Deterministic: f64 arithmetic in a fixed order and nalgebra's Cholesky (its square roots
//! are libm's, `libm-force`), so the same calibration gives the same bytes on every host.
use super::super::arch::LayerInput;
use nalgebra::DMatrix;
use std::vec;
use std::vec::Vec;

/// Dampening added to `H`'s diagonal, as a fraction of its mean (the GPTQ paper's 1 %): keeps
/// `H` invertible when inputs are collinear or a ReLU unit never fires.
pub const DAMP: f64 = 0.01;

/// Second moments of one layer's input over the calibration set: `Σ x xᵀ` and the count.
#[derive(Clone, Debug, PartialEq)]
pub struct Moments {
    /// Vectors added.
    pub n: u64,
    /// The vector's length.
    pub width: usize,
    /// `Σ x xᵀ`, row-major `width × width` (the lower triangle is filled at the end).
    xx: Vec<f64>,
}

impl Moments {
    /// No vectors yet, for input `l`.
    pub fn new(l: LayerInput) -> Self {
        let w = l.width();
        Moments {
            n: 0,
            width: w,
            xx: vec![0.0; w * w],
        }
    }

    /// Adds `x x ᵀ` (upper triangle; entries past `width` are ignored, missing ones are 0).
    pub fn add(&mut self, x: &[f32]) {
        let w = self.width;
        let x = x.get(..w.min(x.len())).unwrap_or(&[]);
        for (i, xi) in x.iter().enumerate() {
            let xi = f64::from(*xi);
            if xi == 0.0 {
                continue; // ReLU outputs: most of a hidden layer's entries
            }
            let row = self.xx.get_mut(i * w..(i + 1) * w).unwrap_or(&mut []);
            for (h, xj) in row.iter_mut().zip(x).skip(i) {
                *h += xi * f64::from(*xj);
            }
        }
        self.n += 1;
    }

    /// `E[x xᵀ]` as a full symmetric matrix (zero if nothing was added).
    fn mean(&self) -> DMatrix<f64> {
        let w = self.width;
        let k = if self.n == 0 {
            0.0
        } else {
            1.0 / self.n as f64
        };
        DMatrix::from_fn(w, w, |i, j| {
            let (a, b) = if i <= j { (i, j) } else { (j, i) };
            self.xx.get(a * w + b).copied().unwrap_or(0.0) * k
        })
    }
}

/// One layer's int8 weights, row-major, with each row's scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Rounded {
    /// `rows × cols` int8 values.
    pub q: Vec<i8>,
    /// Per-row scale: weight ≈ `q · scale`.
    pub scale: Vec<f64>,
}

/// Rounds `w` (`cols` wide, row-major) to int8 with per-row scales `max|w_row| / 127`:
/// error-compensating against `m` (GPTQ), or to nearest where `m` has no data.
pub fn round_rows(w: &[f32], cols: usize, m: &Moments) -> Rounded {
    let u = compensation(m, cols);
    let rows = w.len().checked_div(cols).unwrap_or(0);
    let mut out = Rounded {
        q: Vec::with_capacity(rows * cols),
        scale: Vec::with_capacity(rows),
    };
    let mut r = vec![0.0f64; cols];
    for row in w.chunks_exact(cols.max(1)) {
        let amax = row.iter().fold(0.0f64, |a, v| a.max(f64::from(v.abs())));
        let s = if amax > 0.0 { amax / 127.0 } else { 1.0 };
        for (d, v) in r.iter_mut().zip(row) {
            *d = f64::from(*v);
        }
        for j in 0..cols {
            let x = r.get(j).copied().unwrap_or(0.0);
            let q = libm::round(x / s).clamp(-127.0, 127.0);
            out.q.push(q as i8);
            if let Some(u) = &u {
                // Spread this column's error over the columns still to round.
                let e = (x - q * s) / u.get((j, j)).copied().unwrap_or(1.0);
                for (k, rk) in r.iter_mut().enumerate().skip(j + 1) {
                    *rk -= e * u.get((j, k)).copied().unwrap_or(0.0);
                }
            }
        }
        out.scale.push(s);
    }
    out
}

/// The upper Cholesky factor `U` of `(H + λI)⁻¹` (`H⁻¹ = Uᵀ U`), the GPTQ update's
/// coefficients; `None` without calibration data or if `H` is not positive definite even
/// after dampening (the caller then rounds to nearest).
fn compensation(m: &Moments, cols: usize) -> Option<DMatrix<f64>> {
    if m.n == 0 || m.width != cols || cols == 0 {
        return None;
    }
    let mut h = m.mean();
    let mean_diag = h.diagonal().sum() / cols as f64;
    if !(mean_diag > 0.0) || !mean_diag.is_finite() {
        return None;
    }
    for i in 0..cols {
        if let Some(d) = h.get_mut((i, i)) {
            // An input that is always zero carries no error signal: give it the mean weight
            // so the factorisation stays defined (its weights' rounding affects nothing).
            if *d <= 0.0 {
                *d = mean_diag;
            }
            *d += DAMP * mean_diag;
        }
    }
    let hinv = h.cholesky()?.inverse();
    Some(hinv.cholesky()?.l().transpose())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(s: &mut u64) -> f32 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    /// Mean squared output error of `q` against `w` over inputs `xs`.
    fn out_err(w: &[f32], r: &Rounded, cols: usize, xs: &[Vec<f32>]) -> f64 {
        let mut e = 0.0;
        for x in xs {
            for (i, row) in w.chunks_exact(cols).enumerate() {
                let y: f64 = row.iter().zip(x).map(|(a, b)| f64::from(*a * *b)).sum();
                let yq: f64 = r.q[i * cols..(i + 1) * cols]
                    .iter()
                    .zip(x)
                    .map(|(a, b)| f64::from(*a) * r.scale[i] * f64::from(*b))
                    .sum();
                e += (y - yq) * (y - yq);
            }
        }
        e / xs.len() as f64
    }

    /// Correlated inputs (what hidden layers produce): GPTQ's output error is well below
    /// nearest rounding's on held-out inputs, on the same grid.
    #[test]
    fn compensation_beats_nearest_rounding_on_correlated_inputs() {
        let cols = 64usize;
        let mut s = 7u64;
        let w: Vec<f32> = (0..32 * cols).map(|_| lcg(&mut s)).collect();
        let input = |s: &mut u64| -> Vec<f32> {
            let base: Vec<f32> = (0..4).map(|_| lcg(s)).collect();
            (0..cols).map(|i| base[i % 4] + 0.1 * lcg(s)).collect()
        };
        let mut m = Moments::new(LayerInput::Ego1);
        for _ in 0..2000 {
            m.add(&input(&mut s));
        }
        let held: Vec<Vec<f32>> = (0..500).map(|_| input(&mut s)).collect();
        let g = round_rows(&w, cols, &m);
        let n = round_rows(&w, cols, &Moments::new(LayerInput::Ego1));
        assert_eq!(g.scale, n.scale, "same grid");
        let (eg, en) = (out_err(&w, &g, cols, &held), out_err(&w, &n, cols, &held));
        assert!(eg < 0.5 * en, "gptq {eg} vs nearest {en}");
    }

    /// Without data it is round-to-nearest, value for value.
    #[test]
    fn without_data_it_rounds_to_nearest() {
        let mut s = 3u64;
        let w: Vec<f32> = (0..8 * 10).map(|_| lcg(&mut s)).collect();
        let r = round_rows(&w, 10, &Moments::new(LayerInput::HumIn));
        for (row, (q, sc)) in w.chunks_exact(10).zip(r.q.chunks_exact(10).zip(&r.scale)) {
            let amax = row.iter().fold(0f32, |a, v| a.max(v.abs()));
            assert_eq!(*sc, f64::from(amax) / 127.0);
            for (v, q) in row.iter().zip(q) {
                assert_eq!(*q as f64, libm::round(f64::from(*v) / sc));
            }
        }
    }

    /// Hostile statistics (a never-firing input, huge values) still give valid int8 rows.
    #[test]
    fn degenerate_moments_stay_on_the_grid() {
        let cols = D_TEST;
        let mut m = Moments::new(LayerInput::Ego1);
        let mut x = vec![0.0f32; cols];
        x[3] = 1e30;
        m.add(&x);
        let w = vec![0.5f32; 4 * cols];
        let r = round_rows(&w, cols, &m);
        assert_eq!(r.q.len(), 4 * cols);
        assert!(r.q.iter().all(|q| (-127..=127).contains(q)));
    }
    const D_TEST: usize = super::super::super::arch::D;
}

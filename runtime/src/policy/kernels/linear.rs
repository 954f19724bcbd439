//! Dense layer: int8 weights × int8/int16 activations → int32 accumulator → one requant.
use crate::q::Q15;
use serde::{Deserialize, Serialize};

/// A fixed-point multiplier: `x ↦ round(x · m / 2^(shift − 15))`, i.e. `m`'s bits over
/// `2^shift`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Requant {
    /// Q0.15 multiplier in `[0, 1)` (normalised to `[½, 1)` by the writer); the kernels read
    /// its bits.
    pub m: Q15,
    /// Total right shift of `acc · m.to_bits()`, `1..=62`.
    pub shift: u8,
}

impl Requant {
    /// What the blob parser requires.
    pub const fn is_valid(self) -> bool {
        self.m.to_bits() >= 0 && self.shift >= 1 && self.shift <= 62
    }

    /// Applies the multiplier with round-half-up.
    #[inline]
    pub fn apply(self, acc: i32) -> i64 {
        rescale(acc, self.m.to_bits(), self.shift)
    }

    /// The multiplier as a real number (host tooling and tests only).
    pub fn real(self) -> f64 {
        f64::from(self.m.to_bits()) / libm::pow(2.0, f64::from(self.shift))
    }

    /// The closest `Requant` to a positive real multiplier (host tooling). Multipliers too
    /// large for a shift of 1 saturate; zero or negative gives `m = 0`.
    pub fn from_real(x: f64) -> Requant {
        if !(x > 0.0) || !x.is_finite() {
            return Requant {
                m: Q15::ZERO,
                shift: 15,
            };
        }
        let mut shift: i32 = 15;
        let mut v = x * 32768.0;
        while v < 16384.0 && shift < 62 {
            v *= 2.0;
            shift += 1;
        }
        while v >= 32767.5 && shift > 1 {
            v /= 2.0;
            shift -= 1;
        }
        let m = libm::round(v).clamp(0.0, 32767.0) as i16;
        Requant {
            m: Q15::from_bits(m),
            shift: shift as u8,
        }
    }
}

/// `round(acc · m / 2^shift)`, half up, in i64 (|acc · m| < 2^46: no overflow).
#[inline]
pub fn rescale(acc: i32, m: i16, shift: u8) -> i64 {
    let s = u32::from(shift.clamp(1, 62));
    let p = i64::from(acc) * i64::from(m);
    (p + (1i64 << (s - 1))) >> s
}

/// `sat_i32(rescale(acc, m, shift))`, computed in 32-bit halves: what every dense layer hands
/// its output conversion. Every conversion of the policy clamps into a sub-range of i32, so
/// saturating here first changes no result, and it lets a 32-bit core skip the 64-bit shift
/// and the 64-bit compares (one SMULL, then a few 32-bit operations). Equal to the i64
/// formula for every input (`tests/kernels.rs`, proptest and the edge shifts).
#[inline]
pub fn rescale_i32(acc: i32, m: i16, shift: u8) -> i32 {
    rescale_i32_in_range(acc, m, shift.clamp(1, 62))
}

/// [`rescale_i32`] for a shift already in `1..=62` — what [`QLinear::checked`] guarantees
/// for every row, so the kernels skip the clamp (six instructions per output on the M4). A
/// shift outside that range gives an unspecified value, never a panic (wrapping shifts).
#[inline]
fn rescale_i32_in_range(acc: i32, m: i16, shift: u8) -> i32 {
    let s = u32::from(shift);
    let k = 32u32.wrapping_sub(s);
    if k <= 16 {
        // 16 ≤ s ≤ 32, the shifts of almost every row: scaling numerator and divisor by
        // 2^k = 2^(32−s) keeps the floor, so round(p / 2^s) = round(acc · m' / 2^32) with
        // m' = m · 2^k, |m'| ≤ 2^31 — one SMMULR on a DSP core — and |result| ≤ 2^30 needs
        // no saturation.
        let m2 = i32::from(m) << k;
        return ((i64::from(acc) * i64::from(m2) + (1i64 << 31)) >> 32) as i32;
    }
    let k = 48u32.wrapping_sub(s);
    if k <= 15 {
        // 33 ≤ s ≤ 48 (rows of a small multiplier): the same scaling to 2^48, where
        // 2^47 is a multiple of 2^32, so the rounding adds to the high word of acc · m' (one
        // SMMUL), |m'| ≤ 2^30 and |result| < 2^14.
        let m2 = i32::from(m) << k;
        let hi = ((i64::from(acc) * i64::from(m2)) >> 32) as i32;
        return (hi + (1 << 15)) >> 16;
    }
    let p = i64::from(acc) * i64::from(m); // |p| ≤ 2^46
    let lo = p as u32;
    let hi = (p >> 32) as i32;
    if s > 32 {
        // 2^(s−1) only touches the high word, and the low word cannot carry into the result.
        hi.wrapping_add(1i32.wrapping_shl(s - 33))
            .wrapping_shr(s - 32)
    } else {
        let (lo2, carry) = lo.overflowing_add(1u32.wrapping_shl(s.wrapping_sub(1)));
        let hi2 = hi + i32::from(carry);
        let r_lo = lo2.wrapping_shr(s) | (hi2 as u32).wrapping_shl(32 - s);
        let r_hi = hi2.wrapping_shr(s);
        if r_hi == (r_lo as i32) >> 31 {
            r_lo as i32
        } else if hi2 < 0 {
            i32::MIN
        } else {
            i32::MAX
        }
    }
}

/// A validated view of one quantised dense layer inside a blob: zero-copy slices.
///
/// `w` is `rows × cols` int8 row-major, `bias` `rows` little-endian i32, `mult` `rows`
/// little-endian i16, `shift` `rows` u8. Only [`crate::policy::blob`] builds one, after
/// checking every length and every multiplier, so the kernels below cannot fail.
#[derive(Clone, Copy, Debug)]
pub struct QLinear<'a> {
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    pub(crate) w: &'a [u8],
    pub(crate) bias: &'a [u8],
    pub(crate) mult: &'a [u8],
    pub(crate) shift: &'a [u8],
    /// The host's re-laid copy of `w` for the packed kernels ([`packed::LayerPack`]; empty:
    /// none).
    /// Only [`QLinear::with_host_pack`] sets it, from these very weights.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    pub(crate) packed: &'a [i32],
}

impl<'a> QLinear<'a> {
    /// Builds the view if every length fits `rows × cols` and every multiplier is valid.
    pub fn checked(
        rows: usize,
        cols: usize,
        w: &'a [u8],
        bias: &'a [u8],
        mult: &'a [u8],
        shift: &'a [u8],
    ) -> Option<Self> {
        if cols == 0
            || w.len() != rows.checked_mul(cols)?
            || bias.len() != rows.checked_mul(4)?
            || mult.len() != rows.checked_mul(2)?
            || shift.len() != rows
        {
            return None;
        }
        let l = QLinear {
            rows,
            cols,
            w,
            bias,
            mult,
            shift,
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            packed: &[],
        };
        if l.requants().all(|r| r.is_valid()) {
            Some(l)
        } else {
            None
        }
    }

    /// Output width.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Input width.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `o`'s int32 bias (`None` past the last row).
    #[inline]
    pub fn bias_at(&self, o: usize) -> Option<i32> {
        let b = self.bias.get(4 * o..4 * o + 4)?;
        Some(i32::from_le_bytes(b.try_into().ok()?))
    }

    /// Row `o`'s requantisation (`None` past the last row).
    #[inline]
    pub fn requant_at(&self, o: usize) -> Option<Requant> {
        let m = self.mult.get(2 * o..2 * o + 2)?;
        Some(Requant {
            m: Q15::from_le_bytes(m.try_into().ok()?),
            shift: *self.shift.get(o)?,
        })
    }

    /// Per-row requantisation parameters.
    pub fn requants(&self) -> impl Iterator<Item = Requant> + 'a {
        self.mult
            .chunks_exact(2)
            .zip(self.shift.iter())
            .map(|(m, s)| Requant {
                m: Q15::from_le_bytes([
                    m.first().copied().unwrap_or(0),
                    m.get(1).copied().unwrap_or(0),
                ]),
                shift: *s,
            })
    }

    /// Per-row int32 biases.
    pub fn biases(&self) -> impl Iterator<Item = i32> + 'a {
        self.bias.chunks_exact(4).map(|b| {
            let a: [u8; 4] = b.try_into().unwrap_or([0; 4]);
            i32::from_le_bytes(a)
        })
    }

    /// Row `o`'s int8 weights.
    pub fn row(&self, o: usize) -> impl Iterator<Item = i8> + 'a {
        let lo = o.saturating_mul(self.cols);
        self.w
            .get(lo..lo.saturating_add(self.cols))
            .unwrap_or(&[])
            .iter()
            .map(|b| *b as i8)
    }

    /// Total bytes in the blob (weights, biases, multipliers, shifts).
    pub fn bytes(&self) -> usize {
        self.w.len() + self.bias.len() + self.mult.len() + self.shift.len()
    }
}

/// `out[o] = conv(sat_i32(requant_o(bias_o + Σ_i w[o,i] · x[i])))` for every row
/// ([`rescale_i32`]: `conv` sees the requantised value saturated to i32).
///
/// `x` shorter than `cols` reads the missing terms as 0; extra `out` entries are untouched.
/// Generic over the activation type (int8 or int16 Q0.15); both widen exactly into i32.
///
/// On cores with the DSP extension (`cfg(cisense_dsp)`, set by `build.rs`: Cortex-M4/M7, and
/// M33/M55 built with their `target-cpu`) the dot products run on SMLAD dual 16-bit MACs ([`dsp`]); every
/// other target runs [`linear_portable`]. Both sum the same products in wrapping i32, so their
/// results are equal bit for bit (`tests/kernels.rs`, and the firmware self-test compares the
/// two on every board).
#[inline]
pub fn linear<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: impl Fn(i64) -> O)
where
    I: Copy + Into<i32>,
{
    #[cfg(cisense_dsp)]
    {
        if l.cols <= dsp::MAX_COLS {
            dsp::linear(l, x, out, conv);
            return;
        }
    }
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        if packed::linear_tokens(l, [x], [out], &conv) {
            return;
        }
        if avx2::available() {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { avx2::linear(l, x, out, conv) };
            return;
        }
    }
    linear_portable(l, x, out, conv)
}

/// The host's packed copies and the kernels that read them (AVX-512 VNNI, AVX2), tried
/// first where a layer has a copy.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
pub mod packed;

/// The AVX2 row kernel, for x86-64 hosts that have it, on layers without a packed copy (the
/// robot targets never build this):
/// `vpmaddwd` on the i8 weights widened to i16, eight rows per block. The same products and
/// wrapping i32 sums as the portable kernel in another order, so the same bits
/// (`tests/kernels.rs` compares [`linear`] with [`linear_portable`] and a scalar reference).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod avx2 {
    pub(super) use super::rescale_i32_in_range as rescale_in_range;
    use super::{dot_portable, portable_body, rescale_i32_in_range, QLinear};
    use crate::policy::arch::GRU_IN;
    use core::arch::x86_64::{
        __m256i, _mm256_add_epi32, _mm256_add_epi64, _mm256_and_si256, _mm256_andnot_si256,
        _mm256_blend_epi32, _mm256_blendv_epi8, _mm256_castsi256_si128, _mm256_cmpgt_epi32,
        _mm256_cmpgt_epi64, _mm256_cvtepi16_epi32, _mm256_cvtepi8_epi16, _mm256_cvtepu8_epi32,
        _mm256_extracti128_si256, _mm256_hadd_epi32, _mm256_loadu_si256, _mm256_madd_epi16,
        _mm256_movemask_epi8, _mm256_mul_epi32, _mm256_or_si256, _mm256_permute2x128_si256,
        _mm256_set1_epi32, _mm256_set1_epi64x, _mm256_setzero_si256, _mm256_slli_epi64,
        _mm256_sllv_epi32, _mm256_sllv_epi64, _mm256_srai_epi32, _mm256_srli_epi64,
        _mm256_srlv_epi64, _mm256_storeu_si256, _mm256_sub_epi32, _mm256_sub_epi64,
        _mm256_xor_si256, _mm_add_epi32, _mm_cvtsi128_si32, _mm_hadd_epi32, _mm_loadl_epi64,
        _mm_loadu_si128,
    };

    /// Widest layer input the register kernel packs: the architecture's widest
    /// ([`GRU_IN`]); a wider layer runs the portable body. The packed copy is zeroed on every
    /// call, so it is no larger than needed.
    const MAX_COLS: usize = GRU_IN;
    // Whole 16-term chunks of the packed copy are read.
    const _: () = assert!(MAX_COLS.is_multiple_of(16));

    /// Whether this CPU has AVX2 (`std` caches the answer).
    #[inline]
    pub fn available() -> bool {
        std::is_x86_feature_detected!("avx2")
    }

    /// [`super::linear_portable`]'s result by `vpmaddwd`: the input packed once into
    /// zero-padded i16, each weight row widened 16 at a time, eight rows per block summed
    /// into one register by a `vphaddd` tree. Every product fits i32 and every sum wraps, so
    /// the order of the terms changes no bit. Callers check [`available`] first.
    #[target_feature(enable = "avx2")]
    pub fn linear<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: impl Fn(i64) -> O)
    where
        I: Copy + Into<i32>,
    {
        if !madd(l, x, out, &conv) {
            portable_body(l, x, out, conv)
        }
    }

    /// The register kernel; `false` (nothing written) for a layer wider than [`MAX_COLS`]
    /// or an input outside i16, which the portable body then runs.
    #[target_feature(enable = "avx2")]
    fn madd<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: &impl Fn(i64) -> O) -> bool
    where
        I: Copy + Into<i32>,
    {
        let Some(xb) = packed(l, x) else {
            return false;
        };
        rows_from(l, &xb, 0, usable_rows(l, out.len()), out, conv);
        true
    }

    /// The input as zero-padded i16, or `None` for a layer wider than [`MAX_COLS`] (or of
    /// no columns) or an input outside i16. `x` shorter than `cols` reads the missing terms
    /// as 0, as the portable body does; the padding up to whole 16-term chunks is 0 too, so a
    /// row's chunk may run into the next row's weights (times 0).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn packed<I: Copy + Into<i32>>(l: &QLinear<'_>, x: &[I]) -> Option<[i16; MAX_COLS]> {
        let cols = l.cols;
        if cols == 0 || cols > MAX_COLS {
            return None;
        }
        let mut xb = [0i16; MAX_COLS];
        // Checked, not branched, per entry, so that the copy vectorises.
        let mut fits = true;
        for (d, v) in xb.iter_mut().zip(x.iter().take(cols)) {
            let v: i32 = (*v).into();
            fits &= i32::from(v as i16) == v;
            *d = v as i16;
        }
        fits.then_some(xb)
    }

    /// Rows the layer, its requantisers and an output of `out_len` all hold.
    #[inline]
    pub(super) fn usable_rows(l: &QLinear<'_>, out_len: usize) -> usize {
        out_len
            .min(l.w.len() / l.cols.max(1))
            .min(l.bias.len() / 4)
            .min(l.mult.len() / 2)
            .min(l.shift.len())
    }

    /// Whether row `r`'s chunks (`w[r·cols .. r·cols + 16·chunks]`) lie inside the layer:
    /// the last rows of a layer whose width is not a multiple of 16 would read past it and
    /// are summed portably.
    #[inline]
    fn fits(l: &QLinear<'_>, r: usize) -> bool {
        r * l.cols + 16 * l.cols.div_ceil(16) <= l.w.len()
    }

    /// Rows `r0..n` of `out` from the packed input `xb`, eight per block where they fit.
    #[target_feature(enable = "avx2")]
    fn rows_from<O>(
        l: &QLinear<'_>,
        xb: &[i16; MAX_COLS],
        r0: usize,
        n: usize,
        out: &mut [O],
        conv: &impl Fn(i64) -> O,
    ) {
        let (cols, chunks) = (l.cols, l.cols.div_ceil(16));
        let (w, xp) = (l.w.as_ptr(), xb.as_ptr());
        let mut sums = [0i32; 8];
        let mut r = r0;
        while r < n {
            let k = (n - r).min(8);
            if k == 8 && fits(l, r + 7) {
                let mut acc = [_mm256_setzero_si256(); 8];
                for c in 0..chunks {
                    // SAFETY: 16·c + 16 ≤ 16·chunks ≤ MAX_COLS (xb's length), and every row of
                    // the block fits (checked above).
                    unsafe {
                        let xv = _mm256_loadu_si256(xp.add(16 * c).cast());
                        for (j, a) in acc.iter_mut().enumerate() {
                            *a = chunk(*a, w.add((r + j) * cols + 16 * c), xv);
                        }
                    }
                }
                finish8(l, r, reduce8(&acc), out, conv);
                r += 8;
                continue;
            }
            for (j, s) in sums.iter_mut().enumerate().take(k) {
                *s = if fits(l, r + j) {
                    let mut a = _mm256_setzero_si256();
                    for c in 0..chunks {
                        // SAFETY: as in the block above, for this one row.
                        unsafe {
                            let xv = _mm256_loadu_si256(xp.add(16 * c).cast());
                            a = chunk(a, w.add((r + j) * cols + 16 * c), xv);
                        }
                    }
                    reduce1(a)
                } else {
                    let row = l.w.get((r + j) * cols..(r + j + 1) * cols).unwrap_or(&[]);
                    dot_portable(row, xb.get(..cols).unwrap_or(&[]))
                };
            }
            finish_scalar(l, r, sums.get(..k).unwrap_or(&[]), out, conv);
            r += k;
        }
    }

    /// `out[r .. r + 8]` from the eight row sums in `sum` (row r + j in lane j): the
    /// vector requantisation, or the scalar rule where a shift is outside its range.
    /// Rows r..r + 8 must be below [`usable_rows`].
    #[inline]
    #[target_feature(enable = "avx2")]
    fn finish8<O>(
        l: &QLinear<'_>,
        r: usize,
        sum: __m256i,
        out: &mut [O],
        conv: &impl Fn(i64) -> O,
    ) {
        // SAFETY: rows r..r + 8 exist in bias (4 bytes each), mult (2) and shift (1): the
        // caller's bound.
        let done = unsafe {
            let b = _mm256_loadu_si256(l.bias.as_ptr().add(4 * r).cast());
            let m = _mm256_cvtepi16_epi32(_mm_loadu_si128(l.mult.as_ptr().add(2 * r).cast()));
            let sh = _mm256_cvtepu8_epi32(_mm_loadl_epi64(l.shift.as_ptr().add(r).cast()));
            requant8(sum, b, m, sh)
        };
        match done {
            Some(v) => {
                for (o, v) in out.iter_mut().skip(r).zip(v) {
                    *o = conv(i64::from(v));
                }
            }
            None => finish_scalar(l, r, &store(sum), out, conv),
        }
    }

    /// `out[r + j] = conv(rescale(sums[j] + bias, m, shift))` by the scalar rule.
    #[inline]
    fn finish_scalar<O>(
        l: &QLinear<'_>,
        r: usize,
        sums: &[i32],
        out: &mut [O],
        conv: &impl Fn(i64) -> O,
    ) {
        for (j, (s, o)) in sums.iter().zip(out.iter_mut().skip(r)).enumerate() {
            let (Some(b), Some(rq)) = (l.bias_at(r + j), l.requant_at(r + j)) else {
                return;
            };
            *o = conv(i64::from(rescale_i32_in_range(
                s.saturating_add(b),
                rq.m.to_bits(),
                rq.shift,
            )));
        }
    }

    /// See [`super::linear_tokens`]: each 16-weight chunk is loaded and widened once for all
    /// `T` inputs (two rows at a time against every input: 2·T accumulators, at most 10 of
    /// the 16 registers), the row sums of eight rows then requantised per input as in
    /// [`linear`]. The same products and wrapping sums, so each output is `linear`'s bit for
    /// bit (`tests/kernels.rs`). Callers check [`available`] first.
    #[target_feature(enable = "avx2")]
    pub fn linear_tokens<const T: usize, I, O>(
        l: &QLinear<'_>,
        xs: [&[I]; T],
        mut outs: [&mut [O]; T],
        conv: impl Fn(i64) -> O,
    ) where
        I: Copy + Into<i32>,
    {
        let mut xb = [[0i16; MAX_COLS]; T];
        let mut ok = (1..=5).contains(&T);
        for (b, x) in xb.iter_mut().zip(xs) {
            match packed(l, x) {
                Some(p) => *b = p,
                None => ok = false,
            }
        }
        if !ok {
            for (x, out) in xs.into_iter().zip(outs) {
                linear(l, x, out, &conv);
            }
            return;
        }
        let n = usable_rows(l, outs.iter().map(|o| o.len()).min().unwrap_or(0));
        let (cols, chunks) = (l.cols, l.cols.div_ceil(16));
        let w = l.w.as_ptr();
        let mut r = 0;
        while r + 8 <= n && fits(l, r + 7) {
            // Per input, the four row pairs' first reduction step (as in `reduce8`).
            let mut pairs = [[_mm256_setzero_si256(); 4]; T];
            for p in 0..4 {
                let (w0, w1) = ((r + 2 * p) * cols, (r + 2 * p + 1) * cols);
                let mut a0 = [_mm256_setzero_si256(); T];
                let mut a1 = [_mm256_setzero_si256(); T];
                for c in 0..chunks {
                    // SAFETY: both rows of the block fit (checked above), and 16·c + 16 ≤
                    // MAX_COLS, each packed input's length.
                    unsafe {
                        let v0 = _mm256_cvtepi8_epi16(_mm_loadu_si128(w.add(w0 + 16 * c).cast()));
                        let v1 = _mm256_cvtepi8_epi16(_mm_loadu_si128(w.add(w1 + 16 * c).cast()));
                        for ((a0, a1), b) in a0.iter_mut().zip(a1.iter_mut()).zip(&xb) {
                            let xv = _mm256_loadu_si256(b.as_ptr().add(16 * c).cast());
                            *a0 = _mm256_add_epi32(*a0, _mm256_madd_epi16(v0, xv));
                            *a1 = _mm256_add_epi32(*a1, _mm256_madd_epi16(v1, xv));
                        }
                    }
                }
                for ((pr, a0), a1) in pairs.iter_mut().zip(a0).zip(a1) {
                    if let Some(h) = pr.get_mut(p) {
                        *h = _mm256_hadd_epi32(a0, a1);
                    }
                }
            }
            for (pr, out) in pairs.iter().zip(outs.iter_mut()) {
                let [h0, h1, h2, h3] = *pr;
                finish8(l, r, halves(h0, h1, h2, h3), out, &conv);
            }
            r += 8;
        }
        // The rest (rows not a multiple of 8, or the last rows of a width that is not a
        // multiple of 16): per input.
        for (b, out) in xb.iter().zip(outs.iter_mut()) {
            rows_from(l, b, r, n, out, &conv);
        }
    }

    /// `acc` plus the eight pair-sums of 16 weights at `w` (widened to i16) times `x`.
    ///
    /// # Safety
    /// `w` must point at 16 readable bytes.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn chunk(acc: __m256i, w: *const u8, x: __m256i) -> __m256i {
        // SAFETY: the caller's contract.
        let wv = _mm256_cvtepi8_epi16(unsafe { _mm_loadu_si128(w.cast()) });
        _mm256_add_epi32(acc, _mm256_madd_epi16(wv, x))
    }

    /// The eight lane-sums of eight accumulators, row j in lane j (wrapping adds).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce8(a: &[__m256i; 8]) -> __m256i {
        let [a0, a1, a2, a3, a4, a5, a6, a7] = *a;
        halves(
            _mm256_hadd_epi32(a0, a1),
            _mm256_hadd_epi32(a2, a3),
            _mm256_hadd_epi32(a4, a5),
            _mm256_hadd_epi32(a6, a7),
        )
    }

    /// The eight row sums from the four row pairs' first `vphaddd` (rows 2p and 2p + 1 in
    /// `hp`), row j in lane j.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn halves(h0: __m256i, h1: __m256i, h2: __m256i, h3: __m256i) -> __m256i {
        // Per 128-bit half: [r0, r1, r2, r3] partial sums of the low (then high) four lanes.
        let t0 = _mm256_hadd_epi32(h0, h1);
        let t1 = _mm256_hadd_epi32(h2, h3);
        let lo = _mm256_permute2x128_si256::<0x20>(t0, t1);
        let hi = _mm256_permute2x128_si256::<0x31>(t0, t1);
        _mm256_add_epi32(lo, hi)
    }

    /// The eight lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn store(v: __m256i) -> [i32; 8] {
        let mut o = [0i32; 8];
        // SAFETY: `o` is 32 bytes.
        unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), v) };
        o
    }

    /// `rescale_i32_in_range(acc.saturating_add(bias), m, shift)` in eight lanes, for every
    /// shift in `1..=62` (what [`QLinear::checked`] guarantees; `None` otherwise, and the
    /// caller runs the scalar rule): the i64 formula `sat_i32((p + 2^(s−1)) >> s)` with
    /// `p = acc · m`, which the scalar rule equals for every input (`tests/kernels.rs`).
    /// AVX2 has no 64-bit arithmetic shift, so the sum is offset by 2^62 (|p| < 2^46 keeps
    /// it positive and below 2^63), shifted logically, and 2^(62 − s) taken off again:
    /// floor division commutes with adding a multiple of the divisor.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn requant8(
        acc: __m256i,
        bias: __m256i,
        m: __m256i,
        shift: __m256i,
    ) -> Option<[i32; 8]> {
        let in_range = _mm256_and_si256(
            _mm256_cmpgt_epi32(shift, _mm256_setzero_si256()),
            _mm256_cmpgt_epi32(_mm256_set1_epi32(63), shift),
        );
        if _mm256_movemask_epi8(in_range) != -1 {
            return None;
        }
        // Saturating i32 add: on overflow (both operands' signs differ from the sum's) the
        // bound of acc's sign.
        let t = _mm256_add_epi32(acc, bias);
        let over = _mm256_srai_epi32::<31>(_mm256_and_si256(
            _mm256_xor_si256(acc, t),
            _mm256_xor_si256(bias, t),
        ));
        let bound = _mm256_xor_si256(_mm256_srai_epi32::<31>(acc), _mm256_set1_epi32(i32::MAX));
        let a = _mm256_blendv_epi8(t, bound, over);
        let wide = _mm256_cmpgt_epi32(_mm256_set1_epi32(16), shift);
        if _mm256_movemask_epi8(_mm256_or_si256(
            wide,
            _mm256_cmpgt_epi32(shift, _mm256_set1_epi32(48)),
        )) == 0
        {
            return Some(store(high_word(a, m, shift)));
        }
        // Even lanes in the 64-bit elements as they are, odd lanes moved down.
        let low = _mm256_set1_epi64x(0xffff_ffff);
        let even = round64(_mm256_mul_epi32(a, m), _mm256_and_si256(shift, low));
        let odd = round64(
            _mm256_mul_epi32(_mm256_srli_epi64::<32>(a), _mm256_srli_epi64::<32>(m)),
            _mm256_srli_epi64::<32>(shift),
        );
        // Low words: the even lanes' already in place, the odd lanes' shifted up.
        let r = _mm256_blend_epi32::<0b1010_1010>(even, _mm256_slli_epi64::<32>(odd));
        Some(store(r))
    }

    /// The usual case of [`requant8`], every shift in `16..=48`: the scaled multiplies of
    /// [`super::rescale_i32_in_range`] — for `s ≤ 32` the high word of
    /// `a · (m << (32 − s)) + 2^31`, for `s > 32` that of `a · (m << (48 − s))`, then
    /// `(hi + 2^15) >> 16` — whose results need no saturation.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn high_word(a: __m256i, m: __m256i, shift: __m256i) -> __m256i {
        let far = _mm256_cmpgt_epi32(shift, _mm256_set1_epi32(32));
        // k = 32 − s, or 48 − s for the far shifts (0 ≤ k ≤ 16; m · 2^k < 2^31).
        let k = _mm256_sub_epi32(
            _mm256_blendv_epi8(_mm256_set1_epi32(32), _mm256_set1_epi32(48), far),
            shift,
        );
        let m2 = _mm256_sllv_epi32(m, k);
        // The rounding 2^31 (bit 31 of each 64-bit product) for the near shifts only: the
        // even lane's mask covers that bit where it is, the odd lane's is moved down to it.
        let half = _mm256_set1_epi64x(1 << 31);
        let half_even = _mm256_andnot_si256(far, half);
        let half_odd = _mm256_andnot_si256(_mm256_srli_epi64::<32>(far), half);
        let even = _mm256_add_epi64(_mm256_mul_epi32(a, m2), half_even);
        let odd = _mm256_add_epi64(
            _mm256_mul_epi32(_mm256_srli_epi64::<32>(a), _mm256_srli_epi64::<32>(m2)),
            half_odd,
        );
        // High words: the even lanes' shifted down into place, the odd lanes' already there.
        let hi = _mm256_blend_epi32::<0b1010_1010>(_mm256_srli_epi64::<32>(even), odd);
        let far_r = _mm256_srai_epi32::<16>(_mm256_add_epi32(hi, _mm256_set1_epi32(1 << 15)));
        _mm256_blendv_epi8(hi, far_r, far)
    }

    /// `sat_i32((p + 2^(s−1)) >> s)` in four 64-bit lanes, `|p| < 2^46`, `s` in `1..=62`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn round64(p: __m256i, s: __m256i) -> __m256i {
        let one = _mm256_set1_epi64x(1);
        let off = _mm256_set1_epi64x(1 << 62);
        let half = _mm256_sllv_epi64(one, _mm256_sub_epi64(s, one));
        let q = _mm256_sub_epi64(
            _mm256_srlv_epi64(_mm256_add_epi64(_mm256_add_epi64(p, half), off), s),
            _mm256_srlv_epi64(off, s),
        );
        let (hi, lo) = (
            _mm256_set1_epi64x(i64::from(i32::MAX)),
            _mm256_set1_epi64x(i64::from(i32::MIN)),
        );
        let q = _mm256_blendv_epi8(q, hi, _mm256_cmpgt_epi64(q, hi));
        _mm256_blendv_epi8(q, lo, _mm256_cmpgt_epi64(lo, q))
    }

    /// The lane-sum of one accumulator (wrapping).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce1(a: __m256i) -> i32 {
        let s = _mm_add_epi32(_mm256_castsi256_si128(a), _mm256_extracti128_si256::<1>(a));
        let s = _mm_hadd_epi32(s, s);
        _mm_cvtsi128_si32(_mm_hadd_epi32(s, s))
    }
}

/// [`linear`] for `T` inputs through the same layer (tokens of one set: human tokens, team
/// messages), each output exactly `linear`'s. On DSP cores, for `T` = 2 to
/// `dsp::MAX_TOKENS` (5) at the architecture's token widths, 2 or 3 at others, every weight
/// word is loaded and unpacked once for all inputs (0.95 instructions per MAC in the loop for
/// five, against 1.34 for one input); on x86-64 hosts with AVX2 each 16-weight chunk is
/// widened once for all inputs ([`avx2`]); otherwise it is `T` [`linear`] calls.
#[inline]
pub fn linear_tokens<const T: usize, I, O>(
    l: &QLinear<'_>,
    xs: [&[I]; T],
    outs: [&mut [O]; T],
    conv: impl Fn(i64) -> O,
) where
    I: Copy + Into<i32>,
{
    #[cfg(cisense_dsp)]
    {
        if l.cols <= dsp::MAX_COLS && (2..=dsp::MAX_TOKENS).contains(&T) {
            dsp::linear_tokens(l, xs, outs, conv);
            return;
        }
    }
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    let mut outs = outs;
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        if packed::linear_tokens(l, xs, outs.each_mut().map(|o| &mut o[..]), &conv) {
            return;
        }
        if avx2::available() {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { avx2::linear_tokens(l, xs, outs, conv) };
            return;
        }
    }
    for (x, out) in xs.into_iter().zip(outs) {
        linear(l, x, out, &conv);
    }
}

/// Rows per block of accumulators in the DSP kernels (a 256-byte stack buffer).
#[cfg(cisense_dsp)]
const BLOCK_ROWS: usize = 64;

/// `out[r0 + k] = conv(rescale(acc[k] + bias, m, shift))` for the rows `r0..r0 + acc.len()`:
/// the requantisation of a block of dot products, each row's parameters read from the blob.
/// Nothing is written if the block is not inside the layer and `out`.
#[cfg(cisense_dsp)]
#[inline(always)]
fn finish<O>(l: &QLinear<'_>, r0: usize, acc: &[i32], out: &mut [O], conv: impl Fn(i64) -> O) {
    let n = acc.len();
    let (Some(bias), Some(mult), Some(shift), Some(out)) = (
        l.bias.get(4 * r0..4 * (r0 + n)),
        l.mult.get(2 * r0..2 * (r0 + n)),
        l.shift.get(r0..r0 + n),
        out.get_mut(r0..r0 + n),
    ) else {
        return;
    };
    let (pb, pm) = (bias.as_ptr(), mult.as_ptr());
    for (k, ((o, a), s)) in out.iter_mut().zip(acc).zip(shift).enumerate() {
        // SAFETY: k < n, and `bias` / `mult` hold n rows' entries (4 and 2 bytes each).
        let (b, m) = unsafe {
            (
                i32::from_le(pb.add(4 * k).cast::<i32>().read_unaligned()),
                i16::from_le(pm.add(2 * k).cast::<i16>().read_unaligned()),
            )
        };
        *o = conv(i64::from(rescale_i32_in_range(a.saturating_add(b), m, *s)));
    }
}

/// The portable kernel: one i8 × i16 → i32 multiply-accumulate per term (what [`linear`] runs
/// on cores without the DSP extension, and the reference of the SMLAD path).
#[inline]
pub fn linear_portable<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: impl Fn(i64) -> O)
where
    I: Copy + Into<i32>,
{
    portable_body(l, x, out, conv)
}

/// [`linear_portable`]'s body, always inlined, so that a caller compiled with more target
/// features (the AVX2 host path) compiles it with them.
#[inline(always)]
fn portable_body<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: impl Fn(i64) -> O)
where
    I: Copy + Into<i32>,
{
    let rows =
        l.w.chunks_exact(l.cols.max(1))
            .zip(l.biases())
            .zip(l.requants());
    for (o, ((row, bias), rq)) in out.iter_mut().zip(rows) {
        let acc = dot_portable(row, x).saturating_add(bias);
        *o = conv(i64::from(rescale_i32_in_range(
            acc,
            rq.m.to_bits(),
            rq.shift,
        )));
    }
}

/// `Σ_i w[i] · x[i]` over the shorter of the two, wrapping i32.
#[inline(always)]
fn dot_portable<I: Copy + Into<i32>>(w: &[u8], x: &[I]) -> i32 {
    let mut acc: i32 = 0;
    for (w, v) in w.iter().zip(x) {
        // i8 × i16 fits i32; the sum of ≤128 of them fits too (see the module docs).
        acc = acc.wrapping_add(i32::from(*w as i8) * (*v).into());
    }
    acc
}

/// The SMLAD path (ARMv7E-M / ARMv8-M DSP extension, stable `core::arch::asm!`).
///
/// The input vector is shared by every row, so it is packed once per layer into pairs of
/// i16 in the order SXTB16 unpacks weights: for each 4 inputs `x0 x1 x2 x3`, the words
/// `x0 | x2 << 16` and `x1 | x3 << 16`. A weight word `w0 w1 w2 w3` (one unaligned LDR) then
/// gives `SXTB16 w = (w0, w2)` and `SXTB16 w, ROR #8 = (w1, w3)`, and two SMLADs add the four
/// products. At the architecture's widths the unrolled kernels (`rows_quads`, `tokens_fixed`)
/// share each load between four rows or up to five inputs; other widths run 8-term blocks
/// (`dot2_packed`, `dot_packed`, `dot_tokens_packed`) and the last `cols % 8` terms portably.
/// SMLAD wraps like `wrapping_add` (it only sets the Q flag), so the sums equal the portable
/// kernel's.
#[cfg(cisense_dsp)]
pub mod dsp {
    use super::{dot_portable, QLinear, BLOCK_ROWS};
    use crate::policy::arch::{D, EGO_IN, GRU_IN, HUM_IN};

    /// Four terms of two rows: the next two packed input words (`x0`, `x1`: inputs `i, i+2`
    /// and `i+1, i+3`) once, then for each row its weight word unpacked by two SXTB16s and
    /// two SMLADs — 11 instructions for 8 MACs. Operands: `{xq}` input, `{pa}`/`{pb}` rows,
    /// `{a}`/`{b}` sums, `{w}`/`{t}` scratch; every pointer post-increments.
    macro_rules! rows2 {
        () => {
            concat!(
                "ldrd {x0}, {x1}, [{xq}], #8\n",
                "ldr {w}, [{pa}], #4\n",
                "sxtb16 {t}, {w}, ror #8\n",
                "sxtb16 {w}, {w}\n",
                "smlad {a}, {w}, {x0}, {a}\n",
                "smlad {a}, {t}, {x1}, {a}\n",
                "ldr {w}, [{pb}], #4\n",
                "sxtb16 {t}, {w}, ror #8\n",
                "sxtb16 {w}, {w}\n",
                "smlad {b}, {w}, {x0}, {b}\n",
                "smlad {b}, {t}, {x1}, {b}\n",
            )
        };
    }

    /// One row of a four-row pass: its weight word (`$ld`: `ldr`, or `ldrh` for the last two
    /// columns) at offset `$off` from `{pa}`, then [`quad_mac!`].
    macro_rules! quad_row {
        ($acc:literal, $ld:literal, $off:literal) => {
            concat!($ld, " {w}, [{pa}, ", $off, "]\n", quad_mac!($acc))
        };
    }

    /// The weight word in `{w}` unpacked by two SXTB16s against the packed inputs `{x0}`,
    /// `{x1}`, into sum `$acc`.
    macro_rules! quad_mac {
        ($acc:literal) => {
            concat!(
                "sxtb16 {t}, {w}, ror #8\n",
                "sxtb16 {w}, {w}\n",
                "smlad {",
                $acc,
                "}, {w}, {x0}, {",
                $acc,
                "}\n",
                "smlad {",
                $acc,
                "}, {t}, {x1}, {",
                $acc,
                "}\n",
            )
        };
    }

    /// The row's next weight word (`{pw}`), unpacked into `{w}` = (w0, w2), `{t}` = (w1, w3).
    macro_rules! unpack {
        () => {
            concat!(
                "ldr {w}, [{pw}], #4\n",
                "sxtb16 {t}, {w}, ror #8\n",
                "sxtb16 {w}, {w}\n",
            )
        };
    }

    /// The row's last two weights (`{pw}`, a halfword), unpacked like [`unpack!`] with the
    /// upper lanes zero.
    macro_rules! tail_unpack {
        () => {
            concat!(
                "ldrh {w}, [{pw}], #2\n",
                "sxtb16 {t}, {w}, ror #8\n",
                "sxtb16 {w}, {w}\n",
            )
        };
    }

    /// One token's next two packed input words against the unpacked weights, into sum `$acc`.
    macro_rules! token {
        ($acc:literal) => {
            concat!(
                "ldrd {x0}, {x1}, [{xq}], #8\n",
                "smlad {",
                $acc,
                "}, {w}, {x0}, {",
                $acc,
                "}\n",
                "smlad {",
                $acc,
                "}, {t}, {x1}, {",
                $acc,
                "}\n",
            )
        };
    }

    /// Every input of a [`tokens_fixed`] row against the unpacked weight word: `{nt}` (the
    /// count, an operand) chooses how many of the sums `a`…`e` take part.
    macro_rules! tokens {
        () => {
            concat!(
                token!("a"),
                token!("b"),
                ".if {nt} >= 3\n",
                token!("c"),
                ".endif\n",
                ".if {nt} >= 4\n",
                token!("d"),
                ".endif\n",
                ".if {nt} >= 5\n",
                token!("e"),
                ".endif\n",
            )
        };
    }

    /// Widest layer the packed input buffer (on the stack) holds.
    pub const MAX_COLS: usize = 256;

    /// 8-byte aligned for LDRD.
    #[repr(C, align(8))]
    struct Packed([u32; MAX_COLS / 2]);

    /// See [`super::linear`]. Out of line, like [`linear_tokens`]: one copy per layer type,
    /// not per call site (flash; no measurable cost in instructions).
    #[inline(never)]
    pub fn linear<I, O>(l: &QLinear<'_>, x: &[I], out: &mut [O], conv: impl Fn(i64) -> O)
    where
        I: Copy + Into<i32>,
    {
        let blocks = l.cols.min(MAX_COLS) / 8; // 8-term blocks through SMLAD
                                               // The architecture's widths run unrolled kernels (`rows_fixed`), which read every
                                               // group of four inputs (the last maybe half empty); other widths 8-term blocks and a
                                               // portable tail. Only the words the kernels read are written (no memset of the rest).
        let fixed = matches!(l.cols, EGO_IN | D | GRU_IN);
        let groups = if fixed {
            l.cols.div_ceil(4)
        } else {
            2 * blocks
        };
        let mut xp = core::mem::MaybeUninit::<Packed>::uninit();
        let base = xp.as_mut_ptr().cast::<u32>();
        // SAFETY: groups ≤ MAX_COLS / 4 groups of two words, contiguous: inside `Packed`.
        unsafe { pack(x, groups, base, 2) };
        let tail = x.get(8 * blocks..).unwrap_or(&[]);
        // Raw pointers from here: the zipped slice iterators cost ~40 instructions per row pair
        // on the M4 (chunk bounds, spills), as much as a 16-column block of MACs. Every length
        // is re-derived from the slices, so the reads below stay inside them whatever `l` says.
        let cols = l.cols.max(1);
        let rows = [
            l.rows,
            out.len(),
            l.w.len() / cols,
            l.bias.len() / 4,
            l.mult.len() / 2,
            l.shift.len(),
        ]
        .into_iter()
        .min()
        .unwrap_or(0);
        let head = (8 * blocks).min(cols);
        let (w, bias, mult, shift) = (
            l.w.as_ptr(),
            l.bias.as_ptr(),
            l.mult.as_ptr(),
            l.shift.as_ptr(),
        );
        let finish = |r: usize, acc: i32| -> O {
            // SAFETY: r < rows ≤ bias.len() / 4, mult.len() / 2, shift.len().
            let (b, m, s) = unsafe {
                (
                    i32::from_le(bias.add(4 * r).cast::<i32>().read_unaligned()),
                    i16::from_le(mult.add(2 * r).cast::<i16>().read_unaligned()),
                    *shift.add(r),
                )
            };
            conv(i64::from(super::rescale_i32_in_range(
                acc.saturating_add(b),
                m,
                s,
            )))
        };
        // SAFETY (both helpers): r < rows ≤ w.len() / cols, so row r's `cols` bytes are in `w`.
        let head_of = |r: usize| unsafe { core::slice::from_raw_parts(w.add(r * cols), head) };
        let rest_of =
            |r: usize| unsafe { core::slice::from_raw_parts(w.add(r * cols + head), cols - head) };
        // The architecture's widths: each block of rows runs its row pairs in one assembly
        // loop into a buffer of sums, then the block's requantisation in a loop of its own.
        if fixed {
            // Written before read (the asm's pairs, then the odd row): no memset.
            let mut acc = core::mem::MaybeUninit::<[i32; BLOCK_ROWS]>::uninit();
            let accp = acc.as_mut_ptr().cast::<i32>();
            let mut r0 = 0;
            while r0 < rows {
                let n = (rows - r0).min(BLOCK_ROWS);
                // SAFETY: rows r0..r0 + n − n % 2 are inside `w` (≤ rows ≤ w.len() / cols);
                // the packed input holds ⌈cols / 4⌉ groups; `acc` has room for n sums.
                unsafe {
                    let wp = w.add(r0 * cols);
                    match cols {
                        EGO_IN => rows_block::<EGO_IN>(wp, base, accp, n),
                        D => rows_block::<D>(wp, base, accp, n),
                        _ => rows_block::<GRU_IN>(wp, base, accp, n),
                    }
                }
                if n % 2 == 1 {
                    let r = r0 + n - 1;
                    // SAFETY: `dot_packed` reads the first 2·blocks groups, written above.
                    let mut a = unsafe { dot_packed(head_of(r), base) };
                    if head < cols {
                        a = a.wrapping_add(dot_portable(rest_of(r), tail));
                    }
                    // SAFETY: n − 1 < BLOCK_ROWS.
                    unsafe { accp.add(n - 1).write(a) };
                }
                // SAFETY: the first n sums were all written just above.
                let sums = unsafe { core::slice::from_raw_parts(accp, n) };
                super::finish(l, r0, sums, out, &conv);
                r0 += n;
            }
            return;
        }
        let mut r = 0;
        // Two rows per pass share every load of the packed input; an odd last row runs alone.
        while r + 1 < rows {
            // SAFETY: `dot2_packed` reads the first 4·blocks words, all written above.
            let (mut a, mut b) = unsafe { dot2_packed(head_of(r), head_of(r + 1), base) };
            if head < cols {
                a = a.wrapping_add(dot_portable(rest_of(r), tail));
                b = b.wrapping_add(dot_portable(rest_of(r + 1), tail));
            }
            if let [oa, ob] = out.get_mut(r..r + 2).unwrap_or(&mut []) {
                *oa = finish(r, a);
                *ob = finish(r + 1, b);
            }
            r += 2;
        }
        if r < rows {
            // SAFETY: as above.
            let mut a = unsafe { dot_packed(head_of(r), base) };
            if head < cols {
                a = a.wrapping_add(dot_portable(rest_of(r), tail));
            }
            if let Some(o) = out.get_mut(r) {
                *o = finish(r, a);
            }
        }
    }

    /// Writes `groups` groups of four inputs as SXTB16-ordered word pairs (`x0 | x2 << 16`,
    /// `x1 | x3 << 16`) at `base + step·k`; inputs past the end of `x` read as 0.
    ///
    /// # Safety
    /// `base + step·k + 1` must be writable for every `k < groups`.
    // Out of line (one copy per input type): inlined into every layer instantiation its
    // unrolled loop cost 37 kB of flash on the M4F for 1 % of the robot-step's instructions.
    #[inline(never)]
    unsafe fn pack<I: Copy + Into<i32>>(x: &[I], groups: usize, base: *mut u32, step: usize) {
        let lane = |v: I| -> u32 {
            let v: i32 = v.into();
            u32::from(v as i16 as u16)
        };
        match x.get(..4 * groups) {
            // The common case: the whole run is present, four inputs → two words.
            Some(run) => {
                for (k, q) in run.chunks_exact(4).enumerate() {
                    if let [a, b, c, d] = *q {
                        // SAFETY: k < groups (the caller's bound).
                        unsafe {
                            base.add(step * k).write(lane(a) | lane(c) << 16);
                            base.add(step * k + 1).write(lane(b) | lane(d) << 16);
                        }
                    }
                }
            }
            // A short input: the missing terms read as 0.
            None => {
                let h = |i: usize| x.get(i).map_or(0, |v| lane(*v));
                for k in 0..groups {
                    // SAFETY: as above.
                    unsafe {
                        base.add(step * k).write(h(4 * k) | h(4 * k + 2) << 16);
                        base.add(step * k + 1)
                            .write(h(4 * k + 1) | h(4 * k + 3) << 16);
                    }
                }
            }
        }
    }

    /// Most inputs one [`linear_tokens`] call shares its weight loads between: five at the
    /// architecture's widths (`tokens_fixed`: 12 registers), three at others.
    pub const MAX_TOKENS: usize = 5;

    /// Packed inputs interleaved per group of four (A A B B C C …), 8-byte aligned: three of
    /// `MAX_COLS`, or up to five of the architecture's token widths (≤ 64 columns).
    #[repr(C, align(8))]
    struct PackedTokens([u32; 3 * MAX_COLS / 2]);

    /// See [`super::linear_tokens`]; `T` is 2 to [`MAX_TOKENS`] (others compute nothing: the
    /// dispatcher never sends them).
    #[inline(never)]
    pub fn linear_tokens<const T: usize, I, O>(
        l: &QLinear<'_>,
        xs: [&[I]; T],
        mut outs: [&mut [O]; T],
        conv: impl Fn(i64) -> O,
    ) where
        I: Copy + Into<i32>,
    {
        if !(2..=MAX_TOKENS).contains(&T) {
            return;
        }
        let blocks = l.cols.min(MAX_COLS) / 8;
        // As in `linear`: the architecture's token widths run the unrolled `tokens_fixed`, for
        // up to five inputs; other widths the 8-term loop, for up to three.
        let fixed = matches!(l.cols, HUM_IN | D);
        if !fixed && T > 3 {
            for (x, out) in xs.into_iter().zip(outs) {
                super::linear(l, x, out, &conv);
            }
            return;
        }
        let groups = if fixed {
            l.cols.div_ceil(4)
        } else {
            2 * blocks
        };
        let mut xp = core::mem::MaybeUninit::<PackedTokens>::uninit();
        let base = xp.as_mut_ptr().cast::<u32>();
        for (j, x) in xs.iter().enumerate() {
            // SAFETY: the last word written is 2j + 2T·(groups − 1) + 1, below 3·MAX_COLS / 2
            // for T ≤ 3 and groups ≤ MAX_COLS / 4, and for T ≤ 5 and groups ≤ 16 (64 columns).
            unsafe { pack(x, groups, base.add(2 * j), 2 * T) };
        }
        let cols = l.cols.max(1);
        let out_rows = outs.iter().map(|o| o.len()).min().unwrap_or(0);
        let rows = [
            l.rows,
            out_rows,
            l.w.len() / cols,
            l.bias.len() / 4,
            l.mult.len() / 2,
            l.shift.len(),
        ]
        .into_iter()
        .min()
        .unwrap_or(0);
        let head = (8 * blocks).min(cols);
        // The token MLP and the keys and values: each block of rows in one assembly loop into
        // T buffers of sums, then each token's requantisation.
        if fixed {
            // Written before read (every row of the block, by the asm): no memset.
            let mut acc = core::mem::MaybeUninit::<[[i32; BLOCK_ROWS]; T]>::uninit();
            let accp = acc.as_mut_ptr().cast::<i32>();
            let mut r0 = 0;
            while r0 < rows {
                let n = (rows - r0).min(BLOCK_ROWS);
                // SAFETY: rows r0..r0 + n are inside `w` (≤ rows ≤ w.len() / cols); the packed
                // inputs hold ⌈cols / 4⌉ groups each; each buffer has room for n ≤ BLOCK_ROWS.
                unsafe {
                    let wp = l.w.as_ptr().add(r0 * cols);
                    if cols == HUM_IN {
                        tokens_fixed::<T, HUM_IN>(wp, base, accp, n);
                    } else {
                        tokens_fixed::<T, D>(wp, base, accp, n);
                    }
                }
                for (j, out) in outs.iter_mut().enumerate() {
                    // SAFETY: token j's first n sums were written by `tokens_fixed`.
                    let sums = unsafe { core::slice::from_raw_parts(accp.add(j * BLOCK_ROWS), n) };
                    super::finish(l, r0, sums, out, &conv);
                }
                r0 += n;
            }
            return;
        }
        let tails = xs.map(|x| x.get(head..).unwrap_or(&[]));
        let (w, bias, mult, shift) = (
            l.w.as_ptr(),
            l.bias.as_ptr(),
            l.mult.as_ptr(),
            l.shift.as_ptr(),
        );
        for r in 0..rows {
            // SAFETY: r < rows ≤ w.len() / cols: row r's `cols` bytes are in `w`.
            let row = unsafe { core::slice::from_raw_parts(w.add(r * cols), cols) };
            let (hd, rest) = row.split_at_checked(head).unwrap_or((row, &[]));
            // SAFETY: `dot_tokens_packed` reads 2T·2·blocks packed words, all written above.
            let mut acc = unsafe { dot_tokens_packed::<T>(hd, base) };
            if !rest.is_empty() {
                for (a, t) in acc.iter_mut().zip(tails) {
                    *a = a.wrapping_add(dot_portable(rest, t));
                }
            }
            // SAFETY: r < rows ≤ bias.len() / 4, mult.len() / 2, shift.len().
            let (b, m, s) = unsafe {
                (
                    i32::from_le(bias.add(4 * r).cast::<i32>().read_unaligned()),
                    i16::from_le(mult.add(2 * r).cast::<i16>().read_unaligned()),
                    *shift.add(r),
                )
            };
            for (o, a) in outs.iter_mut().zip(acc) {
                if let Some(o) = o.get_mut(r) {
                    *o = conv(i64::from(super::rescale_i32_in_range(
                        a.saturating_add(b),
                        m,
                        s,
                    )));
                }
            }
        }
    }

    /// The sums of `n` consecutive rows of `COLS` weights from `w` against `T` (2 to 5) packed
    /// inputs, into `acc[j][0..n]`: per weight word one load and two SXTB16s, then per input
    /// one LDRD and two SMLADs (3 + 3T instructions per 4T MACs: 0.9 per MAC for five inputs),
    /// each row fully unrolled (`.rept`), per row the T stores and a counter kept on the stack
    /// (the loop takes every other register). The asm is one template; `.if` keeps the sums
    /// past `T` out.
    ///
    /// # Safety
    /// `w` must hold `n·COLS` bytes, `xp` ≥ `⌈COLS / 4⌉` packed groups per input in
    /// [`PackedTokens`]' order (8-byte aligned), `accp` T buffers of `BLOCK_ROWS` sums one after
    /// the other; `1 ≤ n ≤ BLOCK_ROWS`.
    // Out of line: one copy per (T, width).
    #[inline(never)]
    unsafe fn tokens_fixed<const T: usize, const COLS: usize>(
        w: *const u8,
        xp: *const u32,
        accp: *mut i32,
        n: usize,
    ) {
        const { assert!(COLS % 4 != 1 && COLS % 4 != 3) };
        if !(2..=MAX_TOKENS).contains(&T) {
            return; // never sent (see `linear_tokens`); the template holds 2 to 5 sums
        }
        // SAFETY: the caller's bounds; reads `w` and `xp`, writes `acc`, one word of stack.
        unsafe {
            core::arch::asm!(
                "push {{{n}}}",
                "3:",
                "movs {a}, #0",
                "movs {b}, #0",
                ".if {nt} >= 3\n movs {c}, #0\n .endif",
                ".if {nt} >= 4\n movs {d}, #0\n .endif",
                ".if {nt} >= 5\n movs {e}, #0\n .endif",
                ".rept {words}",
                unpack!(),
                tokens!(),
                ".endr",
                ".if {tail}",
                tail_unpack!(),
                tokens!(),
                ".endif",
                ".if {nt} >= 5\n str {e}, [{acc}, #{o4}]\n .endif",
                ".if {nt} >= 4\n str {d}, [{acc}, #{o3}]\n .endif",
                ".if {nt} >= 3\n str {c}, [{acc}, #{o2}]\n .endif",
                "str {b}, [{acc}, #{o1}]",
                "str {a}, [{acc}], #4",
                "sub {xq}, {xq}, #{xbytes}",
                "ldr {w}, [sp]",
                "subs {w}, {w}, #1",
                "str {w}, [sp]",
                "bne 3b",
                "add sp, sp, #4",
                nt = const T,
                words = const COLS / 4,
                tail = const COLS % 4 / 2,
                xbytes = const T * COLS.div_ceil(4) * 8,
                o1 = const 4 * BLOCK_ROWS,
                o2 = const 8 * BLOCK_ROWS,
                o3 = const 12 * BLOCK_ROWS,
                o4 = const 16 * BLOCK_ROWS,
                n = in(reg) n,
                pw = inout(reg) w => _,
                xq = inout(reg) xp => _,
                acc = inout(reg) accp => _,
                a = out(reg) _,
                b = out(reg) _,
                c = out(reg) _,
                d = out(reg) _,
                e = out(reg) _,
                w = lateout(reg) _,
                t = out(reg) _,
                x0 = out(reg) _,
                x1 = out(reg) _,
            );
        }
    }

    /// `Σ w[i] · x_j[i]` for `T` (2 or 3) packed inputs at once, `w.len() / 8` blocks of 8
    /// terms: each weight word is loaded and unpacked once for all of them. Per 8 terms:
    /// 26 instructions for 3 inputs (1.08 per MAC), 20 for 2 (1.25); loop included.
    ///
    /// # Safety
    /// `xp` must point to ≥ 4T · (`w.len()` / 8) initialised words in [`PackedTokens`]' order
    /// with stride 2T, 8-byte aligned.
    #[inline]
    unsafe fn dot_tokens_packed<const T: usize>(w: &[u8], xp: *const u32) -> [i32; T] {
        let blocks = w.len() / 8;
        let (mut a, mut b, mut c) = (0i32, 0i32, 0i32);
        if blocks > 0 && (T == 2 || T == 3) {
            // SAFETY: reads 8·blocks bytes of `w` (LDR: any alignment) and 4T·blocks packed
            // words; registers only. `.if` keeps the third sum out for two inputs.
            unsafe {
                core::arch::asm!(
                    "2:",
                    unpack!(),
                    token!("a"),
                    token!("b"),
                    ".if {nt} >= 3",
                    token!("c"),
                    ".endif",
                    unpack!(),
                    token!("a"),
                    token!("b"),
                    ".if {nt} >= 3",
                    token!("c"),
                    ".endif",
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    nt = const T,
                    a = inout(reg) a,
                    b = inout(reg) b,
                    c = inout(reg) c,
                    pw = inout(reg) w.as_ptr() => _,
                    xq = inout(reg) xp => _,
                    n = inout(reg) blocks => _,
                    w = out(reg) _,
                    t = out(reg) _,
                    x0 = out(reg) _,
                    x1 = out(reg) _,
                    options(nostack, readonly),
                );
            }
        }
        let all = [a, b, c];
        core::array::from_fn(|j| all.get(j).copied().unwrap_or(0))
    }

    /// The sums of the first `n − n % 2` of `n` consecutive rows of `COLS` weights into `acc`:
    /// four rows per pass ([`rows_quads`]), then a last pair ([`rows_fixed`]).
    ///
    /// # Safety
    /// As [`rows_fixed`] for `n / 2` pairs.
    #[inline(always)]
    unsafe fn rows_block<const COLS: usize>(w: *const u8, xp: *const u32, acc: *mut i32, n: usize) {
        let quads = n / 4;
        // SAFETY: the caller's bounds cover the 4·quads + 2 rows and sums used here.
        unsafe {
            if quads > 0 {
                rows_quads::<COLS>(w, xp, acc, quads);
            }
            if n % 4 >= 2 {
                rows_fixed::<COLS>(w.add(4 * quads * COLS), xp, acc.add(4 * quads), 1);
            }
        }
    }

    /// The sums of `4·quads` consecutive rows of `COLS` weights into `acc`, four rows per pass:
    /// each pair of packed input words is loaded once for the four rows (the others at
    /// immediate offsets from one pointer) — 21 instructions per 16 MACs, plus 14 per pass with
    /// the pass counter on the stack (the loop takes every other register): 1.34 per MAC at
    /// 64 columns, against 1.43 for two rows.
    ///
    /// # Safety
    /// `w` must hold `4·quads·COLS` bytes, `xp` ≥ `⌈COLS / 4⌉` packed groups (8-byte
    /// aligned), `acc` room for `4·quads` sums; `quads ≥ 1`.
    #[inline(never)]
    unsafe fn rows_quads<const COLS: usize>(
        w: *const u8,
        xp: *const u32,
        acc: *mut i32,
        quads: usize,
    ) {
        const { assert!(COLS % 4 != 1 && COLS % 4 != 3) };
        // SAFETY: the caller's bounds; reads `w` and `xp`, writes `acc`, one word of stack.
        unsafe {
            core::arch::asm!(
                "push {{{n}}}",
                "3:",
                "movs {a}, #0",
                "movs {b}, #0",
                "movs {c}, #0",
                "movs {d}, #0",
                ".rept {words}",
                "ldrd {x0}, {x1}, [{xq}], #8",
                quad_row!("d", "ldr", "#{c3}"),
                quad_row!("c", "ldr", "#{c2}"),
                quad_row!("b", "ldr", "#{c1}"),
                "ldr {w}, [{pa}], #4",
                quad_mac!("a"),
                ".endr",
                ".if {tail}",
                "ldrd {x0}, {x1}, [{xq}], #8",
                quad_row!("d", "ldrh", "#{c3}"),
                quad_row!("c", "ldrh", "#{c2}"),
                quad_row!("b", "ldrh", "#{c1}"),
                "ldrh {w}, [{pa}], #2",
                quad_mac!("a"),
                ".endif",
                "strd {a}, {b}, [{acc}], #8",
                "strd {c}, {d}, [{acc}], #8",
                "sub {xq}, {xq}, #{xbytes}",
                "add {pa}, {pa}, #{c3}",
                "ldr {w}, [sp]",
                "subs {w}, {w}, #1",
                "str {w}, [sp]",
                "bne 3b",
                "add sp, sp, #4",
                words = const COLS / 4,
                tail = const COLS % 4 / 2,
                c1 = const COLS,
                c2 = const 2 * COLS,
                c3 = const 3 * COLS,
                xbytes = const COLS.div_ceil(4) * 8,
                n = in(reg) quads,
                pa = inout(reg) w => _,
                xq = inout(reg) xp => _,
                acc = inout(reg) acc => _,
                a = out(reg) _,
                b = out(reg) _,
                c = out(reg) _,
                d = out(reg) _,
                w = lateout(reg) _,
                t = out(reg) _,
                x0 = out(reg) _,
                x1 = out(reg) _,
            );
        }
    }

    /// The sums of `2·pairs` consecutive rows of `COLS` weights from `w` into `acc`, two rows
    /// per pass: per weight word of each row, the row-pair step of [`rows2!`] with the second
    /// row at the immediate offset `COLS` (so one pointer walks both), each row fully unrolled
    /// (`.rept`), and per pair one store of both sums — 11 instructions per 8 MACs plus 7 per
    /// pair (1.43 per MAC at 64 columns), with no per-row work left to the compiler.
    ///
    /// # Safety
    /// `w` must hold `2·pairs·COLS` bytes, `xp` ≥ `COLS / 2` packed input words (8-byte
    /// aligned), `acc` room for `2·pairs` sums; `pairs ≥ 1`.
    // Out of line: one copy per width, not per layer type (each is 1–2 kB of unrolled code).
    #[inline(never)]
    unsafe fn rows_fixed<const COLS: usize>(
        w: *const u8,
        xp: *const u32,
        acc: *mut i32,
        pairs: usize,
    ) {
        const { assert!(COLS % 4 != 1 && COLS % 4 != 3) };
        // SAFETY: the caller's bounds; reads `w` and `xp`, writes `acc`; registers otherwise.
        unsafe {
            core::arch::asm!(
                "3:",
                "movs {a}, #0",
                "movs {b}, #0",
                ".rept {words}",
                "ldrd {x0}, {x1}, [{xq}], #8",
                "ldr {w}, [{pa}, #{cols}]",
                "sxtb16 {t}, {w}, ror #8",
                "sxtb16 {w}, {w}",
                "smlad {b}, {w}, {x0}, {b}",
                "smlad {b}, {t}, {x1}, {b}",
                "ldr {w}, [{pa}], #4",
                "sxtb16 {t}, {w}, ror #8",
                "sxtb16 {w}, {w}",
                "smlad {a}, {w}, {x0}, {a}",
                "smlad {a}, {t}, {x1}, {a}",
                ".endr",
                // Two columns left: a halfword per row, its upper lanes zero.
                ".if {tail}",
                "ldrd {x0}, {x1}, [{xq}], #8",
                "ldrh {w}, [{pa}, #{cols}]",
                "sxtb16 {t}, {w}, ror #8",
                "sxtb16 {w}, {w}",
                "smlad {b}, {w}, {x0}, {b}",
                "smlad {b}, {t}, {x1}, {b}",
                "ldrh {w}, [{pa}], #2",
                "sxtb16 {t}, {w}, ror #8",
                "sxtb16 {w}, {w}",
                "smlad {a}, {w}, {x0}, {a}",
                "smlad {a}, {t}, {x1}, {a}",
                ".endif",
                "strd {a}, {b}, [{acc}], #8",
                "sub {xq}, {xq}, #{xbytes}",
                "add {pa}, {pa}, #{cols}",
                "subs {np}, {np}, #1",
                "bne 3b",
                words = const COLS / 4,
                tail = const COLS % 4 / 2,
                cols = const COLS,
                xbytes = const COLS.div_ceil(4) * 8,
                pa = inout(reg) w => _,
                xq = inout(reg) xp => _,
                acc = inout(reg) acc => _,
                np = inout(reg) pairs => _,
                a = out(reg) _,
                b = out(reg) _,
                w = out(reg) _,
                t = out(reg) _,
                x0 = out(reg) _,
                x1 = out(reg) _,
                options(nostack),
            );
        }
    }

    /// `(Σ wa[i] · x[i], Σ wb[i] · x[i])` for `wa.len() / 8` blocks of 8 terms: two rows in one
    /// pass, each packed input word loaded once for both. Weights load with LDR (any
    /// alignment: rows of a blob start where they fall). 16 terms × 2 rows per iteration in
    /// 46 instructions (1.44 per MAC); a last block of 8 in 22 straight-line ones.
    ///
    /// # Safety
    /// `xp` must point to ≥ `wa.len() / 2` initialised words of the packed input, 8-byte
    /// aligned, and `wb.len() ≥ wa.len()`.
    #[inline]
    unsafe fn dot2_packed(wa: &[u8], wb: &[u8], xp: *const u32) -> (i32, i32) {
        let blocks = (wa.len() / 8).min(wb.len() / 8);
        let (mut a, mut b) = (0i32, 0i32);
        let mut pa = wa.as_ptr();
        let mut pb = wb.as_ptr();
        let mut xq = xp;
        let n16 = blocks / 2;
        if n16 > 0 {
            // SAFETY: reads 16·n16 bytes of each row and 8·n16 packed words; registers only.
            unsafe {
                core::arch::asm!(
                    "2:",
                    rows2!(),
                    rows2!(),
                    rows2!(),
                    rows2!(),
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    a = inout(reg) a,
                    b = inout(reg) b,
                    pa = inout(reg) pa,
                    pb = inout(reg) pb,
                    xq = inout(reg) xq,
                    n = inout(reg) n16 => _,
                    w = out(reg) _,
                    t = out(reg) _,
                    x0 = out(reg) _,
                    x1 = out(reg) _,
                    options(nostack, readonly),
                );
            }
        }
        if blocks % 2 == 1 {
            // SAFETY: the remaining 8 bytes of each row and 4 packed words; registers only.
            unsafe {
                core::arch::asm!(
                    rows2!(),
                    rows2!(),
                    a = inout(reg) a,
                    b = inout(reg) b,
                    pa = inout(reg) pa => _,
                    pb = inout(reg) pb => _,
                    xq = inout(reg) xq => _,
                    w = out(reg) _,
                    t = out(reg) _,
                    x0 = out(reg) _,
                    x1 = out(reg) _,
                    options(nostack, readonly),
                );
            }
        }
        (a, b)
    }

    /// `Σ w[i] · x[i]` for `w.len() / 8` blocks of 8 terms.
    ///
    /// # Safety
    /// `xp` must point to ≥ `w.len() / 2` initialised words of the packed input, 8-byte aligned.
    #[inline]
    unsafe fn dot_packed(w: &[u8], xp: *const u32) -> i32 {
        let blocks = w.len() / 8;
        let mut acc: i32 = 0;
        let mut wp = w.as_ptr();
        let mut xq = xp;
        let n16 = blocks / 2;
        let blocks8 = blocks % 2;
        if n16 > 0 {
            // SAFETY: reads 16·n16 ≤ w.len() bytes of `w` (LDR: any alignment) and 8·n16 ≤
            // MAX_COLS / 2 words of `xp` (8-byte aligned); writes registers only.
            unsafe {
                core::arch::asm!(
                    "2:",
                    "ldr {w0}, [{wp}], #4",
                    "ldr {w1}, [{wp}], #4",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w0}, ror #8",
                    "sxtb16 {w0}, {w0}",
                    "smlad {acc}, {w0}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w1}, ror #8",
                    "sxtb16 {w1}, {w1}",
                    "smlad {acc}, {w1}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "ldr {w0}, [{wp}], #4",
                    "ldr {w1}, [{wp}], #4",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w0}, ror #8",
                    "sxtb16 {w0}, {w0}",
                    "smlad {acc}, {w0}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w1}, ror #8",
                    "sxtb16 {w1}, {w1}",
                    "smlad {acc}, {w1}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    acc = inout(reg) acc,
                    wp = inout(reg) wp,
                    xq = inout(reg) xq,
                    n = inout(reg) n16 => _,
                    w0 = out(reg) _,
                    w1 = out(reg) _,
                    t = out(reg) _,
                    x0 = out(reg) _,
                    x1 = out(reg) _,
                    options(nostack, readonly),
                );
            }
        }
        if blocks8 > 0 {
            // SAFETY: reads the remaining 8·blocks8 bytes of `w` (any alignment: LDR) and
            // 4·blocks8 words of `xp`; writes registers only.
            unsafe {
                core::arch::asm!(
                    "2:",
                    "ldr {w0}, [{wp}], #4",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w0}, ror #8",
                    "sxtb16 {w0}, {w0}",
                    "smlad {acc}, {w0}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "ldr {w0}, [{wp}], #4",
                    "ldrd {x0}, {x1}, [{xq}], #8",
                    "sxtb16 {t}, {w0}, ror #8",
                    "sxtb16 {w0}, {w0}",
                    "smlad {acc}, {w0}, {x0}, {acc}",
                    "smlad {acc}, {t}, {x1}, {acc}",
                    "subs {n}, {n}, #1",
                    "bne 2b",
                    acc = inout(reg) acc,
                    wp = inout(reg) wp => _,
                    xq = inout(reg) xq => _,
                    n = inout(reg) blocks8 => _,
                    w0 = out(reg) _,
                    t = out(reg) _,
                    x0 = out(reg) _,
                    x1 = out(reg) _,
                    options(nostack, readonly),
                );
            }
        }
        acc
    }
}

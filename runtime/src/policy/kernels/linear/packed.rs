//! The host's packed kernels, for x86-64 hosts (the simulation host and the evaluation run
//! every learned episode through [`super::linear`]; the robot targets never build this).
//!
//! The blob's row-major int8 weights suit a core that walks one row against the input (the
//! Cortex-M4's SMLAD, the AVX2 `vpmaddwd` row kernel), but a wide vector core then spends
//! much of its time summing each row's lanes and requantising row by row. So the host keeps a
//! second, re-laid copy of each layer ([`QLinear::host_pack`],
//! [`Weights::host_pack`](crate::policy::Weights::host_pack)): for column pair `p`, the rows
//! `r, r + 1, …` side by side as i16 pairs `(w[r, 2p], w[r, 2p + 1])`. One multiply-add of a
//! weight vector against one broadcast pair of the input then adds two columns' products into
//! a vector of rows' accumulators, which come out one row per lane, ready for the vector
//! requantisation — no horizontal sums. Up to five inputs share every weight load.
//!
//! Two kernels read the copy: sixteen rows per `vpdpwssd` where the CPU has AVX-512 VNNI
//! (`avx512`), eight per `vpmaddwd` + `vpaddd` on any AVX2 CPU (`avx2`). Both are the
//! wrapping forms (not `vpdpwssds`): each i8 × i16 product fits i32, and the pair and the
//! accumulator are summed mod 2^32, as the portable kernel sums. The order of the terms
//! changes no bit (`tests/kernels.rs` compares every path with the portable kernel and a
//! scalar reference, and the determinism digests pin whole episodes).
use super::avx2::usable_rows;
use super::QLinear;
use crate::policy::arch::GRU_IN;
use crate::policy::blob::Weights;
use std::{boxed::Box, vec, vec::Vec};

/// Widest layer input the kernels pack, in column pairs: the architecture's widest
/// ([`GRU_IN`]); a wider layer (or a layer without a packed copy) runs the row kernels.
const MAX_PAIRS: usize = GRU_IN / 2;

/// Most inputs one call shares the weight loads between (AVX-512: five inputs of 64 rows,
/// twenty accumulators of the 32 registers).
const MAX_TOKENS: usize = 5;

/// Whether this CPU runs a packed kernel (AVX2; `std` caches the answer): where making the
/// copies is worth it.
#[inline]
pub fn available() -> bool {
    std::is_x86_feature_detected!("avx2")
}

/// Set by [`use_avx512`]`(false)`.
static NO_AVX512: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);

/// Whether the packed kernels may use AVX-512 where the CPU has it (the default), or run the
/// AVX2 one everywhere: for comparing the two (tests, timings). The bits are the same either
/// way.
pub fn use_avx512(on: bool) {
    NO_AVX512.store(!on, core::sync::atomic::Ordering::Relaxed);
}

/// Whether this CPU has AVX-512 (F, BW, VL, DQ) and VNNI, and [`use_avx512`] allows it.
#[inline]
fn has_avx512() -> bool {
    !NO_AVX512.load(core::sync::atomic::Ordering::Relaxed)
        && std::is_x86_feature_detected!("avx512f")
        && std::is_x86_feature_detected!("avx512bw")
        && std::is_x86_feature_detected!("avx512vl")
        && std::is_x86_feature_detected!("avx512dq")
        && std::is_x86_feature_detected!("avx512vnni")
}

/// Rows of the packed copy: `rows` rounded up to whole vectors of sixteen.
fn padded_rows(l: &QLinear<'_>) -> usize {
    l.rows.next_multiple_of(16)
}

/// Column pairs of the packed copy (an odd width gets a zero column).
fn pairs(l: &QLinear<'_>) -> usize {
    l.cols.div_ceil(2)
}

/// `l`'s weights re-laid for the kernel: entry `p · R + r` (`R` = rows rounded up to 16) is
/// the i16 pair `w[r, 2p] | w[r, 2p + 1] << 16`, every padding row and column 0.
fn pack(l: &QLinear<'_>) -> Box<[i32]> {
    let (rows16, pairs) = (padded_rows(l), pairs(l));
    let mut out = vec![0i32; rows16 * pairs].into_boxed_slice();
    for r in 0..l.rows {
        let row = l.w.get(r * l.cols..(r + 1) * l.cols).unwrap_or(&[]);
        for (c, w) in row.iter().enumerate() {
            let v = i32::from(*w as i8) & 0xffff;
            if let Some(e) = out.get_mut((c / 2) * rows16 + r) {
                *e |= if c % 2 == 0 { v } else { v << 16 };
            }
        }
    }
    out
}

/// One layer's packed copy, borrowing the weights it was made from (so those bytes stay as
/// they are for as long as the copy lives).
#[derive(Debug)]
pub struct LayerPack<'a> {
    src: &'a [u8],
    data: Box<[i32]>,
}

impl<'a> QLinear<'a> {
    /// This layer's packed copy (twice its int8 weights' bytes). Worth making where
    /// [`available`] holds; elsewhere the kernels never read it.
    pub fn host_pack(&self) -> LayerPack<'a> {
        LayerPack {
            src: self.w,
            data: pack(self),
        }
    }

    /// This layer with `p` attached, so that on a CPU with AVX-512 VNNI [`super::linear`]
    /// runs the packed kernel (the same bits as every other path). If `p` was not packed
    /// from these very weights, the layer keeps running unpacked.
    pub fn with_host_pack<'b>(&self, p: &'b LayerPack<'a>) -> QLinear<'b>
    where
        'a: 'b,
    {
        let mut l: QLinear<'b> = *self;
        if core::ptr::eq(l.w, p.src) && p.data.len() == padded_rows(&l) * pairs(&l) {
            l.packed = &p.data;
        }
        l
    }
}

/// The packed copies of every dense layer of one blob's [`Weights`]
/// ([`Weights::with_host_pack`] hands them to the kernels).
#[derive(Debug)]
pub struct HostPack<'a> {
    layers: Vec<LayerPack<'a>>,
}

impl<'a> Weights<'a> {
    /// Every dense layer, in a fixed order.
    fn layers_mut(&mut self) -> [&mut QLinear<'a>; 18] {
        let [e0, e1] = &mut self.ego;
        let [h0, h1] = &mut self.human;
        let c = &mut self.cross;
        let t = &mut self.team;
        [
            e0,
            e1,
            h0,
            h1,
            &mut c.q,
            &mut c.k,
            &mut c.v,
            &mut c.o,
            &mut self.gru_ego.ih,
            &mut self.gru_ego.hh,
            &mut t.q,
            &mut t.k,
            &mut t.v,
            &mut t.o,
            &mut self.gru_int.ih,
            &mut self.gru_int.hh,
            &mut self.head_speed,
            &mut self.head_turn,
        ]
    }

    /// The packed copies of these weights' dense layers (about twice the int8 weights'
    /// bytes; see [`QLinear::host_pack`]).
    pub fn host_pack(&self) -> HostPack<'a> {
        let mut w = *self;
        HostPack {
            layers: w.layers_mut().map(|l| l.host_pack()).into(),
        }
    }

    /// These weights with the layers of `p` attached ([`QLinear::with_host_pack`], layer by
    /// layer).
    pub fn with_host_pack<'b>(&self, p: &'b HostPack<'a>) -> Weights<'b>
    where
        'a: 'b,
    {
        let mut w: Weights<'b> = *self;
        for (l, lp) in w.layers_mut().into_iter().zip(&p.layers) {
            *l = l.with_host_pack(lp);
        }
        w
    }
}

/// `outs[t] = linear(l, xs[t])` for each of the `T` (1 to [`MAX_TOKENS`]) inputs through the
/// packed copy, each output exactly [`super::linear_portable`]'s. Returns `false` (nothing
/// written) where no packed kernel applies — no packed copy of the right size, a CPU without
/// AVX2, a layer wider than [`MAX_PAIRS`] pairs, more than [`MAX_TOKENS`] inputs or an input
/// outside i16 — and the caller runs another path.
#[inline]
pub(super) fn linear_tokens<const T: usize, I, O>(
    l: &QLinear<'_>,
    xs: [&[I]; T],
    outs: [&mut [O]; T],
    conv: &impl Fn(i64) -> O,
) -> bool
where
    I: Copy + Into<i32>,
{
    if l.packed.is_empty() || !available() {
        return false;
    }
    let Some((xp, pairs)) = inputs(l, xs) else {
        return false;
    };
    let n = usable_rows(l, outs.iter().map(|o| o.len()).min().unwrap_or(0));
    if has_avx512() {
        // SAFETY: the CPU has AVX-512 (F, BW, VL, DQ) and VNNI (checked just above).
        unsafe { avx512::rows(l, &xp, pairs, n, outs, conv) };
    } else {
        // SAFETY: the CPU has AVX2 (checked first).
        unsafe { avx2::rows(l, &xp, pairs, n, outs, conv) };
    }
    true
}

/// The inputs as i16, zero past their ends (the portable kernel's missing terms), two
/// adjacent entries being the little-endian i32 pair the kernels broadcast, and the layer's
/// column pairs; `None` where the kernels do not apply (see [`linear_tokens`]).
#[inline(always)]
fn inputs<const T: usize, I: Copy + Into<i32>>(
    l: &QLinear<'_>,
    xs: [&[I]; T],
) -> Option<([[i16; 2 * MAX_PAIRS]; T], usize)> {
    let (rows16, pairs) = (padded_rows(l), pairs(l));
    if !(1..=MAX_TOKENS).contains(&T)
        || l.cols == 0
        || pairs > MAX_PAIRS
        || l.packed.len() != rows16 * pairs
    {
        return None;
    }
    let mut xp = [[0i16; 2 * MAX_PAIRS]; T];
    // Checked, not branched, per entry, so that the copy vectorises.
    let mut fits = true;
    for (d, x) in xp.iter_mut().zip(xs) {
        for (d, v) in d.iter_mut().zip(x.iter().take(l.cols)) {
            let v: i32 = (*v).into();
            fits &= i32::from(v as i16) == v;
            *d = v as i16;
        }
    }
    fits.then_some((xp, pairs))
}

/// The pair `2p, 2p + 1` of a packed input, as the i32 the kernels broadcast.
///
/// # Safety
/// `p < MAX_PAIRS`.
#[inline(always)]
unsafe fn pair(x: &[i16; 2 * MAX_PAIRS], p: usize) -> i32 {
    // SAFETY: 2p + 2 ≤ 2·MAX_PAIRS, x's length (the caller's contract).
    unsafe { x.as_ptr().add(2 * p).cast::<i32>().read_unaligned() }
}

/// The output conversion of the rows `r .. r + q.len()` below `n` (a clamp and a narrowing,
/// for every conversion the policy uses), over a plain array: the compiler vectorises it.
#[inline(always)]
fn convert<O>(q: &[i32], r: usize, n: usize, out: &mut [O], conv: &impl Fn(i64) -> O) {
    let k = n.saturating_sub(r).min(q.len());
    if let Some(o) = out.get_mut(r..r + k) {
        for (o, v) in o.iter_mut().zip(q) {
            *o = conv(i64::from(*v));
        }
    }
}

/// Sixteen rows per `vpdpwssd` (AVX-512 VNNI).
mod avx512 {
    use super::{convert, padded_rows, pair, QLinear, MAX_PAIRS};
    use core::arch::x86_64::{
        __m512i, _mm256_maskz_loadu_epi16, _mm512_add_epi32, _mm512_add_epi64, _mm512_and_si512,
        _mm512_cvtepi16_epi32, _mm512_cvtepu8_epi32, _mm512_dpwssd_epi32, _mm512_loadu_si512,
        _mm512_mask_blend_epi32, _mm512_maskz_loadu_epi32, _mm512_maskz_mov_epi32,
        _mm512_max_epi64, _mm512_min_epi64, _mm512_movepi32_mask, _mm512_mul_epi32,
        _mm512_set1_epi32, _mm512_set1_epi64, _mm512_setzero_si512, _mm512_slli_epi64,
        _mm512_sllv_epi64, _mm512_srai_epi32, _mm512_srav_epi64, _mm512_srli_epi64,
        _mm512_storeu_si512, _mm512_sub_epi64, _mm512_xor_si512, _mm_maskz_loadu_epi8,
    };

    /// Every row below `n` of every input, in blocks of up to eight vectors (one input) or
    /// four (two to five inputs), then the last vectors one by one.
    ///
    /// # Safety
    /// The CPU must have AVX-512 (F, BW, VL, DQ) and VNNI; `pairs ≤ MAX_PAIRS`, `n ≤ rows`.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vnni,avx2")]
    pub(super) fn rows<const T: usize, O>(
        l: &QLinear<'_>,
        xp: &[[i16; 2 * MAX_PAIRS]; T],
        pairs: usize,
        n: usize,
        mut outs: [&mut [O]; T],
        conv: &impl Fn(i64) -> O,
    ) {
        let mut r = 0;
        if T == 1 {
            // One input: eight vectors at a time keep the multiply-adds independent.
            while r + 128 <= n {
                rows_block::<T, 8, O>(l, xp, pairs, r, n, &mut outs, conv);
                r += 128;
            }
        }
        while r + 64 <= n {
            rows_block::<T, 4, O>(l, xp, pairs, r, n, &mut outs, conv);
            r += 64;
        }
        while r < n {
            // The padding rows of the last vector are read (zeros) but not written.
            rows_block::<T, 1, O>(l, xp, pairs, r, n, &mut outs, conv);
            r += 16;
        }
    }

    /// Rows `r .. r + 16·B` (those below `n`) of every input: `B` vectors of sixteen rows' sums,
    /// each weight vector loaded once for all `T` inputs, then requantised.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vnni,avx2")]
    fn rows_block<const T: usize, const B: usize, O>(
        l: &QLinear<'_>,
        xp: &[[i16; 2 * MAX_PAIRS]; T],
        pairs: usize,
        r: usize,
        n: usize,
        outs: &mut [&mut [O]; T],
        conv: &impl Fn(i64) -> O,
    ) {
        let rows16 = padded_rows(l);
        // The caller's bounds: r < n ≤ rows, so r + 16·B ≤ rows16 where B > 1 is asked for only
        // with 16·B rows left, and the last vector (B = 1) lies inside the padding.
        if r + 16 * B > rows16 || l.packed.len() < rows16 * pairs {
            return;
        }
        let w = l.packed.as_ptr();
        let mut acc = [[_mm512_setzero_si512(); B]; T];
        for p in 0..pairs {
            // SAFETY: p·rows16 + r + 16·B ≤ pairs·rows16 ≤ packed.len() (checked above).
            let wv: [__m512i; B] = core::array::from_fn(|b| unsafe {
                _mm512_loadu_si512(w.add(p * rows16 + r + 16 * b).cast())
            });
            for (a, x) in acc.iter_mut().zip(xp) {
                // SAFETY: p < pairs ≤ MAX_PAIRS (the caller's contract).
                let xv = _mm512_set1_epi32(unsafe { pair(x, p) });
                for (a, wv) in a.iter_mut().zip(&wv) {
                    *a = _mm512_dpwssd_epi32(*a, *wv, xv);
                }
            }
        }
        for (a, out) in acc.iter().zip(outs.iter_mut()) {
            let mut q = [[0i32; 16]; B];
            for (b, (v, q)) in a.iter().zip(q.iter_mut()).enumerate() {
                *q = requant16(l, r + 16 * b, n, *v);
            }
            convert(q.as_flattened(), r, n, out, conv);
        }
    }

    /// `rescale_i32_in_range(sum.saturating_add(bias), m, shift)` for the rows `row .. row + 16`
    /// below `n` (lane j: row + j; the lanes past `n` are 0), the i64 formula
    /// `sat_i32((p + 2^(s−1)) >> s)` with `p = a · m`, which the scalar rule equals for every
    /// input (`tests/kernels.rs`): AVX-512 has the 64-bit arithmetic shifts and compares AVX2
    /// lacks, so one branch-free sequence covers every shift in `1..=62` (what
    /// [`QLinear::checked`] guarantees for every row).
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx2")]
    fn requant16(l: &QLinear<'_>, row: usize, n: usize, sum: __m512i) -> [i32; 16] {
        let k = n.saturating_sub(row).min(16);
        let lanes: u16 = if k >= 16 { u16::MAX } else { (1u16 << k) - 1 };
        let mut out = [0i32; 16];
        if k == 0
            || l.bias.len() < 4 * (row + k)
            || l.mult.len() < 2 * (row + k)
            || l.shift.len() < row + k
        {
            return out;
        }
        // SAFETY: the masked loads read only the lanes below k, whose bytes lie inside bias, mult
        // and shift (checked above); `out` is 64 bytes.
        unsafe {
            let bias = _mm512_maskz_loadu_epi32(lanes, l.bias.as_ptr().add(4 * row).cast());
            let m = _mm512_cvtepi16_epi32(_mm256_maskz_loadu_epi16(
                lanes,
                l.mult.as_ptr().add(2 * row).cast(),
            ));
            let s = _mm512_cvtepu8_epi32(_mm_maskz_loadu_epi8(
                lanes,
                l.shift.as_ptr().add(row).cast(),
            ));
            // Saturating i32 add: on overflow (both operands' signs differ from the sum's) the
            // bound of the sum's sign.
            let t = _mm512_add_epi32(sum, bias);
            let over = _mm512_movepi32_mask(_mm512_and_si512(
                _mm512_xor_si512(sum, t),
                _mm512_xor_si512(bias, t),
            ));
            let bound = _mm512_xor_si512(_mm512_srai_epi32::<31>(sum), _mm512_set1_epi32(i32::MAX));
            let a = _mm512_mask_blend_epi32(over, t, bound);
            // Even lanes in their 64-bit elements, odd lanes moved down; results narrowed back.
            let even = round64(
                _mm512_mul_epi32(a, m),
                _mm512_and_si512(s, _mm512_set1_epi64(0xffff_ffff)),
            );
            let odd = round64(
                _mm512_mul_epi32(_mm512_srli_epi64::<32>(a), _mm512_srli_epi64::<32>(m)),
                _mm512_srli_epi64::<32>(s),
            );
            let r = _mm512_mask_blend_epi32(0xaaaa, even, _mm512_slli_epi64::<32>(odd));
            _mm512_storeu_si512(out.as_mut_ptr().cast(), _mm512_maskz_mov_epi32(lanes, r));
        }
        out
    }

    /// `sat_i32((p + 2^(s−1)) >> s)` in eight 64-bit lanes (`|p| < 2^46`, `s` in `1..=62`), each
    /// result in its lane's low word.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn round64(p: __m512i, s: __m512i) -> __m512i {
        let one = _mm512_set1_epi64(1);
        let half = _mm512_sllv_epi64(one, _mm512_sub_epi64(s, one));
        let q = _mm512_srav_epi64(_mm512_add_epi64(p, half), s);
        _mm512_max_epi64(
            _mm512_min_epi64(q, _mm512_set1_epi64(i64::from(i32::MAX))),
            _mm512_set1_epi64(i64::from(i32::MIN)),
        )
    }
}

/// Eight rows per `vpmaddwd` + `vpaddd` (AVX2), requantised by the row kernel's vector rule.
mod avx2 {
    use super::super::avx2::{requant8, rescale_in_range, store};
    use super::{convert, padded_rows, pair, QLinear, MAX_PAIRS};
    use core::arch::x86_64::{
        __m256i, _mm256_add_epi32, _mm256_cvtepi16_epi32, _mm256_cvtepu8_epi32, _mm256_loadu_si256,
        _mm256_madd_epi16, _mm256_set1_epi32, _mm256_setzero_si256, _mm_loadl_epi64,
        _mm_loadu_si128,
    };

    /// Every row below `n` of every input, in blocks of up to eight vectors (one input), four
    /// (two inputs) or two (three to five: at most ten accumulators of the 16 registers),
    /// then the last vectors one by one.
    ///
    /// # Safety
    /// The CPU must have AVX2; `pairs ≤ MAX_PAIRS`, `n ≤ rows`.
    #[target_feature(enable = "avx2")]
    pub(super) fn rows<const T: usize, O>(
        l: &QLinear<'_>,
        xp: &[[i16; 2 * MAX_PAIRS]; T],
        pairs: usize,
        n: usize,
        mut outs: [&mut [O]; T],
        conv: &impl Fn(i64) -> O,
    ) {
        let mut r = 0;
        if T == 1 {
            while r + 64 <= n {
                rows_block::<T, 8, O>(l, xp, pairs, r, n, &mut outs, conv);
                r += 64;
            }
        }
        if T <= 2 {
            while r + 32 <= n {
                rows_block::<T, 4, O>(l, xp, pairs, r, n, &mut outs, conv);
                r += 32;
            }
        }
        while r + 16 <= n {
            rows_block::<T, 2, O>(l, xp, pairs, r, n, &mut outs, conv);
            r += 16;
        }
        while r < n {
            // The padding rows of the last vector are read (zeros) but not written.
            rows_block::<T, 1, O>(l, xp, pairs, r, n, &mut outs, conv);
            r += 8;
        }
    }

    /// Rows `r .. r + 8·B` (those below `n`) of every input: `B` vectors of eight rows' sums,
    /// each weight vector loaded once for all `T` inputs, then requantised.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn rows_block<const T: usize, const B: usize, O>(
        l: &QLinear<'_>,
        xp: &[[i16; 2 * MAX_PAIRS]; T],
        pairs: usize,
        r: usize,
        n: usize,
        outs: &mut [&mut [O]; T],
        conv: &impl Fn(i64) -> O,
    ) {
        let rows16 = padded_rows(l);
        // The caller's bounds: r < n ≤ rows and r a multiple of 8, so the last vector lies
        // inside the padding to 16.
        if r + 8 * B > rows16 || l.packed.len() < rows16 * pairs {
            return;
        }
        let w = l.packed.as_ptr();
        let mut acc = [[_mm256_setzero_si256(); B]; T];
        for p in 0..pairs {
            // SAFETY: p·rows16 + r + 8·B ≤ pairs·rows16 ≤ packed.len() (checked above).
            let wv: [__m256i; B] = core::array::from_fn(|b| unsafe {
                _mm256_loadu_si256(w.add(p * rows16 + r + 8 * b).cast())
            });
            for (a, x) in acc.iter_mut().zip(xp) {
                // SAFETY: p < pairs ≤ MAX_PAIRS (the caller's contract).
                let xv = _mm256_set1_epi32(unsafe { pair(x, p) });
                for (a, wv) in a.iter_mut().zip(&wv) {
                    *a = _mm256_add_epi32(*a, _mm256_madd_epi16(*wv, xv));
                }
            }
        }
        for (a, out) in acc.iter().zip(outs.iter_mut()) {
            let mut q = [[0i32; 8]; B];
            for (b, (v, q)) in a.iter().zip(q.iter_mut()).enumerate() {
                *q = requant(l, r + 8 * b, n, *v);
            }
            convert(q.as_flattened(), r, n, out, conv);
        }
    }

    /// `rescale_i32_in_range(sum.saturating_add(bias), m, shift)` for the rows `row .. row + 8`
    /// below `n` (lane j: row + j; the lanes past `n` are 0): the row kernel's vector rule for
    /// a whole vector, the scalar rule for a last, partial one (or a shift the vector rule
    /// does not take).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn requant(l: &QLinear<'_>, row: usize, n: usize, sum: __m256i) -> [i32; 8] {
        let k = n.saturating_sub(row).min(8);
        if k == 8
            && l.bias.len() >= 4 * (row + 8)
            && l.mult.len() >= 2 * (row + 8)
            && l.shift.len() >= row + 8
        {
            // SAFETY: rows row .. row + 8 lie inside bias (4 bytes each), mult (2) and shift
            // (1), checked just above.
            let done = unsafe {
                let b = _mm256_loadu_si256(l.bias.as_ptr().add(4 * row).cast());
                let m = _mm256_cvtepi16_epi32(_mm_loadu_si128(l.mult.as_ptr().add(2 * row).cast()));
                let sh = _mm256_cvtepu8_epi32(_mm_loadl_epi64(l.shift.as_ptr().add(row).cast()));
                requant8(sum, b, m, sh)
            };
            if let Some(v) = done {
                return v;
            }
        }
        let mut out = [0i32; 8];
        for (j, (o, s)) in out.iter_mut().zip(store(sum)).enumerate().take(k) {
            if let (Some(b), Some(rq)) = (l.bias_at(row + j), l.requant_at(row + j)) {
                *o = rescale_in_range(s.saturating_add(b), rq.m.to_bits(), rq.shift);
            }
        }
        out
    }
}

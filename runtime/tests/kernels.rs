//! Each integer kernel against a plain f64 reference, within stated bounds (tract's
//! `reference()` + `check()` pattern, under proptest).
use cisense_runtime::policy::arch::{D, GATES, HEADS, HEAD_DIM};
use cisense_runtime::policy::kernels::{
    attention, gru_cell, linear, sat_i16, softmax_q15, Kv, QLinear, Requant, Table, TableKind,
};
use proptest::prelude::*;

fn table_bytes(k: TableKind) -> Vec<u8> {
    k.generate().iter().flat_map(|v| v.to_le_bytes()).collect()
}

struct Owned {
    rows: usize,
    cols: usize,
    w: Vec<u8>,
    bias: Vec<u8>,
    mult: Vec<u8>,
    shift: Vec<u8>,
}

impl Owned {
    fn new(w: &[i8], bias: &[i32], rq: &[Requant], cols: usize) -> Owned {
        Owned {
            rows: bias.len(),
            cols,
            w: w.iter().map(|v| *v as u8).collect(),
            bias: bias.iter().flat_map(|b| b.to_le_bytes()).collect(),
            mult: rq.iter().flat_map(|r| r.m.to_le_bytes()).collect(),
            shift: rq.iter().map(|r| r.shift).collect(),
        }
    }
    fn view(&self) -> QLinear<'_> {
        QLinear::checked(
            self.rows,
            self.cols,
            &self.w,
            &self.bias,
            &self.mult,
            &self.shift,
        )
        .unwrap()
    }
}

/// Runs `f` on `l` with the host's packed copy attached: on an x86-64 CPU, once with the
/// AVX-512 VNNI kernel where the CPU has it (else the AVX2 one again) and once with the AVX2
/// packed kernel; elsewhere `f` sees `l` as it is. So every comparison below also covers
/// those kernels. (The switch is process-wide, and a test running beside this one may take
/// either kernel meanwhile: the bits are the same.)
fn on_packed<R>(l: &QLinear<'_>, mut f: impl FnMut(&QLinear<'_>) -> R) -> Vec<R> {
    #[cfg(target_arch = "x86_64")]
    {
        use cisense_runtime::policy::kernels::linear::packed::use_avx512;
        let p = l.host_pack();
        let out = [true, false]
            .map(|avx512| {
                use_avx512(avx512);
                f(&l.with_host_pack(&p))
            })
            .into();
        use_avx512(true);
        out
    }
    #[cfg(not(target_arch = "x86_64"))]
    vec![f(l)]
}

/// The bias add saturates on every path (the AVX2 kernel's eight-row blocks included): rows
/// whose products sum near ±2^28 with biases near ±2^31, at the common shifts and the others.
#[test]
fn linear_saturates_the_bias_add_on_every_path() {
    use cisense_runtime::policy::kernels::linear::{linear_portable, rescale};
    use cisense_runtime::policy::kernels::sat_i32;
    let (rows, cols) = (19, 64);
    let w: Vec<i8> = (0..rows * cols)
        .map(|i| if (i / cols) % 2 == 0 { 127 } else { -128 })
        .collect();
    let x = vec![i16::MAX; cols];
    let bias: Vec<i32> = (0..rows)
        .map(|r| match r % 4 {
            0 => i32::MAX - 1000,
            1 => i32::MIN + 1000,
            2 => -(1 << 20),
            _ => 1 << 20,
        })
        .collect();
    for shift in [1u8, 15, 16, 24, 32, 33, 47, 62] {
        let rq: Vec<Requant> = (0..rows)
            .map(|r| Requant {
                m: cisense_runtime::q::Q15::from_bits(16_384 + 800 * r as i16),
                shift,
            })
            .collect();
        let o = Owned::new(&w, &bias, &rq, cols);
        let (mut a, mut b) = (vec![0i64; rows], vec![0i64; rows]);
        linear(&o.view(), &x, &mut a, |v| v);
        linear_portable(&o.view(), &x, &mut b, |v| v);
        for p in on_packed(&o.view(), |l| {
            let mut p = vec![0i64; rows];
            linear(l, &x, &mut p, |v| v);
            p
        }) {
            assert_eq!(p, b, "packed, shift {shift}");
        }
        for r in 0..rows {
            let acc = (0..cols).fold(0i32, |s, c| {
                s.wrapping_add(i32::from(w[r * cols + c]) * i32::from(x[c]))
            });
            let want = i64::from(sat_i32(rescale(
                acc.saturating_add(bias[r]),
                rq[r].m.to_bits(),
                shift,
            )));
            assert_eq!((a[r], b[r]), (want, want), "row {r}, shift {shift}");
        }
    }
}

/// Tables, exhaustively over every input: sigmoid ≤ 1e-4, tanh ≤ 5e-4, exp ≤ 6e-4 absolute
/// (interpolation error of 1/16-wide segments plus Q0.15 rounding).
#[test]
fn tables_against_f64_exhaustively() {
    for (kind, bound) in [
        (TableKind::Sigmoid, 1e-4),
        (TableKind::Tanh, 5e-4),
        (TableKind::Exp, 6e-4),
    ] {
        let b = table_bytes(kind);
        let t = Table::checked(&b).unwrap();
        let mut worst = 0.0f64;
        for raw in i16::MIN..=i16::MAX {
            let (got, x) = match kind {
                TableKind::Exp => {
                    let d = i32::from(raw) * 2 - 1; // Q.12 over [−16, 0]
                    let d = d.min(0);
                    (t.exp(d), f64::from(d) / 4096.0)
                }
                _ => (t.gate(raw), f64::from(raw) / 4096.0),
            };
            let err = (f64::from(got) / 32768.0 - kind.reference(x)).abs();
            worst = worst.max(err);
        }
        println!("{kind:?}: worst abs error {worst:.2e}");
        assert!(worst <= bound, "{kind:?}: {worst}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Requant: |out − acc·M| ≤ 0.5 + |acc·M|·2⁻¹⁴ (Q15 multiplier ≥ 2¹⁴ → relative
    /// multiplier error ≤ 2⁻¹⁵, plus the final rounding).
    #[test]
    fn linear_against_f64(
        rows in 1usize..6,
        cols in 1usize..129,
        seed in any::<u64>(),
        mult in 1e-7f64..2.0,
    ) {
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let w: Vec<i8> = (0..rows * cols).map(|_| next() as i8).collect();
        let bias: Vec<i32> = (0..rows).map(|_| (next() as i32) >> 8).collect();
        let x: Vec<i16> = (0..cols).map(|_| next() as i16).collect();
        let rq: Vec<Requant> = (0..rows).map(|_| Requant::from_real(mult)).collect();
        let o = Owned::new(&w, &bias, &rq, cols);
        let mut out = vec![0i64; rows];
        linear(&o.view(), &x, &mut out, |v| v);
        for r in 0..rows {
            let acc: f64 = f64::from(bias[r]) + (0..cols).map(|c| f64::from(w[r * cols + c]) * f64::from(x[c])).sum::<f64>();
            let want = acc * mult;
            let err = (out[r] as f64 - want).abs();
            prop_assert!(err <= 0.5 + want.abs() * 2f64.powi(-14) + 1e-9, "row {r}: got {} want {want}", out[r]);
        }
    }

    /// The 32-bit requantisation every layer uses is the i64 formula, saturated to i32, for
    /// any accumulator, multiplier (negative ones too, which blobs refuse) and shift
    /// (out-of-range shifts clamp alike).
    #[test]
    fn rescale_i32_is_the_saturated_i64_rescale(acc in any::<i32>(), m in any::<i16>(), shift in any::<u8>()) {
        use cisense_runtime::policy::kernels::linear::{rescale, rescale_i32};
        use cisense_runtime::policy::kernels::sat_i32;
        prop_assert_eq!(rescale_i32(acc, m, shift), sat_i32(rescale(acc, m, shift)));
    }

    /// The dispatching kernel (SMLAD where the target has it, `cfg(cisense_dsp)`; the AVX2
    /// build of the portable kernel on x86-64 hosts that have AVX2, as this test's host
    /// usually does) and the portable one both equal an exact integer reference (wrapping i32 sums, the requant in
    /// i64) bit for bit, for int16 and int8 inputs, on random shapes and values, x shorter
    /// than a row included. On the DSP boards the firmware self-test runs the same comparison
    /// of the two paths (`firmware/src/selftest.rs`, `check_kernels`).
    #[test]
    fn linear_paths_equal_the_integer_reference(
        rows in 1usize..24,
        cols in 1usize..200,
        short in 0usize..3,
        seed in any::<u64>(),
        m in 0i16..i16::MAX,
        shift in 1u8..63,
    ) {
        use cisense_runtime::policy::kernels::linear::{linear_portable, rescale};
        use cisense_runtime::policy::kernels::sat_i32;
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let w: Vec<i8> = (0..rows * cols).map(|_| next() as i8).collect();
        let bias: Vec<i32> = (0..rows).map(|_| (next() as i32) >> (next() % 24)).collect();
        let xlen = cols.saturating_sub(short * cols / 3);
        let x16: Vec<i16> = (0..xlen).map(|_| next() as i16).collect();
        let x8: Vec<i8> = (0..xlen).map(|_| next() as i8).collect();
        let rq: Vec<Requant> = (0..rows).map(|_| Requant { m: cisense_runtime::q::Q15::from_bits(m), shift }).collect();
        let o = Owned::new(&w, &bias, &rq, cols);
        fn reference<I: Copy + Into<i32>>(w: &[i8], bias: &[i32], rq: Requant, cols: usize, x: &[I], r: usize) -> i64 {
            let acc = (0..cols.min(x.len()))
                .fold(0i32, |a, c| a.wrapping_add(i32::from(w[r * cols + c]) * x[c].into()));
            i64::from(sat_i32(rescale(acc.saturating_add(bias[r]), rq.m.to_bits(), rq.shift)))
        }
        let (mut a, mut b) = (vec![0i64; rows], vec![0i64; rows]);
        linear(&o.view(), &x16, &mut a, |v| v);
        linear_portable(&o.view(), &x16, &mut b, |v| v);
        for r in 0..rows {
            let want = reference(&w, &bias, rq[r], cols, &x16, r);
            prop_assert_eq!(a[r], want);
            prop_assert_eq!(b[r], want);
        }
        linear(&o.view(), &x8, &mut a, |v| v);
        linear_portable(&o.view(), &x8, &mut b, |v| v);
        for r in 0..rows {
            let want = reference(&w, &bias, rq[r], cols, &x8, r);
            prop_assert_eq!(a[r], want);
            prop_assert_eq!(b[r], want);
        }
        // An output shorter or longer than the layer (extra entries untouched), an input
        // longer than a row (the extra terms ignored).
        let xl: Vec<i16> = (0..cols + 5).map(|_| next() as i16).collect();
        let len = (rows + 2).saturating_sub(2 * short);
        let (mut a, mut b) = (vec![7i64; len], vec![7i64; len]);
        linear(&o.view(), &xl, &mut a, |v| v);
        linear_portable(&o.view(), &xl, &mut b, |v| v);
        prop_assert_eq!(&a, &b);
        prop_assert!(a.iter().skip(rows).all(|v| *v == 7));
    }

    /// The token kernel (`linear_tokens`: on x86-64 hosts with AVX2 each weight chunk widened
    /// once for all inputs, on DSP cores SMLAD over interleaved inputs) gives every input
    /// exactly the portable kernel's outputs, for one to five inputs, every row with its own
    /// multiplier and shift (so an eight-row block mixes the requantiser's shift ranges),
    /// widths that are and are not multiples of 16, and outputs of the layer's length or
    /// shorter.
    #[test]
    fn linear_tokens_equal_the_portable_kernel_per_input(
        rows in 1usize..40,
        cols in 1usize..140,
        seed in any::<u64>(),
        short in 0usize..3,
    ) {
        use cisense_runtime::policy::kernels::linear::{linear_portable, linear_tokens};
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let w: Vec<i8> = (0..rows * cols).map(|_| next() as i8).collect();
        let bias: Vec<i32> = (0..rows).map(|_| (next() as i32) >> (next() % 24)).collect();
        let rq: Vec<Requant> = (0..rows)
            .map(|_| Requant { m: cisense_runtime::q::Q15::from_bits((1 << 14) + (next() % (1 << 14)) as i16), shift: 1 + (next() % 62) as u8 })
            .collect();
        let o = Owned::new(&w, &bias, &rq, cols);
        let l = o.view();
        let x: Vec<Vec<i16>> = (0..5).map(|_| (0..cols).map(|_| next() as i16).collect()).collect();
        let len = rows.saturating_sub(short);
        let want: Vec<Vec<i64>> = x.iter().map(|x| {
            let mut out = vec![7i64; len];
            linear_portable(&l, x, &mut out, |v| v);
            out
        }).collect();
        let mut got = vec![vec![7i64; len]; 5];
        {
            let [g0, g1, g2, g3, g4] = &mut got[..] else { unreachable!() };
            linear_tokens(&l, [&x[0][..]], [&mut g0[..]], |v| v);
            prop_assert_eq!(&*g0, &want[0]);
            linear_tokens(&l, [&x[0][..], &x[1][..]], [&mut g0[..], &mut g1[..]], |v| v);
            prop_assert_eq!(&*g1, &want[1]);
            linear_tokens(&l, [&x[0][..], &x[1][..], &x[2][..]], [&mut g0[..], &mut g1[..], &mut g2[..]], |v| v);
            prop_assert_eq!(&*g2, &want[2]);
            linear_tokens(&l, [&x[0][..], &x[1][..], &x[2][..], &x[3][..]], [&mut g0[..], &mut g1[..], &mut g2[..], &mut g3[..]], |v| v);
            prop_assert_eq!(&*g3, &want[3]);
            linear_tokens(
                &l,
                [&x[0][..], &x[1][..], &x[2][..], &x[3][..], &x[4][..]],
                [&mut g0[..], &mut g1[..], &mut g2[..], &mut g3[..], &mut g4[..]],
                |v| v,
            );
        }
        prop_assert_eq!(&got, &want);
    }

    /// The host's packed kernel (AVX-512 VNNI: sixteen rows per vector, up to eight vectors
    /// per block for one input and four for two to five) gives every input exactly the
    /// portable kernel's outputs: layers of up to 200 rows (whole blocks, whole vectors and a
    /// partial last one), widths odd and even, up to and past the widest it packs (128; a
    /// wider layer runs another path), int8 and int16 inputs, inputs shorter than a row,
    /// outputs shorter than the layer (the rest untouched), every row with its own
    /// multiplier and shift, and biases near the saturation bounds.
    #[test]
    fn packed_kernel_equals_the_portable_one(
        rows in 1usize..200,
        cols in 1usize..140,
        seed in any::<u64>(),
        short in 0usize..3,
    ) {
        use cisense_runtime::policy::kernels::linear::{linear_portable, linear_tokens};
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let w: Vec<i8> = (0..rows * cols).map(|_| next() as i8).collect();
        let bias: Vec<i32> = (0..rows)
            .map(|_| match next() % 8 { 0 => i32::MAX - (next() % 4096) as i32, 1 => i32::MIN + (next() % 4096) as i32, _ => (next() as i32) >> (next() % 24) })
            .collect();
        let rq: Vec<Requant> = (0..rows)
            .map(|_| Requant { m: cisense_runtime::q::Q15::from_bits((next() % (1 << 15)) as i16), shift: 1 + (next() % 62) as u8 })
            .collect();
        let o = Owned::new(&w, &bias, &rq, cols);
        let xlen = cols.saturating_sub(short * cols / 3);
        let x: Vec<Vec<i16>> = (0..5).map(|_| (0..xlen).map(|_| next() as i16).collect()).collect();
        let x8: Vec<i8> = (0..xlen).map(|_| next() as i8).collect();
        let len = rows.saturating_sub(short * rows / 3);
        let want: Vec<Vec<i64>> = x.iter().map(|x| {
            let mut out = vec![7i64; len];
            linear_portable(&o.view(), x, &mut out, |v| v);
            out
        }).collect();
        let mut want8 = vec![7i64; len];
        linear_portable(&o.view(), &x8, &mut want8, |v| v);
        let runs = on_packed(&o.view(), |l| {
            let mut got = vec![vec![7i64; len]; 5];
            let mut got8 = vec![7i64; len + 3];
            linear(l, &x8, &mut got8, |v| v);
            let [g0, g1, g2, g3, g4] = &mut got[..] else { unreachable!() };
            linear(l, &x[0], g0, |v| v);
            linear_tokens(l, [&x[1][..], &x[2][..]], [&mut g1[..], &mut g2[..]], |v| v);
            linear_tokens(l, [&x[3][..], &x[4][..], &x[0][..]], [&mut g3[..], &mut g4[..], &mut g0[..]], |v| v);
            let mut got5 = vec![vec![7i64; len]; 5];
            let [g0, g1, g2, g3, g4] = &mut got5[..] else { unreachable!() };
            linear_tokens(
                l,
                [&x[0][..], &x[1][..], &x[2][..], &x[3][..], &x[4][..]],
                [&mut g0[..], &mut g1[..], &mut g2[..], &mut g3[..], &mut g4[..]],
                |v| v,
            );
            (got, got8, got5)
        });
        for (got, got8, got5) in runs {
            prop_assert_eq!(&got, &want);
            prop_assert_eq!(&got8[..len], &want8[..]);
            prop_assert!(got8[len..].iter().all(|v| *v == 7) || len < rows);
            prop_assert_eq!(&got5, &want);
        }
    }

    /// The requantisation at its rounding boundaries: accumulators (the biases, the input
    /// being 0) placed within a few units of `(k + ½) · 2^s / m` for every shift, eight rows
    /// with their own multipliers and shifts per block, so the vector requantiser of the
    /// AVX2 kernel meets the ties and near-ties of each shift range; the dispatching kernel
    /// equals the portable one on every row.
    #[test]
    fn requantisation_at_its_rounding_boundaries(seed in any::<u64>()) {
        use cisense_runtime::policy::kernels::linear::linear_portable;
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); s >> 11 };
        let rows = 64;
        let mut bias = Vec::new();
        let mut rq = Vec::new();
        for r in 0..rows {
            let shift = 1 + ((r as u64 * 7 + next()) % 62) as u8;
            let m = (1i64 << 14) + (next() % (1 << 14)) as i64;
            let reach = ((1i64 << 31) * m) >> shift.min(60); // |k| · 2^s / m below 2^31
            let k = (next() as i64 % (reach.max(1) + 1)) * if next() % 2 == 0 { 1 } else { -1 };
            let tie = ((2 * k + 1) << shift.min(62) as i64 >> 1) as f64 / m as f64;
            let acc = (tie.round() as i64 + (next() % 5) as i64 - 2).clamp(i32::MIN.into(), i32::MAX.into());
            bias.push(acc as i32);
            rq.push(Requant { m: cisense_runtime::q::Q15::from_bits(m as i16), shift });
        }
        let w = vec![0i8; rows];
        let o = Owned::new(&w, &bias, &rq, 1);
        let (mut a, mut b) = (vec![0i64; rows], vec![0i64; rows]);
        linear(&o.view(), &[0i16], &mut a, |v| v);
        linear_portable(&o.view(), &[0i16], &mut b, |v| v);
        prop_assert_eq!(&a, &b);
        for p in on_packed(&o.view(), |l| {
            let mut p = vec![0i64; rows];
            linear(l, &[0i16], &mut p, |v| v);
            p
        }) {
            prop_assert_eq!(&p, &b);
        }
    }

    /// Softmax weights e_j / Σe within 2e-3 of the f64 softmax of the same Q.12 scores.
    #[test]
    fn softmax_against_f64(scores in prop::collection::vec(-40_000i32..40_000, 1..34)) {
        let b = table_bytes(TableKind::Exp);
        let t = Table::checked(&b).unwrap();
        let mut e = scores.clone();
        let sm = softmax_q15(&mut e, &t);
        let max = scores.iter().copied().max().unwrap();
        let z: f64 = scores.iter().map(|s| (f64::from(s - max) / 4096.0).exp()).sum();
        for (s, w) in scores.iter().zip(&e) {
            let want = (f64::from(s - max) / 4096.0).exp() / z;
            let got = f64::from(*w) / f64::from(sm.sum);
            prop_assert!((got - want).abs() <= 2e-3, "got {got} want {want}");
        }
    }

    /// Attention: each output within 0.5 % of max|v| (+1 LSB) of f64 attention over the same
    /// integer q, k (12-bit, the full ±2047 range), v with the real score multiplier (scaled
    /// so the scores span what int8 queries and keys gave at 1e-3…0.5).
    #[test]
    fn attention_against_f64(n in 1usize..34, seed in any::<u64>(), smult in (1e-3f64 / 256.0)..(0.5 / 256.0)) {
        use cisense_runtime::policy::kernels::QK_MAX;
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let span = 2 * u32::from(QK_MAX as u16) + 1;
        let mut q = [0i16; D];
        q.iter_mut().for_each(|v| *v = (next() % span) as i16 - QK_MAX);
        let toks: Vec<Kv> = (0..n).map(|_| {
            let mut kv = Kv::default();
            kv.k.iter_mut().for_each(|v| *v = (next() % span) as i16 - QK_MAX);
            kv.v.iter_mut().for_each(|v| *v = next() as i16);
            kv
        }).collect();
        let rq = Requant::from_real(smult);
        let b = table_bytes(TableKind::Exp);
        let t = Table::checked(&b).unwrap();
        let mut out = [0i16; D];
        attention(&q, toks.iter(), rq, &t, &mut out);
        for h in 0..HEADS {
            let lo = h * HEAD_DIM;
            let sc: Vec<f64> = toks.iter().map(|kv| {
                let dot: f64 = (lo..lo + HEAD_DIM).map(|i| f64::from(q[i]) * f64::from(kv.k[i])).sum();
                dot * rq.real() / 4096.0
            }).collect();
            let mx = sc.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let z: f64 = sc.iter().map(|s| (s - mx).exp()).sum();
            for d in lo..lo + HEAD_DIM {
                let want: f64 = sc.iter().zip(&toks).map(|(s, kv)| (s - mx).exp() / z * f64::from(kv.v[d])).sum();
                let vmax = toks.iter().map(|kv| f64::from(kv.v[d]).abs()).fold(0.0, f64::max);
                prop_assert!((f64::from(out[d]) - want).abs() <= 5e-3 * vmax + 1.0, "dim {d}: got {} want {want}", out[d]);
            }
        }
    }

    /// GRU cell: new h within 2e-3 (Q0.15 units: ~66 LSB) of an f64 PyTorch GRU cell run on the
    /// same integer inputs with the same real multipliers (gate pre-activations clamped to the
    /// Q3.12 range, as the integer cell saturates them).
    #[test]
    fn gru_against_f64(seed in any::<u64>()) {
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as u32 };
        let cols = 2 * D;
        let w_ih: Vec<i8> = (0..GATES * cols).map(|_| next() as i8).collect();
        let w_hh: Vec<i8> = (0..GATES * D).map(|_| next() as i8).collect();
        let b_ih: Vec<i32> = (0..GATES).map(|_| (next() as i32) >> 12).collect();
        let b_hh: Vec<i32> = (0..GATES).map(|_| (next() as i32) >> 12).collect();
        // x at scale 1/8192 ≈ int16 activations up to ±4; weights at 0.05/127.
        let m_ih = (1.0 / 8192.0) * (0.05 / 127.0) * 4096.0;
        let m_hh = (1.0 / 32768.0) * (0.3 / 127.0) * 4096.0;
        let rq_ih = Requant::from_real(m_ih);
        let rq_hh = Requant::from_real(m_hh);
        let ih = Owned::new(&w_ih, &b_ih, &vec![rq_ih; GATES], cols);
        let hh = Owned::new(&w_hh, &b_hh, &vec![rq_hh; GATES], D);
        let x: Vec<i16> = (0..cols).map(|_| next() as i16).collect();
        let mut h = [0i16; D];
        h.iter_mut().for_each(|v| *v = next() as i16);
        let h0 = h;
        let (sb, tb) = (table_bytes(TableKind::Sigmoid), table_bytes(TableKind::Tanh));
        let (sig, tanh) = (Table::checked(&sb).unwrap(), Table::checked(&tb).unwrap());
        let mut gates = [[0i16; GATES]; 2];
        gru_cell(&ih.view(), &hh.view(), &x, &mut h, &sig, &tanh, &mut gates);
        let pre = |w: &[i8], b: &[i32], v: &[f64], cols: usize, m: f64, r: usize| -> f64 {
            (f64::from(b[r]) + (0..cols).map(|c| f64::from(w[r * cols + c]) * v[c]).sum::<f64>()) * m / 4096.0
        };
        let xv: Vec<f64> = x.iter().map(|v| f64::from(*v)).collect();
        let hv: Vec<f64> = h0.iter().map(|v| f64::from(*v)).collect();
        let cl = |v: f64| v.clamp(-8.0, 8.0 - 1.0 / 4096.0);
        let sg = |v: f64| 1.0 / (1.0 + (-v).exp());
        for k in 0..D {
            let gi = |g: usize| cl(pre(&w_ih, &b_ih, &xv, cols, rq_ih.real(), g * D + k));
            let gh = |g: usize| cl(pre(&w_hh, &b_hh, &hv, D, rq_hh.real(), g * D + k));
            let r = sg(cl(gi(0) + gh(0)));
            let z = sg(cl(gi(1) + gh(1)));
            let n = cl(gi(2) + r * gh(2)).tanh();
            let want = (1.0 - z) * n + z * hv[k] / 32768.0;
            let got = f64::from(h[k]) / 32768.0;
            prop_assert!((got - want).abs() <= 2e-3, "unit {k}: got {got} want {want}");
        }
        let _ = sat_i16(0);
    }
}

/// Every shift against the edges of the accumulator and the multiplier, where the 32-bit
/// halves carry, saturate or round at ±½.
#[test]
fn rescale_i32_edges() {
    use cisense_runtime::policy::kernels::linear::{rescale, rescale_i32};
    use cisense_runtime::policy::kernels::sat_i32;
    let accs = [
        i32::MIN,
        i32::MIN + 1,
        -(1 << 30),
        -65537,
        -65536,
        -32769,
        -32768,
        -3,
        -2,
        -1,
        0,
        1,
        2,
        3,
        32767,
        32768,
        65535,
        65536,
        1 << 30,
        i32::MAX - 1,
        i32::MAX,
    ];
    for shift in 0u8..=70 {
        for m in [i16::MIN, -1, 0, 1, 2, 16384, 16385, 32766, 32767] {
            for &acc in &accs {
                assert_eq!(
                    rescale_i32(acc, m, shift),
                    sat_i32(rescale(acc, m, shift)),
                    "acc {acc} m {m} shift {shift}"
                );
            }
        }
    }
}

/// Two million random (acc, m, shift) per shift band against the i64 formula: the SMMULR
/// path (shift 16..=32, where a blob's rows almost all fall) and the two 64-bit paths either
/// side of it, with the multipliers a blob holds ([2^14, 2^15)) and any i16.
#[test]
fn rescale_i32_random_per_shift() {
    use cisense_runtime::policy::kernels::linear::{rescale, rescale_i32};
    use cisense_runtime::policy::kernels::sat_i32;
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for _ in 0..2_000_000 {
        let r = next();
        let acc = r as i32 >> (r >> 59); // every magnitude, not only huge ones
        let m = if r & (1 << 32) == 0 {
            (16384 + (r >> 33) % 16384) as i16
        } else {
            (r >> 40) as i16
        };
        let shift = (1 + next() % 62) as u8;
        assert_eq!(
            rescale_i32(acc, m, shift),
            sat_i32(rescale(acc, m, shift)),
            "acc {acc} m {m} shift {shift}"
        );
    }
}

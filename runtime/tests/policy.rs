//! Policy-level checks: memory budgets, float ≡ integer agreement, per-layer error bounds,
//! permutation invariance, the two-phase contract, sampling, and the blob's checked door.
use cisense_runtime::policy::arch::{self, Obs, Tensor, N_TENSORS};
use cisense_runtime::policy::blob::format::{header, HEADER_LEN};
use cisense_runtime::policy::float::FloatPolicy;
use cisense_runtime::policy::{check, export, synth, BlobError, Policy, PolicyError, Weights};
use cisense_runtime::{Frame, Message, TeamBelief};
use rand_core::SeedableRng;
use std::sync::OnceLock;

fn blob() -> &'static (export::OwnedWeights, Vec<u8>) {
    static B: OnceLock<(export::OwnedWeights, Vec<u8>)> = OnceLock::new();
    B.get_or_init(|| synth::random_blob(1))
}

/// The test blob in paper mode (same seed, same tensors).
fn paper_blob() -> &'static (export::OwnedWeights, Vec<u8>) {
    static B: OnceLock<(export::OwnedWeights, Vec<u8>)> = OnceLock::new();
    B.get_or_init(|| synth::random_blob_obs(1, Obs::Paper))
}

fn blob_of(obs: Obs) -> &'static (export::OwnedWeights, Vec<u8>) {
    match obs {
        Obs::Belief => blob(),
        Obs::Paper => paper_blob(),
    }
}

fn weights() -> Weights<'static> {
    Weights::from_bytes(&blob().1).expect("test blob is valid")
}

const MODES: [Obs; 2] = [Obs::Belief, Obs::Paper];

#[test]
fn memory_budgets() {
    // State + scratch for MAX_HUMANS = 32, MAX_ROBOTS = 10, plus the weights view it borrows
    // and the team belief it observes with (the robot holds one): the Cortex-M4 budget is
    // 24 KiB of RAM for all three, 128 KiB of flash for the blob.
    let policy = core::mem::size_of::<Policy<'static, 32, 10>>();
    let view = core::mem::size_of::<Weights<'static>>();
    let belief = core::mem::size_of::<TeamBelief>();
    println!(
        "policy state+scratch {policy} B, weights view {view} B, team belief {belief} B \
         (total {} B of 24 KiB), blob {} B (of 128 KiB)",
        policy + view + belief,
        blob().1.len()
    );
    assert!(policy <= 16 * 1024, "policy is {policy} bytes");
    assert!(policy + view <= 16 * 1024);
    assert!(policy + view + belief <= 24 * 1024);
    assert_eq!(
        blob().1.len(),
        paper_blob().1.len(),
        "modes differ in one byte's value only"
    );
    assert!(
        blob().1.len() <= 128 * 1024,
        "blob is {} bytes",
        blob().1.len()
    );
}

#[test]
fn greedy_agreement_on_10k_frames() {
    // 40 episodes × 50 steps × 1–10 robots ≈ 10.8k robot-steps, team sizes 1…10, crowds 0…30.
    let eps = synth::episodes(7, 40, 50);
    for obs in MODES {
        agreement_in(obs, &eps);
    }
}

fn agreement_in(obs: Obs, eps: &[export::RecordedFrames]) {
    let (fw, b) = blob_of(obs);
    let w = Weights::from_bytes(b).expect("test blob is valid");
    assert_eq!(w.obs, obs);
    let a = check::agreement(fw, &w, check::team_steps(eps));
    println!("{obs:?}: {a:?} rate {:.4}", a.rate());
    assert!(a.frames >= 10_000, "only {} frames", a.frames);
    assert!(a.rate() >= 0.99, "greedy agreement {:.4}", a.rate());
    // Logits within a stated tolerance: 0.15 absolute worst case (logits span ±4 here; belief
    // mode attends over every human of the belief, up to 30 tokens a step, and its worst case
    // over 10.8k steps measures 0.12), 0.02 mean.
    assert!(
        a.max_logit_err <= 0.15,
        "max logit error {}",
        a.max_logit_err
    );
    assert!(
        a.mean_logit_err <= 0.02,
        "mean logit error {}",
        a.mean_logit_err
    );
}

/// Per-layer error after one step from reset (no recurrent drift), as a fraction of the
/// tensor's largest float magnitude. Bounds are ~2× what the test blob measures, so a
/// regression in any kernel or in the quantiser trips the layer it is in.
#[test]
fn per_layer_error_bounds() {
    for obs in MODES {
        per_layer_error_bounds_in(obs);
    }
}

fn per_layer_error_bounds_in(obs: Obs) {
    let (fw, b) = blob_of(obs);
    let w = Weights::from_bytes(b).expect("test blob is valid");
    let bound = |t: Tensor| match t {
        Tensor::EgoIn | Tensor::HumIn => 1e-6,
        Tensor::Ego1 | Tensor::Hum1 => 0.02,
        Tensor::HRob | Tensor::Token | Tensor::CrossV => 0.025,
        _ => 0.04,
    };
    let mut err = [0f32; N_TENSORS];
    let mut mx = [0f32; N_TENSORS];
    for ep in synth::episodes(11, 6, 30) {
        for rs in &ep {
            let (st, prior) = (&rs.frames, &rs.prior);
            let mut fps: Vec<_> = st.iter().map(|_| FloatPolicy::new(fw)).collect();
            let mut qps: Vec<Policy> = st.iter().map(|_| Policy::new(&w)).collect();
            let (mut fr, mut qr) = (check::FloatTrace::default(), check::QuantTrace::new(&w));
            let fm: Vec<_> = fps
                .iter_mut()
                .zip(st)
                .map(|(p, f)| p.observe_probed(f, prior, &mut fr))
                .collect();
            let qm: Vec<_> = qps
                .iter_mut()
                .zip(st)
                .map(|(p, f)| p.observe_probed(f, prior, &mut qr))
                .collect();
            for (p, q) in fps.iter_mut().zip(qps.iter_mut()) {
                p.act_probed(&fm, &mut fr).unwrap();
                q.act_probed(&qm, &mut qr).unwrap();
            }
            assert_eq!(fr.0.len(), qr.0.len());
            for ((t, a), (t2, b)) in fr.0.iter().zip(&qr.0) {
                assert_eq!(t, t2);
                for (x, y) in a.iter().zip(b) {
                    err[t.index()] = err[t.index()].max((x - y).abs());
                    mx[t.index()] = mx[t.index()].max(x.abs());
                }
            }
        }
    }
    for t in Tensor::ALL {
        let rel = err[t.index()] / mx[t.index()].max(1e-6);
        println!(
            "{obs:?} {t:?}: max err {:.5} (max |x| {:.3}, rel {rel:.4})",
            err[t.index()],
            mx[t.index()]
        );
        assert!(
            rel <= bound(t),
            "{t:?}: relative error {rel} > {}",
            bound(t)
        );
    }
}

/// The most crowded frame of a synthetic episode and the belief it was observed with.
fn some_frame() -> (Frame, TeamBelief) {
    let eps = synth::episode(3, 3, 30, 40);
    eps.into_iter()
        .flat_map(|s| s.frames.into_iter().map(move |f| (f, s.prior.clone())))
        .max_by_key(|(f, _)| f.detections.len())
        .unwrap()
}

#[test]
fn detections_in_any_order_give_the_same_bits() {
    for obs in MODES {
        detections_in_any_order_in(obs);
    }
}

fn detections_in_any_order_in(obs: Obs) {
    let w = Weights::from_bytes(&blob_of(obs).1).unwrap();
    let (f, b) = some_frame();
    assert!(f.detections.len() >= 4, "need a crowded frame");
    let mut base = Policy::<32, 10>::new(&w);
    let m0 = base.observe(&f, &b);
    let mut rng = rand_pcg::Pcg32::seed_from_u64(5);
    for _ in 0..20 {
        let mut g = f.clone();
        // Fisher–Yates with the test's own generator.
        for i in (1..g.detections.len()).rev() {
            let j = (rand_core::RngCore::next_u32(&mut rng) as usize) % (i + 1);
            g.detections.swap(i, j);
        }
        let mut p = Policy::<32, 10>::new(&w);
        // The state is order-free; the message's detections are the frame's, in its order.
        assert_eq!(p.observe(&g, &b).h_ego, m0.h_ego);
    }
}

#[test]
fn messages_in_any_order_and_own_included_or_not() {
    let w = weights();
    let ep = synth::episode(4, 5, 20, 3);
    let step = &ep[2];
    let mut pols: Vec<Policy> = (0..5).map(|_| Policy::new(&w)).collect();
    let mut msgs = Vec::new();
    for st in &ep[..3] {
        msgs = pols
            .iter_mut()
            .zip(&st.frames)
            .map(|(p, f)| p.observe(f, &st.prior))
            .collect();
        if !std::ptr::eq(st, step) {
            for p in pols.iter_mut() {
                p.act(&msgs).unwrap();
            }
        }
    }
    let p0 = pols[0].clone();
    let reference = pols[0].act_logits(&msgs).unwrap();
    let mut rev = msgs.clone();
    rev.reverse();
    let without_own: Vec<Message> = msgs.iter().filter(|m| m.robot != 0).cloned().collect();
    let mut dup = msgs.clone();
    dup.extend_from_slice(&msgs);
    for variant in [rev, without_own, dup] {
        let mut p = p0.clone();
        assert_eq!(p.act_logits(&variant).unwrap(), reference);
    }
}

/// The team's keys and values computed once (`team_kv`) give every robot the logits of its
/// own `act_logits`, bit for bit: the full team, its own message missing, its own message
/// stale (another step's state), and a team at capacity without it (an error, as `act`).
#[test]
fn shared_team_keys_give_each_robots_own_logits() {
    let w = weights();
    let ep = synth::episode(4, 5, 20, 5);
    let mut pols: Vec<Policy> = (0..5).map(|_| Policy::new(&w)).collect();
    let mut stale: Vec<Message> = Vec::new();
    for (t, st) in ep.iter().take(4).enumerate() {
        let msgs: Vec<Message> = pols
            .iter_mut()
            .zip(&st.frames)
            .map(|(p, f)| p.observe(f, &st.prior))
            .collect();
        let team = pols[0].team_kv(&msgs).unwrap();
        let without_0: Vec<Message> = msgs.iter().filter(|m| m.robot != 0).cloned().collect();
        let team_without_0 = pols[0].team_kv(&without_0).unwrap();
        for (r, p) in pols.iter_mut().enumerate() {
            let want = p.clone().act_logits(&msgs).unwrap();
            assert_eq!(
                p.clone().act_logits_shared(&team).unwrap(),
                want,
                "t {t} robot {r}"
            );
            if r == 0 {
                assert_eq!(p.clone().act_logits_shared(&team_without_0).unwrap(), want);
            }
            if !stale.is_empty() {
                // Another step's message of this robot: `act` reads its state instead.
                let mut old: Vec<Message> = msgs.clone();
                old[r] = stale[r].clone();
                let got = p.clone().act_logits_shared(&pols_team(&w, &old)).unwrap();
                assert_eq!(got, p.clone().act_logits(&old).unwrap(), "stale, robot {r}");
            }
            p.act_logits_shared(&team).unwrap();
        }
        stale = msgs;
    }
    let (f, b) = some_frame();
    let mut p = Policy::<32, 10>::new(&w);
    let own = p.observe(&f, &b);
    let full: Vec<Message> = (1..11u8).map(|r| with_robot(own.clone(), r)).collect();
    let team = p.team_kv(&full).unwrap();
    let before = p.state().clone();
    assert_eq!(
        p.act_logits_shared(&team),
        Err(PolicyError::TooManyRobots { capacity: 10 })
    );
    assert_eq!(p.state(), &before, "state unchanged on error");
    assert_eq!(
        p.team_kv(&[full.clone(), vec![with_robot(own, 0)]].concat())
            .err(),
        Some(PolicyError::TooManyRobots { capacity: 10 })
    );
}

fn pols_team(w: &Weights<'static>, msgs: &[Message]) -> cisense_runtime::policy::TeamKv<10> {
    Policy::<32, 10>::new(w).team_kv(msgs).unwrap()
}

fn with_robot(mut m: Message, r: u8) -> Message {
    m.robot = r;
    m
}

#[test]
fn team_sizes_one_to_capacity_and_overflow_is_an_error() {
    let w = weights();
    let (f, b) = some_frame();
    let mut p = Policy::<32, 10>::new(&w);
    let own = p.observe(&f, &b);
    assert!(p.act(&[]).is_ok(), "team of one");
    for n in 1..=10u8 {
        let msgs: Vec<Message> = (0..n).map(|r| with_robot(own.clone(), r)).collect();
        assert!(p.clone().act(&msgs).is_ok(), "team of {n}");
    }
    let msgs: Vec<Message> = (0..11u8).map(|r| with_robot(own.clone(), r)).collect();
    let before = p.state().clone();
    assert_eq!(
        p.act(&msgs),
        Err(PolicyError::TooManyRobots { capacity: 10 })
    );
    assert_eq!(p.state(), &before, "state unchanged on error");
}

#[test]
fn reset_and_sampling_are_deterministic() {
    let w = weights();
    let ep = synth::episode(9, 2, 10, 30);
    let run = |seed: u64| {
        let mut pols: Vec<Policy> = (0..2).map(|_| Policy::new(&w)).collect();
        let mut rng = rand_pcg::Pcg32::seed_from_u64(seed);
        let mut out = Vec::new();
        for st in &ep {
            let msgs: Vec<Message> = pols
                .iter_mut()
                .zip(&st.frames)
                .map(|(p, f)| p.observe(f, &st.prior))
                .collect();
            for p in pols.iter_mut() {
                out.push(p.act_sampled(&msgs, &mut rng).unwrap());
            }
        }
        (out, pols[0].state().clone())
    };
    let (a, sa) = run(1);
    assert_eq!(run(1), (a.clone(), sa.clone()));
    assert_ne!(run(2).0, a, "different seeds sample differently");
    let mut p = Policy::<32, 10>::new(&w);
    p.observe(&ep[0].frames[0], &ep[0].prior);
    p.reset();
    assert_eq!(p.state(), Policy::<32, 10>::new(&w).state());
}

#[test]
fn garbage_frames_do_not_panic() {
    let w = weights();
    let mut p = Policy::<32, 10>::new(&w);
    let (mut f, b) = some_frame();
    f.x = f32::NAN;
    f.heading = f32::INFINITY;
    f.lidar[3] = -1e30;
    if let Some(d) = f.detections.get_mut(0) {
        d.speed = f32::NAN;
        d.x = f32::NEG_INFINITY;
    }
    let m = p.observe(&f, &b);
    let _ = p.act(&[m]).unwrap();
}

#[test]
fn checked_observe_rejects_bad_frames_and_keeps_state() {
    let w = weights();
    let mut p = Policy::<32, 10>::new(&w);
    let mut limits = cisense_runtime::FrameLimits::DEFAULT;
    limits.humans = 32;
    limits.robots = 10;
    let (good, b) = some_frame();
    let m = p
        .observe_checked(&good, &b, &limits)
        .expect("synthetic frame is valid");
    let _ = p.act(&[m]).unwrap();
    let before = p.state().clone();
    for bad in [
        Frame {
            x: f32::NAN,
            ..good.clone()
        },
        Frame {
            speed: 99.0,
            ..good.clone()
        },
        Frame {
            y: -3.0,
            ..good.clone()
        },
        Frame {
            robot: 10,
            ..good.clone()
        },
    ] {
        assert!(p.observe_checked(&bad, &b, &limits).is_err());
        assert_eq!(p.state(), &before, "state changed on a rejected frame");
    }
}

#[test]
fn macs_for_the_default_case() {
    assert!(arch::macs(0, 1) < arch::macs(5, 5));
    assert!(arch::macs(20, 10) > arch::macs(5, 5));
    // One more human token costs its MLP, its key and value and its attention terms.
    let per_token = arch::HUM_IN * arch::D + 3 * arch::D * arch::D + 3 * arch::D;
    assert_eq!(arch::macs(21, 5) - arch::macs(20, 5), per_token as u64);
    // Belief mode reads every human of the belief (20 here); paper mode the visible ones —
    // measured on synthetic episodes with 20 humans and 5 robots.
    let eps: Vec<_> = (0..8).map(|s| synth::episode(s, 5, 20, 100)).collect();
    let frames: Vec<&Frame> = eps.iter().flatten().flat_map(|s| &s.frames).collect();
    let visible =
        frames.iter().map(|f| f.detections.len()).sum::<usize>() as f64 / frames.len() as f64;
    let paper = |k: usize| arch::macs(k, 5) as f64;
    let paper_mean = paper(visible.floor() as usize)
        + (visible - visible.floor())
            * (paper(visible.floor() as usize + 1) - paper(visible.floor() as usize));
    println!(
        "MACs per robot-step at 20 humans / 5 robots: belief mode {}, paper mode {:.0} \
         (mean {visible:.2} visible), paper worst case (all 20 visible) {}",
        arch::macs(20, 5),
        paper_mean,
        arch::macs(20, 5)
    );
    assert!(visible < 20.0);
}

// ----- the checked door -----

fn reseal(blob: &mut [u8]) {
    let h = header(&blob[HEADER_LEN..]);
    // Keep the (possibly edited) version/scheme/dims, recompute only the CRC.
    let crc = cisense_runtime::policy::blob::format::checksum(&blob[..24], &blob[HEADER_LEN..]);
    let _ = h;
    blob[24..28].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn blob_door_rejects_with_typed_errors() {
    let good = blob().1.clone();
    assert!(Weights::from_bytes(&good).is_ok());
    assert_eq!(
        Weights::from_bytes(&good[..10]).unwrap_err(),
        BlobError::TooShort
    );
    let mut b = good.clone();
    b[0] = b'X';
    assert_eq!(Weights::from_bytes(&b).unwrap_err(), BlobError::Magic);
    let mut b = good.clone();
    b[4] = 3;
    assert_eq!(Weights::from_bytes(&b).unwrap_err(), BlobError::Version(3));
    // The paper-only format 1 is refused, and the message says what to do.
    let mut b = good.clone();
    b[4] = 1;
    let e = Weights::from_bytes(&b).unwrap_err();
    assert_eq!(e, BlobError::Version(1));
    assert!(e.to_string().contains("re-export"), "{e}");
    let mut b = good.clone();
    b[6] = 9;
    assert_eq!(Weights::from_bytes(&b).unwrap_err(), BlobError::Scheme(9));
    // Scheme 1 (int8 attention queries and keys: the same layout, other scales) is refused
    // too, with what to do, not silently read at the 12-bit scheme's scales.
    let mut b = good.clone();
    b[6] = 1;
    let e = Weights::from_bytes(&b).unwrap_err();
    assert_eq!(e, BlobError::Scheme(1));
    assert!(e.to_string().contains("re-export"), "{e}");
    let mut b = good.clone();
    b[12] = 32;
    assert_eq!(
        Weights::from_bytes(&b).unwrap_err(),
        BlobError::Arch("hidden")
    );
    let mut b = good.clone();
    b[28] = 1;
    assert_eq!(Weights::from_bytes(&b).unwrap_err(), BlobError::Reserved);
    let mut b = good.clone();
    b.push(0);
    assert!(matches!(
        Weights::from_bytes(&b).unwrap_err(),
        BlobError::PayloadLength { .. }
    ));
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] ^= 1;
    assert!(matches!(
        Weights::from_bytes(&b).unwrap_err(),
        BlobError::Checksum { .. }
    ));
    // A payload that passes the CRC but not the shape checks: the first linear's row count
    // is its first byte after the mode (one byte), the 7 f32 norms and 18 f32 scales.
    let mut b = good.clone();
    b[HEADER_LEN + 1 + 4 * (7 + N_TENSORS)] = 63;
    reseal(&mut b);
    assert_eq!(
        Weights::from_bytes(&b).unwrap_err(),
        BlobError::Tensor("ego.0")
    );
}

#[test]
fn every_truncation_and_many_corruptions_fail_cleanly() {
    let good = blob().1.clone();
    for n in (0..good.len()).step_by(97) {
        assert!(Weights::from_bytes(&good[..n]).is_err());
    }
    // Corrupt a byte, re-seal the CRC so the parser's deeper checks see it: never a panic,
    // and if it is accepted, the policy runs on it without panicking.
    let (f, fb) = some_frame();
    let mut rng = rand_pcg::Pcg32::seed_from_u64(77);
    for _ in 0..300 {
        let mut b = good.clone();
        let i =
            HEADER_LEN + (rand_core::RngCore::next_u32(&mut rng) as usize) % (b.len() - HEADER_LEN);
        b[i] = rand_core::RngCore::next_u32(&mut rng) as u8;
        reseal(&mut b);
        if let Ok(w) = Weights::from_bytes(&b) {
            let mut p = Policy::<32, 10>::new(&w);
            let m = p.observe(&f, &fb);
            let _ = p.act(&[m]).unwrap();
        }
    }
}

/// The features and the shield take sine and cosine from one `libm::sincosf` (one argument
/// reduction); the simulator's world takes them from `sinf` and `cosf`. They must agree bit
/// for bit, or the shield's prediction and the world's rule part: every f32 was checked once
/// (docs/experiments.md); here every pattern of the headings' range at a stride and 4 M random
/// patterns of the whole line.
#[test]
fn sincosf_is_sinf_and_cosf() {
    let same = |x: f32| {
        let (s, c) = libm::sincosf(x);
        let (s2, c2) = (libm::sinf(x), libm::cosf(x));
        (s.to_bits() == s2.to_bits() || (s.is_nan() && s2.is_nan()))
            && (c.to_bits() == c2.to_bits() || (c.is_nan() && c2.is_nan()))
    };
    // |x| ≤ 4π (headings, their differences, and the shield's turned headings), stride 61.
    let lim = (4.0 * core::f32::consts::PI).to_bits();
    for sign in [0u32, 1 << 31] {
        for b in (0..=lim).step_by(61) {
            let x = f32::from_bits(b | sign);
            assert!(same(x), "sincosf({x:e}) ≠ (sinf, cosf)");
        }
    }
    let mut r = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..4_000_000 {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        let x = f32::from_bits(r as u32);
        assert!(same(x), "sincosf({x:e}) ≠ (sinf, cosf)");
    }
}

/// The human token's ego-frame position (nalgebra's `Rotation2`, inverse-applied) is the
/// explicit `c·dx + s·dy`, `−s·dx + c·dy`, `√(dx² + dy²)` to the bit — what the trainer's
/// features and every recorded frame were computed with — on 200 000 random poses.
#[test]
fn token_ego_frame_is_the_explicit_rotation() {
    use cisense_runtime::policy::features::{human_token, HumanView, Norm};
    let mut r = 0x9e37_79b9_7f4a_7c15u64;
    let mut u = move || {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        (r >> 40) as f32 / (1u64 << 24) as f32
    };
    let n = Norm::DEFAULT;
    let diag = libm::sqrtf(n.width * n.width + n.height * n.height);
    for _ in 0..200_000 {
        let f: Frame = Frame {
            x: u() * 80.0,
            y: u() * 40.0,
            heading: (u() - 0.5) * 7.0,
            ..Frame::default()
        };
        let h = HumanView {
            x: u() * 80.0,
            y: u() * 40.0,
            motion: None,
            age: 0,
        };
        let (s, c) = libm::sincosf(f.heading);
        let (dx, dy) = (h.x - f.x, h.y - f.y);
        let (fwd, left) = (c * dx + s * dy, -s * dx + c * dy);
        let dist = libm::sqrtf(dx * dx + dy * dy);
        let t = human_token(&f, &h, &n);
        let want = [
            (fwd / n.camera_range).clamp(-1.0, 1.0),
            (left / n.camera_range).clamp(-1.0, 1.0),
            (dist / n.camera_range).clamp(-1.0, 1.0),
            (fwd / diag).clamp(-1.0, 1.0),
            (left / diag).clamp(-1.0, 1.0),
        ];
        let got = [t[0], t[1], t[2], t[6], t[7]];
        assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{f:?} {h:?}");
    }
}

//! Golden end-to-end test (microflow `tests/sine.rs` style): a committed blob and committed
//! frames must give the committed messages, logits and actions, byte for byte.
//!
//! Files (runtime/tests/data/):
//! * `policy.cisw` — `synth::random_blob(GOLDEN_SEED)` (deterministic random weights,
//!   calibrated on synthetic frames);
//! * `frames.bin` — 3 robots × 16 steps of `synth::episode`, each frame as `u16` LE length +
//!   postcard; each step is observed with the team belief `synth::priors(12, …)` folds from
//!   the frames before it (12 humans believed at the centre, then the robots' fusion rule);
//! * `expected.bin` — per team step, per robot: the `Message` (postcard, `u16` length
//!   prefix), then the greedy `Action`'s two indices, the sampled action's two indices
//!   (Pcg32 seeded with 42, one generator for the run), then the six Q.12 logits as i32 LE.
//!
//! Regenerate (only when the arithmetic or the format changes on purpose, and say so in the
//! commit):
//! `cargo test -p cisense-runtime --release --test golden -- --ignored regenerate_golden`
use cisense_runtime::policy::{synth, Policy, Weights};
use cisense_runtime::Frame;
use rand_core::SeedableRng;
use std::path::PathBuf;

const GOLDEN_SEED: u64 = 2024;
const ROBOTS: usize = 3;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn encode_frames(frames: &[Vec<Frame>]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    for f in frames.iter().flatten() {
        let b = postcard::to_slice(f, &mut buf).unwrap();
        out.extend_from_slice(&(b.len() as u16).to_le_bytes());
        out.extend_from_slice(b);
    }
    out
}

fn decode_frames(mut bytes: &[u8]) -> Vec<Vec<Frame>> {
    let mut all = Vec::new();
    while bytes.len() >= 2 {
        let n = u16::from_le_bytes([bytes[0], bytes[1]]) as usize;
        all.push(postcard::from_bytes::<Frame>(&bytes[2..2 + n]).unwrap());
        bytes = &bytes[2 + n..];
    }
    all.chunks(ROBOTS).map(|c| c.to_vec()).collect()
}

fn run(blob: &[u8], steps: &[Vec<Frame>]) -> Vec<u8> {
    let w = Weights::from_bytes(blob).unwrap();
    let priors = synth::priors(12, steps);
    assert_eq!(priors.len(), steps.len());
    let mut greedy: Vec<Policy> = (0..ROBOTS).map(|_| Policy::new(&w)).collect();
    let mut sampled = greedy.clone();
    let mut rng = rand_pcg::Pcg32::seed_from_u64(42);
    let mut out = Vec::new();
    let mut buf = [0u8; 512];
    for (st, b) in steps.iter().zip(&priors) {
        let msgs: Vec<_> = greedy
            .iter_mut()
            .zip(st)
            .map(|(p, f)| p.observe(f, b))
            .collect();
        let smsgs: Vec<_> = sampled
            .iter_mut()
            .zip(st)
            .map(|(p, f)| p.observe(f, b))
            .collect();
        for ((p, s), m) in greedy.iter_mut().zip(sampled.iter_mut()).zip(&msgs) {
            let b = postcard::to_slice(m, &mut buf).unwrap();
            out.extend_from_slice(&(b.len() as u16).to_le_bytes());
            out.extend_from_slice(b);
            let l = p.act_logits(&msgs).unwrap();
            let g = l.greedy();
            let a = s.act_sampled(&smsgs, &mut rng).unwrap();
            out.extend_from_slice(&[
                g.speed_index(),
                g.turn_index(),
                a.speed_index(),
                a.turn_index(),
            ]);
            for v in l.speed.iter().chain(&l.turn) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

#[test]
fn golden_blob_frames_give_golden_outputs() {
    let blob = std::fs::read(dir().join("policy.cisw")).expect("committed golden blob");
    let frames = std::fs::read(dir().join("frames.bin")).expect("committed golden frames");
    let expected = std::fs::read(dir().join("expected.bin")).expect("committed golden outputs");
    let steps = decode_frames(&frames);
    assert_eq!(steps.len(), 16);
    let got = run(&blob, &steps);
    assert_eq!(got.len(), expected.len());
    assert!(
        got == expected,
        "golden outputs differ (first at byte {:?})",
        got.iter().zip(&expected).position(|(a, b)| a != b)
    );
}

/// The writer is deterministic: the same seed rebuilds the committed blob bit for bit.
#[test]
fn writer_rebuilds_the_golden_blob() {
    let blob = std::fs::read(dir().join("policy.cisw")).expect("committed golden blob");
    assert!(
        synth::random_blob(GOLDEN_SEED).1 == blob,
        "writer output changed; regenerate on purpose"
    );
}

#[test]
#[ignore]
fn regenerate_golden() {
    let (_, blob) = synth::random_blob(GOLDEN_SEED);
    let steps: Vec<Vec<Frame>> = synth::episode(GOLDEN_SEED, ROBOTS, 12, 16)
        .into_iter()
        .map(|s| s.frames)
        .collect();
    std::fs::create_dir_all(dir()).unwrap();
    std::fs::write(dir().join("policy.cisw"), &blob).unwrap();
    std::fs::write(dir().join("frames.bin"), encode_frames(&steps)).unwrap();
    std::fs::write(dir().join("expected.bin"), run(&blob, &steps)).unwrap();
}

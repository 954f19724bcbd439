//! Arbitrary bytes → the policy's checked blob door `Weights::from_bytes`: no panic. And the
//! single-bit-flip property on the committed test blob (`runtime/tests/data/policy.cisw`, which
//! is `synth::random_blob(2024)`, checked by the runtime's golden test): the first 4 input
//! bytes pick a bit of it to flip; the flipped blob must be rejected, or accepted as an equally
//! valid blob — a `Policy` over it runs observe → act without panic. Once per process a
//! deterministic sweep flips every bit of the 32-byte header and one bit of every 97th payload
//! byte (≈ 1,600 flips; the CRC-32 over header ‖ payload must reject all of them).
#![no_main]
use cisense_runtime::policy::{Policy, Weights};
use cisense_runtime::{BeliefConfig, Frame, Message, TeamBelief, ZoneMap};
use libfuzzer_sys::fuzz_target;
use std::sync::Once;

static SEED: &[u8] = include_bytes!("../../runtime/tests/data/policy.cisw");

fn exercise(w: &Weights<'_>) {
    let mut p: Policy = Policy::new(w);
    let f = Frame {
        x: 5.0,
        y: 5.0,
        ..Frame::default()
    };
    let zones = ZoneMap::new(0, &[]).expect("no zones");
    let b: TeamBelief =
        TeamBelief::new(BeliefConfig::default(), zones, &[[3.0, 4.0], [60.0, 30.0]])
            .expect("belief");
    let m = p.observe(&f, &b);
    let other = Message {
        robot: 1,
        ..m.clone()
    };
    let _ = p.act(&[m, other]);
}

fn flipped(bit: usize) -> Vec<u8> {
    let mut b = SEED.to_vec();
    let bit = bit % (b.len() * 8);
    b[bit / 8] ^= 1 << (bit % 8);
    b
}

fn sweep() {
    let w = Weights::from_bytes(SEED).expect("the committed test blob is valid");
    exercise(&w);
    let bits = (0..32 * 8).chain((32..SEED.len()).step_by(97).map(|i| i * 8 + i % 8));
    for bit in bits {
        let b = flipped(bit);
        assert!(
            Weights::from_bytes(&b).is_err(),
            "single-bit flip at bit {bit} accepted"
        );
    }
}

static SWEEP: Once = Once::new();

fuzz_target!(|data: &[u8]| {
    SWEEP.call_once(sweep);
    if let Ok(w) = Weights::from_bytes(data) {
        exercise(&w);
    }
    if let [a, b, c, d, ..] = *data {
        let b = flipped(u32::from_le_bytes([a, b, c, d]) as usize);
        if let Ok(w) = Weights::from_bytes(&b) {
            exercise(&w);
        }
    }
});

//! Arbitrary bytes → a postcard `Frame` (then up to 12 postcard `Message`s from the rest) →
//! if the frame passes `Frame::validate(FrameLimits::DEFAULT)`: observe (with a fixed team
//! belief of `MAX_HUMANS` humans on a grid, so belief mode encodes every token) → act on a `Policy`
//! over the committed test blob (`runtime/tests/data/policy.cisw` = `synth::random_blob(2024)`),
//! across inputs (the policy keeps its recurrent state between runs, as on a robot). No panic;
//! when `act` returns an error (more distinct robots than the capacity) the policy's state is
//! exactly the clone's taken before the call.
#![no_main]
use cisense_runtime::config::MAX_HUMANS;
use cisense_runtime::policy::{Policy, Weights};
use cisense_runtime::{BeliefConfig, Frame, FrameLimits, Message, TeamBelief, ZoneMap};
use libfuzzer_sys::fuzz_target;
use std::sync::{Mutex, OnceLock};

static SEED: &[u8] = include_bytes!("../../runtime/tests/data/policy.cisw");

fn policy() -> &'static Mutex<Policy<'static>> {
    static W: OnceLock<Weights<'static>> = OnceLock::new();
    static P: OnceLock<Mutex<Policy<'static>>> = OnceLock::new();
    P.get_or_init(|| {
        let w = W.get_or_init(|| Weights::from_bytes(SEED).expect("valid test blob"));
        Mutex::new(Policy::new(w))
    })
}

fn belief() -> &'static TeamBelief {
    static B: OnceLock<TeamBelief> = OnceLock::new();
    B.get_or_init(|| {
        let at: Vec<[f32; 2]> = (0..MAX_HUMANS)
            .map(|j| [2.5 * j as f32, 1.0 + (j % 8) as f32 * 4.0])
            .collect();
        let zones = ZoneMap::new(0, &[]).expect("no zones");
        TeamBelief::new(BeliefConfig::default(), zones, &at).expect("belief")
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok((f, mut rest)) = postcard::take_from_bytes::<Frame>(data) else {
        return;
    };
    if f.validate(&FrameLimits::DEFAULT).is_err() {
        return;
    }
    let mut msgs: Vec<Message> = Vec::new();
    while msgs.len() < 12 {
        let Ok((m, r)) = postcard::take_from_bytes::<Message>(rest) else {
            break;
        };
        msgs.push(m);
        rest = r;
    }
    let mut p = policy().lock().unwrap_or_else(|e| e.into_inner());
    let own = p.observe(&f, belief());
    assert_eq!((own.robot, own.step), (f.robot, f.step));
    msgs.push(own);
    let before = p.clone();
    match p.act(&msgs) {
        Ok(_) => {}
        Err(_) => assert_eq!(
            p.state(),
            before.state(),
            "act failed but changed the policy state"
        ),
    }
});

//! Arbitrary detections → `TeamBelief::update` (golden world: 20 humans, 7 zones).
//!
//! Input layout: chunks of 18 bytes, one detection each (id u16 LE, then x, y, heading, speed as
//! raw f32 bits LE, so NaN/∞/subnormals all occur); a chunk starting `0xFF 0xFF` ends a step.
//! Properties: no panic; on `Err` the belief is unchanged (compared with a clone); on `Ok` every
//! reward lies in `[0, r_max]` and occupancy counts every human once.
#![no_main]
use cisense_runtime::belief::{BeliefConfig, TeamBelief};
use cisense_runtime::wire::golden;
use cisense_runtime::{Detection, ZoneMap};
use libfuzzer_sys::fuzz_target;

fn f(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

fuzz_target!(|data: &[u8]| {
    let reset = golden::GoldenEpisode::new(5).reset(0);
    let zones = ZoneMap::new(reset.zones, &reset.rects).expect("golden zones");
    let cfg = BeliefConfig::default();
    let mut belief: TeamBelief = TeamBelief::new(cfg, zones, &reset.initial).expect("belief");
    let mut step = 1u32;
    let mut dets: Vec<Detection> = Vec::new();
    let mut chunks = data.chunks(18).peekable();
    while let Some(c) = chunks.next() {
        let end = c.len() < 18 || c[..2] == [0xFF, 0xFF] || chunks.peek().is_none();
        if c.len() == 18 && c[..2] != [0xFF, 0xFF] {
            dets.push(Detection {
                id: u16::from_le_bytes([c[0], c[1]]),
                x: f(&c[2..]),
                y: f(&c[6..]),
                heading: f(&c[10..]),
                speed: f(&c[14..]),
            });
        }
        if !end {
            continue;
        }
        let before = belief.clone();
        match belief.update(step, &dets) {
            Err(_) => assert_eq!(belief, before, "a rejected update changed the belief"),
            Ok(r) => {
                assert!((0.0..=cfg.r_max_tracking).contains(&r.tracking), "{r:?}");
                assert!((0.0..=cfg.r_max_occupancy).contains(&r.occupancy), "{r:?}");
                assert!((0.0..=cfg.r_max_flow).contains(&r.flow), "{r:?}");
                let n: usize = belief.occupancy().iter().map(|&c| usize::from(c)).sum();
                assert_eq!(n, belief.humans());
                // Not asserted: positions stay finite. TeamBelief checks only finiteness, not
                // range, so two detections near f32::MAX average to ∞ (the node's range check
                // `Detection::validate` is what keeps robots' beliefs finite).
            }
        }
        dets.clear();
        step = step.wrapping_add(1);
    }
});

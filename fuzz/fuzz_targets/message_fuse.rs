//! Hostile radio messages → `TeamBelief::fuse` (golden world: 20 humans, 7 zones).
//!
//! Input layout: byte 0 is the team size, byte 1 the step being fused; the rest is a sequence
//! of postcard `Message`s (at most 12 decoded; decoding stops at the first that does not
//! decode, e.g. more detections than `MAX_HUMANS`). The decoded messages are fused, then the
//! same messages in reverse arrival order into a second belief.
//! Properties: no panic; on `Err` the belief equals its clone from before, and `check_messages`
//! gives the same error; on `Ok` the fused belief equals `update` with the team's detections in
//! robot-id order (one rule), the reversed arrival order gives the same bits, rewards lie in
//! `[0, r_max]` and occupancy counts every human once.
#![no_main]
use cisense_runtime::belief::{team_detections, BeliefConfig, TeamBelief};
use cisense_runtime::wire::golden;
use cisense_runtime::{Detection, Message, ZoneMap};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let [team, step, rest @ ..] = data else {
        return;
    };
    let mut rest: &[u8] = rest;
    let reset = golden::GoldenEpisode::new(5).reset(0);
    let zones = ZoneMap::new(reset.zones, &reset.rects).expect("golden zones");
    let cfg = BeliefConfig::default();
    let mut belief: TeamBelief = TeamBelief::new(cfg, zones, &reset.initial).expect("belief");
    let mut msgs: Vec<Message> = Vec::new();
    while msgs.len() < 12 {
        let Ok((m, r)) = postcard::take_from_bytes::<Message>(rest) else {
            break;
        };
        msgs.push(m);
        rest = r;
    }
    let (team, step) = (*team, u32::from(*step));
    let before = belief.clone();
    let checked = belief.check_messages(step, team, &msgs);
    match belief.fuse(step, team, &msgs) {
        Err(e) => {
            assert_eq!(belief, before, "a rejected fusion changed the belief");
            assert_eq!(checked, Err(e), "fuse and check_messages disagree");
        }
        Ok(r) => {
            assert_eq!(checked, Ok(()));
            let dets: Vec<Detection> = team_detections(team, &msgs).collect();
            let mut direct = before.clone();
            assert_eq!(
                direct.update(step, &dets),
                Ok(r),
                "one rule: the same rewards"
            );
            assert_eq!(direct, belief, "one rule: the same belief");
            let mut reversed = before.clone();
            msgs.reverse();
            assert_eq!(reversed.fuse(step, team, &msgs), Ok(r));
            assert_eq!(reversed, belief, "arrival order changed the belief");
            assert!((0.0..=cfg.r_max_tracking).contains(&r.tracking), "{r:?}");
            assert!((0.0..=cfg.r_max_occupancy).contains(&r.occupancy), "{r:?}");
            assert!((0.0..=cfg.r_max_flow).contains(&r.flow), "{r:?}");
            let n: usize = belief.occupancy().iter().map(|&c| usize::from(c)).sum();
            assert_eq!(n, belief.humans());
        }
    }
});

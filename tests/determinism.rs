//! Determinism: a whole 500-step episode (default scenario, 5 robots, 20 humans, sensors,
//! noise, team belief) gives the same digest on every run and on every thread, and the digest
//! is pinned so that an unintended change to any stream, model or estimator shows up here.
use cisense_sim_host::episode::{run_episode, Env, EpisodeOptions, EpisodeResult, Sensing};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::planners::marl::MarlModel;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use std::sync::Arc;

fn episode(site: &Arc<Site>, planner: &str, seed: u64) -> EpisodeResult {
    let s = Scenario::default();
    let mut w = Env::new(&s, site.clone(), seed, vec![], Sensing::Team).expect("world");
    let m = Method::parse(planner).expect("method");
    let mut base = Baselines::prepare(site.clone(), &[m], &[s.robots.count]).expect("baselines");
    if m.needs_policy() {
        let blob = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../weights/policies/marl-n5.cisw"
        );
        let model = MarlModel::load(std::path::Path::new(blob)).expect("the shipped policy");
        base.set_marl(model).expect("policy");
    }
    let mut p = base.make_planner(m, s.robots.count).expect("planner");
    run_episode(&mut w, p.as_mut(), &EpisodeOptions::default()).expect("episode")
}

/// The pinned digest of `random`, seed 7, default scenario — on every target: all of the
/// simulation's transcendentals go through `cisense_sim_host::math` (the `libm` crate), not the
/// host's C library. Re-pinned when that change landed (the old x86_64-only value was
/// `de992bc1…c9b3`, then `215f51aa…9cd6` with libm), and again for the exact disc contact of
/// the robots (`Grid::disc_contact`, issue 16), and again when the simulated cameras began to
/// emit their detections on the wire grid (`on_wire_grid`: mm, mm/s, u16 heading; issue 19, so
/// the host's belief and the robots' belief fused from messages are the same bits; it was
/// `5bee5195…9bdf`); CI checks the same values under `qemu-aarch64`
/// (`scripts/aarch64-digests.sh`).
const PINNED: &str = "bdae3f609ef709d89913b773143c03b5449803d767783a48a0681669a6e50e40";

/// One episode per planner family (default scenario, 5 robots, 500 steps), pinned on every
/// target like [`PINNED`]: the baselines' geometry (atan2, sin/cos, tan), the coverage LP and the
/// quantised policy behind the wall shield (`marl` re-pinned when the shipped blob was
/// re-exported on the disc-contact simulator: its calibration episodes changed). All five
/// re-pinned when the detections went onto the wire grid (issue 19: every planner reads the
/// belief those detections make). `marl` once more when the blob was re-exported after the
/// float reference's dot product became lane-parallel (its calibration scales moved), and
/// when the exporter's weights began to be rounded against their inputs' moments (GPTQ,
/// `policy::export::rounding`; it was `34a9171d…e65e`). `sf` pinned when its route fields
/// became a goal-directed search (`planners::goal_search`: the same episodes as the lazy
/// Dijkstra before it, checked on the main suite's 750 SF episodes). `marl` again when the
/// shipped blob became the from-scratch belief-mode policy (session 22; it was `3858060a…3b57`),
/// and when its attention queries and keys became 12-bit (quantisation scheme 2, session 23;
/// it was `b0a59866…1383`).
const PINNED_PLANNERS: [(&str, u64, &str); 6] = [
    (
        "ws",
        3,
        "4186cbb5021911250ce1b945f4b1d2ae581e5bd77c5e6c8315e5763336667234",
    ),
    (
        "mcpp",
        5,
        "a1c4b3dccb3d83a79b22de12182cfdabac6a00c301681a7a2ee88b5fa88e11cc",
    ),
    (
        "pm",
        11,
        "535d2a7b3fc6f5b9c9ce202877707d6c460de4715b2a18d5fe167edc42b4de71",
    ),
    (
        "fc",
        17,
        "ceda9182e082f3ece181d81b458c7aa4492399887034325d26217a56eb4e1f88",
    ),
    (
        "sf",
        19,
        "b260edcbfd3afa75571529b72d39bb36f27706799ccb71bc057d2338fd5972c9",
    ),
    (
        "marl",
        13,
        "4ec9c888a28ae74fe42cdb7f1614332f033d8a99ffbf916f7db98e7fff71e9d9",
    ),
];

#[test]
fn episode_digest_is_reproducible_and_pinned() {
    let site = Site::generate(&Scenario::default()).expect("site");
    let a = episode(&site, "random", 7);
    let b = episode(&site, "random", 7);
    assert_eq!(a, b);
    assert_eq!(a.steps, 500);
    // Another thread, a fresh site (cold route cache): same bits.
    let c = std::thread::spawn(|| {
        let site = Site::generate(&Scenario::default()).expect("site");
        episode(&site, "random", 7)
    })
    .join()
    .expect("thread");
    assert_eq!(a, c);
    // A different seed is a different episode.
    assert_ne!(episode(&site, "random", 8).digest, a.digest);
    println!("digest random {} {}", 7, a.digest);
    assert_eq!(a.digest, PINNED, "episode digest changed: {a:?}");
}

/// Prints `digest <planner> <seed> <digest>` lines (CI compares x86_64's with aarch64's) and
/// checks them against the pinned table.
#[test]
fn planner_digests_are_pinned() {
    let site = Site::generate(&Scenario::default()).expect("site");
    let mut wrong = Vec::new();
    for (planner, seed, pinned) in PINNED_PLANNERS {
        let r = episode(&site, planner, seed);
        println!("digest {planner} {seed} {}", r.digest);
        if r.digest != pinned {
            wrong.push(format!("{planner} {seed}: {}", r.digest));
        }
    }
    assert!(wrong.is_empty(), "episode digests changed: {wrong:?}");
}

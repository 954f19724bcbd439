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
/// the robots (`Grid::disc_contact`, issue 16); CI checks the same values under `qemu-aarch64`
/// (`scripts/aarch64-digests.sh`).
const PINNED: &str = "5bee5195ed3d43ab03775ffe9fa23263e8f2fca83f214800606fc19713969bdf";

/// One episode per planner family (default scenario, 5 robots, 500 steps), pinned on every
/// target like [`PINNED`]: the baselines' geometry (atan2, sin/cos, tan), the coverage LP and the
/// quantised policy behind the wall shield (`marl` re-pinned when the shipped blob was
/// re-exported on the disc-contact simulator: its calibration episodes changed).
const PINNED_PLANNERS: [(&str, u64, &str); 5] = [
    (
        "ws",
        3,
        "1ec6d6eba38ea6b852863e47e75241ff0ae2891422efedc9978ac8eac2ef767f",
    ),
    (
        "mcpp",
        5,
        "5d20b907a0e4ce3f30f2d4707b40c5d10fb36f4c19c60ccfef4869c6beabe208",
    ),
    (
        "pm",
        11,
        "58bfa23e2af4840c2c40a39c99a41b588de3d630511d52d281c11780e573bd23",
    ),
    (
        "fc",
        17,
        "0a4c6a48b431a8a38419bd3c1c5bae557f94b8a27d6674d3f33ec84394140214",
    ),
    (
        "marl",
        13,
        "9cd33f3c8a7f8780faabe4671d48d0e30b5af4b732c8caf48fb1ad10ae4be525",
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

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
/// `de992bc1…c9b3`); CI checks the same values under `qemu-aarch64` (`scripts/test.sh`).
const PINNED: &str = "215f51aafe9982786679aaa5ef27ef6339171b61fd61c6afa1e15be29cad9cd6";

/// One episode per planner family (default scenario, 5 robots, 500 steps), pinned on every
/// target like [`PINNED`]: the baselines' geometry (atan2, sin/cos, tan), the coverage LP and the
/// quantised policy behind the wall shield.
const PINNED_PLANNERS: [(&str, u64, &str); 5] = [
    (
        "ws",
        3,
        "ac964e36fd0c3126bc60f074582316c0448224a6bea5db96f563d570a171f62f",
    ),
    (
        "mcpp",
        5,
        "8bdee413bd68c00ad5d9bf72a4d47992f7156f8a9ed24d6d5201d365bedaad2c",
    ),
    (
        "pm",
        11,
        "374eafd5b02c0b57c091d438d0be5e206b5a316a6cbbdab347c183e2735d0277",
    ),
    (
        "fc",
        17,
        "0a4c6a48b431a8a38419bd3c1c5bae557f94b8a27d6674d3f33ec84394140214",
    ),
    (
        "marl",
        13,
        "38359a0cdb53612f9fa7163714e220bffc22a1caa9b9eb900a9ad654f5aa518c",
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

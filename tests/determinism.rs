//! Determinism: a whole 500-step episode (default scenario, 5 robots, 20 humans, sensors,
//! noise, team belief) gives the same digest on every run and on every thread, and the digest
//! is pinned so that an unintended change to any stream, model or estimator shows up here.
use cisense_sim_host::episode::{run_episode, Env, EpisodeOptions, EpisodeResult, Sensing};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use std::sync::Arc;

fn episode(site: &Arc<Site>, planner: &str, seed: u64) -> EpisodeResult {
    let s = Scenario::default();
    let mut w = Env::new(&s, site.clone(), seed, vec![], Sensing::Team).expect("world");
    let m = Method::parse(planner).expect("method");
    let base = Baselines::prepare(site.clone(), &[m], &[s.robots.count]).expect("baselines");
    let mut p = base.make_planner(m, s.robots.count).expect("planner");
    run_episode(&mut w, p.as_mut(), &EpisodeOptions::default()).expect("episode")
}

/// The pinned digest of `random`, seed 7, default scenario (x86_64; the host's libm `sin`,
/// `cos`, `atan2`, `exp` feed the simulation, so other targets may differ in the last bits).
const PINNED: &str = "de992bc1f437edc6a69355cd23f1e9062d302f03da655d9c7ff7cb88f540c9b3";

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
    if cfg!(target_arch = "x86_64") {
        assert_eq!(a.digest, PINNED, "episode digest changed: {a:?}");
    }
}

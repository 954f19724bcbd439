//! Arbitrary UTF-8 → `Scenario::from_toml` → (when its own resource estimate is small) the
//! site, a world and a few steps of an episode with frame validation on.
//!
//! Bounds: the scenario's estimate ([`Resources::estimate`]) must be under 64 MiB and 1e8
//! steps of precomputation for the world to be built here (the validation itself is what is
//! fuzzed for larger ones); libFuzzer's `-rss_limit_mb` and `-timeout` catch an estimate that
//! undercounts. An accepted scenario must run: a frame the runtime rejects, a panic or an
//! error from the map generator that no scenario key named is a finding.
#![no_main]
use cisense_sim_host::episode::{run_episode, Env, EpisodeOptions, Sensing};
use cisense_sim_host::planners::RandomPlanner;
use cisense_sim_host::scenario::validate::Resources;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::{Site, World};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(mut s) = Scenario::from_toml(text, "fuzz.toml") else {
        return;
    };
    let e = Resources::estimate(&s);
    let small = e.site_bytes + e.route_bytes < 64.0 * 1024.0 * 1024.0
        && e.route_work < 1e8
        && s.humans.count <= 32;
    if !small {
        return;
    }
    // The map generator may still fail to place rooms (a typed error, `map.max_attempts`).
    s.map.max_attempts = s.map.max_attempts.min(50);
    let Ok(site) = Site::generate(&s) else {
        return;
    };
    s.robots.count = s.robots.count.clamp(1, 3);
    let world = World::new(&s, site, 7, vec![]);
    let Ok(world) = world else {
        return;
    };
    // The one rule: what this world sends a robot in its Reset, the robot accepts.
    let reset = cisense_sim_host::hil::reset_for(&world).expect("a Reset for the world");
    use cisense_runtime::wire::check::{check_belief_config, check_limits};
    check_limits(&reset.limits).expect("robot accepts the limits");
    check_belief_config(&reset.config).expect("robot accepts the reward clipping");
    let zones: cisense_runtime::ZoneMap =
        cisense_runtime::ZoneMap::new(reset.zones, &reset.rects).expect("robot's zone map");
    let belief: Result<cisense_runtime::TeamBelief, _> =
        cisense_runtime::TeamBelief::new(reset.config, zones, &reset.initial);
    belief.expect("robot's belief");
    let Ok(mut env) = Env::around(world, Sensing::Team) else {
        panic!("an accepted scenario's belief failed to start");
    };
    let opts = EpisodeOptions {
        steps: Some(s.episode.horizon.min(5)),
        skip_validation: false,
        planner_seed: None,
    };
    if let Err(err) = run_episode(&mut env, &mut RandomPlanner::default(), &opts) {
        panic!("an accepted scenario failed to run: {err}");
    }
});

//! Float ≡ integer policy on frames recorded from simulated episodes (issue 3: greedy-action
//! agreement ≥ 99 % on at least 10,000 frames from the simulator, not only synthetic frames).
//!
//! The network is the deterministic random initialisation, calibrated on two simulated
//! episodes; agreement is measured on four others (different seeds), each robot keeping its
//! own recurrent state, exactly as `cisense eval --methods marl` runs it.
use cisense_runtime::policy::check::{agreement, TeamStep};
use cisense_runtime::policy::export::{calibrate, write_blob, RecordedFrames, RecordedStep};
use cisense_runtime::policy::synth::random_weights;
use cisense_runtime::policy::Weights;
use cisense_sim_host::episode::{run_episode_with, Env, EpisodeOptions, Sensing};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;

/// One recorded episode: per step, every robot's frame and the belief b(t−1) it was seen with.
fn record(
    site: &std::sync::Arc<Site>,
    scenario: &Scenario,
    seed: u64,
    planner: &str,
) -> RecordedFrames {
    let mut world = Env::new(scenario, site.clone(), seed, vec![], Sensing::Team).expect("world");
    let m = Method::parse(planner).expect("method");
    let n = scenario.robots.count;
    let base = Baselines::prepare(site.clone(), &[m], &[n]).expect("baselines");
    let mut planner = base.make_planner(m, n).expect("planner");
    let mut frames: RecordedFrames = Vec::new();
    let mut prior = world.prior().clone();
    run_episode_with(
        &mut world,
        planner.as_mut(),
        &EpisodeOptions::default(),
        &mut |_, v| {
            frames.push(RecordedStep {
                frames: v.output.frames.clone(),
                prior: prior.clone(),
            });
            prior = v.belief.clone();
        },
    )
    .expect("episode");
    frames
}

#[test]
fn quantised_policy_tracks_float_on_simulated_frames() {
    let scenario = Scenario::default();
    let site = Site::generate(&scenario).expect("site");
    let fw = random_weights(7);
    let calibration: Vec<RecordedFrames> = [11, 12]
        .iter()
        .map(|&s| record(&site, &scenario, s, "random"))
        .collect();
    let blob = write_blob(&fw, &calibrate(&fw, &calibration)).expect("blob");
    let weights = Weights::from_bytes(&blob).expect("valid blob");
    let test: Vec<RecordedFrames> = [
        (21, "random"),
        (22, "random"),
        (23, "still"),
        (24, "random"),
    ]
    .iter()
    .map(|&(s, p)| record(&site, &scenario, s, p))
    .collect();
    let steps = test.iter().flat_map(|ep| {
        ep.iter().enumerate().map(|(t, frames)| TeamStep {
            new_episode: t == 0,
            frames,
        })
    });
    let a = agreement(&fw, &weights, steps);
    println!("{a:?} rate {:.4}", a.rate());
    assert!(a.frames >= 10_000, "only {} frames", a.frames);
    assert!(
        a.rate() >= 0.99,
        "greedy agreement {:.4} < 0.99 ({a:?})",
        a.rate()
    );
    assert!(
        a.max_logit_err <= 0.15,
        "max logit error {} ({a:?})",
        a.max_logit_err
    );
}

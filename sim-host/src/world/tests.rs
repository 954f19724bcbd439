//! World tests on the canonical default site (built once per test binary).
use super::*;
use crate::episode::{run_episode, run_episode_with, Env, EpisodeOptions, Sensing};
use crate::planners::{Command, RandomPlanner, StillPlanner};
use std::sync::OnceLock;

pub(crate) fn default_site() -> Arc<Site> {
    static SITE: OnceLock<Arc<Site>> = OnceLock::new();
    SITE.get_or_init(|| Site::generate(&Scenario::default()).expect("default site"))
        .clone()
}

#[test]
fn every_frame_is_valid_and_humans_stay_free() {
    let s = Scenario::default();
    let site = default_site();
    let limits = s.frame_limits();
    let fixed = vec![Pose {
        x: 40.0,
        y: 20.0,
        theta: 0.0,
    }];
    for seed in 0..3u64 {
        let w = World::new(&s, site.clone(), seed, fixed.clone()).unwrap();
        let mut planner = RandomPlanner::default();
        let mut bad = Vec::new();
        let mut seen = 0usize;
        run_episode_with(
            &mut Env::around(w, Sensing::Team).unwrap(),
            &mut planner,
            &EpisodeOptions::default(),
            &mut |world, v| {
                for f in &v.output.frames {
                    if let Err(e) = f.validate(&limits) {
                        bad.push(format!("step {} robot {}: {e}", v.output.step, f.robot));
                    }
                }
                seen += v.output.team.len();
                let g = &world.site().map.grid;
                for h in &world.humans().humans {
                    assert!(g.is_free(h.x, h.y), "human in a wall at {:?}", (h.x, h.y));
                }
                for r in world.robots() {
                    assert!(g.is_free(r.x, r.y), "robot in a wall");
                    assert!(g.wall_distance(r.x, r.y) > 0.0);
                }
            },
        )
        .unwrap();
        assert!(bad.is_empty(), "{bad:?}");
        assert!(seen > 0, "nobody was ever seen");
    }
}

#[test]
fn zero_robots_fixed_cameras_only() {
    let mut s = Scenario::default();
    s.robots.count = 0;
    let fixed = vec![Pose {
        x: 20.0,
        y: 20.0,
        theta: 1.0,
    }];
    let mut w = World::new(&s, default_site(), 5, fixed).unwrap();
    assert!(w.observe().frames.is_empty());
    for _ in 0..50 {
        let out = w.step(&[]);
        assert_eq!(out.fixed.len(), 1);
    }
    let r = run_episode(
        &mut Env::around(w, Sensing::Team).unwrap(),
        &mut StillPlanner,
        &EpisodeOptions::default(),
    )
    .unwrap();
    assert!(r.tracking_error.is_finite());
}

#[test]
fn site_mismatch_is_named() {
    let mut s = Scenario::default();
    s.humans.skew_zone = Some(crate::scenario::SkewZone::Index(1));
    s.humans.skew_factor = 2.0;
    let e = World::new(&s, default_site(), 0, vec![]).unwrap_err();
    assert_eq!(e, WorldError::SiteMismatch("humans.skew_zone"));
    // Team size and population may differ from the site's scenario.
    let mut s = Scenario::default();
    s.robots.count = 10;
    s.humans.count = 30;
    assert!(World::new(&s, default_site(), 0, vec![]).is_ok());
}

#[test]
fn commands_reach_the_robots() {
    let s = Scenario::default();
    let mut w = World::new(&s, default_site(), 1, vec![]).unwrap();
    let go = Command::Continuous {
        v_cmd: 9.0,
        delta_cmd: 0.0,
    };
    w.step(&[go; 5]);
    // Speed rises by max_accel·Δt = 1 per step (continuous command clamped to 2).
    assert!(w.robots().iter().all(|r| r.v == 1.0 || r.contact));
    w.step(&[go; 5]);
    assert!(w.robots().iter().all(|r| r.v == 2.0 || r.contact));
}

#[test]
fn extreme_noise_still_gives_valid_frames() {
    let mut s = Scenario::default();
    s.noise.position_sigma = 40.0;
    s.noise.heading_sigma = 100.0;
    s.noise.speed_sigma = 30.0;
    let limits = s.frame_limits();
    let w = World::new(&s, default_site(), 3, vec![]).unwrap();
    let mut planner = RandomPlanner::default();
    let mut n = 0usize;
    run_episode_with(
        &mut Env::around(w, Sensing::Team).unwrap(),
        &mut planner,
        &EpisodeOptions {
            steps: Some(200),
            ..EpisodeOptions::default()
        },
        &mut |_, v| {
            for f in &v.output.frames {
                assert_eq!(f.validate(&limits), Ok(()));
                n += f.detections.len();
            }
        },
    )
    .unwrap();
    assert!(n > 0);
}

#[test]
fn detections_are_the_visible_humans() {
    let s = Scenario::default();
    let site = default_site();
    let mut w = World::new(&s, site.clone(), 9, vec![]).unwrap();
    let cam = *w.camera();
    for _ in 0..100 {
        let out = w.step(&[Command::Discrete(cisense_runtime::Action::new(1, 2).unwrap()); 5]);
        for (i, f) in out.frames.iter().enumerate() {
            let pose = out.truth.robots[i].pose();
            let ids: Vec<u16> = f.detections.iter().map(|d| d.id).collect();
            let expect: Vec<u16> = out
                .truth
                .humans
                .iter()
                .enumerate()
                .filter(|(_, h)| cam.sees(&site.map.grid, &pose, (h.x, h.y)))
                .map(|(j, _)| j as u16)
                .collect();
            assert_eq!(ids, expect);
            for &j in &ids {
                assert!(out.truth.seen_by[j as usize] & (1 << i) != 0);
            }
            // Ego pose is exact; LiDAR beams lie in range.
            assert_eq!(f.x, pose.x as f32);
            assert!(f.lidar.iter().all(|&r| (0.0..=10.0).contains(&r)));
        }
    }
}

#[test]
fn episode_is_deterministic() {
    let s = Scenario::default();
    let run = || {
        let w = World::new(&s, default_site(), 21, vec![]).unwrap();
        run_episode(
            &mut Env::around(w, Sensing::Team).unwrap(),
            &mut RandomPlanner::default(),
            &EpisodeOptions {
                steps: Some(200),
                ..EpisodeOptions::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    assert!(a.tracking_error > 0.0 && a.occupancy_error >= 0.0);
}

/// Robots are discs: over many random-planner episodes no robot's disc ever overlaps a wall
/// (exact distance from its centre to the closed wall squares ≥ the radius, up to rounding),
/// and every contact leaves the robot touching (within 1 mm), at speed 0.
#[test]
fn no_robot_disc_ever_overlaps_a_wall() {
    let s = Scenario::default();
    let site = default_site();
    let g = &site.map.grid;
    let r = s.robots.radius;
    let (mut steps, mut contacts, mut closest) = (0usize, 0usize, f64::INFINITY);
    for seed in 0..200u64 {
        let w = World::new(&s, site.clone(), 50_000 + seed, vec![]).unwrap();
        let mut planner = RandomPlanner::default();
        run_episode_with(
            &mut Env::around(w, Sensing::Team).unwrap(),
            &mut planner,
            &EpisodeOptions::default(),
            &mut |world, v| {
                for (i, rb) in world.robots().iter().enumerate() {
                    let d = g.exact_wall_distance(rb.x, rb.y, r + 0.01);
                    closest = closest.min(d);
                    assert!(
                        d >= r - 1e-9,
                        "seed {seed} step {} robot {i}: disc overlaps a wall by {} m",
                        v.output.step,
                        r - d
                    );
                    if rb.contact {
                        contacts += 1;
                        assert_eq!(rb.v, 0.0);
                        assert!(d < r + 1e-3, "a contact stops the robot touching ({d})");
                    }
                    steps += 1;
                }
            },
        )
        .unwrap();
    }
    assert!(steps >= 500_000, "{steps}");
    assert!(contacts > 100, "the test should hold contacts ({contacts})");
    assert!(closest < r + 1e-6, "robots should touch walls ({closest})");
}

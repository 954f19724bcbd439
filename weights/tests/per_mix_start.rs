//! Where the per-mix policies of the hybrid suite start (`weights/configs/marl-f*.toml`,
//! `init_from`): `weights/runs/marl-n5-mappo-swa`, the imitation-started policy that shipped as
//! `marl-n5.cisw` until session 22. That checkpoint is the weight average of seven snapshots
//! (updates 377 … 443) of the MAPPO leg `runs/marl-n5-mappo`, whose start is the DAgger run's
//! update 150 with the logit priors of `runs/marl-n5-wsdci-prior`; both links are checked here.
use cisense_weights::checkpoint;

mod common;
use common::{root, run};

/// The MAPPO leg's start is the DAgger run's update 150 plus the two logit priors chosen on the
/// selection scenarios (`weights/README.md`), nothing else.
#[test]
fn mappo_start_is_update_150_with_the_priors() {
    let src = run("marl-n5-wsdci");
    let shipped = run("marl-n5-wsdci-prior");
    assert_eq!(src.update, 150);
    let want = checkpoint::speed_prior(&src, 0.6).unwrap();
    let want = checkpoint::turn_prior(&want, 1.2).unwrap();
    assert!(want.actor == shipped.actor, "actor ≠ update 150 + priors");
    assert!(src.critic == shipped.critic);
}

/// The shipped average and the leg it came from: the MAPPO configuration the README states
/// (the evaluated error as the reward, fed the team's own detections, lr 1e-5, no imitation
/// term), the leg's log continuing run 2's up to update 150 and then MAPPO to the average's last
/// snapshot and beyond, and the average's shapes those of the leg.
#[test]
fn shipped_average_comes_from_the_mappo_leg() {
    use cisense_weights::config::{RewardDetections, RewardKind};
    let leg = run("marl-n5-mappo");
    let avg = run("marl-n5-mappo-swa");
    for c in [&leg.config, &avg.config] {
        assert_eq!(c.reward, RewardKind::Error);
        assert_eq!(c.reward_detections, RewardDetections::Team);
        assert_eq!(c.lr, 1e-5);
        assert_eq!(c.bc_aux_coef, 0.0);
        assert_eq!(c.bc_updates, 150);
    }
    assert_eq!(avg.update, 443);
    assert!(leg.update > avg.update);
    assert_eq!(leg.actor.specs, avg.actor.specs);
    assert_ne!(leg.actor.data, avg.actor.data);
    let log = std::fs::read_to_string(root().join("weights/runs/marl-n5-mappo/log.csv")).unwrap();
    let dagger =
        std::fs::read_to_string(root().join("weights/runs/marl-n5-wsdci/log.csv")).unwrap();
    // The leading columns (update, global step, wall time, phase, episode reward) of both
    // schemas; the leg's log gained `losses/aux_memory` later in the row.
    let lead = |s: &str| -> Vec<String> {
        s.lines()
            .skip(1)
            .take(150)
            .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert!(
        lead(&log) == lead(&dagger),
        "the leg's curve does not continue run 2's"
    );
    assert_eq!(log.lines().count(), leg.update as usize + 1);
}

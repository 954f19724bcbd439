//! The shipped policy is what the committed run exports, and it was trained from scratch:
//! `weights/policies/marl-n5.cisw` must be byte for byte the export of
//! `weights/runs/marl-scratch-credit-own-u682/checkpoint.bin` (calibration and agreement episodes
//! are seeded, so export is deterministic), with the greedy float ≡ int agreement
//! `weights/README.md` states (99.45 % since the attention queries and keys became 12-bit;
//! issue 19 asks ≥ 99 %). That checkpoint is update 682 of the leg
//! `runs/marl-scratch-credit-own` (sessions 20–21), which started from update 1354 of a chain
//! of three runs of one from-scratch configuration (no teacher, no imitation term, no
//! `init_from`): `marl-scratch-credit` (to u1038), `-lr1e4` (to u1200), `-lr3e5` (to u1354).
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint::TrainState as State;
use cisense_weights::config::{Credit, ObsConfig};
use cisense_weights::export::export_blob;
use cisense_weights::rollout::norm_of;
use cisense_weights::rollout::scenarios;

mod common;
use common::{lead, log, root, run};

#[test]
fn shipped_blob_is_the_export_of_the_committed_run() {
    let root = root();
    let shipped = std::fs::read(root.join("weights/policies/marl-n5.cisw")).expect("shipped blob");
    let st = run("marl-scratch-credit-own-u682");
    let (_, val) = scenarios(&st.config, &root).expect("scenario");
    let site = Site::generate(&val).expect("site");
    let fw = st.float_weights(norm_of(&val));
    let ex = export_blob(&fw, &val, &site, 6, None).expect("export");
    assert!(
        ex.blob == shipped,
        "weights/policies/marl-n5.cisw is not the export of update {} of the committed run \
         (re-export: cisense-train export --run weights/runs/marl-scratch-credit-own-u682 --out …)",
        st.update
    );
    let rate = ex.agreement.rate();
    assert!(rate >= 0.99, "greedy agreement {rate:.4}");
}

/// No teacher anywhere in the chain: every run's configuration has no behaviour cloning and no
/// imitation term, the first three start from nothing and continue one another's curves, and
/// the shipped snapshot is the own-map leg's update 682 (its steps and time those of the leg's
/// log, the log beside the blob that leg's first 682 rows).
#[test]
fn shipped_policy_is_trained_from_scratch() {
    let chain = [
        "marl-scratch-credit",
        "marl-scratch-credit-lr1e4",
        "marl-scratch-credit-lr3e5",
        "marl-scratch-credit-own",
        "marl-scratch-credit-own-u682",
    ];
    let states: Vec<State> = chain.iter().map(|r| run(r)).collect();
    for (name, st) in chain.iter().zip(&states) {
        let c = &st.config;
        assert_eq!(c.bc_updates, 0, "{name}");
        assert_eq!(c.bc_aux_coef, 0.0, "{name}");
        assert_eq!(c.obs, ObsConfig::Belief, "{name}");
        assert_eq!(c.credit, Credit::Detections, "{name}");
        assert_eq!(c.actor_freeze_updates, 0, "{name}");
    }
    for st in &states[..3] {
        assert!(st.config.init_from.is_empty());
    }
    // The lr legs continue the first run's curve (1038 rows), then each other's (1200).
    let (credit, lr1e4, lr3e5) = (
        log("marl-scratch-credit"),
        log("marl-scratch-credit-lr1e4"),
        log("marl-scratch-credit-lr3e5"),
    );
    assert!(lead(&lr1e4, 1038) == lead(&credit, 1038));
    assert!(lead(&lr3e5, 1200) == lead(&lr1e4, 1200));
    assert_eq!(states[2].update, 1354);
    // The own-map leg starts from that checkpoint; the snapshot is its update 682.
    for st in &states[3..] {
        assert_eq!(
            st.config.init_from,
            "weights/runs/marl-scratch-credit-lr3e5/checkpoint.bin"
        );
        assert_eq!(st.config.own_map_share, 0.5);
        assert!(st.config.shield);
    }
    let (leg, snap) = (&states[3], &states[4]);
    assert_eq!(snap.update, 682);
    assert!(leg.update > snap.update);
    assert_eq!(leg.actor.specs, snap.actor.specs);
    let own = log("marl-scratch-credit-own");
    let row: Vec<&str> = own.lines().nth(682).unwrap().split(',').collect();
    assert_eq!(row[0], "682");
    assert_eq!(row[1], snap.env_steps.to_string());
    let shipped_log =
        std::fs::read_to_string(root().join("weights/policies/marl-n5.log.csv")).unwrap();
    let want: Vec<&str> = own.lines().take(683).collect();
    assert!(
        shipped_log.lines().collect::<Vec<_>>() == want,
        "marl-n5.log.csv is not the own-map leg's log to update 682"
    );
}

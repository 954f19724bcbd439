//! The shipped policy is what the committed run exports: `weights/policies/marl-n5.cisw` must be
//! byte for byte the export of `weights/runs/marl-n5-wsdci-prior/checkpoint.bin` (calibration
//! and agreement episodes are seeded, so export is deterministic); that checkpoint is update 150
//! of `runs/marl-n5-wsdci` with the selected logit priors folded in (speed 0.6, turn 1.2 —
//! `cisense-train temper`), checked here too; and its greedy float ≡ int
//! agreement is the figure `weights/README.md` states (97.30 %, asserted ≥ 96 %).
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint;
use cisense_weights::export::export_blob;
use cisense_weights::rollout::norm_of;
use cisense_weights::train::scenarios;
use std::path::Path;

#[test]
fn shipped_blob_is_the_export_of_the_committed_run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let run = root.join("weights/runs/marl-n5-wsdci-prior");
    let shipped = std::fs::read(root.join("weights/policies/marl-n5.cisw")).expect("shipped blob");
    let st = checkpoint::load(&run.join(checkpoint::FILE)).expect("committed checkpoint");
    let (_, val) = scenarios(&st.config, &root).expect("scenario");
    let site = Site::generate(&val).expect("site");
    let fw = st.actor.to_float_weights(norm_of(&val));
    let ex = export_blob(&fw, &val, &site, 6, None).expect("export");
    assert!(
        ex.blob == shipped,
        "weights/policies/marl-n5.cisw is not the export of update {} of the committed run \
         (re-export: cisense-train export --run weights/runs/marl-n5-wsdci-prior --out …)",
        st.update
    );
    let rate = ex.agreement.rate();
    assert!(rate >= 0.96, "greedy agreement {rate:.4}");
}

/// The shipped run is the DAgger run's update 150 plus the two logit priors chosen on the
/// selection scenarios (`weights/README.md`), nothing else.
#[test]
fn shipped_run_is_update_150_with_the_priors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let src = checkpoint::load(
        &root
            .join("weights/runs/marl-n5-wsdci")
            .join(checkpoint::FILE),
    )
    .expect("source checkpoint");
    let shipped = checkpoint::load(
        &root
            .join("weights/runs/marl-n5-wsdci-prior")
            .join(checkpoint::FILE),
    )
    .expect("shipped checkpoint");
    assert_eq!(src.update, 150);
    let want = checkpoint::speed_prior(&src, 0.6).unwrap();
    let want = checkpoint::turn_prior(&want, 1.2).unwrap();
    assert!(want.actor == shipped.actor, "actor ≠ update 150 + priors");
    assert!(src.critic == shipped.critic);
}

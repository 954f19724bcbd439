//! The shipped policy is what the committed run exports: `weights/policies/marl-n5.cisw` must be
//! byte for byte the export of `weights/runs/marl-n5-wsdci/checkpoint.bin` (calibration and
//! agreement episodes are seeded, so export is deterministic), and its greedy float ≡ int
//! agreement is the figure `weights/README.md` states (96.86 %, asserted ≥ 96 %).
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint;
use cisense_weights::export::export_blob;
use cisense_weights::rollout::norm_of;
use cisense_weights::train::scenarios;
use std::path::Path;

#[test]
fn shipped_blob_is_the_export_of_the_committed_run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let run = root.join("weights/runs/marl-n5-wsdci");
    let shipped = std::fs::read(root.join("weights/policies/marl-n5.cisw")).expect("shipped blob");
    let st = checkpoint::load(&run.join(checkpoint::FILE)).expect("committed checkpoint");
    let (_, val) = scenarios(&st.config, &root).expect("scenario");
    let site = Site::generate(&val).expect("site");
    let fw = st.actor.to_float_weights(norm_of(&val));
    let ex = export_blob(&fw, &val, &site, 6, None).expect("export");
    assert!(
        ex.blob == shipped,
        "weights/policies/marl-n5.cisw is not the export of update {} of the committed run \
         (re-export: cisense-train export --run weights/runs/marl-n5-wsdci --out …)",
        st.update
    );
    let rate = ex.agreement.rate();
    assert!(rate >= 0.96, "greedy agreement {rate:.4}");
}

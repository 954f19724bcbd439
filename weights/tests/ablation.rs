//! The `marl-paper` ablation (issue 19) is the shipped chain's recipe with the paper's
//! observation and nothing else: each of its configuration files equals the shipped chain's
//! counterpart once `obs`, the name and the `init_from` link (to the ablation's own previous
//! leg) are set back. Its later legs are resumes of the first with the shipped chain's
//! `--set lr=…` and `--updates` (weights/README.md, "The ablation"). The shipped ablation blob,
//! `weights/policies/marl-paper.cisw`, is byte for byte the export of the last leg's committed
//! checkpoint, and the committed legs are that chain.
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint::TrainState as State;
use cisense_weights::config::{Credit, ObsConfig, TrainConfig};
use cisense_weights::export::export_blob;
use cisense_weights::rollout::{norm_of, scenarios};

mod common;
use common::{lead, log, root, run};

/// The ablation's legs, in order (weights/README.md, "The ablation").
const CHAIN: [&str; 4] = [
    "marl-paper-scratch",
    "marl-paper-scratch-lr1e4",
    "marl-paper-scratch-lr3e5",
    "marl-paper-scratch-own",
];

fn config(name: &str) -> TrainConfig {
    let path = root().join("weights/configs").join(format!("{name}.toml"));
    TrainConfig::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_ablation_differs_from_the_shipped_recipe_in_its_observation_alone() {
    for (paper, shipped) in [
        ("marl-paper-scratch", "marl-scratch-credit"),
        ("marl-paper-scratch-own", "marl-scratch-credit-own"),
    ] {
        let (mut p, s) = (config(paper), config(shipped));
        assert_eq!(
            (p.obs, s.obs),
            (ObsConfig::Paper, ObsConfig::Belief),
            "{paper}"
        );
        assert_eq!(p.name, paper);
        assert_eq!(
            p.init_from.is_empty(),
            s.init_from.is_empty(),
            "{paper}: init_from"
        );
        p.obs = s.obs;
        p.name = s.name.clone();
        p.init_from = s.init_from.clone();
        assert_eq!(p, s, "{paper} against {shipped}");
    }
}

#[test]
fn the_ablation_blob_is_the_export_of_its_committed_chain() {
    let root = root();
    let blob = std::fs::read(root.join("weights/policies/marl-paper.cisw")).expect("ablation blob");
    let states: Vec<State> = CHAIN.iter().map(|r| run(r)).collect();
    for (name, st) in CHAIN.iter().zip(&states) {
        let c = &st.config;
        assert_eq!(c.obs, ObsConfig::Paper, "{name}");
        assert_eq!(c.bc_updates, 0, "{name}");
        assert_eq!(c.bc_aux_coef, 0.0, "{name}");
        assert_eq!(c.credit, Credit::Detections, "{name}");
        assert!(c.shield, "{name}");
    }
    for st in &states[..3] {
        assert!(st.config.init_from.is_empty());
    }
    // The shipped chain's schedule: 1038 updates, then to 1200 and 1354 continuing the curve,
    // then 682 on the own map from update 1354.
    assert_eq!(
        states.iter().map(|s| s.update).collect::<Vec<_>>(),
        [1038, 1200, 1354, 682]
    );
    assert_eq!(
        states.iter().map(|s| s.config.lr).collect::<Vec<_>>(),
        [3e-4, 1e-4, 3e-5, 1e-4]
    );
    assert!(lead(&log(CHAIN[1]), 1038) == lead(&log(CHAIN[0]), 1038));
    assert!(lead(&log(CHAIN[2]), 1200) == lead(&log(CHAIN[1]), 1200));
    let own = &states[3].config;
    assert_eq!(
        own.init_from,
        "weights/runs/marl-paper-scratch-lr3e5/checkpoint.bin"
    );
    assert_eq!(own.own_map_share, 0.5);

    let st = &states[3];
    let (_, val) = scenarios(&st.config, &root).expect("scenario");
    let site = Site::generate(&val).expect("site");
    let ex = export_blob(&st.float_weights(norm_of(&val)), &val, &site, 6, None).expect("export");
    assert!(
        ex.blob == blob,
        "weights/policies/marl-paper.cisw is not the export of runs/marl-paper-scratch-own \
         (re-export: cisense-train export --run weights/runs/marl-paper-scratch-own --out …)"
    );
    let rate = ex.agreement.rate();
    assert!(rate >= 0.99, "greedy agreement {rate:.4}");
}

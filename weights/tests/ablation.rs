//! The `marl-paper` ablation (issue 19) is the shipped chain's recipe with the paper's
//! observation and nothing else: each of its configuration files equals the shipped chain's
//! counterpart once `obs`, the name and the `init_from` link (to the ablation's own previous
//! leg) are set back. Its later legs are resumes of the first with the shipped chain's
//! `--set lr=…` and `--updates` (weights/README.md, "The ablation").
use cisense_weights::config::{ObsConfig, TrainConfig};

mod common;
use common::root;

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

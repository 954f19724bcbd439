//! Refactoring guard: two tiny training runs — behaviour cloning with DAgger from the `wsdci`
//! teacher, then critic-only and MAPPO updates with the decaying imitation term, once on the
//! paper's reward and once on the evaluated error with the team's detections — hashed (all
//! parameters, optimiser moments and the log's non-timing columns) and compared with the
//! digests pinned at revision `abbecdb` (first pinned before issue 14 split the trainer, at
//! `c02cf12`; see [`PINNED`]).
//!
//! Ignored by default: burn's flex backend picks its matrix kernels by CPU, so the digests are
//! this development machine's. Run it with `--ignored` on the same kind of machine after a
//! change that must not change training.
use cisense_sim_host::scenario::Scenario;
use cisense_weights::config::{RewardDetections, RewardKind, Span, TrainConfig};
use cisense_weights::log::is_timing_column;
use cisense_weights::mappo::{train, LegOptions};
use std::path::Path;

fn tiny() -> Scenario {
    let mut s = Scenario::default();
    s.map.width = 40.0;
    s.map.height = 20.0;
    s.map.cell = 0.5;
    s.map.rooms = 4;
    s.map.zones = 3;
    s.map.room_width = [6.0, 10.0];
    s.map.room_height = [5.0, 8.0];
    s.humans.count = 5;
    s.robots.count = 2;
    s.episode.horizon = 100;
    s
}

fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h ^= u64::from(*b);
        *h = h.wrapping_mul(0x100000001b3);
    }
}

/// `(run, parameter digest, log digest)` on this development machine.
/// Re-pinned once (session 15, before the per-robot credit): the digests of `c02cf12`, where
/// this guard began, stopped holding when issue 19 made the belief observation the default;
/// the credit change then reproduced these values exactly. Re-pinned in session 28, when
/// gemm's AVX-512 microkernels were turned on (`weights/Cargo.toml`), on an AVX-512 host (AMD
/// Zen 5). Re-pinned in session 31, when the model's single-query attentions (the actor's
/// cross-attention, the critic's) folded their key and value projections into the query and
/// the output (`model::attend_folded`): the same function, other rounding. The AVX2/FMA
/// kernels' digests (a CPU without AVX-512F) were not re-measured after that change.
const PINNED: [(&str, u64, u64); 2] = [
    ("base", 0x7d68_1477_8f60_c0e6, 0x3b60_e8e0_3d56_b3c7),
    ("team", 0xb424_09fd_55ee_8da1, 0xced7_da03_5aa1_96ac),
];

#[test]
#[ignore = "machine-dependent digests (burn's kernels dispatch on CPU features)"]
fn training_matches_the_pinned_digests() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("tiny.toml");
    std::fs::write(&sc, tiny().to_toml()).unwrap();
    let base = TrainConfig {
        name: "tiny".into(),
        seed: 7,
        scenario: sc.display().to_string(),
        robots: Span::one(2),
        horizon: 100,
        num_envs: 4,
        rollout_steps: 100,
        chunk_len: 25,
        epochs: 2,
        minibatches: 2,
        total_steps: 4 * 100 * 5,
        val_episodes: 2,
        val_every: 100,
        checkpoint_secs: 1_000_000,
        rollout_threads: 2,
        bc_updates: 2,
        bc_beta_updates: 2,
        bc_aux_coef: 0.5,
        bc_aux_updates: 3,
        actor_freeze_updates: 1,
        ..TrainConfig::default()
    };
    let team = TrainConfig {
        reward: RewardKind::Error,
        reward_detections: RewardDetections::Team,
        ent_speed: 0.0,
        lr: 1e-3,
        ..base.clone()
    };
    let mut got = vec![];
    for ((name, cfg), (pin, want_p, want_l)) in
        [("base", base), ("team", team)].into_iter().zip(PINNED)
    {
        assert_eq!(name, pin);
        let opts = LegOptions {
            no_validation: name == "team",
            ..LegOptions::default()
        };
        let dir = tmp.path().join(name);
        let tr = train(cfg, &dir, Path::new("."), false, &opts).unwrap();
        let st = &tr.st;
        let mut h = 0xcbf29ce484222325u64;
        for v in st
            .actor
            .data
            .iter()
            .chain(&st.critic.data)
            .chain(&st.adam_actor.m)
            .chain(&st.adam_actor.v)
            .chain(&st.adam_critic.m)
            .chain(&st.adam_critic.v)
        {
            fnv(&mut h, &v.to_le_bytes());
        }
        let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
        let mut hl = 0xcbf29ce484222325u64;
        let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
        for l in log.lines().skip(1) {
            for (v, c) in l.split(',').zip(&header) {
                if !is_timing_column(c) {
                    fnv(&mut hl, c.as_bytes());
                    fnv(&mut hl, v.as_bytes());
                }
            }
        }
        println!("PINNED {name} params {h:016x} log {hl:016x}");
        got.push((name, h, hl, want_p, want_l));
    }
    for (name, h, hl, want_p, want_l) in got {
        assert_eq!((h, hl), (want_p, want_l), "{name}: training changed");
    }
}

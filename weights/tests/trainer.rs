//! Trainer tests (release, each well under a minute): export → runtime equivalence (float
//! logits within 1e-4, quantised greedy actions ≥ 99 %), checkpoint → resume equivalence (plain
//! and across the warm start), a smoke training run that beats the random policy, DAgger's
//! labels, the checkpoint tools (average, temper, priors), the critic-only updates and the two
//! rewards. GAE, value normalisation and the warm start's schedule are unit tests in `src/`.
use burn::tensor::Device;
use cisense_runtime::policy::arch::Obs;
use cisense_runtime::policy::arch::{D, N_SPEEDS, N_TURNS};
use cisense_sim_host::planners::marl::float_team_step;
use cisense_sim_host::planners::RandomPlanner;
use cisense_sim_host::scenario::rng::substream;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint;
use cisense_weights::config::RewardDetections;
use cisense_weights::config::{Credit, RewardKind, Span, TrainConfig};
use cisense_weights::export::{export_blob, record_episodes};
use cisense_weights::log::{is_timing_column, LOG_COLUMNS};
use cisense_weights::mappo::{train, LegOptions, Trainer};
use cisense_weights::model::{actor_forward, to_vec, Net};
use cisense_weights::params::ParamStore;
use cisense_weights::rollout::{
    actor_batch, norm_of, rollout_env, train_seed, EnvBuf, RolloutCtx, Slot,
};
use cisense_weights::validate::validate_with;
use cisense_weights::worlds::Worlds;
use std::path::Path;

/// A small building: 40 × 20 m, 4 rooms, 5 humans, 2 robots, 100-step episodes.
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

fn tiny_config(dir: &Path) -> (TrainConfig, std::path::PathBuf) {
    let sc = dir.join("tiny.toml");
    std::fs::write(&sc, tiny().to_toml()).unwrap();
    let cfg = TrainConfig {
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
        total_steps: 4 * 100 * 4,
        val_episodes: 2,
        val_every: 100,
        checkpoint_secs: 1_000_000,
        rollout_threads: 2,
        ..TrainConfig::default()
    };
    (cfg, sc)
}

/// A one-world rollout context (seed, steps and chunk given; no DAgger coin, no labels, the
/// paper's reward) — tests override fields with `..`.
fn one_world<'a>(
    fw: &'a cisense_runtime::policy::float::FloatWeights<Vec<f32>>,
    worlds: &'a Worlds,
    seed: u64,
    steps: usize,
    chunk: usize,
) -> RolloutCtx<'a, Vec<f32>> {
    RolloutCtx {
        fw,
        worlds,
        seed,
        envs: 1,
        update: 0,
        steps,
        chunk,
        reward: RewardKind::Improvement,
        credit: Credit::Team,
        task_weights: [1.0, 0.0, 0.0],
        teacher_beta: 0.0,
        labels: false,
    }
}

/// The warm start's teacher (WS-DC following the student's intent) on `site`.
fn teacher(site: &std::sync::Arc<Site>) -> Option<Box<dyn cisense_sim_host::planners::Planner>> {
    Some(Box::new(
        cisense_sim_host::planners::wsd::WsdPlanner::intent_teacher(std::sync::Arc::new(
            cisense_sim_host::planners::ws::WsSite::new(site),
        )),
    ))
}

/// Actor weights with decisive heads (the init's 0.01-gain heads make every logit ~0).
fn test_actor(seed: u64) -> ParamStore {
    let mut rng = substream(seed, "test.actor", 0);
    let mut a = ParamStore::actor(&mut rng);
    for name in ["head_speed.w", "head_turn.w"] {
        let s = a.spec(name).clone();
        for v in &mut a.data[s.offset..s.offset + s.len()] {
            *v *= 300.0;
        }
    }
    a
}

#[test]
fn export_matches_the_runtime_float_and_quantised_paths() {
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let actor = test_actor(3);
    let fw = actor.to_float_weights(norm_of(&sc));
    fw.check().unwrap();
    // Trainer forward (burn) vs the runtime's f32 reference on the same rollout.
    let (t, l, n) = (100usize, 25usize, 2usize);
    let mut env = Slot::new(
        0,
        &sc,
        &site,
        train_seed(1, 0, 0, 1),
        0,
        RewardDetections::Truth,
        None,
    )
    .unwrap();
    let mut buf = EnvBuf::new(t, n, sc.humans.count, l);
    let w = Worlds::one(&sc, &site, None, 1, 1);
    let cx = one_world(&fw, &w, 1, t, l);
    rollout_env(&cx, &mut env, &mut buf).unwrap();
    let sel: Vec<(usize, usize)> = (0..t / l).map(|c| (0, c)).collect();
    let ab = actor_batch(std::slice::from_ref(&buf), &sel, l);
    assert!(ab.hmax > 0, "the rollout should see someone");
    let dev = Device::flex();
    let net = Net::new(&actor, &dev, false);
    let out = actor_forward(&net, &ab);
    let (sp, tu) = (to_vec(out.speed), to_vec(out.turn));
    let k = N_SPEEDS + N_TURNS;
    let mut max_err = 0.0f32;
    for tau in 0..l {
        for (bi, &(_, c)) in sel.iter().enumerate() {
            for i in 0..n {
                let row = (tau * sel.len() + bi) * n + i;
                let src = (c * l + tau) * n + i;
                for j in 0..N_SPEEDS {
                    max_err = max_err.max((sp[row * N_SPEEDS + j] - buf.logits[src * k + j]).abs());
                }
                for j in 0..N_TURNS {
                    max_err = max_err
                        .max((tu[row * N_TURNS + j] - buf.logits[src * k + N_SPEEDS + j]).abs());
                }
            }
        }
    }
    assert!(
        max_err < 1e-4,
        "trainer vs runtime f32 logits differ by {max_err}"
    );
    // Quantised blob vs float reference on held-out simulator episodes, in both observation
    // modes. This untrained actor's logits span only ±1.3, so near ties are common (34 and 30
    // of 1,212 robot-steps, belief and paper mode): held to 99 % greedy agreement (measured
    // 99.75 % in both; 98.51 % and 98.35 % when the exporter rounded weights to nearest,
    // before `policy::export::rounding`) and a mean logit error under 0.002 (measured 0.0012
    // in both). (The trained policy's figure is `tests/shipped.rs`'s.)
    for obs in [Obs::Belief, Obs::Paper] {
        let fw = actor.to_float_weights_as(norm_of(&sc), obs);
        let ex = export_blob(&fw, &sc, &site, 3, Some(100)).unwrap();
        let a = ex.agreement;
        println!("{obs:?}: greedy agreement {:.4} ({a:?})", a.rate());
        assert!(a.frames > 500);
        assert!(
            a.rate() >= 0.99,
            "{obs:?}: greedy agreement {:.4} ({a:?})",
            a.rate()
        );
        assert!(a.mean_logit_err < 0.002, "{obs:?}: {a:?}");
    }
}

/// Teams of different sizes in one minibatch: padded to the largest, the padding masked out of
/// team attention, every live robot's logits are still the runtime f32 reference's.
#[test]
fn padded_teams_match_the_runtime_float_path() {
    let actor = test_actor(4);
    let (t, l) = (50usize, 25usize);
    let mut bufs = vec![];
    for (e, n) in [(0usize, 1usize), (1, 3)] {
        let mut sc = tiny();
        sc.robots.count = n;
        let site = Site::generate(&sc).unwrap();
        let fw = actor.to_float_weights(norm_of(&sc));
        let mut env = Slot::new(
            e,
            &sc,
            &site,
            train_seed(1, e, 0, 2),
            0,
            RewardDetections::Truth,
            None,
        )
        .unwrap();
        let mut buf = EnvBuf::new(t, 3, sc.humans.count, l);
        let w = Worlds::one(&sc, &site, None, 1, 2);
        rollout_env(&one_world(&fw, &w, 1, t, l), &mut env, &mut buf).unwrap();
        assert_eq!(buf.agents, n);
        bufs.push(buf);
    }
    let sel = [(0usize, 0usize), (1, 1), (0, 1), (1, 0)];
    let ab = actor_batch(&bufs, &sel, l);
    assert!(ab.padded() && ab.agents == 3);
    let net = Net::new(&actor, &Device::flex(), false);
    let out = actor_forward(&net, &ab);
    let sp = to_vec(out.speed);
    let k = N_SPEEDS + N_TURNS;
    let mut max_err = 0.0f32;
    for tau in 0..l {
        for (bi, &(e, c)) in sel.iter().enumerate() {
            let n = bufs[e].agents;
            for i in 0..n {
                let row = (tau * sel.len() + bi) * 3 + i;
                let src = (c * l + tau) * n + i;
                for j in 0..N_SPEEDS {
                    let d = sp[row * N_SPEEDS + j] - bufs[e].logits[src * k + j];
                    max_err = max_err.max(d.abs());
                }
            }
        }
    }
    assert!(
        max_err < 1e-4,
        "padded batch vs runtime f32 logits differ by {max_err}"
    );
}

#[test]
fn resume_continues_exactly_as_if_never_stopped() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 3,
        epochs: 1,
        ..cfg
    };
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let ta = train(cfg.clone(), &a, Path::new("."), false, &opts).unwrap();
    let first = LegOptions {
        max_updates: Some(2),
        ..opts.clone()
    };
    let tb1 = train(cfg.clone(), &b, Path::new("."), false, &first).unwrap();
    assert_eq!(tb1.st.update, 2);
    // A stale log row past the checkpoint (a run killed after logging) is dropped on resume.
    let log = b.join("log.csv");
    let mut text = std::fs::read_to_string(&log).unwrap();
    text.push_str("3,999,0\n");
    std::fs::write(&log, text).unwrap();
    let tb = train(cfg, &b, Path::new("."), true, &opts).unwrap();
    assert_eq!(ta.st.update, 3);
    assert_eq!(tb.st.update, 3);
    assert!(
        ta.st.actor.data == tb.st.actor.data,
        "actor parameters differ"
    );
    assert!(
        ta.st.critic.data == tb.st.critic.data,
        "critic parameters differ"
    );
    assert_eq!(ta.st.adam_actor, tb.st.adam_actor);
    assert_eq!(ta.st.value_norm, tb.st.value_norm);
    let ca = checkpoint::load(&a.join(checkpoint::FILE)).unwrap();
    let cb = checkpoint::load(&b.join(checkpoint::FILE)).unwrap();
    assert!(ca.actor.data == cb.actor.data);
    let strip = |p: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(p.join("log.csv")).unwrap();
        text.lines()
            .map(|l| {
                l.split(',')
                    .zip(LOG_COLUMNS)
                    .filter(|(_, c)| !is_timing_column(c))
                    .map(|(v, _)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let (la, lb) = (strip(&a), strip(&b));
    assert_eq!(la.len(), 4, "header + 3 updates");
    assert_eq!(la, lb);
}

#[test]
fn smoke_training_beats_the_random_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 12,
        lr: 1e-3,
        ..cfg
    };
    let dir = tmp.path().join("run");
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let tr = train(cfg.clone(), &dir, Path::new("."), false, &opts).unwrap();
    let mk_random =
        || -> Box<dyn cisense_sim_host::planners::Planner> { Box::new(RandomPlanner::default()) };
    let random = validate_with(&tr.val_scenario, &tr.site, 6, &mk_random).unwrap();
    let trained = {
        let mut t = tr;
        t.st.config.val_episodes = 6;
        t.validate().unwrap()
    };
    eprintln!("random {random:?}\ntrained {trained:?}");
    assert!(
        trained.reward > random.reward,
        "trained reward {:.2} ≤ random {:.2}",
        trained.reward,
        random.reward
    );
}

/// The from-scratch recipe on the tiny building (`weights/configs/marl-scratch.toml`'s shape):
/// team sizes 1–3 and three buildings drawn per episode, the wall shield in the environment,
/// the three tasks' rewards summed, two update shards, no teacher.
fn scratch_config(dir: &Path) -> TrainConfig {
    let (cfg, _) = tiny_config(dir);
    TrainConfig {
        name: "tiny-scratch".into(),
        robots: Span { lo: 1, hi: 3 },
        map_seeds: Some(Span { lo: 100, hi: 102 }),
        shield: true,
        task_weights: [1.0, 2.0, 2.0],
        update_shards: 2,
        ..cfg
    }
}

#[test]
fn scratch_run_resumes_exactly_with_ranges_shield_and_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 3,
        epochs: 1,
        ..scratch_config(tmp.path())
    };
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ta = train(cfg.clone(), &a, Path::new("."), false, &opts).unwrap();
    let first = LegOptions {
        max_updates: Some(2),
        ..opts.clone()
    };
    train(cfg.clone(), &b, Path::new("."), false, &first).unwrap();
    let tb = train(cfg.clone(), &b, Path::new("."), true, &opts).unwrap();
    assert_eq!((ta.st.update, tb.st.update), (3, 3));
    assert!(
        ta.st.actor.data == tb.st.actor.data,
        "actor parameters differ"
    );
    assert!(
        ta.st.critic.data == tb.st.critic.data,
        "critic parameters differ"
    );
    assert_eq!(ta.st.adam_critic, tb.st.adam_critic);
    let log = |p: &Path| std::fs::read_to_string(p.join("log.csv")).unwrap();
    let col = |text: &str, name: &str| -> Vec<String> {
        let k = LOG_COLUMNS.iter().position(|c| *c == name).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(k).unwrap_or("").to_string())
            .collect()
    };
    let num = |v: Vec<String>| -> Vec<f64> { v.iter().map(|x| x.parse().unwrap()).collect() };
    let (la, lb) = (log(&a), log(&b));
    for c in LOG_COLUMNS
        .iter()
        .filter(|c| !is_timing_column(c) && !c.starts_with("val/"))
    {
        assert_eq!(col(&la, c), col(&lb, c), "{c}");
    }
    // The draw really varies the team, and the shield really steps in.
    let sizes = num(col(&la, "charts/team_size"));
    assert!(
        sizes.iter().any(|s| s.fract() != 0.0 || *s != sizes[0]),
        "{sizes:?}"
    );
    assert!(num(col(&la, "charts/shielded_frac"))
        .iter()
        .any(|f| *f > 0.0));
    // Same run on one thread: the same bits (the shards' sum does not depend on threads).
    let one = TrainConfig {
        rollout_threads: 1,
        ..cfg
    };
    let tc = train(one, &tmp.path().join("c"), Path::new("."), false, &opts).unwrap();
    assert!(
        ta.st.actor.data == tc.st.actor.data,
        "thread count changed the run"
    );
}

#[test]
fn scratch_smoke_training_beats_the_random_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 12,
        lr: 1e-3,
        ..scratch_config(tmp.path())
    };
    let dir = tmp.path().join("run");
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let tr = train(cfg, &dir, Path::new("."), false, &opts).unwrap();
    let mk_random =
        || -> Box<dyn cisense_sim_host::planners::Planner> { Box::new(RandomPlanner::default()) };
    let random = validate_with(&tr.val_scenario, &tr.site, 6, &mk_random).unwrap();
    let trained = {
        let mut t = tr;
        t.st.config.val_episodes = 6;
        t.validate().unwrap()
    };
    eprintln!("random {random:?}\ntrained {trained:?}");
    assert!(
        trained.reward > random.reward && trained.tracking < random.tracking,
        "trained {trained:?} vs random {random:?}"
    );
}

/// DAgger labels: the teacher labels every visited state; with β = 1 it drives (the executed
/// actions are its labels), with β = 0 the student drives and the labels are still the
/// teacher's (they differ from a random student's actions on most steps).
#[test]
fn dagger_labels_the_students_states() {
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let fw = test_actor(5).to_float_weights(norm_of(&sc));
    let (t, l, n) = (100usize, 25usize, 2usize);
    let run = |beta: f32| {
        let mut env = Slot::new(
            0,
            &sc,
            &site,
            train_seed(1, 0, 0, 1),
            0,
            RewardDetections::Truth,
            teacher(&site),
        )
        .unwrap();
        let mut buf = EnvBuf::new(t, n, sc.humans.count, l);
        let w = Worlds::one(&sc, &site, None, 1, 1);
        let cx = RolloutCtx {
            teacher_beta: beta,
            labels: true,
            ..one_world(&fw, &w, 1, t, l)
        };
        rollout_env(&cx, &mut env, &mut buf).unwrap();
        buf
    };
    let same = |b: &EnvBuf| {
        (0..t * n)
            .filter(|&r| b.act_speed[r] == b.label_speed[r] && b.act_turn[r] == b.label_turn[r])
            .count()
    };
    let driven = run(1.0);
    assert_eq!(same(&driven), t * n, "β = 1: the teacher drives");
    // The teacher moves: some label asks for speed.
    assert!(driven.label_speed.iter().any(|&s| s > 0));
    let student = run(0.0);
    let agree = same(&student);
    assert!(agree < t * n / 2, "β = 0: {agree} of {} agree", t * n);
    let moving = student.label_speed.iter().filter(|&&s| s > 0).count();
    // (a random student faces the wrong way often: then the teacher turns in place)
    assert!(
        moving > t * n / 10,
        "labels ask for speed on {moving} rows only"
    );
}

/// A run with the DAgger warm start and the decaying imitation term resumes exactly across
/// the switch from behaviour cloning to MAPPO (the teacher restarts at episode boundaries,
/// where checkpoints are taken).
#[test]
fn dagger_run_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 4,
        epochs: 1,
        bc_updates: 2,
        bc_beta_updates: 2,
        bc_aux_coef: 0.5,
        bc_aux_updates: 2,
        ..cfg
    };
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ta = train(cfg.clone(), &a, Path::new("."), false, &opts).unwrap();
    let first = LegOptions {
        max_updates: Some(2),
        ..opts.clone()
    };
    train(cfg.clone(), &b, Path::new("."), false, &first).unwrap();
    let tb = train(cfg, &b, Path::new("."), true, &opts).unwrap();
    assert_eq!((ta.st.update, tb.st.update), (4, 4));
    assert!(
        ta.st.actor.data == tb.st.actor.data,
        "actor parameters differ"
    );
    assert!(
        ta.st.critic.data == tb.st.critic.data,
        "critic parameters differ"
    );
    // The imitation term was on after the warm start: its loss is logged.
    let log = std::fs::read_to_string(a.join("log.csv")).unwrap();
    let col = LOG_COLUMNS
        .iter()
        .position(|c| *c == "losses/bc_loss")
        .unwrap();
    let row3: Vec<&str> = log.lines().nth(3).unwrap().split(',').collect();
    assert!(row3[col].parse::<f64>().unwrap().is_finite(), "{row3:?}");
}

/// Weight averaging is the element-wise mean of actor and critic; layouts must match.
#[test]
fn average_is_the_parameter_mean() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let cfg = TrainConfig {
        total_steps: 4 * 100,
        epochs: 1,
        ..cfg
    };
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let a = train(cfg, &tmp.path().join("a"), Path::new("."), false, &opts)
        .unwrap()
        .st;
    let mut b = a.clone();
    b.actor.data.iter_mut().for_each(|v| *v += 2.0);
    b.critic.data.iter_mut().for_each(|v| *v -= 2.0);
    b.update += 1;
    let m = checkpoint::average(&[a.clone(), b.clone()]).unwrap();
    assert_eq!(m.update, b.update, "counters from the last state");
    for ((x, y), z) in a.actor.data.iter().zip(&b.actor.data).zip(&m.actor.data) {
        assert!((0.5 * (x + y) - z).abs() < 1e-6);
    }
    for (x, z) in a.critic.data.iter().zip(&m.critic.data) {
        assert!((x - 1.0 - z).abs() < 1e-6);
    }
    let mut c = a.clone();
    c.actor.data.pop();
    assert!(checkpoint::average(&[a, c]).is_err());
}

/// Tempering divides both heads' logits by T in every state (so greedy actions are unchanged)
/// and leaves everything else alone; a bad temperature is an error.
#[test]
fn temper_divides_the_logits_and_keeps_the_greedy_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let mut st = train(
        TrainConfig {
            total_steps: 100,
            epochs: 1,
            ..cfg
        },
        &tmp.path().join("a"),
        Path::new("."),
        false,
        &LegOptions {
            no_validation: true,
            ..LegOptions::default()
        },
    )
    .unwrap()
    .st;
    st.actor = test_actor(5);
    let t = 0.3f32;
    let hot = checkpoint::temper(&st, t).unwrap();
    assert_eq!(hot.critic, st.critic);
    assert_eq!(hot.update, st.update);
    // The original's greedy episode (100 steps), then both actors along its frames.
    let fw0 = st.actor.to_float_weights(norm_of(&sc));
    let frames = record_episodes(&fw0, &sc, &site, &[2], 1, 1, Some(100))
        .unwrap()
        .remove(0);
    let logits = |actor: &ParamStore| {
        let fw = actor.to_float_weights(norm_of(&sc));
        let mut state = vec![([0.0f32; D], [0.0f32; D]); 2];
        let (mut all, mut greedy) = (vec![], vec![]);
        for s in &frames {
            let (next, ls) = float_team_step(&fw, &state, &s.frames, &s.prior);
            state = next;
            for l in ls {
                all.extend_from_slice(&l.speed);
                all.extend_from_slice(&l.turn);
                greedy.push((
                    cisense_runtime::policy::float::argmax_f32(&l.speed),
                    cisense_runtime::policy::float::argmax_f32(&l.turn),
                ));
            }
        }
        (all, greedy)
    };
    let (a, ga) = logits(&st.actor);
    let (b, gb) = logits(&hot.actor);
    assert!(frames.len() > 100 && ga.len() == 2 * frames.len());
    assert_eq!(ga, gb, "greedy actions (hence the trajectory) unchanged");
    let mut worst = 0.0f32;
    for (x, y) in a.iter().zip(&b) {
        worst = worst.max((x / t - y).abs() / (1.0 + (x / t).abs()));
    }
    assert!(
        worst < 1e-4,
        "tempered logits ≠ logits / T (rel. err {worst})"
    );
    assert!(a.iter().any(|x| x.abs() > 0.1), "decisive heads expected");
    assert!(checkpoint::temper(&st, 0.0).is_err());
    assert!(checkpoint::temper(&st, f32::NAN).is_err());
    // The speed prior moves only the speed head's bias, by b × k.
    let fast = checkpoint::speed_prior(&st, 0.5).unwrap();
    let spec = st.actor.spec("head_speed.b").clone();
    for (i, (x, y)) in st.actor.data.iter().zip(&fast.actor.data).enumerate() {
        let k = i.wrapping_sub(spec.offset);
        let want = if k < spec.len() {
            x + 0.5 * k as f32
        } else {
            *x
        };
        assert_eq!(*y, want, "scalar {i}");
    }
    assert!(checkpoint::speed_prior(&st, f32::INFINITY).is_err());
    // The turn prior moves only the no-turn logit's bias (the middle one), by c.
    let straight = checkpoint::turn_prior(&st, 1.25).unwrap();
    let spec = st.actor.spec("head_turn.b").clone();
    for (i, (x, y)) in st.actor.data.iter().zip(&straight.actor.data).enumerate() {
        let want = if i == spec.offset + 1 { x + 1.25 } else { *x };
        assert_eq!(*y, want, "scalar {i}");
    }
    assert!(checkpoint::turn_prior(&st, f32::NAN).is_err());
}

/// The critic-only updates after the warm start leave the actor untouched (and without them
/// the same update moves it).
#[test]
fn actor_freeze_steps_only_the_critic() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let per = (cfg.num_envs * cfg.rollout_steps) as u64;
    let run = |name: &str, updates: u64, freeze: u64| {
        let c = TrainConfig {
            total_steps: updates * per,
            epochs: 1,
            actor_freeze_updates: freeze,
            ..cfg.clone()
        };
        let opts = LegOptions {
            no_validation: true,
            ..LegOptions::default()
        };
        train(c, &tmp.path().join(name), Path::new("."), false, &opts)
            .unwrap()
            .st
    };
    let one = run("one", 1, 2);
    let two = run("two", 2, 2);
    let free = run("free", 1, 0);
    assert_eq!(two.update, 2);
    assert_eq!(one.actor, two.actor, "the actor must not move while frozen");
    assert_ne!(one.critic, two.critic, "the critic trains");
    assert_ne!(
        free.actor, one.actor,
        "unfrozen, the same update moves the actor"
    );
}

/// The `error` reward is minus the step's tracking error of the (ground-truth-fed) team belief
/// against the true positions after the step, the evaluation metric's own definition; the
/// trajectory does not depend on which reward is recorded.
#[test]
fn error_reward_is_minus_the_step_error() {
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let fw = test_actor(9).to_float_weights(norm_of(&sc));
    let n = sc.robots.count;
    let run = |reward: RewardKind, steps: usize| {
        let mut env = Slot::new(
            0,
            &sc,
            &site,
            train_seed(2, 0, 0, 1),
            0,
            RewardDetections::Truth,
            None,
        )
        .unwrap();
        let mut buf = EnvBuf::new(steps, n, sc.humans.count, steps);
        let w = Worlds::one(&sc, &site, None, 2, 1);
        let cx = RolloutCtx {
            reward,
            ..one_world(&fw, &w, 2, steps, steps)
        };
        rollout_env(&cx, &mut env, &mut buf).unwrap();
        (env, buf)
    };
    for steps in [1usize, 7, 40] {
        let (env, buf) = run(RewardKind::Error, steps);
        let truth = &env.env.output().truth.positions;
        let want =
            -cisense_runtime::metrics::tracking_error(env.env.belief().positions(), truth) as f32;
        assert!((buf.reward[steps - 1] - want).abs() < 1e-6, "step {steps}");
        assert!(buf.reward.iter().all(|r| r.is_finite() && *r <= 0.0));
        let (_, imp) = run(RewardKind::Improvement, steps);
        assert_eq!(imp.act_speed, buf.act_speed);
        assert_eq!(imp.act_turn, buf.act_turn);
        assert!(imp.reward.iter().all(|r| *r >= 0.0));
    }
}

/// With `reward_detections = "team"` the training belief is fed the team's own noisy
/// detections, so the `error` reward of every step is minus the error `cisense eval` scores
/// for the same actions (replayed through the evaluation's episode loop); the default
/// (ground-truth detections, the paper's) differs from it.
#[test]
fn team_detections_make_the_error_reward_the_evaluated_error() {
    use cisense_sim_host::episode::{run_episode_with, EpisodeOptions};
    use cisense_sim_host::planners::{Command, EpisodeContext, Observation, Planner};
    use cisense_weights::config::RewardDetections;
    struct Replay(Vec<(u8, u8)>, usize, usize);
    impl Planner for Replay {
        fn name(&self) -> &str {
            "replay"
        }
        fn reset(&mut self, _: &EpisodeContext) {}
        fn act(&mut self, _: &Observation, out: &mut [Command]) {
            for c in out.iter_mut() {
                let (s, t) = self.0[self.1];
                *c = Command::Discrete(cisense_runtime::Action::new(s, t).unwrap());
                self.1 += 1;
            }
            self.2 += 1;
        }
    }
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let fw = test_actor(9).to_float_weights(norm_of(&sc));
    let (n, steps) = (sc.robots.count, 40usize);
    let seed = train_seed(2, 0, 0, 1);
    let run_as = |sensing: RewardDetections, reward: RewardKind| {
        let mut env = Slot::new(0, &sc, &site, seed, 0, sensing, None).unwrap();
        let mut buf = EnvBuf::new(steps, n, sc.humans.count, steps);
        let w = Worlds::one(&sc, &site, None, 2, 1);
        let cx = RolloutCtx {
            reward,
            ..one_world(&fw, &w, 2, steps, steps)
        };
        rollout_env(&cx, &mut env, &mut buf).unwrap();
        buf
    };
    let run = |sensing| run_as(sensing, RewardKind::Error);
    let team = run(RewardDetections::Team);
    let actions: Vec<(u8, u8)> = team
        .act_speed
        .iter()
        .zip(&team.act_turn)
        .map(|(s, t)| (*s, *t))
        .collect();
    assert_eq!(actions.len(), steps * n);
    let mut world = cisense_sim_host::episode::Env::new(
        &sc,
        site.clone(),
        seed,
        vec![],
        cisense_sim_host::episode::Sensing::Team,
    )
    .unwrap();
    let mut replay = Replay(actions, 0, 0);
    let mut evaluated = vec![];
    let opts = EpisodeOptions {
        steps: Some(steps as u32),
        ..EpisodeOptions::default()
    };
    run_episode_with(&mut world, &mut replay, &opts, &mut |_, v| {
        if v.output.step > 0 {
            evaluated.push(v.errors.tracking);
        }
    })
    .unwrap();
    assert_eq!(evaluated.len(), steps);
    for (t, (r, e)) in team.reward.iter().zip(&evaluated).enumerate() {
        assert!(
            (*r + *e as f32).abs() < 1e-5,
            "step {t}: reward {r} vs error {e}"
        );
    }
    // The errors are always the team belief's (what evaluation scores); the detections only
    // choose the belief whose active improvement is the reward.
    let truth = run_as(RewardDetections::Truth, RewardKind::Improvement);
    let team_imp = run_as(RewardDetections::Team, RewardKind::Improvement);
    assert_eq!(
        truth.act_speed, team.act_speed,
        "same actions, other belief"
    );
    assert!(
        truth
            .reward
            .iter()
            .zip(&team_imp.reward)
            .any(|(a, b)| a != b),
        "ground-truth and noisy detections gave the same reward belief"
    );
}

/// Issue 17's hybrid mixes: the training scenario's fixed cameras stand in every training
/// world (their detections in the belief and the critic's visibility flags), and a run can
/// start from another run's parameters (`init_from`) with a different team size.
#[test]
fn fixed_cameras_train_beside_the_robots_and_init_from_carries_the_parameters() {
    let tmp = tempfile::tempdir().unwrap();
    let (cfg, _) = tiny_config(tmp.path());
    let opts = LegOptions {
        no_validation: true,
        max_updates: Some(1),
        ..LegOptions::default()
    };
    let base = tmp.path().join("base");
    let tb = train(cfg.clone(), &base, Path::new("."), false, &opts).unwrap();
    // The same building with one of FC's cameras and one robot fewer.
    let mut s = tiny();
    s.fixed_cameras.count = 1;
    s.robots.count = 1;
    let sc = tmp.path().join("f1m1.toml");
    std::fs::write(&sc, s.to_toml()).unwrap();
    let hybrid = TrainConfig {
        scenario: sc.display().to_string(),
        robots: Span::one(1),
        init_from: base.join(checkpoint::FILE).display().to_string(),
        ..cfg
    };
    let site = Site::generate(&s).unwrap();
    let worlds = Worlds::new(&hybrid, &s, &site).unwrap();
    assert_eq!(worlds.buildings[0].cameras.len(), 1);
    let env = worlds
        .env(&worlds.draw(0, 0), cisense_sim_host::episode::Sensing::Team)
        .unwrap();
    assert_eq!(env.world().fixed_cameras().len(), 1);
    assert_eq!(env.world().robots().len(), 1);
    let t = Trainer::new(hybrid.clone(), Path::new("."), None).unwrap();
    assert_eq!(t.st.update, 0);
    assert!(t.st.actor.data == tb.st.actor.data, "init_from: actor");
    assert!(t.st.critic.data == tb.st.critic.data, "init_from: critic");
    assert_eq!(t.st.value_norm, tb.st.value_norm);
    // And it trains (one update) from there.
    let th = train(
        hybrid,
        &tmp.path().join("hybrid"),
        Path::new("."),
        false,
        &opts,
    )
    .unwrap();
    assert_eq!(th.st.update, 1);
    assert!(th.st.actor.data != tb.st.actor.data);
}

/// The `detections` credit changes what each robot is credited with, not what happens: the
/// same actions as the team credit, and every step's robot rewards sum to the team's reward
/// (the tiny scenario has no fixed cameras, so nothing is earned by a camera).
#[test]
fn detections_credit_splits_the_team_reward() {
    let sc = tiny();
    let site = Site::generate(&sc).unwrap();
    let fw = test_actor(4).to_float_weights(norm_of(&sc));
    let n = sc.robots.count;
    let steps = 60;
    let run = |credit: Credit| {
        let mut env = Slot::new(
            0,
            &sc,
            &site,
            train_seed(3, 0, 0, 1),
            0,
            RewardDetections::Truth,
            None,
        )
        .unwrap();
        let mut buf = EnvBuf::with_credit(
            steps,
            n,
            sc.humans.count,
            steps,
            credit == Credit::Detections,
        );
        let w = Worlds::one(&sc, &site, None, 3, 1);
        let cx = RolloutCtx {
            credit,
            task_weights: [1.0, 5.0, 5.0],
            ..one_world(&fw, &w, 3, steps, steps)
        };
        rollout_env(&cx, &mut env, &mut buf).unwrap();
        buf
    };
    let (team, own) = (run(Credit::Team), run(Credit::Detections));
    assert_eq!(team.act_speed, own.act_speed);
    assert_eq!(team.act_turn, own.act_turn);
    assert_eq!(own.columns(), n);
    let mut credited = 0;
    for t in 0..steps {
        let row = &own.reward[t * n..(t + 1) * n];
        let sum: f32 = row.iter().sum();
        assert!(
            (sum - team.reward[t]).abs() <= 1e-4 * (1.0 + team.reward[t]),
            "step {t}"
        );
        credited += usize::from(row.iter().any(|r| (r - row[0]).abs() > 1e-6));
    }
    assert!(credited > 0, "no step credited robots differently");
}

/// A `detections` run has a per-robot critic, resumes bit for bit, and refuses to continue
/// with the team credit (the critic's layout differs).
#[test]
fn detections_credit_run_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = TrainConfig {
        total_steps: 4 * 100 * 3,
        epochs: 1,
        credit: Credit::Detections,
        ..scratch_config(tmp.path())
    };
    let opts = LegOptions {
        no_validation: true,
        ..LegOptions::default()
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ta = train(cfg.clone(), &a, Path::new("."), false, &opts).unwrap();
    assert!(ta
        .st
        .critic
        .has_linear(cisense_weights::params::CRITIC_SELF));
    let first = LegOptions {
        max_updates: Some(2),
        ..opts.clone()
    };
    train(cfg.clone(), &b, Path::new("."), false, &first).unwrap();
    let tb = train(cfg.clone(), &b, Path::new("."), true, &opts).unwrap();
    assert!(ta.st.actor.data == tb.st.actor.data, "actor differs");
    assert!(ta.st.critic.data == tb.st.critic.data, "critic differs");
    let st = checkpoint::load(&b.join(checkpoint::FILE)).unwrap();
    let mut wrong = st.clone();
    wrong.config.credit = Credit::Team;
    let err = Trainer::new(wrong.config.clone(), Path::new("."), Some(wrong))
        .err()
        .expect("a team-credit run on a per-robot critic must be refused");
    assert!(err.to_string().contains("credit"), "{err}");
}

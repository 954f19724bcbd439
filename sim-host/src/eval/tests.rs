//! Harness tests on synthetic rows and on a tiny real suite.
use super::output::*;
use super::summary::*;
use super::*;

fn cfg(methods: &[&str], robots: &[usize], scenarios: usize) -> SuiteConfig {
    SuiteConfig {
        policy: None,
        suite: "main".into(),
        methods: methods.iter().map(|s| s.to_string()).collect(),
        robots: robots.to_vec(),
        scenarios,
        seed_base: EVAL_SEED_MIN,
        horizon: 20,
        scenario_digest: Scenario::default().digest(),
        version: "test".into(),
        paper_policy: None,
    }
}

fn synthetic(c: &SuiteConfig) -> (Vec<Row>, Vec<Timing>) {
    let rows: Vec<Row> = (0..c.episodes())
        .map(|i| {
            let (m, r, s) = c.episode(i);
            Row {
                index: i,
                method: c.methods[m].clone(),
                robots: c.robots[r],
                mobile: c.robots[r],
                fixed_cameras: 0,
                scenario: s,
                seed: c.seed_base + s as u64,
                tracking_error: round6(1.0 + i as f64 / 7.0),
                occupancy_error: round6(2.0 + (i % 3) as f64),
                flow_error: round6(0.5 * s as f64),
                reward_tracking: 1.0,
                reward_occupancy: 2.0,
                reward_flow: 3.0,
                digest: format!("d{i}"),
            }
        })
        .collect();
    let t = rows
        .iter()
        .map(|r| Timing {
            index: r.index,
            method: r.method.clone(),
            robots: r.robots,
            seed: r.seed,
            wall_ms: 1.5,
        })
        .collect();
    (rows, t)
}

#[test]
fn csv_round_trips_and_summary_is_right() {
    let c = cfg(&["fc", "ws"], &[3, 4], 3);
    let (rows, _) = synthetic(&c);
    let text = episodes_csv(&rows);
    assert_eq!(parse_episodes(&text, "x").unwrap(), rows);
    let stats = summarise(&c, &rows);
    assert_eq!(stats.len(), 2 * 2 * 3);
    let s = &stats[2]; // fc, 3, flow: 0, 0.5, 1.0
    assert_eq!((s.task, s.n), ("flow", 3));
    assert!((s.mean - 0.5).abs() < 1e-12 && (s.std - 0.5).abs() < 1e-12);
    let md = summary_md(&c, &stats);
    assert!(
        md.contains("| FC | 3 |") && md.contains("0.50 ± 0.50"),
        "{md}"
    );
}

#[test]
fn shards_merge_into_the_unsharded_files_and_bad_shards_are_refused() {
    let c = cfg(&["fc", "mcpp"], &[3], 5);
    let (rows, times) = synthetic(&c);
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    prepare_dir(&full).unwrap();
    write_outputs(&full, &c, Shard::ALL, &rows, &times, vec![]).unwrap();
    let mut dirs = Vec::new();
    for k in 1..=3 {
        let sh = Shard { index: k, count: 3 };
        let d = tmp.path().join(format!("s{k}"));
        prepare_dir(&d).unwrap();
        let r: Vec<Row> = rows.iter().filter(|r| sh.has(r.index)).cloned().collect();
        let t: Vec<Timing> = times.iter().filter(|t| sh.has(t.index)).cloned().collect();
        write_outputs(&d, &c, sh, &r, &t, vec![]).unwrap();
        assert!(!d.join("summary.csv").exists());
        dirs.push(d);
    }
    let merged = tmp.path().join("merged");
    merge(&dirs, &merged).unwrap();
    for f in ["episodes.csv", "summary.csv", "summary.md", "timings.csv"] {
        assert_eq!(
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
    assert!(merged.join("main_results.png").exists() && merged.join("main_results.svg").exists());
    // Missing shard.
    let e = merge(&dirs[..2], &tmp.path().join("m2"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing shards: 3/3"), "{e}");
    // Duplicate shard.
    let e = merge(
        &[dirs[0].clone(), dirs[0].clone(), dirs[1].clone()],
        &tmp.path().join("m3"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("given twice"), "{e}");
    // A half-written / altered CSV.
    let ep = dirs[1].join("episodes.csv");
    let text = std::fs::read_to_string(&ep).unwrap();
    std::fs::write(&ep, &text[..text.len() / 2]).unwrap();
    let e = merge(&dirs, &tmp.path().join("m4"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not match its manifest"), "{e}");
    std::fs::write(&ep, &text).unwrap();
    // No manifest (an interrupted run).
    std::fs::remove_file(dirs[2].join("manifest.json")).unwrap();
    let e = merge(&dirs, &tmp.path().join("m5"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("manifest.json"), "{e}");
    // Malformed manifest.
    std::fs::write(dirs[2].join("manifest.json"), "{ not json").unwrap();
    let e = merge(&dirs, &tmp.path().join("m6"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("malformed"), "{e}");
}

#[test]
fn bad_arguments_are_named() {
    assert!(Method::parse("nope")
        .unwrap_err()
        .to_string()
        .contains("known: fc, ws, mcpp, pm"));
    assert!(
        Shard::parse("0/3").is_err() && Shard::parse("4/3").is_err() && Shard::parse("x").is_err()
    );
    assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
    #[cfg(unix)]
    {
        let e = prepare_dir(std::path::Path::new("/proc/cisense-no")).unwrap_err();
        assert!(
            e.to_string().contains("cannot create output directory"),
            "{e}"
        );
    }
}

#[test]
fn a_tiny_real_suite_is_reproducible_across_threads_and_shards() {
    let scenario = Scenario::default();
    let mut c = cfg(&["fc", "mcpp"], &[3], 2);
    c.horizon = 30;
    let (a, _) = run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).unwrap();
    let (s1, _) = run_suite(&scenario, &c, Shard { index: 1, count: 2 }, 2, &|| {}).unwrap();
    let (s2, _) = run_suite(&scenario, &c, Shard { index: 2, count: 2 }, 2, &|| {}).unwrap();
    let mut m: Vec<Row> = s1.into_iter().chain(s2).collect();
    m.sort_by_key(|r| r.index);
    assert_eq!(episodes_csv(&m), episodes_csv(&a));
    let fc = a.iter().find(|r| r.method == "fc").unwrap();
    assert_eq!((fc.mobile, fc.fixed_cameras), (0, 3));
    for r in &a {
        assert!(r.tracking_error.is_finite() && r.tracking_error >= 0.0);
    }
}

#[test]
fn marl_runs_through_the_runtime_policy_reproducibly() {
    let scenario = Scenario::default();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("random.cisw");
    let blob = cisense_runtime::policy::synth::random_blob(3).1;
    std::fs::write(&path, &blob).unwrap();
    let mut c = cfg(&["marl", "still"], &[2], 2);
    c.horizon = 25;
    // Without a policy: a clear error.
    let e = run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).unwrap_err();
    assert!(e.to_string().contains("--policy"), "{e}");
    c.policy = Some(PolicyRef {
        path: path.display().to_string(),
        digest: blake3::hash(&blob).to_hex().to_string(),
    });
    let (a, _) = run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).unwrap();
    let (b, _) = run_suite(&scenario, &c, Shard::ALL, 2, &|| {}).unwrap();
    assert_eq!(episodes_csv(&a), episodes_csv(&b));
    assert!(a.iter().any(|r| r.method == "marl" && r.mobile == 2));
    // A digest that does not match the file is refused.
    c.policy.as_mut().unwrap().digest = "0".repeat(64);
    assert!(run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).is_err());
}

/// The `marl-paper` ablation row is the `marl` planner over a paper-observation blob: the
/// same errors episode for episode as `marl` given that blob; without the blob, or with a
/// belief-mode one, the suite is refused with the reason.
#[test]
fn marl_paper_is_the_marl_planner_over_a_paper_blob() {
    use cisense_runtime::policy::arch::Obs;
    use cisense_runtime::policy::synth::random_blob_obs;
    let scenario = Scenario::default();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, blob: &[u8]| {
        let path = dir.path().join(name);
        std::fs::write(&path, blob).unwrap();
        PolicyRef {
            path: path.display().to_string(),
            digest: blake3::hash(blob).to_hex().to_string(),
        }
    };
    let paper = write("paper.cisw", &random_blob_obs(3, Obs::Paper).1);
    let belief = write("belief.cisw", &random_blob_obs(3, Obs::Belief).1);
    let mut c = cfg(&["marl-paper", "marl"], &[2], 2);
    c.horizon = 25;
    c.policy = Some(paper.clone());
    let e = run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).unwrap_err();
    assert!(e.to_string().contains("--paper-policy"), "{e}");
    c.paper_policy = Some(belief);
    let e = run_suite(&scenario, &c, Shard::ALL, 1, &|| {}).unwrap_err();
    assert!(e.to_string().contains("paper-observation blob"), "{e}");
    c.paper_policy = Some(paper);
    let (rows, _) = run_suite(&scenario, &c, Shard::ALL, 2, &|| {}).unwrap();
    let errors = |m: &str| -> Vec<[f64; 3]> {
        rows.iter()
            .filter(|r| r.method == m)
            .map(|r| [r.tracking_error, r.occupancy_error, r.flow_error])
            .collect()
    };
    assert_eq!(errors("marl-paper").len(), 2);
    assert_eq!(errors("marl-paper"), errors("marl"));
}

/// One method failing never loses the others' episodes (issue 17): with PM at n = 3 refused,
/// every other episode runs and gives the rows of a clean run, the failure is counted per
/// (method, team size), and `run_prepared` (which needs every row) names it.
#[test]
fn a_failing_method_keeps_the_other_episodes() {
    let scenario = Scenario::default();
    let c = cfg(&["ws", "pm"], &[2, 3], 2);
    let clean = {
        let base = prepare(&scenario, &c).unwrap();
        run_prepared_all(&scenario, &c, &base, Shard::ALL, &|| {}).unwrap()
    };
    assert!(clean.failures.is_empty(), "{:?}", clean.failures);
    assert_eq!(clean.rows.len(), c.episodes());
    let mut base = prepare(&scenario, &c).unwrap();
    base.mark_failed(Method::Pm, 3, "forced for the test".into());
    let out = run_prepared_all(&scenario, &c, &base, Shard::ALL, &|| {}).unwrap();
    let kept: Vec<Row> = clean
        .rows
        .iter()
        .filter(|r| !(r.method == "pm" && r.robots == 3))
        .cloned()
        .collect();
    assert_eq!(out.rows, kept);
    assert_eq!(out.timings.len(), kept.len());
    assert_eq!(
        out.failures,
        vec![Failure {
            method: "pm".into(),
            robots: 3,
            episodes: 2,
            error: "planner: pm n=3: forced for the test".into(),
        }]
    );
    let e = run_prepared(&scenario, &c, &base, Shard::ALL, &|| {}).unwrap_err();
    assert!(e.to_string().contains("pm n=3: 2 episode(s) failed"), "{e}");
}

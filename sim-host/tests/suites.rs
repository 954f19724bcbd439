//! The paper's experiments as `cisense eval` suites (issue 17), run tiny through the program
//! itself: each suite's configuration is what the docs say, its files are the same bytes on 1
//! and 2 threads and after shard + merge, and bad arguments are refused before any episode.
use std::path::{Path, PathBuf};
use std::process::Command;

const CISENSE: &str = env!("CARGO_BIN_EXE_cisense");

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cisense(args: &[&str]) -> std::process::Output {
    Command::new(CISENSE)
        .args(args)
        .current_dir(repo())
        .output()
        .expect("run cisense")
}

fn ok(args: &[&str]) {
    let out = cisense(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `cisense eval --suite SUITE --out OUT SMALL… EXTRA…`, expected to succeed.
fn eval(suite: &str, out: &str, small: &[&str], extra: &[&str]) {
    let mut a = vec!["eval", "--suite", suite, "--out", out];
    a.extend_from_slice(small);
    a.extend_from_slice(extra);
    ok(&a);
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn manifest_config(dir: &Path) -> serde_json::Value {
    let m: serde_json::Value = serde_json::from_slice(&read(&dir.join("manifest.json"))).unwrap();
    m["config"].clone()
}

#[test]
fn scale_is_every_size_one_to_ten_and_reproducible() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "ws,fc", "--scenarios", "2", "--steps", "30"];
    let run = |out: &str, extra: &[&str]| eval("scale", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("two"), &["--threads", "2"]);
    run(&d("s1"), &["--shard", "1/2"]);
    run(&d("s2"), &["--shard", "2/2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    let cfg = manifest_config(&tmp.path().join("one"));
    assert_eq!(cfg["suite"], "scale");
    assert_eq!(
        cfg["robots"],
        serde_json::json!([1, 2, 3, 4, 5, 6, 7, 8, 9, 10])
    );
    for f in ["episodes.csv", "summary.csv", "summary.md", "marginal.csv"] {
        let a = read(&tmp.path().join("one").join(f));
        assert_eq!(a, read(&tmp.path().join("two").join(f)), "{f}: threads");
        assert_eq!(a, read(&tmp.path().join("merged").join(f)), "{f}: merge");
    }
    let md = String::from_utf8(read(&tmp.path().join("one/summary.md"))).unwrap();
    assert!(md.contains("Marginal utility"), "{md}");
    assert!(tmp.path().join("merged/scalability.png").exists());
}

#[test]
fn ood_runs_the_default_and_four_variants_and_merges_per_variant() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "ws", "--scenarios", "2", "--steps", "30"];
    let run = |out: &str, extra: &[&str]| eval("ood", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("two"), &["--threads", "2"]);
    run(&d("s1"), &["--shard", "1/2"]);
    run(&d("s2"), &["--shard", "2/2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    let variants = ["default", "sparse", "crowded", "long-dwell", "skewed"];
    let mut digests = Vec::new();
    for v in variants {
        let cfg = manifest_config(&tmp.path().join("one").join(v));
        assert_eq!(cfg["suite"], "ood");
        assert_eq!(cfg["robots"], serde_json::json!([5]));
        digests.push(cfg["scenario_digest"].as_str().unwrap().to_string());
        let f = format!("{v}/episodes.csv");
        let a = read(&tmp.path().join("one").join(&f));
        assert_eq!(a, read(&tmp.path().join("two").join(&f)), "{f}: threads");
        assert_eq!(a, read(&tmp.path().join("merged").join(&f)), "{f}: merge");
    }
    digests.sort();
    digests.dedup();
    assert_eq!(digests.len(), 5, "each variant is its own scenario");
    for f in ["ood.csv", "ood.md"] {
        let a = read(&tmp.path().join("one").join(f));
        assert_eq!(a, read(&tmp.path().join("merged").join(f)), "{f}: merge");
    }
    let md = String::from_utf8(read(&tmp.path().join("one/ood.md"))).unwrap();
    assert!(
        md.contains("Skewed (OOD)") && md.contains("Long Dwell (OOD)"),
        "{md}"
    );
}

#[test]
fn reward_keeps_one_episode_seed_and_varies_the_planner_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "ws,mcpp", "--scenarios", "3", "--steps", "30"];
    let run = |out: &str, extra: &[&str]| eval("reward", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("s1"), &["--shard", "1/2", "--threads", "2"]);
    run(&d("s2"), &["--shard", "2/2", "--threads", "2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    for f in ["episodes.csv", "reward.csv", "summary.md"] {
        let a = read(&tmp.path().join("one").join(f));
        assert_eq!(a, read(&tmp.path().join("merged").join(f)), "{f}: merge");
    }
    let ep = String::from_utf8(read(&tmp.path().join("one/episodes.csv"))).unwrap();
    let rows: Vec<Vec<&str>> = ep.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    // One episode seed for every row; WS's behaviour varies with its planner seed, MCPP's
    // (deterministic) does not, and the reward table counts it once.
    assert!(rows.iter().all(|r| r[6] == "1000000000"), "{ep}");
    let digest = |m: &str| {
        let mut v: Vec<&str> = rows.iter().filter(|r| r[1] == m).map(|r| r[13]).collect();
        v.sort();
        v.dedup();
        v.len()
    };
    assert_eq!(digest("ws"), 3, "{ep}");
    assert_eq!(digest("mcpp"), 1, "{ep}");
    let pts = String::from_utf8(read(&tmp.path().join("one/reward.csv"))).unwrap();
    assert_eq!(pts.lines().count(), 1 + 4 * 3, "{pts}");
}

#[test]
fn hybrid_splits_five_sensors_and_is_reproducible() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "ws,marl", "--scenarios", "2", "--steps", "30"];
    let run = |out: &str, extra: &[&str]| eval("hybrid", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("two"), &["--threads", "2"]);
    run(&d("s1"), &["--shard", "1/2"]);
    run(&d("s2"), &["--shard", "2/2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    for (k, part) in ["f5m0", "f4m1", "f3m2", "f2m3", "f1m4", "f0m5"]
        .iter()
        .enumerate()
    {
        let cfg = manifest_config(&tmp.path().join("one").join(part));
        assert_eq!(cfg["suite"], "hybrid");
        let want = if k == 0 {
            serde_json::json!(["fc"])
        } else {
            serde_json::json!(["ws", "marl"])
        };
        assert_eq!(cfg["methods"], want, "{part}");
        assert_eq!(
            cfg["robots"],
            serde_json::json!([if k == 0 { 5 } else { k }]),
            "{part}"
        );
        let f = format!("{part}/episodes.csv");
        let ep = String::from_utf8(read(&tmp.path().join("one").join(&f))).unwrap();
        // fixed_cameras column: F5+M0 is FC's five; F{k}+M{5−k} has 5 − index cameras.
        let cams = 5 - k;
        let want_cams = if k == 0 { 5 } else { cams };
        assert!(
            ep.lines()
                .skip(1)
                .all(|l| l.split(',').nth(4) == Some(&want_cams.to_string()[..])),
            "{f}: {ep}"
        );
        assert_eq!(
            ep.as_bytes(),
            read(&tmp.path().join("two").join(&f)),
            "{f}: threads"
        );
        assert_eq!(
            ep.as_bytes(),
            read(&tmp.path().join("merged").join(&f)),
            "{f}: merge"
        );
    }
    for f in ["hybrid.csv", "hybrid.md", "visibility.csv"] {
        let a = read(&tmp.path().join("one").join(f));
        assert_eq!(a, read(&tmp.path().join("two").join(f)), "{f}: threads");
        assert_eq!(a, read(&tmp.path().join("merged").join(f)), "{f}: merge");
    }
    assert!(tmp.path().join("one/visibility.png").exists());
    let vis = String::from_utf8(read(&tmp.path().join("one/visibility.csv"))).unwrap();
    assert!(
        vis.lines()
            .any(|l| l.starts_with("F1+M4,marl,") && l.ends_with(",1")),
        "F1+M4 has a camera"
    );
    assert!(
        !vis.lines()
            .any(|l| l.starts_with("F0+M5,") && l.ends_with(",1")),
        "F0+M5 has none"
    );
}

#[test]
fn placement_runs_seven_candidates_and_a_search() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "ws", "--scenarios", "2", "--steps", "20"];
    let run = |out: &str, extra: &[&str]| eval("placement", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("two"), &["--threads", "2"]);
    run(&d("s1"), &["--shard", "1/2"]);
    run(&d("s2"), &["--shard", "2/2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    for f in [
        "placement.csv",
        "placement.md",
        "search.csv",
        "best1/episodes.csv",
    ] {
        let a = read(&tmp.path().join("one").join(f));
        assert_eq!(a, read(&tmp.path().join("two").join(f)), "{f}: threads");
    }
    let parts = ["none", "c1", "c2", "c3", "c4", "c5", "c6", "c7"];
    for part in parts {
        let f = format!("{part}/episodes.csv");
        let a = read(&tmp.path().join("one").join(&f));
        assert_eq!(a, read(&tmp.path().join("merged").join(&f)), "{f}: merge");
        let cfg = manifest_config(&tmp.path().join("one").join(part));
        assert_eq!(cfg["robots"], serde_json::json!([4]), "{part}");
    }
    // The search runs only unsharded; the merged table says so.
    let md = String::from_utf8(read(&tmp.path().join("merged/placement.md"))).unwrap();
    assert!(md.contains("Search: not run"), "{md}");
    let md = String::from_utf8(read(&tmp.path().join("one/placement.md"))).unwrap();
    assert!(md.contains("| S1 |") || md.contains(" S1 |"), "{md}");
    let search = String::from_utf8(read(&tmp.path().join("one/search.csv"))).unwrap();
    assert!(search.lines().count() > 10, "{search}");
    assert!(tmp.path().join("one/candidates.png").exists());
}

#[test]
fn reproduce_quick_checks_every_claim_on_fresh_data() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    ok(&["reproduce", "--quick", "--out", &out.display().to_string()]);
    let report = String::from_utf8(read(&out.join("REPORT.md"))).unwrap();
    let rows: Vec<&str> = report
        .lines()
        .filter(|l| l.starts_with("| ") && l.contains("** |"))
        .collect();
    assert!(rows.len() >= 20, "{report}");
    assert!(!report.contains("not run ("), "every suite ran: {report}");
    for f in [
        "main/main_results.png",
        "hybrid/visibility.png",
        "placement/candidates.png",
        "reward/reward.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
        assert!(report.contains(f), "{f} in the report");
    }
    // Rerunning one suite rewrites the report from every folder: the same bytes.
    ok(&[
        "reproduce",
        "--quick",
        "--suites",
        "reward",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(report.as_bytes(), read(&out.join("REPORT.md")));
}

#[test]
fn dwell_scales_only_the_dwell_and_merges_per_part() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |s: &str| tmp.path().join(s).display().to_string();
    let small = ["--methods", "pm,ws", "--scenarios", "2", "--steps", "30"];
    let run = |out: &str, extra: &[&str]| eval("dwell", out, &small, extra);
    run(&d("one"), &["--threads", "1"]);
    run(&d("s1"), &["--shard", "1/2"]);
    run(&d("s2"), &["--shard", "2/2"]);
    ok(&["merge", &d("s1"), &d("s2"), "--out", &d("merged")]);
    let mut digests = Vec::new();
    for f in ["0.25", "0.5", "1", "2", "4"] {
        let part = format!("dwell-{f}");
        let cfg = manifest_config(&tmp.path().join("one").join(&part));
        assert_eq!(cfg["robots"], serde_json::json!([3]), "{part}");
        digests.push(cfg["scenario_digest"].as_str().unwrap().to_string());
        let e = format!("{part}/episodes.csv");
        assert_eq!(
            read(&tmp.path().join("one").join(&e)),
            read(&tmp.path().join("merged").join(&e)),
            "{e}"
        );
    }
    digests.dedup();
    assert_eq!(digests.len(), 5, "each factor is its own scenario");
    for f in ["dwell.csv", "dwell.md"] {
        assert_eq!(
            read(&tmp.path().join("one").join(f)),
            read(&tmp.path().join("merged").join(f)),
            "{f}"
        );
    }
}

#[test]
fn run_draws_a_marl_episode_as_an_animation() {
    let tmp = tempfile::tempdir().unwrap();
    let gif = tmp.path().join("episode.gif");
    let g = gif.display().to_string();
    ok(&[
        "run",
        "--planner",
        "marl",
        "--robots",
        "3",
        "--seed",
        "1000000001",
        "--steps",
        "20",
        "--frame-every",
        "5",
        "--out",
        &g,
    ]);
    let mut d = gif::DecodeOptions::new();
    d.set_color_output(gif::ColorOutput::RGBA);
    let mut r = d.read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    assert_eq!((r.width(), r.height()), (640, 450));
    let mut frames = 0;
    while let Some(f) = r.read_next_frame().unwrap() {
        assert_eq!(f.delay, 8);
        frames += 1;
    }
    assert_eq!(frames, 5, "steps 0, 5, 10, 15, 20");
    let e = String::from_utf8_lossy(
        &cisense(&["run", "--planner", "ws", "--frame-every", "0", "--out", &g]).stderr,
    )
    .to_string();
    assert!(e.contains("--frame-every"), "{e}");
}

/// The committed reproduction (`docs/reproduce/`): its REPORT.md is what the claims code
/// computes from its CSVs (checked against their manifests) — no verdict written by hand.
#[test]
fn the_committed_report_is_computed_from_the_committed_csvs() {
    let tmp = tempfile::tempdir().unwrap();
    let src = repo().join("docs/reproduce");
    let dst = tmp.path().join("r");
    copy_dir(&src, &dst);
    ok(&[
        "reproduce",
        "--report-only",
        "--out",
        &dst.display().to_string(),
    ]);
    assert_eq!(
        read(&src.join("REPORT.md")),
        read(&dst.join("REPORT.md")),
        "docs/reproduce/REPORT.md differs from the report of its own CSVs"
    );
}

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), to).unwrap();
        }
    }
}

#[test]
fn bad_suite_arguments_are_refused_before_any_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x").display().to_string();
    let err = |args: &[&str]| {
        let o = cisense(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let e = err(&["eval", "--suite", "hybrid-x", "--out", &out]);
    assert!(
        e.contains("unknown suite") && e.contains("scale") && e.contains("ood"),
        "{e}"
    );
    let e = err(&[
        "eval", "--suite", "scale", "--robots", "0,11", "--out", &out,
    ]);
    assert!(e.contains("--robots"), "{e}");
    let e = err(&[
        "eval",
        "--suite",
        "ood",
        "--scenario",
        "scenarios/default.toml",
        "--out",
        &out,
    ]);
    assert!(e.contains("--scenario") && e.contains("ood"), "{e}");
    let e = err(&["eval", "--suite", "hybrid", "--robots", "3", "--out", &out]);
    assert!(e.contains("--robots") && e.contains("budget"), "{e}");
    let e = err(&[
        "eval",
        "--suite",
        "hybrid",
        "--methods",
        "ws,marl",
        "--policy",
        "no/such.cisw",
        "--out",
        &out,
    ]);
    assert!(e.contains("no/such.cisw"), "{e}");
    let e = err(&[
        "eval",
        "--suite",
        "placement",
        "--methods",
        "fc",
        "--out",
        &out,
    ]);
    assert!(e.contains("FC"), "{e}");
    assert!(!tmp.path().join("x").join("manifest.json").exists());
    assert!(!tmp.path().join("x").join("plan.json").exists());
}

//! Replays `fuzz/regressions/`: every input that ever made the host panic, hang, abort on
//! memory or succeed wrongly (issue 18, and whatever the fuzz targets find later). Run by the
//! normal `cargo test`; see `fuzz/regressions/README.md` for the layout.
//!
//! * `scenario/*.toml` — a scenario file; its first line `# expect: KEY` names the key the
//!   refusal must name (`# expect: ok` for one that must build and run a few steps).
//! * `merge/*.bin` — the `merge_manifest` fuzz target's input (`manifest.json` 0xFF
//!   `episodes.csv` 0xFF `timings.csv`); `merge/NAME.expect` holds a substring of the error.
//! * `cli/*.args` — one `cisense` argument per line after `# expect: TEXT`; the program must
//!   exit with status 1 (a refusal, not a panic's 101) and print TEXT on stderr.
use cisense_sim_host::eval::output::merge;
use cisense_sim_host::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn dir(kind: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/regressions")
        .join(kind)
}

fn files(kind: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir(kind))
        .unwrap_or_else(|e| panic!("fuzz/regressions/{kind}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no fuzz/regressions/{kind}/*.{ext}");
    v
}

fn expect_line(text: &str, what: &Path) -> String {
    text.lines()
        .next()
        .and_then(|l| l.strip_prefix("# expect: "))
        .unwrap_or_else(|| panic!("{}: first line must be `# expect: …`", what.display()))
        .trim()
        .to_string()
}

#[test]
fn scenario_regressions_are_refused_naming_the_key() {
    for p in files("scenario", "toml") {
        let bytes = std::fs::read(&p).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let key = expect_line(&text, &p);
        let t = Instant::now();
        let r = Scenario::from_toml(&text, &p.display().to_string());
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{}: slow",
            p.display()
        );
        match (key.as_str(), r) {
            ("ok", Ok(s)) => {
                let site = cisense_sim_host::world::Site::generate(&s)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                let mut w = cisense_sim_host::episode::Env::new(
                    &s,
                    site,
                    1,
                    vec![],
                    cisense_sim_host::episode::Sensing::Team,
                )
                .unwrap();
                let mut planner = cisense_sim_host::planners::RandomPlanner::default();
                let opts = cisense_sim_host::episode::EpisodeOptions {
                    steps: Some(5),
                    skip_validation: false,
                    planner_seed: None,
                };
                cisense_sim_host::episode::run_episode(&mut w, &mut planner, &opts)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
            ("ok", Err(e)) => panic!("{}: refused: {e}", p.display()),
            (_, Ok(_)) => panic!("{}: accepted, expected a refusal naming {key}", p.display()),
            (_, Err(e)) => assert!(
                e.to_string().contains(&key),
                "{}: expected `{key}` in: {e}",
                p.display()
            ),
        }
    }
}

#[test]
fn merge_regressions_are_typed_errors_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    for p in files("merge", "bin") {
        let data = std::fs::read(&p).unwrap();
        let expect = std::fs::read_to_string(p.with_extension("expect")).unwrap_or_default();
        let shard = tmp.path().join("shard");
        std::fs::create_dir_all(&shard).unwrap();
        let mut parts = data.splitn(3, |&b| b == 0xFF);
        for name in ["manifest.json", "episodes.csv", "timings.csv"] {
            std::fs::write(shard.join(name), parts.next().unwrap_or_default()).unwrap();
        }
        let out = tmp.path().join("out");
        let e = match merge(&[shard], &out) {
            Ok(_) => panic!("{}: merged a forged shard", p.display()),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(expect.trim()),
            "{}: expected `{}` in: {e}",
            p.display(),
            expect.trim()
        );
        assert!(!out.join("manifest.json").exists() && !out.join("episodes.csv").exists());
    }
}

#[test]
fn cli_regressions_are_refusals() {
    for p in files("cli", "args") {
        let text = std::fs::read_to_string(&p).unwrap();
        let expect = expect_line(&text, &p);
        let args: Vec<&str> = text.lines().skip(1).filter(|l| !l.is_empty()).collect();
        let t = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_cisense"))
            .args(&args)
            .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(1),
            "{}: {args:?}: {err}",
            p.display()
        );
        assert!(
            err.contains(&expect),
            "{}: expected `{expect}` in: {err}",
            p.display()
        );
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "{}: slow",
            p.display()
        );
    }
}

/// Writes the forged-shard regressions (`cargo test --release -p cisense-sim-host --test
/// regressions -- --ignored`): an honest 2-shard suite's shard 1, forged as the issue found.
#[test]
#[ignore]
fn write_merge_regressions() {
    use cisense_sim_host::eval::output::{episodes_csv, parse_episodes, write_outputs, Manifest};
    use cisense_sim_host::eval::{Row, Shard, SuiteConfig, Timing, EVAL_SEED_MIN};
    let c = SuiteConfig {
        policy: None,
        suite: "main".into(),
        methods: vec!["ws".into(), "mcpp".into()],
        robots: vec![3],
        scenarios: 2,
        seed_base: EVAL_SEED_MIN,
        horizon: 20,
        scenario_digest: Scenario::default().digest(),
        version: "test".into(),
        paper_policy: None,
    };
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
                tracking_error: 1.0,
                occupancy_error: 2.0,
                flow_error: 0.5,
                reward_tracking: 1.0,
                reward_occupancy: 2.0,
                reward_flow: 3.0,
                digest: format!("{i:064x}"),
            }
        })
        .collect();
    let times: Vec<Timing> = rows
        .iter()
        .map(|r| Timing {
            index: r.index,
            method: r.method.clone(),
            robots: r.robots,
            seed: r.seed,
            wall_ms: 1.0,
        })
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s1");
    std::fs::create_dir_all(&d).unwrap();
    write_outputs(&d, &c, Shard::ALL, &rows, &times, vec![]).unwrap();
    let base: Manifest =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    let ep = std::fs::read_to_string(d.join("episodes.csv")).unwrap();
    let tm = std::fs::read_to_string(d.join("timings.csv")).unwrap();
    let hash = |s: &str| blake3::hash(s.as_bytes()).to_hex().to_string();
    type Forge = Box<dyn Fn(&mut Manifest, &mut Vec<Row>)>;
    let cases: Vec<(&str, Forge, &str)> = vec![
        (
            "shard-count-zero",
            Box::new(|m, _| m.shard.count = 0),
            "is not k/N",
        ),
        (
            "shard-index-beyond",
            Box::new(|m, _| m.shard.index = 4),
            "is not k/N",
        ),
        (
            "huge-config",
            Box::new(|m, _| m.config.scenarios = 1_000_000_000_000_000_000),
            "episodes one suite may hold",
        ),
        (
            "seed-wrap",
            Box::new(|m, _| m.config.seed_base = u64::MAX - 1),
            "wrap",
        ),
        (
            "row-method",
            Box::new(|_, r| r[1].method = "fc".into()),
            "method `fc`",
        ),
        (
            "row-team-size",
            Box::new(|_, r| r[0].robots = 9),
            "team size 9",
        ),
        ("row-seed", Box::new(|_, r| r[2].seed = 7), "seed 7"),
    ];
    let out = dir("merge");
    std::fs::create_dir_all(&out).unwrap();
    for (name, forge, expect) in cases {
        let mut m = base.clone();
        let mut r = parse_episodes(&ep, "x").unwrap();
        forge(&mut m, &mut r);
        let e = episodes_csv(&r);
        m.episodes_blake3 = hash(&e);
        m.config_digest = m.config.digest();
        let mut bytes = serde_json::to_string_pretty(&m).unwrap().into_bytes();
        bytes.push(0xFF);
        bytes.extend_from_slice(e.as_bytes());
        bytes.push(0xFF);
        bytes.extend_from_slice(tm.as_bytes());
        std::fs::write(out.join(format!("{name}.bin")), bytes).unwrap();
        std::fs::write(out.join(format!("{name}.expect")), expect).unwrap();
    }
    let _ = hash(&tm);
}

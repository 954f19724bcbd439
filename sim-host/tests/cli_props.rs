//! Property test of the `cisense` command line's bounds (issue 18): for arbitrary numbers in
//! `eval`'s `--seed-base`, `--scenarios`, `--steps`, `--shard` and `--robots`, the program either
//! refuses naming the argument, or accepts them all and only then fails on the output directory
//! (`/proc/…`, which cannot be created, so no case runs a suite). Never a panic (status 101), a
//! signal, a success or a wait. `run --steps` / `hil --robots` beyond their bounds likewise.
use proptest::prelude::*;
use std::process::Command;
use std::time::{Duration, Instant};

const EVAL_SEED_MIN: u64 = 1_000_000_000;
const MAX_EPISODES: u128 = 10_000_000;
const MAX_HORIZON: u32 = 1_000_000;

fn cisense(args: &[String]) -> (Option<i32>, String) {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_cisense"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("run cisense");
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "{args:?} took {:?}",
        t.elapsed()
    );
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn big_or_small_u64() -> impl Strategy<Value = u64> {
    prop_oneof![
        1 => 0u64..4,
        3 => EVAL_SEED_MIN - 2..EVAL_SEED_MIN + 1000,
        2 => u64::MAX - 1000..=u64::MAX,
        1 => any::<u64>(),
    ]
}

fn count() -> impl Strategy<Value = u64> {
    prop_oneof![4 => 0u64..5, 1 => 1_000_000u64..20_000_000, 1 => any::<u64>()]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn eval_bounds(
        seed_base in big_or_small_u64(),
        scenarios in count(),
        steps in prop_oneof![
            4 => 1u32..1000,
            1 => 0u32..3,
            1 => MAX_HORIZON - 1..MAX_HORIZON + 2,
            1 => any::<u32>(),
        ],
        k in prop_oneof![4 => 1u64..3, 1 => 0u64..6],
        n in prop_oneof![4 => 0u64..6, 1 => Just(u64::MAX)],
        sizes in prop_oneof![
            3 => prop::collection::vec(1usize..=10, 1..4),
            1 => prop::collection::vec(0usize..14, 0..4),
        ],
    ) {
        let robots: Vec<String> = sizes.iter().map(|s| s.to_string()).collect();
        let robots = robots.join(",");
        let args: Vec<String> = [
            "eval", "--methods", "ws,fc", "--seed-base", &seed_base.to_string(),
            "--scenarios", &scenarios.to_string(), "--steps", &steps.to_string(),
            "--shard", &format!("{k}/{n}"), "--robots", &robots, "--out", "/proc/cisense-never",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let (code, err) = cisense(&args);
        prop_assert!(code == Some(1) || code == Some(2), "{args:?}: status {code:?}: {err}");
        let sizes_ok = !sizes.is_empty() && sizes.iter().all(|&s| (1..=10).contains(&s));
        let distinct = {
            let mut v: Vec<usize> = Vec::new();
            for &s in &sizes { if !v.contains(&s) { v.push(s); } }
            v.len() as u128
        };
        let episodes = 2 * distinct * u128::from(scenarios);
        let fits_usize = scenarios <= usize::MAX as u64;
        let accepted = sizes_ok
            && fits_usize
            && scenarios >= 1
            && seed_base >= EVAL_SEED_MIN
            && seed_base.checked_add(scenarios).is_some()
            && episodes <= MAX_EPISODES
            && (1..=MAX_HORIZON).contains(&steps)
            && k >= 1 && n >= 1 && k <= n && u128::from(n) <= MAX_EPISODES
            && u128::from(k) <= episodes;
        eprintln!("case accepted={accepted}");
        if accepted {
            prop_assert!(err.contains("cannot create output directory"), "{args:?}: {err}");
        } else {
            prop_assert!(
                ["--seed-base", "--scenarios", "--steps", "--shard", "--robots", "shard "]
                    .iter()
                    .any(|a| err.contains(a)),
                "{args:?}: refusal names no argument: {err}"
            );
        }
    }

    #[test]
    fn run_and_hil_bounds(steps in MAX_HORIZON + 1..=u32::MAX, robots in prop_oneof![Just(0usize), 11usize..300]) {
        let (code, err) = cisense(&["run".into(), "--planner".into(), "ws".into(), "--steps".into(), steps.to_string()]);
        prop_assert!(code == Some(1) && err.contains("--steps"), "{code:?} {err}");
        let (code, err) = cisense(&["hil".into(), "--robots".into(), robots.to_string(), "--steps".into(), "3".into()]);
        prop_assert!(code == Some(1) && err.contains("--robots"), "{code:?} {err}");
    }
}

//! The checks of a suite configuration, a shard manifest and a shard's rows, shared by
//! `cisense eval` (before anything runs) and `cisense merge` (before anything is written).
//!
//! A manifest is input like any other: `merge` relies on its `config` (methods, team sizes,
//! scenarios, seeds, horizon), its `shard`, its row counts and its `seeds`, so every one of
//! them is checked here, and every row is checked against the configuration (method, team
//! size, scenario and seed of its index), not only against the CSV's digest, which a forger
//! recomputes.
use super::methods::Method;
use super::output::Manifest;
use super::{EvalError, Row, Shard, SuiteConfig, Timing, EVAL_SEED_MIN};

/// Most episodes one suite may hold (the main suite has 6 × 3 × 250 = 4 500); a row is ≈ 200
/// bytes of CSV, so this bounds a merge's memory to ≈ 2 GiB.
pub const MAX_EPISODES: usize = 10_000_000;
/// Most steps per episode (the scenario's `episode.horizon` bound).
pub const MAX_HORIZON: u32 = 1_000_000;
/// Most shards a suite may be cut into.
pub const MAX_SHARDS: usize = MAX_EPISODES;

/// Checks a shard against its suite: `1 ≤ index ≤ count ≤ MAX_SHARDS`.
pub fn check_shard(s: Shard, what: &str) -> Result<(), EvalError> {
    if s.count == 0 || s.count > MAX_SHARDS || s.index == 0 || s.index > s.count {
        return Err(EvalError::Shard(format!(
            "{what}: shard {}/{} is not k/N with 1 ≤ k ≤ N ≤ {MAX_SHARDS}",
            s.index, s.count
        )));
    }
    Ok(())
}

/// Episodes of a configuration, with checked arithmetic and the [`MAX_EPISODES`] bound.
pub fn episodes(methods: usize, robots: usize, scenarios: usize) -> Result<usize, String> {
    let n = methods
        .checked_mul(robots)
        .and_then(|x| x.checked_mul(scenarios))
        .filter(|&n| n <= MAX_EPISODES);
    n.ok_or_else(|| {
        format!(
            "{methods} methods × {robots} team sizes × {scenarios} scenarios is above the \
             {MAX_EPISODES} episodes one suite may hold (estimated {:.3e} episodes, ≈ {:.3e} \
             bytes of rows); split it into several suites",
            methods as f64 * robots as f64 * scenarios as f64,
            methods as f64 * robots as f64 * scenarios as f64 * 200.0
        )
    })
}

/// Checks a suite configuration: known methods, team sizes in 1..=`MAX_ROBOTS`, no
/// duplicates, at least one scenario, bounded episodes, evaluation seeds that do not wrap
/// around into the training range, a bounded horizon.
pub fn check_config(cfg: &SuiteConfig) -> Result<(), String> {
    let bad = |m: String| m;
    if !super::SUITES.contains(&cfg.suite.as_str()) {
        return Err(bad(format!(
            "unknown suite `{}` (known: {})",
            cfg.suite,
            super::SUITES.join(", ")
        )));
    }
    if cfg.methods.is_empty() {
        return Err(bad("no methods".into()));
    }
    for (i, m) in cfg.methods.iter().enumerate() {
        let parsed = Method::parse(m).map_err(|e| bad(e.to_string()))?;
        if parsed.name() != m {
            return Err(bad(format!("method `{m}` is not a canonical name")));
        }
        if cfg.methods[..i].contains(m) {
            return Err(bad(format!("method `{m}` listed twice")));
        }
    }
    if cfg.robots.is_empty() {
        return Err(bad("no team sizes".into()));
    }
    let most = cisense_runtime::config::MAX_ROBOTS;
    for (i, &n) in cfg.robots.iter().enumerate() {
        if n == 0 || n > most {
            return Err(bad(format!("team size {n} is outside 1..={most}")));
        }
        if cfg.robots[..i].contains(&n) {
            return Err(bad(format!("team size {n} listed twice")));
        }
    }
    if cfg.scenarios == 0 {
        return Err(bad("no scenarios".into()));
    }
    episodes(cfg.methods.len(), cfg.robots.len(), cfg.scenarios).map_err(bad)?;
    check_seeds(cfg.seed_base, cfg.scenarios).map_err(bad)?;
    if cfg.horizon == 0 || cfg.horizon > MAX_HORIZON {
        return Err(bad(format!(
            "horizon {} is outside 1..={MAX_HORIZON}",
            cfg.horizon
        )));
    }
    if cfg
        .methods
        .iter()
        .any(|m| Method::parse(m).is_ok_and(|m| m.needs_policy()))
        && cfg.policy.is_none()
    {
        return Err(bad("method marl without a policy".into()));
    }
    if cfg
        .methods
        .iter()
        .any(|m| Method::parse(m).is_ok_and(|m| m.needs_paper_policy()))
        && cfg.paper_policy.is_none()
    {
        return Err(bad("method marl-paper without a paper-mode policy".into()));
    }
    Ok(())
}

/// Evaluation seeds `[seed_base, seed_base + scenarios)` must lie at or above
/// [`EVAL_SEED_MIN`] and must not wrap around `u64` (into the training seeds).
pub fn check_seeds(seed_base: u64, scenarios: usize) -> Result<u64, String> {
    if seed_base < EVAL_SEED_MIN {
        return Err(format!(
            "seed base {seed_base} lies in the training range; evaluation seeds start at {EVAL_SEED_MIN}"
        ));
    }
    u64::try_from(scenarios)
        .ok()
        .and_then(|s| seed_base.checked_add(s))
        .ok_or_else(|| {
            format!(
                "seed base {seed_base} + {scenarios} scenarios passes u64::MAX and would wrap \
                 around into the training seeds; the largest seed base for {scenarios} \
                 scenarios is {}",
                u64::MAX - scenarios as u64
            )
        })
}

/// Checks what a manifest says about itself, before any of its rows are read.
pub fn check_manifest(m: &Manifest, what: &str) -> Result<(), EvalError> {
    check_config(&m.config)
        .map_err(|e| EvalError::Shard(format!("{what}: manifest configuration: {e}")))?;
    check_shard(m.shard, what)?;
    let cfg = &m.config;
    let end = check_seeds(cfg.seed_base, cfg.scenarios)
        .map_err(|e| EvalError::Shard(format!("{what}: {e}")))?;
    if m.seeds != [cfg.seed_base, end] {
        return Err(EvalError::Shard(format!(
            "{what}: manifest seeds {:?} differ from the configuration's [{}, {end}]",
            m.seeds, cfg.seed_base
        )));
    }
    let total = cfg.episodes();
    let mine = shard_len(total, m.shard);
    if m.rows != mine || m.timing_rows != mine {
        return Err(EvalError::Shard(format!(
            "{what}: manifest claims {} rows and {} timings, shard {}/{} of {total} episodes holds {mine}",
            m.rows, m.timing_rows, m.shard.index, m.shard.count
        )));
    }
    Ok(())
}

/// Episodes of shard `s` among `total`.
pub fn shard_len(total: usize, s: Shard) -> usize {
    let k = s.index - 1;
    if k >= total {
        0
    } else {
        (total - 1 - k) / s.count + 1
    }
}

/// Checks one row against the configuration: its index's method, team size, scenario and
/// seed; mobile robots and fixed cameras plausible for the method.
pub fn check_row(cfg: &SuiteConfig, r: &Row, what: &str) -> Result<(), EvalError> {
    let bad = |m: String| {
        EvalError::Shard(format!(
            "{what}: row of episode {}: {m} (not a row this configuration produces)",
            r.index
        ))
    };
    if r.index >= cfg.episodes() {
        return Err(bad(format!("index beyond the {} episodes", cfg.episodes())));
    }
    let (mi, ri, si) = cfg.episode(r.index);
    let method = &cfg.methods[mi];
    let n = cfg.robots[ri];
    let (seed, _) = cfg.seeds_of(si);
    if &r.method != method {
        return Err(bad(format!("method `{}`, expected `{method}`", r.method)));
    }
    if r.robots != n {
        return Err(bad(format!("team size {}, expected {n}", r.robots)));
    }
    if r.scenario != si || r.seed != seed {
        return Err(bad(format!(
            "scenario {} seed {}, expected scenario {si} seed {seed}",
            r.scenario, r.seed
        )));
    }
    let most = crate::scenario::validate::MAX_FIXED_CAMERAS + cisense_runtime::config::MAX_ROBOTS;
    if r.mobile > n || r.fixed_cameras > most {
        return Err(bad(format!(
            "{} mobile robots and {} fixed cameras for a team of {n}",
            r.mobile, r.fixed_cameras
        )));
    }
    if r.digest.is_empty() {
        return Err(bad("no episode digest".into()));
    }
    Ok(())
}

/// Checks one timing against its row.
pub fn check_timing(r: &Row, t: &Timing, what: &str) -> Result<(), EvalError> {
    if t.index != r.index || t.method != r.method || t.robots != r.robots || t.seed != r.seed {
        return Err(EvalError::Shard(format!(
            "{what}: timing of episode {} does not match its row",
            t.index
        )));
    }
    if !(t.wall_ms.is_finite() && t.wall_ms >= 0.0) {
        return Err(EvalError::Shard(format!(
            "{what}: timing of episode {}: wall_ms {} is not a duration",
            t.index, t.wall_ms
        )));
    }
    Ok(())
}

/// Refuses a shard CSV larger than its manifest's rows can need (1 KiB a row), before reading.
pub fn check_file_size(path: &std::path::Path, rows: usize, what: &str) -> Result<(), EvalError> {
    let most = (rows as u64 + 1).saturating_mul(1024);
    match std::fs::metadata(path) {
        Ok(m) if m.len() > most => Err(EvalError::Shard(format!(
            "{what}: {} is {} bytes, more than its manifest's {rows} rows can need ({most}); refused before reading",
            path.display(),
            m.len()
        ))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::super::output::{merge, prepare_dir, write_outputs, Manifest};
    use super::super::round6;
    use super::*;
    use std::path::{Path, PathBuf};

    fn cfg(methods: &[&str], robots: &[usize], scenarios: usize) -> SuiteConfig {
        SuiteConfig {
            policy: None,
            suite: "main".into(),
            methods: methods.iter().map(|s| s.to_string()).collect(),
            robots: robots.to_vec(),
            scenarios,
            seed_base: EVAL_SEED_MIN,
            horizon: 20,
            scenario_digest: crate::scenario::Scenario::default().digest(),
            version: "test".into(),
            paper_policy: None,
        }
    }

    fn rows(c: &SuiteConfig) -> (Vec<Row>, Vec<Timing>) {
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
                    occupancy_error: 2.0,
                    flow_error: 0.5,
                    reward_tracking: 1.0,
                    reward_occupancy: 2.0,
                    reward_flow: 3.0,
                    digest: format!("{i:064x}"),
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
                wall_ms: 1.0,
            })
            .collect();
        (rows, t)
    }

    /// Three honest shards of a 2 × 1 × 3 suite.
    fn shards(root: &Path) -> (SuiteConfig, Vec<PathBuf>) {
        let c = cfg(&["ws", "mcpp"], &[3], 3);
        let (r, t) = rows(&c);
        let mut dirs = Vec::new();
        for k in 1..=3 {
            let sh = Shard { index: k, count: 3 };
            let d = root.join(format!("s{k}"));
            prepare_dir(&d).unwrap();
            let rr: Vec<Row> = r.iter().filter(|x| sh.has(x.index)).cloned().collect();
            let tt: Vec<Timing> = t.iter().filter(|x| sh.has(x.index)).cloned().collect();
            write_outputs(&d, &c, sh, &rr, &tt, vec![]).unwrap();
            dirs.push(d);
        }
        (c, dirs)
    }

    fn edit_manifest(d: &Path, f: impl FnOnce(&mut Manifest)) {
        let p = d.join("manifest.json");
        let mut m: Manifest = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        f(&mut m);
        m.config_digest = m.config.digest();
        std::fs::write(&p, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    }

    /// Rewrites a shard's episodes.csv with `f` applied to its rows, and its manifest's digest
    /// to match (what a forger does).
    fn forge_rows(d: &Path, f: impl Fn(&mut Row)) {
        let p = d.join("episodes.csv");
        let mut r =
            super::super::output::parse_episodes(&std::fs::read_to_string(&p).unwrap(), "x")
                .unwrap();
        r.iter_mut().for_each(f);
        let text = super::super::output::episodes_csv(&r);
        std::fs::write(&p, &text).unwrap();
        edit_manifest(d, |m| {
            m.episodes_blake3 = blake3::hash(text.as_bytes()).to_hex().to_string()
        });
    }

    fn refused(dirs: &[PathBuf], out: &Path, needle: &str) {
        let e = merge(dirs, out).unwrap_err().to_string();
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
        assert!(!out.join("manifest.json").exists() && !out.join("episodes.csv").exists());
    }

    #[test]
    fn forged_shards_are_typed_errors_and_nothing_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("merged");
        type Forge = Box<dyn Fn(&Path)>;
        let cases: Vec<(&str, Forge, &str)> = vec![
            (
                "count 0",
                Box::new(|d| edit_manifest(d, |m| m.shard.count = 0)),
                "is not k/N",
            ),
            (
                "index 0",
                Box::new(|d| edit_manifest(d, |m| m.shard.index = 0)),
                "is not k/N",
            ),
            (
                "index > count",
                Box::new(|d| edit_manifest(d, |m| m.shard.index = 9)),
                "is not k/N",
            ),
            (
                "huge count",
                Box::new(|d| edit_manifest(d, |m| m.shard.count = usize::MAX)),
                "is not k/N",
            ),
            (
                "huge suite",
                Box::new(|d| edit_manifest(d, |m| m.config.scenarios = usize::MAX / 2)),
                "episodes one suite may hold",
            ),
            (
                "seed wrap",
                Box::new(|d| edit_manifest(d, |m| m.config.seed_base = u64::MAX - 1)),
                "wrap",
            ),
            (
                "training seeds",
                Box::new(|d| edit_manifest(d, |m| m.config.seed_base = 5)),
                "training range",
            ),
            (
                "seeds field",
                Box::new(|d| edit_manifest(d, |m| m.seeds = [0, 1])),
                "seeds",
            ),
            (
                "rows field",
                Box::new(|d| edit_manifest(d, |m| m.rows = 1000)),
                "claims",
            ),
            (
                "unknown method in config",
                Box::new(|d| edit_manifest(d, |m| m.config.methods[0] = "nope".into())),
                "unknown method",
            ),
            (
                "team size 0 in config",
                Box::new(|d| edit_manifest(d, |m| m.config.robots = vec![0])),
                "team size 0",
            ),
            (
                "horizon",
                Box::new(|d| edit_manifest(d, |m| m.config.horizon = u32::MAX)),
                "horizon",
            ),
            (
                "row method",
                Box::new(|d| forge_rows(d, |r| r.method = "fc".into())),
                "method `fc`",
            ),
            (
                "row team size",
                Box::new(|d| forge_rows(d, |r| r.robots = 7)),
                "team size 7",
            ),
            (
                "row seed",
                Box::new(|d| forge_rows(d, |r| r.seed += 1000)),
                "seed",
            ),
            (
                "row scenario",
                Box::new(|d| forge_rows(d, |r| r.scenario = 99)),
                "scenario 99",
            ),
        ];
        for (name, forge, needle) in cases {
            let root = tmp.path().join(name.replace(' ', "_"));
            let (_, dirs) = shards(&root);
            forge(&dirs[1]);
            eprintln!("{name}");
            refused(&dirs, &out, needle);
        }
        // The honest shards merge.
        let (_, dirs) = shards(&tmp.path().join("honest"));
        merge(&dirs, &out).unwrap();
    }

    #[test]
    fn seeds_and_sizes_are_checked_arithmetic() {
        assert!(check_seeds(u64::MAX - 10, 11).is_err());
        assert_eq!(check_seeds(u64::MAX - 10, 10), Ok(u64::MAX));
        assert!(episodes(6, 3, usize::MAX).is_err());
        assert!(episodes(6, 3, 1_000_000_000_000_000_000).is_err());
        assert_eq!(episodes(6, 3, 250), Ok(4500));
        assert_eq!(shard_len(10, Shard { index: 3, count: 4 }), 2);
        assert_eq!(shard_len(2, Shard { index: 3, count: 4 }), 0);
        let s = Shard { index: 0, count: 0 };
        assert!(!s.has(3));
    }
}

//! The evaluation's files: CSVs, summary table, manifest; atomic writes; reading shards back
//! and merging them.
use super::summary::{summarise, summary_csv, summary_md};
use super::{EvalError, Row, Shard, SuiteConfig, Timing};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Header of `episodes.csv`.
pub const EPISODES_HEADER: &str = "index,method,robots,mobile_robots,fixed_cameras,scenario,seed,\
tracking_error,occupancy_error,flow_error,reward_tracking,reward_occupancy,reward_flow,digest";
/// Header of `timings.csv`.
pub const TIMINGS_HEADER: &str = "index,method,robots,seed,wall_ms";
/// The manifest's schema tag.
pub const MANIFEST_SCHEMA: &str = "cisense.eval.manifest.v1";

/// `episodes.csv` text.
pub fn episodes_csv(rows: &[Row]) -> String {
    let mut s = String::with_capacity(64 + rows.len() * 160);
    s.push_str(EPISODES_HEADER);
    s.push('\n');
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
            r.index,
            r.method,
            r.robots,
            r.mobile,
            r.fixed_cameras,
            r.scenario,
            r.seed,
            r.tracking_error,
            r.occupancy_error,
            r.flow_error,
            r.reward_tracking,
            r.reward_occupancy,
            r.reward_flow,
            r.digest
        );
    }
    s
}

/// `timings.csv` text.
pub fn timings_csv(t: &[Timing]) -> String {
    let mut s = String::from(TIMINGS_HEADER);
    s.push('\n');
    for x in t {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.3}",
            x.index, x.method, x.robots, x.seed, x.wall_ms
        );
    }
    s
}

/// Parses `episodes.csv` text (the exact format [`episodes_csv`] writes).
pub fn parse_episodes(text: &str, what: &str) -> Result<Vec<Row>, EvalError> {
    let mut lines = text.lines();
    if lines.next() != Some(EPISODES_HEADER) {
        return Err(EvalError::Shard(format!(
            "{what}: not an episodes.csv (wrong header)"
        )));
    }
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let bad = |m: &str| EvalError::Shard(format!("{what}: line {}: {m}", n + 2));
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 14 {
            return Err(bad(&format!("{} fields, expected 14", f.len())));
        }
        let u = |i: usize| {
            f[i].parse::<usize>()
                .map_err(|_| bad(&format!("field {} not an integer", i + 1)))
        };
        let x = |i: usize| {
            f[i].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("field {} not a number", i + 1)))
        };
        rows.push(Row {
            index: u(0)?,
            method: f[1].to_string(),
            robots: u(2)?,
            mobile: u(3)?,
            fixed_cameras: u(4)?,
            scenario: u(5)?,
            seed: f[6].parse().map_err(|_| bad("seed not an integer"))?,
            tracking_error: x(7)?,
            occupancy_error: x(8)?,
            flow_error: x(9)?,
            reward_tracking: x(10)?,
            reward_occupancy: x(11)?,
            reward_flow: x(12)?,
            digest: f[13].to_string(),
        });
    }
    Ok(rows)
}

/// Parses `timings.csv` text.
pub fn parse_timings(text: &str, what: &str) -> Result<Vec<Timing>, EvalError> {
    let mut lines = text.lines();
    if lines.next() != Some(TIMINGS_HEADER) {
        return Err(EvalError::Shard(format!("{what}: not a timings.csv")));
    }
    lines
        .enumerate()
        .map(|(n, l)| {
            let f: Vec<&str> = l.split(',').collect();
            let bad = || EvalError::Shard(format!("{what}: line {}: malformed", n + 2));
            if f.len() != 5 {
                return Err(bad());
            }
            Ok(Timing {
                index: f[0].parse().map_err(|_| bad())?,
                method: f[1].to_string(),
                robots: f[2].parse().map_err(|_| bad())?,
                seed: f[3].parse().map_err(|_| bad())?,
                wall_ms: f[4].parse().map_err(|_| bad())?,
            })
        })
        .collect()
}

/// The manifest of a run or shard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_SCHEMA`].
    pub schema: String,
    /// The configuration.
    pub config: SuiteConfig,
    /// Its digest.
    pub config_digest: String,
    /// The shard (1/1 for a complete run or a merge).
    pub shard: Shard,
    /// Rows in `episodes.csv`.
    pub rows: usize,
    /// BLAKE3 of `episodes.csv`.
    pub episodes_blake3: String,
    /// Rows in `timings.csv`.
    pub timing_rows: usize,
    /// BLAKE3 of `timings.csv`.
    pub timings_blake3: String,
    /// BLAKE3 of `summary.csv` (complete runs).
    pub summary_blake3: Option<String>,
    /// The git revision the binary was run from (`git rev-parse HEAD`, or "unknown").
    pub git_revision: String,
    /// Program and dependency versions.
    pub versions: serde_json::Value,
    /// Seeds used: `[seed_base, seed_base + scenarios)`.
    pub seeds: [u64; 2],
    /// Merged from these shards (empty unless merged).
    pub merged_from: Vec<String>,
}

/// Writes `text` to `dir/name` via a temporary file and a rename.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), EvalError> {
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let dst = dir.join(name);
    std::fs::write(&tmp, bytes)
        .map_err(|e| EvalError::Io(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, &dst).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        EvalError::Io(format!("cannot rename to {}: {e}", dst.display()))
    })
}

/// Creates the output directory and checks it is writable; removes a previous manifest (so a
/// run that is interrupted leaves no manifest that would vouch for its files).
pub fn prepare_dir(dir: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        EvalError::Io(format!(
            "cannot create output directory {}: {e}",
            dir.display()
        ))
    })?;
    let probe = dir.join(format!(".write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        EvalError::Io(format!(
            "output directory {} is not writable: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    match std::fs::remove_file(dir.join("manifest.json")) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(EvalError::Io(format!(
            "cannot remove old manifest in {}: {e}",
            dir.display()
        ))),
    }
}

/// The git revision of the working directory, if any.
pub fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn hash(s: &str) -> String {
    blake3::hash(s.as_bytes()).to_hex().to_string()
}

/// Draws `pic` to `dir/NAME.png` and `dir/NAME.svg` (each through a temporary name).
#[cfg(feature = "figures")]
pub(crate) fn save_figure(
    dir: &Path,
    name: &str,
    pic: &impl crate::render::Picture,
) -> Result<(), EvalError> {
    for ext in ["png", "svg"] {
        let file = format!("{name}.{ext}");
        let tmp = dir.join(format!(".{name}.tmp-{}.{ext}", std::process::id()));
        crate::render::save(&tmp, pic)
            .map_err(|e| EvalError::Io(format!("cannot draw {file}: {e}")))?;
        std::fs::rename(&tmp, dir.join(&file))
            .map_err(|e| EvalError::Io(format!("cannot rename to {file}: {e}")))?;
    }
    Ok(())
}

/// Writes every output of a run, shard or merge to `dir` (manifest last).
pub fn write_outputs(
    dir: &Path,
    cfg: &SuiteConfig,
    shard: Shard,
    rows: &[Row],
    timings: &[Timing],
    merged_from: Vec<String>,
) -> Result<Manifest, EvalError> {
    let ep = episodes_csv(rows);
    let tm = timings_csv(timings);
    write_atomic(dir, "episodes.csv", ep.as_bytes())?;
    write_atomic(dir, "timings.csv", tm.as_bytes())?;
    let mut summary_blake3 = None;
    if shard == Shard::ALL {
        let stats = summarise(cfg, rows);
        let sc = summary_csv(&stats);
        let mut md = summary_md(cfg, &stats);
        write_atomic(dir, "summary.csv", sc.as_bytes())?;
        summary_blake3 = Some(hash(&sc));
        #[cfg(feature = "figures")]
        save_figure(
            dir,
            "main_results",
            &super::plot::MainResults {
                config: cfg,
                stats: &stats,
            },
        )?;
        if cfg.suite == "scale" {
            let m = super::scale::marginals(cfg, rows);
            write_atomic(
                dir,
                "marginal.csv",
                super::scale::marginals_csv(&m).as_bytes(),
            )?;
            md.push_str(&super::scale::marginals_md(cfg, &m));
            #[cfg(feature = "figures")]
            save_figure(
                dir,
                "scalability",
                &super::plot::Scalability {
                    config: cfg,
                    marginals: &m,
                },
            )?;
        }
        if cfg.suite == "reward" {
            let pts = super::reward::points(rows);
            let corr = super::reward::correlations(&pts);
            write_atomic(
                dir,
                "reward.csv",
                super::reward::points_csv(&pts).as_bytes(),
            )?;
            md.push_str(&super::reward::correlations_md(cfg, &corr));
            #[cfg(feature = "figures")]
            save_figure(
                dir,
                "reward",
                &super::plot::RewardScatter {
                    config: cfg,
                    points: &pts,
                    correlations: &corr,
                },
            )?;
        }
        write_atomic(dir, "summary.md", md.as_bytes())?;
    }
    let manifest = Manifest {
        schema: MANIFEST_SCHEMA.into(),
        config_digest: cfg.digest(),
        config: cfg.clone(),
        shard,
        rows: rows.len(),
        episodes_blake3: hash(&ep),
        timing_rows: timings.len(),
        timings_blake3: hash(&tm),
        summary_blake3,
        git_revision: git_revision(),
        versions: serde_json::json!({
            "cisense": env!("CARGO_PKG_VERSION"),
            "manifest": MANIFEST_SCHEMA,
        }),
        seeds: [cfg.seed_base, cfg.seed_base + cfg.scenarios as u64],
        merged_from,
    };
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    write_atomic(dir, "manifest.json", text.as_bytes())?;
    Ok(manifest)
}

/// A shard read back and checked.
pub struct ShardData {
    /// Its manifest.
    pub manifest: Manifest,
    /// Its rows.
    pub rows: Vec<Row>,
    /// Its timings.
    pub timings: Vec<Timing>,
}

/// Reads and checks one shard directory.
pub fn read_shard(dir: &Path) -> Result<ShardData, EvalError> {
    let what = dir.display().to_string();
    let read = |name: &str| -> Result<String, EvalError> {
        std::fs::read_to_string(dir.join(name)).map_err(|e| {
            EvalError::Shard(format!(
                "{what}: cannot read {name} ({e}); an incomplete or interrupted run?"
            ))
        })
    };
    let mtext = read("manifest.json")?;
    let manifest: Manifest = serde_json::from_str(&mtext)
        .map_err(|e| EvalError::Shard(format!("{what}/manifest.json is malformed: {e}")))?;
    if manifest.schema != MANIFEST_SCHEMA {
        return Err(EvalError::Shard(format!(
            "{what}: unknown manifest schema `{}`",
            manifest.schema
        )));
    }
    if manifest.config.digest() != manifest.config_digest {
        return Err(EvalError::Shard(format!(
            "{what}: manifest config digest does not match its config"
        )));
    }
    super::check::check_manifest(&manifest, &what)?;
    for name in ["episodes.csv", "timings.csv"] {
        super::check::check_file_size(&dir.join(name), manifest.rows, &what)?;
    }
    let ep = read("episodes.csv")?;
    if hash(&ep) != manifest.episodes_blake3 {
        return Err(EvalError::Shard(format!(
            "{what}/episodes.csv does not match its manifest (altered or half-written)"
        )));
    }
    let tm = read("timings.csv")?;
    if hash(&tm) != manifest.timings_blake3 {
        return Err(EvalError::Shard(format!(
            "{what}/timings.csv does not match its manifest"
        )));
    }
    let rows = parse_episodes(&ep, &format!("{what}/episodes.csv"))?;
    let timings = parse_timings(&tm, &format!("{what}/timings.csv"))?;
    if rows.len() != manifest.rows || timings.len() != manifest.timing_rows {
        return Err(EvalError::Shard(format!(
            "{what}: row count differs from the manifest"
        )));
    }
    let cfg = &manifest.config;
    for (r, t) in rows.iter().zip(&timings) {
        super::check::check_row(cfg, r, &what)?;
        super::check::check_timing(r, t, &what)?;
    }
    let expected: Vec<usize> = (0..cfg.episodes())
        .filter(|&i| manifest.shard.has(i))
        .collect();
    let got: Vec<usize> = rows.iter().map(|r| r.index).collect();
    if got != expected {
        return Err(EvalError::Shard(format!(
            "{what}: holds {} rows, shard {}/{} should hold {} (episode indices differ)",
            got.len(),
            manifest.shard.index,
            manifest.shard.count,
            expected.len()
        )));
    }
    Ok(ShardData {
        manifest,
        rows,
        timings,
    })
}

/// Merges shard directories into `out` (the same outputs as an unsharded run).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Manifest, EvalError> {
    if dirs.is_empty() {
        return Err(EvalError::Usage(
            "merge needs at least one shard directory".into(),
        ));
    }
    let shards: Vec<ShardData> = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<_, _>>()?;
    let first = &shards[0].manifest;
    let count = first.shard.count;
    if count > dirs.len() + 64 {
        // Bounded work and message whatever `count` a manifest claims (≤ MAX_SHARDS).
        return Err(EvalError::Shard(format!(
            "missing shards: {} directories given for a suite cut into {count} shards",
            dirs.len()
        )));
    }
    let mut seen = vec![None::<&Path>; count];
    for (s, d) in shards.iter().zip(dirs) {
        let m = &s.manifest;
        if m.config_digest != first.config_digest {
            return Err(EvalError::Shard(format!(
                "{} was run with a different configuration than {}",
                d.display(),
                dirs[0].display()
            )));
        }
        if m.shard.count != count {
            return Err(EvalError::Shard(format!(
                "{} is shard {}/{}, others are of {count}",
                d.display(),
                m.shard.index,
                m.shard.count
            )));
        }
        if m.config != first.config || m.seeds != first.seeds {
            return Err(EvalError::Shard(format!(
                "{} was run with a different configuration than {}",
                d.display(),
                dirs[0].display()
            )));
        }
        if let Some(prev) = seen[m.shard.index - 1] {
            return Err(EvalError::Shard(format!(
                "shard {}/{count} given twice: {} and {}",
                m.shard.index,
                prev.display(),
                d.display()
            )));
        }
        seen[m.shard.index - 1] = Some(d);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{}/{count}", i + 1))
        .collect();
    if !missing.is_empty() {
        return Err(EvalError::Shard(format!(
            "missing shards: {}",
            missing.join(", ")
        )));
    }
    let cfg = first.config.clone();
    let mut rows: Vec<Row> = shards.iter().flat_map(|s| s.rows.iter().cloned()).collect();
    let mut timings: Vec<Timing> = shards
        .iter()
        .flat_map(|s| s.timings.iter().cloned())
        .collect();
    rows.sort_by_key(|r| r.index);
    timings.sort_by_key(|t| t.index);
    prepare_dir(out)?;
    write_outputs(
        out,
        &cfg,
        Shard::ALL,
        &rows,
        &timings,
        dirs.iter().map(|d| d.display().to_string()).collect(),
    )
}

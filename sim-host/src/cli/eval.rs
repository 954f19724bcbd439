//! `cisense eval` and `cisense merge`: the evaluation suites and the shard merger.
use crate::eval::methods::Method;
use crate::eval::output::{merge, prepare_dir, write_outputs};
use crate::eval::parts::{Part, Plan, COMPOSITE};
use crate::eval::{
    check, failures_text, run_suite_all, PolicyRef, Shard, SuiteConfig, EVAL_SEED_MIN,
};

/// The shipped policy (trained with 5 robots, used zero-shot for other team sizes).
pub const DEFAULT_POLICY: &str = "weights/policies/marl-n5.cisw";
/// The paper-observation ablation's blob (issue 19's `marl-paper` row; the main suite adds the
/// row when it exists).
pub const DEFAULT_PAPER_POLICY: &str = "weights/policies/marl-paper.cisw";
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `cisense eval`.
#[derive(Clone, Debug, clap::Args)]
pub struct Args {
    /// Suite: `main` (the paper's main results: methods × team sizes 3, 4, 5 × 250 scenarios)
    /// or `scale` (scalability: team sizes 1…10 × 50 scenarios, E(n) and the marginal utility
    /// Δ(n) = E(n−1) − E(n) with paired standard errors: `marginal.csv`, `scalability.png`)
    /// or `ood` (robustness: the default scenario and the variants of `scenarios/ood-*.toml`,
    /// n = 5 × 100 scenarios each, in OUT/<variant>/, combined in `ood.md`, `ood.png`) or
    /// `reward` (reward vs error: one episode seed, 50 planner seeds, n = 5; ws, marl-sampled
    /// and the deterministic fc, mcpp, pm; `reward.csv`, `reward.png`, Pearson R per task).
    #[arg(long, default_value = "main")]
    suite: String,
    /// Methods, comma-separated (fc, ws, mcpp, pm, sf, marl, marl-raw, marl-paper, random,
    /// still; reference rows: wsd = WS with the discrete actions, wsc = coordinated WS, wsdc =
    /// both). Default: the five baselines (fc, ws, mcpp, pm, sf), plus marl and marl-raw when
    /// the policy blob exists, and in the main suite marl-paper when its blob exists.
    #[arg(long)]
    methods: Option<String>,
    /// Policy blob for the marl method.
    #[arg(long, default_value = DEFAULT_POLICY)]
    policy: PathBuf,
    /// Paper-observation blob for the marl-paper ablation row (the same from-scratch recipe on
    /// this frame's detections only). The main suite adds the row when the file exists.
    #[arg(long, default_value = DEFAULT_PAPER_POLICY)]
    paper_policy: PathBuf,
    /// Team sizes, comma-separated (FC: number of fixed cameras). Default: the suite's
    /// (main 3,4,5; scale 1…10; ood 5; reward 5).
    #[arg(long)]
    robots: Option<String>,
    /// Scenarios (episode seeds) per method and team size. Default: the suite's (main 250;
    /// scale 50, which keeps its 70 cells within the main suite's time on 2 cores; ood 100 per
    /// variant; reward 50 planner seeds on the one episode seed `--seed-base`).
    #[arg(long)]
    scenarios: Option<usize>,
    /// First evaluation seed (≥ 1 000 000 000; training seeds lie below).
    #[arg(long, default_value_t = EVAL_SEED_MIN)]
    seed_base: u64,
    /// Steps per episode (default: the scenario's horizon, 500).
    #[arg(long)]
    steps: Option<u32>,
    /// Scenario file (default: the paper's setup).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only shard k of N (`k/N`), for clusters; combine with `cisense merge`.
    #[arg(long)]
    shard: Option<String>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Run the learned rows' packed kernels as a CPU without AVX-512 does (AVX2), to time
    /// what such a host takes on this one (x86_64; the episodes are the same bits either way).
    #[arg(long)]
    no_avx512: bool,
}

/// Arguments of `cisense merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Shard output directories (all N shards of one configuration).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output directory for the merged files.
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

fn parse_sizes(s: &str) -> Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for p in s.split(',').filter(|p| !p.trim().is_empty()) {
        let n: usize = p
            .trim()
            .parse()
            .map_err(|_| format!("--robots: `{p}` is not a team size"))?;
        if n == 0 || n > cisense_runtime::config::MAX_ROBOTS {
            return Err(format!(
                "--robots: {n} is outside 1..={}",
                cisense_runtime::config::MAX_ROBOTS
            ));
        }
        if !out.contains(&n) {
            out.push(n);
        }
    }
    if out.is_empty() {
        return Err("--robots is empty".into());
    }
    Ok(out)
}

impl Args {
    /// The arguments of `eval --suite SUITE --out OUT` with every other flag at its default
    /// (what `cisense reproduce` runs, with its own scenario counts and horizon).
    pub(super) fn suite(suite: &str, out: PathBuf, policy: PathBuf, threads: usize) -> Args {
        Args {
            suite: suite.into(),
            methods: None,
            policy,
            paper_policy: DEFAULT_PAPER_POLICY.into(),
            robots: None,
            scenarios: None,
            seed_base: EVAL_SEED_MIN,
            steps: None,
            scenario: None,
            threads,
            shard: None,
            out,
            json: false,
            no_avx512: false,
        }
    }

    /// Sets the scenarios per cell and the horizon (`reproduce --quick`).
    pub(super) fn small(mut self, scenarios: usize, steps: u32) -> Args {
        self.scenarios = Some(scenarios);
        self.steps = Some(steps);
        self
    }
}

pub fn run(a: Args) -> Result<(), String> {
    let (default_sizes, default_scenarios) = match a.suite.as_str() {
        "main" => ("3,4,5".to_string(), 250),
        "ood" => ("5".to_string(), 100),
        "reward" => ("5".to_string(), 50),
        "hybrid" => (crate::eval::hybrid::BUDGET.to_string(), 100),
        "placement" => (crate::eval::placement::ROBOTS.to_string(), 100),
        "dwell" => (crate::eval::dwell::ROBOTS.to_string(), 30),
        "scale" => (
            crate::eval::scale::SIZES
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(","),
            50,
        ),
        other => {
            return Err(format!(
                "unknown suite `{other}` (known: {})",
                crate::eval::SUITES.join(", ")
            ))
        }
    };
    #[cfg(target_arch = "x86_64")]
    cisense_runtime::policy::kernels::linear::packed::use_avx512(!a.no_avx512);
    let scenarios = a.scenarios.unwrap_or(default_scenarios);
    let methods = match &a.methods {
        Some(m) => Method::parse_list(m).map_err(|e| e.to_string())?,
        // The paper's reward analysis: behaviour that varies with the planner seed (WS's own
        // stream; the policy sampled), and the deterministic planners as single points.
        None if a.suite == "reward" => {
            let mut m = vec![Method::Ws, Method::Fc, Method::Mcpp, Method::Pm];
            if a.policy.exists() {
                m.insert(1, Method::MarlSampled);
            }
            m
        }
        None if a.suite == "dwell" => crate::eval::dwell::DEFAULT_METHODS.to_vec(),
        None if a.suite == "hybrid" || a.suite == "placement" => {
            let all = if a.suite == "hybrid" {
                crate::eval::hybrid::DEFAULT_MOBILE
            } else {
                crate::eval::placement::DEFAULT_METHODS
            };
            if !a.policy.exists() {
                eprintln!(
                    "note: no policy blob at {} — running WS only (pass --policy)",
                    a.policy.display()
                );
            }
            all.iter()
                .copied()
                .filter(|m| a.policy.exists() || !m.needs_policy())
                .collect()
        }
        None if a.policy.exists() => {
            let mut m = Method::MAIN.to_vec();
            m.extend([Method::Marl, Method::MarlRaw]);
            if a.suite == "main" && a.paper_policy.exists() {
                m.push(Method::MarlPaper);
            }
            m
        }
        None => {
            eprintln!(
                "note: no policy blob at {} — evaluating the baselines only (pass --policy)",
                a.policy.display()
            );
            Method::MAIN.to_vec()
        }
    };
    let policy = match methods.iter().any(|m| m.needs_policy()) {
        true => Some(policy_ref(&a.policy)?),
        false => None,
    };
    let paper = match methods.iter().any(|m| m.needs_paper_policy()) {
        true => Some(policy_ref(&a.paper_policy)?),
        false => None,
    };
    if a.suite == "hybrid" && a.robots.is_some() {
        return Err(format!(
            "--robots: the hybrid suite's teams are its budget of {} sensors (F5+M0 … F0+M5)",
            crate::eval::hybrid::BUDGET
        ));
    }
    let robots = parse_sizes(a.robots.as_deref().unwrap_or(&default_sizes))?;
    if a.suite == "placement" && robots.len() != 1 {
        return Err("--robots: the placement suite runs one team size beside its camera".into());
    }
    if scenarios == 0 {
        return Err("--scenarios must be at least 1".into());
    }
    if a.seed_base < EVAL_SEED_MIN {
        return Err(format!(
            "--seed-base {} lies in the training range; evaluation seeds start at {EVAL_SEED_MIN}",
            a.seed_base
        ));
    }
    check::check_seeds(a.seed_base, scenarios).map_err(|e| format!("--seed-base: {e}"))?;
    check::episodes(methods.len(), robots.len(), scenarios)
        .map_err(|e| format!("--scenarios: {e}"))?;
    if let Some(t) = a.steps {
        if t == 0 || t > check::MAX_HORIZON {
            return Err(format!(
                "--steps {t} is outside 1..={} (the scenario's horizon bound)",
                check::MAX_HORIZON
            ));
        }
    }
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(|e| e.to_string())?,
        None => Shard::ALL,
    };
    if !COMPOSITE.contains(&a.suite.as_str()) {
        let methods: Vec<String> = methods.iter().map(|m| m.name().to_string()).collect();
        let scenario = super::load_scenario(a.scenario.as_deref())?;
        let cfg = suite_config(&a, &scenario, methods, robots, scenarios, policy, paper)?;
        return run_one(&a, &scenario, &cfg, shard, &a.out, true);
    }
    // A composite suite: one ordinary suite per part in OUT/<part>/, then combined. Every
    // part's configuration is checked before the first episode runs.
    if a.suite == "ood" && a.scenario.is_some() {
        return Err(
            "--scenario: the ood suite runs its own variants (scenarios/ood-*.toml over the \
             default scenario); edit those files to change them"
                .into(),
        );
    }
    let scenario = super::load_scenario(a.scenario.as_deref())?;
    let mut plan = Plan::new(&a.suite, &scenario, &methods, &robots);
    if a.suite == "hybrid" && methods.contains(&Method::Marl) && a.scenario.is_none() {
        // The policies fine-tuned per mix (weights/configs/marl-f*m*.toml), where shipped.
        plan.tuned = crate::eval::hybrid::find_tuned(std::path::Path::new("."));
    }
    let parts = plan.parts().map_err(|e| format!("eval: {e}"))?;
    let configs = parts
        .iter()
        .map(|p| part_config(&a, p, scenarios, &policy, &paper))
        .collect::<Result<Vec<_>, _>>()?;
    prepare_dir(&a.out).map_err(|e| e.to_string())?;
    plan.write(&a.out).map_err(|e| e.to_string())?;
    let mut errors = Vec::new();
    let mut run_parts = |parts: &[Part], configs: &[SuiteConfig]| {
        for (p, cfg) in parts.iter().zip(configs) {
            eprintln!("{} part `{}` ({})", a.suite, p.name, p.label);
            if let Err(e) = run_one(&a, &p.scenario, cfg, shard, &a.out.join(&p.name), false) {
                errors.push(format!("part `{}`: {e}", p.name));
            }
        }
    };
    run_parts(&parts, &configs);
    if a.suite == "placement" && shard == Shard::ALL {
        let bar = progress_bar(0, "placement search (coarse)");
        let horizon = configs
            .first()
            .map_or(scenario.episode.horizon, |c| c.horizon);
        let found =
            crate::eval::placement::search(&a.out, &plan, policy.as_ref(), horizon, &|k, n| {
                bar.set_length(n as u64);
                bar.set_position(k as u64);
            })
            .map_err(|e| format!("placement search: {e}"))?;
        bar.finish_and_clear();
        let cfgs = found
            .iter()
            .map(|p| part_config(&a, p, scenarios, &policy, &paper))
            .collect::<Result<Vec<_>, _>>()?;
        run_parts(&found, &cfgs);
    }
    if !errors.is_empty() {
        return Err(errors.join("\n"));
    }
    if shard == Shard::ALL {
        crate::eval::parts::combine(&a.out).map_err(|e| e.to_string())?;
        if !a.json {
            if let Ok(md) = std::fs::read_to_string(a.out.join(format!("{}.md", a.suite))) {
                println!("{md}");
            }
        }
    }
    Ok(())
}

/// A blob by path and the digest of its bytes.
fn policy_ref(path: &std::path::Path) -> Result<PolicyRef, String> {
    let bytes = std::fs::read(path)
        .map_err(|e| format!("cannot read policy blob {}: {e}", path.display()))?;
    Ok(PolicyRef {
        path: path.display().to_string(),
        digest: blake3::hash(&bytes).to_hex().to_string(),
    })
}

/// The configuration of one part of a composite suite (the policies only where a method runs
/// them).
fn part_config(
    a: &Args,
    p: &Part,
    scenarios: usize,
    policy: &Option<PolicyRef>,
    paper: &Option<PolicyRef>,
) -> Result<SuiteConfig, String> {
    let methods: Vec<String> = p.methods.iter().map(|m| m.name().to_string()).collect();
    let policy = match (&p.policy, p.methods.iter().any(|m| m.needs_policy())) {
        (_, false) => None,
        (None, true) => policy.clone(),
        (Some(path), true) => {
            let bytes = std::fs::read(path).map_err(|e| {
                format!("part `{}`: cannot read its policy blob {path}: {e}", p.name)
            })?;
            Some(PolicyRef {
                path: path.clone(),
                digest: blake3::hash(&bytes).to_hex().to_string(),
            })
        }
    };
    let paper = paper
        .clone()
        .filter(|_| p.methods.iter().any(|m| m.needs_paper_policy()));
    suite_config(
        a,
        &p.scenario,
        methods,
        p.robots.clone(),
        scenarios,
        policy,
        paper,
    )
    .map_err(|e| format!("part `{}`: {e}", p.name))
}

/// A progress bar of `len` steps.
fn progress_bar(len: usize, prefix: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} {bar:30} {pos}/{len} episodes  {per_sec}  ETA {eta}  ({elapsed})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(prefix.to_string());
    bar
}

/// The checked configuration of one suite run on `scenario`.
fn suite_config(
    a: &Args,
    scenario: &crate::scenario::Scenario,
    methods: Vec<String>,
    robots: Vec<usize>,
    scenarios: usize,
    policy: Option<PolicyRef>,
    paper_policy: Option<PolicyRef>,
) -> Result<SuiteConfig, String> {
    let cfg = SuiteConfig {
        suite: a.suite.clone(),
        methods,
        robots,
        scenarios,
        seed_base: a.seed_base,
        horizon: a.steps.unwrap_or(scenario.episode.horizon),
        scenario_digest: scenario.digest(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        policy,
        paper_policy,
    };
    if cfg.horizon == 0 {
        return Err("--steps must be at least 1".into());
    }
    check::check_config(&cfg).map_err(|e| format!("eval: {e}"))?;
    Ok(cfg)
}

/// Runs one suite (or its shard) into `out`, writing whatever finished.
fn run_one(
    a: &Args,
    scenario: &crate::scenario::Scenario,
    cfg: &SuiteConfig,
    shard: Shard,
    out_dir: &std::path::Path,
    summary: bool,
) -> Result<(), String> {
    let total = cfg.episodes();
    let mine = (0..total).filter(|&i| shard.has(i)).count();
    if mine == 0 {
        return Err(format!(
            "shard {}/{} is empty: the suite has only {total} episodes",
            shard.index, shard.count
        ));
    }
    prepare_dir(out_dir).map_err(|e| e.to_string())?;
    let bar = progress_bar(mine, &format!("eval {}", cfg.suite));
    let t = Instant::now();
    let out = run_suite_all(scenario, cfg, shard, a.threads, &|| bar.inc(1))
        .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let wall = t.elapsed().as_secs_f64();
    // The finished episodes are written even when some (method, n) failed; the run then ends
    // with an error naming those cells (its manifest's row count marks it incomplete).
    let manifest = write_outputs(out_dir, cfg, shard, &out.rows, &out.timings, vec![])
        .map_err(|e| e.to_string())?;
    report(out_dir, &manifest, a.json && summary, Some(wall), summary)?;
    if out.failures.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "eval: {} (the other episodes are in {})",
            failures_text(&out.failures),
            out_dir.display()
        ))
    }
}

pub fn run_merge(a: MergeArgs) -> Result<(), String> {
    // Shards of a composite suite are folders of part folders (with the run's plan.json):
    // merge each part, then combine them as an unsharded run does.
    if a.dirs
        .iter()
        .all(|d| !d.join("manifest.json").exists() && d.join("plan.json").exists())
    {
        let plan = Plan::read(&a.dirs[0]).map_err(|e| e.to_string())?;
        for d in &a.dirs[1..] {
            if Plan::read(d).map_err(|e| e.to_string())? != plan {
                return Err(format!(
                    "merge: {} has another plan.json than {} (shards of different runs?)",
                    d.display(),
                    a.dirs[0].display()
                ));
            }
        }
        prepare_dir(&a.out).map_err(|e| e.to_string())?;
        plan.write(&a.out).map_err(|e| e.to_string())?;
        for p in plan.parts().map_err(|e| e.to_string())? {
            let dirs: Vec<PathBuf> = a.dirs.iter().map(|d| d.join(&p.name)).collect();
            let manifest = merge(&dirs, &a.out.join(&p.name)).map_err(|e| e.to_string())?;
            report(&a.out.join(&p.name), &manifest, false, None, false)?;
        }
        return crate::eval::parts::combine(&a.out).map_err(|e| e.to_string());
    }
    let manifest = merge(&a.dirs, &a.out).map_err(|e| e.to_string())?;
    report(&a.out, &manifest, a.json, None, true)
}

fn report(
    dir: &std::path::Path,
    m: &crate::eval::output::Manifest,
    json: bool,
    wall_s: Option<f64>,
    summary_table: bool,
) -> Result<(), String> {
    let summary = std::fs::read_to_string(dir.join("summary.md")).ok();
    if json {
        let stats = std::fs::read_to_string(dir.join("summary.csv")).ok();
        let v = serde_json::json!({
            "out": dir.display().to_string(),
            "shard": format!("{}/{}", m.shard.index, m.shard.count),
            "episodes": m.rows,
            "config_digest": m.config_digest,
            "episodes_blake3": m.episodes_blake3,
            "summary_csv": stats,
            "wall_s": wall_s,
        });
        println!("{v}");
        return Ok(());
    }
    if m.shard == Shard::ALL && summary_table {
        if let Some(s) = summary {
            println!("{s}");
        }
    }
    print!(
        "{} episodes (shard {}/{}) → {}",
        m.rows,
        m.shard.index,
        m.shard.count,
        dir.display()
    );
    match wall_s {
        Some(w) => println!(" in {w:.1} s"),
        None => println!(),
    }
    Ok(())
}

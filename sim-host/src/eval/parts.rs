//! Composite suites: a suite made of *parts*, each an ordinary suite of its own scenario,
//! methods and team sizes, run into `OUT/<part>/` (with its own manifest, shardable and
//! mergeable like any other), then combined into the suite's tables and figures.
//!
//! The robustness suite's parts are its scenario variants ([`super::ood`]); the hybrid suite's
//! are its F*k*+M*m* sensor mixes ([`super::hybrid`]); the placement suite's are its camera
//! candidates ([`super::placement`]). A part's scenario is recomputed from its definition when
//! the suite is combined and checked against the digest in the part's manifest, so a combined
//! table never mixes parts run on other scenarios.
use super::methods::Method;
use super::output::read_shard;
use super::summary::paired;
use super::{EvalError, Row, Shard, SuiteConfig};
use crate::scenario::Scenario;
use std::path::Path;

/// The composite suites.
pub const COMPOSITE: &[&str] = &["ood", "hybrid", "placement", "dwell"];

/// One part of a composite suite.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Folder name.
    pub name: String,
    /// Label in tables and figures.
    pub label: String,
    /// Its scenario (validated).
    pub scenario: Scenario,
    /// Its methods.
    pub methods: Vec<Method>,
    /// Its team sizes (mobile robots; FC: cameras).
    pub robots: Vec<usize>,
    /// The policy blob its `marl` rows run, when not the run's `--policy` (the hybrid suite's
    /// policies fine-tuned per mix).
    pub policy: Option<String>,
}

/// A part's finished run, read back and checked.
pub struct Done {
    /// The part.
    pub part: Part,
    /// Its configuration.
    pub config: SuiteConfig,
    /// Its rows.
    pub rows: Vec<Row>,
}

/// Reads part `p` of suite `suite` from `out/<p.name>/`: complete (every episode), unsharded
/// (merge shards first), run by `suite` on `p`'s scenario with `p`'s methods and sizes.
pub fn read_part(out: &Path, suite: &str, p: &Part) -> Result<Done, EvalError> {
    let dir = out.join(&p.name);
    let d = read_shard(&dir)?;
    let cfg = d.manifest.config.clone();
    let what = dir.display();
    if d.manifest.shard != Shard::ALL {
        return Err(EvalError::Shard(format!(
            "{what} is shard {}/{}: merge the part's shards first",
            d.manifest.shard.index, d.manifest.shard.count
        )));
    }
    if d.rows.len() != cfg.episodes() {
        return Err(EvalError::Shard(format!(
            "{what} has {} of {} episodes",
            d.rows.len(),
            cfg.episodes()
        )));
    }
    let methods: Vec<String> = p.methods.iter().map(|m| m.name().to_string()).collect();
    if cfg.suite != suite || cfg.methods != methods || cfg.robots != p.robots {
        return Err(EvalError::Shard(format!(
            "{what} is not part `{}` of the {suite} suite (its configuration: suite {}, \
             methods {:?}, sizes {:?})",
            p.name, cfg.suite, cfg.methods, cfg.robots
        )));
    }
    if cfg.scenario_digest != p.scenario.digest() {
        return Err(EvalError::Shard(format!(
            "{what} was run on another scenario than part `{}` defines (digest {} ≠ {})",
            p.name,
            cfg.scenario_digest,
            p.scenario.digest()
        )));
    }
    Ok(Done {
        part: p.clone(),
        config: cfg,
        rows: d.rows,
    })
}

/// Reads every part and checks that all ran the same scenarios, seeds, horizon and policy
/// (so paired differences between parts are over the same episode seeds).
pub fn read_parts(out: &Path, suite: &str, parts: &[Part]) -> Result<Vec<Done>, EvalError> {
    let done = parts
        .iter()
        .map(|p| read_part(out, suite, p))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(first) = done.first() {
        let f = &first.config;
        for d in &done[1..] {
            let c = &d.config;
            // Parts with a policy of their own (`Part::policy`) are bound by their manifest's
            // digest alone; the others ran the run's one policy.
            let same_policy = d.part.policy.is_some()
                || first.part.policy.is_some()
                || c.policy.is_none()
                || f.policy.is_none()
                || c.policy == f.policy;
            if c.scenarios != f.scenarios
                || c.seed_base != f.seed_base
                || c.horizon != f.horizon
                || !same_policy
            {
                return Err(EvalError::Shard(format!(
                    "part `{}` was run with other scenarios, seeds, horizon or policy than `{}`",
                    d.part.name, first.part.name
                )));
            }
        }
    }
    Ok(done)
}

/// Paired difference `a − b` on `task` over the episode seeds both ran: mean and standard
/// error (`None` below two pairs). `a` and `b` select (method, team size) in their rows.
pub fn paired_between(
    a: (&[Row], &str, usize),
    b: (&[Row], &str, usize),
    task: &str,
) -> Option<(f64, f64)> {
    let d: Vec<f64> =
        a.0.iter()
            .filter(|r| r.method == a.1 && r.robots == a.2)
            .filter_map(|r| {
                b.0.iter()
                    .find(|x| x.method == b.1 && x.robots == b.2 && x.seed == r.seed)
                    .map(|x| r.error(task) - x.error(task))
            })
            .collect();
    match paired(&d) {
        Some((mu, Some(se))) => Some((mu, se)),
        _ => None,
    }
}

/// What a composite run was asked to do, written to `OUT/plan.json` before any part runs (so
/// `merge` and the combination recompute the same parts, whichever shard they read).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    /// [`PLAN_SCHEMA`].
    pub schema: String,
    /// The suite.
    pub suite: String,
    /// The base scenario, as TOML (every value resolved).
    pub scenario: String,
    /// The methods asked for (the hybrid and placement suites: the mobile teams' methods).
    pub methods: Vec<String>,
    /// The team sizes asked for.
    pub robots: Vec<usize>,
    /// Policy blobs trained for one part each (the hybrid suite's per-mix policies, found at
    /// plan time: `(part name, blob path)`).
    #[serde(default)]
    pub tuned: Vec<(String, String)>,
}

/// Schema of `plan.json`.
pub const PLAN_SCHEMA: &str = "cisense.parts.v1";

impl Plan {
    /// A plan for `suite` over `base`.
    pub fn new(suite: &str, base: &Scenario, methods: &[Method], robots: &[usize]) -> Plan {
        Plan {
            schema: PLAN_SCHEMA.into(),
            suite: suite.into(),
            scenario: base.to_toml(),
            methods: methods.iter().map(|m| m.name().to_string()).collect(),
            robots: robots.to_vec(),
            tuned: vec![],
        }
    }

    /// The base scenario.
    pub fn base(&self) -> Result<Scenario, EvalError> {
        Scenario::from_toml(&self.scenario, "plan.json scenario")
            .map_err(|e| EvalError::Shard(e.to_string()))
    }

    /// The methods, parsed.
    pub fn parsed_methods(&self) -> Result<Vec<Method>, EvalError> {
        self.methods.iter().map(|m| Method::parse(m)).collect()
    }

    /// The suite's parts.
    pub fn parts(&self) -> Result<Vec<Part>, EvalError> {
        match self.suite.as_str() {
            "ood" => super::ood::parts(self),
            "hybrid" => super::hybrid::parts(self),
            "placement" => super::placement::parts(self),
            "dwell" => super::dwell::parts(self),
            other => Err(EvalError::Usage(format!(
                "`{other}` is not a composite suite (those are {})",
                COMPOSITE.join(", ")
            ))),
        }
    }

    /// Writes `dir/plan.json`.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| EvalError::Io(format!("plan.json: {e}")))?;
        super::output::write_atomic(dir, "plan.json", text.as_bytes())
    }

    /// Reads `dir/plan.json`.
    pub fn read(dir: &Path) -> Result<Plan, EvalError> {
        let f = dir.join("plan.json");
        let text = std::fs::read_to_string(&f).map_err(|e| {
            EvalError::Shard(format!(
                "cannot read {} ({e}): not a composite suite's output?",
                f.display()
            ))
        })?;
        let p: Plan = serde_json::from_str(&text)
            .map_err(|e| EvalError::Shard(format!("{} is malformed: {e}", f.display())))?;
        if p.schema != PLAN_SCHEMA {
            return Err(EvalError::Shard(format!(
                "{}: schema `{}`, expected `{PLAN_SCHEMA}`",
                f.display(),
                p.schema
            )));
        }
        Ok(p)
    }
}

/// Combines a composite suite's finished parts in `out` (its `plan.json` says which suite).
pub fn combine(out: &Path) -> Result<(), EvalError> {
    let plan = Plan::read(out)?;
    match plan.suite.as_str() {
        "ood" => super::ood::combine(out, &plan),
        "hybrid" => super::hybrid::combine(out, &plan),
        "placement" => super::placement::combine(out, &plan),
        "dwell" => super::dwell::combine(out, &plan),
        other => Err(EvalError::Shard(format!("plan.json names suite `{other}`"))),
    }
}

//! `cisense reproduce`: every suite of the paper into `OUT/<suite>/`, then `OUT/REPORT.md` —
//! the figures and the table of the paper's claims, each checked on the data
//! ([`crate::eval::claims`]). `--quick` runs the same code paths on a few short episodes (CI).
use super::eval::Args as EvalArgs;
use crate::eval::claims::{self, Verdict};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `cisense reproduce`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory (one folder per suite, REPORT.md, timings.csv).
    #[arg(long)]
    out: PathBuf,
    /// Few scenarios and 100-step episodes: the same code paths in minutes (CI). The numbers
    /// are not the paper's experiment.
    #[arg(long)]
    quick: bool,
    /// Policy blob of the marl rows.
    #[arg(long, default_value = super::eval::DEFAULT_POLICY)]
    policy: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only these suites (comma-separated; default all); the report is written from
    /// whatever every suite's folder in OUT holds, so a failed or changed suite can be rerun
    /// alone.
    #[arg(long)]
    suites: Option<String>,
    /// Run nothing: rebuild REPORT.md from the suites already in OUT (e.g. the committed
    /// `docs/reproduce/`, whose report is checked against its CSVs this way).
    #[arg(long)]
    report_only: bool,
}

/// The suites in report order, with the `--quick` scenario counts.
const SUITES: [(&str, usize); 7] = [
    ("main", 4),
    ("scale", 2),
    ("ood", 3),
    ("hybrid", 3),
    ("placement", 2),
    ("reward", 6),
    ("dwell", 2),
];

/// Horizon of `--quick` episodes.
const QUICK_STEPS: u32 = 100;

/// Each suite's figures (relative to its folder).
fn figures(suite: &str) -> &'static [&'static str] {
    match suite {
        "main" => &["main_results.png"],
        "scale" => &["scalability.png"],
        "ood" => &["ood.png"],
        "hybrid" => &["hybrid.png", "visibility.png"],
        "placement" => &["candidates.png", "placement.png"],
        "reward" => &["reward.png"],
        "dwell" => &[],
        _ => &[],
    }
}

pub fn run(a: Args) -> Result<(), String> {
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    if a.report_only {
        write(&a.out, "REPORT.md", &report(&a.out))?;
        println!("{}", claims_summary(&a.out));
        return Ok(());
    }
    if !a.policy.exists() {
        return Err(format!(
            "reproduce: no policy blob at {} (the MARL rows need it; pass --policy)",
            a.policy.display()
        ));
    }
    let names: Vec<&str> = SUITES.iter().map(|s| s.0).collect();
    let chosen: Vec<&str> = match &a.suites {
        None => names.clone(),
        Some(list) => {
            let v: Vec<&str> = list
                .split(',')
                .map(str::trim)
                .filter(|x| !x.is_empty())
                .collect();
            if let Some(bad) = v.iter().find(|x| !names.contains(x)) {
                return Err(format!(
                    "--suites: unknown suite `{bad}` (known: {})",
                    names.join(", ")
                ));
            }
            v
        }
    };
    let mut timings = String::from("suite,wall_s\n");
    let mut failed = Vec::new();
    let t_all = Instant::now();
    let todo: Vec<&(&str, usize)> = SUITES.iter().filter(|s| chosen.contains(&s.0)).collect();
    for (i, (suite, quick_n)) in todo.iter().enumerate() {
        eprintln!("reproduce [{}/{}] suite `{suite}`", i + 1, todo.len());
        let mut e = EvalArgs::suite(suite, a.out.join(suite), a.policy.clone(), a.threads);
        if a.quick {
            e = e.small(*quick_n, QUICK_STEPS);
        }
        let t = Instant::now();
        if let Err(err) = super::eval::run(e) {
            eprintln!("reproduce: suite `{suite}` failed: {err}");
            failed.push(format!("{suite}: {err}"));
        }
        let _ = writeln!(timings, "{suite},{:.1}", t.elapsed().as_secs_f64());
    }
    let _ = writeln!(timings, "all,{:.1}", t_all.elapsed().as_secs_f64());
    write(&a.out, "timings.csv", &timings)?;
    let report = report(&a.out);
    write(&a.out, "REPORT.md", &report)?;
    println!("{}", claims_summary(&a.out));
    println!("report → {}", a.out.join("REPORT.md").display());
    if failed.is_empty() {
        Ok(())
    } else {
        Err(format!("reproduce: {}", failed.join("\n")))
    }
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), String> {
    crate::eval::output::write_atomic(dir, name, text.as_bytes()).map_err(|e| e.to_string())
}

/// One line per verdict count.
fn claims_summary(dir: &Path) -> String {
    let c = claims::check(dir);
    let holds = c.iter().filter(|c| c.verdict == Verdict::Holds).count();
    let not = c
        .iter()
        .filter(|c| c.verdict == Verdict::DoesNotHold)
        .count();
    format!(
        "claims: {holds} hold, {not} do not hold, {} not run (of {})",
        c.len() - holds - not,
        c.len()
    )
}

/// REPORT.md: what ran, the claims, the scales, the figures (no wall times: the report is a
/// function of the data; they are in timings.csv).
fn report(dir: &Path) -> String {
    let claims = claims::check(dir);
    let mut s = String::from("# Reproduction report\n\n");
    // A run off the paper's protocol (e.g. `--quick`) says so; decided from the main suite's
    // manifest, not from how the command was called.
    let main = crate::eval::output::read_shard(&dir.join("main")).ok();
    let paper = main.as_ref().is_some_and(|d| {
        let c = &d.manifest.config;
        c.scenarios >= 250 && c.horizon == crate::scenario::Scenario::default().episode.horizon
    });
    if !paper {
        s.push_str(
            "**Not the paper's protocol** (fewer than 250 scenarios or shorter episodes than \
             the default horizon, e.g. `--quick`): the code paths of the full reproduction, \
             not its numbers. Verdicts below are not evidence either way.\n\n",
        );
    }
    let _ = writeln!(
        s,
        "cisense {}. Every suite's configuration, seeds and policy digest are in its \
         `manifest.json`; each verdict is computed from the suites' `episodes.csv` by \
         `sim-host/src/eval/claims.rs` (wins need a paired difference beyond {} standard \
         errors).\n",
        env!("CARGO_PKG_VERSION"),
        claims::SIGNIFICANT
    );
    s.push_str("## The paper's claims\n\n");
    s.push_str(&claims::table(&claims));
    s.push_str("\n## Scales: where this simulator's numbers differ from the paper's\n\n");
    s.push_str(&scales(dir));
    s.push_str("\n## Figures\n\n");
    for (suite, _) in SUITES {
        for f in figures(suite) {
            if dir.join(suite).join(f).exists() {
                let _ = writeln!(s, "### {suite}: {f}\n\n![{suite} {f}]({suite}/{f})\n");
            } else {
                let _ = writeln!(
                    s,
                    "### {suite}: {f}\n\n(not produced: the suite did not finish)\n"
                );
            }
        }
    }
    s
}

/// The scale differences the issue names, measured: PM's flow error (the paper: 2.16 at n = 3,
/// 2.18 at n = 4) and the spread of tracking errors (the paper's Table II std: 3.8–5.8 m).
fn scales(dir: &Path) -> String {
    let Ok(d) = crate::eval::output::read_shard(&dir.join("main")) else {
        return "The main suite did not finish.\n".into();
    };
    let stats = crate::eval::summary::summarise(&d.manifest.config, &d.rows);
    let get = |m: &str, n: usize, t: &str| {
        stats
            .iter()
            .find(|x| x.method == m && x.robots == n && x.task == t)
            .map(|x| (x.mean, x.std))
    };
    let mut s = String::new();
    if let (Some(a), Some(b)) = (get("pm", 3, "flow"), get("pm", 4, "flow")) {
        let _ = writeln!(
            s,
            "- PM's flow error: {:.2} at n = 3, {:.2} at n = 4 (the paper: 2.16, 2.18). The flow \
             error here is, per step, Σ over zone pairs (z₁, z₂) of |estimated − true| numbers \
             of humans whose last zone change was z₁ → z₂ (DESIGN.md): a count over 20 humans, \
             where each human whose last change the belief has wrong adds 2. The paper does not \
             state its normalisation.",
            a.0, b.0
        );
    }
    let stds: Vec<f64> = stats
        .iter()
        .filter(|x| x.task == "tracking")
        .map(|x| x.std)
        .collect();
    if !stds.is_empty() {
        let lo = stds.iter().copied().fold(f64::MAX, f64::min);
        let hi = stds.iter().copied().fold(f64::MIN, f64::max);
        let _ = writeln!(
            s,
            "- Spread of tracking errors: std {lo:.2}–{hi:.2} m across methods and team sizes \
             (the paper's Table II: 3.8–5.8 m). Ours is the std over scenarios of each \
             episode's mean error ({} steps averaged); the paper does not say over what its \
             std is taken — a per-step std would be far larger.",
            d.manifest.config.horizon
        );
    }
    s.push_str(&dwell(dir));
    s
}

/// The dwell suite's answer: PM's flow error against dwell time, raw and normalised.
fn dwell(dir: &Path) -> String {
    let d = dir.join("dwell");
    let done = crate::eval::parts::Plan::read(&d)
        .and_then(|p| p.parts())
        .and_then(|parts| crate::eval::parts::read_parts(&d, "dwell", &parts));
    let done = match done {
        Ok(x) if !x.is_empty() => x,
        _ => {
            return "- The dwell suite did not finish: the flow scale's causes are untested.\n"
                .into()
        }
    };
    let n = done[0].config.robots[0];
    let Ok(base) = crate::eval::parts::Plan::read(&d).and_then(|p| p.base()) else {
        return String::new();
    };
    let humans = base.humans.count.max(1) as f64;
    let pairs = ((base.map.zones + 1) * (base.map.zones + 1)) as f64;
    let v = crate::eval::dwell::flow_by_dwell(&done, "pm", n);
    let row: Vec<String> = v
        .iter()
        .map(|(f, x)| format!("× {f}: {}", x.map_or("–".into(), |x| format!("{x:.2}"))))
        .collect();
    let at1 = v.iter().find(|(f, _)| *f == 1.0).and_then(|x| x.1);
    let mut s = format!(
        "- Flow scale against dwell time (`dwell` suite, PM, n = {n}): {}. ",
        row.join(", ")
    );
    if let Some(x) = at1 {
        let (ph, pp) = (x / humans, x / pairs);
        let near = |v: f64| (v / 2.16 - 1.0).abs() <= 0.25;
        let verdict = match (near(ph), near(pp)) {
            (true, _) => "the paper's 2.16 is within 25 % of the per-human figure",
            (_, true) => "the paper's 2.16 is within 25 % of the per-pair figure",
            _ => "the paper's 2.16 is within 25 % of neither",
        };
        let _ = write!(
            s,
            "Normalised at the default dwell: {ph:.3} per human, {pp:.3} per zone pair \
             ({pairs} cells): {verdict}."
        );
    }
    s.push('\n');
    s
}

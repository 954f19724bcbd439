//! The paper's claims, checked on a reproduction's data (`cisense reproduce`): one row per
//! claim of the paper's results section, each with what was measured, the test applied, and
//! **holds / does not hold** computed from the suites' `episodes.csv` files (read back and
//! checked against their manifests) — never written by hand.
//!
//! **Tests.** A claim that one method beats another needs the paired difference over the same
//! scenario seeds to be negative by at least [`SIGNIFICANT`] standard errors; "comparable"
//! means not worse by that much. Trend claims (errors fall with n, Skewed is hardest) compare
//! means. Thresholds that the paper leaves in words ("minor variations", "small marginal
//! gain") are stated in each row. The primary learned method is `marl` (shielded, the
//! product); a suite that did not run it (or did not run at all) marks its claims
//! **not run** and says why.
use super::output::read_shard;
use super::parts::{paired_between, read_parts, Done, Plan};
use super::summary::TASKS;
use super::{EvalError, Row, SuiteConfig};
use std::fmt::Write as _;
use std::path::Path;

/// Standard errors a paired difference must clear to count as a win.
pub const SIGNIFICANT: f64 = 2.0;

/// A claim's verdict.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The data support it.
    Holds,
    /// The data contradict it.
    DoesNotHold,
    /// It could not be checked (the reason).
    NotRun(String),
}

/// One checked claim.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// Short id (suite letter and number).
    pub id: &'static str,
    /// The suite it is checked on.
    pub suite: &'static str,
    /// The paper's claim.
    pub claim: &'static str,
    /// The test applied.
    pub test: String,
    /// What was measured.
    pub measured: String,
    /// The verdict.
    pub verdict: Verdict,
}

/// A plain suite's checked rows.
struct Suite {
    config: SuiteConfig,
    rows: Vec<Row>,
}

impl Suite {
    fn read(dir: &Path) -> Result<Suite, EvalError> {
        let d = read_shard(dir)?;
        if d.rows.len() != d.manifest.config.episodes() {
            return Err(EvalError::Shard(format!(
                "{} has {} of {} episodes",
                dir.display(),
                d.rows.len(),
                d.manifest.config.episodes()
            )));
        }
        Ok(Suite {
            config: d.manifest.config,
            rows: d.rows,
        })
    }

    fn has(&self, m: &str) -> bool {
        self.config.methods.iter().any(|x| x == m)
    }

    fn others(&self, m: &str) -> Vec<String> {
        self.config
            .methods
            .iter()
            .filter(|x| *x != m && is_baseline(x))
            .cloned()
            .collect()
    }
}

/// The methods a learned row is compared against: the paper's baselines and SF.
fn is_baseline(m: &str) -> bool {
    matches!(m, "fc" | "ws" | "mcpp" | "pm" | "sf")
}

/// Mean of (method, n) on `task` ([`super::summary::stat`]; `None` without rows).
fn mean(rows: &[Row], m: &str, n: usize, task: &'static str) -> Option<f64> {
    let x = super::summary::stat(rows, m, n, task);
    (x.n > 0).then_some(x.mean)
}

/// Sample standard deviation of (method, n) on `task` (`None` below two rows).
fn std(rows: &[Row], m: &str, n: usize, task: &'static str) -> Option<f64> {
    let x = super::summary::stat(rows, m, n, task);
    (x.n > 1).then_some(x.std)
}

/// Whether a paired difference is a significant win (negative by ≥ [`SIGNIFICANT`] SE).
fn wins(d: Option<(f64, f64)>) -> bool {
    d.is_some_and(|(mu, se)| mu + SIGNIFICANT * se < 0.0)
}

fn verdict(ok: bool) -> Verdict {
    if ok {
        Verdict::Holds
    } else {
        Verdict::DoesNotHold
    }
}

fn pm(d: (f64, f64)) -> String {
    format!("{:+.2} ± {:.2}", d.0, d.1)
}

/// A claim that could not be checked.
fn not_run(id: &'static str, suite: &'static str, claim: &'static str, why: String) -> Claim {
    Claim {
        id,
        suite,
        claim,
        test: String::new(),
        measured: String::new(),
        verdict: Verdict::NotRun(why),
    }
}

/// "`learned` beats every baseline in every (task, n) of `rows`": counts significant wins and
/// names the weakest comparison.
fn beats_all(
    s: &Suite,
    rows: &[Row],
    learned: &str,
    sizes: &[usize],
    tasks: &[&str],
) -> (bool, String) {
    let (mut won, mut total) = (0, 0);
    let mut worst: Option<(f64, String)> = None;
    for &task in tasks {
        for &n in sizes {
            for o in s.others(learned) {
                let d = paired_between((rows, learned, n), (rows, &o, n), task);
                total += 1;
                if wins(d) {
                    won += 1;
                }
                if let Some((mu, se)) = d {
                    let z = mu / se.max(1e-12);
                    if worst.as_ref().is_none_or(|w| z > w.0) {
                        worst = Some((z, format!("{task} n={n} vs {o}: {}", pm((mu, se)))));
                    }
                }
            }
        }
    }
    let text = format!(
        "{won} of {total} comparisons won; weakest: {}",
        worst.map_or("–".into(), |w| w.1)
    );
    (total > 0 && won == total, text)
}

/// Checks every claim on the suites under `dir` (`dir/<suite>/`).
pub fn check(dir: &Path) -> Vec<Claim> {
    let mut out = Vec::new();
    main_claims(dir, &mut out);
    ood_claims(dir, &mut out);
    scale_claims(dir, &mut out);
    hybrid_claims(dir, &mut out);
    placement_claims(dir, &mut out);
    reward_claims(dir, &mut out);
    out
}

const M1: &str = "MARL achieves the lowest average error across all tasks and team sizes (3–5)";
const M2: &str = "As the number of robots increases, the errors decrease for all methods";
const M3: &str = "The performance gaps across algorithms become smaller as n grows";
const M4: &str = "FC exhibits substantially larger standard deviations in tracking and occupancy";
const M5: &str = "PM's flow error rises slightly from n = 3 to n = 4 (2.16 → 2.18)";

fn main_claims(dir: &Path, out: &mut Vec<Claim>) {
    let s = match Suite::read(&dir.join("main")) {
        Ok(s) => s,
        Err(e) => {
            for (id, c) in [("M1", M1), ("M2", M2), ("M3", M3), ("M4", M4), ("M5", M5)] {
                out.push(not_run(id, "main", c, e.to_string()));
            }
            return;
        }
    };
    let sizes = s.config.robots.clone();
    let rows = &s.rows;
    if s.has("marl") {
        let (ok, text) = beats_all(&s, rows, "marl", &sizes, &TASKS);
        out.push(Claim {
            id: "M1",
            suite: "main",
            claim: M1,
            test: format!(
                "MARL − each baseline, paired over seeds, < −{SIGNIFICANT} SE in every task × n"
            ),
            measured: text,
            verdict: verdict(ok),
        });
    } else {
        out.push(not_run(
            "M1",
            "main",
            M1,
            "the main suite ran no `marl` row".into(),
        ));
    }
    // M2: E(n) strictly falls along the suite's sizes for every method and task.
    let mut bad = Vec::new();
    let mut total = 0;
    for m in &s.config.methods {
        for task in TASKS {
            total += 1;
            let e: Vec<f64> = sizes
                .iter()
                .filter_map(|&n| mean(rows, m, n, task))
                .collect();
            if !e.windows(2).all(|w| w[1] < w[0]) {
                bad.push(format!("{m}/{task}"));
            }
        }
    }
    out.push(Claim {
        id: "M2",
        suite: "main",
        claim: M2,
        test: "mean error strictly falls from each team size to the next, every method × task"
            .into(),
        measured: format!(
            "{} of {total} method × task fall monotonically{}",
            total - bad.len(),
            if bad.is_empty() {
                String::new()
            } else {
                format!("; not: {}", bad.join(", "))
            }
        ),
        verdict: verdict(bad.is_empty() && total > 0),
    });
    // M3: the spread of the methods' means shrinks from the smallest to the largest size.
    let spread = |n: usize, task: &'static str| {
        let v: Vec<f64> = s
            .config
            .methods
            .iter()
            .filter_map(|m| mean(rows, m, n, task))
            .collect();
        v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
    };
    let (lo, hi) = (
        sizes.iter().min().copied().unwrap_or(0),
        sizes.iter().max().copied().unwrap_or(0),
    );
    let txt: Vec<String> = TASKS
        .iter()
        .map(|t| format!("{t} {:.2} → {:.2}", spread(lo, t), spread(hi, t)))
        .collect();
    out.push(Claim {
        id: "M3",
        suite: "main",
        claim: M3,
        test: format!(
            "max − min of the methods' means is smaller at n = {hi} than at n = {lo}, every task"
        ),
        measured: txt.join("; "),
        verdict: verdict(lo != hi && TASKS.iter().all(|t| spread(hi, t) < spread(lo, t))),
    });
    // M4: FC's std is the largest of all methods at every size, tracking and occupancy.
    if s.has("fc") {
        let mut cells = Vec::new();
        let mut ok = true;
        for task in ["tracking", "occupancy"] {
            for &n in &sizes {
                let fc = std(rows, "fc", n, task).unwrap_or(0.0);
                let other = s
                    .config
                    .methods
                    .iter()
                    .filter(|m| *m != "fc")
                    .filter_map(|m| std(rows, m, n, task).map(|x| (x, m.clone())))
                    .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a });
                ok &= fc > other.0;
                cells.push(format!(
                    "{task} n={n}: FC {fc:.2} vs {} {:.2}",
                    other.1, other.0
                ));
            }
        }
        out.push(Claim {
            id: "M4",
            suite: "main",
            claim: M4,
            test: "FC's std over scenarios is the largest of all methods, every n, tracking and occupancy".into(),
            measured: cells.join("; "),
            verdict: verdict(ok),
        });
    } else {
        out.push(not_run(
            "M4",
            "main",
            M4,
            "the main suite ran no `fc` row".into(),
        ));
    }
    match (mean(rows, "pm", 3, "flow"), mean(rows, "pm", 4, "flow")) {
        (Some(a), Some(b)) => {
            let d = paired_between((rows, "pm", 4), (rows, "pm", 3), "flow");
            out.push(Claim {
                id: "M5",
                suite: "main",
                claim: M5,
                test: "PM's mean flow error at n = 4 above n = 3 (paired difference shown)".into(),
                measured: format!(
                    "{a:.2} → {b:.2} ({}); the paper's flow scale is ≈ 10× smaller (see Scales)",
                    d.map_or("–".into(), pm)
                ),
                verdict: verdict(b > a),
            });
        }
        _ => out.push(not_run(
            "M5",
            "main",
            M5,
            "no PM rows at n = 3 and 4".into(),
        )),
    }
    out.extend(ablation_claim(&s, &sizes));
}

const A1: &str =
    "The team belief as the policy's input beats the paper's observation (issue 19's ablation)";

/// A1: `marl` − `marl-paper` (the same from-scratch recipe and budget on the paper's
/// observation), paired over seeds, in every task × n — what the belief input adds. Our claim,
/// not the paper's: checked only where the suite ran both rows (the ablation's blob is
/// optional), never reported as not run.
fn ablation_claim(s: &Suite, sizes: &[usize]) -> Option<Claim> {
    if !(s.has("marl") && s.has("marl-paper")) {
        return None;
    }
    let (mut won, mut total, mut cells) = (0, 0, Vec::new());
    for task in TASKS {
        for &n in sizes {
            let d = paired_between((&s.rows, "marl", n), (&s.rows, "marl-paper", n), task);
            total += 1;
            won += usize::from(wins(d));
            cells.push(format!("{task} n={n} {}", d.map_or("–".into(), pm)));
        }
    }
    Some(Claim {
        id: "A1",
        suite: "main",
        claim: A1,
        test: format!(
            "MARL − MARL-paper, paired over seeds, < −{SIGNIFICANT} SE in every task × n"
        ),
        measured: format!("{won} of {total} won: {}", cells.join("; ")),
        verdict: verdict(total > 0 && won == total),
    })
}

const O1: &str = "Most methods show only minor variations under Sparse, Crowded and Long Dwell";
const O2: &str = "Performance decreases under Skewed for all methods";
const O3: &str = "FC shows the largest drop under Skewed";
const O4: &str = "MARL achieves the lowest tracking error across all scenarios, including Skewed";

/// A relative change and the paired difference it came from (mean, SE).
type RelChange = (f64, (f64, f64));

/// Relative change of tracking allowed as "minor" (O1).
pub const MINOR_CHANGE: f64 = 0.10;

fn composite(dir: &Path, suite: &str) -> Result<Vec<Done>, EvalError> {
    let d = dir.join(suite);
    let plan = Plan::read(&d)?;
    read_parts(&d, suite, &plan.parts()?)
}

fn ood_claims(dir: &Path, out: &mut Vec<Claim>) {
    let done = match composite(dir, "ood") {
        Ok(d) => d,
        Err(e) => {
            for (id, c) in [("O1", O1), ("O2", O2), ("O3", O3), ("O4", O4)] {
                out.push(not_run(id, "ood", c, e.to_string()));
            }
            return;
        }
    };
    let part = |name: &str| done.iter().find(|d| d.part.name == name);
    let Some(base) = part("default") else { return };
    let methods = base.config.methods.clone();
    let n = base.config.robots[0];
    let rel = |v: &Done, m: &str| -> Option<(f64, (f64, f64))> {
        let e0 = mean(&base.rows, m, n, "tracking")?;
        let d = paired_between((&v.rows, m, n), (&base.rows, m, n), "tracking")?;
        Some((d.0 / e0, d))
    };
    // O1
    let mut minor = 0;
    let mut txt = Vec::new();
    for m in &methods {
        let ch: Vec<f64> = ["sparse", "crowded", "long-dwell"]
            .iter()
            .filter_map(|v| part(v).and_then(|v| rel(v, m)).map(|x| x.0))
            .collect();
        let worst = ch.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if ch.len() == 3 && worst <= MINOR_CHANGE {
            minor += 1;
        }
        txt.push(format!("{m} {:.0} %", 100.0 * worst));
    }
    out.push(Claim {
        id: "O1",
        suite: "ood",
        claim: O1,
        test: format!(
            "for more than half of the methods, the absolute tracking change ≤ {:.0} % of the default on each of the three",
            100.0 * MINOR_CHANGE
        ),
        measured: format!("largest absolute change per method: {} ({minor} of {} minor)", txt.join(", "), methods.len()),
        verdict: verdict(2 * minor > methods.len()),
    });
    // O2, O3
    match part("skewed") {
        Some(sk) => {
            let ch: Vec<(String, Option<RelChange>)> =
                methods.iter().map(|m| (m.clone(), rel(sk, m))).collect();
            let up = ch
                .iter()
                .filter(|(_, c)| c.is_some_and(|(_, (mu, se))| mu - SIGNIFICANT * se > 0.0))
                .count();
            out.push(Claim {
                id: "O2",
                suite: "ood",
                claim: O2,
                test: format!("every method's tracking change on Skewed > +{SIGNIFICANT} SE"),
                measured: ch
                    .iter()
                    .map(|(m, c)| format!("{m} {}", c.map_or("–".into(), |c| pm(c.1))))
                    .collect::<Vec<_>>()
                    .join(", "),
                verdict: verdict(up == methods.len()),
            });
            if methods.iter().any(|m| m == "fc") {
                let top = ch
                    .iter()
                    .filter_map(|(m, c)| c.map(|c| (c.0, m.clone())))
                    .fold(
                        (f64::MIN, String::new()),
                        |a, b| if b.0 > a.0 { b } else { a },
                    );
                out.push(Claim {
                    id: "O3",
                    suite: "ood",
                    claim: O3,
                    test: "FC's relative tracking change on Skewed is the largest of all methods"
                        .into(),
                    measured: format!("largest: {} ({:+.1} %)", top.1, 100.0 * top.0),
                    verdict: verdict(top.1 == "fc"),
                });
            } else {
                out.push(not_run(
                    "O3",
                    "ood",
                    O3,
                    "the ood suite ran no `fc` row".into(),
                ));
            }
        }
        None => {
            out.push(not_run("O2", "ood", O2, "no Skewed part".into()));
            out.push(not_run("O3", "ood", O3, "no Skewed part".into()));
        }
    }
    // O4
    if methods.iter().any(|m| m == "marl") {
        let mut all = true;
        let mut txt = Vec::new();
        for d in &done {
            let s = Suite {
                config: d.config.clone(),
                rows: d.rows.clone(),
            };
            let (ok, t) = beats_all(&s, &d.rows, "marl", &[n], &["tracking"]);
            all &= ok;
            txt.push(format!("{}: {t}", d.part.label));
        }
        out.push(Claim {
            id: "O4",
            suite: "ood",
            claim: O4,
            test: format!(
                "in every scenario, MARL − each baseline < −{SIGNIFICANT} SE on tracking"
            ),
            measured: txt.join("; "),
            verdict: verdict(all),
        });
    } else {
        out.push(not_run(
            "O4",
            "ood",
            O4,
            "the ood suite ran no `marl` row".into(),
        ));
    }
}

const S1: &str = "Performance improves as more robots are deployed (n = 1 … 10)";
const S2: &str = "The marginal gain becomes small beyond approximately 5 robots";
const S3: &str = "FC achieves the lowest tracking error at larger team sizes (n ≥ 8)";
const S4: &str = "PM shows a slight performance degradation at n = 8";
const S5: &str =
    "MARL maintains strong performance across all team sizes without significant degradation";

/// Share of the early marginal gain that counts as "small" (S2).
pub const SMALL_GAIN: f64 = 0.25;

fn scale_claims(dir: &Path, out: &mut Vec<Claim>) {
    let s = match Suite::read(&dir.join("scale")) {
        Ok(s) => s,
        Err(e) => {
            for (id, c) in [("S1", S1), ("S2", S2), ("S3", S3), ("S4", S4), ("S5", S5)] {
                out.push(not_run(id, "scale", c, e.to_string()));
            }
            return;
        }
    };
    let rows = &s.rows;
    let sizes = s.config.robots.clone();
    let (lo, hi) = (sizes[0], sizes[sizes.len() - 1]);
    let delta = |m: &str, n: usize| paired_between((rows, m, n - 1), (rows, m, n), "tracking");
    // S1
    let better: Vec<String> = s
        .config
        .methods
        .iter()
        .filter(|m| mean(rows, m, hi, "tracking") < mean(rows, m, lo, "tracking"))
        .cloned()
        .collect();
    out.push(Claim {
        id: "S1",
        suite: "scale",
        claim: S1,
        test: format!("every method's tracking error at n = {hi} below n = {lo}"),
        measured: format!(
            "{} of {} methods: {}",
            better.len(),
            s.config.methods.len(),
            better.join(", ")
        ),
        verdict: verdict(better.len() == s.config.methods.len()),
    });
    // S2
    let mut txt = Vec::new();
    let mut ok = true;
    for m in &s.config.methods {
        let avg = |ns: std::ops::RangeInclusive<usize>| {
            let v: Vec<f64> = ns
                .filter(|n| sizes.contains(n) && sizes.contains(&(n - 1)))
                .filter_map(|n| delta(m, n).map(|d| d.0))
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        match (avg(2..=5), avg(6..=10)) {
            (Some(a), Some(b)) => {
                ok &= b <= SMALL_GAIN * a;
                txt.push(format!("{m} {a:.2} → {b:.2}"));
            }
            _ => ok = false,
        }
    }
    out.push(Claim {
        id: "S2",
        suite: "scale",
        claim: S2,
        test: format!(
            "every method's mean Δ(n) (tracking) over n = 6…10 ≤ {SMALL_GAIN} × its mean over n = 2…5"
        ),
        measured: format!("mean Δ, n = 2…5 → 6…10: {}", txt.join(", ")),
        verdict: verdict(ok && !txt.is_empty()),
    });
    // S3
    if s.has("fc") {
        let big: Vec<usize> = sizes.iter().copied().filter(|&n| n >= 8).collect();
        let (ok, t) = beats_all(&s, rows, "fc", &big, &["tracking"]);
        // FC against the learned rows too.
        let mut ok = ok;
        let mut t = t;
        if s.has("marl") {
            for &n in &big {
                let d = paired_between((rows, "fc", n), (rows, "marl", n), "tracking");
                ok &= wins(d);
                let _ = write!(t, "; vs marl n={n}: {}", d.map_or("–".into(), pm));
            }
        }
        out.push(Claim {
            id: "S3",
            suite: "scale",
            claim: S3,
            test: format!("FC − each other method < −{SIGNIFICANT} SE on tracking at n = 8, 9, 10"),
            measured: t,
            verdict: verdict(ok && !big.is_empty()),
        });
    } else {
        out.push(not_run(
            "S3",
            "scale",
            S3,
            "the scale suite ran no `fc` row".into(),
        ));
    }
    // S4
    match delta("pm", 8) {
        Some(d) if s.has("pm") => out.push(Claim {
            id: "S4",
            suite: "scale",
            claim: S4,
            test: "PM's Δ(8) = E(7) − E(8) < 0 (tracking)".into(),
            measured: format!("Δ(8) = {}", pm(d)),
            verdict: verdict(d.0 < 0.0),
        }),
        _ => out.push(not_run(
            "S4",
            "scale",
            S4,
            "no PM rows at n = 7 and 8".into(),
        )),
    }
    // S5
    if s.has("marl") {
        let worst = sizes
            .iter()
            .filter(|&&n| n > lo)
            .filter_map(|&n| delta("marl", n).map(|d| (d.0 / d.1.max(1e-12), n, d)))
            .fold(None::<(f64, usize, (f64, f64))>, |a, b| match a {
                Some(a) if a.0 <= b.0 => Some(a),
                _ => Some(b),
            });
        out.push(Claim {
            id: "S5",
            suite: "scale",
            claim: S5,
            test: format!(
                "MARL's Δ(n) > −{SIGNIFICANT} SE at every n (no significant degradation)"
            ),
            measured: worst.map_or("–".into(), |w| {
                format!("lowest Δ at n = {}: {}", w.1, pm(w.2))
            }),
            verdict: verdict(worst.is_some_and(|w| w.0 > -SIGNIFICANT)),
        });
    } else {
        out.push(not_run(
            "S5",
            "scale",
            S5,
            "the scale suite ran no `marl` row".into(),
        ));
    }
}

const H1: &str = "Mixed F2+M3 and F1+M4 achieve lower tracking error than fixed-only (F5+M0) and mobile-only (F0+M5)";
const H2: &str = "F1+M4 performs comparably to F0+M5";
const H3: &str = "As fixed cameras dominate the budget (F2+M3 → F4+M1), performance degrades";

fn hybrid_claims(dir: &Path, out: &mut Vec<Claim>) {
    let done = match composite(dir, "hybrid") {
        Ok(d) => d,
        Err(e) => {
            for (id, c) in [("H1", H1), ("H2", H2), ("H3", H3)] {
                out.push(not_run(id, "hybrid", c, e.to_string()));
            }
            return;
        }
    };
    // A mix's own fine-tuned policy where one ran (the paper trains one per mix), else the
    // shipped n = 5 policy zero-shot.
    let tuned = |k: usize| {
        done.iter()
            .find(|d| d.part.name == super::hybrid::tuned_name(k))
    };
    let part =
        |k: usize| tuned(k).or_else(|| done.iter().find(|d| d.part.name == super::hybrid::name(k)));
    let with: Vec<String> = (1..super::hybrid::BUDGET)
        .filter(|&k| tuned(k).is_some())
        .map(super::hybrid::label)
        .collect();
    let policies = if with.is_empty() {
        "the shipped n = 5 policy zero-shot in every mix".to_string()
    } else {
        format!(
            "per-mix policies for {}, else the shipped one",
            with.join(", ")
        )
    };
    let m = "marl";
    if !done.iter().any(|d| d.config.methods.iter().any(|x| x == m)) {
        for (id, c) in [("H1", H1), ("H2", H2), ("H3", H3)] {
            out.push(not_run(
                id,
                "hybrid",
                c,
                "the hybrid suite ran no `marl` rows".into(),
            ));
        }
        return;
    }
    let vs = |k: usize, r: usize, rm: &str| -> Option<(f64, f64)> {
        // The references are five sensors of one kind: FC's five cameras, or five robots.
        let (a, b) = (part(k)?, part(r)?);
        let n = super::hybrid::BUDGET;
        paired_between((&a.rows, m, n - k), (&b.rows, rm, n), "tracking")
    };
    let mut ok = true;
    let mut txt = Vec::new();
    for k in [2, 1] {
        for (r, rm) in [(5, "fc"), (0, m)] {
            let d = vs(k, r, rm);
            ok &= wins(d);
            txt.push(format!(
                "{} − {}: {}",
                super::hybrid::label(k),
                super::hybrid::label(r),
                d.map_or("–".into(), pm)
            ));
        }
    }
    out.push(Claim {
        id: "H1",
        suite: "hybrid",
        claim: H1,
        test: format!(
            "MARL's paired tracking difference < −{SIGNIFICANT} SE in all four comparisons ({policies})"
        ),
        measured: txt.join("; "),
        verdict: verdict(ok),
    });
    let d = vs(1, 0, m);
    out.push(Claim {
        id: "H2",
        suite: "hybrid",
        claim: H2,
        test: format!("F1+M4 − F0+M5 (MARL, tracking) < +{SIGNIFICANT} SE (not worse)"),
        measured: d.map_or("–".into(), pm),
        verdict: verdict(d.is_some_and(|(mu, se)| mu < SIGNIFICANT * se)),
    });
    let e: Vec<Option<f64>> = (2..=4)
        .map(|k| part(k).and_then(|p| mean(&p.rows, m, super::hybrid::BUDGET - k, "tracking")))
        .collect();
    let ok = e.iter().all(Option::is_some) && e.windows(2).all(|w| w[1] > w[0]);
    out.push(Claim {
        id: "H3",
        suite: "hybrid",
        claim: H3,
        test: "MARL's mean tracking error rises from F2+M3 to F3+M2 to F4+M1".into(),
        measured: e
            .iter()
            .map(|x| x.map_or("–".into(), |x| format!("{x:.2}")))
            .collect::<Vec<_>>()
            .join(" → "),
        verdict: verdict(ok),
    });
}

const P1: &str =
    "Placements in outer regions achieve the best mean tracking; central ones perform worse";
const P2: &str = "The placement covering the hard-to-reach room at the end of a long corridor has the lowest std (the paper's candidate 7)";

fn placement_claims(dir: &Path, out: &mut Vec<Claim>) {
    let done = match composite(dir, "placement") {
        Ok(d) => d,
        Err(e) => {
            out.push(not_run("P1", "placement", P1, e.to_string()));
            out.push(not_run("P2", "placement", P2, e.to_string()));
            return;
        }
    };
    let m = "marl";
    let cands: Vec<&Done> = done
        .iter()
        .filter(|d| d.part.name.starts_with('c'))
        .collect();
    if !cands
        .iter()
        .all(|d| d.config.methods.iter().any(|x| x == m))
        || cands.is_empty()
    {
        out.push(not_run(
            "P1",
            "placement",
            P1,
            "the placement suite ran no `marl` rows".into(),
        ));
        out.push(not_run(
            "P2",
            "placement",
            P2,
            "the placement suite ran no `marl` rows".into(),
        ));
        return;
    }
    let Ok(base) = Plan::read(&dir.join("placement")).and_then(|p| p.base()) else {
        return;
    };
    let Ok(map) = crate::map::generate(&base.map) else {
        return;
    };
    let c = super::placement::candidates(&base, &map);
    let n = cands[0].config.robots[0];
    let pts: Vec<(f64, f64, f64)> = cands
        .iter()
        .zip(&c)
        .filter_map(|(d, c)| {
            Some((
                c.from_centre,
                mean(&d.rows, m, n, "tracking")?,
                std(&d.rows, m, n, "tracking")?,
            ))
        })
        .collect();
    let rho = spearman(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
    out.push(Claim {
        id: "P1",
        suite: "placement",
        claim: P1,
        test: "Spearman ρ(distance from the floor centroid, MARL's mean tracking error) < 0 over the seven candidates".into(),
        measured: format!(
            "ρ = {rho:+.2}; (distance m, mean m): {}",
            pts.iter().map(|p| format!("({:.0}, {:.2})", p.0, p.1)).collect::<Vec<_>>().join(" ")
        ),
        verdict: verdict(rho < 0.0),
    });
    let iso = crate::map::isolation::most_isolated(&map);
    let lowest = pts
        .iter()
        .enumerate()
        .fold(0, |b, (i, p)| if p.2 < pts[b].2 { i } else { b });
    let mine = c.iter().position(|c| c.zone == iso);
    out.push(Claim {
        id: "P2",
        suite: "placement",
        claim: P2,
        test: format!(
            "the candidate of the most isolated zone (zone {iso}: candidate {}) has the lowest std of MARL's tracking error",
            mine.map_or("–".into(), |i| (i + 1).to_string())
        ),
        measured: format!(
            "lowest std: candidate {} ({:.2}); stds: {}",
            lowest + 1,
            pts[lowest].2,
            pts.iter().map(|p| format!("{:.2}", p.2)).collect::<Vec<_>>().join(", ")
        ),
        verdict: verdict(mine == Some(lowest)),
    });
}

/// Spearman's rank correlation (average ranks for ties).
fn spearman(p: &[(f64, f64)]) -> f64 {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            for k in i..=j {
                r[idx[k]] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        r
    }
    let a = ranks(&p.iter().map(|x| x.0).collect::<Vec<_>>());
    let b = ranks(&p.iter().map(|x| x.1).collect::<Vec<_>>());
    pearson(&a, &b)
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    if a.len() < 2 {
        return f64::NAN;
    }
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

const R1: &str = "Episode reward correlates negatively with error on all three tasks (R = −0.653 / −0.80 / −0.89)";

fn reward_claims(dir: &Path, out: &mut Vec<Claim>) {
    let s = match Suite::read(&dir.join("reward")) {
        Ok(s) => s,
        Err(e) => {
            out.push(not_run("R1", "reward", R1, e.to_string()));
            return;
        }
    };
    let c = super::reward::correlations(&super::reward::points(&s.rows));
    out.push(Claim {
        id: "R1",
        suite: "reward",
        claim: R1,
        test: "Pearson R between episode reward and episode error < 0 for each task".into(),
        measured: c
            .iter()
            .map(|c| format!("{} R = {:+.3} ({} episodes)", c.task, c.r, c.points))
            .collect::<Vec<_>>()
            .join(", "),
        verdict: verdict(c.len() == 3 && c.iter().all(|c| c.r < 0.0)),
    });
}

/// The claims table as Markdown.
pub fn table(claims: &[Claim]) -> String {
    let mut s = String::from(
        "| id | claim (the paper) | test | measured | verdict |\n|---|---|---|---|---|\n",
    );
    for c in claims {
        let v = match &c.verdict {
            Verdict::Holds => "**holds**".to_string(),
            Verdict::DoesNotHold => "**does not hold**".to_string(),
            Verdict::NotRun(why) => format!("not run ({})", why.replace('|', "/")),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {v} |",
            c.id,
            c.claim,
            c.test.replace('|', "/"),
            c.measured.replace('|', "/")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::output::write_outputs;
    use crate::eval::Shard;

    /// A main suite of crafted rows: `error(method, n, scenario)` for all three tasks.
    fn crafted(dir: &Path, error: impl Fn(&str, usize, usize) -> f64) {
        crafted_with(dir, &["fc", "ws", "marl"], error)
    }

    /// [`crafted`] with these methods.
    fn crafted_with(dir: &Path, methods: &[&str], error: impl Fn(&str, usize, usize) -> f64) {
        let cfg = SuiteConfig {
            suite: "main".into(),
            methods: methods.iter().map(|m| m.to_string()).collect(),
            robots: vec![3, 4, 5],
            scenarios: 6,
            seed_base: 1_000_000_000,
            horizon: 10,
            scenario_digest: "crafted".into(),
            version: "test".into(),
            policy: Some(crate::eval::PolicyRef {
                path: "crafted.cisw".into(),
                digest: "0".repeat(64),
            }),
            paper_policy: methods
                .contains(&"marl-paper")
                .then(|| crate::eval::PolicyRef {
                    path: "crafted-paper.cisw".into(),
                    digest: "1".repeat(64),
                }),
        };
        let mut rows = Vec::new();
        let mut timings = Vec::new();
        for index in 0..cfg.episodes() {
            let (mi, ri, si) = cfg.episode(index);
            let (m, n) = (cfg.methods[mi].clone(), cfg.robots[ri]);
            let e = error(&m, n, si);
            rows.push(Row {
                index,
                method: m.clone(),
                robots: n,
                mobile: n,
                fixed_cameras: 0,
                scenario: si,
                seed: cfg.seed_base + si as u64,
                tracking_error: e,
                occupancy_error: e,
                flow_error: e,
                reward_tracking: 0.0,
                reward_occupancy: 0.0,
                reward_flow: 0.0,
                digest: format!("{index}"),
            });
            timings.push(crate::eval::Timing {
                index,
                method: m,
                robots: n,
                seed: cfg.seed_base + si as u64,
                wall_ms: 0.0,
            });
        }
        crate::eval::output::prepare_dir(&dir.join("main")).unwrap();
        write_outputs(&dir.join("main"), &cfg, Shard::ALL, &rows, &timings, vec![]).unwrap();
    }

    fn verdict_of(dir: &Path, id: &str) -> Verdict {
        check(dir).into_iter().find(|c| c.id == id).unwrap().verdict
    }

    #[test]
    fn main_claims_follow_the_data() {
        // MARL best everywhere, errors falling with n, FC's spread the largest.
        let good = |m: &str, n: usize, s: usize| {
            let wiggle = 0.01 * (s % 3) as f64;
            let base = 10.0 - n as f64;
            match m {
                "marl" => base + wiggle,
                "ws" => base + 1.0 + 2.0 * wiggle,
                _ => base + 2.0 + if s % 2 == 0 { 1.5 } else { -0.5 },
            }
        };
        let a = tempfile::tempdir().unwrap();
        crafted(a.path(), good);
        assert_eq!(verdict_of(a.path(), "M1"), Verdict::Holds);
        assert_eq!(verdict_of(a.path(), "M2"), Verdict::Holds);
        assert_eq!(verdict_of(a.path(), "M4"), Verdict::Holds);
        assert!(matches!(verdict_of(a.path(), "O1"), Verdict::NotRun(_)));
        // WS better than MARL at n = 5 only: M1 flips; FC without spread: M4 flips; FC worse at
        // n = 5 than at n = 4: M2 flips.
        let b = tempfile::tempdir().unwrap();
        crafted(b.path(), |m, n, s| match (m, n) {
            ("ws", 5) => 4.0,
            ("fc", _) => 20.0 - if n == 5 { 0.0 } else { n as f64 } + 0.001 * s as f64,
            _ => good(m, n, s),
        });
        assert_eq!(verdict_of(b.path(), "M1"), Verdict::DoesNotHold);
        assert_eq!(verdict_of(b.path(), "M2"), Verdict::DoesNotHold);
        assert_eq!(verdict_of(b.path(), "M4"), Verdict::DoesNotHold);
        let t = table(&check(b.path()));
        assert!(t.contains("| M1 |") && t.contains("**does not hold**") && t.contains("not run"));
    }

    /// A1 is checked only where the suite ran `marl` beside `marl-paper`, and holds only if
    /// `marl` wins every task × n.
    #[test]
    fn the_ablation_claim_needs_both_rows_and_every_cell() {
        let wiggle = |s: usize| 0.01 * (s % 3) as f64;
        let a = tempfile::tempdir().unwrap();
        crafted(a.path(), |_, n, s| 10.0 - n as f64 + wiggle(s));
        assert!(check(a.path()).iter().all(|c| c.id != "A1"));
        let b = tempfile::tempdir().unwrap();
        let better = |m: &str, n: usize, s: usize| match m {
            "marl" => 10.0 - n as f64 + wiggle(s),
            _ => 11.0 - n as f64 + 2.0 * wiggle(s),
        };
        crafted_with(b.path(), &["ws", "marl", "marl-paper"], better);
        assert_eq!(verdict_of(b.path(), "A1"), Verdict::Holds);
        let c = tempfile::tempdir().unwrap();
        crafted_with(c.path(), &["ws", "marl", "marl-paper"], |m, n, s| {
            match (m, n) {
                ("marl-paper", 4) => 1.0,
                _ => better(m, n, s),
            }
        });
        assert_eq!(verdict_of(c.path(), "A1"), Verdict::DoesNotHold);
    }

    #[test]
    fn spearman_of_monotone_pairs() {
        let up: Vec<(f64, f64)> = (0..7).map(|i| (i as f64, 2.0 * i as f64)).collect();
        assert!((spearman(&up) - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = (0..7).map(|i| (i as f64, -(i as f64).powi(3))).collect();
        assert!((spearman(&down) + 1.0).abs() < 1e-12);
    }
}

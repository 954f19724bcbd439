//! The flow-scale study (not a figure of the paper; issue 17's question of why this
//! simulator's flow errors, ≈ 20 for PM at n = 3, are ten times the paper's 2.16): the same
//! methods and seeds with the humans' dwell times scaled by [`SCALES`] (fewer or more zone
//! changes per episode), and the flow error under two normalisations the paper might have
//! used — per human (the error counts humans, each whose last zone change the belief has
//! wrong adds up to 2) and per zone pair of the flow matrix ((zones + corridor)² cells).
//!
//! Each dwell scale is a part ([`super::parts`]): `OUT/dwell-<s>/`, combined into
//! `dwell.csv` and `dwell.md`.
use super::methods::Method;
use super::output::write_atomic;
use super::parts::{read_parts, Done, Part, Plan};
use super::summary::summarise;
use super::EvalError;
use std::fmt::Write as _;
use std::path::Path;

/// Dwell-time factors over the scenario's own `humans.dwell_scale`.
pub const SCALES: [f64; 5] = [0.25, 0.5, 1.0, 2.0, 4.0];

/// The methods when the plan names none: PM (the paper's quoted flow numbers) beside WS and
/// MCPP.
pub const DEFAULT_METHODS: &[Method] = &[Method::Pm, Method::Ws, Method::Mcpp];

/// Team size when the plan names none (the paper's PM flow numbers are at n = 3 and 4).
pub const ROBOTS: usize = 3;

/// The parts: one per dwell factor.
pub fn parts(plan: &Plan) -> Result<Vec<Part>, EvalError> {
    let base = plan.base()?;
    let methods = plan.parsed_methods()?;
    Ok(SCALES
        .iter()
        .map(|&f| {
            let mut s = base.clone();
            s.humans.dwell_scale = base.humans.dwell_scale * f;
            Part {
                name: format!("dwell-{f}"),
                label: format!("dwell × {f}"),
                scenario: s,
                methods: methods.clone(),
                robots: plan.robots.clone(),
                policy: None,
            }
        })
        .collect())
}

/// Reads the parts and writes `dwell.csv` and `dwell.md`.
pub fn combine(out: &Path, plan: &Plan) -> Result<(), EvalError> {
    let done = read_parts(out, "dwell", &parts(plan)?)?;
    let base = plan.base()?;
    let bins = (base.map.zones + 1) as f64;
    let humans = base.humans.count.max(1) as f64;
    let mut csv = String::from(
        "part,dwell_factor,method,robots,episodes,flow_mean,flow_std,flow_per_human,\
         flow_per_zone_pair,tracking_mean,occupancy_mean\n",
    );
    for (d, f) in done.iter().zip(SCALES) {
        let st = summarise(&d.config, &d.rows);
        for m in &d.config.methods {
            for &n in &d.config.robots {
                let get = |t: &str| {
                    st.iter()
                        .find(|x| &x.method == m && x.robots == n && x.task == t)
                };
                let (Some(fl), Some(tr), Some(oc)) =
                    (get("flow"), get("tracking"), get("occupancy"))
                else {
                    continue;
                };
                let _ = writeln!(
                    csv,
                    "{},{f},{m},{n},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                    d.part.name,
                    fl.n,
                    fl.mean,
                    fl.std,
                    fl.mean / humans,
                    fl.mean / (bins * bins),
                    tr.mean,
                    oc.mean
                );
            }
        }
    }
    write_atomic(out, "dwell.csv", csv.as_bytes())?;
    write_atomic(out, "dwell.md", markdown(&done, humans, bins).as_bytes())?;
    Ok(())
}

/// Flow error of (method, n) in each part.
pub fn flow_by_dwell(done: &[Done], m: &str, n: usize) -> Vec<(f64, Option<f64>)> {
    done.iter()
        .zip(SCALES)
        .map(|(d, f)| {
            let st = summarise(&d.config, &d.rows);
            (
                f,
                st.iter()
                    .find(|x| x.method == m && x.robots == n && x.task == "flow")
                    .map(|x| x.mean),
            )
        })
        .collect()
}

fn markdown(done: &[Done], humans: f64, bins: f64) -> String {
    let cfg = &done[0].config;
    let mut s = format!(
        "# dwell suite — flow error against the humans' dwell time, {} scenarios per cell, \
         seeds {}..{}, T = {}\n\n\
         Flow error (mean over scenarios); in brackets per human (÷ {humans}) and per zone pair \
         of the flow matrix (÷ {bins}²).\n\n| method | n |",
        cfg.scenarios,
        cfg.seed_base,
        cfg.seed_base + cfg.scenarios as u64,
        cfg.horizon
    );
    for f in SCALES {
        let _ = write!(s, " dwell × {f} |");
    }
    s.push_str("\n|---|---:|");
    for _ in SCALES {
        s.push_str("---:|");
    }
    s.push('\n');
    for m in &cfg.methods {
        let lbl = Method::parse(m).map_or(m.clone(), |x| x.label().to_string());
        for &n in &cfg.robots {
            let _ = write!(s, "| {lbl} | {n} |");
            for (_, v) in flow_by_dwell(done, m, n) {
                match v {
                    Some(v) => {
                        let _ = write!(
                            s,
                            " {v:.2} ({:.3} / {:.3}) |",
                            v / humans,
                            v / (bins * bins)
                        );
                    }
                    None => s.push_str(" – |"),
                }
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn the_parts_scale_only_the_dwell() {
        let base = Scenario::default();
        let plan = Plan::new("dwell", &base, DEFAULT_METHODS, &[ROBOTS]);
        let p = parts(&plan).unwrap();
        assert_eq!(p.len(), SCALES.len());
        for (part, f) in p.iter().zip(SCALES) {
            assert_eq!(part.scenario.humans.dwell_scale, f);
            let mut same = part.scenario.clone();
            same.humans.dwell_scale = base.humans.dwell_scale;
            assert_eq!(same, base);
        }
    }
}

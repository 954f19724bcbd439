//! Human model tests on the canonical default site: free space, goals reached, dwell times
//! against the log-normal (Kolmogorov–Smirnov), room transitions against the chain.
use super::*;
use crate::math;
use crate::scenario::rng::stream;
use crate::scenario::{Scenario, SkewZone};
use crate::world::tests::default_site;

/// Standard normal CDF (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7).
fn phi(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let erf = 1.0 - poly * math::exp(-x * x);
    0.5 * (1.0 + if z >= 0.0 { erf } else { -erf })
}

/// Kolmogorov–Smirnov statistic of standardised samples against N(0, 1).
fn ks_normal(mut z: Vec<f64>) -> f64 {
    z.sort_by(f64::total_cmp);
    let n = z.len() as f64;
    z.iter()
        .enumerate()
        .map(|(i, &v)| {
            let f = phi(v);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max)
}

/// Runs `steps` steps of the default population and checks free space every step; returns the
/// humans' dwell draws at arrivals and the observed (from room, to room) legs.
fn simulate(steps: u32, seed: u64) -> (Vec<f64>, Vec<(usize, usize)>, Humans) {
    let s = Scenario::default();
    let site = default_site();
    let grid = &site.map.grid;
    let model = &site.humans;
    let mut hs = Humans::new(model, &s.humans, seed);
    let mut dwells = Vec::new();
    let mut legs = Vec::new();
    let mut walking_since = vec![None; hs.len()];
    for t in 0..steps {
        let before: Vec<(usize, u32, bool)> = hs
            .humans
            .iter()
            .map(|h| (h.room, h.legs, matches!(h.phase, Phase::Walk { .. })))
            .collect();
        hs.step(model, grid, s.episode.dt);
        for (j, (h, (room0, legs0, walking0))) in hs.humans.iter().zip(before).enumerate() {
            assert!(
                grid.is_free(h.x, h.y) && grid.wall_distance(h.x, h.y) > 0.0,
                "human {j} in a wall at step {t}: {:?}",
                (h.x, h.y)
            );
            assert!(h.speed <= s.humans.speed[1] + 1e-9, "human {j} too fast");
            if h.legs != legs0 {
                assert_eq!(h.legs, legs0 + 1);
                legs.push((room0, h.room));
                walking_since[j] = Some(t);
            }
            let dwelling = matches!(h.phase, Phase::Dwell { .. });
            if dwelling && (walking0 || h.legs != legs0) {
                // Arrived: exactly on the goal point, which lies in the goal's room.
                assert_eq!(
                    (h.x, h.y),
                    model.routes.goal(h.goal),
                    "human {j} off its goal"
                );
                assert!(site.map.rooms[h.room].rect.contains(h.x, h.y));
                dwells.push(h.last_dwell);
                // The leg took no longer than walking its route at the slowest speed, plus slack.
                if let Some(t0) = walking_since[j].take() {
                    let took = f64::from(t - t0 + 1);
                    assert!(took < 120.0, "human {j} took {took} s for one leg");
                }
            }
        }
    }
    (dwells, legs, hs)
}

#[test]
fn humans_stay_free_reach_goals_and_follow_the_chain() {
    let (dwells, legs, hs) = simulate(4000, 11);
    let s = Scenario::default();
    let site = default_site();
    // Everyone walked several legs.
    assert!(
        hs.humans.iter().all(|h| h.legs >= 20),
        "some human barely moved"
    );
    // Dwell draws at arrivals fit LogNormal(ln median, σ)·scale: KS at α = 0.01.
    let d = Dwell::new(&s.humans);
    let z: Vec<f64> = dwells
        .iter()
        .map(|v| (math::ln(v / d.scale) - d.mu) / d.sigma)
        .collect();
    let n = z.len() as f64;
    let ks = ks_normal(z);
    assert!(n > 1000.0, "only {n} arrivals");
    assert!(ks < 1.63 / n.sqrt(), "KS D = {ks} for n = {n}");
    // Empirical transitions against the chain, every entry within 4 standard errors + 0.01.
    let chain = &site.humans.chain;
    let r = chain.rooms();
    let mut counts = vec![vec![0usize; r]; r];
    for &(a, b) in &legs {
        counts[a][b] += 1;
    }
    for (i, row) in counts.iter().enumerate() {
        let total: usize = row.iter().sum();
        if total < 50 {
            continue;
        }
        for (j, &c) in row.iter().enumerate() {
            let p = chain.p[i][j];
            let phat = c as f64 / total as f64;
            let tol = 4.0 * (p * (1.0 - p) / total as f64).sqrt() + 0.01;
            assert!(
                (phat - p).abs() <= tol,
                "room {i} → {j}: {phat:.3} vs {p:.3} (n = {total})"
            );
        }
    }
}

#[test]
fn dwell_sampler_is_log_normal() {
    let s = Scenario::default();
    for (sigma, scale) in [(0.8, 1.0), (0.3, 3.0)] {
        let mut cfg = s.humans.clone();
        cfg.dwell_sigma = sigma;
        cfg.dwell_scale = scale;
        let d = Dwell::new(&cfg);
        let mut rng = stream(1, "test.dwell");
        let x: Vec<f64> = (0..20_000).map(|_| d.sample(&mut rng)).collect();
        let z: Vec<f64> = x
            .iter()
            .map(|v| (math::ln(v / scale) - d.mu) / sigma)
            .collect();
        let ks = ks_normal(z);
        assert!(ks < 1.63 / (20_000f64).sqrt(), "σ {sigma}: KS D = {ks}");
        // Median ≈ dwell_median · scale.
        let mut sorted = x.clone();
        sorted.sort_by(f64::total_cmp);
        let med = sorted[sorted.len() / 2];
        assert!(
            (med / (cfg.dwell_median * scale) - 1.0).abs() < 0.03,
            "median {med}"
        );
    }
}

#[test]
fn chain_rows_stay_and_skew() {
    let s = Scenario::default();
    let site = default_site();
    let map = &site.map;
    let plain = RoomChain::new(map, s.map.seed, &s.humans);
    for (i, row) in plain.p.iter().enumerate() {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((row[i] - s.humans.stay_probability).abs() < 1e-12);
    }
    // Direct sampling matches the rows (chi-square-free bound: 4 standard errors).
    let mut rng = stream(2, "test.chain");
    for i in 0..plain.rooms() {
        let n = 20_000;
        let mut c = vec![0usize; plain.rooms()];
        for _ in 0..n {
            c[plain.next(i, &mut rng)] += 1;
        }
        for (j, &k) in c.iter().enumerate() {
            let p = plain.p[i][j];
            let tol = 4.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-3;
            assert!((k as f64 / n as f64 - p).abs() <= tol, "{i} → {j}");
        }
    }
    // Skew: weights into the skewed zone's rooms are multiplied by the factor.
    let z = map.rooms[0].zone;
    let mut cfg = s.humans.clone();
    cfg.skew_zone = Some(SkewZone::Index(z));
    cfg.skew_factor = 2.0;
    let skewed = RoomChain::new(map, s.map.seed, &cfg);
    for i in 0..plain.rooms() {
        let ratio = |j: usize| skewed.p[i][j] / plain.p[i][j];
        let in_zone: Vec<f64> = (0..plain.rooms())
            .filter(|&j| j != i && map.rooms[j].zone == z)
            .map(ratio)
            .collect();
        let out_zone: Vec<f64> = (0..plain.rooms())
            .filter(|&j| j != i && map.rooms[j].zone != z)
            .map(ratio)
            .collect();
        if let (Some(a), Some(b)) = (in_zone.first(), out_zone.first()) {
            assert!((a / b - 2.0).abs() < 1e-9, "row {i}: {a} / {b}");
        }
    }
}

#[test]
fn goal_points_have_clearance_and_routes_are_cached_once() {
    let s = Scenario::default();
    let site = default_site();
    let g = &site.map.grid;
    let m = &site.humans;
    assert_eq!(m.goals.len(), site.map.rooms.len());
    for (r, goals) in m.goals.iter().enumerate() {
        assert_eq!(goals.len(), s.humans.goals_per_room);
        for &(x, y) in goals {
            assert!(site.map.rooms[r].rect.contains(x, y));
            assert!(g.wall_distance(x, y) >= s.humans.wall_buffer);
        }
    }
    let a = m.routes.get(g, 0, 7).clone();
    let b = m.routes.get(g, 0, 7).clone();
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    assert_eq!(a[0], m.routes.goal(0));
    assert_eq!(*a.last().unwrap(), m.routes.goal(7));
    assert!(a
        .iter()
        .all(|p| g.wall_distance(p.0, p.1) >= s.humans.wall_buffer
            || *p == m.routes.goal(0)
            || *p == m.routes.goal(7)));
}

//! Behaviour statistics of a method on a few evaluation episodes: how fast robots drive, how
//! often they touch walls, how many zones each visits, how far apart they stay, how many
//! humans the team sees. A diagnostic for training, not an experiment.
//!
//! `cargo run --release -p cisense-sim-host --example behaviour -- ws|ws-rounded|wsd|mcpp|pm|marl|random [episodes] [blob] [seed-base]`
//! (`ws-rounded`: WS with each command rounded to the nearest discrete action; `marl-t0.3`:
//! the blob sampled at temperature 0.3; `marl-t0.01b0.3`: near-greedy with `0.3 × k` added to
//! speed logit k, a probe of how much the policy's slowness costs; `marl-shield`: greedy
//! behind an oracle wall shield on the world's true state; `marl-lidar0.2`: behind a LiDAR-only
//! shield of clearance 0.2 m, the polyline through the beams' hits — the sixth session's probes
//! before `planners::shield`.)
use cisense_runtime::belief::Task;
use cisense_runtime::Action;
use cisense_runtime::{Detection, TeamBelief};
use cisense_sim_host::episode::{run_episode_with, Env, EpisodeOptions, Sensing};
use cisense_sim_host::eval::methods::{Baselines, Method};
use cisense_sim_host::planners::marl::{Acting, MarlModel, MarlPlanner, PolicyWeights};
use cisense_sim_host::planners::shield::safe;
use cisense_sim_host::planners::ws::WsPlanner;
use cisense_sim_host::planners::wsd::WsdPlanner;
use cisense_sim_host::planners::{Command, EpisodeContext, Observation, Planner};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;

/// A planner whose continuous commands are rounded to the nearest discrete action.
struct Discretised<'a>(Box<dyn Planner + 'a>, Scenario);

impl Planner for Discretised<'_> {
    fn name(&self) -> &str {
        "discretised"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.0.reset(ctx);
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        self.0.act(obs, out);
        let near = |vals: &[f64], x: f64| {
            (0..vals.len())
                .min_by(|&a, &b| (vals[a] - x).abs().total_cmp(&(vals[b] - x).abs()))
                .unwrap_or(0) as u8
        };
        for c in out.iter_mut() {
            if let Command::Continuous { v_cmd, delta_cmd } = *c {
                let a = Action::new(
                    near(&self.1.robots.speeds, v_cmd),
                    near(&self.1.robots.turn_rates, delta_cmd),
                );
                *c = Command::Discrete(a.unwrap_or(Action::STILL));
            }
        }
    }
}

/// How a head's distribution becomes an action.
#[derive(Clone, Copy)]
enum Rule {
    Sample,
    Median,
    Mean,
}

/// The MARL policy sampled at temperature `t`: softmax(logits / t) per head (`marl-t0.3`).
/// t → 0 is the greedy policy the product ships; t = 1 is the distribution PPO trains.
struct Tempered {
    model: MarlModel,
    t: f32,
    /// Added to speed logit k as `bias * k` (a faster-speed prior; 0 = the policy as trained).
    bias: f32,
    policies: Vec<cisense_runtime::Policy<'static>>,
    messages: Vec<cisense_runtime::Message>,
    rng: cisense_sim_host::scenario::rng::Rng,
    rule: Rule,
    /// Oracle shield: take the best-scoring joint action that [`wsd::safe`] keeps off the walls.
    shield: bool,
    /// LiDAR shield clearance (metres; negative = off): the best-scoring joint action whose
    /// predicted path keeps this far from the polyline through the frame's LiDAR hits.
    lidar: f64,
}

/// Distance from point `p` to segment `a`–`b`.
fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// Whether action `a` (held one step, then braking) keeps the robot `clearance` from the walls
/// the frame's LiDAR sees, in the robot's frame (x ahead).
fn lidar_safe(f: &cisense_runtime::Frame, sc: &Scenario, a: Action, clearance: f64) -> bool {
    let n = f.lidar.len();
    let range = sc.lidar.range - 1e-6;
    let hits: Vec<Option<(f64, f64)>> = (0..n)
        .map(|k| {
            let d = f64::from(f.lidar[k]);
            let ang = std::f64::consts::TAU * k as f64 / n as f64;
            (d < range).then(|| (d * ang.cos(), d * ang.sin()))
        })
        .collect();
    let near = |p: (f64, f64)| {
        let mut m = f64::INFINITY;
        for k in 0..n {
            if let Some(q) = hits[k] {
                m = m.min(((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt());
                if let Some(r) = hits[(k + 1) % n] {
                    m = m.min(seg_dist(p, q, r));
                }
            }
        }
        m
    };
    let dt = sc.episode.dt;
    let acc = sc.robots.max_accel * dt;
    let v0 = f64::from(f.speed);
    let vcmd = sc.robots.speeds[a.speed_index() as usize];
    let th = sc.robots.turn_rates[a.turn_index() as usize] * dt;
    let mut p = (v0 * dt, 0.0);
    let mut v = (v0 + (vcmd - v0).clamp(-acc, acc)).clamp(0.0, sc.robots.max_speed);
    for _ in 0..4 {
        if v <= 0.0 {
            break;
        }
        let q = (p.0 + v * dt * th.cos(), p.1 + v * dt * th.sin());
        let k = ((v * dt) / 0.125).ceil() as usize;
        for i in 1..=k {
            let t = i as f64 / k as f64;
            if near((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1))) < clearance {
                return false;
            }
        }
        p = q;
        v = (v - acc).max(0.0);
    }
    true
}

/// The speed-logit bias of a method name's `b…` suffix (`marl-t0.3b0.2` → 0.2; none → 0).
fn bias_of(method: &str) -> f32 {
    method
        .split('b')
        .nth(1)
        .map_or(0.0, |b| b.parse().expect("bias"))
}

impl Tempered {
    fn new(blob: &str, t: f32, bias: f32, rule: Rule) -> Tempered {
        Tempered {
            model: MarlModel::load(Path::new(blob)).expect("blob"),
            t,
            bias,
            policies: Vec::new(),
            messages: Vec::new(),
            rng: cisense_sim_host::scenario::rng::stream(0, "planner.marl"),
            rule,
            shield: false,
            lidar: -1.0,
        }
    }

    fn pick(&mut self, logits: &[f32]) -> u8 {
        use rand_core::RngCore;
        let m = logits.iter().fold(f32::NEG_INFINITY, |a, b| a.max(*b));
        let e: Vec<f32> = logits.iter().map(|l| ((l - m) / self.t).exp()).collect();
        let total: f32 = e.iter().sum();
        match self.rule {
            Rule::Sample => {}
            // The ordinal median: the first action whose cumulative probability reaches 1/2.
            Rule::Median => {
                let mut acc = 0.0;
                for (i, v) in e.iter().enumerate() {
                    acc += v / total;
                    if acc >= 0.5 {
                        return i as u8;
                    }
                }
                return (e.len() - 1) as u8;
            }
            // The expected action index, rounded.
            Rule::Mean => {
                let mean: f32 = e
                    .iter()
                    .enumerate()
                    .map(|(i, v)| i as f32 * v / total)
                    .sum();
                return (mean.round() as u8).min((e.len() - 1) as u8);
            }
        }
        let u = (self.rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * e.iter().sum::<f32>();
        let mut acc = 0.0;
        for (i, v) in e.iter().enumerate() {
            acc += v;
            if u < acc {
                return i as u8;
            }
        }
        (e.len() - 1) as u8
    }
}

impl Planner for Tempered {
    fn name(&self) -> &str {
        "marl-tempered"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        let w = self.model.weights;
        self.policies = (0..ctx.robots.len())
            .map(|_| cisense_runtime::Policy::new(w))
            .collect();
        self.rng = cisense_sim_host::scenario::rng::stream(ctx.seed, "planner.marl");
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        self.messages.clear();
        for (p, f) in self.policies.iter_mut().zip(obs.frames) {
            self.messages.push(p.observe(f));
        }
        for (i, c) in out.iter_mut().enumerate() {
            let Some(p) = self.policies.get_mut(i) else {
                *c = Command::Discrete(Action::STILL);
                continue;
            };
            let (mut s, t) = match p.act_logits(&self.messages) {
                Ok(l) => l.to_f32(),
                Err(_) => {
                    *c = Command::Discrete(Action::STILL);
                    continue;
                }
            };
            for (k, v) in s.iter_mut().enumerate() {
                *v += self.bias * k as f32;
            }
            if self.shield || self.lidar >= 0.0 {
                let kin = cisense_sim_host::robots::Kinematics::new(
                    &obs.scenario.robots,
                    obs.scenario.episode.dt,
                );
                let mut joint: Vec<(f32, Action)> = Vec::new();
                for (si, sv) in s.iter().enumerate() {
                    for (ti, tv) in t.iter().enumerate() {
                        if let Ok(a) = Action::new(si as u8, ti as u8) {
                            joint.push((sv + tv, a));
                        }
                    }
                }
                joint.sort_by(|a, b| b.0.total_cmp(&a.0));
                let r = obs.robots[i];
                let f = &obs.frames[i];
                let ok = |a: Action| {
                    if self.shield {
                        safe(&kin, &obs.map.grid, r, a)
                    } else {
                        lidar_safe(f, obs.scenario, a, self.lidar)
                    }
                };
                // Nothing safe: the oracle stops; the LiDAR shield leaves the policy's choice.
                let fallback = if self.shield {
                    Action::STILL
                } else {
                    joint[0].1
                };
                let a = joint
                    .iter()
                    .find(|(_, a)| ok(*a))
                    .map_or(fallback, |(_, a)| *a);
                *c = Command::Discrete(a);
                continue;
            }
            let a = Action::new(self.pick(&s), self.pick(&t));
            *c = Command::Discrete(a.unwrap_or(Action::STILL));
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let method = match args.get(1).map(String::as_str).unwrap_or("ws") {
        "ws" => Method::Ws,
        "mcpp" => Method::Mcpp,
        "pm" => Method::Pm,
        "marl" => Method::Marl,
        "random" => Method::Random,
        "wsd" => Method::Wsd,
        "ws-rounded" | "wsc" | "wsdc" | "wsdci" | "wsdco" | "wsdcn" | "marl-sampled" => Method::Ws,
        m if m.starts_with("marl-t")
            || m.starts_with("marl-median")
            || m.starts_with("marl-mean")
            || m == "marl-shield"
            || m.starts_with("marl-lidar") =>
        {
            Method::Ws
        }
        m => panic!("unknown method {m}"),
    };
    let episodes: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    let blob = args
        .get(3)
        .cloned()
        .unwrap_or_else(|| "weights/policies/marl-n5.cisw".into());
    // The first scenario seed: the main suite's by default, 1100000000 for the selection seeds.
    let seed_base: u64 = args
        .get(4)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000_000);
    let sc = Scenario::default();
    let site = Site::generate(&sc).expect("site");
    let n = sc.robots.count;
    let mut b = Baselines::prepare(site.clone(), &[method], &[n]).expect("prepare");
    if method == Method::Marl {
        b.set_marl(MarlModel::load(Path::new(&blob)).expect("blob"))
            .expect("marl");
    }
    let (mut v_sum, mut contact, mut steps, mut seen, mut pair, mut err) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut zones_per_robot = 0.0;
    let mut truth_reward = 0.0;
    let mut noisy_reward = 0.0;
    let mut speed_hist = [0usize; 3];
    for e in 0..episodes {
        let mut env =
            Env::new(&sc, site.clone(), seed_base + e, vec![], Sensing::Team).expect("env");
        let world = env.world().clone();
        let inner = b.make_planner(method, n).expect("planner");
        let ws_site = || Arc::new(cisense_sim_host::planners::ws::WsSite::new(&site));
        let mut planner: Box<dyn Planner + '_> = match args.get(1).map(String::as_str) {
            Some("ws-rounded") => Box::new(Discretised(inner, sc.clone())),
            Some("wsc") => Box::new(WsPlanner::new(ws_site()).coordinated()),
            Some("wsdc") => Box::new(WsdPlanner::coordinated_teacher(ws_site())),
            Some("wsdci") => Box::new(WsdPlanner::intent_teacher(ws_site())),
            Some("wsdcn") => Box::new(WsdPlanner::intent_off_track_nearest_teacher(ws_site())),
            Some("wsdco") => Box::new(WsdPlanner::intent_off_track_teacher(ws_site())),
            Some("marl-sampled") => Box::new(MarlPlanner::new(
                PolicyWeights::Quantised(MarlModel::load(Path::new(&blob)).expect("blob").weights),
                Acting::Sampled,
                None,
            )),
            Some(m) if m.starts_with("marl-median") || m.starts_with("marl-mean") => {
                let rule = if m.starts_with("marl-median") {
                    Rule::Median
                } else {
                    Rule::Mean
                };
                Box::new(Tempered::new(&blob, 1.0, bias_of(m), rule))
            }
            Some("marl-shield") => {
                let mut p = Tempered::new(&blob, 1.0, 0.0, Rule::Sample);
                p.shield = true;
                Box::new(p)
            }
            Some(m) if m.starts_with("marl-lidar") => {
                let mut p = Tempered::new(&blob, 1.0, 0.0, Rule::Sample);
                p.lidar = m["marl-lidar".len()..].parse().expect("clearance");
                Box::new(p)
            }
            Some(m) if m.starts_with("marl-t") => {
                let t = m["marl-t".len()..]
                    .split('b')
                    .next()
                    .unwrap_or("1")
                    .parse()
                    .expect("temperature");
                Box::new(Tempered::new(&blob, t, bias_of(m), Rule::Sample))
            }
            _ => inner,
        };
        let mut visited: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        let mut tb: TeamBelief = TeamBelief::new(
            sc.belief_config(),
            site.zone_map.clone(),
            &world.initial_belief(),
        )
        .expect("belief");
        let res = run_episode_with(
            &mut env,
            planner.as_mut(),
            &EpisodeOptions::default(),
            &mut |_, view| {
                let rs = &view.output.truth.robots;
                for (i, r) in rs.iter().enumerate() {
                    v_sum += r.v;
                    contact += f64::from(u8::from(r.contact));
                    visited[i].insert(site.zone_map.bin_of(r.x as f32, r.y as f32));
                    let k = ((r.v + 0.5).floor() as usize).min(2);
                    speed_hist[k] += 1;
                }
                let mut d = 0.0;
                let mut c = 0.0;
                for i in 0..rs.len() {
                    for j in i + 1..rs.len() {
                        d += ((rs[i].x - rs[j].x).powi(2) + (rs[i].y - rs[j].y).powi(2)).sqrt();
                        c += 1.0;
                    }
                }
                pair += d / c;
                seen += (0..view.output.truth.humans.len())
                    .filter(|&j| view.output.truth.visible(j))
                    .count() as f64;
                steps += 1.0;
                let dets: Vec<Detection> = view
                    .output
                    .truth
                    .humans
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| view.output.truth.visible(*j))
                    .map(|(j, h)| Detection {
                        id: j as u16,
                        x: h.x as f32,
                        y: h.y as f32,
                        heading: h.heading as f32,
                        speed: h.speed as f32,
                    })
                    .collect();
                if let Ok(r) = tb.update(view.output.step, &dets) {
                    if view.output.step > 0 {
                        truth_reward += f64::from(r.get(Task::Tracking));
                    }
                }
            },
        )
        .expect("episode");
        err += res.tracking_error;
        noisy_reward += res.rewards.tracking;
        zones_per_robot += visited.iter().map(|s| s.len() as f64).sum::<f64>() / n as f64;
    }
    let rs = steps * n as f64;
    println!(
        "{method}: tracking {:.2} | mean v {:.2} m/s | v≈0/1/2 {:.2}/{:.2}/{:.2} | contact {:.3} | zones/robot {:.1} | pair dist {:.1} m | humans seen {:.2} | reward/ep truth {:.0} noisy {:.0}",
        err / episodes as f64,
        v_sum / rs,
        speed_hist[0] as f64 / rs,
        speed_hist[1] as f64 / rs,
        speed_hist[2] as f64 / rs,
        contact / rs,
        zones_per_robot / episodes as f64,
        pair / steps,
        seen / steps,
        truth_reward / episodes as f64,
        noisy_reward / episodes as f64
    );
}

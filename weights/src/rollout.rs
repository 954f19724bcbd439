//! Rollouts: many sim-host worlds stepped in parallel (rayon), every robot acting through the
//! runtime's own f32 reference ([`FloatPolicy`]), the team reward from the runtime's
//! [`TeamBelief`] fed with ground-truth detections of the humans some robot sees (as the paper
//! trains), and preallocated per-world buffers shaped `(steps, agents, …)`.
//!
//! Seeds: the evaluation suites use seeds ≥ 10⁹ (`cisense_sim_host::eval`, `EVAL_SEED_MIN`);
//! training episodes use [`train_seed`] in [10⁸, 10⁹), validation [`val_seed`] 5·10⁷ + i, so
//! the three sets are disjoint.
use crate::config::{RewardDetections, RewardKind};
use crate::params::CRITIC_HUM_IN;
use cisense_runtime::action::Action;
use cisense_runtime::belief::Task;
use cisense_runtime::belief::NEVER;
use cisense_runtime::config::{MAX_HUMANS, MAX_ZONES};
use cisense_runtime::metrics::{GroundTruth, StepErrors};
use cisense_runtime::policy::arch::{D, EGO_IN, HUM_IN, N_SPEEDS, N_TURNS};
use cisense_runtime::policy::features::{dequantised, ego_features, human_features, Norm};
use cisense_runtime::policy::float::{FloatLogits, FloatMessage, FloatPolicy, FloatWeights};
use cisense_runtime::{Detection, Frame, TeamBelief};
use cisense_sim_host::planners::{Command, Planner};
use cisense_sim_host::scenario::rng::{substream, Rng};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::{Site, StepOutput, World};
use rand_core::RngCore;
use std::sync::Arc;

/// First training episode seed.
pub const TRAIN_SEED_BASE: u64 = 100_000_000;
/// First validation episode seed.
pub const VAL_SEED_BASE: u64 = 50_000_000;
/// Evaluation seeds start here (sim-host's `eval::EVAL_SEED_MIN`); training stays below.
pub const EVAL_SEED_MIN: u64 = 1_000_000_000;

/// Seed of training episode `episode` of world slot `env` under master seed `seed`.
pub fn train_seed(seed: u64, env: usize, episode: u64, envs: usize) -> u64 {
    let k = (seed % 8) * 100_000_000 + episode * envs as u64 + env as u64;
    TRAIN_SEED_BASE + k % (EVAL_SEED_MIN - TRAIN_SEED_BASE)
}

/// Seed of validation episode `i`.
pub fn val_seed(i: usize) -> u64 {
    VAL_SEED_BASE + i as u64
}

/// The runtime's normalisation constants for a scenario.
pub fn norm_of(s: &Scenario) -> Norm {
    Norm {
        width: s.map.width as f32,
        height: s.map.height as f32,
        max_robot_speed: s.robots.max_speed as f32,
        lidar_range: s.lidar.range as f32,
        camera_range: s.camera.range as f32,
        max_human_speed: Norm::DEFAULT.max_human_speed,
    }
}

/// Ground-truth detections of every human some robot sees this step (exact positions).
pub fn truth_detections(out: &StepOutput, dets: &mut Vec<Detection>) {
    dets.clear();
    for (j, h) in out.truth.humans.iter().enumerate() {
        if out.truth.visible(j) {
            dets.push(Detection {
                id: j as u16,
                x: h.x as f32,
                y: h.y as f32,
                heading: h.heading as f32,
                speed: h.speed as f32,
            });
        }
    }
}

/// The critic's view of the humans at one step (see [`CRITIC_HUM_IN`]).
pub fn critic_humans(out: &StepOutput, belief: &TeamBelief, n: &Norm, dst: &mut [f32]) {
    let est = belief.positions();
    for (j, (h, d)) in out
        .truth
        .humans
        .iter()
        .zip(dst.chunks_exact_mut(CRITIC_HUM_IN))
        .enumerate()
    {
        let vis = out.truth.visible(j);
        let e = est.get(j).copied().unwrap_or([h.x as f32, h.y as f32]);
        let (hx, hy) = (h.x as f32, h.y as f32);
        let v = [
            2.0 * hx / n.width - 1.0,
            2.0 * hy / n.height - 1.0,
            (h.heading as f32).sin(),
            (h.heading as f32).cos(),
            h.speed as f32 / n.max_human_speed,
            if vis { 1.0 } else { 0.0 },
            if vis { 0.0 } else { 1.0 },
            ((e[0] - hx) / n.camera_range).clamp(-2.0, 2.0),
            ((e[1] - hy) / n.camera_range).clamp(-2.0, 2.0),
        ];
        d.copy_from_slice(&v);
    }
}

/// Width of the auxiliary memory target (see [`memory_target`]): two maps over the zone bins.
pub const MEMORY_TARGETS: usize = 2 * MAX_ZONES;
/// Steps at which a bin's idle time saturates in the memory target (0.4 of an episode).
pub const IDLE_SATURATION: f32 = 200.0;
/// Stale humans per bin at which the second map saturates.
pub const STALE_SATURATION: f32 = 4.0;

/// The auxiliary memory target of one step (training only, ground truth): for each zone bin
/// `b < bins`, `dst[b]` = steps since any robot stood in `b` / [`IDLE_SATURATION`], and
/// `dst[MAX_ZONES + b]` = Σ over the humans truly in `b` of their belief staleness (steps since
/// last seen / [`IDLE_SATURATION`], each ≤ 1; never seen = 1) / [`STALE_SATURATION`]; all
/// clamped to [0, 1], bins past `bins` 0. The first map is what the WS teachers plan on, the
/// second where the tracking error actually sits.
pub fn memory_target(
    out: &StepOutput,
    belief: &TeamBelief,
    visited: &[u32; MAX_ZONES],
    dst: &mut [f32],
) {
    dst.fill(0.0);
    let zones = belief.zone_map();
    let bins = zones.bins().min(MAX_ZONES);
    let step = out.step;
    for (b, v) in visited.iter().enumerate().take(bins) {
        dst[b] = (step.saturating_sub(*v) as f32 / IDLE_SATURATION).min(1.0);
    }
    let last = belief.last_seen();
    for (j, h) in out.truth.humans.iter().enumerate() {
        let b = zones.bin_of(h.x as f32, h.y as f32);
        let stale = match last.get(j) {
            Some(&l) if l != NEVER => (step.saturating_sub(l) as f32 / IDLE_SATURATION).min(1.0),
            _ => 1.0,
        };
        if b < bins {
            dst[MAX_ZONES + b] += stale / STALE_SATURATION;
        }
    }
    for v in &mut dst[MAX_ZONES..MAX_ZONES + bins] {
        *v = v.min(1.0);
    }
}

/// Marks every robot's current bin as visited at `out.step`.
pub fn mark_visited(out: &StepOutput, belief: &TeamBelief, visited: &mut [u32; MAX_ZONES]) {
    for f in &out.frames {
        if let Some(v) = visited.get_mut(belief.zone_map().bin_of(f.x, f.y)) {
            *v = out.step;
        }
    }
}

/// Where a world's actions come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActMode {
    /// Sample from the policy (training).
    Sample,
    /// The policy's greedy action (the deployed one); with a DAgger β the teacher's action on
    /// a β coin.
    Greedy,
    /// The expert planner's action, discretised (behaviour cloning).
    Expert,
}

/// One world slot's buffer for one rollout, preallocated, `(steps, agents, …)` row-major.
#[derive(Clone, Debug, Default)]
pub struct EnvBuf {
    /// Ego features `[T, N, EGO_IN]`.
    pub ego: Vec<f32>,
    /// Human features `[T, N, MAX_HUMANS, HUM_IN]`.
    pub hum: Vec<f32>,
    /// Detections per row `[T, N]`.
    pub counts: Vec<u8>,
    /// Speed actions `[T, N]` (executed).
    pub act_speed: Vec<u8>,
    /// The teacher's speed action in the visited state `[T, N]` (when labelling).
    pub label_speed: Vec<u8>,
    /// The teacher's turn action `[T, N]`.
    pub label_turn: Vec<u8>,
    /// Turn actions `[T, N]`.
    pub act_turn: Vec<u8>,
    /// Behaviour log-probabilities (joint) `[T, N]`.
    pub logp: Vec<f32>,
    /// The f32 reference's logits `[T, N, 3 + 3]` (speed, turn).
    pub logits: Vec<f32>,
    /// `h_int` after each step's act `[T + 1, N, D]` (the last: bootstrap).
    pub h_int: Vec<f32>,
    /// Critic human features `[T + 1, M, CRITIC_HUM_IN]`.
    pub chum: Vec<f32>,
    /// Auxiliary memory target `[T, MEMORY_TARGETS]` (one per team-step; see
    /// [`memory_target`]).
    pub memory: Vec<f32>,
    /// Live zone bins of the map (the memory target's mask).
    pub bins: usize,
    /// Team reward `[T]` (scaled).
    pub reward: Vec<f32>,
    /// Episode ended after step t `[T]`.
    pub done: Vec<bool>,
    /// `(h_ego, h_int)` at each chunk start `[T / L, N, D]` each.
    pub h0_ego: Vec<f32>,
    /// See `h0_ego`.
    pub h0_int: Vec<f32>,
    /// Values (denormalised) `[T + 1]`.
    pub values: Vec<f32>,
    /// Advantages `[T]`.
    pub adv: Vec<f32>,
    /// Returns `[T]`.
    pub ret: Vec<f32>,
    /// Undiscounted (unscaled) reward sums of the episodes that ended in this rollout.
    pub finished: Vec<f32>,
}

impl EnvBuf {
    /// Preallocates for `t` steps, `n` agents, `m` humans, chunk length `l`.
    pub fn new(t: usize, n: usize, m: usize, l: usize) -> EnvBuf {
        EnvBuf {
            ego: vec![0.0; t * n * EGO_IN],
            hum: vec![0.0; t * n * MAX_HUMANS * HUM_IN],
            counts: vec![0; t * n],
            act_speed: vec![0; t * n],
            label_speed: vec![0; t * n],
            label_turn: vec![0; t * n],
            act_turn: vec![0; t * n],
            logp: vec![0.0; t * n],
            logits: vec![0.0; t * n * (N_SPEEDS + N_TURNS)],
            h_int: vec![0.0; (t + 1) * n * D],
            chum: vec![0.0; (t + 1) * m * CRITIC_HUM_IN],
            memory: vec![0.0; t * MEMORY_TARGETS],
            bins: 0,
            reward: vec![0.0; t],
            done: vec![false; t],
            h0_ego: vec![0.0; t / l * n * D],
            h0_int: vec![0.0; t / l * n * D],
            values: vec![0.0; t + 1],
            adv: vec![0.0; t],
            ret: vec![0.0; t],
            finished: vec![],
        }
    }
}

/// One world slot: the world, the team belief, the team's recurrent states.
pub struct Env {
    /// Slot index.
    pub index: usize,
    /// The world.
    pub world: World,
    /// The team belief (fed the detections `sensing` names: ground truth by default).
    pub belief: TeamBelief,
    /// `(h_ego, h_int)` per robot.
    pub state: Vec<([f32; D], [f32; D])>,
    /// Episodes started in this slot.
    pub episode: u64,
    /// Reward sum of the running episode (unscaled).
    pub ep_reward: f32,
    /// The expert (behaviour cloning), if any.
    pub expert: Option<Box<dyn Planner>>,
    /// Ground truth of the task measures (the `error` reward).
    pub truth: GroundTruth,
    /// Step at which some robot last stood in each zone bin (the memory target's first map).
    pub visited: [u32; MAX_ZONES],
    /// Which detections feed `belief`.
    pub sensing: RewardDetections,
    dets: Vec<Detection>,
}

/// The detections of a step that feed the training belief.
fn belief_detections(out: &StepOutput, sensing: RewardDetections, dets: &mut Vec<Detection>) {
    match sensing {
        RewardDetections::Truth => truth_detections(out, dets),
        RewardDetections::Team => {
            dets.clear();
            dets.extend_from_slice(&out.team);
        }
    }
}

/// Per-task active-improvement reward of a step.
fn task_reward(r: &cisense_runtime::StepReward, task: Task) -> f32 {
    r.get(task)
}

/// Minus a step's error on `task` (metres for tracking, counts otherwise).
pub fn error_reward(e: &StepErrors, task: Task) -> f32 {
    -(match task {
        Task::Tracking => e.tracking as f32,
        Task::Occupancy => e.occupancy as f32,
        Task::Flow => e.flow as f32,
    })
}

impl Env {
    /// A slot at episode `episode` with the given episode seed.
    pub fn new(
        index: usize,
        scenario: &Scenario,
        site: &Arc<Site>,
        seed: u64,
        episode: u64,
        expert: Option<Box<dyn Planner>>,
    ) -> Result<Env, String> {
        let world = World::new(scenario, site.clone(), seed, vec![]).map_err(|e| e.to_string())?;
        let belief = TeamBelief::new(
            scenario.belief_config(),
            site.zone_map.clone(),
            &world.initial_belief(),
        )
        .map_err(|e| e.to_string())?;
        let truth = GroundTruth::new(site.zone_map.clone(), &world.observe().truth.positions)
            .map_err(|e| e.to_string())?;
        let mut env = Env {
            index,
            world,
            belief,
            truth,
            state: vec![([0.0; D], [0.0; D]); scenario.robots.count],
            episode,
            ep_reward: 0.0,
            expert,
            visited: [0; MAX_ZONES],
            sensing: RewardDetections::Truth,
            dets: Vec::new(),
        };
        env.start_episode();
        Ok(env)
    }

    /// The same slot with its belief fed `sensing` (restarts the running episode's belief).
    pub fn sensing(mut self, sensing: RewardDetections) -> Result<Env, String> {
        if sensing != self.sensing {
            self.sensing = sensing;
            let site = self.world.site().clone();
            self.belief = TeamBelief::new(
                self.world.scenario().belief_config(),
                site.zone_map.clone(),
                &self.world.initial_belief(),
            )
            .map_err(|e| e.to_string())?;
            self.start_episode();
        }
        Ok(self)
    }

    fn start_episode(&mut self) {
        belief_detections(self.world.observe(), self.sensing, &mut self.dets);
        let _ = self.belief.update(0, &self.dets);
        self.state
            .iter_mut()
            .for_each(|s| *s = ([0.0; D], [0.0; D]));
        self.ep_reward = 0.0;
        self.visited = [0; MAX_ZONES];
        if let Some(p) = self.expert.as_mut() {
            p.reset(&self.world.episode_context());
        }
    }

    /// Replaces the world with a new episode.
    pub fn reset(&mut self, scenario: &Scenario, seed: u64) -> Result<(), String> {
        let site = self.world.site().clone();
        self.world = World::new(scenario, site.clone(), seed, vec![]).map_err(|e| e.to_string())?;
        self.belief = TeamBelief::new(
            scenario.belief_config(),
            site.zone_map.clone(),
            &self.world.initial_belief(),
        )
        .map_err(|e| e.to_string())?;
        self.truth = GroundTruth::new(site.zone_map.clone(), &self.world.observe().truth.positions)
            .map_err(|e| e.to_string())?;
        self.episode += 1;
        self.start_episode();
        Ok(())
    }

    /// Observe + act for the whole team on the current output without committing the
    /// recurrent state; returns each robot's new `(h_ego, h_int)` and logits.
    pub fn forward<T: AsRef<[f32]>>(
        &self,
        fw: &FloatWeights<T>,
    ) -> (Vec<([f32; D], [f32; D])>, Vec<FloatLogits>) {
        team_forward(fw, &self.state, &self.world.observe().frames)
    }
}

/// The deployed two-phase step for a team in f32: every robot observes, then every robot acts
/// on the team's messages.
pub fn team_forward<T: AsRef<[f32]>>(
    fw: &FloatWeights<T>,
    state: &[([f32; D], [f32; D])],
    frames: &[Frame],
) -> (Vec<([f32; D], [f32; D])>, Vec<FloatLogits>) {
    let mut pols: Vec<FloatPolicy<'_, T>> = state
        .iter()
        .map(|(e, i)| {
            let mut p = FloatPolicy::new(fw);
            p.set_state(*e, *i);
            p
        })
        .collect();
    let msgs: Vec<FloatMessage> = pols
        .iter_mut()
        .zip(frames)
        .map(|(p, f)| p.observe(f))
        .collect();
    let logits: Vec<FloatLogits> = pols
        .iter_mut()
        .map(|p| p.act(&msgs).unwrap_or_default())
        .collect();
    let st = pols.iter().map(|p| (*p.h_ego(), *p.h_int())).collect();
    (st, logits)
}

/// Samples an index from softmax(logits); returns it and its log-probability.
pub fn sample(logits: &[f32], rng: &mut Rng) -> (u8, f32) {
    let m = logits.iter().fold(f32::NEG_INFINITY, |a, b| a.max(*b));
    let e: Vec<f32> = logits.iter().map(|l| (l - m).exp()).collect();
    let s: f32 = e.iter().sum();
    let u = (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * s;
    let mut acc = 0.0;
    let mut k = e.len() - 1;
    for (i, v) in e.iter().enumerate() {
        acc += v;
        if u < acc {
            k = i;
            break;
        }
    }
    (k as u8, logp_of(logits, k as u8))
}

/// log softmax(logits)[k].
pub fn logp_of(logits: &[f32], k: u8) -> f32 {
    let m = logits.iter().fold(f32::NEG_INFINITY, |a, b| a.max(*b));
    let lse = m + logits.iter().map(|l| (l - m).exp()).sum::<f32>().ln();
    logits.get(usize::from(k)).copied().unwrap_or(m) - lse
}

fn argmax(v: &[f32]) -> u8 {
    cisense_runtime::policy::float::argmax_f32(v)
}

/// Index of the value nearest `x`.
fn nearest(values: &[f64], x: f64) -> u8 {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if (v - x).abs() < (values[best] - x).abs() {
            best = i;
        }
    }
    best as u8
}

/// A planner's command as the discrete action nearest to it.
pub fn discretise(c: &Command, s: &Scenario) -> Action {
    match c {
        Command::Discrete(a) => *a,
        Command::Continuous { v_cmd, delta_cmd } => {
            let sp = nearest(&s.robots.speeds, *v_cmd);
            let tu = nearest(&s.robots.turn_rates, *delta_cmd);
            Action::new(sp.min(N_SPEEDS as u8 - 1), tu.min(N_TURNS as u8 - 1))
                .unwrap_or(Action::STILL)
        }
    }
}

/// What the trainer hands a rollout.
pub struct RolloutCtx<'a, T> {
    /// Actor weights.
    pub fw: &'a FloatWeights<T>,
    /// The training scenario.
    pub scenario: &'a Scenario,
    /// Master seed.
    pub seed: u64,
    /// World slots.
    pub envs: usize,
    /// Update index (action-sampling streams).
    pub update: u64,
    /// Steps per rollout.
    pub steps: usize,
    /// Chunk length.
    pub chunk: usize,
    /// Rewarded task.
    pub task: Task,
    /// Which reward.
    pub reward: RewardKind,
    /// Reward multiplier.
    pub reward_scale: f32,
    /// Acting mode.
    pub mode: ActMode,
    /// With [`ActMode::Sample`]: probability that a robot executes the teacher's action
    /// instead of its sample (DAgger's β; 0 draws no coin).
    pub teacher_beta: f32,
    /// Run the teacher on every step and store its actions as labels.
    pub labels: bool,
}

/// Steps one slot for a whole rollout, filling its buffer.
pub fn rollout_env<T: AsRef<[f32]>>(
    cx: &RolloutCtx<'_, T>,
    env: &mut Env,
    buf: &mut EnvBuf,
) -> Result<(), String> {
    let n = cx.scenario.robots.count;
    let m = cx.scenario.humans.count;
    let norm = cx.fw.norm;
    let horizon = cx.scenario.episode.horizon;
    let mut rng = substream(
        cx.seed ^ cx.update.wrapping_mul(0x9E37_79B9),
        "train.act",
        env.index as u64,
    );
    let mut commands = vec![Command::STILL; n];
    let mut expert_cmd = vec![Command::STILL; n];
    buf.finished.clear();
    for t in 0..cx.steps {
        if t % cx.chunk == 0 {
            let c = t / cx.chunk;
            for (i, (he, hi)) in env.state.iter().enumerate() {
                let o = (c * n + i) * D;
                buf.h0_ego[o..o + D].copy_from_slice(he);
                buf.h0_int[o..o + D].copy_from_slice(hi);
            }
        }
        let out = env.world.observe();
        // Features exactly as the runtime computes them (quantised at the door).
        for (i, f) in out.frames.iter().enumerate() {
            let row = t * n + i;
            let xe = dequantised(&ego_features(f, &norm));
            buf.ego[row * EGO_IN..(row + 1) * EGO_IN].copy_from_slice(&xe);
            let base = row * MAX_HUMANS * HUM_IN;
            let mut k = 0usize;
            for d in f.detections.iter().take(MAX_HUMANS) {
                let xh = dequantised(&human_features(f, d, &norm));
                buf.hum[base + k * HUM_IN..base + (k + 1) * HUM_IN].copy_from_slice(&xh);
                k += 1;
            }
            buf.counts[row] = k as u8;
        }
        critic_humans(
            out,
            &env.belief,
            &norm,
            &mut buf.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN],
        );
        mark_visited(out, &env.belief, &mut env.visited);
        memory_target(
            out,
            &env.belief,
            &env.visited,
            &mut buf.memory[t * MEMORY_TARGETS..(t + 1) * MEMORY_TARGETS],
        );
        buf.bins = env.belief.zone_map().bins().min(MAX_ZONES);
        let (state, logits) = team_forward(cx.fw, &env.state, &out.frames);
        let teach = cx.mode == ActMode::Expert || cx.labels || cx.teacher_beta > 0.0;
        if teach {
            if let Some(p) = env.expert.as_mut() {
                expert_cmd.fill(Command::STILL);
                p.act(&env.world.observation(), &mut expert_cmd);
            }
        }
        for (i, l) in logits.iter().enumerate() {
            let row = t * n + i;
            let label = discretise(&expert_cmd[i], cx.scenario);
            buf.label_speed[row] = label.speed_index();
            buf.label_turn[row] = label.turn_index();
            // DAgger's coin (β): the teacher's action instead of the student's.
            let coin = |rng: &mut Rng| {
                cx.teacher_beta > 0.0
                    && ((rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32) < cx.teacher_beta
            };
            let teacher = (label.speed_index(), label.turn_index());
            let (s, t_, lp) = match cx.mode {
                ActMode::Sample => {
                    let (s, a) = sample(&l.speed, &mut rng);
                    let (t_, b) = sample(&l.turn, &mut rng);
                    if coin(&mut rng) {
                        let (s, t_) = teacher;
                        (s, t_, logp_of(&l.speed, s) + logp_of(&l.turn, t_))
                    } else {
                        (s, t_, a + b)
                    }
                }
                ActMode::Greedy => {
                    let (s, t_) = if coin(&mut rng) {
                        teacher
                    } else {
                        (argmax(&l.speed), argmax(&l.turn))
                    };
                    (s, t_, logp_of(&l.speed, s) + logp_of(&l.turn, t_))
                }
                ActMode::Expert => {
                    let (s, t_) = (label.speed_index(), label.turn_index());
                    (s, t_, logp_of(&l.speed, s) + logp_of(&l.turn, t_))
                }
            };
            buf.act_speed[row] = s;
            buf.act_turn[row] = t_;
            buf.logp[row] = lp;
            let k = N_SPEEDS + N_TURNS;
            buf.logits[row * k..row * k + N_SPEEDS].copy_from_slice(&l.speed);
            buf.logits[row * k + N_SPEEDS..(row + 1) * k].copy_from_slice(&l.turn);
            commands[i] = Command::Discrete(Action::new(s, t_).unwrap_or(Action::STILL));
            let o = row * D;
            buf.h_int[o..o + D].copy_from_slice(&state[i].1);
        }
        env.state = state;
        let out = env.world.step(&commands);
        belief_detections(out, env.sensing, &mut env.dets);
        let r = env
            .belief
            .update(out.step, &env.dets)
            .map_err(|e| e.to_string())?;
        env.truth
            .update(out.step, &out.truth.positions)
            .map_err(|e| e.to_string())?;
        let r = match cx.reward {
            RewardKind::Improvement => task_reward(&r, cx.task),
            RewardKind::Error => error_reward(&env.truth.errors(&env.belief), cx.task),
        };
        env.ep_reward += r;
        buf.reward[t] = r * cx.reward_scale;
        let done = out.step >= horizon;
        buf.done[t] = done;
        if done {
            buf.finished.push(env.ep_reward);
            let seed = train_seed(cx.seed, env.index, env.episode + 1, cx.envs);
            env.reset(cx.scenario, seed)?;
        }
    }
    // Bootstrap inputs at T (state not committed).
    let t = cx.steps;
    let out = env.world.observe();
    critic_humans(
        out,
        &env.belief,
        &norm,
        &mut buf.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN],
    );
    let (state, _) = env.forward(cx.fw);
    for (i, s) in state.iter().enumerate() {
        let o = (t * n + i) * D;
        buf.h_int[o..o + D].copy_from_slice(&s.1);
    }
    Ok(())
}

//! Rollouts: many sim-host episode environments ([`Env`]: world, team belief, ground truth)
//! stepped in parallel (rayon), every robot acting through the runtime's own f32 reference
//! (sim-host's [`float_team_step`], the deployed two-phase team step), the team reward from
//! the runtime's `TeamBelief` (fed ground-truth detections of the humans some robot sees, as
//! the paper trains, or the team's own noisy ones), and preallocated per-world buffers shaped
//! `(steps, agents, …)`. The team reward is the config's weighted sum of the three tasks'
//! rewards ([`team_reward`]). Each episode's building and team size come from
//! [`crate::worlds::Worlds`]; with the wall shield on, the world executes the shield's choice
//! of each robot's sampled action ([`shielded`]) while the buffer keeps the sample and its
//! log-probability. A buffer holds one team size (episodes start at rollout boundaries), its
//! rows packed with that size ([`EnvBuf::agents`]).
//!
//! Seeds: the evaluation suites use seeds ≥ 10⁹ (`cisense_sim_host::eval`, `EVAL_SEED_MIN`);
//! training episodes use [`train_seed`] in [10⁸, 10⁹), validation [`val_seed`] 5·10⁷ + i, so
//! the three sets are disjoint.
use crate::config::{Credit, RewardDetections, RewardKind, TrainConfig};
use crate::error::{Result, TrainError};
use crate::model::ActorBatch;
use crate::params::CRITIC_HUM_IN;
use crate::worlds::Worlds;
use cisense_runtime::action::Action;
use cisense_runtime::belief::Task;
use cisense_runtime::config::MAX_HUMANS;
use cisense_runtime::metrics::StepErrors;
use cisense_runtime::policy::arch::{D, EGO_IN, HUM_IN, N_SPEEDS, N_TURNS};
use cisense_runtime::policy::features::{dequantised, ego_features, human_tokens, Norm};
use cisense_runtime::policy::float::{FloatLogits, FloatWeights, Store};
use cisense_runtime::policy::QLogits;
use cisense_runtime::shield::{Shield, State};
use cisense_runtime::{Frame, StepReward, TeamBelief};
use cisense_sim_host::episode::{Env, Sensing};
use cisense_sim_host::planners::marl::float_team_step;
use cisense_sim_host::planners::{Command, Planner};
use cisense_sim_host::scenario::rng::{substream, Rng};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::{Site, StepOutput};
use rand_core::RngCore;
use std::path::Path;
use std::sync::Arc;

/// First training episode seed.
pub const TRAIN_SEED_BASE: u64 = 100_000_000;
/// First validation episode seed.
pub const VAL_SEED_BASE: u64 = 50_000_000;
/// Evaluation seeds start here; training stays below.
pub use cisense_sim_host::eval::EVAL_SEED_MIN;

/// Seed of training episode `episode` of world slot `env` under master seed `seed`.
pub fn train_seed(seed: u64, env: usize, episode: u64, envs: usize) -> u64 {
    let k = (seed % 8) * 100_000_000 + episode * envs as u64 + env as u64;
    TRAIN_SEED_BASE + k % (EVAL_SEED_MIN - TRAIN_SEED_BASE)
}

/// The scenario a config trains on (robots — the largest of the range — and horizon
/// overridden) and the validation scenario (same, with the scenario's own horizon, and its own
/// team size when `robots` is a range).
pub fn scenarios(cfg: &TrainConfig, root: &Path) -> Result<(Scenario, Scenario)> {
    let mut s = match cfg.scenario_path(root) {
        Some(p) => Scenario::load(&p).map_err(TrainError::sim)?,
        None => Scenario::default(),
    };
    let own = s.robots.count;
    s.robots.count = cfg.robots.hi;
    let mut val = s.clone();
    if cfg.robots.lo != cfg.robots.hi {
        val.robots.count = own;
    }
    if cfg.horizon > 0 {
        s.episode.horizon = cfg.horizon;
    }
    let h = s.episode.horizon as usize;
    if h % cfg.rollout_steps != 0 {
        return Err(TrainError::Invalid(format!(
            "the horizon ({h}) must be a multiple of rollout_steps ({})",
            cfg.rollout_steps
        )));
    }
    Ok((s, val))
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
        age_scale: Norm::DEFAULT.age_scale,
    }
}

/// One robot's actor inputs at one step, exactly as the runtime computes them (the weights'
/// observation mode picks the human tokens from the frame and the team belief b(t−1), `prior`;
/// quantised at the door): the ego features into `ego` (`EGO_IN`), the human tokens into `hum`
/// (`MAX_HUMANS × HUM_IN`, in token order). Returns the token count.
pub fn fill_inputs<T: Store>(
    fw: &FloatWeights<T>,
    f: &Frame,
    prior: &TeamBelief,
    ego: &mut [f32],
    hum: &mut [f32],
) -> usize {
    ego.copy_from_slice(&dequantised(&ego_features(f, &fw.norm)));
    let mut rows = hum.chunks_exact_mut(HUM_IN);
    let mut k = 0usize;
    human_tokens(f, prior, fw.obs, &fw.norm, |x| {
        if let Some(row) = rows.next() {
            row.copy_from_slice(&dequantised(&x));
            k += 1;
        }
    });
    k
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
    /// Reward `[T, C]`: the team's (`C` = 1) or, with the `detections` credit, each robot's
    /// share of it (`C` = `agents`): see [`EnvBuf::columns`].
    pub reward: Vec<f32>,
    /// Episode ended after step t `[T]`.
    pub done: Vec<bool>,
    /// `(h_ego, h_int)` at each chunk start `[T / L, N, D]` each.
    pub h0_ego: Vec<f32>,
    /// See `h0_ego`.
    pub h0_int: Vec<f32>,
    /// Values (denormalised) `[T + 1, C]`.
    pub values: Vec<f32>,
    /// Advantages `[T, C]`.
    pub adv: Vec<f32>,
    /// Returns `[T, C]`.
    pub ret: Vec<f32>,
    /// Rewards, values, advantages and returns per robot (the `detections` credit), not per
    /// team-step.
    pub per_robot: bool,
    /// Undiscounted reward sums of the episodes that ended in this rollout.
    pub finished: Vec<f32>,
    /// Robots of this rollout's team: rows are `t · agents + i` (the buffer is allocated for
    /// the largest team).
    pub agents: usize,
    /// This rollout's undiscounted reward sum per task `[tracking, occupancy, flow]` (log).
    pub task_rewards: [f64; 3],
    /// Robot-steps of this rollout whose sampled action the shield replaced.
    pub shielded: u64,
}

impl EnvBuf {
    /// Preallocates for `t` steps, `n` agents, `m` humans, chunk length `l`, rewards and
    /// values per robot when `per_robot`.
    pub fn with_credit(t: usize, n: usize, m: usize, l: usize, per_robot: bool) -> EnvBuf {
        let c = if per_robot { n } else { 1 };
        EnvBuf {
            reward: vec![0.0; t * c],
            values: vec![0.0; (t + 1) * c],
            adv: vec![0.0; t * c],
            ret: vec![0.0; t * c],
            per_robot,
            ..EnvBuf::new(t, n, m, l)
        }
    }

    /// Reward and value columns per step: this rollout's robots with the `detections`
    /// credit, else 1 (the team).
    pub fn columns(&self) -> usize {
        if self.per_robot {
            self.agents
        } else {
            1
        }
    }

    /// The advantage robot `i` of step `t` is credited with.
    pub fn advantage(&self, t: usize, i: usize) -> f32 {
        let c = self.columns();
        self.adv[t * c + if self.per_robot { i } else { 0 }]
    }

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
            reward: vec![0.0; t],
            done: vec![false; t],
            h0_ego: vec![0.0; t / l * n * D],
            h0_int: vec![0.0; t / l * n * D],
            values: vec![0.0; t + 1],
            adv: vec![0.0; t],
            ret: vec![0.0; t],
            per_robot: false,
            finished: vec![],
            agents: n,
            task_rewards: [0.0; 3],
            shielded: 0,
        }
    }
}

/// One world slot: sim-host's episode environment (world, team belief, ground truth) and
/// what the trainer keeps beside it — the team's recurrent states, the episode counter, the
/// running reward sum and the warm start's teacher.
pub struct Slot {
    /// Slot index.
    pub index: usize,
    /// The episode environment (the belief fed as the config's `reward_detections` says).
    pub env: Env,
    /// `(h_ego, h_int)` per robot.
    pub state: Vec<([f32; D], [f32; D])>,
    /// Episodes started in this slot.
    pub episode: u64,
    /// Reward sum of the running episode.
    pub ep_reward: f32,
    /// The warm start's teacher, if the run has one ([`crate::warmstart::teacher`]).
    pub teacher: Option<Box<dyn Planner>>,
    /// The wall shield of the episode's building, when the run trains behind it.
    pub shield: Option<Arc<Shield>>,
}

impl From<RewardDetections> for Sensing {
    fn from(d: RewardDetections) -> Sensing {
        match d {
            RewardDetections::Truth => Sensing::Truth,
            RewardDetections::Team => Sensing::Team,
        }
    }
}

impl Slot {
    /// Slot `index` at episode `episode` with the given episode seed.
    pub fn new(
        index: usize,
        scenario: &Scenario,
        site: &Arc<Site>,
        seed: u64,
        episode: u64,
        sensing: RewardDetections,
        teacher: Option<Box<dyn Planner>>,
    ) -> Result<Slot> {
        let cameras = cisense_sim_host::planners::fc::scenario_cameras(scenario, &site.map);
        let env = Env::new(scenario, site.clone(), seed, cameras, sensing.into())
            .map_err(TrainError::sim)?;
        Ok(Slot::from_env(index, env, episode, None, teacher))
    }

    /// Slot `index` at episode `episode` of `env` (behind `shield` when given).
    pub fn from_env(
        index: usize,
        env: Env,
        episode: u64,
        shield: Option<Arc<Shield>>,
        teacher: Option<Box<dyn Planner>>,
    ) -> Slot {
        let mut slot = Slot {
            index,
            env,
            state: vec![],
            episode,
            ep_reward: 0.0,
            teacher,
            shield,
        };
        slot.start_episode();
        slot
    }

    /// Robots of the running episode's team.
    pub fn agents(&self) -> usize {
        self.env.world().scenario().robots.count
    }

    fn start_episode(&mut self) {
        self.state = vec![([0.0; D], [0.0; D]); self.agents()];
        self.ep_reward = 0.0;
        if let Some(p) = self.teacher.as_mut() {
            p.reset(&self.env.episode_context());
        }
    }

    /// The next episode: what `worlds` draws for this slot's next episode index.
    pub fn next_episode(&mut self, worlds: &Worlds) -> Result<()> {
        let d = worlds.draw(self.index, self.episode + 1);
        self.env = worlds.env(&d, self.env.sensing())?;
        self.shield = worlds.shield(&d);
        self.episode += 1;
        self.start_episode();
        Ok(())
    }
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

/// The teacher's command as a discrete action (the WS-D teacher only ever gives discrete
/// ones; anything else labels "stop").
fn label_of(c: &Command) -> Action {
    match c {
        Command::Discrete(a) => *a,
        Command::Continuous { .. } => Action::STILL,
    }
}

/// The executed action of a robot behind the wall shield: its sampled action `a` when that is
/// safe, else the shield's choice on its logits — the most likely safe action, else stop
/// (`Shield::choose`, ranking the f32 logits on the quantised heads' 2⁻¹² grid as the robot
/// and `cisense eval`'s `marl-float` do). At the greedy action this is exactly the deployed
/// `Shield::choose`.
pub fn shielded(sh: &Shield, f: &Frame, l: &FloatLogits, a: Action) -> Action {
    if sh.safe(State::of(f), a) {
        return a;
    }
    let q = |v: &f32| (v * 4096.0).round() as i32;
    sh.choose(
        f,
        &QLogits {
            speed: l.speed.each_ref().map(q),
            turn: l.turn.each_ref().map(q),
        },
    )
}

/// The team's reward of one step: `Σ w_k r_k` over the three tasks (the config's
/// `task_weights`), from the active improvement or from minus the step's errors.
pub fn team_reward(kind: RewardKind, w: &[f32; 3], r: &StepReward, e: &StepErrors) -> [f32; 3] {
    match kind {
        RewardKind::Improvement => [
            w[0] * r.get(Task::Tracking),
            w[1] * r.get(Task::Occupancy),
            w[2] * r.get(Task::Flow),
        ],
        RewardKind::Error => [
            -w[0] * e.tracking as f32,
            -w[1] * e.occupancy as f32,
            -w[2] * e.flow as f32,
        ],
    }
}

/// Each robot's share of one step's team reward `rk` (per task, weighted), into `out` (one
/// entry per robot, summing to the team's reward up to rounding): the `detections` credit.
///
/// A human some sensor saw this step earns its tracking improvement (the L1 move of its
/// estimate, `before` → `belief`) and, if its estimate changed zone, one unit of zone change;
/// each is split evenly among the sensors that saw it (`seen_by`: bit `i` robot `i`, then the
/// fixed cameras, whose shares no robot receives). The tracking reward is divided in
/// proportion to the tracking earned, occupancy and flow in proportion to the zone changes
/// (they change only when an estimate changes zone, or — flow — when a transition record ages
/// out). A task's reward no sensor earned (nothing moved, or a clip left it unattributed) is
/// split evenly among the robots: the same for every robot, it carries no credit.
pub fn credit_shares(
    before: &[[f32; 2]],
    belief: &TeamBelief,
    seen_by: &[u128],
    rk: [f32; 3],
    out: &mut [f32],
) {
    let n = out.len();
    let mut track = [0.0f32; cisense_runtime::config::MAX_ROBOTS];
    let mut zone = [0.0f32; cisense_runtime::config::MAX_ROBOTS];
    let (mut track_all, mut zone_all) = (0.0f32, 0.0f32);
    let zones = belief.zone_map();
    for ((b, a), bits) in before.iter().zip(belief.positions()).zip(seen_by) {
        if *bits == 0 {
            continue;
        }
        let sensors = bits.count_ones() as f32;
        let dt = (a[0] - b[0]).abs() + (a[1] - b[1]).abs();
        let dz = if zones.zone_of(a[0], a[1]) != zones.zone_of(b[0], b[1]) {
            1.0
        } else {
            0.0
        };
        track_all += dt;
        zone_all += dz;
        for i in (0..n.min(track.len())).filter(|i| bits >> i & 1 == 1) {
            track[i] += dt / sensors;
            zone[i] += dz / sensors;
        }
    }
    let even = 1.0 / n.max(1) as f32;
    let share = |r: f32, mine: f32, all: f32| {
        if all > 0.0 {
            r * mine / all
        } else {
            r * even
        }
    };
    for (i, o) in out.iter_mut().enumerate() {
        let (t, z) = (
            track.get(i).copied().unwrap_or(0.0),
            zone.get(i).copied().unwrap_or(0.0),
        );
        *o = share(rk[0], t, track_all) + share(rk[1] + rk[2], z, zone_all);
    }
}

/// What the trainer hands a rollout.
pub struct RolloutCtx<'a, T> {
    /// Actor weights.
    pub fw: &'a FloatWeights<T>,
    /// The buildings and the per-episode draw.
    pub worlds: &'a Worlds,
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
    /// Which reward.
    pub reward: RewardKind,
    /// Whose reward each robot is credited with.
    pub credit: Credit,
    /// Its task weights `[tracking, occupancy, flow]`.
    pub task_weights: [f32; 3],
    /// Probability that a robot executes the teacher's action instead of its sample (DAgger's
    /// β; 0 draws no coin).
    pub teacher_beta: f32,
    /// Run the teacher on every step and store its actions as labels.
    pub labels: bool,
}

/// Steps one slot for a whole rollout, filling its buffer.
pub fn rollout_env<T: Store>(
    cx: &RolloutCtx<'_, T>,
    env: &mut Slot,
    buf: &mut EnvBuf,
) -> Result<()> {
    let n = env.agents();
    let m = env.env.world().scenario().humans.count;
    let norm = cx.fw.norm;
    let horizon = env.env.horizon();
    let mut rng = substream(
        cx.seed ^ cx.update.wrapping_mul(0x9E37_79B9),
        "train.act",
        env.index as u64,
    );
    let mut commands = vec![Command::STILL; n];
    let mut expert_cmd = vec![Command::STILL; n];
    buf.finished.clear();
    buf.agents = n;
    buf.per_robot = cx.credit == Credit::Detections;
    let mut before: Vec<[f32; 2]> = Vec::with_capacity(m);
    buf.task_rewards = [0.0; 3];
    buf.shielded = 0;
    for t in 0..cx.steps {
        if t % cx.chunk == 0 {
            let c = t / cx.chunk;
            for (i, (he, hi)) in env.state.iter().enumerate() {
                let o = (c * n + i) * D;
                buf.h0_ego[o..o + D].copy_from_slice(he);
                buf.h0_int[o..o + D].copy_from_slice(hi);
            }
        }
        let out = env.env.output();
        // Features exactly as the runtime computes them (quantised at the door).
        let prior = env.env.prior();
        for (i, f) in out.frames.iter().enumerate() {
            let row = t * n + i;
            let base = row * MAX_HUMANS * HUM_IN;
            buf.counts[row] = fill_inputs(
                cx.fw,
                f,
                prior,
                &mut buf.ego[row * EGO_IN..(row + 1) * EGO_IN],
                &mut buf.hum[base..base + MAX_HUMANS * HUM_IN],
            ) as u8;
        }
        critic_humans(
            out,
            env.env.reward_belief(),
            &norm,
            &mut buf.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN],
        );
        let (state, logits) = float_team_step(cx.fw, &env.state, &out.frames, prior);
        let teach = cx.labels || cx.teacher_beta > 0.0;
        if teach {
            if let Some(p) = env.teacher.as_mut() {
                expert_cmd.fill(Command::STILL);
                p.act(&env.env.observation(), &mut expert_cmd);
            }
        }
        for (i, l) in logits.iter().enumerate() {
            let row = t * n + i;
            let label = label_of(&expert_cmd[i]);
            buf.label_speed[row] = label.speed_index();
            buf.label_turn[row] = label.turn_index();
            // The student's sample, then DAgger's coin (β): the teacher's action instead.
            let (s, a) = sample(&l.speed, &mut rng);
            let (t_, b) = sample(&l.turn, &mut rng);
            let coin = cx.teacher_beta > 0.0
                && ((rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32) < cx.teacher_beta;
            let (s, t_, lp) = if coin {
                let (s, t_) = (label.speed_index(), label.turn_index());
                (s, t_, logp_of(&l.speed, s) + logp_of(&l.turn, t_))
            } else {
                (s, t_, a + b)
            };
            buf.act_speed[row] = s;
            buf.act_turn[row] = t_;
            buf.logp[row] = lp;
            let k = N_SPEEDS + N_TURNS;
            buf.logits[row * k..row * k + N_SPEEDS].copy_from_slice(&l.speed);
            buf.logits[row * k + N_SPEEDS..(row + 1) * k].copy_from_slice(&l.turn);
            let a = Action::new(s, t_).unwrap_or(Action::STILL);
            let a = match &env.shield {
                Some(sh) => shielded(sh, &out.frames[i], l, a),
                None => a,
            };
            buf.shielded += u64::from(a != Action::new(s, t_).unwrap_or(Action::STILL));
            commands[i] = Command::Discrete(a);
            let o = row * D;
            buf.h_int[o..o + D].copy_from_slice(&state[i].1);
        }
        env.state = state;
        if buf.per_robot {
            before.clear();
            before.extend_from_slice(env.env.reward_belief().positions());
        }
        env.env.step(&commands).map_err(TrainError::sim)?;
        let rk = team_reward(
            cx.reward,
            &cx.task_weights,
            &env.env.reward(),
            &env.env.errors(),
        );
        for (a, v) in buf.task_rewards.iter_mut().zip(rk) {
            *a += f64::from(v);
        }
        let r = rk[0] + rk[1] + rk[2];
        env.ep_reward += r;
        if buf.per_robot {
            credit_shares(
                &before,
                env.env.reward_belief(),
                &env.env.output().truth.seen_by,
                rk,
                &mut buf.reward[t * n..(t + 1) * n],
            );
        } else {
            buf.reward[t] = r;
        }
        let done = env.env.step_index() >= horizon;
        buf.done[t] = done;
        if done {
            buf.finished.push(env.ep_reward);
            env.next_episode(cx.worlds)?;
            if t + 1 < cx.steps && env.agents() != n {
                return Err(TrainError::Invalid(
                    "the team size changed inside a rollout (rollout_steps must divide the horizon)"
                        .into(),
                ));
            }
        }
    }
    // Bootstrap inputs at T (state not committed).
    let t = cx.steps;
    let out = env.env.output();
    critic_humans(
        out,
        env.env.reward_belief(),
        &norm,
        &mut buf.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN],
    );
    // After an episode's end the bootstrap value is unused (GAE's `done`), and the next
    // episode's team may differ in size: its row stays zero.
    if buf.done[t - 1] {
        buf.h_int[t * n * D..(t + 1) * n * D].fill(0.0);
    } else {
        let (state, _) = float_team_step(cx.fw, &env.state, &out.frames, env.env.prior());
        for (i, s) in state.iter().enumerate() {
            let o = (t * n + i) * D;
            buf.h_int[o..o + D].copy_from_slice(&s.1);
        }
    }
    Ok(())
}

/// The actor's minibatch of chunks `sel` (`(world, chunk)` pairs), step-major rows, teams
/// padded to the batch's largest (padding robots have zero inputs and states, and are masked
/// out of team attention and every loss: [`ActorBatch::live`]), human tokens padded to the
/// batch's longest set.
pub fn actor_batch(bufs: &[EnvBuf], sel: &[(usize, usize)], l: usize) -> ActorBatch {
    let b_len = sel.len();
    let n = sel.iter().map(|&(e, _)| bufs[e].agents).max().unwrap_or(1);
    let rows = l * b_len * n;
    let hmax = sel
        .iter()
        .flat_map(|&(e, c)| {
            let k = bufs[e].agents;
            bufs[e].counts[c * l * k..(c + 1) * l * k].iter().copied()
        })
        .max()
        .unwrap_or(0) as usize;
    let mut ab = ActorBatch {
        steps: l,
        chunks: b_len,
        agents: n,
        hmax,
        ego: vec![0.0; rows * EGO_IN],
        hum: vec![0.0; rows * hmax * HUM_IN],
        counts: vec![0; rows],
        h0_ego: vec![0.0; b_len * n * D],
        h0_int: vec![0.0; b_len * n * D],
        live: sel.iter().map(|&(e, _)| bufs[e].agents as u8).collect(),
    };
    for (bi, &(e, c)) in sel.iter().enumerate() {
        let b = &bufs[e];
        let k = b.agents;
        let (src, dst) = (c * k * D, bi * n * D);
        ab.h0_ego[dst..dst + k * D].copy_from_slice(&b.h0_ego[src..src + k * D]);
        ab.h0_int[dst..dst + k * D].copy_from_slice(&b.h0_int[src..src + k * D]);
    }
    for tau in 0..l {
        for (bi, &(e, c)) in sel.iter().enumerate() {
            let b = &bufs[e];
            let t = c * l + tau;
            for i in 0..b.agents {
                let row = t * b.agents + i;
                let out_row = (tau * b_len + bi) * n + i;
                ab.ego[out_row * EGO_IN..(out_row + 1) * EGO_IN]
                    .copy_from_slice(&b.ego[row * EGO_IN..(row + 1) * EGO_IN]);
                let k = usize::from(b.counts[row]);
                let src = row * MAX_HUMANS * HUM_IN;
                let dst = out_row * hmax * HUM_IN;
                ab.hum[dst..dst + k * HUM_IN].copy_from_slice(&b.hum[src..src + k * HUM_IN]);
                ab.counts[out_row] = b.counts[row];
            }
        }
    }
    ab
}

#[cfg(test)]
mod tests {
    use super::*;
    use cisense_runtime::zone::{ZoneMap, ZoneRect};
    use cisense_runtime::{BeliefConfig, Detection};

    fn det(id: u16, x: f32, y: f32) -> Detection {
        Detection {
            id,
            x,
            y,
            heading: 0.0,
            speed: 0.0,
        }
    }

    /// Hand-worked: human 0 seen by robots 0 and 1 moves 2 m inside its zone, human 1 seen by
    /// robot 2 and a fixed camera (bit 3) moves 1 m into the other zone, human 2 is not seen.
    #[test]
    fn credit_shares_split_the_team_reward_by_detections() {
        let rect = |x0: f32, zone: u8| ZoneRect {
            x0,
            y0: 0.0,
            x1: x0 + 10.0,
            y1: 10.0,
            zone,
        };
        let zones = ZoneMap::new(2, &[rect(0.0, 0), rect(10.0, 1)]).unwrap();
        let mut b: TeamBelief = TeamBelief::new(
            BeliefConfig::default(),
            zones,
            &[[2.0, 2.0], [9.5, 5.0], [15.0, 5.0]],
        )
        .unwrap();
        let before = b.positions().to_vec();
        let r = b.update(1, &[det(0, 3.0, 3.0), det(1, 10.5, 5.0)]).unwrap();
        assert_eq!((r.tracking, r.occupancy), (3.0, 2.0));
        let seen_by = [0b0011u128, 0b1100, 0];
        let mut out = [0.0f32; 3];
        // Tracking: 3 m earned, 2 m by human 0 (1 each to robots 0, 1), 1 m by human 1 (½ to
        // robot 2, ½ to the camera). Zone change only by human 1: ½ of it robot 2's.
        credit_shares(&before, &b, &seen_by, [3.0, 10.0, 4.0], &mut out);
        assert_eq!(out, [1.0, 1.0, 0.5 + 7.0]);
        // Nothing moved: the rewards are split evenly.
        credit_shares(b.positions(), &b, &seen_by, [3.0, 0.0, 3.0], &mut out);
        assert_eq!(out, [2.0; 3]);
    }
}

//! The one configuration struct of a training run (CleanRL style: every field documented,
//! every field in the TOML file `weights/configs/*.toml`; a missing key takes its default).
use cisense_runtime::belief::Task;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Planners `bc_planner` may name.
pub const TEACHERS: &[&str] = &[
    "ws", "wsd", "wsdc", "wsdci", "wsdco", "wsdcn", "random", "still",
];

/// What the team is rewarded with each step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardKind {
    /// The paper's active-improvement reward of `task` (the runtime `TeamBelief`'s
    /// `StepReward`: how much the belief's task measure changed this step).
    #[default]
    Improvement,
    /// Minus this step's `task` error of the belief against ground truth (the runtime's
    /// `metrics::GroundTruth::errors`, exactly what the evaluation averages): a lever, not the
    /// paper's reward — it rewards the metric itself where active improvement also pays for
    /// watching people who are in view already.
    Error,
}

/// Which detections feed the training belief (the reward's, and the critic's estimates).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardDetections {
    /// Exact positions of every human some robot sees (the paper: the reward is computed from
    /// ground-truth detections during training).
    #[default]
    Truth,
    /// The team's own noisy detections, the ones a robot and `cisense eval` feed the belief:
    /// with `reward = "error"` the episode's reward sum is then minus `horizon ×` the
    /// evaluated mean error. A lever, not the paper's setup.
    Team,
}

/// Everything a training run depends on. Two runs with the same config (and code) produce the
/// same log and the same weights, bit for bit, whatever the thread count of the rollout pool.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Run name (log titles).
    pub name: String,
    /// Master seed: parameter init, minibatch shuffles, action sampling. Episode seeds derive
    /// from it too, in the training range (see [`crate::rollout::train_seed`]).
    pub seed: u64,
    /// Scenario TOML (relative to the workspace root or absolute); empty = the built-in
    /// default (the paper's setup, `scenarios/default.toml`).
    pub scenario: String,
    /// Robots per team during training (the scenario's `robots.count` is overridden).
    pub robots: usize,
    /// Humans per world (the scenario's `humans.count` is overridden; 0 = keep the scenario's).
    pub humans: usize,
    /// Episode length in steps during training (0 = the scenario's horizon). Must be a
    /// multiple of `chunk_len`, and a multiple of `rollout_steps`.
    pub horizon: u32,
    /// The task whose active-improvement reward is optimised.
    pub task: Task,
    /// Which reward (`improvement`, the paper's, or `error`, minus the task's error).
    pub reward: RewardKind,
    /// Which detections feed the training belief (`truth`, the paper's, or `team`).
    pub reward_detections: RewardDetections,
    /// Multiplier on the reward before GAE (the value normaliser makes this mostly cosmetic).
    pub reward_scale: f32,
    /// Parallel worlds stepped per rollout (rayon).
    pub num_envs: usize,
    /// Steps per world per rollout (a multiple of `chunk_len` dividing the horizon).
    pub rollout_steps: usize,
    /// Length of a recurrent training chunk (hidden states stored at chunk starts).
    pub chunk_len: usize,
    /// Optimisation epochs over each rollout.
    pub epochs: usize,
    /// Minibatches per epoch (chunks are split evenly among them).
    pub minibatches: usize,
    /// Adam learning rate (actor and critic).
    pub lr: f64,
    /// Adam β₁.
    pub adam_beta1: f64,
    /// Adam β₂.
    pub adam_beta2: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// PPO ratio clip ε.
    pub clip: f32,
    /// Value-loss clip (on normalised values), as the reference's `clip_param`.
    pub value_clip: f32,
    /// Value-loss coefficient.
    pub value_coef: f32,
    /// Entropy coefficient of the speed head.
    pub ent_speed: f32,
    /// Entropy coefficient of the turn head.
    pub ent_turn: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Normalise value targets with a running mean/variance (reference `ValueNorm`).
    pub value_norm: bool,
    /// Normalise advantages per rollout.
    pub adv_norm: bool,
    /// Total environment steps (world steps; robot-steps are `robots ×` this).
    pub total_steps: u64,
    /// Behaviour-cloning warm start: updates in which the actor imitates this planner
    /// (`ws`), actions taken by the planner, before MAPPO takes over. 0 = none.
    pub bc_updates: u64,
    /// The planner imitated during the BC warm start: `ws` (continuous commands rounded to the
    /// nearest discrete action), `wsd` (WS with a discrete-action follower that re-routes
    /// from wherever the robot is, so it can label the student's own states) or `wsdc` (`wsd`
    /// with coordinated waypoint selection: rooms split among robots, stalest likely room
    /// first) or `wsdci` (`wsdc` whose goals follow the student's intent: a robot off its
    /// track gets a new goal, preferring rooms ahead of its heading — labels that agree with
    /// where the student is going instead of pulling it back to the teacher's old goal) or
    /// `wsdco` (`wsdci` preferring rooms ahead only for a robot off its track; at a reached
    /// goal the coordinated rule alone picks the next room, so driving itself it is WS-DC) or
    /// `wsdcn` (`wsdco` going to each room's goal point nearest by route instead of a random
    /// one: the goal is a function of where the robot is, which the student can learn).
    pub bc_planner: String,
    /// DAgger during the BC warm start: at update `u` each robot's executed action is the
    /// teacher's with probability β = max(0, 1 − u / bc_beta_updates), the student's sampled
    /// action otherwise; the labels are always the teacher's action in the visited state.
    /// 0 = the teacher always drives (plain behaviour cloning).
    pub bc_beta_updates: u64,
    /// After the warm start, an imitation term `coef × NLL(teacher action)` on the student's
    /// own states is added to the MAPPO loss (it keeps the fine-tuned policy near the
    /// teacher while the critic and advantages settle). 0 = none.
    pub bc_aux_coef: f32,
    /// Updates over which `bc_aux_coef` decays linearly to 0 after the warm start.
    pub bc_aux_updates: u64,
    /// After the warm start, this many MAPPO updates step only the critic (value pre-training
    /// on the student's own rollouts, so the first policy steps use a fitted baseline).
    pub actor_freeze_updates: u64,
    /// Auxiliary memory target (training only; nothing of it is exported): a linear read-out
    /// of every robot's `h_int` is regressed (MSE over the map's zone bins, times this
    /// coefficient) onto two ground-truth maps per step — each bin's time since any robot
    /// stood in it, and the staleness of the team belief about the humans truly in it (see
    /// `rollout::memory_target`). It asks the recurrent state to carry *where the team has not
    /// looked lately*, the thing an imitating student otherwise has no signal to remember.
    /// 0 = off.
    pub aux_memory_coef: f32,
    /// DAgger data aggregation: a behaviour-cloning update trains on its own rollout and those
    /// of the previous updates of its block (blocks of `bc_window` updates; the window empties
    /// at each block start, and checkpoints are written only between blocks, so a resumed run
    /// is still exact). Each update keeps `epochs × minibatches` gradient steps of the usual
    /// minibatch size, drawn from the whole window, so the cost per update does not grow; the
    /// policy is fitted to states of several recent students instead of the latest one only.
    /// 1 = no aggregation (plain DAgger); MAPPO updates always use their own rollout.
    pub bc_window: usize,
    /// DAgger: the student drives its rollouts with its greedy action (what `cisense eval` and
    /// a robot execute) instead of a sample at temperature 1, so the states it is labelled in
    /// are the ones it visits when deployed. false = sample (the earlier runs).
    pub bc_greedy_student: bool,
    /// Step only the actor's two heads (speed and turn, weights and biases); the trunk — the
    /// encoders, attention and both GRUs — stays as it is. Meant for MAPPO after a warm
    /// start: a state-dependent calibration of the action choice in 390 parameters instead of
    /// a step in all of them.
    pub actor_heads_only: bool,
    /// Validation episodes (fixed seeds, greedy float policy) per evaluation.
    pub val_episodes: usize,
    /// Evaluate on the validation set every this many updates (and at the last).
    pub val_every: u64,
    /// Write a checkpoint at the first episode boundary after this many seconds.
    pub checkpoint_secs: u64,
    /// Rollout threads (0 = rayon's default).
    pub rollout_threads: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            name: "marl-n5".into(),
            seed: 1,
            scenario: String::new(),
            robots: 5,
            humans: 0,
            horizon: 0,
            task: Task::Tracking,
            reward: RewardKind::Improvement,
            reward_detections: RewardDetections::Truth,
            reward_scale: 1.0,
            num_envs: 8,
            rollout_steps: 500,
            chunk_len: 50,
            epochs: 4,
            minibatches: 4,
            lr: 3e-4,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            value_clip: 0.2,
            value_coef: 0.5,
            ent_speed: 0.01,
            ent_turn: 0.001,
            max_grad_norm: 0.5,
            value_norm: true,
            adv_norm: true,
            total_steps: 2_000_000,
            bc_updates: 0,
            bc_planner: "ws".into(),
            bc_beta_updates: 0,
            bc_aux_coef: 0.0,
            bc_aux_updates: 0,
            actor_freeze_updates: 0,
            aux_memory_coef: 0.0,
            bc_window: 1,
            bc_greedy_student: false,
            actor_heads_only: false,
            val_episodes: 4,
            val_every: 5,
            checkpoint_secs: 300,
            rollout_threads: 0,
        }
    }
}

impl TrainConfig {
    /// Reads a TOML config.
    pub fn load(path: &Path) -> Result<TrainConfig, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let c: TrainConfig =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        c.validate()?;
        Ok(c)
    }

    /// The config as TOML (written next to every run).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks the shape constraints between fields.
    pub fn validate(&self) -> Result<(), String> {
        let chk = |ok: bool, m: &str| if ok { Ok(()) } else { Err(m.to_string()) };
        chk(
            self.robots >= 1 && self.robots <= cisense_runtime::config::MAX_ROBOTS,
            "robots out of range",
        )?;
        chk(self.num_envs >= 1, "num_envs must be ≥ 1")?;
        chk(self.chunk_len >= 1, "chunk_len must be ≥ 1")?;
        chk(
            self.rollout_steps >= self.chunk_len && self.rollout_steps % self.chunk_len == 0,
            "rollout_steps must be a multiple of chunk_len",
        )?;
        chk(
            self.epochs >= 1 && self.minibatches >= 1,
            "epochs and minibatches must be ≥ 1",
        )?;
        let chunks = self.num_envs * self.rollout_steps / self.chunk_len;
        chk(self.minibatches <= chunks, "more minibatches than chunks")?;
        let teaches = self.bc_updates > 0 || self.bc_aux_coef > 0.0;
        chk(
            !teaches || TEACHERS.contains(&self.bc_planner.as_str()),
            "bc_planner must be one of ws, wsd, wsdc, wsdci, wsdco, wsdcn, random, still",
        )?;
        chk(
            self.bc_aux_coef.is_finite() && self.bc_aux_coef >= 0.0,
            "bc_aux_coef must be ≥ 0",
        )?;
        chk(
            self.bc_window >= 1 && self.bc_window <= 64,
            "bc_window must be in 1..=64",
        )?;
        chk(
            self.aux_memory_coef.is_finite() && self.aux_memory_coef >= 0.0,
            "aux_memory_coef must be ≥ 0",
        )?;
        Ok(())
    }

    /// Resolves the scenario path against `root` (the workspace root).
    pub fn scenario_path(&self, root: &Path) -> Option<PathBuf> {
        if self.scenario.is_empty() {
            None
        } else {
            let p = PathBuf::from(&self.scenario);
            Some(if p.is_absolute() { p } else { root.join(p) })
        }
    }
}

//! The one configuration struct of a training run (CleanRL style: every field documented,
//! every field in the TOML file `weights/configs/*.toml`; a missing key takes its default).
//!
//! Every field is one a committed run of the shipped policy's recipe sets or needs
//! (`weights/runs/*/config.toml`). Keys of levers that were tried and removed are listed in
//! [`RETIRED`]: a checkpoint written before their removal still loads when it used them at the
//! value the code now hard-wires, and is refused otherwise.
use crate::error::{Result, TrainError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What the team is rewarded with each step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardKind {
    /// The paper's active-improvement reward (the runtime `TeamBelief`'s `StepReward`: how
    /// much each task's estimate improved this step), the tasks combined by `task_weights`
    /// (tracking only in the shipped runs). The DAgger run `marl-n5-wsdci` and
    /// `marl-scratch` train with it.
    #[default]
    Improvement,
    /// Minus this step's errors of the team belief against ground truth (the runtime's
    /// `metrics::GroundTruth::errors`, exactly what the evaluation averages). Not the paper's
    /// reward: it rewards the metric itself where active improvement also pays for watching
    /// people who are in view already. The MAPPO leg `marl-n5-mappo` trains with it.
    Error,
}

/// The observation mode of the trained policy (`cisense_runtime::policy::arch::Obs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsConfig {
    /// Human tokens from the team belief (`Obs::Belief`).
    #[default]
    Belief,
    /// The paper's: tokens of this frame's detections only (`Obs::Paper`).
    Paper,
}

impl From<ObsConfig> for cisense_runtime::policy::arch::Obs {
    fn from(o: ObsConfig) -> Self {
        match o {
            ObsConfig::Belief => Self::Belief,
            ObsConfig::Paper => Self::Paper,
        }
    }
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
    /// evaluated mean error (the MAPPO leg `marl-n5-mappo`). Not the paper's setup.
    Team,
}

/// Whose reward each robot's advantage is computed from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Credit {
    /// The paper's MAPPO: every robot is credited with the team's reward, against one
    /// centralised value per team-step.
    #[default]
    Team,
    /// Each robot is credited with the share of the team's reward its own detections earned
    /// ([`crate::rollout::credit_shares`]: a human's tracking improvement, and its estimate's
    /// change of zone for occupancy and flow, split evenly among the sensors that saw it;
    /// what no robot earned is split evenly), against a value per robot (the centralised
    /// critic also reads that robot's own token). The robots' rewards sum to the team's.
    /// Needs `reward = "improvement"`.
    Detections,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Credit {
    fn is_team(&self) -> bool {
        *self == Credit::Team
    }
}

/// Everything a training run depends on. Two runs with the same config (and code) produce the
/// same log and the same weights, bit for bit, whatever the thread count of the rollout pool.
///
/// Fixed in code, as CleanRL fixes them: Adam's β = (0.9, 0.999) and ε = 1e-5, value normalisation and per-rollout advantage
/// normalisation (always on), the value-loss clip (= `clip`), the warm start's teacher (WS-DC
/// following the student's intent, `sim-host/src/planners/wsd.rs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Run name (log titles; `cisense-train train` writes to `weights/runs/<name>`).
    pub name: String,
    /// Master seed: parameter init, minibatch shuffles, action sampling. Episode seeds derive
    /// from it too, in the training range (see [`crate::rollout::train_seed`]).
    pub seed: u64,
    /// Scenario TOML (relative to the workspace root or absolute); empty = the built-in
    /// default (the paper's setup, `scenarios/default.toml`). Its `[fixed_cameras]` stand
    /// beside the robots in every training world (the hybrid F+M mixes).
    pub scenario: String,
    /// Start this run from another run's `checkpoint.bin` (relative to the workspace root or
    /// absolute): its actor, critic and value normaliser, with a fresh optimiser at update 0
    /// (the hybrid mixes are fine-tuned from the n = 5 policy so). Empty = a seeded init.
    /// Read once, when the run starts; a resumed run continues from its own checkpoint.
    pub init_from: String,
    /// Robots per team during training (the scenario's `robots.count` is overridden): one
    /// number, or an inclusive range `[lo, hi]` from which each episode of each world draws its
    /// team size (uniformly, from the run's seed: [`crate::worlds::Worlds::draw`]), so that one
    /// policy learns every team size it will be deployed at. With a range, validation runs the
    /// scenario's own `robots.count` (the evaluation's team size).
    pub robots: Span<usize>,
    /// Buildings: an inclusive range `[lo, hi]` of map seeds from which each episode draws
    /// its building (the sites are generated once and shared); absent = the scenario's own
    /// `map.seed`. Keep it disjoint from the evaluation's map seeds (1 for the main suite,
    /// 2 and 3 for the unseen-building check) so evaluation measures transfer; the main
    /// suite's map joins the mix only through `own_map_share`. Validation always runs the
    /// scenario's own map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map_seeds: Option<Span<u64>>,
    /// With `map_seeds`: the share of episodes drawn on the scenario's *own* map (the
    /// deployment building, the main suite's map 1), the rest uniformly from the range — so a
    /// policy can be fitted to the building it is deployed in while the range keeps it general.
    /// The evaluation's map seeds 2 and 3 must stay outside the range for the unseen-building
    /// check to mean transfer. 0 (the default) draws only from the range.
    #[serde(skip_serializing_if = "is_zero")]
    pub own_map_share: f64,
    /// The wall shield inside the training environment, exactly as on the robot
    /// (`cisense_runtime::shield`, what `cisense eval`'s `marl` runs): the policy samples an
    /// action and is credited with that action's log-probability; the world executes the
    /// shield's choice (the sample if it is safe, else the most likely safe action, else
    /// stop). Validation then runs the shielded greedy policy. Training and deployment see the
    /// same dynamics.
    pub shield: bool,
    /// Weights of the three tasks' rewards `[tracking, occupancy, flow]`; the team's reward is
    /// `Σ w_k r_k` (the paper's weighted sum). Units: the tracking reward is metres of L1
    /// change of the estimated positions per step (clipped at the scenario's
    /// `r_max_tracking`, 20 m), occupancy and flow are counts per step (clipped at 4), so a
    /// weight on occupancy or flow is metres per count — what one count of belief change is
    /// worth against a metre of position correction. With `reward = "error"` the same weights
    /// combine minus the three errors (m, counts, counts).
    pub task_weights: [f32; 3],
    /// The policy's human tokens: `belief` (one per human of the team belief b(t−1), this
    /// frame's detections overriding — the shipped design of issue 19) or `paper` (this frame's
    /// detections only: the paper's observation, the `marl-paper` ablation). Stored in the
    /// exported blob; fixed on resume.
    pub obs: ObsConfig,
    /// Episode length in steps during training (0 = the scenario's horizon). Must be a
    /// multiple of `chunk_len`, and a multiple of `rollout_steps`. Validation always runs the
    /// scenario's own horizon.
    pub horizon: u32,
    /// Which reward (`improvement`, the paper's, or `error`, minus the errors), its tasks
    /// weighted by `task_weights`.
    pub reward: RewardKind,
    /// Which detections feed the training belief (`truth`, the paper's, or `team`).
    pub reward_detections: RewardDetections,
    /// Whose reward a robot's advantage is computed from: `team` (the paper's) or
    /// `detections` (its own share; see [`Credit`]). Fixed on resume.
    #[serde(skip_serializing_if = "Credit::is_team")]
    pub credit: Credit,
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
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// PPO ratio clip ε; also the value-loss clip (on normalised values), as the reference's
    /// `clip_param`.
    pub clip: f32,
    /// Value-loss coefficient.
    pub value_coef: f32,
    /// Entropy coefficient of the speed head.
    pub ent_speed: f32,
    /// Entropy coefficient of the turn head.
    pub ent_turn: f32,
    /// Global gradient-norm clip (actor and critic separately).
    pub max_grad_norm: f32,
    /// Total environment steps (world steps; robot-steps are `robots ×` this).
    pub total_steps: u64,
    /// Warm start: the first `bc_updates` updates are behaviour cloning of the teacher
    /// (cross-entropy to its discrete action in every visited state; the critic trains as
    /// usual), then MAPPO takes over. 0 = none. See [`crate::warmstart`].
    pub bc_updates: u64,
    /// DAgger during the warm start: at update `u` each robot's executed action is the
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
    /// Validation episodes (fixed seeds, greedy float policy) per evaluation.
    pub val_episodes: usize,
    /// Evaluate on the validation set every this many updates (and at the last).
    pub val_every: u64,
    /// Write a checkpoint at the first episode boundary after this many seconds.
    pub checkpoint_secs: u64,
    /// Rollout threads (0 = rayon's default); the update's shards run on the same pool.
    pub rollout_threads: usize,
    /// Each minibatch's gradient is computed in at least this many shards of its chunks (one
    /// per team size in it, the largest halved until there are this many), in parallel on the
    /// pool, and summed ([`crate::mappo`]): the update's way onto several cores (burn's flex
    /// backend, as built here without its `rayon` feature, runs every op on one thread).
    /// Part of the recipe: the shards change the float rounding of the gradient, the thread
    /// count changes nothing.
    pub update_shards: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            name: "marl-n5".into(),
            seed: 1,
            scenario: String::new(),
            init_from: String::new(),
            robots: Span::one(5),
            map_seeds: None,
            own_map_share: 0.0,
            shield: false,
            task_weights: [1.0, 0.0, 0.0],
            obs: ObsConfig::Belief,
            horizon: 0,
            reward: RewardKind::Improvement,
            reward_detections: RewardDetections::Truth,
            credit: Credit::Team,
            num_envs: 8,
            rollout_steps: 500,
            chunk_len: 50,
            epochs: 4,
            minibatches: 4,
            lr: 3e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            value_coef: 0.5,
            ent_speed: 0.01,
            ent_turn: 0.001,
            max_grad_norm: 0.5,
            total_steps: 2_000_000,
            bc_updates: 0,
            bc_beta_updates: 0,
            bc_aux_coef: 0.0,
            bc_aux_updates: 0,
            actor_freeze_updates: 0,
            val_episodes: 4,
            val_every: 5,
            checkpoint_secs: 300,
            rollout_threads: 0,
            update_shards: 1,
        }
    }
}

/// An inclusive range `[lo, hi]`, written as one number when `lo == hi` (so a config of one
/// team size reads and writes as before).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span<T> {
    /// Smallest value.
    pub lo: T,
    /// Largest value.
    pub hi: T,
}

impl<T: Copy> Span<T> {
    /// The range of one value.
    pub fn one(v: T) -> Span<T> {
        Span { lo: v, hi: v }
    }
}

impl<T: Serialize + PartialEq> Serialize for Span<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        if self.lo == self.hi {
            self.lo.serialize(s)
        } else {
            [&self.lo, &self.hi].serialize(s)
        }
    }
}

impl<'de, T: Deserialize<'de> + Copy> Deserialize<'de> for Span<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form<T> {
            One(T),
            Two([T; 2]),
        }
        Ok(match Form::deserialize(d)? {
            Form::One(v) => Span::one(v),
            Form::Two([lo, hi]) => Span { lo, hi },
        })
    }
}

/// A removed config key and the one value it may still carry in an old checkpoint: the value
/// the code now hard-wires (`Same` = equal to another key's value).
#[derive(Clone, Copy, Debug)]
pub enum Retired {
    /// This exact string.
    Str(&'static str),
    /// This number (compared as f32, as the field was one or as f64 when `f64`).
    Num(f64),
    /// This boolean.
    Bool(bool),
    /// The value of this (kept) key.
    Same(&'static str),
    /// Any value, when neither `bc_updates` nor `bc_aux_coef` uses a teacher.
    Teacher(&'static str),
}

/// Keys of levers tried and removed (see `docs/experiments.md`), with the value an old
/// checkpoint must carry to load: the one the code now hard-wires.
pub const RETIRED: &[(&str, Retired)] = &[
    ("task", Retired::Str("tracking")),
    ("humans", Retired::Num(0.0)),
    ("reward_scale", Retired::Num(1.0)),
    ("adam_beta1", Retired::Num(0.9)),
    ("adam_beta2", Retired::Num(0.999)),
    ("adam_eps", Retired::Num(1e-5)),
    ("value_clip", Retired::Same("clip")),
    ("value_norm", Retired::Bool(true)),
    ("adv_norm", Retired::Bool(true)),
    ("bc_planner", Retired::Teacher("wsdci")),
    ("aux_memory_coef", Retired::Num(0.0)),
    ("bc_window", Retired::Num(1.0)),
    ("bc_greedy_student", Retired::Bool(false)),
    ("actor_heads_only", Retired::Bool(false)),
];

impl TrainConfig {
    /// Reads a TOML config.
    pub fn load(path: &Path) -> Result<TrainConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        let c: TrainConfig = toml::from_str(&text).map_err(|e| TrainError::Config {
            what: path.display().to_string(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// A config as a checkpoint header stores it (JSON), retired keys checked and dropped.
    pub fn from_json(mut v: serde_json::Value) -> Result<TrainConfig> {
        let bad = |k: &str, why: String| {
            TrainError::Checkpoint(format!(
                "config key `{k}` was removed from the trainer and this checkpoint uses it                  ({why}); train it with the revision that wrote it (git history)"
            ))
        };
        if let Some(obj) = v.as_object_mut() {
            let num = |obj: &serde_json::Map<String, serde_json::Value>, k: &str| {
                obj.get(k).and_then(serde_json::Value::as_f64)
            };
            let teaches = num(obj, "bc_updates").unwrap_or(0.0) > 0.0
                || num(obj, "bc_aux_coef").unwrap_or(0.0) > 0.0;
            for (k, want) in RETIRED {
                let Some(got) = obj.get(*k) else { continue };
                let ok = match want {
                    Retired::Str(s) => got.as_str() == Some(s),
                    Retired::Bool(b) => got.as_bool() == Some(*b),
                    Retired::Num(x) => got.as_f64().map(|g| g as f32) == Some(*x as f32),
                    Retired::Same(o) => {
                        got.as_f64().map(|g| g as f32) == num(obj, o).map(|g| g as f32)
                    }
                    Retired::Teacher(s) => !teaches || got.as_str() == Some(s),
                };
                if !ok {
                    return Err(bad(k, format!("{k} = {got}")));
                }
            }
            for (k, _) in RETIRED {
                obj.remove(*k);
            }
        }
        let c: TrainConfig = serde_json::from_value(v).map_err(|e| TrainError::Config {
            what: "checkpoint header".into(),
            message: e.to_string(),
        })?;
        Ok(c)
    }

    /// The config as TOML (written next to every run).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks the shape constraints between fields.
    pub fn validate(&self) -> Result<()> {
        let chk = |ok: bool, m: &str| {
            if ok {
                Ok(())
            } else {
                Err(TrainError::Invalid(m.to_string()))
            }
        };
        chk(
            self.robots.lo >= 1
                && self.robots.lo <= self.robots.hi
                && self.robots.hi <= cisense_runtime::config::MAX_ROBOTS,
            "robots out of range (1 ≤ lo ≤ hi ≤ MAX_ROBOTS)",
        )?;
        chk(
            self.map_seeds
                .is_none_or(|m| m.lo <= m.hi && m.hi - m.lo < 64),
            "map_seeds must be a range [lo, hi] of at most 64 buildings",
        )?;
        chk(
            (0.0..=1.0).contains(&self.own_map_share)
                && (self.own_map_share == 0.0 || self.map_seeds.is_some()),
            "own_map_share must be in [0, 1], and above 0 only with map_seeds",
        )?;
        chk(
            self.task_weights.iter().all(|w| w.is_finite() && *w >= 0.0)
                && self.task_weights.iter().any(|w| *w > 0.0),
            "task_weights must be ≥ 0, not all 0",
        )?;
        let teaches = self.bc_updates > 0 || self.bc_aux_coef > 0.0;
        chk(
            !teaches || (self.robots.lo == self.robots.hi && self.map_seeds.is_none()),
            "the warm start's teacher needs one team size and one building",
        )?;
        chk(
            self.credit == Credit::Team || self.reward == RewardKind::Improvement,
            "credit = \"detections\" splits the active improvement: it needs reward = \"improvement\"",
        )?;
        chk(self.num_envs >= 1, "num_envs must be ≥ 1")?;
        chk(self.update_shards >= 1, "update_shards must be ≥ 1")?;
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
        chk(
            self.bc_aux_coef.is_finite() && self.bc_aux_coef >= 0.0,
            "bc_aux_coef must be ≥ 0",
        )?;
        Ok(())
    }

    /// The `init_from` checkpoint, resolved against `root` (the workspace root).
    pub fn init_path(&self, root: &Path) -> Option<PathBuf> {
        (!self.init_from.is_empty()).then(|| {
            let p = PathBuf::from(&self.init_from);
            if p.is_absolute() {
                p
            } else {
                root.join(p)
            }
        })
    }

    /// The scenario file, resolved against the workspace root (`None`: the built-in default).
    pub fn scenario_path(&self, root: &Path) -> Option<PathBuf> {
        if self.scenario.is_empty() {
            None
        } else {
            let p = PathBuf::from(&self.scenario);
            Some(if p.is_absolute() { p } else { root.join(p) })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_reads_as_one_number_or_two_and_writes_back_the_same() {
        let one: TrainConfig = toml::from_str("robots = 5").unwrap();
        assert_eq!(one.robots, Span::one(5));
        assert!(one.to_toml().contains("robots = 5\n"));
        let two: TrainConfig = toml::from_str("robots = [2, 8]\nmap_seeds = [100, 115]").unwrap();
        assert_eq!(two.robots, Span { lo: 2, hi: 8 });
        assert_eq!(two.map_seeds, Some(Span { lo: 100, hi: 115 }));
        let back: TrainConfig = toml::from_str(&two.to_toml()).unwrap();
        assert_eq!(back, two);
        two.validate().unwrap();
        // An old checkpoint header (a number, no map_seeds) still loads.
        let v = serde_json::to_value(&one).unwrap();
        assert_eq!(TrainConfig::from_json(v).unwrap(), one);
        for bad in [
            "robots = [3, 2]",
            "robots = [0, 4]",
            "task_weights = [0.0, 0.0, 0.0]",
        ] {
            let c: TrainConfig = toml::from_str(bad).unwrap();
            assert!(c.validate().is_err(), "{bad}");
        }
        let teach: TrainConfig = toml::from_str("robots = [2, 8]\nbc_updates = 5").unwrap();
        assert!(teach.validate().is_err(), "a teacher needs one team size");
        // The observation mode: belief by default, the paper's on request, nothing else.
        assert_eq!(TrainConfig::default().obs, ObsConfig::Belief);
        let paper: TrainConfig = toml::from_str("obs = \"paper\"").unwrap();
        assert_eq!(paper.obs, ObsConfig::Paper);
        assert!(toml::from_str::<TrainConfig>("obs = \"frames\"").is_err());
        // Every shipped recipe file parses and validates.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            let c: TrainConfig = toml::from_str(&std::fs::read_to_string(&path).unwrap())
                .unwrap_or_else(|err| panic!("{}: {err}", path.display()));
            c.validate()
                .unwrap_or_else(|err| panic!("{}: {err}", path.display()));
        }
    }

    #[test]
    fn retired_keys_load_only_at_the_hard_wired_value() {
        let mut v = serde_json::to_value(TrainConfig::default()).unwrap();
        let obj = v.as_object_mut().unwrap();
        obj.insert("value_clip".into(), serde_json::json!(0.2f32));
        obj.insert("task".into(), serde_json::json!("tracking"));
        obj.insert("bc_window".into(), serde_json::json!(1));
        obj.insert("bc_planner".into(), serde_json::json!("ws"));
        assert_eq!(
            TrainConfig::from_json(v.clone()).unwrap(),
            TrainConfig::default()
        );
        for (k, bad) in [
            ("aux_memory_coef", serde_json::json!(5.0)),
            ("bc_greedy_student", serde_json::json!(true)),
            ("task", serde_json::json!("flow")),
            ("value_clip", serde_json::json!(0.1)),
        ] {
            let mut w = v.clone();
            w.as_object_mut().unwrap().insert(k.into(), bad);
            assert!(TrainConfig::from_json(w).is_err(), "{k}");
        }
        // A teacher other than wsdci is refused once the run uses one.
        let mut w = v.clone();
        w.as_object_mut()
            .unwrap()
            .insert("bc_updates".into(), serde_json::json!(10));
        assert!(TrainConfig::from_json(w).is_err());
        let mut u = v;
        u.as_object_mut()
            .unwrap()
            .insert("no_such_key".into(), serde_json::json!(1));
        assert!(TrainConfig::from_json(u).is_err());
    }
}

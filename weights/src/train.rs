//! The MAPPO training loop, readable top to bottom (CleanRL's `ppo.py` shape): seeding, then per
//! update the phases ROLLOUT → VALUES → GAE → UPDATE → LOG / VALIDATE / CHECKPOINT.
//!
//! * One shared actor (the runtime's architecture), one separately parameterised centralised
//!   critic ([`crate::model::critic_forward`]); separate Adam states and grad-norm clips, as the
//!   reference's separate actor / critic optimisers.
//! * Rollouts act through the runtime's f32 reference on a rayon pool; the update runs
//!   single-threaded on burn's flex backend with autodiff (per-op overhead dominates at this
//!   size, so more threads would not help it).
//! * Exact resume: a checkpoint is only written at an episode boundary of every world (worlds
//!   step in lockstep and rollouts divide the horizon), so the whole training state is the
//!   parameters, the optimiser moments, the value normaliser and two counters; everything
//!   random derives from (seed, update). Resuming reproduces the uninterrupted run bit for bit.
use crate::checkpoint::{self, TrainState};
use crate::config::TrainConfig;
use crate::gae::{gae, ValueNorm};
use crate::model::{self, ActorBatch, CriticBatch, Net};
use crate::params::{clip_grad_norm, Adam, ParamStore, CRITIC_HUM_IN};
use crate::planner::FloatPlanner;
use crate::rollout::{
    norm_of, rollout_env, train_seed, val_seed, ActMode, Env, EnvBuf, RolloutCtx, MEMORY_TARGETS,
};
use burn::tensor::{Device, Tensor};
use cisense_runtime::config::{MAX_HUMANS, MAX_ZONES};
use cisense_runtime::policy::arch::{D, EGO_IN, HUM_IN, N_SPEEDS, N_TURNS};
use cisense_runtime::policy::features::Norm;
use cisense_runtime::policy::float::FloatWeights;
use cisense_sim_host::episode::{run_episode, EpisodeOptions};
use cisense_sim_host::planners::Planner;
use cisense_sim_host::scenario::rng::{substream, Rng};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::{Site, World};
use rand_core::RngCore;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Columns of `log.csv`, namespaced as CleanRL's metric keys.
pub const LOG_COLUMNS: &[&str] = &[
    "update",
    "global_step",
    "wall_s",
    "charts/phase",
    "charts/episode_reward",
    "charts/episodes",
    "val/tracking_error",
    "val/occupancy_error",
    "val/flow_error",
    "val/episode_reward",
    "losses/policy_loss",
    "losses/value_loss",
    "losses/bc_loss",
    "losses/entropy_speed",
    "losses/entropy_turn",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/grad_norm_actor",
    "losses/grad_norm_critic",
    "losses/aux_memory",
    "perf/rollout_samples_per_s",
    "perf/update_samples_per_s",
    "perf/samples_per_s",
    "perf/rollout_s",
    "perf/values_s",
    "perf/update_s",
];

/// Columns that depend on the machine's speed (left out of reproducibility checks).
pub fn is_timing_column(name: &str) -> bool {
    name == "wall_s" || name.starts_with("perf/")
}

/// The scenario a config trains on (robots, humans, horizon overridden) and the validation
/// scenario (same, with the scenario's own horizon).
pub fn scenarios(cfg: &TrainConfig, root: &Path) -> Result<(Scenario, Scenario), String> {
    let mut s = match cfg.scenario_path(root) {
        Some(p) => Scenario::load(&p).map_err(|e| e.to_string())?,
        None => Scenario::default(),
    };
    s.robots.count = cfg.robots;
    if cfg.humans > 0 {
        s.humans.count = cfg.humans;
    }
    let val = s.clone();
    if cfg.horizon > 0 {
        s.episode.horizon = cfg.horizon;
    }
    let h = s.episode.horizon as usize;
    if h % cfg.rollout_steps != 0 {
        return Err(format!(
            "the horizon ({h}) must be a multiple of rollout_steps ({})",
            cfg.rollout_steps
        ));
    }
    Ok((s, val))
}

/// One update's metrics.
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    /// name → value (NaN = not measured this update).
    pub values: Vec<(String, f64)>,
}

impl Metrics {
    fn set(&mut self, k: &str, v: f64) {
        if let Some(e) = self.values.iter_mut().find(|(n, _)| n == k) {
            e.1 = v;
        } else {
            self.values.push((k.to_string(), v));
        }
    }
    /// A metric by name (NaN when absent).
    pub fn get(&self, k: &str) -> f64 {
        self.values
            .iter()
            .find(|(n, _)| n == k)
            .map_or(f64::NAN, |e| e.1)
    }
}

/// Validation errors of the greedy float policy on the fixed validation seeds.
#[derive(Clone, Copy, Debug, Default)]
pub struct ValResult {
    /// Mean tracking error, m.
    pub tracking: f64,
    /// Mean occupancy error.
    pub occupancy: f64,
    /// Mean flow error.
    pub flow: f64,
    /// Mean reward sum of the configured task (noisy detections, as evaluated).
    pub reward: f64,
}

/// Runs `episodes` validation episodes (seeds [`val_seed`]) with a planner per episode.
pub fn validate_with<'a>(
    scenario: &Scenario,
    site: &Arc<Site>,
    episodes: usize,
    task: cisense_runtime::belief::Task,
    make: &(dyn Fn() -> Box<dyn Planner + 'a> + Sync),
) -> Result<ValResult, String> {
    let rs: Vec<Result<ValResult, String>> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let mut w = World::new(scenario, site.clone(), val_seed(i), vec![])
                .map_err(|e| e.to_string())?;
            let mut p = make();
            let r = run_episode(&mut w, p.as_mut(), &EpisodeOptions::default())
                .map_err(|e| e.to_string())?;
            let rew = match task {
                cisense_runtime::belief::Task::Tracking => r.rewards.tracking,
                cisense_runtime::belief::Task::Occupancy => r.rewards.occupancy,
                cisense_runtime::belief::Task::Flow => r.rewards.flow,
            };
            Ok(ValResult {
                tracking: r.tracking_error,
                occupancy: r.occupancy_error,
                flow: r.flow_error,
                reward: rew,
            })
        })
        .collect();
    let mut m = ValResult::default();
    let n = episodes.max(1) as f64;
    for r in rs {
        let r = r?;
        m.tracking += r.tracking / n;
        m.occupancy += r.occupancy / n;
        m.flow += r.flow / n;
        m.reward += r.reward / n;
    }
    Ok(m)
}

/// A training run in memory.
pub struct Trainer {
    /// The checkpointed state.
    pub st: TrainState,
    /// Training scenario.
    pub scenario: Scenario,
    /// Validation scenario.
    pub val_scenario: Scenario,
    /// The site (map, routes) shared by every world.
    pub site: Arc<Site>,
    /// Feature normalisation.
    pub norm: Norm,
    envs: Vec<Env>,
    /// `bc_window` slots of `num_envs` buffers (slot-major); MAPPO uses slot 0 only.
    bufs: Vec<EnvBuf>,
    /// The critic's raw values of each buffer (same layout as `bufs`).
    vraw: Vec<Vec<f32>>,
    /// Slots of the current DAgger block already filled (0 at a block start).
    filled: usize,
    device: Device,
    pool: rayon::ThreadPool,
}

fn expert(cfg: &TrainConfig, site: &Arc<Site>) -> Option<Box<dyn Planner>> {
    if cfg.bc_updates == 0 {
        return None;
    }
    match cfg.bc_planner.as_str() {
        "ws" => Some(Box::new(cisense_sim_host::planners::ws::WsPlanner::new(
            Arc::new(cisense_sim_host::planners::ws::WsSite::new(site)),
        ))),
        "wsd" => Some(Box::new(
            cisense_sim_host::planners::wsd::WsdPlanner::teacher(Arc::new(
                cisense_sim_host::planners::ws::WsSite::new(site),
            )),
        )),
        "wsdci" => Some(Box::new(
            cisense_sim_host::planners::wsd::WsdPlanner::intent_teacher(Arc::new(
                cisense_sim_host::planners::ws::WsSite::new(site),
            )),
        )),
        "wsdcn" => Some(Box::new(
            cisense_sim_host::planners::wsd::WsdPlanner::intent_off_track_nearest_teacher(
                Arc::new(cisense_sim_host::planners::ws::WsSite::new(site)),
            ),
        )),
        "wsdco" => Some(Box::new(
            cisense_sim_host::planners::wsd::WsdPlanner::intent_off_track_teacher(Arc::new(
                cisense_sim_host::planners::ws::WsSite::new(site),
            )),
        )),
        "wsdc" => Some(Box::new(
            cisense_sim_host::planners::wsd::WsdPlanner::coordinated_teacher(Arc::new(
                cisense_sim_host::planners::ws::WsSite::new(site),
            )),
        )),
        other => cisense_sim_host::planners::by_name(other),
    }
}

impl Trainer {
    /// A fresh run (seeded init) or one continued from `resume`.
    pub fn new(
        cfg: TrainConfig,
        root: &Path,
        resume: Option<TrainState>,
    ) -> Result<Trainer, String> {
        cfg.validate()?;
        let (scenario, val_scenario) = scenarios(&cfg, root)?;
        let site = Site::generate(&scenario).map_err(|e| e.to_string())?;
        site.warm_routes();
        let norm = norm_of(&scenario);
        // ---- SEEDING -----------------------------------------------------------------------
        let st = match resume {
            Some(st) => st,
            None => {
                let mut rng = substream(cfg.seed, "train.init", 0);
                let actor = ParamStore::actor(&mut rng);
                let critic = ParamStore::critic(&mut rng);
                TrainState {
                    adam_actor: Adam::new(actor.len()),
                    adam_critic: Adam::new(critic.len()),
                    actor,
                    critic,
                    value_norm: ValueNorm::default(),
                    update: 0,
                    env_steps: 0,
                    wall_s: 0.0,
                    config: cfg.clone(),
                }
            }
        };
        let mut st = st;
        if cfg.aux_memory_coef > 0.0 {
            checkpoint::ensure_memory_head(&mut st);
        }
        let horizon = scenario.episode.horizon as u64;
        let per_env = st.update * cfg.rollout_steps as u64;
        if per_env % horizon != 0 {
            return Err("checkpoint is not at an episode boundary".into());
        }
        let episode = per_env / horizon;
        let threads = if cfg.rollout_threads == 0 {
            rayon::current_num_threads()
        } else {
            cfg.rollout_threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        let mut envs = Vec::with_capacity(cfg.num_envs);
        for e in 0..cfg.num_envs {
            let seed = train_seed(cfg.seed, e, episode, cfg.num_envs);
            envs.push(
                Env::new(e, &scenario, &site, seed, episode, expert(&cfg, &site))?
                    .sensing(cfg.reward_detections)?,
            );
        }
        let m = scenario.humans.count;
        let slots = cfg.num_envs * cfg.bc_window.max(1);
        let bufs = (0..slots)
            .map(|_| EnvBuf::new(cfg.rollout_steps, cfg.robots, m, cfg.chunk_len))
            .collect();
        Ok(Trainer {
            st,
            scenario,
            val_scenario,
            site,
            norm,
            envs,
            bufs,
            vraw: vec![Vec::new(); slots],
            filled: 0,
            device: Device::flex().autodiff(),
            pool,
        })
    }

    /// The config.
    pub fn cfg(&self) -> &TrainConfig {
        &self.st.config
    }

    /// Updates in the whole schedule.
    pub fn total_updates(&self) -> u64 {
        let c = self.cfg();
        let per = (c.num_envs * c.rollout_steps) as u64;
        c.total_steps.div_ceil(per.max(1))
    }

    /// Whether the worlds are all at an episode start and no DAgger block is half full (a
    /// checkpoint may be written).
    pub fn at_boundary(&self) -> bool {
        let per_env = self.st.update * self.cfg().rollout_steps as u64;
        per_env % u64::from(self.scenario.episode.horizon) == 0 && self.filled == 0
    }

    /// The actor as runtime float weights.
    pub fn float_weights(&self) -> FloatWeights<Vec<f32>> {
        self.st.actor.to_float_weights(self.norm)
    }

    /// Validation of the current actor (greedy, float).
    pub fn validate(&self) -> Result<ValResult, String> {
        let fw = self.float_weights();
        let n = self.cfg().val_episodes;
        let task = self.cfg().task;
        let make = || -> Box<dyn Planner + '_> { Box::new(FloatPlanner::new(&fw)) };
        let (vs, site) = (&self.val_scenario, &self.site);
        self.pool
            .install(|| validate_with(vs, site, n, task, &make))
    }

    /// DAgger's β at this update (see [`TrainConfig::bc_beta_updates`]).
    pub fn dagger_beta(&self) -> f32 {
        let c = self.cfg();
        if c.bc_beta_updates == 0 {
            return 1.0;
        }
        (1.0 - self.st.update as f32 / c.bc_beta_updates as f32).max(0.0)
    }

    /// The imitation coefficient at this update (see [`TrainConfig::bc_aux_coef`]).
    pub fn aux_coef(&self) -> f32 {
        let c = self.cfg();
        if self.st.update < c.bc_updates || c.bc_aux_coef <= 0.0 || c.bc_aux_updates == 0 {
            return 0.0;
        }
        let k = (self.st.update - c.bc_updates) as f32 / c.bc_aux_updates as f32;
        c.bc_aux_coef * (1.0 - k).max(0.0)
    }

    /// Whether this update is one of the critic-only MAPPO updates after the warm start.
    pub fn actor_frozen(&self) -> bool {
        let c = &self.st.config;
        self.st.update >= c.bc_updates && self.st.update < c.bc_updates + c.actor_freeze_updates
    }

    /// One full update (rollout → values → GAE → epochs of minibatches); returns metrics.
    pub fn update(&mut self) -> Result<Metrics, String> {
        let cfg = self.st.config.clone();
        let mut mx = Metrics::default();
        let bc = self.st.update < cfg.bc_updates;
        let aux_now = self.aux_coef();
        mx.set("charts/phase", if bc { 0.0 } else { 1.0 });
        let (t_len, e_len, n, m, l) = (
            cfg.rollout_steps,
            cfg.num_envs,
            cfg.robots,
            self.scenario.humans.count,
            cfg.chunk_len,
        );
        // ---- ROLLOUT -----------------------------------------------------------------------
        let t0 = Instant::now();
        let fw = self.float_weights();
        let cx = RolloutCtx {
            fw: &fw,
            scenario: &self.scenario,
            seed: cfg.seed,
            envs: e_len,
            update: self.st.update,
            steps: t_len,
            chunk: l,
            task: cfg.task,
            reward: cfg.reward,
            reward_scale: cfg.reward_scale,
            mode: if bc && cfg.bc_beta_updates == 0 {
                ActMode::Expert
            } else if bc && cfg.bc_greedy_student {
                ActMode::Greedy
            } else {
                ActMode::Sample
            },
            teacher_beta: if bc { self.dagger_beta() } else { 0.0 },
            labels: bc || self.aux_coef() > 0.0,
        };
        // DAgger aggregation: this update's rollout goes to slot `filled` of the block and the
        // update trains on slots 0..=filled; MAPPO always uses slot 0 alone.
        if !bc {
            self.filled = 0;
        }
        let slot = self.filled;
        let window = slot + 1;
        let cur = slot * e_len..window * e_len;
        let envs = &mut self.envs;
        let bufs = &mut self.bufs[cur.clone()];
        let res: Vec<Result<(), String>> = self.pool.install(|| {
            envs.par_iter_mut()
                .zip(bufs.par_iter_mut())
                .map(|(e, b)| rollout_env(&cx, e, b))
                .collect()
        });
        for r in res {
            r?;
        }
        let rollout_s = t0.elapsed().as_secs_f64();
        let finished: Vec<f32> = self.bufs[cur.clone()]
            .iter()
            .flat_map(|b| b.finished.clone())
            .collect();
        mx.set("charts/episodes", finished.len() as f64);
        mx.set(
            "charts/episode_reward",
            if finished.is_empty() {
                f64::NAN
            } else {
                finished.iter().map(|v| f64::from(*v)).sum::<f64>() / finished.len() as f64
            },
        );
        // ---- VALUES (critic, no graph) ----------------------------------------------------
        let t1 = Instant::now();
        let cdev = Device::flex();
        let cnet = Net::new(&self.st.critic, &cdev, false);
        let mut vraw: Vec<Vec<f32>> = Vec::with_capacity(e_len);
        for b in &self.bufs[cur.clone()] {
            let cb = CriticBatch {
                samples: t_len + 1,
                agents: n,
                humans: m,
                h_int: b.h_int.clone(),
                hum: b.chum.clone(),
            };
            vraw.push(model::to_vec(model::critic_forward(&cnet, &cb)));
        }
        // ---- GAE ---------------------------------------------------------------------------
        for (b, vr) in self.bufs[cur.clone()].iter_mut().zip(&vraw) {
            for (v, r) in b.values.iter_mut().zip(vr) {
                *v = if cfg.value_norm {
                    self.st.value_norm.denormalize(*r)
                } else {
                    *r
                };
            }
            gae(
                &b.reward,
                &b.values,
                &b.done,
                cfg.gamma,
                cfg.gae_lambda,
                &mut b.adv,
                &mut b.ret,
            );
        }
        let all_ret: Vec<f32> = self.bufs[cur.clone()]
            .iter()
            .flat_map(|b| b.ret.clone())
            .collect();
        if cfg.value_norm {
            self.st.value_norm.update(&all_ret);
        }
        let (adv_mean, adv_std) = {
            let a: Vec<f64> = self.bufs[cur.clone()]
                .iter()
                .flat_map(|b| b.adv.iter().map(|v| f64::from(*v)))
                .collect();
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let var = a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / a.len() as f64;
            (mean as f32, var.sqrt() as f32)
        };
        let values_s = t1.elapsed().as_secs_f64();
        // ---- UPDATE ------------------------------------------------------------------------
        let t2 = Instant::now();
        for (dst, v) in self.vraw[cur].iter_mut().zip(vraw) {
            *dst = v;
        }
        let vraw = std::mem::take(&mut self.vraw);
        let chunks_per_env = t_len / l;
        let mut chunks: Vec<(usize, usize)> = (0..window * e_len)
            .flat_map(|e| (0..chunks_per_env).map(move |c| (e, c)))
            .collect();
        let mut rng = substream(cfg.seed, "train.shuffle", self.st.update);
        let shuffle = |chunks: &mut Vec<(usize, usize)>, rng: &mut Rng| {
            // Fisher–Yates.
            for i in (1..chunks.len()).rev() {
                let j = (rng.next_u64() % (i as u64 + 1)) as usize;
                chunks.swap(i, j);
            }
        };
        let mut sums = [0.0f64; 10];
        let mut count = 0.0f64;
        let mut step = |tr: &mut Self, sel: &[(usize, usize)]| -> Result<(), String> {
            let s = tr.minibatch_step(sel, bc, adv_mean, adv_std, &vraw)?;
            for (a, b) in sums.iter_mut().zip(s) {
                *a += b;
            }
            count += 1.0;
            Ok(())
        };
        if window == 1 {
            for _epoch in 0..cfg.epochs {
                shuffle(&mut chunks, &mut rng);
                let per = chunks.len() / cfg.minibatches;
                for mb in 0..cfg.minibatches {
                    let sel = &chunks[mb * per..if mb + 1 == cfg.minibatches {
                        chunks.len()
                    } else {
                        (mb + 1) * per
                    }];
                    step(self, sel)?;
                }
            }
        } else {
            // The same number and size of minibatches as one rollout's, drawn from the whole
            // window without replacement (reshuffled when it runs out).
            let per = (e_len * chunks_per_env / cfg.minibatches).max(1);
            let mut pos = chunks.len();
            for _ in 0..cfg.epochs * cfg.minibatches {
                if pos + per > chunks.len() {
                    shuffle(&mut chunks, &mut rng);
                    pos = 0;
                }
                step(self, &chunks[pos..pos + per])?;
                pos += per;
            }
        }
        self.vraw = vraw;
        self.filled = if bc { window % cfg.bc_window.max(1) } else { 0 };
        let update_s = t2.elapsed().as_secs_f64();
        let keys = [
            "losses/policy_loss",
            "losses/value_loss",
            "losses/bc_loss",
            "losses/entropy_speed",
            "losses/entropy_turn",
            "losses/approx_kl",
            "losses/clipfrac",
            "losses/grad_norm_actor",
            "losses/grad_norm_critic",
            "losses/aux_memory",
        ];
        for (k, v) in keys.iter().zip(sums) {
            mx.set(k, v / count);
        }
        if bc {
            mx.set("losses/policy_loss", f64::NAN);
            mx.set("losses/approx_kl", f64::NAN);
            mx.set("losses/clipfrac", f64::NAN);
        } else if aux_now <= 0.0 {
            mx.set("losses/bc_loss", f64::NAN);
        }
        if cfg.aux_memory_coef <= 0.0 {
            mx.set("losses/aux_memory", f64::NAN);
        }
        let samples = (e_len * t_len) as f64;
        mx.set("perf/rollout_samples_per_s", samples / rollout_s);
        mx.set("perf/update_samples_per_s", samples / update_s);
        mx.set(
            "perf/samples_per_s",
            samples / (rollout_s + values_s + update_s),
        );
        mx.set("perf/rollout_s", rollout_s);
        mx.set("perf/values_s", values_s);
        mx.set("perf/update_s", update_s);
        self.st.update += 1;
        self.st.env_steps += samples as u64;
        self.st.wall_s += rollout_s + values_s + update_s;
        mx.set("update", self.st.update as f64);
        mx.set("global_step", self.st.env_steps as f64);
        mx.set("wall_s", self.st.wall_s);
        Ok(mx)
    }

    /// One gradient step on the chunks `sel`; returns the metric sums in `update`'s order.
    fn minibatch_step(
        &mut self,
        sel: &[(usize, usize)],
        bc: bool,
        adv_mean: f32,
        adv_std: f32,
        vraw: &[Vec<f32>],
    ) -> Result<[f64; 10], String> {
        let cfg = self.st.config.clone();
        let (n, m, l) = (cfg.robots, self.scenario.humans.count, cfg.chunk_len);
        let b_len = sel.len();
        let rows = l * b_len * n;
        let ab = actor_batch(&self.bufs, sel, n, l);
        let mut cb = CriticBatch {
            samples: l * b_len,
            agents: n,
            humans: m,
            h_int: Vec::with_capacity(l * b_len * n * D),
            hum: Vec::with_capacity(l * b_len * m * CRITIC_HUM_IN),
        };
        let mut act_s = Vec::with_capacity(rows);
        let mut act_t = Vec::with_capacity(rows);
        let mut lab_s = Vec::with_capacity(rows);
        let mut lab_t = Vec::with_capacity(rows);
        let aux = self.aux_coef();
        let mut old_logp = Vec::with_capacity(rows);
        let mut adv = Vec::with_capacity(rows);
        let mut vold = Vec::with_capacity(l * b_len);
        let use_memory = cfg.aux_memory_coef > 0.0;
        let mut mem = Vec::with_capacity(if use_memory { rows * MEMORY_TARGETS } else { 0 });
        let mut mem_mask = Vec::with_capacity(mem.capacity());
        let mut ret = Vec::with_capacity(l * b_len);
        for tau in 0..l {
            for &(e, c) in sel {
                let b = &self.bufs[e];
                let t = c * l + tau;
                for i in 0..n {
                    let row = t * n + i;
                    act_s.push(b.act_speed[row]);
                    act_t.push(b.act_turn[row]);
                    lab_s.push(b.label_speed[row]);
                    lab_t.push(b.label_turn[row]);
                    if use_memory {
                        let src = &b.memory[t * MEMORY_TARGETS..(t + 1) * MEMORY_TARGETS];
                        mem.extend_from_slice(src);
                        mem_mask.extend((0..MEMORY_TARGETS).map(|k| {
                            if k % MAX_ZONES < b.bins {
                                1.0f32
                            } else {
                                0.0
                            }
                        }));
                    }
                    old_logp.push(b.logp[row]);
                    let a = b.adv[t];
                    adv.push(if cfg.adv_norm {
                        (a - adv_mean) / (adv_std + 1e-5)
                    } else {
                        a
                    });
                }
                cb.h_int
                    .extend_from_slice(&b.h_int[t * n * D..(t + 1) * n * D]);
                cb.hum
                    .extend_from_slice(&b.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN]);
                vold.push(vraw[e][t]);
                ret.push(if cfg.value_norm {
                    self.st.value_norm.normalize(b.ret[t])
                } else {
                    b.ret[t]
                });
            }
        }
        let dev = self.device.clone();
        let anet = Net::new(&self.st.actor, &dev, true);
        let cnet = Net::new(&self.st.critic, &dev, true);
        let out = model::actor_forward(&anet, &ab);
        let hs = model::head_stats(
            &out,
            model::one_hot(&act_s, N_SPEEDS, &dev),
            model::one_hot(&act_t, N_TURNS, &dev),
        );
        let s_len = l * b_len;
        let v = model::critic_forward(&cnet, &cb);
        let vold_t = model::tensor(vold, [s_len], &dev);
        let ret_t = model::tensor(ret, [s_len], &dev);
        let vclip = vold_t.clone() + (v.clone() - vold_t).clamp(-cfg.value_clip, cfg.value_clip);
        let e1 = (v - ret_t.clone()).powi_scalar(2);
        let e2 = (vclip - ret_t).powi_scalar(2);
        let vloss = e1.max_pair(e2).mean() * 0.5;
        let ent_s = hs.ent_speed.clone().mean();
        let ent_t = hs.ent_turn.clone().mean();
        let old_t = model::tensor(old_logp.clone(), [rows], &dev);
        let logratio = hs.logp.clone() - old_t;
        let ratio = logratio.clone().exp();
        // Imitation targets: the teacher's action in each visited state (equal to the executed
        // action when the teacher drives).
        let imitation = || {
            let hl = model::head_stats(
                &out,
                model::one_hot(&lab_s, N_SPEEDS, &dev),
                model::one_hot(&lab_t, N_TURNS, &dev),
            );
            -hl.logp.mean()
        };
        let (loss, ploss, bcloss) = if bc {
            let bcl = imitation();
            (
                bcl.clone() + vloss.clone() * cfg.value_coef,
                f64::NAN,
                scalar(&bcl),
            )
        } else {
            let adv_t = model::tensor(adv, [rows], &dev);
            let s1 = ratio.clone() * adv_t.clone();
            let s2 = ratio.clone().clamp(1.0 - cfg.clip, 1.0 + cfg.clip) * adv_t;
            let pl = -s1.min_pair(s2).mean();
            let loss = pl.clone() - ent_s.clone() * cfg.ent_speed - ent_t.clone() * cfg.ent_turn
                + vloss.clone() * cfg.value_coef;
            let p = scalar(&pl);
            if aux > 0.0 {
                let bcl = imitation();
                let b = scalar(&bcl);
                (loss + bcl * aux, p, b)
            } else {
                (loss, p, f64::NAN)
            }
        };
        // Auxiliary memory target: a linear read-out of h_int (critic store, never exported)
        // regressed onto the ground-truth staleness maps, masked to the map's bins.
        let (loss, memloss) = if use_memory {
            let pred = cnet.lin(ParamStore::MEMORY_HEAD, out.h_int.clone());
            let tgt = model::tensor(mem, [rows, MEMORY_TARGETS], &dev);
            let live: f32 = mem_mask.iter().sum();
            let mask = model::tensor(mem_mask, [rows, MEMORY_TARGETS], &dev);
            let ml = ((pred - tgt).powi_scalar(2) * mask).sum() / live.max(1.0);
            let v = scalar(&ml);
            (loss + ml * cfg.aux_memory_coef, v)
        } else {
            (loss, f64::NAN)
        };
        let lr_host = model::to_vec(logratio.detach());
        let (mut kl, mut cf) = (0.0f64, 0.0f64);
        for x in &lr_host {
            let r = f64::from(*x).exp();
            kl += (r - 1.0) - f64::from(*x);
            if (r - 1.0).abs() > f64::from(cfg.clip) {
                cf += 1.0;
            }
        }
        let nr = lr_host.len().max(1) as f64;
        let metrics_pre = [
            ploss,
            scalar(&vloss),
            bcloss,
            scalar(&ent_s),
            scalar(&ent_t),
            kl / nr,
            cf / nr,
        ];
        let grads = loss.backward();
        let mut ga = anet.grads(&grads, &self.st.actor);
        if cfg.actor_heads_only {
            keep_heads_only(&self.st.actor, &mut ga);
            keep_heads_only(&self.st.actor, &mut self.st.adam_actor.m);
        }
        let mut gc = cnet.grads(&grads, &self.st.critic);
        let na = clip_grad_norm(&mut ga, cfg.max_grad_norm);
        let nc = clip_grad_norm(&mut gc, cfg.max_grad_norm);
        if !(na.is_finite() && nc.is_finite()) {
            return Err(format!("non-finite gradient at update {}", self.st.update));
        }
        let (b1, b2, eps) = (cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps);
        if !self.actor_frozen() {
            self.st
                .adam_actor
                .step(&mut self.st.actor.data, &ga, cfg.lr, b1, b2, eps);
        }
        self.st
            .adam_critic
            .step(&mut self.st.critic.data, &gc, cfg.lr, b1, b2, eps);
        Ok([
            metrics_pre[0],
            metrics_pre[1],
            metrics_pre[2],
            metrics_pre[3],
            metrics_pre[4],
            metrics_pre[5],
            metrics_pre[6],
            f64::from(na),
            f64::from(nc),
            memloss,
        ])
    }
}

/// The actor's minibatch of chunks `sel` (`(world, chunk)` pairs), step-major rows, human
/// tokens padded to the batch's longest set.
pub fn actor_batch(bufs: &[EnvBuf], sel: &[(usize, usize)], n: usize, l: usize) -> ActorBatch {
    let b_len = sel.len();
    let rows = l * b_len * n;
    let hmax = sel
        .iter()
        .flat_map(|&(e, c)| bufs[e].counts[c * l * n..(c + 1) * l * n].iter().copied())
        .max()
        .unwrap_or(0) as usize;
    let mut ab = ActorBatch {
        steps: l,
        chunks: b_len,
        agents: n,
        hmax,
        ego: Vec::with_capacity(rows * EGO_IN),
        hum: vec![0.0; rows * hmax * HUM_IN],
        counts: Vec::with_capacity(rows),
        h0_ego: Vec::with_capacity(b_len * n * D),
        h0_int: Vec::with_capacity(b_len * n * D),
    };
    for &(e, c) in sel {
        let b = &bufs[e];
        ab.h0_ego
            .extend_from_slice(&b.h0_ego[c * n * D..(c + 1) * n * D]);
        ab.h0_int
            .extend_from_slice(&b.h0_int[c * n * D..(c + 1) * n * D]);
    }
    for tau in 0..l {
        for &(e, c) in sel {
            let b = &bufs[e];
            let t = c * l + tau;
            for i in 0..n {
                let row = t * n + i;
                let out_row = ab.counts.len();
                ab.ego
                    .extend_from_slice(&b.ego[row * EGO_IN..(row + 1) * EGO_IN]);
                let k = usize::from(b.counts[row]);
                let src = row * MAX_HUMANS * HUM_IN;
                let dst = out_row * hmax * HUM_IN;
                ab.hum[dst..dst + k * HUM_IN].copy_from_slice(&b.hum[src..src + k * HUM_IN]);
                ab.counts.push(b.counts[row]);
            }
        }
    }
    ab
}

fn scalar(t: &Tensor<1>) -> f64 {
    model::to_vec(t.clone().detach())
        .first()
        .map_or(f64::NAN, |v| f64::from(*v))
}

/// Writes one CSV row (header order).
fn csv_row(m: &Metrics) -> String {
    LOG_COLUMNS
        .iter()
        .map(|k| {
            let v = m.get(k);
            if v.is_nan() {
                String::new()
            } else if *k == "update" || *k == "global_step" || *k == "charts/episodes" {
                format!("{}", v as u64)
            } else {
                format!("{v:.6}")
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Keeps the header and the rows with `update ≤ upto` (a resumed run rewrites what came after
/// its checkpoint, so the curve continues exactly). A log written before a column was added is
/// rewritten under the current header, its values moved by column name (new columns empty).
fn truncate_log(path: &Path, upto: u64) -> std::io::Result<()> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let mut lines = text.lines();
    let old: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let map: Vec<Option<usize>> = LOG_COLUMNS
        .iter()
        .map(|c| old.iter().position(|o| o == c))
        .collect();
    let mut out = format!("{}\n", LOG_COLUMNS.join(","));
    for line in lines {
        let keep = line
            .split(',')
            .next()
            .and_then(|u| u.parse::<u64>().ok())
            .is_some_and(|u| u <= upto);
        if keep {
            let f: Vec<&str> = line.split(',').collect();
            let row: Vec<&str> = map
                .iter()
                .map(|m| m.and_then(|i| f.get(i).copied()).unwrap_or(""))
                .collect();
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    checkpoint::write_atomic(path, out.as_bytes())
}

/// Options of one training leg.
#[derive(Clone, Debug, Default)]
pub struct LegOptions {
    /// Stop after this many updates in this leg (then checkpoint); `None` = to the schedule's
    /// end.
    pub max_updates: Option<u64>,
    /// Stop at the first boundary after this many seconds (then checkpoint).
    pub max_secs: Option<f64>,
    /// Show a progress bar.
    pub progress: bool,
    /// Skip validation (tests).
    pub no_validation: bool,
}

/// Runs (or continues) the training run in `dir`: `config.toml`, `log.csv`,
/// `checkpoint.bin` live there.
pub fn train(
    cfg: TrainConfig,
    dir: &Path,
    root: &Path,
    resume: bool,
    opts: &LegOptions,
) -> Result<Trainer, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let ck = dir.join(checkpoint::FILE);
    let log = dir.join("log.csv");
    let state = if resume {
        let mut st = checkpoint::load(&ck)?;
        let (a, b) = (&st.config, &cfg);
        let same = a.seed == b.seed
            && a.scenario == b.scenario
            && a.robots == b.robots
            && a.humans == b.humans
            && a.horizon == b.horizon
            && a.num_envs == b.num_envs
            && a.rollout_steps == b.rollout_steps
            && a.chunk_len == b.chunk_len;
        if !same {
            return Err("the config differs from the checkpoint's in a key fixed for a run".into());
        }
        // Schedule keys (bc_updates, total_steps, lr, …) may change between legs.
        st.config = cfg.clone();
        truncate_log(&log, st.update).map_err(|e| e.to_string())?;
        Some(st)
    } else {
        None
    };
    checkpoint::write_atomic(&dir.join("config.toml"), cfg.to_toml().as_bytes())
        .map_err(|e| e.to_string())?;
    let mut tr = Trainer::new(cfg, root, state)?;
    if !log.exists() || !resume {
        checkpoint::write_atomic(&log, format!("{}\n", LOG_COLUMNS.join(",")).as_bytes())
            .map_err(|e| e.to_string())?;
    }
    let total = tr.total_updates();
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} updates  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(tr.st.update);
        Some(b)
    } else {
        None
    };
    let leg_start = Instant::now();
    let mut last_ck = Instant::now();
    let mut done_here = 0u64;
    while tr.st.update < total {
        let mut mx = tr.update()?;
        done_here += 1;
        let cfg = tr.cfg().clone();
        let last = tr.st.update >= total
            || opts.max_updates.is_some_and(|n| done_here >= n)
            || opts
                .max_secs
                .is_some_and(|s| leg_start.elapsed().as_secs_f64() >= s);
        if !opts.no_validation && (tr.st.update % cfg.val_every.max(1) == 0 || last) {
            let v = tr.validate()?;
            mx.set("val/tracking_error", v.tracking);
            mx.set("val/occupancy_error", v.occupancy);
            mx.set("val/flow_error", v.flow);
            mx.set("val/episode_reward", v.reward);
        }
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&log)
            .map_err(|e| e.to_string())?;
        writeln!(f, "{}", csv_row(&mx)).map_err(|e| e.to_string())?;
        if let Some(b) = &bar {
            b.set_position(tr.st.update);
            b.set_message(format!(
                "reward {:.1}  val track {:.2} m  {:.0} samples/s",
                mx.get("charts/episode_reward"),
                mx.get("val/tracking_error"),
                mx.get("perf/samples_per_s")
            ));
        }
        let ck_due = last_ck.elapsed().as_secs() >= cfg.checkpoint_secs;
        if tr.at_boundary() && (ck_due || last) {
            checkpoint::save(&ck, &tr.st)?;
            last_ck = Instant::now();
        }
        if last && tr.at_boundary() {
            break;
        }
    }
    if tr.at_boundary() {
        checkpoint::save(&ck, &tr.st)?;
    }
    if let Some(b) = bar {
        b.finish();
    }
    Ok(tr)
}

/// Default run directory of a config: `weights/runs/<name>`.
pub fn default_dir(root: &Path, cfg: &TrainConfig) -> PathBuf {
    root.join("weights").join("runs").join(&cfg.name)
}

/// Zeroes the entries of every actor tensor but the two heads' in `g` (`actor_heads_only`).
/// Applied to the gradient and to Adam's first moment, so the step leaves the trunk exactly as
/// it is (a zero gradient on a zero moment is a zero step, whatever the second moment).
pub fn keep_heads_only(actor: &ParamStore, g: &mut [f32]) {
    for s in &actor.specs {
        if !s.name.starts_with("head_") {
            if let Some(r) = g.get_mut(s.offset..s.offset + s.len()) {
                r.fill(0.0);
            }
        }
    }
}

//! MAPPO, readable top to bottom (CleanRL's `ppo.py` shape): the run's state and SEEDING, then
//! per update the phases ROLLOUT → VALUES → GAE → UPDATE, then the leg loop that does
//! LOG / VALIDATE / CHECKPOINT.
//!
//! * One shared actor (the runtime's architecture), one separately parameterised centralised
//!   critic ([`crate::model::critic_forward`]); separate Adam states and grad-norm clips, as the
//!   reference's separate actor / critic optimisers.
//! * Clipped surrogate on the joint log-probability of the two heads, GAE, value normalisation,
//!   clipped value loss (½·max of squared errors, in normalised space), advantages normalised
//!   over the rollout, an entropy bonus per head.
//! * The warm start (behaviour cloning with DAgger, a decaying imitation term, critic-only
//!   updates) enters only as the update's [`Phase`] (see [`crate::warmstart`]).
//! * Rollouts act through the runtime's f32 reference on a rayon pool; the critic's values
//!   run per world on the same pool; each minibatch's gradient is computed in
//!   `update_shards` shards on the pool (burn's flex backend, built without its `rayon`
//!   feature, runs every op on one thread, so the cores are used by running independent
//!   autodiff graphs side by side), largest first, and summed in shard order.
//! * Team sizes may differ between worlds (`robots = [lo, hi]`): a minibatch pads its teams
//!   to the largest, masks the padding out of team attention and the critic's attention, and
//!   divides every loss term by its live count.
//! * Exact resume: a checkpoint is only written at an episode boundary of every world (worlds
//!   step in lockstep and rollouts divide the horizon), so the whole training state is the
//!   parameters, the optimiser moments, the value normaliser and two counters; everything
//!   random derives from (seed, update). Resuming reproduces the uninterrupted run bit for bit.
use crate::checkpoint::{self, TrainState};
use crate::config::{Credit, TrainConfig};
use crate::error::{Result, TrainError};
use crate::gae::{gae, ValueNorm};
use crate::log::{csv_row, truncate_log, Metrics, LOG_COLUMNS};
use crate::model::{self, CriticBatch, Net};
use crate::params::{clip_grad_norm, Adam, ParamStore, CRITIC_HUM_IN, CRITIC_SELF};
use crate::rollout::{actor_batch, norm_of, rollout_env, scenarios, EnvBuf, RolloutCtx, Slot};
use crate::validate::{validate, ValResult};
use crate::warmstart::{self, Phase};
use crate::worlds::Worlds;
use burn::tensor::{Device, Tensor};
use cisense_runtime::policy::arch::{D, N_SPEEDS, N_TURNS};
use cisense_runtime::policy::features::Norm;
use cisense_runtime::policy::float::FloatWeights;
use cisense_runtime::shield::Shield;
use cisense_sim_host::scenario::rng::{substream, Rng};
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use rand_core::RngCore;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Adam's β₁, β₂ and ε (PyTorch's defaults but ε, which is the reference's 1e-5).
pub const ADAM: (f64, f64, f64) = (0.9, 0.999, 1e-5);

/// A training run in memory.
pub struct Trainer {
    /// The checkpointed state.
    pub st: TrainState,
    /// Training scenario.
    pub scenario: Scenario,
    /// Validation scenario.
    pub val_scenario: Scenario,
    /// The validation site (the scenario's own map; also the training site without
    /// `map_seeds`).
    pub site: Arc<Site>,
    /// The validation site's wall shield (`shield = true`).
    pub val_shield: Option<Arc<Shield>>,
    /// The training buildings and the per-episode draw.
    pub worlds: Worlds,
    /// Feature normalisation.
    pub norm: Norm,
    envs: Vec<Slot>,
    /// One rollout buffer per world, shaped `(steps, agents, …)`.
    bufs: Vec<EnvBuf>,
    device: Device,
    pool: rayon::ThreadPool,
}

impl Trainer {
    /// A fresh run (seeded init) or one continued from `resume`.
    pub fn new(cfg: TrainConfig, root: &Path, resume: Option<TrainState>) -> Result<Trainer> {
        cfg.validate()?;
        let (scenario, val_scenario) = scenarios(&cfg, root)?;
        let site = Site::generate(&scenario).map_err(TrainError::sim)?;
        site.warm_routes();
        let norm = norm_of(&scenario);
        // ---- SEEDING -----------------------------------------------------------------------
        let st = match resume {
            Some(st) => st,
            None => {
                let (actor, critic, value_norm) = match cfg.init_path(root) {
                    Some(p) => {
                        let from = checkpoint::load(&p)?;
                        // A paper-only actor (the shipped marl-n5) continues in paper mode.
                        if from.actor.is_legacy_paper()
                            && cfg.obs != crate::config::ObsConfig::Paper
                        {
                            return Err(TrainError::Invalid(format!(
                                "init_from {}: a paper-observation actor; set obs = \"paper\"",
                                p.display()
                            )));
                        }
                        (from.actor.widened(), from.critic, from.value_norm)
                    }
                    None => {
                        let mut rng = substream(cfg.seed, "train.init", 0);
                        let actor = ParamStore::actor(&mut rng);
                        let critic = ParamStore::critic(&mut rng, cfg.credit == Credit::Detections);
                        (actor, critic, ValueNorm::default())
                    }
                };
                TrainState {
                    adam_actor: Adam::new(actor.len()),
                    adam_critic: Adam::new(critic.len()),
                    actor,
                    critic,
                    value_norm,
                    update: 0,
                    env_steps: 0,
                    wall_s: 0.0,
                    config: cfg.clone(),
                }
            }
        };
        if st.critic.has_linear(CRITIC_SELF) != (cfg.credit == Credit::Detections) {
            return Err(TrainError::Invalid(format!(
                "credit = {:?} needs a {} critic; this run's critic has {} value per team-step \
                 (set credit as the run that wrote the critic did)",
                cfg.credit,
                if cfg.credit == Credit::Detections {
                    "per-robot"
                } else {
                    "team"
                },
                if st.critic.has_linear(CRITIC_SELF) {
                    "one per robot, not one"
                } else {
                    "one"
                },
            )));
        }
        let horizon = scenario.episode.horizon as u64;
        let per_env = st.update * cfg.rollout_steps as u64;
        if per_env % horizon != 0 {
            return Err(TrainError::Checkpoint(
                "checkpoint is not at an episode boundary".into(),
            ));
        }
        let episode = per_env / horizon;
        let threads = match cfg.rollout_threads {
            0 => rayon::current_num_threads(),
            t => t,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| TrainError::Usage(e.to_string()))?;
        let worlds = Worlds::new(&cfg, &scenario, &site)?;
        let mut envs = Vec::with_capacity(cfg.num_envs);
        for e in 0..cfg.num_envs {
            let d = worlds.draw(e, episode);
            let env = worlds.env(&d, cfg.reward_detections.into())?;
            let teacher = warmstart::teacher(&cfg, &site);
            envs.push(Slot::from_env(e, env, episode, worlds.shield(&d), teacher));
        }
        let val_shield = match (&cfg.map_seeds, cfg.shield) {
            (_, false) => None,
            (None, true) => worlds.buildings[0].shield.clone(),
            (Some(_), true) => Some(Arc::new(
                cisense_sim_host::planners::shield::for_site(&site.map.grid, &val_scenario)
                    .map_err(|e| TrainError::Invalid(format!("shield: {e:?}")))?,
            )),
        };
        let m = scenario.humans.count;
        let bufs = (0..cfg.num_envs)
            .map(|_| {
                EnvBuf::with_credit(
                    cfg.rollout_steps,
                    cfg.robots.hi,
                    m,
                    cfg.chunk_len,
                    cfg.credit == Credit::Detections,
                )
            })
            .collect();
        Ok(Trainer {
            st,
            scenario,
            val_scenario,
            site,
            val_shield,
            worlds,
            norm,
            envs,
            bufs,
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

    /// Whether the worlds are all at an episode start (a checkpoint may be written).
    pub fn at_boundary(&self) -> bool {
        let per_env = self.st.update * self.cfg().rollout_steps as u64;
        per_env % u64::from(self.scenario.episode.horizon) == 0
    }

    /// The actor as runtime float weights.
    pub fn float_weights(&self) -> FloatWeights<Vec<f32>> {
        self.st.float_weights(self.norm)
    }

    /// Validation of the current actor (greedy, float; behind the shield when the run
    /// trains behind it) on the validation seeds.
    pub fn validate(&self) -> Result<ValResult> {
        let fw = self.float_weights().host_packed();
        let (n, vs, site) = (self.cfg().val_episodes, &self.val_scenario, &self.site);
        let sh = self.val_shield.clone();
        self.pool.install(|| validate(vs, site, n, &fw, sh))
    }

    /// One full update (rollout → values → GAE → epochs of minibatches); returns metrics.
    pub fn update(&mut self) -> Result<Metrics> {
        let cfg = self.st.config.clone();
        let phase = warmstart::phase(&cfg, self.st.update);
        let mut mx = Metrics::default();
        mx.set("charts/phase", if phase.cloning { 0.0 } else { 1.0 });
        let (t_len, e_len, m, l) = (
            cfg.rollout_steps,
            cfg.num_envs,
            self.scenario.humans.count,
            cfg.chunk_len,
        );
        // ---- ROLLOUT -----------------------------------------------------------------------
        let t0 = Instant::now();
        // The same weights with a packed copy of each matrix for the host's vector kernel
        // (the same bits, built once per update; runtime `policy::float::packed`).
        let fw = self.float_weights().host_packed();
        let cx = RolloutCtx {
            fw: &fw,
            worlds: &self.worlds,
            seed: cfg.seed,
            envs: e_len,
            update: self.st.update,
            steps: t_len,
            chunk: l,
            reward: cfg.reward,
            credit: cfg.credit,
            task_weights: cfg.task_weights,
            teacher_beta: phase.beta,
            labels: phase.labels(),
        };
        let (envs, bufs) = (&mut self.envs, &mut self.bufs);
        let res: Vec<Result<()>> = self.pool.install(|| {
            envs.par_iter_mut()
                .zip(bufs.par_iter_mut())
                .map(|(e, b)| rollout_env(&cx, e, b))
                .collect()
        });
        res.into_iter().collect::<Result<Vec<()>>>()?;
        let rollout_s = t0.elapsed().as_secs_f64();
        let finished: Vec<f32> = self.bufs.iter().flat_map(|b| b.finished.clone()).collect();
        mx.set("charts/episodes", finished.len() as f64);
        mx.set(
            "charts/episode_reward",
            if finished.is_empty() {
                f64::NAN
            } else {
                finished.iter().map(|v| f64::from(*v)).sum::<f64>() / finished.len() as f64
            },
        );
        let per_task =
            |k: usize| self.bufs.iter().map(|b| b.task_rewards[k]).sum::<f64>() / e_len as f64;
        mx.set("charts/reward_tracking", per_task(0));
        mx.set("charts/reward_occupancy", per_task(1));
        mx.set("charts/reward_flow", per_task(2));
        let robot_steps: usize = self.bufs.iter().map(|b| b.agents * t_len).sum();
        let shielded: u64 = self.bufs.iter().map(|b| b.shielded).sum();
        mx.set("charts/shielded_frac", shielded as f64 / robot_steps as f64);
        mx.set(
            "charts/team_size",
            self.bufs.iter().map(|b| b.agents as f64).sum::<f64>() / e_len as f64,
        );
        // ---- VALUES (critic, no graph) ----------------------------------------------------
        let t1 = Instant::now();
        let critic = &self.st.critic;
        let vraw: Vec<Vec<f32>> = self.pool.install(|| {
            self.bufs
                .par_iter()
                .map(|b| {
                    let cnet = Net::new(critic, &Device::flex(), false);
                    let n = b.agents;
                    let cb = CriticBatch {
                        samples: t_len + 1,
                        agents: n,
                        humans: m,
                        h_int: b.h_int[..(t_len + 1) * n * D].to_vec(),
                        hum: b.chum.clone(),
                        live: vec![],
                        per_robot: b.per_robot,
                    };
                    model::to_vec(model::critic_forward(&cnet, &cb))
                })
                .collect()
        });
        // ---- GAE (per value column: the team, or each robot) ------------------------------
        for (b, vr) in self.bufs.iter_mut().zip(&vraw) {
            for (v, r) in b.values.iter_mut().zip(vr) {
                *v = self.st.value_norm.denormalize(*r);
            }
            let c = b.columns();
            if !b.per_robot {
                gae(
                    &b.reward,
                    &b.values,
                    &b.done,
                    cfg.gamma,
                    cfg.gae_lambda,
                    &mut b.adv,
                    &mut b.ret,
                );
            } else {
                let col = |x: &[f32], len: usize, i: usize| -> Vec<f32> {
                    (0..len).map(|t| x[t * c + i]).collect()
                };
                let (mut adv, mut ret) = (vec![0.0; t_len], vec![0.0; t_len]);
                for i in 0..c {
                    let (r, v) = (col(&b.reward, t_len, i), col(&b.values, t_len + 1, i));
                    gae(
                        &r,
                        &v,
                        &b.done,
                        cfg.gamma,
                        cfg.gae_lambda,
                        &mut adv,
                        &mut ret,
                    );
                    for t in 0..t_len {
                        b.adv[t * c + i] = adv[t];
                        b.ret[t * c + i] = ret[t];
                    }
                }
            }
        }
        let valid = |b: &EnvBuf| t_len * b.columns();
        let all_ret: Vec<f32> = self
            .bufs
            .iter()
            .flat_map(|b| b.ret[..valid(b)].to_vec())
            .collect();
        self.st.value_norm.update(&all_ret);
        let adv_norm = {
            let a: Vec<f64> = self
                .bufs
                .iter()
                .flat_map(|b| b.adv[..valid(b)].iter().map(|v| f64::from(*v)))
                .collect();
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let var = a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / a.len() as f64;
            (mean as f32, var.sqrt() as f32)
        };
        let values_s = t1.elapsed().as_secs_f64();
        // ---- UPDATE: epochs × minibatches of whole chunks ----------------------------------
        let t2 = Instant::now();
        let mut chunks: Vec<(usize, usize)> = (0..e_len)
            .flat_map(|e| (0..t_len / l).map(move |c| (e, c)))
            .collect();
        let mut rng = substream(cfg.seed, "train.shuffle", self.st.update);
        let mut sums = [0.0f64; 9];
        let mut count = 0.0f64;
        for _epoch in 0..cfg.epochs {
            shuffle(&mut chunks, &mut rng);
            let per = chunks.len() / cfg.minibatches;
            for mb in 0..cfg.minibatches {
                let end = if mb + 1 == cfg.minibatches {
                    chunks.len()
                } else {
                    (mb + 1) * per
                };
                let s = self.minibatch_step(&chunks[mb * per..end], &phase, adv_norm, &vraw)?;
                for (a, b) in sums.iter_mut().zip(s) {
                    *a += b;
                }
                count += 1.0;
            }
        }
        let update_s = t2.elapsed().as_secs_f64();
        // ---- METRICS -----------------------------------------------------------------------
        for (k, v) in STEP_METRICS.iter().zip(sums) {
            mx.set(k, v / count);
        }
        if phase.cloning {
            mx.set("losses/policy_loss", f64::NAN);
            mx.set("losses/approx_kl", f64::NAN);
            mx.set("losses/clipfrac", f64::NAN);
        } else if phase.imitation <= 0.0 {
            mx.set("losses/bc_loss", f64::NAN);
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

    /// One gradient step on the chunks `sel`; returns the metrics in [`STEP_METRICS`] order.
    ///
    /// The minibatch is cut into `update_shards` contiguous shards whose gradients are computed
    /// on the rollout pool's threads and summed in shard order. Every shard's loss is a sum
    /// over its rows divided by the whole minibatch's count (live robot-rows for the policy
    /// terms, team-steps for the value term), so the shards' gradients add up to the
    /// minibatch's gradient; the result depends on the shard count (float rounding), never on
    /// the thread count.
    fn minibatch_step(
        &mut self,
        sel: &[(usize, usize)],
        phase: &Phase,
        adv_norm: (f32, f32),
        vraw: &[Vec<f32>],
    ) -> Result<[f64; 9]> {
        let cfg = self.st.config.clone();
        let l = cfg.chunk_len;
        let sorted = by_team_size(sel, &self.bufs);
        let parts = shards(&sorted, &self.bufs, cfg.update_shards);
        let rows: usize = sel.iter().map(|&(e, _)| self.bufs[e].agents * l).sum();
        let values: usize = sel.iter().map(|&(e, _)| self.bufs[e].columns() * l).sum();
        let totals = Totals {
            rows: rows as f32,
            samples: values as f32,
        };
        let cx = ShardCtx {
            bufs: &self.bufs,
            st: &self.st,
            m: self.scenario.humans.count,
            phase,
            adv_norm,
            vraw,
            totals,
            device: &self.device,
        };
        let outs = self.run_shards(&cx, &parts);
        let mut ga = vec![0.0f32; self.st.actor.len()];
        let mut gc = vec![0.0f32; self.st.critic.len()];
        let mut pre = [0.0f64; 7];
        for o in &outs {
            for (a, b) in ga.iter_mut().zip(&o.ga) {
                *a += b;
            }
            for (a, b) in gc.iter_mut().zip(&o.gc) {
                *a += b;
            }
            for (a, b) in pre.iter_mut().zip(o.metrics) {
                *a += b;
            }
        }
        if phase.cloning {
            pre[0] = f64::NAN;
        } else if phase.imitation <= 0.0 {
            pre[2] = f64::NAN;
        }
        let na = clip_grad_norm(&mut ga, cfg.max_grad_norm);
        let nc = clip_grad_norm(&mut gc, cfg.max_grad_norm);
        if !(na.is_finite() && nc.is_finite()) {
            return Err(TrainError::NonFinite(self.st.update));
        }
        let (b1, b2, eps) = ADAM;
        if phase.actor_steps {
            self.st
                .adam_actor
                .step(&mut self.st.actor.data, &ga, cfg.lr, b1, b2, eps);
        }
        self.st
            .adam_critic
            .step(&mut self.st.critic.data, &gc, cfg.lr, b1, b2, eps);
        let mut out = [f64::from(na); 9];
        out[..7].copy_from_slice(&pre);
        out[8] = f64::from(nc);
        Ok(out)
    }

    /// Every shard's gradient, in shard order. The pool's threads take the shards largest
    /// first (chunks × padded team size, the rows of its graph), each the next one left, so the
    /// last shard to finish is a small one; parts sorted by team size would otherwise leave the
    /// largest teams' shards at the tail. Which thread computes a shard changes nothing in it,
    /// and the caller sums them in shard order: the same bits as any other schedule.
    fn run_shards(&self, cx: &ShardCtx<'_>, parts: &[&[(usize, usize)]]) -> Vec<ShardOut> {
        let cost = |p: &[(usize, usize)]| {
            p.iter()
                .map(|&(e, _)| self.bufs[e].agents)
                .max()
                .unwrap_or(0)
                * p.len()
        };
        let mut order: Vec<usize> = (0..parts.len()).collect();
        order.sort_by_key(|&i| (std::cmp::Reverse(cost(parts[i])), i));
        let next = AtomicUsize::new(0);
        let slots: Vec<Mutex<Option<ShardOut>>> = parts.iter().map(|_| Mutex::new(None)).collect();
        self.pool.broadcast(|_| {
            while let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
                let out = shard_grad(cx, parts[i]);
                *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(out);
            }
        });
        slots
            .into_iter()
            .map(|m| {
                let out = m.into_inner().unwrap_or_else(|e| e.into_inner());
                out.expect("the broadcast computes every shard")
            })
            .collect()
    }
}

/// The minibatch's chunks ordered by team size (stable: chunks of one size keep their order).
fn by_team_size(sel: &[(usize, usize)], bufs: &[EnvBuf]) -> Vec<(usize, usize)> {
    let mut v = sel.to_vec();
    v.sort_by_key(|&(e, _)| bufs[e].agents);
    v
}

/// The shards of a minibatch sorted by team size: one per team size — a shard pads its teams
/// to its largest, so mixing sizes would spend the update on padding robots (with teams of
/// 2–8 drawn per episode, ≈ 40 % of a mixed minibatch's rows) — then the largest shard halved
/// until there are at least `k` (both cores busy when one size fills the minibatch, and
/// exactly the `k = 2` halves of a one-size minibatch as before). The gradient is the same sum
/// in any partition; only its float rounding depends on it, never on the thread count.
fn shards<'a>(
    sorted: &'a [(usize, usize)],
    bufs: &[EnvBuf],
    k: usize,
) -> Vec<&'a [(usize, usize)]> {
    let mut parts: Vec<&[(usize, usize)]> = sorted
        .chunk_by(|a, b| bufs[a.0].agents == bufs[b.0].agents)
        .collect();
    while parts.len() < k.min(sorted.len()) {
        let (i, _) = parts
            .iter()
            .enumerate()
            .max_by_key(|&(i, p)| (p.len(), std::cmp::Reverse(i)))
            .unwrap_or((0, &sorted));
        let (a, b) = parts[i].split_at(parts[i].len() / 2);
        parts.splice(i..=i, [a, b]);
    }
    parts
}

/// A minibatch's counts, the denominators of every shard's loss terms.
#[derive(Clone, Copy)]
struct Totals {
    /// Live robot-rows (policy, entropy, imitation, KL and clip fraction).
    rows: f32,
    /// Values: team-steps, or live robot-steps with the `detections` credit (value loss).
    samples: f32,
}

/// What a shard's gradient reads (shared by the shards' threads).
struct ShardCtx<'a> {
    bufs: &'a [EnvBuf],
    st: &'a TrainState,
    m: usize,
    phase: &'a Phase,
    adv_norm: (f32, f32),
    vraw: &'a [Vec<f32>],
    totals: Totals,
    device: &'a Device,
}

/// A shard's gradients and its share of the metrics (already divided by the totals).
struct ShardOut {
    ga: Vec<f32>,
    gc: Vec<f32>,
    metrics: [f64; 7],
}

/// Forward and backward over the chunks `sel` (one shard of a minibatch).
fn shard_grad(cx: &ShardCtx<'_>, sel: &[(usize, usize)]) -> ShardOut {
    let (cfg, st) = (&cx.st.config, cx.st);
    let (m, l) = (cx.m, cfg.chunk_len);
    let (adv_mean, adv_std) = cx.adv_norm;
    let b_len = sel.len();
    // Gather the shard, step-major: row (τ, chunk, robot), teams padded to the largest.
    let ab = actor_batch(cx.bufs, sel, l);
    let n = ab.agents;
    let rows = l * b_len * n;
    let per_robot = cfg.credit == Credit::Detections;
    let mut cb = CriticBatch {
        samples: l * b_len,
        agents: n,
        humans: m,
        h_int: vec![0.0; l * b_len * n * D],
        hum: Vec::with_capacity(l * b_len * m * CRITIC_HUM_IN),
        live: Vec::with_capacity(l * b_len),
        per_robot,
    };
    let cols = cb.columns();
    let mut act_s = vec![0u8; rows];
    let mut act_t = vec![0u8; rows];
    let mut lab_s = vec![0u8; rows];
    let mut lab_t = vec![0u8; rows];
    let mut old_logp = vec![0.0f32; rows];
    let mut adv = vec![0.0f32; rows];
    let mut w = vec![0.0f32; rows];
    // Value targets `[S, cols]`; with per-robot values the padding robots' weight is 0.
    let mut vold = vec![0.0f32; l * b_len * cols];
    let mut ret = vec![0.0f32; l * b_len * cols];
    let mut vw = vec![0.0f32; l * b_len * cols];
    for tau in 0..l {
        for (bi, &(e, c)) in sel.iter().enumerate() {
            let b = &cx.bufs[e];
            let k = b.agents;
            let t = c * l + tau;
            let s = tau * b_len + bi;
            for i in 0..k {
                let (row, o) = (t * k + i, s * n + i);
                act_s[o] = b.act_speed[row];
                act_t[o] = b.act_turn[row];
                lab_s[o] = b.label_speed[row];
                lab_t[o] = b.label_turn[row];
                old_logp[o] = b.logp[row];
                adv[o] = (b.advantage(t, i) - adv_mean) / (adv_std + 1e-5);
                w[o] = 1.0;
            }
            let c = b.columns();
            for j in 0..c {
                let (src, dst) = (t * c + j, s * cols + j);
                vold[dst] = cx.vraw[e][src];
                ret[dst] = st.value_norm.normalize(b.ret[src]);
                vw[dst] = 1.0;
            }
            cb.h_int[s * n * D..(s * n + k) * D]
                .copy_from_slice(&b.h_int[t * k * D..(t + 1) * k * D]);
            cb.hum
                .extend_from_slice(&b.chum[t * m * CRITIC_HUM_IN..(t + 1) * m * CRITIC_HUM_IN]);
            cb.live.push(k as u8);
        }
    }
    let (rt, stot) = (cx.totals.rows, cx.totals.samples);
    // Forward: actor over the chunks from their stored hidden states, critic per step.
    let dev = cx.device.clone();
    let anet = Net::new(&st.actor, &dev, true);
    let cnet = Net::new(&st.critic, &dev, true);
    let out = model::actor_forward(&anet, &ab);
    let hs = model::head_stats(
        &out,
        model::one_hot(&act_s, N_SPEEDS, &dev),
        model::one_hot(&act_t, N_TURNS, &dev),
    );
    let w_t = model::tensor(w.clone(), [rows], &dev);
    // Value loss: clipped, ½·max of the squared errors, on normalised values.
    let s_len = l * b_len;
    let v = model::critic_forward(&cnet, &cb);
    let vold_t = model::tensor(vold, [s_len, cols], &dev);
    let ret_t = model::tensor(ret, [s_len, cols], &dev);
    let vclip = vold_t.clone() + (v.clone() - vold_t).clamp(-cfg.clip, cfg.clip);
    let e1 = (v - ret_t.clone()).powi_scalar(2);
    let e2 = (vclip - ret_t).powi_scalar(2);
    let verr = e1.max_pair(e2);
    let verr = if per_robot {
        verr * model::tensor(vw, [s_len, cols], &dev)
    } else {
        verr
    };
    let vloss = verr.sum() * (0.5 / stot);
    let ent_s = (hs.ent_speed.clone() * w_t.clone()).sum() / rt;
    let ent_t = (hs.ent_turn.clone() * w_t.clone()).sum() / rt;
    let old_t = model::tensor(old_logp, [rows], &dev);
    let logratio = hs.logp.clone() - old_t;
    let ratio = logratio.clone().exp();
    // The imitation term: NLL of the teacher's labels (a teacher needs one team size, so no
    // row is padding there).
    let imitation =
        || -(warmstart::label_logp(&out, &lab_s, &lab_t, &dev) * w_t.clone()).sum() / rt;
    // The loss: behaviour cloning (imitation + value) during the warm start, else the
    // clipped surrogate − entropy bonus + value, plus the decaying imitation term.
    let (loss, ploss, bcloss) = if cx.phase.cloning {
        let bcl = imitation();
        let b = scalar(&bcl);
        (bcl + vloss.clone() * cfg.value_coef, 0.0, b)
    } else {
        let adv_t = model::tensor(adv, [rows], &dev);
        let s1 = ratio.clone() * adv_t.clone();
        let s2 = ratio.clone().clamp(1.0 - cfg.clip, 1.0 + cfg.clip) * adv_t;
        let pl = -(s1.min_pair(s2) * w_t.clone()).sum() / rt;
        let loss = pl.clone() - ent_s.clone() * cfg.ent_speed - ent_t.clone() * cfg.ent_turn
            + vloss.clone() * cfg.value_coef;
        let p = scalar(&pl);
        if cx.phase.imitation > 0.0 {
            let bcl = imitation();
            let b = scalar(&bcl);
            (loss + bcl * cx.phase.imitation, p, b)
        } else {
            (loss, p, 0.0)
        }
    };
    // Diagnostics: approximate KL ((r − 1) − log r) and the clipped fraction (live rows).
    let lr_host = model::to_vec(logratio.detach());
    let (mut kl, mut cf) = (0.0f64, 0.0f64);
    for (x, wi) in lr_host.iter().zip(&w) {
        if *wi == 0.0 {
            continue;
        }
        let r = f64::from(*x).exp();
        kl += (r - 1.0) - f64::from(*x);
        if (r - 1.0).abs() > f64::from(cfg.clip) {
            cf += 1.0;
        }
    }
    let metrics = [
        ploss,
        scalar(&vloss),
        bcloss,
        scalar(&ent_s),
        scalar(&ent_t),
        kl / f64::from(rt),
        cf / f64::from(rt),
    ];
    let grads = loss.backward();
    ShardOut {
        ga: anet.grads(&grads, &st.actor),
        gc: cnet.grads(&grads, &st.critic),
        metrics,
    }
}

/// The per-minibatch metrics, averaged over the update's minibatches.
const STEP_METRICS: [&str; 9] = [
    "losses/policy_loss",
    "losses/value_loss",
    "losses/bc_loss",
    "losses/entropy_speed",
    "losses/entropy_turn",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/grad_norm_actor",
    "losses/grad_norm_critic",
];

/// Fisher–Yates.
fn shuffle(chunks: &mut [(usize, usize)], rng: &mut Rng) {
    for i in (1..chunks.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        chunks.swap(i, j);
    }
}

fn scalar(t: &Tensor<1>) -> f64 {
    model::to_vec(t.clone().detach())
        .first()
        .map_or(f64::NAN, |v| f64::from(*v))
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

/// Keys fixed for the life of a run (they shape the buffers, the seeds or the world); the
/// others (schedule, learning rate, coefficients) may change between legs.
pub const FIXED_ON_RESUME: &[&str] = &[
    "seed",
    "scenario",
    "robots",
    "map_seeds",
    "own_map_share",
    "obs",
    "horizon",
    "num_envs",
    "rollout_steps",
    "chunk_len",
];

/// Runs (or continues) the training run in `dir`: `config.toml`, `log.csv`,
/// `checkpoint.bin` live there.
pub fn train(
    cfg: TrainConfig,
    dir: &Path,
    root: &Path,
    resume: bool,
    opts: &LegOptions,
) -> Result<Trainer> {
    std::fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    let ck = dir.join(checkpoint::FILE);
    let log = dir.join("log.csv");
    let state = if resume {
        let mut st = checkpoint::load(&ck)?;
        let (a, b) = (&st.config, &cfg);
        let same = a.seed == b.seed
            && a.scenario == b.scenario
            && a.robots == b.robots
            && a.map_seeds == b.map_seeds
            && a.own_map_share == b.own_map_share
            && a.horizon == b.horizon
            && a.num_envs == b.num_envs
            && a.rollout_steps == b.rollout_steps
            && a.chunk_len == b.chunk_len;
        if !same {
            return Err(TrainError::FixedOnResume(FIXED_ON_RESUME.join(", ")));
        }
        st.config = cfg.clone();
        truncate_log(&log, st.update).map_err(|e| TrainError::io(&log, e))?;
        Some(st)
    } else {
        None
    };
    let cfg_path = dir.join("config.toml");
    checkpoint::write_atomic(&cfg_path, cfg.to_toml().as_bytes())
        .map_err(|e| TrainError::io(&cfg_path, e))?;
    let mut tr = Trainer::new(cfg, root, state)?;
    if !log.exists() || !resume {
        checkpoint::write_atomic(&log, format!("{}\n", LOG_COLUMNS.join(",")).as_bytes())
            .map_err(|e| TrainError::io(&log, e))?;
    }
    let total = tr.total_updates();
    let bar = opts.progress.then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} updates  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(tr.st.update);
        b
    });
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
        // ---- VALIDATE ----------------------------------------------------------------------
        if !opts.no_validation && (tr.st.update % cfg.val_every.max(1) == 0 || last) {
            let v = tr.validate()?;
            mx.set("val/tracking_error", v.tracking);
            mx.set("val/occupancy_error", v.occupancy);
            mx.set("val/flow_error", v.flow);
            mx.set("val/episode_reward", v.reward);
        }
        // ---- LOG ---------------------------------------------------------------------------
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&log)
            .map_err(|e| TrainError::io(&log, e))?;
        writeln!(f, "{}", csv_row(&mx)).map_err(|e| TrainError::io(&log, e))?;
        if let Some(b) = &bar {
            b.set_position(tr.st.update);
            b.set_message(format!(
                "reward {:.1}  val track {:.2} m  {:.0} samples/s",
                mx.get("charts/episode_reward"),
                mx.get("val/tracking_error"),
                mx.get("perf/samples_per_s")
            ));
        }
        // ---- CHECKPOINT --------------------------------------------------------------------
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Shards hold one team size each (no padding robots), are halved until there are `k`,
    /// and a one-size minibatch splits as it always did: the two halves, in order.
    #[test]
    fn shards_are_one_team_size_each() {
        let bufs: Vec<EnvBuf> = [5, 2, 5, 8]
            .iter()
            .map(|&n| EnvBuf::new(4, n, 3, 2))
            .collect();
        let sel = [(3, 0), (0, 1), (1, 0), (2, 1), (0, 0), (3, 1)];
        let sorted = by_team_size(&sel, &bufs);
        assert_eq!(sorted, [(1, 0), (0, 1), (2, 1), (0, 0), (3, 0), (3, 1)]);
        let sizes = |parts: &[&[(usize, usize)]]| -> Vec<Vec<usize>> {
            parts
                .iter()
                .map(|p| p.iter().map(|&(e, _)| bufs[e].agents).collect())
                .collect()
        };
        let p = shards(&sorted, &bufs, 2);
        assert_eq!(sizes(&p), [vec![2], vec![5, 5, 5], vec![8, 8]]);
        let p = shards(&sorted, &bufs, 5);
        assert_eq!(sizes(&p), [vec![2], vec![5], vec![5], vec![5], vec![8, 8]]);
        assert_eq!(p.concat(), sorted);
        // One size: the halves `[0, len/2)`, `[len/2, len)` of the minibatch's own order.
        let one = [(0, 3), (2, 0), (0, 1), (2, 2), (0, 0)];
        let sorted = by_team_size(&one, &bufs);
        assert_eq!(sorted, one);
        assert_eq!(shards(&sorted, &bufs, 2), [&one[..2], &one[2..]]);
        assert_eq!(shards(&sorted, &bufs, 1), [&one[..]]);
    }
}

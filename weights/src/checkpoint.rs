//! Checkpoints: the whole training state in one small binary file, written atomically (temp
//! file in the same folder, fsync, rename), so a run stopped at any moment resumes from the
//! last complete checkpoint.
//!
//! Layout: `CISCKPT1`, a u64 (LE) header length, a JSON header (config, parameter specs,
//! counters, value normaliser, Adam step counts — serde_json writes floats so they read back
//! exactly), then the f32 arrays little-endian: actor, critic, actor m, actor v, critic m,
//! critic v.
use crate::config::TrainConfig;
use crate::error::{Result, TrainError};
use crate::gae::ValueNorm;
use crate::params::{Adam, ParamSpec, ParamStore};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// File name of the checkpoint inside a run folder.
pub const FILE: &str = "checkpoint.bin";
const MAGIC: &[u8; 8] = b"CISCKPT1";

impl TrainState {
    /// The actor as runtime float weights in the run's observation mode (`config.obs`; an
    /// actor of the format-1 paper layout — the shipped `marl-n5` runs — is paper mode).
    pub fn float_weights(
        &self,
        norm: cisense_runtime::policy::features::Norm,
    ) -> cisense_runtime::policy::float::FloatWeights<Vec<f32>> {
        let obs = if self.actor.is_legacy_paper() {
            cisense_runtime::policy::arch::Obs::Paper
        } else {
            self.config.obs.into()
        };
        self.actor.to_float_weights_as(norm, obs)
    }
}

/// Everything a run needs to continue exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainState {
    /// The run's config.
    pub config: TrainConfig,
    /// Actor parameters.
    pub actor: ParamStore,
    /// Critic parameters.
    pub critic: ParamStore,
    /// Actor optimiser.
    pub adam_actor: Adam,
    /// Critic optimiser.
    pub adam_critic: Adam,
    /// Value normaliser.
    pub value_norm: ValueNorm,
    /// Updates done.
    pub update: u64,
    /// World steps done.
    pub env_steps: u64,
    /// Seconds spent in updates so far (all legs).
    pub wall_s: f64,
}

/// The JSON header. The config is kept as JSON here so that a checkpoint written before a key
/// was retired still loads ([`TrainConfig::from_json`]).
#[derive(Serialize, Deserialize)]
struct Header {
    config: serde_json::Value,
    actor_specs: Vec<ParamSpec>,
    critic_specs: Vec<ParamSpec>,
    actor_len: usize,
    critic_len: usize,
    adam_actor_t: u64,
    adam_critic_t: u64,
    value_norm: ValueNorm,
    update: u64,
    env_steps: u64,
    wall_s: f64,
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

fn put(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// Serialises a state.
pub fn to_bytes(st: &TrainState) -> Vec<u8> {
    let h = Header {
        config: serde_json::to_value(&st.config).unwrap_or_default(),
        actor_specs: st.actor.specs.clone(),
        critic_specs: st.critic.specs.clone(),
        actor_len: st.actor.len(),
        critic_len: st.critic.len(),
        adam_actor_t: st.adam_actor.t,
        adam_critic_t: st.adam_critic.t,
        value_norm: st.value_norm.clone(),
        update: st.update,
        env_steps: st.env_steps,
        wall_s: st.wall_s,
    };
    let hj = serde_json::to_vec(&h).unwrap_or_default();
    let mut out = Vec::with_capacity(16 + hj.len() + 12 * (h.actor_len + h.critic_len));
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(hj.len() as u64).to_le_bytes());
    out.extend_from_slice(&hj);
    put(&mut out, &st.actor.data);
    put(&mut out, &st.critic.data);
    put(&mut out, &st.adam_actor.m);
    put(&mut out, &st.adam_actor.v);
    put(&mut out, &st.adam_critic.m);
    put(&mut out, &st.adam_critic.v);
    out
}

/// Parses a state.
pub fn from_bytes(b: &[u8]) -> Result<TrainState> {
    let bad = |m: &str| TrainError::Checkpoint(m.to_string());
    if b.len() < 16 || &b[..8] != MAGIC {
        return Err(bad("not a cisense checkpoint"));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&b[8..16]);
    let hl = usize::try_from(u64::from_le_bytes(len)).map_err(|_| bad("header length"))?;
    let hj = b
        .get(16..16usize.saturating_add(hl))
        .ok_or_else(|| bad("truncated header"))?;
    let h: Header = serde_json::from_slice(hj).map_err(|e| bad(&e.to_string()))?;
    let config = TrainConfig::from_json(h.config)?;
    let mut off = 16 + hl;
    let mut take = |n: usize| -> Result<Vec<f32>> {
        let s = b
            .get(off..off.saturating_add(4 * n))
            .ok_or_else(|| bad("truncated checkpoint"))?;
        off += 4 * n;
        Ok(s.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    };
    let actor = take(h.actor_len)?;
    let critic = take(h.critic_len)?;
    let am = take(h.actor_len)?;
    let av = take(h.actor_len)?;
    let cm = take(h.critic_len)?;
    let cv = take(h.critic_len)?;
    Ok(TrainState {
        config,
        actor: ParamStore {
            specs: h.actor_specs,
            data: actor,
        },
        critic: ParamStore {
            specs: h.critic_specs,
            data: critic,
        },
        adam_actor: Adam {
            m: am,
            v: av,
            t: h.adam_actor_t,
        },
        adam_critic: Adam {
            m: cm,
            v: cv,
            t: h.adam_critic_t,
        },
        value_norm: h.value_norm,
        update: h.update,
        env_steps: h.env_steps,
        wall_s: h.wall_s,
    })
}

/// The element-wise mean of the actor and critic parameters of `states` (weight averaging);
/// everything else (optimisers, value normaliser, counters, config) is the last state's.
/// Every state must have the same parameter layout.
pub fn average(states: &[TrainState]) -> Result<TrainState> {
    let last = states
        .last()
        .ok_or_else(|| TrainError::Usage("nothing to average".into()))?;
    let mut out = last.clone();
    for st in states {
        if st.actor.data.len() != last.actor.data.len()
            || st.critic.data.len() != last.critic.data.len()
        {
            return Err(TrainError::Checkpoint(format!(
                "update {}: parameter layout differs from update {}",
                st.update, last.update
            )));
        }
    }
    let k = states.len() as f64;
    for (i, v) in out.actor.data.iter_mut().enumerate() {
        *v = (states
            .iter()
            .map(|s| f64::from(s.actor.data[i]))
            .sum::<f64>()
            / k) as f32;
    }
    for (i, v) in out.critic.data.iter_mut().enumerate() {
        *v = (states
            .iter()
            .map(|s| f64::from(s.critic.data[i]))
            .sum::<f64>()
            / k) as f32;
    }
    Ok(out)
}

/// The actor's action heads (`head_speed`, `head_turn`: weights and biases).
pub const HEAD_TENSORS: [&str; 4] = ["head_speed.w", "head_speed.b", "head_turn.w", "head_turn.b"];

/// Temperature `t` folded into the actor: both heads' weights and biases divided by `t`, so
/// the new actor's logits are the old ones / `t` — the same greedy action in every state,
/// and its sampled policy is the old one sampled at temperature `t`. Why: PPO improves the
/// *sampled* policy while the product acts greedily; an imitation policy with 0.55 nats of
/// entropy per head samples much worse than it acts greedily (5.9 vs 4.6 m), so fine-tuning
/// starts from `t < 1`, where the two nearly coincide. Critic, optimiser and counters are kept.
pub fn temper(st: &TrainState, t: f32) -> Result<TrainState> {
    if !(t.is_finite() && t > 0.0) {
        return Err(TrainError::Usage(format!(
            "temperature must be finite and > 0, got {t}"
        )));
    }
    let mut out = st.clone();
    for name in HEAD_TENSORS {
        for v in out.actor.get_mut_checked(name)? {
            *v /= t;
        }
    }
    Ok(out)
}

/// A prior toward faster speeds folded into the actor: `b × k` added to the bias of speed
/// logit `k` (speeds in increasing order), so greedy picks a faster speed where the policy is
/// nearly indifferent. A logit adjustment (as for class-imbalanced classifiers), chosen on
/// selection scenarios, never on the evaluation suite. Why: the imitation student drives
/// 16 % slower than its teacher (0.88 vs 1.05 m/s) and stops more (30 % vs 21 % of
/// robot-steps), hesitating where the teacher's labels are split.
pub fn speed_prior(st: &TrainState, b: f32) -> Result<TrainState> {
    if !b.is_finite() {
        return Err(TrainError::Usage(format!(
            "speed prior must be finite, got {b}"
        )));
    }
    let mut out = st.clone();
    let bias = out.actor.get_mut_checked("head_speed.b")?;
    for (k, v) in bias.iter_mut().enumerate() {
        *v += b * k as f32;
    }
    Ok(out)
}

/// A prior toward driving straight folded into the actor: `c` added to the bias of the
/// middle turn logit (no turn; turn rates in increasing order, symmetric). Like
/// [`speed_prior`], a logit adjustment chosen on selection scenarios only: where the
/// imitation student is torn between turning and not, greedy then keeps its course.
pub fn turn_prior(st: &TrainState, c: f32) -> Result<TrainState> {
    if !c.is_finite() {
        return Err(TrainError::Usage(format!(
            "turn prior must be finite, got {c}"
        )));
    }
    let mut out = st.clone();
    let bias = out.actor.get_mut_checked("head_turn.b")?;
    let mid = bias.len() / 2;
    if let Some(v) = bias.get_mut(mid) {
        *v += c;
    }
    Ok(out)
}

/// Writes a checkpoint atomically.
pub fn save(path: &Path, st: &TrainState) -> Result<()> {
    write_atomic(path, &to_bytes(st)).map_err(|e| TrainError::io(path, e))
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<TrainState> {
    let b = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
    from_bytes(&b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header's f64s (the value normaliser's running moments) read back bit for bit, or a
    /// resumed run drifts from the uninterrupted one. The first value came out one ulp off
    /// with serde_json's default float parser (a resume test caught it in session 30).
    #[test]
    fn header_floats_read_back_exactly() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = vec![0.000_228_410_175_702_119_32_f64];
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // Finite doubles of every exponent from 2^-60 to 2^60.
            let bits = (x & 0x800f_ffff_ffff_ffff) | ((0x3c3 + (x >> 52) % 120) << 52);
            values.push(f64::from_bits(bits));
        }
        for v in values {
            let vn = ValueNorm {
                running_mean: v,
                running_mean_sq: v * v,
                ..ValueNorm::default()
            };
            let json = serde_json::to_vec(&vn).unwrap();
            let back: ValueNorm = serde_json::from_slice(&json).unwrap();
            assert_eq!(back.running_mean.to_bits(), v.to_bits(), "{v:e}");
            assert_eq!(back.running_mean_sq.to_bits(), (v * v).to_bits(), "{v:e}");
        }
    }
}

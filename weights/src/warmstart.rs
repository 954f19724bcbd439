//! The warm start of the shipped recipe: behaviour cloning with DAgger from a teacher planner,
//! then a decaying imitation term during MAPPO, then a few critic-only updates — everything
//! MAPPO ([`crate::mappo`]) needs to know about it is the [`Phase`] of an update.
//!
//! * **Teacher**: WS-DC whose goals follow the student's intent (`wsdci`,
//!   `cisense_sim_host::planners::wsd::WsdPlanner::intent_teacher`): coordinated waypoint
//!   sampling restricted to the policy's discrete actions, which gives a robot found off its
//!   track a new goal ahead of it instead of pulling it back — so it can label any state a
//!   student drives into.
//! * **DAgger** (`bc_beta_updates`): at update `u < bc_updates` a robot executes the teacher's
//!   action with probability β = max(0, 1 − u / bc_beta_updates), its own sample otherwise;
//!   the labels are always the teacher's action in the state actually visited. The loss is the
//!   cross-entropy to the labels (plus the critic's value loss, which trains throughout).
//! * **Imitation term** (`bc_aux_coef`, `bc_aux_updates`): after the warm start the same
//!   cross-entropy is added to the PPO loss with a weight decaying linearly to 0.
//! * **Critic-only updates** (`actor_freeze_updates`): the first MAPPO updates after the warm
//!   start step only the critic.
use crate::config::TrainConfig;
use crate::model::{self, ActorOut};
use burn::tensor::{Device, Tensor};
use cisense_runtime::policy::arch::{N_SPEEDS, N_TURNS};
use cisense_sim_host::planners::ws::WsSite;
use cisense_sim_host::planners::wsd::WsdPlanner;
use cisense_sim_host::planners::Planner;
use cisense_sim_host::world::Site;
use std::sync::Arc;

/// What the warm start asks of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// Behaviour cloning: the actor's loss is the imitation term alone (no policy gradient).
    pub cloning: bool,
    /// DAgger's β for this update's rollout (0 after the warm start: the student drives).
    pub beta: f32,
    /// Weight of the imitation term in the PPO loss after the warm start (0 = off).
    pub imitation: f32,
    /// Whether the actor takes an optimiser step (false during the critic-only updates).
    pub actor_steps: bool,
}

impl Phase {
    /// Whether this update's rollout needs the teacher's labels.
    pub fn labels(&self) -> bool {
        self.cloning || self.imitation > 0.0
    }
}

/// The phase of update `update` (0-based) under `cfg`.
pub fn phase(cfg: &TrainConfig, update: u64) -> Phase {
    let cloning = update < cfg.bc_updates;
    let beta = if !cloning {
        0.0
    } else if cfg.bc_beta_updates == 0 {
        1.0
    } else {
        (1.0 - update as f32 / cfg.bc_beta_updates as f32).max(0.0)
    };
    let imitation = if cloning || cfg.bc_aux_coef <= 0.0 || cfg.bc_aux_updates == 0 {
        0.0
    } else {
        let k = (update - cfg.bc_updates) as f32 / cfg.bc_aux_updates as f32;
        cfg.bc_aux_coef * (1.0 - k).max(0.0)
    };
    let frozen = !cloning && update < cfg.bc_updates + cfg.actor_freeze_updates;
    Phase {
        cloning,
        beta,
        imitation,
        actor_steps: !frozen,
    }
}

/// The teacher of a run that uses one (a warm start or an imitation term), one per world.
pub fn teacher(cfg: &TrainConfig, site: &Arc<Site>) -> Option<Box<dyn Planner>> {
    if cfg.bc_updates == 0 {
        return None;
    }
    Some(Box::new(WsdPlanner::intent_teacher(Arc::new(WsSite::new(
        site,
    )))))
}

/// The imitation loss: the mean negative log-likelihood of the teacher's labels under the
/// actor's joint (speed, turn) distribution, on the minibatch's rows.
pub fn imitation_loss(
    out: &ActorOut,
    label_speed: &[u8],
    label_turn: &[u8],
    dev: &Device,
) -> Tensor<1> {
    -label_logp(out, label_speed, label_turn, dev).mean()
}

/// The student's joint log-probability of the teacher's labels, per row.
pub fn label_logp(
    out: &ActorOut,
    label_speed: &[u8],
    label_turn: &[u8],
    dev: &Device,
) -> Tensor<1> {
    model::head_stats(
        out,
        model::one_hot(label_speed, N_SPEEDS, dev),
        model::one_hot(label_turn, N_TURNS, dev),
    )
    .logp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_schedule() {
        // marl-n5-wsdci: 150 cloning updates, β over 75, imitation 0.3 over 200 updates.
        let cfg = TrainConfig {
            bc_updates: 150,
            bc_beta_updates: 75,
            bc_aux_coef: 0.3,
            bc_aux_updates: 200,
            actor_freeze_updates: 10,
            ..TrainConfig::default()
        };
        let p0 = phase(&cfg, 0);
        assert!(p0.cloning && p0.beta == 1.0 && p0.imitation == 0.0 && p0.labels());
        assert_eq!(phase(&cfg, 30).beta, 0.6);
        assert_eq!(phase(&cfg, 100).beta, 0.0);
        let m = phase(&cfg, 150);
        assert!(!m.cloning && m.beta == 0.0 && m.imitation == 0.3 && !m.actor_steps);
        assert!(phase(&cfg, 160).actor_steps);
        assert!((phase(&cfg, 250).imitation - 0.15).abs() < 1e-6);
        assert_eq!(phase(&cfg, 350).imitation, 0.0);
        assert!(!phase(&cfg, 350).labels());
        // No warm start: plain MAPPO from the first update.
        let plain = phase(&TrainConfig::default(), 0);
        assert!(!plain.cloning && plain.actor_steps && !plain.labels());
    }
}

//! The learned policy as sim-host planners, so validation and evaluation score it through the
//! same episode runner (noisy detections, the runtime's belief and metrics) as every baseline.
//!
//! * [`FloatPlanner`] — the runtime's f32 reference, greedy (validation during training).
//! * [`QuantPlanner`] — the runtime's quantised [`Policy`] from a `.cisw` blob, greedy: the
//!   very code a robot runs (`marl-raw`; with [`QuantPlanner::shielded`] behind the sim-host's
//!   wall shield, `cisense eval`'s `marl`).
use crate::rollout::{sample, team_forward};
use cisense_runtime::policy::arch::D;
use cisense_runtime::policy::float::{argmax_f32, FloatWeights};
use cisense_runtime::policy::QLogits;
use cisense_runtime::shield::Shield;
use cisense_runtime::{Action, Message, Policy, Weights};
use cisense_sim_host::planners::{Command, EpisodeContext, Observation, Planner};
use cisense_sim_host::scenario::rng::{stream, Rng};
use std::sync::Arc;

/// Greedy f32 reference policy for a team.
pub struct FloatPlanner<'w, T> {
    fw: &'w FloatWeights<T>,
    state: Vec<([f32; D], [f32; D])>,
    sample: Option<Rng>,
    shield: Option<Arc<Shield>>,
}

impl<'w, T> FloatPlanner<'w, T> {
    /// A greedy planner over float weights.
    pub fn new(fw: &'w FloatWeights<T>) -> Self {
        FloatPlanner {
            fw,
            state: vec![],
            sample: None,
            shield: None,
        }
    }

    /// Greedy actions behind the runtime's wall shield (as `cisense eval`'s `marl`); the
    /// shield ranks the float logits on the quantised heads' 2⁻¹² grid.
    pub fn shielded(fw: &'w FloatWeights<T>, shield: Arc<Shield>) -> Self {
        FloatPlanner {
            shield: Some(shield),
            ..FloatPlanner::new(fw)
        }
    }

    /// A planner that samples its actions (stream `"planner.marl-sample"` of the episode seed).
    pub fn sampling(fw: &'w FloatWeights<T>) -> Self {
        FloatPlanner {
            fw,
            state: vec![],
            sample: Some(stream(0, "planner.marl-sample")),
            shield: None,
        }
    }
}

impl<T: AsRef<[f32]> + Sync> Planner for FloatPlanner<'_, T> {
    fn name(&self) -> &str {
        "marl-float"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.state = vec![([0.0; D], [0.0; D]); ctx.robots.len()];
        if self.sample.is_some() {
            self.sample = Some(stream(ctx.seed, "planner.marl-sample"));
        }
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let (st, logits) = team_forward(self.fw, &self.state, obs.frames);
        self.state = st;
        for ((c, l), f) in out.iter_mut().zip(&logits).zip(obs.frames) {
            if let (Some(sh), None) = (&self.shield, &self.sample) {
                let q = |v: &f32| (v * 4096.0).round() as i32;
                let ql = QLogits {
                    speed: l.speed.each_ref().map(q),
                    turn: l.turn.each_ref().map(q),
                };
                *c = Command::Discrete(sh.choose(f, &ql));
                continue;
            }
            let (s, t) = match self.sample.as_mut() {
                Some(rng) => (sample(&l.speed, rng).0, sample(&l.turn, rng).0),
                None => (argmax_f32(&l.speed), argmax_f32(&l.turn)),
            };
            *c = Command::Discrete(Action::new(s, t).unwrap_or(Action::STILL));
        }
    }
}

/// Greedy quantised policy (the deployed integer path), one [`Policy`] per robot.
pub struct QuantPlanner<'w> {
    w: &'w Weights<'w>,
    pols: Vec<Policy<'w>>,
    shield: Option<Arc<Shield>>,
}

impl<'w> QuantPlanner<'w> {
    /// A planner over a validated blob.
    pub fn new(w: &'w Weights<'w>) -> Self {
        QuantPlanner {
            w,
            pols: vec![],
            shield: None,
        }
    }

    /// Behind the runtime's wall shield: `cisense eval`'s method `marl`.
    pub fn shielded(w: &'w Weights<'w>, shield: Arc<Shield>) -> Self {
        QuantPlanner {
            shield: Some(shield),
            ..QuantPlanner::new(w)
        }
    }
}

impl Planner for QuantPlanner<'_> {
    fn name(&self) -> &str {
        "marl"
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.pols = (0..ctx.robots.len()).map(|_| Policy::new(self.w)).collect();
    }
    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let msgs: Vec<Message> = self
            .pols
            .iter_mut()
            .zip(obs.frames)
            .map(|(p, f)| p.observe(f))
            .collect();
        for ((c, p), f) in out.iter_mut().zip(self.pols.iter_mut()).zip(obs.frames) {
            let a = match &self.shield {
                Some(sh) => p.act_logits(&msgs).map(|l| sh.choose(f, &l)),
                None => p.act(&msgs),
            };
            *c = Command::Discrete(a.unwrap_or(Action::STILL));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cisense_runtime::policy::export::random_blob;
    use cisense_sim_host::episode::{run_episode, EpisodeOptions};
    use cisense_sim_host::planners::marl::{MarlModel, MarlPlanner};
    use cisense_sim_host::planners::shield::for_site;
    use cisense_sim_host::scenario::Scenario;
    use cisense_sim_host::world::{Site, World};
    use std::path::Path;

    #[test]
    fn the_trainers_quantised_planner_is_cisense_evals_marl_with_and_without_the_shield() {
        // `cisense-train compare` and `cisense eval` must score the same policy the same way.
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let bytes = random_blob(5).1;
        let w = Weights::from_bytes(&bytes).unwrap();
        let model = MarlModel::from_bytes(Path::new("random-5.cisw"), bytes.clone()).unwrap();
        let opts = EpisodeOptions {
            steps: Some(120),
            ..Default::default()
        };
        let digest = |p: &mut dyn Planner| {
            let mut world = World::new(&sc, site.clone(), 9, vec![]).unwrap();
            run_episode(&mut world, p, &opts).unwrap().digest
        };
        let shield = Arc::new(for_site(&site.map.grid, &sc).unwrap());
        let raw = digest(&mut QuantPlanner::new(&w));
        let shielded = digest(&mut QuantPlanner::shielded(&w, shield.clone()));
        assert_eq!(raw, digest(&mut MarlPlanner::new(model, false)));
        assert_eq!(shielded, digest(&mut MarlPlanner::shielded(model, shield)));
        assert_ne!(
            raw, shielded,
            "a random policy hits walls, so the shield must act"
        );
    }
}

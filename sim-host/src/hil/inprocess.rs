//! The in-process transport: the runtime's policies and team belief called directly, no bytes.
//!
//! The calls are the ones `MarlPlanner` (one [`Policy`] per robot, greedy `act`, or its logits
//! through the wall shield) and the robots' shared belief make, so this is the reference the
//! byte-stream transports are compared against: as a robot node does, the first `act` of a
//! step fuses the team's messages into the belief ([`TeamBelief::fuse`]), and `belief` answers
//! that step's estimates (checking that the host's detections are the ones fused) or, for a
//! step no `act` fused (the episode's last), fuses the host's detections. The shield's map
//! goes through the same [`ShieldAssembly`] a robot node uses.
use super::{HilError, Op, Transport};
use cisense_runtime::belief::team_detections;
use cisense_runtime::policy::{Policy, Weights};
use cisense_runtime::shield::{self, Shield};
use cisense_runtime::wire::node::{detections_crc, Fused};
use cisense_runtime::wire::shield::ShieldAssembly;
use cisense_runtime::wire::{BeliefEstimates, Reset, ShieldChunk};
use cisense_runtime::{Action, Detection, Frame, Message, TeamBelief, ZoneMap};

/// Policies and the team belief in this process.
pub struct InProcess {
    weights: &'static Weights<'static>,
    policies: Vec<Policy<'static>>,
    belief: Option<TeamBelief>,
    /// The latest step fused into the belief (as a robot node keeps it).
    fused: Option<Fused>,
    robots: u8,
    shield: Box<ShieldAssembly>,
    /// Each robot's state from its last frame (what the shield predicts from).
    last: Vec<Option<shield::State>>,
}

impl InProcess {
    /// Over the validated weights (one [`Policy`] per robot is made at `reset`).
    pub fn new(weights: &'static Weights<'static>) -> Self {
        InProcess {
            weights,
            policies: Vec::new(),
            belief: None,
            fused: None,
            robots: 0,
            shield: Box::default(),
            last: Vec::new(),
        }
    }
}

impl Transport for InProcess {
    fn name(&self) -> &str {
        "inprocess"
    }

    fn reset(
        &mut self,
        robots: u8,
        reset: &Reset,
        shield: Option<&Shield>,
    ) -> Result<(), HilError> {
        let zones = ZoneMap::new(reset.zones, &reset.rects)
            .map_err(|e| HilError::Setup(format!("zone map: {e:?}")))?;
        let belief = TeamBelief::new(reset.config, zones, &reset.initial)
            .map_err(|e| HilError::Setup(format!("team belief: {e}")))?;
        self.belief = Some(belief);
        self.fused = None;
        self.robots = robots;
        let w = self.weights;
        self.policies = (0..robots).map(|_| Policy::new(w)).collect();
        self.last = vec![None; usize::from(robots)];
        *self.shield = ShieldAssembly::new();
        for c in shield.iter().flat_map(|s| ShieldChunk::split(*s)) {
            self.shield
                .push(&c)
                .map_err(|e| HilError::Setup(format!("wall shield chunk: {e:?}")))?;
        }
        Ok(())
    }

    fn observe(&mut self, robot: u8, frame: &Frame) -> Result<Message, HilError> {
        // The belief holds every step fused through the previous one (the first `act` of a step
        // fuses it): b(t−1), what the robot observes with.
        let (Some(belief), Some(p)) = (
            self.belief.as_ref(),
            self.policies.get_mut(usize::from(robot)),
        ) else {
            return Err(HilError::Unexpected {
                robot,
                step: frame.step,
                op: Op::Observe,
                what: "no such robot or no belief (reset first)".into(),
            });
        };
        let m = p.observe(frame, belief);
        if let Some(slot) = self.last.get_mut(usize::from(robot)) {
            *slot = Some(shield::State::of(frame));
        }
        Ok(m)
    }

    fn act(&mut self, robot: u8, step: u32, messages: &[Message]) -> Result<Action, HilError> {
        let state = self.last.get(usize::from(robot)).copied().flatten();
        let unexpected = |what: String| HilError::Unexpected {
            robot,
            step,
            op: Op::Act,
            what,
        };
        // The first act of a step fuses the team's messages (robot-id order), once.
        if self.fused.is_none_or(|f| f.step != step) {
            let b = self
                .belief
                .as_mut()
                .ok_or_else(|| unexpected("no belief (reset first)".into()))?;
            let crc = detections_crc(team_detections(self.robots, messages));
            let rewards = b
                .fuse(step, self.robots, messages)
                .map_err(|e| unexpected(format!("team belief rejected the messages: {e}")))?;
            self.fused = Some(Fused { step, crc, rewards });
        }
        let p = self
            .policies
            .get_mut(usize::from(robot))
            .ok_or_else(|| unexpected("no such robot (reset first)".into()))?;
        let sh = self.shield.active();
        let err = |e: cisense_runtime::PolicyError| unexpected(format!("policy error: {e}"));
        match (sh, state) {
            (Some(sh), Some(st)) => p
                .act_logits(messages)
                .map(|l| sh.choose_from(st, &l))
                .map_err(err),
            _ => p.act(messages).map_err(err),
        }
    }

    fn belief(&mut self, step: u32, detections: &[Detection]) -> Result<BeliefEstimates, HilError> {
        let unexpected = |what: String| HilError::Unexpected {
            robot: 0,
            step,
            op: Op::Belief,
            what,
        };
        let b = self
            .belief
            .as_mut()
            .ok_or_else(|| unexpected("no belief (reset first)".into()))?;
        let crc = detections_crc(detections.iter().copied());
        let rewards = match self.fused {
            Some(f) if f.step == step && f.crc == crc => f.rewards,
            Some(f) if f.step == step => {
                return Err(unexpected(
                    "the host's detections differ from the team's messages".into(),
                ))
            }
            _ => {
                let r = b
                    .update(step, detections)
                    .map_err(|e| unexpected(format!("team belief rejected the step: {e}")))?;
                self.fused = Some(Fused {
                    step,
                    crc,
                    rewards: r,
                });
                r
            }
        };
        Ok(BeliefEstimates::of(b, step, rewards))
    }
}

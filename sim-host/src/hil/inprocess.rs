//! The in-process transport: the runtime's policies and team belief called directly, no bytes.
//!
//! The calls are the ones `MarlPlanner` (one [`Policy`] per robot, greedy `act`, or its logits
//! through the wall shield) and the episode runner ([`TeamBelief::update`]) make, so this is
//! the reference the byte-stream transports are compared against. The shield's map goes
//! through the same [`ShieldAssembly`] a robot node uses.
use super::{HilError, Op, Transport};
use cisense_runtime::policy::{Policy, Weights};
use cisense_runtime::shield::{self, Shield};
use cisense_runtime::wire::shield::ShieldAssembly;
use cisense_runtime::wire::{BeliefEstimates, Reset, ShieldChunk};
use cisense_runtime::{Action, Detection, Frame, Message, TeamBelief, ZoneMap};

/// Policies and the team belief in this process.
pub struct InProcess {
    weights: &'static Weights<'static>,
    policies: Vec<Policy<'static>>,
    belief: Option<TeamBelief>,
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
        // The belief holds every update through the previous step (the episode runner folds a
        // step's detections after its planner acted): b(t−1), what the robot observes with.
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
        let p = self
            .policies
            .get_mut(usize::from(robot))
            .ok_or(HilError::Unexpected {
                robot,
                step,
                op: Op::Act,
                what: "no such robot (reset first)".into(),
            })?;
        let sh = self.shield.active();
        let err = |e: cisense_runtime::PolicyError| HilError::Unexpected {
            robot,
            step,
            op: Op::Act,
            what: format!("policy error: {e}"),
        };
        match (sh, state) {
            (Some(sh), Some(st)) => p
                .act_logits(messages)
                .map(|l| sh.choose_from(st, &l))
                .map_err(err),
            _ => p.act(messages).map_err(err),
        }
    }

    fn belief(&mut self, step: u32, detections: &[Detection]) -> Result<BeliefEstimates, HilError> {
        let b = self.belief.as_mut().ok_or(HilError::Unexpected {
            robot: 0,
            step,
            op: Op::Belief,
            what: "no belief (reset first)".into(),
        })?;
        let rewards = b
            .update(step, detections)
            .map_err(|e| HilError::Unexpected {
                robot: 0,
                step,
                op: Op::Belief,
                what: format!("team belief rejected the step: {e}"),
            })?;
        Ok(BeliefEstimates::of(b, step, rewards))
    }
}

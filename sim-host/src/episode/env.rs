//! The one episode environment: a [`World`] with the runtime's [`TeamBelief`] and
//! [`GroundTruth`] beside it, stepped as one. Evaluation ([`super::run_episode`]), the
//! trainer's rollout (`weights`) and host-in-the-loop (`crate::hil`) all loop over it, so the
//! belief a method is scored on, the belief a policy is trained on and the belief the robots
//! compute are fed the same way.
//!
//! ```text
//! Env::new / reset(seed):  world₀;  b₀ = TeamBelief(initial);  r₀ = b₀.update(0, dets₀);
//!                          truth₀ = GroundTruth(true positions₀);  e₀ = truth₀.errors(b₀)
//! step(commands):          world_{t+1} = world_t.step(commands);
//!                          r_{t+1} = b.update(t+1, dets_{t+1});  truth.update(t+1, …);
//!                          e_{t+1} = truth.errors(b)
//! ```
//!
//! `dets` are the step's team detections (robots in index order, then fixed cameras: what a
//! robot and `cisense eval` feed the belief). With [`Sensing::Truth`] a second belief is fed
//! the exact positions of the humans some sensor sees and the rewards are its (the paper
//! computes its training reward from ground-truth detections); the team belief — what
//! planners observe and evaluation scores — is the same either way.
use crate::robots::Command;
use crate::scenario::Scenario;
use crate::sensors::camera::Pose;
use crate::world::{EpisodeContext, Observation, Site, StepOutput, World, WorldError};
use cisense_runtime::belief::BeliefError;
use cisense_runtime::metrics::{GroundTruth, StepErrors};
use cisense_runtime::{Detection, StepReward, TeamBelief};
use std::fmt;
use std::sync::Arc;

/// Which detections feed the team belief.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sensing {
    /// The team's own noisy detections (the robots', `cisense eval`'s).
    #[default]
    Team,
    /// Exact positions of every human some sensor sees this step (training only).
    Truth,
}

/// Why the environment could not be built or stepped.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvError {
    /// The world could not be built (scenario does not fit the site, bad camera pose, …).
    World(WorldError),
    /// The runtime rejected the belief's or the truth's input (a simulator defect).
    Belief(BeliefError),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::World(e) => write!(f, "world: {e}"),
            Self::Belief(e) => write!(f, "team belief rejected the step: {e}"),
        }
    }
}

impl std::error::Error for EnvError {}

impl From<BeliefError> for EnvError {
    fn from(e: BeliefError) -> Self {
        EnvError::Belief(e)
    }
}

impl From<WorldError> for EnvError {
    fn from(e: WorldError) -> Self {
        EnvError::World(e)
    }
}

/// One episode's world, team belief and ground truth (see the module docs).
#[derive(Clone, Debug)]
pub struct Env {
    world: World,
    /// The team's belief from the team's own detections: what every robot holds (each fuses
    /// the team's messages in robot order) and what evaluation scores.
    belief: TeamBelief,
    /// The team belief before the latest step's detections (`b_{t−1}`; at step 0 the prior):
    /// what a robot holds when it observes step t, before the team's messages of t arrive.
    prior: TeamBelief,
    /// With [`Sensing::Truth`], a second belief fed the exact detections, whose rewards are
    /// the training reward.
    reward_belief: Option<TeamBelief>,
    truth: GroundTruth,
    sensing: Sensing,
    reward: StepReward,
    errors: StepErrors,
    fixed_cameras: Vec<Pose>,
    dets: Vec<Detection>,
}

impl Env {
    /// Episode `seed` of `scenario` on `site` (`scenario.robots.count` robots) beside
    /// `fixed_cameras`, the belief fed as `sensing` says.
    pub fn new(
        scenario: &Scenario,
        site: Arc<Site>,
        seed: u64,
        fixed_cameras: Vec<Pose>,
        sensing: Sensing,
    ) -> Result<Env, EnvError> {
        let world = World::new(scenario, site, seed, fixed_cameras.clone())?;
        Env::around(world, sensing)
    }

    /// The environment around an already built world at its step 0.
    pub fn around(world: World, sensing: Sensing) -> Result<Env, EnvError> {
        let zones = world.site().zone_map.clone();
        let belief = TeamBelief::new(
            world.scenario().belief_config(),
            zones.clone(),
            world.initial_belief(),
        )?;
        let truth = GroundTruth::new(zones, &world.observe().truth.positions)?;
        let reward_belief = (sensing == Sensing::Truth).then(|| belief.clone());
        let mut env = Env {
            fixed_cameras: world.fixed_cameras().to_vec(),
            world,
            prior: belief.clone(),
            belief,
            reward_belief,
            truth,
            sensing,
            reward: StepReward::default(),
            errors: StepErrors::default(),
            dets: Vec::new(),
        };
        env.reward = env.update_belief()?;
        env.errors = env.truth.errors(&env.belief);
        Ok(env)
    }

    /// Starts episode `seed` (same scenario, site, fixed cameras and sensing).
    pub fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        let world = World::new(
            self.world.scenario(),
            self.world.site().clone(),
            seed,
            self.fixed_cameras.clone(),
        )?;
        *self = Env::around(world, self.sensing)?;
        Ok(())
    }

    /// Applies one command per robot (missing ones stand still) and updates the belief and
    /// the truth with the new step.
    pub fn step(&mut self, commands: &[Command]) -> Result<(), EnvError> {
        let step = self.world.step(commands).step;
        self.reward = self.update_belief()?;
        self.truth
            .update(step, &self.world.observe().truth.positions)?;
        self.errors = self.truth.errors(&self.belief);
        Ok(())
    }

    /// Updates the team belief (and the reward belief, if any) with the latest step; the
    /// rewards are the reward belief's when there is one.
    fn update_belief(&mut self) -> Result<StepReward, BeliefError> {
        let out = self.world.observe();
        self.prior.clone_from(&self.belief);
        let team = self.belief.update(out.step, &out.team)?;
        match self.reward_belief.as_mut() {
            Some(b) => {
                truth_detections(out, &mut self.dets);
                b.update(out.step, &self.dets)
            }
            None => Ok(team),
        }
    }

    /// The latest step's output (frames, detections, truth).
    pub fn output(&self) -> &StepOutput {
        self.world.observe()
    }
    /// The latest belief update's rewards (step 0's right after `new`/`reset`).
    pub fn reward(&self) -> StepReward {
        self.reward
    }
    /// The latest step's errors of the belief against the truth.
    pub fn errors(&self) -> StepErrors {
        self.errors
    }
    /// The team belief after the latest step (from the team's own detections, whatever the
    /// [`Sensing`]: the robots' shared belief, the one evaluation scores).
    pub fn belief(&self) -> &TeamBelief {
        &self.belief
    }
    /// The ground truth of the latest step.
    pub fn truth(&self) -> &GroundTruth {
        &self.truth
    }
    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The team belief before the latest step's detections (see [`Observation::prior`]).
    pub fn prior(&self) -> &TeamBelief {
        &self.prior
    }
    /// The belief the rewards come from: the exact-detection one with [`Sensing::Truth`], the
    /// team belief otherwise.
    pub fn reward_belief(&self) -> &TeamBelief {
        self.reward_belief.as_ref().unwrap_or(&self.belief)
    }
    /// Which detections feed the reward's belief.
    pub fn sensing(&self) -> Sensing {
        self.sensing
    }
    /// What a planner sees at the latest step.
    pub fn observation(&self) -> Observation<'_> {
        self.world.observation(&self.belief, &self.prior)
    }
    /// What a planner is told at the episode's start.
    pub fn episode_context(&self) -> EpisodeContext<'_> {
        self.world.episode_context()
    }
    /// The latest step `t`.
    pub fn step_index(&self) -> u32 {
        self.world.observe().step
    }
    /// The scenario's horizon T.
    pub fn horizon(&self) -> u32 {
        self.world.scenario().episode.horizon
    }
    /// Whether the latest step reached the horizon.
    pub fn done(&self) -> bool {
        self.step_index() >= self.horizon()
    }
}

/// Exact detections of every human some sensor sees this step, in id order.
pub fn truth_detections(out: &StepOutput, dets: &mut Vec<Detection>) {
    dets.clear();
    for (j, h) in out.truth.humans.iter().enumerate() {
        if out.truth.visible(j) {
            dets.push(Detection {
                id: j as u16,
                x: h.x as f32,
                y: h.y as f32,
                heading: h.heading as f32,
                speed: h.speed as f32,
            });
        }
    }
}

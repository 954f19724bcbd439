//! MARL: the learned policy as a planner — the one planner for every use of it (evaluation,
//! validation during training, the quantised-vs-float comparison, the HIL reference).
//!
//! Every robot observes its frame of step t with the team belief b(t−1)
//! ([`Observation::prior`], what the robots' fused messages give them before this step's
//! detections); the blob's observation mode ([`cisense_runtime::policy::arch::Obs`]) decides
//! whether the network reads it (`Belief`, the shipped `marl`) or only the frame (`Paper`, the
//! paper's observation: a `marl-paper` row is this planner over a paper-mode blob).
//!
//! Over the runtime's quantised [`Policy`] (the very code a robot runs) or its f32 reference
//! ([`PolicyWeights`]), each robot has its own recurrent state. A step is the robots' two
//! phases: every robot `observe`s its frame and broadcasts its [`Message`]; then every robot
//! `act`s on the team's messages. Commands are the discrete 3 × 3 action set; [`Acting`] says
//! whether the greedy action is executed as is, behind the wall shield, or sampled.
//!
//! A blob is loaded once per path and kept for the life of the process (the policies borrow
//! it, as on a robot where the weights live in flash): [`MarlModel::load`].
use super::{Command, EpisodeContext, Observation, Planner};
use crate::scenario::rng::{stream, Rng};
use crate::scenario::Scenario;
use cisense_runtime::policy::arch::D;
use cisense_runtime::policy::float::packed::HostF32;
use cisense_runtime::policy::float::{
    argmax_f32, FloatLogits, FloatMessage, FloatPolicy, FloatWeights, Store,
};
use cisense_runtime::policy::{BlobError, Policy, QLogits, Weights};
use cisense_runtime::shield::Shield;
use cisense_runtime::{Action, Frame, Message, TeamBelief};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::Mutex;

/// A validated weight blob with `'static` lifetime, shared by every MARL planner.
#[derive(Clone, Copy, Debug)]
pub struct MarlModel {
    /// Where it came from (for manifests).
    pub path: &'static Path,
    /// The blob's bytes.
    pub bytes: &'static [u8],
    /// The validated view.
    pub weights: &'static Weights<'static>,
}

/// Why a model could not be loaded.
#[derive(Debug)]
pub enum MarlError {
    /// The file could not be read.
    Io(PathBuf, std::io::Error),
    /// The blob failed validation.
    Blob(PathBuf, BlobError),
    /// The blob's normalisation does not match the scenario.
    Mismatch(PathBuf, String),
}

impl std::fmt::Display for MarlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io(p, e) => write!(f, "cannot read policy blob {}: {e}", p.display()),
            Self::Blob(p, e) => write!(f, "policy blob {} is invalid: {e}", p.display()),
            Self::Mismatch(p, why) => write!(
                f,
                "policy blob {} does not fit the scenario: {why}",
                p.display()
            ),
        }
    }
}

impl std::error::Error for MarlError {}

impl MarlModel {
    /// Loads and validates a blob (once per canonical path per process).
    pub fn load(path: &Path) -> Result<MarlModel, MarlError> {
        static CACHE: Mutex<Option<HashMap<PathBuf, MarlModel>>> = Mutex::new(None);
        let key = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        let cache = cache.get_or_insert_with(HashMap::new);
        if let Some(m) = cache.get(&key) {
            return Ok(*m);
        }
        let bytes = std::fs::read(path).map_err(|e| MarlError::Io(path.to_path_buf(), e))?;
        let model = Self::from_bytes(path, bytes)?;
        cache.insert(key, model);
        Ok(model)
    }

    /// Validates owned bytes and keeps them for the life of the process.
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<MarlModel, MarlError> {
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        let weights =
            Weights::from_bytes(bytes).map_err(|e| MarlError::Blob(path.to_path_buf(), e))?;
        let weights = host_kernels(weights);
        let path: &'static Path = Box::leak(path.to_path_buf().into_boxed_path());
        Ok(MarlModel {
            path,
            bytes,
            weights: Box::leak(Box::new(weights)),
        })
    }

    /// Checks the blob's input normalisation against a scenario (a policy trained for another
    /// building size or sensor range would read its inputs wrongly).
    pub fn check(&self, s: &Scenario) -> Result<(), MarlError> {
        let n = &self.weights.norm;
        let close = |a: f32, b: f64| (f64::from(a) - b).abs() <= 1e-3 * b.abs().max(1.0);
        let mut bad = Vec::new();
        for (name, a, b) in [
            ("map.width", n.width, s.map.width),
            ("map.height", n.height, s.map.height),
            ("robots.max_speed", n.max_robot_speed, s.robots.max_speed),
            ("lidar.range", n.lidar_range, s.lidar.range),
            ("camera.range", n.camera_range, s.camera.range),
        ] {
            if !close(a, b) {
                bad.push(format!("{name}: blob {a}, scenario {b}"));
            }
        }
        // Detected human speeds are normalised by the blob's `max_human_speed`: a scenario
        // whose humans walk faster feeds the policy features it was never trained on.
        if f64::from(n.max_human_speed) + 1e-3 < s.humans.speed[1] {
            bad.push(format!(
                "humans.speed: blob's max_human_speed {}, scenario's humans walk up to {}",
                n.max_human_speed, s.humans.speed[1]
            ));
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(MarlError::Mismatch(self.path.to_path_buf(), bad.join("; ")))
        }
    }
}

/// The weights a [`MarlPlanner`] runs, borrowed (as on a robot, where they live in flash).
#[derive(Clone, Copy, Debug)]
pub enum PolicyWeights<'w> {
    /// The runtime's quantised policy: the code a robot runs.
    Quantised(&'w Weights<'w>),
    /// The runtime's f32 reference of the same network (the trainer's; validation and the
    /// quantised-vs-float comparison), with the host's packed copies (the same bits).
    Float(&'w FloatWeights<HostF32>),
}

/// How a [`MarlPlanner`] turns each robot's logits into its action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Acting {
    /// The greedy action, executed as is.
    Greedy,
    /// The greedy action through the wall shield: kept unless it would run the robot into a
    /// wall, else the most likely safe action.
    Shielded,
    /// Sampled from the policy's distribution (stream `"planner.marl"` of the episode seed;
    /// quantised weights only: the runtime's `Policy::act_sampled`).
    Sampled,
}

/// The MARL planner: one policy per robot, the robots' two phases per step (every robot
/// observes its frame and broadcasts its message; then every robot acts on the team's
/// messages), discrete commands.
pub struct MarlPlanner<'w> {
    weights: PolicyWeights<'w>,
    acting: Acting,
    shield: Option<Arc<Shield>>,
    quantised: Vec<Policy<'w>>,
    messages: Vec<Message>,
    float: Vec<FloatState>,
    rng: Rng,
}

impl<'w> MarlPlanner<'w> {
    /// A planner over `weights`. `Acting::Shielded` needs `shield`; without it the planner
    /// acts greedily.
    pub fn new(weights: PolicyWeights<'w>, acting: Acting, shield: Option<Arc<Shield>>) -> Self {
        MarlPlanner {
            weights,
            acting,
            shield: if acting == Acting::Shielded {
                shield
            } else {
                None
            },
            quantised: Vec::new(),
            messages: Vec::new(),
            float: Vec::new(),
            rng: stream(0, "planner.marl"),
        }
    }
}

impl Planner for MarlPlanner<'_> {
    fn name(&self) -> &str {
        match (self.weights, self.acting) {
            (PolicyWeights::Quantised(_), Acting::Shielded) => "marl",
            (PolicyWeights::Quantised(_), Acting::Greedy) => "marl-raw",
            (PolicyWeights::Quantised(_), Acting::Sampled) => "marl-sampled",
            (PolicyWeights::Float(_), Acting::Shielded) => "marl-float",
            (PolicyWeights::Float(_), _) => "marl-float-raw",
        }
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let n = ctx.robots.len();
        match self.weights {
            PolicyWeights::Quantised(w) => {
                self.quantised = (0..n).map(|_| Policy::new(w)).collect();
            }
            PolicyWeights::Float(_) => self.float = vec![([0.0; D], [0.0; D]); n],
        }
        self.messages.clear();
        self.rng = stream(ctx.seed, "planner.marl");
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        match self.weights {
            PolicyWeights::Quantised(_) => self.act_quantised(obs, out),
            PolicyWeights::Float(fw) => {
                let (state, logits) = float_team_step(fw, &self.float, obs.frames, obs.prior);
                self.float = state;
                for ((c, l), f) in out.iter_mut().zip(&logits).zip(obs.frames) {
                    let a = match &self.shield {
                        // Ranked on the quantised heads' 2⁻¹² grid, as the robot ranks them.
                        Some(sh) => {
                            let q = |v: &f32| (v * 4096.0).round() as i32;
                            sh.choose(
                                f,
                                &QLogits {
                                    speed: l.speed.each_ref().map(q),
                                    turn: l.turn.each_ref().map(q),
                                },
                            )
                        }
                        None => Action::new(argmax_f32(&l.speed), argmax_f32(&l.turn))
                            .unwrap_or(Action::STILL),
                    };
                    *c = Command::Discrete(a);
                }
            }
        }
    }
}

impl MarlPlanner<'_> {
    /// The team's messages of the latest step (quantised weights; empty for the f32 path).
    pub fn messages(&self) -> &[Message] {
        &self.messages
    }

    fn act_quantised(&mut self, obs: &Observation, out: &mut [Command]) {
        self.messages.clear();
        for (p, f) in self.quantised.iter_mut().zip(obs.frames) {
            self.messages.push(p.observe(f, obs.prior));
        }
        // Every robot attends over the same team rows: their keys and values are computed once
        // for the team (the runtime's `team_kv`) instead of once per robot — the same logits.
        let team = self.quantised.first().map(|p| p.team_kv(&self.messages));
        for ((p, c), f) in self
            .quantised
            .iter_mut()
            .zip(out.iter_mut())
            .zip(obs.frames)
        {
            let logits = match &team {
                Some(Ok(t)) => p.act_logits_shared(t),
                _ => p.act_logits(&self.messages),
            };
            let w = p.weights();
            let a = match (&self.shield, self.acting) {
                (_, Acting::Sampled) => logits.map(|l| l.sample(w, &mut self.rng)),
                (Some(sh), _) => logits.map(|l| sh.choose(f, &l)),
                (None, _) => logits.map(|l| l.greedy()),
            };
            *c = Command::Discrete(a.unwrap_or(Action::STILL));
        }
    }
}

/// One robot's f32 recurrent state `(h_ego, h_int)`.
pub type FloatState = ([f32; D], [f32; D]);

/// The deployed two-phase step of a team in f32 (every robot observes its frame with the team
/// belief b(t−1), `prior`; then every robot acts on the team's messages) from the robots'
/// recurrent states `(h_ego, h_int)`: the new states and each robot's logits. The trainer's
/// rollout steps its policy with this function too.
#[allow(clippy::type_complexity)] // (new states, logits): a tuple the trainer destructures
pub fn float_team_step<T: Store>(
    fw: &FloatWeights<T>,
    state: &[FloatState],
    frames: &[Frame],
    prior: &TeamBelief,
) -> (Vec<FloatState>, Vec<FloatLogits>) {
    let mut pols: Vec<FloatPolicy<'_, T>> = state
        .iter()
        .map(|(e, i)| {
            let mut p = FloatPolicy::new(fw);
            p.set_state(*e, *i);
            p
        })
        .collect();
    let msgs: Vec<FloatMessage> = pols
        .iter_mut()
        .zip(frames)
        .map(|(p, f)| p.observe(f, prior))
        .collect();
    let logits = pols
        .iter_mut()
        .map(|p| p.act(&msgs).unwrap_or_default())
        .collect();
    let st = pols.iter().map(|p| (*p.h_ego(), *p.h_int())).collect();
    (st, logits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{run_episode, run_episode_with, Env, EpisodeOptions, Sensing};
    use crate::world::Site;
    use cisense_runtime::policy::synth::random_blob;

    #[test]
    fn runs_an_episode_deterministically_and_moves() {
        let scenario = Scenario::default();
        let site = Site::generate(&scenario).unwrap();
        let model = MarlModel::from_bytes(Path::new("random-7.cisw"), random_blob(7).1).unwrap();
        model.check(&scenario).unwrap();
        let opts = EpisodeOptions {
            steps: Some(60),
            ..Default::default()
        };
        let run = |sampled| {
            let mut env = Env::new(&scenario, site.clone(), 5, vec![], Sensing::Team).unwrap();
            let start: Vec<_> = env.world().robots().iter().map(|r| (r.x, r.y)).collect();
            let acting = if sampled {
                Acting::Sampled
            } else {
                Acting::Greedy
            };
            let mut p = MarlPlanner::new(PolicyWeights::Quantised(model.weights), acting, None);
            let r = run_episode(&mut env, &mut p, &opts).unwrap();
            let moved = env
                .world()
                .robots()
                .iter()
                .zip(&start)
                .any(|(r, s)| (r.x - s.0).abs() + (r.y - s.1).abs() > 0.5);
            (r.digest, moved)
        };
        let (a, moved) = run(true);
        assert_eq!(a, run(true).0);
        assert!(moved, "sampled random policy should move some robot");
        assert_eq!(run(false).0, run(false).0);
    }

    #[test]
    fn the_shield_keeps_the_policy_off_the_walls() {
        // The shipped policy touches walls on ≈ 4 % of robot-steps; a random policy far more.
        // Behind the shield the same policy must touch them much less, and be the same policy
        // wherever its greedy action was safe (so it cannot be a planner of its own).
        let scenario = Scenario::default();
        let site = Site::generate(&scenario).unwrap();
        let model = MarlModel::from_bytes(Path::new("random-3.cisw"), random_blob(3).1).unwrap();
        let opts = EpisodeOptions {
            steps: Some(200),
            ..Default::default()
        };
        let contacts = |planner: &mut MarlPlanner| {
            let mut env = Env::new(&scenario, site.clone(), 11, vec![], Sensing::Team).unwrap();
            let mut n = 0usize;
            run_episode_with(&mut env, planner, &opts, &mut |_, view| {
                n += view
                    .output
                    .truth
                    .robots
                    .iter()
                    .filter(|r| r.contact)
                    .count();
            })
            .unwrap();
            n
        };
        let w = PolicyWeights::Quantised(model.weights);
        let raw = contacts(&mut MarlPlanner::new(w, Acting::Greedy, None));
        let shield = Arc::new(super::super::shield::for_site(&site.map.grid, &scenario).unwrap());
        let shielded = contacts(&mut MarlPlanner::new(w, Acting::Shielded, Some(shield)));
        assert!(
            raw >= 20,
            "the random policy should hit walls unshielded ({raw})"
        );
        assert_eq!(shielded, 0, "shielded {shielded} vs raw {raw} contacts");
    }

    /// Records `episodes` greedy episodes of `model` on the default scenario: each step's frames
    /// with the belief b(t−1) the robots observed them with.
    fn record(
        model: &MarlModel,
        episodes: u64,
        steps: u32,
    ) -> Vec<cisense_runtime::policy::export::RecordedFrames> {
        use cisense_runtime::policy::export::RecordedStep;
        let scenario = Scenario::default();
        let site = Site::generate(&scenario).unwrap();
        let opts = EpisodeOptions {
            steps: Some(steps),
            ..Default::default()
        };
        (0..episodes)
            .map(|seed| {
                let mut env =
                    Env::new(&scenario, site.clone(), 40 + seed, vec![], Sensing::Team).unwrap();
                let mut prior = env.prior().clone();
                let mut ep = Vec::new();
                let w = PolicyWeights::Quantised(model.weights);
                let mut p = MarlPlanner::new(w, Acting::Greedy, None);
                run_episode_with(&mut env, &mut p, &opts, &mut |_, v| {
                    ep.push(RecordedStep {
                        frames: v.output.frames.clone(),
                        prior: prior.clone(),
                    });
                    prior = v.belief.clone();
                })
                .unwrap();
                ep
            })
            .collect()
    }

    /// The f32 reference and the integer policy agree on simulator frames in both observation
    /// modes (random weights), and only the belief mode reads the belief.
    #[test]
    fn float_and_integer_agree_on_simulated_frames_in_both_modes() {
        use cisense_runtime::policy::arch::Obs;
        use cisense_runtime::policy::check::{agreement, team_steps};
        use cisense_runtime::policy::synth::random_blob_obs;
        for obs in [Obs::Belief, Obs::Paper] {
            let (fw, blob) = random_blob_obs(5, obs);
            let model = MarlModel::from_bytes(Path::new("r.cisw"), blob).unwrap();
            assert_eq!(model.weights.obs, obs);
            let eps = record(&model, 3, 120);
            let a = agreement(&fw, model.weights, team_steps(&eps));
            println!(
                "{obs:?}: greedy agreement {:.4} on {} robot-steps, {a:?}",
                a.rate(),
                a.frames
            );
            assert!(a.frames >= 3 * 120);
            // Measured 99.78 % (belief) and 100 % (paper) on 1 815 robot-steps.
            assert!(a.rate() >= 0.99, "{obs:?}: agreement {:.4}", a.rate());
            // The same frame with the episode's first and last belief.
            let (first, last) = (&eps[0][0].prior, &eps[0][119].prior);
            let f = &eps[0][60].frames[0];
            let m = |b: &TeamBelief| Policy::<'_, 32, 10>::new(model.weights).observe(f, b);
            match obs {
                Obs::Belief => assert_ne!(m(first), m(last), "belief mode reads the belief"),
                Obs::Paper => assert_eq!(m(first), m(last), "paper mode ignores it"),
            }
        }
    }

    #[test]
    fn bad_blobs_are_clear_errors() {
        let e = MarlModel::from_bytes(Path::new("x.cisw"), vec![1, 2, 3]).unwrap_err();
        assert!(e.to_string().contains("x.cisw"), "{e}");
        let e = MarlModel::load(Path::new("/nonexistent/p.cisw")).unwrap_err();
        assert!(matches!(e, MarlError::Io(..)));
        let mut s = Scenario::default();
        s.map.width = 100.0;
        let m = MarlModel::from_bytes(Path::new("r.cisw"), random_blob(7).1).unwrap();
        assert!(m.check(&s).unwrap_err().to_string().contains("map.width"));
    }
}

/// `w` with the packed copies the host's fastest kernels run on (AVX-512 VNNI, else AVX2:
/// the same bits as every other kernel; `cisense bench policy --kernel` compares them), on an
/// x86-64 CPU with AVX2, and `w` as it is elsewhere. The copies live, like the blob, for the life of the process.
fn host_kernels(w: Weights<'static>) -> Weights<'static> {
    #[cfg(target_arch = "x86_64")]
    {
        use cisense_runtime::policy::kernels::linear::packed;
        if packed::available() {
            let pack: &'static _ = Box::leak(Box::new(w.host_pack()));
            return w.with_host_pack(pack);
        }
    }
    w
}

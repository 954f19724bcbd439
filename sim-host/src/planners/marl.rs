//! MARL: the runtime's quantised policy — the very code a robot runs — as a planner.
//!
//! Each robot has its own [`Policy`] (its own recurrent state). A step is the robots' two
//! phases: every robot `observe`s its frame and broadcasts its [`Message`]; then every robot
//! `act`s on the team's messages. Commands are the discrete 3 × 3 action set. Actions are
//! greedy by default; `sampled` draws from the policy's distribution with the episode's
//! `"planner.marl"` stream (for the reward-analysis experiments).
//!
//! A blob is loaded once per path and kept for the life of the process (the policies borrow
//! it, as on a robot where the weights live in flash): [`MarlModel::load`].
use super::{Command, EpisodeContext, Observation, Planner};
use crate::scenario::rng::{stream, Rng};
use crate::scenario::Scenario;
use cisense_runtime::policy::{BlobError, Policy, Weights};
use cisense_runtime::shield::Shield;
use cisense_runtime::{Action, Message};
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

/// The MARL planner: one runtime policy per robot.
pub struct MarlPlanner {
    model: MarlModel,
    policies: Vec<Policy<'static>>,
    messages: Vec<Message>,
    sampled: bool,
    rng: Rng,
    /// The wall shield greedy actions go through (the runtime's, built for the site).
    shield: Option<Arc<Shield>>,
}

impl MarlPlanner {
    /// A planner over `model`; greedy unless `sampled`.
    pub fn new(model: MarlModel, sampled: bool) -> MarlPlanner {
        MarlPlanner {
            model,
            policies: Vec::new(),
            messages: Vec::new(),
            sampled,
            rng: stream(0, "planner.marl"),
            shield: None,
        }
    }

    /// The greedy planner behind the wall shield ([`super::shield`], the runtime's
    /// `cisense_runtime::shield` for the site): each robot's greedy action unless it would run
    /// the robot into a wall, then the most likely safe one.
    pub fn shielded(model: MarlModel, shield: Arc<Shield>) -> MarlPlanner {
        MarlPlanner {
            shield: Some(shield),
            ..MarlPlanner::new(model, false)
        }
    }
}

impl Planner for MarlPlanner {
    fn name(&self) -> &str {
        "marl"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let w = self.model.weights;
        self.policies = (0..ctx.robots.len()).map(|_| Policy::new(w)).collect();
        self.messages.clear();
        self.rng = stream(ctx.seed, "planner.marl");
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        // Phase 1: every robot observes and broadcasts.
        self.messages.clear();
        for (p, f) in self.policies.iter_mut().zip(obs.frames) {
            self.messages.push(p.observe(f));
        }
        // Phase 2: every robot acts on the team's messages.
        for ((p, c), f) in self.policies.iter_mut().zip(out.iter_mut()).zip(obs.frames) {
            let a = match (&self.shield, self.sampled) {
                (_, true) => p.act_sampled(&self.messages, &mut self.rng),
                (Some(sh), false) => p.act_logits(&self.messages).map(|l| sh.choose(f, &l)),
                (None, false) => p.act(&self.messages),
            };
            *c = Command::Discrete(a.unwrap_or(Action::STILL));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{run_episode, run_episode_with, EpisodeOptions};
    use crate::world::{Site, World};
    use cisense_runtime::policy::export::random_blob;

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
            let mut w = World::new(&scenario, site.clone(), 5, vec![]).unwrap();
            let start: Vec<_> = w.robots().iter().map(|r| (r.x, r.y)).collect();
            let r = run_episode(&mut w, &mut MarlPlanner::new(model, sampled), &opts).unwrap();
            let moved = w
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
            let mut w = World::new(&scenario, site.clone(), 11, vec![]).unwrap();
            let mut n = 0usize;
            run_episode_with(&mut w, planner, &opts, &mut |_, view| {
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
        let raw = contacts(&mut MarlPlanner::new(model, false));
        let shield = Arc::new(super::super::shield::for_site(&site.map.grid, &scenario).unwrap());
        let shielded = contacts(&mut MarlPlanner::shielded(model, shield));
        assert!(
            raw >= 20,
            "the random policy should hit walls unshielded ({raw})"
        );
        assert_eq!(shielded, 0, "shielded {shielded} vs raw {raw} contacts");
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

//! # cisense-weights: where the robots' weights come from
//!
//! MAPPO (Yu et al. 2022, as in the paper and marlbenchmark/on-policy) on sim-host worlds,
//! written the CleanRL way and kept in this crate so nothing else pays burn's build time.
//!
//! * [`config`] — the one config struct (`weights/configs/*.toml`), every field documented.
//! * [`mappo`] — the algorithm, top to bottom: ROLLOUT → VALUES → GAE → UPDATE, then
//!   LOG / VALIDATE / CHECKPOINT.
//! * [`warmstart`] — behaviour cloning with DAgger from the teacher, the decaying imitation
//!   term, the critic-only updates: the [`warmstart::Phase`] of each update.
//! * [`worlds`] — the training buildings (map-seed range, each with its wall shield) and each
//!   episode's draw of building, team size and seed.
//! * [`rollout`] — parallel worlds, acting through the runtime's own f32 reference, reward
//!   from the runtime's `TeamBelief`; buffers and minibatch gathering.
//! * [`model`] — the float model in burn (flex backend + autodiff): the runtime's actor math
//!   exactly, plus the centralised critic (learnable query over the team's `h_int` and the
//!   ground-truth humans with a visibility one-hot).
//! * [`params`] — named flat parameter stores (the runtime's tensor names), orthogonal init,
//!   Adam and the grad-norm clip on host vectors.
//! * [`gae`] — GAE and value normalisation.
//! * [`checkpoint`] — atomic, exact-resume checkpoints; weight averaging, temperature and
//!   logit priors.
//! * [`validate`] — the greedy policy on the validation seeds; [`log`] — `log.csv`.
//! * [`export`] — checkpoint → calibrated, quantised `.cisw`; comparison with the baselines.
//! * [`plot`] — learning curves.
//! * [`error`] — [`TrainError`], the one error type.
//!
//! Module dependencies run one way: `config`, `params` → `model` → `rollout` → `warmstart`
//! → `mappo`; `checkpoint` → `mappo`; nothing below depends on `mappo`.
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod export;
pub mod gae;
pub mod log;
pub mod mappo;
pub mod model;
pub mod params;
pub mod plot;
pub mod rollout;
pub mod validate;
pub mod warmstart;
pub mod worlds;

pub use burn;
pub use error::TrainError;

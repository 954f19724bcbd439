//! # cisense simulation host
//!
//! Everything around the robot: the scenario, the procedurally generated building, its humans,
//! the robots' kinematics and sensors, the planners, evaluation and the `cisense` CLI. The
//! runtime (`cisense-runtime`) is the one source of the frame format, the team belief, the
//! reward and the metrics; this crate feeds it frames exactly as a robot's perception would.
//!
//! ## Layers (each depends only on those above it)
//!
//! * **Inputs** ([`scenario`]): the TOML schema — every physical constant, validated once — and
//!   the named RNG streams every random draw comes from.
//! * **The building** ([`map`]): rooms, zones, corridors, the occupancy grid with its wall
//!   distance field, and the one 8-neighbour walk (`Grid::neighbours`) every search uses.
//! * **Bodies and sensors** ([`humans`], [`robots`], [`sensors`]): the room Markov chain and
//!   routes of the humans; the unicycle, its controller and wall contact, and the one
//!   [`robots::Command`] type; camera, LiDAR and noise.
//! * **The world** ([`world`]): [`world::Site`] (one per map, shared) and [`world::World`],
//!   advanced by one explicit `step(&[Command])`; it assembles what planners see
//!   ([`world::Observation`], [`world::EpisodeContext`]).
//! * **The environment** ([`episode`]): [`episode::Env`] — world + the runtime's team belief +
//!   ground truth, `reset(seed)` / `step(commands)` — the one episode loop that evaluation, the
//!   trainer's rollout and host-in-the-loop all step; the runner, scorer and trace around it.
//! * **Decisions** ([`planners`]): the `Planner` trait, the baselines and the learned policy
//!   (one `MarlPlanner` over the runtime's quantised or f32 weights).
//! * **Harnesses** ([`eval`], [`hil`], [`bench`]): the one method registry
//!   (`eval::methods`, every name → planner), the suites and their files; the policy behind a
//!   transport; the benchmarks. `render` (feature `figures`) draws; `cli` (feature `cli`, on by
//!   default) is the thin command line over all of it.
//!
//! ## Promises
//!
//! * **Determinism.** An episode is a function of (scenario, seed, fixed cameras, planner):
//!   the same inputs give the same episode digest bit for bit, whatever the thread count
//!   (suites write rows in episode-index order; every random draw comes from a named stream of
//!   the episode seed), and whatever the target: every transcendental goes through [`math`]
//!   (the `libm` crate), never the host's C library. Digests are pinned on every target
//!   (`tests/determinism.rs`); CI checks them on x86_64 and on aarch64 under `qemu-aarch64`.
//! * **Errors are values.** Bad scenarios, blobs, shards and arguments come back as typed
//!   errors that name the key, path or argument; the CLI prints them and exits non-zero.
//! * **Nothing half-written.** Output files are written to a temporary name and renamed; a
//!   suite's manifest is written last.

pub mod bench;
#[cfg(feature = "cli")]
pub mod cli;
pub mod episode;
pub mod eval;
pub mod hil;
pub mod humans;
pub mod map;
pub mod math;
pub mod planners;
#[cfg(feature = "figures")]
pub mod render;
pub mod robots;
pub mod scenario;
pub mod sensors;
pub mod world;

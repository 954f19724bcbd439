//! The scenario: every physical constant of the simulation in one TOML schema.
//!
//! `scenarios/default.toml` is the paper's setup (Table I). Files are parsed with serde,
//! unknown keys are rejected, and [`Scenario::validate`] rejects out-of-range values naming the
//! key (`humans.speed`, …). Nothing else in the host holds a physical constant.
mod config;
pub mod rng;
pub mod validate;
mod ziggurat_tables;

pub use config::*;

//! The socialdrive intersection simulator: a pure library (no ROS), deterministic for a seed.
//!
//! [`Simulator`] runs episodes; an [`AvDriver`] drives the AV each sub-step
//! ([`ActionDriver`] for high-level actions; the rule-based baseline lives in
//! `socialdrive_planner`). See the
//! module docs of [`behavior`] for the HVs' right-of-way rules.
pub mod behavior;
pub mod config;
pub mod conflicts;
pub mod control;
pub mod convert;
pub mod geometry;
pub mod idm;
pub mod kinematics;
pub mod layout;
pub mod markers;
pub mod metrics;
pub mod mobil;
pub mod observation;
pub mod reward;
pub mod sim;
pub mod stats;
pub mod style;
pub mod traffic;
pub mod vehicle;

pub use config::SimConfig;
pub use control::HighLevelAction;
pub use sim::{ActionDriver, AvCommand, AvDriver, EpisodeStats, LoggedVehicle, NoAv, Simulator, StepOutcome};

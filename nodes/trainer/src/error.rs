//! The trainer's error type: every variant names what it concerns (bag, topic, stamp, file).

use std::path::PathBuf;

/// Why bags could not be turned into episodes, or an update or a state file failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainerError {
    /// The bag could not be opened or read (damage, missing files).
    #[error("training bag: {0}")]
    Bag(#[from] socialdrive_bags::BagError),
    /// Topics the trainer needs are missing, or hold another type or message definition.
    #[error("training bag {path}: {problems} (the bag has: {present})")]
    Topics { path: PathBuf, problems: String, present: String },
    /// The stored R_global disagrees with cos(φ)·R_E + sin(φ)·R_C although φ agrees.
    #[error(
        "training bag {path}: /simulator/step at stamp {stamp_ns} ns: stored r_global {stored} ≠ \
         cos(φ)·r_ego + sin(φ)·r_coord = {recomputed} (φ = {phi} rad)"
    )]
    RewardMismatch { path: PathBuf, stamp_ns: u64, stored: f64, recomputed: f64, phi: f64 },
    /// The messages of one episode do not fit together (e.g. an action without states).
    #[error("training bag {path}: at stamp {stamp_ns} ns: {message}")]
    Inconsistent { path: PathBuf, stamp_ns: u64, message: String },
    /// The episodes do not fit the network (row count, row width).
    #[error("training data: {0}")]
    Data(String),
    /// An on-policy update got no decisions of the current policy version.
    #[error(
        "no decisions of the current policy version {version} to learn from ({stale_decisions} of other versions left out)"
    )]
    NoCurrentData { version: u32, stale_decisions: usize },
    /// A trainer state file is unreadable or does not fit.
    #[error("trainer state {path}: {message}")]
    State { path: PathBuf, message: String },
    /// Writing a trainer state file failed.
    #[error("trainer state {path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    /// A tensor operation failed (a bug or an unusable network).
    #[error("trainer: tensor operation: {0}")]
    Candle(#[from] candle_core::Error),
}

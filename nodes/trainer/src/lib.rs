//! Offline training of the AV's policy from rosbag2 MCAP rollouts (no ROS, no DDS).
//!
//! - [`from_bags`]: bags → [`Episode`]s of [`Transition`]s, with the policy inputs rebuilt by
//!   the planner's own code and R_global recomputed with the trainer's φ;
//! - [`gae`]: GAE(λ) with time-outs bootstrapped, not treated as crashes;
//! - [`ppo`] (PPO-clip), [`a2c`], [`dqn`] (replay buffer, soft target network): the update
//!   rules, on `socialdrive_planner`'s `PolicyNet`;
//! - [`Trainer`]: network + Adam + generator; [`TrainerState`] saves and restores it for a
//!   bit-exact resume;
//! - [`TrainerConfig`]: every setting, loaded from `config/trainer.yaml`.
//!
//! A rollout loop reads bags with [`bags_to_episodes`], calls [`Trainer::update`], writes
//! [`Trainer::policy_file`] and collects again with it. PPO and A2C learn only from the
//! current version's episodes ([`current_version`]); DQN's buffer takes every bag.

pub mod a2c;
pub mod config;
pub mod dqn;
pub mod episode;
pub mod error;
pub mod from_bags;
pub mod gae;
pub mod metrics;
pub mod normalize;
pub mod optim;
pub mod ppo;
pub mod rollout;
pub mod shaping;
pub mod state;
pub mod trainer;
pub mod watch;

pub use config::{A2cConfig, Algorithm, DqnConfig, PpoConfig, SafetyConfig, TrainerConfig};
pub use episode::{Episode, EpisodeEnd, Transition, VersionCount, current_version};
pub use error::TrainerError;
pub use from_bags::{BagEpisodes, TransitionConfig, bags_to_episodes, read_bag};
pub use metrics::{RolloutStats, UpdateMetrics};
pub use trainer::{Trainer, TrainerState};
pub use watch::{BagDirTrainer, BagOutcome};

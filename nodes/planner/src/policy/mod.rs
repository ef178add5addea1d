//! The learned AV's policy (candle, no ROS): configuration, inputs from messages, the
//! ego-attention and MLP networks, and the weights file.

pub mod config;
pub mod file;
pub mod input;
pub mod net;

pub use config::{ADVICE_WIDTH, CONFLICT_WIDTH, PolicyConfig, PolicyKind, PriorsKind, RowFrame};
pub use file::{PolicyFile, PolicyFileError};
pub use input::{Advice, AvSelf, ConflictRow, PolicyInput, Priors, build_input, observation_from_states};
pub use net::{ACTIONS, Evaluation, PolicyBatch, PolicyNet, PolicyOutput};

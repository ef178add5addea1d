//! Driving prior learning (paper §V-B): a GRU variational autoencoder over HV trajectory
//! windows, its data generation, training, evaluation against a hand-made feature baseline,
//! benchmarks, and the pure part of the DPL node ([`encoder::DplEncoder`]).
//!
//! No ROS in here: the ROS 2 adapter wraps [`encoder::DplEncoder::latents`].

pub mod adam;
pub mod alloc;
pub mod bag_io;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod data;
pub mod encoder;
pub mod eval;
pub mod fastmath;
pub mod features;
pub mod fused_gru;
pub mod gru;
pub mod gru_kernel;
pub mod gru_step;
pub mod model;
pub mod overrides;
pub mod plot;
pub mod probe;
pub mod refresh;
pub mod train;
pub mod weights;
pub mod window;

pub use cli::{BenchArgs, DataArgs, EvalArgs, TrainArgs, bench_command, data_command, eval_command, train_command};
pub use config::{DplConfig, ModelConfig};
pub use encoder::DplEncoder;
pub use model::DplModel;

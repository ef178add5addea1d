//! ROS 2 node runtime and every socialdrive node adapter over DDS: simulator, planner, DPL,
//! bag recorder and bag player.
//!
//! The runtime ([`args`], [`names`], [`context`], [`qos`], [`clock`], [`shutdown`],
//! [`params`], [`netns`], [`security`]) wraps ros2-client / RustDDS with rcl's conventions; the nodes
//! ([`sim_node`], [`planner_node`], [`dpl_node`], [`recorder`], [`player`]) are thin adapters
//! over the pure libraries (`socialdrive_sim`, `socialdrive_planner`, `socialdrive_dpl`,
//! `socialdrive_bags`) that run the very same calls as the in-process loop. This is the only
//! crate of the workspace with ros2-client or RustDDS below it (a test of the root package
//! checks that). [`testing`] runs DDS tests in loopback-only network namespaces.

pub mod args;
pub mod bag_node_error;
pub mod bench;
pub mod clock;
pub mod context;
pub mod dpl_node;
mod graph_info;
pub mod launch;
pub mod logging;
pub mod message;
pub mod names;
pub mod netns;
pub mod param_services;
pub mod params;
pub mod planner_node;
pub mod player;
pub mod qos;
pub mod recorder;
pub mod security;
pub mod shutdown;
pub mod sim_node;
pub mod testing;
pub mod trainer_node;

pub use args::{RosArgs, parse_ros_args};
pub use bag_node_error::BagNodeError;
pub use bench::{DdsBenchConfig, DdsBenchReport, bench_dds};
pub use context::{ContextConfig, RosNode, RosPublisher, RosSubscription};
pub use dpl_node::{DplNode, DplNodeConfig, run_dpl_node};
pub use launch::{run_in_threads, run_in_threads_on, run_launch, run_planner_node, run_simulator_node};
pub use planner_node::{PlannerNode, PlannerNodeConfig};
pub use player::{PlayArgs, PlayConfig, PlayReport, play, play_command};
pub use recorder::{RecordArgs, RecordConfig, record, record_command};
pub use shutdown::Shutdown;
pub use sim_node::{SimNode, SimNodeConfig, SimRunOptions, SimRunReport};
pub use trainer_node::{TrainerNode, TrainerNodeConfig, run_trainer_node};

//! ROS 2 node runtime and the socialdrive nodes (simulator, planner) over DDS.
//!
//! The runtime ([`args`], [`names`], [`context`], [`qos`], [`clock`], [`shutdown`],
//! [`params`]) wraps ros2-client / RustDDS with rcl's conventions; the nodes
//! ([`sim_node`], [`planner_node`]) are thin adapters over the pure libraries
//! (`socialdrive_sim`, `socialdrive_planner`) that run the very same calls as the in-process
//! loop. [`testing`] runs DDS tests in loopback-only network namespaces.

pub mod args;
pub mod bench;
pub mod clock;
pub mod context;
pub mod launch;
pub mod message;
pub mod names;
pub mod netns;
pub mod params;
pub mod planner_node;
pub mod qos;
pub mod shutdown;
pub mod sim_node;
pub mod testing;

pub use args::{RosArgs, parse_ros_args};
pub use bench::{DdsBenchConfig, DdsBenchReport, bench_dds};
pub use context::{ContextConfig, RosNode, RosPublisher, RosSubscription};
pub use launch::{run_in_threads, run_launch, run_planner_node, run_simulator_node};
pub use planner_node::{PlannerNode, PlannerNodeConfig};
pub use shutdown::Shutdown;
pub use sim_node::{SimNode, SimNodeConfig, SimRunOptions, SimRunReport};

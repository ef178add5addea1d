//! Planners for the AV. They see only what a ROS 2 planner node receives — the
//! `VehicleStateArray` of the simulator (positions, velocities, headings, sizes; no routes,
//! styles or intentions), and for the learned policy the DPL node's latents and the HVs'
//! windows — so that the node and the in-process loop run one and the same code.

pub mod eval;
pub mod learned;
pub mod lockstep;
pub mod markers;
pub mod observed;
pub mod policy;
pub mod rule_based;
pub mod shield;
pub mod stats;

pub use learned::{ActionSelection, LearnedConfig, LearnedPlanner, MissingPriors};
pub use rule_based::{PlannerDriver, RuleBasedPlanner};

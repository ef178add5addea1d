//! Planners for the AV. They see only what a ROS 2 planner node receives — the
//! `VehicleStateArray` of the simulator (positions, velocities, headings, sizes; no routes,
//! styles or intentions) — so that the node and the in-process loop run one and the same code.

pub mod lockstep;
pub mod observed;
pub mod rule_based;

pub use rule_based::{PlannerDriver, RuleBasedPlanner};

//! Shared test helpers. Each test binary uses a different subset.
#![allow(dead_code)]

pub mod msgfile;
pub mod shape;

/// Calls `$f::<T>()` for every message type of the crate; `all_types_listed` checks that this
/// list and the crate's registry agree, so a new type cannot be left out of the tests.
#[macro_export]
macro_rules! for_each_type {
    ($f:ident) => {{
        use socialdrive_msgs::{builtin_interfaces, msg, rosgraph_msgs, std_msgs};
        vec![
            $f::<builtin_interfaces::Time>(),
            $f::<std_msgs::Header>(),
            $f::<rosgraph_msgs::Clock>(),
            $f::<msg::VehicleState>(),
            $f::<msg::VehicleStateArray>(),
            $f::<msg::Position2D>(),
            $f::<msg::HvTrajectory>(),
            $f::<msg::HvTrajectoryArray>(),
            $f::<msg::StepOutcome>(),
            $f::<msg::HvGroundTruth>(),
            $f::<msg::GroundTruthArray>(),
            $f::<msg::DrivingPrior>(),
            $f::<msg::DrivingPriorArray>(),
            $f::<msg::HighLevelAction>(),
            $f::<msg::ControlCommand>(),
            $f::<msg::TrainerStatus>(),
        ]
    }};
}

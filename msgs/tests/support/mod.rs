//! Shared test helpers. Each test binary uses a different subset.
#![allow(dead_code)]

pub mod msgfile;
pub mod shape;

/// Calls `$f::<T>()` for every message type of the crate; `all_types_listed` checks that this
/// list and the crate's registry agree, so a new type cannot be left out of the tests.
#[macro_export]
macro_rules! for_each_type {
    ($f:ident) => {{
        use socialdrive_msgs::{
            builtin_interfaces, geometry_msgs, msg, rosgraph_msgs, sensor_msgs, std_msgs, visualization_msgs,
        };
        vec![
            $f::<builtin_interfaces::Time>(),
            $f::<builtin_interfaces::Duration>(),
            $f::<std_msgs::Header>(),
            $f::<std_msgs::ColorRGBA>(),
            $f::<geometry_msgs::Point>(),
            $f::<geometry_msgs::Quaternion>(),
            $f::<geometry_msgs::Pose>(),
            $f::<geometry_msgs::Vector3>(),
            $f::<sensor_msgs::CompressedImage>(),
            $f::<visualization_msgs::UVCoordinate>(),
            $f::<visualization_msgs::MeshFile>(),
            $f::<visualization_msgs::Marker>(),
            $f::<visualization_msgs::MarkerArray>(),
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

//! The ROS packages whose types are generated (shared by `build.rs` and the `msg_parser` fuzz
//! target, which compiles the generator in by path).

/// The packages whose types are generated, and where their `.msg` files live.
pub const PACKAGES: &[(&str, &str)] = &[
    ("socialdrive_msgs", "msg"),
    ("std_msgs", "std_interfaces/std_msgs/msg"),
    ("builtin_interfaces", "std_interfaces/builtin_interfaces/msg"),
    ("rosgraph_msgs", "std_interfaces/rosgraph_msgs/msg"),
    ("geometry_msgs", "std_interfaces/geometry_msgs/msg"),
    ("sensor_msgs", "std_interfaces/sensor_msgs/msg"),
    ("visualization_msgs", "std_interfaces/visualization_msgs/msg"),
];

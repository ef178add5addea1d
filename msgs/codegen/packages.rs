//! The ROS packages whose types are generated (shared by `build.rs` and the `msg_parser` fuzz
//! target, which compiles the generator in by path).

/// The packages whose types are generated (Rust, rosbag2 schemas, RIHS01 hashes and IDL), and
/// where their `.msg` files live.
pub const PACKAGES: &[(&str, &str)] = &[
    ("socialdrive_msgs", "msg"),
    ("std_msgs", "std_interfaces/std_msgs/msg"),
    ("builtin_interfaces", "std_interfaces/builtin_interfaces/msg"),
    ("rosgraph_msgs", "std_interfaces/rosgraph_msgs/msg"),
    ("geometry_msgs", "std_interfaces/geometry_msgs/msg"),
    ("sensor_msgs", "std_interfaces/sensor_msgs/msg"),
    ("visualization_msgs", "std_interfaces/visualization_msgs/msg"),
];

/// Message packages that get IDL only: the nodes' own Rust types for them come from
/// ros2-client, and the interop tests' C and C++ peers need their DDS form.
pub const IDL_ONLY_PACKAGES: &[(&str, &str)] = &[("rcl_interfaces", "std_interfaces/rcl_interfaces/msg")];

/// Service packages (`.srv` files) that get IDL: the parameter services' request and reply
/// types, for the peers' `ros2 param` clients.
pub const SERVICE_PACKAGES: &[(&str, &str)] = &[("rcl_interfaces", "std_interfaces/rcl_interfaces/srv")];

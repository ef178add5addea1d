//! ROS 2 interface package `socialdrive_msgs`: the Rust side.
//!
//! The `.msg` files in `msgs/msg/` are the single source of truth: `build.rs` generates the
//! structs of [`msg`] from them, and the standard types this package needs ([`std_msgs`],
//! [`builtin_interfaces`], [`rosgraph_msgs`], and for the scene markers
//! [`visualization_msgs`] with the [`geometry_msgs`] and [`sensor_msgs`] types it uses) from
//! verbatim upstream copies in `msgs/std_interfaces/`. Every struct derives serde `Serialize`/`Deserialize` with fields in
//! `.msg` order, which is CDR wire order (`Vec<T>` = sequence, `[T; N]` = fixed array), so it
//! works directly as a `ros2-client` message and with [`to_cdr`]/[`from_cdr`].
//!
//! Every type implements [`RosMessage`]: its ROS type name, DDS type name, `.msg` fields and
//! the rosbag2 `ros2msg` schema for MCAP bags.

mod cdr;
mod ros_message;

pub use cdr::{
    CdrError, ENCAPSULATION_CDR_BE, ENCAPSULATION_CDR_LE, from_cdr, from_cdr_payload, from_cdr_payload_be, to_cdr,
    to_cdr_payload,
};
pub use ros_message::{RosMessage, TypeInfo, all_types, type_info};

/// Types of package `socialdrive_msgs` (`socialdrive_msgs/msg/*`).
pub mod msg {
    include!(concat!(env!("OUT_DIR"), "/socialdrive_msgs.rs"));
}

/// The standard types `std_msgs/msg/Header` and `std_msgs/msg/ColorRGBA`.
pub mod std_msgs {
    include!(concat!(env!("OUT_DIR"), "/std_msgs.rs"));
}

/// The standard types `builtin_interfaces/msg/Time` and `builtin_interfaces/msg/Duration`.
pub mod builtin_interfaces {
    include!(concat!(env!("OUT_DIR"), "/builtin_interfaces.rs"));
}

/// The standard type `rosgraph_msgs/msg/Clock` (the `/clock` topic).
pub mod rosgraph_msgs {
    include!(concat!(env!("OUT_DIR"), "/rosgraph_msgs.rs"));
}

/// The standard types `geometry_msgs/msg/{Point, Pose, Quaternion, Vector3}` (for markers).
pub mod geometry_msgs {
    include!(concat!(env!("OUT_DIR"), "/geometry_msgs.rs"));
}

/// The standard type `sensor_msgs/msg/CompressedImage` (a field of `Marker`).
pub mod sensor_msgs {
    include!(concat!(env!("OUT_DIR"), "/sensor_msgs.rs"));
}

/// The standard types `visualization_msgs/msg/{Marker, MarkerArray, MeshFile, UVCoordinate}`
/// (`/simulator/markers` and the other scene topics; RViz and Foxglove draw them).
pub mod visualization_msgs {
    include!(concat!(env!("OUT_DIR"), "/visualization_msgs.rs"));
}

mod registry {
    include!(concat!(env!("OUT_DIR"), "/registry.rs"));
}

/// The OMG IDL of every message type, in the DDS form ROS 2's RMWs use
/// (`pkg::msg::dds_::Type_`), generated from the `.msg` files like the Rust types
/// (`codegen/idl.rs`): what the interop tests feed to Cyclone DDS's `idlc` and Fast DDS's
/// `fastddsgen` to build their C and C++ peers.
pub mod idl {
    include!(concat!(env!("OUT_DIR"), "/idl.rs"));

    /// The IDL file `pkg/msg/Type.idl` of `pkg/msg/Type` and, depth first, of every type it
    /// includes, each once (dependencies before the types that include them).
    pub fn closure(type_names: &[&str]) -> Vec<(&'static str, &'static str)> {
        fn visit(path: &str, out: &mut Vec<(&'static str, &'static str)>) {
            let Some(&(p, text)) = IDL_FILES.iter().find(|(p, _)| *p == path) else { return };
            if out.iter().any(|(q, _)| *q == p) {
                return;
            }
            for line in text.lines() {
                if let Some(dep) = line.strip_prefix("#include \"").and_then(|l| l.strip_suffix('"')) {
                    visit(dep, out);
                }
            }
            out.push((p, text));
        }
        let mut out = Vec::new();
        for t in type_names {
            visit(&format!("{}.idl", t), &mut out);
        }
        out
    }
}

//! The [`RosMessage`] trait and the registry of all types.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A ROS 2 message type with everything needed to publish, record and decode it.
///
/// Implemented (by generated code) for every type of this crate.
pub trait RosMessage: Serialize + DeserializeOwned + 'static {
    /// ROS package, e.g. `"socialdrive_msgs"`.
    const PACKAGE: &'static str;
    /// Type name within the package, e.g. `"VehicleStateArray"`.
    const NAME: &'static str;
    /// Full ROS 2 type name, e.g. `"socialdrive_msgs/msg/VehicleStateArray"` (the MCAP schema
    /// name and rosbag2 topic type).
    const TYPE_NAME: &'static str;
    /// The `.msg` fields in wire order: `(name, type as written in the .msg)`, e.g.
    /// `("vehicles", "VehicleState[]")`. Constants are not listed.
    const FIELDS: &'static [(&'static str, &'static str)];
    /// The type's own `.msg` file text, verbatim.
    const MSG_TEXT: &'static str;
    /// See [`RosMessage::schema_text`].
    const SCHEMA_TEXT: &'static str;
    /// The type's RIHS01 hash (`RIHS01_` + 64 hex digits), as ROS 2 Iron and later compute it
    /// from the type description (REP 2011: the fields with their type ids, capacities and
    /// nested type names, and every referenced type; constants, comments and defaults left
    /// out), the value of rosbag2's `type_description_hashes` and of `typehash=` in DDS
    /// USER_DATA.
    const TYPE_HASH: &'static str;

    /// The rosbag2 `ros2msg` schema (MCAP schema `data`, encoding `ros2msg`), built exactly as
    /// rosbag2's `LocalMessageDefinitionSource::get_full_text` builds it:
    ///
    /// 1. the type's own `.msg` file text, verbatim (comments and constants included, with the
    ///    file's final newline);
    /// 2. then, for each dependency not written yet, `"\n"`, a line of exactly 80 `=`, a line
    ///    `MSG: pkg/Type` (the name as the field spells it, without `/msg/`, e.g.
    ///    `MSG: std_msgs/Header`; a same-package `Type` becomes `pkg/Type`), then that type's
    ///    text followed recursively by its own unwritten dependencies.
    ///
    /// A type's dependencies are visited in sorted (byte-wise) `pkg/Type` order, because
    /// rosbag2 collects them in a `std::set`; each type appears once, where the depth-first
    /// walk first meets it. Since every text ends with a newline, a blank line precedes each
    /// separator.
    fn schema_text() -> &'static str {
        Self::SCHEMA_TEXT
    }

    /// The DDS topic type name ROS 2 uses on the wire, e.g.
    /// `"socialdrive_msgs::msg::dds_::VehicleStateArray_"`.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

/// Static description of one message type, for code that handles types by name (recorder,
/// player, bag readers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TypeInfo {
    /// e.g. `"socialdrive_msgs/msg/ControlCommand"`.
    pub type_name: &'static str,
    /// e.g. `"socialdrive_msgs::msg::dds_::ControlCommand_"`.
    pub dds_type_name: &'static str,
    /// The rosbag2 `ros2msg` schema (see [`RosMessage::schema_text`]).
    pub schema_text: &'static str,
    /// The RIHS01 type hash (see [`RosMessage::TYPE_HASH`]).
    pub type_hash: &'static str,
}

/// Every type of this crate (custom and standard), sorted by type name.
pub fn all_types() -> &'static [TypeInfo] {
    crate::registry::ALL_TYPES
}

/// The type called `type_name` (`pkg/msg/Type`), if this crate has it.
pub fn type_info(type_name: &str) -> Option<&'static TypeInfo> {
    all_types().iter().find(|t| t.type_name == type_name)
}

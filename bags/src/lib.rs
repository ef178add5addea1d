//! rosbag2-profile MCAP bags, the format alone: writer, readers, recovery, `info`, metadata
//! and the QoS profiles rosbag2 records. No DDS in here: the recorder and the player are ROS 2
//! nodes and live with the other node adapters (`socialdrive_ros::recorder`, `::player`).
//!
//! Bags follow ROS 2 Jazzy's MCAP storage so that `ros2 bag`, rosbags and Foxglove read them:
//! a directory with `<dirname>_0.mcap` and `metadata.yaml` (version 9); MCAP profile `ros2`,
//! schema encoding `ros2msg` (the full `.msg` text with dependencies), message encoding `cdr`,
//! message data with the 4-byte CDR encapsulation header, chunked (optionally zstd), each
//! channel carrying `offered_qos_profiles` equal to the QoS in `metadata.yaml`.
//!
//! - [`BagWriter`] writes; [`BagReader`] reads a directory bag or a bare `.mcap`;
//! - [`BagReader::open_verified`] also checks every chunk's CRC (with the `mcap` crate's
//!   check), which a file indexed from its intact summary would otherwise skip;
//! - reading is linear and damage-tolerant: every intact message comes out (those wholly
//!   inside the readable part of a chunk cut short included), then an error naming the file
//!   and byte offset; [`recover`] writes those messages to a clean bag;
//! - [`Provenance`] is what produced a bag, in its `custom_data` (`metadata.yaml` and an MCAP
//!   Metadata record); [`diff_bags`] compares two bags topic by topic, field by field;
//! - [`QosProfile`] is a topic's `offered_qos_profiles` entry as `metadata.yaml` and the MCAP
//!   channel hold it.

pub mod diff;
mod error;
mod metadata;
mod provenance;
mod qos;
mod reader;
mod records;
mod recover;
mod salvage;
mod verify;
mod walk;
mod writer;

pub use diff::{BagDiff, DiffOptions, Tolerances, diff_bags};
pub use error::BagError;
pub use provenance::{KEY_PREFIX, Provenance, ProvenanceError};
pub use qos::{Durability, History, Liveliness, QosDuration, QosProfile, Reliability};
pub use reader::{BagInfo, BagReader, Damage, RawMessage, TopicInfo};
pub use recover::{RecoverReport, recover};
pub use writer::{
    BagSummary, BagWriter, CUSTOM_DATA_RECORD, Compression, LIBRARY, MESSAGE_ENCODING, PROFILE, QOS_METADATA_KEY,
    SCHEMA_ENCODING, WriterOptions,
};

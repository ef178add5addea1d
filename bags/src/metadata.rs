//! rosbag2's `metadata.yaml` (version 9, as ROS 2 Jazzy writes it), read and written.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::BagError;
use crate::qos::QosProfile;

/// The metadata version written (Jazzy's).
pub const METADATA_VERSION: u32 = 9;
/// Highest metadata version read.
pub const MAX_METADATA_VERSION: u32 = 9;

/// The whole file: one top-level key.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

/// `rosbag2_bagfile_information`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: NanosecondsSinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileEntry>,
    #[serde(default, deserialize_with = "null_as_empty_map")]
    pub custom_data: BTreeMap<String, String>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub(crate) struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub(crate) struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    #[serde(default)]
    pub offered_qos_profiles: QosField,
    #[serde(default)]
    pub type_description_hash: String,
}

/// Version 9 writes a list; versions ≤ 8 a YAML string holding the list.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub(crate) enum QosField {
    List(Vec<QosProfile>),
    Text(String),
}

impl Default for QosField {
    fn default() -> Self {
        Self::List(Vec::new())
    }
}

impl QosField {
    pub fn profiles(&self) -> Result<Vec<QosProfile>, String> {
        match self {
            Self::List(l) => Ok(l.clone()),
            Self::Text(t) => QosProfile::list_from_yaml(t),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FileEntry {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

fn null_as_empty_map<'de, D: serde::Deserializer<'de>>(d: D) -> Result<BTreeMap<String, String>, D::Error> {
    Ok(Option::<BTreeMap<String, String>>::deserialize(d)?.unwrap_or_default())
}

impl MetadataFile {
    pub fn read(path: &Path) -> Result<Self, BagError> {
        let text = std::fs::read_to_string(path).map_err(|e| BagError::io(path, "reading metadata.yaml", e))?;
        let file: MetadataFile = serde_norway::from_str(&text)
            .map_err(|e| BagError::Metadata { path: path.to_path_buf(), reason: e.to_string() })?;
        let info = &file.rosbag2_bagfile_information;
        if info.version > MAX_METADATA_VERSION {
            return Err(BagError::Metadata {
                path: path.to_path_buf(),
                reason: format!("version {} is newer than the newest supported ({MAX_METADATA_VERSION})", info.version),
            });
        }
        if info.storage_identifier != "mcap" {
            return Err(BagError::Metadata {
                path: path.to_path_buf(),
                reason: format!(
                    "storage_identifier `{}` is not `mcap` (only MCAP bags are read)",
                    info.storage_identifier
                ),
            });
        }
        if !info.compression_mode.is_empty() && !info.compression_mode.eq_ignore_ascii_case("none") {
            return Err(BagError::Metadata {
                path: path.to_path_buf(),
                reason: format!(
                    "compression_mode `{}` (whole-file or per-message compression) is not supported; chunk compression inside MCAP is",
                    info.compression_mode
                ),
            });
        }
        Ok(file)
    }

    pub fn write(&self, path: &Path) -> Result<(), BagError> {
        let text = serde_norway::to_string(self)
            .map_err(|e| BagError::Metadata { path: path.to_path_buf(), reason: e.to_string() })?;
        let tmp = path.with_extension("yaml.tmp");
        std::fs::write(&tmp, text).map_err(|e| BagError::io(&tmp, "writing metadata.yaml", e))?;
        std::fs::rename(&tmp, path).map_err(|e| BagError::io(path, "renaming metadata.yaml into place", e))
    }
}

//! The error type of every bag operation.

use std::path::PathBuf;

/// Why a bag could not be written or read.
///
/// Every variant names the file it concerns; damage names the byte offset where it was found.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// An operating-system error on a file or directory.
    #[error("{path}: {what}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done, e.g. "creating the bag directory".
        what: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// `BagWriter::create` on a directory that exists and is not empty.
    #[error("{path}: refusing to write a bag into an existing non-empty directory")]
    DirectoryNotEmpty {
        /// The directory.
        path: PathBuf,
    },
    /// The MCAP writer failed.
    #[error("{path}: MCAP write failed: {source}")]
    McapWrite {
        /// The `.mcap` file.
        path: PathBuf,
        /// The mcap crate's error.
        #[source]
        source: mcap::McapError,
    },
    /// The file is damaged or not MCAP: cut short, a bad CRC, a malformed record.
    #[error("{path}: damaged at byte offset {offset}: {reason}")]
    Damaged {
        /// The `.mcap` file.
        path: PathBuf,
        /// Byte offset in the file where the damage was found (the start of the record or
        /// field that could not be read).
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// `metadata.yaml` could not be read or does not describe a rosbag2 bag.
    #[error("{path}: invalid rosbag2 metadata: {reason}")]
    Metadata {
        /// The `metadata.yaml` file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A topic was used that the writer or the bag does not have.
    #[error("{path}: unknown topic `{topic}`")]
    UnknownTopic {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// A topic was registered twice with different types.
    #[error("{path}: topic `{topic}` is already registered with type `{existing}`, not `{requested}`")]
    TopicTypeConflict {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The type it has.
        existing: String,
        /// The type asked for.
        requested: String,
    },
    /// A typed read of a topic whose channel has another type.
    #[error("{path}: topic `{topic}` holds `{actual}`, not the requested `{requested}`")]
    TypeMismatch {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The type requested by the caller.
        requested: String,
        /// The channel's schema name.
        actual: String,
    },
    /// A message's bytes could not be decoded as its type.
    #[error("{path}: message on `{topic}` at log time {log_time_ns} ns: {source}")]
    Decode {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time [ns].
        log_time_ns: u64,
        /// The CDR error.
        #[source]
        source: socialdrive_msgs::CdrError,
    },
    /// Invalid input from the caller (bad CDR framing passed to `write_raw`, a bad option).
    #[error("{path}: {reason}")]
    Invalid {
        /// The bag (or the option's context).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>, what: &'static str, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), what, source }
    }

    pub(crate) fn damaged(path: impl Into<PathBuf>, offset: u64, reason: impl Into<String>) -> Self {
        Self::Damaged { path: path.into(), offset, reason: reason.into() }
    }

    /// The byte offset of the damage, for [`BagError::Damaged`].
    pub fn damage_offset(&self) -> Option<u64> {
        match self {
            Self::Damaged { offset, .. } => Some(*offset),
            _ => None,
        }
    }
}

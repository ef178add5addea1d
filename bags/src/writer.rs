//! [`BagWriter`]: rosbag2 directory bags in MCAP storage.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use socialdrive_msgs::{ENCAPSULATION_CDR_LE, RosMessage, to_cdr};

use crate::error::BagError;
use crate::metadata::{
    BagMetadata, FileEntry, METADATA_VERSION, MetadataFile, Nanoseconds, NanosecondsSinceEpoch, QosField,
    TopicMetadata, TopicWithCount,
};
use crate::qos::QosProfile;

/// MCAP profile of rosbag2 bags.
pub const PROFILE: &str = "ros2";
/// MCAP schema encoding of ROS 2 `.msg` schemas.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP message encoding (and rosbag2 serialization format).
pub const MESSAGE_ENCODING: &str = "cdr";
/// Channel metadata key holding the offered QoS profiles (YAML).
pub const QOS_METADATA_KEY: &str = "offered_qos_profiles";
/// Name of the MCAP Metadata record that mirrors `metadata.yaml`'s `custom_data` (written at
/// the start of the file, so that a bag cut short still says what made it).
pub const CUSTOM_DATA_RECORD: &str = "rosbag2.custom_data";
/// The MCAP header's library string.
pub const LIBRARY: &str = concat!("socialdrive_bags ", env!("CARGO_PKG_VERSION"), " (mcap-rs 0.26)");

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Chunks stored as written.
    None,
    /// Chunks compressed with zstd (rosbag2's default for MCAP storage presets).
    #[default]
    Zstd,
}

/// Options of a [`BagWriter`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriterOptions {
    /// Chunk compression (default zstd).
    pub compression: Compression,
    /// The zstd level, 1 (fastest) to 19; 0 (the default) leaves it to the library, level 3
    /// (`socialdrive bench bags` measures the levels against write time and size) [-].
    pub compression_level: u32,
    /// Target uncompressed chunk size [bytes] (default 1 MiB); a chunk is closed once it is
    /// this large, or on [`BagWriter::flush`].
    pub chunk_size: u64,
    /// Longest span of log time one chunk holds [ns] (default 1 s; `None`: no limit): a
    /// message whose log time is this much or more after the first message of the open chunk
    /// closes that chunk first, and the closed chunk is flushed to the operating system. With
    /// log times that follow the wall clock (a recorder), a SIGKILL then loses at most the
    /// open chunk: the last `max_chunk_duration_ns` of messages, or `chunk_size` bytes if
    /// fewer (less when part of it reached the file: see [`crate::recover`]). The check runs as
    /// messages arrive; a writer that must bound the loss while no message comes also calls
    /// [`BagWriter::flush`] on a timer (the recorder does).
    pub max_chunk_duration_ns: Option<u64>,
    /// rosbag2's `custom_data` (free key → value strings, e.g. what produced the bag: see
    /// [`crate::Provenance`]): written to `metadata.yaml` and, as the MCAP Metadata record
    /// [`CUSTOM_DATA_RECORD`], at the start of the file (default: none).
    pub custom_data: BTreeMap<String, String>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            compression_level: 0,
            chunk_size: 1024 * 1024,
            max_chunk_duration_ns: Some(1_000_000_000),
            custom_data: BTreeMap::new(),
        }
    }
}

/// What a finished bag holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagSummary {
    /// The bag directory.
    pub dir: PathBuf,
    /// The MCAP file(s), relative to `dir`.
    pub files: Vec<String>,
    /// Messages written, all topics.
    pub message_count: u64,
    /// Messages per topic (every registered topic, zero included).
    pub topic_message_counts: BTreeMap<String, u64>,
    /// Earliest log time [ns] (0 when empty).
    pub start_time_ns: u64,
    /// Latest log time [ns] (0 when empty).
    pub end_time_ns: u64,
}

impl BagSummary {
    /// `end - start` [ns].
    pub fn duration_ns(&self) -> u64 {
        self.end_time_ns.saturating_sub(self.start_time_ns)
    }
}

struct TopicEntry {
    channel_id: u16,
    type_name: String,
    qos: QosProfile,
    count: u64,
    sequence: u32,
}

/// Writes a rosbag2 directory bag: `dir/<dirname>_0.mcap` and, on [`finish`](Self::finish),
/// `dir/metadata.yaml`.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap_path: PathBuf,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    schemas: BTreeMap<String, u16>,
    topics: BTreeMap<String, TopicEntry>,
    message_count: u64,
    start_time_ns: u64,
    end_time_ns: u64,
    last_log_time_ns: u64,
    custom_data: BTreeMap<String, String>,
    max_chunk_duration_ns: Option<u64>,
    /// Log time of the first message written since the last close of a chunk [ns].
    chunk_start_ns: Option<u64>,
}

impl BagWriter {
    /// A rosbag2 directory bag: creates `dir/` with `dir/<dirname>_0.mcap` and, on finish,
    /// `dir/metadata.yaml`. Refuses to overwrite an existing non-empty directory.
    pub fn create(dir: impl AsRef<Path>, options: WriterOptions) -> Result<BagWriter, BagError> {
        let dir = dir.as_ref().to_path_buf();
        if dir.exists() {
            let mut entries =
                std::fs::read_dir(&dir).map_err(|e| BagError::io(&dir, "listing the bag directory", e))?;
            if entries.next().is_some() {
                return Err(BagError::DirectoryNotEmpty { path: dir });
            }
        } else {
            std::fs::create_dir_all(&dir).map_err(|e| BagError::io(&dir, "creating the bag directory", e))?;
        }
        let stem = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty() && *n != "." && *n != "..")
            .ok_or_else(|| BagError::Invalid {
                path: dir.clone(),
                reason: "a bag directory needs a final path component in UTF-8 to name its file".into(),
            })?
            .to_string();
        if options.chunk_size == 0 {
            return Err(BagError::Invalid { path: dir, reason: "chunk_size must be > 0 bytes".into() });
        }
        if options.compression_level > 19 {
            return Err(BagError::Invalid {
                path: dir,
                reason: format!(
                    "compression_level {}: zstd's levels are 1 to 19 (0: its default)",
                    options.compression_level
                ),
            });
        }
        if options.max_chunk_duration_ns == Some(0) {
            return Err(BagError::Invalid {
                path: dir,
                reason: "max_chunk_duration_ns must be > 0 ns (or None)".into(),
            });
        }
        let file_name = format!("{stem}_0.mcap");
        let mcap_path = dir.join(&file_name);
        let file = File::create_new(&mcap_path).map_err(|e| BagError::io(&mcap_path, "creating the MCAP file", e))?;
        let compression = match options.compression {
            Compression::None => None,
            Compression::Zstd => Some(mcap::Compression::Zstd),
        };
        let mut mcap = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(compression)
            .compression_level(options.compression_level)
            .chunk_size(Some(options.chunk_size))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(|source| BagError::McapWrite { path: mcap_path.clone(), source })?;
        if !options.custom_data.is_empty() {
            let record =
                mcap::records::Metadata { name: CUSTOM_DATA_RECORD.into(), metadata: options.custom_data.clone() };
            mcap.write_metadata(&record).map_err(|source| BagError::McapWrite { path: mcap_path.clone(), source })?;
        }
        tracing::debug!(bag = %dir.display(), file = %file_name, keys = options.custom_data.len(), "bag created");
        Ok(BagWriter {
            dir,
            file_name,
            mcap_path,
            mcap: Some(mcap),
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
            message_count: 0,
            start_time_ns: u64::MAX,
            end_time_ns: 0,
            last_log_time_ns: 0,
            custom_data: options.custom_data,
            max_chunk_duration_ns: options.max_chunk_duration_ns,
            chunk_start_ns: None,
        })
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The MCAP file being written.
    pub fn mcap_path(&self) -> &Path {
        &self.mcap_path
    }

    /// Registers a topic (channel + schema) of a known type, with the QoS profile it was
    /// offered with.
    pub fn add_topic<M: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<(), BagError> {
        self.add_raw_topic(topic, M::TYPE_NAME, M::schema_text(), qos)
    }

    /// Registers a topic of a type known only by name and schema text (for the recorder).
    /// Registering the same topic again with the same type is a no-op.
    pub fn add_raw_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
        qos: &QosProfile,
    ) -> Result<(), BagError> {
        if let Some(existing) = self.topics.get(topic) {
            if existing.type_name == type_name {
                return Ok(());
            }
            return Err(BagError::TopicTypeConflict {
                path: self.dir.clone(),
                topic: topic.to_string(),
                existing: existing.type_name.clone(),
                requested: type_name.to_string(),
            });
        }
        if topic.is_empty() || type_name.is_empty() {
            return Err(BagError::Invalid {
                path: self.dir.clone(),
                reason: format!("topic `{topic}` / type `{type_name}`: neither may be empty"),
            });
        }
        let path = self.mcap_path.clone();
        let mcap = self.mcap.as_mut().ok_or_else(|| finished_error(&path))?;
        let schema_id = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let id = mcap
                    .add_schema(type_name, SCHEMA_ENCODING, schema_text.as_bytes())
                    .map_err(|source| BagError::McapWrite { path: path.clone(), source })?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let metadata = BTreeMap::from([(QOS_METADATA_KEY.to_string(), QosProfile::list_to_yaml(&[*qos]))]);
        let channel_id = mcap
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)
            .map_err(|source| BagError::McapWrite { path: path.clone(), source })?;
        tracing::debug!(topic, type_name, channel_id, "topic registered");
        self.topics.insert(
            topic.to_string(),
            TopicEntry { channel_id, type_name: type_name.to_string(), qos: *qos, count: 0, sequence: 0 },
        );
        Ok(())
    }

    /// Whether `topic` is registered.
    pub fn has_topic(&self, topic: &str) -> bool {
        self.topics.contains_key(topic)
    }

    /// Serialises (CDR little-endian with the encapsulation header) and writes, with
    /// publish time = log time [ns].
    pub fn write<M: RosMessage>(&mut self, topic: &str, log_time_ns: u64, msg: &M) -> Result<(), BagError> {
        if let Some(entry) = self.topics.get(topic)
            && entry.type_name != M::TYPE_NAME
        {
            return Err(BagError::TypeMismatch {
                path: self.dir.clone(),
                topic: topic.to_string(),
                requested: M::TYPE_NAME.to_string(),
                actual: entry.type_name.clone(),
            });
        }
        self.write_bytes(topic, log_time_ns, log_time_ns, &to_cdr(msg))
    }

    /// Writes CDR bytes as they are, with publish time = log time [ns]. If `cdr` lacks the
    /// 4-byte encapsulation header (as RustDDS delivers payloads), pass `has_header: false`
    /// and the little-endian header `00 01 00 00` is added.
    pub fn write_raw(&mut self, topic: &str, log_time_ns: u64, cdr: &[u8], has_header: bool) -> Result<(), BagError> {
        self.write_raw_at(topic, log_time_ns, log_time_ns, cdr, has_header)
    }

    /// [`write_raw`](Self::write_raw) with a separate publish time [ns] (e.g. the DDS source
    /// timestamp).
    pub fn write_raw_at(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
        has_header: bool,
    ) -> Result<(), BagError> {
        if has_header {
            if cdr.len() < 4 {
                return Err(BagError::Invalid {
                    path: self.dir.clone(),
                    reason: format!(
                        "topic `{topic}`: {} bytes passed as CDR with header, shorter than the 4-byte encapsulation header",
                        cdr.len()
                    ),
                });
            }
            self.write_bytes(topic, log_time_ns, publish_time_ns, cdr)
        } else {
            let mut data = Vec::with_capacity(cdr.len() + 4);
            data.extend_from_slice(&ENCAPSULATION_CDR_LE);
            data.extend_from_slice(cdr);
            self.write_bytes(topic, log_time_ns, publish_time_ns, &data)
        }
    }

    fn write_bytes(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let path = self.mcap_path.clone();
        let entry = self
            .topics
            .get_mut(topic)
            .ok_or_else(|| BagError::UnknownTopic { path: self.dir.clone(), topic: topic.to_string() })?;
        let mcap = self.mcap.as_mut().ok_or_else(|| finished_error(&path))?;
        if let (Some(limit), Some(start)) = (self.max_chunk_duration_ns, self.chunk_start_ns)
            && log_time_ns.saturating_sub(start) >= limit
        {
            mcap.flush().map_err(|source| BagError::McapWrite { path: path.clone(), source })?;
            self.chunk_start_ns = None;
        }
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel_id,
            sequence: entry.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        mcap.write_to_known_channel(&header, data).map_err(|source| BagError::McapWrite { path, source })?;
        self.chunk_start_ns.get_or_insert(log_time_ns);
        entry.sequence = entry.sequence.wrapping_add(1);
        entry.count += 1;
        if log_time_ns < self.last_log_time_ns {
            tracing::warn!(
                topic,
                log_time_ns,
                previous_ns = self.last_log_time_ns,
                "log time goes backwards; readers return file order across chunks"
            );
        }
        self.last_log_time_ns = log_time_ns;
        self.message_count += 1;
        self.start_time_ns = self.start_time_ns.min(log_time_ns);
        self.end_time_ns = self.end_time_ns.max(log_time_ns);
        Ok(())
    }

    /// Closes the current chunk and flushes the file to the operating system, so that every
    /// message written so far survives a kill of the process afterwards.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let path = self.mcap_path.clone();
        let mcap = self.mcap.as_mut().ok_or_else(|| finished_error(&path))?;
        mcap.flush().map_err(|source| BagError::McapWrite { path, source })?;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.message_count
    }

    /// Ends the MCAP file (summary, footer) and writes `metadata.yaml`. Also done on drop as
    /// a best effort.
    pub fn finish(mut self) -> Result<BagSummary, BagError> {
        self.finish_in_place()
    }

    fn finish_in_place(&mut self) -> Result<BagSummary, BagError> {
        let path = self.mcap_path.clone();
        let mut mcap = self.mcap.take().ok_or_else(|| finished_error(&path))?;
        mcap.finish().map_err(|source| BagError::McapWrite { path: path.clone(), source })?;
        let mut inner = mcap.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| BagError::io(&path, "flushing the MCAP file", e))?;
        let file = inner.into_inner().map_err(|e| BagError::io(&path, "flushing the MCAP file", e.into_error()))?;
        file.sync_all().map_err(|e| BagError::io(&path, "syncing the MCAP file", e))?;
        let summary = self.summary();
        self.metadata(&summary).write(&self.dir.join("metadata.yaml"))?;
        tracing::info!(bag = %self.dir.display(), messages = summary.message_count, "bag finished");
        Ok(summary)
    }

    fn summary(&self) -> BagSummary {
        let (start, end) = if self.message_count == 0 { (0, 0) } else { (self.start_time_ns, self.end_time_ns) };
        BagSummary {
            dir: self.dir.clone(),
            files: vec![self.file_name.clone()],
            message_count: self.message_count,
            topic_message_counts: self.topics.iter().map(|(t, e)| (t.clone(), e.count)).collect(),
            start_time_ns: start,
            end_time_ns: end,
        }
    }

    fn metadata(&self, summary: &BagSummary) -> MetadataFile {
        let mut topics: Vec<(&String, &TopicEntry)> = self.topics.iter().collect();
        topics.sort_by_key(|(_, e)| e.channel_id);
        MetadataFile {
            rosbag2_bagfile_information: BagMetadata {
                version: METADATA_VERSION,
                storage_identifier: "mcap".into(),
                duration: Nanoseconds { nanoseconds: summary.duration_ns() },
                starting_time: NanosecondsSinceEpoch { nanoseconds_since_epoch: summary.start_time_ns },
                message_count: summary.message_count,
                topics_with_message_count: topics
                    .into_iter()
                    .map(|(name, e)| TopicWithCount {
                        topic_metadata: TopicMetadata {
                            name: name.clone(),
                            type_name: e.type_name.clone(),
                            serialization_format: MESSAGE_ENCODING.into(),
                            offered_qos_profiles: QosField::List(vec![e.qos]),
                            // RIHS01, for the types socialdrive_msgs knows ("" for others, as
                            // rosbag2 writes for a type without a description).
                            type_description_hash: socialdrive_msgs::type_info(&e.type_name)
                                .map_or_else(String::new, |t| t.type_hash.to_owned()),
                        },
                        message_count: e.count,
                    })
                    .collect(),
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: vec![self.file_name.clone()],
                files: vec![FileEntry {
                    path: self.file_name.clone(),
                    starting_time: NanosecondsSinceEpoch { nanoseconds_since_epoch: summary.start_time_ns },
                    duration: Nanoseconds { nanoseconds: summary.duration_ns() },
                    message_count: summary.message_count,
                }],
                custom_data: self.custom_data.clone(),
                ros_distro: "jazzy".into(),
            },
        }
    }
}

fn finished_error(path: &Path) -> BagError {
    BagError::Invalid { path: path.to_path_buf(), reason: "the bag is already finished".into() }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if self.mcap.is_some()
            && let Err(e) = self.finish_in_place()
        {
            tracing::warn!(bag = %self.dir.display(), error = %e, "finishing the bag on drop failed");
        }
    }
}

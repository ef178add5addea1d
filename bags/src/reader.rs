//! [`BagReader`]: reads rosbag2 MCAP bags (a directory with `metadata.yaml`, or a bare `.mcap`).

use std::collections::BTreeMap;
use std::fmt;
use std::iter::Peekable;
use std::path::{Path, PathBuf};

use socialdrive_msgs::{RosMessage, from_cdr};

use crate::error::BagError;
use crate::metadata::MetadataFile;
use crate::qos::QosProfile;
use crate::verify::{BadChunk, bad_chunks};
use crate::walk::{ChannelInfo, FileSummary, Walker, read_metadata_records, read_summary};
use crate::writer::{CUSTOM_DATA_RECORD, QOS_METADATA_KEY};

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name, e.g. `/sim/vehicle_states`.
    pub name: String,
    /// ROS type name, e.g. `socialdrive_msgs/msg/VehicleStateArray` (the MCAP schema name).
    pub type_name: String,
    /// The schema text (`ros2msg`: the `.msg` text with dependencies appended); empty if the
    /// channel has no schema.
    pub schema_text: String,
    /// The schema encoding (`ros2msg`).
    pub schema_encoding: String,
    /// The message encoding / rosbag2 serialization format (`cdr`).
    pub serialization_format: String,
    /// Messages on this topic, all files.
    pub message_count: u64,
    /// The offered QoS profiles recorded with the topic.
    pub qos: Vec<QosProfile>,
}

/// One message, undecoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Topic name.
    pub topic: String,
    /// ROS type name of the topic.
    pub type_name: String,
    /// Log (receive / record) time [ns].
    pub log_time_ns: u64,
    /// Publish time [ns].
    pub publish_time_ns: u64,
    /// The MCAP sequence number.
    pub sequence: u32,
    /// CDR bytes with the 4-byte encapsulation header.
    pub data: Vec<u8>,
}

/// What `ros2 bag info` shows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagInfo {
    /// The MCAP files (as named in `metadata.yaml`, or the bare file's name).
    pub files: Vec<String>,
    /// Total size of the files [bytes].
    pub size_bytes: u64,
    /// Storage identifier (`mcap`).
    pub storage_identifier: String,
    /// ROS distribution recorded (`jazzy`; empty for a bare `.mcap`).
    pub ros_distro: String,
    /// Earliest log time [ns].
    pub start_time_ns: u64,
    /// Latest log time [ns].
    pub end_time_ns: u64,
    /// Messages, all topics.
    pub message_count: u64,
    /// Per topic.
    pub topics: Vec<TopicInfo>,
    /// rosbag2's `custom_data` (for this suite's bags, what produced them: see
    /// [`crate::Provenance`]).
    pub custom_data: BTreeMap<String, String>,
    /// Damage found while indexing, file by file (empty for an intact bag). The counts above
    /// are then those of the messages still readable. A file whose summary is intact is
    /// indexed from it, so damage inside its chunks shows here only when the bag was opened
    /// with [`BagReader::open_verified`] (else only when its messages are read).
    pub damage: Vec<Damage>,
}

/// Damage found in one file of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The `.mcap` file.
    pub file: PathBuf,
    /// Byte offset in the file where the damage was found (`None` for an error without one,
    /// e.g. a read failure).
    pub offset: Option<u64>,
    /// The error, as [`BagError`] displays it (it names the file and the offset).
    pub description: String,
}

impl BagInfo {
    /// Whether indexing found damage.
    pub fn is_damaged(&self) -> bool {
        !self.damage.is_empty()
    }
}

impl BagInfo {
    /// `end - start` [ns].
    pub fn duration_ns(&self) -> u64 {
        self.end_time_ns.saturating_sub(self.start_time_ns)
    }
}

/// Reads a bag. Opening reads only the index (the MCAP summary, or a linear scan when a file
/// has none, e.g. after a crash); messages are streamed from the files on each iteration.
#[derive(Debug, Clone)]
pub struct BagReader {
    path: PathBuf,
    files: Vec<PathBuf>,
    file_names: Vec<String>,
    ros_distro: String,
    topics: Vec<TopicInfo>,
    start_time_ns: u64,
    end_time_ns: u64,
    message_count: u64,
    custom_data: BTreeMap<String, String>,
    damage: Vec<Damage>,
}

impl BagReader {
    /// Opens a directory bag (via `metadata.yaml` and all its `relative_file_paths`; a
    /// directory without `metadata.yaml` is read from its `.mcap` files, with a warning) or a
    /// bare `.mcap` file. A file with an intact summary is indexed from it alone (fast: no
    /// chunk is read); see [`BagReader::open_verified`] to check its chunks too.
    pub fn open(path: impl AsRef<Path>) -> Result<BagReader, BagError> {
        Self::open_with(path.as_ref(), false)
    }

    /// Like [`BagReader::open`], and every file is also checked whole, its summary intact or
    /// not: every chunk against its CRC with the `mcap` crate's check (a chunk that fails is
    /// listed in [`BagReader::damage`] naming its index in the file and its byte offset), and
    /// the linear walk's checks (data and summary section CRCs, framing). A damaged file's
    /// counts are then those of the walk: the messages [`crate::recover`] copies. Costs two
    /// decompressions of every chunk, about the time of reading every message twice.
    pub fn open_verified(path: impl AsRef<Path>) -> Result<BagReader, BagError> {
        Self::open_with(path.as_ref(), true)
    }

    fn open_with(path: &Path, verify: bool) -> Result<BagReader, BagError> {
        let path = path.to_path_buf();
        let meta_md = std::fs::metadata(&path).map_err(|e| BagError::io(&path, "opening the bag", e))?;
        let (files, file_names, metadata) = if meta_md.is_dir() {
            let meta_path = path.join("metadata.yaml");
            if meta_path.exists() {
                let meta = MetadataFile::read(&meta_path)?;
                let names = meta.rosbag2_bagfile_information.relative_file_paths.clone();
                if names.is_empty() {
                    return Err(BagError::Metadata { path: meta_path, reason: "relative_file_paths is empty".into() });
                }
                // A bag's files lie inside it: a listed path that climbs out of the folder or
                // starts at the root (a hostile or hand-edited metadata.yaml) is refused, so
                // that opening a bag never reads a file elsewhere.
                if let Some(n) = names.iter().find(|n| {
                    Path::new(n.as_str())
                        .components()
                        .any(|c| !matches!(c, std::path::Component::Normal(_) | std::path::Component::CurDir))
                }) {
                    return Err(BagError::Metadata {
                        path: meta_path,
                        reason: format!("listed file `{n}` is not a path inside the bag directory"),
                    });
                }
                let files: Vec<PathBuf> = names.iter().map(|n| path.join(n)).collect();
                for f in &files {
                    if !f.is_file() {
                        return Err(BagError::Metadata {
                            path: meta_path.clone(),
                            reason: format!("listed file {} does not exist", f.display()),
                        });
                    }
                }
                (files, names, Some(meta))
            } else {
                let mut files: Vec<PathBuf> = std::fs::read_dir(&path)
                    .map_err(|e| BagError::io(&path, "listing the bag directory", e))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                    .collect();
                files.sort();
                if files.is_empty() {
                    return Err(BagError::Metadata {
                        path: meta_path,
                        reason: "no metadata.yaml and no .mcap file in the directory".into(),
                    });
                }
                tracing::warn!(bag = %path.display(), "no metadata.yaml: reading the directory's .mcap files");
                let names = files.iter().map(|f| file_name(f)).collect();
                (files, names, None)
            }
        } else {
            (vec![path.clone()], vec![file_name(&path)], None)
        };

        let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
        let mut order: Vec<String> = Vec::new();
        let (mut start, mut end, mut total) = (u64::MAX, 0u64, 0u64);
        let mut damage = Vec::new();
        for file in &files {
            let index = index_file(file, verify);
            if let Some(e) = index.errors.first() {
                tracing::warn!(file = %file.display(), error = %e, "bag file is damaged; its index comes from a linear scan");
            }
            damage.extend(index.errors.iter().map(|e| Damage {
                file: file.clone(),
                offset: e.damage_offset(),
                description: e.to_string(),
            }));
            for (channel, count) in &index.channels {
                let info = topic_info(channel, *count);
                match topics.get_mut(&info.name) {
                    Some(existing) => {
                        if existing.type_name != info.type_name {
                            return Err(BagError::TopicTypeConflict {
                                path: file.clone(),
                                topic: info.name,
                                existing: existing.type_name.clone(),
                                requested: info.type_name,
                            });
                        }
                        existing.message_count += count;
                    }
                    None => {
                        order.push(info.name.clone());
                        topics.insert(info.name.clone(), info);
                    }
                }
            }
            if index.message_count > 0 {
                start = start.min(index.start);
                end = end.max(index.end);
                total += index.message_count;
            }
        }
        let mut ros_distro = String::new();
        let mut custom_data = BTreeMap::new();
        if let Some(meta) = &metadata {
            let info = &meta.rosbag2_bagfile_information;
            ros_distro = info.ros_distro.clone();
            custom_data = info.custom_data.clone();
            for t in &info.topics_with_message_count {
                if let Some(topic) = topics.get_mut(&t.topic_metadata.name)
                    && topic.qos.is_empty()
                    && let Ok(q) = t.topic_metadata.offered_qos_profiles.profiles()
                {
                    topic.qos = q;
                }
            }
        }
        if custom_data.is_empty() {
            // A bare `.mcap`, or a directory without (or with an older) metadata.yaml: the
            // copy the writer put at the start of the file.
            for file in &files {
                for record in read_metadata_records(file)? {
                    if record.name == CUSTOM_DATA_RECORD {
                        custom_data.extend(record.metadata);
                    }
                }
            }
        }
        let topics = order.into_iter().filter_map(|n| topics.remove(&n)).collect();
        if total == 0 {
            (start, end) = (0, 0);
        }
        Ok(BagReader {
            path,
            files,
            file_names,
            ros_distro,
            topics,
            start_time_ns: start,
            end_time_ns: end,
            message_count: total,
            custom_data,
            damage,
        })
    }

    /// rosbag2's `custom_data`: from `metadata.yaml`, else from the MCAP Metadata record
    /// [`CUSTOM_DATA_RECORD`] (empty when the bag has neither).
    pub fn custom_data(&self) -> &BTreeMap<String, String> {
        &self.custom_data
    }

    /// The path opened.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The MCAP files read.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Every topic: name, type, schema text, message count, QoS.
    pub fn topics(&self) -> Vec<TopicInfo> {
        self.topics.clone()
    }

    /// The topic called `name`.
    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// Every message in log-time order (each file's chunks are sorted; files are merged;
    /// chunks that overlap in time within one file, which neither this writer nor rosbag2
    /// produces from in-order input, come in file order). Damage is an error item naming the
    /// file and byte offset, after every intact message before it.
    pub fn raw_messages(&self) -> impl Iterator<Item = Result<RawMessage, BagError>> + use<> {
        MergedMessages { walkers: self.files.iter().map(|f| Walker::open(f).peekable()).collect() }
    }

    /// The messages of `topic`, decoded as `M`, with their log times [ns]. A topic the bag
    /// lacks, or whose type is not `M`, is a single error item naming both types.
    pub fn messages<M: RosMessage>(&self, topic: &str) -> impl Iterator<Item = Result<(u64, M), BagError>> + use<M> {
        let check = match self.topic(topic) {
            None => Some(BagError::UnknownTopic { path: self.path.clone(), topic: topic.to_string() }),
            Some(t) if t.type_name != M::TYPE_NAME => Some(BagError::TypeMismatch {
                path: self.path.clone(),
                topic: topic.to_string(),
                requested: M::TYPE_NAME.to_string(),
                actual: t.type_name.clone(),
            }),
            Some(_) => None,
        };
        let path = self.path.clone();
        let topic = topic.to_string();
        let stream: Box<dyn Iterator<Item = Result<RawMessage, BagError>>> = match check {
            Some(e) => Box::new(std::iter::once(Err(e))),
            None => Box::new(self.raw_messages()),
        };
        stream.filter_map(move |item| match item {
            Err(e) => Some(Err(e)),
            Ok(m) if m.topic != topic => None,
            Ok(m) => Some(from_cdr::<M>(&m.data).map(|v| (m.log_time_ns, v)).map_err(|source| BagError::Decode {
                path: path.clone(),
                topic: topic.clone(),
                log_time_ns: m.log_time_ns,
                source,
            })),
        })
    }

    /// What `ros2 bag info` shows; `Display` formats it the same way.
    pub fn info(&self) -> BagInfo {
        BagInfo {
            files: self.file_names.clone(),
            size_bytes: self.files.iter().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum(),
            storage_identifier: "mcap".into(),
            ros_distro: self.ros_distro.clone(),
            start_time_ns: self.start_time_ns,
            end_time_ns: self.end_time_ns,
            message_count: self.message_count,
            topics: self.topics.clone(),
            custom_data: self.custom_data.clone(),
            damage: self.damage.clone(),
        }
    }

    /// Damage found while indexing (see [`BagInfo::damage`]).
    pub fn damage(&self) -> &[Damage] {
        &self.damage
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn topic_info(channel: &ChannelInfo, count: u64) -> TopicInfo {
    let qos = match channel.metadata.get(QOS_METADATA_KEY) {
        Some(text) => QosProfile::list_from_yaml(text).unwrap_or_else(|e| {
            tracing::warn!(topic = %channel.topic, error = %e, "unreadable offered_qos_profiles; ignored");
            Vec::new()
        }),
        None => Vec::new(),
    };
    TopicInfo {
        name: channel.topic.clone(),
        type_name: channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
        schema_text: channel.schema.as_ref().map(|s| String::from_utf8_lossy(&s.data).into_owned()).unwrap_or_default(),
        schema_encoding: channel.schema.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
        serialization_format: channel.message_encoding.clone(),
        message_count: count,
        qos,
    }
}

struct FileIndex {
    /// Channels in id order, with message counts.
    channels: Vec<(std::sync::Arc<ChannelInfo>, u64)>,
    message_count: u64,
    start: u64,
    end: u64,
    /// Damage the linear scan found, in file order (none when the summary was used).
    errors: Vec<BagError>,
}

/// The index of one file: from its summary when that is intact, else from a linear walk.
/// With `verify` the file is also walked (every CRC: chunks, data and summary sections) and
/// its chunks checked by the mcap crate ([`bad_chunks`]); on any damage the walk's index is
/// used, since the summary would count the messages of the damaged chunks.
fn index_file(path: &Path, verify: bool) -> FileIndex {
    let summary = read_summary(path);
    if !verify {
        return summary.map_or_else(|| walk_index(path), |s| summary_index(&s));
    }
    let walked = with_bad_chunks(walk_index(path), bad_chunks(path));
    match summary {
        Some(s) if walked.errors.is_empty() => summary_index(&s),
        _ => walked,
    }
}

/// `index` with the verification's findings `bad` merged into its errors, in file order; the
/// walk's own report of a bad chunk (offset inside it) is dropped as the same damage.
fn with_bad_chunks(mut index: FileIndex, bad: Vec<BadChunk>) -> FileIndex {
    if bad.is_empty() {
        return index;
    }
    index.errors.retain(|e| e.damage_offset().is_none_or(|at| !bad.iter().any(|b| b.contains(at))));
    index.errors.extend(bad.into_iter().map(|b| b.error));
    // Errors without an offset (a read failure) last.
    index.errors.sort_by_key(|e| e.damage_offset().unwrap_or(u64::MAX));
    index
}

fn summary_index(summary: &FileSummary) -> FileIndex {
    let mut channels: Vec<_> = summary
        .channels
        .iter()
        .map(|c| (c.clone(), summary.stats.channel_message_counts.get(&c.id).copied().unwrap_or(0)))
        .collect();
    channels.sort_by_key(|(c, _)| c.id);
    FileIndex {
        channels,
        message_count: summary.stats.message_count,
        start: summary.stats.message_start_time,
        end: summary.stats.message_end_time,
        errors: Vec::new(),
    }
}

/// The index of a linear walk: the messages it can read, and the damage it met.
fn walk_index(path: &Path) -> FileIndex {
    let mut walker = Walker::open(path);
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut start, mut end, mut total, mut errors) = (u64::MAX, 0, 0, Vec::new());
    for item in walker.by_ref() {
        match item {
            Ok(m) => {
                *counts.entry(m.channel.id).or_default() += 1;
                start = start.min(m.log_time);
                end = end.max(m.log_time);
                total += 1;
            }
            Err(e) => errors.push(e),
        }
    }
    let mut channels: Vec<_> =
        walker.channels().map(|c| (c.clone(), counts.get(&c.id).copied().unwrap_or(0))).collect();
    channels.sort_by_key(|(c, _)| c.id);
    FileIndex { channels, message_count: total, start, end, errors }
}

struct MergedMessages {
    walkers: Vec<Peekable<Walker>>,
}

impl Iterator for MergedMessages {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut best: Option<(usize, u64)> = None;
        for (i, w) in self.walkers.iter_mut().enumerate() {
            match w.peek() {
                Some(Err(_)) => {
                    if let Some(Err(e)) = w.next() {
                        return Some(Err(e));
                    }
                }
                Some(Ok(m)) if best.is_none_or(|(_, t)| m.log_time < t) => best = Some((i, m.log_time)),
                _ => {}
            }
        }
        let (i, _) = best?;
        let m = self.walkers[i].next()?.ok()?;
        let schema = m.channel.schema.as_ref();
        Some(Ok(RawMessage {
            topic: m.channel.topic.clone(),
            type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
            log_time_ns: m.log_time,
            publish_time_ns: m.publish_time,
            sequence: m.sequence,
            data: m.data,
        }))
    }
}

fn format_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 { format!("{bytes} B") } else { format!("{v:.1} {}", UNITS[unit]) }
}

/// `Mon dd yyyy hh:mm:ss.nnnnnnnnn (s.nnnnnnnnn)` in UTC, as `ros2 bag info` prints times.
fn format_time(ns: u64) -> String {
    let (secs, frac) = (ns / 1_000_000_000, ns % 1_000_000_000);
    // Every u64 of nanoseconds is a date chrono can hold (before the year 2555).
    let date = chrono::DateTime::from_timestamp(secs as i64, frac as u32).unwrap_or_default();
    format!("{} ({secs}.{frac:09})", date.format("%b %e %Y %H:%M:%S%.9f"))
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const W: usize = 19;
        writeln!(f)?;
        writeln!(f, "{:<W$}{}", "Files:", self.files.join(&format!("\n{:W$}", "")))?;
        writeln!(f, "{:<W$}{}", "Bag size:", format_size(self.size_bytes))?;
        writeln!(f, "{:<W$}{}", "Storage id:", self.storage_identifier)?;
        writeln!(f, "{:<W$}{}", "ROS Distro:", if self.ros_distro.is_empty() { "unknown" } else { &self.ros_distro })?;
        let d = self.duration_ns();
        writeln!(f, "{:<W$}{}.{:09}s", "Duration:", d / 1_000_000_000, d % 1_000_000_000)?;
        writeln!(f, "{:<W$}{}", "Start:", format_time(self.start_time_ns))?;
        writeln!(f, "{:<W$}{}", "End:", format_time(self.end_time_ns))?;
        writeln!(f, "{:<W$}{}", "Messages:", self.message_count)?;
        if self.is_damaged() {
            // Not in `ros2 bag info`'s output: the counts are those of the readable messages.
            writeln!(f, "{:<W$}yes: only the {} messages counted here are readable", "Damaged:", self.message_count)?;
            const SHOWN: usize = 5;
            for d in self.damage.iter().take(SHOWN) {
                writeln!(f, "{:W$}{}", "", d.description)?;
            }
            if self.damage.len() > SHOWN {
                writeln!(f, "{:W$}… and {} more", "", self.damage.len() - SHOWN)?;
            }
        }
        let name_w = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        let type_w = self.topics.iter().map(|t| t.type_name.len()).max().unwrap_or(0);
        let count_w = self.topics.iter().map(|t| t.message_count.to_string().len()).max().unwrap_or(0);
        write!(f, "{:<W$}", "Topic information:")?;
        for (i, t) in self.topics.iter().enumerate() {
            if i > 0 {
                write!(f, "{:W$}", "")?;
            }
            writeln!(
                f,
                "Topic: {:<name_w$} | Type: {:<type_w$} | Count: {:<count_w$} | Serialization Format: {}",
                t.name, t.type_name, t.message_count, t.serialization_format
            )?;
        }
        if self.topics.is_empty() {
            writeln!(f)?;
        }
        writeln!(f, "{:<W$}0", "Services:")?;
        writeln!(f, "Service information: ")?;
        // Not in `ros2 bag info`'s output: what the bag's custom_data says (for this suite's
        // bags, how to remake them); multi-line values (the parameters) indented below the key.
        if !self.custom_data.is_empty() {
            writeln!(f, "Custom data:")?;
            for (k, v) in &self.custom_data {
                if v.contains('\n') {
                    writeln!(f, "  {k}:")?;
                    for line in v.lines() {
                        writeln!(f, "    {line}")?;
                    }
                } else {
                    writeln!(f, "  {k}: {v}")?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_formatted_as_utc_dates() {
        assert_eq!(format_time(0), "Jan  1 1970 00:00:00.000000000 (0.000000000)");
        // 2024-12-13 10:20:30.5 UTC
        assert_eq!(format_time(1_734_085_230_500_000_000), "Dec 13 2024 10:20:30.500000000 (1734085230.500000000)");
        assert_eq!(format_time(951_782_400_000_000_000), "Feb 29 2000 00:00:00.000000000 (951782400.000000000)");
    }

    #[test]
    fn sizes_use_binary_units() {
        assert_eq!(format_size(512), "512 B");
        assert_eq!(format_size(1536), "1.5 KiB");
        assert_eq!(format_size(3 * 1024 * 1024), "3.0 MiB");
    }
}

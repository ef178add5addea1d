//! [`recover`]: a clean bag from every intact message of a cut or corrupted one.

use std::path::{Path, PathBuf};

use crate::error::BagError;
use crate::qos::QosProfile;
use crate::reader::BagReader;
use crate::walk::{Walker, read_metadata_records};
use crate::writer::{BagSummary, BagWriter, CUSTOM_DATA_RECORD, QOS_METADATA_KEY, WriterOptions};

/// What [`recover`] did.
#[derive(Debug)]
pub struct RecoverReport {
    /// The new bag.
    pub summary: BagSummary,
    /// Messages copied (every intact one).
    pub messages_recovered: u64,
    /// The damage found, each naming the file and byte offset.
    pub damage: Vec<BagError>,
}

impl RecoverReport {
    /// Why no message could be copied (the bag written is then empty), or `None` when at least
    /// one was: `socialdrive bag recover` then fails rather than pass an empty bag off as a
    /// recovery.
    pub fn nothing_salvaged(&self) -> Option<&'static str> {
        (self.messages_recovered == 0).then_some(if self.damage.is_empty() {
            "the bag holds no message"
        } else {
            "no message is intact: every one lies in a damaged record (see the damage found)"
        })
    }
}

/// Reads `damaged` (a directory bag, with or without `metadata.yaml`, or a bare `.mcap`)
/// linearly and writes every intact message, with its topic's type, schema and QoS and its
/// original log and publish times, to a new bag at `out_dir`.
pub fn recover(damaged: &Path, out_dir: &Path) -> Result<RecoverReport, BagError> {
    let files = source_files(damaged)?;
    // What produced the bag goes along: the copy at the start of each file survives a cut.
    let mut custom_data = std::collections::BTreeMap::new();
    for file in &files {
        for record in read_metadata_records(file).unwrap_or_default() {
            if record.name == CUSTOM_DATA_RECORD {
                custom_data.extend(record.metadata);
            }
        }
    }
    let mut writer = BagWriter::create(out_dir, WriterOptions { custom_data, ..WriterOptions::default() })?;
    let mut damage = Vec::new();
    let mut recovered = 0u64;
    // Messages are copied file by file in file order (each chunk sorted); a multi-file bag is
    // merged by time when read back.
    for file in &files {
        for item in Walker::open(file) {
            match item {
                Ok(m) => {
                    let topic = &m.channel.topic;
                    if !writer.has_topic(topic) {
                        let (type_name, schema) = match &m.channel.schema {
                            Some(s) => (s.name.clone(), String::from_utf8_lossy(&s.data).into_owned()),
                            None => (String::from("unknown/msg/Unknown"), String::new()),
                        };
                        let qos = m
                            .channel
                            .metadata
                            .get(QOS_METADATA_KEY)
                            .and_then(|t| QosProfile::list_from_yaml(t).ok())
                            .and_then(|l| l.first().copied())
                            .unwrap_or_default();
                        writer.add_raw_topic(topic, &type_name, &schema, &qos)?;
                    }
                    writer.write_raw_at(topic, m.log_time, m.publish_time, &m.data, true)?;
                    recovered += 1;
                }
                Err(e) => {
                    tracing::warn!(error = %e, "damage found while recovering");
                    damage.push(e);
                }
            }
        }
    }
    let summary = writer.finish()?;
    tracing::info!(from = %damaged.display(), to = %out_dir.display(), recovered, damaged = damage.len(), "bag recovered");
    Ok(RecoverReport { summary, messages_recovered: recovered, damage })
}

fn source_files(damaged: &Path) -> Result<Vec<PathBuf>, BagError> {
    if damaged.is_dir() && damaged.join("metadata.yaml").exists() {
        // Use the listed files when the metadata is readable; else every .mcap in the directory.
        if let Ok(r) = BagReader::open(damaged) {
            return Ok(r.files().to_vec());
        }
    }
    if damaged.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(damaged)
            .map_err(|e| BagError::io(damaged, "listing the bag directory", e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(BagError::Invalid { path: damaged.to_path_buf(), reason: "no .mcap file to recover".into() });
        }
        return Ok(files);
    }
    if !damaged.exists() {
        return Err(BagError::io(damaged, "opening the bag", std::io::Error::from(std::io::ErrorKind::NotFound)));
    }
    Ok(vec![damaged.to_path_buf()])
}

//! A linear, damage-tolerant walk over one MCAP file.
//!
//! It needs no summary or footer: it reads records from the start, yields every message of
//! every intact chunk (each chunk's messages sorted by log time), reports damage as error items
//! naming the file and byte offset, skips a chunk whose CRC or decompression fails, and stops at
//! the first record whose framing cannot be trusted (cut short, a length past the end). CRCs
//! checked: each chunk's, the data section's (DataEnd) and the summary section's (Footer).
//!
//! A Chunk record that runs past the end of the file (the file was cut inside it) is salvaged
//! before the walk stops: every message wholly inside the decodable part of its records comes
//! out ([`crate::salvage`]), unchecked by the chunk's CRC, which needs all of them.

use std::collections::{HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::BagError;
use crate::records::{self, MAGIC, op, op_name};
use crate::salvage;

/// Largest decompressed chunk accepted [bytes]; larger claims are treated as damage rather than
/// allocated.
pub const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;

/// A schema of the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel of the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: std::collections::BTreeMap<String, String>,
    pub schema: Option<Arc<SchemaInfo>>,
}

/// One message as found in the file.
#[derive(Debug, Clone)]
pub struct FileMessage {
    pub channel: Arc<ChannelInfo>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Section {
    Data,
    Summary,
    Done,
}

/// The walk; an iterator of messages and damage reports.
pub struct Walker {
    path: PathBuf,
    reader: Option<BufReader<File>>,
    file_len: u64,
    pos: u64,
    section: Section,
    data_crc: crc32fast::Hasher,
    summary_crc: crc32fast::Hasher,
    summary_start: u64,
    schemas: HashMap<u16, Arc<SchemaInfo>>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    pending: VecDeque<Result<FileMessage, BagError>>,
    /// Messages found outside chunks, held until the data section CRC vouches for them (a
    /// damaged byte can turn another record into a plausible Message record).
    loose: Vec<FileMessage>,
    chunks_seen: u64,
    /// Header profile, once read.
    pub profile: Option<String>,
}

impl Walker {
    /// Opens `path`; an error to open is reported as the first item.
    pub fn open(path: &Path) -> Walker {
        let mut w = Walker {
            path: path.to_path_buf(),
            reader: None,
            file_len: 0,
            pos: 0,
            section: Section::Data,
            data_crc: crc32fast::Hasher::new(),
            summary_crc: crc32fast::Hasher::new(),
            summary_start: 0,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            pending: VecDeque::new(),
            loose: Vec::new(),
            chunks_seen: 0,
            profile: None,
        };
        match File::open(path).and_then(|f| Ok((f.metadata()?.len(), f))) {
            Ok((len, f)) => {
                w.file_len = len;
                w.reader = Some(BufReader::with_capacity(1 << 16, f));
                w.read_start_magic();
            }
            Err(e) => w.fail(BagError::io(path, "opening the MCAP file", e)),
        }
        w
    }

    fn fail(&mut self, e: BagError) {
        self.release_loose(false);
        self.pending.push_back(Err(e));
        self.section = Section::Done;
    }

    fn damage(&self, offset: u64, reason: impl Into<String>) -> BagError {
        BagError::damaged(&self.path, offset, reason)
    }

    fn read_exact(&mut self, n: usize) -> std::io::Result<Vec<u8>> {
        let mut buf = vec![0u8; n];
        match self.reader.as_mut() {
            Some(r) => r.read_exact(&mut buf)?,
            None => return Err(std::io::Error::other("file not open")),
        }
        Ok(buf)
    }

    fn hash(&mut self, bytes: &[u8]) {
        match self.section {
            Section::Data => self.data_crc.update(bytes),
            Section::Summary => self.summary_crc.update(bytes),
            Section::Done => {}
        }
    }

    fn read_start_magic(&mut self) {
        if self.file_len < MAGIC.len() as u64 {
            let e = self.damage(0, format!("file of {} bytes is too short for the MCAP magic", self.file_len));
            return self.fail(e);
        }
        match self.read_exact(MAGIC.len()) {
            Ok(m) if m == MAGIC => {
                self.hash(&m);
                self.pos = MAGIC.len() as u64;
            }
            Ok(_) => {
                let e = self.damage(0, "not an MCAP file (bad magic)");
                self.fail(e)
            }
            Err(e) => self.fail(BagError::io(&self.path, "reading the MCAP magic", e)),
        }
    }

    /// Reads and handles one record; returns false when the walk is over.
    fn step(&mut self) -> bool {
        if self.section == Section::Done {
            return false;
        }
        let offset = self.pos;
        let left = self.file_len - self.pos;
        if left == 0 {
            let e = self.damage(offset, "file ends without the MCAP footer (cut short; a writer did not finish)");
            self.fail(e);
            return true;
        }
        if left < 9 {
            let e = self.damage(offset, format!("file cut short inside a record header ({left} of 9 bytes present)"));
            self.fail(e);
            return true;
        }
        let head = match self.read_exact(9) {
            Ok(h) => h,
            Err(e) => {
                self.fail(BagError::io(&self.path, "reading a record", e));
                return true;
            }
        };
        let opcode = head[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&head[1..9]);
        let len = u64::from_le_bytes(len_bytes);
        if len > left - 9 {
            let mut reason = format!(
                "{} record (opcode 0x{opcode:02x}) claims {len} bytes but only {} remain in the file (cut short or damaged length)",
                op_name(opcode),
                left - 9
            );
            if opcode == op::CHUNK {
                reason.push_str("; ");
                reason.push_str(&self.salvage_cut_chunk(offset, left - 9));
            }
            let e = self.damage(offset, reason);
            self.fail(e);
            return true;
        }
        if opcode == op::CHUNK && len > MAX_CHUNK_UNCOMPRESSED + 1024 {
            let e = self
                .damage(offset, format!("Chunk record of {len} bytes exceeds the {MAX_CHUNK_UNCOMPRESSED}-byte limit"));
            self.fail(e);
            return true;
        }
        if opcode != op::DATA_END {
            // The data section CRC covers everything before the DataEnd record.
            self.hash(&head);
        }
        let body = match self.read_exact(len as usize) {
            Ok(b) => b,
            Err(e) => {
                self.fail(BagError::io(&self.path, "reading a record", e));
                return true;
            }
        };
        self.pos = offset + 9 + len;
        match opcode {
            op::DATA_END => {
                self.on_data_end(offset, &body);
                return true;
            }
            op::FOOTER => {
                // The summary CRC covers the footer up to (not including) its crc field.
                if body.len() >= 16 {
                    self.summary_crc.update(&body[..16]);
                }
                self.on_footer(offset, &body);
                return true;
            }
            _ => self.hash(&body),
        }
        match opcode {
            op::HEADER => match records::parse_header(&body) {
                Ok(h) => {
                    if offset != MAGIC.len() as u64 {
                        tracing::warn!(file = %self.path.display(), offset, "Header record not first");
                    }
                    self.profile = Some(h.profile);
                }
                Err(e) => self.pending.push_back(Err(self.damage(offset + 9 + e.at as u64, e.what))),
            },
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                let base = offset + 9;
                self.on_record(base, opcode, &body, None);
            }
            op::CHUNK => self.on_chunk(offset, &body),
            _ => {}
        }
        true
    }

    /// Releases the messages found outside chunks: when the data section CRC matched
    /// (`verified`), or when the file has no chunks at all (nothing else could be trusted
    /// more); otherwise they are discarded, with an error saying so.
    fn release_loose(&mut self, verified: bool) {
        if self.loose.is_empty() {
            return;
        }
        let loose = std::mem::take(&mut self.loose);
        if verified || self.chunks_seen == 0 {
            self.pending.extend(loose.into_iter().map(Ok));
        } else {
            let e = self.damage(
                self.pos,
                format!(
                    "{} message record(s) found outside chunks could not be verified (no intact data section CRC) and were discarded",
                    loose.len()
                ),
            );
            self.pending.push_back(Err(e));
        }
    }

    fn on_data_end(&mut self, offset: u64, body: &[u8]) {
        let computed = std::mem::take(&mut self.data_crc).finalize();
        let mut c = records::Cursor::new(body);
        let verified = matches!(c.u32("data section crc"), Ok(saved) if saved == computed);
        self.release_loose(verified);
        let mut c = records::Cursor::new(body);
        match c.u32("data section crc") {
            Ok(saved) if saved != 0 && saved != computed => {
                let e = self.damage(
                    offset,
                    format!("data section CRC mismatch (stored {saved:08x}, computed {computed:08x}): bytes before this offset are damaged"),
                );
                self.pending.push_back(Err(e));
            }
            Ok(_) => {}
            Err(e) => self.pending.push_back(Err(self.damage(offset + 9 + e.at as u64, e.what))),
        }
        self.section = Section::Summary;
        self.summary_start = self.pos;
    }

    fn on_footer(&mut self, offset: u64, body: &[u8]) {
        self.release_loose(false);
        match records::parse_footer(body) {
            Ok(f) => {
                let computed = std::mem::take(&mut self.summary_crc).finalize();
                if f.summary_start != 0 && f.summary_crc != 0 {
                    if f.summary_start != self.summary_start {
                        let e = self.damage(
                            offset,
                            format!(
                                "footer's summary start {} differs from where the summary begins ({})",
                                f.summary_start, self.summary_start
                            ),
                        );
                        self.pending.push_back(Err(e));
                    } else if f.summary_crc != computed {
                        let e = self.damage(
                            offset,
                            format!(
                                "summary section CRC mismatch (stored {:08x}, computed {computed:08x})",
                                f.summary_crc
                            ),
                        );
                        self.pending.push_back(Err(e));
                    }
                }
            }
            Err(e) => self.pending.push_back(Err(self.damage(offset + 9 + e.at as u64, e.what))),
        }
        let end = self.pos;
        let left = self.file_len - end;
        match self.read_exact(MAGIC.len().min(left as usize)) {
            Ok(m) if m == MAGIC && left == MAGIC.len() as u64 => {}
            Ok(m) if m == MAGIC => {
                let e = self.damage(end + 8, format!("{} unexpected bytes after the end magic", left - 8));
                self.pending.push_back(Err(e));
            }
            Ok(_) => {
                let e = self.damage(end, "end magic missing or damaged after the footer");
                self.pending.push_back(Err(e));
            }
            Err(e) => self.pending.push_back(Err(BagError::io(&self.path, "reading the end magic", e))),
        }
        self.section = Section::Done;
    }

    /// A Schema, Channel or Message record, found at file offset `base` (its body), outside a
    /// chunk (`chunk: None`) or inside the chunk at that offset.
    fn on_record(&mut self, base: u64, opcode: u8, body: &[u8], chunk: Option<(u64, &mut Vec<FileMessage>)>) {
        let in_summary = self.section == Section::Summary;
        let chunk_offset = chunk.as_ref().map(|(c, _)| *c);
        let where_ = |e: records::ParseError| match chunk_offset {
            Some(c) => (c, format!("in the chunk at offset {c}: {}", e.what)),
            None => (base + e.at as u64, e.what),
        };
        match opcode {
            op::SCHEMA => match records::parse_schema(body) {
                Ok(s) => {
                    let info = Arc::new(SchemaInfo { name: s.name, encoding: s.encoding, data: s.data });
                    if let Some(old) = self.schemas.get(&s.id) {
                        if **old != *info && !in_summary {
                            tracing::warn!(file = %self.path.display(), id = s.id, "schema id redefined");
                        }
                        if in_summary {
                            return;
                        }
                    }
                    self.schemas.insert(s.id, info);
                }
                Err(e) => {
                    let (at, what) = where_(e);
                    self.pending.push_back(Err(self.damage(at, what)));
                }
            },
            op::CHANNEL => match records::parse_channel(body) {
                Ok(c) => {
                    if in_summary && self.channels.contains_key(&c.id) {
                        return;
                    }
                    let schema = if c.schema_id == 0 { None } else { self.schemas.get(&c.schema_id).cloned() };
                    if c.schema_id != 0 && schema.is_none() {
                        let (at, _) = where_(records::ParseError { at: 0, what: String::new() });
                        let e = self
                            .damage(at, format!("channel `{}` refers to unknown schema id {}", c.topic, c.schema_id));
                        self.pending.push_back(Err(e));
                    }
                    let info = Arc::new(ChannelInfo {
                        id: c.id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                        schema,
                    });
                    self.channels.insert(c.id, info);
                }
                Err(e) => {
                    let (at, what) = where_(e);
                    self.pending.push_back(Err(self.damage(at, what)));
                }
            },
            op::MESSAGE => match records::parse_message(body) {
                Ok(m) => match self.channels.get(&m.channel_id) {
                    Some(channel) => {
                        let msg = FileMessage {
                            channel: channel.clone(),
                            sequence: m.sequence,
                            log_time: m.log_time,
                            publish_time: m.publish_time,
                            data: m.data.to_vec(),
                        };
                        match chunk {
                            Some((_, out)) => out.push(msg),
                            None => self.loose.push(msg),
                        }
                    }
                    None => {
                        let (at, _) = where_(records::ParseError { at: 0, what: String::new() });
                        let e = self.damage(at, format!("message refers to unknown channel id {}", m.channel_id));
                        self.pending.push_back(Err(e));
                    }
                },
                Err(e) => {
                    let (at, what) = where_(e);
                    self.pending.push_back(Err(self.damage(at, what)));
                }
            },
            _ => {}
        }
    }

    fn on_chunk(&mut self, offset: u64, body: &[u8]) {
        self.chunks_seen += 1;
        match records::parse_chunk(body) {
            Ok(chunk) => {
                self.on_whole_chunk(offset, &chunk);
            }
            Err(e) => {
                let err = self.damage(offset + 9 + e.at as u64, format!("{} skipped: {}", self.chunk_name(), e.what));
                self.pending.push_back(Err(err));
            }
        }
    }

    /// A chunk whose records are all present: decompressed, CRC-checked, its messages queued
    /// in log-time order. Returns how many messages it queued.
    fn on_whole_chunk(&mut self, offset: u64, chunk: &records::Chunk<'_>) -> usize {
        let data = match self.decompress(chunk) {
            Ok(d) => d,
            Err(reason) => {
                let err = self.damage(offset, format!("{} skipped: {reason}", self.chunk_name()));
                self.pending.push_back(Err(err));
                return 0;
            }
        };
        if chunk.uncompressed_crc != 0 {
            let computed = crc32fast::hash(&data);
            if computed != chunk.uncompressed_crc {
                let err = self.damage(
                    offset,
                    format!(
                        "{} skipped: CRC mismatch (stored {:08x}, computed {computed:08x})",
                        self.chunk_name(),
                        chunk.uncompressed_crc
                    ),
                );
                self.pending.push_back(Err(err));
                return 0;
            }
        }
        self.queue_chunk_records(offset, &data, true)
    }

    /// Queues the messages of a chunk's uncompressed records `data` (sorted by log time);
    /// stops at the first record that cannot be framed, which is damage when the records are
    /// meant to be `whole` and the expected end of a cut chunk's decoded prefix otherwise.
    fn queue_chunk_records(&mut self, offset: u64, data: &[u8], whole: bool) -> usize {
        let mut messages = Vec::new();
        for item in records::split_records(data) {
            match item {
                Ok((_, opcode, rec)) => self.on_record(offset, opcode, rec, Some((offset, &mut messages))),
                Err(e) => {
                    if whole {
                        let err = self.damage(offset, format!("inside the chunk at offset {offset}: {}", e.what));
                        self.pending.push_back(Err(err));
                    }
                    break;
                }
            }
        }
        messages.sort_by_key(|m| m.log_time);
        let n = messages.len();
        self.pending.extend(messages.into_iter().map(Ok));
        n
    }

    /// The Chunk record at `offset` runs past the end of the file, `present` bytes of its
    /// body being there: queues every message wholly inside what can be decoded of it (see
    /// [`crate::salvage`]; its CRC cannot be checked) and says what was salvaged, for the
    /// damage report. The read position is left undefined: the walk ends after this.
    fn salvage_cut_chunk(&mut self, offset: u64, present: u64) -> String {
        self.chunks_seen += 1;
        if present > MAX_CHUNK_UNCOMPRESSED + 1024 {
            return format!("nothing salvaged: over the {MAX_CHUNK_UNCOMPRESSED}-byte chunk limit");
        }
        let body = match self.read_exact(present as usize) {
            Ok(b) => b,
            Err(e) => return format!("nothing salvaged: reading the chunk failed: {e}"),
        };
        let (chunk, declared) = match records::parse_cut_chunk(&body) {
            Ok(c) => c,
            Err(e) => return format!("nothing salvaged: the chunk's header is cut too ({})", e.what),
        };
        if chunk.records.len() as u64 == declared {
            // Only the record's length is wrong: the records are whole, and their CRC vouches.
            let n = self.on_whole_chunk(offset, &chunk);
            return format!("its records are whole: {n} message(s) read from them");
        }
        let limit = chunk.uncompressed_size.min(MAX_CHUNK_UNCOMPRESSED);
        let decoded = match salvage::decode_prefix(&chunk.compression, chunk.records, limit) {
            Ok(d) => d,
            Err(reason) => return format!("nothing salvaged: {reason}"),
        };
        let n = self.queue_chunk_records(offset, &decoded.bytes, false);
        let mut note = format!(
            "{n} complete message(s) salvaged from the first {} of its {} uncompressed bytes (a cut chunk's CRC cannot be checked)",
            decoded.bytes.len(),
            chunk.uncompressed_size
        );
        if let Some(why) = decoded.stopped {
            note.push_str(&format!("; decoding stopped early: {why}"));
        }
        note
    }

    /// The chunk being read, as damage reports name it: `chunk N`, its index in the file from
    /// 0 (the numbering of [`crate::verify`]).
    fn chunk_name(&self) -> String {
        format!("chunk {}", self.chunks_seen.saturating_sub(1))
    }

    fn decompress(&self, chunk: &records::Chunk<'_>) -> Result<Vec<u8>, String> {
        if chunk.uncompressed_size > MAX_CHUNK_UNCOMPRESSED {
            return Err(format!(
                "claims {} uncompressed bytes, over the {MAX_CHUNK_UNCOMPRESSED}-byte limit",
                chunk.uncompressed_size
            ));
        }
        let size = chunk.uncompressed_size as usize;
        match chunk.compression.as_str() {
            "" => {
                if chunk.records.len() != size {
                    return Err(format!("uncompressed chunk holds {} bytes but claims {size}", chunk.records.len()));
                }
                Ok(chunk.records.to_vec())
            }
            "zstd" => {
                let out = zstd::bulk::decompress(chunk.records, size).map_err(|e| format!("zstd: {e}"))?;
                if out.len() != size {
                    return Err(format!("zstd gave {} bytes, the chunk claims {size}", out.len()));
                }
                Ok(out)
            }
            other => Err(format!("unsupported chunk compression `{other}` (supported: none, zstd)")),
        }
    }

    /// Channels seen so far.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.channels.values()
    }
}

impl Iterator for Walker {
    type Item = Result<FileMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(item) = self.pending.pop_front() {
                return Some(item);
            }
            if !self.step() {
                return None;
            }
        }
    }
}

/// The summary of a finished file, when its footer and summary are intact: channels (with
/// schemas) and per-channel counts and time range. `None` when the file has no usable summary
/// (then a linear walk is the fallback).
#[derive(Debug, Clone)]
pub struct FileSummary {
    pub channels: Vec<Arc<ChannelInfo>>,
    pub stats: records::Statistics,
}

pub fn read_summary(path: &Path) -> Option<FileSummary> {
    let mut f = File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    const FOOTER_LEN: u64 = 1 + 8 + 20;
    if len < (MAGIC.len() as u64) * 2 + FOOTER_LEN {
        return None;
    }
    f.seek(SeekFrom::Start(len - MAGIC.len() as u64 - FOOTER_LEN)).ok()?;
    let mut tail = vec![0u8; (MAGIC.len() as u64 + FOOTER_LEN) as usize];
    f.read_exact(&mut tail).ok()?;
    if tail[FOOTER_LEN as usize..] != MAGIC || tail[0] != op::FOOTER {
        return None;
    }
    let footer = records::parse_footer(&tail[9..FOOTER_LEN as usize]).ok()?;
    let footer_offset = len - MAGIC.len() as u64 - FOOTER_LEN;
    if footer.summary_start == 0 || footer.summary_start > footer_offset {
        return None;
    }
    f.seek(SeekFrom::Start(footer.summary_start)).ok()?;
    let mut summary = vec![0u8; (footer_offset - footer.summary_start) as usize];
    f.read_exact(&mut summary).ok()?;
    if footer.summary_crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&summary);
        h.update(&tail[..9 + 16]);
        if h.finalize() != footer.summary_crc {
            return None;
        }
    }
    let mut schemas: HashMap<u16, Arc<SchemaInfo>> = HashMap::new();
    let mut channels = Vec::new();
    let mut stats = None;
    for item in records::split_records(&summary) {
        let (_, opcode, body) = item.ok()?;
        match opcode {
            op::SCHEMA => {
                let s = records::parse_schema(body).ok()?;
                schemas.insert(s.id, Arc::new(SchemaInfo { name: s.name, encoding: s.encoding, data: s.data }));
            }
            op::CHANNEL => {
                let c = records::parse_channel(body).ok()?;
                let schema = schemas.get(&c.schema_id).cloned();
                channels.push(Arc::new(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                    schema,
                }));
            }
            op::STATISTICS => stats = Some(records::parse_statistics(body).ok()?),
            _ => {}
        }
    }
    Some(FileSummary { channels, stats: stats? })
}

/// The Metadata records of one MCAP file, in file order: a walk over the top-level records
/// that skips every other record's body (chunks are not read). Stops quietly at the footer, at
/// a record it cannot frame (a cut or damaged file: what was found before it is returned) or at
/// a malformed Metadata record.
pub fn read_metadata_records(path: &Path) -> Result<Vec<records::Metadata>, BagError> {
    let file = File::open(path).map_err(|e| BagError::io(path, "opening the MCAP file", e))?;
    let len = file.metadata().map_err(|e| BagError::io(path, "reading the MCAP file's size", e))?.len();
    let mut r = BufReader::new(file);
    let mut magic = [0u8; 8];
    if r.read_exact(&mut magic).is_err() || magic != MAGIC {
        return Err(BagError::Damaged {
            path: path.to_path_buf(),
            offset: 0,
            reason: "not an MCAP file (no magic)".into(),
        });
    }
    let mut pos = MAGIC.len() as u64;
    let mut out = Vec::new();
    while pos + 9 <= len {
        let mut head = [0u8; 9];
        if r.read_exact(&mut head).is_err() {
            break;
        }
        let opcode = head[0];
        let body_len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        if opcode == op::FOOTER || body_len > len - pos - 9 {
            break;
        }
        if opcode == op::METADATA {
            let mut body = vec![0u8; body_len as usize];
            if r.read_exact(&mut body).is_err() {
                break;
            }
            match records::parse_metadata(&body) {
                Ok(m) => out.push(m),
                Err(e) => {
                    tracing::warn!(file = %path.display(), offset = pos, error = %e.what, "unreadable Metadata record");
                    break;
                }
            }
        } else if r.seek_relative(body_len as i64).is_err() {
            break;
        }
        pos += 9 + body_len;
    }
    Ok(out)
}

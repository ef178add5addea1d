//! Bounds-checked parsing of the MCAP records a bag reader needs (<https://mcap.dev/spec>).
//!
//! Written by hand rather than through the mcap crate's parsers so that damaged input can never
//! panic or make a huge allocation: every length is checked against the bytes present.

use std::collections::BTreeMap;

/// File magic at the start and end of every MCAP file.
pub const MAGIC: [u8; 8] = [0x89, b'M', b'C', b'A', b'P', b'0', b'\r', b'\n'];

/// Record opcodes.
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
}

/// The name of an opcode, for error messages.
pub fn op_name(opcode: u8) -> &'static str {
    match opcode {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        _ => "unknown",
    }
}

/// A field could not be read: what, and at which offset within the record body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// Offset within the record body.
    pub at: usize,
    /// What was being read.
    pub what: String,
}

type Parse<T> = Result<T, ParseError>;

/// A little-endian cursor over a record body.
pub struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    pub fn position(&self) -> usize {
        self.pos
    }

    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    pub fn bytes(&mut self, n: usize, what: &str) -> Parse<&'a [u8]> {
        if n > self.remaining() {
            return Err(ParseError {
                at: self.pos,
                what: format!("{what}: needs {n} bytes, {} left in the record", self.remaining()),
            });
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    pub fn rest(&mut self) -> &'a [u8] {
        let out = &self.buf[self.pos..];
        self.pos = self.buf.len();
        out
    }

    fn array<const N: usize>(&mut self, what: &str) -> Parse<[u8; N]> {
        let b = self.bytes(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    pub fn u16(&mut self, what: &str) -> Parse<u16> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }

    pub fn u32(&mut self, what: &str) -> Parse<u32> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    pub fn u64(&mut self, what: &str) -> Parse<u64> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    pub fn string(&mut self, what: &str) -> Parse<String> {
        let start = self.pos;
        let len = self.u32(what)? as usize;
        let bytes = self.bytes(len, what)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| ParseError { at: start, what: format!("{what}: not UTF-8") })
    }

    pub fn string_map(&mut self, what: &str) -> Parse<BTreeMap<String, String>> {
        let len = self.u32(what)? as usize;
        let start = self.pos;
        let body = self.bytes(len, what)?;
        let mut inner = Cursor::new(body);
        let mut map = BTreeMap::new();
        while inner.remaining() > 0 {
            let k = inner.string(what).map_err(|e| ParseError { at: start + e.at, what: e.what })?;
            let v = inner.string(what).map_err(|e| ParseError { at: start + e.at, what: e.what })?;
            map.insert(k, v);
        }
        Ok(map)
    }
}

/// Header record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    pub profile: String,
    pub library: String,
}

pub fn parse_header(body: &[u8]) -> Parse<Header> {
    let mut c = Cursor::new(body);
    Ok(Header { profile: c.string("header profile")?, library: c.string("header library")? })
}

/// Schema record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

pub fn parse_schema(body: &[u8]) -> Parse<Schema> {
    let mut c = Cursor::new(body);
    let id = c.u16("schema id")?;
    let name = c.string("schema name")?;
    let encoding = c.string("schema encoding")?;
    let len = c.u32("schema data length")? as usize;
    let data = c.bytes(len, "schema data")?.to_vec();
    Ok(Schema { id, name, encoding, data })
}

/// Channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

pub fn parse_channel(body: &[u8]) -> Parse<Channel> {
    let mut c = Cursor::new(body);
    Ok(Channel {
        id: c.u16("channel id")?,
        schema_id: c.u16("channel schema id")?,
        topic: c.string("channel topic")?,
        message_encoding: c.string("channel message encoding")?,
        metadata: c.string_map("channel metadata")?,
    })
}

/// Message record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

pub fn parse_message(body: &[u8]) -> Parse<Message<'_>> {
    let mut c = Cursor::new(body);
    Ok(Message {
        channel_id: c.u16("message channel id")?,
        sequence: c.u32("message sequence")?,
        log_time: c.u64("message log time")?,
        publish_time: c.u64("message publish time")?,
        data: c.rest(),
    })
}

/// Metadata record: a named string map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

pub fn parse_metadata(body: &[u8]) -> Parse<Metadata> {
    let mut c = Cursor::new(body);
    Ok(Metadata { name: c.string("metadata name")?, metadata: c.string_map("metadata map")? })
}

/// Chunk record (records still compressed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk<'a> {
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: String,
    /// Offset of `records` within the chunk record's body.
    pub records_offset: usize,
    pub records: &'a [u8],
}

pub fn parse_chunk(body: &[u8]) -> Parse<Chunk<'_>> {
    let (chunk, declared) = parse_cut_chunk(body)?;
    if (chunk.records.len() as u64) < declared {
        return Err(ParseError {
            at: chunk.records_offset,
            what: format!(
                "chunk records: needs {declared} bytes, {} left in the record",
                body.len() - chunk.records_offset
            ),
        });
    }
    Ok(chunk)
}

/// The start of a Chunk record whose body may be cut short: its fields, with `records` holding
/// only the bytes present, and the records length the chunk declares [bytes]. The fields before
/// the records must all be present.
pub fn parse_cut_chunk(body: &[u8]) -> Parse<(Chunk<'_>, u64)> {
    let mut c = Cursor::new(body);
    let message_start_time = c.u64("chunk message start time")?;
    let message_end_time = c.u64("chunk message end time")?;
    let uncompressed_size = c.u64("chunk uncompressed size")?;
    let uncompressed_crc = c.u32("chunk uncompressed crc")?;
    let compression = c.string("chunk compression")?;
    let declared = c.u64("chunk records length")?;
    let records_offset = c.position();
    let present = usize::try_from(declared).unwrap_or(usize::MAX).min(c.remaining());
    let records = c.bytes(present, "chunk records")?;
    let chunk = Chunk {
        message_start_time,
        message_end_time,
        uncompressed_size,
        uncompressed_crc,
        compression,
        records_offset,
        records,
    };
    Ok((chunk, declared))
}

/// Footer record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Footer {
    pub summary_start: u64,
    pub summary_offset_start: u64,
    pub summary_crc: u32,
}

pub fn parse_footer(body: &[u8]) -> Parse<Footer> {
    let mut c = Cursor::new(body);
    Ok(Footer {
        summary_start: c.u64("footer summary start")?,
        summary_offset_start: c.u64("footer summary offset start")?,
        summary_crc: c.u32("footer summary crc")?,
    })
}

/// Statistics record (the fields a reader needs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Statistics {
    pub message_count: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

pub fn parse_statistics(body: &[u8]) -> Parse<Statistics> {
    let mut c = Cursor::new(body);
    let message_count = c.u64("statistics message count")?;
    c.u16("statistics schema count")?;
    c.u32("statistics channel count")?;
    c.u32("statistics attachment count")?;
    c.u32("statistics metadata count")?;
    c.u32("statistics chunk count")?;
    let message_start_time = c.u64("statistics message start time")?;
    let message_end_time = c.u64("statistics message end time")?;
    let len = c.u32("statistics channel message counts")? as usize;
    let mut inner = Cursor::new(c.bytes(len, "statistics channel message counts")?);
    let mut channel_message_counts = BTreeMap::new();
    while inner.remaining() > 0 {
        let id = inner.u16("statistics channel id")?;
        let n = inner.u64("statistics channel count")?;
        channel_message_counts.insert(id, n);
    }
    Ok(Statistics { message_count, message_start_time, message_end_time, channel_message_counts })
}

/// Splits a buffer of back-to-back records (a chunk's content): `(offset, opcode, body)`.
pub fn split_records(buf: &[u8]) -> impl Iterator<Item = Result<(usize, u8, &[u8]), ParseError>> {
    let mut pos = 0usize;
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed || pos >= buf.len() {
            return None;
        }
        let start = pos;
        let mut c = Cursor::new(&buf[pos..]);
        let step = (|| -> Parse<(u8, &[u8], usize)> {
            let opcode = c.bytes(1, "record opcode")?[0];
            let len = c.u64("record length")?;
            let len = usize::try_from(len).unwrap_or(usize::MAX);
            let body = c.bytes(len, &format!("{} record body", op_name(opcode)))?;
            Ok((opcode, body, c.position()))
        })();
        match step {
            Ok((opcode, body, used)) => {
                pos += used;
                Some(Ok((start, opcode, body)))
            }
            Err(e) => {
                failed = true;
                Some(Err(ParseError { at: start + e.at, what: e.what }))
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_input_is_an_error_with_the_offset() {
        let mut body = Vec::new();
        body.extend_from_slice(&7u16.to_le_bytes());
        body.extend_from_slice(&100u32.to_le_bytes()); // name claims 100 bytes
        body.extend_from_slice(b"abc");
        let err = parse_schema(&body).unwrap_err();
        assert_eq!(err.at, 6);
        assert!(err.what.contains("schema name"), "{err:?}");
    }

    #[test]
    fn split_records_stops_at_a_cut_record() {
        let mut buf = vec![op::DATA_END];
        buf.extend_from_slice(&4u64.to_le_bytes());
        buf.extend_from_slice(&[1, 2, 3, 4]);
        buf.push(op::DATA_END);
        buf.extend_from_slice(&4u64.to_le_bytes());
        buf.extend_from_slice(&[1, 2]);
        let items: Vec<_> = split_records(&buf).collect();
        assert_eq!(items.len(), 2);
        assert_eq!(items[0], Ok((0, op::DATA_END, &[1u8, 2, 3, 4][..])));
        assert_eq!(items[1].as_ref().unwrap_err().at, 13 + 9);
    }
}

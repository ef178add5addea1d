//! Chunk verification with the `mcap` crate's own CRC check, for [`crate::BagReader::open_verified`]
//! (`socialdrive bag info`).
//!
//! A file whose summary is intact is indexed from the summary alone, without reading a chunk,
//! so a chunk damaged in place (a flipped bit) would pass unseen until its messages are read.
//! This pass reads every whole Chunk record of the data section in file order and streams it
//! through the mcap crate's [`LinearReader`], which decompresses it and compares the CRC of
//! its records with the one stored in its header, and names a chunk that fails by its index
//! and byte offset. Framing damage (a record cut short, a length past the end) ends the pass
//! quietly: the linear walk ([`crate::walk`]), which runs beside it, reports that.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::McapError;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::BagError;
use crate::records::{MAGIC, op};
use crate::walk::MAX_CHUNK_UNCOMPRESSED;

/// A chunk that failed verification.
#[derive(Debug)]
pub(crate) struct BadChunk {
    /// Byte offset of the Chunk record (its opcode) in the file.
    pub offset: u64,
    /// Byte offset just past the record.
    pub end: u64,
    /// What is wrong, naming the file, the chunk's index and its offset.
    pub error: BagError,
}

impl BadChunk {
    /// Whether file offset `at` [bytes] lies inside this chunk's record.
    pub fn contains(&self, at: u64) -> bool {
        (self.offset..self.end).contains(&at)
    }
}

/// Every whole chunk of the MCAP file `path` that fails its CRC or cannot be decoded, in file
/// order. An unreadable file, or one that is not MCAP, gives none here (opening and the walk
/// report it).
pub(crate) fn bad_chunks(path: &Path) -> Vec<BadChunk> {
    let Ok(file) = File::open(path) else { return Vec::new() };
    let Ok(len) = file.metadata().map(|m| m.len()) else { return Vec::new() };
    let mut r = BufReader::with_capacity(1 << 16, file);
    let mut magic = [0u8; 8];
    if r.read_exact(&mut magic).is_err() || magic != MAGIC {
        return Vec::new();
    }
    let (mut pos, mut index, mut bad) = (MAGIC.len() as u64, 0u64, Vec::new());
    while pos + 9 <= len {
        let mut head = [0u8; 9];
        if r.read_exact(&mut head).is_err() {
            break;
        }
        let opcode = head[0];
        let body_len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        // Chunks lie in the data section only; a length past the end is the walk's to report.
        if opcode == op::DATA_END || opcode == op::FOOTER || body_len > len - pos - 9 {
            break;
        }
        let end = pos + 9 + body_len;
        if opcode == op::CHUNK {
            if let Err(reason) = read_and_check(&mut r, &head, body_len) {
                let what = format!("chunk {index} (counting from 0 in file order) {reason}");
                bad.push(BadChunk { offset: pos, end, error: BagError::damaged(path, pos, what) });
            }
            index += 1;
            // Wherever a failed check left the reader, go on at the next record.
            if r.seek(SeekFrom::Start(end)).is_err() {
                break;
            }
        } else if r.seek_relative(body_len as i64).is_err() {
            break;
        }
        pos = end;
    }
    bad
}

/// Reads the `body_len`-byte body of the Chunk record whose 9-byte opcode and length `head`
/// were just read from `r`, and checks it.
fn read_and_check(r: &mut impl Read, head: &[u8; 9], body_len: u64) -> Result<(), String> {
    // Bounded before allocating: a damaged length must not claim gigabytes.
    if body_len > MAX_CHUNK_UNCOMPRESSED + 1024 {
        return Err(format!("is {body_len} bytes long, over the {MAX_CHUNK_UNCOMPRESSED}-byte limit"));
    }
    let mut record = head.to_vec();
    record.resize(9 + body_len as usize, 0);
    r.read_exact(&mut record[9..]).map_err(|e| format!("could not be read: {e}"))?;
    check_chunk(&record)
}

/// Checks one whole Chunk `record` (opcode, length, body) with the mcap crate's linear reader:
/// it decompresses the records and compares their CRC with the stored one before it yields
/// any record (`prevalidate_chunk_crcs`), so the records themselves are never parsed here
/// (the walk frames them). Every length is capped at [`MAX_CHUNK_UNCOMPRESSED`], so a damaged
/// size is an error, not an allocation.
fn check_chunk(record: &[u8]) -> Result<(), String> {
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_CHUNK_UNCOMPRESSED as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut input = record;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            // The first record comes only once the CRC matched.
            Ok(LinearReadEvent::Record { .. }) => return Ok(()),
            Err(McapError::BadChunkCrc { saved, calculated }) => {
                return Err(format!(
                    "fails its CRC (stored {saved:08x}, computed {calculated:08x}): its messages are damaged and not counted"
                ));
            }
            Err(e) => return Err(format!("cannot be decoded ({e}): its messages are not counted")),
        }
    }
    // A chunk without records: its (empty) CRC matched.
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        // A Chunk record of 5 bytes: too short for a chunk header.
        let mut record = vec![op::CHUNK];
        record.extend_from_slice(&5u64.to_le_bytes());
        record.extend_from_slice(b"short");
        let e = check_chunk(&record).unwrap_err();
        assert!(e.starts_with("cannot be decoded"), "{e}");
    }
}

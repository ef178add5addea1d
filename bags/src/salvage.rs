//! Salvage of a Chunk record cut short (the file ends inside it: a writer killed, a copy cut):
//! its records are decoded as a stream, as far as the bytes present allow, and every record
//! wholly inside the decoded bytes is kept.
//!
//! - **Uncompressed chunks**: the decoded bytes are the records present, so every Message
//!   record that lies wholly before the cut is kept.
//! - **zstd chunks**: zstd's streaming decoder ([`zstd::stream::raw::Decoder`]) yields a
//!   compressed block only once the whole block is present (a block holds at most 128 KiB of
//!   uncompressed records), a raw (stored) block byte by byte, and nothing before the frame
//!   header is complete. So the messages kept are those wholly inside the decodable blocks:
//!   a cut loses at most the messages of the block it falls in (≤ 128 KiB of records).
//!
//! A cut chunk's CRC covers all its records and so cannot be checked: what is salvaged is
//! trusted because the bytes present are the ones the writer wrote. A chunk that is whole but
//! fails its CRC or its decompression is *not* salvaged (see [`crate::walk`]): nothing says
//! which of its messages the damage touched.

use std::borrow::Cow;

use zstd::stream::raw::{Decoder, InBuffer, Operation, OutBuffer};

/// The records of a cut chunk decoded as far as possible.
#[derive(Debug)]
pub struct Decoded<'a> {
    /// The uncompressed records, from the chunk's start up to where decoding had to stop.
    pub bytes: Cow<'a, [u8]>,
    /// Why decoding stopped before the records present were used up, when it was not simply
    /// the end of the input (a zstd error, the size limit).
    pub stopped: Option<String>,
}

/// Decodes the first bytes `records` of a chunk's records field, compressed with
/// `compression` (`""` or `"zstd"`), producing at most `limit` uncompressed bytes (the size
/// the chunk claims, itself bounded by the caller).
pub fn decode_prefix<'a>(compression: &str, records: &'a [u8], limit: u64) -> Result<Decoded<'a>, String> {
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    match compression {
        "" => {
            let n = records.len().min(limit);
            let stopped = (n < records.len()).then(|| format!("records go past the claimed {limit} bytes"));
            Ok(Decoded { bytes: Cow::Borrowed(&records[..n]), stopped })
        }
        "zstd" => Ok(zstd_prefix(records, limit)),
        other => Err(format!("unsupported chunk compression `{other}` (supported: none, zstd)")),
    }
}

/// Streams `input` through zstd's decoder until the input is used up, the frame ends, an error
/// or `limit` output bytes; returns what came out.
fn zstd_prefix(input: &[u8], limit: usize) -> Decoded<'static> {
    let mut out = Vec::new();
    let mut decoder = match Decoder::new() {
        Ok(d) => d,
        Err(e) => return Decoded { bytes: Cow::Owned(out), stopped: Some(format!("zstd: {e}")) },
    };
    let mut buf = vec![0u8; 1 << 16];
    let mut src = InBuffer::around(input);
    let stopped = loop {
        let consumed = src.pos();
        let mut dst = OutBuffer::around(&mut buf[..]);
        let result = decoder.run(&mut src, &mut dst);
        let produced = dst.pos();
        let room = limit - out.len();
        out.extend_from_slice(&buf[..produced.min(room)]);
        if produced > room {
            break Some(format!("zstd output goes past the claimed {limit} bytes"));
        }
        match result {
            Err(e) => break Some(format!("zstd: {e}")),
            // The frame is complete.
            Ok(0) => break None,
            Ok(_) => {}
        }
        // No progress: every byte present is used and nothing more can come out.
        if produced < buf.len() && src.pos() == consumed {
            break None;
        }
    };
    Decoded { bytes: Cow::Owned(out), stopped }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_uncompressed_prefix_is_the_bytes_present() {
        let d = decode_prefix("", b"abcdef", 100).unwrap();
        assert_eq!((&d.bytes[..], d.stopped), (&b"abcdef"[..], None));
        let d = decode_prefix("", b"abcdef", 4).unwrap();
        assert_eq!(&d.bytes[..], b"abcd");
        assert!(d.stopped.unwrap().contains("4 bytes"));
        assert!(decode_prefix("lz4", b"x", 1).unwrap_err().contains("lz4"));
    }

    #[test]
    fn a_cut_zstd_frame_yields_its_complete_blocks() {
        // Two full 128 KiB blocks and a bit, of compressible bytes.
        let data: Vec<u8> = (0..300_000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 28) as u8).collect();
        let frame = zstd::bulk::compress(&data, 3).unwrap();
        let whole = decode_prefix("zstd", &frame, data.len() as u64).unwrap();
        assert_eq!((&whole.bytes[..], whole.stopped), (&data[..], None));
        let mut last = 0;
        for cut in (0..frame.len()).step_by(97) {
            let d = decode_prefix("zstd", &frame[..cut], data.len() as u64).unwrap();
            assert!(d.stopped.is_none(), "cut at {cut}: {:?}", d.stopped);
            assert_eq!(d.bytes[..], data[..d.bytes.len()], "cut at {cut}: a prefix of the data");
            assert_eq!(d.bytes.len() % (128 * 1024), 0, "cut at {cut}: whole compressed blocks only");
            assert!(d.bytes.len() >= last);
            last = d.bytes.len();
        }
        assert_eq!(last, 2 * 128 * 1024, "the last cut still misses the final block");
        let d = decode_prefix("zstd", &frame, 1000).unwrap();
        assert_eq!(d.bytes.len(), 1000);
        assert!(d.stopped.unwrap().contains("1000"));
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let d = decode_prefix("zstd", b"not a zstd frame", 10).unwrap();
        assert!(d.bytes.is_empty());
        assert!(d.stopped.unwrap().starts_with("zstd"));
    }
}

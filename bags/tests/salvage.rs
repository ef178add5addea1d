//! Salvage of a cut chunk: a bag cut at every byte gives back exactly the messages whose
//! Message record lies wholly in what can be decoded before the cut: for uncompressed chunks
//! every record before the cut, for zstd chunks every record inside the complete zstd blocks
//! (zstd's streaming decoder yields a compressed block only once all of it is present, a raw
//! block byte by byte). The expected counts come from the uncut file's layout, parsed here
//! independently of the reader.

mod common;

use std::path::Path;

use common::*;
use socialdrive_bags::{BagReader, BagWriter, Compression, QosProfile, WriterOptions, recover};

/// One zstd block: where it ends in the file, where its content starts, whether it is raw
/// (stored), and how many uncompressed bytes the frame holds up to its end.
#[derive(Debug)]
struct Block {
    end: u64,
    content_start: u64,
    raw: bool,
    out_end: u64,
}

/// One chunk of the uncut file.
#[derive(Debug)]
struct ChunkLayout {
    /// File offset of the records field and its length [bytes].
    records_start: u64,
    records_len: u64,
    /// File offset just past the Chunk record.
    record_end: u64,
    zstd: bool,
    /// The zstd frame's blocks (empty for an uncompressed chunk).
    blocks: Vec<Block>,
    /// Where each Message record ends in the uncompressed records [bytes].
    message_ends: Vec<u64>,
    /// The chunk's message start and end (log) times [ns].
    times: (u64, u64),
}

impl ChunkLayout {
    /// Uncompressed bytes decodable when the file is cut at `cut`.
    fn decodable(&self, cut: u64) -> u64 {
        if cut >= self.record_end {
            return u64::MAX;
        }
        if !self.zstd {
            return cut.saturating_sub(self.records_start).min(self.records_len);
        }
        let mut out = 0;
        for b in &self.blocks {
            if b.end <= cut {
                out = b.out_end;
            } else {
                if b.raw && cut > b.content_start {
                    out += cut - b.content_start;
                }
                break;
            }
        }
        out
    }

    /// Messages of this chunk readable when the file is cut at `cut`.
    fn readable(&self, cut: u64) -> usize {
        let d = self.decodable(cut);
        self.message_ends.iter().filter(|&&e| e <= d).count()
    }
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// Parses the blocks of the zstd frame `frame` found at file offset `base`.
fn zstd_blocks(frame: &[u8], base: u64) -> Vec<Block> {
    assert_eq!(frame[..4], [0x28, 0xb5, 0x2f, 0xfd], "zstd magic");
    let fhd = frame[4];
    let single_segment = fhd & 0x20 != 0;
    let dict_id_len = [0, 1, 2, 4][usize::from(fhd & 3)];
    let fcs_len = [usize::from(single_segment), 2, 4, 8][usize::from(fhd >> 6)];
    let mut at = 5 + usize::from(!single_segment) + dict_id_len + fcs_len;
    let mut blocks = Vec::new();
    loop {
        let h = u32::from(frame[at]) | u32::from(frame[at + 1]) << 8 | u32::from(frame[at + 2]) << 16;
        let (last, kind, size) = (h & 1 == 1, (h >> 1) & 3, (h >> 3) as usize);
        assert_ne!(kind, 3, "reserved block type");
        let content = at + 3;
        let end = content + if kind == 1 { 1 } else { size };
        // What the frame decodes to up to this block's end (a fresh decoder each time).
        let mut out = Vec::new();
        let mut d = zstd::stream::read::Decoder::with_buffer(&frame[..end]).unwrap().single_frame();
        let _ = std::io::Read::read_to_end(&mut d, &mut out);
        blocks.push(Block {
            end: base + end as u64,
            content_start: base + content as u64,
            raw: kind == 0,
            out_end: out.len() as u64,
        });
        at = end;
        if last {
            return blocks;
        }
    }
}

/// The chunks of an uncut MCAP file (top-level records after the magic, up to DataEnd).
fn layout(bytes: &[u8]) -> Vec<ChunkLayout> {
    let mut chunks = Vec::new();
    let mut at = 8;
    while bytes[at] != 0x0F {
        let len = u64_at(bytes, at + 1) as usize;
        let body = &bytes[at + 9..at + 9 + len];
        if bytes[at] == 0x06 {
            let comp_len = u32_at(body, 28) as usize;
            let compression = std::str::from_utf8(&body[32..32 + comp_len]).unwrap();
            let records_len = u64_at(body, 32 + comp_len);
            let records_at = 32 + comp_len + 8;
            let records = &body[records_at..records_at + records_len as usize];
            let records_start = (at + 9 + records_at) as u64;
            let (zstd, blocks, plain) = match compression {
                "" => (false, Vec::new(), records.to_vec()),
                "zstd" => (true, zstd_blocks(records, records_start), zstd::decode_all(records).unwrap()),
                other => panic!("compression {other}"),
            };
            let mut message_ends = Vec::new();
            let mut r = 0;
            while r < plain.len() {
                let end = r + 9 + u64_at(&plain, r + 1) as usize;
                if plain[r] == 0x05 {
                    message_ends.push(end as u64);
                }
                r = end;
            }
            chunks.push(ChunkLayout {
                records_start,
                records_len,
                record_end: (at + 9 + len) as u64,
                zstd,
                blocks,
                message_ends,
                times: (u64_at(body, 0), u64_at(body, 8)),
            });
        }
        at += 9 + len;
    }
    chunks
}

/// The messages of `file` the reader returns: (topic, log time, data).
fn readable(file: &Path) -> Expected {
    let Ok(reader) = BagReader::open(file) else { return Vec::new() };
    reader.raw_messages().filter_map(Result::ok).map(|m| (m.topic, m.log_time_ns, m.data)).collect()
}

/// Cuts `bytes` at each of `cuts` (ascending) and checks what the reader (and, at every
/// `recover_every`-th cut, `recover`, which syncs its output to disk and so is slow) gives
/// back. Returns the counts.
fn check_cuts(bytes: &[u8], expected: &Expected, cuts: &[u64], work: &Path, recover_every: usize) -> Vec<usize> {
    let chunks = layout(bytes);
    assert_eq!(chunks.iter().map(|c| c.message_ends.len()).sum::<usize>(), expected.len());
    let mut counts = Vec::new();
    let mut last = 0;
    for (i, &cut) in cuts.iter().enumerate() {
        // A new file each time: ext4 writes a file truncated to 0 and rewritten back at once
        // (auto_da_alloc), which made this wait on the disk.
        let file = work.join(format!("cut{cut}.mcap"));
        std::fs::write(&file, &bytes[..cut as usize]).unwrap();
        let got = readable(&file);
        let want: usize = chunks.iter().map(|c| c.readable(cut)).sum();
        assert_eq!(
            got.len(),
            want,
            "cut at {cut}: {} messages read, {want} lie wholly in what is decodable",
            got.len()
        );
        assert_eq!(got[..], expected[..got.len()], "cut at {cut}: the messages are the first ones written");
        assert!(got.len() >= last, "cut at {cut}: {} messages, fewer than the {last} of an earlier cut", got.len());
        last = got.len();
        if recover_every > 0 && i % recover_every == 0 {
            let out = work.join(format!("recovered_{cut}"));
            let report = recover(&file, &out).unwrap();
            assert_eq!(report.messages_recovered as usize, want, "cut at {cut}: recover");
            assert_eq!(readable(&out), got, "cut at {cut}: the recovered bag holds the messages read");
            std::fs::remove_dir_all(&out).unwrap();
        }
        counts.push(got.len());
        std::fs::remove_file(&file).unwrap();
    }
    counts
}

fn sample_bag(work: &Path, name: &str, compression: Compression, chunk_size: u64) -> (Vec<u8>, Expected) {
    let dir = work.join(name);
    let options = WriterOptions { compression, chunk_size, max_chunk_duration_ns: None, ..Default::default() };
    let expected = write_sample_with(&dir, 12, options);
    (std::fs::read(dir.join(format!("{name}_0.mcap"))).unwrap(), expected)
}

fn every_byte(bytes: &[u8]) -> Vec<u64> {
    (0..=bytes.len() as u64).collect()
}

#[test]
fn a_cut_uncompressed_bag_keeps_every_message_wholly_before_the_cut() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, chunk_size) in [("small", 400), ("one", 1 << 20)] {
        let (bytes, expected) = sample_bag(tmp.path(), name, Compression::None, chunk_size);
        let chunks = layout(&bytes);
        assert_eq!(chunks.len() > 5, chunk_size == 400, "{name}: {} chunks", chunks.len());
        assert_eq!(chunks.len() == 1, chunk_size != 400, "{name}: {} chunks", chunks.len());
        let counts = check_cuts(&bytes, &expected, &every_byte(&bytes), tmp.path(), 409);
        // Small chunks or one: the count rises message by message.
        let distinct: std::collections::BTreeSet<_> = counts.iter().collect();
        assert_eq!(distinct.len(), expected.len() + 1, "{name}: every count from 0 to {} occurs", expected.len());
    }
}

#[test]
fn a_cut_zstd_bag_keeps_every_message_of_the_decodable_blocks() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, chunk_size) in [("small", 400), ("one", 1 << 20)] {
        let (bytes, expected) = sample_bag(tmp.path(), name, Compression::Zstd, chunk_size);
        check_cuts(&bytes, &expected, &every_byte(&bytes), tmp.path(), 409);
    }
}

/// Payloads of `n` bytes: random (incompressible: zstd stores such blocks raw) or with 4
/// bits of entropy per byte (compressed blocks).
fn payload(i: u32, n: usize, random: bool) -> Vec<u8> {
    let mut x = u64::from(i).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut out = vec![0, 1, 0, 0]; // CDR little-endian encapsulation header
    out.extend((0..n).map(|_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        if random { x as u8 } else { b'a' + (x >> 60) as u8 }
    }));
    out
}

#[test]
fn a_cut_zstd_chunk_of_many_blocks_yields_each_block_once_complete() {
    // One chunk of ~330 KiB of records: raw blocks first, then compressed ones.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("blocks");
    let options = WriterOptions { chunk_size: 8 << 20, max_chunk_duration_ns: None, ..Default::default() };
    let mut w = BagWriter::create(&dir, options).unwrap();
    w.add_raw_topic("/payload", "std_msgs/msg/ByteMultiArray", "", &QosProfile::reliable(10)).unwrap();
    let mut expected = Vec::new();
    for i in 0..40 {
        let data = payload(i, 8000, i < 18);
        w.write_raw("/payload", log_time(i), &data, true).unwrap();
        expected.push(("/payload".to_string(), log_time(i), data));
    }
    w.finish().unwrap();
    let bytes = std::fs::read(dir.join("blocks_0.mcap")).unwrap();
    let chunks = layout(&bytes);
    assert_eq!(chunks.len(), 1);
    let blocks = &chunks[0].blocks;
    assert!(blocks.len() >= 3 && blocks.iter().any(|b| b.raw) && blocks.iter().any(|b| !b.raw), "{blocks:?}");
    // Every byte around each block's start and end, every 97th byte elsewhere.
    let near: Vec<u64> = blocks.iter().flat_map(|b| [b.content_start, b.end]).collect();
    let cuts: Vec<u64> =
        (0..=bytes.len() as u64).filter(|c| c % 97 == 0 || near.iter().any(|n| c.abs_diff(*n) <= 40)).collect();
    let counts = check_cuts(&bytes, &expected, &cuts, tmp.path(), 307);
    // Within a compressed block nothing new comes out; within a raw one messages do.
    let first_compressed = blocks.iter().find(|b| !b.raw).unwrap();
    let inside: Vec<usize> = cuts
        .iter()
        .zip(&counts)
        .filter(|(c, _)| **c > first_compressed.content_start && **c < first_compressed.end)
        .map(|(_, n)| *n)
        .collect();
    assert!(inside.windows(2).all(|w| w[0] == w[1]), "a compressed block gave messages before it was complete");
    let raw = blocks.iter().find(|b| b.raw).unwrap();
    let in_raw: std::collections::BTreeSet<usize> =
        cuts.iter().zip(&counts).filter(|(c, _)| **c > raw.content_start && **c < raw.end).map(|(_, n)| *n).collect();
    assert!(in_raw.len() > 5, "a raw block gives its messages one by one: {in_raw:?}");
    assert_eq!(*counts.last().unwrap(), expected.len());
}

#[test]
fn the_golden_bag_cut_in_half_gives_back_its_first_messages() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/seed0");
    let full = BagReader::open(&golden).unwrap();
    let originals: Vec<_> = full.raw_messages().map(Result::unwrap).collect();
    let bytes = std::fs::read(golden.join("seed0_0.mcap")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let half = tmp.path().join("half.mcap");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();

    let reader = BagReader::open(&half).unwrap();
    let info = reader.info();
    assert!(info.is_damaged());
    assert!(info.damage[0].description.contains("half.mcap") && info.damage[0].offset.is_some(), "{:?}", info.damage);
    let got: Vec<_> = reader.raw_messages().filter_map(Result::ok).collect();
    eprintln!(
        "the golden bag cut at {} of {} bytes: {} of {} messages readable",
        bytes.len() / 2,
        bytes.len(),
        got.len(),
        originals.len()
    );
    assert!(got.len() > originals.len() / 4, "{} of {} messages", got.len(), originals.len());
    assert_eq!(info.message_count, got.len() as u64, "info counts the readable messages");
    // The file's order is log-time order; the first N of the originals, byte for byte.
    assert_eq!(got[..], originals[..got.len()]);

    let out = tmp.path().join("recovered");
    let report = recover(&half, &out).unwrap();
    assert_eq!(report.messages_recovered, got.len() as u64);
    let again: Vec<_> = BagReader::open(&out).unwrap().raw_messages().map(Result::unwrap).collect();
    assert_eq!(again.len(), got.len());
    for (a, b) in again.iter().zip(&got) {
        assert_eq!((&a.topic, &a.type_name, a.log_time_ns, &a.data), (&b.topic, &b.type_name, b.log_time_ns, &b.data));
    }
}

/// Log times of `n` rounds of the sample bag written with `max_chunk_duration_ns`: per chunk,
/// its (message start, message end) times, relative to the first message [ns].
fn chunk_times(work: &Path, name: &str, max_chunk_duration_ns: Option<u64>) -> Vec<(u64, u64)> {
    let dir = work.join(name);
    let options = WriterOptions { max_chunk_duration_ns, chunk_size: 1 << 20, ..Default::default() };
    write_sample_with(&dir, 12, options);
    let bytes = std::fs::read(dir.join(format!("{name}_0.mcap"))).unwrap();
    layout(&bytes).iter().map(|c| (c.times.0 - log_time(0), c.times.1 - log_time(0))).collect()
}

#[test]
fn a_chunk_is_closed_once_it_spans_max_chunk_duration() {
    // Rounds every 100 ms (three messages at +0, +1, +2 ns): a chunk holds the rounds that
    // start less than the duration after its first.
    let tmp = tempfile::tempdir().unwrap();
    const MS: u64 = 1_000_000;
    assert_eq!(chunk_times(tmp.path(), "s1", Some(1000 * MS)), [(0, 900 * MS + 2), (1000 * MS, 1100 * MS + 2)]);
    assert_eq!(
        chunk_times(tmp.path(), "ms250", Some(250 * MS)),
        [(0, 200 * MS + 2), (300 * MS, 500 * MS + 2), (600 * MS, 800 * MS + 2), (900 * MS, 1100 * MS + 2)]
    );
    assert_eq!(chunk_times(tmp.path(), "none", None), [(0, 1100 * MS + 2)]);
    assert_eq!(WriterOptions::default().max_chunk_duration_ns, Some(1000 * MS), "the default: 1 s");
    let err = BagWriter::create(
        tmp.path().join("zero"),
        WriterOptions { max_chunk_duration_ns: Some(0), ..Default::default() },
    );
    assert!(err.err().unwrap().to_string().contains("max_chunk_duration_ns"));
    let err =
        BagWriter::create(tmp.path().join("level"), WriterOptions { compression_level: 20, ..Default::default() });
    assert!(err.err().unwrap().to_string().contains("compression_level 20: zstd's levels are 1 to 19"));
}

#[test]
fn a_closed_chunk_is_on_disk_while_the_writer_runs() {
    // What a SIGKILL leaves: the file as it is while writing, without finish.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("live");
    let options = WriterOptions { max_chunk_duration_ns: Some(500_000_000), ..Default::default() };
    let mut w = BagWriter::create(&dir, options).unwrap();
    w.add_topic::<socialdrive_msgs::msg::ControlCommand>(CONTROL, &QosProfile::reliable(10)).unwrap();
    for i in 0..6 {
        w.write(CONTROL, log_time(i), &control(i)).unwrap();
    }
    // The 6th message (0.5 s after the first) closed the chunk of the first five.
    let live = readable(w.mcap_path());
    assert!(live.len() >= 5, "{} messages readable from the live file", live.len());
    assert_eq!(live[..5].iter().map(|m| m.1).collect::<Vec<_>>(), (0..5).map(log_time).collect::<Vec<_>>());
    w.finish().unwrap();
}

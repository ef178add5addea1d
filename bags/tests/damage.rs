//! Damaged bags: cut at every byte, flipped bytes, recovery, and a writer killed with SIGKILL.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;
use rand::{Rng, SeedableRng};
use socialdrive_bags::{BagError, BagReader, Compression, recover};

struct Read {
    messages: Vec<(String, u64, Vec<u8>)>,
    errors: Vec<BagError>,
    /// Whether an error came before a message.
    error_then_message: bool,
}

fn read_all(file: &Path) -> Read {
    let reader = match BagReader::open(file) {
        Ok(r) => r,
        Err(e) => return Read { messages: vec![], errors: vec![e], error_then_message: false },
    };
    let mut out = Read { messages: vec![], errors: vec![], error_then_message: false };
    for item in reader.raw_messages() {
        match item {
            Ok(m) => {
                out.error_then_message |= !out.errors.is_empty();
                out.messages.push((m.topic, m.log_time_ns, m.data));
            }
            Err(e) => out.errors.push(e),
        }
    }
    out
}

/// Messages guaranteed intact when the damage starts at `offset`: those flushed in chunks that
/// end at or before it.
fn intact_before(flushes: &[(u64, usize)], offset: u64) -> usize {
    flushes.iter().filter(|(end, _)| *end <= offset).map(|(_, n)| *n).max().unwrap_or(0)
}

fn sample(dir: &Path, compression: Compression) -> (PathBuf, Vec<u8>, Expected, Vec<(u64, usize)>) {
    let bag = dir.join("sample");
    let (expected, flushes) = write_sample(&bag, 12, compression, 2);
    let file = bag.join("sample_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    (file, bytes, expected, flushes)
}

fn check_cut(bytes: &[u8], expected: &Expected, flushes: &[(u64, usize)], work: &Path, stride: usize) {
    let cut_file = work.join("cut.mcap");
    for len in (0..bytes.len()).step_by(stride) {
        std::fs::write(&cut_file, &bytes[..len]).unwrap();
        let r = read_all(&cut_file);
        let k = r.messages.len();
        assert_eq!(r.messages[..], expected[..k], "cut at {len}: messages must be an intact prefix");
        assert!(k >= intact_before(flushes, len as u64), "cut at {len}: {k} messages, flushed chunks hold more");
        assert!(!r.errors.is_empty(), "cut at {len}: no error reported");
        assert!(!r.error_then_message, "cut at {len}: a message came after the error");
        let e = &r.errors[0];
        let offset = e.damage_offset().unwrap_or_else(|| panic!("cut at {len}: error without an offset: {e}"));
        assert!(offset <= len as u64, "cut at {len}: error names offset {offset}");
        let text = e.to_string();
        assert!(text.contains("cut.mcap") && text.contains(&format!("offset {offset}")), "{text}");
    }
    let r = read_all(&cut_file_full(work, bytes));
    assert!(r.errors.is_empty(), "the whole file must read cleanly: {:?}", r.errors);
    assert_eq!(r.messages, *expected);
}

fn cut_file_full(work: &Path, bytes: &[u8]) -> PathBuf {
    let p = work.join("full.mcap");
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn a_cut_at_every_byte_yields_the_intact_prefix_then_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, expected, flushes) = sample(tmp.path(), Compression::None);
    assert!(flushes.len() >= 5);
    check_cut(&bytes, &expected, &flushes, tmp.path(), 1);
}

#[test]
fn a_cut_zstd_bag_yields_the_intact_prefix_then_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, expected, flushes) = sample(tmp.path(), Compression::Zstd);
    check_cut(&bytes, &expected, &flushes, tmp.path(), 3);
}

fn check_flips(compression: Compression, every_byte: bool) {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, expected, flushes) = sample(tmp.path(), compression);
    let file = tmp.path().join("flipped.mcap");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let positions: Vec<(usize, u8)> = if every_byte {
        (0..bytes.len()).map(|i| (i, 0xFF)).collect()
    } else {
        (0..400).map(|_| (rng.random_range(0..bytes.len()), 1u8 << rng.random_range(0..8))).collect()
    };
    for (at, mask) in positions {
        let mut damaged = bytes.clone();
        damaged[at] ^= mask;
        std::fs::write(&file, &damaged).unwrap();
        let r = read_all(&file);
        assert!(!r.errors.is_empty(), "flip {mask:02x} at {at}: went unnoticed");
        let must = intact_before(&flushes, at as u64);
        assert_eq!(r.messages[..must.min(r.messages.len())], expected[..must.min(r.messages.len())]);
        assert!(r.messages.len() >= must, "flip at {at}: {} messages, {must} were before the damage", r.messages.len());
        // Nothing invented: every message returned is one that was written, in order.
        let mut it = expected.iter();
        for m in &r.messages {
            assert!(it.any(|e| e == m), "flip {mask:02x} at {at}: a message not written (or out of order) came back");
        }
        for e in &r.errors {
            assert!(e.to_string().contains("flipped.mcap"), "{e}");
        }
        // `bag info`'s check sees it too, without reading the messages (and never panics).
        if let Ok(checked) = BagReader::open_verified(&file) {
            assert!(!checked.damage().is_empty(), "flip {mask:02x} at {at}: open_verified saw no damage");
        }
    }
}

#[test]
fn a_flip_of_any_byte_is_reported_and_never_returns_damaged_messages() {
    check_flips(Compression::None, true);
}

#[test]
fn random_bit_flips_in_a_zstd_bag_are_reported() {
    check_flips(Compression::Zstd, false);
}

#[test]
fn recover_writes_exactly_the_intact_messages() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, expected, flushes) = sample(tmp.path(), Compression::Zstd);
    for (i, &cut) in [bytes.len() / 3, bytes.len() / 2, bytes.len() - 40].iter().enumerate() {
        let damaged = tmp.path().join(format!("damaged{i}.mcap"));
        std::fs::write(&damaged, &bytes[..cut]).unwrap();
        let intact = read_all(&damaged).messages;
        assert!(intact.len() >= intact_before(&flushes, cut as u64));
        let out = tmp.path().join(format!("recovered{i}"));
        let report = recover(&damaged, &out).unwrap();
        assert_eq!(report.messages_recovered as usize, intact.len());
        assert!(!report.damage.is_empty());
        let again = read_all(&out);
        assert!(again.errors.is_empty(), "recovered bag must read cleanly: {:?}", again.errors);
        assert_eq!(again.messages, intact);
        assert_eq!(again.messages[..], expected[..intact.len()]);
        let reader = BagReader::open(&out).unwrap();
        assert_eq!(reader.topics().len(), 3, "types, schemas and QoS carried over");
        assert_eq!(reader.topics()[1].qos, vec![socialdrive_bags::QosProfile::reliable(5)]);
    }
}

/// `(offset, length)` [bytes] of every Chunk record (opcode 0x06) of an MCAP file, in file
/// order, from its top-level record framing (independent of the reader under test).
fn chunk_records(bytes: &[u8]) -> Vec<(usize, usize)> {
    let (mut pos, mut out) = (8, Vec::new());
    while pos + 9 <= bytes.len() && bytes[pos] != 0x02 {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x06 {
            out.push((pos, 9 + len));
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn open_verified_names_the_chunk_that_fails_its_crc_and_counts_only_readable_messages() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, expected, _) = sample(tmp.path(), Compression::None);
    let chunks = chunk_records(&bytes);
    assert_eq!(chunks.len(), 6, "12 rounds flushed every 2: 6 chunks");
    // The last byte of chunk 2 is message data (uncompressed): only its CRC can tell.
    let (offset, len) = chunks[2];
    let mut damaged = bytes.clone();
    damaged[offset + len - 1] ^= 0x20;
    let file = tmp.path().join("flipped.mcap");
    std::fs::write(&file, &damaged).unwrap();

    // Indexed from the intact summary: the damage goes unseen.
    let fast = BagReader::open(&file).unwrap();
    assert!(fast.damage().is_empty(), "{:?}", fast.damage());
    assert_eq!(fast.info().message_count, expected.len() as u64);

    let checked = BagReader::open_verified(&file).unwrap();
    let damage = checked.damage();
    // The chunk, then the data section's CRC, which covers the chunk's bytes too.
    assert_eq!(damage.len(), 2, "{damage:?}");
    assert_eq!(damage[0].offset, Some(offset as u64));
    assert!(damage[1].description.contains("data section CRC mismatch"), "{damage:?}");
    let text = &damage[0].description;
    assert!(
        text.contains(&format!("damaged at byte offset {offset}: chunk 2 (counting from 0 in file order)")),
        "{text}"
    );
    assert!(text.contains("fails its CRC (stored "), "{text}");
    // Chunk 2 held rounds 4 and 5: 6 messages fewer, the count recover copies.
    let info = checked.info();
    assert_eq!(info.message_count, expected.len() as u64 - 6);
    let report = recover(&file, &tmp.path().join("rec")).unwrap();
    assert_eq!(report.messages_recovered, info.message_count);
    assert_eq!(report.nothing_salvaged(), None);

    // The intact file verifies clean, with the summary's counts.
    let clean = BagReader::open_verified(cut_file_full(tmp.path(), &bytes)).unwrap();
    assert!(clean.damage().is_empty(), "{:?}", clean.damage());
    assert_eq!(clean.info().message_count, expected.len() as u64);
}

#[test]
fn recover_says_when_nothing_was_salvaged() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, bytes, _, _) = sample(tmp.path(), Compression::None);
    // Cut inside the first chunk's header: no message survives.
    let (first, _) = chunk_records(&bytes)[0];
    let cut = tmp.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..first + 20]).unwrap();
    let report = recover(&cut, &tmp.path().join("rec")).unwrap();
    assert_eq!(report.messages_recovered, 0);
    assert_eq!(
        report.nothing_salvaged(),
        Some("no message is intact: every one lies in a damaged record (see the damage found)")
    );
    // An intact bag without messages: nothing to salvage either, and it says why.
    let empty = tmp.path().join("empty");
    write_sample(&empty, 0, Compression::None, 0);
    let report = recover(&empty, &tmp.path().join("rec_empty")).unwrap();
    assert_eq!(report.nothing_salvaged(), Some("the bag holds no message"));
}

const CHILD_ENV: &str = "SOCIALDRIVE_BAGS_KILLED_WRITER_DIR";

/// Parent: runs this test binary again as a writer that flushes, keeps writing, and waits to be
/// killed; then recovers the bag. Child (env var set): that writer.
#[test]
fn after_sigkill_every_flushed_message_is_recoverable() {
    if let Ok(dir) = std::env::var(CHILD_ENV) {
        let mut w = socialdrive_bags::BagWriter::create(&dir, socialdrive_bags::WriterOptions::default()).unwrap();
        w.add_topic::<socialdrive_msgs::msg::ControlCommand>(CONTROL, &socialdrive_bags::QosProfile::reliable(10))
            .unwrap();
        for i in 0..100 {
            w.write(CONTROL, log_time(i), &control(i)).unwrap();
        }
        w.flush().unwrap();
        for i in 100..150 {
            w.write(CONTROL, log_time(i), &control(i)).unwrap();
        }
        println!("FLUSHED");
        std::thread::sleep(Duration::from_secs(60));
        std::process::exit(3);
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("killed");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["after_sigkill_every_flushed_message_is_recoverable", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, &dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.contains("FLUSHED") {
                let _ = tx.send(());
            }
        }
    });
    let flushed = rx.recv_timeout(Duration::from_secs(30));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    flushed.expect("the child writer did not report within 30 s");
    assert!(!dir.join("metadata.yaml").exists(), "a killed writer writes no metadata.yaml");

    let out = tmp.path().join("recovered");
    let report = recover(&dir, &out).unwrap();
    assert!(report.messages_recovered >= 100, "only {} of 100 flushed messages", report.messages_recovered);
    assert!(!report.damage.is_empty(), "the cut must be reported");
    let reader = BagReader::open(&out).unwrap();
    let got: Vec<_> = reader.messages::<socialdrive_msgs::msg::ControlCommand>(CONTROL).map(Result::unwrap).collect();
    assert_eq!(got.len() as u64, report.messages_recovered);
    for (i, (t, m)) in got.iter().enumerate() {
        assert_eq!((*t, m), (log_time(i as u32), &control(i as u32)));
    }
    // The killed bag itself opens too (no metadata.yaml: its .mcap files are read).
    let killed = BagReader::open(&dir).unwrap();
    assert!(killed.raw_messages().filter(|m| m.is_ok()).count() >= 100);
}

//! `socialdrive bag info` / `bag recover` on a damaged bag, as a user runs them: the golden bag
//! cut in half says it is damaged, where, how many messages are readable and how to recover
//! them, and exits 3; `bag recover` then gives back those messages in a clean bag.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn socialdrive(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_socialdrive")).args(args).stdin(Stdio::null()).output().unwrap()
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/golden/seed0")
}

/// The number on the `Messages:` line of `bag info`'s output.
fn messages_line(info: &str) -> u64 {
    let line = info.lines().find(|l| l.starts_with("Messages:")).unwrap_or_else(|| panic!("no Messages line:\n{info}"));
    line["Messages:".len()..].trim().parse().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn bag_info_on_a_cut_bag_says_it_is_damaged_and_points_to_bag_recover() {
    let tmp = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden().join("seed0_0.mcap")).unwrap();
    // A bare .mcap and a directory bag (metadata.yaml intact, its file cut).
    let half = tmp.path().join("half.mcap");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    let dir = tmp.path().join("seed0");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(golden().join("metadata.yaml"), dir.join("metadata.yaml")).unwrap();
    std::fs::write(dir.join("seed0_0.mcap"), &bytes[..bytes.len() / 2]).unwrap();

    let intact = socialdrive(&["bag", "info", golden().to_str().unwrap()]);
    assert_eq!(intact.status.code(), Some(0), "{}", text(&intact.stderr));
    let all = messages_line(&text(&intact.stdout));
    assert!(!text(&intact.stdout).contains("Damaged"));

    for bag in [&half, &dir] {
        let b = bag.to_str().unwrap();
        let out = socialdrive(&["bag", "info", b]);
        let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
        let readable = messages_line(&stdout);
        assert!(readable > 0 && readable < all, "{readable} of {all} readable:\n{stdout}");
        let damaged = stdout.lines().position(|l| l.starts_with("Damaged:")).unwrap_or_else(|| panic!("{stdout}"));
        let lines: Vec<&str> = stdout.lines().collect();
        assert!(lines[damaged].contains(&format!("only the {readable} messages")), "{}", lines[damaged]);
        // Where: the file and the byte offset of the cut chunk.
        assert!(lines[damaged + 1].contains("seed0_0.mcap") || lines[damaged + 1].contains("half.mcap"));
        assert!(lines[damaged + 1].contains("damaged at byte offset "), "{}", lines[damaged + 1]);
        assert!(
            lines[damaged + 1].contains(&format!("{readable} complete message(s) salvaged")),
            "{}",
            lines[damaged + 1]
        );
        assert!(
            stdout.contains(&format!("{readable} messages are readable"))
                && stdout.contains(&format!("run `socialdrive bag recover {b} <out>`")),
            "{stdout}"
        );

        let rec = tmp.path().join(format!("rec_{}", bag.file_name().unwrap().to_string_lossy()));
        let out = socialdrive(&["bag", "recover", b, rec.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        assert!(
            text(&out.stdout).starts_with(&format!("recovered {readable} messages from {b}")),
            "{}",
            text(&out.stdout)
        );
        assert!(text(&out.stdout).contains("  damage: "), "{}", text(&out.stdout));
        let clean = socialdrive(&["bag", "info", rec.to_str().unwrap()]);
        assert_eq!(clean.status.code(), Some(0), "{}", text(&clean.stdout));
        assert_eq!(messages_line(&text(&clean.stdout)), readable);
        assert!(!text(&clean.stdout).contains("Damaged"));
    }
}

/// `(index, offset)` of the Chunk record (opcode 0x06) that holds byte `at` of an MCAP file:
/// its index among the file's chunks (from 0) and its byte offset, from the top-level record
/// framing (independent of the reader under test).
fn chunk_holding(bytes: &[u8], at: usize) -> (usize, usize) {
    let (mut pos, mut index) = (8, 0);
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let chunk = bytes[pos] == 0x06;
        if (pos..pos + 9 + len).contains(&at) {
            assert!(chunk, "byte {at} is in a record of opcode {:#04x}, not a chunk", bytes[pos]);
            return (index, pos);
        }
        index += usize::from(chunk);
        pos += 9 + len;
    }
    panic!("byte {at} is past the records");
}

#[test]
fn bag_info_checks_chunk_crcs_and_recover_fails_when_nothing_is_salvaged() {
    // The reproduction: bit 0x20 of byte 53795 of the golden bag, inside its chunk's
    // compressed records; the summary stays intact.
    const AT: usize = 53795;
    let tmp = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(golden().join("seed0_0.mcap")).unwrap();
    let (chunk, offset) = chunk_holding(&bytes, AT);
    bytes[AT] ^= 0x20;
    let dir = tmp.path().join("seed0");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(golden().join("metadata.yaml"), dir.join("metadata.yaml")).unwrap();
    std::fs::write(dir.join("seed0_0.mcap"), &bytes).unwrap();
    let b = dir.to_str().unwrap();
    let all = messages_line(&text(&socialdrive(&["bag", "info", golden().to_str().unwrap()]).stdout));

    let out = socialdrive(&["bag", "info", b]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
    let readable = messages_line(&stdout);
    assert!(readable < all, "{readable} of {all}:\n{stdout}");
    let lines: Vec<&str> = stdout.lines().collect();
    let damaged = lines.iter().position(|l| l.starts_with("Damaged:")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(lines[damaged].contains(&format!("only the {readable} messages")), "{}", lines[damaged]);
    let want = format!(
        "seed0_0.mcap: damaged at byte offset {offset}: chunk {chunk} (counting from 0 in file order) fails its CRC"
    );
    assert!(lines[damaged + 1].contains(&want), "want `{want}` in:\n{stdout}");
    assert!(stdout.contains(&format!("run `socialdrive bag recover {b} <out>`")), "{stdout}");

    // --no-verify trusts the intact summary: fast, and blind to the chunk.
    let out = socialdrive(&["bag", "info", "--no-verify", b]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(messages_line(&text(&out.stdout)), all);

    // The golden bag has one chunk: recover salvages nothing, and says so with exit 3.
    assert_eq!(readable, 0, "one chunk, so nothing readable:\n{stdout}");
    let rec = tmp.path().join("rec");
    let out = socialdrive(&["bag", "recover", b, rec.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert!(!text(&out.stderr).contains("panicked"), "{}", text(&out.stderr));
    assert_eq!(out.status.code(), Some(3), "{stdout}");
    assert!(stdout.starts_with(&format!("recovered 0 messages from {b}")), "{stdout}");
    let want = format!(
        "  damage: {}: damaged at byte offset {offset}: chunk {chunk} skipped: CRC mismatch",
        dir.join("seed0_0.mcap").display()
    );
    assert!(stdout.contains(&want), "want `{want}` in:\n{stdout}");
    assert!(
        stdout.contains(&format!(
            "nothing salvaged from {b}: no message is intact: every one lies in a damaged record (see the damage found); the bag written to {} is empty",
            rec.display()
        )),
        "{stdout}"
    );
}

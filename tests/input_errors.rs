//! Inputs that once panicked, as a user gives them: each ends with a clear error naming what
//! is wrong (exit status 2, no panic), and a printing command on a closed pipe ends quietly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn socialdrive(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_socialdrive")).args(args).stdin(Stdio::null()).output().unwrap()
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Asserts a refusal: status 2, no panic, and every `needle` in the message.
fn assert_refused(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "a panic, not an error:\n{err}");
    assert_eq!(out.status.code(), Some(2), "{err}");
    for n in needles {
        assert!(err.contains(n), "the error does not say `{n}`:\n{err}");
    }
}

#[test]
fn bench_dpl_with_zero_repeats_is_refused() {
    assert_refused(&socialdrive(&["bench", "dpl", "--repeats", "0"]), &["--repeats", "0"]);
}

#[test]
fn style_weights_summing_to_infinity_are_refused() {
    let out = socialdrive(&["run", "--episodes", "1", "-p", "traffic.style_weights:=[1.0e308, 1.0e308, 1.0]"]);
    assert_refused(&out, &["traffic.style_weights", "finite"]);
}

#[test]
fn a_sidecar_with_a_zero_position_scale_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let weights = dir.path().join("dpl.safetensors");
    std::fs::copy(repo("models/dpl/dpl.safetensors"), &weights).unwrap();
    let sidecar = std::fs::read_to_string(repo("models/dpl/dpl.safetensors.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&sidecar).unwrap();
    json["model"]["position_scale"] = serde_json::json!(0.0);
    std::fs::write(dir.path().join("dpl.safetensors.json"), json.to_string()).unwrap();
    let out = socialdrive(&["dpl", "eval", "--weights", weights.to_str().unwrap(), "--episodes", "1"]);
    assert_refused(&out, &["model.position_scale", "dpl.safetensors.json"]);
}

#[test]
fn dpl_overrides_a_command_would_ignore_are_refused() {
    let weights = repo("models/dpl/dpl.safetensors");
    let w = weights.to_str().unwrap();
    // The model comes from the weights' sidecar.
    let out = socialdrive(&["dpl", "eval", "--weights", w, "--episodes", "1", "-p", "model.hidden_size:=8"]);
    assert_refused(&out, &["dpl eval does not read `model.hidden_size`"]);
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("d");
    let out = socialdrive(&["dpl", "data", "--out", out_dir.to_str().unwrap(), "-p", "train.kl_weight:=1"]);
    assert_refused(&out, &["dpl data does not read `train.kl_weight`"]);
    // A data set on disk keeps the data config it was made with.
    let data = dir.path().join("tiny");
    let made =
        socialdrive(&["dpl", "data", "--out", data.to_str().unwrap(), "--episodes", "2", "-p", "data.episode_time:=4"]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let out = socialdrive(&[
        "dpl",
        "eval",
        "--weights",
        w,
        "--data",
        data.to_str().unwrap(),
        "-p",
        "data.test_fraction:=0.3",
    ]);
    assert_refused(&out, &["`data.test_fraction` = 0.3", "has 0.1"]);
}

#[test]
fn bag_info_on_a_closed_pipe_ends_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader); // as `| head` that has already exited
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["bag", "info"])
        .arg(repo("bags/golden/seed0"))
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.is_empty(), "a closed pipe must end the command without a word:\n{err}");
    use std::os::unix::process::ExitStatusExt;
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "exit as coreutils do (0, or SIGPIPE): {:?}",
        out.status
    );
}

#[test]
fn params_on_a_closed_pipe_ends_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .arg("params")
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    use std::os::unix::process::ExitStatusExt;
    assert!(out.status.success() || out.status.signal() == Some(libc::SIGPIPE), "{:?}", out.status);
}

#[test]
fn render_gif_inputs_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.gif");
    let o = out.to_str().unwrap();
    let refused = socialdrive(&["render", "--gif", "--frame-period", "0.015", "--out", o]);
    assert_refused(&refused, &["frame period", "0.01 s"]);
    let refused = socialdrive(&["render", "--gif", "--bag", "/nonexistent/bag", "--out", o]);
    assert_refused(&refused, &["/nonexistent/bag"]);
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let refused = socialdrive(&["render", "--gif", "--bag", empty.to_str().unwrap(), "--out", o]);
    assert_refused(&refused, &["empty"]);
    assert!(!out.exists(), "nothing written on a refusal");
    // And the real thing: a looping GIF.
    let made = socialdrive(&["render", "--gif", "--seed", "1", "--frame-period", "1", "--out", o]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    assert_eq!(&std::fs::read(&out).unwrap()[..6], b"GIF89a");
}

//! Bad input as a user gives it: each ends with a clear error naming what is wrong (exit
//! status 2, no panic). The inputs that once panicked, a printing command on a closed pipe
//! (ends quietly), and every door of the README's troubleshooting table (each row a case
//! here; a full disk while recording loses nothing already written).

use socialdrive_bags::{BagReader, BagWriter, QosProfile, WriterOptions};
use socialdrive_msgs::rosgraph_msgs::Clock;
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
fn latent_refreshes_and_training_budgets_out_of_range_are_refused_by_flag() {
    assert_refused(&socialdrive(&["bench", "train", "--decisions", "0"]), &["--decisions 0"]);
    assert_refused(&socialdrive(&["bench", "train", "--decisions", "10", "--workers", "0"]), &["--workers 0"]);
    assert_refused(&socialdrive(&["bench", "train", "--latent-refresh", "0"]), &["--latent-refresh 0", "1..=10"]);
    assert_refused(
        &socialdrive(&["eval", "--latent-refresh", "11", "--episodes", "1"]),
        &["--latent-refresh 11", "1..=10"],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = ["train", "--latent-refresh", "0", "--steps", "10", "-o", out.to_str().unwrap()];
    assert_refused(&socialdrive(&args), &["--latent-refresh 0"]);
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

/// One door: the command, what its error must say, and the README row that explains it.
struct Case {
    what: &'static str,
    args: Vec<String>,
    env: Vec<(&'static str, &'static str)>,
    error: String,
}

fn case(what: &'static str, args: &[&str], error: &str) -> Case {
    Case { what, args: args.iter().map(|s| (*s).to_owned()).collect(), env: Vec::new(), error: error.to_owned() }
}

/// The README's troubleshooting table (each row is a case here).
fn troubleshooting() -> String {
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    readme.split("## Troubleshooting").nth(1).expect("README.md has a Troubleshooting section").to_owned()
}

fn check(c: &Case) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_socialdrive"));
    cmd.args(&c.args).current_dir(repo("")).stdin(Stdio::null()).env("RUST_LOG", "warn").env_remove("RUST_BACKTRACE");
    for (k, v) in &c.env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    assert_refused(&out, &[&c.error]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("RUST_BACKTRACE"), "{}: no backtrace hint", c.what);
    assert!(
        troubleshooting().lines().any(|l| l.starts_with('|') && l.contains(c.what)),
        "README.md's troubleshooting table has no row for `{}`",
        c.what
    );
}

/// A policy file whose first encoder layer has the wrong width.
fn wrong_shape_policy(dir: &Path) -> PathBuf {
    use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet};
    let cfg = PolicyConfig::default();
    let mut net = PolicyNet::init(&cfg, 7, &candle_core::Device::Cpu).unwrap();
    let bad = candle_core::Tensor::zeros((64, 5), candle_core::DType::F32, &candle_core::Device::Cpu).unwrap();
    let name = net.vars.keys().find(|k| k.ends_with("l0.weight")).cloned().expect("a first layer");
    net.vars.insert(name, candle_core::Var::from_tensor(&bad).unwrap());
    let path = dir.join("wrong.safetensors");
    PolicyFile { net, version: 1, dpl_weights: None, reward: None }.save(&path).unwrap();
    path
}

/// A bag whose `/simulator/vehicle_states` holds clock messages.
fn wrong_type_bag(dir: &Path) -> PathBuf {
    let path = dir.join("wrong_type");
    let mut w = BagWriter::create(&path, WriterOptions::default()).unwrap();
    w.add_topic::<Clock>("/simulator/vehicle_states", &QosProfile::reliable(10)).unwrap();
    for k in 0..3u64 {
        w.write("/simulator/vehicle_states", k, &Clock::default()).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn every_door_refuses_bad_input_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let write = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let malformed = write("malformed.yaml", "/**:\n  ros__parameters:\n    seed: [1\n");
    let unknown = write("unknown.yaml", "/**:\n  ros__parameters:\n    sead: 1\n");
    let a_file = write("a_file", "");
    let not_a_dir = format!("{a_file}/bag");
    let wrong_shape = wrong_shape_policy(d).display().to_string();
    let wrong_type = wrong_type_bag(d).display().to_string();
    let cases = [
        case("params file missing", &["run", "--params-file", "/nonexistent/sim.yaml"], "cannot read params file"),
        case("params file not YAML", &["run", "--params-file", &malformed], "invalid YAML"),
        case("unknown parameter", &["run", "--params-file", &unknown], "parameter `sead`: unknown field `sead`"),
        case(
            "value out of range",
            &["run", "-p", "traffic.arrival_rate:=-3"],
            "parameter `traffic.arrival_rate` = -3: must be >= 0",
        ),
        case("value of the wrong type", &["run", "-p", "seed:=abc"], "parameter `seed`"),
        case("override without `:=`", &["run", "-p", "seed"], "expected NAME:=VALUE"),
        case("weights file missing", &["run", "--policy", "/nonexistent/policy.safetensors"], "cannot read"),
        case(
            "not a policy file",
            &["run", "--policy", "models/dpl/dpl.safetensors"],
            "metadata `format`: missing (not a socialdrive policy file?)",
        ),
        case("weights of the wrong shape", &["run", "--policy", &wrong_shape], "has shape [64, 5], the config expects"),
        case(
            "bag topic of another type",
            &["replay", &wrong_type],
            "holds `rosgraph_msgs/msg/Clock`, not the requested `socialdrive_msgs/msg/VehicleStateArray`",
        ),
        case("output directory not writable", &["rollout", "--episodes", "1", "-o", &not_a_dir], "Not a directory"),
    ];
    for c in &cases {
        check(c);
    }
}

#[test]
fn ros_names_and_domains_are_refused_by_name() {
    if socialdrive_ros::testing::in_loopback_netns("ros_names_and_domains_are_refused_by_name") {
        return;
    }
    let mut domain =
        case("domain id out of range", &["simulator"], "ROS_DOMAIN_ID=`300`: must be an integer in 0..=232");
    domain.env.push(("ROS_DOMAIN_ID", "300"));
    for c in [
        case(
            "remap to an invalid name",
            &["simulator", "--ros-args", "-r", "/simulator/vehicle_states:=bad name"],
            "invalid topic name `bad name`",
        ),
        domain,
    ] {
        check(&c);
    }
}

#[test]
fn a_bag_without_metadata_yaml_is_read_from_its_mcap_files() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    std::fs::copy(repo("bags/golden/seed0/seed0_0.mcap"), bag.join("seed0_0.mcap")).unwrap();
    let out = socialdrive(&["bag", "info", bag.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let golden = BagReader::open(repo("bags/golden/seed0")).unwrap().info().message_count;
    assert!(text.contains(&format!("Messages:          {golden}")), "every message is there:\n{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("no metadata.yaml"), "and it says so");
    assert!(troubleshooting().contains("| bag without `metadata.yaml` |"));
}

/// A disk that fills while a rollout records: a clear error, exit 2, and every message in the
/// chunks written before it still recoverable. Needs root for a private mount namespace with a
/// small tmpfs (as the DDS tests need root for their network namespaces).
#[test]
fn a_full_disk_while_recording_fails_cleanly_and_keeps_what_was_written() {
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small");
    std::fs::create_dir(&small).unwrap();
    let rec = dir.path().join("recovered");
    let exe = env!("CARGO_BIN_EXE_socialdrive");
    let script = format!(
        "mount -t tmpfs -o size=300k tmpfs {s} && cd {repo} && RUST_LOG=warn {exe} rollout --episodes 20 --policy rule \
         -o {s}/bag; echo \"rollout exit $?\"; {exe} bag recover {s}/bag {rec}",
        s = small.display(),
        repo = repo("").display(),
        rec = rec.display()
    );
    let out = Command::new("unshare").args(["--mount", "sh", "-c", &script]).output().expect("unshare (util-linux)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("rollout exit 2"), "{stdout}\n{stderr}");
    assert!(stderr.contains("No space left on device"), "the error says why: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let recovered = BagReader::open(&rec).unwrap();
    let n = recovered.info().message_count;
    assert!(n > 500, "the chunks written before the disk filled are kept: {n} messages");
    let states: Vec<_> = recovered
        .messages::<socialdrive_msgs::msg::VehicleStateArray>("/simulator/vehicle_states")
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(!states.is_empty() && states.iter().all(|(_, s)| !s.vehicles.is_empty()), "and they decode");
    assert!(troubleshooting().contains("| disk full while recording |"));
}

//! Interop with independent implementations: rosbags and mcap + mcap-ros2-support (Python).
//!
//! Uses `$SOCIALDRIVE_PYTHON` (else `python3`); a missing module FAILS the test with the setup
//! command (see `bags/tests/python/requirements.txt`).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use serde_json::Value;
use socialdrive_bags::{BagReader, Compression, History, QosProfile};
use socialdrive_msgs::msg::ControlCommand;
use socialdrive_msgs::rosgraph_msgs::Clock;

fn python() -> String {
    std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn scripts() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python")
}

fn require_modules(modules: &[&str]) {
    let code = modules.iter().map(|m| format!("import {m}")).collect::<Vec<_>>().join("; ");
    let out = Command::new(python()).args(["-c", &code]).output();
    let ok = matches!(&out, Ok(o) if o.status.success());
    assert!(
        ok,
        "Python modules {modules:?} are missing for `{}` ({}).\nSet up once:\n  python3 -m venv /tmp/sd-venv && /tmp/sd-venv/bin/pip install -r bags/tests/python/requirements.txt\n  export SOCIALDRIVE_PYTHON=/tmp/sd-venv/bin/python",
        python(),
        out.map(|o| String::from_utf8_lossy(&o.stderr).into_owned()).unwrap_or_else(|e| e.to_string())
    );
}

fn run_script(script: &str, args: &[&Path]) -> Value {
    let out = Command::new(python()).arg(scripts().join(script)).args(args).output().unwrap();
    assert!(out.status.success(), "{script} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn expected_json(topic: &str, i: u32) -> Value {
    match topic {
        CONTROL => serde_json::to_value(control(i)).unwrap(),
        STATES => serde_json::to_value(states(i)).unwrap(),
        ACTION => serde_json::to_value(action(i)).unwrap(),
        other => panic!("unexpected topic {other}"),
    }
}

fn check_decoded(messages: &[Value], rounds: u32) {
    assert_eq!(messages.len(), rounds as usize * 3);
    for (k, m) in messages.iter().enumerate() {
        let i = (k / 3) as u32;
        let topic = m["topic"].as_str().unwrap();
        assert_eq!(topic, [CONTROL, STATES, ACTION][k % 3]);
        assert_eq!(m["log_time"].as_u64(), Some(log_time(i) + (k % 3) as u64));
        assert_eq!(m["msg"], expected_json(topic, i), "message {k} on {topic}");
    }
}

#[test]
fn rosbags_decodes_a_directory_bag_and_a_bare_mcap_from_their_schemas() {
    require_modules(&["rosbags"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("for_rosbags");
    write_sample(&dir, 6, Compression::Zstd, 2);
    for path in [dir.clone(), dir.join("for_rosbags_0.mcap")] {
        let out = run_script("read_rosbags.py", &[&path]);
        assert_eq!(out["topics"][STATES], "socialdrive_msgs/msg/VehicleStateArray", "{path:?}");
        check_decoded(out["messages"].as_array().unwrap(), 6);
    }
}

#[test]
fn mcap_ros2_support_decodes_every_message() {
    require_modules(&["mcap", "mcap_ros2"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("for_mcap");
    write_sample(&dir, 5, Compression::None, 0);
    let out = run_script("read_mcap_ros2.py", &[&dir.join("for_mcap_0.mcap")]);
    assert_eq!(out["profile"], "ros2");
    let messages = out["messages"].as_array().unwrap();
    check_decoded(messages, 5);
    assert_eq!(messages[2]["schema"], "socialdrive_msgs/msg/HighLevelAction");
    assert_eq!(messages[2]["publish_time"], messages[2]["log_time"]);
}

#[test]
fn a_bag_written_by_rosbags_is_read_with_values_and_info() {
    require_modules(&["rosbags"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("by_rosbags");
    let msg_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../msgs/msg/ControlCommand.msg");
    let out = Command::new(python()).arg(scripts().join("write_rosbags.py")).arg(&dir).arg(&msg_file).output().unwrap();
    assert!(out.status.success(), "write_rosbags.py failed:\n{}", String::from_utf8_lossy(&out.stderr));

    let reader = BagReader::open(&dir).unwrap();
    let controls: Vec<(u64, ControlCommand)> = reader.messages("/planner/control").map(Result::unwrap).collect();
    assert_eq!(controls.len(), 5);
    for (i, (t, m)) in controls.iter().enumerate() {
        assert_eq!(*t, 1_000_000_000 + i as u64 * 100_000_000);
        assert_eq!(m.header.stamp.sec, i as i32);
        assert_eq!(m.header.frame_id, format!("f{i}"));
        assert_eq!(m.acceleration, i as f64 / 2.0);
        assert_eq!(m.steering, -(i as f64) / 4.0);
    }
    let clocks: Vec<(u64, Clock)> = reader.messages("/clock").map(Result::unwrap).collect();
    assert_eq!(clocks.iter().map(|(_, c)| c.clock.sec).collect::<Vec<_>>(), [10, 11, 12]);
    let raw: Vec<_> = reader.raw_messages().map(Result::unwrap).collect();
    assert!(raw.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns), "log-time order across topics");
    assert_eq!(raw[1].topic, "/clock");

    let info = reader.info();
    assert_eq!(info.message_count, 8);
    assert_eq!(info.start_time_ns, 1_000_000_000);
    assert_eq!(info.end_time_ns, 1_400_000_000);
    assert_eq!(info.ros_distro, "rosbags");
    let control_topic = info.topics.iter().find(|t| t.name == "/planner/control").unwrap();
    assert_eq!(control_topic.type_name, "socialdrive_msgs/msg/ControlCommand");
    assert_eq!(control_topic.message_count, 5);
    assert_eq!(control_topic.serialization_format, "cdr");
    assert_eq!(control_topic.qos.len(), 1);
    assert_eq!(control_topic.qos[0], QosProfile { depth: 7, ..QosProfile::reliable(7) });
    assert_eq!(control_topic.qos[0].history, History::KeepLast);
    let text = info.to_string();
    assert!(text.contains("Messages:          8"), "{text}");
    assert!(text.contains("Count: 5"), "{text}");
}

#[test]
fn rosbags_and_mcap_read_the_custom_data() {
    require_modules(&["rosbags", "mcap"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("with_custom_data");
    let data = std::collections::BTreeMap::from([
        ("socialdrive.seed".to_string(), "7".to_string()),
        ("socialdrive.params".to_string(), "/**:\n  ros__parameters:\n    seed: 7\n".to_string()),
    ]);
    write_sample_with(&dir, 3, socialdrive_bags::WriterOptions { custom_data: data.clone(), ..Default::default() });
    let out = run_script("read_custom_data.py", &[&dir]);
    let want = serde_json::to_value(&data).unwrap();
    assert_eq!(out["rosbags"], want, "metadata.yaml's custom_data as rosbags reads it");
    assert_eq!(out["mcap"][socialdrive_bags::CUSTOM_DATA_RECORD], want, "the MCAP Metadata record");
}

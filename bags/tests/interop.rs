//! Interop with independent implementations: rosbags and mcap + mcap-ros2-support (Python).
//!
//! Uses `$SOCIALDRIVE_PYTHON` (else `python3`); a missing module FAILS the test with the setup
//! command (see `bags/tests/python/requirements.txt`).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use serde_json::Value;
use socialdrive_bags::{BagReader, BagWriter, Compression, History, QosProfile, WriterOptions};
use socialdrive_msgs::builtin_interfaces::{Duration, Time};
use socialdrive_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use socialdrive_msgs::msg::ControlCommand;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::sensor_msgs::CompressedImage;
use socialdrive_msgs::std_msgs::{ColorRGBA, Header};
use socialdrive_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};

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

/// A scene as the markers topics carry it, with values JSON round-trips exactly (f32 colours
/// that are binary fractions): a DELETEALL, a box, a line list and a text, and every other
/// field of `Marker` (texture, mesh file, UV coordinates) set once.
fn scene() -> MarkerArray {
    let header = Header { stamp: Time { sec: 2, nanosec: 400_000_000 }, frame_id: "intersection".into() };
    let base = Marker { header: header.clone(), scale: Vector3 { x: 1.0, y: 1.0, z: 1.0 }, ..Marker::default() };
    let cube = Marker {
        ns: "hv_style_ground_truth".into(),
        id: 7,
        r#type: Marker::CUBE,
        pose: Pose {
            position: Point { x: 2.0, y: -30.0, z: 0.75 },
            orientation: Quaternion { x: 0.0, y: 0.0, z: 0.5, w: 0.75 },
        },
        scale: Vector3 { x: 5.0, y: 2.0, z: 1.5 },
        color: ColorRGBA { r: 0.75, g: 0.25, b: 0.125, a: 1.0 },
        lifetime: Duration { sec: 1, nanosec: 500 },
        frame_locked: true,
        ..base.clone()
    };
    let lines = Marker {
        ns: "lane_edges".into(),
        r#type: Marker::LINE_LIST,
        points: vec![Point { x: 4.0, y: -11.0, z: 0.0 }, Point { x: 4.0, y: -111.0, z: 0.0 }],
        colors: vec![ColorRGBA { r: 1.0, g: 1.0, b: 1.0, a: 0.5 }; 2],
        texture_resource: "embedded://t".into(),
        texture: CompressedImage { header: header.clone(), format: "png".into(), data: vec![137, 80, 78, 71] },
        uv_coordinates: vec![UVCoordinate { u: 0.25, v: 0.75 }],
        mesh_resource: "embedded://m".into(),
        mesh_file: MeshFile { filename: "car.stl".into(), data: vec![1, 2, 3] },
        mesh_use_embedded_materials: true,
        ..base.clone()
    };
    let text = Marker {
        ns: "labels".into(),
        id: 7,
        r#type: Marker::TEXT_VIEW_FACING,
        text: "HV 7 aggressive (ground truth)".into(),
        ..base.clone()
    };
    let clear = Marker { action: Marker::DELETEALL, ..base };
    MarkerArray { markers: vec![clear, cube, lines, text] }
}

#[test]
fn rosbags_and_mcap_ros2_decode_the_scene_markers() {
    require_modules(&["rosbags", "mcap", "mcap_ros2"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("scene");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    w.add_topic::<MarkerArray>("/simulator/map_markers", &QosProfile::transient_local(1)).unwrap();
    w.add_topic::<MarkerArray>("/simulator/markers", &QosProfile::reliable(10)).unwrap();
    let scene = scene();
    w.write("/simulator/map_markers", 1, &scene).unwrap();
    w.write("/simulator/markers", 2, &MarkerArray { markers: scene.markers[..2].to_vec() }).unwrap();
    w.finish().unwrap();
    let want = [serde_json::to_value(&scene).unwrap(), serde_json::to_value(&scene.markers[..2]).unwrap()];
    assert_eq!(want[0]["markers"][1]["type"], 1, "serde names the field `type`");

    let by_rosbags = run_script("read_rosbags.py", &[&dir]);
    assert_eq!(by_rosbags["topics"]["/simulator/markers"], "visualization_msgs/msg/MarkerArray");
    let mcap = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .unwrap();
    let by_mcap = run_script("read_mcap_ros2.py", &[&mcap]);
    for (who, out) in [("rosbags", &by_rosbags), ("mcap_ros2", &by_mcap)] {
        let messages = out["messages"].as_array().unwrap();
        assert_eq!(messages.len(), 2, "{who}");
        assert_eq!(messages[0]["msg"], want[0], "{who}: /simulator/map_markers");
        assert_eq!(messages[1]["msg"]["markers"], want[1], "{who}: /simulator/markers");
    }
    assert_eq!(by_mcap["messages"][0]["schema"], "visualization_msgs/msg/MarkerArray");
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

//! `socialdrive record` and `socialdrive play` as processes, as a user runs them: the recorder
//! finalises its bag on SIGINT, and a bag written by another tool (rosbags) plays to a
//! subscriber. Each test runs in its own loopback-only network namespace.

use socialdrive_msgs::msg::ControlCommand;
use socialdrive_msgs::std_msgs::Header;
use socialdrive_ros::testing::in_loopback_netns;
use socialdrive_ros::{ContextConfig, RosArgs, RosNode};
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn socialdrive() -> Command {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
}

fn wait_with_timeout(child: &mut Child, timeout: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("the child did not stop within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn command(i: u32) -> ControlCommand {
    ControlCommand {
        header: Header { stamp: socialdrive_sim::convert::time_from_secs(f64::from(i)), frame_id: format!("c{i}") },
        acceleration: f64::from(i) * 0.25,
        steering: -0.01 * f64::from(i),
    }
}

#[test]
fn the_recorder_finalises_its_bag_on_sigint() {
    if in_loopback_netns("the_recorder_finalises_its_bag_on_sigint") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("rec");
    let mut recorder = socialdrive().args(["record", "-o"]).arg(&bag).arg("/planner/control").spawn().unwrap();
    let context = ContextConfig::from_env().unwrap().create().unwrap();
    let mut node = RosNode::new(&context, "sigint_test", &RosArgs::default()).unwrap();
    let publisher = node.publisher::<ControlCommand>("/planner/control", &socialdrive_ros::qos::control()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while node.subscription_count(&publisher) == 0 {
        assert!(Instant::now() < deadline, "the recorder never subscribed");
        std::thread::sleep(Duration::from_millis(20));
    }
    for i in 0..30 {
        publisher.publish(command(i)).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    let kill = Command::new("kill").args(["-INT", &recorder.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let status = wait_with_timeout(&mut recorder, Duration::from_secs(15));
    assert!(status.success(), "the recorder exited with {status}");
    assert!(bag.join("metadata.yaml").is_file(), "no metadata.yaml after SIGINT");
    let reader = socialdrive_bags::BagReader::open(&bag).unwrap();
    let got: Vec<ControlCommand> = reader.messages("/planner/control").map(|r| r.unwrap().1).collect();
    let want: Vec<ControlCommand> = (0..30).map(command).collect();
    assert_eq!(got, want);
    assert_eq!(reader.info().message_count, 30);
}

#[test]
fn a_bag_written_by_rosbags_plays_to_a_subscriber() {
    if in_loopback_netns("a_bag_written_by_rosbags_plays_to_a_subscriber") {
        return;
    }
    let python = std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("from_rosbags");
    let out = Command::new(&python)
        .arg(root.join("bags/tests/python/write_rosbags.py"))
        .arg(&bag)
        .arg(root.join("msgs/msg/ControlCommand.msg"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "write_rosbags.py failed (set SOCIALDRIVE_PYTHON to a venv with bags/tests/python/requirements.txt, \
         or run tests/run-all.sh):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let context = ContextConfig::from_env().unwrap().create().unwrap();
    let mut node = RosNode::new(&context, "play_test", &RosArgs::default()).unwrap();
    // The bag offered reliable keep-last 7.
    let sub = node.subscription::<ControlCommand>("/planner/control", &socialdrive_ros::qos::control()).unwrap();
    let mut player =
        socialdrive().args(["play", "--rate", "0", "--wait-for-subscribers", "30"]).arg(&bag).spawn().unwrap();
    let mut got = Vec::new();
    while got.len() < 5 {
        match sub.recv_timeout(Duration::from_secs(15)) {
            Some(m) => got.push(m),
            None => break,
        }
    }
    let status = wait_with_timeout(&mut player, Duration::from_secs(30));
    assert!(status.success(), "play exited with {status}");
    let accel: Vec<f64> = got.iter().map(|m| m.acceleration).collect();
    assert_eq!(accel, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
    assert_eq!(got[3].header.frame_id, "f3");
    assert_eq!(got[3].steering, -0.75);
}

//! `socialdrive replay`: the HVs of a bag replayed from its log (non-reactive), the AV driven by
//! the planner from the recorded start.

use socialdrive::policy_spec::PolicySpec;
use socialdrive::replay::{HvMode, replay_bag};
use socialdrive_bags::{BagReader, BagWriter, QosProfile, WriterOptions};
use socialdrive_msgs::msg::{VehicleState, VehicleStateArray};
use socialdrive_sim::SimConfig;
use socialdrive_sim::convert::time_from_secs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/golden/seed0")
}

fn states(bag: &Path) -> Vec<VehicleStateArray> {
    let r = BagReader::open(bag).unwrap();
    r.messages::<VehicleStateArray>("/simulator/vehicle_states").map(|m| m.unwrap().1).collect()
}

#[test]
fn log_replay_with_the_rule_based_av_reproduces_the_recorded_hv_positions_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("replayed");
    let spec = PolicySpec::load("rule", &SimConfig::default()).unwrap();
    let episodes = replay_bag(&golden(), HvMode::Log, SimConfig::default(), &spec, None, Some(&out)).unwrap();
    assert_eq!(episodes.len(), 1);
    let e = &episodes[0];
    let m = e.metrics.as_ref().expect("the episode ends within the log");
    assert_eq!((m.outcome, m.steps), ("arrived", 64), "as recorded");
    assert_eq!(e.collisions_with_log_hvs, 0);
    assert_eq!((e.substeps, e.logged_substeps), (192, 192));
    let (recorded, replayed) = (states(&golden()), states(&out));
    assert_eq!(recorded.len(), replayed.len());
    for (k, (a, b)) in recorded.iter().zip(&replayed).enumerate() {
        let hvs = |s: &VehicleStateArray| -> Vec<(u32, f64, f64)> {
            s.vehicles.iter().filter(|v| v.role == VehicleState::ROLE_HV).map(|v| (v.id, v.x, v.y)).collect()
        };
        assert_eq!(hvs(a), hvs(b), "HV positions at sub-step {k}");
        // The planner saw the same states, so the AV drove as it did: the whole message is equal.
        assert_eq!(a, b, "states at sub-step {k}");
    }
}

/// A bag from "elsewhere": only states, no provenance, no ground truth. The AV stands where the
/// golden bag starts it; one HV comes up behind it on its lane at 15 m/s and, following the log,
/// cannot brake.
fn rear_end_log(dir: &Path) -> PathBuf {
    let first = &states(&golden())[0];
    let av = first.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV).unwrap().clone();
    let bag = dir.join("rear_end");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    w.add_topic::<VehicleStateArray>("/simulator/vehicle_states", &QosProfile::reliable(10)).unwrap();
    let dt = SimConfig::default().dt();
    let (c, s) = (av.heading.cos(), av.heading.sin());
    for k in 0..90 {
        let t = k as f64 * dt;
        let back = 12.0 - 15.0 * t; // metres behind the AV's start, along its heading
        let hv = VehicleState {
            id: 7,
            role: VehicleState::ROLE_HV,
            x: av.x - back * c,
            y: av.y - back * s,
            vx: 15.0 * c,
            vy: 15.0 * s,
            heading: av.heading,
            speed: 15.0,
            length: av.length,
            width: av.width,
        };
        let mut vehicles = vec![hv];
        if k == 0 {
            vehicles.insert(0, av.clone());
        }
        let msg = VehicleStateArray {
            header: socialdrive_msgs::std_msgs::Header { stamp: time_from_secs(t), frame_id: "intersection".into() },
            vehicles,
        };
        w.write("/simulator/vehicle_states", (t * 1e9).round() as u64, &msg).unwrap();
    }
    w.finish().unwrap();
    bag
}

#[test]
fn a_collision_with_a_log_replayed_hv_is_reported_separately() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = rear_end_log(tmp.path());
    let spec = PolicySpec::load("rule", &SimConfig::default()).unwrap();
    let episodes = replay_bag(&bag, HvMode::Log, SimConfig::default(), &spec, None, None).unwrap();
    assert_eq!(episodes.len(), 1);
    let e = &episodes[0];
    assert_eq!(e.metrics.as_ref().map(|m| m.outcome), Some("collided"));
    assert_eq!(e.collisions_with_log_hvs, 1, "the HV could not react");

    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["replay", bag.to_str().unwrap()])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("(collision with a log-replayed HV)"), "{text}");
    assert!(text.contains("collisions with log-replayed HVs (which could not react): 1"), "{text}");
}

#[test]
fn replay_refuses_what_it_cannot_do_by_name() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_socialdrive")).args(args).stdin(Stdio::null()).output().unwrap()
    };
    let g = golden();
    let out = run(&["replay", g.to_str().unwrap(), "--hv", "sideways"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("sideways") && err.contains("log") && err.contains("reactive"), "{err}");
    // A bag without the states topic.
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("no_states");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    w.add_topic::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &QosProfile::reliable(10)).unwrap();
    w.finish().unwrap();
    let out = run(&["replay", bag.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no topic `/simulator/vehicle_states`") && !err.contains("panicked"), "{err}");
}

#[test]
fn reactive_replay_hands_the_hvs_back_to_their_models() {
    // The golden bag from its recorded start, HVs driven by their models: the very episode.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("reactive");
    let spec = PolicySpec::load("rule", &SimConfig::default()).unwrap();
    let episodes = replay_bag(&golden(), HvMode::Reactive, SimConfig::default(), &spec, None, Some(&out)).unwrap();
    assert_eq!(episodes[0].metrics.as_ref().map(|m| (m.outcome, m.steps)), Some(("arrived", 64)));
    assert_eq!(states(&golden()), states(&out), "the same episode, message for message");
    // The HV that rear-ends the AV when it follows the log brakes behind it once it can react.
    let bag = rear_end_log(tmp.path());
    let episodes = replay_bag(&bag, HvMode::Reactive, SimConfig::default(), &spec, None, None).unwrap();
    let e = &episodes[0];
    assert_eq!(e.metrics.as_ref().map(|m| m.outcome), Some("arrived"), "{e:?}");
    assert_eq!(e.collisions_with_log_hvs, 0);
}

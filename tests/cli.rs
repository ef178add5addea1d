//! The main job as a user runs it: `socialdrive run`.

use std::process::Command;

fn run_json(args: &[&str]) -> Vec<serde_json::Value> {
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive")).args(["run", "--json"]).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn run_prints_one_record_per_episode_and_a_summary() {
    let lines = run_json(&["--episodes", "4", "--seed", "10"]);
    assert_eq!(lines.len(), 5);
    for (k, rec) in lines[..4].iter().enumerate() {
        assert_eq!(rec["seed"], 10 + k as u64);
        let outcome = rec["outcome"].as_str().unwrap();
        assert!(["arrived", "collided", "timed_out"].contains(&outcome));
        // A 20 s episode holds at most 100 decisions at 5 Hz.
        let steps = rec["steps"].as_u64().unwrap();
        assert!((1..=100).contains(&steps), "{steps}");
        assert_eq!(rec["hv_collisions"], 0);
    }
    let summary = &lines[4];
    assert_eq!(summary["episodes"], 4);
    let rates: f64 =
        ["arrival_rate", "collision_rate", "timeout_rate"].iter().map(|k| summary[k].as_f64().unwrap()).sum();
    assert!((rates - 1.0).abs() < 1e-12);
    // The shipped policy drives by default, beside the rule-based AV on the same seeds.
    let rule = &summary["rule_based_same_seeds"];
    assert_eq!(rule["episodes"], 4);
    let alone = run_json(&["--episodes", "4", "--seed", "10", "--policy", "rule"]);
    assert_eq!(alone.len(), 5);
    assert!(alone[4].get("rule_based_same_seeds").is_none(), "no baseline beside the baseline");
    for k in ["arrival_rate", "collision_rate", "mean_return"] {
        assert_eq!(rule[k], alone[4][k], "{k}: the baseline is the rule-based run on the same seeds");
    }
}

#[test]
fn runs_are_reproducible_and_parameters_change_them() {
    let a = run_json(&["--episodes", "3"]);
    let b = run_json(&["--episodes", "3"]);
    assert_eq!(a, b);
    // Coordination tendency φ = π/4 changes the returns but not the driving (the shipped
    // policy was trained for one φ; the simulator only scores with another).
    let c = run_json(&["--episodes", "3", "-p", "reward.phi:=0.7853981633974483"]);
    assert_ne!(a[0]["episode_return"], c[0]["episode_return"]);
    assert_eq!(a[0]["steps"], c[0]["steps"]);
}

/// A bag of `/simulator/vehicle_states` with 3 messages; message 1 has its stamp `stamp_ns`
/// [ns] and vehicle 0 at `x` [m] (the others: stamp k s, x = k m).
fn states_bag(dir: &std::path::Path, stamp_ns: u32, x: f64) {
    use socialdrive_msgs::builtin_interfaces::Time;
    use socialdrive_msgs::msg::{VehicleState, VehicleStateArray};
    use socialdrive_msgs::std_msgs::Header;
    let mut w = socialdrive_bags::BagWriter::create(dir, Default::default()).unwrap();
    let topic = "/simulator/vehicle_states";
    w.add_topic::<VehicleStateArray>(topic, &socialdrive_bags::QosProfile::reliable(5)).unwrap();
    for k in 0..3u32 {
        let (nanosec, x) = if k == 1 { (stamp_ns, x) } else { (0, f64::from(k)) };
        let msg = VehicleStateArray {
            header: Header { stamp: Time { sec: k as i32, nanosec }, frame_id: "map".into() },
            vehicles: vec![VehicleState { id: 0, x, ..Default::default() }],
        };
        w.write(topic, 1_000 + u64::from(k), &msg).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn bag_diff_leaves_stamps_out_of_the_largest_deviation_unless_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    states_bag(&a, 0, 1.0);
    // 0.93 s later and 2 cm further: the stamp's nanosec deviates by 9.3e8, x by 0.02 m.
    states_bag(&b, 930_000_000, 1.02);
    let diff = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
            .args(["bag", "diff", "--json", a.to_str().unwrap(), b.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "they differ: {}", String::from_utf8_lossy(&out.stderr));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        doc["topics"][0].clone()
    };
    let t = diff(&[]);
    assert_eq!(t["largest_deviation"]["field"], "vehicles[].x", "{t}");
    assert!((t["largest_deviation"]["max_deviation"].as_f64().unwrap() - 0.02).abs() < 1e-12, "{t}");
    // The stamp is still compared: it is the first difference (header comes before vehicles).
    assert_eq!(t["first_difference"]["field"], "header.stamp.nanosec", "{t}");
    let t = diff(&["--include-stamps"]);
    assert_eq!(t["largest_deviation"]["field"], "header.stamp.nanosec", "{t}");
    assert_eq!(t["largest_deviation"]["max_deviation"], 9.3e8, "{t}");
}

//! The shipped params file and the rejection of bad parameters, as a user meets them.

use socialdrive_sim::SimConfig;
use std::process::Command;

fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

#[test]
fn shipped_sim_params_equal_the_built_in_defaults() {
    let loaded: SimConfig = socialdrive_params::load(&[repo("config/sim.yaml")], &[], "/simulator").unwrap();
    assert_eq!(loaded, SimConfig::default());
}

/// Runs `socialdrive run` with the given parameter overrides and returns (success, stderr).
fn run_with(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["run", "--episodes", "1"])
        .args(args)
        .output()
        .expect("the binary runs");
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn bad_values_are_rejected_naming_the_key_and_the_allowed_range() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["-p", "styles.moderate.time_headway:=-1.5"], &["styles.moderate.time_headway", "-1.5", "> 0", "[s]"]),
        (&["-p", "reward.phi:=2.0"], &["reward.phi", "= 2", "[0, 1.5707963267948966]", "[rad]"]),
        (&["-p", "sim_rate_hz:=0"], &["sim_rate_hz", "= 0", "> 0", "[Hz]"]),
        (&["-p", "policy_rate_hz:=4"], &["policy_rate_hz", "whole multiple"]),
        (&["-p", "traffic.arrival_rat:=1"], &["traffic.arrival_rat", "unknown field", "arrival_rate"]),
        (&["-p", "av.target_speeds:=[9.0, 4.5]"], &["av.target_speeds", "ascending"]),
        (&["-p", "seed:=minus one"], &["seed"]),
    ];
    for (args, expected) in cases {
        let (ok, stderr) = run_with(args);
        assert!(!ok, "{args:?} was accepted");
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
        for e in *expected {
            assert!(stderr.contains(e), "{args:?}: `{e}` missing from:\n{stderr}");
        }
    }
}

#[test]
fn a_bad_params_file_names_the_file_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("broken.yaml");
    std::fs::write(&f, "/**:\n  ros__parameters:\n    layout: {lane_width: 4.0\n").unwrap();
    let (ok, stderr) = run_with(&["--params-file", f.to_str().unwrap()]);
    assert!(!ok);
    assert!(stderr.contains("broken.yaml") && stderr.contains("line"), "{stderr}");
    let missing = dir.path().join("nope.yaml");
    let (ok, stderr) = run_with(&["--params-file", missing.to_str().unwrap()]);
    assert!(!ok && stderr.contains("nope.yaml"), "{stderr}");
}

#[test]
fn shipped_node_params_equal_the_built_in_defaults() {
    use socialdrive_ros::params::load_node_params;
    let files = [repo("config/sim.yaml"), repo("config/simulator.yaml"), repo("config/planner.yaml")];
    let (sim, scenario) = load_node_params::<socialdrive_ros::SimNodeConfig>(&files, &[], "/simulator").unwrap();
    assert_eq!(sim.node, socialdrive_ros::SimNodeConfig::default());
    assert!(!sim.use_sim_time);
    assert_eq!(scenario, SimConfig::default());
    let (planner, _) = load_node_params::<socialdrive_ros::PlannerNodeConfig>(&files, &[], "/planner").unwrap();
    assert_eq!(planner.node, socialdrive_ros::PlannerNodeConfig::default());
}

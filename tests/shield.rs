//! The shield (`eval --shield`, `train --shield`): in front of always-SPEED_UP, which crashes
//! in about a third of the episodes, it closes the actions that would meet an HV in a conflict
//! zone or tailgate one ahead, and the AV arrives without crashing; every narrowed decision is
//! counted. What has no policy to shield is refused by name.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
}

fn summary(args: &[&str]) -> serde_json::Value {
    let out = bin().args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()["summary"].clone()
}

#[test]
fn the_shield_keeps_always_speed_up_from_crashing_on_the_same_seeds() {
    let base = ["eval", "--policy", "speed-up", "--episodes", "40", "--seed", "2199023255552", "--json"];
    let bare = summary(&base);
    let shielded = summary(&[&base[..], &["--shield"]].concat());
    let count = |s: &serde_json::Value, k: &str| s[k]["count"].as_u64().unwrap();
    assert!(count(&bare, "collision") >= 5, "unshielded: {}", bare["collision"]);
    assert_eq!(count(&shielded, "collision"), 0, "shielded: {}", shielded["collision"]);
    assert!(count(&shielded, "success") >= 34, "the shield lets it through: {}", shielded["success"]);
    assert_eq!(bare["shield_interventions"], 0);
    let narrowed = shielded["shield_interventions"].as_u64().unwrap();
    assert!(narrowed > 0 && narrowed < shielded["decisions"].as_u64().unwrap(), "{narrowed}");
    // Narrowed decisions slow down: the only share that is not SPEED_UP.
    assert!(shielded["action_share"][0].as_f64().unwrap() > 0.0);
}

#[test]
fn the_shield_is_refused_where_there_is_no_policy_to_put_it_in_front_of() {
    let out = bin().args(["eval", "--policy", "rule", "--shield", "--episodes", "1"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--shield") && err.contains("rule-based AV"), "{err}");
    let out =
        bin().args(["eval", "--policy", "speed-up", "--shield", "--over-dds", "--episodes", "1"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--shield: not with --over-dds"));
}

//! The shield (`eval --shield`, `train --shield`): in front of always-SPEED_UP, which crashes
//! in about a third of the episodes, it closes the actions that would meet an HV in a conflict
//! zone or tailgate one ahead, and the AV arrives without crashing; every narrowed decision is
//! counted. What has no policy to shield is refused by name. A policy with a shield head
//! (`train --shield-teacher`) drives without the shield, its head closing actions instead.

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

/// A policy file whose shield head closes SPEED_UP everywhere (odds e^10 of CRUISE being open,
/// e^−10 of SPEED_UP) and whose actor would otherwise choose it.
fn policy_with_a_closing_head(dir: &std::path::Path) -> std::path::PathBuf {
    use candle_core::{Device, Tensor};
    use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet, PriorsKind};
    let config = PolicyConfig { priors: PriorsKind::None, advisor: false, learned_shield: true, ..Default::default() };
    let net = PolicyNet::init(&config, 1, &Device::Cpu).unwrap();
    net.set_action_bias([0.0, 0.0, 5.0]).unwrap();
    let set = |name: &str, t: Tensor| net.vars[name].set(&t).unwrap();
    let h = config.hidden_size;
    set("shield.out.weight", Tensor::zeros((3, h), candle_core::DType::F32, &Device::Cpu).unwrap());
    set("shield.out.bias", Tensor::new(&[10.0f32, 10.0, -10.0], &Device::Cpu).unwrap());
    let path = dir.join("policy.safetensors");
    PolicyFile { net, version: 1, dpl_weights: None, reward: None }.save(&path).unwrap();
    path
}

#[test]
fn a_shield_head_closes_what_it_predicts_closed_without_the_shield_and_counts_it() {
    let dir = std::env::temp_dir().join(format!("sd-shield-head-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = policy_with_a_closing_head(&dir);
    let base = ["eval", "--policy", path.to_str().unwrap(), "--episodes", "3", "--seed", "2199023255552", "--json"];
    let s = summary(&base);
    let decisions = s["decisions"].as_u64().unwrap();
    assert!(decisions > 0);
    assert_eq!(s["shield_interventions"].as_u64().unwrap(), decisions, "every decision narrowed by the head");
    assert_eq!(s["action_share"][2].as_f64().unwrap(), 0.0, "SPEED_UP never taken: {}", s["action_share"]);
    // At odds of 1 − 10^-5 asked, CRUISE (e^10 ≈ 1 − 4.5·10^-5) closes too: only SLOW_DOWN.
    let strict = summary(&[&base[..], &["--learned-shield-open", "0.99999"]].concat());
    assert_eq!(strict["action_share"][0].as_f64().unwrap(), 1.0, "{}", strict["action_share"]);
    for (args, want) in [
        (vec!["--learned-shield-open", "1.5"], "--learned-shield-open 1.5: must be in (0, 1)"),
        (vec!["--learned-shield-open", "0"], "must be in (0, 1)"),
    ] {
        let out = bin().args(base).args(&args).output().unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains(want), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let out = bin()
        .args(["eval", "--policy", "speed-up", "--learned-shield-open", "0.7", "--episodes", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("has no shield head"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_shield_teacher_is_refused_for_dqn_and_beside_the_shield() {
    let out = bin().args(["train", "--algo", "dqn", "--shield-teacher", "-o", "/nonexistent/x"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--shield-teacher") && err.contains("DQN"), "{err}");
    let out = bin().args(["train", "--shield", "--shield-teacher", "-o", "/nonexistent/x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}

#[test]
fn a_policy_trained_behind_the_shield_drives_without_it_on_request() {
    let lzc = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/results/learning/lZc/policy.safetensors");
    let base = ["eval", "--policy", lzc, "--episodes", "4", "--seed", "2199023255552", "--json"];
    let behind = summary(&base);
    let without = summary(&[&base[..], &["--no-shield"]].concat());
    assert!(behind["shield_interventions"].as_u64().unwrap() > 0, "its file puts the shield in front");
    assert_eq!(without["shield_interventions"], 0, "nothing narrowed without it");
    assert_ne!(behind["action_share"], without["action_share"]);
}

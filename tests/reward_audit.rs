//! The reward ranks driving as a driver would: the committed audit
//! (`docs/results/reward_audit.json`, written by `socialdrive reward-audit --json` on 500
//! validation seeds) has the rule-based AV out-earn always-SPEED_UP at every φ ≤ π/4 with a
//! paired interval above 0, and it was made with today's reward. A short live audit checks the
//! command's arithmetic, and its bad inputs are refused by name.

use std::path::Path;
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
}

fn committed() -> serde_json::Value {
    let path = repo().join("docs/results/reward_audit.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[test]
fn the_committed_audit_has_the_safe_control_out_earn_crashing_at_every_phi_up_to_pi_over_4() {
    let a = committed();
    let comparisons = a["comparisons"].as_array().unwrap();
    assert_eq!(comparisons.len(), 7, "one per φ of the sweep");
    let mut checked = 0;
    for c in comparisons {
        let phi = c["phi"].as_f64().unwrap();
        let d = &c["safe_minus_reckless"];
        let low = d["mean"].as_f64().unwrap() - d["ci95"].as_f64().unwrap();
        if phi <= std::f64::consts::FRAC_PI_4 + 1e-12 {
            checked += 1;
            assert!(low > 0.0, "φ = {phi}: rule − speed-up = {d} (interval must exclude 0)");
        }
    }
    assert_eq!(checked, 4, "φ = 0, π/12, π/6, π/4");
    assert_eq!(a["passes"], true);
    assert!(a["episodes"].as_u64().unwrap() >= 500, "at least 500 seeds");
    assert_eq!(a["first_seed"].as_u64().unwrap(), 1 << 41, "the validation block");
    // Made with the reward the simulator has now (φ aside: every φ is scored).
    let mut now = serde_json::to_value(socialdrive_sim::reward::RewardConfig::default()).unwrap();
    let mut then = a["reward"].clone();
    now["phi"] = serde_json::Value::Null;
    then["phi"] = serde_json::Value::Null;
    assert_eq!(then, now, "the audit is of another reward: run it again (README, Reward audit)");
    // The crashing policy does crash, the safe one does not.
    let p = |name: &str| a["policies"].as_array().unwrap().iter().find(|p| p["policy"] == name).unwrap().clone();
    assert!(p("speed-up")["collision"]["rate"].as_f64().unwrap() > 0.1);
    assert_eq!(p("rule")["collision"]["rate"].as_f64().unwrap(), 0.0);
}

#[test]
fn a_short_audit_forms_r_global_from_r_e_and_r_c_for_each_phi() {
    let out = bin().args(["reward-audit", "--episodes", "3", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let a: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = a["policies"].as_array().unwrap().iter().map(|p| p["policy"].as_str().unwrap()).collect();
    assert_eq!(names, ["slow-down", "cruise", "speed-up", "rule", "advisor"]);
    for p in a["policies"].as_array().unwrap() {
        let (e, c) = (p["return_ego"]["mean"].as_f64().unwrap(), p["return_coord"]["mean"].as_f64().unwrap());
        for r in p["by_phi"].as_array().unwrap() {
            let phi = r["phi"].as_f64().unwrap();
            let g = r["return_global"]["mean"].as_f64().unwrap();
            assert!((g - (phi.cos() * e + phi.sin() * c)).abs() < 1e-9, "{}: φ {phi}", p["policy"]);
        }
    }
}

#[test]
fn a_fixed_policy_takes_its_one_action_and_eval_reports_the_action_shares() {
    let out = bin().args(["eval", "--policy", "speed-up", "--episodes", "2", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["summary"]["action_share"], serde_json::json!([0.0, 0.0, 1.0]));
    let out = bin().args(["eval", "--policy", "rule", "--episodes", "2", "--json", "--sample"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(e["sampled_summary"]["episodes"] == 2, "a sampled evaluation beside the greedy one: {e}");
}

#[test]
fn an_audit_policy_that_does_not_exist_is_refused_by_name() {
    let out = bin().args(["reward-audit", "--episodes", "2", "--policy", "no/such.safetensors"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such.safetensors") && err.contains("speed-up"), "{err}");
}

#[test]
fn eval_of_a_policy_file_without_its_phi_says_which_phi_it_scores_with() {
    // The shipped policy was written before files stored their reward.
    let out = bin()
        .args(["eval", "--policy", "models/policy/pa-ppo/policy.safetensors", "--episodes", "1", "--json"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("does not say which φ"), "{err}");
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(e["phi"], 0.0);
}

//! `socialdrive score` as a user runs it: the golden bag scored with the policy that made it,
//! a policy against itself (zero differences, exit 0) and against a worse one (named, exit 1),
//! JUnit with one case per scenario, a log replay that the log cannot carry reported per
//! scenario, and bad input refused by name.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn socialdrive(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)))
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/golden/seed0")
}

/// A rule-based rollout of `episodes` episodes from seed 3.
fn rollout(dir: &Path, episodes: u32) -> PathBuf {
    let bag = dir.join("rollout");
    let out =
        socialdrive(&["rollout", "--seed", "3", "--episodes", &episodes.to_string(), "-o", bag.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    bag
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn the_golden_bag_scored_with_the_policy_that_made_it_follows_its_log_and_the_readme_formula() {
    let out = socialdrive(&["score", golden().to_str().unwrap(), "--policy", "rule", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    let scenarios = doc["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 1);
    let s = &scenarios[0];
    assert_eq!(s["outcome"], "arrived", "as recorded");
    assert_eq!((s["collision"].as_bool(), s["at_fault_collision"].as_bool()), (Some(false), Some(false)));
    // The rule-based AV drives as it did when recorded: the same path, the HVs where the log has them.
    assert_eq!(f(&s["progress"]), f(&s["logged_progress"]));
    assert!(f(&s["progress"]) > 20.0, "{s}");
    assert_eq!(f(&s["progress_ratio"]), 1.0);
    assert_eq!(f(&s["log_divergence"]), 0.0);
    assert_eq!(s["diverged"], false);
    // 64 policy steps of 3 sub-steps at 15 Hz; the last sub-step ends the episode.
    assert!((f(&s["travel_time"]) - 64.0 * 3.0 / 15.0).abs() < 0.1, "{s}");
    assert!(s["return_global"].is_f64() && s["return_ego"].is_f64() && s["return_coord"].is_f64());
    // The score is the README's formula of the parts the JSON reports.
    let ttc_ok = f(&s["time_below_ttc_bound"]) == 0.0;
    let comfortable = s["comfort"]["comfortable"].as_bool().unwrap();
    let expected =
        (5.0 * f(&s["progress_ratio"]) + 5.0 * f64::from(u8::from(ttc_ok)) + 2.0 * f64::from(u8::from(comfortable)))
            / 12.0;
    assert!((f(&s["score"]) - expected).abs() < 1e-12, "{s}");
    assert_eq!(f(&doc["summary"]["score"]["mean"]), f(&s["score"]));
    assert_eq!(doc["comparison"], Value::Null);
}

#[test]
fn a_policy_against_itself_has_zero_paired_differences_exits_0_and_writes_one_junit_case_per_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = rollout(tmp.path(), 3);
    let xml = tmp.path().join("score.xml");
    let out = socialdrive(&[
        "score",
        bag.to_str().unwrap(),
        "--policy",
        "rule",
        "--against",
        "rule",
        "--json",
        "--junit",
        xml.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    let c = &doc["comparison"];
    assert_eq!(c["regressed"], false);
    assert_eq!(f(&c["score_drop"]), 0.0);
    assert_eq!(c["worse"].as_array().unwrap().len(), 0);
    let paired = c["paired"].as_array().unwrap();
    assert!(paired.iter().any(|p| p["metric"] == "score") && paired.len() > 10);
    for p in paired {
        let d = &p["difference"];
        if d["n"].as_u64().unwrap() > 0 {
            assert_eq!(f(&d["mean"]), 0.0, "{p}");
        }
    }
    assert_eq!(doc["scenarios"], doc["baseline_scenarios"]);
    let text = std::fs::read_to_string(&xml).unwrap();
    let xml = roxmltree::Document::parse(&text).expect("JUnit parses as XML");
    let cases: Vec<_> = xml.descendants().filter(|n| n.has_tag_name("testcase")).collect();
    assert_eq!(cases.len(), 3, "one case per scenario");
    let names: Vec<_> = cases.iter().map(|c| c.attribute("name").unwrap().to_owned()).collect();
    assert_eq!(names, (0..3).map(|k| format!("{}#{k}", bag.display())).collect::<Vec<_>>());
    let scenarios = doc["scenarios"].as_array().unwrap();
    let failing = |s: &Value| s["at_fault_collision"] == true || s["diverged"] == true;
    for (case, s) in cases.iter().zip(scenarios) {
        assert_eq!(case.children().any(|n| n.has_tag_name("failure")), failing(s), "{s}");
    }
}

#[test]
fn a_worse_policy_is_named_scenario_by_scenario_and_fails_the_comparison() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = rollout(tmp.path(), 2);
    let args = |max_drop: &str| {
        vec![
            "score".to_owned(),
            bag.display().to_string(),
            "--policy".to_owned(),
            "slow-down".to_owned(),
            "--against".to_owned(),
            "rule".to_owned(),
            "--max-drop".to_owned(),
            max_drop.to_owned(),
        ]
    };
    let run = |extra: &[&str], max_drop: &str| {
        let mut a = args(max_drop);
        a.extend(extra.iter().map(|s| s.to_string()));
        socialdrive(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let out = run(&["--json"], "0.02");
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    let c = &doc["comparison"];
    assert_eq!(c["regressed"], true);
    // Always braking, the AV stops after a few metres: no progress, score 0, every scenario
    // worse. A logged HV that followed the recorded AV, and cannot react, then runs into the
    // standing AV from behind: a collision, but not the AV's fault.
    for s in doc["scenarios"].as_array().unwrap() {
        assert!(f(&s["progress"]) < 10.0 && f(&s["progress_ratio"]) <= 0.2, "{s}");
        assert_eq!(f(&s["score"]), 0.0);
        assert_eq!(
            (s["outcome"].as_str(), s["collision_kind"].as_str(), s["at_fault_collision"].as_bool()),
            (Some("collided"), Some("stopped_av"), Some(false)),
            "{s}"
        );
    }
    let worse = c["worse"].as_array().unwrap();
    assert_eq!(worse.len(), 2);
    let base_mean = f(&c["baseline"]["score"]["mean"]);
    assert!((f(&c["score_drop"]) - base_mean).abs() < 1e-12 && base_mean > 0.02);
    let drops: Vec<f64> = worse.iter().map(|w| f(&w["baseline_score"]) - f(&w["score"])).collect();
    assert!(drops.windows(2).all(|d| d[0] >= d[1]), "largest fall first: {drops:?}");
    let paired_score = c["paired"].as_array().unwrap().iter().find(|p| p["metric"] == "score").unwrap();
    assert!((f(&paired_score["difference"]["mean"]) + base_mean).abs() < 1e-12);
    // The text names the worse scenarios first; a loose enough limit passes.
    let text = run(&[], "0.02");
    let stdout = String::from_utf8_lossy(&text.stdout);
    let worse_at = stdout.find("got worse").expect("names the worse scenarios");
    assert!(worse_at < stdout.find("paired differences").unwrap(), "{stdout}");
    assert!(stdout.contains(&format!("{}#0", bag.display())) && stdout.contains("REGRESSION"), "{stdout}");
    assert_eq!(run(&[], "1").status.code(), Some(0));
}

#[test]
fn a_log_that_ends_before_the_episode_is_reported_per_scenario() {
    use socialdrive_bags::{BagReader, BagWriter, QosProfile, WriterOptions};
    use socialdrive_msgs::msg::VehicleStateArray;
    // The golden bag's states cut after 90 of its 192 sub-steps, without its provenance (the
    // golden bag's parameters are the defaults, which `score` then uses).
    let tmp = tempfile::tempdir().unwrap();
    let cut = tmp.path().join("cut");
    let reader = BagReader::open(golden()).unwrap();
    let mut w = BagWriter::create(&cut, WriterOptions::default()).unwrap();
    w.add_topic::<VehicleStateArray>("/simulator/vehicle_states", &QosProfile::reliable(10)).unwrap();
    for m in reader.messages::<VehicleStateArray>("/simulator/vehicle_states").take(90) {
        let (t, states) = m.unwrap();
        w.write("/simulator/vehicle_states", t, &states).unwrap();
    }
    w.finish().unwrap();
    let out = socialdrive(&["score", cut.to_str().unwrap(), "--policy", "rule", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    let s = &doc["scenarios"][0];
    assert_eq!((s["outcome"].as_str(), s["diverged"].as_bool()), (Some("cut"), Some(true)), "{s}");
    assert!(s["return_global"].is_null() && s["travel_time"].is_null(), "{s}");
    assert_eq!(f(&s["log_divergence"]), 0.0, "the HVs are where the log has them while it lasts");
    assert_eq!(doc["summary"]["diverged"], serde_json::json!([format!("{}#0", cut.display())]));
}

#[test]
fn reactive_hvs_score_and_say_nothing_of_log_divergence() {
    let out = socialdrive(&["score", golden().to_str().unwrap(), "--policy", "rule", "--hv", "reactive", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let s = &json(&out)["scenarios"][0];
    assert_eq!((s["log_divergence"].is_null(), s["diverged"].as_bool()), (true, Some(false)), "{s}");
    assert!(f(&s["progress"]) > 0.0 && f(&s["score"]) >= 0.0 && f(&s["score"]) <= 1.0, "{s}");
}

#[test]
fn bad_input_is_refused_by_name_without_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let g = golden();
    let g = g.to_str().unwrap();
    let refused = |out: Output, needles: &[&str]| {
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles {
            assert!(err.contains(n), "the error does not say `{n}`:\n{err}");
        }
    };
    let not_a_bag = tmp.path().join("notes.txt");
    std::fs::write(&not_a_bag, "not a bag\n").unwrap();
    refused(socialdrive(&["score", not_a_bag.to_str().unwrap(), "--policy", "rule"]), &["notes.txt", "as a bag"]);
    refused(
        socialdrive(&["score", g, "--policy", "/nonexistent/policy.safetensors"]),
        &["--policy", "/nonexistent/policy.safetensors"],
    );
    refused(
        socialdrive(&["score", g, "--policy", "rule", "--against", "/nonexistent/q.safetensors"]),
        &["--against", "/nonexistent/q.safetensors"],
    );
    refused(socialdrive(&["score", g, "--policy", "rule", "--max-drop=-0.1"]), &["--max-drop", "-0.1", "≥ 0"]);
    refused(socialdrive(&["score", g, "--policy", "rule", "--max-drop", "NaN"]), &["--max-drop", "NaN"]);
    // A bag without provenance and without the states a scenario is rebuilt from.
    let plain = tmp.path().join("plain");
    let mut w = socialdrive_bags::BagWriter::create(&plain, Default::default()).unwrap();
    w.add_topic::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &Default::default()).unwrap();
    w.finish().unwrap();
    refused(
        socialdrive(&["score", plain.to_str().unwrap(), "--policy", "rule"]),
        &["plain", "/simulator/vehicle_states", "VehicleStateArray"],
    );
}

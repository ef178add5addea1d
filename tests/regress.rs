//! `socialdrive regress` and `socialdrive bag diff` as a user's CI runs them: bags remade from
//! their own metadata, a deliberately changed parameter caught and named, JUnit XML, `--update`.

use socialdrive::regress::{RegressOptions, regress};
use socialdrive_bags::{BagReader, Provenance};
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

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/golden/seed0")
}

/// A copy of the golden bag whose recorded parameters say φ = π/12 where the messages were
/// made with φ = 0: the bag no longer matches what it says made it.
fn bag_with_a_changed_parameter(dir: &Path) -> PathBuf {
    let bag = dir.join("changed");
    std::fs::create_dir(&bag).unwrap();
    for f in ["seed0_0.mcap", "metadata.yaml"] {
        std::fs::copy(golden().join(f), bag.join(f)).unwrap();
    }
    // The file keeps its name: metadata.yaml lists `seed0_0.mcap`.
    let meta = bag.join("metadata.yaml");
    let text = std::fs::read_to_string(&meta).unwrap();
    assert_eq!(text.matches("phi: 0.0\n").count(), 1, "one φ in the recorded parameters");
    std::fs::write(&meta, text.replace("phi: 0.0\n", "phi: 0.2617993877991494\n")).unwrap();
    bag
}

#[test]
fn a_rollout_records_how_to_remake_it_and_its_remake_equals_it() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("two");
    let out = socialdrive(&[
        "rollout",
        "--seed",
        "5",
        "--episodes",
        "2",
        "-p",
        "traffic.arrival_rate:=1.2",
        "-o",
        bag.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let reader = BagReader::open(&bag).unwrap();
    let p = Provenance::from_custom_data(reader.custom_data()).unwrap();
    assert_eq!((p.command.as_str(), p.seed, p.episodes, p.policy.as_deref()), ("rollout", 5, 2, Some("rule")));
    assert_eq!(p.version, env!("CARGO_PKG_VERSION"));
    let config: socialdrive_sim::SimConfig =
        socialdrive_params::from_yaml_str(&p.params, "custom_data", "/simulator").unwrap();
    assert_eq!(config.traffic.arrival_rate, 1.2, "the override is in the recorded parameters");
    assert_eq!(config.seed, 5);
    // `bag info` shows it.
    let info = stdout(&socialdrive(&["bag", "info", bag.to_str().unwrap()]));
    assert!(info.contains("Custom data:") && info.contains("  socialdrive.seed: 5"), "{info}");
    assert!(info.contains("arrival_rate: 1.2"), "{info}");
    // Remade from its own metadata, it equals itself, topic by topic.
    let report = regress(&bag, &RegressOptions::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
    assert_eq!(report.outcomes_golden.len(), 2);
    assert_eq!(report.outcomes_golden, report.outcomes_remade);
}

#[test]
fn a_changed_parameter_fails_regress_naming_the_topic_the_field_and_the_first_stamp() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = bag_with_a_changed_parameter(tmp.path());
    let report = regress(&bag, &RegressOptions::default()).unwrap();
    assert!(!report.passed());
    // φ only weighs the rewards: the driving, and so every other topic, is unchanged.
    let differing: Vec<&str> = report.diff.differing().map(|t| t.topic.as_str()).collect();
    assert_eq!(differing, ["/simulator/step"]);
    let step = report.diff.topics.iter().find(|t| t.topic == "/simulator/step").unwrap();
    let d = step.first_difference.as_ref().unwrap();
    assert_eq!((d.index, d.field.as_str()), (0, "phi"), "{d:?}");
    assert_eq!(d.stamp_ns, Some(200_000_000), "the first step ends at 0.2 s");
    assert_eq!((d.a.as_str(), d.b.as_str()), ("0.0", "0.2617993877991494"));
    let phi = step.fields.iter().find(|f| f.field == "phi").unwrap();
    assert_eq!(phi.max_deviation, 0.2617993877991494);
    assert_eq!(report.outcomes_golden, report.outcomes_remade, "the episode ends the same");

    // The command: exit 1, a table naming it, JUnit XML for CI.
    let junit = tmp.path().join("regress.xml");
    let out = socialdrive(&["regress", bag.to_str().unwrap(), "--junit", junit.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let table = stdout(&out);
    assert!(table.contains("REGRESSION"), "{table}");
    assert!(
        table.contains("/simulator/step") && table.contains("stamp 0.200000000 s): phi: 0.0 vs 0.2617993877991494"),
        "{table}"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).expect("JUnit output parses as XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    assert_eq!(root.attribute("tests"), Some("10"), "9 topics and the outcomes");
    assert_eq!(root.attribute("failures"), Some("1"));
    let failed: Vec<_> = root
        .descendants()
        .filter(|n| n.has_tag_name("testcase") && n.children().any(|c| c.has_tag_name("failure")))
        .collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0].attribute("name"), Some("/simulator/step"));
    let message = failed[0].children().find(|c| c.has_tag_name("failure")).unwrap().attribute("message").unwrap();
    assert!(message.contains("phi") && message.contains("0.200000000"), "{message}");

    // Within a tolerance on φ, it passes; --json says so.
    let out = socialdrive(&[
        "regress",
        bag.to_str().unwrap(),
        "--tolerance",
        "phi=0.3",
        "--tolerance",
        "r_global=100",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}\n{}", stdout(&out), String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(json["passed"], true);
}

#[test]
fn update_re_records_the_bag_and_it_then_passes() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = bag_with_a_changed_parameter(tmp.path());
    let out = socialdrive(&["regress", "--update", bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout(&out).contains("phi: 0.0 vs 0.2617993877991494"),
        "the summary says what changed:\n{}",
        stdout(&out)
    );
    // The new bag is in the old one's place, named after its directory, and is its own remake.
    assert!(bag.join("changed_0.mcap").is_file());
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers, ["changed"], "no temporary folder left behind");
    let report = regress(&bag, &RegressOptions::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
}

#[test]
fn bag_diff_of_a_bag_with_itself_is_empty_and_of_two_bags_names_the_difference() {
    let g = golden();
    let out = socialdrive(&["bag", "diff", g.to_str().unwrap(), g.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    let table = stdout(&out);
    assert_eq!(table.lines().count(), 10, "a header and 9 topics (the scene topics included):\n{table}");
    assert!(table.lines().skip(1).all(|l| l.ends_with("same")), "{table}");

    let tmp = tempfile::tempdir().unwrap();
    let other = tmp.path().join("seed1");
    assert!(socialdrive(&["rollout", "--seed", "1", "-o", other.to_str().unwrap()]).status.success());
    let out = socialdrive(&[
        "bag",
        "diff",
        g.to_str().unwrap(),
        other.to_str().unwrap(),
        "--topics",
        "/simulator/vehicle_states",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let topics = json["topics"].as_array().unwrap();
    assert_eq!(topics.len(), 1);
    assert_eq!(topics[0]["topic"], "/simulator/vehicle_states");
    assert_eq!(topics[0]["first_difference"]["index"], 0, "another seed differs from the first states on");
}

#[test]
fn bad_inputs_are_refused_by_name() {
    let g = golden();
    let tmp = tempfile::tempdir().unwrap();
    let refused = |out: Output, needles: &[&str]| {
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles {
            assert!(err.contains(n), "the error does not say `{n}`:\n{err}");
        }
    };
    refused(
        socialdrive(&["bag", "diff", g.to_str().unwrap(), g.to_str().unwrap(), "--tolerance", "x=fast"]),
        &["x=fast", "not a number"],
    );
    refused(socialdrive(&["regress", "/nonexistent/bag"]), &["/nonexistent/bag"]);
    // A bag that does not say how it was made.
    let plain = tmp.path().join("plain");
    let mut w = socialdrive_bags::BagWriter::create(&plain, Default::default()).unwrap();
    w.add_topic::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &Default::default()).unwrap();
    w.finish().unwrap();
    refused(
        socialdrive(&["regress", plain.to_str().unwrap()]),
        &["socialdrive.version", "does not say how it was made"],
    );
    // A bag with recorded parameters that are not valid.
    let bad = bag_with_a_changed_parameter(tmp.path());
    let meta = bad.join("metadata.yaml");
    let text = std::fs::read_to_string(&meta).unwrap().replace("phi: 0.2617993877991494\n", "phi: 9.0\n");
    std::fs::write(&meta, text).unwrap();
    refused(socialdrive(&["regress", bad.to_str().unwrap()]), &["reward.phi", "socialdrive.params"]);
}

#[test]
fn a_learned_policy_bag_is_remade_with_its_weights_and_replaced_weights_are_caught() {
    let tmp = tempfile::tempdir().unwrap();
    let dpl = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/dpl/dpl.safetensors");
    let weights = tmp.path().join("mine.safetensors");
    let init = |seed: &str, out: &Path| {
        let o = socialdrive(&[
            "policy",
            "init",
            "--seed",
            seed,
            "--dpl-weights",
            dpl.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    init("0", &weights);
    let bag = tmp.path().join("learned");
    let o = socialdrive(&[
        "rollout",
        "--policy",
        weights.to_str().unwrap(),
        "--dpl-weights",
        dpl.to_str().unwrap(),
        "-o",
        bag.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = Provenance::from_custom_data(BagReader::open(&bag).unwrap().custom_data()).unwrap();
    assert_eq!(p.policy_sha256.as_deref().map(str::len), Some(64));
    assert_eq!(p.dpl_sha256.as_deref().map(str::len), Some(64));
    assert_eq!((p.policy_version, p.action_selection.as_deref()), (Some(0), Some("greedy")));
    let report = regress(&bag, &RegressOptions::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
    assert!(report.diff.topics.iter().any(|t| t.topic == "/dpl/latents" && t.count_a > 0), "the DPL node's topic too");
    assert!(report.notes.is_empty(), "{:?}", report.notes);

    // Another planner on the same scenario (the user's changed policy): a regression, exit 1.
    let o = socialdrive(&["regress", bag.to_str().unwrap(), "--policy", "rule"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));

    // The weights file replaced under the same name: a note with both hashes, and the actions differ.
    let other = tmp.path().join("other.safetensors");
    init("1", &other);
    std::fs::rename(&other, &weights).unwrap();
    let report = regress(&bag, &RegressOptions::default()).unwrap();
    assert!(!report.passed());
    assert_eq!(report.notes.len(), 1, "{:?}", report.notes);
    assert!(report.notes[0].contains(p.policy_sha256.as_deref().unwrap()) && report.notes[0].contains("changed"));
    let action = report.diff.topics.iter().find(|t| t.topic == "/planner/action").unwrap();
    assert_eq!(action.first_difference.as_ref().unwrap().index, 0, "from the first decision on");
}

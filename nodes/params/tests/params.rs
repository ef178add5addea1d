//! Behaviour tests for the params loader, on a small config shaped like the nodes' ones.

use std::io::Write;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use socialdrive_params::{
    NO_FILES, ParamsError, Validate, Validator, from_yaml_str, load, node_matches, to_params_yaml,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
enum Style {
    #[default]
    Cautious,
    VeryAggressive,
}

/// IDM parameters of one driver style.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct Idm {
    /// Desired time headway [s].
    time_headway: f64,
    /// Maximum acceleration [m/s^2].
    max_accel: f64,
}

impl Default for Idm {
    fn default() -> Self {
        Self { time_headway: 1.5, max_accel: 2.0 }
    }
}

impl Validate for Idm {
    fn validate(&self, v: &mut Validator) {
        v.positive("time_headway", self.time_headway, "s");
        v.in_range("max_accel", self.max_accel, 0.1, 10.0, "m/s^2");
    }
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct Drivers {
    aggressive: Idm,
    cautious: Idm,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
struct Cfg {
    /// Simulation rate [Hz].
    sim_rate_hz: f64,
    /// Number of vehicles.
    vehicles: u64,
    /// Draw debug output.
    debug: bool,
    /// Scenario name.
    scenario: String,
    style: Style,
    /// Random seeds.
    seeds: Vec<u64>,
    idm: Drivers,
}

impl Default for Cfg {
    fn default() -> Self {
        Self {
            sim_rate_hz: 15.0,
            vehicles: 4,
            debug: false,
            scenario: "crossing".into(),
            style: Style::Cautious,
            seeds: vec![7],
            idm: Drivers::default(),
        }
    }
}

impl Validate for Cfg {
    fn validate(&self, v: &mut Validator) {
        v.positive("sim_rate_hz", self.sim_rate_hz, "Hz");
        v.positive_int("vehicles", self.vehicles);
        v.check("seeds", !self.seeds.is_empty(), "must list at least one seed");
        v.section("idm", |v| {
            v.nested("aggressive", &self.idm.aggressive);
            v.nested("cautious", &self.idm.cautious);
        });
    }
}

const NODE: &str = "/sim/world";

fn yaml(text: &str) -> Result<Cfg, socialdrive_params::ParamsErrors> {
    from_yaml_str(text, "test.yaml", NODE)
}

fn one_err(text: &str) -> ParamsError {
    let mut errs = yaml(text).expect_err("expected an error").0;
    assert_eq!(errs.len(), 1, "{errs:?}");
    errs.remove(0)
}

fn file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::File::create(&p).unwrap().write_all(text.as_bytes()).unwrap();
    p
}

fn ov(k: &str, v: &str) -> (String, String) {
    (k.to_owned(), v.to_owned())
}

#[test]
fn no_files_no_overrides_gives_defaults() {
    let c: Cfg = load(NO_FILES, &[], NODE).unwrap();
    assert_eq!(c, Cfg::default());
    // An empty file and an empty ros__parameters also keep the defaults.
    assert_eq!(yaml("").unwrap(), Cfg::default());
    assert_eq!(yaml("/**:\n  ros__parameters:\n").unwrap(), Cfg::default());
}

#[test]
fn file_value_overrides_default_and_keeps_siblings() {
    let c = yaml(
        "/**:\n  ros__parameters:\n    sim_rate_hz: 20.0\n    style: very_aggressive\n    idm:\n      aggressive: { time_headway: 1.0 }\n",
    )
    .unwrap();
    assert_eq!(c.sim_rate_hz, 20.0);
    assert_eq!(c.style, Style::VeryAggressive);
    assert_eq!(c.idm.aggressive.time_headway, 1.0);
    assert_eq!(c.idm.aggressive.max_accel, 2.0);
    assert_eq!(c.idm.cautious, Idm::default());
    assert_eq!(c.vehicles, 4);
}

#[test]
fn integer_in_yaml_fills_float_field() {
    let c = yaml("/**:\n  ros__parameters:\n    sim_rate_hz: 30\n").unwrap();
    assert_eq!(c.sim_rate_hz, 30.0);
}

#[test]
fn later_file_wins_and_nested_maps_merge() {
    let dir = tempfile::tempdir().unwrap();
    let a = file(
        &dir,
        "a.yaml",
        "/**:\n  ros__parameters:\n    sim_rate_hz: 20.0\n    vehicles: 8\n    idm:\n      aggressive: { time_headway: 1.0, max_accel: 3.0 }\n",
    );
    let b = file(
        &dir,
        "b.yaml",
        "/**:\n  ros__parameters:\n    sim_rate_hz: 25.0\n    idm:\n      aggressive: { max_accel: 4.0 }\n",
    );
    let c: Cfg = load(&[&a, &b], &[], NODE).unwrap();
    assert_eq!(c.sim_rate_hz, 25.0);
    assert_eq!(c.vehicles, 8);
    assert_eq!(c.idm.aggressive, Idm { time_headway: 1.0, max_accel: 4.0 });
    let c: Cfg = load(&[&b, &a], &[], NODE).unwrap();
    assert_eq!(c.sim_rate_hz, 20.0);
    assert_eq!(c.idm.aggressive.max_accel, 3.0);
}

#[test]
fn overrides_win_over_files_with_type_parsing() {
    let dir = tempfile::tempdir().unwrap();
    let a = file(
        &dir,
        "a.yaml",
        "/**:\n  ros__parameters:\n    sim_rate_hz: 20.0\n    vehicles: 8\n    idm: { aggressive: { time_headway: 1.0 } }\n",
    );
    let overrides = [
        ov("vehicles", "1"),
        ov("sim_rate_hz", "1.5"),
        ov("debug", "true"),
        ov("seeds", "[1, 2]"),
        ov("scenario", "\"text\""),
        ov("style", "very_aggressive"),
        ov("idm.aggressive.time_headway", "0.8"),
        ov("idm.cautious.max_accel", "3"),
    ];
    let c: Cfg = load(&[&a], &overrides, NODE).unwrap();
    assert_eq!(c.vehicles, 1);
    assert_eq!(c.sim_rate_hz, 1.5);
    assert!(c.debug);
    assert_eq!(c.seeds, vec![1, 2]);
    assert_eq!(c.scenario, "text");
    assert_eq!(c.style, Style::VeryAggressive);
    assert_eq!(c.idm.aggressive, Idm { time_headway: 0.8, max_accel: 2.0 });
    assert_eq!(c.idm.cautious.max_accel, 3.0);
    // Plain words are strings too; later overrides win.
    let c: Cfg =
        load(NO_FILES, &[ov("scenario", "t_junction"), ov("vehicles", "9"), ov("vehicles", "3")], NODE).unwrap();
    assert_eq!((c.scenario.as_str(), c.vehicles), ("t_junction", 3));
}

#[test]
fn override_errors_name_override_and_key() {
    let e = load::<Cfg>(NO_FILES, &[ov("vehicles", "1.5")], NODE).unwrap_err().0;
    assert_eq!(e[0].source_name, "-p override");
    assert_eq!(e[0].key, "vehicles");
    assert!(e[0].message.contains("expected u64"), "{}", e[0].message);
    let e = load::<Cfg>(NO_FILES, &[ov("idm..x", "1")], NODE).unwrap_err().0;
    assert_eq!(e[0].key, "idm..x");
    let e = load::<Cfg>(NO_FILES, &[ov("seeds", "[1, 2")], NODE).unwrap_err().0;
    assert_eq!((e[0].source_name.as_str(), e[0].key.as_str()), ("-p override", "seeds"));
    assert!(e[0].message.contains("cannot parse value `[1, 2`"), "{}", e[0].message);
}

#[test]
fn node_name_matching() {
    let text = "\
/**:
  ros__parameters: { vehicles: 1 }
/other:
  ros__parameters: { vehicles: 99, sim_rate_hz: 99.0 }
/sim/world:
  ros__parameters: { vehicles: 2 }
/sim/w*:
  ros__parameters: { sim_rate_hz: 3.0 }
/**/world:
  ros__parameters: { scenario: deep }
world:
  ros__parameters: { debug: true }
";
    let c = yaml(text).unwrap();
    // entries merge in file order: `/**` then `/sim/world` set vehicles; `/other` and the
    // un-namespaced `world` (= `/world`) do not match `/sim/world`.
    assert_eq!(c.vehicles, 2);
    assert_eq!(c.sim_rate_hz, 3.0);
    assert_eq!(c.scenario, "deep");
    assert!(!c.debug);
    // For the root-namespace node `/world`, the relative `world` entry applies.
    let c: Cfg = from_yaml_str(text, "t", "world").unwrap();
    assert_eq!((c.vehicles, c.sim_rate_hz, c.scenario.as_str(), c.debug), (1, 15.0, "deep", true));
    // A non-matching file leaves defaults.
    let c = yaml("/planner:\n  ros__parameters: { vehicles: 5 }\n").unwrap();
    assert_eq!(c, Cfg::default());
}

#[test]
fn node_matches_rules() {
    assert!(node_matches("/**", "/a/b/c"));
    assert!(node_matches("/**/c", "/c"));
    assert!(node_matches("/**/c", "/a/b/c"));
    assert!(!node_matches("/**/c", "/a/b/cc"));
    assert!(node_matches("/a/**", "/a/b/c"));
    assert!(node_matches("/a/*", "/a/b"));
    assert!(!node_matches("/a/*", "/a/b/c"));
    assert!(node_matches("/*/c*", "/a/ctrl"));
    assert!(node_matches("c", "/c"));
    assert!(!node_matches("c", "/a/c"));
    assert!(!node_matches("/a/b", "/a/bc"));
}

#[test]
fn dotted_keys_in_yaml_expand_and_merge() {
    let c = yaml(
        "/**:\n  ros__parameters:\n    idm.aggressive.time_headway: 1.1\n    idm:\n      aggressive.max_accel: 3.5\n      cautious: { time_headway: 2.5 }\n",
    )
    .unwrap();
    assert_eq!(c.idm.aggressive, Idm { time_headway: 1.1, max_accel: 3.5 });
    assert_eq!(c.idm.cautious.time_headway, 2.5);
}

#[test]
fn unknown_key_names_dotted_path_and_lists_allowed() {
    let e = one_err("/**:\n  ros__parameters:\n    idm:\n      aggressive: { time_headwey: 1.0 }\n");
    assert_eq!(e.source_name, "test.yaml");
    assert_eq!(e.key, "idm.aggressive.time_headwey");
    assert!(e.message.contains("unknown field `time_headwey`"), "{}", e.message);
    assert!(e.message.contains("`time_headway`") && e.message.contains("`max_accel`"), "{}", e.message);
    let e = one_err("/**:\n  ros__parameters:\n    sim_rate: 1.0\n");
    assert_eq!(e.key, "sim_rate");
    assert!(e.message.contains("`sim_rate_hz`") && e.message.contains("`idm`"), "{}", e.message);
}

#[test]
fn wrong_type_names_key() {
    let e = one_err("/**:\n  ros__parameters:\n    idm: { cautious: { max_accel: fast } }\n");
    assert_eq!(e.key, "idm.cautious.max_accel");
    assert!(e.message.contains("invalid type: string \"fast\", expected f64"), "{}", e.message);
    assert_eq!(
        e.to_string(),
        "test.yaml: parameter `idm.cautious.max_accel`: invalid type: string \"fast\", expected f64"
    );
    let e = one_err("/**:\n  ros__parameters:\n    seeds: [1, x]\n");
    assert_eq!(e.key, "seeds[1]");
    let e = one_err("/**:\n  ros__parameters:\n    style: reckless\n");
    assert_eq!(e.key, "style");
    assert!(e.message.contains("unknown variant `reckless`"), "{}", e.message);
}

#[test]
fn negative_value_names_key_value_and_range() {
    let e = one_err("/**:\n  ros__parameters:\n    idm:\n      aggressive: { time_headway: -1.0 }\n");
    assert_eq!(e, ParamsError::new("test.yaml", "idm.aggressive.time_headway", "= -1: must be > 0 [s]"));
    assert_eq!(e.to_string(), "test.yaml: parameter `idm.aggressive.time_headway` = -1: must be > 0 [s]");
}

#[test]
fn several_validation_errors_reported_together_with_their_sources() {
    let dir = tempfile::tempdir().unwrap();
    let a = file(&dir, "a.yaml", "/**:\n  ros__parameters: { sim_rate_hz: 0.0, seeds: [] }\n");
    let errs = load::<Cfg>(&[&a], &[ov("idm.cautious.max_accel", "20"), ov("vehicles", "0")], NODE).unwrap_err();
    let a_name = a.display().to_string();
    assert_eq!(
        errs.0,
        vec![
            ParamsError::new(&a_name, "sim_rate_hz", "= 0: must be > 0 [Hz]"),
            ParamsError::new("-p override", "vehicles", "= 0: must be > 0"),
            ParamsError::new(&a_name, "seeds", "must list at least one seed"),
            ParamsError::new("-p override", "idm.cautious.max_accel", "= 20: must be in [0.1, 10] [m/s^2]"),
        ]
    );
    let text = errs.to_string();
    assert_eq!(text.lines().count(), 4);
    assert_eq!(text.lines().nth(2).unwrap(), format!("{a_name}: parameter `seeds`: must list at least one seed"));
}

#[test]
fn yaml_syntax_error_reports_line() {
    let e = one_err("/**:\n  ros__parameters:\n    a: 1\n   b: [\n");
    assert_eq!((e.source_name.as_str(), e.key.as_str()), ("test.yaml", ""));
    assert!(e.message.starts_with("invalid YAML: did not find expected key"), "{}", e.message);
    assert!(e.message.contains("line 4"), "{}", e.message);
}

#[test]
fn structural_errors() {
    let e = one_err("- 1\n- 2\n");
    assert!(e.message.contains("top level must be a map"), "{}", e.message);
    let e = one_err("/**:\n  sim_rate_hz: 1.0\n");
    assert!(e.message.contains("`/**` has no `ros__parameters`"), "{}", e.message);
    let e = one_err("/**:\n  ros__parameters: 5\n");
    assert!(e.message.contains("must be a map"), "{}", e.message);
    let e = one_err("/**:\n  ros__parameters: {}\n  extra: 1\n");
    assert!(e.message.contains("unexpected key extra"), "{}", e.message);
    let e = one_err("/**:\n  ros__parameters:\n    idm..x: 1\n");
    assert_eq!(e.key, "idm..x");
}

#[test]
fn missing_file_names_path_and_all_bad_files_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.yaml");
    let bad = file(&dir, "bad.yaml", "[1, 2]\n");
    let errs = load::<Cfg>(&[&missing, &bad], &[], NODE).unwrap_err().0;
    assert_eq!(errs.len(), 2);
    assert_eq!(errs[0].source_name, missing.display().to_string());
    assert!(errs[0].message.starts_with("cannot read params file"), "{}", errs[0].message);
    assert!(errs[0].to_string().contains("nope.yaml: cannot read params file"));
    assert_eq!(errs[1].source_name, bad.display().to_string());
}

#[test]
fn nan_and_infinity_rejected() {
    let e = one_err("/**:\n  ros__parameters: { sim_rate_hz: .nan }\n");
    assert_eq!(e.message, "= NaN: must be finite and > 0 [Hz]");
    let e = one_err("/**:\n  ros__parameters: { sim_rate_hz: .inf }\n");
    assert_eq!(e.message, "= inf: must be finite and > 0 [Hz]");
    let e = one_err("/**:\n  ros__parameters: { idm: { aggressive: { max_accel: .nan } } }\n");
    assert_eq!(e.key, "idm.aggressive.max_accel");
    assert_eq!(e.message, "= NaN: must be finite and in [0.1, 10] [m/s^2]");
    let mut v = Validator::new();
    v.non_negative("x", f64::NEG_INFINITY, "m");
    v.non_negative("y", 0.0, "m");
    v.in_range("z", 10.0, 0.0, 10.0, "");
    assert_eq!(v.finish("s").unwrap_err(), vec![ParamsError::new("s", "x", "= -inf: must be finite and >= 0 [m]")]);
}

#[test]
fn to_params_yaml_round_trip() {
    let text = to_params_yaml(&Cfg::default()).unwrap();
    assert!(text.starts_with("/**:\n  ros__parameters:\n"), "{text}");
    assert!(text.contains("time_headway: 1.5"), "{text}");
    let back: Cfg = from_yaml_str(&text, "<string>", "/any/node").unwrap();
    assert_eq!(back, Cfg::default());
    let mut c = Cfg { scenario: "123".into(), style: Style::VeryAggressive, seeds: vec![], ..Cfg::default() };
    c.seeds.push(42);
    c.idm.cautious.time_headway = 2.0;
    let back: Cfg = from_yaml_str(&to_params_yaml(&c).unwrap(), "<string>", NODE).unwrap();
    assert_eq!(back, c);
    assert!(to_params_yaml(&5u32).is_err());
}

#[test]
fn odd_input_never_panics() {
    for text in [
        "~",
        "42",
        "\"x\"",
        "/**: 3",
        "/**: ~",
        "? [a]\n: 1",
        "/**:\n  ros__parameters:\n    [1]: 2\n",
        "/**:\n  ros__parameters: &a { vehicles: 2 }\n/x: *a\n",
        "/**:\n  ros__parameters:\n    <<: {vehicles: 3}\n",
        "/**:\n  ros__parameters:\n    idm: !tag {a: 1}\n",
        "\t\u{0}",
        "a: b: c",
        "---\na: 1\n---\nb: 2\n",
        "/**:\n  ros__parameters:\n    .: 1\n",
        "/**:\n  ros__parameters:\n    vehicles: -3\n",
    ] {
        let _ = yaml(text);
    }
    for (k, v) in
        [("", "1"), (".", "1"), ("a", ""), ("a", "{b: 1}"), ("idm", "{aggressive.time_headway: 2.0}"), ("x", "]")]
    {
        let _ = load::<Cfg>(NO_FILES, &[ov(k, v)], NODE);
    }
    let c: Cfg = load(NO_FILES, &[ov("idm", "{aggressive.time_headway: 2.0}")], NODE).unwrap();
    assert_eq!(c.idm.aggressive.time_headway, 2.0);
    let c = yaml("/**:\n  ros__parameters:\n    <<: {vehicles: 3}\n").unwrap();
    assert_eq!(c.vehicles, 3);
}

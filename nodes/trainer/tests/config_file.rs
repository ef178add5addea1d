//! `config/trainer.yaml` is the documented copy of the built-in defaults.

use socialdrive_trainer::TrainerConfig;
use std::path::PathBuf;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

#[test]
fn shipped_params_file_equals_the_defaults() {
    let loaded = TrainerConfig::load(&[repo("config/trainer.yaml")], &[]).unwrap();
    assert_eq!(loaded, TrainerConfig::default());
}

#[test]
fn every_key_of_the_file_has_a_comment_above_it() {
    let text = std::fs::read_to_string(repo("config/trainer.yaml")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    for (k, line) in lines.iter().enumerate().skip(1) {
        let t = line.trim_start();
        let is_key = !t.starts_with('#') && t.contains(':') && !t.ends_with(':');
        if is_key {
            assert!(lines[k - 1].trim_start().starts_with('#'), "`{t}` has no comment above it");
        }
    }
}

#[test]
fn a_bad_value_is_named_with_its_key() {
    let overrides = [("dqn.tau".to_string(), "2".to_string())];
    let err = TrainerConfig::load(&[repo("config/trainer.yaml")], &overrides).unwrap_err();
    assert!(err.to_string().contains("dqn.tau"), "{err}");
}

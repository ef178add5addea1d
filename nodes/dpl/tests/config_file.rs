//! `config/dpl.yaml` is the documented copy of the built-in defaults.

use socialdrive_dpl::DplConfig;
use std::path::PathBuf;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

#[test]
fn shipped_params_file_equals_the_defaults() {
    let loaded: DplConfig = socialdrive_params::load(&[repo("config/dpl.yaml")], &[], "/dpl").unwrap();
    assert_eq!(loaded, DplConfig::default());
}

#[test]
fn a_bad_value_is_named_with_its_key() {
    let overrides = [("train.kl_weight".to_string(), "-1".to_string())];
    let err = socialdrive_params::load::<DplConfig>(&[repo("config/dpl.yaml")], &overrides, "/dpl").unwrap_err();
    assert!(err.to_string().contains("train.kl_weight"), "{err}");
}

#[test]
fn the_dpl_tools_have_no_weights_key() {
    // The DPL node reads `node.weights`; a top-level `weights` did nothing and is refused.
    let overrides = [("weights".to_string(), "other.safetensors".to_string())];
    let err = socialdrive_params::load::<DplConfig>(&[repo("config/dpl.yaml")], &overrides, "/dpl").unwrap_err();
    assert!(err.to_string().contains("weights"), "{err}");
}

//! RIHS01 type hashes (issue 13 §3) against independent values: the hashes ROS 2 Jazzy
//! publishes for the standard types, and rosbags' computation for every type from the `.msg`
//! texts (`$SOCIALDRIVE_PYTHON`, else `python3`, with `bags/tests/python/requirements.txt`; a
//! missing module fails the test with the set-up command).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use socialdrive_msgs::{RosMessage, all_types, builtin_interfaces, rosgraph_msgs, std_msgs, type_info};

/// Jazzy's hashes of the standard types (`ros2 interface` / the type description service of
/// any Jazzy node, e.g. `RIHS01_f49fb3…` in `ros2 topic info -v` for `std_msgs/msg/Header`).
#[test]
fn standard_types_have_jazzys_hashes() {
    assert_eq!(std_msgs::Header::TYPE_HASH, "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01");
    assert_eq!(
        builtin_interfaces::Time::TYPE_HASH,
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"
    );
    assert_eq!(
        rosgraph_msgs::Clock::TYPE_HASH,
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"
    );
}

#[test]
fn every_type_has_a_distinct_well_formed_hash_in_the_registry() {
    let mut seen = BTreeMap::new();
    for t in all_types() {
        let hex = t.type_hash.strip_prefix("RIHS01_").unwrap_or_else(|| panic!("{}: {}", t.type_name, t.type_hash));
        assert_eq!(hex.len(), 64, "{}", t.type_name);
        assert!(hex.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()), "{}", t.type_name);
        assert!(seen.insert(t.type_hash, t.type_name).is_none(), "{} repeats a hash", t.type_name);
    }
    assert_eq!(type_info("std_msgs/msg/Header").unwrap().type_hash, std_msgs::Header::TYPE_HASH);
}

#[test]
fn every_hash_equals_rosbags_computation_from_the_msg_files() {
    let python = std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(&python)
        .arg(root.join("tests/python/rihs01.py"))
        .arg(root.join("msg"))
        .arg("socialdrive_msgs")
        .output()
        .unwrap_or_else(|e| panic!("running {python}: {e}"));
    assert!(
        out.status.success(),
        "rihs01.py failed with `{python}` (needs rosbags: python3 -m venv /tmp/sd-venv && /tmp/sd-venv/bin/pip \
         install -r bags/tests/python/requirements.txt, then SOCIALDRIVE_PYTHON=/tmp/sd-venv/bin/python):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: BTreeMap<String, String> = serde_json::from_slice(&out.stdout).expect("rihs01.py prints a JSON object");
    // rosbags hashes the .msg files of msg/ (and what they use); every one of them must equal
    // ours. The carried standard scene types (visualization_msgs, geometry_msgs) it is not
    // given here are not yet checked against an independent computation.
    assert!(theirs.len() >= 16, "{theirs:?}");
    for (name, hash) in &theirs {
        let ours = all_types().iter().find(|t| t.type_name == name).unwrap_or_else(|| panic!("{name} not registered"));
        assert_eq!(ours.type_hash, hash.as_str(), "{name}");
    }
}

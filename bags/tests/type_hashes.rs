//! Issue 13 §3: `metadata.yaml` carries each topic's RIHS01 `type_description_hash`, equal to
//! the type's hash and to the one rosbags computes from the bag's own schema
//! (`$SOCIALDRIVE_PYTHON`, else `python3`, with `bags/tests/python/requirements.txt`).

mod common;

use std::process::Command;

use common::*;
use socialdrive_bags::Compression;
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, VehicleStateArray};

#[test]
fn metadata_has_every_topics_type_hash_as_rosbags_computes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("hashes");
    write_sample(&dir, 3, Compression::Zstd, 0);

    let yaml: serde_norway::Value =
        serde_norway::from_str(&std::fs::read_to_string(dir.join("metadata.yaml")).unwrap()).unwrap();
    let topics = yaml["rosbag2_bagfile_information"]["topics_with_message_count"].as_sequence().unwrap();
    let hash = |topic: &str| {
        let t = topics.iter().find(|t| t["topic_metadata"]["name"].as_str() == Some(topic)).unwrap();
        t["topic_metadata"]["type_description_hash"].as_str().unwrap().to_owned()
    };
    assert_eq!(hash(CONTROL), ControlCommand::TYPE_HASH);
    assert_eq!(hash(STATES), VehicleStateArray::TYPE_HASH);
    assert_eq!(hash(ACTION), HighLevelAction::TYPE_HASH);

    let python = std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/digests.py");
    let out = Command::new(&python).arg(script).arg(&dir).output().unwrap();
    assert!(
        out.status.success(),
        "digests.py failed with `{python}` (set SOCIALDRIVE_PYTHON to a venv with bags/tests/python/requirements.txt):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for topic in [CONTROL, STATES, ACTION] {
        assert_eq!(theirs[topic]["digest"].as_str(), Some(hash(topic).as_str()), "{topic}: {theirs}");
        assert_eq!(theirs[topic]["rihs01"].as_str(), Some(hash(topic).as_str()), "{topic}: {theirs}");
    }
}

//! `socialdrive bench bags`: every writer setting writes the same rollout and the trainer reads
//! it back; compression shrinks it, and the default setting is marked. Sizes are asserted,
//! never times (those are for the committed JSON).

use std::process::Command;

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["bench", "bags"])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn every_setting_writes_the_same_rollout_and_compression_shrinks_it() {
    let out = bench(&["--episodes", "1", "--repeats", "1", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let b: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let costs = b["costs"].as_array().unwrap();
    assert_eq!(costs.len(), 8);
    assert_eq!(costs.iter().filter(|c| c["default"] == true).count(), 1, "one default");
    assert!(b["decisions"].as_u64().unwrap() > 0 && b["messages"].as_u64().unwrap() > b["decisions"].as_u64().unwrap());
    let bytes = |compression: &str, level: u64, span: bool| {
        costs
            .iter()
            .find(|c| {
                c["compression"] == compression && c["level"] == level && c["max_chunk_duration_ns"].is_null() != span
            })
            .map(|c| c["bytes"].as_u64().unwrap())
            .unwrap()
    };
    let none = bytes("none", 0, true);
    assert!(none >= b["payload_bytes"].as_u64().unwrap(), "uncompressed holds every CDR byte");
    assert!(bytes("zstd", 1, true) < none / 2, "zstd at least halves a rollout bag");
    assert!(bytes("zstd", 19, true) <= bytes("zstd", 1, true), "a higher level is no larger");
    for c in costs {
        assert!(c["write_s"].as_f64().unwrap() > 0.0 && c["read_s"].as_f64().unwrap() > 0.0, "{c}");
    }
}

#[test]
fn bad_bench_bags_flags_are_refused_by_name() {
    for (args, want) in [(["--episodes", "0"], "--episodes must be > 0"), (["--repeats", "0"], "--repeats must be > 0")]
    {
        let out = bench(&args);
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains(want), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let out = bench(&["--policy", "rule", "--episodes", "1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("a learned policy is needed"));
}

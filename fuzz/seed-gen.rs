//! `SEED_GEN_OUT=OUT seed-gen`: writes small, valid inputs for the fuzz targets to `OUT/<target>/`,
//! made by the project's own writers so that they stay in step with the formats:
//! - `cdr`: every type's default value, and the first and last messages (up to 8 KiB) of each
//!   golden-bag topic (also as a bare little-endian payload);
//! - `bag_mcap`: a tiny bag (a few topics, several chunks) uncompressed, zstd, and cut short;
//! - `bag_metadata`: that bag's `metadata.yaml` (it names `tiny_0.mcap`);
//! - `policy_weights`, `dpl_weights`: tiny networks of each kind, saved as the trainers save
//!   them (DPL: sidecar, `\0`, weights).
//!
//! A bin of the fuzz crate, built with the targets (instrumented, linked with libFuzzer): it
//! does its work in libFuzzer's initialisation hook and exits before any fuzzing.
#![no_main]
// The fuzz entry point after the init hook's exit is never reached.
#![allow(unreachable_code)]

use candle_core::Device;
use socialdrive_bags::{BagReader, BagWriter, Compression, Provenance, QosProfile, WriterOptions};
use socialdrive_dpl::checkpoint::Sidecar;
use socialdrive_dpl::weights::Weights;
use socialdrive_fuzz::messages::{TYPE_NAMES, default_cdr_by_index};
use socialdrive_msgs::msg::VehicleStateArray;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet};
use std::path::{Path, PathBuf};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn write(out: &Path, target: &str, name: &str, bytes: &[u8]) -> Result<()> {
    let dir = out.join(target);
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(name), bytes)?;
    Ok(())
}

fn type_index(type_name: &str) -> Result<u8> {
    let i = TYPE_NAMES.iter().position(|t| *t == type_name).ok_or(format!("unknown type {type_name}"))?;
    Ok(u8::try_from(i)?)
}

fn cdr(repo: &Path, out: &Path) -> Result<()> {
    for (i, name) in TYPE_NAMES.iter().enumerate() {
        let mut seed = vec![u8::try_from(i)?];
        seed.extend(default_cdr_by_index(i));
        write(out, "cdr", &format!("default-{}", name.replace('/', "-")), &seed)?;
    }
    let golden = BagReader::open(repo.join("bags/golden/seed0"))?;
    let n = u8::try_from(TYPE_NAMES.len())?;
    for topic in golden.topics() {
        let index = type_index(&topic.type_name)?;
        let data: Vec<Vec<u8>> =
            golden.raw_messages().filter_map(|m| m.ok()).filter(|m| m.topic == topic.name).map(|m| m.data).collect();
        let stem = topic.name.trim_start_matches('/').replace('/', "-");
        for (which, bytes) in [("first", data.first()), ("last", data.last())] {
            // Large ones (the map's markers, 80 KB) would slow the fuzzing down for little.
            let Some(bytes) = bytes.filter(|b| b.len() <= 8192) else { continue };
            write(out, "cdr", &format!("golden-{stem}-{which}"), &[&[index][..], bytes].concat())?;
        }
        if let Some(bytes) = data.first().filter(|b| b.len() <= 8192) {
            write(out, "cdr", &format!("golden-{stem}-payload"), &[&[index + n][..], &bytes[4..]].concat())?;
        }
    }
    Ok(())
}

fn tiny_bag(dir: &Path, compression: Compression, repo: &Path) -> Result<PathBuf> {
    let golden = BagReader::open(repo.join("bags/golden/seed0"))?;
    let first = |topic: &str| -> Result<Vec<u8>> {
        let m = golden.raw_messages().filter_map(|m| m.ok()).find(|m| m.topic == topic);
        Ok(m.ok_or(format!("golden bag has no {topic}"))?.data)
    };
    let provenance = Provenance {
        version: "0.1.0".into(),
        command: "rollout".into(),
        seed: 0,
        episodes: 1,
        params: "/**:\n  ros__parameters:\n    seed: 0\n".into(),
        policy: Some("rule".into()),
        ..Provenance::default()
    };
    let options = WriterOptions {
        compression,
        max_chunk_duration_ns: Some(1_000_000_000),
        custom_data: provenance.to_custom_data(),
        ..WriterOptions::default()
    };
    let _ = std::fs::remove_dir_all(dir);
    let mut bag = BagWriter::create(dir, options)?;
    bag.add_topic::<Clock>("/clock", &QosProfile::clock())?;
    bag.add_topic::<VehicleStateArray>("/simulator/vehicle_states", &QosProfile::reliable(10))?;
    bag.add_topic::<MarkerArray>("/simulator/markers", &QosProfile::best_effort(1))?;
    let (states, markers) = (first("/simulator/vehicle_states")?, first("/simulator/markers")?);
    for k in 0..3u64 {
        let t = k * 600_000_000;
        bag.write("/clock", t, &Clock::default())?;
        bag.write_raw("/simulator/vehicle_states", t, &states, true)?;
        bag.write_raw("/simulator/markers", t, &markers, true)?;
    }
    let mcap = bag.mcap_path().to_path_buf();
    bag.finish()?;
    Ok(mcap)
}

fn bags(repo: &Path, out: &Path) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("seed-gen-{}", std::process::id()));
    for (compression, name) in [(Compression::None, "uncompressed"), (Compression::Zstd, "zstd")] {
        let mcap = tiny_bag(&tmp.join("tiny"), compression, repo)?;
        let bytes = std::fs::read(&mcap)?;
        write(out, "bag_mcap", &format!("tiny_{name}.mcap"), &bytes)?;
        if compression == Compression::None {
            write(out, "bag_metadata", "tiny.yaml", &std::fs::read(tmp.join("tiny/metadata.yaml"))?)?;
        } else {
            write(out, "bag_mcap", "tiny_zstd_cut.mcap", &bytes[..bytes.len() * 2 / 3])?;
        }
    }
    std::fs::remove_dir_all(&tmp)?;
    Ok(())
}

fn policies(out: &Path) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("seed-gen-policy-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let tiny = |kind: &str, priors: &str| -> Result<PolicyConfig> {
        let json = serde_json::json!({
            "kind": kind, "priors": priors, "rows": 2, "latent_size": 1,
            "hidden_size": 2, "attention_heads": 1, "attention_size": 2,
        });
        Ok(serde_json::from_value(json)?)
    };
    for (kind, priors) in [("attention", "latent"), ("mlp", "none"), ("attention", "latent+features")] {
        let config = tiny(kind, priors)?;
        let net = PolicyNet::init(&config, 1, &Device::Cpu)?;
        let path = tmp.join("p.safetensors");
        PolicyFile { net, version: 3, dpl_weights: Some("dpl.safetensors".into()), reward: None }.save(&path)?;
        PolicyFile::load(&path, &Device::Cpu)?;
        write(out, "policy_weights", &format!("tiny-{kind}-{}", priors.replace('+', "-")), &std::fs::read(&path)?)?;
    }
    std::fs::remove_dir_all(&tmp)?;
    Ok(())
}

fn dpl(repo: &Path, out: &Path) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("seed-gen-dpl-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let shipped = repo.join("models/dpl/dpl.safetensors");
    let mut sidecar = Sidecar::load(&shipped)?;
    sidecar.history.truncate(1);
    for layers in [1, 2] {
        sidecar.model.embedding_size = 1;
        sidecar.model.hidden_size = 1;
        sidecar.model.latent_size = 1;
        sidecar.model.gru_layers = layers;
        let weights = Weights::init(&sidecar.model, 1, &Device::Cpu)?;
        let path = tmp.join("w.safetensors");
        weights.save(&path)?;
        sidecar.parameters = weights.parameter_count();
        sidecar.save(&path)?;
        socialdrive_dpl::DplEncoder::from_checkpoint(&path)?;
        let seed = [std::fs::read(path.with_extension("safetensors.json"))?, vec![0], std::fs::read(&path)?].concat();
        write(out, "dpl_weights", &format!("tiny-{layers}-layers"), &seed)?;
    }
    std::fs::remove_dir_all(&tmp)?;
    Ok(())
}

fn generate() -> Result<()> {
    let out = PathBuf::from(std::env::var_os("SEED_GEN_OUT").ok_or("set SEED_GEN_OUT to the seeds folder")?);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    cdr(&repo, &out)?;
    bags(&repo, &out)?;
    policies(&out)?;
    dpl(&repo, &out)?;
    Ok(())
}

libfuzzer_sys::fuzz_target!(
    init: {
        if let Err(e) = generate() {
            eprintln!("seed-gen: {e}");
            std::process::exit(1);
        }
        std::process::exit(0);
    },
    |_data: &[u8]| {}
);

//! `socialdrive bench bags`: what the rollout bags cost to write, keep and read back for each
//! zstd level and chunk size. The messages are a training rollout's (the topics a rollout
//! worker writes: `rollout::add_topics`), made once with the shipped policy; every setting
//! writes the same messages, and the trainer's bag reader reads them back into transitions.

use crate::policy_spec::PolicySpec;
use serde::Serialize;
use socialdrive_bags::{BagReader, BagWriter, Compression, QosProfile, RawMessage, WriterOptions};
use socialdrive_planner::lockstep::{PipelineOptions, run_pipeline_with};
use socialdrive_sim::SimConfig;
use std::path::Path;
use std::time::Instant;

/// One writer setting's cost [s, bytes].
#[derive(Debug, Clone, Serialize)]
pub struct BagCost {
    /// `none`, or `zstd` with its level (0: the library's default, level 3).
    pub compression: String,
    pub level: u32,
    /// Target uncompressed chunk size [bytes].
    pub chunk_size: u64,
    /// Longest log-time span of a chunk [ns]; `None`: none.
    pub max_chunk_duration_ns: Option<u64>,
    /// Median over the repeats of writing every message and finishing the bag [s].
    pub write_s: f64,
    /// The MCAP file's size [bytes].
    pub bytes: u64,
    /// Median over the repeats of the trainer's `read_bag` into transitions [s].
    pub read_s: f64,
    /// The setting the training rollouts use (`rollout::rollout_writer_options`).
    pub default: bool,
}

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct BagsBench {
    pub episodes: u32,
    /// The rollout's decisions (its `/planner/action` messages) [-].
    pub decisions: usize,
    pub messages: usize,
    /// CDR bytes of every message together [bytes].
    pub payload_bytes: u64,
    pub repeats: usize,
    pub costs: Vec<BagCost>,
}

/// One writer setting: compression, zstd level, chunk size [bytes] and the longest log-time
/// span of a chunk [ns] (`None`: only the size closes a chunk).
type Setting = (Compression, u32, u64, Option<u64>);

/// The settings measured: no compression, zstd at levels 1, the default, 9 and 19, all with
/// the writer's default chunks (1 MiB, at most 1 s of log time: in a rollout bag, whose log
/// times are simulated, the second closes the chunk long before the size); then the default
/// level with chunks closed by size alone, at 256 KiB, 1 MiB and 4 MiB.
fn settings() -> Vec<Setting> {
    const MIB: u64 = 1024 * 1024;
    let second = WriterOptions::default().max_chunk_duration_ns;
    let mut s = vec![(Compression::None, 0, MIB, second)];
    s.extend([1, 0, 9, 19].map(|level| (Compression::Zstd, level, MIB, second)));
    s.extend([MIB / 4, MIB, 4 * MIB].map(|chunk| (Compression::Zstd, 0, chunk, None)));
    s
}

/// Runs `episodes` training-like episodes of `policy` once, then writes and reads them back
/// `repeats` times per setting in `scratch`.
pub fn bench_bags(
    policy: &str,
    dpl_weights: Option<&Path>,
    episodes: u32,
    repeats: usize,
    scratch: &Path,
) -> anyhow::Result<BagsBench> {
    anyhow::ensure!(episodes > 0, "--episodes must be > 0");
    anyhow::ensure!(repeats > 0, "--repeats must be > 0");
    let sim = SimConfig::default();
    let spec = PolicySpec::load(policy, &sim)?;
    let policy_config = match &spec {
        PolicySpec::Learned { policy, .. } => policy.net.config.clone(),
        PolicySpec::Rule => anyhow::bail!("bench bags: a learned policy is needed to read the bags back"),
    };
    let dpl = spec.dpl(dpl_weights)?;
    let source = scratch.join("source");
    let mut planner = spec.planner(&sim, Default::default())?;
    let mut w = BagWriter::create(&source, WriterOptions::default())?;
    crate::rollout::add_topics(&mut w, dpl.is_some())?;
    let mut error = None;
    run_pipeline_with(sim.clone(), episodes, &mut planner, dpl.as_ref(), PipelineOptions::default(), |m| {
        if error.is_none() {
            error = crate::rollout::write_message(&mut w, &m).err();
        }
    })?;
    if let Some(e) = error {
        return Err(e.into());
    }
    w.finish()?;
    let reader = BagReader::open(&source)?;
    let topics = reader.topics();
    let messages: Vec<RawMessage> = reader.raw_messages().collect::<Result<_, _>>()?;
    let payload_bytes = messages.iter().map(|m| m.data.len() as u64).sum();
    let decisions = messages.iter().filter(|m| m.topic == "/planner/action").count();
    let transitions = socialdrive_trainer::TransitionConfig::for_scenario(sim.reward.phi, &policy_config, 1e-9, &sim);
    let defaults = crate::rollout::rollout_writer_options();
    let settings = settings();
    // Round-robin over the settings, so that a slow spell of the machine is shared by all.
    let (mut write, mut read, mut bytes) =
        (vec![Vec::new(); settings.len()], vec![Vec::new(); settings.len()], vec![0; settings.len()]);
    for r in 0..repeats {
        for (k, &(compression, level, chunk_size, max_chunk_duration_ns)) in settings.iter().enumerate() {
            let dir = scratch.join(format!("s{k}_r{r}"));
            let options = WriterOptions {
                compression,
                compression_level: level,
                chunk_size,
                max_chunk_duration_ns,
                ..Default::default()
            };
            let t = Instant::now();
            let mut w = BagWriter::create(&dir, options)?;
            for topic in &topics {
                w.add_raw_topic(&topic.name, &topic.type_name, &topic.schema_text, &QosProfile::default())?;
            }
            for m in &messages {
                w.write_raw_at(&m.topic, m.log_time_ns, m.publish_time_ns, &m.data, true)?;
            }
            let summary = w.finish()?;
            write[k].push(t.elapsed().as_secs_f64());
            bytes[k] = summary.files.iter().map(|f| std::fs::metadata(dir.join(f)).map_or(0, |m| m.len())).sum();
            let t = Instant::now();
            let got = socialdrive_trainer::read_bag(&dir, &transitions)?;
            read[k].push(t.elapsed().as_secs_f64());
            anyhow::ensure!(!got.episodes.is_empty(), "bench bags: {} read back no episode", dir.display());
            std::fs::remove_dir_all(&dir)?;
        }
    }
    let median = |v: &[f64]| socialdrive_sim::stats::quantile(v, 0.5).unwrap_or(f64::NAN);
    let costs = settings
        .iter()
        .enumerate()
        .map(|(k, &(compression, level, chunk_size, max_chunk_duration_ns))| BagCost {
            compression: match compression {
                Compression::None => "none".into(),
                Compression::Zstd => "zstd".into(),
            },
            level,
            chunk_size,
            max_chunk_duration_ns,
            write_s: median(&write[k]),
            bytes: bytes[k],
            read_s: median(&read[k]),
            default: compression == defaults.compression
                && level == defaults.compression_level
                && chunk_size == defaults.chunk_size
                && max_chunk_duration_ns == defaults.max_chunk_duration_ns,
        })
        .collect();
    Ok(BagsBench { episodes, decisions, messages: messages.len(), payload_bytes, repeats, costs })
}

/// The table `bench bags` prints.
pub fn format_table(b: &BagsBench) -> String {
    let mut out = format!(
        "{} episodes, {} decisions, {} messages, {:.1} MB of CDR; medians of {} writes and reads\n",
        b.episodes,
        b.decisions,
        b.messages,
        b.payload_bytes as f64 / 1e6,
        b.repeats
    );
    out += "compression  level  chunk KiB  chunk span  write ms  size MB  read ms\n";
    for c in &b.costs {
        out += &format!(
            "{:<11}  {:>5}  {:>9}  {:>10}  {:>8.1}  {:>7.2}  {:>7.1}{}\n",
            c.compression,
            c.level,
            c.chunk_size / 1024,
            c.max_chunk_duration_ns.map_or("-".into(), |d| format!("{} s", d / 1_000_000_000)),
            1e3 * c.write_s,
            c.bytes as f64 / 1e6,
            1e3 * c.read_s,
            if c.default { "  (the rollouts')" } else { "" }
        );
    }
    out
}

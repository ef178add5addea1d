//! A data set as an MCAP bag (rosbag2 profile, via `socialdrive_bags`), so the project's bag
//! tools read it: topics `/sim/hv_trajectories` (`HvTrajectoryArray`) and `/sim/ground_truth`
//! (`GroundTruthArray`), one message each per sample instant, plus `dataset.json` beside the
//! bag with the data config it was made from.
//!
//! Episodes are laid end to end in log time: a message of episode k at simulated time t
//! (its header stamp) is logged at `k · EPISODE_SLOT_NS + t`.

use crate::config::DataConfig;
use crate::data::Record;
use anyhow::{Context, bail};
use socialdrive_bags::{BagReader, BagWriter, QosProfile, WriterOptions};
use socialdrive_msgs::msg::{GroundTruthArray, HvTrajectoryArray};
use socialdrive_sim::convert::nanos_from_time;
use std::path::Path;

pub const TRAJECTORIES_TOPIC: &str = "/sim/hv_trajectories";
pub const GROUND_TRUTH_TOPIC: &str = "/sim/ground_truth";
/// Log-time span reserved for one episode [ns] (1000 s).
pub const EPISODE_SLOT_NS: u64 = 1_000_000_000_000;
/// Data-set description written beside the bag.
pub const DATASET_FILE: &str = "dataset.json";

/// Writes records to a new bag directory `dir`.
pub struct DatasetWriter {
    bag: BagWriter,
    messages: u64,
}

impl DatasetWriter {
    pub fn create(dir: &Path, cfg: &DataConfig) -> anyhow::Result<Self> {
        // What made the data set, in the bag itself (`socialdrive_bags::Provenance`).
        let provenance = socialdrive_bags::Provenance {
            version: env!("CARGO_PKG_VERSION").to_owned(),
            command: "dpl data".to_owned(),
            seed: cfg.seed,
            episodes: cfg.episodes,
            // As a params file: the `data.*` section of config/dpl.yaml.
            params: socialdrive_params::to_params_yaml(&std::collections::BTreeMap::from([("data", cfg)]))
                .map_err(|e| anyhow::anyhow!("rendering the data config: {e}"))?,
            ..Default::default()
        };
        let options = WriterOptions { custom_data: provenance.to_custom_data(), ..Default::default() };
        let mut bag = BagWriter::create(dir, options).with_context(|| format!("creating bag {}", dir.display()))?;
        bag.add_topic::<HvTrajectoryArray>(TRAJECTORIES_TOPIC, &QosProfile::reliable(10))?;
        bag.add_topic::<GroundTruthArray>(GROUND_TRUTH_TOPIC, &QosProfile::reliable(10))?;
        let text = serde_json::to_string_pretty(cfg)?;
        std::fs::write(dir.join(DATASET_FILE), text).with_context(|| format!("writing {DATASET_FILE}"))?;
        Ok(DatasetWriter { bag, messages: 0 })
    }

    pub fn write(&mut self, r: &Record) -> anyhow::Result<()> {
        let t = (r.episode as u64) * EPISODE_SLOT_NS + nanos_from_time(&r.trajectories.header.stamp);
        self.bag.write(TRAJECTORIES_TOPIC, t, &r.trajectories)?;
        self.bag.write(GROUND_TRUTH_TOPIC, t, &r.ground_truth)?;
        self.messages += 2;
        Ok(())
    }

    pub fn finish(self) -> anyhow::Result<u64> {
        self.bag.finish()?;
        Ok(self.messages)
    }
}

/// The data config a data set directory was generated with.
pub fn read_dataset_config(dir: &Path) -> anyhow::Result<DataConfig> {
    let path = dir.join(DATASET_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Every record of the bag in `dir`, in log-time order; trajectories and ground truth are
/// paired by log time, and an unpaired message is an error naming its time.
pub fn read_records(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let reader = BagReader::open(dir).with_context(|| format!("opening bag {}", dir.display()))?;
    let mut truths = std::collections::HashMap::new();
    for m in reader.messages::<GroundTruthArray>(GROUND_TRUTH_TOPIC) {
        let (t, msg) = m?;
        truths.insert(t, msg);
    }
    let mut records = Vec::new();
    for m in reader.messages::<HvTrajectoryArray>(TRAJECTORIES_TOPIC) {
        let (t, trajectories) = m?;
        let Some(ground_truth) = truths.remove(&t) else {
            bail!("{}: trajectories at log time {t} ns have no ground truth", dir.display());
        };
        records.push(Record { episode: (t / EPISODE_SLOT_NS) as u32, trajectories, ground_truth });
    }
    if records.is_empty() {
        bail!("{}: no messages on {TRAJECTORIES_TOPIC}", dir.display());
    }
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::generate;

    #[test]
    fn records_round_trip_through_a_bag() {
        let cfg = DataConfig { episodes: 2, episode_time: 4.0, ..DataConfig::default() };
        let dir = tempfile::tempdir().unwrap();
        let bag_dir = dir.path().join("bag");
        let mut written = Vec::new();
        let mut w = DatasetWriter::create(&bag_dir, &cfg).unwrap();
        generate(&cfg, |r| {
            w.write(&r)?;
            written.push(r);
            Ok(())
        })
        .unwrap();
        w.finish().unwrap();
        let read = read_records(&bag_dir).unwrap();
        assert_eq!(read.len(), written.len());
        assert_eq!(read.last().unwrap().episode, 1);
        assert_eq!(read[3].trajectories, written[3].trajectories);
        assert_eq!(read[3].ground_truth, written[3].ground_truth);
        assert_eq!(read_dataset_config(&bag_dir).unwrap(), cfg);
        // The bag itself says what made it.
        let p =
            socialdrive_bags::Provenance::from_custom_data(BagReader::open(&bag_dir).unwrap().custom_data()).unwrap();
        assert_eq!((p.command.as_str(), p.seed, p.episodes, p.policy), ("dpl data", 1, 2, None));
        assert!(p.params.contains("episode_time: 4.0"), "{}", p.params);
    }
}

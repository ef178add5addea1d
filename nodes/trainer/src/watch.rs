//! Training on bags as they appear: the trainer node's pure part. Every directory in the
//! watched folder that holds a `metadata.yaml` is a finished bag (the recorder writes it last);
//! each is trained on once, in name order, and every update writes the next weights
//! atomically (for planners that hot-reload them) and the trainer's state (to resume).

use crate::error::TrainerError;
use crate::from_bags::{TransitionConfig, read_bag};
use crate::metrics::{RolloutStats, UpdateMetrics};
use crate::trainer::{Trainer, TrainerState};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use tracing::{info, warn};

/// What became of one bag.
#[derive(Debug, Clone)]
pub enum BagOutcome {
    /// An update was made from it.
    Trained { bag: PathBuf, stats: RolloutStats, metrics: Box<UpdateMetrics> },
    /// It gave nothing to learn from (another version's data, no complete episode, damage).
    Skipped { bag: PathBuf, reason: String },
}

/// A trainer fed by a folder of bags.
pub struct BagDirTrainer {
    pub trainer: Trainer,
    transitions: TransitionConfig,
    bag_dir: PathBuf,
    weights: PathBuf,
    state: PathBuf,
    dpl_weights: Option<String>,
    seen: BTreeSet<PathBuf>,
    pub trained: u64,
    pub skipped: u64,
}

impl BagDirTrainer {
    /// Watches `bag_dir`; writes the weights to `weights` and the state to `state`. Bags already
    /// in the folder are trained on too (a fresh trainer learns from what was recorded before).
    pub fn new(
        trainer: Trainer,
        transitions: TransitionConfig,
        bag_dir: &Path,
        weights: &Path,
        state: &Path,
        dpl_weights: Option<String>,
    ) -> Self {
        Self {
            trainer,
            transitions,
            bag_dir: bag_dir.to_owned(),
            weights: weights.to_owned(),
            state: state.to_owned(),
            dpl_weights,
            seen: BTreeSet::new(),
            trained: 0,
            skipped: 0,
        }
    }

    /// Writes the current weights (call once before the planner starts).
    pub fn publish_weights(&self) -> Result<(), TrainerError> {
        self.trainer
            .policy_file(self.dpl_weights.clone())?
            .save(&self.weights)
            .map_err(|e| TrainerError::Data(e.to_string()))
    }

    /// Finished bags not trained on yet, in name order.
    pub fn new_bags(&self) -> Vec<PathBuf> {
        let Ok(entries) = std::fs::read_dir(&self.bag_dir) else { return Vec::new() };
        let mut bags: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("metadata.yaml").is_file() && !self.seen.contains(p))
            .collect();
        bags.sort();
        bags
    }

    /// Trains on every new finished bag; returns what became of each.
    pub fn poll(&mut self) -> Vec<BagOutcome> {
        let mut out = Vec::new();
        for bag in self.new_bags() {
            self.seen.insert(bag.clone());
            let outcome = match self.train_on(&bag) {
                Ok((stats, metrics)) => {
                    self.trained += 1;
                    info!(bag = %bag.display(), version = self.trainer.version(), "trained on a bag");
                    BagOutcome::Trained { bag, stats, metrics: Box::new(metrics) }
                }
                Err(e) => {
                    self.skipped += 1;
                    warn!(bag = %bag.display(), error = %e, "bag skipped");
                    BagOutcome::Skipped { bag, reason: e.to_string() }
                }
            };
            out.push(outcome);
        }
        out
    }

    fn train_on(&mut self, bag: &Path) -> Result<(RolloutStats, UpdateMetrics), TrainerError> {
        let read = read_bag(bag, &self.transitions)?;
        if read.episodes.is_empty() {
            return Err(TrainerError::Data(format!("no complete episode ({} incomplete)", read.incomplete_episodes)));
        }
        let stats = RolloutStats::of(&read.episodes);
        let metrics = self.trainer.update(&read.episodes)?;
        // State first: after a kill between the two, the weights on disk are the previous
        // complete version and a resume redoes nothing twice.
        self.trainer.state.save(&self.state)?;
        self.publish_weights()?;
        Ok((stats, metrics))
    }

    /// The trainer's state file.
    pub fn state_path(&self) -> &Path {
        &self.state
    }

    /// Restores a trainer from its state file.
    pub fn resume_trainer(state: &Path) -> Result<Trainer, TrainerError> {
        Ok(Trainer::from_state(TrainerState::load(state)?))
    }
}

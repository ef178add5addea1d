//! Checkpoints: weights as safetensors plus a JSON sidecar (`<weights>.json`) holding the
//! model config and the data, seed and history they came from.

use crate::config::{DataConfig, ModelConfig, TrainConfig};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use socialdrive_params::{ParamsErrors, Validator};
use std::path::{Path, PathBuf};

/// Best weights so far (by validation loss).
pub const BEST_FILE: &str = "dpl.safetensors";
/// Weights after the latest epoch, with `LAST_OPTIM_FILE`: what `--resume` continues from.
pub const LAST_FILE: &str = "last.safetensors";
pub const LAST_OPTIM_FILE: &str = "last.optim.safetensors";
pub const LOSS_PLOT_FILE: &str = "loss.png";

/// Losses of one epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochStats {
    pub epoch: u32,
    /// Mean training loss over the epoch's batches (with sampled ε).
    pub train_loss: f64,
    /// Validation loss at z = μ (reconstruction + β·KL).
    pub validation_loss: f64,
    /// Validation reconstruction error (mean squared error per coordinate) [position_scale²].
    pub validation_reconstruction: f64,
    /// Validation KL per window [nats].
    pub validation_kl: f64,
    /// Wall time since training started, all sessions together [s].
    pub wall_time: f64,
}

/// What a weights file came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    pub model: ModelConfig,
    pub train: TrainConfig,
    pub data: DataConfig,
    /// Data set directory, or `in-memory` for windows simulated by the trainer.
    pub data_source: String,
    pub train_windows: usize,
    pub validation_windows: usize,
    /// Epoch these weights are from.
    pub epoch: u32,
    pub best_epoch: u32,
    pub best_validation_loss: f64,
    pub optimizer_steps: u64,
    pub history: Vec<EpochStats>,
    pub parameters: usize,
    /// Why training ended (absent while running).
    pub stopped: Option<String>,
    pub crate_version: String,
    /// Threads candle computed with (`RAYON_NUM_THREADS`): the same run on another count
    /// sums in another order, so it matches only to rounding (absent in older sidecars).
    #[serde(default)]
    pub threads: Option<usize>,
    /// The command that makes these weights again from scratch, bit for bit: the same data,
    /// seed, every config value and as many epochs, on `threads` threads (see
    /// [`Sidecar::reproduce_command`]; absent in older sidecars).
    #[serde(default)]
    pub command: Option<String>,
}

pub fn sidecar_path(weights: &Path) -> PathBuf {
    let mut s = weights.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}

impl Sidecar {
    /// The shell command that trains these weights again into `out`: every effective model,
    /// data and training value as a `-p` override (so no params file is needed), the epoch
    /// ceiling set to this sidecar's epoch, no wall-time budget (a budget stops at a
    /// machine-dependent epoch; the epoch count does not) and no early stop before it.
    pub fn reproduce_command(&self, out: &Path) -> anyhow::Result<String> {
        let mut train = self.train.clone();
        train.max_epochs = self.epoch;
        train.max_wall_time = 0.0;
        // Early stopping cannot come first: it needs `patience` epochs after the best one.
        train.patience = self.epoch.max(1);
        let mut argv: Vec<String> = ["socialdrive", "dpl", "train"].map(String::from).to_vec();
        if self.data_source == crate::cli::IN_MEMORY {
            argv.extend(["--episodes".to_owned(), self.data.episodes.to_string()]);
        } else {
            argv.extend(["--data".to_owned(), self.data_source.clone()]);
        }
        argv.extend(["--out".to_owned(), out.display().to_string()]);
        let sections: [(&str, Vec<(String, socialdrive_params::ParamValue)>); 3] = [
            ("model", socialdrive_params::flatten(&self.model).map_err(anyhow::Error::msg)?),
            ("data", socialdrive_params::flatten(&self.data).map_err(anyhow::Error::msg)?),
            ("train", socialdrive_params::flatten(&train).map_err(anyhow::Error::msg)?),
        ];
        for (section, values) in sections {
            for (key, value) in values {
                argv.extend(["-p".to_owned(), format!("{section}.{key}:={}", value.to_yaml())]);
            }
        }
        let quoted = shlex::try_join(argv.iter().map(String::as_str)).context("quoting the reproduction command")?;
        Ok(match self.threads {
            Some(n) => format!("RAYON_NUM_THREADS={n} {quoted}"),
            None => quoted,
        })
    }

    pub fn save(&self, weights: &Path) -> anyhow::Result<()> {
        let path = sidecar_path(weights);
        std::fs::write(&path, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Reads and validates the sidecar of `weights`: a config value out of range (e.g.
    /// `model.position_scale: 0`, which would turn every latent into NaN) is refused with the
    /// sidecar's path and the key.
    pub fn load(weights: &Path) -> anyhow::Result<Self> {
        let path = sidecar_path(weights);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading the sidecar {} of {}", path.display(), weights.display()))?;
        let side: Self = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let mut v = Validator::new();
        v.nested("model", &side.model);
        v.nested("data", &side.data);
        v.nested("train", &side.train);
        v.finish(&path.display().to_string()).map_err(|e| anyhow::anyhow!("{}", ParamsErrors::from(e)))?;
        Ok(side)
    }
}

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
}

pub fn sidecar_path(weights: &Path) -> PathBuf {
    let mut s = weights.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}

impl Sidecar {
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

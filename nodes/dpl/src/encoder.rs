//! The DPL node's pure part: shape-checked weights loading and one batched encoder pass per
//! `HvTrajectoryArray`, giving a `DrivingPriorArray` stamped with the input's stamp.

use crate::checkpoint::Sidecar;
use crate::config::{EncoderInput, ModelConfig};
use crate::model::{DplModel, PreparedEncoder};
use crate::weights::{Weights, WeightsError};
use crate::window::{Window, WindowBatch};
use candle_core::Device;
use socialdrive_msgs::msg::{DrivingPrior, DrivingPriorArray, HvTrajectoryArray};
use socialdrive_params::Validator;
use std::path::Path;

/// Per-window μ and σ rows.
pub type MuSigma = (Vec<Vec<f32>>, Vec<Vec<f32>>);

/// A loaded encoder.
pub struct DplEncoder {
    model: DplModel,
    /// The encoder's GRU layers prepared once (the weights never change here).
    prepared: PreparedEncoder,
    device: Device,
}

impl DplEncoder {
    /// Loads weights for `config`; an absent file, a missing or extra tensor, or a tensor of
    /// another shape is refused with an error naming the tensor and both shapes.
    /// A config that does not validate (say `position_scale: 0`) is refused first.
    pub fn from_safetensors(path: &Path, config: &ModelConfig) -> Result<Self, WeightsError> {
        let mut v = Validator::new();
        v.nested("model", config);
        v.finish("the model config")
            .map_err(|e| WeightsError::Config { path: path.to_path_buf(), errors: e.into() })?;
        let device = Device::Cpu;
        let weights = Weights::load(path, config, &device)?;
        Ok(Self::new(DplModel::new(config.clone(), weights))?)
    }

    /// Loads weights with the model config recorded in their sidecar (`<path>.json`).
    pub fn from_checkpoint(path: &Path) -> anyhow::Result<Self> {
        let side = Sidecar::load(path)?;
        Ok(Self::from_safetensors(path, &side.model)?)
    }

    pub fn new(model: DplModel) -> candle_core::Result<Self> {
        let prepared = model.prepare_encoder()?;
        Ok(DplEncoder { model, prepared, device: Device::Cpu })
    }

    pub fn model(&self) -> &DplModel {
        &self.model
    }

    /// μ and σ of each window, one batched pass (ε = 0: deterministic).
    pub fn encode(&self, windows: &[Window]) -> candle_core::Result<MuSigma> {
        if windows.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        let batch = WindowBatch::new(windows, &self.model.config, &self.device)?;
        let enc = self.model.encode_prepared(&batch, Some(&self.prepared))?;
        Ok((enc.mu.to_vec2()?, enc.sigma()?.to_vec2()?))
    }

    /// The priors of every HV of `msg`, in its order, stamped with its header.
    pub fn latents(&self, msg: &HvTrajectoryArray) -> candle_core::Result<DrivingPriorArray> {
        // Gaps ahead only for an encoder that reads them (one pass over every other HV).
        let windows = match self.model.config.encoder_input {
            EncoderInput::Positions => msg.trajectories.iter().map(Window::from_msg).collect(),
            EncoderInput::PositionsAndGapAhead => Window::all_of(msg),
        };
        let (mu, sigma) = self.encode(&windows)?;
        let priors = msg
            .trajectories
            .iter()
            .zip(mu.into_iter().zip(sigma))
            .map(|(t, (mu, sigma))| DrivingPrior { id: t.id, mu, sigma })
            .collect();
        Ok(DrivingPriorArray { header: msg.header.clone(), priors })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weights::parameter_shapes;
    use socialdrive_msgs::builtin_interfaces::Time;
    use socialdrive_msgs::msg::{HvTrajectory, Position2D};

    fn tiny() -> ModelConfig {
        ModelConfig { embedding_size: 6, hidden_size: 10, latent_size: 4, ..ModelConfig::default() }
    }

    fn message() -> HvTrajectoryArray {
        let mut msg = HvTrajectoryArray { sample_period: 0.2, ..Default::default() };
        msg.header.stamp = Time { sec: 12, nanosec: 400_000_000 };
        for (id, valid) in [(4u32, 20u8), (9, 3), (11, 0)] {
            let mut t = HvTrajectory { id, valid, ..Default::default() };
            for i in 0..valid as usize {
                t.positions[i] = Position2D { x: -40.0 + 1.5 * i as f64, y: -2.0 + id as f64 * 0.1 };
            }
            msg.trajectories.push(t);
        }
        msg
    }

    fn saved(cfg: &ModelConfig, dir: &Path) -> std::path::PathBuf {
        let path = dir.join("w.safetensors");
        Weights::init(cfg, 21, &Device::Cpu).unwrap().save(&path).unwrap();
        path
    }

    #[test]
    fn latents_are_batched_stamped_and_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny();
        let enc = DplEncoder::from_safetensors(&saved(&cfg, dir.path()), &cfg).unwrap();
        let msg = message();
        let a = enc.latents(&msg).unwrap();
        let b = enc.latents(&msg).unwrap();
        assert_eq!(a, b, "ε = 0 must give identical latents");
        assert_eq!(a.header.stamp, msg.header.stamp);
        assert_eq!(a.priors.iter().map(|p| p.id).collect::<Vec<_>>(), vec![4, 9, 11]);
        assert!(a.priors.iter().all(|p| p.mu.len() == 4 && p.sigma.iter().all(|s| *s > 0.0)));
        // One batched pass gives what each window gives alone.
        let alone = enc.latents(&HvTrajectoryArray { trajectories: vec![msg.trajectories[1].clone()], ..msg.clone() });
        let alone = alone.unwrap();
        for (x, y) in alone.priors[0].mu.iter().zip(&a.priors[1].mu) {
            assert!((x - y).abs() < 1e-5);
        }
        let empty = enc.latents(&HvTrajectoryArray::default()).unwrap();
        assert!(empty.priors.is_empty());
    }

    #[test]
    fn an_encoder_that_reads_the_gap_ahead_gets_it_from_the_message() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = ModelConfig { encoder_input: EncoderInput::PositionsAndGapAhead, ..tiny() };
        let enc = DplEncoder::from_safetensors(&saved(&cfg, dir.path()), &cfg).unwrap();
        let msg = message();
        let with_gaps = Window::all_of(&msg);
        assert!(with_gaps[1].gaps[0] < crate::features::NO_LEADER_GAP as f32, "HV 4 is ahead of HV 9");
        let mu = |ws: &[Window]| enc.encode(ws).unwrap().0;
        let got: Vec<Vec<f32>> = enc.latents(&msg).unwrap().priors.into_iter().map(|p| p.mu).collect();
        assert_eq!(got, mu(&with_gaps));
        let alone: Vec<Window> = msg.trajectories.iter().map(Window::from_msg).collect();
        assert_ne!(got[1], mu(&alone)[1], "without the gap, HV 9's latent would differ");
    }

    #[test]
    fn prepared_encoder_layers_give_the_model_s_latents_to_the_bit() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny();
        let enc = DplEncoder::from_safetensors(&saved(&cfg, dir.path()), &cfg).unwrap();
        let windows: Vec<Window> = message().trajectories.iter().map(Window::from_msg).collect();
        let (mu, sigma) = enc.encode(&windows).unwrap();
        let batch = WindowBatch::new(&windows, &cfg, &Device::Cpu).unwrap();
        let plain = enc.model().encode(&batch).unwrap();
        let bits = |rows: Vec<Vec<f32>>| rows.into_iter().flatten().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(mu), bits(plain.mu.to_vec2().unwrap()));
        assert_eq!(bits(sigma), bits(plain.sigma().unwrap().to_vec2().unwrap()));
    }

    #[test]
    fn weights_of_another_config_are_refused_by_name_and_shape() {
        let dir = tempfile::tempdir().unwrap();
        let path = saved(&tiny(), dir.path());
        let other = ModelConfig { hidden_size: 16, ..tiny() };
        let err = DplEncoder::from_safetensors(&path, &other).err().expect("must refuse").to_string();
        assert!(err.contains("tensor `enc.fc.weight` has shape [10, 10], the config expects [16, 16]"), "{err}");
        let fewer_layers = ModelConfig { gru_layers: 1, ..tiny() };
        let err = DplEncoder::from_safetensors(&path, &fewer_layers).err().unwrap().to_string();
        assert!(err.contains("unexpected tensor `dec.gru1.b_hh`"), "{err}");
        let missing = DplEncoder::from_safetensors(&dir.path().join("none.safetensors"), &tiny()).err().unwrap();
        assert!(missing.to_string().contains("none.safetensors: cannot read"), "{missing}");
        assert!(parameter_shapes(&tiny()).iter().any(|(n, _)| n == "dec.fc1.bias"));
    }
}

//! The model's named parameters: their expected shapes, seeded initialisation, and
//! shape-checked safetensors save / load.
//!
//! Names follow the architecture: `enc.embed`, `enc.gru{l}`, `enc.fc`, `enc.fc_mu`,
//! `enc.fc_logvar`, `dec.gru{l}`, `dec.fc1`, `dec.fc2`. Linear weights are (out, in) as in
//! PyTorch; a GRU layer has `w_ih` (3H, in), `w_hh` (3H, H), `b_ih`, `b_hh` (3H) with the gates
//! in PyTorch's order r, z, n.

use crate::config::ModelConfig;
use candle_core::{DType, Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What is wrong with a weights file.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    #[error("weights file {path}: cannot read: {source}")]
    Read { path: PathBuf, source: candle_core::Error },
    #[error("weights file {path}: tensor `{name}` is missing (the config expects shape {expected:?})")]
    Missing { path: PathBuf, name: String, expected: Vec<usize> },
    #[error(
        "weights file {path}: tensor `{name}` has shape {found:?}, the config expects {expected:?} \
         (were these weights trained with another model config?)"
    )]
    Shape { path: PathBuf, name: String, expected: Vec<usize>, found: Vec<usize> },
    #[error("weights file {path}: unexpected tensor `{name}` of shape {shape:?} (another model config?)")]
    Unexpected { path: PathBuf, name: String, shape: Vec<usize> },
    #[error("weights file {path}: tensor `{name}` holds non-finite values")]
    NonFinite { path: PathBuf, name: String },
    #[error("weights: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("model config for {path}: {errors}")]
    Config { path: PathBuf, errors: socialdrive_params::ParamsErrors },
}

/// Every parameter of a model of config `cfg`, with its shape, in a fixed order.
pub fn parameter_shapes(cfg: &ModelConfig) -> Vec<(String, Vec<usize>)> {
    let (e, h, m) = (cfg.embedding_size, cfg.hidden_size, cfg.latent_size);
    let mut out = Vec::new();
    let mut linear = |name: &str, out_dim: usize, in_dim: usize| {
        out.push((format!("{name}.weight"), vec![out_dim, in_dim]));
        out.push((format!("{name}.bias"), vec![out_dim]));
    };
    linear("enc.embed", e, 2 + cfg.encoder_input.extra_inputs());
    linear("enc.fc", h, h);
    linear("enc.fc_mu", m, h);
    linear("enc.fc_logvar", m, h);
    linear("dec.fc1", h, h);
    linear("dec.fc2", cfg.decoder_output.width(), h);
    for (part, first_in) in [("enc", e), ("dec", m + cfg.decoder_input.extra_inputs())] {
        for l in 0..cfg.gru_layers {
            let input = if l == 0 { first_in } else { h };
            out.push((format!("{part}.gru{l}.w_ih"), vec![3 * h, input]));
            out.push((format!("{part}.gru{l}.w_hh"), vec![3 * h, h]));
            out.push((format!("{part}.gru{l}.b_ih"), vec![3 * h]));
            out.push((format!("{part}.gru{l}.b_hh"), vec![3 * h]));
        }
    }
    out
}

/// Trainable parameters by name.
#[derive(Clone)]
pub struct Weights {
    pub vars: BTreeMap<String, Var>,
}

impl Weights {
    /// PyTorch's default initialisation (uniform in ±1/√fan_in, fan_in = the weight's input
    /// size, or the hidden size for GRU tensors) drawn from a seeded ChaCha8 stream, since
    /// candle's CPU generator cannot be seeded.
    pub fn init(cfg: &ModelConfig, seed: u64, device: &Device) -> candle_core::Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut vars = BTreeMap::new();
        for (name, shape) in parameter_shapes(cfg) {
            let fan_in = if name.contains(".gru") {
                cfg.hidden_size
            } else if name.ends_with(".weight") {
                shape[1]
            } else {
                // A linear bias shares its weight's fan-in: the weight's shape is (out, in).
                let w = name.replace(".bias", ".weight");
                parameter_shapes(cfg).into_iter().find(|(n, _)| *n == w).map(|(_, s)| s[1]).unwrap_or(1)
            };
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
            vars.insert(name, Var::from_tensor(&Tensor::from_vec(values, shape, device)?)?);
        }
        Ok(Weights { vars })
    }

    /// The tensor `name` (present by construction for every name of [`parameter_shapes`]).
    pub fn get(&self, name: &str) -> &Tensor {
        self.vars.get(name).map(|v| v.as_tensor()).unwrap_or_else(|| panic!("no parameter `{name}` (a bug)"))
    }

    pub fn all_vars(&self) -> Vec<Var> {
        self.vars.values().cloned().collect()
    }

    pub fn parameter_count(&self) -> usize {
        self.vars.values().map(|v| v.elem_count()).sum()
    }

    pub fn save(&self, path: &Path) -> candle_core::Result<()> {
        let map: std::collections::HashMap<String, Tensor> =
            self.vars.iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
        candle_core::safetensors::save(&map, path)
    }

    /// Loads `path`, requiring exactly the tensors of `cfg` with their shapes.
    pub fn load(path: &Path, cfg: &ModelConfig, device: &Device) -> Result<Self, WeightsError> {
        let mut found = candle_core::safetensors::load(path, device)
            .map_err(|source| WeightsError::Read { path: path.to_owned(), source })?;
        let mut vars = BTreeMap::new();
        for (name, expected) in parameter_shapes(cfg) {
            let Some(t) = found.remove(&name) else {
                return Err(WeightsError::Missing { path: path.to_owned(), name, expected });
            };
            if t.dims() != expected.as_slice() {
                return Err(WeightsError::Shape { path: path.to_owned(), name, expected, found: t.dims().to_vec() });
            }
            let t = t.to_dtype(DType::F32)?;
            let finite = t.flatten_all()?.to_vec1::<f32>()?.iter().all(|x| x.is_finite());
            if !finite {
                return Err(WeightsError::NonFinite { path: path.to_owned(), name });
            }
            vars.insert(name, Var::from_tensor(&t)?);
        }
        if let Some((name, t)) = found.into_iter().min_by(|a, b| a.0.cmp(&b.0)) {
            return Err(WeightsError::Unexpected { path: path.to_owned(), name, shape: t.dims().to_vec() });
        }
        Ok(Weights { vars })
    }
}

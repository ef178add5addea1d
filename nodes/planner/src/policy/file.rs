//! Policy weights on disk: one safetensors file whose header metadata carries the network's
//! config and its version, so that one atomic rename (temp file + rename) replaces both and a
//! reloading planner never sees weights with another version's config.

use super::config::PolicyConfig;
use super::net::{PolicyNet, parameter_shapes};
use candle_core::{Device, Tensor, Var};
use socialdrive_params::{Validate, Validator};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Value of the `format` metadata key (2: rows in both frames, set speed and advice).
pub const FORMAT: &str = "socialdrive-policy/2";

/// `bytes` (a safetensors file) with its header's keys in sorted order: safetensors writes the
/// metadata in `HashMap` order, which changes from run to run, and the same weights must give
/// the same bytes (a training run is reproducible to the byte). The header keeps its length,
/// so the tensor data does not move. Anything unexpected returns `bytes` unchanged.
pub fn with_sorted_header(bytes: Vec<u8>) -> Vec<u8> {
    let Some(n) = bytes.get(..8).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes) else {
        return bytes;
    };
    let Some(header) = usize::try_from(n).ok().and_then(|n| bytes.get(8..8usize.saturating_add(n))) else {
        return bytes;
    };
    let Ok(mut map) = serde_json::from_slice::<BTreeMap<String, serde_json::Value>>(header) else {
        return bytes;
    };
    if let Some(meta) = map.get_mut("__metadata__")
        && let Ok(sorted) = serde_json::from_value::<BTreeMap<String, String>>(meta.clone())
        && let Ok(v) = serde_json::to_value(sorted)
    {
        *meta = v;
    }
    let Ok(mut new) = serde_json::to_vec(&map) else { return bytes };
    if new.len() > header.len() {
        return bytes;
    }
    // safetensors pads the header with spaces; so do we, to the old length.
    new.resize(header.len(), b' ');
    let mut out = bytes;
    out[8..8 + new.len()].copy_from_slice(&new);
    out
}

/// What is wrong with a policy file.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    #[error("policy weights {path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("policy weights {path}: not a safetensors file: {message}")]
    Format { path: PathBuf, message: String },
    #[error("policy weights {path}: metadata `{key}`: {message}")]
    Metadata { path: PathBuf, key: String, message: String },
    #[error("policy weights {path}: tensor `{name}` is missing (the config expects shape {expected:?})")]
    Missing { path: PathBuf, name: String, expected: Vec<usize> },
    #[error("policy weights {path}: tensor `{name}` has shape {found:?}, the config expects {expected:?}")]
    Shape { path: PathBuf, name: String, expected: Vec<usize>, found: Vec<usize> },
    #[error("policy weights {path}: unexpected tensor `{name}` of shape {shape:?}")]
    Unexpected { path: PathBuf, name: String, shape: Vec<usize> },
    #[error("policy weights {path}: tensor `{name}` holds non-finite values")]
    NonFinite { path: PathBuf, name: String },
    #[error("policy weights {path}: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error("policy weights {path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("policy weights: {0}")]
    Candle(#[from] candle_core::Error),
}

/// A policy as stored: network, version and where its DPL latents come from.
#[derive(Debug, Clone)]
pub struct PolicyFile {
    pub net: PolicyNet,
    /// Increases with every new set of weights a trainer writes [-].
    pub version: u32,
    /// The DPL weights the policy was trained with (as given to the trainer), if any.
    pub dpl_weights: Option<String>,
    /// The reward it was trained for, φ included (`None` in files written before it was
    /// stored, and for untrained or fixed policies): `eval` and `run` score with its φ.
    pub reward: Option<socialdrive_sim::reward::RewardConfig>,
}

impl PolicyFile {
    /// Writes atomically: a temporary file in the same directory, then a rename.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let mut meta = HashMap::new();
        meta.insert("format".to_owned(), FORMAT.to_owned());
        meta.insert("version".to_owned(), self.version.to_string());
        meta.insert("config".to_owned(), serde_json::to_string(&self.net.config).expect("config serialises"));
        if let Some(d) = &self.dpl_weights {
            meta.insert("dpl_weights".to_owned(), d.clone());
        }
        if let Some(r) = &self.reward {
            meta.insert("reward".to_owned(), serde_json::to_string(r).expect("reward serialises"));
        }
        let tensors: Vec<(String, Tensor)> =
            self.net.vars.iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
        let bytes = safetensors::serialize(tensors.iter().map(|(k, t)| (k.as_str(), t)), Some(meta))
            .map_err(|e| PolicyFileError::Format { path: path.to_owned(), message: e.to_string() })?;
        let bytes = with_sorted_header(bytes);
        let write = |e| PolicyFileError::Write { path: path.to_owned(), source: e };
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().map_or("policy".into(), |n| n.to_string_lossy().into_owned());
        let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
        std::fs::write(&tmp, &bytes).map_err(write)?;
        std::fs::rename(&tmp, path).map_err(write)
    }

    /// Loads and checks a policy file: its metadata, every tensor's name and shape against the
    /// config it declares, finiteness.
    pub fn load(path: &Path, device: &Device) -> Result<Self, PolicyFileError> {
        let bytes = std::fs::read(path).map_err(|e| PolicyFileError::Read { path: path.to_owned(), source: e })?;
        Self::from_bytes(path, &bytes, device)
    }

    pub fn from_bytes(path: &Path, bytes: &[u8], device: &Device) -> Result<Self, PolicyFileError> {
        let p = || path.to_owned();
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| PolicyFileError::Format { path: p(), message: e.to_string() })?;
        let meta = header.metadata().clone().unwrap_or_default();
        let key = |k: &str| {
            meta.get(k).cloned().ok_or_else(|| PolicyFileError::Metadata {
                path: p(),
                key: k.into(),
                message: "missing (not a socialdrive policy file?)".into(),
            })
        };
        let format = key("format")?;
        if format != FORMAT {
            return Err(PolicyFileError::Metadata {
                path: p(),
                key: "format".into(),
                message: format!("`{format}`, expected `{FORMAT}`"),
            });
        }
        let version = key("version")?.parse::<u32>().map_err(|e| PolicyFileError::Metadata {
            path: p(),
            key: "version".into(),
            message: e.to_string(),
        })?;
        let config: PolicyConfig = serde_json::from_str(&key("config")?).map_err(|e| PolicyFileError::Metadata {
            path: p(),
            key: "config".into(),
            message: e.to_string(),
        })?;
        let mut v = Validator::new();
        config.validate(&mut v);
        if let Err(errors) = v.finish("policy config") {
            let message = errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ");
            return Err(PolicyFileError::Metadata { path: p(), key: "config".into(), message });
        }
        let mut tensors = candle_core::safetensors::load_buffer(bytes, device)
            .map_err(|e| PolicyFileError::Format { path: p(), message: e.to_string() })?;
        let mut vars = BTreeMap::new();
        for (name, expected) in parameter_shapes(&config) {
            let t = tensors.remove(&name).ok_or_else(|| PolicyFileError::Missing {
                path: p(),
                name: name.clone(),
                expected: expected.clone(),
            })?;
            if t.dims() != expected.as_slice() {
                return Err(PolicyFileError::Shape { path: p(), name, expected, found: t.dims().to_vec() });
            }
            let t = t.to_dtype(candle_core::DType::F32)?;
            let finite = t.flatten_all()?.to_vec1::<f32>()?.iter().all(|x| x.is_finite());
            if !finite {
                return Err(PolicyFileError::NonFinite { path: p(), name });
            }
            vars.insert(name, Var::from_tensor(&t)?);
        }
        if let Some((name, t)) = tensors.into_iter().next() {
            return Err(PolicyFileError::Unexpected { path: p(), name, shape: t.dims().to_vec() });
        }
        let reward = match meta.get("reward") {
            None => None,
            Some(text) => {
                let r: socialdrive_sim::reward::RewardConfig = serde_json::from_str(text).map_err(|e| {
                    PolicyFileError::Metadata { path: p(), key: "reward".into(), message: e.to_string() }
                })?;
                if !(r.phi.is_finite() && (0.0..=std::f64::consts::FRAC_PI_2).contains(&r.phi)) {
                    return Err(PolicyFileError::Metadata {
                        path: p(),
                        key: "reward".into(),
                        message: format!("phi = {}: must be in [0, π/2] [rad]", r.phi),
                    });
                }
                Some(r)
            }
        };
        Ok(PolicyFile {
            net: PolicyNet { config, vars },
            version,
            dpl_weights: meta.get("dpl_weights").cloned(),
            reward,
        })
    }

    /// Checks that the policy fits the scenario and, when `latent_size` is known (`Some`), the
    /// DPL model it will be fed by; a node that only sees latents per message checks them there.
    pub fn check_inputs(&self, path: &Path, rows: usize, latent_size: Option<usize>) -> Result<(), PolicyFileError> {
        let c = &self.net.config;
        let mismatch = |message: String| Err(PolicyFileError::Mismatch { path: path.to_owned(), message });
        if c.rows != rows {
            return mismatch(format!(
                "the policy reads {} rows, the scenario observes {rows} (observation.vehicles_count)",
                c.rows
            ));
        }
        if let Some(m) = latent_size
            && c.priors.uses_latent()
            && m != c.latent_size
        {
            return mismatch(format!("the policy reads latents of size {}, the DPL model gives {m}", c.latent_size));
        }
        Ok(())
    }
}

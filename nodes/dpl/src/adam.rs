//! Adam (Kingma & Ba), written out so that its moments can be saved with a checkpoint and
//! training resumed exactly (candle-nn's `AdamW` keeps them private).

use crate::weights::Weights;
use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Result, Tensor};
use std::collections::BTreeMap;
use std::path::Path;

pub struct Adam {
    /// Step size [-].
    pub learning_rate: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub epsilon: f64,
    /// Steps taken.
    pub steps: u64,
    m: BTreeMap<String, Tensor>,
    v: BTreeMap<String, Tensor>,
}

impl Adam {
    pub fn new(weights: &Weights, learning_rate: f64) -> Result<Self> {
        let mut m = BTreeMap::new();
        let mut v = BTreeMap::new();
        for (name, var) in &weights.vars {
            m.insert(name.clone(), var.zeros_like()?);
            v.insert(name.clone(), var.zeros_like()?);
        }
        Ok(Adam { learning_rate, beta1: 0.9, beta2: 0.999, epsilon: 1e-8, steps: 0, m, v })
    }

    /// One update of every parameter that has a gradient in `grads`.
    pub fn step(&mut self, weights: &Weights, grads: &GradStore) -> Result<()> {
        self.steps += 1;
        let t = self.steps as i32;
        let (c1, c2) = (1.0 - self.beta1.powi(t), 1.0 - self.beta2.powi(t));
        for (name, var) in &weights.vars {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let (Some(m), Some(v)) = (self.m.get_mut(name), self.v.get_mut(name)) else { continue };
            *m = ((&*m * self.beta1)? + (g * (1.0 - self.beta1))?)?;
            *v = ((&*v * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let update = ((&*m / c1)? / ((&*v / c2)?.sqrt()? + self.epsilon)?)?;
            var.set(&(var.as_tensor() - (update * self.learning_rate)?)?)?;
        }
        Ok(())
    }

    /// Saves the moments and the step count as safetensors.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map = std::collections::HashMap::new();
        for (k, t) in &self.m {
            map.insert(format!("m.{k}"), t.clone());
        }
        for (k, t) in &self.v {
            map.insert(format!("v.{k}"), t.clone());
        }
        map.insert("steps".to_string(), Tensor::new(&[self.steps as f64], &Device::Cpu)?);
        candle_core::safetensors::save(&map, path)
    }

    /// Restores the moments saved by [`Adam::save`] for the same parameters.
    pub fn load(&mut self, path: &Path) -> anyhow::Result<()> {
        let mut map = candle_core::safetensors::load(path, &Device::Cpu)?;
        for (prefix, store) in [("m", &mut self.m), ("v", &mut self.v)] {
            for (k, t) in store.iter_mut() {
                let name = format!("{prefix}.{k}");
                let saved = map
                    .remove(&name)
                    .ok_or_else(|| anyhow::anyhow!("{}: optimiser state `{name}` is missing", path.display()))?;
                if saved.dims() != t.dims() {
                    anyhow::bail!(
                        "{}: optimiser state `{name}` has shape {:?}, the model needs {:?}",
                        path.display(),
                        saved.dims(),
                        t.dims()
                    );
                }
                *t = saved.to_dtype(DType::F32)?;
            }
        }
        let steps = map.remove("steps").ok_or_else(|| anyhow::anyhow!("{}: `steps` is missing", path.display()))?;
        self.steps = steps.to_vec1::<f64>()?.first().copied().unwrap_or(0.0) as u64;
        Ok(())
    }
}

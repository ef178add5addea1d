//! Adam (Kingma & Ba 2015) over a policy network's parameters, with global gradient-norm
//! clipping, written out so that its moments and step count can be saved and restored
//! exactly (candle-nn's `AdamW` keeps them private and clips nothing).

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor};
use socialdrive_planner::policy::PolicyNet;
use std::collections::BTreeMap;

/// Adam's state for one network.
#[derive(Debug, Clone)]
pub struct Adam {
    /// Step size [-].
    pub learning_rate: f64,
    /// Decay of the first moment [-].
    pub beta1: f64,
    /// Decay of the second moment [-].
    pub beta2: f64,
    /// Added to √v̂ [-].
    pub epsilon: f64,
    /// Steps taken [-].
    pub steps: u64,
    /// First moments by parameter name.
    pub m: BTreeMap<String, Tensor>,
    /// Second moments by parameter name.
    pub v: BTreeMap<String, Tensor>,
}

impl Adam {
    /// Zero moments for every parameter of `net`; β = (0.9, 0.999).
    pub fn new(net: &PolicyNet, learning_rate: f64, epsilon: f64) -> Result<Self> {
        let mut m = BTreeMap::new();
        let mut v = BTreeMap::new();
        for (name, var) in &net.vars {
            m.insert(name.clone(), var.zeros_like()?);
            v.insert(name.clone(), var.zeros_like()?);
        }
        Ok(Adam { learning_rate, beta1: 0.9, beta2: 0.999, epsilon, steps: 0, m, v })
    }

    /// One step on every parameter of `net` that has a gradient, the gradients first scaled
    /// so that their global L2 norm is at most `max_grad_norm` (as PyTorch's
    /// `clip_grad_norm_`: factor max_norm / (norm + 1e-6) when above). Returns the norm before
    /// clipping.
    pub fn step(&mut self, net: &PolicyNet, grads: &GradStore, max_grad_norm: f64) -> Result<f64> {
        let mut sq = 0.0f64;
        for var in net.vars.values() {
            if let Some(g) = grads.get(var.as_tensor()) {
                sq += f64::from(g.sqr()?.sum_all()?.to_scalar::<f32>()?);
            }
        }
        let norm = sq.sqrt();
        let scale = if norm > max_grad_norm { max_grad_norm / (norm + 1e-6) } else { 1.0 };
        self.steps += 1;
        let t = self.steps as i32;
        let (c1, c2) = (1.0 - self.beta1.powi(t), 1.0 - self.beta2.powi(t));
        for (name, var) in &net.vars {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = if scale == 1.0 { g.clone() } else { (g * scale)? };
            let (Some(m), Some(v)) = (self.m.get_mut(name), self.v.get_mut(name)) else { continue };
            *m = ((&*m * self.beta1)? + (&g * (1.0 - self.beta1))?)?;
            *v = ((&*v * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let update = ((&*m / c1)? / ((&*v / c2)?.sqrt()? + self.epsilon)?)?;
            var.set(&(var.as_tensor() - (update * self.learning_rate)?)?)?;
        }
        Ok(norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use socialdrive_planner::policy::PolicyConfig;

    fn one_parameter(x: f32) -> PolicyNet {
        let var = Var::from_tensor(&Tensor::new(&[x], &Device::Cpu).unwrap()).unwrap();
        PolicyNet { config: PolicyConfig::default(), vars: [("w".to_string(), var)].into_iter().collect() }
    }

    #[test]
    fn first_step_moves_by_the_learning_rate_and_clipping_reports_the_norm() {
        // Adam's first step is lr · g/|g| whatever the gradient's size.
        let net = one_parameter(1.0);
        let mut adam = Adam::new(&net, 0.1, 1e-8).unwrap();
        let w = net.vars["w"].as_tensor();
        let loss = (w.sqr().unwrap() * 5.0).unwrap().sum_all().unwrap(); // d/dw = 10 w = 10
        let norm = adam.step(&net, &loss.backward().unwrap(), 0.5).unwrap();
        assert!((norm - 10.0).abs() < 1e-6, "{norm}");
        let after = net.vars["w"].as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((after - 0.9).abs() < 1e-6, "{after}");
        assert_eq!(adam.steps, 1);
    }
}

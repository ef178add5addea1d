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
    /// so that their L2 norm is at most `max_grad_norm` (as PyTorch's `clip_grad_norm_`:
    /// factor max_norm / (norm + 1e-6) when above). With a separate critic
    /// (`PolicyConfig::separate_critic`) the actor's and the critic's parameters are clipped
    /// each on their own norm, so a large value loss does not shrink the policy's step; with a
    /// shared trunk the norm is global. Returns the norm(s) before clipping.
    pub fn step(&mut self, net: &PolicyNet, grads: &GradStore, max_grad_norm: f64) -> Result<GradNorms> {
        let separate = net.config.separate_critic;
        let group = |name: &str| separate && PolicyNet::is_critic_parameter(name);
        let (mut sq_actor, mut sq_critic) = (0.0f64, 0.0f64);
        for (name, var) in &net.vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                let sq = f64::from(g.sqr()?.sum_all()?.to_scalar::<f32>()?);
                if group(name) { sq_critic += sq } else { sq_actor += sq }
            }
        }
        let scale_of = |norm: f64| if norm > max_grad_norm { max_grad_norm / (norm + 1e-6) } else { 1.0 };
        let (actor, critic) = (sq_actor.sqrt(), sq_critic.sqrt());
        let (scale_actor, scale_critic) = (scale_of(actor), scale_of(critic));
        self.steps += 1;
        let t = self.steps as i32;
        let (c1, c2) = (1.0 - self.beta1.powi(t), 1.0 - self.beta2.powi(t));
        for (name, var) in &net.vars {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let scale = if group(name) { scale_critic } else { scale_actor };
            let g = if scale == 1.0 { g.clone() } else { (g * scale)? };
            let (Some(m), Some(v)) = (self.m.get_mut(name), self.v.get_mut(name)) else { continue };
            *m = ((&*m * self.beta1)? + (&g * (1.0 - self.beta1))?)?;
            *v = ((&*v * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let update = ((&*m / c1)? / ((&*v / c2)?.sqrt()? + self.epsilon)?)?;
            var.set(&(var.as_tensor() - (update * self.learning_rate)?)?)?;
        }
        Ok(GradNorms { actor, critic: separate.then_some(critic) })
    }
}

/// Gradient L2 norms of one step, before clipping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradNorms {
    /// The whole network's (shared trunk), or the actor's alone (separate critic) [-].
    pub actor: f64,
    /// The critic's, when it is a network of its own [-].
    pub critic: Option<f64>,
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
        let norm = adam.step(&net, &loss.backward().unwrap(), 0.5).unwrap().actor;
        assert!((norm - 10.0).abs() < 1e-6, "{norm}");
        let after = net.vars["w"].as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((after - 0.9).abs() < 1e-6, "{after}");
        assert_eq!(adam.steps, 1);
    }
}

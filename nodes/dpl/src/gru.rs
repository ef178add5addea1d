//! A GRU layer written from fused gate matmuls (PyTorch's equations, gates r, z, n):
//!
//! ```text
//! r = σ(W_ir x + b_ir + W_hr h + b_hr)      z = σ(W_iz x + b_iz + W_hz h + b_hz)
//! n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))      h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! The input projection of all steps is one matmul; each step does one (B, H) × (H, 3H)
//! matmul. candle's built-in `GRU` does three per step and its `seq` grows the backward
//! pass with T² (measured with candle 0.11). An optional mask holds the state at invalid steps; the
//! encoder instead picks each window's state at its last valid step, which costs one
//! product instead of four operations per step.

use candle_core::{D, Result, Tensor};

/// The four tensors of one layer, borrowed from the model's weights.
pub struct GruLayer<'a> {
    pub w_ih: &'a Tensor,
    pub w_hh: &'a Tensor,
    pub b_ih: &'a Tensor,
    pub b_hh: &'a Tensor,
}

/// What a layer reads at each step.
pub enum GruInput<'a> {
    /// A different input per step, (B, T, I).
    Sequence(&'a Tensor),
    /// The same input at each of `steps` steps, (B, I): projected once.
    Constant { input: &'a Tensor, steps: usize },
}

impl GruLayer<'_> {
    fn hidden(&self) -> Result<usize> {
        self.w_hh.dim(1)
    }

    /// Runs the layer from a zero state; `mask` (B, T), 1 where a step is valid, freezes
    /// the state elsewhere. Returns the state after every step, each (B, H).
    pub fn run(&self, input: GruInput<'_>, mask: Option<&Tensor>) -> Result<Vec<Tensor>> {
        let h_size = self.hidden()?;
        let (batch, steps) = match &input {
            GruInput::Sequence(x) => (x.dim(0)?, x.dim(1)?),
            GruInput::Constant { input, steps } => (input.dim(0)?, *steps),
        };
        // Input projections: (B, T, 3H) or, for a constant input, (B, 3H).
        let projected = match &input {
            GruInput::Sequence(x) => {
                let i = x.dim(2)?;
                let flat = x.contiguous()?.reshape((batch * steps, i))?;
                flat.matmul(&self.w_ih.t()?)?.broadcast_add(self.b_ih)?.reshape((batch, steps, 3 * h_size))?
            }
            GruInput::Constant { input, .. } => {
                input.contiguous()?.matmul(&self.w_ih.t()?)?.broadcast_add(self.b_ih)?
            }
        };
        let w_hh_t = self.w_hh.t()?;
        let mut h = Tensor::zeros((batch, h_size), projected.dtype(), projected.device())?;
        let mut outputs = Vec::with_capacity(steps);
        for t in 0..steps {
            let gx = match &input {
                GruInput::Sequence(_) => projected.narrow(1, t, 1)?.squeeze(1)?,
                GruInput::Constant { .. } => projected.clone(),
            };
            let gh = h.matmul(&w_hh_t)?.broadcast_add(self.b_hh)?;
            // r and z share one sigmoid over the first 2H columns.
            let rz = candle_nn::ops::sigmoid(
                &(gx.narrow(D::Minus1, 0, 2 * h_size)? + gh.narrow(D::Minus1, 0, 2 * h_size)?)?,
            )?;
            let r = rz.narrow(D::Minus1, 0, h_size)?;
            let z = rz.narrow(D::Minus1, h_size, h_size)?;
            let gate_n = |g: &Tensor| g.narrow(D::Minus1, 2 * h_size, h_size);
            let n = (gate_n(&gx)? + (r * gate_n(&gh)?)?)?.tanh()?;
            // h' = n + z ⊙ (h − n)
            let next = (&n + (z * (&h - &n)?)?)?;
            h = match mask {
                Some(m) => {
                    let m_t = m.narrow(1, t, 1)?; // (B, 1)
                    (&h + m_t.broadcast_mul(&(next - &h)?)?)?
                }
                None => next,
            };
            outputs.push(h.clone());
        }
        Ok(outputs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    /// One step of a 1-unit GRU against the equations evaluated by hand.
    #[test]
    fn one_step_matches_the_equations() {
        let d = Device::Cpu;
        let w_ih = Tensor::new(&[[0.5f32], [-0.3], [0.8]], &d).unwrap();
        let w_hh = Tensor::new(&[[0.1f32], [0.2], [-0.4]], &d).unwrap();
        let b_ih = Tensor::new(&[0.05f32, -0.1, 0.2], &d).unwrap();
        let b_hh = Tensor::new(&[0.0f32, 0.1, -0.05], &d).unwrap();
        let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b_ih, b_hh: &b_hh };
        let x = Tensor::new(&[[[2.0f32], [1.0]]], &d).unwrap(); // B=1, T=2, I=1
        let out = layer.run(GruInput::Sequence(&x), None).unwrap();
        let sig = |v: f32| 1.0 / (1.0 + (-v).exp());
        let step = |h: f32, x: f32| {
            let r = sig(0.5 * x + 0.05 + 0.1 * h);
            let z = sig(-0.3 * x - 0.1 + 0.2 * h + 0.1);
            let n = (0.8 * x + 0.2 + r * (-0.4 * h - 0.05)).tanh();
            (1.0 - z) * n + z * h
        };
        let h1 = step(0.0, 2.0);
        let h2 = step(h1, 1.0);
        let got: Vec<f32> = out.iter().map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0]).collect();
        assert!((got[0] - h1).abs() < 1e-6 && (got[1] - h2).abs() < 1e-6, "{got:?} vs {h1} {h2}");
    }

    #[test]
    fn masked_steps_hold_the_state() {
        let d = Device::Cpu;
        let w_ih = Tensor::ones((3, 1), candle_core::DType::F32, &d).unwrap();
        let w_hh = Tensor::ones((3, 1), candle_core::DType::F32, &d).unwrap();
        let b = Tensor::zeros(3, candle_core::DType::F32, &d).unwrap();
        let layer = GruLayer { w_ih: &w_ih, w_hh: &w_hh, b_ih: &b, b_hh: &b };
        let x = Tensor::new(&[[[1.0f32], [5.0], [7.0]]], &d).unwrap();
        let mask = Tensor::new(&[[1.0f32, 0.0, 0.0]], &d).unwrap();
        let out = layer.run(GruInput::Sequence(&x), Some(&mask)).unwrap();
        let v: Vec<f32> = out.iter().map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0]).collect();
        assert!(v[0] != 0.0);
        assert_eq!(v[0], v[1]);
        assert_eq!(v[1], v[2]);
    }
}

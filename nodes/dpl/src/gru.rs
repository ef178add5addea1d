//! A GRU layer (PyTorch's equations, gates r, z, n):
//!
//! ```text
//! r = σ(W_ir x + b_ir + W_hr h + b_hr)      z = σ(W_iz x + b_iz + W_hz h + b_hz)
//! n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))      h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! Two implementations of the same layer over the same weights. [`GruLayer::run`] is the
//! reference, op by op under candle's autograd: the input projection of all steps is one
//! matmul, then each step does one (B, H) × (H, 3H) matmul and about ten element-wise ops
//! (each a fresh tensor, forward and backward). [`GruLayer::run_fused`] computes the same
//! input projection and runs the whole recurrence as one op with a hand-written backward
//! pass ([`crate::fused_gru`]). candle's built-in `GRU` does three matmuls per step and its
//! `seq` makes the backward pass grow with T² (measured on this project's machine), hence
//! neither uses it.
//!
//! An optional mask holds the state at invalid steps; the encoder instead picks each
//! window's state at its last valid step, which costs one product instead of four
//! operations per step.

use crate::fused_gru::gru_sequence;
use candle_core::{D, Result, Tensor};
use serde::{Deserialize, Serialize};

/// Which implementation runs the GRU layers (the weights and equations are the same).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GruImpl {
    /// The whole recurrence of a layer as one op with a hand-written backward pass.
    #[default]
    Fused,
    /// Op by op under candle's autograd: slower, kept as the reference.
    Reference,
}

/// The four tensors of one layer, borrowed from the model's weights.
pub struct GruLayer<'a> {
    pub w_ih: &'a Tensor,
    pub w_hh: &'a Tensor,
    pub b_ih: &'a Tensor,
    pub b_hh: &'a Tensor,
}

/// What a layer reads at each step.
pub enum GruInput<'a> {
    /// A different input per step: (B, T, I) for the reference [`GruLayer::run`], time-major
    /// (T, B, I) for [`GruLayer::run_fused`] and [`GruLayer::run_with`].
    Sequence(&'a Tensor),
    /// A different input per step as time-major rows, (T·B, I), row t·B + b = sequence b at
    /// step t (what the fused layer returns, so layers stack without reshapes); not for the
    /// reference [`GruLayer::run`].
    Rows { input: &'a Tensor, steps: usize },
    /// The same input at each of `steps` steps, (B, I): projected once.
    Constant { input: &'a Tensor, steps: usize },
}

impl GruLayer<'_> {
    fn hidden(&self) -> Result<usize> {
        self.w_hh.dim(1)
    }

    /// Runs the layer with [`GruImpl`] `how` from a zero state, time-major: a
    /// [`GruInput::Sequence`] is (T, B, I), `mask` (T, B); returns the state after every step
    /// as rows, (T·B, H).
    pub fn run_with(&self, how: GruImpl, input: GruInput<'_>, mask: Option<&Tensor>) -> Result<Tensor> {
        match how {
            GruImpl::Fused => self.run_fused(input, mask, None),
            GruImpl::Reference => {
                let batch_major = match &input {
                    GruInput::Sequence(x) => Some(x.transpose(0, 1)?),
                    GruInput::Rows { input, steps } => {
                        let (rows, i) = input.dims2()?;
                        Some(input.reshape((*steps, rows / (*steps).max(1), i))?.transpose(0, 1)?)
                    }
                    GruInput::Constant { .. } => None,
                };
                let input = match (&batch_major, input) {
                    (Some(x), _) => GruInput::Sequence(x),
                    (None, constant) => constant,
                };
                let mask = mask.map(|m| m.t()).transpose()?;
                let states = Tensor::stack(&self.run(input, mask.as_ref(), None)?, 0)?;
                let (t, b, h) = states.dims3()?;
                states.reshape((t * b, h))
            }
        }
    }

    /// The fused implementation (one op, [`crate::fused_gru`]), time-major: a
    /// [`GruInput::Sequence`] is (T, B, I), `mask` (T, B), 1 where a step is valid, `h0`
    /// (B, H) or zeros; returns the state after every step as rows, (T·B, H).
    pub fn run_fused(&self, input: GruInput<'_>, mask: Option<&Tensor>, h0: Option<&Tensor>) -> Result<Tensor> {
        gru_sequence(self, &input, h0, mask)
    }

    /// The reference implementation, op by op and batch-major: a [`GruInput::Sequence`] is
    /// (B, T, I), `mask` (B, T), 1 where a step is valid, freezes the state elsewhere, `h0`
    /// (B, H) or zeros. Returns the state after every step, each (B, H).
    pub fn run(&self, input: GruInput<'_>, mask: Option<&Tensor>, h0: Option<&Tensor>) -> Result<Vec<Tensor>> {
        let h_size = self.hidden()?;
        let g = 3 * h_size;
        // Input projections: (B, T, 3H) or, for a constant input, (B, 3H).
        let (batch, steps, projected) = match &input {
            GruInput::Sequence(x) => {
                let (b, t, i) = x.dims3()?;
                let flat = x.contiguous()?.reshape((b * t, i))?;
                (b, t, flat.matmul(&self.w_ih.t()?)?.broadcast_add(self.b_ih)?.reshape((b, t, g))?)
            }
            GruInput::Constant { input, steps } => {
                (input.dim(0)?, *steps, input.contiguous()?.matmul(&self.w_ih.t()?)?.broadcast_add(self.b_ih)?)
            }
            GruInput::Rows { .. } => candle_core::bail!("the reference GRU reads (B, T, I) sequences, not rows"),
        };
        let w_hh_t = self.w_hh.t()?;
        let mut h = match h0 {
            Some(h0) => h0.clone(),
            None => Tensor::zeros((batch, h_size), projected.dtype(), projected.device())?,
        };
        let mut outputs = Vec::with_capacity(steps);
        for t in 0..steps {
            let gx = match &input {
                GruInput::Constant { .. } => projected.clone(),
                _ => projected.narrow(1, t, 1)?.squeeze(1)?,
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
        let out = layer.run(GruInput::Sequence(&x), None, None).unwrap();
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
        let out = layer.run(GruInput::Sequence(&x), Some(&mask), None).unwrap();
        let v: Vec<f32> = out.iter().map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0]).collect();
        assert!(v[0] != 0.0);
        assert_eq!(v[0], v[1]);
        assert_eq!(v[1], v[2]);
    }
}

//! A GRU layer's recurrence over a whole window as one candle op ([`CustomOp3`]) with a
//! hand-written backward pass through time ([`crate::gru_kernel`]).
//!
//! The input projections of all steps (`gx` = W_ih x) are one ordinary candle matmul,
//! whose gradient candle's autograd handles; the op takes `gx`, the packed parameters
//! [W_hh | b_hh | b_ih] and the initial state, and returns the state after every step.
//! Sequences are time-major, (T, B, ·), as in PyTorch's default: each step is then one
//! contiguous block. Its gradients reach `gx`, W_hh, b_hh, b_ih and h0. The op-by-op layer in
//! [`crate::gru`] stays as the reference the tests compare it with.
//!
//! CPU and f32 only (the crate runs on CPU); a tensor of another dtype or device is refused
//! with an error, as are inconsistent shapes.

use crate::gru_kernel::{self, Dims, Saved};
use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp3, DType, Layout, Result, Shape, Tensor, bail};
use std::sync::{Arc, Mutex};

/// The op: sizes, the optional step mask and, after a forward pass that will be
/// differentiated, the gates it saved for the backward pass.
struct GruSequence {
    dims: Dims,
    /// (T, B), 1 where a step is valid; the state is held at other steps.
    mask: Option<Vec<f32>>,
    keep: bool,
    saved: Mutex<Option<Saved>>,
}

fn contiguous_f32<'a>(s: &'a CpuStorage, l: &Layout, what: &str, len: usize) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { bail!("fused GRU: {what} must be f32, not {:?}", s.dtype()) };
    let Some((start, end)) = l.contiguous_offsets() else { bail!("fused GRU: {what} must be contiguous") };
    if end - start != len {
        bail!("fused GRU: {what} has {} elements, expected {len}", end - start);
    }
    Ok(&v[start..end])
}

fn tensor_f32(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

impl CustomOp3 for GruSequence {
    fn name(&self) -> &'static str {
        "gru-sequence"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = self.dims;
        let gx = contiguous_f32(s1, l1, "input projections", d.gx_len())?;
        let p = contiguous_f32(s2, l2, "[W_hh | b_hh | b_ih]", d.p_len())?;
        let h0 = contiguous_f32(s3, l3, "initial state", d.batch * d.hidden)?;
        let (out, saved) = gru_kernel::forward(d, gx, p, h0, self.mask.as_deref(), self.keep);
        *self.saved.lock().unwrap_or_else(|e| e.into_inner()) = saved;
        Ok((CpuStorage::F32(out), Shape::from((d.steps, d.batch, d.hidden))))
    }

    fn bwd(
        &self,
        gx: &Tensor,
        p: &Tensor,
        h0: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = self.dims;
        let (p_v, h0_v) = (tensor_f32(p)?, tensor_f32(h0)?);
        let (out, grad_out) = (tensor_f32(res)?, tensor_f32(grad_res)?);
        let mut guard = self.saved.lock().unwrap_or_else(|e| e.into_inner());
        if guard.is_none() {
            // Forward ran without keeping the gates: recompute them.
            let gx_v = tensor_f32(gx)?;
            *guard = gru_kernel::forward(d, &gx_v, &p_v, &h0_v, self.mask.as_deref(), true).1;
        }
        let Some(saved) = guard.as_ref() else { bail!("fused GRU: no saved gates (a bug)") };
        let g = gru_kernel::backward(d, &p_v, &h0_v, self.mask.as_deref(), &out, saved, &grad_out);
        let dev = gx.device();
        Ok((
            Some(Tensor::from_vec(g.gx, gx.shape(), dev)?),
            Some(Tensor::from_vec(g.p, p.shape(), dev)?),
            Some(Tensor::from_vec(g.h0, h0.shape(), dev)?),
        ))
    }
}

/// The state after every step, (T, B, H), of a GRU layer whose input projections without
/// bias (W_ih x) are `gx`: (T, B, 3H), or (B, 3H) read at each of `steps` steps (then
/// `steps` is required; for (T, B, 3H) it must be `None` or T). `w_hh` (3H, H), `b_hh` and
/// `b_ih` (3H) as in PyTorch (gates r, z, n); `h0` (B, H) defaults to zeros; `mask` (T, B),
/// 1 where a step is valid, holds the state at the other steps.
pub fn gru_sequence(
    gx: &Tensor,
    w_hh: &Tensor,
    b_hh: &Tensor,
    b_ih: &Tensor,
    h0: Option<&Tensor>,
    steps: Option<usize>,
    mask: Option<&Tensor>,
) -> Result<Tensor> {
    let (g, hidden) = w_hh.dims2()?;
    if g != 3 * hidden {
        bail!("fused GRU: w_hh has shape {:?}, expected (3H, H)", w_hh.dims());
    }
    for (what, b) in [("b_hh", b_hh), ("b_ih", b_ih)] {
        if b.dims() != [g] {
            bail!("fused GRU: {what} has shape {:?}, expected [{g}]", b.dims());
        }
    }
    let (batch, steps, constant_input) = match (gx.dims(), steps) {
        (&[t, b, gg], s) if gg == g && s.is_none_or(|s| s == t) => (b, t, false),
        (&[b, gg], Some(s)) if gg == g => (b, s, true),
        (dims, s) => bail!("fused GRU: input projections of shape {dims:?} (steps {s:?}) do not fit 3H = {g}"),
    };
    for (what, t) in [("input projections", gx), ("w_hh", w_hh), ("b_hh", b_hh), ("b_ih", b_ih)] {
        if t.dtype() != DType::F32 {
            bail!("fused GRU: {what} must be f32, not {:?}", t.dtype());
        }
    }
    let dims = Dims { batch, steps, hidden, constant_input };
    let h0 = match h0 {
        Some(h) if h.dims() == [batch, hidden] => h.contiguous()?,
        Some(h) => bail!("fused GRU: h0 has shape {:?}, expected [{batch}, {hidden}]", h.dims()),
        None => Tensor::zeros((batch, hidden), DType::F32, gx.device())?,
    };
    let mask = match mask {
        Some(m) if m.dims() == [steps, batch] => Some(tensor_f32(&m.to_dtype(DType::F32)?)?),
        Some(m) => bail!("fused GRU: mask has shape {:?}, expected [{steps}, {batch}]", m.dims()),
        None => None,
    };
    let p = Tensor::cat(&[w_hh, &b_hh.unsqueeze(1)?, &b_ih.unsqueeze(1)?], 1)?;
    let gx = gx.contiguous()?;
    let keep = gx.track_op() || p.track_op() || h0.track_op();
    let op = GruSequence { dims, mask, keep, saved: Mutex::new(None) };
    if keep { gx.apply_op3_arc(&p, &h0, Arc::new(Box::new(op))) } else { gx.apply_op3_no_bwd(&p, &h0, &op) }
}

#[cfg(test)]
#[path = "fused_gru_tests.rs"]
mod tests;

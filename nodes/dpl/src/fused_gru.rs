//! A GRU layer over a whole window as one candle op ([`CustomOp3`]) with a hand-written
//! backward pass through time ([`crate::gru_kernel`]).
//!
//! The op takes the layer's input, its parameters packed as one tensor [W_ih | W_hh | b_hh |
//! b_ih] (a `cat`, whose gradient candle splits back) and the initial state, and returns the
//! state after every step; its gradients reach the input, all four parameters and h0.
//! Sequences are time-major rows, (T·B, ·) with row t·B + b = sequence b at step t, so each
//! step is one contiguous block and no reshape sits between layers (each would cost candle a
//! copy of its gradient). The op-by-op layer in [`crate::gru`] stays as the reference the
//! tests compare it with.
//!
//! Inference (a call with [`prepare`]d parameters, or one nothing tracks) skips the op: the
//! same forward pass runs on the prepared, transposed weights and keeps no gates, giving
//! the op's outputs to the bit.
//!
//! CPU and f32 only (the crate runs on CPU); a tensor of another dtype or device is refused
//! with an error, as are inconsistent shapes.

use crate::gru::{GruInput, GruLayer};
use crate::gru_kernel::{self, Dims, Prepared, Saved};
use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp3, DType, Layout, Result, Shape, Storage, Tensor, bail};
use std::sync::{Arc, Mutex};

/// The op: sizes, the optional step mask and, after a forward pass that will be
/// differentiated, the gates it saved for the backward pass.
struct GruSequence {
    dims: Dims,
    /// (T, B), 1 where a step is valid; the state is held at other steps.
    mask: Option<Vec<f32>>,
    /// Whether the forward pass keeps the gates (always, now that inference skips the op).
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

/// The elements of a contiguous CPU f32 tensor's storage, borrowed in place.
fn storage_f32<'a>(s: &'a Storage, l: &Layout, what: &str, len: usize) -> Result<&'a [f32]> {
    let Storage::Cpu(cpu) = s else { bail!("fused GRU: {what} must be on the CPU") };
    contiguous_f32(cpu, l, what, len)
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
        let x = contiguous_f32(s1, l1, "input", d.x_len())?;
        let p = contiguous_f32(s2, l2, "parameters", d.p_len())?;
        let h0 = contiguous_f32(s3, l3, "initial state", d.batch * d.hidden)?;
        let (out, saved) = gru_kernel::forward(d, x, &Prepared::from_packed(d, p), h0, self.mask.as_deref(), self.keep);
        *self.saved.lock().unwrap_or_else(|e| e.into_inner()) = saved;
        Ok((CpuStorage::F32(out), Shape::from((d.steps * d.batch, d.hidden))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        p: &Tensor,
        h0: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = self.dims;
        // Borrowed in place: the inputs are contiguous (made so before the op); the gradient
        // may not be.
        let grad_res = grad_res.contiguous()?;
        let (sx, lx) = x.storage_and_layout();
        let (sp, lp) = p.storage_and_layout();
        let (sh, lh) = h0.storage_and_layout();
        let (so, lo) = res.storage_and_layout();
        let (sg, lg) = grad_res.storage_and_layout();
        let x_v = storage_f32(&sx, lx, "input", d.x_len())?;
        let p_v = storage_f32(&sp, lp, "parameters", d.p_len())?;
        let h0_v = storage_f32(&sh, lh, "initial state", d.batch * d.hidden)?;
        let out = storage_f32(&so, lo, "output", d.out_len())?;
        let grad_out = storage_f32(&sg, lg, "output gradient", d.out_len())?;
        // Taken, so that the gates are freed with the gradients; a second backward pass
        // over the same graph recomputes them.
        let taken = self.saved.lock().unwrap_or_else(|e| e.into_inner()).take();
        let saved = match taken {
            Some(s) => s,
            None => {
                match gru_kernel::forward(d, x_v, &Prepared::from_packed(d, p_v), h0_v, self.mask.as_deref(), true).1 {
                    Some(s) => s,
                    None => bail!("fused GRU: no saved gates (a bug)"),
                }
            }
        };
        let g = gru_kernel::backward(d, x_v, p_v, h0_v, self.mask.as_deref(), out, &saved, grad_out);
        drop(saved);
        let dev = x.device();
        Ok((
            Some(Tensor::from_vec(g.x, x.shape(), dev)?),
            Some(Tensor::from_vec(g.p, p.shape(), dev)?),
            Some(Tensor::from_vec(g.h0, h0.shape(), dev)?),
        ))
    }
}

/// Runs `layer` over `input` as one op: a [`GruInput::Rows`] (T·B, I) of time-major rows, a
/// time-major [`GruInput::Sequence`] (T, B, I), or a [`GruInput::Constant`] (B, I) read at
/// every step. `h0` (B, H) defaults to zeros; `mask` (T, B), 1 where a step is valid, holds
/// the state at the other steps. Returns the state after every step as rows, (T·B, H).
pub fn gru_sequence(
    layer: &GruLayer<'_>,
    input: &GruInput<'_>,
    h0: Option<&Tensor>,
    mask: Option<&Tensor>,
) -> Result<Tensor> {
    gru_sequence_prepared(layer, None, input, h0, mask)
}

/// `layer`'s parameters prepared for [`gru_sequence_prepared`] (transposed copies).
pub fn prepare(layer: &GruLayer<'_>) -> Result<Prepared> {
    let v = |t: &Tensor| tensor_f32(&t.to_dtype(DType::F32)?);
    let (w_ih, w_hh, b_ih, b_hh) = (v(layer.w_ih)?, v(layer.w_hh)?, v(layer.b_ih)?, v(layer.b_hh)?);
    match Prepared::from_parts(&w_ih, &w_hh, &b_ih, &b_hh) {
        Some(p) => Ok(p),
        None => bail!(
            "fused GRU: parameters of shapes {:?}, {:?}, {:?}, {:?} are not one layer's",
            layer.w_ih.dims(),
            layer.w_hh.dims(),
            layer.b_ih.dims(),
            layer.b_hh.dims()
        ),
    }
}

/// [`gru_sequence`] with `layer`'s parameters already [`prepare`]d, for an encoder whose
/// weights do not change (`prepared` must hold `layer`'s current values): inference, its
/// result is not differentiated. It runs outside candle's op machinery, as does any call
/// that nothing tracks, with the same products in the same order as the op, so its
/// results are the same to the bit.
pub fn gru_sequence_prepared(
    layer: &GruLayer<'_>,
    prepared: Option<&Prepared>,
    input: &GruInput<'_>,
    h0: Option<&Tensor>,
    mask: Option<&Tensor>,
) -> Result<Tensor> {
    let (g, hidden) = layer.w_hh.dims2()?;
    if g != 3 * hidden {
        bail!("fused GRU: w_hh has shape {:?}, expected (3H, H)", layer.w_hh.dims());
    }
    let (x, steps, constant_input) = match *input {
        GruInput::Rows { input, steps } => (input.clone(), steps, false),
        GruInput::Sequence(x) => {
            let (t, b, i) = x.dims3()?;
            (x.contiguous()?.reshape((t * b, i))?, t, false)
        }
        GruInput::Constant { input, steps } => (input.clone(), steps, true),
    };
    let (rows, input_size) = x.dims2()?;
    if steps == 0 {
        bail!("fused GRU: a sequence needs at least one step");
    }
    let batch = if constant_input { rows } else { rows / steps };
    if !constant_input && rows % steps != 0 {
        bail!("fused GRU: {rows} input rows are not {steps} steps of a batch");
    }
    for (what, t, want) in
        [("w_ih", layer.w_ih, vec![g, input_size]), ("b_ih", layer.b_ih, vec![g]), ("b_hh", layer.b_hh, vec![g])]
    {
        if t.dims() != want.as_slice() {
            bail!("fused GRU: {what} has shape {:?}, expected {want:?}", t.dims());
        }
    }
    for (what, t) in [("input", &x), ("w_ih", layer.w_ih), ("w_hh", layer.w_hh)] {
        if t.dtype() != DType::F32 {
            bail!("fused GRU: {what} must be f32, not {:?}", t.dtype());
        }
    }
    let dims = Dims { batch, steps, input: input_size, hidden, constant_input };
    let h0 = match h0 {
        Some(h) if h.dims() == [batch, hidden] => h.contiguous()?,
        Some(h) => bail!("fused GRU: h0 has shape {:?}, expected [{batch}, {hidden}]", h.dims()),
        None => Tensor::zeros((batch, hidden), DType::F32, x.device())?,
    };
    let mask = match mask {
        Some(m) if m.dims() == [steps, batch] => Some(tensor_f32(&m.to_dtype(DType::F32)?)?),
        Some(m) => bail!("fused GRU: mask has shape {:?}, expected [{steps}, {batch}]", m.dims()),
        None => None,
    };
    let x = x.contiguous()?;
    let tracked = [layer.w_ih, layer.w_hh, layer.b_ih, layer.b_hh].iter().any(|t| t.track_op());
    // Parameters are candle `Var`s, tracked even in inference: a prepared call is what says
    // that nothing is differentiated.
    let keep = prepared.is_none() && (x.track_op() || tracked || h0.track_op());
    if !keep {
        // Inference: no packing of the parameters, no op, no gates kept.
        let owned;
        let w = match prepared {
            Some(w) => w,
            None => {
                owned = prepare(layer)?;
                &owned
            }
        };
        if (w.input, w.hidden) != (input_size, hidden) {
            bail!(
                "fused GRU: prepared parameters of sizes ({}, {}), the layer has ({input_size}, {hidden})",
                w.input,
                w.hidden
            );
        }
        let (sx, lx) = x.storage_and_layout();
        let (sh, lh) = h0.storage_and_layout();
        let x_v = storage_f32(&sx, lx, "input", dims.x_len())?;
        let h0_v = storage_f32(&sh, lh, "initial state", batch * hidden)?;
        let (out, _) = gru_kernel::forward(dims, x_v, w, h0_v, mask.as_deref(), false);
        return Tensor::from_vec(out, (steps * batch, hidden), x.device());
    }
    let p = Tensor::cat(&[layer.w_ih, layer.w_hh, &layer.b_hh.unsqueeze(1)?, &layer.b_ih.unsqueeze(1)?], 1)?;
    let op = GruSequence { dims, mask, keep, saved: Mutex::new(None) };
    x.apply_op3_arc(&p, &h0, Arc::new(Box::new(op)))
}

#[cfg(test)]
#[path = "fused_gru_tests.rs"]
mod tests;

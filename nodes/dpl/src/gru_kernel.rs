//! The arithmetic of one fused GRU layer ([`crate::fused_gru`]) on plain, contiguous f32
//! buffers: the forward pass over all steps and its backward pass through time.
//!
//! Equations (PyTorch's, gates r, z, n):
//!
//! ```text
//! gi = W_ih x_t + b_ih      gh = W_hh h + b_hh
//! r = σ(gi_r + gh_r)   z = σ(gi_z + gh_z)   n = tanh(gi_n + r ⊙ gh_n)
//! h' = n + z ⊙ (h − n)          masked: h_t = h + m_t (h' − h), m_t ∈ {0, 1}
//! ```
//!
//! Per step, forward: (B, I) × (I, 3H) and (B, H) × (H, 3H) products, then the element-wise
//! step ([`crate::gru_step`]); backward: the element-wise step, then (B, 3H) × (3H, H) for
//! ∂h_{t−1}, (3H, B) × (B, H) for ∂W_hh, (B, 3H) × (3H, I) for ∂x_t and (3H, B) × (B, I)
//! for ∂W_ih. All products use the `gemm` crate (candle's own matmul kernel) on whole-batch
//! blocks; no (T, B, 3H) buffer is allocated in the backward pass. (Products over all steps
//! at once, with T·B as the inner dimension, measured 10–20 % slower for the whole training
//! step at batch 1024 on this project's 2-core machine: the per-step blocks stay in cache.)
//!
//! Layouts, row-major and time-major (row t·B + b is sequence b at step t): `x` (T·B, I), or
//! (B, I) when the input is the same at every step; `p` (3H, I + H + 2) =
//! [W_ih | W_hh | b_hh | b_ih]; `h0` (B, H); `mask` (T, B); outputs (T·B, H); saved gates
//! (T·B, 4, H).

use crate::gru_step::{self, BackwardStep, ForwardStep};
use gemm::{Parallelism, gemm};

/// Sizes of one call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Sequences in the batch, B.
    pub batch: usize,
    /// Steps, T.
    pub steps: usize,
    /// Input size, I.
    pub input: usize,
    /// Hidden size, H (3H gate rows).
    pub hidden: usize,
    /// The input is one (B, I) row block, read at every step.
    pub constant_input: bool,
}

impl Dims {
    /// Gate width 3H.
    pub fn gates(&self) -> usize {
        3 * self.hidden
    }

    /// Rows of `x`: T·B, or B for a constant input.
    pub fn x_rows(&self) -> usize {
        if self.constant_input { self.batch } else { self.steps * self.batch }
    }

    /// Length of `x`.
    pub fn x_len(&self) -> usize {
        self.x_rows() * self.input
    }

    /// Columns of `p` = [W_ih | W_hh | b_hh | b_ih].
    pub fn p_cols(&self) -> usize {
        self.input + self.hidden + 2
    }

    /// Length of `p`.
    pub fn p_len(&self) -> usize {
        self.gates() * self.p_cols()
    }

    /// Length of the outputs (T·B, H).
    pub fn out_len(&self) -> usize {
        self.steps * self.batch * self.hidden
    }

    fn is_empty(&self) -> bool {
        self.batch == 0 || self.steps == 0 || self.hidden == 0
    }

    /// Step t's block of `x` (the whole of it for a constant input).
    fn x_block<'a>(&self, x: &'a [f32], t: usize) -> &'a [f32] {
        let n = self.batch * self.input;
        if self.constant_input { &x[..n] } else { &x[t * n..(t + 1) * n] }
    }
}

/// What the forward pass keeps for the backward pass: per row the gates r, z, the candidate
/// n and the n gate's hidden product W_hn h + b_hn, (T·B, 4, H).
pub struct Saved {
    pub gates: Vec<f32>,
}

/// Gradients of the three inputs, in their layouts.
pub struct Grads {
    pub x: Vec<f32>,
    pub p: Vec<f32>,
    pub h0: Vec<f32>,
}

/// A row-major strided view: element (i, j) at `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rs: usize,
    cs: usize,
}

fn parallelism() -> Parallelism {
    match candle_core::utils::get_num_threads() {
        0 | 1 => Parallelism::None,
        n => Parallelism::Rayon(n),
    }
}

/// `dst` (m × n, row stride `dst_rs`, unit column stride) = [`dst` +] lhs (m × k) · rhs (k × n).
#[allow(clippy::too_many_arguments)]
fn matmul(m: usize, n: usize, k: usize, dst: &mut [f32], dst_rs: usize, accumulate: bool, lhs: View, rhs: View) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, rows: usize, cols: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(last(dst_rs, 1, m, n) < dst.len(), "fused GRU: dst out of bounds (a bug)");
    if k == 0 {
        if !accumulate {
            (0..m).for_each(|i| dst[i * dst_rs..i * dst_rs + n].fill(0.0));
        }
        return;
    }
    assert!(last(lhs.rs, lhs.cs, m, k) < lhs.data.len(), "fused GRU: lhs out of bounds (a bug)");
    assert!(last(rhs.rs, rhs.cs, k, n) < rhs.data.len(), "fused GRU: rhs out of bounds (a bug)");
    // SAFETY: every element the kernel touches lies inside its slice (checked above); dst
    // does not alias lhs or rhs (it is borrowed mutably).
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism(),
        )
    }
}

/// Largest (T·B, 3H) input projection computed in one product [f32 elements] (16 MB).
const ALL_STEPS_MAX: usize = 1 << 22;

/// Column offsets in `p`.
struct Columns {
    w_hh: usize,
    b_hh: usize,
    b_ih: usize,
}

fn columns(d: Dims) -> Columns {
    Columns { w_hh: d.input, b_hh: d.input + d.hidden, b_ih: d.input + d.hidden + 1 }
}

/// Column `col` of `p`, 3H long.
fn column(d: Dims, p: &[f32], col: usize) -> Vec<f32> {
    (0..d.gates()).map(|i| p[i * d.p_cols() + col]).collect()
}

/// Columns `from..from + n` of the (rows × cols) row-major `p`, transposed: (n, rows).
fn transposed(p: &[f32], rows: usize, cols: usize, from: usize, n: usize) -> Vec<f32> {
    // In 16 × 16 tiles, so that both the reads and the writes stay within a few cache lines.
    const TILE: usize = 16;
    let mut out = vec![0.0f32; n * rows];
    for r0 in (0..rows).step_by(TILE) {
        for j0 in (0..n).step_by(TILE) {
            for r in r0..(r0 + TILE).min(rows) {
                let row = &p[r * cols + from..r * cols + from + n];
                for j in j0..(j0 + TILE).min(n) {
                    out[j * rows + r] = row[j];
                }
            }
        }
    }
    out
}

/// `rows` (r × n) summed into `sum` (n).
fn add_rows(sum: &mut [f32], rows: &[f32]) {
    for row in rows.chunks_exact(sum.len()) {
        sum.iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
}

/// One layer's parameters as the forward pass reads them: W_ihᵀ (I, 3H) and W_hhᵀ (H, 3H)
/// row-major, b_ih and b_hh (3H). Read in place, the weights would be repacked by gemm at
/// every step, which dominates for small batches; an encoder whose weights do not change
/// prepares them once ([`crate::encoder::DplEncoder`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    pub input: usize,
    pub hidden: usize,
    pub w_ih_t: Vec<f32>,
    pub w_hh_t: Vec<f32>,
    pub b_ih: Vec<f32>,
    pub b_hh: Vec<f32>,
}

impl Prepared {
    /// From the packed `p` = [W_ih | W_hh | b_hh | b_ih] of `d`.
    pub fn from_packed(d: Dims, p: &[f32]) -> Self {
        let (g, c) = (d.gates(), d.p_cols());
        let col = columns(d);
        Prepared {
            input: d.input,
            hidden: d.hidden,
            w_ih_t: transposed(p, g, c, 0, d.input),
            w_hh_t: transposed(p, g, c, col.w_hh, d.hidden),
            b_ih: column(d, p, col.b_ih),
            b_hh: column(d, p, col.b_hh),
        }
    }

    /// From the four row-major parameters: `w_ih` (3H, I), `w_hh` (3H, H), `b_ih`, `b_hh`
    /// (3H); `None` when their lengths do not fit one layer.
    pub fn from_parts(w_ih: &[f32], w_hh: &[f32], b_ih: &[f32], b_hh: &[f32]) -> Option<Self> {
        let g = b_ih.len();
        let hidden = g / 3;
        if !g.is_multiple_of(3) || b_hh.len() != g || w_hh.len() != g * hidden || !w_ih.len().is_multiple_of(g) {
            return None;
        }
        let input = w_ih.len().checked_div(g).unwrap_or(0);
        Some(Prepared {
            input,
            hidden,
            w_ih_t: transposed(w_ih, g, input, 0, input),
            w_hh_t: transposed(w_hh, g, hidden, 0, hidden),
            b_ih: b_ih.to_vec(),
            b_hh: b_hh.to_vec(),
        })
    }
}

/// The forward pass: every step's state (T·B, H) and, when `keep`, what the backward pass
/// needs. Slices must have the lengths of `d` (checked by the caller), `w` its sizes.
pub fn forward(
    d: Dims,
    x: &[f32],
    w: &Prepared,
    h0: &[f32],
    mask: Option<&[f32]>,
    keep: bool,
) -> (Vec<f32>, Option<Saved>) {
    assert!(w.input == d.input && w.hidden == d.hidden, "fused GRU: prepared weights of another size (a bug)");
    let (bs, h, g) = (d.batch, d.hidden, d.gates());
    // Grown step by step, so that each block is zeroed just before it is written.
    let mut out = Vec::with_capacity(d.out_len());
    let mut saved = keep.then(|| Vec::with_capacity(4 * d.out_len()));
    if d.is_empty() {
        out.resize(d.out_len(), 0.0);
        return (
            out,
            saved.map(|mut s| {
                s.resize(4 * d.out_len(), 0.0);
                Saved { gates: s }
            }),
        );
    }
    let (b_ih, b_hh) = (&w.b_ih, &w.b_hh);
    let w_ih_t = View { data: &w.w_ih_t, rs: g, cs: 1 };
    let w_hh_t = View { data: &w.w_hh_t, rs: g, cs: 1 };
    // The input projections of all steps in one product while they fit in 16 MB (small
    // batches: the weights are then read once, not once per step); else step by step, which
    // keeps each step's block in cache (measured faster at batch 1024 than one product).
    let all_at_once = !d.constant_input && d.steps * bs * g <= ALL_STEPS_MAX;
    let mut gx = vec![0.0f32; if all_at_once { d.steps * bs * g } else { bs * g }];
    if all_at_once {
        matmul(d.steps * bs, g, d.input, &mut gx, g, false, View { data: x, rs: d.input, cs: 1 }, w_ih_t);
    }
    let mut gh = vec![0.0f32; bs * g];
    for t in 0..d.steps {
        if !all_at_once && (t == 0 || !d.constant_input) {
            let xt = View { data: d.x_block(x, t), rs: d.input, cs: 1 };
            matmul(bs, g, d.input, &mut gx, g, false, xt, w_ih_t);
        }
        let gx_t = if all_at_once { &gx[t * bs * g..(t + 1) * bs * g] } else { &gx[..] };
        let (done, _) = out.split_at(t * bs * h);
        let prev = if t == 0 { h0 } else { &done[(t - 1) * bs * h..] };
        matmul(bs, g, h, &mut gh, g, false, View { data: prev, rs: h, cs: 1 }, w_hh_t);
        out.resize((t + 1) * bs * h, 0.0);
        let (done, step) = out.split_at_mut(t * bs * h);
        let prev = if t == 0 { h0 } else { &done[(t - 1) * bs * h..] };
        let keep = saved.as_mut().map(|s| {
            s.resize((t + 1) * bs * 4 * h, 0.0);
            &mut s[t * bs * 4 * h..]
        });
        gru_step::forward(ForwardStep {
            hidden: h,
            gx: gx_t,
            gh: &gh,
            b_ih,
            b_hh,
            prev,
            mask: mask.map(|m| &m[t * bs..(t + 1) * bs]),
            out: step,
            keep,
        });
    }
    (out, saved.map(|gates| Saved { gates }))
}

/// The backward pass through time, from the forward pass's inputs, outputs `out`, `saved`
/// and the gradient of the outputs `grad_out` (T·B, H).
#[allow(clippy::too_many_arguments)]
pub fn backward(
    d: Dims,
    x: &[f32],
    p: &[f32],
    h0: &[f32],
    mask: Option<&[f32]>,
    out: &[f32],
    saved: &Saved,
    grad_out: &[f32],
) -> Grads {
    let (bs, i, h, g, c) = (d.batch, d.input, d.hidden, d.gates(), d.p_cols());
    let col = columns(d);
    let mut grads = Grads { x: vec![0.0; d.x_len()], p: vec![0.0; d.p_len()], h0: vec![0.0; bs * h] };
    if d.is_empty() {
        return grads;
    }
    // This step's ∂L/∂gh and ∂L/∂gx, (B, 3H); for a constant input dgx sums over the steps.
    let (mut dgh, mut dgx) = (vec![0.0f32; bs * g], vec![0.0f32; bs * g]);
    // ∂L/∂h_{t−1}, carried backwards; ends as ∂L/∂h0.
    let mut dh = vec![0.0f32; bs * h];
    let (mut db_hh, mut db_ih) = (vec![0.0f32; g], vec![0.0f32; g]);
    let w_ih = View { data: p, rs: c, cs: 1 };
    let w_hh = View { data: &p[col.w_hh..], rs: c, cs: 1 };
    for t in (0..d.steps).rev() {
        let prev = if t == 0 { h0 } else { &out[(t - 1) * bs * h..t * bs * h] };
        let rows = t * bs..(t + 1) * bs;
        gru_step::backward(BackwardStep {
            hidden: h,
            saved: &saved.gates[rows.start * 4 * h..rows.end * 4 * h],
            prev,
            grad_out: &grad_out[rows.start * h..rows.end * h],
            mask: mask.map(|m| &m[rows.clone()]),
            dh: &mut dh,
            dgh: &mut dgh,
            dgx: &mut dgx,
            accumulate: d.constant_input,
        });
        // ∂h_{t−1} += dgh · W_hh;  ∂W_hh += dghᵀ · h_{t−1}.
        matmul(bs, h, g, &mut dh, h, true, View { data: &dgh, rs: g, cs: 1 }, w_hh);
        let dgh_t = View { data: &dgh, rs: 1, cs: g };
        matmul(g, h, bs, &mut grads.p[col.w_hh..], c, true, dgh_t, View { data: prev, rs: h, cs: 1 });
        add_rows(&mut db_hh, &dgh);
        if !d.constant_input {
            // ∂x_t = dgx · W_ih;  ∂W_ih += dgxᵀ · x_t.
            let dx = &mut grads.x[rows.start * i..rows.end * i];
            matmul(bs, i, g, dx, i, false, View { data: &dgx, rs: g, cs: 1 }, w_ih);
            let xt = View { data: d.x_block(x, t), rs: i, cs: 1 };
            matmul(g, i, bs, &mut grads.p, c, true, View { data: &dgx, rs: 1, cs: g }, xt);
            add_rows(&mut db_ih, &dgx);
        }
    }
    if d.constant_input {
        matmul(bs, i, g, &mut grads.x, i, false, View { data: &dgx, rs: g, cs: 1 }, w_ih);
        let x0 = View { data: d.x_block(x, 0), rs: i, cs: 1 };
        matmul(g, i, bs, &mut grads.p, c, true, View { data: &dgx, rs: 1, cs: g }, x0);
        add_rows(&mut db_ih, &dgx);
    }
    for k in 0..g {
        grads.p[k * c + col.b_hh] = db_hh[k];
        grads.p[k * c + col.b_ih] = db_ih[k];
    }
    grads.h0 = dh;
    grads
}

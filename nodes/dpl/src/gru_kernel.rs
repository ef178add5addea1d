//! The arithmetic of the fused GRU recurrence ([`crate::fused_gru`]) on plain, contiguous
//! f32 buffers: the forward pass over all steps and its backward pass through time.
//!
//! Equations (PyTorch's, gates r, z, n; `gx` = W_ih x, computed outside for all steps):
//!
//! ```text
//! gi = gx + b_ih      gh = W_hh h + b_hh
//! r = σ(gi_r + gh_r)   z = σ(gi_z + gh_z)   n = tanh(gi_n + r ⊙ gh_n)
//! h' = n + z ⊙ (h − n)          masked: h_t = h + m_t (h' − h), m_t ∈ {0, 1}
//! ```
//!
//! Per step one (B, H) × (H, 3H) product forward and one (B, 3H) × (3H, H) backward, both
//! with the `gemm` crate (candle's own matmul kernel) on the whole batch; the weight
//! gradient of all steps is one (3H, T·B) × (T·B, H) product. The element-wise work is
//! compiled for AVX-512 and AVX2 as well, picked at run time.
//!
//! Layouts are time-major, so that each step reads and writes one contiguous block: `gx`
//! (T, B, 3H), or (B, 3H) when the input is the same at every step; `p` (3H, H + 2) =
//! [W_hh | b_hh | b_ih]; `h0` (B, H); `mask` (T, B); outputs (T, B, H); saved gates
//! (T, B, 4, H).

use crate::fastmath::{sigmoid, tanh};
use gemm::{Parallelism, gemm};

/// Sizes of one call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Sequences in the batch, B.
    pub batch: usize,
    /// Steps, T.
    pub steps: usize,
    /// Hidden size, H (3H gate rows).
    pub hidden: usize,
    /// The input projection is one (B, 3H) row per sequence, read at every step.
    pub constant_input: bool,
}

impl Dims {
    /// Gate width 3H.
    pub fn gates(&self) -> usize {
        3 * self.hidden
    }

    /// Length of `gx`.
    pub fn gx_len(&self) -> usize {
        if self.constant_input { self.batch * self.gates() } else { self.batch * self.steps * self.gates() }
    }

    /// Columns of `p` = [W_hh | b_hh | b_ih].
    pub fn p_cols(&self) -> usize {
        self.hidden + 2
    }

    /// Length of `p`.
    pub fn p_len(&self) -> usize {
        self.gates() * self.p_cols()
    }

    /// Length of the outputs (T, B, H).
    pub fn out_len(&self) -> usize {
        self.batch * self.steps * self.hidden
    }

    fn is_empty(&self) -> bool {
        self.batch == 0 || self.steps == 0 || self.hidden == 0
    }

    /// Offset of sequence `b`'s gate row at step `t` in `gx`.
    fn gx_row(&self, b: usize, t: usize) -> usize {
        if self.constant_input { b * self.gates() } else { (t * self.batch + b) * self.gates() }
    }
}

/// What the forward pass keeps for the backward pass: per (t, b) the gates r, z, the
/// candidate n and the n gate's hidden product W_hn h + b_hn, (T, B, 4, H).
pub struct Saved {
    pub gates: Vec<f32>,
}

/// Gradients of the three inputs.
pub struct Grads {
    /// Same layout as `gx`.
    pub gx: Vec<f32>,
    /// (3H, H + 2): [dW_hh | db_hh | db_ih].
    pub p: Vec<f32>,
    /// (B, H).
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
fn matmul(m: usize, n: usize, k: usize, dst: &mut [f32], dst_rs: usize, accumulate: bool, lhs: View, rhs: View) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, rows: usize, cols: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(k > 0, "fused GRU: empty inner dimension (a bug)");
    assert!(last(dst_rs, 1, m, n) < dst.len(), "fused GRU: dst out of bounds (a bug)");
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

/// The three H-wide gate blocks r, z, n of a 3H row.
#[inline(always)]
fn thirds(s: &[f32], h: usize) -> (&[f32], &[f32], &[f32]) {
    (&s[..h], &s[h..2 * h], &s[2 * h..3 * h])
}

#[inline(always)]
fn thirds_mut(s: &mut [f32], h: usize) -> (&mut [f32], &mut [f32], &mut [f32]) {
    let (a, rest) = s[..3 * h].split_at_mut(h);
    let (b, c) = rest.split_at_mut(h);
    (a, b, c)
}

/// Biases b_ih and b_hh, each 3H, out of `p`.
fn biases(d: Dims, p: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let (h, c) = (d.hidden, d.p_cols());
    ((0..d.gates()).map(|i| p[i * c + h + 1]).collect(), (0..d.gates()).map(|i| p[i * c + h]).collect())
}

/// Element-wise inputs of one forward step.
struct ForwardStep<'a> {
    d: Dims,
    t: usize,
    gx: &'a [f32],
    gh: &'a [f32],
    b_ih: &'a [f32],
    b_hh: &'a [f32],
    h0: &'a [f32],
    mask: Option<&'a [f32]>,
    out: &'a mut [f32],
    gates: Option<&'a mut [f32]>,
}

/// One sequence's row of a forward step; every slice H long (3H for the gate rows).
/// Separate arguments tell the compiler the outputs alias nothing, so it vectorises.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn forward_lane<const MASKED: bool>(
    x: (&[f32], &[f32], &[f32]),
    gh: (&[f32], &[f32], &[f32]),
    b_ih: (&[f32], &[f32], &[f32]),
    b_hh: (&[f32], &[f32], &[f32]),
    hp: &[f32],
    m: f32,
    out: &mut [f32],
    kr: &mut [f32],
    kz: &mut [f32],
    kn: &mut [f32],
    kh: &mut [f32],
) {
    let h = out.len();
    let (xr, xz, xn) = (&x.0[..h], &x.1[..h], &x.2[..h]);
    let (hr, hz, hn) = (&gh.0[..h], &gh.1[..h], &gh.2[..h]);
    let (bir, biz, bin) = (&b_ih.0[..h], &b_ih.1[..h], &b_ih.2[..h]);
    let (bhr, bhz, bhn) = (&b_hh.0[..h], &b_hh.1[..h], &b_hh.2[..h]);
    let hp = &hp[..h];
    let (kr, kz, kn, kh) = (&mut kr[..h], &mut kz[..h], &mut kn[..h], &mut kh[..h]);
    for j in 0..h {
        let r = sigmoid((xr[j] + bir[j]) + (hr[j] + bhr[j]));
        let z = sigmoid((xz[j] + biz[j]) + (hz[j] + bhz[j]));
        let ghn = hn[j] + bhn[j];
        let n = tanh((xn[j] + bin[j]) + r * ghn);
        let next = n + z * (hp[j] - n);
        out[j] = if MASKED { hp[j] + m * (next - hp[j]) } else { next };
        kr[j] = r;
        kz[j] = z;
        kn[j] = n;
        kh[j] = ghn;
    }
}

/// Splits a 4H row into its four H blocks.
#[inline(always)]
fn quarters_mut(s: &mut [f32], h: usize) -> (&mut [f32], &mut [f32], &mut [f32], &mut [f32]) {
    let (a, rest) = s[..4 * h].split_at_mut(h);
    let (b, rest) = rest.split_at_mut(h);
    let (c, d) = rest.split_at_mut(h);
    (a, b, c, d)
}

#[inline(always)]
fn forward_rows<const MASKED: bool>(s: ForwardStep<'_>) {
    let ForwardStep { d, t, gx, gh, b_ih, b_hh, h0, mask, out, mut gates } = s;
    let (h, g, bs) = (d.hidden, d.gates(), d.batch);
    // Where the gates go when they are not kept.
    let mut scratch = if gates.is_some() { Vec::new() } else { vec![0.0f32; 4 * h] };
    let (before, after) = out.split_at_mut(t * bs * h);
    for b in 0..bs {
        let hp = if t == 0 { &h0[b * h..(b + 1) * h] } else { &before[((t - 1) * bs + b) * h..][..h] };
        let m = mask.map_or(1.0, |m| m[t * bs + b]);
        let keep: &mut [f32] = match gates.as_deref_mut() {
            Some(all) => &mut all[(t * bs + b) * 4 * h..][..4 * h],
            None => &mut scratch,
        };
        let (kr, kz, kn, kh) = quarters_mut(keep, h);
        forward_lane::<MASKED>(
            thirds(&gx[d.gx_row(b, t)..], h),
            thirds(&gh[b * g..], h),
            thirds(b_ih, h),
            thirds(b_hh, h),
            hp,
            m,
            &mut after[b * h..(b + 1) * h],
            kr,
            kz,
            kn,
            kh,
        );
    }
}

#[inline(always)]
fn forward_step_generic(s: ForwardStep<'_>) {
    if s.mask.is_some() { forward_rows::<true>(s) } else { forward_rows::<false>(s) }
}

/// Element-wise inputs of one backward step.
struct BackwardStep<'a> {
    d: Dims,
    t: usize,
    gates: &'a [f32],
    h0: &'a [f32],
    out: &'a [f32],
    grad_out: &'a [f32],
    mask: Option<&'a [f32]>,
    /// In: the gradient reaching h_t from later steps; out: the one reaching h_{t−1}.
    dh: &'a mut [f32],
    dgh: &'a mut [f32],
    dgx: &'a mut [f32],
}

/// One sequence's row of a backward step; every slice H long. `dh` in: the gradient
/// reaching h_t from later steps; out: the one reaching h_{t−1} (before the W_hh product).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backward_lane<const MASKED: bool, const CONSTANT: bool>(
    saved: (&[f32], &[f32], &[f32], &[f32]),
    hp: &[f32],
    go: &[f32],
    m: f32,
    dh: &mut [f32],
    dhr: &mut [f32],
    dhz: &mut [f32],
    dhn: &mut [f32],
    dxr: &mut [f32],
    dxz: &mut [f32],
    dxn: &mut [f32],
) {
    let h = dh.len();
    let (r, z, n, ghn) = (&saved.0[..h], &saved.1[..h], &saved.2[..h], &saved.3[..h]);
    let (hp, go) = (&hp[..h], &go[..h]);
    let (dhr, dhz, dhn) = (&mut dhr[..h], &mut dhz[..h], &mut dhn[..h]);
    let (dxr, dxz, dxn) = (&mut dxr[..h], &mut dxz[..h], &mut dxn[..h]);
    for j in 0..h {
        let dout = dh[j] + go[j];
        let dnext = if MASKED { m * dout } else { dout };
        let dn = dnext * (1.0 - z[j]);
        let dz = dnext * (hp[j] - n[j]);
        let dan = dn * (1.0 - n[j] * n[j]);
        let dar = dan * ghn[j] * (r[j] * (1.0 - r[j]));
        let daz = dz * (z[j] * (1.0 - z[j]));
        dhr[j] = dar;
        dhz[j] = daz;
        dhn[j] = dan * r[j];
        if CONSTANT {
            dxr[j] += dar;
            dxz[j] += daz;
            dxn[j] += dan;
        } else {
            dxr[j] = dar;
            dxz[j] = daz;
            dxn[j] = dan;
        }
        dh[j] = if MASKED { (dout - dnext) + dnext * z[j] } else { dnext * z[j] };
    }
}

#[inline(always)]
fn backward_rows<const MASKED: bool, const CONSTANT: bool>(s: BackwardStep<'_>) {
    let BackwardStep { d, t, gates, h0, out, grad_out, mask, dh, dgh, dgx } = s;
    let (h, g, bs) = (d.hidden, d.gates(), d.batch);
    for b in 0..bs {
        let row = (t * bs + b) * h;
        let saved = &gates[(t * bs + b) * 4 * h..][..4 * h];
        let (r, z, n) = thirds(saved, h);
        let hp = if t == 0 { &h0[b * h..(b + 1) * h] } else { &out[row - bs * h..][..h] };
        let (dhr, dhz, dhn) = thirds_mut(&mut dgh[(t * bs + b) * g..], h);
        let (dxr, dxz, dxn) = thirds_mut(&mut dgx[d.gx_row(b, t)..], h);
        backward_lane::<MASKED, CONSTANT>(
            (r, z, n, &saved[3 * h..]),
            hp,
            &grad_out[row..row + h],
            mask.map_or(1.0, |m| m[t * bs + b]),
            &mut dh[b * h..(b + 1) * h],
            dhr,
            dhz,
            dhn,
            dxr,
            dxz,
            dxn,
        );
    }
}

#[inline(always)]
fn backward_step_generic(s: BackwardStep<'_>) {
    match (s.mask.is_some(), s.d.constant_input) {
        (true, true) => backward_rows::<true, true>(s),
        (true, false) => backward_rows::<true, false>(s),
        (false, true) => backward_rows::<false, true>(s),
        (false, false) => backward_rows::<false, false>(s),
    }
}

/// Instruction sets the element-wise steps are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Simd {
    Avx512,
    Avx2,
    Baseline,
}

fn simd() -> Simd {
    static LEVEL: std::sync::OnceLock<Simd> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Simd::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Simd::Avx2;
            }
        }
        Simd::Baseline
    })
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx512f")]
    pub(super) fn forward_avx512(s: ForwardStep<'_>) {
        forward_step_generic(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn forward_avx2(s: ForwardStep<'_>) {
        forward_step_generic(s)
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn backward_avx512(s: BackwardStep<'_>) {
        backward_step_generic(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn backward_avx2(s: BackwardStep<'_>) {
        backward_step_generic(s)
    }
}

fn forward_step(s: ForwardStep<'_>) {
    match simd() {
        // SAFETY: the CPU has the instruction set (detected at run time).
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { x86::forward_avx512(s) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { x86::forward_avx2(s) },
        _ => forward_step_generic(s),
    }
}

fn backward_step(s: BackwardStep<'_>) {
    match simd() {
        // SAFETY: the CPU has the instruction set (detected at run time).
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { x86::backward_avx512(s) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { x86::backward_avx2(s) },
        _ => backward_step_generic(s),
    }
}

/// The forward pass: every step's state (T, B, H) and, when `keep`, what the backward pass
/// needs. Slices must have the lengths of `d` (checked by the caller).
pub fn forward(
    d: Dims,
    gx: &[f32],
    p: &[f32],
    h0: &[f32],
    mask: Option<&[f32]>,
    keep: bool,
) -> (Vec<f32>, Option<Saved>) {
    let (bs, ts, h) = (d.batch, d.steps, d.hidden);
    let g = d.gates();
    let mut out = vec![0.0f32; d.out_len()];
    let mut saved = keep.then(|| Saved { gates: vec![0.0; 4 * d.out_len()] });
    if d.is_empty() {
        return (out, saved);
    }
    let (b_ih, b_hh) = biases(d, p);
    let mut gh = vec![0.0f32; bs * g];
    for t in 0..ts {
        // gh = h_{t−1} · W_hhᵀ: rhs (k = H, n = 3H) is W_hh read transposed.
        let prev = if t == 0 { h0 } else { &out[(t - 1) * bs * h..t * bs * h] };
        let prev = View { data: prev, rs: h, cs: 1 };
        matmul(bs, g, h, &mut gh, g, false, prev, View { data: p, rs: 1, cs: d.p_cols() });
        forward_step(ForwardStep {
            d,
            t,
            gx,
            gh: &gh,
            b_ih: &b_ih,
            b_hh: &b_hh,
            h0,
            mask,
            out: &mut out,
            gates: saved.as_mut().map(|s| s.gates.as_mut_slice()),
        });
    }
    (out, saved)
}

/// The backward pass through time, from the forward pass's outputs `out`, `saved` and the
/// gradient of the outputs `grad_out` (T, B, H).
pub fn backward(
    d: Dims,
    p: &[f32],
    h0: &[f32],
    mask: Option<&[f32]>,
    out: &[f32],
    saved: &Saved,
    grad_out: &[f32],
) -> Grads {
    let (bs, ts, h) = (d.batch, d.steps, d.hidden);
    let (g, c) = (d.gates(), d.p_cols());
    let mut grads = Grads { gx: vec![0.0; d.gx_len()], p: vec![0.0; d.p_len()], h0: vec![0.0; bs * h] };
    if d.is_empty() {
        return grads;
    }
    // Gradient at the hidden products gh = W_hh h + b_hh of every step, (T, B, 3H).
    let mut dgh = vec![0.0f32; bs * ts * g];
    // Gradient flowing into h_{t−1}, carried backwards; ends as dh0.
    let mut dh = vec![0.0f32; bs * h];
    for t in (0..ts).rev() {
        backward_step(BackwardStep {
            d,
            t,
            gates: &saved.gates,
            h0,
            out,
            grad_out,
            mask,
            dh: &mut dh,
            dgh: &mut dgh,
            dgx: &mut grads.gx,
        });
        // dh += dgh_t · W_hh: lhs (B, 3H) is step t of dgh, rhs (3H, H) the first H columns of p.
        let lhs = View { data: &dgh[t * bs * g..(t + 1) * bs * g], rs: g, cs: 1 };
        matmul(bs, h, g, &mut dh, h, true, lhs, View { data: p, rs: c, cs: 1 });
    }
    grads.h0 = dh;
    // dW_hh = Σ_t dgh_tᵀ h_{t−1}: step 0 against h0, then steps 1.. against out[..T − 1] in
    // one product (both time-major, so these are plain contiguous matrices).
    let dgh_t = |from: usize| View { data: &dgh[from * bs * g..], rs: 1, cs: g };
    matmul(g, h, bs, &mut grads.p, c, false, dgh_t(0), View { data: h0, rs: h, cs: 1 });
    if ts > 1 {
        let prev = View { data: &out[..(ts - 1) * bs * h], rs: h, cs: 1 };
        matmul(g, h, (ts - 1) * bs, &mut grads.p, c, true, dgh_t(1), prev);
    }
    // db_hh = Σ over (b, t) of dgh; db_ih = Σ of dgx.
    let (mut db_hh, mut db_ih) = (vec![0.0f32; g], vec![0.0f32; g]);
    for chunk in dgh.chunks_exact(g) {
        db_hh.iter_mut().zip(chunk).for_each(|(s, v)| *s += v);
    }
    for chunk in grads.gx.chunks_exact(g) {
        db_ih.iter_mut().zip(chunk).for_each(|(s, v)| *s += v);
    }
    for i in 0..g {
        grads.p[i * c + h] = db_hh[i];
        grads.p[i * c + h + 1] = db_ih[i];
    }
    grads
}

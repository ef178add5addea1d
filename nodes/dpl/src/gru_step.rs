//! The element-wise part of one step of the fused GRU ([`crate::gru_kernel`]), forward and
//! backward, for all sequences of the batch; compiled also for AVX-512 and AVX2 and picked at
//! run time (the crate is built for baseline x86-64).
//!
//! Per sequence b, with gi = gx + b_ih and gh = W_hh h + b_hh already in (B, 3H) blocks:
//!
//! ```text
//! r = σ(gi_r + gh_r)   z = σ(gi_z + gh_z)   n = tanh(gi_n + r ⊙ gh_n)
//! h' = n + z ⊙ (h − n)          masked: h_t = h + m (h' − h)
//! ```

use crate::fastmath::{sigmoid, tanh};

/// Inputs and outputs of one forward step; every block holds B rows.
pub struct ForwardStep<'a> {
    pub hidden: usize,
    /// W_ih x_t without bias, (B, 3H).
    pub gx: &'a [f32],
    /// W_hh h_{t−1} without bias, (B, 3H).
    pub gh: &'a [f32],
    pub b_ih: &'a [f32],
    pub b_hh: &'a [f32],
    /// h_{t−1}, (B, H).
    pub prev: &'a [f32],
    /// m_t per sequence, (B,), or none (all valid).
    pub mask: Option<&'a [f32]>,
    /// h_t, (B, H).
    pub out: &'a mut [f32],
    /// r, z, n and gh_n + b_hn per sequence, (B, 4, H), when kept for the backward pass.
    pub keep: Option<&'a mut [f32]>,
}

/// Inputs and outputs of one backward step; every block holds B rows.
pub struct BackwardStep<'a> {
    pub hidden: usize,
    /// What the forward step kept, (B, 4, H).
    pub saved: &'a [f32],
    /// h_{t−1}, (B, H).
    pub prev: &'a [f32],
    /// ∂L/∂h_t from the outputs, (B, H).
    pub grad_out: &'a [f32],
    pub mask: Option<&'a [f32]>,
    /// In: ∂L/∂h_t from later steps; out: the direct part of ∂L/∂h_{t−1} (the W_hh product
    /// is added by the caller), (B, H).
    pub dh: &'a mut [f32],
    /// ∂L/∂gh (before the bias), (B, 3H).
    pub dgh: &'a mut [f32],
    /// ∂L/∂gx, (B, 3H): overwritten, or added to when `accumulate` (a constant input).
    pub dgx: &'a mut [f32],
    pub accumulate: bool,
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

#[inline(always)]
fn quarters_mut(s: &mut [f32], h: usize) -> (&mut [f32], &mut [f32], &mut [f32], &mut [f32]) {
    let (a, rest) = s[..4 * h].split_at_mut(h);
    let (b, rest) = rest.split_at_mut(h);
    let (c, d) = rest.split_at_mut(h);
    (a, b, c, d)
}

/// One sequence's row of a forward step; every slice H long. The slices are separate
/// arguments so that the compiler knows the outputs alias nothing, and vectorises.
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

#[inline(always)]
fn forward_rows<const MASKED: bool>(s: ForwardStep<'_>) {
    let ForwardStep { hidden: h, gx, gh, b_ih, b_hh, prev, mask, out, mut keep } = s;
    let g = 3 * h;
    let batch = out.len() / h.max(1);
    // Where the gates go when they are not kept.
    let mut scratch = if keep.is_some() { Vec::new() } else { vec![0.0f32; 4 * h] };
    for b in 0..batch {
        let k: &mut [f32] = match keep.as_deref_mut() {
            Some(all) => &mut all[b * 4 * h..(b + 1) * 4 * h],
            None => &mut scratch,
        };
        let (kr, kz, kn, kh) = quarters_mut(k, h);
        forward_lane::<MASKED>(
            thirds(&gx[b * g..], h),
            thirds(&gh[b * g..], h),
            thirds(b_ih, h),
            thirds(b_hh, h),
            &prev[b * h..(b + 1) * h],
            mask.map_or(1.0, |m| m[b]),
            &mut out[b * h..(b + 1) * h],
            kr,
            kz,
            kn,
            kh,
        );
    }
}

#[inline(always)]
fn forward_generic(s: ForwardStep<'_>) {
    if s.mask.is_some() { forward_rows::<true>(s) } else { forward_rows::<false>(s) }
}

/// One sequence's row of a backward step; every slice H long.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backward_lane<const MASKED: bool, const ACCUMULATE: bool>(
    saved: &[f32],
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
    let (r, z, n) = thirds(saved, h);
    let ghn = &saved[3 * h..4 * h];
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
        if ACCUMULATE {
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
fn backward_rows<const MASKED: bool, const ACCUMULATE: bool>(s: BackwardStep<'_>) {
    let BackwardStep { hidden: h, saved, prev, grad_out, mask, dh, dgh, dgx, .. } = s;
    let g = 3 * h;
    let batch = dh.len() / h.max(1);
    for b in 0..batch {
        let (dhr, dhz, dhn) = thirds_mut(&mut dgh[b * g..], h);
        let (dxr, dxz, dxn) = thirds_mut(&mut dgx[b * g..], h);
        backward_lane::<MASKED, ACCUMULATE>(
            &saved[b * 4 * h..(b + 1) * 4 * h],
            &prev[b * h..(b + 1) * h],
            &grad_out[b * h..(b + 1) * h],
            mask.map_or(1.0, |m| m[b]),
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
fn backward_generic(s: BackwardStep<'_>) {
    match (s.mask.is_some(), s.accumulate) {
        (true, true) => backward_rows::<true, true>(s),
        (true, false) => backward_rows::<true, false>(s),
        (false, true) => backward_rows::<false, true>(s),
        (false, false) => backward_rows::<false, false>(s),
    }
}

/// Instruction sets the steps are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Simd {
    Avx512,
    Avx2,
    Baseline,
}

/// The instruction set this CPU runs the GRU steps with, the one gemm's kernels pick too
/// (`avx512`, `avx2_fma` or `baseline`): floating-point results are bit-identical only
/// between machines of the same one (other kernels round and sum in other orders).
pub fn instruction_set() -> &'static str {
    match simd() {
        Simd::Avx512 => "avx512",
        Simd::Avx2 => "avx2_fma",
        Simd::Baseline => "baseline",
    }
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
        forward_generic(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn forward_avx2(s: ForwardStep<'_>) {
        forward_generic(s)
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn backward_avx512(s: BackwardStep<'_>) {
        backward_generic(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn backward_avx2(s: BackwardStep<'_>) {
        backward_generic(s)
    }
}

/// Runs one forward step with the best instruction set of this CPU.
pub fn forward(s: ForwardStep<'_>) {
    match simd() {
        // SAFETY: the CPU has the instruction set (detected at run time).
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { x86::forward_avx512(s) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { x86::forward_avx2(s) },
        _ => forward_generic(s),
    }
}

/// Runs one backward step with the best instruction set of this CPU.
pub fn backward(s: BackwardStep<'_>) {
    match simd() {
        // SAFETY: the CPU has the instruction set (detected at run time).
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { x86::backward_avx512(s) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { x86::backward_avx2(s) },
        _ => backward_generic(s),
    }
}

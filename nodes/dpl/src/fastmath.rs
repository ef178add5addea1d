//! Branch-free exp, sigmoid and tanh in f32 that the compiler can vectorise (libm's `expf`
//! and `tanhf` are calls, one element at a time). Errors against f64: exp ≤ 3·10⁻⁷
//! relative, sigmoid ≤ 3·10⁻⁷ and tanh ≤ 2·10⁻⁷ absolute (tested below); NaN stays NaN.

const LOG2E: f32 = std::f32::consts::LOG2_E;
/// ln 2 split into a part exact in f32 and the rest (Cody and Waite).
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
/// 1.5 · 2²³: adding it rounds to an integer, which then sits in the low mantissa bits.
const ROUNDER: f32 = 12_582_912.0;

/// e^x, for x clamped to [−87, 88] (e^−87 ≈ 1.6·10⁻³⁸, e^88 ≈ 1.7·10³⁸).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    // NaN passes through the clamp to the polynomial.
    let x = x.clamp(-87.0, 88.0);
    // x = n ln 2 + r with n an integer and |r| ≤ ln 2 / 2.
    let shifted = x * LOG2E + ROUNDER;
    let n = shifted - ROUNDER;
    let k = shifted.to_bits() as i32 - ROUNDER.to_bits() as i32;
    let r = x - n * LN2_HI - n * LN2_LO;
    // e^r by its Taylor polynomial of degree 6 (remainder < 1.3·10⁻⁷ for |r| ≤ 0.35).
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(((k + 127) << 23) as u32)
}

/// 1 / (1 + e^−x).
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (exp(-x) + 1.0)
}

/// tanh x: 1 − 2 / (e^2|x| + 1) with the sign of x, and its odd Taylor polynomial below
/// |x| = 0.1, where the first form would lose relative precision.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let big = 1.0 - 2.0 / (exp(2.0 * a) + 1.0);
    let a2 = a * a;
    let small = a * (1.0 + a2 * (-1.0 / 3.0 + a2 * (2.0 / 15.0 + a2 * (-17.0 / 315.0))));
    let t = if a < 0.1 { small } else { big };
    t.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> impl Iterator<Item = f32> {
        (-200_000..=200_000).map(|i| i as f32 * 1e-4).chain([-1e-30, 1e-30, -95.0, 95.0, 0.0])
    }

    #[test]
    fn exp_is_within_3e7_relative() {
        let mut worst = 0.0f64;
        for x in grid().filter(|x| x.abs() <= 87.0) {
            let want = (x as f64).exp();
            worst = worst.max((exp(x) as f64 - want).abs() / want);
        }
        assert!(worst <= 3e-7, "{worst:e}");
        assert!(exp(-1000.0) < 2e-38 && exp(1000.0) > 1e38 && exp(f32::NAN).is_nan());
    }

    #[test]
    fn sigmoid_and_tanh_are_within_3e7_absolute_and_odd() {
        let (mut ws, mut wt, mut rel_small) = (0.0f64, 0.0f64, 0.0f64);
        for x in grid() {
            let xd = x as f64;
            ws = ws.max((sigmoid(x) as f64 - 1.0 / (1.0 + (-xd).exp())).abs());
            wt = wt.max((tanh(x) as f64 - xd.tanh()).abs());
            if x != 0.0 && x.abs() < 0.2 {
                rel_small = rel_small.max((tanh(x) as f64 - xd.tanh()).abs() / xd.tanh().abs());
            }
            assert_eq!(tanh(-x), -tanh(x));
        }
        assert!(ws <= 3e-7 && wt <= 2e-7, "sigmoid {ws:e}, tanh {wt:e}");
        assert!(rel_small <= 2e-6, "tanh near 0: {rel_small:e} relative");
        assert!(sigmoid(f32::NAN).is_nan() && tanh(f32::NAN).is_nan());
    }
}

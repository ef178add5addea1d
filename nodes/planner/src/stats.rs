//! Means with 95 % confidence intervals (Student's t) and proportions with Wilson intervals.

use serde::Serialize;

/// Two-sided 97.5 % quantiles of Student's t for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// t quantile for a 95 % two-sided interval with `df` degrees of freedom.
pub fn t_quantile_95(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df - 1],
        // Beyond the table: the normal quantile with the first Cornish–Fisher correction.
        _ => {
            let z = 1.959_964;
            z + (z * z * z + z) / (4.0 * df as f64)
        }
    }
}

/// A sample mean with its 95 % confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanCi {
    pub mean: f64,
    /// Half-width of the 95 % interval (NaN for fewer than two values).
    pub ci95: f64,
    pub n: usize,
}

impl MeanCi {
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return MeanCi { mean: f64::NAN, ci95: f64::NAN, n };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return MeanCi { mean, ci95: f64::NAN, n };
        }
        let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        MeanCi { mean, ci95: t_quantile_95(n - 1) * (var / n as f64).sqrt(), n }
    }
}

/// A proportion with its 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub rate: f64,
    pub low: f64,
    pub high: f64,
    pub count: usize,
    pub n: usize,
}

impl Rate {
    pub fn of(count: usize, n: usize) -> Self {
        if n == 0 {
            return Rate { rate: f64::NAN, low: f64::NAN, high: f64::NAN, count, n };
        }
        let z = 1.959_964f64;
        let (k, nf) = (count as f64, n as f64);
        let p = k / nf;
        let denom = 1.0 + z * z / nf;
        let centre = (p + z * z / (2.0 * nf)) / denom;
        let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
        Rate { rate: p, low: (centre - half).max(0.0), high: (centre + half).min(1.0), count, n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_ci_matches_a_hand_computation() {
        // mean 2, sample sd 1, n 3: half-width t(2) · 1/√3 = 4.303 / 1.732 = 2.484.
        let m = MeanCi::of(&[1.0, 2.0, 3.0]);
        assert_eq!(m.mean, 2.0);
        assert!((m.ci95 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert!(MeanCi::of(&[5.0]).ci95.is_nan());
        assert!((t_quantile_95(1000) - 1.962).abs() < 1e-3);
    }

    #[test]
    fn wilson_interval_matches_a_known_value() {
        // 8 of 10: Wilson 95 % interval [0.490, 0.943].
        let r = Rate::of(8, 10);
        assert!((r.low - 0.4902).abs() < 1e-3 && (r.high - 0.9433).abs() < 1e-3, "{r:?}");
        let zero = Rate::of(0, 500);
        assert!(zero.low.abs() < 1e-12);
        assert!(zero.high > 0.0 && zero.high < 0.01);
    }
}

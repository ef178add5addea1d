//! A linear probe: multinomial logistic regression on standardised inputs, trained by
//! full-batch gradient descent with momentum; accuracy and confusion matrix.

use serde::Serialize;

/// Classes of every target (styles and intentions both have three).
pub const CLASSES: usize = 3;

/// A trained probe.
pub struct LinearProbe {
    mean: Vec<f64>,
    scale: Vec<f64>,
    /// (d + 1) × CLASSES, bias last.
    w: Vec<[f64; CLASSES]>,
}

/// Test-set figures of a probe.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeScore {
    pub accuracy: f64,
    /// `confusion[truth][predicted]` counts.
    pub confusion: [[u32; CLASSES]; CLASSES],
}

impl LinearProbe {
    /// Fits rows `x` (all of one width) to labels `y` (< CLASSES).
    pub fn fit(x: &[Vec<f32>], y: &[u8], iterations: u32, l2: f64) -> Self {
        let d = x.first().map_or(0, Vec::len);
        let n = x.len().max(1) as f64;
        let (mean, var) = column_mean_and_variance(x);
        let scale: Vec<f64> = var.iter().map(|v| if *v > 1e-12 { 1.0 / v.sqrt() } else { 0.0 }).collect();
        let z: Vec<Vec<f64>> = x.iter().map(|r| standardise(r, &mean, &scale)).collect();
        let mut w = vec![[0.0; CLASSES]; d + 1];
        let mut velocity = vec![[0.0; CLASSES]; d + 1];
        let lr = 0.5;
        for _ in 0..iterations {
            let mut grad = vec![[0.0; CLASSES]; d + 1];
            for (row, &label) in z.iter().zip(y) {
                let p = softmax(&logits(&w, row));
                for c in 0..CLASSES {
                    let e = p[c] - if label as usize == c { 1.0 } else { 0.0 };
                    for (g, v) in grad.iter_mut().zip(row.iter().chain(std::iter::once(&1.0))) {
                        g[c] += e * v / n;
                    }
                }
            }
            for ((wk, gk), vk) in w.iter_mut().zip(&grad).zip(velocity.iter_mut()) {
                for c in 0..CLASSES {
                    vk[c] = 0.9 * vk[c] - lr * (gk[c] + l2 * wk[c]);
                    wk[c] += vk[c];
                }
            }
        }
        LinearProbe { mean, scale, w }
    }

    pub fn predict(&self, row: &[f32]) -> u8 {
        let l = logits(&self.w, &standardise(row, &self.mean, &self.scale));
        (0..CLASSES).max_by(|a, b| l[*a].total_cmp(&l[*b])).unwrap_or(0) as u8
    }

    pub fn score(&self, x: &[Vec<f32>], y: &[u8]) -> ProbeScore {
        score_with(|row| self.predict(row), x, y)
    }
}

/// Mean and population variance of each column of `x` (rows of one width).
pub fn column_mean_and_variance(x: &[Vec<f32>]) -> (Vec<f64>, Vec<f64>) {
    let d = x.first().map_or(0, Vec::len);
    let n = x.len().max(1) as f64;
    let mut mean = vec![0.0; d];
    let mut var = vec![0.0; d];
    for row in x {
        for (m, v) in mean.iter_mut().zip(row) {
            *m += *v as f64 / n;
        }
    }
    for row in x {
        for ((s, v), m) in var.iter_mut().zip(row).zip(&mean) {
            *s += (*v as f64 - m).powi(2) / n;
        }
    }
    (mean, var)
}

fn standardise(row: &[f32], mean: &[f64], scale: &[f64]) -> Vec<f64> {
    row.iter().zip(mean).zip(scale).map(|((v, m), s)| (*v as f64 - m) * s).collect()
}

fn logits(w: &[[f64; CLASSES]], row: &[f64]) -> [f64; CLASSES] {
    let mut out = w[w.len() - 1];
    for (wk, v) in w.iter().zip(row) {
        for c in 0..CLASSES {
            out[c] += wk[c] * v;
        }
    }
    out
}

fn softmax(l: &[f64; CLASSES]) -> [f64; CLASSES] {
    let m = l.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let e = l.map(|v| (v - m).exp());
    let s: f64 = e.iter().sum();
    e.map(|v| v / s)
}

/// Accuracy of always answering the most frequent training class.
pub fn majority_accuracy(train: &[u8], test: &[u8]) -> f64 {
    let mut counts = [0usize; CLASSES];
    for &c in train {
        counts[(c as usize).min(CLASSES - 1)] += 1;
    }
    let best = (0..CLASSES).max_by_key(|c| counts[*c]).unwrap_or(0) as u8;
    test.iter().filter(|&&c| c == best).count() as f64 / test.len().max(1) as f64
}

/// Accuracy and confusion matrix ([truth][predicted]) of `predict` on rows `x` with labels `y`.
fn score_with(predict: impl Fn(&[f32]) -> u8, x: &[Vec<f32>], y: &[u8]) -> ProbeScore {
    let mut confusion = [[0u32; CLASSES]; CLASSES];
    for (row, &label) in x.iter().zip(y) {
        confusion[(label as usize).min(CLASSES - 1)][(predict(row) as usize).min(CLASSES - 1)] += 1;
    }
    let correct: u32 = (0..CLASSES).map(|c| confusion[c][c]).sum();
    ProbeScore { accuracy: correct as f64 / x.len().max(1) as f64, confusion }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_classes_are_learned_and_noise_is_not() {
        // Class = which third of [0, 3) the first input falls in; the second input is noise.
        let x: Vec<Vec<f32>> = (0..300).map(|i| vec![(i % 3) as f32 + 0.5, ((i * 7919) % 13) as f32]).collect();
        let y: Vec<u8> = (0..300).map(|i| (i % 3) as u8).collect();
        let probe = LinearProbe::fit(&x, &y, 300, 1e-4);
        let s = probe.score(&x, &y);
        assert!(s.accuracy > 0.99, "{s:?}");
        assert_eq!(s.confusion[1][1], 100);
        let noise_only: Vec<Vec<f32>> = x.iter().map(|r| vec![r[1]]).collect();
        let s = LinearProbe::fit(&noise_only, &y, 300, 1e-4).score(&noise_only, &y);
        assert!(s.accuracy < 0.5, "{s:?}");
        assert!((majority_accuracy(&y, &y) - 1.0 / 3.0).abs() < 1e-9);
    }
}

/// k-nearest-neighbour classifier on standardised inputs (a non-linear probe): majority
/// vote of the k closest reference rows, ties to the lower class.
pub struct KnnProbe {
    k: usize,
    mean: Vec<f64>,
    scale: Vec<f64>,
    reference: Vec<Vec<f64>>,
    labels: Vec<u8>,
}

impl KnnProbe {
    pub fn fit(x: &[Vec<f32>], y: &[u8], k: usize) -> Self {
        let linear = LinearProbe::fit(x, y, 0, 0.0); // for its standardisation only
        let reference = x.iter().map(|r| standardise(r, &linear.mean, &linear.scale)).collect();
        KnnProbe { k: k.max(1), mean: linear.mean, scale: linear.scale, reference, labels: y.to_vec() }
    }

    /// The same classifier on the rows as they are (Euclidean distance in their own units):
    /// for a VAE's μ, whose prior N(0, I) already gives every entry one scale, so that an
    /// entry the encoder leaves unused (μ ≈ 0 everywhere) adds nothing to a distance, where
    /// standardising would blow its noise up to the scale of the used ones.
    pub fn fit_unscaled(x: &[Vec<f32>], y: &[u8], k: usize) -> Self {
        let d = x.first().map_or(0, Vec::len);
        let (mean, scale) = (vec![0.0; d], vec![1.0; d]);
        let reference = x.iter().map(|r| standardise(r, &mean, &scale)).collect();
        KnnProbe { k: k.max(1), mean, scale, reference, labels: y.to_vec() }
    }

    pub fn predict(&self, row: &[f32]) -> u8 {
        let q = standardise(row, &self.mean, &self.scale);
        let mut best: Vec<(f64, u8)> = Vec::with_capacity(self.k + 1);
        for (r, &label) in self.reference.iter().zip(&self.labels) {
            let d: f64 = r.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum();
            if best.len() < self.k || d < best[best.len() - 1].0 {
                let at = best.partition_point(|(bd, _)| *bd <= d);
                best.insert(at, (d, label));
                best.truncate(self.k);
            }
        }
        let mut votes = [0usize; CLASSES];
        for (_, l) in &best {
            votes[(*l as usize).min(CLASSES - 1)] += 1;
        }
        (0..CLASSES).max_by(|a, b| votes[*a].cmp(&votes[*b]).then(b.cmp(a))).unwrap_or(0) as u8
    }

    pub fn score(&self, x: &[Vec<f32>], y: &[u8]) -> ProbeScore {
        score_with(|row| self.predict(row), x, y)
    }
}

#[cfg(test)]
mod knn_tests {
    use super::*;

    #[test]
    fn knn_separates_rings_a_linear_probe_cannot() {
        // Class = ring index (radius 1, 2, 3) around the origin: not linearly separable.
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..600 {
            let a = i as f32 * 0.37;
            let c = (i % 3) as u8;
            let r = 1.0 + c as f32;
            x.push(vec![r * a.cos(), r * a.sin()]);
            y.push(c);
        }
        let knn = KnnProbe::fit(&x[..450], &y[..450], 5).score(&x[450..], &y[450..]);
        let linear = LinearProbe::fit(&x[..450], &y[..450], 300, 1e-4).score(&x[450..], &y[450..]);
        assert!(knn.accuracy > 0.95, "{knn:?}");
        assert!(linear.accuracy < 0.6, "{linear:?}");
    }

    #[test]
    fn column_moments_are_per_entry() {
        let (mean, var) = column_mean_and_variance(&[vec![1.0, 5.0], vec![3.0, 5.0]]);
        assert_eq!((mean, var), (vec![2.0, 5.0], vec![1.0, 0.0]));
    }

    #[test]
    fn unscaled_knn_ignores_nearly_constant_noise_entries() {
        use rand::{Rng, SeedableRng};
        // Class = band of the first entry; eleven more entries are tiny noise, as the latent
        // entries the encoder does not use. Standardised, the noise outweighs the signal;
        // unscaled, it weighs nothing.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..900 {
            let c = (i % 3) as u8;
            let mut row = vec![c as f32 + rng.random_range(-0.4..0.4)];
            row.extend((0..11).map(|_| rng.random_range(-1e-3..1e-3)));
            x.push(row);
            y.push(c);
        }
        let unscaled = KnnProbe::fit_unscaled(&x[..600], &y[..600], 15).score(&x[600..], &y[600..]);
        let scaled = KnnProbe::fit(&x[..600], &y[..600], 15).score(&x[600..], &y[600..]);
        assert!(unscaled.accuracy > 0.99, "{unscaled:?}");
        assert!(scaled.accuracy < unscaled.accuracy - 0.05, "{scaled:?}");
    }
}

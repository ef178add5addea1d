//! How good the latents are, on the test split: reconstruction error, and how well linear
//! probes on μ predict style and intention, against the same probe on hand-made features
//! of the same windows (and on both together); a 2-D PCA projection of μ coloured by style.

use crate::config::{DataConfig, EvalConfig};
use crate::data::{Sample, Split, split};
use crate::model::DplModel;
use crate::plot;
use crate::probe::{KnnProbe, LinearProbe, ProbeScore, column_mean_and_variance, majority_accuracy};
use crate::train::evaluate_loss;
use crate::window::WindowBatch;
use candle_core::Device;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;

/// One probe's result.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeResult {
    /// `latent`, `features` (all four), `own_features` (without the headway) or
    /// `latent+features`.
    pub inputs: String,
    /// `style` or `intention`.
    pub target: String,
    /// `linear` (logistic regression) or `knn`.
    pub probe: String,
    #[serde(flatten)]
    pub score: ProbeScore,
}

/// Everything `dpl eval` reports.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub test_windows: usize,
    pub probe_train_windows: usize,
    /// Windows the k-NN probe classifies, drawn at random from the test windows [-].
    pub knn_test_windows: usize,
    /// Reference windows of the k-NN probe, drawn at random from the probe training windows [-].
    pub knn_reference_windows: usize,
    /// Test reconstruction at z = μ: root mean squared error per coordinate [m].
    pub reconstruction_rmse_m: f64,
    /// Test KL per window [nats].
    pub kl: f64,
    /// Test loss (reconstruction + β·KL) in training units.
    pub loss: f64,
    /// Variance of each entry of μ over the test windows [-]: an entry near 0 is one the
    /// encoder does not use (its posterior is the prior).
    pub latent_variance: Vec<f64>,
    /// Entries of μ whose test variance exceeds 0.01, the active-unit criterion of Burda,
    /// Grosse and Salakhutdinov (2016, "Importance Weighted Autoencoders") [-].
    pub active_units: usize,
    /// Always-the-most-frequent-class accuracy: what a probe must beat.
    pub majority_style_accuracy: f64,
    pub majority_intention_accuracy: f64,
    pub probes: Vec<ProbeResult>,
}

/// Encoder means of `samples`, batched.
pub fn latent_means(model: &DplModel, samples: &[&Sample], device: &Device) -> anyhow::Result<Vec<Vec<f32>>> {
    let mut out = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(1024) {
        let batch = WindowBatch::new(chunk.iter().map(|s| &s.window), &model.config, device)?;
        out.extend(model.encode(&batch)?.mu.to_vec2::<f32>()?);
    }
    Ok(out)
}

/// `n` distinct indices of `0..len` drawn with a fixed seed (all of `0..len`, in order, when
/// `n` ≥ `len`): a spread-out subset, where the first `n` would be a few episodes'
/// neighbourhood (the splits keep episode order).
pub fn sample_indices(len: usize, n: usize, seed: u64) -> Vec<usize> {
    if n >= len {
        return (0..len).collect();
    }
    let mut idx = rand::seq::index::sample(&mut ChaCha8Rng::seed_from_u64(seed), len, n).into_vec();
    idx.sort_unstable();
    idx
}

fn pick(mut s: Vec<&Sample>, max: usize, seed: u64) -> Vec<&Sample> {
    if max > 0 && s.len() > max {
        s.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        s.truncate(max);
    }
    s
}

/// Evaluates `model` on `samples` (split with `data`); writes the projection PNG to
/// `projection_png` when given.
pub fn evaluate(
    model: &DplModel,
    samples: &[Sample],
    data: &DataConfig,
    cfg: &EvalConfig,
    kl_weight: f64,
    projection_png: Option<&Path>,
) -> anyhow::Result<EvalReport> {
    let device = Device::Cpu;
    let train = pick(split(samples, Split::Train, data), cfg.probe_train_windows, 11);
    let test = pick(split(samples, Split::Test, data), cfg.test_windows, 12);
    anyhow::ensure!(!train.is_empty() && !test.is_empty(), "the data set has no training or no test windows");
    let bar = crate::data::progress(4, "eval");
    let (loss, recon, kl) = evaluate_loss(model, &test, 1024, kl_weight, &device)?;
    bar.inc(1);
    let mu_train = latent_means(model, &train, &device)?;
    let mu_test = latent_means(model, &test, &device)?;
    bar.inc(1);
    let feats = |s: &[&Sample]| -> Vec<Vec<f32>> { s.iter().map(|s| s.features.to_vec()).collect() };
    let both = |mu: &[Vec<f32>], s: &[&Sample]| -> Vec<Vec<f32>> {
        mu.iter().zip(s).map(|(m, s)| m.iter().chain(&s.features).copied().collect()).collect()
    };
    // Own-trajectory features: the baseline without the headway, which needs the other
    // vehicles' positions that the encoder never sees.
    let own = |s: &[&Sample]| -> Vec<Vec<f32>> {
        s.iter().map(|s| vec![s.features[0], s.features[1], s.features[3]]).collect()
    };
    let inputs = [
        ("latent", mu_train.clone(), mu_test.clone()),
        ("features", feats(&train), feats(&test)),
        ("own_features", own(&train), own(&test)),
        ("latent+features", both(&mu_train, &train), both(&mu_test, &test)),
    ];
    // The k-NN probe's windows: the same random subsets for every input and target.
    let knn_ref = sample_indices(train.len(), cfg.knn_reference_windows, 13);
    let knn_test = sample_indices(test.len(), cfg.knn_test_windows, 14);
    let rows = |x: &[Vec<f32>], idx: &[usize]| -> Vec<Vec<f32>> { idx.iter().map(|&i| x[i].clone()).collect() };
    let labels = |y: &[u8], idx: &[usize]| -> Vec<u8> { idx.iter().map(|&i| y[i]).collect() };
    type Label = fn(&Sample) -> u8;
    let targets: [(&str, Label); 2] = [("style", |s| s.style), ("intention", |s| s.intention)];
    let mut probes = Vec::new();
    for (target, label) in targets {
        let y_train: Vec<u8> = train.iter().map(|s| label(s)).collect();
        let y_test: Vec<u8> = test.iter().map(|s| label(s)).collect();
        for (name, x_train, x_test) in &inputs {
            let probe = LinearProbe::fit(x_train, &y_train, cfg.probe_iterations, cfg.probe_l2);
            probes.push(ProbeResult {
                inputs: name.to_string(),
                target: target.to_string(),
                probe: "linear".to_string(),
                score: probe.score(x_test, &y_test),
            });
            let knn = KnnProbe::fit(&rows(x_train, &knn_ref), &labels(&y_train, &knn_ref), cfg.knn_k);
            probes.push(ProbeResult {
                inputs: name.to_string(),
                target: target.to_string(),
                probe: format!("knn{}", cfg.knn_k),
                score: knn.score(&rows(x_test, &knn_test), &labels(&y_test, &knn_test)),
            });
        }
        // μ in the prior's own metric as well (the features' units need standardising; μ's do not).
        let knn = KnnProbe::fit_unscaled(&rows(&mu_train, &knn_ref), &labels(&y_train, &knn_ref), cfg.knn_k);
        probes.push(ProbeResult {
            inputs: "latent".to_string(),
            target: target.to_string(),
            probe: format!("knn{}_unscaled", cfg.knn_k),
            score: knn.score(&rows(&mu_test, &knn_test), &labels(&y_test, &knn_test)),
        });
    }
    bar.inc(1);
    if let Some(path) = projection_png {
        let shown = &mu_test[..mu_test.len().min(cfg.projection_points)];
        let projected = pca_2d(shown);
        let points: Vec<_> = projected.iter().zip(&test).map(|(p, s)| (p[0], p[1], s.style)).collect();
        plot::scatter(&points, path)?;
    }
    bar.finish_and_clear();
    let styles = |s: &[&Sample]| s.iter().map(|s| s.style).collect::<Vec<_>>();
    let intentions = |s: &[&Sample]| s.iter().map(|s| s.intention).collect::<Vec<_>>();
    let scale = model.config.position_scale;
    let (_, latent_variance) = column_mean_and_variance(&mu_test);
    Ok(EvalReport {
        active_units: latent_variance.iter().filter(|v| **v > 0.01).count(),
        latent_variance,
        test_windows: test.len(),
        probe_train_windows: train.len(),
        knn_test_windows: knn_test.len(),
        knn_reference_windows: knn_ref.len(),
        reconstruction_rmse_m: recon.sqrt() * scale,
        kl,
        loss,
        majority_style_accuracy: majority_accuracy(&styles(&train), &styles(&test)),
        majority_intention_accuracy: majority_accuracy(&intentions(&train), &intentions(&test)),
        probes,
    })
}

/// Projection of rows on their first two principal components (power iteration with
/// deflation on the covariance).
pub fn pca_2d(rows: &[Vec<f32>]) -> Vec<[f32; 2]> {
    let d = rows.first().map_or(0, Vec::len);
    if d == 0 {
        return rows.iter().map(|_| [0.0, 0.0]).collect();
    }
    let n = rows.len() as f64;
    let mut mean = vec![0.0f64; d];
    for r in rows {
        for (m, v) in mean.iter_mut().zip(r) {
            *m += *v as f64 / n;
        }
    }
    let mut cov = vec![vec![0.0f64; d]; d];
    for r in rows {
        let c: Vec<f64> = r.iter().zip(&mean).map(|(v, m)| *v as f64 - m).collect();
        for i in 0..d {
            for j in 0..d {
                cov[i][j] += c[i] * c[j] / n;
            }
        }
    }
    let mut components = Vec::new();
    for k in 0..2.min(d) {
        let mut v: Vec<f64> = (0..d).map(|i| 1.0 + (i + k) as f64 * 0.1).collect();
        for _ in 0..200 {
            let mut next: Vec<f64> = (0..d).map(|i| (0..d).map(|j| cov[i][j] * v[j]).sum()).collect();
            let norm = next.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-15 {
                break;
            }
            next.iter_mut().for_each(|x| *x /= norm);
            v = next;
        }
        let lambda: f64 = (0..d).map(|i| v[i] * (0..d).map(|j| cov[i][j] * v[j]).sum::<f64>()).sum();
        for i in 0..d {
            for j in 0..d {
                cov[i][j] -= lambda * v[i] * v[j];
            }
        }
        components.push(v);
    }
    rows.iter()
        .map(|r| {
            let mut out = [0.0f32; 2];
            for (o, c) in out.iter_mut().zip(&components) {
                *o = r.iter().zip(&mean).zip(c).map(|((x, m), c)| (*x as f64 - m) * c).sum::<f64>() as f32;
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knn_windows_are_a_seeded_spread_out_subset() {
        let a = sample_indices(75_239, 10_000, 14);
        assert_eq!(a, sample_indices(75_239, 10_000, 14), "same seed, same windows");
        assert_ne!(a, sample_indices(75_239, 10_000, 15));
        assert_eq!(a.len(), 10_000);
        assert!(a.windows(2).all(|w| w[0] < w[1]), "distinct, sorted");
        // Spread over the whole split, not its first 10,000 windows: each tenth gets ~1,000.
        for k in 0..10 {
            let in_tenth = a.iter().filter(|&&i| i * 10 / 75_239 == k).count();
            assert!((800..1200).contains(&in_tenth), "tenth {k}: {in_tenth}");
        }
        assert_eq!(sample_indices(5, 10, 1), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn pca_finds_the_long_axis() {
        // Points along (1, 1, 0) with small spread along (1, −1, 0).
        let rows: Vec<Vec<f32>> = (0..50)
            .map(|i| {
                let t = i as f32 - 25.0;
                let s = if i % 2 == 0 { 0.1 } else { -0.1 };
                vec![t + s, t - s, 0.0]
            })
            .collect();
        let p = pca_2d(&rows);
        let spread = |k: usize| p.iter().map(|q| q[k] * q[k]).sum::<f32>();
        assert!(spread(0) > 1000.0 * spread(1), "{} {}", spread(0), spread(1));
        // The first coordinate is ±√2 · t.
        assert!(((p[49][0] - p[0][0]).abs() - 49.0 * 2f32.sqrt()).abs() < 1e-2);
    }
}

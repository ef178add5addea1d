//! Training: Adam on reconstruction + β·KL, batches of windows, early stopping on the
//! validation loss, best and last checkpoints with sidecars, a loss-curve PNG, resuming.

use crate::adam::Adam;
use crate::checkpoint::{BEST_FILE, EpochStats, LAST_FILE, LAST_OPTIM_FILE, LOSS_PLOT_FILE, Sidecar};
use crate::config::{DataConfig, ModelConfig, TrainConfig};
use crate::data::{Sample, Split, progress, split};
use crate::model::DplModel;
use crate::plot;
use crate::weights::Weights;
use crate::window::WindowBatch;
use anyhow::Context;
use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;
use std::time::Instant;

/// Everything one training run needs.
pub struct TrainJob<'a> {
    pub model: ModelConfig,
    pub train: TrainConfig,
    /// The config the samples were generated with (its split fractions and seed apply).
    pub data: DataConfig,
    pub data_source: String,
    pub samples: &'a [Sample],
    /// Output directory for checkpoints and the loss curve.
    pub out: &'a Path,
    /// Continue from `out/last.safetensors` (and its optimiser state) if present.
    pub resume: bool,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct TrainReport {
    pub epochs: u32,
    pub best_epoch: u32,
    pub best_validation_loss: f64,
    pub wall_time: f64,
    pub stopped: String,
}

/// Training's β at `epoch` (1-based): `kl_weight`, scaled by epoch/N during a warm-up of N
/// epochs.
pub fn kl_weight_at(cfg: &TrainConfig, epoch: u32) -> f64 {
    if cfg.kl_warmup_epochs == 0 || epoch >= cfg.kl_warmup_epochs {
        cfg.kl_weight
    } else {
        cfg.kl_weight * f64::from(epoch) / f64::from(cfg.kl_warmup_epochs)
    }
}

/// Standard-normal noise ε (rows × cols) from a seeded stream.
pub fn noise(rows: usize, cols: usize, seed: u64, device: &Device) -> candle_core::Result<Tensor> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..rows * cols).map(|_| StandardNormal.sample(&mut rng)).collect();
    Tensor::from_vec(v, (rows, cols), device)
}

/// Validation loss terms at z = μ, averaged over windows: (total, reconstruction, kl).
pub fn evaluate_loss(
    model: &DplModel,
    samples: &[&Sample],
    batch_size: usize,
    kl_weight: f64,
    device: &Device,
) -> anyhow::Result<(f64, f64, f64)> {
    let mut sums = (0.0, 0.0, 0.0);
    let mut n = 0usize;
    for chunk in samples.chunks(batch_size.max(1)) {
        let batch = WindowBatch::new(chunk.iter().map(|s| &s.window), &model.config, device)?;
        let eps = Tensor::zeros((chunk.len(), model.config.latent_size), candle_core::DType::F32, device)?;
        let loss = model.loss(&batch, &eps, kl_weight)?;
        let w = chunk.len() as f64;
        sums.0 += loss.total.to_scalar::<f32>()? as f64 * w;
        sums.1 += loss.reconstruction.to_scalar::<f32>()? as f64 * w;
        sums.2 += loss.kl.to_scalar::<f32>()? as f64 * w;
        n += chunk.len();
    }
    let n = n.max(1) as f64;
    Ok((sums.0 / n, sums.1 / n, sums.2 / n))
}

fn subsample(samples: Vec<&Sample>, max: usize, seed: u64) -> Vec<&Sample> {
    if max == 0 || samples.len() <= max {
        return samples;
    }
    let mut s = samples;
    s.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    s.truncate(max);
    s
}

/// Runs training to early stopping, the epoch ceiling or the wall-time budget.
pub fn train(job: TrainJob<'_>) -> anyhow::Result<TrainReport> {
    let device = Device::Cpu;
    let cfg = &job.train;
    std::fs::create_dir_all(job.out).with_context(|| format!("creating {}", job.out.display()))?;
    let train_set = split(job.samples, Split::Train, &job.data);
    let val_set = subsample(split(job.samples, Split::Validation, &job.data), cfg.max_validation_windows, cfg.seed);
    anyhow::ensure!(!train_set.is_empty(), "no training windows (check the data set and its split)");
    anyhow::ensure!(!val_set.is_empty(), "no validation windows (validation_fraction 0, or too few episodes)");

    let last_path = job.out.join(LAST_FILE);
    let best_path = job.out.join(BEST_FILE);
    let (weights, mut sidecar, mut adam) = if job.resume && last_path.exists() {
        let side = Sidecar::load(&last_path)?;
        anyhow::ensure!(
            side.model == job.model,
            "{}: its model config differs from the requested one; resume with the same config",
            last_path.display()
        );
        // Only when to stop may change on resume: the sidecar's command must still make the
        // same weights from scratch.
        let but_when_to_stop =
            |t: &TrainConfig| TrainConfig { max_epochs: 0, patience: 0, max_wall_time: 0.0, ..t.clone() };
        anyhow::ensure!(
            but_when_to_stop(&side.train) == but_when_to_stop(cfg),
            "{}: its training config differs from the requested one in more than max_epochs, patience and \
             max_wall_time; resume with the same config",
            last_path.display()
        );
        let mut side = Sidecar { train: cfg.clone(), ..side };
        let threads = candle_core::utils::get_num_threads();
        if side.threads.is_some_and(|n| n != threads) {
            tracing::warn!(
                was = side.threads,
                now = threads,
                "resuming on another thread count: the result will match a fresh run only to rounding"
            );
            side.threads = None;
        }
        let w = Weights::load(&last_path, &job.model, &device)?;
        let mut adam = Adam::new(&w, cfg.learning_rate)?;
        adam.load(&job.out.join(LAST_OPTIM_FILE))?;
        tracing::info!(epoch = side.epoch, steps = adam.steps, "resuming from {}", last_path.display());
        (w, side, adam)
    } else {
        let w = Weights::init(&job.model, cfg.seed, &device)?;
        let adam = Adam::new(&w, cfg.learning_rate)?;
        let side = Sidecar {
            model: job.model.clone(),
            train: cfg.clone(),
            data: job.data.clone(),
            data_source: job.data_source.clone(),
            train_windows: train_set.len(),
            validation_windows: val_set.len(),
            epoch: 0,
            best_epoch: 0,
            best_validation_loss: f64::INFINITY,
            optimizer_steps: 0,
            history: Vec::new(),
            parameters: w.parameter_count(),
            stopped: None,
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            threads: Some(candle_core::utils::get_num_threads()),
            command: None,
        };
        (w, side, adam)
    };
    let model = DplModel::new(job.model.clone(), weights);
    tracing::info!(
        parameters = model.weights.parameter_count(),
        train = train_set.len(),
        validation = val_set.len(),
        "training"
    );
    let started = Instant::now();
    let wall_before = sidecar.history.last().map(|h| h.wall_time).unwrap_or(0.0);
    let mut stopped = format!("epoch ceiling {}", cfg.max_epochs);
    let start_epoch = sidecar.epoch + 1;
    for epoch in start_epoch..=cfg.max_epochs {
        let mut order = train_set.clone();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(cfg.seed ^ ((epoch as u64) << 32)));
        if cfg.max_train_windows > 0 {
            order.truncate(cfg.max_train_windows);
        }
        let batches = order.len().div_ceil(cfg.batch_size);
        let bar = progress(batches as u64, &format!("epoch {epoch}"));
        let mut loss_sum = 0.0;
        let kl_weight = kl_weight_at(cfg, epoch);
        for (b, chunk) in order.chunks(cfg.batch_size).enumerate() {
            let batch = WindowBatch::new(chunk.iter().map(|s| &s.window), &model.config, &device)?;
            let seed = cfg.seed ^ ((epoch as u64) << 32) ^ (b as u64 + 1).wrapping_mul(0x9e37_79b9);
            let eps = noise(chunk.len(), model.config.latent_size, seed, &device)?;
            let loss = model.loss(&batch, &eps, kl_weight)?;
            let value = loss.total.to_scalar::<f32>()? as f64;
            anyhow::ensure!(value.is_finite(), "training loss became {value} at epoch {epoch}, batch {b}");
            let grads = loss.total.backward()?;
            adam.step(&model.weights, &grads)?;
            loss_sum += value;
            bar.set_message(format!("epoch {epoch} loss {value:.5}"));
            bar.inc(1);
        }
        bar.finish_and_clear();
        let (vl, vr, vk) = evaluate_loss(&model, &val_set, cfg.batch_size, cfg.kl_weight, &device)?;
        let wall = wall_before + started.elapsed().as_secs_f64();
        let stats = EpochStats {
            epoch,
            train_loss: loss_sum / batches.max(1) as f64,
            validation_loss: vl,
            validation_reconstruction: vr,
            validation_kl: vk,
            wall_time: wall,
        };
        tracing::info!(
            epoch,
            train = stats.train_loss,
            validation = vl,
            reconstruction = vr,
            kl = vk,
            wall_s = wall,
            "epoch done"
        );
        sidecar.history.push(stats);
        sidecar.epoch = epoch;
        sidecar.optimizer_steps = adam.steps;
        sidecar.command = Some(sidecar.reproduce_command(job.out)?);
        if vl < sidecar.best_validation_loss {
            sidecar.best_validation_loss = vl;
            sidecar.best_epoch = epoch;
            model.weights.save(&best_path)?;
            sidecar.save(&best_path)?;
        }
        model.weights.save(&last_path)?;
        adam.save(&job.out.join(LAST_OPTIM_FILE))?;
        sidecar.save(&last_path)?;
        if let Err(e) = plot::loss_curve(&sidecar.history, &job.out.join(LOSS_PLOT_FILE)) {
            tracing::warn!("loss plot not written: {e}");
        }
        // Not during the warm-up: the training objective is still changing.
        if epoch >= sidecar.best_epoch + cfg.patience && epoch >= cfg.kl_warmup_epochs {
            stopped = format!("early stop: no better validation loss for {} epochs", cfg.patience);
            break;
        }
        if cfg.max_wall_time > 0.0 && started.elapsed().as_secs_f64() >= cfg.max_wall_time {
            stopped = format!("wall-time budget {} s", cfg.max_wall_time);
            break;
        }
    }
    sidecar.stopped = Some(stopped.clone());
    sidecar.save(&last_path)?;
    if best_path.exists() {
        // Record the final history and reason in the best checkpoint's sidecar too.
        let mut best = Sidecar::load(&best_path)?;
        best.history = sidecar.history.clone();
        best.stopped = Some(stopped.clone());
        best.save(&best_path)?;
    }
    tracing::info!(best_epoch = sidecar.best_epoch, best = sidecar.best_validation_loss, "{stopped}");
    Ok(TrainReport {
        epochs: sidecar.epoch,
        best_epoch: sidecar.best_epoch,
        best_validation_loss: sidecar.best_validation_loss,
        wall_time: sidecar.history.last().map(|h| h.wall_time).unwrap_or(0.0),
        stopped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::generate_samples;

    fn tiny_model() -> ModelConfig {
        ModelConfig { embedding_size: 8, hidden_size: 16, latent_size: 3, ..ModelConfig::default() }
    }

    fn tiny_data() -> (DataConfig, Vec<Sample>) {
        let data = DataConfig { episodes: 12, episode_time: 8.0, validation_fraction: 0.25, ..DataConfig::default() };
        let samples = generate_samples(&data).unwrap();
        (data, samples)
    }

    #[test]
    fn the_kl_warm_up_scales_beta_linearly_until_its_last_epoch() {
        let cfg = TrainConfig { kl_weight: 0.01, kl_warmup_epochs: 4, ..TrainConfig::default() };
        let betas: Vec<f64> = (1..=6).map(|e| kl_weight_at(&cfg, e)).collect();
        assert_eq!(betas, vec![0.0025, 0.005, 0.0075, 0.01, 0.01, 0.01]);
        let off = TrainConfig { kl_weight: 0.01, ..TrainConfig::default() };
        assert!((1..=3).all(|e| kl_weight_at(&off, e) == 0.01), "0: β from the start");
    }

    #[test]
    fn a_tiny_model_learns_and_resumes_where_it_stopped() {
        let (data, samples) = tiny_data();
        let dir = tempfile::tempdir().unwrap();
        let train_cfg = TrainConfig {
            learning_rate: 1e-2,
            batch_size: 64,
            max_epochs: 4,
            patience: 10,
            max_train_windows: 256,
            max_wall_time: 0.0,
            ..TrainConfig::default()
        };
        let job = |max_epochs: u32, resume: bool| TrainJob {
            model: tiny_model(),
            train: TrainConfig { max_epochs, ..train_cfg.clone() },
            data: data.clone(),
            data_source: "in-memory".into(),
            samples: &samples,
            out: dir.path(),
            resume,
        };
        let report = train(job(4, false)).unwrap();
        assert_eq!(report.epochs, 4);
        let side = Sidecar::load(&dir.path().join(LAST_FILE)).unwrap();
        let first = side.history[0].validation_loss;
        let last = side.history[3].validation_loss;
        assert!(last < 0.85 * first, "validation loss {first} → {last} did not fall");
        assert!(dir.path().join(BEST_FILE).exists() && dir.path().join(LOSS_PLOT_FILE).exists());
        let steps = side.optimizer_steps;
        assert_eq!(steps, 4 * 4, "256 windows per epoch in batches of 64");

        // Resuming continues the history and the optimiser's step count.
        let report = train(job(6, true)).unwrap();
        assert_eq!(report.epochs, 6);
        let side = Sidecar::load(&dir.path().join(LAST_FILE)).unwrap();
        assert_eq!(side.history.len(), 6);
        assert_eq!(side.optimizer_steps, steps + 8);
        assert_eq!(side.history[..4].iter().map(|h| h.epoch).collect::<Vec<_>>(), vec![1, 2, 3, 4]);
        assert_eq!(side.train.max_epochs, 6, "the sidecar keeps the stop settings it ran to");
        assert!(side.command.as_deref().unwrap().contains("train.max_epochs:=6"), "{:?}", side.command);

        // A resume that would change what the epochs compute is refused: the sidecar's
        // command could no longer make the weights.
        let other =
            TrainJob { train: TrainConfig { learning_rate: 5e-3, max_epochs: 8, ..train_cfg.clone() }, ..job(8, true) };
        let e = train(other).unwrap_err().to_string();
        assert!(e.contains("training config differs"), "{e}");
    }

    #[test]
    fn training_is_deterministic_for_a_seed() {
        let (data, samples) = tiny_data();
        let run = || {
            let dir = tempfile::tempdir().unwrap();
            let job = TrainJob {
                model: tiny_model(),
                train: TrainConfig { batch_size: 32, max_epochs: 1, max_train_windows: 64, ..TrainConfig::default() },
                data: data.clone(),
                data_source: "in-memory".into(),
                samples: &samples,
                out: dir.path(),
                resume: false,
            };
            train(job).unwrap();
            Sidecar::load(&dir.path().join(LAST_FILE)).unwrap().history[0].validation_loss
        };
        assert_eq!(run(), run());
    }
}

//! Speed figures: encoder inference for 15 HVs, one training step at batch 1024, and the
//! shipped training run's wall time (from its sidecar). Pin to one thread with
//! `RAYON_NUM_THREADS=1` for comparable numbers; the thread count used is reported.

use crate::adam::Adam;
use crate::checkpoint::Sidecar;
use crate::config::{ModelConfig, WINDOW_LEN};
use crate::model::DplModel;
use crate::train::noise;
use crate::weights::Weights;
use crate::window::{Window, WindowBatch};
use candle_core::Device;
use serde::Serialize;
use socialdrive_sim::stats;
use std::path::Path;
use std::time::Instant;

/// HVs in an encoder pass (the observation's 15 vehicles).
pub const ENCODER_BATCH: usize = 15;
/// Windows per training step (the paper's batch).
pub const TRAIN_BATCH: usize = 1024;

#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub what: String,
    pub preset: String,
    pub repeats: usize,
    pub p50_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub threads: usize,
    pub timings: Vec<Timing>,
    /// Wall time of the shipped default training run, from its sidecar [s].
    pub default_training_wall_time_s: Option<f64>,
    pub default_training_epochs: Option<u32>,
}

/// Deterministic synthetic windows: straight approaches at different speeds, some short.
pub fn synthetic_windows(n: usize) -> Vec<Window> {
    (0..n)
        .map(|i| {
            let valid = if i % 5 == 4 { 8 } else { WINDOW_LEN as u8 };
            let mut w = Window { positions: [[0.0; 2]; WINDOW_LEN], valid };
            let speed = 4.0 + (i % 7) as f32;
            for t in 0..valid as usize {
                w.positions[t] = [-60.0 + speed * 0.2 * t as f32, -2.0];
            }
            w
        })
        .collect()
}

fn time(what: &str, preset: &str, repeats: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<Timing> {
    anyhow::ensure!(repeats >= 1, "{what}: repeats = 0: at least one timed run is needed");
    f()?; // warm-up
    let mut ms = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let q = |q: f64| stats::quantile(&ms, q).unwrap_or(f64::NAN);
    Ok(Timing {
        what: what.to_string(),
        preset: preset.to_string(),
        repeats,
        p50_ms: q(0.5),
        min_ms: q(0.0),
        max_ms: q(1.0),
    })
}

/// Runs the benchmarks; `train_repeats` training steps per preset (0 skips them);
/// `shipped` is the shipped weights file whose sidecar holds the training wall time.
pub fn run(encoder_repeats: usize, train_repeats: usize, shipped: Option<&Path>) -> anyhow::Result<BenchReport> {
    let device = Device::Cpu;
    let mut timings = Vec::new();
    for (preset, cfg) in [("default", ModelConfig::default()), ("paper", ModelConfig::paper())] {
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 1, &device)?);
        let windows = synthetic_windows(ENCODER_BATCH);
        timings.push(time("encoder, 15 HVs", preset, encoder_repeats, || {
            let batch = WindowBatch::new(&windows, &cfg, &device)?;
            let enc = model.encode(&batch)?;
            let _ = enc.mu.to_vec2::<f32>()?;
            Ok(())
        })?);
        if train_repeats > 0 {
            let windows = synthetic_windows(TRAIN_BATCH);
            let mut adam = Adam::new(&model.weights, 5e-4)?;
            let mut seed = 0;
            timings.push(time("train step, batch 1024", preset, train_repeats, || {
                seed += 1;
                let batch = WindowBatch::new(&windows, &cfg, &device)?;
                let eps = noise(TRAIN_BATCH, cfg.latent_size, seed, &device)?;
                let loss = model.loss(&batch, &eps, 1e-3)?;
                let grads = loss.total.backward()?;
                adam.step(&model.weights, &grads)?;
                Ok(())
            })?);
        }
    }
    let side = shipped.and_then(|p| Sidecar::load(p).ok());
    Ok(BenchReport {
        threads: candle_core::utils::get_num_threads(),
        timings,
        default_training_wall_time_s: side.as_ref().and_then(|s| s.history.last().map(|h| h.wall_time)),
        default_training_epochs: side.as_ref().map(|s| s.epoch),
    })
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "threads: {}", self.threads)?;
        writeln!(
            f,
            "{:<24} {:<8} {:>8} {:>10} {:>10} {:>10}",
            "what", "preset", "repeats", "p50 ms", "min ms", "max ms"
        )?;
        for t in &self.timings {
            writeln!(
                f,
                "{:<24} {:<8} {:>8} {:>10.3} {:>10.3} {:>10.3}",
                t.what, t.preset, t.repeats, t.p50_ms, t.min_ms, t.max_ms
            )?;
        }
        match (self.default_training_wall_time_s, self.default_training_epochs) {
            (Some(w), Some(e)) => writeln!(f, "shipped default training run: {w:.0} s over {e} epochs"),
            _ => writeln!(f, "shipped default training run: no sidecar found"),
        }
    }
}

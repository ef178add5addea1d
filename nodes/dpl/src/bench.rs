//! Speed figures: encoder inference for 15 HVs and one training step at batch 1024 (the
//! shipped training run's wall time is in its own sidecar, `history[-1].wall_time`). Pin to one thread with
//! `RAYON_NUM_THREADS=1` for comparable numbers; the thread count used is reported, and so
//! are the CPU time of each repeat and the machine's load average, since on a shared machine
//! the wall time also counts the time other processes held the cores.

use crate::adam::Adam;
use crate::config::{ModelConfig, WINDOW_LEN};
use crate::gru::GruImpl;
use crate::model::DplModel;
use crate::train::noise;
use crate::weights::Weights;
use crate::window::{Window, WindowBatch};
use candle_core::Device;
use serde::Serialize;
use socialdrive_sim::stats;
use std::time::Instant;

/// HVs in an encoder pass (the observation's 15 vehicles).
pub const ENCODER_BATCH: usize = 15;
/// Windows per training step (the paper's batch).
pub const TRAIN_BATCH: usize = 1024;

/// One benchmark's figures over its repeats (after one warm-up).
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub what: String,
    pub preset: String,
    /// GRU implementation (`fused` or `reference`).
    pub gru: GruImpl,
    pub repeats: usize,
    /// Wall time: median, fastest, slowest [ms].
    pub p50_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
    /// Median CPU time of the process (all threads, user + system) per repeat [ms].
    pub cpu_p50_ms: f64,
    /// Multiply-adds of one repeat's matrix products, counted twice (encoder only) [GFLOP].
    pub gflop: Option<f64>,
    /// `gflop` at the rate of [`BenchReport::matmul_gflops`]: no implementation on this
    /// machine and thread count gets much under it (encoder only) [ms].
    pub floor_ms: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub threads: usize,
    /// 1-minute load average before and after the run (from /proc/loadavg) [-].
    pub load_average_before: Option<f64>,
    pub load_average_after: Option<f64>,
    /// Whether malloc keeps freed memory ([`crate::alloc::keep_freed_memory`]).
    pub malloc_keeps_freed_memory: bool,
    pub timings: Vec<Timing>,
    /// The fastest rate of a 1024 × 1024 × 1024 f32 matrix product in candle here: about the
    /// most this machine computes on `threads` threads [GFLOP/s].
    pub matmul_gflops: f64,
}

/// Deterministic synthetic windows: straight approaches at different speeds, some short.
pub fn synthetic_windows(n: usize) -> Vec<Window> {
    (0..n)
        .map(|i| {
            let valid = if i % 5 == 4 { 8 } else { WINDOW_LEN as u8 };
            let mut w = Window::new([[0.0; 2]; WINDOW_LEN], valid);
            let speed = 4.0 + (i % 7) as f32;
            for t in 0..valid as usize {
                w.positions[t] = [-60.0 + speed * 0.2 * t as f32, -2.0];
            }
            w
        })
        .collect()
}

/// CPU time of the whole process so far (all threads, user + system) [s]; 0 where the
/// clock is not available.
pub fn process_cpu_time() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes one timespec.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        if rc == 0 { ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9 } else { 0.0 }
    }
    #[cfg(not(unix))]
    0.0
}

/// The 1-minute load average, where /proc/loadavg exists.
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

/// FLOPs of one encoder pass over `windows` windows: every `enc.*` matrix times the rows it
/// multiplies (the embedding and the GRU layers see every step of every window, the heads one
/// row per window). Gate nonlinearities and biases are left out: they are a few percent.
pub fn encoder_gflop(weights: &Weights, windows: usize) -> f64 {
    let flop: usize = weights
        .vars
        .iter()
        .filter(|(name, v)| name.starts_with("enc.") && v.as_tensor().rank() == 2)
        .map(|(name, v)| {
            let rows = if name.contains(".embed.") || name.contains(".gru") { WINDOW_LEN * windows } else { windows };
            2 * rows * v.as_tensor().elem_count()
        })
        .sum();
    flop as f64 * 1e-9
}

/// The best of a few 1024³ f32 products in candle [GFLOP/s].
pub fn matmul_gflops(device: &Device) -> anyhow::Result<f64> {
    const N: usize = 1024;
    let a = candle_core::Tensor::randn(0f32, 1.0, (N, N), device)?;
    let b = candle_core::Tensor::randn(0f32, 1.0, (N, N), device)?;
    let _ = a.matmul(&b)?; // warm-up
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let c = a.matmul(&b)?;
        let _ = c.flatten_all()?.get(0)?.to_scalar::<f32>()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(2.0 * (N * N * N) as f64 / best * 1e-9)
}

fn time(
    what: &str,
    preset: &str,
    gru: GruImpl,
    repeats: usize,
    mut f: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<Timing> {
    anyhow::ensure!(repeats >= 1, "{what}: repeats = 0: at least one timed run is needed");
    f()?; // warm-up
    let (mut ms, mut cpu) = (Vec::with_capacity(repeats), Vec::with_capacity(repeats));
    for _ in 0..repeats {
        let (t, c) = (Instant::now(), process_cpu_time());
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        cpu.push((process_cpu_time() - c) * 1e3);
    }
    let q = |q: f64| stats::quantile(&ms, q).unwrap_or(f64::NAN);
    Ok(Timing {
        what: what.to_string(),
        preset: preset.to_string(),
        gru,
        repeats,
        p50_ms: q(0.5),
        min_ms: q(0.0),
        max_ms: q(1.0),
        cpu_p50_ms: stats::median(&cpu).unwrap_or(f64::NAN),
        gflop: None,
        floor_ms: None,
    })
}

/// Runs the benchmarks for each GRU implementation of `grus`; `train_repeats` training steps
/// per preset (0 skips them).
pub fn run(encoder_repeats: usize, train_repeats: usize, grus: &[GruImpl]) -> anyhow::Result<BenchReport> {
    let device = Device::Cpu;
    let load_average_before = load_average();
    let peak = matmul_gflops(&device)?;
    let mut timings = Vec::new();
    let presets = [("default", ModelConfig::default()), ("paper", ModelConfig::paper())];
    for ((preset, cfg), &gru) in presets.iter().flat_map(|p| grus.iter().map(move |g| (p, g))) {
        let cfg = ModelConfig { gru, ..cfg.clone() };
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 1, &device)?);
        let windows = synthetic_windows(ENCODER_BATCH);
        // As the node's encoder runs it: GRU layers prepared once for the fixed weights.
        let prepared = model.prepare_encoder()?;
        let encoder = time("encoder, 15 HVs", preset, gru, encoder_repeats, || {
            let batch = WindowBatch::new(&windows, &cfg, &device)?;
            let enc = model.encode_prepared(&batch, Some(&prepared))?;
            let _ = enc.mu.to_vec2::<f32>()?;
            Ok(())
        })?;
        let gflop = encoder_gflop(&model.weights, ENCODER_BATCH);
        timings.push(Timing { gflop: Some(gflop), floor_ms: Some(gflop / peak * 1e3), ..encoder });
        if train_repeats > 0 {
            let windows = synthetic_windows(TRAIN_BATCH);
            let mut adam = Adam::new(&model.weights, 5e-4)?;
            let mut seed = 0;
            timings.push(time("train step, batch 1024", preset, gru, train_repeats, || {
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
    Ok(BenchReport {
        threads: candle_core::utils::get_num_threads(),
        load_average_before,
        load_average_after: load_average(),
        malloc_keeps_freed_memory: crate::alloc::keep_freed_memory(),
        timings,
        matmul_gflops: peak,
    })
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let load = |l: Option<f64>| l.map_or("?".to_string(), |l| format!("{l:.2}"));
        writeln!(
            f,
            "threads: {}; load average {} before, {} after",
            self.threads,
            load(self.load_average_before),
            load(self.load_average_after)
        )?;
        writeln!(
            f,
            "1024³ f32 matmul: {:.1} GFLOP/s (the floors below are the encoder's work at this rate)",
            self.matmul_gflops
        )?;
        writeln!(
            f,
            "{:<24} {:<8} {:<10} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "what", "preset", "gru", "repeats", "p50 ms", "min ms", "max ms", "cpu p50", "floor ms"
        )?;
        for t in &self.timings {
            let gru = serde_json::to_value(t.gru).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
            let floor = t.floor_ms.map_or("–".to_owned(), |x| format!("{x:.3}"));
            writeln!(
                f,
                "{:<24} {:<8} {:<10} {:>8} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>10}",
                t.what, t.preset, gru, t.repeats, t.p50_ms, t.min_ms, t.max_ms, t.cpu_p50_ms, floor
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_run_reports_wall_and_cpu_time_per_preset_and_implementation() {
        let r = run(2, 0, &[GruImpl::Fused, GruImpl::Reference]).unwrap();
        let rows: Vec<_> = r.timings.iter().map(|t| (t.preset.as_str(), t.gru)).collect();
        assert_eq!(
            rows,
            vec![
                ("default", GruImpl::Fused),
                ("default", GruImpl::Reference),
                ("paper", GruImpl::Fused),
                ("paper", GruImpl::Reference)
            ]
        );
        for t in &r.timings {
            assert!(t.min_ms > 0.0 && t.min_ms <= t.p50_ms && t.p50_ms <= t.max_ms, "{t:?}");
            assert!(t.cpu_p50_ms > 0.0, "{t:?}");
        }
        assert!(r.to_string().contains("reference"));
        assert!(r.matmul_gflops > 0.1, "{}", r.matmul_gflops);
        // The paper preset's encoder: embedding 2→128, GRU 128→256 and 256→256, heads on 256.
        let paper = r.timings.iter().find(|t| t.preset == "paper").unwrap();
        let by_hand = 2.0
            * 15.0
            * (20.0 * (128.0 * 2.0 + 768.0 * 128.0 + 3.0 * 768.0 * 256.0) + 256.0 * 256.0 + 2.0 * 16.0 * 256.0);
        assert!((paper.gflop.unwrap() * 1e9 / by_hand - 1.0).abs() < 1e-9, "{:?} vs {by_hand}", paper.gflop);
        assert!((paper.floor_ms.unwrap() - paper.gflop.unwrap() / r.matmul_gflops * 1e3).abs() < 1e-12);
        assert!(run(0, 0, &[GruImpl::Fused]).is_err(), "zero repeats are refused, not a panic");
    }
}

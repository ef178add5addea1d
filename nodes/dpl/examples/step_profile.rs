//! Times the pieces of one training step (forward, backward, Adam), or the encoder over 15
//! windows, for a preset and GRU implementation, with malloc keeping freed memory as the CLI
//! does: `cargo run --release -p socialdrive_dpl --example step_profile -- paper fused 3
//! [encoder]`.

use socialdrive_dpl::DplModel;
use socialdrive_dpl::adam::Adam;
use socialdrive_dpl::bench::{TRAIN_BATCH, process_cpu_time as cpu_time, synthetic_windows};
use socialdrive_dpl::config::ModelConfig;
use socialdrive_dpl::gru::GruImpl;
use socialdrive_dpl::train::noise;
use socialdrive_dpl::weights::Weights;
use socialdrive_dpl::window::WindowBatch;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("default", String::as_str);
    let gru = match args.get(2).map_or("fused", String::as_str) {
        "reference" => GruImpl::Reference,
        _ => GruImpl::Fused,
    };
    let repeats: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    socialdrive_dpl::alloc::keep_freed_memory();
    let cfg = ModelConfig { gru, ..ModelConfig::preset(preset).expect("preset") };
    let device = candle_core::Device::Cpu;
    let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 1, &device)?);
    if args.get(4).map(String::as_str) == Some("encoder") {
        let windows = synthetic_windows(15);
        let c0 = cpu_time();
        let t0 = Instant::now();
        for _ in 0..repeats {
            let batch = WindowBatch::new(&windows, &cfg, &device)?;
            let _ = model.encode(&batch)?.mu.to_vec2::<f32>()?;
        }
        let n = repeats.max(1) as f64;
        println!(
            "{preset} {gru:?} encoder, 15 windows: {:.3} ms wall, {:.3} ms cpu per pass",
            t0.elapsed().as_secs_f64() * 1e3 / n,
            (cpu_time() - c0) * 1e3 / n
        );
        return Ok(());
    }
    let windows = synthetic_windows(TRAIN_BATCH);
    let mut adam = Adam::new(&model.weights, 5e-4)?;
    for r in 0..=repeats {
        let c0 = cpu_time();
        let t0 = Instant::now();
        let batch = WindowBatch::new(&windows, &cfg, &device)?;
        let eps = noise(TRAIN_BATCH, cfg.latent_size, r as u64, &device)?;
        let loss = model.loss(&batch, &eps, 1e-3)?;
        let _ = loss.total.to_scalar::<f32>()?;
        let t1 = Instant::now();
        let grads = loss.total.backward()?;
        let t2 = Instant::now();
        adam.step(&model.weights, &grads)?;
        let t3 = Instant::now();
        let cpu = cpu_time() - c0;
        println!(
            "{preset} {gru:?}: forward {:.0} ms, backward {:.0} ms, adam {:.0} ms, total {:.0} ms, cpu {:.0} ms",
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            (t3 - t2).as_secs_f64() * 1e3,
            (t3 - t0).as_secs_f64() * 1e3,
            cpu * 1e3
        );
    }
    Ok(())
}

//! The shipped weights (`models/dpl/`) load and give, with the fused GRU (the default), the
//! latents and reconstructions of the op-by-op reference GRU they were trained with.

use socialdrive_dpl::checkpoint::Sidecar;
use socialdrive_dpl::config::{DataConfig, ModelConfig, SHIPPED_WEIGHTS};
use socialdrive_dpl::data::generate_samples;
use socialdrive_dpl::gru::GruImpl;
use socialdrive_dpl::window::{Window, WindowBatch};
use socialdrive_dpl::{DplEncoder, DplModel};
use std::path::PathBuf;

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(SHIPPED_WEIGHTS)
}

/// Largest |a − b| over the largest |b|.
fn relative_error(a: &[Vec<f32>], b: &[Vec<f32>]) -> f32 {
    let (mut diff, mut scale) = (0.0f32, 1e-6f32);
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra.len(), rb.len());
        for (x, y) in ra.iter().zip(rb) {
            diff = diff.max((x - y).abs());
            scale = scale.max(y.abs());
        }
    }
    diff / scale
}

#[test]
fn shipped_weights_give_the_reference_latents_with_the_fused_gru() {
    let side = Sidecar::load(&shipped()).unwrap();
    assert_eq!(side.model.gru, GruImpl::Fused, "a sidecar without `gru` must load as the fused default");
    let fused = DplEncoder::from_checkpoint(&shipped()).unwrap();
    let reference_cfg = ModelConfig { gru: GruImpl::Reference, ..side.model.clone() };
    let reference = DplEncoder::from_safetensors(&shipped(), &reference_cfg).unwrap();

    // Real windows of a few episodes (every valid length the data has), plus odd ones.
    let data = DataConfig { episodes: 4, ..side.data.clone() };
    let mut windows: Vec<Window> = generate_samples(&data).unwrap().iter().map(|s| s.window).take(700).collect();
    assert!(windows.len() >= 300, "{} windows", windows.len());
    windows.push(Window::new([[3.0, -40.0]; 20], 0));
    windows.push(Window::new([[3.0, -40.0]; 20], 1));
    for batch in [&windows[..], &windows[..15], &windows[windows.len() - 2..]] {
        let (mu_f, sigma_f) = fused.encode(batch).unwrap();
        let (mu_r, sigma_r) = reference.encode(batch).unwrap();
        let (e_mu, e_sigma) = (relative_error(&mu_f, &mu_r), relative_error(&sigma_f, &sigma_r));
        assert!(e_mu < 1e-5 && e_sigma < 1e-5, "batch of {}: μ {e_mu:e}, σ {e_sigma:e}", batch.len());
        eprintln!("batch of {}: μ differs by {e_mu:e}, σ by {e_sigma:e} (relative)", batch.len());
    }

    // Reconstructions at z = μ, with whatever else the shipped decoder reads.
    let decode = |model: &DplModel| -> Vec<Vec<f32>> {
        let batch = WindowBatch::new(&windows[..64], &model.config, &candle_core::Device::Cpu).unwrap();
        let mu = model.encode(&batch).unwrap().mu;
        let input = model.decoder_input(&mu, &batch).unwrap();
        model.decode(&input).unwrap().flatten_from(1).unwrap().to_vec2().unwrap()
    };
    let e = relative_error(&decode(fused.model()), &decode(reference.model()));
    assert!(e < 1e-5, "reconstruction differs by {e:e}");
}

//! The shipped default encoder's inference output, pinned bit for bit.
//!
//! The shipped policy was trained on these latents, and its training is deterministic byte
//! for byte: any change to the rounding of μ or σ (the order of a sum in the GRU, a fused
//! multiply-add, another exp) would make that training stop reproducing the shipped policy.
//! The fixture `tests/fixtures/shipped_latents.json` holds fixed windows (their positions as
//! f32 bits) and the μ and σ bits the shipped weights gave for them, in batches of the sizes
//! the planner and the policy trainer use (one observation holds up to 15 HVs).
//!
//! The fixture was generated (first at commit 48dea05, again when the converged model was
//! shipped, on ddc6963's code, and when the gap-ahead model was, on 5eec10b's code: its
//! windows now carry their gaps ahead too) with
//!
//! ```text
//! SOCIALDRIVE_WRITE_PINNED_LATENTS=1 cargo test -p socialdrive_dpl --release --test pinned_latents
//! ```
//!
//! Regenerating it on changed code defeats its purpose: do so only with new shipped weights.

use serde::{Deserialize, Serialize};
use socialdrive_dpl::DplEncoder;
use socialdrive_dpl::checkpoint::Sidecar;
use socialdrive_dpl::config::{DataConfig, EncoderInput, SHIPPED_WEIGHTS, WINDOW_LEN};
use socialdrive_dpl::data::generate_samples;
use socialdrive_dpl::features::NO_LEADER_GAP;
use socialdrive_dpl::window::Window;
use std::path::PathBuf;

/// Batch sizes encoded, each over the first windows of the fixture.
const BATCHES: [usize; 5] = [1, 2, 7, 15, 40];

#[derive(Serialize, Deserialize)]
struct PinnedWindow {
    /// x, y of each of the 20 positions, as f32 bits [m].
    positions: Vec<u32>,
    valid: u8,
    /// The gap ahead at each of the 20 positions, as f32 bits [m]; absent in fixtures made
    /// before the encoder could read it (no vehicle known ahead).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    gaps: Vec<u32>,
}

#[derive(Serialize, Deserialize, PartialEq, Debug)]
struct PinnedBatch {
    size: usize,
    /// μ, row by row, as f32 bits.
    mu: Vec<u32>,
    /// σ, row by row, as f32 bits.
    sigma: Vec<u32>,
}

#[derive(Serialize, Deserialize)]
struct Fixture {
    generated_by: String,
    windows: Vec<PinnedWindow>,
    batches: Vec<PinnedBatch>,
}

fn path(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn fixture_path() -> PathBuf {
    path("tests/fixtures/shipped_latents.json")
}

fn to_window(p: &PinnedWindow) -> Window {
    let mut positions = [[0.0f32; 2]; WINDOW_LEN];
    for (slot, xy) in positions.iter_mut().zip(p.positions.chunks_exact(2)) {
        *slot = [f32::from_bits(xy[0]), f32::from_bits(xy[1])];
    }
    let mut w = Window::new(positions, p.valid);
    for (slot, g) in w.gaps.iter_mut().zip(&p.gaps) {
        *slot = f32::from_bits(*g);
    }
    w
}

fn bits(rows: Vec<Vec<f32>>) -> Vec<u32> {
    rows.into_iter().flatten().map(f32::to_bits).collect()
}

fn encode_all(encoder: &DplEncoder, windows: &[Window]) -> Vec<PinnedBatch> {
    BATCHES
        .iter()
        .map(|&size| {
            let (mu, sigma) = encoder.encode(&windows[..size]).unwrap();
            PinnedBatch { size, mu: bits(mu), sigma: bits(sigma) }
        })
        .collect()
}

/// Real windows of a few simulated episodes with every valid length they have, then
/// windows of 0 and 1 valid positions.
fn fresh_windows() -> Vec<Window> {
    let side = Sidecar::load(&path("../..").join(SHIPPED_WEIGHTS)).unwrap();
    let data = DataConfig { episodes: 3, min_valid: 1, ..side.data.clone() };
    let samples = generate_samples(&data).unwrap();
    let mut windows = Vec::new();
    // Round-robin over the valid lengths so that the first windows (the small batches) mix
    // short and full ones.
    for round in 0..3 {
        for valid in (1..=WINDOW_LEN as u8).rev() {
            if let Some(s) = samples.iter().filter(|s| s.window.valid == valid).nth(round) {
                windows.push(s.window);
            }
        }
    }
    windows.truncate(BATCHES[BATCHES.len() - 1] - 2);
    windows.push(Window::new([[3.0, -40.0]; WINDOW_LEN], 0));
    windows.push(Window::new([[3.0, -40.0]; WINDOW_LEN], 1));
    windows
}

#[test]
fn shipped_encoder_latents_are_bit_identical_to_the_pinned_ones() {
    let encoder = DplEncoder::from_checkpoint(&path("../..").join(SHIPPED_WEIGHTS)).unwrap();
    if std::env::var_os("SOCIALDRIVE_WRITE_PINNED_LATENTS").is_some() {
        let windows = fresh_windows();
        assert_eq!(windows.len(), BATCHES[BATCHES.len() - 1], "too few distinct windows in the episodes");
        let fixture = Fixture {
            generated_by: "SOCIALDRIVE_WRITE_PINNED_LATENTS=1 cargo test -p socialdrive_dpl --release --test \
                           pinned_latents (the gap-ahead model, on 5eec10b's code)"
                .into(),
            windows: windows
                .iter()
                .map(|w| PinnedWindow {
                    positions: w.positions.iter().flatten().map(|v| v.to_bits()).collect(),
                    valid: w.valid,
                    gaps: w.gaps.iter().map(|v| v.to_bits()).collect(),
                })
                .collect(),
            batches: encode_all(&encoder, &windows),
        };
        std::fs::create_dir_all(fixture_path().parent().unwrap()).unwrap();
        std::fs::write(fixture_path(), serde_json::to_string(&fixture).unwrap()).unwrap();
    }
    let text = std::fs::read_to_string(fixture_path()).unwrap();
    let fixture: Fixture = serde_json::from_str(&text).unwrap();
    let windows: Vec<Window> = fixture.windows.iter().map(to_window).collect();
    assert_eq!(windows.len(), 40);
    let valid: std::collections::BTreeSet<u8> = windows.iter().map(|w| w.valid).collect();
    assert!(valid.len() >= 17 && valid.contains(&0) && valid.contains(&20), "valid lengths pinned: {valid:?}");
    if encoder.model().config.encoder_input != EncoderInput::Positions {
        let led = windows.iter().filter(|w| w.gaps[..w.valid as usize].iter().any(|&g| g < NO_LEADER_GAP as f32));
        assert!(led.count() >= 5, "an encoder that reads the gap ahead needs windows with a leader pinned");
    }
    let got = encode_all(&encoder, &windows);
    for (g, want) in got.iter().zip(&fixture.batches) {
        assert_eq!(g.size, want.size);
        assert_eq!(g.mu.len(), want.size * encoder.model().config.latent_size);
        let differ = |a: &[u32], b: &[u32]| a.iter().zip(b).filter(|(x, y)| x != y).count();
        let (dm, ds) = (differ(&g.mu, &want.mu), differ(&g.sigma, &want.sigma));
        assert!(dm == 0 && ds == 0, "batch of {}: {dm} μ and {ds} σ entries differ in their bits", g.size);
    }
    assert_eq!(got, fixture.batches);
    // A window's bits depend on the size of its batch (gemm takes other kernels and paths
    // for other shapes), which is why batches of several sizes are pinned; their values
    // agree closely.
    let latent = encoder.model().config.latent_size;
    let first: Vec<Vec<f32>> =
        fixture.batches.iter().map(|b| b.mu[..latent].iter().map(|v| f32::from_bits(*v)).collect()).collect();
    for row in &first[1..] {
        assert!(row.iter().zip(&first[0]).all(|(a, b)| (a - b).abs() <= 1e-5 * (1.0 + b.abs())), "{row:?}");
    }
}

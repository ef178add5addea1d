//! The shipped default encoder's inference output, pinned bit for bit.
//!
//! The shipped policy was trained on these latents, and its training is deterministic byte
//! for byte: any change to the rounding of μ or σ (the order of a sum in the GRU, a fused
//! multiply-add, another exp) would make that training stop reproducing the shipped policy.
//! The fixture `tests/fixtures/shipped_latents.json` holds fixed windows (their positions as
//! f32 bits) and the μ and σ bits the shipped weights gave for them, in batches of the sizes
//! the planner and the policy trainer use (one observation holds up to 15 HVs).
//!
//! Bits are pinned per instruction set (`socialdrive_dpl::gru_step::instruction_set`): gemm
//! and the GRU steps pick AVX-512 or AVX2+FMA kernels at run time, which round and sum in
//! other orders, so the same code gives other last bits on another CPU. On a machine whose
//! instruction set has an entry, the latents must equal it bit for bit; on any other, they
//! must agree closely with every entry (and the test says which sets are pinned).
//!
//! The fixture was generated (first at commit 48dea05, again when the converged model was
//! shipped, on ddc6963's code, when the gap-ahead model was, on 5eec10b's code: its
//! windows now carry their gaps ahead too, and when the future-predicting model was, on
//! ba5b0bd's code, on an AVX-512 machine; last when the conditional-decoder model was, on
//! ef605b3's code, on an AVX2 machine) with
//!
//! ```text
//! SOCIALDRIVE_WRITE_PINNED_LATENTS=1 cargo test -p socialdrive_dpl --release --test pinned_latents
//! ```
//!
//! Regenerating it on changed code defeats its purpose: do so only with new shipped weights
//! (it drops every instruction set's entry). `SOCIALDRIVE_WRITE_PINNED_LATENTS=add` adds this
//! machine's instruction set to the fixture's windows, and refuses unless its latents agree
//! closely with every entry already there.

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

#[derive(Serialize, Deserialize, PartialEq, Debug, Clone)]
struct PinnedBatch {
    size: usize,
    /// μ, row by row, as f32 bits.
    mu: Vec<u32>,
    /// σ, row by row, as f32 bits.
    sigma: Vec<u32>,
}

/// The latents of the fixture's windows on the machines of one instruction set.
#[derive(Serialize, Deserialize, Clone)]
struct Pinned {
    instruction_set: String,
    generated_by: String,
    batches: Vec<PinnedBatch>,
}

#[derive(Serialize, Deserialize)]
struct Fixture {
    windows: Vec<PinnedWindow>,
    pinned: Vec<Pinned>,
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

/// Entries whose bits differ, and the largest difference relative to 1 + |pinned|, between
/// two encodings of the same windows.
fn compare(got: &[PinnedBatch], want: &[PinnedBatch]) -> (usize, f32) {
    let (mut differ, mut worst) = (0, 0.0f32);
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.size, w.size);
        for (a, b) in g.mu.iter().chain(&g.sigma).zip(w.mu.iter().chain(&w.sigma)) {
            if a != b {
                differ += 1;
                let (a, b) = (f32::from_bits(*a), f32::from_bits(*b));
                worst = worst.max((a - b).abs() / (1.0 + b.abs()));
            }
        }
    }
    (differ, worst)
}

/// How far latents computed with another instruction set's kernels may be from the pinned
/// ones (relative to 1 + |value|); a change of the equations moves them by far more.
const ACROSS_INSTRUCTION_SETS: f32 = 1e-5;

fn write_fixture(fixture: &Fixture) {
    std::fs::create_dir_all(fixture_path().parent().unwrap()).unwrap();
    std::fs::write(fixture_path(), serde_json::to_string(fixture).unwrap()).unwrap();
}

#[test]
fn shipped_encoder_latents_are_bit_identical_to_the_pinned_ones() {
    let encoder = DplEncoder::from_checkpoint(&path("../..").join(SHIPPED_WEIGHTS)).unwrap();
    let here = socialdrive_dpl::gru_step::instruction_set();
    let generated_by = |mode: &str| {
        format!(
            "SOCIALDRIVE_WRITE_PINNED_LATENTS={mode} cargo test -p socialdrive_dpl --release --test pinned_latents \
             (encoder input {:?}, crate {}, on a {here} machine)",
            encoder.model().config.encoder_input,
            env!("CARGO_PKG_VERSION")
        )
    };
    match std::env::var("SOCIALDRIVE_WRITE_PINNED_LATENTS").ok().as_deref() {
        None => {}
        Some("add") => {
            let mut fixture: Fixture = serde_json::from_str(&std::fs::read_to_string(fixture_path()).unwrap()).unwrap();
            let windows: Vec<Window> = fixture.windows.iter().map(to_window).collect();
            let got = encode_all(&encoder, &windows);
            for p in &fixture.pinned {
                let (differ, worst) = compare(&got, &p.batches);
                assert!(
                    worst <= ACROSS_INSTRUCTION_SETS,
                    "not adding {here}: {differ} entries differ from the {} ones, by up to {worst:e}",
                    p.instruction_set
                );
            }
            fixture.pinned.retain(|p| p.instruction_set != here);
            fixture.pinned.push(Pinned {
                instruction_set: here.to_owned(),
                generated_by: generated_by("add"),
                batches: got,
            });
            write_fixture(&fixture);
        }
        Some(_) => {
            let windows = fresh_windows();
            assert_eq!(windows.len(), BATCHES[BATCHES.len() - 1], "too few distinct windows in the episodes");
            let batches = encode_all(&encoder, &windows);
            write_fixture(&Fixture {
                windows: windows
                    .iter()
                    .map(|w| PinnedWindow {
                        positions: w.positions.iter().flatten().map(|v| v.to_bits()).collect(),
                        valid: w.valid,
                        gaps: w.gaps.iter().map(|v| v.to_bits()).collect(),
                    })
                    .collect(),
                pinned: vec![Pinned { instruction_set: here.to_owned(), generated_by: generated_by("1"), batches }],
            });
        }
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
    assert!(!fixture.pinned.is_empty(), "the fixture pins no instruction set");
    let got = encode_all(&encoder, &windows);
    for g in &got {
        assert_eq!(g.mu.len(), g.size * encoder.model().config.latent_size);
    }
    match fixture.pinned.iter().find(|p| p.instruction_set == here) {
        Some(p) => {
            for (g, want) in got.iter().zip(&p.batches) {
                let (dm, ds) = compare(std::slice::from_ref(g), std::slice::from_ref(want));
                assert!(dm == 0 && ds == 0.0, "{here}, batch of {}: {dm} entries differ in their bits", g.size);
            }
            assert_eq!(got, p.batches);
        }
        None => {
            let sets: Vec<&str> = fixture.pinned.iter().map(|p| p.instruction_set.as_str()).collect();
            eprintln!(
                "bits are pinned for {sets:?}, not for this machine's {here}: comparing within {ACROSS_INSTRUCTION_SETS:e}"
            );
        }
    }
    for p in &fixture.pinned {
        let (differ, worst) = compare(&got, &p.batches);
        eprintln!("against the {} latents: {differ} entries differ, by up to {worst:e}", p.instruction_set);
        assert!(
            worst <= ACROSS_INSTRUCTION_SETS,
            "{differ} entries differ from the {} ones, by up to {worst:e} (relative to 1 + |value|)",
            p.instruction_set
        );
    }
    // A window's bits depend on the size of its batch (gemm takes other kernels and paths
    // for other shapes), which is why batches of several sizes are pinned; their values
    // agree closely.
    let latent = encoder.model().config.latent_size;
    let first: Vec<Vec<f32>> =
        got.iter().map(|b| b.mu[..latent].iter().map(|v| f32::from_bits(*v)).collect()).collect();
    for row in &first[1..] {
        assert!(row.iter().zip(&first[0]).all(|(a, b)| (a - b).abs() <= 1e-5 * (1.0 + b.abs())), "{row:?}");
    }
}

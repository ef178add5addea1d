//! Wall time of one update of each algorithm at the default sizes (PA-PPO's network: 15 rows,
//! latents of 16; a 1024-decision PPO rollout). Ignored by default; run with
//! `RAYON_NUM_THREADS=1 cargo test --release -p socialdrive_trainer --test timing -- --ignored --nocapture`.

use candle_core::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyInput, PolicyNet};
use socialdrive_trainer::{Algorithm, Episode, EpisodeEnd, Trainer, TrainerConfig, Transition};
use std::time::Instant;

/// Episodes of 50 decisions with random inputs (10 HVs present) and rewards.
fn episodes(config: &PolicyConfig, decisions: usize, seed: u64) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let w = config.row_width();
    let mut out = Vec::new();
    for e in 0..decisions.div_ceil(50) {
        let transitions = (0..50)
            .map(|k| {
                let mut mask = vec![0.0; config.rows];
                mask[..11].fill(1.0);
                let features =
                    (0..config.rows * w).map(|i| if i / w < 11 { rng.random_range(-1.0..1.0) } else { 0.0 }).collect();
                Transition {
                    stamp_ns: k,
                    input: PolicyInput { features, mask, rows_without_prior: 0, allowed: None },
                    action: rng.random_range(0..3),
                    probabilities: [1.0 / 3.0; 3],
                    log_prob: (1.0f32 / 3.0).ln(),
                    value: 0.0,
                    policy_version: 0,
                    reward: rng.random_range(-1.0..1.0),
                    r_ego: 0.0,
                    r_coord: 0.0,
                    advice: None,
                    cost: 0.0,
                    shaping: 0.0,
                    shield_open: None,
                }
            })
            .collect();
        out.push(Episode { index: e as u32, transitions, end: EpisodeEnd::Truncated, collided: false, arrived: false });
    }
    out
}

#[test]
#[ignore = "timing"]
fn one_update_of_each_algorithm() {
    let config = PolicyConfig::default();
    let policy = PolicyFile {
        net: PolicyNet::init(&config, 1, &Device::Cpu).unwrap(),
        version: 0,
        dpl_weights: None,
        reward: None,
    };
    for algorithm in [Algorithm::Ppo, Algorithm::A2c, Algorithm::Dqn] {
        let mut c = TrainerConfig { algorithm, ..Default::default() };
        c.dqn.learning_starts = 0;
        let n = c.rollout_decisions();
        let mut trainer = Trainer::new(c, &policy).unwrap();
        let data = episodes(&config, n, 2);
        let t = Instant::now();
        let m = trainer.update(&data).unwrap();
        let s = t.elapsed().as_secs_f64();
        eprintln!(
            "{}: {} decisions, {} gradient steps in {s:.3} s ({:.2} ms/step, {:.1} µs/decision)",
            algorithm.name(),
            m.decisions,
            m.gradient_steps,
            1e3 * s / m.gradient_steps as f64,
            1e6 * s / m.decisions as f64
        );
    }
}

//! `socialdrive bench sim`: simulator throughput, one thread, random AV actions.
//!
//! One policy step is 0.2 s simulated at the default rates (5 Hz decisions, 3 physics
//! sub-steps at 15 Hz); the table gives physics sub-steps per second too, the figure that stays
//! comparable when the decision rate changes (goal ≥ 375,000 sub-steps/s, one thread). Each
//! traffic density runs `repeats` times; the table gives the median and the spread.

use serde::Serialize;
use socialdrive_sim::{ActionDriver, HighLevelAction, SimConfig, Simulator, stats};
use std::time::Instant;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimBenchRow {
    /// Traffic density relative to the default (arrival rate and initial HVs).
    pub density: f64,
    /// Mean number of vehicles present per policy step.
    pub mean_vehicles: f64,
    /// Median policy steps per second over the repeats.
    pub steps_per_s_median: f64,
    pub steps_per_s_min: f64,
    pub steps_per_s_max: f64,
    /// Median physics sub-steps per second over the repeats.
    pub substeps_per_s_median: f64,
    /// Physics sub-steps per policy step.
    pub substeps_per_step: usize,
    /// Policy steps per repeat.
    pub steps: u64,
    pub repeats: usize,
}

/// Steps the simulator for `steps` policy steps with seeded random actions (resetting when an
/// episode ends); returns (wall seconds, mean vehicles per step).
fn one_run(config: &SimConfig, steps: u64, seed: u64) -> (f64, f64) {
    let mut sim = Simulator::new(config.clone()).expect("benchmark config is valid");
    let mut episode_seed = seed;
    sim.reset(episode_seed);
    let mut driver = ActionDriver::new(&sim);
    let mut x = seed | 1;
    let mut vehicles = 0usize;
    let start = Instant::now();
    for _ in 0..steps {
        // xorshift: cheap, seeded, and not what is being measured.
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        driver.set_action(HighLevelAction::ALL[(x % 3) as usize]);
        let out = sim.step(&mut driver);
        vehicles += sim.vehicles().len();
        if out.done {
            episode_seed += 1;
            sim.reset(episode_seed);
            driver = ActionDriver::new(&sim);
        }
    }
    (start.elapsed().as_secs_f64(), vehicles as f64 / steps as f64)
}

pub fn bench_sim(densities: &[f64], steps: u64, repeats: usize) -> Vec<SimBenchRow> {
    densities
        .iter()
        .map(|&density| {
            let mut config = SimConfig::default();
            config.traffic = config.traffic.scaled(density);
            let mut rates = Vec::with_capacity(repeats);
            let mut mean_vehicles = 0.0;
            for r in 0..repeats {
                let (secs, veh) = one_run(&config, steps, 1000 + r as u64);
                rates.push(steps as f64 / secs);
                mean_vehicles = veh;
            }
            let spp = config.substeps_per_step();
            SimBenchRow {
                substeps_per_s_median: stats::median(&rates).unwrap_or(f64::NAN) * spp as f64,
                substeps_per_step: spp,
                density,
                mean_vehicles,
                steps_per_s_median: stats::median(&rates).unwrap_or(f64::NAN),
                steps_per_s_min: stats::quantile(&rates, 0.0).unwrap_or(f64::NAN),
                steps_per_s_max: stats::quantile(&rates, 1.0).unwrap_or(f64::NAN),
                steps,
                repeats,
            }
        })
        .collect()
}

pub fn format_table(rows: &[SimBenchRow]) -> String {
    let mut s = String::from(
        "density  vehicles  policy steps/s (median)  min       max       sub-steps/s (median)  (steps × repeats)\n",
    );
    for r in rows {
        s += &format!(
            "{:>6.0}×  {:>8.1}  {:>23.0}  {:>8.0}  {:>8.0}  {:>20.0}  ({} × {})\n",
            r.density,
            r.mean_vehicles,
            r.steps_per_s_median,
            r.steps_per_s_min,
            r.steps_per_s_max,
            r.substeps_per_s_median,
            r.steps,
            r.repeats
        );
    }
    s
}

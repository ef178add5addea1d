//! `socialdrive bench train`: a full PA-PPO run (rollouts, DPL inference, bag I/O, updates)
//! into a temporary folder, with its time split, the floor of each part on this machine, and
//! the machine itself, so that figures from different sittings can be compared.
//!
//! The floors are what no implementation gets much under here: the simulator's sub-steps at
//! its own measured rate, and the DPL's and the PPO updates' multiply-adds at the rate of a
//! large candle matrix product on one thread.

use crate::train::{RolloutWork, TimeSplit, TrainOptions, TrainReport};
use serde::Serialize;
use socialdrive_planner::policy::PolicyConfig;
use socialdrive_planner::policy::net::parameter_shapes;
use socialdrive_sim::SimConfig;
use socialdrive_trainer::TrainerConfig;

/// What is measured.
#[derive(Debug, Clone)]
pub struct BenchTrainConfig {
    /// Decisions to train on [-].
    pub decisions: u64,
    /// Rollout workers [-].
    pub workers: u32,
    /// Windows messages per DPL encoding [-].
    pub latent_refresh: u32,
    pub dpl_weights: std::path::PathBuf,
}

/// The machine, as far as it moves the figures.
#[derive(Debug, Clone, Serialize)]
pub struct MachineFacts {
    /// Logical CPUs the process may use [-].
    pub cores: usize,
    /// The widest x86 vector extension the CPU has: `avx512f`, `avx2`, `avx` or `none`.
    pub avx: &'static str,
    pub cpu_model: String,
    /// 1-minute load average before and after the run [-].
    pub load_average_start: Option<f64>,
    pub load_average_end: Option<f64>,
    /// A 1024³ f32 matrix product in candle, one thread [GFLOP/s].
    pub matmul_gflops: f64,
    /// The simulator alone, one thread, random actions [sub-steps/s].
    pub simulator_substeps_per_s: f64,
}

/// The least each part could take here [s] (worker parts in worker-seconds, like the split).
#[derive(Debug, Clone, Serialize)]
pub struct Floors {
    /// The run's sub-steps at the simulator's measured rate.
    pub rollout: f64,
    /// The encoder's multiply-adds for the windows encoded, at `matmul_gflops`.
    pub dpl: f64,
    /// The updates' multiply-adds (forward and backward, about 3× the forward) at `matmul_gflops`.
    pub update: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchTrainReport {
    pub decisions: u64,
    pub updates: u64,
    pub workers: u32,
    pub latent_refresh: u32,
    pub wall_s: f64,
    pub decisions_per_s: f64,
    /// The goal for 10^6 decisions (≤ 6 min), scaled to this run's decisions [s].
    pub goal_wall_s: f64,
    pub met: bool,
    pub time_split: TimeSplit,
    pub work: RolloutWork,
    pub floor: Floors,
    pub machine: MachineFacts,
    pub rayon_threads: Option<String>,
}

/// The widest AVX extension of this CPU.
fn avx_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
        if std::arch::is_x86_feature_detected!("avx") {
            return "avx";
        }
    }
    "none"
}

/// Multiply-adds of one policy forward pass, counted twice [FLOP]: the row encoder sees every
/// row, the rest one ego row (the trunk forms no per-row keys or values), plus the scores and
/// the pooling over the rows.
pub fn policy_forward_flop(config: &PolicyConfig) -> f64 {
    let weights: usize = parameter_shapes(config)
        .iter()
        .filter(|(name, shape)| shape.len() == 2 && name.ends_with(".weight"))
        .map(|(name, shape)| {
            let rows = if name.contains("enc.") { config.rows } else { 1 };
            2 * rows * shape[0] * shape[1]
        })
        .sum();
    let trunks = if config.separate_critic { 2 } else { 1 };
    let attention = trunks * 2 * 2 * config.attention_heads * config.rows * config.hidden_size;
    (weights + attention) as f64
}

/// Runs the benchmark.
pub fn bench_train(config: &BenchTrainConfig) -> anyhow::Result<BenchTrainReport> {
    anyhow::ensure!(config.decisions > 0, "--decisions 0: at least one decision is needed");
    anyhow::ensure!(config.workers > 0, "--workers 0: at least one rollout worker is needed");
    let load_average_start = socialdrive_dpl::bench::load_average();
    let dir = tempfile::tempdir()?;
    let options = TrainOptions {
        steps: Some(config.decisions),
        workers: config.workers,
        latent_refresh: config.latent_refresh,
        ..TrainOptions::new(crate::train::Algo::PaPpo, dir.path().join("run"), config.dpl_weights.clone())
    };
    let trainer = TrainerConfig::default();
    let report = crate::train::train(&options, SimConfig::default(), trainer.clone(), false, |_| {})?;
    let load_average_end = socialdrive_dpl::bench::load_average();
    let machine = MachineFacts {
        cores: report.machine.cpus,
        avx: avx_level(),
        cpu_model: report.machine.cpu_model.clone(),
        load_average_start,
        load_average_end,
        matmul_gflops: socialdrive_dpl::bench::matmul_gflops(&candle_core::Device::Cpu)?,
        simulator_substeps_per_s: crate::bench::bench_sim(&[1.0], 20_000, 1)[0].substeps_per_s_median,
    };
    let floor = floors(&report, &trainer, &options, &machine)?;
    let goal_wall_s = 360.0 * report.decisions as f64 / 1e6;
    Ok(BenchTrainReport {
        decisions: report.decisions,
        updates: report.updates,
        workers: config.workers,
        latent_refresh: config.latent_refresh,
        wall_s: report.wall_s,
        decisions_per_s: report.decisions as f64 / report.wall_s,
        goal_wall_s,
        met: report.wall_s <= goal_wall_s,
        time_split: report.time,
        work: report.work,
        floor,
        machine,
        rayon_threads: std::env::var("RAYON_NUM_THREADS").ok(),
    })
}

fn floors(
    report: &TrainReport,
    trainer: &TrainerConfig,
    options: &TrainOptions,
    machine: &MachineFacts,
) -> anyhow::Result<Floors> {
    let flops = machine.matmul_gflops * 1e9;
    let dpl = socialdrive_dpl::DplEncoder::from_checkpoint(&options.dpl_weights)?;
    let dpl_flop =
        socialdrive_dpl::bench::encoder_gflop(&dpl.model().weights, report.work.windows_encoded as usize) * 1e9;
    // The network the run trained, as its weights file records it.
    let weights = options.out.join(crate::train::POLICY_FILE);
    let policy = socialdrive_planner::policy::PolicyFile::load(&weights, &candle_core::Device::Cpu)
        .map_err(|e| anyhow::anyhow!("{}: {e}", weights.display()))?
        .net
        .config;
    let update_flop = 3.0 * policy_forward_flop(&policy) * report.decisions as f64 * trainer.ppo.epochs as f64;
    Ok(Floors {
        rollout: report.work.substeps as f64 / machine.simulator_substeps_per_s,
        dpl: dpl_flop / flops,
        update: update_flop / flops,
    })
}

/// The report as text.
pub fn format_report(r: &BenchTrainReport) -> String {
    let (t, f, m) = (&r.time_split, &r.floor, &r.machine);
    format!(
        "PA-PPO, {} decisions, {} updates, {} workers, latents every {} decisions: {:.1} s wall ({:.0} decisions/s; \
         goal ≤ {:.0} s: {})\n  worker-seconds: rollout {:.1} (floor {:.1}), DPL inference {:.1} (floor {:.1}), bag \
         write {:.1}\n  trainer: bag read {:.1} s, update {:.1} s (floor {:.1})\n  machine: {} cores, {}, {:.0} GFLOP/s \
         matmul, {:.0} sub-steps/s, load {:?} → {:?}\n",
        r.decisions,
        r.updates,
        r.workers,
        r.latent_refresh,
        r.wall_s,
        r.decisions_per_s,
        r.goal_wall_s,
        if r.met { "met" } else { "not met" },
        t.rollout,
        f.rollout,
        t.dpl,
        f.dpl,
        t.bag_write,
        t.bag_read,
        t.update,
        f.update,
        m.cores,
        m.avx,
        m.matmul_gflops,
        m.simulator_substeps_per_s,
        m.load_average_start,
        m.load_average_end,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_forward_count_grows_with_the_rows_by_the_row_encoder_and_the_attention() {
        let critic = PolicyConfig { separate_critic: true, ..Default::default() };
        let at = |rows: usize| policy_forward_flop(&PolicyConfig { rows, ..critic.clone() });
        let per_row = at(16) - at(15);
        assert_eq!(at(30) - at(15), 15.0 * per_row, "linear in the rows");
        // Per row: both trunks' two encoder layers and the scores and pooling of each head.
        let c = critic.clone();
        let shapes = parameter_shapes(&c);
        let elems = |n: &str| shapes.iter().find(|(k, _)| k == n).map(|(_, s)| s[0] * s[1]).unwrap();
        let encoder: usize = ["enc.l0.weight", "enc.l1.weight", "critic.enc.l0.weight", "critic.enc.l1.weight"]
            .iter()
            .map(|n| elems(n))
            .sum();
        assert_eq!(per_row, (2 * encoder + 2 * 2 * 2 * c.attention_heads * c.hidden_size) as f64);
        let one_trunk = policy_forward_flop(&PolicyConfig { separate_critic: false, ..critic });
        assert!(one_trunk < at(15));
    }
}

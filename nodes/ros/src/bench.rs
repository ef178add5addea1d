//! `socialdrive bench dds`: the synchronous simulator ⇄ planner round trip over DDS (states
//! published → command received, per sub-step), with both nodes in threads of this process.
//! Run it inside a loopback-only network namespace (the CLI re-executes itself in one).
//! With [`DdsBenchConfig::secured`] both participants use DDS Security (enclaves of a keystore
//! made for the run in a temporary directory: authenticated, discovery and data encrypted,
//! messages signed), to measure what security costs.

use crate::args::RosArgs;
use crate::context::ContextConfig;
use crate::launch::run_in_threads_on;
use crate::security::{self, Enclave, EnclavePolicy};
use crate::shutdown::Shutdown;
use crate::sim_node::SimRunOptions;
use anyhow::Context as _;
use serde::Serialize;
use socialdrive_sim::stats::quantile_sorted;

/// What to measure.
#[derive(Debug, Clone)]
pub struct DdsBenchConfig {
    /// Sub-steps measured (after the warm-up) [-].
    pub steps: u64,
    /// Sub-steps run first and not measured [-].
    pub warmup: u64,
    /// Scenario seed [-].
    pub seed: u64,
    /// Both participants secured (DDS Security with a fresh keystore).
    pub secured: bool,
}

impl Default for DdsBenchConfig {
    fn default() -> Self {
        Self { steps: 2000, warmup: 100, seed: 0, secured: false }
    }
}

/// Round-trip statistics.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DdsBenchReport {
    /// Whether the participants were secured.
    pub secured: bool,
    pub steps: usize,
    /// [ms]
    pub median_ms: f64,
    /// [ms]
    pub p99_ms: f64,
    /// [ms]
    pub max_ms: f64,
    /// [ms]
    pub mean_ms: f64,
    /// Measured sub-steps per wall second of the synchronous loop (round trip and the
    /// simulator's own work) [1/s].
    pub substeps_per_s: f64,
    /// Sync waits that timed out (should be 0).
    pub timeouts: u64,
    /// The goal: median ≤ 0.5 ms.
    pub goal_median_ms: f64,
}

/// Runs the benchmark (both nodes in this process, as fast as possible, episodes until the
/// step count is reached).
pub fn bench_dds(config: &DdsBenchConfig) -> anyhow::Result<DdsBenchReport> {
    let p = |k: &str, v: String| (k.to_owned(), v);
    let sim = RosArgs {
        param_overrides: vec![
            p("seed", config.seed.to_string()),
            p("node.episodes", "0".into()),
            p("node.real_time_factor", "0".into()),
            p("node.synchronous", "true".into()),
            // The round trip is timed from after the states are sent: the scene markers,
            // published in between, would hide part of it.
            p("node.publish_markers", "false".into()),
        ],
        ..Default::default()
    };
    let options = SimRunOptions {
        max_substeps: Some(config.steps + config.warmup),
        record_round_trips: true,
        ..Default::default()
    };
    // The keystore lives as long as the run.
    let keystore =
        if config.secured { Some(tempfile::tempdir().context("a directory for the keystore")?) } else { None };
    let contexts = match &keystore {
        None => (ContextConfig::from_env()?, ContextConfig::from_env()?),
        Some(dir) => {
            security::create_keystore(dir.path())?;
            let secured = |name: &str| -> anyhow::Result<ContextConfig> {
                let dir = security::create_enclave(dir.path(), name, &EnclavePolicy::default())?;
                let mut c = ContextConfig::from_env()?;
                c.security = Some(Enclave { name: name.to_owned(), dir });
                Ok(c)
            };
            (secured("/bench/simulator")?, secured("/bench/planner")?)
        }
    };
    let (report, _) = run_in_threads_on(contexts, &sim, &RosArgs::default(), &Shutdown::new(), &options)?;
    let received = &report.commands_received_at[(config.warmup as usize).min(report.commands_received_at.len())..];
    let substeps_per_s = match (received.first(), received.last()) {
        (Some(a), Some(b)) if b > a => (received.len() - 1) as f64 / (*b - *a).as_secs_f64(),
        _ => f64::NAN,
    };
    let mut rt: Vec<f64> = report.round_trips.iter().skip(config.warmup as usize).map(|s| s * 1e3).collect();
    rt.sort_by(f64::total_cmp);
    let mean = rt.iter().sum::<f64>() / rt.len().max(1) as f64;
    Ok(DdsBenchReport {
        secured: config.secured,
        steps: rt.len(),
        median_ms: quantile_sorted(&rt, 0.5).unwrap_or(f64::NAN),
        p99_ms: quantile_sorted(&rt, 0.99).unwrap_or(f64::NAN),
        max_ms: rt.last().copied().unwrap_or(f64::NAN),
        mean_ms: mean,
        substeps_per_s,
        timeouts: report.timeouts,
        goal_median_ms: 0.5,
    })
}

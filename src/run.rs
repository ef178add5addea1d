//! `socialdrive run`: episodes of the AV among HVs on the shipped scenario, with the
//! rule-based AV (until a learned policy is given), printing each episode's outcome.

use socialdrive_planner::PlannerDriver;
use socialdrive_sim::metrics::EpisodeTally;
pub use socialdrive_sim::metrics::{EpisodeReport, RunSummary, format_report, format_summary, summarize};
use socialdrive_sim::{SimConfig, Simulator};

/// Runs `episodes` episodes from `config.seed`, `config.seed + 1`, … with the rule-based AV,
/// calling `on_episode` after each.
pub fn run_rule_based(
    config: SimConfig,
    episodes: usize,
    mut on_episode: impl FnMut(&EpisodeReport),
) -> Result<Vec<EpisodeReport>, socialdrive_params::ParamsErrors> {
    let base_seed = config.seed;
    let mut sim = Simulator::new(config)?;
    let mut reports = Vec::with_capacity(episodes);
    for k in 0..episodes {
        let seed = base_seed.wrapping_add(k as u64);
        // `Simulator::new` has started episode 0 from the base seed already.
        if k > 0 {
            sim.reset(seed);
        }
        let mut driver = PlannerDriver::new(&sim);
        let mut tally = EpisodeTally::default();
        let last = loop {
            let out = sim.step(&mut driver);
            tally.add(&out, sim.av().map_or(0.0, |av| av.state.speed));
            if out.done {
                break out;
            }
        };
        let report = tally.finish(seed, &last, &sim.stats());
        on_episode(&report);
        reports.push(report);
    }
    Ok(reports)
}

/// Runs one rule-based episode from `seed`, capturing a frame at each of `times` [s];
/// stops early when the episode ends.
pub fn capture_episode(
    config: SimConfig,
    seed: u64,
    times: &[f64],
) -> Result<Vec<crate::render::Frame>, socialdrive_params::ParamsErrors> {
    let mut sim = Simulator::new(SimConfig { seed, ..config })?;
    let mut driver = PlannerDriver::new(&sim);
    let mut wanted: Vec<f64> = times.to_vec();
    wanted.sort_by(f64::total_cmp);
    let half_dt = 0.5 * sim.config().dt();
    let mut frames = Vec::new();
    for t in wanted {
        while sim.time() + half_dt < t && !sim.is_done() {
            sim.advance(&mut driver);
        }
        frames.push(crate::render::Frame::capture(&sim));
        if sim.is_done() {
            break;
        }
    }
    Ok(frames)
}

//! `socialdrive run`: episodes of the AV among HVs on the shipped scenario, with the
//! rule-based AV (until a learned policy is given), printing each episode's outcome.

use serde::Serialize;
use socialdrive_planner::PlannerDriver;
use socialdrive_sim::{SimConfig, Simulator};

/// How one episode ended, with the figures people compare planners by.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeReport {
    pub episode: u32,
    pub seed: u64,
    /// Policy steps taken.
    pub steps: u32,
    /// "arrived", "collided" or "timed_out".
    pub outcome: &'static str,
    /// Sum of R_global over the episode.
    pub episode_return: f64,
    /// Sum of R_E.
    pub ego_return: f64,
    /// Sum of R_C.
    pub coordination_return: f64,
    /// Simulated time to arrival [s] (only when arrived).
    pub travel_time: Option<f64>,
    /// Mean AV speed over the policy steps [m/s].
    pub mean_speed: f64,
    /// HV–HV collisions (must be 0).
    pub hv_collisions: u32,
}

/// Summary over many episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub episodes: usize,
    pub arrival_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    pub mean_return: f64,
    /// Mean travel time of the episodes that arrived [s].
    pub mean_travel_time: Option<f64>,
    pub hv_collisions: u32,
}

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
        sim.reset(seed);
        let mut driver = PlannerDriver::new(&sim);
        let (mut ret, mut ego, mut coord, mut speed_sum) = (0.0, 0.0, 0.0, 0.0);
        let out = loop {
            let out = sim.step(&mut driver);
            ret += out.reward.r_global;
            ego += out.reward.r_ego;
            coord += out.reward.r_coord;
            speed_sum += sim.av().map_or(0.0, |av| av.state.speed);
            if out.done {
                break out;
            }
        };
        let outcome = if out.collided {
            "collided"
        } else if out.arrived {
            "arrived"
        } else {
            "timed_out"
        };
        let report = EpisodeReport {
            episode: k as u32,
            seed,
            steps: out.step,
            outcome,
            episode_return: ret,
            ego_return: ego,
            coordination_return: coord,
            travel_time: out.arrived.then_some(out.time),
            mean_speed: speed_sum / f64::from(out.step.max(1)),
            hv_collisions: sim.stats().hv_collisions,
        };
        on_episode(&report);
        reports.push(report);
    }
    Ok(reports)
}

pub fn summarize(reports: &[EpisodeReport]) -> RunSummary {
    let n = reports.len().max(1) as f64;
    let rate = |o: &str| reports.iter().filter(|r| r.outcome == o).count() as f64 / n;
    let times: Vec<f64> = reports.iter().filter_map(|r| r.travel_time).collect();
    RunSummary {
        episodes: reports.len(),
        arrival_rate: rate("arrived"),
        collision_rate: rate("collided"),
        timeout_rate: rate("timed_out"),
        mean_return: reports.iter().map(|r| r.episode_return).sum::<f64>() / n,
        mean_travel_time: (!times.is_empty()).then(|| times.iter().sum::<f64>() / times.len() as f64),
        hv_collisions: reports.iter().map(|r| r.hv_collisions).sum(),
    }
}

/// One line per episode, as printed by `socialdrive run`.
pub fn format_report(r: &EpisodeReport) -> String {
    let travel = r.travel_time.map_or("      -".to_string(), |t| format!("{t:6.1}s"));
    format!(
        "episode {:>3}  seed {:>6}  {:<9}  steps {:>2}  return {:>7.2}  (R_E {:>7.2}, R_C {:>6.2})  travel {}  mean speed {:4.1} m/s",
        r.episode,
        r.seed,
        r.outcome,
        r.steps,
        r.episode_return,
        r.ego_return,
        r.coordination_return,
        travel,
        r.mean_speed
    )
}

pub fn format_summary(s: &RunSummary) -> String {
    let travel = s.mean_travel_time.map_or("-".to_string(), |t| format!("{t:.1} s"));
    format!(
        "{} episodes: arrived {:.1} %, collided {:.1} %, timed out {:.1} %, mean return {:.2}, mean travel time {}, HV–HV collisions {}",
        s.episodes,
        100.0 * s.arrival_rate,
        100.0 * s.collision_rate,
        100.0 * s.timeout_rate,
        s.mean_return,
        travel,
        s.hv_collisions
    )
}

/// Runs one rule-based episode from `seed`, capturing a frame at each of `times` [s];
/// stops early when the episode ends.
pub fn capture_episode(
    config: SimConfig,
    seed: u64,
    times: &[f64],
) -> Result<Vec<crate::render::Frame>, socialdrive_params::ParamsErrors> {
    let mut sim = Simulator::new(config)?;
    sim.reset(seed);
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

//! Per-episode figures people compare planners by, accumulated from the policy steps — the
//! same tally in the in-process loop and in the simulator node.

use crate::sim::{EpisodeStats, StepOutcome};
use serde::Serialize;

/// How one episode ended.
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
    /// Mean AV speed at the end of each policy step [m/s].
    pub mean_speed: f64,
    /// HV–HV collisions (must be 0).
    pub hv_collisions: u32,
}

/// Accumulates one episode's policy steps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeTally {
    episode_return: f64,
    ego_return: f64,
    coordination_return: f64,
    speed_sum: f64,
}

impl EpisodeTally {
    /// Adds a step; `av_speed` is the AV's speed at its end [m/s].
    pub fn add(&mut self, out: &StepOutcome, av_speed: f64) {
        self.episode_return += out.reward.r_global;
        self.ego_return += out.reward.r_ego;
        self.coordination_return += out.reward.r_coord;
        self.speed_sum += av_speed;
    }

    /// The report, from the episode's last step and its counters.
    pub fn finish(&self, seed: u64, last: &StepOutcome, stats: &EpisodeStats) -> EpisodeReport {
        let outcome = if last.collided {
            "collided"
        } else if last.arrived {
            "arrived"
        } else {
            "timed_out"
        };
        EpisodeReport {
            episode: last.episode,
            seed,
            steps: last.step,
            outcome,
            episode_return: self.episode_return,
            ego_return: self.ego_return,
            coordination_return: self.coordination_return,
            travel_time: last.arrived.then_some(last.time),
            mean_speed: self.speed_sum / f64::from(last.step.max(1)),
            hv_collisions: stats.hv_collisions,
        }
    }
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

/// One line per episode.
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

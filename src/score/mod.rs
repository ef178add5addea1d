//! `socialdrive score`: each bag's episodes (scenarios) replayed closed-loop with a policy
//! (`crate::replay`, the HVs from the log or reactive) and scored per scenario the way nuPlan
//! scores closed-loop planners: at-fault collisions, time to collision, progress against the
//! logged AV, comfort, arrival, the reward's returns, and one score in [0, 1]. `metrics` holds
//! the measures, `report` the summaries, the paired comparison of two policies and JUnit.

pub mod metrics;
pub mod report;

use anyhow::Context as _;
use serde::Serialize;
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg::{self, VehicleState};
use socialdrive_planner::learned::LearnedConfig;
use socialdrive_planner::lockstep::{LogInstant, PipelineMessage};
use socialdrive_sim::SimConfig;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::layout::{Layout, Route, route_id};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::policy_spec::PolicySpec;
use crate::replay::{HvMode, LogEpisode, ReplayedEpisode, open_scenarios, replay};
pub use metrics::{Body, CollisionKind, Comfort, ScoreConfig};

/// How to score.
#[derive(Debug, Clone)]
pub struct ScoreOptions {
    /// How the HVs move.
    pub mode: HvMode,
    /// Parameters for a bag that does not record its own.
    pub fallback: SimConfig,
    pub config: ScoreConfig,
}

/// One scenario (a bag's episode) replayed with a policy, measured and scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioScore {
    /// `BAG#EPISODE`: what the JUnit case and the comparison call it.
    pub name: String,
    pub bag: PathBuf,
    pub episode: usize,
    pub seed: u64,
    /// "arrived", "collided", "timed_out", or "cut" when the log ended before the episode did.
    pub outcome: String,
    pub collision: bool,
    /// The collision was the AV's by [`CollisionKind::av_at_fault`].
    pub at_fault_collision: bool,
    pub collision_kind: Option<CollisionKind>,
    /// The HV it collided with (see [`metrics::collision_partner`]).
    pub collided_with: Option<u32>,
    /// Lowest time to collision over the run; `None` when no collision was ever projected [s].
    pub min_ttc: Option<f64>,
    /// Time spent below the time-to-collision bound [s].
    pub time_below_ttc_bound: f64,
    /// Lowest post-encroachment time with a crossing HV (`socialdrive_planner::eval`) [s].
    pub min_pet: Option<f64>,
    /// Arc length the AV covered along its route [m].
    pub progress: f64,
    /// The same for the AV the bag recorded [m].
    pub logged_progress: f64,
    /// `progress` over `logged_progress`, floored and capped (nuPlan's); 1 on arrival [-].
    pub progress_ratio: f64,
    pub comfort: Comfort,
    pub arrived: bool,
    pub timed_out: bool,
    /// Time from the start to arrival [s].
    pub travel_time: Option<f64>,
    /// Episode returns R_E, R_C, R_global as the reward gives them (none for a cut episode).
    pub return_ego: Option<f64>,
    pub return_coord: Option<f64>,
    pub return_global: Option<f64>,
    /// Log replay: the largest distance of an HV from where the log has it, over the
    /// sub-steps both hold, and the HVs one holds and the other not [m], [-].
    pub log_divergence: Option<f64>,
    pub log_vehicles_missing: usize,
    /// The log replay diverged from the log beyond the tolerance, or was cut short.
    pub diverged: bool,
    /// The scenario score [0, 1] (README, "Scoring a planner").
    pub score: f64,
}

/// What one episode's replay published, as the score needs it.
#[derive(Debug, Default)]
struct EpisodeTrace {
    /// The AV and the HVs at each sub-step.
    frames: Vec<(Option<Body>, Vec<Body>)>,
}

impl EpisodeTrace {
    fn observe(&mut self, m: &PipelineMessage) {
        if let PipelineMessage::VehicleStates(s) = m {
            self.frames.push(frame_of(s));
        }
    }
}

fn frame_of(s: &msg::VehicleStateArray) -> (Option<Body>, Vec<Body>) {
    let av = s.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV).map(Body::from_state);
    let hvs = s.vehicles.iter().filter(|v| v.role != VehicleState::ROLE_AV).map(Body::from_state).collect();
    (av, hvs)
}

/// Arc length covered along `route` by a vehicle through `positions`, each projected near the
/// last [m].
fn progress_along(route: &Route, positions: impl IntoIterator<Item = Vec2>) -> f64 {
    let mut s: Option<(f64, f64)> = None;
    for p in positions {
        let hint = s.map(|(_, last)| last);
        let at = route.project_near(p, hint).s;
        s = Some((s.map_or(at, |(first, _)| first), at));
    }
    s.map_or(0.0, |(first, last)| last - first)
}

/// The largest distance of a replayed HV from its logged position over the sub-steps both
/// hold, and how many (sub-step, HV) pairs one side lacks [m], [-].
fn divergence_from_log(frames: &[(Option<Body>, Vec<Body>)], log: &[LogInstant]) -> (f64, usize) {
    let mut largest: f64 = 0.0;
    let mut missing = 0;
    for ((_, hvs), instant) in frames.iter().zip(log) {
        let replayed: HashMap<u32, Vec2> = hvs.iter().map(|h| (h.id, h.position)).collect();
        let mut matched = 0;
        for logged in &instant.hvs {
            match replayed.get(&logged.id) {
                Some(p) => {
                    largest = largest.max((p - logged.position).norm());
                    matched += 1;
                }
                None => missing += 1,
            }
        }
        missing += replayed.len() - matched;
    }
    (largest, missing)
}

/// Scores one replayed episode.
fn score_episode(
    bag: &Path,
    k: usize,
    sim: &SimConfig,
    logged: &LogEpisode,
    trace: &EpisodeTrace,
    replayed: &ReplayedEpisode,
    options: &ScoreOptions,
) -> anyhow::Result<ScenarioScore> {
    let (mode, config) = (options.mode, &options.config);
    let dt = sim.dt();
    let name = format!("{}#{k}", bag.display());
    let layout = Layout::new(sim.layout.clone());
    let route = layout.route(route_id(sim.av.arm, sim.av.turn));
    let logged_av: Vec<Vec2> = logged.instants.iter().filter_map(|i| i.av.map(|(p, _, _)| p)).collect();
    anyhow::ensure!(
        !logged_av.is_empty(),
        "{name}: the log has no AV (role AV on /simulator/vehicle_states): the progress ratio needs the logged AV"
    );
    let avs: Vec<Body> = trace.frames.iter().filter_map(|(av, _)| *av).collect();
    let metrics = replayed.metrics.as_ref();
    let collision = metrics.is_some_and(|m| m.outcome == "collided");
    let (collision_kind, collided_with) = match (collision, trace.frames.last()) {
        (true, Some((Some(av), hvs))) => match metrics::collision_partner(av, hvs, dt) {
            Some((a, h)) => (Some(metrics::classify_collision(&a, &h, config)), Some(h.id)),
            None => (None, None),
        },
        _ => (None, None),
    };
    // A collision whose partner cannot be found (no HV in the last states) counts as the AV's.
    let at_fault_collision = collision && collision_kind.is_none_or(CollisionKind::av_at_fault);
    let ttcs: Vec<Option<f64>> = trace
        .frames
        .iter()
        .map(|(av, hvs)| av.as_ref().and_then(|a| metrics::time_to_collision(a, hvs, config)))
        .collect();
    let min_ttc = ttcs.iter().flatten().copied().reduce(f64::min);
    let time_below_ttc_bound = metrics::time_below_bound(&ttcs, config.ttc_bound, dt);
    let progress = progress_along(route, avs.iter().map(|a| a.position));
    let logged_progress = progress_along(route, logged_av);
    // An episode ends on arrival: an AV that arrived has done its route, whatever the
    // sub-step at which the logged AV's ended.
    let arrived = metrics.is_some_and(|m| m.outcome == "arrived");
    let progress_ratio =
        if arrived { 1.0 } else { metrics::progress_ratio(progress, logged_progress, config.progress_floor) };
    let speeds: Vec<f64> = avs.iter().map(|a| a.speed).collect();
    let comfort = Comfort::of(&speeds, dt, config);
    let (log_divergence, log_vehicles_missing) = match mode {
        HvMode::Log => {
            let (d, missing) = divergence_from_log(&trace.frames, &logged.instants);
            (Some(d), missing)
        }
        HvMode::Reactive => (None, 0),
    };
    let cut = metrics.is_none();
    let diverged = mode == HvMode::Log
        && (cut || log_divergence.is_some_and(|d| d > config.divergence_tolerance) || log_vehicles_missing > 0);
    let parts = metrics::ScoreParts {
        at_fault_collision,
        progress_ratio,
        ttc_within_bound: time_below_ttc_bound == 0.0,
        comfortable: comfort.comfortable,
    };
    Ok(ScenarioScore {
        name,
        bag: bag.to_path_buf(),
        episode: k,
        seed: sim.seed.wrapping_add(k as u64),
        outcome: metrics.map_or("cut", |m| m.outcome).to_owned(),
        collision,
        at_fault_collision,
        collision_kind,
        collided_with,
        min_ttc,
        time_below_ttc_bound,
        min_pet: metrics.and_then(|m| m.pets.iter().copied().reduce(f64::min)),
        progress,
        logged_progress,
        progress_ratio,
        comfort,
        arrived,
        timed_out: metrics.is_some_and(|m| m.outcome == "timed_out"),
        travel_time: metrics.and_then(|m| m.travel_time),
        return_ego: metrics.map(|m| m.return_ego),
        return_coord: metrics.map(|m| m.return_coord),
        return_global: metrics.map(|m| m.return_global),
        log_divergence,
        log_vehicles_missing,
        diverged,
        score: metrics::scenario_score(&parts, config),
    })
}

/// Replays every episode of `bag` with `spec` and scores each.
pub fn score_bag(
    bag: &Path,
    spec: &PolicySpec,
    dpl: Option<&DplEncoder>,
    options: &ScoreOptions,
) -> anyhow::Result<Vec<ScenarioScore>> {
    let (sim, log) = open_scenarios(bag, options.fallback.clone())?;
    if let PolicySpec::Learned { path, policy } = spec {
        policy
            .check_inputs(path, sim.observation.vehicles_count, None)
            .with_context(|| format!("--policy against the scenario of {}", bag.display()))?;
    }
    let mut planner = spec.planner(&sim, LearnedConfig::default())?;
    let mut traces: Vec<EpisodeTrace> = (0..log.len()).map(|_| EpisodeTrace::default()).collect();
    let replayed = replay(&sim, &log, options.mode, &mut planner, dpl, spec.needs_latents(), |k, m| {
        traces[k].observe(m);
    })
    .with_context(|| format!("replaying {} with {}", bag.display(), spec.name()))?;
    let scores = log
        .iter()
        .zip(&traces)
        .zip(&replayed)
        .enumerate()
        .map(|(k, ((logged, trace), r))| score_episode(bag, k, &sim, logged, trace, r, options))
        .collect::<anyhow::Result<Vec<_>>>()?;
    for s in scores.iter().filter(|s| s.diverged) {
        tracing::warn!(scenario = %s.name, divergence_m = ?s.log_divergence, missing = s.log_vehicles_missing,
            outcome = %s.outcome, "the log replay diverged from the log");
    }
    Ok(scores)
}

/// Scores every bag in turn.
pub fn score_bags(
    bags: &[PathBuf],
    spec: &PolicySpec,
    dpl: Option<&DplEncoder>,
    options: &ScoreOptions,
) -> anyhow::Result<Vec<ScenarioScore>> {
    let mut all = Vec::new();
    for bag in bags {
        tracing::info!(bag = %bag.display(), policy = %spec.name(), "scoring");
        all.extend(score_bag(bag, spec, dpl, options)?);
    }
    Ok(all)
}

//! `socialdrive replay`: log replay of the HVs from a bag. The HVs follow the states recorded on
//! `/simulator/vehicle_states` at every sub-step and never react (non-reactive log replay, as
//! nuPlan and Waymax do); the AV starts where the bag has it at each episode's start and is
//! driven by the planner; the pipeline's messages are measured by the evaluator of
//! `socialdrive eval` and can be recorded. Any bag with `VehicleStateArray` states works;
//! `/simulator/ground_truth`, when present, gives the HVs' routes and styles, and the bag's
//! provenance its parameters and seeds.

use anyhow::Context as _;
use socialdrive_bags::{BagReader, BagWriter, Provenance, WriterOptions};
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg;
use socialdrive_planner::eval::{EpisodeMetrics, Evaluator};
use socialdrive_planner::lockstep::{AvPlanner, LogInstant, PipelineMessage, replay_log, replay_reactive};
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::layout::{Arm, Turn, route_id};
use socialdrive_sim::style::Style;
use socialdrive_sim::{LoggedVehicle, SimConfig};
use std::collections::HashMap;
use std::path::Path;

/// The recorded states topic.
pub const STATES_TOPIC: &str = "/simulator/vehicle_states";
/// The recorded ground truth topic (optional).
pub const GROUND_TRUTH_TOPIC: &str = "/simulator/ground_truth";

/// One episode of a log: its first stamp [ns] and one instant per sub-step.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEpisode {
    pub start_ns: u64,
    pub instants: Vec<LogInstant>,
}

/// The episodes of `bag`: the states on `states_topic` (repeats dropped), split where the
/// stamps jump by more than 1.5 sub-steps of `dt` [s] (an episode boundary in this suite's
/// recordings); each HV's route and style from the ground truth when the bag has it.
pub fn read_log(bag: &BagReader, states_topic: &str, dt: f64) -> anyhow::Result<Vec<LogEpisode>> {
    let path = bag.path().display().to_string();
    anyhow::ensure!(
        bag.topic(states_topic).is_some(),
        "{path}: no topic `{states_topic}` (log replay needs socialdrive_msgs/msg/VehicleStateArray states)"
    );
    let mut known: HashMap<u32, (Option<usize>, Option<Style>)> = HashMap::new();
    if bag.topic(GROUND_TRUTH_TOPIC).is_some() {
        for m in bag.messages::<msg::GroundTruthArray>(GROUND_TRUTH_TOPIC) {
            let (_, g) = m.with_context(|| format!("{path}: reading {GROUND_TRUTH_TOPIC}"))?;
            for v in g.vehicles {
                let route = match (Arm::ALL.get(usize::from(v.origin_arm)), Turn::ALL.get(usize::from(v.intention))) {
                    (Some(a), Some(t)) => Some(route_id(*a, *t)),
                    _ => None,
                };
                let style = match v.style {
                    0 => Some(Style::Aggressive),
                    1 => Some(Style::Moderate),
                    2 => Some(Style::Conservative),
                    _ => None,
                };
                known.insert(v.id, (route, style));
            }
        }
    }
    let mut episodes: Vec<LogEpisode> = Vec::new();
    let mut last: Option<(u64, msg::VehicleStateArray)> = None;
    let step_ns = (dt * 1e9).round() as u64;
    for m in bag.messages::<msg::VehicleStateArray>(states_topic) {
        let (_, states) = m.with_context(|| format!("{path}: reading {states_topic}"))?;
        if last.as_ref().is_some_and(|(_, l)| *l == states) {
            continue;
        }
        let stamp = nanos_from_time(&states.header.stamp);
        let new_episode = match &last {
            None => true,
            Some((t, _)) => stamp.saturating_sub(*t) * 2 > step_ns * 3,
        };
        if new_episode {
            episodes.push(LogEpisode { start_ns: stamp, instants: Vec::new() });
        }
        let mut instant = LogInstant { av: None, hvs: Vec::new() };
        for v in &states.vehicles {
            if v.role == msg::VehicleState::ROLE_AV {
                instant.av = Some((Vec2::new(v.x, v.y), v.heading, v.speed));
                continue;
            }
            let (route, style) = known.get(&v.id).copied().unwrap_or((None, None));
            instant.hvs.push(LoggedVehicle {
                id: v.id,
                position: Vec2::new(v.x, v.y),
                velocity: Vec2::new(v.vx, v.vy),
                heading: v.heading,
                speed: v.speed,
                length: v.length,
                width: v.width,
                route,
                style,
            });
        }
        episodes.last_mut().expect("pushed above").instants.push(instant);
        last = Some((stamp, states));
    }
    anyhow::ensure!(!episodes.is_empty(), "{path}: `{states_topic}` has no messages");
    Ok(episodes)
}

/// The parameters and first seed of a bag: its provenance's, else `fallback`'s.
pub fn scenario_of(bag: &BagReader, fallback: SimConfig) -> anyhow::Result<SimConfig> {
    match Provenance::from_custom_data(bag.custom_data()) {
        Ok(p) => {
            let source = format!("{}: custom_data socialdrive.params", bag.path().display());
            let mut config: SimConfig = socialdrive_params::from_yaml_str(&p.params, &source, "/simulator")?;
            config.seed = p.seed;
            Ok(config)
        }
        Err(e) => {
            tracing::info!(bag = %bag.path().display(), reason = %e, "no provenance: the given parameters are used");
            Ok(fallback)
        }
    }
}

/// One replayed episode, measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayedEpisode {
    /// The evaluator's metrics (success, collision, travel time, PET, …); `None` when the
    /// log ended before the episode did.
    pub metrics: Option<EpisodeMetrics>,
    /// AV collisions with HVs that followed the log and could not react to the AV.
    pub collisions_with_log_hvs: u32,
    /// Sub-steps replayed.
    pub substeps: u64,
    /// Sub-steps in the log.
    pub logged_substeps: usize,
}

/// How the HVs move in a replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HvMode {
    /// They follow the log and never react (non-reactive log replay).
    #[default]
    Log,
    /// They start as recorded and are then driven by their models.
    Reactive,
}

/// Replays every episode of `log` (episode k with seed `config.seed + k`, placing the AV when
/// the log has none) with `planner`; hands every message to `sink` (e.g. a bag writer) with the
/// index of the episode it belongs to.
pub fn replay(
    config: &SimConfig,
    log: &[LogEpisode],
    mode: HvMode,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    expects_latents: bool,
    mut sink: impl FnMut(usize, &PipelineMessage),
) -> anyhow::Result<Vec<ReplayedEpisode>> {
    let mut out = Vec::new();
    let bar = indicatif::ProgressBar::new(log.len() as u64);
    for (k, episode) in log.iter().enumerate() {
        let episode_config = SimConfig { seed: config.seed.wrapping_add(k as u64), ..config.clone() };
        let mut evaluator = Evaluator::new(&episode_config, expects_latents);
        let run = match mode {
            HvMode::Log => replay_log,
            HvMode::Reactive => replay_reactive,
        };
        let r = run(episode_config, &episode.instants, episode.start_ns as f64 * 1e-9, planner, dpl, |m| {
            evaluator.observe(&m);
            sink(k, &m);
        })?;
        let metrics = r.report.as_ref().and_then(|_| evaluator.episodes().first().cloned());
        out.push(ReplayedEpisode {
            metrics,
            collisions_with_log_hvs: r.collisions_with_log_hvs,
            substeps: r.substeps,
            logged_substeps: episode.instants.len(),
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The scenario parameters (provenance, else `fallback`) and the logged episodes of `bag`.
pub fn open_scenarios(bag: &Path, fallback: SimConfig) -> anyhow::Result<(SimConfig, Vec<LogEpisode>)> {
    let reader = BagReader::open(bag).with_context(|| format!("opening {} as a bag", bag.display()))?;
    let config = scenario_of(&reader, fallback)?;
    let log = read_log(&reader, STATES_TOPIC, config.dt())?;
    Ok((config, log))
}

/// Replays `bag` and, with `record`, writes the run to a new bag there.
pub fn replay_bag(
    bag: &Path,
    mode: HvMode,
    fallback: SimConfig,
    spec: &crate::policy_spec::PolicySpec,
    dpl: Option<&DplEncoder>,
    record: Option<&Path>,
) -> anyhow::Result<Vec<ReplayedEpisode>> {
    let (config, log) = open_scenarios(bag, fallback)?;
    let mut planner = spec.planner(&config, socialdrive_planner::LearnedConfig::default())?;
    let mut writer = match record {
        Some(dir) => {
            let mut w = BagWriter::create(dir, WriterOptions::default())
                .with_context(|| format!("--record: creating {}", dir.display()))?;
            crate::rollout::add_topics(&mut w, dpl.is_some())?;
            Some(w)
        }
        None => None,
    };
    let mut error = None;
    let episodes = replay(&config, &log, mode, &mut planner, dpl, spec.needs_latents(), |_, m| {
        if let Some(w) = writer.as_mut()
            && error.is_none()
        {
            error = crate::rollout::write_message(w, m).err();
        }
    })?;
    if let Some(e) = error {
        return Err(e).context("--record: writing the bag");
    }
    if let Some(w) = writer {
        w.finish()?;
    }
    Ok(episodes)
}

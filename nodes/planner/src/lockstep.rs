//! The whole pipeline — simulator, DPL encoder and planner (rule-based or learned) — in
//! lockstep in one thread, emitting every message the ROS 2 nodes publish in synchronous mode,
//! in the same order and with the same stamps: per sub-step `/clock`,
//! `/simulator/vehicle_states`, `/planner/control` and (the rule-based planner every sub-step,
//! the learned one at each decision) `/planner/action`; at each episode's start and after every
//! policy step `/simulator/hv_trajectories` and `/simulator/ground_truth` (plus
//! `/simulator/step` after a step), each followed by the DPL node's `/dpl/latents` when an
//! encoder is present. With [`PipelineOptions::markers`] it also emits the scene the nodes
//! publish for RViz and Foxglove: `/simulator/map_markers` once at the start,
//! `/simulator/markers` after each sub-step's states, and `/planner/attention_markers` after
//! each learned decision's action. It is how bags are made without DDS (`socialdrive rollout`), what
//! `run` and `eval` measure, and what bag regression tests compare recordings with; tests hold
//! it to the DDS nodes.

use crate::learned::{LearnedPlanner, learned_messages};
use crate::markers::{AttentionMarkerConfig, attention_markers};
use crate::rule_based::{RuleBasedPlanner, command_messages};
use socialdrive_dpl::DplEncoder;
use socialdrive_dpl::refresh::LatentRefresh;
use socialdrive_msgs::msg;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_params::ParamsErrors;
use socialdrive_sim::convert::{self, nanos_from_time, time_from_secs};
use socialdrive_sim::markers::{self, MarkerConfig};
use socialdrive_sim::metrics::{EpisodeReport, EpisodeTally};
use socialdrive_sim::{AvCommand, SimConfig, Simulator};

/// One message of the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub enum PipelineMessage {
    Clock(Clock),
    VehicleStates(msg::VehicleStateArray),
    Control(msg::ControlCommand),
    Action(msg::HighLevelAction),
    Step(msg::StepOutcome),
    HvTrajectories(msg::HvTrajectoryArray),
    GroundTruth(msg::GroundTruthArray),
    Latents(msg::DrivingPriorArray),
    /// The vehicles, `/simulator/markers`.
    Markers(MarkerArray),
    /// Lane edges and conflict zones, `/simulator/map_markers`.
    MapMarkers(MarkerArray),
    /// The learned policy's attention, `/planner/attention_markers`.
    AttentionMarkers(MarkerArray),
}

/// The stamp of a marker array: its first marker's (every array the pipeline makes has one).
fn markers_stamp(m: &MarkerArray) -> u64 {
    m.markers.first().map_or(0, |k| nanos_from_time(&k.header.stamp))
}

/// What the pipeline emits beyond the messages every run needs, and how its DPL stage runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineOptions {
    /// Emit the scene markers, as the simulator and planner nodes publish them by default
    /// (`node.publish_markers`, `node.publish_attention_markers`). Off for training and
    /// evaluation, which do not look at them.
    pub markers: bool,
    /// Windows messages per DPL encoding, as the DPL node's `node.refresh_decisions`
    /// (see `socialdrive_dpl::refresh`); 1: every message [-].
    pub latent_refresh: u32,
}

impl Default for PipelineOptions {
    fn default() -> Self {
        PipelineOptions { markers: false, latent_refresh: 1 }
    }
}

impl PipelineMessage {
    /// The topic the default launch publishes it on.
    pub fn topic(&self) -> &'static str {
        match self {
            PipelineMessage::Clock(_) => "/clock",
            PipelineMessage::VehicleStates(_) => "/simulator/vehicle_states",
            PipelineMessage::Control(_) => "/planner/control",
            PipelineMessage::Action(_) => "/planner/action",
            PipelineMessage::Step(_) => "/simulator/step",
            PipelineMessage::HvTrajectories(_) => "/simulator/hv_trajectories",
            PipelineMessage::GroundTruth(_) => "/simulator/ground_truth",
            PipelineMessage::Latents(_) => "/dpl/latents",
            PipelineMessage::Markers(_) => "/simulator/markers",
            PipelineMessage::MapMarkers(_) => "/simulator/map_markers",
            PipelineMessage::AttentionMarkers(_) => "/planner/attention_markers",
        }
    }

    /// Its stamp (simulated time) [ns].
    pub fn stamp_ns(&self) -> u64 {
        match self {
            PipelineMessage::Markers(m) | PipelineMessage::MapMarkers(m) | PipelineMessage::AttentionMarkers(m) => {
                return markers_stamp(m);
            }
            _ => {}
        }
        nanos_from_time(match self {
            PipelineMessage::Clock(m) => &m.clock,
            PipelineMessage::VehicleStates(m) => &m.header.stamp,
            PipelineMessage::Control(m) => &m.header.stamp,
            PipelineMessage::Action(m) => &m.header.stamp,
            PipelineMessage::Step(m) => &m.header.stamp,
            PipelineMessage::HvTrajectories(m) => &m.header.stamp,
            PipelineMessage::GroundTruth(m) => &m.header.stamp,
            PipelineMessage::Latents(m) => &m.header.stamp,
            PipelineMessage::Markers(_) | PipelineMessage::MapMarkers(_) | PipelineMessage::AttentionMarkers(_) => {
                unreachable!("returned above")
            }
        })
    }
}

/// The AV's planner in the pipeline.
pub enum AvPlanner {
    /// The rule-based AV; `cruise_band` is its CRUISE band [m/s²].
    Rule { planner: Box<RuleBasedPlanner>, cruise_band: f64 },
    /// The learned policy.
    Learned(Box<LearnedPlanner>),
}

impl AvPlanner {
    pub fn rule(config: &SimConfig, cruise_band: f64) -> Self {
        AvPlanner::Rule { planner: Box::new(RuleBasedPlanner::new(config)), cruise_band }
    }

    fn reset(&mut self) {
        match self {
            AvPlanner::Rule { planner, .. } => planner.reset(),
            AvPlanner::Learned(p) => p.reset(),
        }
    }
}

/// Runs `episodes` episodes from `config.seed` (episode k: seed + k) with the rule-based
/// planner, handing every message to `sink`; returns each episode's report.
pub fn run_lockstep(
    config: SimConfig,
    episodes: u32,
    cruise_band: f64,
    sink: impl FnMut(PipelineMessage),
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    let mut planner = AvPlanner::rule(&config, cruise_band);
    run_pipeline(config, episodes, &mut planner, None, sink)
}

thread_local! {
    /// Time this thread's pipelines spent in DPL inference [ns] (for time splits).
    static DPL_NANOS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
    /// Windows this thread's pipelines have encoded (for the DPL's floor in `bench train`).
    static DPL_WINDOWS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Windows this thread's pipelines have encoded so far: take the difference around a run.
pub fn dpl_windows_encoded() -> u64 {
    DPL_WINDOWS.with(|n| n.get())
}

/// Seconds this thread's pipelines have spent in DPL inference so far: take the difference
/// around a run.
pub fn dpl_seconds() -> f64 {
    DPL_NANOS.with(|n| n.get()) as f64 * 1e-9
}

/// The pipeline's DPL node: its encoder (none for a policy without latents) and when it
/// encodes.
struct DplStage<'a> {
    encoder: Option<&'a DplEncoder>,
    refresh: &'a mut LatentRefresh,
}

impl DplStage<'_> {
    /// The DPL node's work in-process: latents for a trajectories message, encoded when the
    /// refresh says so (an encoder failure, which only a broken model can cause, gives no
    /// latents: the planner then falls back).
    fn latents(&mut self, traj: &msg::HvTrajectoryArray) -> Option<msg::DrivingPriorArray> {
        let enc = self.encoder?;
        let start = std::time::Instant::now();
        let out = self.refresh.latents(enc, traj);
        DPL_NANOS.with(|n| n.set(n.get() + start.elapsed().as_nanos() as u64));
        match out {
            Ok((l, encoded)) => {
                if encoded {
                    DPL_WINDOWS.with(|n| n.set(n.get() + traj.trajectories.len() as u64));
                }
                Some(l)
            }
            Err(e) => {
                tracing::warn!(error = %e, "DPL encoder failed: no latents for this step");
                None
            }
        }
    }
}

/// Runs `episodes` episodes from `config.seed` (episode k: seed + k) with `planner`, and with
/// the DPL encoder `dpl` when given; hands every message to `sink` and returns each episode's
/// report.
pub fn run_pipeline(
    config: SimConfig,
    episodes: u32,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    sink: impl FnMut(PipelineMessage),
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    run_pipeline_with(config, episodes, planner, dpl, PipelineOptions::default(), sink)
}

/// [`run_pipeline`] with `options` (the scene markers).
pub fn run_pipeline_with(
    config: SimConfig,
    episodes: u32,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    options: PipelineOptions,
    sink: impl FnMut(PipelineMessage),
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    let base = config.seed;
    let mut seeds = (0..u64::from(episodes)).map(|k| base.wrapping_add(k));
    run_episodes_with(config, &mut seeds, planner, dpl, options, sink, |_| true)
}

/// Runs one episode per seed of `seeds` until they run out or `keep_going` (called with each
/// finished episode's report) says stop; sim time keeps rising across episodes, as in one
/// simulator node's run. Training draws its seeds this way (see `eval::training_seed`).
pub fn run_episodes(
    config: SimConfig,
    seeds: &mut dyn Iterator<Item = u64>,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    sink: impl FnMut(PipelineMessage),
    keep_going: impl FnMut(&EpisodeReport) -> bool,
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    run_episodes_with(config, seeds, planner, dpl, PipelineOptions::default(), sink, keep_going)
}

/// [`run_episodes`] with `options` (the scene markers).
pub fn run_episodes_with(
    config: SimConfig,
    seeds: &mut dyn Iterator<Item = u64>,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    options: PipelineOptions,
    mut sink: impl FnMut(PipelineMessage),
    mut keep_going: impl FnMut(&EpisodeReport) -> bool,
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    let Some(first) = seeds.next() else { return Ok(Vec::new()) };
    let mut sim = Simulator::new(SimConfig { seed: first, ..config })?;
    if options.markers {
        let scene = MarkerConfig::default();
        sink(PipelineMessage::MapMarkers(markers::sim_map_markers(&sim, &time_from_secs(0.0), &scene)));
    }
    let dt = sim.config().dt();
    let mut offset = 0.0; // sim time at the start of the current episode [s]
    let mut reports = Vec::new();
    let mut next = Some(first);
    let mut episode = 0u32;
    // One stream of windows across episodes, as the DPL node sees it.
    let mut refresh = LatentRefresh::new(options.latent_refresh);
    while let Some(seed) = next.take() {
        if episode > 0 {
            sim.reset(seed);
        }
        episode += 1;
        let stage = DplStage { encoder: dpl, refresh: &mut refresh };
        let report = run_episode(&mut sim, seed, offset, planner, stage, options, &mut sink, |sim, cmd, _| {
            sim.substep(cmd);
            true
        })
        .expect("an episode without a log runs to its end");
        let more = keep_going(&report);
        reports.push(report);
        offset += sim.time() + dt;
        if more {
            next = seeds.next();
        }
    }
    Ok(reports)
}

/// One episode of `sim` as it stands (reset for `seed`), its sim time starting at `offset` [s];
/// `advance(sim, command, k)` performs sub-step k and says whether there was one (a log can run
/// out). Returns the report, or `None` when `advance` ran out before the episode ended.
#[allow(clippy::too_many_arguments)]
fn run_episode(
    sim: &mut Simulator,
    seed: u64,
    offset: f64,
    planner: &mut AvPlanner,
    mut dpl: DplStage,
    options: PipelineOptions,
    sink: &mut impl FnMut(PipelineMessage),
    mut advance: impl FnMut(&mut Simulator, Option<AvCommand>, u64) -> bool,
) -> Option<EpisodeReport> {
    let (scene, attention) = (MarkerConfig::default(), AttentionMarkerConfig::default());
    let spp = sim.config().substeps_per_step() as u64;
    let dt = sim.config().dt();
    let phi = sim.config().reward.phi;
    planner.reset();
    let mut tally = EpisodeTally::default();
    let mut substep = 0u64;
    // The windows (and latents) the first decision reads.
    let begin = time_from_secs(offset);
    let mut trajectories = convert::hv_trajectories(sim, begin.clone());
    sink(PipelineMessage::HvTrajectories(trajectories.clone()));
    sink(PipelineMessage::GroundTruth(convert::ground_truth(sim, begin)));
    let mut latents = dpl.latents(&trajectories);
    if let Some(l) = &latents {
        sink(PipelineMessage::Latents(l.clone()));
    }
    loop {
        let stamp = time_from_secs(offset + sim.time());
        sink(PipelineMessage::Clock(Clock { clock: stamp.clone() }));
        let states = convert::vehicle_states(sim, stamp.clone());
        let mut attention_lines = None;
        let cmd = sim.av().is_some().then(|| match planner {
            AvPlanner::Rule { planner, cruise_band } => {
                let (control, _) = planner.control_or_brake(&states, dt);
                let (command, action) = command_messages(&states.header, control, *cruise_band);
                (control, command, Some(action))
            }
            AvPlanner::Learned(p) => {
                let step = p.step(&states, latents.as_ref(), Some(&trajectories), dt);
                let (command, action) = learned_messages(&states.header, &step);
                if options.markers {
                    attention_lines = step.decision.as_ref().and_then(|d| attention_markers(&states, d, &attention));
                }
                (step.control, command, action)
            }
        });
        sink(PipelineMessage::VehicleStates(states));
        if options.markers {
            sink(PipelineMessage::Markers(markers::vehicle_markers(sim, &stamp, &scene)));
        }
        if let Some((_, command, action)) = &cmd {
            sink(PipelineMessage::Control(command.clone()));
            if let Some(a) = action {
                sink(PipelineMessage::Action(a.clone()));
            }
        }
        if let Some(m) = attention_lines {
            sink(PipelineMessage::AttentionMarkers(m));
        }
        if !advance(sim, cmd.map(|(control, _, _)| AvCommand { control, committed: None }), substep) {
            return None;
        }
        substep += 1;
        if substep.is_multiple_of(spp) {
            let out = sim.end_step();
            tally.add(&out, sim.av().map_or(0.0, |av| av.state.speed));
            let end = time_from_secs(offset + sim.time());
            sink(PipelineMessage::Step(convert::step_outcome(&out, phi, end.clone())));
            trajectories = convert::hv_trajectories(sim, end.clone());
            sink(PipelineMessage::HvTrajectories(trajectories.clone()));
            sink(PipelineMessage::GroundTruth(convert::ground_truth(sim, end)));
            latents = dpl.latents(&trajectories);
            if let Some(l) = &latents {
                sink(PipelineMessage::Latents(l.clone()));
            }
            if out.done {
                return Some(tally.finish(seed, &out, &sim.stats()));
            }
        }
    }
}

/// One instant of a log: the AV's state (position [m], heading [rad], speed [m/s]) when the
/// log has an AV, and every HV.
#[derive(Debug, Clone, PartialEq)]
pub struct LogInstant {
    pub av: Option<(socialdrive_sim::geometry::Vec2, f64, f64)>,
    pub hvs: Vec<socialdrive_sim::LoggedVehicle>,
}

/// One log-replayed episode.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// The episode's report; `None` when the log ended before the episode did.
    pub report: Option<EpisodeReport>,
    /// AV collisions with log-replayed HVs, which could not react to the AV.
    pub collisions_with_log_hvs: u32,
    /// Sub-steps replayed.
    pub substeps: u64,
}

/// Replays one episode with the HVs following `log` (one instant per sub-step, from the
/// episode's start): the AV starts where the log's first instant has it (else where `config`
/// places it) and is driven by `planner`; the HVs are put where the log has them at every
/// sub-step and never react. Emits the pipeline's messages (stamps from `offset` [s]) to `sink`.
pub fn replay_log(
    config: SimConfig,
    log: &[LogInstant],
    offset: f64,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    sink: impl FnMut(PipelineMessage),
) -> Result<ReplayReport, ParamsErrors> {
    replay(config, log, false, offset, planner, dpl, sink)
}

/// Reactive replay: the episode starts from the log's first instant (the AV where the log has
/// it, the HVs exactly as recorded), then the HVs are handed back to their driver models
/// (`Simulator::release_log_hvs`) and the simulator runs the episode to its end.
pub fn replay_reactive(
    config: SimConfig,
    log: &[LogInstant],
    offset: f64,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    sink: impl FnMut(PipelineMessage),
) -> Result<ReplayReport, ParamsErrors> {
    replay(config, log, true, offset, planner, dpl, sink)
}

fn replay(
    config: SimConfig,
    log: &[LogInstant],
    reactive: bool,
    offset: f64,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    mut sink: impl FnMut(PipelineMessage),
) -> Result<ReplayReport, ParamsErrors> {
    let seed = config.seed;
    let mut sim = Simulator::new(config)?;
    let Some(first) = log.first() else {
        return Ok(ReplayReport { report: None, collisions_with_log_hvs: 0, substeps: 0 });
    };
    if let Some((p, heading, speed)) = first.av {
        sim.set_av_state(p, heading, speed);
    }
    sim.start_log_replay(&first.hvs);
    if reactive {
        sim.release_log_hvs();
        let mut substeps = 0;
        let stage = DplStage { encoder: dpl, refresh: &mut LatentRefresh::new(1) };
        let report = run_episode(
            &mut sim,
            seed,
            offset,
            planner,
            stage,
            PipelineOptions::default(),
            &mut sink,
            |sim, cmd, k| {
                sim.substep(cmd);
                substeps = k + 1;
                true
            },
        );
        return Ok(ReplayReport { report, collisions_with_log_hvs: 0, substeps });
    }
    let mut substeps = 0;
    let dt = sim.config().dt();
    let stage = DplStage { encoder: dpl, refresh: &mut LatentRefresh::new(1) };
    let report =
        run_episode(&mut sim, seed, offset, planner, stage, PipelineOptions::default(), &mut sink, |sim, cmd, k| {
            let next = match log.get(k as usize + 1) {
                Some(next) => next.hvs.clone(),
                // A recording holds no states after its last sub-step (the episode ended there):
                // that one sub-step is extrapolated at constant velocity, and no more.
                None if k as usize + 1 == log.len() => log[k as usize]
                    .hvs
                    .iter()
                    .map(|v| socialdrive_sim::LoggedVehicle { position: v.position + v.velocity * dt, ..*v })
                    .collect(),
                None => return false,
            };
            sim.substep_logged(cmd, &next);
            substeps = k + 1;
            true
        });
    Ok(ReplayReport { report, collisions_with_log_hvs: sim.stats().av_collisions_with_log_hvs, substeps })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_come_in_node_order_with_rising_stamps() {
        let mut msgs = Vec::new();
        let reports = run_lockstep(SimConfig { seed: 3, ..Default::default() }, 2, 0.1, |m| msgs.push(m)).unwrap();
        assert_eq!(reports.len(), 2);
        let spp = SimConfig::default().substeps_per_step() as u32;
        let substeps: u32 = reports.iter().map(|r| r.steps * spp).sum();
        let count = |t: &str| msgs.iter().filter(|m| m.topic() == t).count() as u32;
        assert_eq!(count("/clock"), substeps);
        assert_eq!(count("/planner/control"), substeps);
        assert_eq!(count("/simulator/step"), reports.iter().map(|r| r.steps).sum::<u32>());
        // Windows at each episode's start and after every step.
        assert_eq!(count("/simulator/hv_trajectories"), count("/simulator/step") + 2);
        // Each sub-step: clock, states, control, action, all with one stamp.
        for w in msgs.windows(4).filter(|w| matches!(w[0], PipelineMessage::Clock(_))) {
            assert!(matches!(w[1], PipelineMessage::VehicleStates(_)));
            assert!(matches!(w[2], PipelineMessage::Control(_)) && matches!(w[3], PipelineMessage::Action(_)));
            assert!(w.iter().all(|m| m.stamp_ns() == w[0].stamp_ns()));
        }
        let clocks: Vec<u64> = msgs.iter().filter(|m| m.topic() == "/clock").map(|m| m.stamp_ns()).collect();
        assert!(clocks.windows(2).all(|w| w[0] < w[1]), "sim time is monotonic across episodes");
        assert!(msgs.iter().all(|m| !m.topic().contains("markers")), "no markers unless asked for");
    }

    #[test]
    fn markers_when_asked_for_the_same_run_otherwise() {
        let config = SimConfig { seed: 3, ..Default::default() };
        let mut plain = Vec::new();
        run_lockstep(config.clone(), 1, 0.1, |m| plain.push(m)).unwrap();
        let mut planner = AvPlanner::rule(&config, 0.1);
        let mut with = Vec::new();
        run_pipeline_with(
            config,
            1,
            &mut planner,
            None,
            PipelineOptions { markers: true, ..Default::default() },
            |m| with.push(m),
        )
        .unwrap();
        let (markers, rest): (Vec<_>, Vec<_>) = with.into_iter().partition(|m| m.topic().contains("markers"));
        assert_eq!(rest, plain, "markers change nothing else");
        let count = |t: &str| markers.iter().filter(|m| m.topic() == t).count();
        assert_eq!(count("/simulator/map_markers"), 1);
        assert_eq!(count("/simulator/markers"), plain.iter().filter(|m| m.topic() == "/clock").count());
        assert_eq!(count("/planner/attention_markers"), 0, "the rule-based AV has no attention");
        // Each vehicle frame: stamped like the states of its sub-step, one box per vehicle.
        let states =
            plain.iter().filter_map(|m| if let PipelineMessage::VehicleStates(s) = m { Some(s) } else { None });
        let frames = markers.iter().filter_map(|m| if let PipelineMessage::Markers(a) = m { Some(a) } else { None });
        for (s, f) in states.zip(frames) {
            assert_eq!(f.markers.len(), 1 + 2 * s.vehicles.len());
            assert!(f.markers.iter().all(|k| k.header.stamp == s.header.stamp));
        }
    }
}

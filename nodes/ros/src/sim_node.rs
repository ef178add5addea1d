//! The simulator node: a thin adapter that runs `socialdrive_sim::Simulator` on ROS 2 topics.
//!
//! Per sub-step it publishes `/clock` and `~/vehicle_states` (stamped with the sub-step's sim
//! time), gets the AV's `ControlCommand` and calls `Simulator::substep(Some(AvCommand { control,
//! committed: None }))`; every `substeps_per_step()` sub-steps it calls `Simulator::end_step()`
//! and publishes `~/step`, `~/hv_trajectories` and `~/ground_truth` (the last two also at each
//! episode's start, for its first decision) — the same library calls,
//! in the same order, as the in-process loop `Simulator::step`, so a synchronous run is
//! bit-identical to it.
//!
//! With `node.publish_markers` (the default) it also publishes the scene for RViz and
//! Foxglove (`socialdrive_sim::markers`): `~/map_markers` once at start (transient-local) and
//! `~/markers` with the vehicles after each sub-step's states, stamped like them.
//!
//! Sim time is monotonic over the whole run: episode k+1 starts one sub-step after episode k
//! ended.
//!
//! **Synchronous mode** (as in CARLA): after publishing the states of sub-step k the node
//! waits for the command stamped with k's stamp. Commands with another stamp are stale (or
//! from elsewhere) and ignored; a non-finite one is replaced by the safe fallback (full
//! braking, straight wheels). While waiting it re-publishes the states every
//! `resend_period` (the planner answers a repeated stamp with its previous command, so a lost
//! message or a late match costs time, not determinism). On a timeout it holds the last
//! command (warning); on a second timeout in a row it brakes, until commands return.
//! **Asynchronous mode**: it steps at the real-time factor with the newest command received.

use crate::context::{RosNode, RosPublisher, RosSubscription};
use crate::param_services::{self, CheckFn, ParamServices};
use crate::params::{NodeParams, ScenarioParams, load_node_params};
use crate::qos;
use crate::shutdown::Shutdown;
use serde::{Deserialize, Serialize};
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::msg::{ControlCommand, GroundTruthArray, HvTrajectoryArray, StepOutcome, VehicleStateArray};
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_params::{ParamValue, Validate, Validator};
use socialdrive_sim::convert::{self, time_from_secs};
use socialdrive_sim::kinematics::Control;
use socialdrive_sim::markers::{self, MarkerConfig};
use socialdrive_sim::{AvCommand, SimConfig, Simulator};
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// How long the node stays on the bus after its last message.
pub const LINGER: Duration = Duration::from_millis(300);

/// The node's default name.
pub const NODE_NAME: &str = "simulator";

/// The node's parameter check ([`crate::launch::CheckParams`]).
pub(crate) fn check_params(
    files: &[std::path::PathBuf],
    overrides: &[(String, String)],
    fqn: &str,
) -> Result<(), socialdrive_params::ParamsErrors> {
    load_node_params::<SimNodeConfig>(files, overrides, fqn).map(drop)
}

/// Settings of the simulator node (params under `node:`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimNodeConfig {
    /// Episodes to run (seeds `seed`, `seed + 1`, …), then exit; 0 runs until shutdown [-].
    pub episodes: u32,
    /// Wait for the AV's command of every sub-step (reproducible) instead of stepping on [-].
    pub synchronous: bool,
    /// Sim time per wall time: 1.0 = real time, 0 = as fast as possible [-].
    pub real_time_factor: f64,
    /// Synchronous mode: how long to wait for a sub-step's command before holding the last
    /// one (and, after a second timeout in a row, braking). Asynchronous mode: a command older
    /// than this is held, older than twice this replaced by braking [s].
    pub sync_timeout: f64,
    /// Synchronous mode: re-publish the states while waiting this long for their command [s].
    pub resend_period: f64,
    /// Before the first step, wait up to this long for the planner (synchronous mode) and for
    /// `min_subscribers`; then start anyway, with a warning naming what was missing [s].
    pub startup_timeout: f64,
    /// Before the first step, wait (bounded by `startup_timeout`) until every topic the
    /// simulator publishes (`/clock`, `~/vehicle_states`, `~/step`, `~/hv_trajectories`,
    /// `~/ground_truth` when published) has this many matched subscribers besides the
    /// planner's: 1 for a recorder started first, so that it misses nothing [-].
    pub min_subscribers: u32,
    /// With `min_subscribers` above 0: once they are all matched, pause this long before the
    /// first step, for those subscribers to match the simulator's publishers in turn. Our
    /// writer matches a reader when it discovers it, but the reader may match our writer later
    /// and drops what it got before: a Fast DDS recorder took over half a second here, and
    /// once got nothing of a 0.1 s run [s].
    pub match_settle: f64,
    /// The AV's `ControlCommand` topic (a ROS 2 name, remappable).
    pub control_topic: String,
    /// Publish `~/ground_truth` (HV styles and intentions, for evaluating the DPL) [-].
    pub publish_ground_truth: bool,
    /// Publish the scene for RViz / Foxglove: `~/markers` (vehicles, HVs coloured by their
    /// ground-truth style) every sub-step and `~/map_markers` (lane edges, conflict zones)
    /// once [-].
    pub publish_markers: bool,
}

impl Default for SimNodeConfig {
    fn default() -> Self {
        Self {
            episodes: 1,
            synchronous: true,
            real_time_factor: 1.0,
            sync_timeout: 1.0,
            resend_period: 0.1,
            startup_timeout: 10.0,
            min_subscribers: 0,
            match_settle: 1.5,
            control_topic: "/planner/control".to_owned(),
            publish_ground_truth: true,
            publish_markers: true,
        }
    }
}

impl Validate for SimNodeConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("real_time_factor", self.real_time_factor, "-");
        v.positive("sync_timeout", self.sync_timeout, "s");
        v.positive("resend_period", self.resend_period, "s");
        v.non_negative("startup_timeout", self.startup_timeout, "s");
        v.non_negative("match_settle", self.match_settle, "s");
        v.check("control_topic", !self.control_topic.is_empty(), "must not be empty");
    }
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimRunReport {
    pub episodes: u32,
    /// How each finished episode went.
    pub outcomes: Vec<socialdrive_sim::metrics::EpisodeReport>,
    pub policy_steps: u64,
    pub substeps: u64,
    /// Synchronous waits that timed out.
    pub timeouts: u64,
    /// Commands ignored because their stamp was not the awaited one.
    pub stale_commands: u64,
    /// States published again while a synchronous wait went on (every `resend_period`). The
    /// planner answers each copy it gets, so without a third writer on the control topic
    /// `stale_commands <= resends`.
    pub resends: u64,
    /// Non-finite commands replaced by braking.
    pub invalid_commands: u64,
    /// Samples on the control topic that did not decode.
    pub malformed_commands: u64,
    /// Per sub-step: wall time from publishing the states to receiving their command [s]
    /// (synchronous mode; recorded when [`SimRunOptions::record_round_trips`]).
    pub round_trips: Vec<f64>,
    /// Per sub-step: when its command arrived (with [`Self::round_trips`]), for the loop's
    /// throughput.
    pub commands_received_at: Vec<Instant>,
}

/// Options of a run that are not ROS parameters.
#[derive(Debug, Clone, Default)]
pub struct SimRunOptions {
    /// Stop after this many sub-steps (benchmarks).
    pub max_substeps: Option<u64>,
    pub record_round_trips: bool,
    /// At start, wait (up to `startup_timeout`) until `~/vehicle_states` and `~/step` each
    /// have this many matched subscriptions, the planner's included (in-process launchers
    /// and tests; the node parameter `min_subscribers` is the same for every topic, planner
    /// excluded).
    pub min_state_subscribers: usize,
    /// At start, also wait (up to `startup_timeout`) until this is set: a launcher's signal
    /// that everything else it started (a recorder of the planner's topics) is ready.
    pub ready: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

struct Io {
    clock: RosPublisher<Clock>,
    states: RosPublisher<VehicleStateArray>,
    trajectories: RosPublisher<HvTrajectoryArray>,
    step: RosPublisher<StepOutcome>,
    ground_truth: RosPublisher<GroundTruthArray>,
    /// `~/markers` and `~/map_markers`, with `publish_markers`.
    markers: Option<(RosPublisher<MarkerArray>, RosPublisher<MarkerArray>)>,
    control: RosSubscription<ControlCommand>,
}

/// The simulator node.
pub struct SimNode {
    node: RosNode,
    config: SimNodeConfig,
    sim: Simulator,
    io: Io,
    last: Control,
    consecutive_timeouts: u32,
    /// When the last command arrived (asynchronous mode).
    last_received: Option<Instant>,
    report: SimRunReport,
    params: ParamServices,
    /// Pacing: the wall time at which the sim time was the second value (moved when the
    /// real-time factor changes).
    anchor: (Instant, f64),
}

/// Parameters the simulator applies while it runs (the others are read at start).
pub const SETTABLE: &[&str] = &["node.real_time_factor"];

fn brake(sim: &SimConfig) -> Control {
    Control { acceleration: -sim.behavior.max_braking, steering: 0.0 }
}

impl SimNode {
    /// Loads the parameters of `node`, builds the simulator and the topics.
    pub fn new(mut node: RosNode) -> anyhow::Result<Self> {
        let (params, sim_config): (NodeParams<SimNodeConfig>, SimConfig) =
            load_node_params(&node.args().params_files, &node.args().param_overrides, node.fqn())?;
        let services = {
            let mut flat = socialdrive_params::flatten(&params).map_err(anyhow::Error::msg)?;
            flat.extend(socialdrive_params::flatten(&sim_config).map_err(anyhow::Error::msg)?);
            let mut ranges = socialdrive_params::constraints(&params);
            ranges.extend(socialdrive_params::constraints(&ScenarioParams(sim_config.clone())));
            let (files, base, fqn) =
                (node.args().params_files.clone(), node.args().param_overrides.clone(), node.fqn().to_owned());
            let check: CheckFn = Box::new(move |extra: &[(String, String)]| {
                let overrides = [base.clone(), extra.to_vec()].concat();
                check_params(&files, &overrides, &fqn).map_err(|e| e.to_string())
            });
            let docs = [param_services::docs::SIM, param_services::docs::SIMULATOR];
            ParamServices::start(&mut node, param_services::node_table(flat, &ranges, &docs, SETTABLE, check))?
        };
        let config = params.node;
        if params.use_sim_time {
            info!("use_sim_time is set: the simulator is the time source and publishes /clock itself");
        }
        let sim = Simulator::new(sim_config)?;
        let state = qos::state();
        let io = Io {
            clock: node.publisher("/clock", &qos::clock())?,
            states: node.publisher("~/vehicle_states", &state)?,
            trajectories: node.publisher("~/hv_trajectories", &state)?,
            step: node.publisher("~/step", &state)?,
            ground_truth: node.publisher("~/ground_truth", &state)?,
            markers: if config.publish_markers {
                Some((node.publisher("~/markers", &state)?, node.publisher("~/map_markers", &qos::latched())?))
            } else {
                None
            },
            control: node.subscription(&config.control_topic, &qos::control())?,
        };
        info!(
            node = %node.fqn(), control = %io.control.topic(), synchronous = config.synchronous,
            real_time_factor = config.real_time_factor, episodes = config.episodes, "simulator node ready"
        );
        Ok(Self {
            node,
            config,
            sim,
            io,
            last: Control::default(),
            consecutive_timeouts: 0,
            last_received: None,
            report: Default::default(),
            params: services,
            anchor: (Instant::now(), 0.0),
        })
    }

    pub fn config(&self) -> &SimNodeConfig {
        &self.config
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Runs the configured episodes (or until `shutdown`).
    pub fn run(mut self, shutdown: &Shutdown, options: &SimRunOptions) -> anyhow::Result<SimRunReport> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.startup_timeout);
        self.wait_for_subscribers(options.min_state_subscribers, deadline, shutdown);
        self.wait_for_start(deadline, shutdown);
        if let Some(ready) = &options.ready {
            while !ready.load(std::sync::atomic::Ordering::SeqCst) {
                if Instant::now() >= deadline || shutdown.requested() {
                    warn!("the launcher's other parts are not ready: starting anyway");
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let base_seed = self.sim.config().seed;
        let spp = self.sim.config().substeps_per_step() as u64;
        let dt = self.sim.config().dt();
        let phi = self.sim.config().reward.phi;
        let scene = MarkerConfig::default();
        if let Some((_, map)) = &self.io.markers {
            map.publish(markers::sim_map_markers(&self.sim, &time_from_secs(0.0), &scene))?;
        }
        self.anchor = (Instant::now(), 0.0);
        let mut offset = 0.0; // sim time at the start of the current episode [s]
        let mut episode = 0u32;
        'run: while self.config.episodes == 0 || episode < self.config.episodes {
            if episode > 0 {
                self.sim.reset(base_seed.wrapping_add(u64::from(episode)));
            }
            self.last = Control::default();
            let mut substep = 0u64;
            let mut tally = socialdrive_sim::metrics::EpisodeTally::default();
            // The first decision of an episode needs the HVs' windows too (their warm-up
            // history): publish them at its stamp, as after every policy step.
            let begin = time_from_secs(offset);
            self.io.trajectories.publish(convert::hv_trajectories(&self.sim, begin.clone()))?;
            if self.config.publish_ground_truth {
                self.io.ground_truth.publish(convert::ground_truth(&self.sim, begin))?;
            }
            loop {
                if shutdown.requested() || options.max_substeps.is_some_and(|m| self.report.substeps >= m) {
                    break 'run;
                }
                let stamp = time_from_secs(offset + self.sim.time());
                self.io.clock.publish(Clock { clock: stamp.clone() })?;
                let states = convert::vehicle_states(&self.sim, stamp.clone());
                self.io.states.publish(states.clone())?;
                if let Some((vehicles, _)) = &self.io.markers {
                    vehicles.publish(markers::vehicle_markers(&self.sim, &stamp, &scene))?;
                }
                let cmd = if self.sim.av().is_none() {
                    None
                } else if self.config.synchronous {
                    Some(self.await_command(&stamp, &states, shutdown, options)?)
                } else {
                    Some(self.latest_command())
                };
                self.sim.substep(cmd.map(|control| AvCommand { control, committed: None }));
                substep += 1;
                self.report.substeps += 1;
                if substep.is_multiple_of(spp) {
                    let out = self.sim.end_step();
                    self.report.policy_steps += 1;
                    tally.add(&out, self.sim.av().map_or(0.0, |av| av.state.speed));
                    let end = time_from_secs(offset + self.sim.time());
                    self.io.step.publish(convert::step_outcome(&out, phi, end.clone()))?;
                    self.io.trajectories.publish(convert::hv_trajectories(&self.sim, end.clone()))?;
                    if self.config.publish_ground_truth {
                        self.io.ground_truth.publish(convert::ground_truth(&self.sim, end))?;
                    }
                    debug!(episode = out.episode, step = out.step, r_global = out.reward.r_global, "policy step");
                    if out.done {
                        let seed = base_seed.wrapping_add(u64::from(episode));
                        self.report.outcomes.push(tally.finish(seed, &out, &self.sim.stats()));
                        info!(
                            episode = out.episode,
                            steps = out.step,
                            collided = out.collided,
                            arrived = out.arrived,
                            timed_out = out.timed_out,
                            "episode done"
                        );
                        offset += self.sim.time() + dt;
                        break;
                    }
                }
                self.pace(offset + self.sim.time(), shutdown);
            }
            episode += 1;
            self.report.episodes = episode;
        }
        self.report.malformed_commands = self.io.control.rejected();
        // Let the last messages reach every subscriber (and be repaired if lost) before the
        // participant leaves.
        std::thread::sleep(LINGER);
        Ok(self.report)
    }

    fn wait_for_subscribers(&self, n: usize, deadline: Instant, shutdown: &Shutdown) {
        while self.node.subscription_count(&self.io.states) < n || self.node.subscription_count(&self.io.step) < n {
            if Instant::now() >= deadline || shutdown.requested() {
                warn!(wanted = n, "fewer state subscribers than asked for: starting anyway");
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// What the start still waits for (`None`: nothing), from discovery and matching now.
    fn start_status(&self) -> Option<String> {
        let planner = (self.config.synchronous && self.sim.config().av.enabled).then(|| Endpoints {
            matched: self.node.publisher_count(&self.io.control),
            remote: self.node.remote_writers(&self.io.control),
        });
        let endpoints = |matched, remote| Endpoints { matched, remote };
        let mut published = vec![
            (
                self.io.states.topic(),
                endpoints(self.node.subscription_count(&self.io.states), self.node.remote_readers(&self.io.states)),
            ),
            (
                self.io.clock.topic(),
                endpoints(self.node.subscription_count(&self.io.clock), self.node.remote_readers(&self.io.clock)),
            ),
            (
                self.io.step.topic(),
                endpoints(self.node.subscription_count(&self.io.step), self.node.remote_readers(&self.io.step)),
            ),
            (
                self.io.trajectories.topic(),
                endpoints(
                    self.node.subscription_count(&self.io.trajectories),
                    self.node.remote_readers(&self.io.trajectories),
                ),
            ),
        ];
        if self.config.publish_ground_truth {
            published.push((
                self.io.ground_truth.topic(),
                endpoints(
                    self.node.subscription_count(&self.io.ground_truth),
                    self.node.remote_readers(&self.io.ground_truth),
                ),
            ));
        }
        start_status(planner.as_ref(), &published, self.config.min_subscribers as usize)
    }

    /// Waits, bounded by `deadline`, until [`start_status`] has nothing left to wait for.
    fn wait_for_start(&self, deadline: Instant, shutdown: &Shutdown) {
        loop {
            let Some(missing) = self.start_status() else {
                info!(control = %self.io.control.topic(), min_subscribers = self.config.min_subscribers, "start: everyone is here");
                if self.config.min_subscribers > 0 {
                    self.settle(shutdown);
                }
                return;
            };
            if Instant::now() >= deadline || shutdown.requested() {
                warn!(timeout_s = self.config.startup_timeout, "starting without {missing}");
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Pauses `match_settle`, or until shutdown: see [`SimNodeConfig::match_settle`].
    fn settle(&self, shutdown: &Shutdown) {
        let until = Instant::now() + Duration::from_secs_f64(self.config.match_settle);
        debug!(match_settle_s = self.config.match_settle, "waiting for the subscribers to match us in turn");
        while Instant::now() < until && !shutdown.requested() {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Applies the parameters set over the parameter services since the last call.
    fn apply_params(&mut self, sim_time: f64) {
        for (name, value) in self.params.changes() {
            match (name.as_str(), value) {
                ("node.real_time_factor", ParamValue::Double(rtf)) => {
                    // Pace from here on: the time already run keeps its pace.
                    self.anchor = (Instant::now(), sim_time);
                    self.config.real_time_factor = rtf;
                }
                (other, v) => warn!(parameter = other, value = ?v, "not a run-time parameter: ignored"),
            }
        }
    }

    /// Sleeps so that `sim_time` is reached at the real-time factor, applying parameter
    /// changes while it waits (a new factor counts from the moment it arrives).
    fn pace(&mut self, sim_time: f64, shutdown: &Shutdown) {
        while !shutdown.requested() {
            self.apply_params(sim_time);
            let rtf = self.config.real_time_factor;
            if rtf <= 0.0 {
                return;
            }
            let (start, start_sim) = self.anchor;
            let wait = Duration::try_from_secs_f64((sim_time - start_sim).max(0.0) / rtf).unwrap_or(Duration::MAX);
            let now = Instant::now();
            match start.checked_add(wait) {
                Some(target) if now >= target => return,
                Some(target) => std::thread::sleep((target - now).min(Duration::from_millis(50))),
                None => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }

    /// The command for this sub-step, checked: a non-finite one becomes braking.
    fn checked(&mut self, c: &ControlCommand) -> Control {
        if c.acceleration.is_finite() && c.steering.is_finite() {
            Control { acceleration: c.acceleration, steering: c.steering }
        } else {
            self.report.invalid_commands += 1;
            warn!(acceleration = c.acceleration, steering = c.steering, "non-finite command: braking instead");
            brake(self.sim.config())
        }
    }

    fn await_command(
        &mut self,
        stamp: &Time,
        states: &VehicleStateArray,
        shutdown: &Shutdown,
        options: &SimRunOptions,
    ) -> anyhow::Result<Control> {
        let sent = Instant::now();
        let deadline = sent + Duration::from_secs_f64(self.config.sync_timeout);
        let resend = Duration::from_secs_f64(self.config.resend_period);
        let mut next_resend = sent + resend;
        loop {
            let now = Instant::now();
            if now >= deadline || shutdown.requested() {
                break;
            }
            let wait = deadline.min(next_resend) - now;
            match self.io.control.recv_timeout(wait) {
                Some(c) if c.header.stamp == *stamp => {
                    if options.record_round_trips {
                        self.report.round_trips.push(sent.elapsed().as_secs_f64());
                        self.report.commands_received_at.push(Instant::now());
                    }
                    self.consecutive_timeouts = 0;
                    let control = self.checked(&c);
                    self.last = control;
                    return Ok(control);
                }
                Some(c) => {
                    self.report.stale_commands += 1;
                    debug!(got = ?c.header.stamp, awaited = ?stamp, "ignoring a command with another stamp");
                }
                None => {
                    if Instant::now() >= next_resend && Instant::now() < deadline {
                        self.io.states.publish(states.clone())?;
                        self.report.resends += 1;
                        next_resend += resend;
                    }
                }
            }
        }
        self.report.timeouts += 1;
        self.consecutive_timeouts += 1;
        Ok(if self.consecutive_timeouts == 1 {
            warn!(stamp = ?stamp, timeout_s = self.config.sync_timeout, "no command in time: holding the last one");
            self.last
        } else {
            warn!(stamp = ?stamp, timeouts = self.consecutive_timeouts, "still no command: braking");
            let b = brake(self.sim.config());
            self.last = b;
            b
        })
    }

    /// Asynchronous mode: the newest command received (aged as documented on `sync_timeout`).
    fn latest_command(&mut self) -> Control {
        let mut newest = None;
        while let Some(c) = self.io.control.try_recv() {
            newest = Some(c);
        }
        let now = Instant::now();
        if let Some(c) = newest {
            self.last = self.checked(&c);
            self.consecutive_timeouts = 0;
            self.last_received = Some(now);
            return self.last;
        }
        let timeout = Duration::from_secs_f64(self.config.sync_timeout);
        let age = self.last_received.map_or(Duration::MAX, |t| now - t);
        if age > 2 * timeout { brake(self.sim.config()) } else { self.last }
    }
}

/// One of the node's topics at start-up: how many remote endpoints our own endpoint has
/// matched, and the participant of every remote endpoint discovery has seen on the topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Endpoints<P> {
    pub matched: usize,
    pub remote: Vec<P>,
}

impl<P> Endpoints<P> {
    /// Every endpoint discovery has seen is matched (matched ones are a subset of them).
    fn all_matched(&self) -> bool {
        self.matched >= self.remote.len()
    }
}

/// What the simulator's start still waits for, or `None`. `planner`: the control topic's
/// writers (synchronous mode with an AV, else `None`); `published`: each topic the simulator
/// writes (the states topic first) with its readers. The planner is the participant(s) writing
/// the control topic; it is there when those writers are all matched by our reader *and* one
/// of its readers is matched by our states writer (matched both ways: a monitor of the states
/// is not a planner). Every published topic then needs `min_subscribers` matched readers in
/// other participants than the planner's.
pub fn start_status<P: PartialEq>(
    planner: Option<&Endpoints<P>>,
    published: &[(&str, Endpoints<P>)],
    min_subscribers: usize,
) -> Option<String> {
    let no_planner: &[P] = &[];
    let planner_participants = planner.map_or(no_planner, |p| &p.remote[..]);
    if let Some(p) = planner {
        if p.remote.is_empty() || p.matched == 0 || !p.all_matched() {
            return Some("the planner: no matched publisher on the control topic".to_owned());
        }
        let (states_topic, states) = published.first()?;
        let planner_reads = states.remote.iter().any(|r| planner_participants.contains(r));
        if !planner_reads || !states.all_matched() {
            return Some(format!("the planner: its subscription to {states_topic} is not matched"));
        }
    }
    for (topic, e) in published {
        let others = e.remote.iter().filter(|r| !planner_participants.contains(r)).count();
        if others < min_subscribers || !e.all_matched() {
            return Some(format!(
                "{min_subscribers} subscriber(s) besides the planner on {topic} ({others} discovered, {} of {} matched)",
                e.matched,
                e.remote.len()
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(matched: usize, remote: &[u8]) -> Endpoints<u8> {
        Endpoints { matched, remote: remote.to_vec() }
    }

    const PLANNER: u8 = 1;
    const MONITOR: u8 = 2;

    #[test]
    fn a_monitor_of_the_states_is_not_the_planner() {
        // The planner's control writer is matched, but only a monitor reads the states.
        let control = e(1, &[PLANNER]);
        let published = [("/simulator/vehicle_states", e(1, &[MONITOR])), ("/clock", e(0, &[]))];
        let why = start_status(Some(&control), &published, 0).unwrap();
        assert!(why.contains("/simulator/vehicle_states is not matched"), "{why}");
        // Once the planner's reader is matched too, the start may go.
        let published = [("/simulator/vehicle_states", e(2, &[MONITOR, PLANNER])), ("/clock", e(0, &[]))];
        assert_eq!(start_status(Some(&control), &published, 0), None);
    }

    #[test]
    fn the_planner_is_matched_both_ways() {
        let states = [("/simulator/vehicle_states", e(1, &[PLANNER]))];
        // No control writer yet, or discovered but not matched.
        assert!(start_status(Some(&e(0, &[])), &states, 0).unwrap().contains("control topic"));
        assert!(start_status(Some(&e(0, &[PLANNER])), &states, 0).unwrap().contains("control topic"));
        // Our states writer has discovered the planner's reader but not matched it yet.
        let unmatched = [("/simulator/vehicle_states", e(0, &[PLANNER]))];
        assert!(start_status(Some(&e(1, &[PLANNER])), &unmatched, 0).is_some());
        assert_eq!(start_status(Some(&e(1, &[PLANNER])), &states, 0), None);
    }

    #[test]
    fn further_subscribers_are_counted_on_every_topic_without_the_planner() {
        let control = e(1, &[PLANNER]);
        let rec = 3u8;
        // The planner reads states and step; a recorder so far reads only the states.
        let published = [
            ("/simulator/vehicle_states", e(2, &[PLANNER, rec])),
            ("/simulator/step", e(1, &[PLANNER])),
            ("/clock", e(0, &[])),
        ];
        let why = start_status(Some(&control), &published, 1).unwrap();
        assert!(why.contains("/simulator/step (0 discovered"), "{why}");
        // The recorder reads every topic, one of them discovered but not matched yet.
        let published = [
            ("/simulator/vehicle_states", e(2, &[PLANNER, rec])),
            ("/simulator/step", e(2, &[PLANNER, rec])),
            ("/clock", e(0, &[rec])),
        ];
        let why = start_status(Some(&control), &published, 1).unwrap();
        assert!(why.contains("/clock (1 discovered, 0 of 1 matched)"), "{why}");
        let published = [
            ("/simulator/vehicle_states", e(2, &[PLANNER, rec])),
            ("/simulator/step", e(2, &[PLANNER, rec])),
            ("/clock", e(1, &[rec])),
        ];
        assert_eq!(start_status(Some(&control), &published, 1), None);
        // Two further subscribers wanted: one is not enough.
        assert!(start_status(Some(&control), &published, 2).is_some());
    }

    #[test]
    fn without_a_planner_only_the_subscribers_count() {
        let published = [("/simulator/vehicle_states", e(0, &[])), ("/clock", e(0, &[]))];
        assert_eq!(start_status::<u8>(None, &published, 0), None);
        assert!(start_status::<u8>(None, &published, 1).is_some());
        let published = [("/simulator/vehicle_states", e(1, &[MONITOR])), ("/clock", e(1, &[MONITOR]))];
        assert_eq!(start_status(None, &published, 1), None);
    }
}

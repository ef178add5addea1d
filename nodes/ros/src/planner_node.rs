//! The planner node: a thin adapter that runs, on every `VehicleStateArray` it receives, either
//! `RuleBasedPlanner::plan(&states, dt)` (`node.policy: rule`) or the learned policy's
//! `LearnedPlanner::step(&states, latents, trajectories, dt)` (`node.policy: WEIGHTS`) — exactly
//! what the in-process pipeline (`socialdrive_planner::lockstep`) does — and publishes
//! `~/control` (stamped with the states' stamp) and `~/action`.
//!
//! The learned policy reads the DPL node's latents (`node.latents_topic`) and the simulator's
//! windows (`node.trajectories_topic`). At a decision stamped k it waits up to
//! `node.prior_wait` for the latents stamped k (in synchronous mode they are on their way);
//! without them it decides with zero latents and the flag set (logged once per episode). It
//! checks the weights file every `node.reload_period` and loads a new version between two
//! decisions; a file that fails to load is logged and the old policy keeps driving.
//!
//! - When the planner sees no AV (or a non-finite one) it commands full braking with straight
//!   wheels, as `PlannerDriver` does.
//! - When no states arrive for `node.state_timeout` (wall clock) after some did — the
//!   simulator or the link is gone — it commands SLOW_DOWN with full braking and straight
//!   wheels, every `state_timeout` until states return, logging once per outage; the first new
//!   states are planned as usual.
//! - States with a stamp it already answered (the simulator re-publishes while it waits) get
//!   the same command again without planning twice; older stamps are ignored.
//! - A new episode resets the planner: announced by a `~/step` with `done` (read before each
//!   states message), or seen as the AV jumping farther than `reset_jump_distance`.
//! - `~/action`: the rule-based planner has no discrete action; the node reports SPEED_UP /
//!   CRUISE / SLOW_DOWN from the sign of the commanded acceleration (|a| ≤
//!   `cruise_acceleration_band` is CRUISE), probabilities one-hot, value and log-prob 0,
//!   `policy_version` 0.

use crate::clock::{RosClock, secs};
use crate::context::{RosNode, RosPublisher, RosSubscription};
use crate::param_services::{self, CheckFn, ParamServices};
use crate::params::{NodeParams, ScenarioParams, load_node_params};
use crate::qos;
use crate::shutdown::Shutdown;
use serde::{Deserialize, Serialize};
use socialdrive_msgs::msg::{
    ControlCommand, DrivingPriorArray, HighLevelAction, HvTrajectoryArray, StepOutcome, VehicleState, VehicleStateArray,
};
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_params::{ParamValue, Validate, Validator};
use socialdrive_planner::RuleBasedPlanner;
use socialdrive_planner::learned::{ActionSelection, LearnedConfig, LearnedPlanner, MissingPriors, learned_messages};
use socialdrive_planner::markers::{AttentionMarkerConfig, attention_markers};
use socialdrive_planner::policy::PolicyFile;
use socialdrive_planner::rule_based::command_messages;
use socialdrive_sim::SimConfig;
use socialdrive_sim::convert::nanos_from_time;
use std::path::PathBuf;
use std::time::Duration;
use std::time::{Instant, SystemTime};
use tracing::{debug, info, warn};

/// The node's default name.
pub const NODE_NAME: &str = "planner";

/// The node's parameter check ([`crate::launch::CheckParams`]).
pub(crate) fn check_params(
    files: &[std::path::PathBuf],
    overrides: &[(String, String)],
    fqn: &str,
) -> Result<(), socialdrive_params::ParamsErrors> {
    load_node_params::<PlannerNodeConfig>(files, overrides, fqn).map(drop)
}

/// Settings of the planner node (params under `node:`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerNodeConfig {
    /// The simulator's `VehicleStateArray` topic.
    pub states_topic: String,
    /// The simulator's `StepOutcome` topic (episode ends).
    pub step_topic: String,
    /// An AV position jump larger than this between two states means a new episode [m].
    pub reset_jump_distance: f64,
    /// Commanded accelerations within ± this are reported as CRUISE on `~/action` [m/s²].
    pub cruise_acceleration_band: f64,
    /// With `use_sim_time`: warn when states lag `/clock` by more than this [s].
    pub max_state_lag: f64,
    /// `rule` for the rule-based AV, or the path of learned policy weights (safetensors).
    pub policy: String,
    /// The DPL node's `DrivingPriorArray` topic (learned policy).
    pub latents_topic: String,
    /// The simulator's `HvTrajectoryArray` topic (learned policy with hand-made features).
    pub trajectories_topic: String,
    /// At a decision, wait at most this long for the priors of its stamp [s] (0: never wait).
    pub prior_wait: f64,
    /// Priors older than this, relative to the states, count as missing [s].
    pub max_prior_age: f64,
    /// When the priors message of a decision is missing or stale as a whole (the DPL node down):
    /// `advisor` (decide by the advisor's veto until it returns) or `zeros` (the policy with
    /// zero priors and every row's flag set).
    pub missing_priors: MissingPriors,
    /// `greedy` (most probable action), `sample` (draws, for training rollouts) or
    /// `epsilon_greedy` (DQN's exploration).
    pub action_selection: ActionSelection,
    /// Probability of a random action with `epsilon_greedy` [-].
    pub epsilon: f64,
    /// Seed of the action sampler [-].
    pub seed: u64,
    /// How often the weights file is checked for a new version [s] (wall clock).
    pub reload_period: f64,
    /// Learned policy: publish `~/attention_markers` at each decision, lines from the AV to
    /// each observed HV as wide as its attention weight (for RViz / Foxglove) [-].
    pub publish_attention_markers: bool,
    /// No states for this long (wall clock) after some arrived: brake (SLOW_DOWN) until they
    /// return [s].
    pub state_timeout: f64,
}

impl Default for PlannerNodeConfig {
    fn default() -> Self {
        Self {
            states_topic: "/simulator/vehicle_states".to_owned(),
            step_topic: "/simulator/step".to_owned(),
            reset_jump_distance: 10.0,
            cruise_acceleration_band: socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND,
            max_state_lag: 1.0,
            policy: "rule".to_owned(),
            latents_topic: "/dpl/latents".to_owned(),
            trajectories_topic: "/simulator/hv_trajectories".to_owned(),
            prior_wait: 1.0,
            max_prior_age: LearnedConfig::default().max_prior_age,
            missing_priors: LearnedConfig::default().missing_priors,
            action_selection: ActionSelection::Greedy,
            epsilon: LearnedConfig::default().epsilon,
            seed: 0,
            reload_period: 0.5,
            publish_attention_markers: true,
            state_timeout: 0.5,
        }
    }
}

impl Validate for PlannerNodeConfig {
    fn validate(&self, v: &mut Validator) {
        v.check("states_topic", !self.states_topic.is_empty(), "must not be empty");
        v.check("step_topic", !self.step_topic.is_empty(), "must not be empty");
        v.positive("reset_jump_distance", self.reset_jump_distance, "m");
        v.non_negative("cruise_acceleration_band", self.cruise_acceleration_band, "m/s^2");
        v.positive("max_state_lag", self.max_state_lag, "s");
        v.check("policy", !self.policy.is_empty(), "must be `rule` or a weights file");
        v.check("latents_topic", !self.latents_topic.is_empty(), "must not be empty");
        v.check("trajectories_topic", !self.trajectories_topic.is_empty(), "must not be empty");
        v.non_negative("prior_wait", self.prior_wait, "s");
        v.non_negative("max_prior_age", self.max_prior_age, "s");
        v.positive("reload_period", self.reload_period, "s");
        v.in_range("epsilon", self.epsilon, 0.0, 1.0, "");
        v.positive("state_timeout", self.state_timeout, "s");
    }
}

/// What a planner run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlannerRunReport {
    pub planned: u64,
    /// States answered again (re-sent by the simulator).
    pub repeated: u64,
    /// States ignored as older than the last answered.
    pub stale: u64,
    pub resets: u64,
    /// Commands that had to be braking because the states held no usable AV.
    pub fallbacks: u64,
    /// Decisions of the learned policy.
    pub decisions: u64,
    /// Decisions taken with some HV's prior missing or stale.
    pub missing_priors: u64,
    /// Policy versions loaded after the first.
    pub reloads: u64,
    /// Braking commands sent because no states arrived for `state_timeout`.
    pub stale_input_brakes: u64,
    /// Outages: times the states stopped for longer than `state_timeout`.
    pub state_outages: u64,
}

/// Which planner the node runs.
enum Brain {
    Rule(Box<RuleBasedPlanner>),
    Learned { planner: Box<LearnedPlanner>, weights: PathBuf, modified: Option<SystemTime>, checked: Instant },
}

fn modified(path: &std::path::Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Parameters a rule-based planner applies while it runs: none (its settings are read at start).
pub const SETTABLE_RULE: [&str; 0] = [];
/// Parameters a learned planner applies while it runs: also the weights file (`node.policy`),
/// loaded before the next decision (a file that does not load leaves the current policy).
pub const SETTABLE_LEARNED: [&str; 2] = ["node.policy", "node.reload_period"];

/// Loads policy weights for the node, checked against the scenario's observation.
pub fn load_policy(path: &std::path::Path, sim: &SimConfig) -> anyhow::Result<PolicyFile> {
    let policy = PolicyFile::load(path, &candle_core::Device::Cpu)?;
    // The latent size is checked per message (a mismatching latent counts as missing).
    policy.check_inputs(path, sim.observation.vehicles_count, None)?;
    Ok(policy)
}

/// The planner node.
pub struct PlannerNode {
    node: RosNode,
    config: PlannerNodeConfig,
    sim: SimConfig,
    brain: Brain,
    clock: RosClock,
    states: RosSubscription<VehicleStateArray>,
    steps: RosSubscription<StepOutcome>,
    latents: Option<RosSubscription<DrivingPriorArray>>,
    trajectories: Option<RosSubscription<HvTrajectoryArray>>,
    last_latents: Option<DrivingPriorArray>,
    last_trajectories: Option<HvTrajectoryArray>,
    control: RosPublisher<ControlCommand>,
    action: RosPublisher<HighLevelAction>,
    attention: Option<RosPublisher<MarkerArray>>,
    last_stamp: Option<u64>,
    last_command: Option<ControlCommand>,
    last_av: Option<(f64, f64)>,
    reset_pending: bool,
    report: PlannerRunReport,
    params: ParamServices,
    /// When the last states arrived, and their header (wall clock).
    last_states: Option<(Instant, socialdrive_msgs::std_msgs::Header)>,
    /// In an outage: when the last braking command went out.
    outage_brake_at: Option<Instant>,
}

impl PlannerNode {
    pub fn new(mut node: RosNode) -> anyhow::Result<Self> {
        let (params, sim): (NodeParams<PlannerNodeConfig>, SimConfig) =
            load_node_params(&node.args().params_files, &node.args().param_overrides, node.fqn())?;
        let mut v = Validator::new();
        sim.validate(&mut v);
        v.finish("planner scenario").map_err(socialdrive_params::ParamsErrors)?;
        let learned = params.node.policy != "rule";
        let services = {
            let mut flat = socialdrive_params::flatten(&params).map_err(anyhow::Error::msg)?;
            flat.extend(socialdrive_params::flatten(&sim).map_err(anyhow::Error::msg)?);
            let mut ranges = socialdrive_params::constraints(&params);
            ranges.extend(socialdrive_params::constraints(&ScenarioParams(sim.clone())));
            let (files, base, fqn) =
                (node.args().params_files.clone(), node.args().param_overrides.clone(), node.fqn().to_owned());
            let check: CheckFn = Box::new(move |extra: &[(String, String)]| {
                if extra.iter().any(|(k, v)| k == "node.policy" && v.trim_matches('"') == "rule") {
                    return Err(
                        "parameter `node.policy`: a learned planner cannot turn rule-based while it runs".into()
                    );
                }
                let overrides = [base.clone(), extra.to_vec()].concat();
                check_params(&files, &overrides, &fqn).map_err(|e| e.to_string())
            });
            let settable: &[&str] = if learned { &SETTABLE_LEARNED } else { &SETTABLE_RULE };
            let docs = [param_services::docs::SIM, param_services::docs::PLANNER];
            ParamServices::start(&mut node, param_services::node_table(flat, &ranges, &docs, settable, check))?
        };
        let config = params.node;
        let clock = RosClock::new(&mut node, params.use_sim_time)?;
        let state = qos::state();
        let states = node.subscription(&config.states_topic, &state)?;
        let steps = node.subscription(&config.step_topic, &state)?;
        let control = node.publisher("~/control", &qos::control())?;
        let action = node.publisher("~/action", &state)?;
        let brain = if config.policy == "rule" {
            Brain::Rule(Box::new(RuleBasedPlanner::new(&sim)))
        } else {
            let weights = PathBuf::from(&config.policy);
            let policy = load_policy(&weights, &sim)
                .map_err(|e| anyhow::anyhow!("parameter `node.policy` = {}: {e:#}", config.policy))?;
            info!(weights = %weights.display(), version = policy.version, kind = ?policy.net.config.kind, priors = policy.net.config.priors.name(), "learned policy loaded");
            let learned = LearnedConfig {
                action_selection: config.action_selection,
                seed: config.seed,
                max_prior_age: config.max_prior_age,
                epsilon: config.epsilon,
                missing_priors: config.missing_priors,
                ..LearnedConfig::default()
            };
            Brain::Learned {
                planner: Box::new(LearnedPlanner::new(&sim, policy, learned)),
                modified: modified(&weights),
                weights,
                checked: Instant::now(),
            }
        };
        let (latents, trajectories) = match &brain {
            Brain::Learned { planner, .. } => (
                if planner.needs_latents() { Some(node.subscription(&config.latents_topic, &state)?) } else { None },
                Some(node.subscription(&config.trajectories_topic, &state)?),
            ),
            Brain::Rule(_) => (None, None),
        };
        let attention = match &brain {
            Brain::Learned { .. } if config.publish_attention_markers => {
                Some(node.publisher("~/attention_markers", &state)?)
            }
            _ => None,
        };
        info!(node = %node.fqn(), states = %states.topic(), control = %control.topic(), "planner node ready");
        Ok(Self {
            brain,
            node,
            config,
            sim,
            clock,
            states,
            steps,
            latents,
            trajectories,
            last_latents: None,
            last_trajectories: None,
            control,
            action,
            attention,
            last_stamp: None,
            last_command: None,
            last_av: None,
            reset_pending: false,
            report: PlannerRunReport::default(),
            params: services,
            last_states: None,
            outage_brake_at: None,
        })
    }

    pub fn node(&self) -> &RosNode {
        &self.node
    }

    fn read_steps(&mut self) {
        while let Some(s) = self.steps.try_recv() {
            if s.done {
                debug!(episode = s.episode, "episode ended: the planner resets before the next states");
                self.reset_pending = true;
            }
        }
    }

    /// Runs until `shutdown`.
    pub fn run(mut self, shutdown: &Shutdown) -> anyhow::Result<PlannerRunReport> {
        while !shutdown.requested() {
            self.apply_params();
            self.read_steps();
            let Some(states) = self.states.recv_timeout(Duration::from_millis(50)) else {
                self.brake_if_stale()?;
                continue;
            };
            if self.outage_brake_at.take().is_some() {
                info!("vehicle states are back: planning again");
            }
            self.last_states = Some((Instant::now(), states.header.clone()));
            self.read_steps();
            self.handle(states)?;
        }
        Ok(self.report)
    }

    /// Brakes (SLOW_DOWN) when no states came for `state_timeout`, again every `state_timeout`
    /// while the outage lasts; logs once per outage.
    fn brake_if_stale(&mut self) -> anyhow::Result<()> {
        let Some((at, header)) = &self.last_states else { return Ok(()) };
        let timeout = Duration::try_from_secs_f64(self.config.state_timeout).unwrap_or(Duration::MAX);
        if at.elapsed() < timeout || self.outage_brake_at.is_some_and(|b| b.elapsed() < timeout) {
            return Ok(());
        }
        if self.outage_brake_at.is_none() {
            self.report.state_outages += 1;
            warn!(
                timeout_s = self.config.state_timeout,
                "no vehicle states for longer than node.state_timeout: braking (SLOW_DOWN) until they return"
            );
        }
        // Stamped now: the command is this instant's, not an answer to the last states.
        let header = socialdrive_msgs::std_msgs::Header { stamp: self.clock.now(), frame_id: header.frame_id.clone() };
        let (cmd, action) =
            socialdrive_planner::rule_based::stale_input_messages(&header, self.sim.behavior.max_braking);
        self.control.publish(cmd)?;
        self.action.publish(action)?;
        self.report.stale_input_brakes += 1;
        self.outage_brake_at = Some(Instant::now());
        Ok(())
    }

    fn handle(&mut self, states: VehicleStateArray) -> anyhow::Result<()> {
        let stamp = nanos_from_time(&states.header.stamp);
        match self.last_stamp {
            Some(last) if stamp == last => {
                if let Some(c) = &self.last_command {
                    self.report.repeated += 1;
                    self.control.publish(c.clone())?;
                }
                return Ok(());
            }
            Some(last) if stamp < last => {
                self.report.stale += 1;
                debug!(stamp, last, "ignoring states older than the last answered");
                return Ok(());
            }
            _ => {}
        }
        if self.clock.is_sim_time() {
            let lag = secs(&self.clock.now()) - stamp as f64 * 1e-9;
            if lag > self.config.max_state_lag {
                warn!(lag_s = lag, "vehicle states lag /clock");
            }
        }
        let av = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV).map(|v| (v.x, v.y));
        if let (Some((x0, y0)), Some((x, y))) = (self.last_av, av)
            && (x - x0).hypot(y - y0) > self.config.reset_jump_distance
        {
            debug!("the AV jumped: new episode");
            self.reset_pending = true;
        }
        if self.reset_pending {
            match &mut self.brain {
                Brain::Rule(p) => p.reset(),
                Brain::Learned { planner, .. } => planner.reset(),
            }
            self.report.resets += 1;
            self.reset_pending = false;
        }
        self.last_av = av.or(self.last_av);
        let dt = self.sim.dt();
        let mut attention = None;
        let (cmd, action) = match &self.brain {
            Brain::Rule(_) => {
                let Brain::Rule(planner) = &mut self.brain else { unreachable!() };
                let (control, fallback) = planner.control_or_brake(&states, dt);
                self.report.fallbacks += u64::from(fallback);
                let (cmd, action) = command_messages(&states.header, control, self.config.cruise_acceleration_band);
                (cmd, Some(action))
            }
            Brain::Learned { .. } => {
                self.maybe_reload();
                self.read_priors(stamp);
                let Brain::Learned { planner, .. } = &mut self.brain else { unreachable!() };
                let before = planner.fallbacks;
                let step = planner.step(&states, self.last_latents.as_ref(), self.last_trajectories.as_ref(), dt);
                let after = planner.fallbacks;
                self.report.fallbacks += after.missing_states - before.missing_states;
                self.report.missing_priors += after.missing_priors - before.missing_priors;
                self.report.decisions += u64::from(step.decision.is_some());
                if self.attention.is_some() {
                    attention = step
                        .decision
                        .as_ref()
                        .and_then(|d| attention_markers(&states, d, &AttentionMarkerConfig::default()));
                }
                learned_messages(&states.header, &step)
            }
        };
        self.report.planned += 1;
        self.control.publish(cmd.clone())?;
        if let Some(action) = action {
            self.action.publish(action)?;
        }
        if let (Some(publisher), Some(m)) = (&self.attention, attention) {
            publisher.publish(m)?;
        }
        self.last_stamp = Some(stamp);
        self.last_command = Some(cmd);
        Ok(())
    }

    /// Takes every prior received so far; at a decision, waits (bounded) for those of `stamp`.
    fn read_priors(&mut self, stamp: u64) {
        let Brain::Learned { planner, .. } = &self.brain else { return };
        let due = planner.decision_due(stamp);
        let need_latents = planner.needs_latents();
        let drain = |this: &mut Self| {
            if let Some(sub) = &this.latents {
                while let Some(m) = sub.try_recv() {
                    this.last_latents = Some(m);
                }
            }
            if let Some(sub) = &this.trajectories {
                while let Some(m) = sub.try_recv() {
                    this.last_trajectories = Some(m);
                }
            }
        };
        drain(self);
        if !due || self.config.prior_wait <= 0.0 {
            return;
        }
        let has = |m: Option<u64>| m == Some(stamp);
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.prior_wait);
        loop {
            let lat_ok = !need_latents || has(self.last_latents.as_ref().map(|m| nanos_from_time(&m.header.stamp)));
            let traj_ok = has(self.last_trajectories.as_ref().map(|m| nanos_from_time(&m.header.stamp)));
            if (lat_ok && traj_ok) || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
            drain(self);
        }
    }

    /// Applies the parameters set over the parameter services since the last call.
    fn apply_params(&mut self) {
        for (name, value) in self.params.changes() {
            match (name.as_str(), value, &mut self.brain) {
                ("node.reload_period", ParamValue::Double(p), _) => self.config.reload_period = p,
                ("node.policy", ParamValue::String(path), Brain::Learned { weights, modified, checked, .. }) => {
                    // Loaded (and checked) like a replaced file, before the next decision.
                    *weights = PathBuf::from(&path);
                    let period = Duration::try_from_secs_f64(self.config.reload_period).unwrap_or(Duration::MAX);
                    *checked = Instant::now().checked_sub(period).unwrap_or_else(Instant::now);
                    *modified = None;
                    self.config.policy = path;
                }
                (other, v, _) => warn!(parameter = other, value = ?v, "not a run-time parameter: ignored"),
            }
        }
    }

    /// Loads a new weights file if it changed (checked every `reload_period`).
    fn maybe_reload(&mut self) {
        let period = Duration::try_from_secs_f64(self.config.reload_period).unwrap_or(Duration::MAX);
        let Brain::Learned { planner, weights, modified: seen, checked } = &mut self.brain else { return };
        if checked.elapsed() < period {
            return;
        }
        *checked = Instant::now();
        let now = modified(weights);
        if now == *seen {
            return;
        }
        *seen = now;
        match load_policy(weights, &self.sim) {
            Ok(p) if p.version != planner.version() => {
                info!(weights = %weights.display(), version = p.version, "new policy version: used from the next decision");
                planner.replace_policy(p);
                self.report.reloads += 1;
            }
            Ok(_) => debug!("weights file touched, same version"),
            Err(e) => warn!(error = %format!("{e:#}"), "new weights file refused: the current policy keeps driving"),
        }
    }
}

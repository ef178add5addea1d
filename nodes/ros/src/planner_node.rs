//! The rule-based planner node: a thin adapter that runs `RuleBasedPlanner::plan(&states, dt)`
//! on every `VehicleStateArray` it receives — exactly what `socialdrive_planner::PlannerDriver`
//! does in-process — and publishes `~/control` (stamped with the states' stamp) and
//! `~/action`.
//!
//! - When the planner sees no AV (or a non-finite one) it commands full braking with straight
//!   wheels, as `PlannerDriver` does.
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
use crate::params::{NodeParams, load_node_params};
use crate::qos;
use crate::shutdown::Shutdown;
use serde::{Deserialize, Serialize};
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, StepOutcome, VehicleState, VehicleStateArray};
use socialdrive_params::{Validate, Validator};
use socialdrive_planner::RuleBasedPlanner;
use socialdrive_planner::rule_based::command_messages;
use socialdrive_sim::SimConfig;
use socialdrive_sim::convert::nanos_from_time;
use std::time::Duration;
use tracing::{debug, info, warn};

/// The node's default name.
pub const NODE_NAME: &str = "planner";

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
}

impl Default for PlannerNodeConfig {
    fn default() -> Self {
        Self {
            states_topic: "/simulator/vehicle_states".to_owned(),
            step_topic: "/simulator/step".to_owned(),
            reset_jump_distance: 10.0,
            cruise_acceleration_band: socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND,
            max_state_lag: 1.0,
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
}

/// The planner node.
pub struct PlannerNode {
    node: RosNode,
    config: PlannerNodeConfig,
    sim: SimConfig,
    planner: RuleBasedPlanner,
    clock: RosClock,
    states: RosSubscription<VehicleStateArray>,
    steps: RosSubscription<StepOutcome>,
    control: RosPublisher<ControlCommand>,
    action: RosPublisher<HighLevelAction>,
    last_stamp: Option<u64>,
    last_command: Option<ControlCommand>,
    last_av: Option<(f64, f64)>,
    reset_pending: bool,
    report: PlannerRunReport,
}

impl PlannerNode {
    pub fn new(mut node: RosNode) -> anyhow::Result<Self> {
        let (params, sim): (NodeParams<PlannerNodeConfig>, SimConfig) =
            load_node_params(&node.args().params_files, &node.args().param_overrides, node.fqn())?;
        let mut v = Validator::new();
        sim.validate(&mut v);
        v.finish("planner scenario").map_err(socialdrive_params::ParamsErrors)?;
        let config = params.node;
        let clock = RosClock::new(&mut node, params.use_sim_time)?;
        let state = qos::state();
        let states = node.subscription(&config.states_topic, &state)?;
        let steps = node.subscription(&config.step_topic, &state)?;
        let control = node.publisher("~/control", &qos::control())?;
        let action = node.publisher("~/action", &state)?;
        info!(node = %node.fqn(), states = %states.topic(), control = %control.topic(), "planner node ready");
        Ok(Self {
            planner: RuleBasedPlanner::new(&sim),
            node,
            config,
            sim,
            clock,
            states,
            steps,
            control,
            action,
            last_stamp: None,
            last_command: None,
            last_av: None,
            reset_pending: false,
            report: PlannerRunReport::default(),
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
            self.read_steps();
            let Some(states) = self.states.recv_timeout(Duration::from_millis(50)) else { continue };
            self.read_steps();
            self.handle(states)?;
        }
        Ok(self.report)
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
            self.planner.reset();
            self.report.resets += 1;
            self.reset_pending = false;
        }
        self.last_av = av.or(self.last_av);
        let (control, fallback) = self.planner.control_or_brake(&states, self.sim.dt());
        self.report.fallbacks += u64::from(fallback);
        self.report.planned += 1;
        let (cmd, action) = command_messages(&states.header, control, self.config.cruise_acceleration_band);
        self.control.publish(cmd.clone())?;
        self.action.publish(action)?;
        self.last_stamp = Some(stamp);
        self.last_command = Some(cmd);
        Ok(())
    }
}

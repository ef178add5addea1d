//! The learned AV: the policy decides a high-level action at the decision rate from what a
//! planner node receives (states, and per HV its DPL latent and window), and the shared
//! target-speed ladder and route tracker (PID) turn it into acceleration and steering at the
//! physics rate. The planner node over DDS and the in-process loop run exactly this code.

use crate::RuleBasedPlanner;
use crate::policy::{Advice, AvSelf, PolicyBatch, PolicyFile, Priors, build_input, net, observation_from_states};
use candle_core::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use socialdrive_msgs::msg::{
    ControlCommand, DrivingPriorArray, HighLevelAction, HvTrajectoryArray, VehicleState, VehicleStateArray,
};
use socialdrive_msgs::std_msgs::Header;
use socialdrive_params::{Validate, Validator};
use socialdrive_sim::SimConfig;
use socialdrive_sim::control::TrackingState;
use socialdrive_sim::control::{AvController, HighLevelAction as Action, TrackerConfig};
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::kinematics::Control;
use socialdrive_sim::layout::{Layout, RouteId, route_id};
use socialdrive_sim::observation::ObservationConfig;
use tracing::warn;

/// How the action is taken from the policy's distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSelection {
    /// The most probable action (evaluation, deployment).
    Greedy,
    /// A draw from the distribution with the planner's seeded generator (training rollouts).
    Sample,
    /// DQN's exploration: a uniform random action with probability `epsilon`, else the
    /// network's best (its logits are Q-values).
    EpsilonGreedy,
}

/// What a decision does when the priors message the policy reads (the DPL node's latents, or
/// the windows for hand-made features) is missing or stale as a whole: the DPL node down or late.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingPriors {
    /// Decide by the advisor's veto (the `advisor` policy: SPEED_UP unless the rule-based
    /// planner brakes), which reads no priors, until they return. The policy never saw a whole
    /// scene without priors in training; the advisor alone had 0.2 % collisions on 500 seeds.
    Advisor,
    /// Let the policy decide with zero priors and every row's flag set.
    Zeros,
}

/// Settings of the learned planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnedConfig {
    /// `greedy` or `sample`.
    pub action_selection: ActionSelection,
    /// Seed of the generator that samples actions [-].
    pub seed: u64,
    /// Latents or windows older than this, relative to the states, count as missing [s].
    pub max_prior_age: f64,
    /// Probability of a random action with `epsilon_greedy` selection [-].
    pub epsilon: f64,
    /// What a decision does when the priors message is missing or stale as a whole (a single
    /// HV without a prior always gets zeros and its flag, as in training).
    pub missing_priors: MissingPriors,
    /// The shield's settings, for policies whose `shield` is set.
    pub shield: crate::shield::ShieldConfig,
}

impl Default for LearnedConfig {
    fn default() -> Self {
        Self {
            action_selection: ActionSelection::Greedy,
            seed: 0,
            max_prior_age: 0.25,
            epsilon: 0.05,
            missing_priors: MissingPriors::Advisor,
            shield: crate::shield::ShieldConfig::default(),
        }
    }
}

impl Validate for LearnedConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("max_prior_age", self.max_prior_age, "s");
        v.in_range("epsilon", self.epsilon, 0.0, 1.0, "");
        v.nested("shield", &self.shield);
    }
}

/// One decision, with everything `~/action` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub action: usize,
    pub probabilities: [f32; 3],
    pub value: f32,
    pub log_prob: f32,
    pub policy_version: u32,
    /// Per head, the AV's attention over the observation rows (empty for the MLP).
    pub attention: Vec<Vec<f32>>,
    /// The vehicle id behind each row.
    pub row_ids: Vec<Option<u32>>,
    /// HV rows that had no prior (fallback latents).
    pub rows_without_prior: usize,
    /// The decision was taken without the policy: SLOW_DOWN for no usable AV state, the
    /// advisor's veto for a missing priors message (`MissingPriors::Advisor`).
    pub fallback: bool,
}

/// One policy decision as the network saw it, kept for introspection (the social-
/// responsiveness probe): its input, the vehicle behind each row and where each HV's path
/// meets the AV's route.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedDecision {
    /// Stamp of the states it was taken on [ns].
    pub stamp_ns: u64,
    pub input: crate::policy::PolicyInput,
    pub row_ids: Vec<Option<u32>>,
    /// `RuleBasedPlanner::conflicts` of the same states, by HV id.
    pub conflicts: std::collections::HashMap<u32, crate::policy::ConflictRow>,
    pub probabilities: [f32; 3],
}

/// Why a fallback was taken; each is logged once per episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FallbackCounts {
    /// Decisions taken with at least one HV's prior missing or stale (zeros and the flag, or
    /// the advisor's veto when the whole message was).
    pub missing_priors: u64,
    /// Decisions replaced by SLOW_DOWN because the states held no usable AV.
    pub missing_states: u64,
}

/// What one call gives.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedStep {
    pub control: Control,
    /// Set when this sub-step was a decision point.
    pub decision: Option<Decision>,
}

/// The rule-based planner's advice on `states`, one decision period `period` [s] after the
/// last (the planner and the trainer's bag replay both ask it this way, once per decision).
pub fn advise(advisor: &mut RuleBasedPlanner, states: &VehicleStateArray, period: f64) -> Option<Advice> {
    advisor.plan(states, period).map(|o| Advice {
        acceleration: o.control.acceleration,
        yielding: o.yielding,
        committed: o.committed,
    })
}

/// The learned planner.
pub struct LearnedPlanner {
    policy: PolicyFile,
    pending: Option<PolicyFile>,
    config: LearnedConfig,
    observation: ObservationConfig,
    target_speeds: Vec<f64>,
    tracker: TrackerConfig,
    max_braking: f64,
    layout: Layout,
    av_route: RouteId,
    decision_period_ns: u64,
    substep_ns: u64,
    device: Device,
    rng: ChaCha8Rng,
    controller: Option<AvController>,
    /// The rule-based planner, asked at each decision for the policy's advice input.
    advisor: RuleBasedPlanner,
    s_hint: Option<f64>,
    last_decision_ns: Option<u64>,
    logged: FallbackCounts,
    pub fallbacks: FallbackCounts,
    pub decisions: u64,
    /// Policy decisions kept since `record_decisions(true)` (`None`: not recording).
    recorded: Option<Vec<RecordedDecision>>,
}

impl LearnedPlanner {
    /// A planner for the scenario `sim` with `policy`. The policy must read as many rows as the
    /// scenario observes (checked by the caller with [`PolicyFile::check_inputs`]).
    pub fn new(sim: &SimConfig, policy: PolicyFile, config: LearnedConfig) -> Self {
        let substep_ns = (1e9 / sim.sim_rate_hz).round() as u64;
        Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            policy,
            pending: None,
            config,
            observation: sim.observation,
            target_speeds: sim.av.target_speeds.clone(),
            tracker: sim.tracker,
            max_braking: sim.behavior.max_braking,
            layout: Layout::new(sim.layout.clone()),
            av_route: route_id(sim.av.arm, sim.av.turn),
            decision_period_ns: substep_ns * sim.substeps_per_step() as u64,
            substep_ns,
            device: Device::Cpu,
            controller: None,
            advisor: RuleBasedPlanner::new(sim),
            s_hint: None,
            last_decision_ns: None,
            logged: FallbackCounts::default(),
            fallbacks: FallbackCounts::default(),
            decisions: 0,
            recorded: None,
        }
    }

    /// Starts (or stops, dropping what was kept) keeping every policy decision's input.
    pub fn record_decisions(&mut self, on: bool) {
        self.recorded = on.then(Vec::new);
    }

    /// The decisions kept since recording started (recording goes on).
    pub fn take_recorded(&mut self) -> Vec<RecordedDecision> {
        self.recorded.as_mut().map(std::mem::take).unwrap_or_default()
    }

    pub fn policy(&self) -> &PolicyFile {
        &self.policy
    }

    /// The policy version the next decision will use.
    pub fn version(&self) -> u32 {
        self.pending.as_ref().unwrap_or(&self.policy).version
    }

    /// Whether the policy reads DPL latents.
    pub fn needs_latents(&self) -> bool {
        self.policy.net.config.priors.uses_latent()
    }

    /// Whether the policy reads the HVs' windows (hand-made features).
    pub fn needs_trajectories(&self) -> bool {
        self.policy.net.config.priors.uses_features()
    }

    /// Sets the exploration rate of `epsilon_greedy` selection (DQN's schedule) [-].
    pub fn set_epsilon(&mut self, epsilon: f64) {
        self.config.epsilon = epsilon.clamp(0.0, 1.0);
    }

    /// Replaces the policy at the next decision (never in the middle of one).
    pub fn replace_policy(&mut self, policy: PolicyFile) {
        self.pending = Some(policy);
    }

    /// Forgets the episode (call when a new one starts).
    pub fn reset(&mut self) {
        self.controller = None;
        self.advisor.reset();
        self.s_hint = None;
        self.last_decision_ns = None;
        self.logged = FallbackCounts::default();
    }

    /// Whether states stamped `stamp_ns` are a decision point: the first of an episode, then
    /// every decision period (half a sub-step of slack for rounding).
    pub fn decision_due(&self, stamp_ns: u64) -> bool {
        match self.last_decision_ns {
            None => true,
            Some(last) => stamp_ns + self.substep_ns / 2 >= last + self.decision_period_ns,
        }
    }

    fn fresh<'a, T>(&self, stamp_ns: u64, msg: Option<&'a T>, stamp: impl Fn(&T) -> u64) -> Option<&'a T> {
        let max_age = (self.config.max_prior_age * 1e9) as u64;
        msg.filter(|m| {
            let s = stamp(m);
            s <= stamp_ns && stamp_ns - s <= max_age
        })
    }

    /// One sub-step: decides when due (with the latest latents and windows), then tracks the
    /// target speed along the AV's route.
    pub fn step(
        &mut self,
        states: &VehicleStateArray,
        latents: Option<&DrivingPriorArray>,
        trajectories: Option<&HvTrajectoryArray>,
        dt: f64,
    ) -> LearnedStep {
        let stamp_ns = nanos_from_time(&states.header.stamp);
        let due = self.decision_due(stamp_ns);
        let av = states
            .vehicles
            .iter()
            .find(|v| v.role == VehicleState::ROLE_AV)
            .filter(|v| [v.x, v.y, v.vx, v.vy, v.heading, v.speed, v.length].iter().all(|x| x.is_finite()));
        let obs = av.and_then(|_| observation_from_states(&self.observation, states));
        let (Some(av), Some(obs)) = (av, obs) else {
            // No usable AV: SLOW_DOWN, full braking with straight wheels.
            let decision = due.then(|| {
                self.last_decision_ns = Some(stamp_ns);
                self.fallbacks.missing_states += 1;
                if self.logged.missing_states == 0 {
                    warn!(stamp_ns, "no usable AV in the vehicle states: SLOW_DOWN and braking");
                }
                self.logged.missing_states += 1;
                if let Some(c) = &mut self.controller {
                    c.apply(Action::SlowDown);
                }
                let mut p = [0.0f32; 3];
                p[0] = 1.0;
                Decision {
                    action: 0,
                    probabilities: p,
                    value: 0.0,
                    log_prob: 0.0,
                    policy_version: self.version(),
                    attention: Vec::new(),
                    row_ids: Vec::new(),
                    rows_without_prior: 0,
                    fallback: true,
                }
            });
            return LearnedStep { control: Control { acceleration: -self.max_braking, steering: 0.0 }, decision };
        };
        if self.controller.is_none() {
            self.controller = Some(AvController::new(self.target_speeds.clone(), self.tracker, av.speed));
        }
        let decision = if due {
            if let Some(p) = self.pending.take() {
                self.policy = p;
            }
            let lat = self.fresh(stamp_ns, latents, |m| nanos_from_time(&m.header.stamp));
            let traj = self.fresh(stamp_ns, trajectories, |m| nanos_from_time(&m.header.stamp));
            let mut priors = Priors::from_messages(lat, traj);
            let cfg = &self.policy.net.config;
            let crossings = (cfg.conflict_features || cfg.shield || self.recorded.is_some())
                .then(|| self.advisor.crossings(states))
                .unwrap_or_default();
            let conflicts = RuleBasedPlanner::soonest(&crossings);
            if cfg.conflict_features {
                priors.conflicts = conflicts.clone();
            }
            let allowed = cfg.shield.then(|| {
                let ladder = &self.controller.as_ref().expect("set above").ladder;
                let leader = self.advisor.leader(states);
                crate::shield::open_actions(&crossings, leader, av.speed, ladder, &self.config.shield)
            });
            let outage = self.policy.net.config.priors.lacks_message(lat.is_some(), traj.is_some());
            let me = self.av_self(states);
            let d = if outage && self.config.missing_priors == MissingPriors::Advisor {
                Ok(self.advisor_decision(states, &obs, &priors, &me))
            } else {
                let mut input = build_input(&self.policy.net.config, &obs, &priors, &me);
                input.allowed = allowed;
                let d = self.decide(&obs, &input);
                if let (Some(kept), Ok(d)) = (&mut self.recorded, &d) {
                    kept.push(RecordedDecision {
                        stamp_ns,
                        input,
                        row_ids: d.row_ids.clone(),
                        conflicts,
                        probabilities: d.probabilities,
                    });
                }
                d
            };
            match d {
                Ok(d) => {
                    if d.fallback || d.rows_without_prior > 0 {
                        self.fallbacks.missing_priors += 1;
                        if self.logged.missing_priors == 0 {
                            if d.fallback {
                                warn!(
                                    stamp_ns,
                                    latents = lat.is_some(),
                                    windows = traj.is_some(),
                                    "HV priors missing or stale as a whole: the advisor's veto decides until \
                                     they return (logged once per episode)"
                                );
                            } else if self.needs_latents() || self.needs_trajectories() {
                                warn!(
                                    stamp_ns,
                                    rows = d.rows_without_prior,
                                    latents = lat.is_some(),
                                    "HV priors missing or stale: zeros with the flag set (logged once per episode)"
                                );
                            }
                        }
                        self.logged.missing_priors += 1;
                    }
                    self.decisions += 1;
                    self.last_decision_ns = Some(stamp_ns);
                    if let (Some(c), Some(a)) = (&mut self.controller, Action::from_index(d.action)) {
                        c.apply(a);
                    }
                    Some(d)
                }
                Err(e) => {
                    warn!(error = %e, "policy forward failed: SLOW_DOWN");
                    self.last_decision_ns = Some(stamp_ns);
                    if let Some(c) = &mut self.controller {
                        c.apply(Action::SlowDown);
                    }
                    None
                }
            }
        } else {
            None
        };
        let route = self.layout.route(self.av_route);
        let p = Vec2::new(av.x, av.y);
        let proj = route.project_near(p, self.s_hint);
        self.s_hint = Some(proj.s);
        let st =
            TrackingState { s: proj.s, lateral: proj.lateral, heading: av.heading, speed: av.speed, length: av.length };
        let control = self.controller.as_mut().expect("set above").control(route, &st, dt);
        LearnedStep { control, decision }
    }

    /// The set speed and (for a policy that reads it) the advisor's advice on `states`.
    fn av_self(&mut self, states: &VehicleStateArray) -> AvSelf {
        let set_speed = self.controller.as_ref().map_or(0.0, AvController::target_speed);
        let period = self.decision_period_ns as f64 * 1e-9;
        let advice = if self.policy.net.config.advisor { advise(&mut self.advisor, states, period) } else { None };
        AvSelf { set_speed, advice }
    }

    /// The advisor's veto in place of the policy (`MissingPriors::Advisor`): SLOW_DOWN where
    /// the rule-based planner brakes harder than the policy's `advice_brake`, else SPEED_UP.
    fn advisor_decision(
        &mut self,
        states: &VehicleStateArray,
        obs: &socialdrive_sim::observation::Observation,
        priors: &Priors,
        me: &AvSelf,
    ) -> Decision {
        let cfg = &self.policy.net.config;
        // A policy with advice has asked the advisor already; asking twice would step its state.
        let advice = if cfg.advisor {
            me.advice
        } else {
            let period = self.decision_period_ns as f64 * 1e-9;
            advise(&mut self.advisor, states, period)
        };
        // No advice (the advisor saw no usable AV): the cautious action.
        let action = advice.map_or(0, |a| a.action(cfg.advice_brake) as usize);
        let mut probabilities = [0.0f32; 3];
        probabilities[action] = 1.0;
        Decision {
            action,
            probabilities,
            value: 0.0,
            log_prob: 0.0,
            policy_version: self.version(),
            attention: Vec::new(),
            row_ids: obs.ids.clone(),
            rows_without_prior: build_input(cfg, obs, priors, me).rows_without_prior,
            fallback: true,
        }
    }

    /// The policy's decision on `input` (built from `obs`); the actions its shield mask closes
    /// get probability exactly 0 from the network's masked logits, as in the trainer's updates.
    fn decide(
        &mut self,
        obs: &socialdrive_sim::observation::Observation,
        input: &crate::policy::PolicyInput,
    ) -> candle_core::Result<Decision> {
        let batch = PolicyBatch::new(&self.policy.net.config, &[input], &self.device)?;
        let out = self.policy.net.forward(&batch)?;
        let mut logits: Vec<f32> = out.logits.squeeze(0)?.to_vec1()?;
        let value: f32 = out.value.squeeze(0)?.to_scalar()?;
        let mut open = input.allowed.unwrap_or([true; net::ACTIONS]);
        // Without the shield itself, the network's own shield head closes what it predicts
        // the shield would (closed actions at probability exactly 0, as behind the shield).
        if let (None, Some(s)) = (input.allowed, &out.shield_logits) {
            let threshold = self.policy.net.config.learned_shield_open;
            open = net::close_by_head(&mut logits, &s.squeeze(0)?.to_vec1::<f32>()?, threshold);
        }
        let p = net::probabilities(&logits);
        let action = match self.config.action_selection {
            ActionSelection::Greedy => net::greedy(&p),
            ActionSelection::Sample => net::sample(&p, &mut self.rng),
            ActionSelection::EpsilonGreedy => {
                use rand::Rng;
                let q: Vec<f64> = logits.iter().map(|x| f64::from(*x)).collect();
                let best = (0..q.len()).fold(0, |b, k| if q[k] > q[b] { k } else { b });
                if self.rng.random::<f64>() < self.config.epsilon {
                    let choices: Vec<usize> = (0..net::ACTIONS).filter(|&k| open[k]).collect();
                    choices[self.rng.random_range(0..choices.len())]
                } else {
                    best
                }
            }
        };
        let attention = match &out.attention {
            Some(a) => a.squeeze(0)?.to_vec2()?,
            None => Vec::new(),
        };
        Ok(Decision {
            action,
            probabilities: p.map(|x| x as f32),
            value,
            log_prob: p[action].max(f64::MIN_POSITIVE).ln() as f32,
            policy_version: self.policy.version,
            attention,
            row_ids: obs.ids.clone(),
            rows_without_prior: input.rows_without_prior,
            fallback: false,
        })
    }
}

/// The planner's messages for one sub-step: the command (stamped like the states) and, at a
/// decision, the high-level action.
pub fn learned_messages(header: &Header, step: &LearnedStep) -> (ControlCommand, Option<HighLevelAction>) {
    let cmd = ControlCommand {
        header: header.clone(),
        acceleration: step.control.acceleration,
        steering: step.control.steering,
    };
    let action = step.decision.as_ref().map(|d| HighLevelAction {
        header: header.clone(),
        action: d.action as u8,
        probabilities: d.probabilities,
        value: d.value,
        log_prob: d.log_prob,
        policy_version: d.policy_version,
    });
    (cmd, action)
}

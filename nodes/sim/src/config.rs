//! The simulator's configuration: one struct per component, defaults from the paper and
//! highway-env, loaded from `config/sim.yaml` (ROS 2 params-file form) and validated.

use crate::behavior::BehaviorConfig;
use crate::control::TrackerConfig;
use crate::idm::IdmParams;
use crate::layout::{Arm, LayoutConfig, Turn};
use crate::observation::ObservationConfig;
use crate::reward::RewardConfig;
use crate::style::Style;
use serde::{Deserialize, Serialize};
use socialdrive_params::{Validate, Validator};
use std::f64::consts::FRAC_PI_2;

/// Everything the simulator needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Seed of the first episode; episode k of a run uses `seed + k` [-].
    pub seed: u64,
    /// Physics rate [Hz].
    pub sim_rate_hz: f64,
    /// Decision rate of the AV's policy [Hz]; `sim_rate_hz` must be a whole multiple of it.
    pub policy_rate_hz: f64,
    /// An episode times out after this much simulated time [s].
    pub max_episode_time: f64,
    pub layout: LayoutConfig,
    pub vehicle: VehicleConfig,
    pub styles: StylesConfig,
    pub behavior: BehaviorConfig,
    pub tracker: TrackerConfig,
    pub traffic: TrafficConfig,
    pub av: AvConfig,
    pub reward: RewardConfig,
    pub observation: ObservationConfig,
    pub trajectory: TrajectoryConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            sim_rate_hz: 15.0,
            policy_rate_hz: 5.0,
            max_episode_time: 20.0,
            layout: LayoutConfig::default(),
            vehicle: VehicleConfig::default(),
            styles: StylesConfig::default(),
            behavior: BehaviorConfig::default(),
            tracker: TrackerConfig::default(),
            traffic: TrafficConfig::default(),
            av: AvConfig::default(),
            reward: RewardConfig::default(),
            observation: ObservationConfig::default(),
            trajectory: TrajectoryConfig::default(),
        }
    }
}

impl SimConfig {
    /// Physics sub-steps per policy step.
    pub fn substeps_per_step(&self) -> usize {
        (self.sim_rate_hz / self.policy_rate_hz).round().max(1.0) as usize
    }

    /// Physics time step [s].
    pub fn dt(&self) -> f64 {
        1.0 / self.sim_rate_hz
    }
}

/// Vehicle body (the same for every vehicle, as in highway-env).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// Length [m].
    pub length: f64,
    /// Width [m].
    pub width: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self { length: 5.0, width: 2.0 }
    }
}

/// IDM parameters per driving style (paper Table II).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StylesConfig {
    pub aggressive: IdmParams,
    pub moderate: IdmParams,
    pub conservative: IdmParams,
}

impl Default for StylesConfig {
    fn default() -> Self {
        Self {
            aggressive: Style::Aggressive.default_idm(),
            moderate: Style::Moderate.default_idm(),
            conservative: Style::Conservative.default_idm(),
        }
    }
}

impl StylesConfig {
    pub fn get(&self, style: Style) -> &IdmParams {
        match style {
            Style::Aggressive => &self.aggressive,
            Style::Moderate => &self.moderate,
            Style::Conservative => &self.conservative,
        }
    }
}

/// Background traffic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrafficConfig {
    /// Mean arrival rate of new HVs over all four arms (a Poisson process) [veh/s].
    pub arrival_rate: f64,
    /// Tries to place an HV at reset [-].
    pub initial_attempts: usize,
    /// Probability that each try places an HV [-].
    pub initial_probability: f64,
    /// Initial HVs are placed this far before the intersection: [nearest, farthest] [m].
    pub initial_distance_range: [f64; 2],
    /// New HVs appear this far before the intersection [m].
    pub spawn_distance: f64,
    /// HVs leave this far down their exit lane [m].
    pub despawn_distance: f64,
    /// Mean speed of a new HV [m/s].
    pub spawn_speed_mean: f64,
    /// Standard deviation of a new HV's speed [m/s].
    pub spawn_speed_std: f64,
    /// A new HV needs this much clearance from every vehicle on its approach [m].
    pub min_spawn_gap: f64,
    /// Relative frequencies of aggressive, moderate, conservative drivers [-].
    pub style_weights: [f64; 3],
    /// Relative frequencies of left, straight, right intentions [-].
    pub intention_weights: [f64; 3],
    /// Simulated time the initial traffic runs before the AV enters [s].
    pub warmup_time: f64,
    /// HVs closer than this to the AV's start are removed when it enters [m].
    pub av_clearance: f64,
}

impl Default for TrafficConfig {
    /// Close to highway-env's `intersection-v0`: 9 tries at p = 0.6 at reset, 3 s warm-up,
    /// then about 0.6 new vehicles per second at 8 ± 1 m/s, spawns within 15 m rejected.
    fn default() -> Self {
        Self {
            arrival_rate: 0.6,
            initial_attempts: 9,
            initial_probability: 0.6,
            initial_distance_range: [10.0, 70.0],
            spawn_distance: 70.0,
            despawn_distance: 60.0,
            spawn_speed_mean: 8.0,
            spawn_speed_std: 1.0,
            min_spawn_gap: 15.0,
            style_weights: [1.0, 1.0, 1.0],
            intention_weights: [1.0, 1.0, 1.0],
            warmup_time: 3.0,
            av_clearance: 20.0,
        }
    }
}

impl TrafficConfig {
    /// The same traffic `factor` times as dense (arrival rate and initial tries).
    pub fn scaled(mut self, factor: f64) -> Self {
        self.arrival_rate *= factor;
        self.initial_attempts = (self.initial_attempts as f64 * factor).round() as usize;
        self
    }
}

/// The autonomous vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AvConfig {
    /// Whether the episode has an AV (data generation for the DPL runs without).
    pub enabled: bool,
    /// Arm the AV enters from.
    pub arm: Arm,
    /// Where the AV goes (the paper: left).
    pub turn: Turn,
    /// Mean distance before the intersection at which the AV starts [m].
    pub start_distance: f64,
    /// Standard deviation of that distance [m].
    pub start_distance_std: f64,
    /// Initial speed [m/s].
    pub start_speed: f64,
    /// Target speeds the high-level actions step between, ascending [m/s].
    pub target_speeds: Vec<f64>,
    /// The AV has arrived this far down its exit lane [m].
    pub arrival_distance: f64,
    /// The most the AV's actuators accelerate: every command (the rule-based driver's, a
    /// policy's, one from DDS) is limited to it [m/s²]. Braking is limited by
    /// `behavior.max_braking`.
    pub max_acceleration: f64,
    /// The rule-based AV drives with these IDM parameters (a moderate driver); their
    /// `max_acceleration` may not exceed the AV's.
    pub rule_based_idm: IdmParams,
}

impl Default for AvConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            arm: Arm::South,
            turn: Turn::Left,
            start_distance: 35.0,
            start_distance_std: 5.0,
            start_speed: 9.0,
            target_speeds: vec![0.0, 4.5, 9.0],
            arrival_distance: 25.0,
            max_acceleration: 5.0,
            rule_based_idm: Style::Moderate.default_idm(),
        }
    }
}

/// The buffer of each HV's last positions (the DPL model's input).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectoryConfig {
    /// Positions kept, δ [-].
    pub length: usize,
    /// Time between two kept positions [s].
    pub sample_period: f64,
}

impl Default for TrajectoryConfig {
    /// δ = 20 positions every 0.2 s: a 4 s window, long enough to hold a whole approach,
    /// brake and launch (where headway, deceleration and acceleration tell the styles apart),
    /// short enough to fill before an HV reaches the intersection. At the 15 Hz physics rate
    /// the window would span 1.3 s; at 1 Hz, 20 s, longer than most HVs are in view.
    fn default() -> Self {
        Self { length: 20, sample_period: 0.2 }
    }
}

impl Validate for IdmParams {
    fn validate(&self, v: &mut Validator) {
        v.positive("desired_speed", self.desired_speed, "m/s");
        v.positive("time_headway", self.time_headway, "s");
        v.non_negative("jam_distance", self.jam_distance, "m");
        v.positive("max_acceleration", self.max_acceleration, "m/s²");
        v.positive("comfortable_deceleration", self.comfortable_deceleration, "m/s²");
        v.in_range("exponent", self.exponent, 1.0, 10.0, "");
    }
}

impl Validate for PidGainsRef<'_> {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("kp", self.0.kp, "");
        v.non_negative("ki", self.0.ki, "");
        v.non_negative("kd", self.0.kd, "");
        v.non_negative("integral_limit", self.0.integral_limit, "");
    }
}

struct PidGainsRef<'a>(&'a crate::control::PidGains);

fn weights(v: &mut Validator, key: &str, w: &[f64; 3]) {
    for (k, x) in w.iter().enumerate() {
        v.non_negative(&format!("{key}[{k}]"), *x, "");
    }
    let sum: f64 = w.iter().sum();
    if w.iter().all(|x| x.is_finite()) {
        v.check(
            key,
            sum > 0.0 && sum.is_finite(),
            format!("= {w:?}: at least one weight must be > 0, and their sum ({sum}) finite"),
        );
    }
}

impl Validate for SimConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("sim_rate_hz", self.sim_rate_hz, "Hz");
        v.positive("policy_rate_hz", self.policy_rate_hz, "Hz");
        if self.sim_rate_hz > 0.0 && self.policy_rate_hz > 0.0 {
            let ratio = self.sim_rate_hz / self.policy_rate_hz;
            v.check(
                "policy_rate_hz",
                ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9,
                format!("= {}: sim_rate_hz ({}) must be a whole multiple of it", self.policy_rate_hz, self.sim_rate_hz),
            );
        }
        v.positive("max_episode_time", self.max_episode_time, "s");
        v.section("layout", |v| {
            v.positive("lane_width", self.layout.lane_width, "m");
            v.positive("right_turn_radius", self.layout.right_turn_radius, "m");
            v.positive("approach_length", self.layout.approach_length, "m");
            v.positive("exit_length", self.layout.exit_length, "m");
        });
        v.section("vehicle", |v| {
            v.positive("length", self.vehicle.length, "m");
            v.positive("width", self.vehicle.width, "m");
            v.check("width", self.vehicle.width < self.layout.lane_width, "must be narrower than layout.lane_width");
        });
        v.section("styles", |v| {
            v.nested("aggressive", &self.styles.aggressive);
            v.nested("moderate", &self.styles.moderate);
            v.nested("conservative", &self.styles.conservative);
        });
        v.section("behavior", |v| {
            let b = &self.behavior;
            v.positive("prediction_horizon", b.prediction_horizon, "s");
            v.non_negative("time_margin", b.time_margin, "s");
            v.non_negative("tie_window", b.tie_window, "s");
            v.non_negative("stop_margin", b.stop_margin, "m");
            v.non_negative("commit_buffer", b.commit_buffer, "m");
            v.positive("standstill_speed", b.standstill_speed, "m/s");
            v.positive("max_braking", b.max_braking, "m/s²");
        });
        v.section("tracker", |v| {
            let t = &self.tracker;
            v.nested("speed", &PidGainsRef(&t.speed));
            v.nested("lateral", &PidGainsRef(&t.lateral));
            v.positive("heading_gain", t.heading_gain, "1/s");
            v.non_negative("lookahead_time", t.lookahead_time, "s");
            v.in_range("max_heading_offset", t.max_heading_offset, 0.0, FRAC_PI_2, "rad");
            v.in_range("max_steering", t.max_steering, 0.0, FRAC_PI_2, "rad");
        });
        v.section("traffic", |v| {
            let t = &self.traffic;
            v.non_negative("arrival_rate", t.arrival_rate, "veh/s");
            v.in_range("initial_probability", t.initial_probability, 0.0, 1.0, "");
            let [near, far] = t.initial_distance_range;
            v.non_negative("initial_distance_range[0]", near, "m");
            v.check(
                "initial_distance_range",
                near <= far && far <= self.layout.approach_length,
                format!(
                    "= [{near}, {far}]: need 0 <= nearest <= farthest <= layout.approach_length ({})",
                    self.layout.approach_length
                ),
            );
            v.in_range("spawn_distance", t.spawn_distance, 0.0, self.layout.approach_length, "m");
            v.in_range("despawn_distance", t.despawn_distance, 0.0, self.layout.exit_length, "m");
            v.non_negative("spawn_speed_mean", t.spawn_speed_mean, "m/s");
            v.non_negative("spawn_speed_std", t.spawn_speed_std, "m/s");
            v.non_negative("min_spawn_gap", t.min_spawn_gap, "m");
            weights(v, "style_weights", &t.style_weights);
            weights(v, "intention_weights", &t.intention_weights);
            v.non_negative("warmup_time", t.warmup_time, "s");
            v.non_negative("av_clearance", t.av_clearance, "m");
        });
        v.section("av", |v| {
            let a = &self.av;
            v.in_range("start_distance", a.start_distance, 0.0, self.layout.approach_length, "m");
            v.non_negative("start_distance_std", a.start_distance_std, "m");
            v.non_negative("start_speed", a.start_speed, "m/s");
            check_target_speeds(v, &a.target_speeds);
            v.in_range("arrival_distance", a.arrival_distance, 0.0, self.layout.exit_length, "m");
            v.positive("max_acceleration", a.max_acceleration, "m/s²");
            v.nested("rule_based_idm", &a.rule_based_idm);
            v.check(
                "rule_based_idm.max_acceleration",
                a.rule_based_idm.max_acceleration <= a.max_acceleration,
                format!(
                    "= {}: must not exceed av.max_acceleration ({}) [m/s²], which limits every AV command",
                    a.rule_based_idm.max_acceleration, a.max_acceleration
                ),
            );
        });
        v.section("reward", |v| {
            let r = &self.reward;
            for (k, x) in [
                ("collision_reward", r.collision_reward),
                ("arrival_reward", r.arrival_reward),
                ("w_c", r.w_c),
                ("w_e", r.w_e),
                ("w_a", r.w_a),
                ("alpha", r.alpha),
            ] {
                v.check(k, x.is_finite(), format!("= {x}: must be finite"));
            }
            let [lo, hi] = r.efficiency_speed_range;
            v.check(
                "efficiency_speed_range",
                lo.is_finite() && hi.is_finite() && lo < hi,
                format!("= [{lo}, {hi}]: need slow < fast [m/s]"),
            );
            v.non_negative("lambda", r.lambda, "1/m");
            v.in_range("phi", r.phi, 0.0, FRAC_PI_2, "rad");
        });
        v.section("observation", |v| {
            v.positive_int("vehicles_count", self.observation.vehicles_count as u64);
            v.positive("range", self.observation.range, "m");
        });
        v.section("trajectory", |v| {
            v.positive_int("length", self.trajectory.length as u64);
            v.positive("sample_period", self.trajectory.sample_period, "s");
        });
    }
}

/// Checks a target-speed ladder under the key `target_speeds`: at least one speed, each finite
/// and >= 0, strictly ascending [m/s]. (The simulator's `av.target_speeds` and every node that
/// must repeat it.)
pub fn check_target_speeds(v: &mut Validator, speeds: &[f64]) {
    v.check("target_speeds", !speeds.is_empty(), "must list at least one speed");
    v.check(
        "target_speeds",
        speeds.iter().all(|s| s.is_finite() && *s >= 0.0) && speeds.windows(2).all(|w| w[0] < w[1]),
        format!("= {speeds:?}: must be finite, >= 0 and strictly ascending [m/s]"),
    );
}

//! Low-level control: a PID loop for speed and a cascaded lateral/heading loop that keeps a
//! vehicle on its route (after highway-env's controller, plus curvature feed-forward and
//! optional I/D terms). One implementation serves every HV and the AV.

use crate::geometry::wrap_angle;
use crate::kinematics::{Control, steering_for_yaw_rate};
use crate::layout::Route;
use serde::{Deserialize, Serialize};

/// Gains of one PID loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain [output/error].
    pub kp: f64,
    /// Integral gain [output/(error·s)].
    pub ki: f64,
    /// Derivative gain [output·s/error].
    pub kd: f64,
    /// Bound on the magnitude of the integral term's contribution [output units].
    pub integral_limit: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self { kp: 1.0, ki: 0.0, kd: 0.0, integral_limit: 1.0 }
    }
}

/// A PID loop with a clamped integrator (anti wind-up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    pub gains: PidGains,
    integral: f64,
    previous_error: Option<f64>,
}

impl Pid {
    pub fn new(gains: PidGains) -> Self {
        Self { gains, integral: 0.0, previous_error: None }
    }

    /// Output for `error` after `dt` [s].
    pub fn update(&mut self, error: f64, dt: f64) -> f64 {
        let g = self.gains;
        if g.ki != 0.0 {
            let limit = g.integral_limit / g.ki.abs();
            self.integral = (self.integral + error * dt).clamp(-limit, limit);
        }
        let derivative = match self.previous_error {
            Some(prev) if dt > 0.0 => (error - prev) / dt,
            _ => 0.0,
        };
        self.previous_error = Some(error);
        g.kp * error + g.ki * self.integral + g.kd * derivative
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.previous_error = None;
    }
}

/// Route-tracking controller settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Speed loop: acceleration [m/s²] per speed error [m/s].
    pub speed: PidGains,
    /// Lateral loop: lateral speed command [m/s] per lateral error [m].
    pub lateral: PidGains,
    /// Heading loop gain: heading rate [rad/s] per heading error [rad].
    pub heading_gain: f64,
    /// How far ahead along the route the reference heading is taken, as time at the current speed [s].
    pub lookahead_time: f64,
    /// Largest heading offset the lateral loop may ask for [rad].
    pub max_heading_offset: f64,
    /// Steering limit [rad].
    pub max_steering: f64,
}

impl Default for TrackerConfig {
    /// highway-env's time constants for speed (0.6 s) and heading (0.2 s), steering within
    /// ±π/3; the lateral loop is faster (0.4 s, not 0.6 s) and the reference heading is taken
    /// at the vehicle (no 0.1 s pursuit): with curvature and slip feed-forward this measured
    /// the smallest worst-case error over all twelve routes at 4.5 and 9 m/s (0.19 m, against
    /// 0.33 m with highway-env's values).
    fn default() -> Self {
        Self {
            speed: PidGains { kp: 1.0 / 0.6, ki: 0.0, kd: 0.0, integral_limit: 1.0 },
            lateral: PidGains { kp: 1.0 / 0.4, ki: 0.0, kd: 0.0, integral_limit: 1.0 },
            heading_gain: 1.0 / 0.2,
            lookahead_time: 0.0,
            max_heading_offset: std::f64::consts::FRAC_PI_4,
            max_steering: std::f64::consts::FRAC_PI_3,
        }
    }
}

/// Where a vehicle is relative to its route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingState {
    /// Arc length along the route [m].
    pub s: f64,
    /// Signed lateral offset, positive left [m].
    pub lateral: f64,
    /// Heading [rad].
    pub heading: f64,
    /// Speed [m/s].
    pub speed: f64,
    /// Vehicle length [m].
    pub length: f64,
}

/// Turns a target speed (or a commanded acceleration) into acceleration and steering along a route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteTracker {
    config: TrackerConfig,
    speed_pid: Pid,
    lateral_pid: Pid,
}

impl RouteTracker {
    pub fn new(config: TrackerConfig) -> Self {
        Self { config, speed_pid: Pid::new(config.speed), lateral_pid: Pid::new(config.lateral) }
    }

    /// Acceleration [m/s²] towards `target_speed` [m/s].
    pub fn acceleration(&mut self, target_speed: f64, speed: f64, dt: f64) -> f64 {
        self.speed_pid.update(target_speed - speed, dt)
    }

    /// Steering [rad] that brings the vehicle back onto and along `route`.
    pub fn steering(&mut self, route: &Route, st: &TrackingState, dt: f64) -> f64 {
        let c = &self.config;
        let speed = st.speed.max(1.0);
        let ahead = route.pose(st.s + st.speed * c.lookahead_time);
        let lateral_speed = -self.lateral_pid.update(st.lateral, dt);
        let offset = (lateral_speed / speed).clamp(-1.0, 1.0).asin().clamp(-c.max_heading_offset, c.max_heading_offset);
        // The body points β inside the velocity on a curve (sin β = κ·L/2 in steady state):
        // aim the heading so that the velocity, not the body, follows the route.
        let slip = (ahead.curvature * 0.5 * st.length).clamp(-1.0, 1.0).asin();
        let heading_ref = ahead.heading + offset - slip;
        // Feed-forward the route's curvature so arcs need no steady-state error.
        let yaw_rate = st.speed * ahead.curvature + c.heading_gain * wrap_angle(heading_ref - st.heading);
        let steering = steering_for_yaw_rate(yaw_rate, speed, st.length).unwrap_or(c.max_steering * yaw_rate.signum());
        steering.clamp(-c.max_steering, c.max_steering)
    }

    /// Full control towards a target speed.
    pub fn control(&mut self, route: &Route, st: &TrackingState, target_speed: f64, dt: f64) -> Control {
        Control { acceleration: self.acceleration(target_speed, st.speed, dt), steering: self.steering(route, st, dt) }
    }

    pub fn reset(&mut self) {
        self.speed_pid.reset();
        self.lateral_pid.reset();
    }
}

/// The AV's high-level decision (paper §V-A). Discriminants match `socialdrive_msgs/HighLevelAction`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HighLevelAction {
    SlowDown = 0,
    Cruise = 1,
    SpeedUp = 2,
}

impl HighLevelAction {
    pub const ALL: [HighLevelAction; 3] =
        [HighLevelAction::SlowDown, HighLevelAction::Cruise, HighLevelAction::SpeedUp];

    pub fn from_index(i: usize) -> Option<HighLevelAction> {
        Self::ALL.get(i).copied()
    }
}

/// The target speed the high-level actions set: it steps one entry down or up the ladder
/// `speeds` per decision (as highway-env's discrete meta-actions) and stays there. The planner
/// and the trainer (replaying an episode's actions) both keep one, so the policy can be told
/// where it stands.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedLadder {
    speeds: Vec<f64>,
    index: usize,
}

impl SpeedLadder {
    /// `speeds` ascending [m/s]; the initial target is the entry nearest `speed` [m/s].
    pub fn new(speeds: Vec<f64>, speed: f64) -> Self {
        let index = nearest_index(&speeds, speed);
        Self { speeds, index }
    }

    pub fn apply(&mut self, action: HighLevelAction) {
        let last = self.speeds.len().saturating_sub(1);
        self.index = match action {
            HighLevelAction::SlowDown => self.index.saturating_sub(1),
            HighLevelAction::Cruise => self.index,
            HighLevelAction::SpeedUp => (self.index + 1).min(last),
        };
    }

    /// Current target speed [m/s].
    pub fn target_speed(&self) -> f64 {
        self.speeds.get(self.index).copied().unwrap_or(0.0)
    }
}

/// Maps high-level actions to a target speed through a [`SpeedLadder`], then the route tracker
/// holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct AvController {
    pub ladder: SpeedLadder,
    pub tracker: RouteTracker,
}

impl AvController {
    /// `target_speeds` ascending [m/s]; the initial target is the entry nearest `speed`.
    pub fn new(target_speeds: Vec<f64>, tracker: TrackerConfig, speed: f64) -> Self {
        Self { ladder: SpeedLadder::new(target_speeds, speed), tracker: RouteTracker::new(tracker) }
    }

    pub fn apply(&mut self, action: HighLevelAction) {
        self.ladder.apply(action);
    }

    /// Current target speed [m/s].
    pub fn target_speed(&self) -> f64 {
        self.ladder.target_speed()
    }

    pub fn control(&mut self, route: &Route, st: &TrackingState, dt: f64) -> Control {
        let target = self.target_speed();
        self.tracker.control(route, st, target, dt)
    }
}

fn nearest_index(values: &[f64], x: f64) -> usize {
    values.iter().enumerate().min_by(|a, b| (a.1 - x).abs().total_cmp(&(b.1 - x).abs())).map_or(0, |(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::unit;
    use crate::kinematics::KinematicState;
    use crate::layout::{Arm, Layout, LayoutConfig, Turn, route_id};

    /// Drives a vehicle along `route` at `target` speed from a lateral offset; returns the
    /// largest |lateral error| after `settle` metres and the final speed.
    fn drive(route: &Route, target: f64, start_offset: f64, settle: f64) -> (f64, f64) {
        let dt = 1.0 / 15.0;
        let length = 5.0;
        let pose = route.pose(20.0);
        let left = unit(pose.heading + std::f64::consts::FRAC_PI_2);
        let mut st =
            KinematicState { position: pose.position + left * start_offset, heading: pose.heading, speed: target };
        let mut tracker = RouteTracker::new(TrackerConfig::default());
        let mut s = 20.0;
        let mut worst: f64 = 0.0;
        while s < route.exit_start + 30.0 {
            let p = route.project(st.position, s);
            s = p.s;
            if s > 20.0 + settle {
                worst = worst.max(p.lateral.abs());
            }
            let ts = TrackingState { s, lateral: p.lateral, heading: st.heading, speed: st.speed, length };
            let c = tracker.control(route, &ts, target, dt);
            st.step(c, length, dt);
        }
        (worst, st.speed)
    }

    /// The README's "worst route-tracking error" is printed and held here (`cargo test -p
    /// socialdrive_sim control -- --nocapture`): 0.19 m, under the 0.3 m asked for.
    #[test]
    fn tracks_every_route_within_20_cm_at_the_default_speeds() {
        let layout = Layout::new(LayoutConfig::default());
        let mut overall: f64 = 0.0;
        for route in &layout.routes {
            for target in [4.5, 9.0] {
                let (worst, v) = drive(route, target, 0.0, 0.0);
                assert!(worst < 0.2, "route {} at {target} m/s: {worst:.3} m off", route.id);
                assert!((v - target).abs() < 0.05);
                overall = overall.max(worst);
            }
        }
        println!("worst route-tracking error, all 12 routes at 4.5 and 9 m/s: {overall:.3} m");
        assert_eq!(format!("{overall:.2}"), "0.19", "the README states 0.19 m: change both together");
    }

    #[test]
    fn recovers_from_a_one_metre_offset() {
        let layout = Layout::new(LayoutConfig::default());
        let route = layout.route(route_id(Arm::South, Turn::Left));
        let (worst, _) = drive(route, 9.0, 1.0, 20.0);
        assert!(worst < 0.3, "{worst}");
    }

    #[test]
    fn pid_integral_removes_a_constant_disturbance() {
        let mut pid = Pid::new(PidGains { kp: 1.0, ki: 0.5, kd: 0.0, integral_limit: 10.0 });
        let mut v = 0.0;
        for _ in 0..2000 {
            let a = pid.update(5.0 - v, 0.01) - 1.0; // constant drag of 1 m/s²
            v += a * 0.01;
        }
        assert!((v - 5.0).abs() < 0.01, "{v}");
        let mut p_only = Pid::new(PidGains { kp: 1.0, ..Default::default() });
        let mut w = 0.0;
        for _ in 0..2000 {
            w += (p_only.update(5.0 - w, 0.01) - 1.0) * 0.01;
        }
        assert!((w - 4.0).abs() < 0.01, "P alone leaves the offset: {w}");
    }

    #[test]
    fn actions_step_along_the_speed_ladder() {
        let mut c = AvController::new(vec![0.0, 4.5, 9.0], TrackerConfig::default(), 8.0);
        assert_eq!(c.target_speed(), 9.0);
        c.apply(HighLevelAction::SpeedUp);
        assert_eq!(c.target_speed(), 9.0);
        c.apply(HighLevelAction::SlowDown);
        c.apply(HighLevelAction::Cruise);
        assert_eq!(c.target_speed(), 4.5);
        c.apply(HighLevelAction::SlowDown);
        c.apply(HighLevelAction::SlowDown);
        assert_eq!(c.target_speed(), 0.0);
    }
}

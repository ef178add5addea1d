//! The per-scenario measures of `socialdrive score`, as pure functions of recorded bodies and
//! speeds: who was at fault in a collision, time to collision, comfort, progress, and the
//! scenario score. The thresholds follow nuPlan's closed-loop metrics (see [`ScoreConfig`]).

use serde::Serialize;
use socialdrive_msgs::msg::VehicleState;
use socialdrive_sim::geometry::{OrientedBox, Vec2, unit};

/// What `socialdrive score` measures against, with nuPlan's figures where it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreConfig {
    /// Below this speed a vehicle counts as standing (nuPlan's collision classification) [m/s].
    pub stopped_speed: f64,
    /// An HV whose centre is seen from the AV's centre at more than this angle from the AV's
    /// heading is behind it (nuPlan's `is_agent_behind`) [deg].
    pub behind_angle_deg: f64,
    /// Time to collision: how far ahead bodies are moved at constant velocity [s].
    pub ttc_horizon: f64,
    /// Time to collision: the step of that look-ahead [s].
    pub ttc_step: f64,
    /// A time to collision below this is unsafe (nuPlan's `least_min_ttc`) [s].
    pub ttc_bound: f64,
    /// Longitudinal acceleration limits, lowest and highest (nuPlan's comfort) [m/s²].
    pub lon_accel_limits: (f64, f64),
    /// Largest absolute longitudinal jerk (nuPlan's comfort) [m/s³].
    pub max_abs_lon_jerk: f64,
    /// Progress below this counts as this much in the progress ratio, for the AV and the
    /// logged AV alike (nuPlan's `score_progress_threshold`) [m].
    pub progress_floor: f64,
    /// A progress ratio at or below this is no progress: the scenario scores 0 (nuPlan's
    /// `min_progress_threshold`) [-].
    pub min_progress_ratio: f64,
    /// Weights of the progress ratio, the time-to-collision bound and comfort in the weighted
    /// mean (nuPlan's 5, 5, 2; it has no speed limit here) [-].
    pub weights: Weights,
    /// Log replay: an HV further than this from where the log has it flags the scenario [m].
    pub divergence_tolerance: f64,
}

/// Weights of the weighted mean in the scenario score [-].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Weights {
    pub progress: f64,
    pub ttc: f64,
    pub comfort: f64,
}

impl Default for ScoreConfig {
    fn default() -> Self {
        Self {
            stopped_speed: 0.05,
            behind_angle_deg: 150.0,
            ttc_horizon: 3.0,
            ttc_step: 0.1,
            ttc_bound: 0.95,
            lon_accel_limits: (-4.05, 2.40),
            max_abs_lon_jerk: 4.13,
            progress_floor: 2.0,
            min_progress_ratio: 0.2,
            weights: Weights { progress: 5.0, ttc: 5.0, comfort: 2.0 },
            divergence_tolerance: 0.01,
        }
    }
}

/// One vehicle at one instant, as a `VehicleState` has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    pub id: u32,
    pub position: Vec2,
    pub velocity: Vec2,
    pub heading: f64,
    /// Longitudinal speed (signed) [m/s].
    pub speed: f64,
    pub length: f64,
    pub width: f64,
}

impl Body {
    pub fn from_state(v: &VehicleState) -> Self {
        Self {
            id: v.id,
            position: Vec2::new(v.x, v.y),
            velocity: Vec2::new(v.vx, v.vy),
            heading: v.heading,
            speed: v.speed,
            length: v.length,
            width: v.width,
        }
    }

    /// Where it is `t` seconds on at constant velocity.
    pub fn moved(&self, t: f64) -> Self {
        Self { position: self.position + self.velocity * t, ..*self }
    }

    pub fn body(&self) -> OrientedBox {
        OrientedBox::new(self.position, self.heading, self.length, self.width)
    }

    fn is_finite(&self) -> bool {
        self.position.x.is_finite() && self.position.y.is_finite() && self.velocity.x.is_finite()
    }
}

/// How an AV–HV collision happened, nuPlan's classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    /// The AV stood: not its fault.
    StoppedAv,
    /// The HV stood and the AV drove into it: the AV's fault.
    StoppedHv,
    /// Both moved and the HV came from behind the AV (ran into it): not the AV's fault.
    Rear,
    /// Both moved and the AV's front bumper touched the HV: the AV's fault.
    Front,
    /// Both moved and they touched side on: the AV's fault here, since at an unsignalized
    /// crossing the AV's body is in the crossing lanes (nuPlan's "ego in multiple lanes").
    Lateral,
}

impl CollisionKind {
    pub fn av_at_fault(self) -> bool {
        matches!(self, CollisionKind::StoppedHv | CollisionKind::Front | CollisionKind::Lateral)
    }
}

/// Whether `other`'s centre lies behind `av`: seen from the AV's centre, more than
/// `behind_angle_deg` from its heading.
pub fn is_behind(av: &Body, other: &Body, behind_angle_deg: f64) -> bool {
    let d = other.position - av.position;
    let n = d.norm();
    n > 0.0 && d.dot(&unit(av.heading)) / n < behind_angle_deg.to_radians().cos()
}

/// nuPlan's classification of a collision between `av` and `hv` at the instant of contact,
/// checked in this order: the AV standing, the HV standing, the HV behind, the AV's front
/// bumper on the HV, else side on.
pub fn classify_collision(av: &Body, hv: &Body, config: &ScoreConfig) -> CollisionKind {
    if av.speed.abs() < config.stopped_speed {
        CollisionKind::StoppedAv
    } else if hv.speed.abs() < config.stopped_speed {
        CollisionKind::StoppedHv
    } else if is_behind(av, hv, config.behind_angle_deg) {
        CollisionKind::Rear
    } else if front_bumper_touches(av, hv) {
        CollisionKind::Front
    } else {
        CollisionKind::Lateral
    }
}

/// Whether the AV's front edge meets the HV's box (the edge as a box 1 cm deep).
fn front_bumper_touches(av: &Body, hv: &Body) -> bool {
    const DEPTH: f64 = 0.01;
    let axis = unit(av.heading);
    let bumper = OrientedBox::new(av.position + axis * (av.length - DEPTH) * 0.5, av.heading, DEPTH, av.width);
    bumper.overlaps(&hv.body())
}

/// The AV and the HV it hit, as they were at contact. A recording holds no states of the
/// sub-step that ended the episode, so the last states are moved on by `dt` at constant
/// velocity; the HV whose box then overlaps the AV's is the one hit (the nearest when several
/// do, or when none does because the extrapolation misses the contact).
pub fn collision_partner(av: &Body, hvs: &[Body], dt: f64) -> Option<(Body, Body)> {
    let av_at = av.moved(dt);
    let distance = |h: &Body| (h.moved(dt).position - av_at.position).norm();
    let nearest = |candidates: &mut dyn Iterator<Item = &Body>| {
        candidates.filter(|h| h.is_finite()).min_by(|a, b| distance(a).total_cmp(&distance(b))).copied()
    };
    let overlapping = nearest(&mut hvs.iter().filter(|h| h.moved(dt).body().overlaps(&av_at.body())));
    let hv = overlapping.or_else(|| nearest(&mut hvs.iter()))?;
    Some((av_at, hv.moved(dt)))
}

/// Time to collision at one instant: the first time on the look-ahead grid at which the AV's
/// box, moved at constant velocity, overlaps an HV's box so moved; `None` when none does
/// within the horizon or the AV stands. HVs behind the AV are left out (a collision with one
/// would not be the AV's fault), as nuPlan does.
pub fn time_to_collision(av: &Body, hvs: &[Body], config: &ScoreConfig) -> Option<f64> {
    if av.speed.abs() < config.stopped_speed {
        return None;
    }
    let ahead: Vec<&Body> =
        hvs.iter().filter(|h| h.is_finite() && !is_behind(av, h, config.behind_angle_deg)).collect();
    let steps = (config.ttc_horizon / config.ttc_step).round() as usize;
    (0..=steps).map(|i| i as f64 * config.ttc_step).find(|&t| {
        let a = av.moved(t).body();
        ahead.iter().any(|h| h.moved(t).body().overlaps(&a))
    })
}

/// The AV's longitudinal acceleration and jerk from its speed at every sub-step `dt` apart:
/// first and second finite differences.
pub fn longitudinal_profile(speeds: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let accel: Vec<f64> = speeds.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    let jerk: Vec<f64> = accel.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    (accel, jerk)
}

/// Comfort of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comfort {
    /// Lowest longitudinal acceleration (hardest braking) [m/s²].
    pub min_lon_accel: f64,
    /// Highest longitudinal acceleration [m/s²].
    pub max_lon_accel: f64,
    /// Largest absolute longitudinal jerk [m/s³].
    pub max_abs_lon_jerk: f64,
    /// All three within the limits.
    pub comfortable: bool,
}

impl Comfort {
    /// From the AV's speeds `dt` apart (0 for what too few speeds cannot show).
    pub fn of(speeds: &[f64], dt: f64, config: &ScoreConfig) -> Self {
        let (accel, jerk) = longitudinal_profile(speeds, dt);
        let min_lon_accel = accel.iter().copied().fold(0.0, f64::min);
        let max_lon_accel = accel.iter().copied().fold(0.0, f64::max);
        let max_abs_lon_jerk = jerk.iter().map(|j| j.abs()).fold(0.0, f64::max);
        let (lo, hi) = config.lon_accel_limits;
        let comfortable = min_lon_accel >= lo && max_lon_accel <= hi && max_abs_lon_jerk <= config.max_abs_lon_jerk;
        Self { min_lon_accel, max_lon_accel, max_abs_lon_jerk, comfortable }
    }
}

/// Time spent with a time to collision below the bound: `dt` per instant below it [s].
pub fn time_below_bound(ttcs: &[Option<f64>], bound: f64, dt: f64) -> f64 {
    ttcs.iter().filter(|t| t.is_some_and(|t| t < bound)).count() as f64 * dt
}

/// The AV's progress over the logged AV's, each at least `floor` [m], capped at 1 (nuPlan's
/// `ego_progress_along_expert_route`).
pub fn progress_ratio(progress: f64, logged: f64, floor: f64) -> f64 {
    (progress.max(floor) / logged.max(floor)).min(1.0)
}

/// What the scenario score is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreParts {
    pub at_fault_collision: bool,
    pub progress_ratio: f64,
    /// No instant below the time-to-collision bound.
    pub ttc_within_bound: bool,
    pub comfortable: bool,
}

/// The scenario score, nuPlan's shape: `[no at-fault collision] × [progress ratio > min] ×
/// (w_p·ratio + w_t·[TTC within bound] + w_c·[comfortable]) / (w_p + w_t + w_c)`, in [0, 1].
pub fn scenario_score(parts: &ScoreParts, config: &ScoreConfig) -> f64 {
    let multiplier = f64::from(u8::from(!parts.at_fault_collision && parts.progress_ratio > config.min_progress_ratio));
    let w = config.weights;
    let weighted = (w.progress * parts.progress_ratio
        + w.ttc * f64::from(u8::from(parts.ttc_within_bound))
        + w.comfort * f64::from(u8::from(parts.comfortable)))
        / (w.progress + w.ttc + w.comfort);
    multiplier * weighted
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4.5 m × 1.8 m car at (x, y) heading `heading` [rad] at `speed` along it.
    fn car(id: u32, x: f64, y: f64, heading: f64, speed: f64) -> Body {
        Body { id, position: Vec2::new(x, y), velocity: unit(heading) * speed, heading, speed, length: 4.5, width: 1.8 }
    }

    #[test]
    fn an_hv_running_into_a_standing_av_from_behind_is_not_the_avs_fault() {
        let c = ScoreConfig::default();
        let av = car(0, 0.0, 0.0, 0.0, 0.0);
        let hv = car(1, -4.4, 0.0, 0.0, 5.0);
        assert_eq!(classify_collision(&av, &hv, &c), CollisionKind::StoppedAv);
        assert!(!CollisionKind::StoppedAv.av_at_fault());
    }

    #[test]
    fn an_hv_running_into_a_slower_moving_av_from_behind_is_not_the_avs_fault() {
        let c = ScoreConfig::default();
        let av = car(0, 0.0, 0.0, 0.0, 2.0);
        let hv = car(1, -4.4, 0.1, 0.0, 8.0);
        assert_eq!(classify_collision(&av, &hv, &c), CollisionKind::Rear);
        assert!(!CollisionKind::Rear.av_at_fault());
    }

    #[test]
    fn the_av_running_into_a_standing_or_slower_hv_ahead_is_its_fault() {
        let c = ScoreConfig::default();
        let av = car(0, 0.0, 0.0, 0.0, 8.0);
        let standing = car(1, 4.4, 0.0, 0.0, 0.0);
        assert_eq!(classify_collision(&av, &standing, &c), CollisionKind::StoppedHv);
        let slower = car(1, 4.4, 0.0, 0.0, 2.0);
        assert_eq!(classify_collision(&av, &slower, &c), CollisionKind::Front);
        assert!(CollisionKind::StoppedHv.av_at_fault() && CollisionKind::Front.av_at_fault());
    }

    #[test]
    fn a_crossing_hv_hit_by_the_avs_front_or_hitting_its_side() {
        let c = ScoreConfig::default();
        let av = car(0, 0.0, 0.0, 0.0, 6.0);
        // An HV going north, just in front of the AV's bumper: the AV drove into its side.
        let across_the_front = car(1, 3.0, 0.0, std::f64::consts::FRAC_PI_2, 6.0);
        assert_eq!(classify_collision(&av, &across_the_front, &c), CollisionKind::Front);
        // An HV going north whose front touches the AV's flank behind the bumper.
        let into_the_flank = car(1, -0.5, -3.0, std::f64::consts::FRAC_PI_2, 6.0);
        assert_eq!(classify_collision(&av, &into_the_flank, &c), CollisionKind::Lateral);
        assert!(CollisionKind::Lateral.av_at_fault());
    }

    #[test]
    fn the_partner_is_found_one_sub_step_on_and_the_nearest_stands_in_when_none_overlaps() {
        let dt = 1.0 / 15.0;
        let av = car(0, 0.0, 0.0, 0.0, 6.0);
        // 4.6 m apart: no overlap now; the follower closes 0.4 m in a sub-step and touches.
        let follower = car(7, -4.6, 0.0, 0.0, 12.0);
        let far = car(8, 30.0, 0.0, std::f64::consts::PI, 5.0);
        let (a, h) = collision_partner(&av, &[far, follower], dt).unwrap();
        assert_eq!(h.id, 7);
        assert!((a.position.x - 0.4).abs() < 1e-12 && (h.position.x - (-4.6 + 0.8)).abs() < 1e-12);
        let (_, h) = collision_partner(&av, &[far, car(9, -10.0, 0.0, 0.0, 0.0)], dt).unwrap();
        assert_eq!(h.id, 9, "nearest");
        assert!(collision_partner(&av, &[], dt).is_none());
    }

    #[test]
    fn time_to_collision_of_two_cars_closing_head_on() {
        let c = ScoreConfig::default();
        // Centres 20 m apart closing at 10 m/s: the boxes touch when the gap is 4.5 m, after
        // 1.55 s; the 0.1 s grid finds 1.6 s.
        let av = car(0, 0.0, 0.0, 0.0, 5.0);
        let hv = car(1, 20.0, 0.0, std::f64::consts::PI, 5.0);
        let ttc = time_to_collision(&av, &[hv], &c).unwrap();
        assert!((ttc - 1.6).abs() < 1e-9, "{ttc}");
        let standing_av = car(0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(time_to_collision(&standing_av, &[hv], &c), None, "a standing AV has none");
        let behind = car(1, -6.0, 0.0, 0.0, 15.0);
        assert_eq!(time_to_collision(&av, &[behind], &c), None, "a follower is left out");
        let far = car(1, 80.0, 0.0, std::f64::consts::PI, 5.0);
        assert_eq!(time_to_collision(&av, &[far], &c), None, "beyond the horizon");
        assert_eq!(time_below_bound(&[Some(1.6), Some(0.9), None, Some(0.2)], 0.95, 0.5), 1.0);
    }

    #[test]
    fn comfort_of_a_constructed_speed_profile_equals_the_hand_computed_figures() {
        let c = ScoreConfig::default();
        let dt = 0.1;
        // Accelerations 1, 1, 3, -5 m/s²; jerks 0, 20, -80 m/s³.
        let speeds = [0.0, 0.1, 0.2, 0.5, 0.0];
        let (a, j) = longitudinal_profile(&speeds, dt);
        let close = |x: &[f64], y: &[f64]| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-9);
        assert!(close(&a, &[1.0, 1.0, 3.0, -5.0]), "{a:?}");
        assert!(close(&j, &[0.0, 20.0, -80.0]), "{j:?}");
        let comfort = Comfort::of(&speeds, dt, &c);
        assert!((comfort.min_lon_accel + 5.0).abs() < 1e-9);
        assert!((comfort.max_lon_accel - 3.0).abs() < 1e-9);
        assert!((comfort.max_abs_lon_jerk - 80.0).abs() < 1e-9);
        assert!(!comfort.comfortable);
        // 1 m/s² then 2 m/s²: jerk 1 m/s³ at 1 s steps; all within the limits.
        let gentle = Comfort::of(&[0.0, 1.0, 3.0], 1.0, &c);
        assert_eq!((gentle.max_lon_accel, gentle.max_abs_lon_jerk, gentle.comfortable), (2.0, 1.0, true));
        // 2.5 m/s² is over nuPlan's 2.40.
        assert!(!Comfort::of(&[0.0, 2.5], 1.0, &c).comfortable);
    }

    #[test]
    fn progress_ratio_has_a_floor_and_a_cap() {
        assert_eq!(progress_ratio(10.0, 40.0, 2.0), 0.25);
        assert_eq!(progress_ratio(50.0, 40.0, 2.0), 1.0);
        assert_eq!(progress_ratio(0.0, 1.0, 2.0), 1.0, "both under the floor");
        assert_eq!(progress_ratio(0.5, 40.0, 2.0), 0.05);
    }

    #[test]
    fn the_score_is_zero_for_an_at_fault_collision_or_no_progress_and_a_weighted_mean_else() {
        let c = ScoreConfig::default();
        let parts =
            ScoreParts { at_fault_collision: false, progress_ratio: 0.5, ttc_within_bound: true, comfortable: false };
        assert!((scenario_score(&parts, &c) - (5.0 * 0.5 + 5.0) / 12.0).abs() < 1e-12);
        assert_eq!(scenario_score(&ScoreParts { at_fault_collision: true, ..parts }, &c), 0.0);
        assert_eq!(scenario_score(&ScoreParts { progress_ratio: 0.2, ..parts }, &c), 0.0);
        let perfect =
            ScoreParts { at_fault_collision: false, progress_ratio: 1.0, ttc_within_bound: true, comfortable: true };
        assert_eq!(scenario_score(&perfect, &c), 1.0);
    }
}

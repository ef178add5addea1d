//! A dense near-miss penalty for the learner (reward shaping, not part of R_global): at each
//! decision, the closest approach between the AV and each observed HV over the next
//! `horizon` seconds if both kept their velocities (constant-velocity closest point of
//! approach, as collision-risk measures such as TTC and the same group's MAPPO-PIS headway
//! cost use). A crash is rare and seconds after the decision that caused it; a predicted near
//! miss follows the action within a decision or two, so the learner sees which states call
//! for slowing. Computed by the trainer from the bag's states, so R_E, R_C and R_global stay
//! the simulator's, reported as before.

use serde::{Deserialize, Serialize};
use socialdrive_msgs::msg::{VehicleState, VehicleStateArray};
use socialdrive_params::{Validate, Validator};
// The same prediction as the policy input's interaction features.
use socialdrive_planner::policy::input::closest_approach;

/// The near-miss penalty's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapingConfig {
    /// Penalty per decision at the worst risk (0: none) [reward units].
    pub near_miss_penalty: f64,
    /// How far ahead the closest approach is predicted [s].
    pub near_miss_horizon: f64,
    /// Closest approaches below this count, linearly worse towards 0 m [m].
    pub near_miss_distance: f64,
}

impl Default for ShapingConfig {
    fn default() -> Self {
        Self { near_miss_penalty: 0.0, near_miss_horizon: 2.0, near_miss_distance: 4.0 }
    }
}

impl Validate for ShapingConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("near_miss_penalty", self.near_miss_penalty, "reward units");
        v.positive("near_miss_horizon", self.near_miss_horizon, "s");
        v.positive("near_miss_distance", self.near_miss_distance, "m");
    }
}

impl ShapingConfig {
    /// The risk of `states` in [0, 1]: the largest 1 − d/`near_miss_distance` over the HVs'
    /// closest approaches d to the AV (0 without an AV or a near miss; non-finite vehicles
    /// are skipped).
    pub fn risk(&self, states: &VehicleStateArray) -> f64 {
        let finite = |v: &VehicleState| [v.x, v.y, v.vx, v.vy].iter().all(|x| x.is_finite());
        let Some(av) = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV && finite(v)) else {
            return 0.0;
        };
        states
            .vehicles
            .iter()
            .filter(|v| v.role == VehicleState::ROLE_HV && finite(v))
            .map(|v| {
                let (_, d) =
                    closest_approach([v.x - av.x, v.y - av.y], [v.vx - av.vx, v.vy - av.vy], self.near_miss_horizon);
                (1.0 - d / self.near_miss_distance).max(0.0)
            })
            .fold(0.0, f64::max)
    }

    /// The shaping reward for `states` (≤ 0) [reward units].
    pub fn penalty(&self, states: &VehicleStateArray) -> f64 {
        if self.near_miss_penalty == 0.0 { 0.0 } else { -self.near_miss_penalty * self.risk(states) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle(role: u8, x: f64, y: f64, vx: f64, vy: f64) -> VehicleState {
        VehicleState { role, x, y, vx, vy, ..Default::default() }
    }

    #[test]
    fn closest_approach_by_hand() {
        let d = |p, v, h| closest_approach(p, v, h).1;
        // Head-on, 20 m apart at a closing 10 m/s: they meet after 2 s.
        assert!(d([20.0, 0.0], [-10.0, 0.0], 3.0) < 1e-12);
        assert_eq!(closest_approach([20.0, 0.0], [-10.0, 0.0], 3.0).0, 2.0);
        // Within a 1 s horizon they only get to 10 m.
        assert!((d([20.0, 0.0], [-10.0, 0.0], 1.0) - 10.0).abs() < 1e-12);
        // Moving apart: now is the closest.
        assert!((d([5.0, 0.0], [1.0, 0.0], 3.0) - 5.0).abs() < 1e-12);
        // Crossing paths: 3 m off at the closest.
        assert!((d([-10.0, 3.0], [10.0, 0.0], 3.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_risk_is_the_worst_hv_and_zero_without_a_near_miss() {
        let c = ShapingConfig { near_miss_penalty: 2.0, ..Default::default() };
        let av = vehicle(VehicleState::ROLE_AV, 0.0, 0.0, 0.0, 9.0);
        // An HV crossing 1 m in front of where the AV will be (risk 1 − 1/4), one far away.
        let near = vehicle(VehicleState::ROLE_HV, -9.0, 10.0, 9.0, 0.0);
        let far = vehicle(VehicleState::ROLE_HV, 60.0, 60.0, 0.0, 0.0);
        let s = VehicleStateArray { vehicles: vec![av.clone(), near, far.clone()], ..Default::default() };
        let r = c.risk(&s);
        assert!(r > 0.5 && r <= 1.0, "{r}");
        assert!((c.penalty(&s) + 2.0 * r).abs() < 1e-12);
        let calm = VehicleStateArray { vehicles: vec![av, far], ..Default::default() };
        assert_eq!(c.risk(&calm), 0.0);
        assert_eq!(ShapingConfig::default().penalty(&s), 0.0, "off by default");
    }
}

//! The paper's reward (§V-D): R_E = w_c·r_c + w_e·r_e + w_a·r_a for the AV,
//! R_C = α·Σ_j exp(−λ·d_j)·(w_c·r_c^j + w_e·r_e^j) over the observed HVs j at distance d_j,
//! R_global = cos φ·R_E + sin φ·R_C. Every term is reported on its own.

use serde::{Deserialize, Serialize};

/// Reward weights and shapes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Value of r_c (and r_c^j) in a step with a collision [-]. Chosen: −200, the collision
    /// weight of the same group's public MAPPO-PIS code for a task on our time scale (5 Hz
    /// decisions, 20 s episodes: collision 200 against a per-step speed reward in [0, 1]).
    /// The earlier −25 (highway-env's −5 scaled to 5 Hz) paid for crashing: scored by
    /// `socialdrive reward-audit` on 500 validation seeds, always-SPEED_UP (~30 % collisions)
    /// out-earned the rule-based AV (no collisions) in R_global at every φ ≤ π/4; at −200 the
    /// rule-based AV earns more at every φ of the sweep (docs/results/reward_audit.json).
    pub collision_reward: f64,
    /// Value of r_a in the step the AV arrives [-].
    pub arrival_reward: f64,
    /// Speeds mapped linearly onto r_e ∈ [0, 1] (clipped): [slow, fast] [m/s].
    pub efficiency_speed_range: [f64; 2],
    /// Weight of the collision term w_c [-].
    pub w_c: f64,
    /// Weight of the efficiency term w_e [-].
    pub w_e: f64,
    /// Weight of the arrival term w_a [-].
    pub w_a: f64,
    /// Coefficient α of the coordination benefit [-].
    pub alpha: f64,
    /// Distance decay λ of the coordination benefit [1/m].
    pub lambda: f64,
    /// Coordination tendency φ ∈ [0, π/2] [rad].
    pub phi: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            collision_reward: -200.0,
            arrival_reward: 1.0,
            efficiency_speed_range: [7.0, 9.0],
            w_c: 1.0,
            w_e: 1.0,
            w_a: 1.0,
            alpha: 1.0,
            lambda: 0.1,
            phi: 0.0,
        }
    }
}

/// One observed HV's part in R_C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HvSample {
    /// Distance to the AV [m].
    pub distance: f64,
    /// Speed [m/s].
    pub speed: f64,
    /// Collided during the step.
    pub crashed: bool,
}

/// The reward of one policy step, term by term.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RewardTerms {
    pub r_c: f64,
    pub r_e: f64,
    pub r_a: f64,
    /// R_E.
    pub r_ego: f64,
    /// R_C.
    pub r_coord: f64,
    /// R_global.
    pub r_global: f64,
}

impl RewardConfig {
    /// r_e for a speed [m/s].
    pub fn efficiency(&self, speed: f64) -> f64 {
        let [lo, hi] = self.efficiency_speed_range;
        ((speed - lo) / (hi - lo)).clamp(0.0, 1.0)
    }

    pub fn terms(&self, av_speed: f64, av_collided: bool, av_arrived: bool, hvs: &[HvSample]) -> RewardTerms {
        let r_c = if av_collided { self.collision_reward } else { 0.0 };
        let r_e = self.efficiency(av_speed);
        let r_a = if av_arrived { self.arrival_reward } else { 0.0 };
        let r_ego = self.w_c * r_c + self.w_e * r_e + self.w_a * r_a;
        let r_coord = self.alpha
            * hvs
                .iter()
                .map(|h| {
                    let r_c_j = if h.crashed { self.collision_reward } else { 0.0 };
                    (-self.lambda * h.distance).exp() * (self.w_c * r_c_j + self.w_e * self.efficiency(h.speed))
                })
                .sum::<f64>();
        let r_global = self.phi.cos() * r_ego + self.phi.sin() * r_coord;
        RewardTerms { r_c, r_e, r_a, r_ego, r_coord, r_global }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn ego_terms_and_their_weights() {
        let cfg = RewardConfig { w_e: 2.0, ..Default::default() };
        let t = cfg.terms(8.0, false, true, &[]);
        assert_eq!((t.r_c, t.r_e, t.r_a), (0.0, 0.5, 1.0));
        assert_eq!(t.r_ego, 2.0 * 0.5 + 1.0);
        assert_eq!(t.r_global, t.r_ego);
        let crash = cfg.terms(3.0, true, false, &[]);
        assert_eq!(crash.r_ego, -200.0);
    }

    #[test]
    fn coordination_term_decays_with_distance_and_counts_hv_crashes() {
        let cfg = RewardConfig::default();
        let near = HvSample { distance: 0.0, speed: 9.0, crashed: false };
        let far = HvSample { distance: 10.0, speed: 9.0, crashed: false };
        let t = cfg.terms(0.0, false, false, &[near, far]);
        assert!((t.r_coord - (1.0 + (-1.0f64).exp())).abs() < 1e-12);
        let crashed = HvSample { distance: 0.0, speed: 0.0, crashed: true };
        assert!((cfg.terms(0.0, false, false, &[crashed]).r_coord + 200.0).abs() < 1e-12);
    }

    #[test]
    fn phi_blends_ego_and_coordination() {
        let hv = [HvSample { distance: 0.0, speed: 9.0, crashed: false }];
        let selfish = RewardConfig { phi: 0.0, ..Default::default() }.terms(9.0, false, false, &hv);
        let altruist = RewardConfig { phi: FRAC_PI_2, ..Default::default() }.terms(0.0, false, false, &hv);
        assert_eq!(selfish.r_global, 1.0);
        assert!((altruist.r_global - 1.0).abs() < 1e-12);
        let mixed = RewardConfig { phi: FRAC_PI_2 / 2.0, ..Default::default() }.terms(9.0, false, false, &hv);
        assert!((mixed.r_global - std::f64::consts::SQRT_2).abs() < 1e-12);
    }
}

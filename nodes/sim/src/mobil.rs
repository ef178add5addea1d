//! MOBIL lane-change model (Kesting, Treiber & Helbing 2007).
//!
//! The intersection has one lane per direction, so no lane choice ever exists and the
//! simulator never calls this: MOBIL is inert there, and its parameters are not part of
//! `SimConfig` (a `mobil.*` key is refused as unknown). It is kept, tested, for layouts with
//! more lanes.

use serde::{Deserialize, Serialize};

/// MOBIL parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MobilParams {
    /// Politeness p: weight of the other drivers' gains [-].
    pub politeness: f64,
    /// Acceleration gain needed to change lane, Δa_th [m/s²].
    pub threshold: f64,
    /// Largest deceleration a change may impose on the new follower, b_safe [m/s²].
    pub safe_deceleration: f64,
}

impl Default for MobilParams {
    /// highway-env's values.
    fn default() -> Self {
        Self { politeness: 0.0, threshold: 0.2, safe_deceleration: 2.0 }
    }
}

/// IDM accelerations around a candidate lane change [m/s²]: of the driver itself, of the
/// follower on the target lane, and of the follower on the current lane, each before and
/// after the change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneChangeAccelerations {
    pub own_before: f64,
    pub own_after: f64,
    pub new_follower_before: f64,
    pub new_follower_after: f64,
    pub old_follower_before: f64,
    pub old_follower_after: f64,
}

impl MobilParams {
    /// Whether the driver changes lane: the safety criterion (the new follower brakes no
    /// harder than b_safe) and the incentive criterion
    /// (ã_c − a_c + p·(ã_n − a_n + ã_o − a_o) > Δa_th).
    pub fn should_change(&self, acc: &LaneChangeAccelerations) -> bool {
        if acc.new_follower_after < -self.safe_deceleration {
            return false;
        }
        let own_gain = acc.own_after - acc.own_before;
        let others_gain =
            (acc.new_follower_after - acc.new_follower_before) + (acc.old_follower_after - acc.old_follower_before);
        own_gain + self.politeness * others_gain > self.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accs(own_gain: f64, new_follower_after: f64, old_follower_gain: f64) -> LaneChangeAccelerations {
        LaneChangeAccelerations {
            own_before: 0.0,
            own_after: own_gain,
            new_follower_before: 0.0,
            new_follower_after,
            old_follower_before: 0.0,
            old_follower_after: old_follower_gain,
        }
    }

    #[test]
    fn changes_lane_only_for_a_real_gain() {
        let m = MobilParams::default();
        assert!(m.should_change(&accs(0.5, 0.0, 0.0)));
        assert!(!m.should_change(&accs(0.1, 0.0, 0.0)));
    }

    #[test]
    fn never_forces_the_new_follower_to_brake_hard() {
        let m = MobilParams::default();
        assert!(!m.should_change(&accs(3.0, -2.5, 0.0)));
    }

    #[test]
    fn a_polite_driver_weighs_the_others() {
        let selfish = MobilParams { politeness: 0.0, ..Default::default() };
        let polite = MobilParams { politeness: 1.0, ..Default::default() };
        // Own gain 0.5, but the new follower loses 1.0.
        let a = accs(0.5, -1.0, 0.0);
        assert!(selfish.should_change(&a));
        assert!(!polite.should_change(&a));
    }
}

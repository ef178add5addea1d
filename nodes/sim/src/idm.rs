//! Intelligent Driver Model (Treiber, Hennecke & Helbing 2000; Kesting et al. 2010):
//! a = a₀·[1 − (v/v₀)^δ − (s*/s)²], s* = d₀ + max(0, v·T + v·Δv / (2√(a₀·b₀))).

use serde::{Deserialize, Serialize};

/// IDM parameters of one driver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdmParams {
    /// Desired speed v₀ [m/s].
    pub desired_speed: f64,
    /// Desired time headway T [s].
    pub time_headway: f64,
    /// Jam distance d₀: bumper-to-bumper gap kept at standstill [m].
    pub jam_distance: f64,
    /// Maximum acceleration a₀ [m/s²].
    pub max_acceleration: f64,
    /// Comfortable deceleration b₀ [m/s²].
    pub comfortable_deceleration: f64,
    /// Acceleration exponent δ [-].
    pub exponent: f64,
}

impl Default for IdmParams {
    /// The paper's moderate driver.
    fn default() -> Self {
        Self {
            desired_speed: 9.0,
            time_headway: 1.5,
            jam_distance: 5.0,
            max_acceleration: 2.5,
            comfortable_deceleration: 4.0,
            exponent: 4.0,
        }
    }
}

/// What is ahead: bumper-to-bumper gap [m] and its speed [m/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leader {
    pub gap: f64,
    pub speed: f64,
}

impl Leader {
    /// The nearer of two leaders.
    pub fn nearest(a: Option<Leader>, b: Option<Leader>) -> Option<Leader> {
        match (a, b) {
            (Some(x), Some(y)) => Some(if y.gap < x.gap { y } else { x }),
            (x, None) => x,
            (None, y) => y,
        }
    }
}

impl IdmParams {
    /// Desired dynamic gap s* [m] at speed `v` closing on a leader at speed `v_leader` [m/s].
    pub fn desired_gap(&self, v: f64, v_leader: f64) -> f64 {
        let dv = v - v_leader;
        let ab = (self.max_acceleration * self.comfortable_deceleration).sqrt();
        self.jam_distance + (v * self.time_headway + v * dv / (2.0 * ab)).max(0.0)
    }

    /// IDM acceleration [m/s²] at speed `v` [m/s].
    pub fn acceleration(&self, v: f64, leader: Option<Leader>) -> f64 {
        let ratio = v / self.desired_speed.max(1e-6);
        // δ = 4 is by far the usual case: avoid powf on the hot path.
        let free = if self.exponent == 4.0 { ratio * ratio * ratio * ratio } else { ratio.powf(self.exponent) };
        let mut a = self.max_acceleration * (1.0 - free);
        if let Some(l) = leader {
            let s = self.desired_gap(v, l.speed) / l.gap.max(0.1);
            a -= self.max_acceleration * s * s;
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives one IDM vehicle behind a leader moving at constant speed; returns (final gap,
    /// final speed, the smallest gap seen, the strongest deceleration).
    fn follow(p: &IdmParams, leader_speed: f64, start_gap: f64, v0: f64, seconds: f64) -> (f64, f64, f64, f64) {
        let dt = 1.0 / 15.0;
        let (mut gap, mut v) = (start_gap, v0);
        let (mut min_gap, mut min_acc) = (gap, 0.0f64);
        for _ in 0..(seconds / dt) as usize {
            let a = p.acceleration(v, Some(Leader { gap, speed: leader_speed })).max(-9.0);
            let v_new = (v + a * dt).max(0.0);
            gap += (leader_speed - 0.5 * (v + v_new)) * dt;
            v = v_new;
            min_gap = min_gap.min(gap);
            min_acc = min_acc.min(a);
        }
        (gap, v, min_gap, min_acc)
    }

    #[test]
    fn stops_behind_a_stopped_leader_at_the_jam_distance() {
        for p in crate::style::Style::ALL.map(|s| s.default_idm()) {
            let (gap, v, min_gap, _) = follow(&p, 0.0, 60.0, 9.0, 60.0);
            assert!(v < 1e-3, "still moving at {v}");
            assert!(min_gap > 0.0, "hit the leader: min gap {min_gap}");
            assert!((gap - p.jam_distance).abs() < 0.5, "stopped at {gap}, jam distance {}", p.jam_distance);
        }
    }

    #[test]
    fn free_road_accelerates_to_the_desired_speed() {
        let p = IdmParams::default();
        let mut v: f64 = 0.0;
        for _ in 0..(60 * 15) {
            v += p.acceleration(v, None) / 15.0;
        }
        assert!((v - p.desired_speed).abs() < 0.05, "{v}");
        assert!(p.acceleration(p.desired_speed + 2.0, None) < 0.0);
    }

    #[test]
    fn each_style_keeps_its_own_headway_and_accelerates_differently() {
        use crate::style::Style;
        // Steady following at 6 m/s: equilibrium gap s_e = (d₀ + v·T)/sqrt(1 − (v/v₀)^4).
        let mut gaps = Vec::new();
        let mut launches = Vec::new();
        for style in Style::ALL {
            let p = style.default_idm();
            let (gap, v, _, _) = follow(&p, 6.0, 40.0, 6.0, 120.0);
            assert!((v - 6.0).abs() < 0.01);
            let expected = (p.jam_distance + 6.0 * p.time_headway) / (1.0 - (6.0 / p.desired_speed).powi(4)).sqrt();
            assert!((gap - expected).abs() < 0.1, "{style:?}: gap {gap} vs {expected}");
            gaps.push(gap / 6.0);
            launches.push(p.acceleration(0.0, None));
        }
        // Time headways: aggressive < moderate < conservative, by a clear margin.
        assert!(gaps[0] + 0.5 < gaps[1] && gaps[1] + 0.5 < gaps[2], "{gaps:?}");
        // Launch accelerations: aggressive > moderate > conservative.
        assert!(launches[0] > launches[1] + 1.0 && launches[1] > launches[2] + 0.5, "{launches:?}");
    }
}

//! Kinematic bicycle model (centre-of-gravity reference, slip angle β), integrated with
//! explicit Euler as in highway-env: β = atan(½·tan δ), ẋ = v·cos(ψ+β), ẏ = v·sin(ψ+β),
//! ψ̇ = v·sin β / (L/2), v̇ = a. Speed is kept ≥ 0: vehicles brake to a stop, never reverse.

use crate::geometry::Vec2;

/// The state the bicycle model integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicState {
    /// Centre position [m].
    pub position: Vec2,
    /// Heading [rad].
    pub heading: f64,
    /// Speed [m/s].
    pub speed: f64,
}

/// Low-level control input of a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Control {
    /// Longitudinal acceleration [m/s²].
    pub acceleration: f64,
    /// Front-wheel steering angle [rad].
    pub steering: f64,
}

impl KinematicState {
    /// Velocity vector of the centre [m/s] for the given steering [rad].
    pub fn velocity(&self, steering: f64) -> Vec2 {
        let beta = slip_angle(steering);
        let (s, c) = (self.heading + beta).sin_cos();
        Vec2::new(c, s) * self.speed
    }

    /// Advances the state by `dt` [s] for a vehicle of `length` [m].
    pub fn step(&mut self, control: Control, length: f64, dt: f64) {
        let beta = slip_angle(control.steering);
        let (sin_b, cos_b) = beta.sin_cos();
        let (sin_h, cos_h) = self.heading.sin_cos();
        // cos(ψ+β), sin(ψ+β) from the two sin_cos calls, avoiding a third.
        let dir = Vec2::new(cos_h * cos_b - sin_h * sin_b, sin_h * cos_b + cos_h * sin_b);
        self.position += dir * (self.speed * dt);
        self.heading = crate::geometry::wrap_angle(self.heading + self.speed * sin_b / (0.5 * length) * dt);
        self.speed = (self.speed + control.acceleration * dt).max(0.0);
    }
}

/// Slip angle at the centre of gravity for a front steering angle δ [rad].
#[inline]
pub fn slip_angle(steering: f64) -> f64 {
    (0.5 * steering.tan()).atan()
}

/// Steering angle [rad] that gives the heading rate `yaw_rate` [rad/s] at `speed` [m/s]
/// (the inverse of the model above; `None` when the rate cannot be reached).
pub fn steering_for_yaw_rate(yaw_rate: f64, speed: f64, length: f64) -> Option<f64> {
    let sin_beta = yaw_rate * 0.5 * length / speed;
    if !(-1.0..=1.0).contains(&sin_beta) {
        return None;
    }
    Some((2.0 * sin_beta.asin().tan()).atan())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_steering_follows_a_circle_of_the_expected_radius() {
        let length = 5.0;
        let steering = 0.3;
        // R = v/ψ̇ = (L/2)/sin β.
        let expected = 0.5 * length / slip_angle(steering).sin();
        let mut st = KinematicState { position: Vec2::zeros(), heading: 0.0, speed: 5.0 };
        let dt = 1e-3;
        // Exactly three laps, so that the mean of the points is the centre.
        let steps = (3.0 * std::f64::consts::TAU * expected / (st.speed * dt)).round() as usize;
        let mut points = Vec::new();
        for _ in 0..steps {
            st.step(Control { acceleration: 0.0, steering }, length, dt);
            points.push(st.position);
        }
        let centre = points.iter().sum::<Vec2>() / points.len() as f64;
        let radii: Vec<f64> = points.iter().map(|p| (p - centre).norm()).collect();
        let mean = radii.iter().sum::<f64>() / radii.len() as f64;
        let spread = radii.iter().fold(0.0f64, |m, r| m.max((r - mean).abs()));
        assert!((mean - expected).abs() / expected < 0.01, "radius {mean} vs {expected}");
        assert!(spread < 0.05 * expected, "not a circle: spread {spread}");
    }

    #[test]
    fn straight_ahead_and_braking_to_rest_without_reversing() {
        let mut st = KinematicState { position: Vec2::zeros(), heading: 0.0, speed: 3.0 };
        for _ in 0..100 {
            st.step(Control { acceleration: -2.0, steering: 0.0 }, 5.0, 0.1);
        }
        assert_eq!(st.speed, 0.0);
        // v²/(2a) = 2.25 m, Euler overshoots by at most v·dt/2.
        assert!((st.position.x - 2.25).abs() < 0.2, "{}", st.position.x);
        assert_eq!(st.position.y, 0.0);
    }

    #[test]
    fn steering_inverse_reproduces_the_yaw_rate() {
        let delta = steering_for_yaw_rate(0.4, 6.0, 5.0).unwrap();
        let mut st = KinematicState { position: Vec2::zeros(), heading: 0.0, speed: 6.0 };
        st.step(Control { acceleration: 0.0, steering: delta }, 5.0, 0.01);
        assert!((st.heading / 0.01 - 0.4).abs() < 1e-9);
        assert!(steering_for_yaw_rate(10.0, 1.0, 5.0).is_none());
    }
}

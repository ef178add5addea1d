//! A vehicle in the simulation: its body, route, kinematic state and driver.

use crate::control::{RouteTracker, TrackingState};
use crate::geometry::{OrientedBox, Vec2};
use crate::idm::IdmParams;
use crate::kinematics::{Control, KinematicState};
use crate::layout::RouteId;
use crate::style::Style;

/// Who drives a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// The autonomous vehicle, driven by the planner.
    Av,
    /// A human-driven vehicle, driven by IDM and the yielding rules.
    Hv,
}

/// The last positions of a vehicle, sampled at a fixed period (a ring buffer).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryBuffer {
    points: Vec<Vec2>,
    next: usize,
    len: usize,
}

impl TrajectoryBuffer {
    pub fn new(capacity: usize) -> Self {
        Self { points: vec![Vec2::zeros(); capacity], next: 0, len: 0 }
    }

    pub fn push(&mut self, p: Vec2) {
        let cap = self.points.len();
        if cap == 0 {
            return;
        }
        self.points[self.next] = p;
        self.next = (self.next + 1) % cap;
        self.len = (self.len + 1).min(cap);
    }

    /// Number of valid positions.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The valid positions, oldest first.
    pub fn oldest_first(&self) -> impl Iterator<Item = Vec2> + '_ {
        let cap = self.points.len();
        let start = (self.next + cap - self.len) % cap.max(1);
        (0..self.len).map(move |k| self.points[(start + k) % cap])
    }
}

/// One vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Unique within an episode; the AV is id 0.
    pub id: u32,
    pub role: Role,
    /// Driving style (the AV's rule-based driver uses `Moderate`).
    pub style: Style,
    pub route: RouteId,
    pub state: KinematicState,
    /// The control applied in the last sub-step.
    pub control: Control,
    /// Arc length along the route [m].
    pub s: f64,
    /// Lateral offset from the route, positive left [m].
    pub lateral: f64,
    /// Body length [m].
    pub length: f64,
    /// Body width [m].
    pub width: f64,
    /// Longitudinal driver parameters.
    pub idm: IdmParams,
    /// Has claimed its way through the intersection: it no longer yields, and others yield to it.
    pub committed: bool,
    /// Order of commitment within the episode (`u64::MAX` while uncommitted): committed
    /// vehicles pass shared conflict zones in this order.
    pub commit_seq: u64,
    pub crashed: bool,
    /// How long the vehicle has been at a standstill without interruption [s].
    pub stopped_for: f64,
    pub tracker: RouteTracker,
    pub history: TrajectoryBuffer,
    /// The velocity a log recorded, for an HV replayed from a log (which no model moves, so
    /// its velocity is what was recorded, not one derived from a steering angle) [m/s].
    pub logged_velocity: Option<Vec2>,
    /// Whether `route` is known (a log-replayed HV's may not be, until it is released).
    pub route_known: bool,
}

impl Vehicle {
    pub fn body(&self) -> OrientedBox {
        OrientedBox::new(self.state.position, self.state.heading, self.length, self.width)
    }

    pub fn velocity(&self) -> Vec2 {
        self.logged_velocity.unwrap_or_else(|| self.state.velocity(self.control.steering))
    }

    pub fn tracking_state(&self) -> TrackingState {
        TrackingState {
            s: self.s,
            lateral: self.lateral,
            heading: self.state.heading,
            speed: self.state.speed,
            length: self.length,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_buffer_keeps_the_last_positions_oldest_first() {
        let mut b = TrajectoryBuffer::new(3);
        assert!(b.is_empty());
        for k in 0..5 {
            b.push(Vec2::new(k as f64, 0.0));
        }
        let xs: Vec<f64> = b.oldest_first().map(|p| p.x).collect();
        assert_eq!(xs, vec![2.0, 3.0, 4.0]);
        let mut c = TrajectoryBuffer::new(4);
        c.push(Vec2::new(7.0, 1.0));
        assert_eq!(c.oldest_first().collect::<Vec<_>>(), vec![Vec2::new(7.0, 1.0)]);
    }
}

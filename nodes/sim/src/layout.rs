//! Geometry of the single-lane four-way intersection: arms, lanes, and the twelve routes
//! (left / straight / right from each arm) with arc-length parametrisation and projection.
//!
//! Right-hand traffic. Each arm carries one inbound and one outbound lane, their centre lines
//! `lane_width / 2` either side of the road's axis. Approaches end and exits begin at
//! `entry_distance = right_turn_radius + lane_width / 2` from the centre; a right turn is a
//! quarter circle of `right_turn_radius`, a left turn one of `right_turn_radius + lane_width`
//! (9 m and 13 m with the defaults, as in highway-env's `intersection-v0`).

use crate::geometry::{Vec2, cross, right_of, unit, wrap_angle};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// An arm of the intersection, counter-clockwise from south.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Arm {
    South = 0,
    East = 1,
    North = 2,
    West = 3,
}

impl Arm {
    pub const ALL: [Arm; 4] = [Arm::South, Arm::East, Arm::North, Arm::West];

    pub fn from_index(i: usize) -> Arm {
        Arm::ALL[i % 4]
    }

    pub fn index(self) -> usize {
        self as usize
    }

    /// Unit vector from the centre out along this arm.
    pub fn outward(self) -> Vec2 {
        unit(-FRAC_PI_2 + FRAC_PI_2 * self.index() as f64)
    }

    /// The arm on the right of a driver approaching from `self` (who has priority under
    /// right-before-left).
    pub fn on_the_right(self) -> Arm {
        Arm::from_index(self.index() + 1)
    }
}

/// Where a vehicle turns: the paper's three driving intentions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    Left = 0,
    Straight = 1,
    Right = 2,
}

impl Turn {
    pub const ALL: [Turn; 3] = [Turn::Left, Turn::Straight, Turn::Right];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The arm a vehicle from `from` leaves by.
    pub fn exit_arm(self, from: Arm) -> Arm {
        match self {
            Turn::Right => Arm::from_index(from.index() + 1),
            Turn::Straight => Arm::from_index(from.index() + 2),
            Turn::Left => Arm::from_index(from.index() + 3),
        }
    }
}

/// Intersection dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LayoutConfig {
    /// Lane width [m].
    pub lane_width: f64,
    /// Radius of a right turn's centre line [m]; a left turn's is this plus one lane width.
    pub right_turn_radius: f64,
    /// Length of each approach lane, ending at the intersection [m].
    pub approach_length: f64,
    /// Length of each exit lane, starting at the intersection [m].
    pub exit_length: f64,
}

impl Default for LayoutConfig {
    fn default() -> Self {
        Self { lane_width: 4.0, right_turn_radius: 9.0, approach_length: 100.0, exit_length: 100.0 }
    }
}

impl LayoutConfig {
    /// Distance from the centre at which approaches end and exits begin [m].
    pub fn entry_distance(&self) -> f64 {
        self.right_turn_radius + 0.5 * self.lane_width
    }

    pub fn left_turn_radius(&self) -> f64 {
        self.right_turn_radius + self.lane_width
    }
}

/// One piece of a lane centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    Line {
        start: Vec2,
        direction: Vec2,
        length: f64,
    },
    /// A circular arc; `turn_sign` is +1 turning left (counter-clockwise), −1 turning right.
    Arc {
        centre: Vec2,
        radius: f64,
        start_angle: f64,
        turn_sign: f64,
        length: f64,
    },
}

/// A point on a centre line: position, heading [rad], curvature [1/m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vec2,
    pub heading: f64,
    pub curvature: f64,
}

impl Segment {
    pub fn length(&self) -> f64 {
        match *self {
            Segment::Line { length, .. } | Segment::Arc { length, .. } => length,
        }
    }

    /// The pose `t` metres along the segment (not clamped).
    pub fn pose(&self, t: f64) -> Pose {
        match *self {
            Segment::Line { start, direction, .. } => {
                Pose { position: start + direction * t, heading: direction.y.atan2(direction.x), curvature: 0.0 }
            }
            Segment::Arc { centre, radius, start_angle, turn_sign, .. } => {
                let angle = start_angle + turn_sign * t / radius;
                Pose {
                    position: centre + unit(angle) * radius,
                    heading: wrap_angle(angle + turn_sign * FRAC_PI_2),
                    curvature: turn_sign / radius,
                }
            }
        }
    }

    /// Projects `p` on the segment: (t clamped to [0, length], squared distance, signed lateral
    /// offset, positive to the left of the direction of travel).
    fn project(&self, p: Vec2) -> (f64, f64, f64) {
        match *self {
            Segment::Line { start, direction, length } => {
                let d = p - start;
                let t = d.dot(&direction).clamp(0.0, length);
                let foot = start + direction * t;
                let lateral = cross(direction, p - foot);
                (t, (p - foot).norm_squared(), lateral)
            }
            Segment::Arc { centre, radius, start_angle, turn_sign, length } => {
                let d = p - centre;
                let angle = d.y.atan2(d.x);
                let t = (turn_sign * wrap_angle(angle - start_angle) * radius).clamp(0.0, length);
                let angle_at_foot = start_angle + turn_sign * t / radius;
                let foot = centre + unit(angle_at_foot) * radius;
                let tangent = unit(angle_at_foot + turn_sign * FRAC_PI_2);
                (t, (p - foot).norm_squared(), cross(tangent, p - foot))
            }
        }
    }
}

/// Index of a route: `arm * 3 + turn`.
pub type RouteId = usize;

/// Number of routes: four arms × three turns.
pub const ROUTE_COUNT: usize = 12;

pub fn route_id(from: Arm, turn: Turn) -> RouteId {
    from.index() * 3 + turn.index()
}

/// A route: approach lane, connector through the intersection, exit lane.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub id: RouteId,
    pub from: Arm,
    pub turn: Turn,
    pub to: Arm,
    pub segments: [Segment; 3],
    /// Arc length at which the connector begins: the end of the approach [m].
    pub connector_start: f64,
    /// Arc length at which the exit lane begins [m].
    pub exit_start: f64,
    /// Total length [m].
    pub length: f64,
}

/// Result of projecting a point on a route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length along the route [m].
    pub s: f64,
    /// Signed distance from the centre line, positive to the left [m].
    pub lateral: f64,
}

impl Route {
    fn build(layout: &LayoutConfig, from: Arm, turn: Turn) -> Route {
        let e = layout.entry_distance();
        let half = 0.5 * layout.lane_width;
        let to = turn.exit_arm(from);
        let dir_in = -from.outward();
        let right_in = right_of(dir_in);
        let entry = from.outward() * e + right_in * half;
        let approach_start = entry - dir_in * layout.approach_length;
        let dir_out = to.outward();
        let exit_begin = dir_out * e + right_of(dir_out) * half;
        let approach = Segment::Line { start: approach_start, direction: dir_in, length: layout.approach_length };
        let connector = match turn {
            Turn::Straight => {
                let v = exit_begin - entry;
                Segment::Line { start: entry, direction: v / v.norm(), length: v.norm() }
            }
            Turn::Right | Turn::Left => {
                let (radius, turn_sign) = if turn == Turn::Right {
                    (layout.right_turn_radius, -1.0)
                } else {
                    (layout.left_turn_radius(), 1.0)
                };
                // The centre lies on the inside of the turn: right of travel for a right turn.
                let centre = entry - right_in * (turn_sign * radius);
                let d = entry - centre;
                Segment::Arc { centre, radius, start_angle: d.y.atan2(d.x), turn_sign, length: radius * FRAC_PI_2 }
            }
        };
        let exit = Segment::Line { start: exit_begin, direction: dir_out, length: layout.exit_length };
        let connector_start = approach.length();
        let exit_start = connector_start + connector.length();
        Route {
            id: route_id(from, turn),
            from,
            turn,
            to,
            segments: [approach, connector, exit],
            connector_start,
            exit_start,
            length: exit_start + exit.length(),
        }
    }

    /// Which segment holds arc length `s`, and the local arc length in it.
    fn locate(&self, s: f64) -> (usize, f64) {
        if s < self.connector_start {
            (0, s)
        } else if s < self.exit_start {
            (1, s - self.connector_start)
        } else {
            (2, s - self.exit_start)
        }
    }

    fn offset(&self, segment: usize) -> f64 {
        [0.0, self.connector_start, self.exit_start][segment]
    }

    /// The pose at arc length `s`; beyond either end the end segments are extended straight.
    pub fn pose(&self, s: f64) -> Pose {
        let (i, t) = self.locate(s);
        self.segments[i].pose(t)
    }

    /// Projects `p` on the route, near the previous arc length `s_hint`. The closest segment
    /// wins; ties go to the one nearest `s_hint` so that points near a junction stay on the
    /// piece they were on.
    pub fn project(&self, p: Vec2, s_hint: f64) -> Projection {
        self.project_near(p, Some(s_hint))
    }

    /// Projects `p` on the whole route, with no previous arc length to go by.
    pub fn project_anywhere(&self, p: Vec2) -> Projection {
        self.project_near(p, None)
    }

    /// [`Route::project`] near `s_hint` when there is one, else [`Route::project_anywhere`]:
    /// what an observer that follows a vehicle from message to message calls.
    pub fn project_near(&self, p: Vec2, s_hint: Option<f64>) -> Projection {
        // Only segments within reach of the hint can hold the answer (vehicles move < 1 m per
        // sub-step); skipping the others saves the arc's atan2 on most calls.
        const REACH: f64 = 10.0;
        let mut best = (f64::INFINITY, 0.0, 0.0, f64::INFINITY);
        for (i, seg) in self.segments.iter().enumerate() {
            let start = self.offset(i);
            if s_hint.is_some_and(|h| h < start - REACH || h > start + seg.length() + REACH) {
                continue;
            }
            let (t, dist_sq, lateral) = seg.project(p);
            let s = start + t;
            let hint_gap = s_hint.map_or(0.0, |h| (s - h).abs());
            if dist_sq < best.0 - 1e-9 || (dist_sq <= best.0 + 1e-9 && hint_gap < best.3) {
                best = (dist_sq, s, lateral, hint_gap);
            }
        }
        Projection { s: best.1, lateral: best.2 }
    }
}

/// The intersection: its dimensions and its twelve routes.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub config: LayoutConfig,
    pub routes: Vec<Route>,
}

impl Layout {
    pub fn new(config: LayoutConfig) -> Layout {
        let routes = Arm::ALL
            .iter()
            .flat_map(|&a| Turn::ALL.iter().map(move |&t| (a, t)))
            .map(|(a, t)| Route::build(&config, a, t))
            .collect();
        Layout { config, routes }
    }

    pub fn route(&self, id: RouteId) -> &Route {
        &self.routes[id]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> Layout {
        Layout::new(LayoutConfig::default())
    }

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).norm() < 1e-9
    }

    #[test]
    fn south_routes_start_in_the_northbound_lane_and_end_where_expected() {
        let l = layout();
        let left = l.route(route_id(Arm::South, Turn::Left));
        assert!(close(left.pose(left.connector_start).position, Vec2::new(2.0, -11.0)));
        assert!(close(left.pose(left.exit_start).position, Vec2::new(-11.0, 2.0)));
        let right = l.route(route_id(Arm::South, Turn::Right));
        assert!(close(right.pose(right.exit_start).position, Vec2::new(11.0, -2.0)));
        let straight = l.route(route_id(Arm::South, Turn::Straight));
        assert!(close(straight.pose(straight.exit_start).position, Vec2::new(2.0, 11.0)));
        assert!((straight.exit_start - straight.connector_start - 22.0).abs() < 1e-9);
    }

    #[test]
    fn turn_lengths_are_quarter_circles() {
        let l = layout();
        let left = l.route(route_id(Arm::East, Turn::Left));
        let right = l.route(route_id(Arm::East, Turn::Right));
        assert!((left.exit_start - left.connector_start - 13.0 * FRAC_PI_2).abs() < 1e-9);
        assert!((right.exit_start - right.connector_start - 9.0 * FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn routes_are_continuous_in_position_and_heading() {
        for r in &layout().routes {
            for s in [r.connector_start, r.exit_start] {
                let a = r.pose(s - 1e-7);
                let b = r.pose(s + 1e-7);
                assert!((a.position - b.position).norm() < 1e-5, "route {} jumps at {s}", r.id);
                assert!(wrap_angle(a.heading - b.heading).abs() < 1e-5, "route {} kinks at {s}", r.id);
            }
            let far = (111.0f64.powi(2) + 4.0).sqrt();
            assert!((r.pose(0.0).position.norm() - far).abs() < 1e-9);
            assert!((r.pose(r.length).position.norm() - far).abs() < 1e-9);
        }
    }

    #[test]
    fn projection_inverts_pose_with_lateral_offset() {
        for r in &layout().routes {
            for s in [10.0, r.connector_start + 3.0, r.exit_start - 2.0, r.exit_start + 20.0] {
                let pose = r.pose(s);
                let left = unit(pose.heading + FRAC_PI_2);
                for lateral in [-0.7, 0.0, 0.4] {
                    let p = r.project(pose.position + left * lateral, s);
                    assert!((p.s - s).abs() < 1e-6, "route {} s {s}: got {}", r.id, p.s);
                    assert!((p.lateral - lateral).abs() < 1e-6, "route {} lateral {lateral}: got {}", r.id, p.lateral);
                }
            }
        }
    }

    #[test]
    fn right_before_left_and_exit_arms() {
        assert_eq!(Arm::South.on_the_right(), Arm::East);
        assert_eq!(Turn::Left.exit_arm(Arm::South), Arm::West);
        assert_eq!(Turn::Right.exit_arm(Arm::West), Arm::South);
        assert_eq!(Turn::Straight.exit_arm(Arm::North), Arm::South);
    }
}

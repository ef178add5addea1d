//! What an observer can infer about a human driver from one `VehicleState`: which routes it
//! may be on (all three turns while on an approach; the one it is following once inside), and
//! whether it has committed to crossing (it could no longer stop comfortably before its stop
//! line).

use socialdrive_msgs::msg::VehicleState;
use socialdrive_sim::conflicts::ConflictTable;
use socialdrive_sim::geometry::{Vec2, wrap_angle};
use socialdrive_sim::layout::{Layout, RouteId};

/// A vehicle is on a route when its centre is this close to the centre line [m].
const ON_ROUTE_LATERAL: f64 = 1.0;
/// … and its heading this close to the route's [rad].
const ON_ROUTE_HEADING: f64 = 0.5;

/// One route an observed vehicle may be following, and where on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteHypothesis {
    pub route: RouteId,
    /// Arc length [m].
    pub s: f64,
    /// Lateral offset, positive left [m].
    pub lateral: f64,
}

/// The routes consistent with the vehicle's position and heading.
pub fn route_hypotheses(layout: &Layout, v: &VehicleState) -> Vec<RouteHypothesis> {
    let p = Vec2::new(v.x, v.y);
    layout
        .routes
        .iter()
        .filter_map(|r| {
            let proj = r.project_anywhere(p);
            let heading_error = wrap_angle(r.pose(proj.s).heading - v.heading).abs();
            (proj.lateral.abs() < ON_ROUTE_LATERAL
                && heading_error < ON_ROUTE_HEADING
                && proj.s > 0.0
                && proj.s < r.length)
                .then_some(RouteHypothesis { route: r.id, s: proj.s, lateral: proj.lateral })
        })
        .collect()
}

/// Whether a vehicle at `s` on `route` moving at `speed` can no longer stop comfortably
/// (deceleration `comfortable_deceleration` [m/s²], plus `buffer` [m]) before its stop line.
pub fn looks_committed(
    table: &ConflictTable,
    route: RouteId,
    s: f64,
    speed: f64,
    comfortable_deceleration: f64,
    buffer: f64,
) -> bool {
    let stop = table.stop_line(route);
    s >= stop || stop - s < speed * speed / (2.0 * comfortable_deceleration) + buffer
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialdrive_sim::layout::{Arm, LayoutConfig, Turn, route_id};

    fn state_at(layout: &Layout, route: RouteId, s: f64) -> VehicleState {
        let pose = layout.route(route).pose(s);
        VehicleState { x: pose.position.x, y: pose.position.y, heading: pose.heading, speed: 8.0, ..Default::default() }
    }

    #[test]
    fn on_an_approach_every_turn_is_possible_inside_only_the_one_taken() {
        let layout = Layout::new(LayoutConfig::default());
        let left = route_id(Arm::East, Turn::Left);
        let approach = route_hypotheses(&layout, &state_at(&layout, left, 60.0));
        let mut routes: Vec<_> = approach.iter().map(|h| h.route).collect();
        routes.sort();
        assert_eq!(
            routes,
            vec![
                route_id(Arm::East, Turn::Left),
                route_id(Arm::East, Turn::Straight),
                route_id(Arm::East, Turn::Right)
            ]
        );
        let r = layout.route(left);
        let inside = route_hypotheses(&layout, &state_at(&layout, left, r.connector_start + 12.0));
        assert_eq!(inside.iter().map(|h| h.route).collect::<Vec<_>>(), vec![left]);
        assert!((inside[0].s - (r.connector_start + 12.0)).abs() < 1e-6);
    }
}

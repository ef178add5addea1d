//! What an observer can infer about a human driver from one `VehicleState`: which routes it
//! may be on (all three turns while on an approach; the one it is following once inside), and
//! whether it has committed to crossing, by the simulator's own rule
//! (`socialdrive_sim::behavior::CommitRule`) applied to what the message shows.
//!
//! The simulator's HVs apply the rule only when they need not give way; an observer cannot see
//! that decision. What it can see: an HV halted before its stop line is waiting (a committed
//! one halts there only behind a queue or a blocked zone, and goes on in commit order), so it
//! is taken as uncommitted; one that moves is judged by the rule. `tests/commitment.rs` holds
//! this judgement to the simulator's on recorded states.

use socialdrive_msgs::msg::VehicleState;
use socialdrive_sim::SimConfig;
use socialdrive_sim::behavior::CommitRule;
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

/// How an observer judges an HV's commitment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommitJudgement {
    /// The simulator's rule, with the deceleration the observer assumes.
    pub rule: CommitRule,
    /// Below this speed an HV counts as halted [m/s].
    pub standstill_speed: f64,
}

impl CommitJudgement {
    /// The judgement of an observer that cannot see styles: the HVs' rule with a moderate
    /// driver's comfortable deceleration (what the rule-based planner uses).
    pub fn moderate(config: &SimConfig) -> Self {
        Self {
            rule: CommitRule::human(&config.behavior, config.styles.moderate.comfortable_deceleration),
            standstill_speed: config.behavior.standstill_speed,
        }
    }

    /// Whether a vehicle at `s` on `route` moving at `speed` [m/s] looks committed: halted
    /// before its stop line it is waiting; otherwise the rule decides.
    pub fn looks_committed(&self, table: &ConflictTable, route: RouteId, s: f64, speed: f64) -> bool {
        let stop_line = table.stop_line(route);
        let waiting = speed < self.standstill_speed && s < stop_line;
        !waiting && self.rule.committed(stop_line, s, speed)
    }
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

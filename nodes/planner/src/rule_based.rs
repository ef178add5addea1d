//! The rule-based AV: it drives like a moderate human driver (IDM, constant-speed prediction,
//! yielding to whoever reaches a conflict zone first) through the simulator's route tracker —
//! but from observed states only. Not knowing where each HV will turn, it considers every route
//! an HV may still take; not knowing its style, it predicts it as a moderate driver; and it
//! takes an HV as committed once a moderate driver could no longer stop comfortably.

use crate::observed::{CommitJudgement, route_hypotheses};
use crate::policy::ConflictRow;
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, VehicleState, VehicleStateArray};
use socialdrive_msgs::std_msgs::Header;
use socialdrive_sim::behavior::{self, BehaviorConfig, Context};
use socialdrive_sim::conflicts::{ConflictTable, Relation, ZoneGeometry};
use socialdrive_sim::control::RouteTracker;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::idm::IdmParams;
use socialdrive_sim::kinematics::{Control, KinematicState};
use socialdrive_sim::layout::{Layout, RouteId, route_id};
use socialdrive_sim::style::Style;
use socialdrive_sim::vehicle::{Role, TrajectoryBuffer, Vehicle};
use socialdrive_sim::{AvCommand, AvDriver, SimConfig, Simulator, convert};
use std::collections::HashMap;

/// What the planner decided for one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerOutput {
    pub control: Control,
    /// The AV has claimed its way through the intersection.
    pub committed: bool,
    /// The AV is giving way to someone.
    pub yielding: bool,
}

/// The rule-based planner.
#[derive(Debug, Clone)]
pub struct RuleBasedPlanner {
    layout: Layout,
    table: ConflictTable,
    behavior: BehaviorConfig,
    av_idm: IdmParams,
    /// How the AV predicts HVs it cannot classify.
    hv_idm: IdmParams,
    /// When an HV is taken as committed: the HVs' own rule, with a moderate driver's
    /// comfortable deceleration (the style cannot be seen).
    hv_commit: CommitJudgement,
    av_route: RouteId,
    tracker: RouteTracker,
    tracker_config: socialdrive_sim::control::TrackerConfig,
    committed: bool,
    s_hint: Option<f64>,
    world: Vec<Vehicle>,
}

impl RuleBasedPlanner {
    /// A planner for the scenario `config` describes (the same geometry as the simulator's).
    pub fn new(config: &SimConfig) -> Self {
        let layout = Layout::new(config.layout.clone());
        let table = ConflictTable::new(&layout, ZoneGeometry::for_body(config.vehicle.length, config.vehicle.width));
        Self {
            layout,
            table,
            behavior: config.behavior,
            av_idm: config.av.rule_based_idm,
            hv_idm: config.styles.moderate,
            hv_commit: CommitJudgement::moderate(config),
            av_route: route_id(config.av.arm, config.av.turn),
            tracker: RouteTracker::new(config.tracker),
            tracker_config: config.tracker,
            committed: false,
            s_hint: None,
            world: Vec::new(),
        }
    }

    /// Forgets the episode (call when a new one starts).
    pub fn reset(&mut self) {
        self.committed = false;
        self.s_hint = None;
        self.tracker = RouteTracker::new(self.tracker_config);
    }

    fn vehicle(&self, v: &VehicleState, role: Role, route: RouteId, s: f64, lateral: f64) -> Vehicle {
        Vehicle {
            id: v.id,
            role,
            style: Style::Moderate,
            route,
            state: KinematicState { position: Vec2::new(v.x, v.y), heading: v.heading, speed: v.speed },
            control: Control::default(),
            s,
            lateral,
            length: v.length,
            width: v.width,
            idm: if role == Role::Av { self.av_idm } else { self.hv_idm },
            committed: false,
            commit_seq: u64::MAX,
            crashed: false,
            stopped_for: 0.0,
            tracker: RouteTracker::new(self.tracker_config),
            history: TrajectoryBuffer::new(0),
            logged_velocity: None,
            route_known: true,
        }
    }

    /// The HV as a moderate driver on each route it may still take, each judged committed or
    /// not as the HVs' own rule would.
    fn phantoms<'a>(&'a self, hv: &'a VehicleState) -> impl Iterator<Item = Vehicle> + 'a {
        route_hypotheses(&self.layout, hv).into_iter().map(move |h| {
            let mut phantom = self.vehicle(hv, Role::Hv, h.route, h.s, h.lateral);
            phantom.committed = self.hv_commit.looks_committed(&self.table, h.route, h.s, hv.speed);
            phantom.commit_seq = if phantom.committed { 0 } else { u64::MAX };
            phantom
        })
    }

    /// One control step from the latest states; `None` when they hold no AV (or a non-finite one).
    pub fn plan(&mut self, states: &VehicleStateArray, dt: f64) -> Option<PlannerOutput> {
        let av = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV)?;
        if ![av.x, av.y, av.heading, av.speed, av.length, av.width].iter().all(|x| x.is_finite()) {
            return None;
        }
        let route = self.layout.route(self.av_route);
        let p = Vec2::new(av.x, av.y);
        let proj = route.project_near(p, self.s_hint);
        self.s_hint = Some(proj.s);
        let mut world = std::mem::take(&mut self.world);
        world.clear();
        let mut me = self.vehicle(av, Role::Av, self.av_route, proj.s, proj.lateral);
        me.committed = self.committed;
        // Known HV commitments count as earlier than the AV's own: it never claims priority
        // over an HV that is already going.
        me.commit_seq = if self.committed { 1 } else { u64::MAX };
        world.push(me);
        for hv in observed_hvs(states) {
            world.extend(self.phantoms(hv));
        }
        let ctx = Context { layout: &self.layout, table: &self.table, config: &self.behavior };
        let decision = behavior::decide(&ctx, &world, 0);
        self.committed = decision.committed;
        let steering = self.tracker.steering(route, &world[0].tracking_state(), dt);
        self.world = world;
        Some(PlannerOutput {
            control: Control { acceleration: decision.acceleration, steering },
            committed: decision.committed,
            yielding: decision.yielding,
        })
    }
}

impl RuleBasedPlanner {
    /// Where each HV in `states` may meet the AV's route (the policy's conflict features),
    /// by HV id: of its [`RuleBasedPlanner::crossings`], the one it reaches soonest.
    pub fn conflicts(&self, states: &VehicleStateArray) -> HashMap<u32, ConflictRow> {
        Self::soonest(&self.crossings(states))
    }

    /// The nearest HV ahead on the AV's own path (the simulator's `path_leader` over every route
    /// each HV may still take), from the states alone; `None` without one or without a finite AV.
    pub fn leader(&self, states: &VehicleStateArray) -> Option<socialdrive_sim::idm::Leader> {
        let av = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV)?;
        if ![av.x, av.y, av.heading, av.speed, av.length].iter().all(|x| x.is_finite()) {
            return None;
        }
        let proj = self.layout.route(self.av_route).project_anywhere(Vec2::new(av.x, av.y));
        let mut world = vec![self.vehicle(av, Role::Av, self.av_route, proj.s, proj.lateral)];
        // A gap needs the leader's length.
        for hv in observed_hvs(states).filter(|hv| hv.length.is_finite()) {
            world.extend(self.phantoms(hv));
        }
        let ctx = Context { layout: &self.layout, table: &self.table, config: &self.behavior };
        behavior::path_leader(&ctx, &world, 0)
    }

    /// Of each HV's crossings, the one it reaches soonest.
    pub fn soonest(crossings: &HashMap<u32, Vec<ConflictRow>>) -> HashMap<u32, ConflictRow> {
        crossings
            .iter()
            .filter_map(|(id, rows)| {
                let first = rows
                    .iter()
                    .min_by(|a, b| a.hv_time.total_cmp(&b.hv_time).then(a.hv_distance.total_cmp(&b.hv_distance)));
                first.map(|c| (*id, *c))
            })
            .collect()
    }

    /// Every crossing of the AV's route ahead of both by a route each HV in `states` may still
    /// take (one row per such route, each with the share of the HV's routes that cross), by HV
    /// id; HVs whose every possible route is clear of the AV's are left out. Reads the states
    /// alone (no episode memory), so the trainer replaying a bag and the planner get the same
    /// rows. Empty without a finite AV.
    pub fn crossings(&self, states: &VehicleStateArray) -> HashMap<u32, Vec<ConflictRow>> {
        let mut out = HashMap::new();
        let Some(av) = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV) else { return out };
        if ![av.x, av.y, av.speed].iter().all(|x| x.is_finite()) {
            return out;
        }
        let s_av = self.layout.route(self.av_route).project_anywhere(Vec2::new(av.x, av.y)).s;
        let time_to = |d: f64, v: f64| if d <= 0.0 { 0.0 } else { d / v.max(MIN_CONFLICT_SPEED) };
        for hv in observed_hvs(states) {
            let hypotheses = route_hypotheses(&self.layout, hv);
            let crossings: Vec<ConflictRow> = hypotheses
                .iter()
                .filter_map(|h| match self.table.relation(self.av_route, h.route) {
                    Relation::Conflict(z) if z.a_out > s_av && z.b_out > h.s => Some(ConflictRow {
                        share: 0.0,
                        av_distance: z.a_in - s_av,
                        hv_distance: z.b_in - h.s,
                        av_exit: z.a_out - s_av,
                        hv_exit: z.b_out - h.s,
                        av_time: time_to(z.a_in - s_av, av.speed),
                        hv_time: time_to(z.b_in - h.s, hv.speed),
                        hv_speed: hv.speed,
                        committed: self.hv_commit.looks_committed(&self.table, h.route, h.s, hv.speed),
                    }),
                    _ => None,
                })
                .collect();
            if !crossings.is_empty() {
                let share = crossings.len() as f64 / hypotheses.len() as f64;
                out.insert(hv.id, crossings.into_iter().map(|c| ConflictRow { share, ..c }).collect());
            }
        }
        out
    }

    /// [`RuleBasedPlanner::plan`]'s control, or full braking with straight wheels when the
    /// states hold no usable AV (the second value says so).
    pub fn control_or_brake(&mut self, states: &VehicleStateArray, dt: f64) -> (Control, bool) {
        match self.plan(states, dt) {
            Some(out) => (out.control, false),
            None => (Control { acceleration: -self.behavior.max_braking, steering: 0.0 }, true),
        }
    }
}

/// The HVs of `states` whose pose and speed are finite (the others are left out everywhere).
fn observed_hvs(states: &VehicleStateArray) -> impl Iterator<Item = &VehicleState> {
    states
        .vehicles
        .iter()
        .filter(|v| v.role == VehicleState::ROLE_HV && [v.x, v.y, v.heading, v.speed].iter().all(|x| x.is_finite()))
}

/// Times to a conflict zone are computed with at least this speed, so that a halted vehicle
/// reads as far in time, not infinitely far [m/s].
const MIN_CONFLICT_SPEED: f64 = 0.5;

/// Accelerations within ±this are reported as CRUISE [m/s²].
pub const DEFAULT_CRUISE_BAND: f64 = 0.1;

/// The discrete action reported for a commanded acceleration: the rule-based planner has no
/// discrete action, so SPEED_UP / SLOW_DOWN / CRUISE follow the sign of the acceleration, with
/// |a| ≤ `band` [m/s²] reported as CRUISE.
pub fn action_for(acceleration: f64, band: f64) -> u8 {
    if acceleration > band {
        HighLevelAction::SPEED_UP
    } else if acceleration < -band {
        HighLevelAction::SLOW_DOWN
    } else {
        HighLevelAction::CRUISE
    }
}

/// The planner's two messages for a control computed from states stamped `header`: the
/// command (stamped like the states, as synchronous mode requires) and the action (one-hot
/// probabilities, value and log-prob 0, policy version 0).
pub fn command_messages(header: &Header, control: Control, cruise_band: f64) -> (ControlCommand, HighLevelAction) {
    let cmd = ControlCommand { header: header.clone(), acceleration: control.acceleration, steering: control.steering };
    let action = action_for(control.acceleration, cruise_band);
    let mut probabilities = [0.0f32; 3];
    probabilities[usize::from(action)] = 1.0;
    let act =
        HighLevelAction { header: header.clone(), action, probabilities, value: 0.0, log_prob: 0.0, policy_version: 0 };
    (cmd, act)
}

/// The planner's two messages while its input is stale or missing (no states for too long):
/// braking at `max_braking` [m/s²] with straight wheels, reported as SLOW_DOWN.
pub fn stale_input_messages(header: &Header, max_braking: f64) -> (ControlCommand, HighLevelAction) {
    command_messages(header, Control { acceleration: -max_braking.abs(), steering: 0.0 }, 0.0)
}

/// The rule-based planner driving the AV in the in-process loop, through exactly the message
/// the simulator node would publish, so that a DDS run and an in-process run agree.
#[derive(Debug, Clone)]
pub struct PlannerDriver {
    pub planner: RuleBasedPlanner,
    /// Commands that had to be replaced because the planner saw no AV.
    pub fallbacks: u64,
}

impl PlannerDriver {
    pub fn new(sim: &Simulator) -> Self {
        Self { planner: RuleBasedPlanner::new(sim.config()), fallbacks: 0 }
    }
}

impl AvDriver for PlannerDriver {
    fn drive(&mut self, sim: &Simulator, dt: f64) -> AvCommand {
        let states = convert::vehicle_states(sim, Time::default());
        let (control, fallback) = self.planner.control_or_brake(&states, dt);
        self.fallbacks += u64::from(fallback);
        AvCommand { control, committed: None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_action_follows_the_sign_of_the_acceleration() {
        assert_eq!(action_for(1.0, 0.1), HighLevelAction::SPEED_UP);
        assert_eq!(action_for(-3.0, 0.1), HighLevelAction::SLOW_DOWN);
        assert_eq!(action_for(0.05, 0.1), HighLevelAction::CRUISE);
        assert_eq!(action_for(-0.1, 0.1), HighLevelAction::CRUISE);
        let header = Header { frame_id: "f".into(), ..Default::default() };
        let (cmd, act) = command_messages(&header, Control { acceleration: -2.0, steering: 0.1 }, 0.1);
        assert_eq!((cmd.acceleration, cmd.steering, cmd.header.frame_id.as_str()), (-2.0, 0.1, "f"));
        assert_eq!((act.action, act.probabilities), (HighLevelAction::SLOW_DOWN, [1.0, 0.0, 0.0]));
    }

    fn vehicle_at(layout: &Layout, role: u8, id: u32, route: RouteId, s: f64, speed: f64) -> VehicleState {
        let pose = layout.route(route).pose(s);
        VehicleState {
            id,
            role,
            x: pose.position.x,
            y: pose.position.y,
            heading: pose.heading,
            speed,
            length: 4.5,
            width: 1.8,
            ..Default::default()
        }
    }

    /// The AV (south, turning left) 20 m before its stop line at 8 m/s; HV 1 on the east
    /// approach at 5 m/s, HV 2 halted on the west approach, HV 3 far out on the AV's own arm
    /// behind it, HV 4 already on an exit lane.
    #[test]
    fn conflict_rows_read_the_soonest_crossing_off_the_map() {
        use socialdrive_sim::layout::{Arm, Turn};
        let config = SimConfig::default();
        let planner = RuleBasedPlanner::new(&config);
        let (layout, table) = (&planner.layout, &planner.table);
        let av_route = route_id(config.av.arm, config.av.turn);
        let s_av = table.stop_line(av_route) - 20.0;
        let east_straight = route_id(Arm::East, Turn::Straight);
        let west_straight = route_id(Arm::West, Turn::Straight);
        let behind = route_id(config.av.arm, Turn::Straight);
        let past = layout.route(east_straight).exit_start + 5.0;
        let states = VehicleStateArray {
            vehicles: vec![
                vehicle_at(layout, VehicleState::ROLE_AV, 0, av_route, s_av, 8.0),
                vehicle_at(layout, VehicleState::ROLE_HV, 1, east_straight, 30.0, 5.0),
                vehicle_at(layout, VehicleState::ROLE_HV, 2, west_straight, 40.0, 0.0),
                vehicle_at(layout, VehicleState::ROLE_HV, 3, behind, 2.0, 8.0),
                vehicle_at(layout, VehicleState::ROLE_HV, 4, east_straight, past, 8.0),
            ],
            ..Default::default()
        };
        let rows = planner.conflicts(&states);
        let mut ids: Vec<_> = rows.keys().copied().collect();
        ids.sort();
        assert_eq!(ids, vec![1, 2], "the HV behind on the AV's arm and the one past the zone meet it nowhere");
        for (id, speed, s) in [(1, 5.0, 30.0), (2, 0.0, 40.0)] {
            let hv = states.vehicles.iter().find(|v| v.id == id).unwrap();
            let hypotheses = route_hypotheses(layout, hv);
            assert_eq!(hypotheses.len(), 3, "on an approach every turn is possible");
            let zones: Vec<_> = hypotheses
                .iter()
                .filter_map(|h| match table.relation(av_route, h.route) {
                    Relation::Conflict(z) => Some(z),
                    _ => None,
                })
                .collect();
            let row = rows[&id];
            assert!((row.share - zones.len() as f64 / 3.0).abs() < 1e-12, "{id}: {row:?}");
            // Every hypothesis shares the HV's arc length on the approach, so the soonest
            // crossing is the one with the nearest entry.
            let nearest = zones.iter().map(|z| z.b_in).fold(f64::INFINITY, f64::min);
            assert!((row.hv_distance - (nearest - s)).abs() < 1e-6, "{id}: {row:?}");
            let expect_time = row.hv_distance / if speed > 0.0 { speed } else { MIN_CONFLICT_SPEED };
            assert!((row.hv_time - expect_time).abs() < 1e-9, "{id}: {row:?}");
            assert!(row.av_distance > 20.0 - 1e-6, "the zone lies past the AV's stop line: {row:?}");
            assert!((row.av_time - row.av_distance / 8.0).abs() < 1e-9, "{id}: {row:?}");
            assert!(!row.committed, "{id} is {} m before its stop line", row.hv_distance);
        }
        let no_av = VehicleStateArray { vehicles: states.vehicles[1..].to_vec(), ..Default::default() };
        assert!(planner.conflicts(&no_av).is_empty());
    }
}

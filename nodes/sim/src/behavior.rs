//! How drivers decide their acceleration: IDM behind whatever is ahead on their path, and, at
//! the intersection, constant-speed prediction of the others over T_p seconds with yielding.
//!
//! # Right of way
//! A driver approaching the intersection is *uncommitted*: each sub-step it predicts every
//! vehicle whose route conflicts with its own (constant speed, over the horizon) and checks
//! whether their time windows in the conflict zone overlap its own window "if I go now". It
//! yields (IDM brakes for its stop line) when the overlap is with
//! - a *committed* vehicle: by every driver, whatever its style;
//! - an uncommitted one: always if the driver is **conservative**; if **moderate**, when the
//!   other reaches the zone first (first come, first served; a near tie goes to the vehicle on
//!   the right); never if **aggressive**, who claims the way and brakes only for vehicles
//!   already committed, i.e. when a collision would otherwise be unavoidable.
//!
//! A driver not required to yield *commits* once it could no longer stop comfortably before
//! its stop line ([`CommitRule`], the one statement of that rule: the HVs, the simulator's
//! judgement of the AV and the planner's model of the HVs all call it). Commitments are latched one vehicle at a time within a sub-step and numbered
//! in that order, so two conflicting drivers can never commit at once: the later one sees the
//! earlier as committed and yields. Committed vehicles pass each shared conflict zone in the
//! order they committed: a committed driver stops before a zone until every vehicle that
//! committed earlier and shares it has left it, and it also stops for any vehicle occupying a
//! zone it has not entered yet (the AV, which follows no such rule). Waiting only ever goes
//! from a later commitment to an earlier one, so waits cannot form a cycle; and a vehicle at a
//! standstill before the intersection predicts no arrival and blocks no one. The intersection
//! therefore cannot deadlock on its own, and a vehicle waits only for vehicles that move.

use crate::conflicts::{ConflictTable, Relation, Zone};
use crate::idm::{IdmParams, Leader};
use crate::layout::Layout;
use crate::style::Style;
use crate::vehicle::Vehicle;
use serde::{Deserialize, Serialize};

/// Prediction and yielding settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BehaviorConfig {
    /// Prediction horizon T_p: others entering a conflict zone later than this are ignored [s].
    pub prediction_horizon: f64,
    /// Safety margin added to either side of a time window [s].
    pub time_margin: f64,
    /// Two arrivals closer than this are a tie, settled by right-before-left [s].
    pub tie_window: f64,
    /// Where a yielding vehicle's centre stops, before its first conflict zone [m].
    pub stop_margin: f64,
    /// Extra distance added to the comfortable braking distance when deciding to commit [m].
    pub commit_buffer: f64,
    /// Below this speed a vehicle counts as standing still [m/s].
    pub standstill_speed: f64,
    /// Hardest braking any vehicle can do [m/s²].
    pub max_braking: f64,
}

impl Default for BehaviorConfig {
    fn default() -> Self {
        Self {
            prediction_horizon: 3.0,
            time_margin: 0.5,
            tie_window: 0.5,
            stop_margin: 1.0,
            commit_buffer: 1.0,
            standstill_speed: 0.1,
            max_braking: 8.0,
        }
    }
}

/// The commitment rule, the one place it is written. A vehicle at arc length `s` on a route
/// whose stop line is at `stop_line`, moving at `speed`, has committed once it could no longer
/// stop, braking at `deceleration`, `buffer` metres short of the point where a yielding vehicle
/// halts (`stop_margin` before the stop line) — or once its centre is past the stop line.
///
/// Who uses which deceleration: an HV its own comfortable one ([`CommitRule::human`]); an
/// observer that cannot see an HV's style (the planner) the moderate driver's; the simulator,
/// judging the AV from its motion, the hardest braking any vehicle can do, with no buffer
/// ([`CommitRule::av`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommitRule {
    /// Deceleration the stop would take [m/s²].
    pub deceleration: f64,
    /// Where a yielding vehicle's centre halts, before the stop line [m].
    pub stop_margin: f64,
    /// Extra distance added to the braking distance [m].
    pub buffer: f64,
}

impl CommitRule {
    /// A human driver who brakes comfortably at `comfortable_deceleration` [m/s²].
    pub fn human(config: &BehaviorConfig, comfortable_deceleration: f64) -> Self {
        Self { deceleration: comfortable_deceleration, stop_margin: config.stop_margin, buffer: config.commit_buffer }
    }

    /// The AV as the simulator judges it from its motion: it could not stop even braking at
    /// `max_braking`.
    pub fn av(config: &BehaviorConfig) -> Self {
        Self { deceleration: config.max_braking, stop_margin: config.stop_margin, buffer: 0.0 }
    }

    /// Distance to stop from `speed` at the rule's deceleration [m].
    pub fn braking_distance(&self, speed: f64) -> f64 {
        speed * speed / (2.0 * self.deceleration)
    }

    /// Whether a vehicle at `s` [m] moving at `speed` [m/s] towards `stop_line` [m] has committed.
    pub fn committed(&self, stop_line: f64, s: f64, speed: f64) -> bool {
        s >= stop_line || s >= stop_line - self.stop_margin - self.braking_distance(speed) - self.buffer
    }
}

/// What a driver decided this sub-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Longitudinal acceleration [m/s²].
    pub acceleration: f64,
    /// The driver is committed after this decision.
    pub committed: bool,
    /// The driver is yielding to another vehicle.
    pub yielding: bool,
}

/// The static context every decision needs.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub layout: &'a Layout,
    pub table: &'a ConflictTable,
    pub config: &'a BehaviorConfig,
}

/// Time window [s] in which a vehicle at `s` moving at constant `v` occupies `[z_in, z_out]`.
fn constant_speed_window(s: f64, v: f64, z_in: f64, z_out: f64, standstill: f64) -> Option<(f64, f64)> {
    if s > z_out {
        return None;
    }
    if v < standstill {
        return (s >= z_in).then_some((0.0, f64::INFINITY));
    }
    Some((((z_in - s) / v).max(0.0), (z_out - s) / v))
}

/// Time window [s] in which vehicle `v` occupies `[z_in, z_out]` if it goes now: earliest
/// entry at its full acceleration, latest exit at half of it.
fn go_window(v: &Vehicle, z_in: f64, z_out: f64) -> Option<(f64, f64)> {
    if v.s > z_out {
        return None;
    }
    let p: &IdmParams = &v.idm;
    let speed = v.state.speed;
    Some((
        travel_time(z_in - v.s, speed, p.max_acceleration, p.desired_speed),
        travel_time(z_out - v.s, speed, 0.5 * p.max_acceleration, p.desired_speed),
    ))
}

/// Time [s] to cover `d` [m] from speed `v`, accelerating at `a` up to `v_max` [m/s].
fn travel_time(d: f64, v: f64, a: f64, v_max: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    let v_max = v_max.max(v).max(0.1);
    let t_ramp = (v_max - v) / a;
    let d_ramp = v * t_ramp + 0.5 * a * t_ramp * t_ramp;
    if d <= d_ramp { (-v + (v * v + 2.0 * a * d).sqrt()) / a } else { t_ramp + (d - d_ramp) / v_max }
}

/// The nearest vehicle ahead on vehicle `i`'s own path (same route, a shared approach before
/// the paths separate, or a shared exit lane).
pub fn path_leader(ctx: &Context, vehicles: &[Vehicle], i: usize) -> Option<Leader> {
    let me = &vehicles[i];
    let mut best: Option<Leader> = None;
    for (j, other) in vehicles.iter().enumerate() {
        if j == i {
            continue;
        }
        let centre_gap = match ctx.table.relation(me.route, other.route) {
            Relation::Same => (other.s > me.s).then_some(other.s - me.s),
            Relation::Diverge { a_until, b_until } => {
                (me.s < a_until && other.s > me.s && other.s < b_until).then_some(other.s - me.s)
            }
            Relation::Conflict(Zone { merge: true, .. }) => {
                let u_other = other.s - ctx.layout.route(other.route).exit_start;
                let u_me = me.s - ctx.layout.route(me.route).exit_start;
                (u_other >= 0.0 && u_other > u_me).then_some(u_other - u_me)
            }
            _ => None,
        };
        if let Some(c) = centre_gap {
            let gap = c - 0.5 * (me.length + other.length);
            if best.is_none_or(|b| gap < b.gap) {
                best = Some(Leader { gap, speed: other.state.speed });
            }
        }
    }
    best
}

/// A stationary obstacle for IDM such that the vehicle's centre comes to rest at `stop_at`.
fn stop_point(me: &Vehicle, stop_at: f64) -> Leader {
    Leader { gap: stop_at - me.s + me.idm.jam_distance, speed: 0.0 }
}

/// Whether uncommitted vehicle `i` must give way now.
fn must_yield(ctx: &Context, vehicles: &[Vehicle], i: usize) -> bool {
    let cfg = ctx.config;
    let me = &vehicles[i];
    vehicles.iter().enumerate().any(|(j, other)| {
        if j == i {
            return false;
        }
        let Relation::Conflict(z) = ctx.table.relation(me.route, other.route) else { return false };
        if me.s > z.a_out {
            return false;
        }
        // Committed vehicles are about to go, even from a standstill: predict them accelerating
        // (earliest entry, latest exit at half the acceleration). Others: constant speed.
        let window = if other.committed {
            go_window(other, z.b_in, z.b_out)
        } else {
            constant_speed_window(other.s, other.state.speed, z.b_in, z.b_out, cfg.standstill_speed)
        };
        let Some((j_in, j_out)) = window else {
            return false;
        };
        if j_in > cfg.prediction_horizon {
            return false;
        }
        // My window if I go now.
        let Some((i_in, i_out)) = go_window(me, z.a_in, z.a_out) else { return false };
        let overlap = i_in - cfg.time_margin < j_out && j_in < i_out + cfg.time_margin;
        if !overlap {
            return false;
        }
        if other.committed {
            return true;
        }
        match me.style {
            Style::Conservative => true,
            Style::Aggressive => false,
            Style::Moderate => {
                if j_in + cfg.tie_window < i_in {
                    true
                } else if i_in + cfg.tie_window < j_in {
                    false
                } else {
                    let my_arm = ctx.layout.route(me.route).from;
                    ctx.layout.route(other.route).from == my_arm.on_the_right()
                }
            }
        }
    })
}

/// The nearest conflict zone ahead of committed vehicle `i` that it must not enter yet: one
/// shared with a vehicle that committed earlier and has not left it, or one another vehicle
/// occupies. Returns the arc length of its entry.
fn blocked_zone_ahead(vehicles: &[Vehicle], ctx: &Context, i: usize) -> Option<f64> {
    let me = &vehicles[i];
    let mut nearest: Option<f64> = None;
    for (j, other) in vehicles.iter().enumerate() {
        if j == i {
            continue;
        }
        if let Relation::Conflict(z) = ctx.table.relation(me.route, other.route) {
            if me.s >= z.a_in || other.s > z.b_out || nearest.is_some_and(|n| z.a_in >= n) {
                continue;
            }
            let earlier = other.committed && other.commit_seq < me.commit_seq;
            if earlier || other.s >= z.b_in {
                nearest = Some(z.a_in);
            }
        }
    }
    nearest
}

/// The decision of vehicle `i` for this sub-step (its `committed` flag is read, not written).
pub fn decide(ctx: &Context, vehicles: &[Vehicle], i: usize) -> Decision {
    let cfg = ctx.config;
    let me = &vehicles[i];
    let p = &me.idm;
    let mut leader = path_leader(ctx, vehicles, i);
    let stop_line = ctx.table.stop_line(me.route);
    let mut committed = me.committed;
    let mut yielding = false;
    if me.s < ctx.table.clear_line(me.route) {
        // A driver that has crept past its stop line is in the intersection: it can only go on.
        committed |= me.s >= stop_line;
        if !committed {
            if must_yield(ctx, vehicles, i) {
                yielding = true;
                leader = Leader::nearest(leader, Some(stop_point(me, stop_line - cfg.stop_margin)));
            } else {
                committed =
                    CommitRule::human(cfg, p.comfortable_deceleration).committed(stop_line, me.s, me.state.speed);
            }
        }
        if committed && let Some(z_in) = blocked_zone_ahead(vehicles, ctx, i) {
            yielding = true;
            leader = Leader::nearest(leader, Some(stop_point(me, z_in - cfg.stop_margin)));
        }
    }
    let acceleration = p.acceleration(me.state.speed, leader).clamp(-cfg.max_braking, p.max_acceleration);
    Decision { acceleration, committed, yielding }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn travel_time_matches_kinematics() {
        // From rest at 2 m/s² up to 10 m/s: 25 m takes 5 s, then cruise.
        assert!((travel_time(25.0, 0.0, 2.0, 10.0) - 5.0).abs() < 1e-9);
        assert!((travel_time(35.0, 0.0, 2.0, 10.0) - 6.0).abs() < 1e-9);
        assert!((travel_time(9.0, 0.0, 2.0, 10.0) - 3.0).abs() < 1e-9);
        assert_eq!(travel_time(-1.0, 3.0, 2.0, 10.0), 0.0);
    }

    #[test]
    fn the_commit_point_is_the_braking_distance_margin_and_buffer_before_the_stop_line() {
        let cfg = BehaviorConfig::default();
        let rule = CommitRule::human(&cfg, 2.0);
        // 8 m/s at 2 m/s²: 16 m to stop, + 1 m stop margin + 1 m buffer = 18 m before the line.
        assert_eq!(rule.braking_distance(8.0), 16.0);
        assert!(!rule.committed(100.0, 81.99, 8.0));
        assert!(rule.committed(100.0, 82.0, 8.0));
        // At a standstill: committed only within margin + buffer of the line, and past it.
        assert!(!rule.committed(100.0, 97.9, 0.0));
        assert!(rule.committed(100.0, 98.0, 0.0));
        assert!(rule.committed(100.0, 100.5, 0.0));
        // The AV: hardest braking (8 m/s²), no buffer: 4 m + 1 m before the line at 8 m/s.
        let av = CommitRule::av(&cfg);
        assert!(!av.committed(100.0, 94.99, 8.0));
        assert!(av.committed(100.0, 95.0, 8.0));
    }

    #[test]
    fn constant_speed_windows() {
        assert_eq!(constant_speed_window(0.0, 2.0, 10.0, 20.0, 0.1), Some((5.0, 10.0)));
        assert_eq!(constant_speed_window(15.0, 0.0, 10.0, 20.0, 0.1), Some((0.0, f64::INFINITY)));
        assert_eq!(constant_speed_window(5.0, 0.0, 10.0, 20.0, 0.1), None);
        assert_eq!(constant_speed_window(25.0, 5.0, 10.0, 20.0, 0.1), None);
    }
}

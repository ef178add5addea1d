//! The shield (safe RL by shielding, Alshiekh et al. 2018): before the policy picks, actions
//! whose target speed would put the AV in a conflict zone while an HV may be in it are closed.
//! The check reads the observed states only, through the conflict rows the policy's conflict
//! features come from (`RuleBasedPlanner::crossings`, one per route an HV may still take): for
//! every such crossing, the AV's time window in the zone at the action's target speed against
//! the HV's at its present speed, widened by a margin. An action is closed only when it is the last
//! chance: after it the AV could no longer stop before that zone, and an HV that does not
//! give way would be in it with the AV. SLOW_DOWN is never closed, so some action is always
//! open; nothing is closed once the AV can no longer stop before the zone even now (closing
//! then would halt it inside).

use crate::policy::ConflictRow;
use crate::policy::net::ACTIONS;
use serde::{Deserialize, Serialize};
use socialdrive_params::{Validate, Validator};
use socialdrive_sim::HighLevelAction;
use socialdrive_sim::control::SpeedLadder;
use socialdrive_sim::idm::Leader;
use std::collections::HashMap;

/// The shield's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShieldConfig {
    /// Time added on both sides of each vehicle's window in the zone [s].
    pub margin: f64,
    /// Only zones the AV would reach within this are checked [s].
    pub horizon: f64,
    /// The AV counts as able to stop before a zone when its distance to it exceeds
    /// v·reaction + v²/(2·this) [m/s²].
    pub deceleration: f64,
    /// Time from an action to the braking that the next decisions can ask for [s].
    pub reaction: f64,
    /// Below this an HV counts as standing: it occupies the zone only if already inside [m/s].
    pub standing_speed: f64,
    /// Gap kept to the vehicle ahead on the AV's path once both have stopped [m].
    pub min_gap: f64,
}

impl Default for ShieldConfig {
    /// A 1 s margin, a 6 s horizon (a 9 m/s AV's whole approach from 50 m), 3 m/s² (below
    /// what the AV's speed loop brakes with: 1.67 m/s² per m/s of error) and 0.6 s (the
    /// speed loop's time constant, three decisions at 5 Hz).
    fn default() -> Self {
        Self { margin: 1.0, horizon: 6.0, deceleration: 3.0, reaction: 0.6, standing_speed: 0.5, min_gap: 2.0 }
    }
}

impl Validate for ShieldConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("margin", self.margin, "s");
        v.positive("horizon", self.horizon, "s");
        v.positive("deceleration", self.deceleration, "m/s²");
        v.non_negative("reaction", self.reaction, "s");
        v.non_negative("standing_speed", self.standing_speed, "m/s");
        v.non_negative("min_gap", self.min_gap, "m");
    }
}

/// Distance the AV needs to stop from `speed` [m/s] when braking starts after `delay` [s] [m].
fn stopping_distance(speed: f64, delay: f64, cfg: &ShieldConfig) -> f64 {
    speed * delay + speed * speed / (2.0 * cfg.deceleration)
}

/// Whether holding `target` [m/s] behind `leader` leaves less than the stopping-distance gap:
/// the AV, braking after the reaction time, must stop behind a leader that brakes as hard.
fn too_close(leader: Leader, target: f64, cfg: &ShieldConfig) -> bool {
    let leader_stop = leader.speed.max(0.0).powi(2) / (2.0 * cfg.deceleration);
    leader.gap < stopping_distance(target, cfg.reaction, cfg) - leader_stop + cfg.min_gap
}

/// When a vehicle is in a zone it enters `entry` metres ahead and leaves `exit` metres ahead of
/// it at `speed` [s, s]; `None` when it never gets there (standing outside).
fn window(entry: f64, exit: f64, speed: f64, standing: f64) -> Option<(f64, f64)> {
    if exit <= 0.0 {
        return None; // already through
    }
    if speed < standing {
        return (entry <= 0.0).then_some((0.0, f64::INFINITY));
    }
    Some((entry.max(0.0) / speed, exit / speed))
}

/// Whether the AV, holding `target` [m/s] from where it is now, meets the HV of `c` (at its
/// present speed) in their zone within the horizon. An uncommitted HV that would reach the zone more than the margin
/// after the AV gives way (the simulator's drivers yield to whoever reaches a zone first), so
/// only an HV that is committed or gets there first, or at about the same time, counts.
fn meets(c: &ConflictRow, target: f64, cfg: &ShieldConfig) -> bool {
    let Some((av_in, av_out)) = window(c.av_distance, c.av_exit, target, cfg.standing_speed) else { return false };
    let Some((hv_in, hv_out)) = window(c.hv_distance, c.hv_exit, c.hv_speed, cfg.standing_speed) else { return false };
    let overlap = av_in < hv_out + cfg.margin && hv_in < av_out + cfg.margin;
    let hv_goes = c.committed || hv_in <= av_in + cfg.margin;
    av_in <= cfg.horizon && overlap && hv_goes
}

/// The open actions (SLOW_DOWN, CRUISE, SPEED_UP) for the AV at `av_speed` [m/s] with its
/// target-speed `ladder`, given every crossing of the same states (`RuleBasedPlanner::crossings`:
/// each route an HV may still take is checked) and the HV ahead on the AV's path.
pub fn open_actions(
    crossings: &HashMap<u32, Vec<ConflictRow>>,
    leader: Option<Leader>,
    av_speed: f64,
    ladder: &SpeedLadder,
    cfg: &ShieldConfig,
) -> [bool; ACTIONS] {
    let mut open = [true; ACTIONS];
    for action in [HighLevelAction::Cruise, HighLevelAction::SpeedUp] {
        let mut next = ladder.clone();
        next.apply(action);
        // The AV approaches at the faster of its speed now and the new target: the earlier
        // arrival of the two (it is still braking towards a lower target).
        let target = next.target_speed().max(av_speed);
        let tailgates = leader.is_some_and(|l| too_close(l, target, cfg));
        open[action as usize] = !tailgates
            && !crossings.values().flatten().any(|c| {
                let stop_now = stopping_distance(av_speed, 0.0, cfg) < c.av_distance;
                let stop_next = stopping_distance(target, cfg.reaction, cfg) < c.av_distance;
                stop_now && !stop_next && meets(c, target, cfg)
            });
    }
    open
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(av_distance: f64, hv_distance: f64) -> ConflictRow {
        ConflictRow {
            share: 1.0,
            av_distance,
            hv_distance,
            av_exit: av_distance + 8.0,
            hv_exit: hv_distance + 8.0,
            av_time: 0.0,
            hv_time: 0.0,
            hv_speed: 9.0,
            committed: false,
        }
    }

    fn halted(c: ConflictRow) -> ConflictRow {
        ConflictRow { hv_speed: 0.0, ..c }
    }

    fn ladder(speed: f64) -> SpeedLadder {
        SpeedLadder::new(vec![0.0, 4.5, 9.0], speed)
    }

    /// The AV 15 m from the zone; an HV 13 m from it at 9 m/s (`row`'s speed) (in it from 1.4 to 2.3 s).
    #[test]
    fn only_an_action_after_which_the_av_could_not_stop_for_an_hv_that_goes_first_is_closed() {
        let cfg = ShieldConfig::default();
        let ahead = HashMap::from([(7, vec![row(15.0, 13.0)])]);
        // At 4.5 m/s cruising keeps a stop possible (2.7 + 3.4 m < 15 m); speeding up to 9 m/s
        // does not (5.4 + 13.5 m), and the AV would be in the zone from 1.7 to 2.6 s.
        assert_eq!(open_actions(&ahead, None, 4.5, &ladder(4.5), &cfg), [true, true, false]);
        // At 9 m/s both keep it at 9 m/s: both closed, slowing down stays open.
        assert_eq!(open_actions(&ahead, None, 9.0, &ladder(9.0), &cfg), [true, false, false]);
        // Too close to stop even now (13.5 m > 10 m): nothing is closed.
        assert_eq!(open_actions(&HashMap::from([(7, vec![row(10.0, 8.0)])]), None, 9.0, &ladder(9.0), &cfg), [true; 3]);
        // An HV standing inside the zone closes both.
        assert_eq!(
            open_actions(&HashMap::from([(7, vec![halted(row(15.0, -2.0))])]), None, 9.0, &ladder(9.0), &cfg),
            [true, false, false]
        );
        // One standing outside it, or one already through, closes nothing.
        assert_eq!(
            open_actions(&HashMap::from([(7, vec![halted(row(15.0, 13.0))])]), None, 9.0, &ladder(9.0), &cfg),
            [true; 3]
        );
        let through = ConflictRow { hv_exit: -1.0, ..row(15.0, -9.0) };
        assert_eq!(open_actions(&HashMap::from([(7, vec![through])]), None, 9.0, &ladder(9.0), &cfg), [true; 3]);
        // An HV that would arrive 1.7 s after the AV (in it from 3.3 s) gives way unless committed.
        let later = row(15.0, 30.0);
        assert_eq!(open_actions(&HashMap::from([(7, vec![later])]), None, 9.0, &ladder(9.0), &cfg), [true; 3]);
        let committed = ConflictRow { committed: true, ..later };
        assert_eq!(
            open_actions(&HashMap::from([(7, vec![committed])]), None, 9.0, &ladder(9.0), &cfg),
            [true, false, false]
        );
        // Every route the HV may take is checked, not only the one it reaches soonest.
        let two = HashMap::from([(7, vec![row(15.0, 40.0), row(15.0, 13.0)])]);
        assert_eq!(open_actions(&two, None, 9.0, &ladder(9.0), &cfg), [true, false, false]);
        // A leader 10 m ahead at 4.5 m/s: cruising at 4.5 m/s keeps the gap (2.7 + 3.4 − 3.4 + 2 m),
        // speeding up to 9 m/s does not (5.4 + 13.5 − 3.4 + 2 m).
        let slow = Some(Leader { gap: 10.0, speed: 4.5 });
        assert_eq!(open_actions(&HashMap::new(), slow, 4.5, &ladder(4.5), &cfg), [true, true, false]);
        // Standing 30 m out, speeding up to 4.5 m/s leaves a stop possible: open.
        assert_eq!(
            open_actions(&HashMap::from([(7, vec![row(30.0, 13.0)])]), None, 0.0, &ladder(0.0), &cfg),
            [true; 3]
        );
    }
}

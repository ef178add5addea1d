//! The planner's judgement of HV commitments held to the simulator's own, on recorded states.
//!
//! Episodes of the rule-based AV run sub-step by sub-step; the states the simulator publishes
//! (`VehicleStateArray`, what a recording holds) go into a bag, beside each HV's ground truth:
//! its style, route and the decision the simulator made for it in the next sub-step. The bag
//! is read back and the planner's judgement (`CommitJudgement::moderate`, what
//! `RuleBasedPlanner` uses) is computed from each message alone.
//!
//! What is held, for moderate HVs (the style the planner assumes) deciding while uncommitted:
//! - moving (or past the stop line) and not giving way: the planner says exactly what the
//!   simulator decided, at every sub-step, commitments included;
//! - halted before the stop line: the planner takes them as waiting, so one that commits from a
//!   standstill is judged committed only from the first message in which it moves;
//! - giving way: the simulator keeps them uncommitted whatever their position; the planner,
//!   who cannot see that decision, may judge them committed (counted and printed, not held:
//!   the planner then yields to a driver who is yielding to someone, the cautious side).

use socialdrive_bags::{BagReader, BagWriter, QosProfile, WriterOptions};
use socialdrive_msgs::msg::VehicleStateArray;
use socialdrive_planner::PlannerDriver;
use socialdrive_planner::observed::{CommitJudgement, route_hypotheses};
use socialdrive_sim::style::Style;
use socialdrive_sim::vehicle::Role;
use socialdrive_sim::{SimConfig, Simulator, convert};

const STATES: &str = "/simulator/vehicle_states";
const SEEDS: u64 = 60;

/// What the simulator knew of one uncommitted HV at one sub-step.
#[derive(Debug, Clone, Copy)]
struct Truth {
    /// Index of the states message the decision followed.
    message: usize,
    episode: u64,
    id: u32,
    style: Style,
    route: usize,
    /// The simulator's decision in the sub-step after the message.
    committed: bool,
    yielding: bool,
}

/// Runs the episodes, writes every sub-step's states to a bag at `dir`, returns the truths.
fn record(dir: &std::path::Path) -> (SimConfig, Vec<Truth>) {
    let config = SimConfig::default();
    let mut sim = Simulator::new(config.clone()).unwrap();
    let mut bag = BagWriter::create(dir, WriterOptions::default()).unwrap();
    bag.add_topic::<VehicleStateArray>(STATES, &QosProfile::reliable(10)).unwrap();
    let mut truths = Vec::new();
    let mut message = 0usize;
    for episode in 0..SEEDS {
        sim.reset(episode);
        let mut driver = PlannerDriver::new(&sim);
        loop {
            let states = convert::vehicle_states(&sim, Default::default());
            bag.write(STATES, message as u64 * 1000, &states).unwrap();
            let deciding: Vec<(u32, Style, usize)> = sim
                .vehicles()
                .iter()
                .filter(|v| v.role == Role::Hv && !v.committed && v.s < sim.conflicts().clear_line(v.route))
                .map(|v| (v.id, v.style, v.route))
                .collect();
            let out = sim.advance(&mut driver);
            for (id, style, route) in deciding {
                if let Some((_, d)) = sim.decisions().iter().find(|(i, _)| *i == id) {
                    let (committed, yielding) = (d.committed, d.yielding);
                    truths.push(Truth { message, episode, id, style, route, committed, yielding });
                }
            }
            message += 1;
            if out.is_some_and(|o| o.done) {
                break;
            }
        }
    }
    bag.finish().unwrap();
    (config, truths)
}

#[test]
fn the_planner_judges_commitments_as_the_simulator_decides_them() {
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("states");
    let (config, truths) = record(&bag_dir);
    let messages: Vec<VehicleStateArray> =
        BagReader::open(&bag_dir).unwrap().messages(STATES).map(|m| m.unwrap().1).collect();
    let sim = Simulator::new(config.clone()).unwrap();
    let (layout, table) = (sim.layout(), sim.conflicts());
    let judgement = CommitJudgement::moderate(&config);
    // The planner's judgement of HV `id` on `route` from message `k` alone.
    let judge = |k: usize, id: u32, route: usize| -> Option<(bool, bool)> {
        let v = messages[k].vehicles.iter().find(|v| v.id == id)?;
        let h = route_hypotheses(layout, v).into_iter().find(|h| h.route == route)?;
        let halted = v.speed < config.behavior.standstill_speed && h.s < table.stop_line(route);
        Some((judgement.looks_committed(table, route, h.s, v.speed), halted))
    };

    let (mut compared, mut commitments, mut from_standstill, mut giving_way, mut judged_committed_giving_way) =
        (0u32, 0u32, 0u32, 0u32, 0u32);
    let mut max_wait = 0usize;
    let moderate = truths.iter().filter(|t| t.style == Style::Moderate);
    for t in moderate {
        let (judged, halted) = judge(t.message, t.id, t.route).expect("the HV is on its route in the message");
        // (`yielding` with `committed` is a driver that crept past its stop line this sub-step
        // and halts for a blocked zone: it has committed, and is compared below.)
        if t.yielding && !t.committed {
            giving_way += 1;
            judged_committed_giving_way += u32::from(judged);
            continue;
        }
        if !halted {
            compared += 1;
            assert_eq!(
                judged, t.committed,
                "episode {} HV {} at message {}: the planner judges committed = {judged}, the simulator decided {}",
                t.episode, t.id, t.message, t.committed
            );
        }
        if t.committed {
            commitments += 1;
            if halted {
                // Committed from a standstill: judged committed from the first message in which
                // it moves (it may stay halted a while, behind a queue or a blocked zone).
                from_standstill += 1;
                let start = (t.message..messages.len())
                    .map_while(|k| judge(k, t.id, t.route).map(|j| (k, j)))
                    .find(|(_, (_, halted))| !halted);
                if let Some((k, (judged, _))) = start {
                    assert!(
                        judged,
                        "HV {} (episode {}) moves at message {k} and is not judged committed",
                        t.id, t.episode
                    );
                    max_wait = max_wait.max(k - t.message);
                }
            }
        }
    }
    println!(
        "moderate HVs over {SEEDS} episodes: {compared} decisions compared, {commitments} commitments \
         ({from_standstill} from a standstill, judged committed once moving, at most {max_wait} sub-steps later); \
         {giving_way} giving-way decisions, {judged_committed_giving_way} of them judged committed by the planner"
    );
    assert!(compared > 5_000 && commitments > 50 && from_standstill > 0, "too few cases to mean anything");
}

#[test]
fn one_rule_for_all_three_judges() {
    // The HVs' rule and the planner's are the same function with the same inputs: a moving
    // moderate HV 1 m inside the commit point is committed for both, 1 cm outside for neither.
    let config = SimConfig::default();
    let sim = Simulator::new(config.clone()).unwrap();
    let table = sim.conflicts();
    let rule =
        socialdrive_sim::behavior::CommitRule::human(&config.behavior, config.styles.moderate.comfortable_deceleration);
    let judgement = CommitJudgement::moderate(&config);
    let route = 0;
    let (stop, v) = (table.stop_line(route), 6.0);
    let point = stop - config.behavior.stop_margin - rule.braking_distance(v) - config.behavior.commit_buffer;
    for (s, expected) in [(point + 1.0, true), (point - 0.01, false)] {
        assert_eq!(rule.committed(stop, s, v), expected);
        assert_eq!(judgement.looks_committed(table, route, s, v), expected);
    }
    // Halted 0.5 m before the stop line: the rule alone says committed (a driver free to go
    // would go), the observer says waiting.
    assert!(rule.committed(stop, stop - 0.5, 0.0));
    assert!(!judgement.looks_committed(table, route, stop - 0.5, 0.0));
}

//! The whole pipeline — simulator and rule-based planner — in lockstep in one thread, emitting
//! every message the two ROS 2 nodes publish in synchronous mode, in the same order and with
//! the same stamps: per sub-step `/clock`, `/simulator/vehicle_states`, `/planner/control`,
//! `/planner/action`; per policy step `/simulator/step`, `/simulator/hv_trajectories`,
//! `/simulator/ground_truth`. It is how bags are made without DDS (`socialdrive rollout`) and
//! what bag regression tests compare recordings with; a test holds it to the DDS nodes.

use crate::rule_based::{RuleBasedPlanner, command_messages};
use socialdrive_msgs::msg;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_params::ParamsErrors;
use socialdrive_sim::convert::{self, nanos_from_time, time_from_secs};
use socialdrive_sim::metrics::{EpisodeReport, EpisodeTally};
use socialdrive_sim::{AvCommand, SimConfig, Simulator};

/// One message of the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub enum PipelineMessage {
    Clock(Clock),
    VehicleStates(msg::VehicleStateArray),
    Control(msg::ControlCommand),
    Action(msg::HighLevelAction),
    Step(msg::StepOutcome),
    HvTrajectories(msg::HvTrajectoryArray),
    GroundTruth(msg::GroundTruthArray),
}

impl PipelineMessage {
    /// The topic the default launch publishes it on.
    pub fn topic(&self) -> &'static str {
        match self {
            PipelineMessage::Clock(_) => "/clock",
            PipelineMessage::VehicleStates(_) => "/simulator/vehicle_states",
            PipelineMessage::Control(_) => "/planner/control",
            PipelineMessage::Action(_) => "/planner/action",
            PipelineMessage::Step(_) => "/simulator/step",
            PipelineMessage::HvTrajectories(_) => "/simulator/hv_trajectories",
            PipelineMessage::GroundTruth(_) => "/simulator/ground_truth",
        }
    }

    /// Its stamp (simulated time) [ns].
    pub fn stamp_ns(&self) -> u64 {
        nanos_from_time(match self {
            PipelineMessage::Clock(m) => &m.clock,
            PipelineMessage::VehicleStates(m) => &m.header.stamp,
            PipelineMessage::Control(m) => &m.header.stamp,
            PipelineMessage::Action(m) => &m.header.stamp,
            PipelineMessage::Step(m) => &m.header.stamp,
            PipelineMessage::HvTrajectories(m) => &m.header.stamp,
            PipelineMessage::GroundTruth(m) => &m.header.stamp,
        })
    }
}

/// Runs `episodes` episodes from `config.seed` (episode k: seed + k), handing every message to
/// `sink`; returns each episode's report. `cruise_band` is the planner's CRUISE band [m/s²].
pub fn run_lockstep(
    config: SimConfig,
    episodes: u32,
    cruise_band: f64,
    mut sink: impl FnMut(PipelineMessage),
) -> Result<Vec<EpisodeReport>, ParamsErrors> {
    let base_seed = config.seed;
    let mut sim = Simulator::new(config)?;
    let mut planner = RuleBasedPlanner::new(sim.config());
    let spp = sim.config().substeps_per_step() as u64;
    let dt = sim.config().dt();
    let phi = sim.config().reward.phi;
    let mut offset = 0.0; // sim time at the start of the current episode [s]
    let mut reports = Vec::new();
    for episode in 0..episodes {
        let seed = base_seed.wrapping_add(u64::from(episode));
        if episode > 0 {
            sim.reset(seed);
            planner.reset();
        }
        let mut tally = EpisodeTally::default();
        let mut substep = 0u64;
        loop {
            let stamp = time_from_secs(offset + sim.time());
            sink(PipelineMessage::Clock(Clock { clock: stamp.clone() }));
            let states = convert::vehicle_states(&sim, stamp);
            let cmd = sim.av().is_some().then(|| {
                let (control, _) = planner.control_or_brake(&states, dt);
                let (command, action) = command_messages(&states.header, control, cruise_band);
                (control, command, action)
            });
            sink(PipelineMessage::VehicleStates(states));
            if let Some((_, command, action)) = &cmd {
                sink(PipelineMessage::Control(command.clone()));
                sink(PipelineMessage::Action(action.clone()));
            }
            sim.substep(cmd.map(|(control, _, _)| AvCommand { control, committed: None }));
            substep += 1;
            if substep.is_multiple_of(spp) {
                let out = sim.end_step();
                tally.add(&out, sim.av().map_or(0.0, |av| av.state.speed));
                let end = time_from_secs(offset + sim.time());
                sink(PipelineMessage::Step(convert::step_outcome(&out, phi, end.clone())));
                sink(PipelineMessage::HvTrajectories(convert::hv_trajectories(&sim, end.clone())));
                sink(PipelineMessage::GroundTruth(convert::ground_truth(&sim, end)));
                if out.done {
                    reports.push(tally.finish(seed, &out, &sim.stats()));
                    offset += sim.time() + dt;
                    break;
                }
            }
        }
    }
    Ok(reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_come_in_node_order_with_rising_stamps() {
        let mut msgs = Vec::new();
        let reports = run_lockstep(SimConfig { seed: 3, ..Default::default() }, 2, 0.1, |m| msgs.push(m)).unwrap();
        assert_eq!(reports.len(), 2);
        let substeps: u32 = reports.iter().map(|r| r.steps * 15).sum();
        let count = |t: &str| msgs.iter().filter(|m| m.topic() == t).count() as u32;
        assert_eq!(count("/clock"), substeps);
        assert_eq!(count("/planner/control"), substeps);
        assert_eq!(count("/simulator/step"), reports.iter().map(|r| r.steps).sum::<u32>());
        // Each sub-step: clock, states, control, action, all with one stamp.
        for w in msgs.windows(4).filter(|w| matches!(w[0], PipelineMessage::Clock(_))) {
            assert!(matches!(w[1], PipelineMessage::VehicleStates(_)));
            assert!(matches!(w[2], PipelineMessage::Control(_)) && matches!(w[3], PipelineMessage::Action(_)));
            assert!(w.iter().all(|m| m.stamp_ns() == w[0].stamp_ns()));
        }
        let clocks: Vec<u64> = msgs.iter().filter(|m| m.topic() == "/clock").map(|m| m.stamp_ns()).collect();
        assert!(clocks.windows(2).all(|w| w[0] < w[1]), "sim time is monotonic across episodes");
    }
}

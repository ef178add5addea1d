//! `socialdrive rollout`: the simulator and the rule-based planner in lockstep, in-process,
//! written to a bag with exactly the topics, types, stamps and QoS a recording of
//! `socialdrive launch` holds (the log time of each message is its stamp).

use anyhow::Context as _;
use socialdrive_bags::{BagSummary, BagWriter, QosProfile, WriterOptions};
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_planner::lockstep::{PipelineMessage, run_lockstep};
use socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND;
use socialdrive_ros::recorder::qos_map::socialdrive_bag_qos;
use socialdrive_sim::SimConfig;
use socialdrive_sim::metrics::EpisodeReport;
use std::path::Path;

fn add<M: RosMessage>(w: &mut BagWriter, topic: &str) -> anyhow::Result<()> {
    let qos = socialdrive_bag_qos(topic, M::TYPE_NAME).unwrap_or_else(|| QosProfile::reliable(10));
    w.add_topic::<M>(topic, &qos)?;
    Ok(())
}

/// Runs `episodes` episodes from `config.seed` and writes them to the bag directory `out`.
pub fn rollout(
    config: SimConfig,
    episodes: u32,
    out: &Path,
    options: WriterOptions,
) -> anyhow::Result<(Vec<EpisodeReport>, BagSummary)> {
    let mut w = BagWriter::create(out, options).with_context(|| format!("creating the bag {}", out.display()))?;
    add::<Clock>(&mut w, "/clock")?;
    add::<msg::VehicleStateArray>(&mut w, "/simulator/vehicle_states")?;
    add::<msg::ControlCommand>(&mut w, "/planner/control")?;
    add::<msg::HighLevelAction>(&mut w, "/planner/action")?;
    add::<msg::StepOutcome>(&mut w, "/simulator/step")?;
    add::<msg::HvTrajectoryArray>(&mut w, "/simulator/hv_trajectories")?;
    add::<msg::GroundTruthArray>(&mut w, "/simulator/ground_truth")?;
    let mut error = None;
    let reports = run_lockstep(config, episodes, DEFAULT_CRUISE_BAND, |m| {
        if error.is_some() {
            return;
        }
        let (topic, t) = (m.topic(), m.stamp_ns());
        let r = match &m {
            PipelineMessage::Clock(x) => w.write(topic, t, x),
            PipelineMessage::VehicleStates(x) => w.write(topic, t, x),
            PipelineMessage::Control(x) => w.write(topic, t, x),
            PipelineMessage::Action(x) => w.write(topic, t, x),
            PipelineMessage::Step(x) => w.write(topic, t, x),
            PipelineMessage::HvTrajectories(x) => w.write(topic, t, x),
            PipelineMessage::GroundTruth(x) => w.write(topic, t, x),
        };
        error = r.err();
    })?;
    if let Some(e) = error {
        return Err(e).context("writing the bag");
    }
    Ok((reports, w.finish()?))
}

//! `socialdrive rollout`: the simulator, the DPL encoder (for a policy with latents) and the
//! planner in lockstep, in-process, written to a bag with exactly the topics, types, stamps and
//! QoS a recording of `socialdrive launch` holds, the scene markers included (the log time of
//! each message is its stamp).

use anyhow::Context as _;
use socialdrive_bags::{BagSummary, BagWriter, QosProfile, WriterOptions};
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, PipelineOptions, run_pipeline_with};
use socialdrive_ros::recorder::qos_map::socialdrive_bag_qos;
use socialdrive_sim::SimConfig;
use socialdrive_sim::metrics::EpisodeReport;
use std::path::Path;

fn add<M: RosMessage>(w: &mut BagWriter, topic: &str) -> anyhow::Result<()> {
    let qos = socialdrive_bag_qos(topic, M::TYPE_NAME).unwrap_or_else(|| QosProfile::reliable(10));
    w.add_topic::<M>(topic, &qos)?;
    Ok(())
}

/// What a recording holds besides the topics every run has.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecordingTopics {
    /// `/dpl/latents` (a DPL encoder runs).
    pub latents: bool,
    /// The scene: `/simulator/markers`, `/simulator/map_markers`.
    pub markers: bool,
    /// `/planner/attention_markers` (a learned policy, with `markers`).
    pub attention: bool,
}

/// The writer settings of the training rollouts' bags: zstd at its default level, 1 MiB
/// chunks closed by size alone. The writer's default also closes a chunk after 1 s of log
/// time, which bounds what a killed recorder loses; a killed training run redoes its rollout
/// instead, and in a rollout bag (simulated log times) the second makes every chunk small.
/// Measured by `socialdrive bench bags --episodes 40` (`docs/results/bench_bags.json`, two
/// sittings): without it writing takes about a fifth less time, reading back about the same,
/// and the file is 13 % smaller; zstd's higher levels save 2–4 % of the size for 3–50 times
/// the write time.
pub fn rollout_writer_options() -> socialdrive_bags::WriterOptions {
    socialdrive_bags::WriterOptions { max_chunk_duration_ns: None, ..Default::default() }
}

/// Adds the topics of a recording without the scene (`/dpl/latents` too when a DPL encoder
/// runs): what training rollouts write.
pub fn add_topics(w: &mut BagWriter, with_latents: bool) -> anyhow::Result<()> {
    add_recording_topics(w, RecordingTopics { latents: with_latents, ..Default::default() })
}

/// Adds the topics of a recording.
pub fn add_recording_topics(w: &mut BagWriter, topics: RecordingTopics) -> anyhow::Result<()> {
    add::<Clock>(w, "/clock")?;
    add::<msg::VehicleStateArray>(w, "/simulator/vehicle_states")?;
    add::<msg::ControlCommand>(w, "/planner/control")?;
    add::<msg::HighLevelAction>(w, "/planner/action")?;
    add::<msg::StepOutcome>(w, "/simulator/step")?;
    add::<msg::HvTrajectoryArray>(w, "/simulator/hv_trajectories")?;
    add::<msg::GroundTruthArray>(w, "/simulator/ground_truth")?;
    if topics.latents {
        add::<msg::DrivingPriorArray>(w, "/dpl/latents")?;
    }
    if topics.markers {
        add::<MarkerArray>(w, "/simulator/markers")?;
        add::<MarkerArray>(w, "/simulator/map_markers")?;
        if topics.attention {
            add::<MarkerArray>(w, "/planner/attention_markers")?;
        }
    }
    Ok(())
}

/// Writes one pipeline message on its topic, log time = stamp.
pub fn write_message(w: &mut BagWriter, m: &PipelineMessage) -> Result<(), socialdrive_bags::BagError> {
    let (topic, t) = (m.topic(), m.stamp_ns());
    match m {
        PipelineMessage::Clock(x) => w.write(topic, t, x),
        PipelineMessage::VehicleStates(x) => w.write(topic, t, x),
        PipelineMessage::Control(x) => w.write(topic, t, x),
        PipelineMessage::Action(x) => w.write(topic, t, x),
        PipelineMessage::Step(x) => w.write(topic, t, x),
        PipelineMessage::HvTrajectories(x) => w.write(topic, t, x),
        PipelineMessage::GroundTruth(x) => w.write(topic, t, x),
        PipelineMessage::Latents(x) => w.write(topic, t, x),
        PipelineMessage::Markers(x) | PipelineMessage::MapMarkers(x) | PipelineMessage::AttentionMarkers(x) => {
            w.write(topic, t, x)
        }
    }
}

/// Runs `episodes` episodes from `config.seed` and writes them to the bag directory `out`,
/// with the scene markers, as a launch records them.
pub fn rollout(
    config: SimConfig,
    episodes: u32,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    out: &Path,
    options: WriterOptions,
) -> anyhow::Result<(Vec<EpisodeReport>, BagSummary)> {
    rollout_with(config, episodes, planner, dpl, 1, out, options)
}

/// [`rollout`] with the DPL encoding every `latent_refresh` windows messages, as a DPL node
/// with that `node.refresh_decisions` does.
pub fn rollout_with(
    config: SimConfig,
    episodes: u32,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    latent_refresh: u32,
    out: &Path,
    options: WriterOptions,
) -> anyhow::Result<(Vec<EpisodeReport>, BagSummary)> {
    let mut w = BagWriter::create(out, options).with_context(|| format!("creating the bag {}", out.display()))?;
    let attention = matches!(planner, AvPlanner::Learned(_));
    add_recording_topics(&mut w, RecordingTopics { latents: dpl.is_some(), markers: true, attention })?;
    let mut error = None;
    let reports =
        run_pipeline_with(config, episodes, planner, dpl, PipelineOptions { markers: true, latent_refresh }, |m| {
            if error.is_none() {
                error = write_message(&mut w, &m).err();
            }
        })?;
    if let Some(e) = error {
        return Err(e).context("writing the bag");
    }
    Ok((reports, w.finish()?))
}

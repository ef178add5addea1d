//! `socialdrive eval`: the policy on unseen seeds, in-process, measured from the pipeline's
//! messages by `socialdrive_planner::eval` (the same code measures a DDS recording).

use crate::policy_spec::PolicySpec;
use socialdrive_dpl::DplEncoder;
use socialdrive_planner::eval::{EpisodeMetrics, Evaluator};
use socialdrive_planner::learned::LearnedConfig;
use socialdrive_planner::lockstep::{PipelineMessage, PipelineOptions, run_pipeline_with};
use socialdrive_sim::SimConfig;

/// Runs `episodes` episodes from `config.seed` with `policy` (greedy actions), calling
/// `on_episode` after each.
pub fn evaluate(
    config: SimConfig,
    policy: &PolicySpec,
    dpl: Option<&DplEncoder>,
    episodes: u32,
    on_episode: impl FnMut(&EpisodeMetrics),
) -> anyhow::Result<Vec<EpisodeMetrics>> {
    evaluate_with(config, policy, dpl, episodes, LearnedConfig::default(), PipelineOptions::default(), on_episode)
}

/// As [`evaluate`], with the learned planner's settings (`Sample` selection: a sampled
/// evaluation with its seed) and the pipeline's (the DPL's latent refresh).
pub fn evaluate_with(
    config: SimConfig,
    policy: &PolicySpec,
    dpl: Option<&DplEncoder>,
    episodes: u32,
    learned: LearnedConfig,
    pipeline: PipelineOptions,
    mut on_episode: impl FnMut(&EpisodeMetrics),
) -> anyhow::Result<Vec<EpisodeMetrics>> {
    let mut planner = policy.planner(&config, learned)?;
    let mut evaluator = Evaluator::new(&config, policy.needs_latents());
    let mut seen = 0;
    run_pipeline_with(config, episodes, &mut planner, dpl, pipeline, |m| {
        evaluator.observe(&m);
        if let PipelineMessage::Step(s) = &m
            && s.done
        {
            on_episode(&evaluator.episodes()[seen]);
            seen += 1;
        }
    })?;
    Ok(evaluator.into_episodes())
}

/// The pipeline messages of a recording, in the order the in-process pipeline emits them:
/// by stamp, and within a stamp the end of a policy step (step, windows, ground truth, latents)
/// before the next sub-step (clock, states, control, action). Sync mode's repeats of a states
/// message (and of its answer) are dropped.
pub fn recorded_messages(bag: &std::path::Path) -> anyhow::Result<Vec<PipelineMessage>> {
    use socialdrive_msgs::msg;
    let reader = socialdrive_bags::BagReader::open(bag)?;
    let mut all: Vec<(u64, u8, PipelineMessage)> = Vec::new();
    fn push<M: socialdrive_msgs::RosMessage + PartialEq + Clone>(
        reader: &socialdrive_bags::BagReader,
        topic: &str,
        rank: u8,
        wrap: fn(M) -> PipelineMessage,
        all: &mut Vec<(u64, u8, PipelineMessage)>,
    ) -> anyhow::Result<()> {
        if reader.topic(topic).is_none() {
            return Ok(());
        }
        let mut last: Option<M> = None;
        for m in reader.messages::<M>(topic) {
            let (_, m) = m?;
            if last.as_ref() == Some(&m) {
                continue;
            }
            last = Some(m);
            let w = wrap(last.clone().expect("set above"));
            all.push((w.stamp_ns(), rank, w));
        }
        Ok(())
    }
    push::<msg::StepOutcome>(&reader, "/simulator/step", 0, PipelineMessage::Step, &mut all)?;
    push::<msg::HvTrajectoryArray>(
        &reader,
        "/simulator/hv_trajectories",
        1,
        PipelineMessage::HvTrajectories,
        &mut all,
    )?;
    push::<msg::GroundTruthArray>(&reader, "/simulator/ground_truth", 2, PipelineMessage::GroundTruth, &mut all)?;
    push::<msg::DrivingPriorArray>(&reader, "/dpl/latents", 3, PipelineMessage::Latents, &mut all)?;
    push::<msg::VehicleStateArray>(&reader, "/simulator/vehicle_states", 5, PipelineMessage::VehicleStates, &mut all)?;
    push::<msg::ControlCommand>(&reader, "/planner/control", 6, PipelineMessage::Control, &mut all)?;
    push::<msg::HighLevelAction>(&reader, "/planner/action", 7, PipelineMessage::Action, &mut all)?;
    anyhow::ensure!(
        all.iter().any(|(_, r, _)| *r == 0),
        "{}: no /simulator/step messages: not a recording of socialdrive's topics",
        bag.display()
    );
    all.sort_by_key(|(stamp, rank, _)| (*stamp, *rank));
    Ok(all.into_iter().map(|(_, _, m)| m).collect())
}

/// Measures a recording with the evaluator (`config` gives the scenario's geometry and the
/// first seed).
pub fn evaluate_recording(
    config: &SimConfig,
    expects_latents: bool,
    bag: &std::path::Path,
) -> anyhow::Result<Vec<EpisodeMetrics>> {
    let mut evaluator = Evaluator::new(config, expects_latents);
    for m in recorded_messages(bag)? {
        evaluator.observe(&m);
    }
    Ok(evaluator.into_episodes())
}

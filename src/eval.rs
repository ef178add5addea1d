//! `socialdrive eval`: the policy on unseen seeds, in-process, measured from the pipeline's
//! messages by `socialdrive_planner::eval` (the same code measures a DDS recording).

use crate::policy_spec::PolicySpec;
use socialdrive_dpl::DplEncoder;
use socialdrive_planner::eval::{EpisodeMetrics, Evaluator};
use socialdrive_planner::learned::LearnedConfig;
use socialdrive_planner::lockstep::{PipelineMessage, run_pipeline};
use socialdrive_sim::SimConfig;

/// Runs `episodes` episodes from `config.seed` with `policy`, calling `on_episode` after each.
pub fn evaluate(
    config: SimConfig,
    policy: &PolicySpec,
    dpl: Option<&DplEncoder>,
    episodes: u32,
    mut on_episode: impl FnMut(&EpisodeMetrics),
) -> anyhow::Result<Vec<EpisodeMetrics>> {
    let mut planner = policy.planner(&config, LearnedConfig::default())?;
    let mut evaluator = Evaluator::new(&config, policy.needs_latents());
    let mut seen = 0;
    run_pipeline(config, episodes, &mut planner, dpl, |m| {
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

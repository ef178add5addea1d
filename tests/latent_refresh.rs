//! The in-process pipeline's latent refresh (`PipelineOptions::latent_refresh`, the DPL node's
//! `node.refresh_decisions`): every windows message still gets latents for each of its HVs,
//! a new episode's vehicles are encoded at once, and the encoder runs on a fraction of the
//! messages. (tests/learned_dds.rs holds the DPL node to it over DDS.)

use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg::{DrivingPriorArray, HvTrajectoryArray};
use socialdrive_planner::lockstep::{
    AvPlanner, PipelineMessage, PipelineOptions, dpl_windows_encoded, run_pipeline_with,
};
use socialdrive_sim::SimConfig;
use std::path::Path;

/// The windows and latents of `episodes` rule-based episodes from seed 40 (the rule-based AV
/// reads no latents, so every refresh setting sees the same windows), the first windows
/// message of each episode, and the windows the encoder encoded.
fn run(refresh: u32, episodes: u32) -> (Vec<HvTrajectoryArray>, Vec<DrivingPriorArray>, Vec<usize>, u64) {
    let dpl =
        DplEncoder::from_checkpoint(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models/dpl/dpl.safetensors")).unwrap();
    let config = SimConfig { seed: 40, ..Default::default() };
    let mut planner = AvPlanner::rule(&config, 0.1);
    let (mut windows, mut latents, mut starts) = (Vec::new(), Vec::new(), vec![0]);
    let before = dpl_windows_encoded();
    let options = PipelineOptions { latent_refresh: refresh, ..Default::default() };
    run_pipeline_with(config, episodes, &mut planner, Some(&dpl), options, |m| match m {
        PipelineMessage::HvTrajectories(t) => windows.push(t),
        PipelineMessage::Latents(l) => latents.push(l),
        // The episode's last windows follow its final step; the next episode's first come after.
        PipelineMessage::Step(s) if s.done => starts.push(windows.len() + 1),
        _ => {}
    })
    .unwrap();
    starts.pop();
    (windows, latents, starts, dpl_windows_encoded() - before)
}

#[test]
fn refreshed_latents_cover_every_hv_and_a_new_episode_is_encoded_at_once() {
    let (windows, fresh, starts, every) = run(1, 3);
    let (same_windows, refreshed, _, encoded) = run(5, 3);
    assert_eq!(windows, same_windows);
    assert_eq!(starts.len(), 3);
    assert_eq!((fresh.len(), refreshed.len()), (windows.len(), windows.len()), "latents for every windows message");
    for ((w, f), r) in windows.iter().zip(&fresh).zip(&refreshed) {
        assert_eq!(r.header.stamp, w.header.stamp, "stamped like the windows they answer");
        let ids = |l: &DrivingPriorArray| l.priors.iter().map(|p| p.id).collect::<Vec<_>>();
        assert_eq!(ids(r), w.trajectories.iter().map(|t| t.id).collect::<Vec<_>>(), "every HV, in order");
        assert_eq!(ids(r), ids(f));
    }
    for &k in &starts {
        assert_eq!(refreshed[k], fresh[k], "the first windows of an episode are encoded (message {k})");
    }
    let carried = fresh.iter().zip(&refreshed).filter(|(f, r)| f != r).count();
    assert!(carried > windows.len() / 2, "{carried} of {} carried over", windows.len());
    assert!(encoded > 0 && encoded * 2 < every, "{encoded} of {every} windows encoded");
}

//! Bags → episodes: a bag written by the in-process pipeline with the learned planner gives
//! back exactly the decisions the planner published and the rewards of the steps; bags with
//! missing topics, wrong types or schemas, or inconsistent rewards are refused, naming them.

use candle_core::{Device, Tensor};
use socialdrive_bags::{BagWriter, QosProfile, WriterOptions};
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg;
use socialdrive_planner::learned::{ActionSelection, LearnedConfig, LearnedPlanner};
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, run_pipeline};
use socialdrive_planner::policy::{PolicyBatch, PolicyConfig, PolicyFile, PolicyInput, PolicyNet};
use socialdrive_sim::SimConfig;
use socialdrive_sim::metrics::EpisodeReport;
use socialdrive_trainer::{EpisodeEnd, TrainerError, TransitionConfig, read_bag};
use std::path::{Path, PathBuf};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

fn add<M: RosMessage>(w: &mut BagWriter, topic: &str) {
    w.add_topic::<M>(topic, &QosProfile::reliable(10)).unwrap();
}

/// What the pipeline published besides the bag.
struct Published {
    actions: Vec<msg::HighLevelAction>,
    steps: Vec<msg::StepOutcome>,
    reports: Vec<EpisodeReport>,
}

/// Runs `episodes` episodes with a sampling learned planner (PA-PPO's network, untrained) and
/// the shipped DPL encoder, writing the trainer's topics; `keep` may alter or drop a message.
fn pipeline_bag(
    dir: &Path,
    sim: &SimConfig,
    episodes: u32,
    keep: impl FnMut(&mut PipelineMessage) -> bool,
) -> Published {
    pipeline_bag_of(dir, sim, episodes, false, keep)
}

/// [`pipeline_bag`], the policy behind the shield when `shield`.
fn pipeline_bag_of(
    dir: &Path,
    sim: &SimConfig,
    episodes: u32,
    shield: bool,
    mut keep: impl FnMut(&mut PipelineMessage) -> bool,
) -> Published {
    let dpl = DplEncoder::from_checkpoint(&repo("models/dpl/dpl.safetensors")).unwrap();
    let config = PolicyConfig { latent_size: dpl.model().config.latent_size, shield, ..Default::default() };
    let policy = PolicyFile {
        net: PolicyNet::init(&config, 3, &Device::Cpu).unwrap(),
        version: 4,
        dpl_weights: None,
        reward: None,
    };
    let learned = LearnedConfig { action_selection: ActionSelection::Sample, seed: 17, ..Default::default() };
    let mut planner = AvPlanner::Learned(Box::new(LearnedPlanner::new(sim, policy, learned)));
    let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
    add::<msg::VehicleStateArray>(&mut w, "/simulator/vehicle_states");
    add::<msg::HighLevelAction>(&mut w, "/planner/action");
    add::<msg::StepOutcome>(&mut w, "/simulator/step");
    add::<msg::HvTrajectoryArray>(&mut w, "/simulator/hv_trajectories");
    add::<msg::DrivingPriorArray>(&mut w, "/dpl/latents");
    let mut published = Published { actions: Vec::new(), steps: Vec::new(), reports: Vec::new() };
    published.reports = run_pipeline(sim.clone(), episodes, &mut planner, Some(&dpl), |mut m| {
        match &m {
            PipelineMessage::Action(a) => published.actions.push(a.clone()),
            PipelineMessage::Step(s) => published.steps.push(s.clone()),
            _ => {}
        }
        if !keep(&mut m) {
            return;
        }
        let (topic, t) = (m.topic(), m.stamp_ns());
        match &m {
            PipelineMessage::VehicleStates(x) => w.write(topic, t, x).unwrap(),
            PipelineMessage::Action(x) => w.write(topic, t, x).unwrap(),
            PipelineMessage::Step(x) => w.write(topic, t, x).unwrap(),
            PipelineMessage::HvTrajectories(x) => w.write(topic, t, x).unwrap(),
            PipelineMessage::Latents(x) => w.write(topic, t, x).unwrap(),
            _ => {}
        }
    })
    .unwrap();
    w.finish().unwrap();
    published
}

/// Log-probabilities of the taken actions, entropies, values and every action's log-probability
/// under the network `pipeline_bag` drove with (PA-PPO's, seed 3), for rebuilt transitions.
#[allow(clippy::type_complexity)]
fn evaluate_with_the_pipelines_network(
    transitions: &[&socialdrive_trainer::Transition],
) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<Vec<f32>>) {
    let dpl = DplEncoder::from_checkpoint(&repo("models/dpl/dpl.safetensors")).unwrap();
    let config = PolicyConfig { latent_size: dpl.model().config.latent_size, ..Default::default() };
    let net = PolicyNet::init(&config, 3, &Device::Cpu).unwrap();
    let inputs: Vec<&PolicyInput> = transitions.iter().map(|t| &t.input).collect();
    let batch = PolicyBatch::new(&config, &inputs, &Device::Cpu).unwrap();
    let actions =
        Tensor::from_vec(transitions.iter().map(|t| t.action).collect::<Vec<u32>>(), inputs.len(), &Device::Cpu)
            .unwrap();
    let e = net.evaluation(&batch, &actions).unwrap();
    (
        e.log_prob.to_vec1().unwrap(),
        e.entropy.to_vec1().unwrap(),
        e.value.to_vec1().unwrap(),
        e.log_probs.to_vec2().unwrap(),
    )
}

fn sim() -> SimConfig {
    SimConfig { seed: 21, ..Default::default() }
}

fn transition_config(sim: &SimConfig, phi: f64) -> TransitionConfig {
    let dpl = DplEncoder::from_checkpoint(&repo("models/dpl/dpl.safetensors")).unwrap();
    let policy = PolicyConfig { latent_size: dpl.model().config.latent_size, ..Default::default() };
    TransitionConfig::for_scenario(phi, &policy, 1e-9, sim)
}

#[test]
fn a_pipeline_bag_gives_the_planners_decisions_and_the_steps_rewards() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let published = pipeline_bag(&bag, &sim, 3, |_| true);
    let tc = transition_config(&sim, sim.reward.phi);
    let started = std::time::Instant::now();
    let read = read_bag(&bag, &tc).unwrap();
    let read_s = started.elapsed().as_secs_f64();
    assert_eq!((read.incomplete_episodes, read.fallback_episodes), (0, 0));
    assert_eq!(read.episodes.len(), published.reports.len());
    let transitions: Vec<_> = read.episodes.iter().flat_map(|e| &e.transitions).collect();
    assert_eq!(transitions.len(), published.actions.len(), "one transition per published decision");
    assert_eq!(transitions.len(), published.steps.len(), "one step outcome per decision");
    for ((t, a), s) in transitions.iter().zip(&published.actions).zip(&published.steps) {
        assert_eq!(t.action, u32::from(a.action));
        assert_eq!((t.log_prob, t.value, t.probabilities, t.policy_version), (a.log_prob, a.value, a.probabilities, 4));
        assert_eq!(t.reward, s.r_global, "φ agrees: the recomputed reward is the stored one");
        assert_eq!((t.r_ego, t.r_coord), (s.r_ego, s.r_coord));
    }
    for (e, r) in read.episodes.iter().zip(&published.reports) {
        assert_eq!(e.len() as u32, r.steps);
        let terminal = e.collided || e.arrived;
        assert_eq!(e.end == EpisodeEnd::Terminal, terminal);
    }
    // The rebuilt inputs are what the planner saw: the same network gives the published
    // values and log-probabilities, and the latents were found by stamp.
    let (logp, _, value, _) = evaluate_with_the_pipelines_network(&transitions);
    let config = transition_config(&sim, sim.reward.phi).policy;
    for (k, t) in transitions.iter().enumerate() {
        assert!((logp[k] - t.log_prob).abs() < 1e-5, "decision {k}: log-prob {} vs published {}", logp[k], t.log_prob);
        assert!((value[k] - t.value).abs() < 1e-5, "decision {k}: value {} vs published {}", value[k], t.value);
    }
    // The AV row's set speed (column 8) follows the actions, and the advisor's advice
    // (columns 9–11) was rebuilt for every decision, yielding at some of them.
    let w = config.row_width();
    let set_speeds: std::collections::BTreeSet<u32> =
        transitions.iter().map(|t| (t.input.features[8] * 20.0).round() as u32).collect();
    assert!(set_speeds.len() >= 2, "set speeds seen: {set_speeds:?}");
    assert!(transitions.iter().all(|t| t.advice.is_some()), "every decision has advice");
    let yielding = transitions.iter().filter(|t| t.advice.unwrap().yielding).count();
    assert!(yielding > 0 && yielding < transitions.len(), "advisor yielding in {yielding} decisions");
    for t in &transitions {
        let a = t.advice.unwrap();
        assert_eq!(t.input.features[9], (a.acceleration / config.advice_acceleration_scale) as f32);
        assert_eq!(t.input.features[10..12], [f32::from(u8::from(a.yielding)), f32::from(u8::from(a.committed))]);
        assert!(t.input.features[w + 8..w + 12].iter().all(|x| *x == 0.0), "HV rows carry neither");
    }
    let with_latents = transitions.iter().filter(|t| t.input.rows_without_prior == 0).count();
    assert!(
        with_latents * 10 >= transitions.len() * 9,
        "{with_latents} of {} decisions had every latent",
        transitions.len()
    );
    eprintln!(
        "pipeline bag: {} episodes, {} decisions read in {read_s:.3} s, ends {:?}",
        read.episodes.len(),
        transitions.len(),
        read.episodes.iter().map(|e| e.end).collect::<Vec<_>>()
    );
}

/// Behind the shield, the closed actions are published with probability exactly 0; the bag
/// gives the masks back, so the trainer's log-probabilities are the rollout's.
#[test]
fn a_shielded_bag_gives_back_the_masks_its_decisions_were_sampled_under() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let published = pipeline_bag_of(&bag, &sim, 4, true, |_| true);
    let shielded = published.actions.iter().filter(|a| a.probabilities.contains(&0.0)).count();
    assert!(shielded > 0, "the shield closed an action at some decision");
    assert!(published.actions.iter().all(|a| a.probabilities[usize::from(a.action)] > 0.0), "no closed action taken");
    assert!(published.actions.iter().all(|a| a.probabilities[0] > 0.0), "SLOW_DOWN is never closed");
    let read = read_bag(&bag, &transition_config(&sim, sim.reward.phi)).unwrap();
    let transitions: Vec<_> = read.episodes.iter().flat_map(|e| &e.transitions).collect();
    assert_eq!(transitions.iter().filter(|t| t.input.allowed.is_some()).count(), shielded);
    let (_, _, _, all) = evaluate_with_the_pipelines_network(&transitions);
    for (k, t) in transitions.iter().enumerate() {
        assert!((all[k][t.action as usize] - t.log_prob).abs() < 1e-5, "decision {k}: {:?} vs {}", all[k], t.log_prob);
        for a in 0..3 {
            let closed = t.probabilities[a] == 0.0;
            assert_eq!(all[k][a] < -1e8, closed, "decision {k}, action {a}: {:?}", all[k]);
        }
    }
    assert!(transitions.iter().all(|t| t.shield_open.is_none()), "no labels unless asked");
    // Recomputed from the recorded states, the shield's choice is the one the planner made.
    let labelled = TransitionConfig {
        shield_labels: Some(socialdrive_planner::LearnedConfig::default().shield),
        ..transition_config(&sim, sim.reward.phi)
    };
    let read = read_bag(&bag, &labelled).unwrap();
    for (k, t) in read.episodes.iter().flat_map(|e| &e.transitions).enumerate() {
        assert_eq!(t.shield_open, Some(t.input.allowed.unwrap_or([true; 3])), "decision {k}");
    }
}

#[test]
fn another_phi_recomputes_the_reward_from_its_terms() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    pipeline_bag(&bag, &sim, 1, |_| true);
    let phi = std::f64::consts::FRAC_PI_4;
    let read = read_bag(&bag, &transition_config(&sim, phi)).unwrap();
    let t = &read.episodes[0].transitions;
    assert!(t.iter().all(|t| t.reward == phi.cos() * t.r_ego + phi.sin() * t.r_coord));
    assert!(t.iter().any(|t| t.r_coord != 0.0), "the check needs some coordination reward");
}

#[test]
fn a_stored_reward_that_disagrees_is_refused_naming_its_stamp() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let mut n = 0;
    let mut stamp = 0;
    pipeline_bag(&bag, &sim, 1, |m| {
        if let PipelineMessage::Step(s) = m {
            n += 1;
            if n == 3 {
                s.r_global += 0.5;
                stamp = socialdrive_sim::convert::nanos_from_time(&s.header.stamp);
            }
        }
        true
    });
    let e = read_bag(&bag, &transition_config(&sim, sim.reward.phi)).unwrap_err();
    assert!(matches!(e, TrainerError::RewardMismatch { stamp_ns, .. } if stamp_ns == stamp), "{e}");
    assert!(e.to_string().contains(&stamp.to_string()), "{e}");
}

#[test]
fn an_episode_cut_off_by_the_bags_end_is_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let mut episodes_done = 0;
    let mut steps_after = 0;
    let published = pipeline_bag(&bag, &sim, 2, |m| {
        // Keep the first episode whole and three steps of the second.
        if episodes_done >= 1 {
            if let PipelineMessage::Step(_) = m {
                steps_after += 1;
            }
            return steps_after <= 3;
        }
        if let PipelineMessage::Step(s) = m {
            episodes_done += u32::from(s.done);
        }
        true
    });
    let read = read_bag(&bag, &transition_config(&sim, sim.reward.phi)).unwrap();
    assert_eq!(published.reports.len(), 2);
    assert_eq!((read.episodes.len(), read.incomplete_episodes), (1, 1));
    assert_eq!(read.episodes[0].len() as u32, published.reports[0].steps);
}

#[test]
fn an_episode_with_a_decision_whose_latents_the_bag_lacks_is_dropped_as_the_advisors() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let (mut episodes_done, mut latents_in_second) = (0, 0);
    // One latents message of the second episode is lost: a planner that went without it
    // decided by the advisor's veto, so that episode is not the policy's.
    let published = pipeline_bag(&bag, &sim, 3, |m| match m {
        PipelineMessage::Step(s) => {
            episodes_done += u32::from(s.done);
            true
        }
        PipelineMessage::Latents(_) if episodes_done == 1 => {
            latents_in_second += 1;
            latents_in_second != 4
        }
        _ => true,
    });
    let read = read_bag(&bag, &transition_config(&sim, sim.reward.phi)).unwrap();
    assert_eq!(published.reports.len(), 3);
    assert_eq!((read.episodes.len(), read.fallback_episodes, read.incomplete_episodes), (2, 1, 0));
    let kept: Vec<u32> = read.episodes.iter().map(|e| e.len() as u32).collect();
    assert_eq!(kept, vec![published.reports[0].steps, published.reports[2].steps]);
}

/// A bag with the trainer's topics as `topics` says: (topic, type name, schema text).
fn bag_with(dir: &Path, topics: &[(&str, &str, &str)]) -> PathBuf {
    let bag = dir.join("bag");
    let mut w = BagWriter::create(&bag, WriterOptions::default()).unwrap();
    for (topic, type_name, schema) in topics {
        w.add_raw_topic(topic, type_name, schema, &QosProfile::reliable(10)).unwrap();
    }
    w.finish().unwrap();
    bag
}

fn good<M: RosMessage>(topic: &'static str) -> (&'static str, &'static str, &'static str) {
    (topic, M::TYPE_NAME, M::schema_text())
}

#[test]
fn bags_with_missing_topics_wrong_types_or_schemas_are_refused_naming_them() {
    let sim = sim();
    let config = transition_config(&sim, 0.0);
    let dir = tempfile::tempdir().unwrap();
    // No action, no latents.
    let bag = bag_with(
        dir.path(),
        &[good::<msg::VehicleStateArray>("/simulator/vehicle_states"), good::<msg::StepOutcome>("/simulator/step")],
    );
    let e = read_bag(&bag, &config).unwrap_err().to_string();
    assert!(e.contains("`/planner/action` (type `socialdrive_msgs/msg/HighLevelAction`) is missing"), "{e}");
    assert!(e.contains("`/dpl/latents`"), "{e}");
    assert!(!e.contains("`/simulator/step`"), "a good topic is not named: {e}");

    // A step topic of another type, and states with another definition.
    let dir = tempfile::tempdir().unwrap();
    let bag = bag_with(
        dir.path(),
        &[
            ("/simulator/vehicle_states", msg::VehicleStateArray::TYPE_NAME, "float64 x\n"),
            good::<msg::HighLevelAction>("/planner/action"),
            ("/simulator/step", msg::HighLevelAction::TYPE_NAME, msg::HighLevelAction::schema_text()),
            good::<msg::DrivingPriorArray>("/dpl/latents"),
        ],
    );
    let e = read_bag(&bag, &config).unwrap_err().to_string();
    assert!(
        e.contains("`/simulator/step` holds `socialdrive_msgs/msg/HighLevelAction`, the trainer reads `socialdrive_msgs/msg/StepOutcome`"),
        "{e}"
    );
    assert!(e.contains("`/simulator/vehicle_states` (type `socialdrive_msgs/msg/VehicleStateArray`) was recorded with another message definition"), "{e}");

    // Trajectories are needed only by a policy that reads hand-made features.
    let features = TransitionConfig {
        policy: PolicyConfig { priors: socialdrive_planner::policy::PriorsKind::Features, ..config.policy.clone() },
        ..config.clone()
    };
    let dir = tempfile::tempdir().unwrap();
    let bag = bag_with(
        dir.path(),
        &[
            good::<msg::VehicleStateArray>("/simulator/vehicle_states"),
            good::<msg::HighLevelAction>("/planner/action"),
            good::<msg::StepOutcome>("/simulator/step"),
        ],
    );
    let e = read_bag(&bag, &features).unwrap_err().to_string();
    assert!(e.contains("`/simulator/hv_trajectories`") && !e.contains("/dpl/latents"), "{e}");
}

#[test]
fn a_ppo_update_from_a_pipeline_bag_makes_the_next_version() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    pipeline_bag(&bag, &sim, 2, |_| true);
    let tc = transition_config(&sim, std::f64::consts::PI / 12.0);
    let episodes = socialdrive_trainer::bags_to_episodes(&bag, &tc).unwrap();
    // The policy the bag was collected with (version 4).
    let policy = PolicyFile {
        net: PolicyNet::init(&tc.policy, 3, &Device::Cpu).unwrap(),
        version: 4,
        dpl_weights: None,
        reward: None,
    };
    let mut trainer =
        socialdrive_trainer::Trainer::new(socialdrive_trainer::TrainerConfig::default(), &policy).unwrap();
    let m = trainer.update(&episodes).unwrap();
    assert_eq!((m.policy_version, m.stale_decisions), (5, 0));
    assert_eq!(m.decisions, episodes.iter().map(|e| e.len()).sum::<usize>());
    for x in [m.policy_loss, m.value_loss, m.entropy, m.approx_kl, m.clipfrac, m.explained_variance, m.grad_norm] {
        assert!(x.unwrap().is_finite(), "{m:?}");
    }
    // The new weights are a policy file of version 5 that differs from the behaviour policy.
    let path = dir.path().join("policy.safetensors");
    trainer.policy_file(None).unwrap().save(&path).unwrap();
    let next = PolicyFile::load(&path, &Device::Cpu).unwrap();
    assert_eq!(next.version, 5);
    let w = |n: &PolicyNet| n.vars["pi.out.weight"].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_ne!(w(&next.net), w(&policy.net), "training changed the weights");
    // The behaviour policy's own weights were not touched by training.
    assert_eq!(w(&policy.net), w(&PolicyNet::init(&tc.policy, 3, &Device::Cpu).unwrap()));
    // Its data are now stale for the trainer.
    assert!(matches!(trainer.update(&episodes), Err(TrainerError::NoCurrentData { version: 5, .. })));
}

#[test]
fn each_decision_gets_the_near_miss_penalty_of_the_states_it_led_to_and_its_collision_cost() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let sim = sim();
    let mut states = Vec::new();
    let published = pipeline_bag(&bag, &sim, 3, |m| {
        if let PipelineMessage::VehicleStates(s) = m {
            states.push(s.clone());
        }
        true
    });
    let mut tc = transition_config(&sim, sim.reward.phi);
    tc.shaping.near_miss_penalty = 2.0;
    let read = read_bag(&bag, &tc).unwrap();
    let stamp = |s: &msg::VehicleStateArray| socialdrive_sim::convert::nanos_from_time(&s.header.stamp);
    let mut penalised = 0;
    for e in &read.episodes {
        let (last, rest) = e.transitions.split_last().unwrap();
        assert_eq!(last.shaping, 0.0, "an episode's last decision has no next states");
        for (t, next) in rest.iter().zip(&e.transitions[1..]) {
            let s = states.iter().find(|s| stamp(s) == next.stamp_ns).unwrap();
            assert_eq!(t.shaping, tc.shaping.penalty(s), "the penalty of the states the decision led to");
            assert!(t.shaping <= 0.0 && t.shaping >= -2.0);
            penalised += usize::from(t.shaping < 0.0);
        }
        assert_eq!(e.cost(), f64::from(u8::from(e.collided)), "cost 1 in the collision step, else 0");
    }
    assert!(penalised > 0, "an untrained sampling policy meets near misses");
    assert_eq!(published.reports.len(), read.episodes.len());
}

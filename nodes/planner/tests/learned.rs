//! The learned planner: decision cadence, its fallbacks, policy replacement between decisions,
//! and the pipeline's messages with a learned AV.

use candle_core::Device;
use socialdrive_msgs::msg::{DrivingPrior, DrivingPriorArray, VehicleState};
use socialdrive_planner::learned::{ActionSelection, LearnedConfig, LearnedPlanner, MissingPriors};
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, run_pipeline};
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet, PriorsKind};
use socialdrive_sim::convert::{self, nanos_from_time};
use socialdrive_sim::{NoAv, SimConfig, Simulator};

fn policy(version: u32, seed: u64, priors: PriorsKind) -> PolicyFile {
    let cfg = PolicyConfig { priors, latent_size: 2, ..Default::default() };
    PolicyFile { net: PolicyNet::init(&cfg, seed, &Device::Cpu).unwrap(), version, dpl_weights: None, reward: None }
}

fn scene() -> Simulator {
    let mut sim = Simulator::new(SimConfig { seed: 5, ..Default::default() }).unwrap();
    for _ in 0..3 {
        sim.advance(&mut NoAv);
    }
    sim
}

#[test]
fn decides_every_third_sub_step_and_publishes_the_action_it_took() {
    let config = SimConfig::default();
    let mut planner = LearnedPlanner::new(&config, policy(3, 1, PriorsKind::None), LearnedConfig::default());
    let mut sim = Simulator::new(config.clone()).unwrap();
    let mut decisions = Vec::new();
    for k in 0..12 {
        let states = convert::vehicle_states(&sim, convert::time_from_secs(sim.time()));
        let step = planner.step(&states, None, None, config.dt());
        if let Some(d) = &step.decision {
            assert_eq!(d.policy_version, 3);
            let p: f32 = d.probabilities.iter().sum();
            assert!((p - 1.0).abs() < 1e-5);
            assert!((d.log_prob - d.probabilities[d.action].ln()).abs() < 1e-5);
            decisions.push(k);
        }
        assert!(step.control.acceleration.is_finite() && step.control.steering.is_finite());
        sim.substep(Some(socialdrive_sim::AvCommand { control: step.control, committed: None }));
    }
    assert_eq!(decisions, vec![0, 3, 6, 9], "5 Hz decisions at 15 Hz physics");
}

#[test]
fn missing_latents_are_zeros_with_the_flag_and_counted() {
    let sim = scene();
    let config = sim.config().clone();
    let zeros = LearnedConfig { missing_priors: MissingPriors::Zeros, ..Default::default() };
    let mut planner = LearnedPlanner::new(&config, policy(1, 2, PriorsKind::Latent), zeros);
    let states = convert::vehicle_states(&sim, convert::time_from_secs(1.0));
    let hvs = states.vehicles.iter().filter(|v| v.role == VehicleState::ROLE_HV).count();
    assert!(hvs > 0, "the scene has HVs");
    let d = planner.step(&states, None, None, config.dt()).decision.unwrap();
    assert!(d.rows_without_prior > 0);
    assert!(!d.fallback, "the policy decided");
    assert_eq!(planner.fallbacks.missing_priors, 1);
    // Latents of every HV, stamped like the states: no fallback.
    let priors = DrivingPriorArray {
        header: states.header.clone(),
        priors: states
            .vehicles
            .iter()
            .filter(|v| v.role == VehicleState::ROLE_HV)
            .map(|v| DrivingPrior { id: v.id, mu: vec![0.1, -0.2], sigma: vec![1.0, 1.0] })
            .collect(),
    };
    let mut later = states.clone();
    later.header.stamp = convert::time_from_secs(1.2);
    let mut fresh = priors.clone();
    fresh.header.stamp = later.header.stamp.clone();
    let d = planner.step(&later, Some(&fresh), None, config.dt()).decision.unwrap();
    assert_eq!(d.rows_without_prior, 0);
    assert_eq!(planner.fallbacks.missing_priors, 1);
    // Latents older than max_prior_age (0.25 s) are stale.
    let mut much_later = states.clone();
    much_later.header.stamp = convert::time_from_secs(1.8);
    let d = planner.step(&much_later, Some(&fresh), None, config.dt()).decision.unwrap();
    assert!(d.rows_without_prior > 0, "stale latents count as missing");
    assert_eq!(planner.fallbacks.missing_priors, 2);
}

#[test]
fn a_missing_latents_message_hands_the_decision_to_the_advisor_and_one_missing_hv_does_not() {
    let sim = scene();
    let config = sim.config().clone();
    let mut planner = LearnedPlanner::new(&config, policy(1, 2, PriorsKind::Latent), LearnedConfig::default());
    let mut advisor = socialdrive_planner::RuleBasedPlanner::new(&config);
    let states = convert::vehicle_states(&sim, convert::time_from_secs(1.0));
    let hv_ids: Vec<u32> = states.vehicles.iter().filter(|v| v.role == VehicleState::ROLE_HV).map(|v| v.id).collect();
    assert!(hv_ids.len() > 1, "the scene has HVs");
    let d = planner.step(&states, None, None, config.dt()).decision.unwrap();
    let advice = socialdrive_planner::learned::advise(&mut advisor, &states, 0.2).expect("a usable AV");
    assert!(d.fallback, "no latents message: the advisor decides");
    assert_eq!(d.action as u32, advice.action(PolicyConfig::default().advice_brake));
    assert_eq!(d.probabilities[d.action], 1.0);
    assert!(d.attention.is_empty());
    assert_eq!(d.rows_without_prior, hv_ids.len());
    assert_eq!(planner.fallbacks.missing_priors, 1);
    // A message that lacks one HV (too few positions for the DPL): zeros and the flag for that
    // row, as in training, and the policy decides.
    let mut later = states.clone();
    later.header.stamp = convert::time_from_secs(1.2);
    let priors = DrivingPriorArray {
        header: later.header.clone(),
        priors: hv_ids[1..].iter().map(|&id| DrivingPrior { id, mu: vec![0.1, -0.2], sigma: vec![1.0, 1.0] }).collect(),
    };
    let d = planner.step(&later, Some(&priors), None, config.dt()).decision.unwrap();
    assert!(!d.fallback);
    assert_eq!(d.rows_without_prior, 1);
    assert!(!d.attention.is_empty(), "the policy's own decision");
    assert_eq!(planner.fallbacks.missing_priors, 2);
}

#[test]
fn without_any_dpl_a_latent_policy_drives_exactly_as_the_advisor_veto() {
    let config = SimConfig { seed: 21, ..Default::default() };
    let run = |file: PolicyFile| {
        let mut p = AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, file, LearnedConfig::default())));
        let mut controls = Vec::new();
        let reports = run_pipeline(config.clone(), 3, &mut p, None, |m| {
            if let PipelineMessage::Control(c) = m {
                controls.push((c.acceleration, c.steering));
            }
        })
        .unwrap();
        (reports, controls)
    };
    let veto = PolicyConfig::advisor_veto();
    let advisor = PolicyFile {
        net: PolicyNet::init(&veto, 0, &Device::Cpu).unwrap(),
        version: 1,
        dpl_weights: None,
        reward: None,
    };
    let (by_advisor, advisor_controls) = run(advisor);
    let (without_dpl, controls) = run(policy(1, 8, PriorsKind::Latent));
    assert!(advisor_controls.len() > 100);
    assert_eq!(without_dpl, by_advisor, "same episodes");
    assert_eq!(controls, advisor_controls, "same commands, sub-step by sub-step");
}

#[test]
fn states_without_a_usable_av_give_slow_down_and_braking() {
    let sim = scene();
    let config = sim.config().clone();
    let mut planner = LearnedPlanner::new(&config, policy(1, 3, PriorsKind::None), LearnedConfig::default());
    let mut states = convert::vehicle_states(&sim, convert::time_from_secs(0.0));
    for v in states.vehicles.iter_mut().filter(|v| v.role == VehicleState::ROLE_AV) {
        v.x = f64::NAN;
    }
    let step = planner.step(&states, None, None, config.dt());
    let d = step.decision.expect("a decision point");
    assert!(d.fallback);
    assert_eq!(d.action, 0, "SLOW_DOWN");
    assert_eq!(step.control.acceleration, -config.behavior.max_braking);
    assert_eq!(planner.fallbacks.missing_states, 1);
    states.vehicles.retain(|v| v.role != VehicleState::ROLE_AV);
    states.header.stamp = convert::time_from_secs(0.2);
    assert!(planner.step(&states, None, None, config.dt()).decision.unwrap().fallback);
    assert_eq!(planner.fallbacks.missing_states, 2);
}

#[test]
fn a_new_policy_takes_over_at_the_next_decision_only() {
    let sim = scene();
    let config = sim.config().clone();
    let mut planner = LearnedPlanner::new(&config, policy(1, 4, PriorsKind::None), LearnedConfig::default());
    let at = |t: f64| {
        let mut s = convert::vehicle_states(&sim, convert::time_from_secs(t));
        s.header.stamp = convert::time_from_secs(t);
        s
    };
    assert_eq!(planner.step(&at(0.0), None, None, config.dt()).decision.unwrap().policy_version, 1);
    planner.replace_policy(policy(2, 5, PriorsKind::None));
    assert_eq!(planner.version(), 2);
    assert!(planner.step(&at(1.0 / 15.0), None, None, config.dt()).decision.is_none(), "not a decision point");
    assert_eq!(planner.policy().version, 1, "no swap between decisions");
    assert_eq!(planner.step(&at(0.2), None, None, config.dt()).decision.unwrap().policy_version, 2);
}

#[test]
fn the_pipeline_with_a_learned_av_is_deterministic_and_publishes_decisions() {
    let config = SimConfig { seed: 9, ..Default::default() };
    let run = || {
        let lc = LearnedConfig { action_selection: ActionSelection::Sample, seed: 3, ..Default::default() };
        let mut p = AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, policy(7, 6, PriorsKind::Features), lc)));
        let mut msgs = Vec::new();
        let reports = run_pipeline(config.clone(), 2, &mut p, None, |m| msgs.push(m)).unwrap();
        (reports, msgs)
    };
    let (reports, msgs) = run();
    let (reports2, msgs2) = run();
    assert_eq!(reports, reports2);
    assert_eq!(msgs, msgs2, "same seeds, same messages");
    let actions: Vec<_> =
        msgs.iter().filter_map(|m| if let PipelineMessage::Action(a) = m { Some(a) } else { None }).collect();
    let steps = reports.iter().map(|r| r.steps).sum::<u32>() as usize;
    assert_eq!(actions.len(), steps, "one decision per policy step");
    assert!(actions.iter().all(|a| a.policy_version == 7));
    let states: std::collections::HashSet<u64> = msgs
        .iter()
        .filter_map(|m| {
            if let PipelineMessage::VehicleStates(s) = m { Some(nanos_from_time(&s.header.stamp)) } else { None }
        })
        .collect();
    assert!(actions.iter().all(|a| states.contains(&nanos_from_time(&a.header.stamp))), "stamped like the states");
}

#[test]
fn the_pipeline_draws_the_attention_of_every_decision() {
    use socialdrive_planner::lockstep::{PipelineOptions, run_pipeline_with};
    use socialdrive_planner::markers::{NS_ATTENTION, NS_ATTENTION_LABELS};
    let config = SimConfig { seed: 7, ..Default::default() };
    let mut planner =
        AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, policy(1, 9, PriorsKind::None), Default::default())));
    let mut msgs = Vec::new();
    run_pipeline_with(config, 1, &mut planner, None, PipelineOptions { markers: true, ..Default::default() }, |m| {
        msgs.push(m)
    })
    .unwrap();
    let (mut drawn, mut total_lines) = (0, 0);
    for (k, m) in msgs.iter().enumerate() {
        let PipelineMessage::AttentionMarkers(a) = m else { continue };
        drawn += 1;
        // Right after the decision's action, with its stamp, over the states it was taken on.
        let PipelineMessage::Action(action) = &msgs[k - 1] else { panic!("attention follows the action") };
        assert_eq!(m.stamp_ns(), nanos_from_time(&action.header.stamp));
        let states = msgs[..k]
            .iter()
            .rev()
            .find_map(|m| if let PipelineMessage::VehicleStates(s) = m { Some(s) } else { None })
            .unwrap();
        let hvs = states.vehicles.iter().filter(|v| v.role == VehicleState::ROLE_HV).count();
        let lines = a.markers.iter().filter(|l| l.ns == NS_ATTENTION).count();
        assert!(lines <= hvs, "{lines} lines for {hvs} HVs");
        total_lines += lines;
        assert_eq!(a.markers.iter().filter(|l| l.ns == NS_ATTENTION_LABELS).count(), lines);
        // Wider lines for larger weights (the label holds the weight).
        let mut pairs: Vec<(f64, f64)> = a
            .markers
            .iter()
            .filter(|l| l.ns == NS_ATTENTION)
            .map(|l| {
                let label = a.markers.iter().find(|t| t.ns == NS_ATTENTION_LABELS && t.id == l.id).unwrap();
                (label.text.parse::<f64>().unwrap(), l.scale.x)
            })
            .collect();
        pairs.sort_by(|x, y| x.1.total_cmp(&y.1));
        assert!(pairs.windows(2).all(|w| w[0].0 <= w[1].0 + 0.005), "{pairs:?}");
    }
    let decisions = msgs.iter().filter(|m| matches!(m, PipelineMessage::Action(_))).count();
    assert!(drawn > 0 && drawn == decisions, "{drawn} of {decisions} decisions drawn");
    assert!(total_lines > drawn, "lines to the traffic: {total_lines} over {drawn} decisions");
}

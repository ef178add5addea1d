//! Bags → episodes: the learned planner's decisions, rebuilt into policy inputs with the
//! planner's own code, with the rewards of the steps that followed them.
//!
//! A bag (written by the in-process pipeline or recorded over DDS) holds, stamped with
//! simulated time: `/simulator/vehicle_states` every physics sub-step, `/planner/action` at
//! each decision (its stamp is that of the states it decided on), `/simulator/step` after each
//! policy step (stamped with the step's end, which is the next decision's stamp), and, stamped
//! like the states they were made from, `/simulator/hv_trajectories` (at each episode's start
//! and after each step) and `/dpl/latents`. Decision k of an episode uses the states, latents
//! and trajectories with the action's stamp; its reward is the episode's k-th step outcome.
//! Messages are joined by their header stamps, never by log time (a recording's log time is
//! the time of receipt).

use crate::episode::{Episode, EpisodeEnd, Transition};
use crate::error::TrainerError;
use socialdrive_bags::{BagError, BagReader};
use socialdrive_msgs::msg::{
    DrivingPriorArray, HighLevelAction, HvTrajectoryArray, StepOutcome, VehicleState, VehicleStateArray,
};
use socialdrive_msgs::{RosMessage, from_cdr};
use socialdrive_planner::RuleBasedPlanner;
use socialdrive_planner::learned::advise;
use socialdrive_planner::policy::{AvSelf, PolicyConfig, Priors, build_input, observation_from_states};
use socialdrive_sim::SimConfig;
use socialdrive_sim::control::SpeedLadder;
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::observation::ObservationConfig;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;

pub const STATES_TOPIC: &str = "/simulator/vehicle_states";
pub const ACTION_TOPIC: &str = "/planner/action";
pub const STEP_TOPIC: &str = "/simulator/step";
pub const LATENTS_TOPIC: &str = "/dpl/latents";
pub const TRAJECTORIES_TOPIC: &str = "/simulator/hv_trajectories";

/// States kept while waiting for the action with their stamp (a recording may receive an
/// action before its states); 256 sub-steps are 17 s of simulated time at 15 Hz [-].
const PENDING_STATES: usize = 256;

/// How transitions are built.
#[derive(Debug, Clone)]
pub struct TransitionConfig {
    /// φ of the reward the trainer optimises [rad].
    pub phi: f64,
    /// The simulator's observation settings (which vehicles make the rows).
    pub observation: ObservationConfig,
    /// The config of the policy being trained (rows, priors, scales).
    pub policy: PolicyConfig,
    /// Allowed |stored − recomputed| R_global when the φ values agree [reward units].
    pub reward_tolerance: f64,
    /// The AV's target-speed ladder (the scenario's `av.target_speeds`), replayed from each
    /// episode's actions for policies that read the set speed [m/s].
    pub target_speeds: Vec<f64>,
    /// The rule-based advisor as the planner builds it for the scenario (a fresh copy per
    /// episode), for policies that read its advice.
    pub advisor: RuleBasedPlanner,
    /// The planner's decision period, the advisor's time step [s].
    pub decision_period: f64,
    /// The near-miss penalty each transition gets for the states it led to.
    pub shaping: crate::shaping::ShapingConfig,
    /// With a shield's settings, each transition carries that shield's open actions on its
    /// states (`Transition::shield_open`), as the planner would have computed them.
    pub shield_labels: Option<socialdrive_planner::shield::ShieldConfig>,
}

impl TransitionConfig {
    /// For the trainer's φ and tolerance, the policy being trained and the scenario.
    pub fn new(trainer: &crate::TrainerConfig, policy: &PolicyConfig, sim: &SimConfig) -> Self {
        Self { shaping: trainer.shaping, ..Self::for_scenario(trainer.phi, policy, trainer.reward_tolerance, sim) }
    }

    /// For φ [rad], the policy being trained, the reward tolerance and the scenario.
    pub fn for_scenario(phi: f64, policy: &PolicyConfig, reward_tolerance: f64, sim: &SimConfig) -> Self {
        Self {
            phi,
            observation: sim.observation,
            policy: policy.clone(),
            reward_tolerance,
            target_speeds: sim.av.target_speeds.clone(),
            advisor: RuleBasedPlanner::new(sim),
            decision_period: 1.0 / sim.policy_rate_hz,
            shaping: crate::shaping::ShapingConfig::default(),
            shield_labels: None,
        }
    }

    fn check(&self) -> Result<(), TrainerError> {
        if self.policy.rows != self.observation.vehicles_count {
            return Err(TrainerError::Data(format!(
                "the policy reads {} rows, the scenario observes {} (observation.vehicles_count)",
                self.policy.rows, self.observation.vehicles_count
            )));
        }
        Ok(())
    }
}

/// What a bag gave.
#[derive(Debug, Clone, Default)]
pub struct BagEpisodes {
    /// Complete episodes, in order.
    pub episodes: Vec<Episode>,
    /// Episodes cut off by the bag's start or end (dropped) [-].
    pub incomplete_episodes: usize,
    /// Episodes with a decision the policy did not take (dropped): on states without a usable
    /// AV (the planner's SLOW_DOWN), or without the priors message the policy reads (the
    /// advisor's veto) [-].
    pub fallback_episodes: usize,
}

impl BagEpisodes {
    pub fn decisions(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }
}

/// The complete episodes of the bag `bag_dir` (see [`read_bag`]; dropped episodes are logged).
pub fn bags_to_episodes(bag_dir: &Path, config: &TransitionConfig) -> Result<Vec<Episode>, TrainerError> {
    let read = read_bag(bag_dir, config)?;
    if read.incomplete_episodes + read.fallback_episodes > 0 {
        tracing::info!(
            bag = %bag_dir.display(),
            incomplete = read.incomplete_episodes,
            fallback = read.fallback_episodes,
            "episodes dropped"
        );
    }
    Ok(read.episodes)
}

/// One topic the bag lacks or holds with another type or definition.
fn topic_problem<M: RosMessage>(reader: &BagReader, topic: &str, needed: bool) -> Option<String> {
    let Some(t) = reader.topic(topic) else {
        return needed.then(|| format!("`{topic}` (type `{}`) is missing", M::TYPE_NAME));
    };
    if t.type_name != M::TYPE_NAME {
        return Some(format!("`{topic}` holds `{}`, the trainer reads `{}`", t.type_name, M::TYPE_NAME));
    }
    if t.schema_text != M::schema_text() {
        return Some(format!(
            "`{topic}` (type `{}`) was recorded with another message definition ({} bytes of `{}` schema, \
             this build's is {} bytes)",
            t.type_name,
            t.schema_text.len(),
            t.schema_encoding,
            M::schema_text().len()
        ));
    }
    None
}

/// Every message of the topics the trainer reads, by header stamp.
#[derive(Default)]
struct Stamped {
    actions: Vec<(u64, HighLevelAction)>,
    steps: Vec<(u64, StepOutcome)>,
    states: HashMap<u64, VehicleStateArray>,
    latents: HashMap<u64, DrivingPriorArray>,
    trajectories: HashMap<u64, HvTrajectoryArray>,
}

fn decode<M: RosMessage>(path: &Path, m: &socialdrive_bags::RawMessage) -> Result<M, TrainerError> {
    from_cdr::<M>(&m.data).map_err(|source| {
        TrainerError::Bag(BagError::Decode {
            path: path.to_owned(),
            topic: m.topic.clone(),
            log_time_ns: m.log_time_ns,
            source,
        })
    })
}

/// One pass over the bag. States are kept only for stamps that have an action (a bounded set
/// of recent states waits for its action).
fn read_stamped(reader: &BagReader, path: &Path, config: &TransitionConfig) -> Result<Stamped, TrainerError> {
    let want_latents = config.policy.priors.uses_latent();
    let want_trajectories = config.policy.priors.uses_features();
    let mut s = Stamped::default();
    let mut pending: VecDeque<(u64, VehicleStateArray)> = VecDeque::new();
    let mut awaiting: BTreeMap<u64, ()> = BTreeMap::new();
    for raw in reader.raw_messages() {
        let m = raw?;
        match m.topic.as_str() {
            STATES_TOPIC => {
                let st: VehicleStateArray = decode(path, &m)?;
                let stamp = nanos_from_time(&st.header.stamp);
                if awaiting.remove(&stamp).is_some() {
                    s.states.insert(stamp, st);
                } else {
                    pending.push_back((stamp, st));
                    if pending.len() > PENDING_STATES {
                        pending.pop_front();
                    }
                }
            }
            ACTION_TOPIC => {
                let a: HighLevelAction = decode(path, &m)?;
                let stamp = nanos_from_time(&a.header.stamp);
                if let Some(i) = pending.iter().position(|(t, _)| *t == stamp) {
                    let (_, st) = pending.remove(i).expect("index from position");
                    s.states.insert(stamp, st);
                } else if !s.states.contains_key(&stamp) {
                    awaiting.insert(stamp, ());
                }
                s.actions.push((stamp, a));
            }
            STEP_TOPIC => {
                let o: StepOutcome = decode(path, &m)?;
                s.steps.push((nanos_from_time(&o.header.stamp), o));
            }
            LATENTS_TOPIC if want_latents => {
                let l: DrivingPriorArray = decode(path, &m)?;
                s.latents.insert(nanos_from_time(&l.header.stamp), l);
            }
            TRAJECTORIES_TOPIC if want_trajectories => {
                let t: HvTrajectoryArray = decode(path, &m)?;
                s.trajectories.insert(nanos_from_time(&t.header.stamp), t);
            }
            _ => {}
        }
    }
    s.actions.sort_by_key(|(t, _)| *t);
    s.steps.sort_by_key(|(t, _)| *t);
    Ok(s)
}

/// Reads the bag `bag_dir` into complete episodes.
///
/// Refused, with every problem named: a bag lacking `/simulator/vehicle_states`,
/// `/planner/action`, `/simulator/step`, or (when the policy reads them) `/dpl/latents` or
/// `/simulator/hv_trajectories`; any of these with another type or message definition. Each
/// step's R_global is recomputed as cos φ · R_E + sin φ · R_C with `config.phi`; where the
/// step's stored φ equals it, the stored R_global must agree (else an error naming the stamp).
/// Episodes cut off by the bag's start or end, and episodes with a fallback decision, are
/// dropped and counted.
pub fn read_bag(bag_dir: &Path, config: &TransitionConfig) -> Result<BagEpisodes, TrainerError> {
    config.check()?;
    let reader = BagReader::open(bag_dir)?;
    let path = bag_dir.to_owned();
    let priors = config.policy.priors;
    let problems: Vec<String> = [
        topic_problem::<VehicleStateArray>(&reader, STATES_TOPIC, true),
        topic_problem::<HighLevelAction>(&reader, ACTION_TOPIC, true),
        topic_problem::<StepOutcome>(&reader, STEP_TOPIC, true),
        topic_problem::<DrivingPriorArray>(&reader, LATENTS_TOPIC, priors.uses_latent()),
        topic_problem::<HvTrajectoryArray>(&reader, TRAJECTORIES_TOPIC, priors.uses_features()),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !problems.is_empty() {
        let present = reader.topics().iter().map(|t| format!("{} ({})", t.name, t.type_name)).collect::<Vec<_>>();
        return Err(TrainerError::Topics { path, problems: problems.join("; "), present: present.join(", ") });
    }
    let s = read_stamped(&reader, &path, config)?;
    let mut out = BagEpisodes::default();
    let mut actions = s.actions.iter().peekable();
    let mut current: Option<Partial> = None;
    let mut previous_end = 0u64;
    for (end_ns, step) in &s.steps {
        // The decision this step rewards: the one action stamped in [previous step's end, end).
        let mut decided = Vec::new();
        while let Some((t, a)) = actions.peek() {
            if *t >= *end_ns {
                break;
            }
            if *t >= previous_end {
                decided.push((*t, a));
            }
            actions.next();
        }
        previous_end = *end_ns;
        let starts = step.step == 1;
        match &current {
            Some(p) if p.index == step.episode && p.next_step == step.step => {}
            Some(p) => {
                return Err(inconsistent(
                    &path,
                    *end_ns,
                    format!(
                        "step {} of episode {} follows step {} of episode {} without the episode's end",
                        step.step,
                        step.episode,
                        p.next_step - 1,
                        p.index
                    ),
                ));
            }
            None if starts => {}
            // Cut off by the bag's start: skip to the next episode.
            None => {
                if step.done {
                    out.incomplete_episodes += 1;
                }
                continue;
            }
        }
        let partial = current.get_or_insert_with(|| Partial {
            index: step.episode,
            next_step: 1,
            transitions: Vec::new(),
            fallback: false,
            ladder: None,
            advisor: config.policy.advisor.then(|| config.advisor.clone()),
        });
        let (stamp, action) = match decided.as_slice() {
            [one] => *one,
            [] => return Err(inconsistent(&path, *end_ns, "a step outcome without a decision before it".into())),
            _ => {
                return Err(inconsistent(
                    &path,
                    *end_ns,
                    format!("{} decisions within one policy step (another planner's actions?)", decided.len()),
                ));
            }
        };
        let reward = checked_reward(&path, *end_ns, step, config)?;
        match transition(&path, &s, config, partial, stamp, action, step, reward)? {
            Some(t) => {
                // The previous decision led to these states: its near-miss penalty.
                if let (Some(previous), Some(states)) = (partial.transitions.last_mut(), s.states.get(&stamp)) {
                    previous.shaping = config.shaping.penalty(states);
                }
                partial.transitions.push(t)
            }
            None => partial.fallback = true,
        }
        partial.next_step += 1;
        if step.done {
            let p = current.take().expect("set above");
            let end = if step.collided || step.arrived {
                EpisodeEnd::Terminal
            } else if step.timed_out {
                EpisodeEnd::Truncated
            } else {
                return Err(inconsistent(
                    &path,
                    *end_ns,
                    "an episode ended without a collision, arrival or time-out".into(),
                ));
            };
            if p.fallback {
                out.fallback_episodes += 1;
            } else {
                out.episodes.push(Episode {
                    index: p.index,
                    transitions: p.transitions,
                    end,
                    collided: step.collided,
                    arrived: step.arrived,
                });
            }
        }
    }
    // An episode still open, or one whose first decisions came before any of its steps.
    if current.is_some() || actions.peek().is_some() {
        out.incomplete_episodes += 1;
    }
    Ok(out)
}

/// An episode being read.
struct Partial {
    index: u32,
    next_step: u32,
    transitions: Vec<Transition>,
    fallback: bool,
    /// The target speed the episode's actions so far have set, as the planner keeps it.
    ladder: Option<SpeedLadder>,
    /// The episode's advisor, asked at each decision as the planner asks it.
    advisor: Option<RuleBasedPlanner>,
}

fn inconsistent(path: &Path, stamp_ns: u64, message: String) -> TrainerError {
    TrainerError::Inconsistent { path: path.to_owned(), stamp_ns, message }
}

/// cos φ · R_E + sin φ · R_C with the trainer's φ, checked against the stored R_global when the
/// stored φ is the trainer's.
fn checked_reward(
    path: &Path,
    stamp_ns: u64,
    step: &StepOutcome,
    config: &TransitionConfig,
) -> Result<f64, TrainerError> {
    let r = config.phi.cos() * step.r_ego + config.phi.sin() * step.r_coord;
    if !r.is_finite() {
        return Err(inconsistent(
            path,
            stamp_ns,
            format!("non-finite reward terms r_ego {} r_coord {}", step.r_ego, step.r_coord),
        ));
    }
    if step.phi == config.phi && (step.r_global - r).abs() > config.reward_tolerance * r.abs().max(1.0) {
        return Err(TrainerError::RewardMismatch {
            path: path.to_owned(),
            stamp_ns,
            stored: step.r_global,
            recomputed: r,
            phi: config.phi,
        });
    }
    Ok(r)
}

/// The transition of the action stamped `stamp`, or `None` where its states hold no usable AV
/// (a fallback decision). The episode's target speed before this decision (started, as the
/// planner starts it, from the AV's speed at the first decision) and its advisor's advice go
/// into the input as the planner puts them; then the action is applied to the target speed.
#[allow(clippy::too_many_arguments)]
fn transition(
    path: &Path,
    s: &Stamped,
    config: &TransitionConfig,
    episode: &mut Partial,
    stamp: u64,
    action: &HighLevelAction,
    step: &StepOutcome,
    reward: f64,
) -> Result<Option<Transition>, TrainerError> {
    let Some(states) = s.states.get(&stamp) else {
        return Err(inconsistent(path, stamp, format!("a decision without {STATES_TOPIC} of its stamp")));
    };
    let Some(obs) = observation_from_states(&config.observation, states) else { return Ok(None) };
    if usize::from(action.action) >= socialdrive_planner::policy::ACTIONS {
        return Err(inconsistent(path, stamp, format!("action {} is not one of the 3 actions", action.action)));
    }
    let (latents, windows) = (s.latents.get(&stamp), s.trajectories.get(&stamp));
    if config.policy.priors.lacks_message(latents.is_some(), windows.is_some()) {
        // Without its priors message the planner hands the decision to the advisor's veto
        // (`MissingPriors::Advisor`): not the policy's action, so no sample for it.
        return Ok(None);
    }
    let mut priors = Priors::from_messages(latents, windows);
    // Where the HVs' routes meet the AV's, once for the conflict features and the shield's
    // labels both (as the planner computes them once for its features and its shield).
    let crossings = if config.policy.conflict_features || config.shield_labels.is_some() {
        config.advisor.crossings(states)
    } else {
        Default::default()
    };
    if config.policy.conflict_features {
        priors.conflicts = RuleBasedPlanner::soonest(&crossings);
    }
    let av_speed = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV).map_or(0.0, |v| v.speed);
    let ladder = episode.ladder.get_or_insert_with(|| SpeedLadder::new(config.target_speeds.clone(), av_speed));
    let advice = episode.advisor.as_mut().and_then(|a| advise(a, states, config.decision_period));
    let mut input = build_input(&config.policy, &obs, &priors, &AvSelf { set_speed: ladder.target_speed(), advice });
    // A shielded decision learns the distribution it was sampled from: the closed actions'
    // logits are masked in every update as they were in the rollout.
    input.allowed = socialdrive_planner::policy::PolicyInput::allowed_from_probabilities(&action.probabilities);
    let shield_open = config.shield_labels.map(|cfg| {
        socialdrive_planner::shield::open_actions(&crossings, config.advisor.leader(states), av_speed, ladder, &cfg)
    });
    if let Some(a) = socialdrive_sim::HighLevelAction::from_index(usize::from(action.action)) {
        ladder.apply(a);
    }
    Ok(Some(Transition {
        stamp_ns: stamp,
        input,
        action: u32::from(action.action),
        probabilities: action.probabilities,
        log_prob: action.log_prob,
        value: action.value,
        policy_version: action.policy_version,
        reward,
        r_ego: step.r_ego,
        r_coord: step.r_coord,
        advice,
        cost: f64::from(u8::from(step.collided)),
        shaping: 0.0,
        shield_open,
    }))
}

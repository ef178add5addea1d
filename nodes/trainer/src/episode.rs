//! Training data: episodes of transitions, one per decision of the learned planner, and the
//! filter that keeps only the current policy version's episodes for on-policy updates.

use socialdrive_planner::policy::{Advice, PolicyInput};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The AV collided or arrived: no value after the last decision.
    Terminal,
    /// The episode hit its time limit: the return continues, bootstrapped from the critic.
    Truncated,
}

/// One decision and what followed it.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Simulated time of the states the decision was taken on [ns].
    pub stamp_ns: u64,
    /// The policy's input, rebuilt from the bag with the planner's own code.
    pub input: PolicyInput,
    /// The action taken: 0 SLOW_DOWN, 1 CRUISE, 2 SPEED_UP.
    pub action: u32,
    /// The behaviour policy's probabilities, by action [-].
    pub probabilities: [f32; 3],
    /// ln π_behaviour(action | input), as the planner published it [-].
    pub log_prob: f32,
    /// The behaviour critic's V(input), as the planner published it [reward units].
    pub value: f32,
    /// The weights version that decided [-].
    pub policy_version: u32,
    /// R_global recomputed with the trainer's φ [reward units].
    pub reward: f64,
    /// R_E, the ego reward of the step [reward units].
    pub r_ego: f64,
    /// R_C, the coordination reward of the step [reward units].
    pub r_coord: f64,
    /// The rule-based advisor's advice on the decision's states (policies that read it).
    pub advice: Option<Advice>,
    /// The safety cost of the step: 1 when the AV collided in it, else 0 (the constraint
    /// signal of PPO-Lagrangian, as highway-env's `_cost()`: crashed) [cost units].
    pub cost: f64,
    /// The learner's shaping reward for the states this decision led to (the near-miss
    /// penalty, ≤ 0; 0 for an episode's last decision) [reward units].
    pub shaping: f64,
    /// The shield's open actions on the decision's states, recomputed from the bag whatever
    /// drove (`TransitionConfig::shield_labels`): what a shield head learns [-].
    pub shield_open: Option<[bool; 3]>,
}

/// One episode's decisions, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The simulator's episode index (`StepOutcome.episode`) [-].
    pub index: u32,
    pub transitions: Vec<Transition>,
    pub end: EpisodeEnd,
    /// The AV collided in the last step.
    pub collided: bool,
    /// The AV reached its goal in the last step.
    pub arrived: bool,
}

impl Episode {
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }

    /// Σ R_global, Σ R_E, Σ R_C over the episode (undiscounted) [reward units].
    pub fn returns(&self) -> (f64, f64, f64) {
        self.transitions.iter().fold((0.0, 0.0, 0.0), |(g, e, c), t| (g + t.reward, e + t.r_ego, c + t.r_coord))
    }

    /// Σ cost over the episode [cost units].
    pub fn cost(&self) -> f64 {
        self.transitions.iter().map(|t| t.cost).sum()
    }

    /// Whether every decision was taken by weights of `version`.
    pub fn is_version(&self, version: u32) -> bool {
        self.transitions.iter().all(|t| t.policy_version == version)
    }
}

/// Episodes kept for an on-policy update and what was left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct VersionCount {
    /// Episodes wholly of the current version [-].
    pub episodes: usize,
    /// Their decisions [-].
    pub decisions: usize,
    /// Episodes left out because some decision came from another version [-].
    pub stale_episodes: usize,
    /// Their decisions [-].
    pub stale_decisions: usize,
}

/// The episodes whose every decision was taken by `version` (PPO and A2C must not learn from
/// other versions' data: their ratios and advantages would be off-policy), and the count of
/// what was left out. An episode during which the planner swapped weights is left out whole,
/// since its return mixes both versions.
pub fn current_version(episodes: &[Episode], version: u32) -> (Vec<&Episode>, VersionCount) {
    let mut count = VersionCount::default();
    let mut kept = Vec::new();
    for e in episodes {
        if e.is_version(version) {
            count.episodes += 1;
            count.decisions += e.len();
            kept.push(e);
        } else {
            count.stale_episodes += 1;
            count.stale_decisions += e.len();
        }
    }
    (kept, count)
}

//! The trainer's configuration: which algorithm, the reward's φ, the budget, and each
//! algorithm's settings, with defaults, units and validation. Loaded from `config/trainer.yaml`
//! (ROS 2 params-file form) with [`TrainerConfig::load`].
//!
//! The paper (Table II) fixes for PPO: N_t = 10⁵ decisions, lr 1e-4, clip ε 0.2, γ 0.95, value
//! coefficient 0.5, entropy coefficient 0.01, and τ = 0.01 for DQN's target network. Everything
//! else is chosen here; each choice says why in its doc comment.

use serde::{Deserialize, Serialize};
use socialdrive_params::{ParamsErrors, Validate, Validator};
use std::path::Path;

/// The node name the trainer's params are selected with (`/**` selects every node).
pub const NODE_NAME: &str = "/trainer";

/// The update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// PPO-clip with GAE(λ) (PA-PPO with the attention network and latents; the plain-PPO
    /// baseline with the MLP and no priors: the network is the policy file's, not the rule's).
    Ppo,
    /// Advantage actor-critic: one gradient step per rollout, no clipping.
    A2c,
    /// DQN: Q-values are the policy network's logits, replay buffer, soft target network.
    Dqn,
}

impl Algorithm {
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Ppo => "ppo",
            Algorithm::A2c => "a2c",
            Algorithm::Dqn => "dqn",
        }
    }
}

/// PPO-clip (Schulman et al. 2017) with GAE(λ).
///
/// The paper's "S_u = 30 forward steps" per update is ambiguous: 30 decisions per update
/// would mean 3 333 updates of 30 samples each over N_t = 10⁵, too few samples per batch for
/// advantage normalisation or minibatches to mean anything; 30 episodes would make the batch
/// size depend on how fast the AV gets through. We take a fixed rollout of
/// `rollout_decisions` = 1024 decisions (whole episodes, so in practice a little more), close
/// to 30 episodes of the typical length, split into minibatches of 64 for 4 epochs: 64 Adam
/// steps per update, ~98 updates and ~6 250 steps in a 10⁵-decision run. Minibatches of 64 cost
/// the least per sample in candle on this 2-core CPU (the project's candle measurements: a
/// PPO minibatch step takes ~6 ms at 64 and ~37 ms at 256, i.e. ~40 % less per sample at 64).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Adam step size (paper: 1e-4) [-].
    pub learning_rate: f64,
    /// Adam's ε (CleanRL's 1e-5 rather than Adam's 1e-8: steadier first steps) [-].
    pub adam_epsilon: f64,
    /// Clip range ε of the probability ratio (paper: 0.2) [-].
    pub clip_epsilon: f64,
    /// Discount γ per decision (chosen: 0.99). The paper's 0.95 is per one-second step of
    /// highway-env; we decide five times a second, and 0.95^(1/5) = 0.990 keeps its horizon of
    /// ~20 s. At 0.95 per decision the horizon is 4 s, and a crash 2–3 s after the last chance
    /// to yield is discounted to about half [-].
    pub gamma: f64,
    /// Rewards are multiplied by this before GAE and the critic see them (chosen: 0.1). The
    /// policy's advantages are normalised, so only the critic feels it: returns of tens (a
    /// crash is −25) make the value loss dominate the clipped gradient norm. Measured over
    /// 10⁵ PA-PPO decisions: the critic's explained variance 0–0.1 at scale 1, 0.05–0.28 at
    /// 0.1; the rollouts' collision rate (~30 %) did not change [-].
    pub reward_scale: f64,
    /// GAE λ (chosen: 0.95, the value of the GAE paper and of CleanRL/SB3) [-].
    pub gae_lambda: f64,
    /// Weight of the value loss, a plain mean squared error (paper: 0.5) [-].
    pub value_coef: f64,
    /// Weight of the entropy bonus (paper: 0.01) [-].
    pub entropy_coef: f64,
    /// Passes over each rollout (chosen: 4, CleanRL's default) [-].
    pub epochs: usize,
    /// Decisions per minibatch (chosen: 64) [-].
    pub minibatch_size: usize,
    /// Gradients are scaled down to this global L2 norm (chosen: 0.5, CleanRL/SB3) [-].
    pub max_grad_norm: f64,
    /// Advantages are normalised per minibatch to mean 0 and standard deviation 1 (chosen:
    /// yes, CleanRL/SB3) [-].
    pub normalize_advantages: bool,
    /// Decisions of the current policy version collected before each update (whole episodes,
    /// so at least this many) [-].
    pub rollout_decisions: usize,
    /// Weight, at the run's first decision, of a cross-entropy term that pulls the policy
    /// towards the rule-based advisor's action (for policies that read the advice; chosen:
    /// 1). Without it PA-PPO does not learn to yield within 10⁵ decisions: every variant we
    /// measured (collision reward −25 to −500, γ 0.95/0.99, lr 1e-4/3e-4, 3·10⁵ decisions)
    /// kept 8–30 % collisions on unseen seeds. The term decays so that the returns, not the
    /// advisor, have the last word: the advisor's veto alone (always SPEED_UP unless it brakes)
    /// arrives in ~95 % of episodes with ~5 % time-outs, and PPO learns to do better [-].
    pub advisor_coef: f64,
    /// The weight once `advisor_decay_decisions` decisions are done, linear in between
    /// (chosen: 0, pure PPO for the second half: measured on 500 unseen seeds, PA-PPO then
    /// arrived in 99.2 % of episodes against 94.4 % with a lasting weight of 0.1, which only
    /// copied the advisor) [-].
    pub advisor_coef_end: f64,
    /// Decisions over which the weight goes from `advisor_coef` to `advisor_coef_end` (chosen:
    /// half of N_t). The advisor's action is the policy config's (`advice_brake`) [-].
    pub advisor_decay_decisions: u64,
    /// Weight of the shield head's loss (`rollout::shield_lesson`: the binary cross-entropy of
    /// its odds that each action is open against the shield's choice). Only `socialdrive train
    /// --shield-teacher` uses it (the other modes set it to 0): the rollouts run behind the
    /// shield and the head learns to stand in for it (chosen: 1, as the advisor term's
    /// weight) [-].
    pub shield_coef: f64,
}

impl PpoConfig {
    /// The advisor term's weight after `decisions` decisions of the run [-].
    pub fn advisor_coef_at(&self, decisions: u64) -> f64 {
        if self.advisor_decay_decisions == 0 {
            return self.advisor_coef_end;
        }
        let f = (decisions as f64 / self.advisor_decay_decisions as f64).min(1.0);
        self.advisor_coef + (self.advisor_coef_end - self.advisor_coef) * f
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            adam_epsilon: 1e-5,
            clip_epsilon: 0.2,
            gamma: 0.99,
            reward_scale: 0.1,
            gae_lambda: 0.95,
            value_coef: 0.5,
            entropy_coef: 0.01,
            epochs: 4,
            minibatch_size: 64,
            max_grad_norm: 0.5,
            normalize_advantages: true,
            rollout_decisions: 1024,
            advisor_coef: 1.0,
            advisor_coef_end: 0.0,
            advisor_decay_decisions: 50_000,
            shield_coef: 1.0,
        }
    }
}

impl Validate for PpoConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("learning_rate", self.learning_rate, "");
        v.positive("adam_epsilon", self.adam_epsilon, "");
        v.in_range("clip_epsilon", self.clip_epsilon, 0.0, 1.0, "");
        v.in_range("gamma", self.gamma, 0.0, 1.0, "");
        v.positive("reward_scale", self.reward_scale, "");
        v.in_range("gae_lambda", self.gae_lambda, 0.0, 1.0, "");
        v.non_negative("value_coef", self.value_coef, "");
        v.non_negative("entropy_coef", self.entropy_coef, "");
        v.positive_int("epochs", self.epochs as u64);
        v.positive_int("minibatch_size", self.minibatch_size as u64);
        v.positive("max_grad_norm", self.max_grad_norm, "");
        v.positive_int("rollout_decisions", self.rollout_decisions as u64);
        v.non_negative("advisor_coef", self.advisor_coef, "");
        v.non_negative("advisor_coef_end", self.advisor_coef_end, "");
        v.non_negative("shield_coef", self.shield_coef, "");
    }
}

/// A2C (Mnih et al. 2016), synchronous: the same network and loss terms as PPO without the
/// ratio or clipping, one gradient step over each whole rollout. Adam rather than RMSprop (one
/// optimiser for every algorithm). The paper gives no A2C settings: λ = 1 makes the targets
/// n-step returns up to the episode's end (bootstrapped at a time-out), SB3's A2C default;
/// the step size is SB3's 7e-4 because A2C takes ~8× fewer steps than PPO on the same budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct A2cConfig {
    /// Adam step size [-].
    pub learning_rate: f64,
    /// Adam's ε [-].
    pub adam_epsilon: f64,
    /// Discount γ per decision [-].
    pub gamma: f64,
    /// GAE λ (1: n-step returns to the episode's end) [-].
    pub gae_lambda: f64,
    /// Weight of the value loss (mean squared error) [-].
    pub value_coef: f64,
    /// Weight of the entropy bonus [-].
    pub entropy_coef: f64,
    /// Gradients are scaled down to this global L2 norm [-].
    pub max_grad_norm: f64,
    /// Advantages normalised over the rollout to mean 0, standard deviation 1 [-].
    pub normalize_advantages: bool,
    /// Decisions collected before each (single-step) update [-].
    pub rollout_decisions: usize,
    /// Weight of the shield head's loss, as PPO's `shield_coef` [-].
    pub shield_coef: f64,
}

impl Default for A2cConfig {
    fn default() -> Self {
        Self {
            learning_rate: 7e-4,
            adam_epsilon: 1e-5,
            gamma: 0.99,
            gae_lambda: 1.0,
            value_coef: 0.5,
            entropy_coef: 0.01,
            max_grad_norm: 0.5,
            normalize_advantages: false,
            rollout_decisions: 128,
            shield_coef: 1.0,
        }
    }
}

impl Validate for A2cConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("learning_rate", self.learning_rate, "");
        v.positive("adam_epsilon", self.adam_epsilon, "");
        v.in_range("gamma", self.gamma, 0.0, 1.0, "");
        v.in_range("gae_lambda", self.gae_lambda, 0.0, 1.0, "");
        v.non_negative("value_coef", self.value_coef, "");
        v.non_negative("entropy_coef", self.entropy_coef, "");
        v.positive("max_grad_norm", self.max_grad_norm, "");
        v.positive_int("rollout_decisions", self.rollout_decisions as u64);
        v.non_negative("shield_coef", self.shield_coef, "");
    }
}

/// DQN (Mnih et al. 2015) with a soft-updated target network (paper: τ = 0.01) and the Huber
/// loss. Q(s, ·) are the policy network's three logits (its value head is unused), so the
/// greedy policy of the same weights file is the greedy Q policy. The rollout side acts
/// ε-greedily with [`DqnConfig::epsilon_at`]. Buffer, batch, warm-up and ε schedule follow
/// highway-env's published DQN example (buffer 15 000, batch 32, learning starts 200, ε decayed
/// over the first 30 % of the run to 0.05).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Adam step size [-].
    pub learning_rate: f64,
    /// Adam's ε [-].
    pub adam_epsilon: f64,
    /// Discount γ per decision [-].
    pub gamma: f64,
    /// Decisions the replay buffer holds; the oldest go first [-].
    pub buffer_capacity: usize,
    /// Decisions per gradient step [-].
    pub batch_size: usize,
    /// No gradient step before the buffer holds this many decisions [-].
    pub learning_starts: usize,
    /// Gradient steps per decision added to the buffer (1: SB3's train_freq 1) [-].
    pub gradient_steps_per_decision: f64,
    /// Soft target update rate: θ' ← τ θ + (1 − τ) θ' after every gradient step (paper: 0.01) [-].
    pub tau: f64,
    /// The Huber loss is quadratic within ±δ of the target, linear outside [reward units].
    pub huber_delta: f64,
    /// Gradients are scaled down to this global L2 norm (SB3's DQN default) [-].
    pub max_grad_norm: f64,
    /// Exploration rate at decision 0 [-].
    pub epsilon_start: f64,
    /// Exploration rate after the decay [-].
    pub epsilon_end: f64,
    /// Decisions over which ε falls linearly from `epsilon_start` to `epsilon_end` [-].
    pub epsilon_decay_decisions: u64,
    /// Decisions collected between updates [-].
    pub rollout_decisions: usize,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            learning_rate: 5e-4,
            adam_epsilon: 1e-8,
            gamma: 0.99,
            buffer_capacity: 15_000,
            batch_size: 32,
            learning_starts: 200,
            gradient_steps_per_decision: 1.0,
            tau: 0.01,
            huber_delta: 1.0,
            max_grad_norm: 10.0,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_decisions: 30_000,
            rollout_decisions: 256,
        }
    }
}

impl DqnConfig {
    /// The exploration rate after `decisions` decisions: linear from `epsilon_start` to
    /// `epsilon_end` over `epsilon_decay_decisions`, then constant.
    pub fn epsilon_at(&self, decisions: u64) -> f64 {
        if self.epsilon_decay_decisions == 0 || decisions >= self.epsilon_decay_decisions {
            return self.epsilon_end;
        }
        let f = decisions as f64 / self.epsilon_decay_decisions as f64;
        self.epsilon_start + f * (self.epsilon_end - self.epsilon_start)
    }
}

impl Validate for DqnConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("learning_rate", self.learning_rate, "");
        v.positive("adam_epsilon", self.adam_epsilon, "");
        v.in_range("gamma", self.gamma, 0.0, 1.0, "");
        v.positive_int("buffer_capacity", self.buffer_capacity as u64);
        v.positive_int("batch_size", self.batch_size as u64);
        v.non_negative("gradient_steps_per_decision", self.gradient_steps_per_decision, "");
        v.in_range("tau", self.tau, 0.0, 1.0, "");
        v.positive("huber_delta", self.huber_delta, "reward units");
        v.positive("max_grad_norm", self.max_grad_norm, "");
        v.in_range("epsilon_start", self.epsilon_start, 0.0, 1.0, "");
        v.in_range("epsilon_end", self.epsilon_end, 0.0, 1.0, "");
        v.positive_int("rollout_decisions", self.rollout_decisions as u64);
    }
}

/// Safety as a constraint: the Lagrangian method of constrained RL (PPO-Lagrangian, Ray,
/// Achiam and Amodei 2019, as Safety Gym's baselines; the same mechanism for every update
/// rule). Each step carries a cost (1 when the AV collides, as highway-env's `_cost()`); the
/// learner maximises the reward minus λ times the cost, and after each rollout the multiplier
/// moves towards the budget by gradient ascent on the dual:
/// λ ← clamp(λ + `multiplier_lr` · (mean episode cost − `cost_budget`), 0, `multiplier_max`).
/// While crashes are more frequent than the budget allows, λ rises and crashing costs more;
/// once below, it falls and the reward alone speaks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Use the constraint (false: the reward alone) [-].
    pub enabled: bool,
    /// Expected cost per episode allowed, i.e. the collision probability per episode
    /// (chosen: 0.005, the learning issue's goal of at most 0.5 % collisions) [cost units].
    pub cost_budget: f64,
    /// Step size of the multiplier per rollout (chosen: 10, so that a rollout with 20 %
    /// collisions raises λ by ~2 reward units. Measured at 100: λ reached 568 within 10^5
    /// decisions while the near-uniform early policy crashed, and the run settled on
    /// standing still; docs/results/learning, try l1) [reward units per cost unit].
    pub multiplier_lr: f64,
    /// λ at the run's start [reward units per cost unit].
    pub multiplier_init: f64,
    /// λ never exceeds this (chosen: 200, at most doubling a crash's −200; a bound keeps
    /// the penalised return's scale finite) [reward units per cost unit].
    pub multiplier_max: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self { enabled: true, cost_budget: 0.005, multiplier_lr: 10.0, multiplier_init: 0.0, multiplier_max: 200.0 }
    }
}

impl SafetyConfig {
    /// The multiplier after a rollout whose episodes cost `episode_cost` on average.
    pub fn next_multiplier(&self, multiplier: f64, episode_cost: f64) -> f64 {
        (multiplier + self.multiplier_lr * (episode_cost - self.cost_budget)).clamp(0.0, self.multiplier_max)
    }
}

impl Validate for SafetyConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("cost_budget", self.cost_budget, "cost units");
        v.positive("multiplier_lr", self.multiplier_lr, "reward units per cost unit");
        v.non_negative("multiplier_init", self.multiplier_init, "reward units per cost unit");
        v.positive("multiplier_max", self.multiplier_max, "reward units per cost unit");
        v.check(
            "multiplier_init",
            self.multiplier_init <= self.multiplier_max,
            format!("= {}: must not exceed multiplier_max ({})", self.multiplier_init, self.multiplier_max),
        );
    }
}

/// Everything the trainer reads from `config/trainer.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainerConfig {
    /// `ppo`, `a2c` or `dqn`.
    pub algorithm: Algorithm,
    /// Coordination tendency φ of R_global = cos φ · R_E + sin φ · R_C, recomputed from each
    /// bag's R_E and R_C (default π/12, the paper's PA-PPO setting) [rad].
    pub phi: f64,
    /// Decisions of the whole run, N_t (paper: 10⁵) [-].
    pub total_decisions: u64,
    /// Seed of the trainer's own generator (minibatch order, replay sampling) [-].
    pub seed: u64,
    /// Stored and recomputed R_global may differ by this much when the φ values agree
    /// [reward units].
    pub reward_tolerance: f64,
    /// PPO and A2C divide the rewards by the running standard deviation of the discounted
    /// return (as SB3's `VecNormalize(norm_reward=True)` and CleanRL's `NormalizeReward`),
    /// instead of multiplying them by `ppo.reward_scale`: the critic's targets stay near unit
    /// scale whatever a crash costs and however λ grows [-].
    pub normalize_returns: bool,
    pub safety: SafetyConfig,
    /// The learner's near-miss penalty (reward shaping computed from the bags' states; not
    /// part of R_global).
    pub shaping: crate::shaping::ShapingConfig,
    pub ppo: PpoConfig,
    pub a2c: A2cConfig,
    pub dqn: DqnConfig,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Ppo,
            phi: std::f64::consts::PI / 12.0,
            total_decisions: 100_000,
            seed: 0,
            reward_tolerance: 1e-9,
            normalize_returns: true,
            safety: SafetyConfig::default(),
            shaping: crate::shaping::ShapingConfig::default(),
            ppo: PpoConfig::default(),
            a2c: A2cConfig::default(),
            dqn: DqnConfig::default(),
        }
    }
}

impl Validate for TrainerConfig {
    fn validate(&self, v: &mut Validator) {
        v.in_range("phi", self.phi, 0.0, std::f64::consts::FRAC_PI_2, "rad");
        v.positive_int("total_decisions", self.total_decisions);
        v.non_negative("reward_tolerance", self.reward_tolerance, "reward units");
        v.nested("safety", &self.safety);
        v.nested("shaping", &self.shaping);
        v.nested("ppo", &self.ppo);
        v.nested("a2c", &self.a2c);
        v.nested("dqn", &self.dqn);
    }
}

impl TrainerConfig {
    /// Loads params files (applied in order) and `key:=value` overrides for the trainer node.
    pub fn load(files: &[impl AsRef<Path>], overrides: &[(String, String)]) -> Result<Self, ParamsErrors> {
        socialdrive_params::load::<TrainerConfig>(files, overrides, NODE_NAME)
    }

    /// Decisions collected per update by the configured algorithm [-].
    pub fn rollout_decisions(&self) -> usize {
        match self.algorithm {
            Algorithm::Ppo => self.ppo.rollout_decisions,
            Algorithm::A2c => self.a2c.rollout_decisions,
            Algorithm::Dqn => self.dqn.rollout_decisions,
        }
    }

    /// The discount of the configured algorithm [-].
    pub fn gamma(&self) -> f64 {
        match self.algorithm {
            Algorithm::Ppo => self.ppo.gamma,
            Algorithm::A2c => self.a2c.gamma,
            Algorithm::Dqn => self.dqn.gamma,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_falls_linearly_then_stays() {
        let c = DqnConfig { epsilon_start: 1.0, epsilon_end: 0.1, epsilon_decay_decisions: 100, ..Default::default() };
        assert_eq!(c.epsilon_at(0), 1.0);
        assert!((c.epsilon_at(50) - 0.55).abs() < 1e-12);
        assert_eq!(c.epsilon_at(100), 0.1);
        assert_eq!(c.epsilon_at(10_000), 0.1);
    }

    #[test]
    fn bad_values_are_named_with_their_keys() {
        let overrides = [("ppo.clip_epsilon".to_string(), "-1".to_string())];
        let e = TrainerConfig::load(&[] as &[&str], &overrides).unwrap_err().to_string();
        assert!(e.contains("ppo.clip_epsilon"), "{e}");
        let overrides = [("ppo.clip".to_string(), "0.1".to_string())];
        let e = TrainerConfig::load(&[] as &[&str], &overrides).unwrap_err().to_string();
        assert!(e.contains("clip"), "an unknown key is refused: {e}");
    }
}

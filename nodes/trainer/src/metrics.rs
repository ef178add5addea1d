//! What one update reports, under stable names a reader can grep for (CleanRL's style:
//! `losses/approx_kl`, `losses/clipfrac`), and per-rollout episode statistics.

use crate::episode::Episode;
use serde::{Deserialize, Serialize};

/// One update's figures. Losses are means over every minibatch (PPO: every epoch's); a figure
/// an algorithm does not have is `null`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateMetrics {
    /// Updates done, this one included [-].
    pub update: u64,
    /// The version of the weights this update produced [-].
    pub policy_version: u32,
    /// Decisions the update learned from (DQN: added to the replay buffer) [-].
    #[serde(rename = "data/decisions")]
    pub decisions: usize,
    /// Episodes the update learned from [-].
    #[serde(rename = "data/episodes")]
    pub episodes: usize,
    /// Decisions left out as another policy version's (PPO, A2C) [-].
    #[serde(rename = "data/stale_decisions")]
    pub stale_decisions: usize,
    /// Optimiser steps taken [-].
    pub gradient_steps: u64,
    /// Clipped-surrogate (PPO) or policy-gradient (A2C) loss [-].
    #[serde(rename = "losses/policy")]
    pub policy_loss: Option<f64>,
    /// Mean squared error of the critic against its targets [reward units²].
    #[serde(rename = "losses/value")]
    pub value_loss: Option<f64>,
    /// Mean entropy of the policy [nats].
    #[serde(rename = "losses/entropy")]
    pub entropy: Option<f64>,
    /// KL(old ‖ new) estimated as mean((r − 1) − ln r) of the ratio r [nats].
    #[serde(rename = "losses/approx_kl")]
    pub approx_kl: Option<f64>,
    /// Share of decisions whose ratio left [1 − ε, 1 + ε] [-].
    #[serde(rename = "losses/clipfrac")]
    pub clipfrac: Option<f64>,
    /// 1 − Var(targets − V) / Var(targets) of the critic before the update [-].
    #[serde(rename = "losses/explained_variance")]
    pub explained_variance: Option<f64>,
    /// Mean gradient L2 norm before clipping: the whole network's, or the actor's alone with
    /// a separate critic [-].
    pub grad_norm: Option<f64>,
    /// Mean gradient L2 norm of a separate critic before clipping [-].
    pub grad_norm_critic: Option<f64>,
    /// Share of gradient steps whose (actor's) norm was above the clip [-].
    pub clipped_share: Option<f64>,
    /// Mean binary cross-entropy of the shield head against the shield's open actions
    /// (`rollout::shield_lesson`; networks with a shield head) [nats].
    #[serde(rename = "losses/shield")]
    pub shield_loss: Option<f64>,
    /// Share of the shield's closures that the head, before the step, gave odds of at least
    /// one half of being open: the closures it would have missed driving alone [-].
    #[serde(rename = "shield/missed_closures")]
    pub shield_missed: Option<f64>,
    /// λ, the safety multiplier this update's rewards were penalised with [reward units per
    /// cost unit].
    #[serde(rename = "safety/multiplier")]
    pub multiplier: Option<f64>,
    /// Mean cost per episode of the rollout (the collision rate) [cost units].
    #[serde(rename = "safety/episode_cost")]
    pub episode_cost: Option<f64>,
    /// The factor the (penalised) rewards were multiplied by before GAE [-].
    #[serde(rename = "data/reward_scale")]
    pub reward_scale: Option<f64>,
    /// Mean Huber TD loss (DQN) [reward units].
    #[serde(rename = "losses/td")]
    pub td_loss: Option<f64>,
    /// Mean Q(s, a) of the sampled decisions (DQN) [reward units].
    pub q_mean: Option<f64>,
    /// ε of the ε-greedy policy the next rollout should use (DQN) [-].
    pub epsilon: Option<f64>,
}

/// How the episodes of a rollout went.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RolloutStats {
    #[serde(rename = "charts/episodes")]
    pub episodes: usize,
    /// Mean undiscounted Σ R_global per episode [reward units].
    #[serde(rename = "charts/return_global")]
    pub return_global: f64,
    /// Mean Σ R_E [reward units].
    #[serde(rename = "charts/return_ego")]
    pub return_ego: f64,
    /// Mean Σ R_C [reward units].
    #[serde(rename = "charts/return_coord")]
    pub return_coord: f64,
    /// Mean decisions per episode [-].
    #[serde(rename = "charts/episode_length")]
    pub episode_length: f64,
    /// Share of episodes ending in a collision [-].
    #[serde(rename = "charts/collision_rate")]
    pub collision_rate: f64,
    /// Share of episodes where the AV arrived without colliding [-].
    #[serde(rename = "charts/success_rate")]
    pub success_rate: f64,
}

impl RolloutStats {
    /// Means over `episodes` (all zero for none).
    pub fn of<'a>(episodes: impl IntoIterator<Item = &'a Episode>) -> Self {
        let mut s = RolloutStats::default();
        for e in episodes {
            let (g, ego, c) = e.returns();
            s.episodes += 1;
            s.return_global += g;
            s.return_ego += ego;
            s.return_coord += c;
            s.episode_length += e.len() as f64;
            s.collision_rate += f64::from(u8::from(e.collided));
            s.success_rate += f64::from(u8::from(e.arrived && !e.collided));
        }
        if s.episodes > 0 {
            let n = s.episodes as f64;
            for x in [
                &mut s.return_global,
                &mut s.return_ego,
                &mut s.return_coord,
                &mut s.episode_length,
                &mut s.collision_rate,
                &mut s.success_rate,
            ] {
                *x /= n;
            }
        }
        s
    }
}

/// 1 − Var(y − ŷ) / Var(y); NaN when the targets do not vary.
pub fn explained_variance(predicted: &[f64], targets: &[f64]) -> f64 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n
    };
    let vy = var(&mut targets.iter().copied());
    let vr = var(&mut targets.iter().zip(predicted).map(|(y, p)| y - p));
    if vy == 0.0 { f64::NAN } else { 1.0 - vr / vy }
}

/// Running means of figures over minibatches.
#[derive(Debug, Default)]
pub(crate) struct Means {
    sums: Vec<f64>,
    n: usize,
}

impl Means {
    pub fn add(&mut self, values: &[f64]) {
        if self.sums.is_empty() {
            self.sums = vec![0.0; values.len()];
        }
        for (s, v) in self.sums.iter_mut().zip(values) {
            *s += v;
        }
        self.n += 1;
    }

    /// The mean of figure `k` (`None` before any `add`).
    pub fn get(&self, k: usize) -> Option<f64> {
        (self.n > 0).then(|| self.sums[k] / self.n as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metric_names_are_stable() {
        let m = UpdateMetrics { approx_kl: Some(0.5), ..Default::default() };
        let j = serde_json::to_value(&m).unwrap();
        for k in [
            "losses/policy",
            "losses/value",
            "losses/entropy",
            "losses/approx_kl",
            "losses/clipfrac",
            "losses/explained_variance",
            "grad_norm",
            "losses/td",
            "q_mean",
        ] {
            assert!(j.get(k).is_some(), "{k} in {j}");
        }
        assert_eq!(j["losses/approx_kl"], 0.5);
    }

    #[test]
    fn explained_variance_of_a_perfect_and_a_constant_critic() {
        let y = [1.0, 2.0, 3.0];
        assert_eq!(explained_variance(&y, &y), 1.0);
        assert_eq!(explained_variance(&[2.0; 3], &y), 0.0);
    }
}

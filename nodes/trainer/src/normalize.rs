//! Running return normalisation: rewards are divided by the running standard deviation of
//! the discounted return G_t = r_t + γ G_{t−1} (summed from each episode's start), as SB3's
//! `VecNormalize(norm_reward=True)` and CleanRL's `NormalizeReward` do. The critic then learns
//! targets of unit scale whether a crash costs 25 or 200 and however the safety multiplier
//! grows, and the advantages' scale stops depending on the reward's units.

use crate::episode::Episode;

/// Running mean and variance (Chan et al.'s parallel Welford update) of discounted returns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReturnNormalizer {
    /// Returns seen [-].
    pub count: f64,
    /// Their mean [reward units].
    pub mean: f64,
    /// Σ (G − mean)² [reward units²].
    pub m2: f64,
}

impl ReturnNormalizer {
    /// Adds the discounted returns of `episodes`, each decision's reward given by `reward`.
    pub fn observe<'a>(
        &mut self,
        episodes: impl IntoIterator<Item = &'a Episode>,
        gamma: f64,
        reward: impl Fn(&crate::episode::Transition) -> f64,
    ) {
        let mut returns = Vec::new();
        for e in episodes {
            let mut g = 0.0;
            for t in &e.transitions {
                g = reward(t) + gamma * g;
                returns.push(g);
            }
        }
        if returns.is_empty() {
            return;
        }
        let n = returns.len() as f64;
        let mean = returns.iter().sum::<f64>() / n;
        let m2 = returns.iter().map(|g| (g - mean).powi(2)).sum::<f64>();
        let total = self.count + n;
        let delta = mean - self.mean;
        self.mean += delta * n / total;
        self.m2 += m2 + delta * delta * self.count * n / total;
        self.count = total;
    }

    /// The factor rewards are multiplied by: 1 / √(variance + 1e-8), 1 before two returns.
    pub fn scale(&self) -> f64 {
        if self.count < 2.0 { 1.0 } else { 1.0 / (self.m2 / self.count + 1e-8).sqrt() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{EpisodeEnd, Transition};
    use socialdrive_planner::policy::PolicyInput;

    fn episode(rewards: &[f64]) -> Episode {
        let t = |r: f64| Transition {
            stamp_ns: 0,
            input: PolicyInput { features: Vec::new(), mask: Vec::new(), rows_without_prior: 0, allowed: None },
            action: 0,
            probabilities: [1.0 / 3.0; 3],
            log_prob: 0.0,
            value: 0.0,
            policy_version: 0,
            reward: r,
            r_ego: r,
            r_coord: 0.0,
            advice: None,
            cost: 0.0,
            shaping: 0.0,
            shield_open: None,
        };
        Episode {
            index: 0,
            transitions: rewards.iter().map(|&r| t(r)).collect(),
            end: EpisodeEnd::Terminal,
            collided: false,
            arrived: true,
        }
    }

    /// Returns 1, 1.5 (γ = 0.5) and 2, 2: mean 1.625, population variance 0.171875; fed in two
    /// batches the statistics equal those of one.
    #[test]
    fn statistics_merge_batches_and_scale_by_the_standard_deviation() {
        let (a, b) = (episode(&[1.0, 1.0]), episode(&[2.0, 1.0]));
        let mut one = ReturnNormalizer::default();
        one.observe([&a, &b], 0.5, |t| t.reward);
        let mut two = ReturnNormalizer::default();
        two.observe([&a], 0.5, |t| t.reward);
        two.observe([&b], 0.5, |t| t.reward);
        assert!((one.mean - 1.625).abs() < 1e-12 && (two.mean - 1.625).abs() < 1e-12);
        assert!((one.m2 / one.count - 0.171875).abs() < 1e-12);
        assert!((two.m2 - one.m2).abs() < 1e-12);
        assert!((one.scale() - 1.0 / (0.171875f64 + 1e-8).sqrt()).abs() < 1e-9);
        assert_eq!(ReturnNormalizer::default().scale(), 1.0);
    }
}

//! Generalised advantage estimation, GAE(λ) (Schulman et al. 2016), per episode, with the
//! difference between a terminal end and a time-out.
//!
//! δ_t = r_t + γ V(s_{t+1}) − V(s_t), A_t = δ_t + γλ A_{t+1}, and the value target is
//! A_t + V(s_t). After the last decision of a terminal episode V(s_T) = 0. After a time-out the
//! episode was cut, not ended, so V(s_T) is the critic's estimate of the state after the last
//! step. Bags hold no policy input after an episode's last step (the pipeline ends the episode
//! before publishing the next states), so the trainer passes the critic's value of the *last
//! decision's* input as that estimate: an approximation that is off by one step's worth of
//! value change, against the alternative of treating a time-out as a crash (V = 0), which
//! teaches the critic that waiting is deadly.

use crate::episode::EpisodeEnd;

/// Advantages and value targets of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Advantages {
    /// A_t per decision [reward units].
    pub advantages: Vec<f64>,
    /// A_t + V(s_t), the critic's targets [reward units].
    pub returns: Vec<f64>,
}

/// GAE(λ) for one episode: `rewards[t]` follows decision t, `values[t]` = V(s_t); `bootstrap`
/// is V(s_T) after the last decision, used only when the episode was `Truncated`.
pub fn gae(rewards: &[f64], values: &[f64], end: EpisodeEnd, bootstrap: f64, gamma: f64, lambda: f64) -> Advantages {
    assert_eq!(rewards.len(), values.len(), "one value per reward");
    let n = rewards.len();
    let mut advantages = vec![0.0; n];
    let mut next_advantage = 0.0;
    let mut next_value = match end {
        EpisodeEnd::Terminal => 0.0,
        EpisodeEnd::Truncated => bootstrap,
    };
    for t in (0..n).rev() {
        let delta = rewards[t] + gamma * next_value - values[t];
        next_advantage = delta + gamma * lambda * next_advantage;
        advantages[t] = next_advantage;
        next_value = values[t];
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    Advantages { advantages, returns }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three decisions by hand, γ = 0.9, λ = 0.8, rewards 1, 0, 2, values 0.5, 0.4, 0.3.
    #[test]
    fn three_steps_by_hand_terminal_and_truncated() {
        let (r, v) = ([1.0, 0.0, 2.0], [0.5, 0.4, 0.3]);
        // Terminal: δ2 = 2 − 0.3 = 1.7; δ1 = 0 + 0.9·0.3 − 0.4 = −0.13; δ0 = 1 + 0.9·0.4 − 0.5 = 0.86.
        // A2 = 1.7; A1 = −0.13 + 0.72·1.7 = 1.094; A0 = 0.86 + 0.72·1.094 = 1.64768.
        let t = gae(&r, &v, EpisodeEnd::Terminal, 99.0, 0.9, 0.8);
        let want = [1.64768, 1.094, 1.7];
        for (a, w) in t.advantages.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{:?}", t.advantages);
        }
        assert!((t.returns[0] - (1.64768 + 0.5)).abs() < 1e-12);
        // Truncated with bootstrap 0.3 (the last decision's value): δ2 = 2 + 0.27 − 0.3 = 1.97;
        // A1 = −0.13 + 0.72·1.97 = 1.2884; A0 = 0.86 + 0.72·1.2884 = 1.787648.
        let c = gae(&r, &v, EpisodeEnd::Truncated, 0.3, 0.9, 0.8);
        let want = [1.787648, 1.2884, 1.97];
        for (a, w) in c.advantages.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{:?}", c.advantages);
        }
    }

    #[test]
    fn lambda_one_gives_discounted_returns() {
        let r = [1.0, 1.0, 1.0];
        let t = gae(&r, &[0.0, 5.0, -3.0], EpisodeEnd::Terminal, 0.0, 0.5, 1.0);
        let want = [1.75, 1.5, 1.0];
        for (g, w) in t.returns.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{:?}", t.returns);
        }
    }
}

//! DQN with a replay buffer filled from every bag (any policy version: Q-learning is
//! off-policy), a soft-updated target network and the Huber loss. Q(s, ·) are the network's
//! three logits.
//!
//! A time-out is not terminal: its last transition's target bootstraps from
//! max_a Q_target(s_last, a) with s_last the last decision's own input (a bag holds no input
//! after an episode's last step; see [`crate::gae`] for the same approximation in PPO).

use crate::config::DqnConfig;
use crate::episode::{Episode, EpisodeEnd, Transition};
use crate::error::TrainerError;
use crate::metrics::{Means, UpdateMetrics};
use crate::optim::Adam;
use crate::rollout::{batch_of, check_inputs};
use candle_core::{D, Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::{PolicyInput, PolicyNet};

/// One stored decision.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayItem {
    pub input: PolicyInput,
    pub action: u32,
    /// R_global of the step [reward units].
    pub reward: f64,
    /// The next decision's input (an all-absent input after a terminal end).
    pub next_input: PolicyInput,
    /// The episode ended with this step (collision or arrival): no bootstrap.
    pub terminal: bool,
}

/// A ring buffer of decisions; when full, the oldest is overwritten.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplayBuffer {
    pub capacity: usize,
    pub items: Vec<ReplayItem>,
    /// Where the next item goes once full [-].
    pub head: usize,
}

impl ReplayBuffer {
    pub fn new(capacity: usize) -> Self {
        Self { capacity, items: Vec::new(), head: 0 }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn push(&mut self, item: ReplayItem) {
        if self.items.len() < self.capacity {
            self.items.push(item);
        } else {
            self.items[self.head] = item;
            self.head = (self.head + 1) % self.capacity;
        }
    }

    /// Adds every decision of `episode`, each with its `reward(transition)`.
    pub fn add_episode(&mut self, episode: &Episode, reward: &dyn Fn(&Transition) -> f64) {
        let t = &episode.transitions;
        for (k, tr) in t.iter().enumerate() {
            let last = k + 1 == t.len();
            let terminal = last && episode.end == EpisodeEnd::Terminal;
            let next_input = if !last {
                t[k + 1].input.clone()
            } else if terminal {
                PolicyInput {
                    features: vec![0.0; tr.input.features.len()],
                    mask: vec![0.0; tr.input.mask.len()],
                    rows_without_prior: 0,
                    allowed: None,
                }
            } else {
                tr.input.clone()
            };
            self.push(ReplayItem {
                input: tr.input.clone(),
                action: tr.action,
                reward: reward(tr),
                next_input,
                terminal,
            });
        }
    }
}

/// The Huber loss per element: ½d² for |d| ≤ δ, δ(|d| − ½δ) beyond.
pub fn huber(d: &Tensor, delta: f64) -> candle_core::Result<Tensor> {
    let a = d.abs()?;
    let quadratic = (d.sqr()? * 0.5)?;
    let linear = ((&a - 0.5 * delta)? * delta)?;
    a.le(delta)?.where_cond(&quadratic, &linear)
}

/// DQN's state beside the online network.
#[derive(Debug, Clone)]
pub struct DqnState {
    pub target: PolicyNet,
    pub replay: ReplayBuffer,
    /// Fractional gradient steps carried to the next update [-].
    pub step_carry: f64,
}

/// Adds `episodes` to the buffer, then takes round(decisions · gradient_steps_per_decision)
/// gradient steps (once the buffer holds `learning_starts`), each on `batch_size` decisions
/// drawn uniformly with replacement, soft-updating the target after each.
pub fn dqn_update(
    net: &PolicyNet,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
    config: &DqnConfig,
    state: &mut DqnState,
    episodes: &[Episode],
    reward: &dyn Fn(&Transition) -> f64,
) -> Result<UpdateMetrics, TrainerError> {
    check_inputs(net, episodes.iter().flat_map(|e| e.transitions.iter().map(|t| &t.input)))?;
    let added: usize = episodes.iter().map(Episode::len).sum();
    for e in episodes {
        state.replay.add_episode(e, reward);
    }
    let steps = if state.replay.len() >= config.learning_starts.max(1) {
        state.step_carry += added as f64 * config.gradient_steps_per_decision;
        let k = state.step_carry.floor();
        state.step_carry -= k;
        k as u64
    } else {
        0
    };
    let mut means = Means::default();
    for _ in 0..steps {
        let idx: Vec<usize> = (0..config.batch_size).map(|_| rng.random_range(0..state.replay.len())).collect();
        let items: Vec<&ReplayItem> = idx.iter().map(|&i| &state.replay.items[i]).collect();
        let inputs: Vec<&PolicyInput> = items.iter().map(|it| &it.input).collect();
        let next: Vec<&PolicyInput> = items.iter().map(|it| &it.next_input).collect();
        let all: Vec<usize> = (0..items.len()).collect();
        let n = items.len();
        let actions = Tensor::from_vec(items.iter().map(|it| it.action).collect::<Vec<u32>>(), n, &Device::Cpu)?;
        let q = net.forward(&batch_of(net, &inputs, &all)?)?.logits;
        let q_taken = q.gather(&actions.unsqueeze(1)?, 1)?.squeeze(1)?;
        let q_next: Vec<f32> =
            state.target.forward(&batch_of(net, &next, &all)?)?.logits.max(D::Minus1)?.detach().to_vec1()?;
        let targets: Vec<f32> = items
            .iter()
            .zip(&q_next)
            .map(|(it, &qn)| {
                let bootstrap = if it.terminal { 0.0 } else { config.gamma * f64::from(qn) };
                (it.reward + bootstrap) as f32
            })
            .collect();
        let td = (&q_taken - Tensor::from_vec(targets, n, &Device::Cpu)?)?;
        let loss = huber(&td, config.huber_delta)?.mean_all()?;
        let grad_norm = adam.step(net, &loss.backward()?, config.max_grad_norm)?.actor;
        soft_update(&state.target, net, config.tau)?;
        means.add(&[
            f64::from(loss.to_scalar::<f32>()?),
            f64::from(q_taken.mean_all()?.to_scalar::<f32>()?),
            grad_norm,
        ]);
    }
    Ok(UpdateMetrics {
        decisions: added,
        episodes: episodes.len(),
        gradient_steps: steps,
        td_loss: means.get(0),
        q_mean: means.get(1),
        grad_norm: means.get(2),
        ..Default::default()
    })
}

/// θ_target ← τ θ + (1 − τ) θ_target for every parameter.
pub fn soft_update(target: &PolicyNet, online: &PolicyNet, tau: f64) -> candle_core::Result<()> {
    for (name, t) in &target.vars {
        if let Some(o) = online.vars.get(name) {
            t.set(&((o.as_tensor().detach() * tau)? + (t.as_tensor() * (1.0 - tau))?)?)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huber_is_quadratic_inside_and_linear_outside() {
        let d = Tensor::new(&[0.5f32, -2.0, 3.0], &Device::Cpu).unwrap();
        let h: Vec<f32> = huber(&d, 1.0).unwrap().to_vec1().unwrap();
        assert_eq!(h, vec![0.125, 1.5, 2.5]);
    }

    #[test]
    fn the_ring_overwrites_the_oldest() {
        let item = |a| ReplayItem {
            input: PolicyInput { features: vec![], mask: vec![], rows_without_prior: 0, allowed: None },
            action: a,
            reward: 0.0,
            next_input: PolicyInput { features: vec![], mask: vec![], rows_without_prior: 0, allowed: None },
            terminal: false,
        };
        let mut b = ReplayBuffer::new(2);
        for a in 0..3 {
            b.push(item(a));
        }
        assert_eq!(b.items.iter().map(|i| i.action).collect::<Vec<_>>(), vec![2, 1]);
    }
}

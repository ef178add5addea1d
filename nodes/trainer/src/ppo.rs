//! PPO-clip (Schulman et al. 2017): `epochs` passes over one rollout of the current policy
//! version in shuffled minibatches, maximising the clipped surrogate
//! min(r·A, clip(r, 1 − ε, 1 + ε)·A) with r = π(a|s) / π_behaviour(a|s), minus c_v times the
//! critic's squared error, plus c_e times the entropy (and, for a network with a shield head,
//! `shield_coef` times its lesson, `rollout::shield_lesson`).

use crate::config::PpoConfig;
use crate::episode::{Episode, Transition};
use crate::error::TrainerError;
use crate::metrics::{Means, UpdateMetrics, explained_variance};
use crate::optim::Adam;
use crate::rollout::{batch_of, gather_f32, minibatches, normalised, prepare, shield_lesson, with_shield_lesson};
use candle_core::{Device, Tensor};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::PolicyNet;

/// The clipped surrogate objective per decision, min(r·A, clip(r, 1 − ε, 1 + ε)·A), to be
/// maximised. Where the clipped term is the smaller one, its gradient with respect to r is 0.
pub fn clipped_surrogate(ratio: &Tensor, advantages: &Tensor, clip_epsilon: f64) -> candle_core::Result<Tensor> {
    let unclipped = (ratio * advantages)?;
    let clipped = (ratio.clamp(1.0 - clip_epsilon, 1.0 + clip_epsilon)? * advantages)?;
    unclipped.minimum(&clipped)
}

/// One PPO update of `net` on `episodes` (all of the version that `net` is), with GAE(λ)
/// advantages from the critic before the update, on each decision's `reward(transition)`.
///
/// With `advisor_coef` > 0, the loss also holds `advisor_coef` times the mean cross-entropy
/// −ln π(a_advisor | s) over the decisions that carry advice.
pub fn ppo_update(
    net: &PolicyNet,
    adam: &mut Adam,
    rng: &mut ChaCha8Rng,
    config: &PpoConfig,
    episodes: &[&Episode],
    advisor_coef: f64,
    reward: &dyn Fn(&Transition) -> f64,
) -> Result<UpdateMetrics, TrainerError> {
    let r = prepare(net, episodes, config.gamma, config.gae_lambda, reward)?;
    // Per decision: the advised action and whether there is advice (weight 1) or not (0).
    let advised: Vec<(u32, f32)> = episodes
        .iter()
        .flat_map(|e| e.transitions.iter())
        .map(|t| t.advice.map_or((2, 0.0), |a| (a.action(net.config.advice_brake), 1.0)))
        .collect();
    let mut means = Means::default();
    let mut shield_means = Means::default();
    // The shield head's misses and the shield's closures, over every minibatch.
    let mut closures = (0usize, 0usize);
    let mut order: Vec<usize> = (0..r.len()).collect();
    for _ in 0..config.epochs {
        order.shuffle(rng);
        for idx in minibatches(&order, config.minibatch_size) {
            let b = batch_of(net, &r.inputs, idx)?;
            let actions =
                Tensor::from_vec(idx.iter().map(|&i| r.actions[i]).collect::<Vec<u32>>(), idx.len(), &Device::Cpu)?;
            let e = net.evaluation(&b, &actions)?;
            let (logp, entropy, value, all_logp) = (e.log_prob, e.entropy, e.value, e.log_probs);
            let old = Tensor::from_vec(
                idx.iter().map(|&i| r.old_log_probs[i]).collect::<Vec<f32>>(),
                idx.len(),
                &Device::Cpu,
            )?;
            let log_ratio = (logp - old)?;
            let ratio = log_ratio.exp()?;
            let adv = if config.normalize_advantages {
                let a = normalised(&r.advantages, idx);
                Tensor::from_vec(a.iter().map(|&x| x as f32).collect::<Vec<f32>>(), idx.len(), &Device::Cpu)?
            } else {
                gather_f32(&r.advantages, idx)?
            };
            let policy_loss = clipped_surrogate(&ratio, &adv, config.clip_epsilon)?.mean_all()?.neg()?;
            let value_loss = (value - gather_f32(&r.returns, idx)?)?.sqr()?.mean_all()?;
            let entropy = entropy.mean_all()?;
            let mut loss = ((&policy_loss + (&value_loss * config.value_coef)?)? - (&entropy * config.entropy_coef)?)?;
            if advisor_coef > 0.0 {
                let dev = &Device::Cpu;
                let a = Tensor::from_vec(idx.iter().map(|&i| advised[i].0).collect::<Vec<u32>>(), (idx.len(), 1), dev)?;
                let w = Tensor::from_vec(idx.iter().map(|&i| advised[i].1).collect::<Vec<f32>>(), idx.len(), dev)?;
                // The mean over the advised rows, as the doc says (not over the minibatch).
                let advised_rows = idx.iter().filter(|&&i| advised[i].1 > 0.0).count().max(1);
                let ce = (all_logp.gather(&a, 1)?.squeeze(1)? * w)?.sum_all()?.neg()? / (advised_rows as f64);
                loss = (loss + (ce? * advisor_coef)?)?;
            }
            let shield = shield_lesson(e.shield_logits.as_ref(), &r.shield_labels, idx)?;
            loss = with_shield_lesson(loss, shield.as_ref(), config.shield_coef)?;
            let norms = adam.step(net, &loss.backward()?, config.max_grad_norm)?;
            let ratios: Vec<f32> = ratio.detach().to_vec1()?;
            let n = ratios.len() as f64;
            let approx_kl = ratios.iter().map(|&x| f64::from(x - 1.0) - f64::from(x).ln()).sum::<f64>() / n;
            let clipfrac =
                ratios.iter().filter(|&&x| (f64::from(x) - 1.0).abs() > config.clip_epsilon).count() as f64 / n;
            means.add(&[
                f64::from(policy_loss.to_scalar::<f32>()?),
                f64::from(value_loss.to_scalar::<f32>()?),
                f64::from(entropy.to_scalar::<f32>()?),
                approx_kl,
                clipfrac,
                norms.actor,
                norms.critic.unwrap_or(f64::NAN),
                f64::from(u8::from(norms.actor > config.max_grad_norm)),
            ]);
            if let Some(lesson) = shield {
                shield_means.add(&[f64::from(lesson.loss.to_scalar::<f32>()?)]);
                closures.0 += lesson.missed;
                closures.1 += lesson.closures;
            }
        }
    }
    Ok(UpdateMetrics {
        decisions: r.len(),
        episodes: episodes.len(),
        gradient_steps: (config.epochs * minibatches(&order, config.minibatch_size).len()) as u64,
        policy_loss: means.get(0),
        value_loss: means.get(1),
        entropy: means.get(2),
        approx_kl: means.get(3),
        clipfrac: means.get(4),
        grad_norm: means.get(5),
        grad_norm_critic: means.get(6).filter(|x| x.is_finite()),
        clipped_share: means.get(7),
        shield_loss: shield_means.get(0),
        shield_missed: (closures.1 > 0).then(|| closures.0 as f64 / closures.1 as f64),
        explained_variance: Some(explained_variance(&r.values, &r.returns)),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;

    /// Hand values with ε = 0.2: A > 0 clips above 1.2, A < 0 clips below 0.8; inside the range
    /// the objective is r·A with gradient A, on a clipped branch it is constant.
    #[test]
    fn clipped_surrogate_by_hand_on_both_branches() {
        let ratio = Var::from_tensor(&Tensor::new(&[1.5f32, 0.5, 1.1, 0.5, 1.5, 0.9], &Device::Cpu).unwrap()).unwrap();
        let adv = Tensor::new(&[2.0f32, 2.0, 2.0, -1.0, -1.0, -1.0], &Device::Cpu).unwrap();
        let s = clipped_surrogate(ratio.as_tensor(), &adv, 0.2).unwrap();
        let got: Vec<f32> = s.to_vec1().unwrap();
        // A = 2: r 1.5 → min(3, 2.4) = 2.4 (clipped); r 0.5 → min(1, 1.6) = 1 (not clipped);
        // r 1.1 → 2.2. A = −1: r 0.5 → min(−0.5, −0.8) = −0.8 (clipped); r 1.5 → min(−1.5, −1.2)
        // = −1.5 (not clipped); r 0.9 → −0.9.
        let want = [2.4f32, 1.0, 2.2, -0.8, -1.5, -0.9];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        let grads = s.sum_all().unwrap().backward().unwrap();
        let g: Vec<f32> = grads.get(ratio.as_tensor()).unwrap().to_vec1().unwrap();
        let want = [0.0f32, 2.0, 2.0, 0.0, -1.0, -1.0];
        for (g1, w) in g.iter().zip(want) {
            assert!((g1 - w).abs() < 1e-6, "gradients {g:?}");
        }
    }
}

//! A2C: one gradient step over the whole rollout of the current version on
//! −mean(ln π(a|s) · A) + c_v · MSE(V, targets) − c_e · entropy, with GAE(λ) advantages (λ = 1:
//! n-step returns to the episode's end); no ratio, no clipping, no minibatches.

use crate::config::A2cConfig;
use crate::episode::{Episode, Transition};
use crate::error::TrainerError;
use crate::metrics::{UpdateMetrics, explained_variance};
use crate::optim::Adam;
use crate::rollout::{batch_of, gather_f32, normalised, prepare, shield_lesson, with_shield_lesson};
use candle_core::{Device, Tensor};
use socialdrive_planner::policy::PolicyNet;

/// One A2C update of `net` on `episodes` (all of the version that `net` is), on each
/// decision's `reward(transition)`.
pub fn a2c_update(
    net: &PolicyNet,
    adam: &mut Adam,
    config: &A2cConfig,
    episodes: &[&Episode],
    reward: &dyn Fn(&Transition) -> f64,
) -> Result<UpdateMetrics, TrainerError> {
    let r = prepare(net, episodes, config.gamma, config.gae_lambda, reward)?;
    let idx: Vec<usize> = (0..r.len()).collect();
    let b = batch_of(net, &r.inputs, &idx)?;
    let actions = Tensor::from_vec(r.actions.clone(), r.len(), &Device::Cpu)?;
    let e = net.evaluation(&b, &actions)?;
    let (logp, entropy, value) = (e.log_prob, e.entropy, e.value);
    let adv = if config.normalize_advantages {
        gather_f32(&normalised(&r.advantages, &idx), &idx)?
    } else {
        gather_f32(&r.advantages, &idx)?
    };
    let policy_loss = (logp * adv)?.mean_all()?.neg()?;
    let value_loss = (value - gather_f32(&r.returns, &idx)?)?.sqr()?.mean_all()?;
    let entropy = entropy.mean_all()?;
    let loss = ((&policy_loss + (&value_loss * config.value_coef)?)? - (&entropy * config.entropy_coef)?)?;
    let shield = shield_lesson(e.shield_logits.as_ref(), &r.shield_labels, &idx)?;
    let loss = with_shield_lesson(loss, shield.as_ref(), config.shield_coef)?;
    let norms = adam.step(net, &loss.backward()?, config.max_grad_norm)?;
    Ok(UpdateMetrics {
        decisions: r.len(),
        episodes: episodes.len(),
        gradient_steps: 1,
        policy_loss: Some(f64::from(policy_loss.to_scalar::<f32>()?)),
        value_loss: Some(f64::from(value_loss.to_scalar::<f32>()?)),
        entropy: Some(f64::from(entropy.to_scalar::<f32>()?)),
        explained_variance: Some(explained_variance(&r.values, &r.returns)),
        grad_norm: Some(norms.actor),
        grad_norm_critic: norms.critic,
        clipped_share: Some(f64::from(u8::from(norms.actor > config.max_grad_norm))),
        shield_loss: shield.as_ref().map(|l| l.loss.to_scalar::<f32>().map(f64::from)).transpose()?,
        shield_missed: shield.filter(|l| l.closures > 0).map(|l| l.missed as f64 / l.closures as f64),
        ..Default::default()
    })
}

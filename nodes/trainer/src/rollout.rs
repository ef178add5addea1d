//! A rollout of episodes flattened for an actor-critic update: inputs, actions, behaviour
//! log-probabilities, the critic's values before the update, and GAE advantages and targets.

use crate::episode::{Episode, EpisodeEnd, Transition};
use crate::error::TrainerError;
use crate::gae::gae;
use candle_core::{Device, Tensor};
use socialdrive_planner::policy::{PolicyBatch, PolicyInput, PolicyNet};

/// Decisions per forward pass when only values are needed (bounds memory) [-].
const VALUE_CHUNK: usize = 1024;

/// The decisions of a rollout, in episode order.
#[derive(Debug)]
pub struct Rollout<'a> {
    pub inputs: Vec<&'a PolicyInput>,
    pub actions: Vec<u32>,
    /// ln π_behaviour(a | s) as published by the planner [-].
    pub old_log_probs: Vec<f32>,
    /// V(s) of the network before the update [reward units].
    pub values: Vec<f64>,
    /// GAE(λ) advantages [reward units].
    pub advantages: Vec<f64>,
    /// Critic targets A + V [reward units].
    pub returns: Vec<f64>,
    /// What a shield head learns at each decision: the shield's open actions recomputed from
    /// the states where there are some, else those it recorded (nothing closed: all) [-].
    pub shield_labels: Vec<[bool; 3]>,
}

impl Rollout<'_> {
    pub fn len(&self) -> usize {
        self.inputs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }
}

/// Checks that every input fits `net` (rows × row width, one mask entry per row).
pub fn check_inputs<'a>(
    net: &PolicyNet,
    inputs: impl IntoIterator<Item = &'a PolicyInput>,
) -> Result<(), TrainerError> {
    let c = &net.config;
    let (rows, width) = (c.rows, c.row_width());
    for (k, i) in inputs.into_iter().enumerate() {
        if i.features.len() != rows * width || i.mask.len() != rows {
            return Err(TrainerError::Data(format!(
                "decision {k} has {} features and {} mask entries; the network reads {rows} rows of {width} \
                 (was the bag read with another policy config?)",
                i.features.len(),
                i.mask.len()
            )));
        }
    }
    Ok(())
}

/// The batch of `inputs[idx]` for each index.
pub fn batch_of(net: &PolicyNet, inputs: &[&PolicyInput], idx: &[usize]) -> candle_core::Result<PolicyBatch> {
    let chosen: Vec<&PolicyInput> = idx.iter().map(|&i| inputs[i]).collect();
    PolicyBatch::new(&net.config, &chosen, &Device::Cpu)
}

/// The shield head's lesson on one batch: the binary cross-entropy of its odds that CRUISE
/// and SPEED_UP are open against `labels[idx]`, the shield's open actions (SLOW_DOWN is never
/// closed, so it is not learnt), and how many of the shield's closures the head would have
/// left open.
///
/// Why a head of its own: behind the shield the closed actions' logits get no gradient from
/// the returns (their probability is exactly 0), so a policy that learns only from the
/// returns would drive unsafely without the shield. Teaching the action logits the closures
/// instead (−ln P(open) in the loss) was tried and pulls the whole policy towards SLOW_DOWN
/// (`docs/results/learning/`); a separate head learns the closures as a supervised problem,
/// beside an actor that learns exactly as behind the shield.
pub fn shield_lesson(
    shield_logits: Option<&Tensor>,
    labels: &[[bool; 3]],
    idx: &[usize],
) -> candle_core::Result<Option<ShieldLesson>> {
    let Some(logits) = shield_logits else { return Ok(None) };
    let open: Vec<[bool; 3]> = idx.iter().map(|&i| labels[i]).collect();
    let labels: Vec<f32> = open.iter().flat_map(|a| [f32::from(u8::from(a[1])), f32::from(u8::from(a[2]))]).collect();
    let y = Tensor::from_vec(labels, (idx.len(), 2), logits.device())?;
    let l = logits.narrow(1, 1, 2)?;
    // BCE with logits, stable form: max(l, 0) − l·y + ln(1 + e^−|l|).
    let bce = ((l.relu()? - (&l * &y)?)? + ((l.abs()?.neg()?.exp()? + 1.0)?.log()?))?;
    let predicted: Vec<Vec<f32>> = l.detach().to_vec2()?;
    let mut closures = 0;
    let mut missed = 0;
    for (a, p) in open.iter().zip(&predicted) {
        for k in 0..2 {
            if !a[k + 1] {
                closures += 1;
                missed += usize::from(p[k] >= 0.0);
            }
        }
    }
    Ok(Some(ShieldLesson { loss: bce.mean_all()?, closures, missed }))
}

/// One batch's shield-head loss and its misses.
#[derive(Debug)]
pub struct ShieldLesson {
    /// Mean binary cross-entropy [nats].
    pub loss: Tensor,
    /// Actions the shield closed in the batch [-].
    pub closures: usize,
    /// Of those, the ones the head gives odds of at least one half of being open [-].
    pub missed: usize,
}

/// `loss` plus `coef` times the lesson's loss, where there is a lesson and a weight.
pub fn with_shield_lesson(loss: Tensor, lesson: Option<&ShieldLesson>, coef: f64) -> candle_core::Result<Tensor> {
    match lesson {
        Some(l) if coef > 0.0 => loss + (&l.loss * coef)?,
        _ => Ok(loss),
    }
}

/// V(s) of every input under `net`, without gradients.
pub fn values_of(net: &PolicyNet, inputs: &[&PolicyInput]) -> candle_core::Result<Vec<f64>> {
    let mut out = Vec::with_capacity(inputs.len());
    for chunk in inputs.chunks(VALUE_CHUNK) {
        let b = PolicyBatch::new(&net.config, chunk, &Device::Cpu)?;
        let v: Vec<f32> = net.forward(&b)?.value.detach().to_vec1()?;
        out.extend(v.into_iter().map(f64::from));
    }
    Ok(out)
}

/// Flattens `episodes` and computes GAE(λ) with the current critic on each decision's
/// `reward(transition)` (the trainer's penalised and scaled reward); a truncated episode is
/// bootstrapped from the critic's value of its last decision's input (see [`crate::gae`]).
pub fn prepare<'a>(
    net: &PolicyNet,
    episodes: &[&'a Episode],
    gamma: f64,
    lambda: f64,
    reward: &dyn Fn(&Transition) -> f64,
) -> Result<Rollout<'a>, TrainerError> {
    let inputs: Vec<&PolicyInput> = episodes.iter().flat_map(|e| e.transitions.iter().map(|t| &t.input)).collect();
    check_inputs(net, inputs.iter().copied())?;
    let values = values_of(net, &inputs)?;
    let (mut advantages, mut returns) = (Vec::with_capacity(inputs.len()), Vec::with_capacity(inputs.len()));
    let mut start = 0;
    for e in episodes {
        let v = &values[start..start + e.len()];
        let rewards: Vec<f64> = e.transitions.iter().map(reward).collect();
        let bootstrap = match e.end {
            EpisodeEnd::Truncated => v.last().copied().unwrap_or(0.0),
            EpisodeEnd::Terminal => 0.0,
        };
        let a = gae(&rewards, v, e.end, bootstrap, gamma, lambda);
        advantages.extend(a.advantages);
        returns.extend(a.returns);
        start += e.len();
    }
    let transitions = || episodes.iter().flat_map(|e| e.transitions.iter());
    Ok(Rollout {
        actions: transitions().map(|t| t.action).collect(),
        old_log_probs: transitions().map(|t| t.log_prob).collect(),
        shield_labels: transitions().map(|t| t.shield_open.or(t.input.allowed).unwrap_or([true; 3])).collect(),
        inputs,
        values,
        advantages,
        returns,
    })
}

/// `x` scaled to mean 0 and (population) standard deviation 1, for the indices `idx`.
pub fn normalised(x: &[f64], idx: &[usize]) -> Vec<f64> {
    let n = idx.len() as f64;
    let mean = idx.iter().map(|&i| x[i]).sum::<f64>() / n;
    let std = (idx.iter().map(|&i| (x[i] - mean).powi(2)).sum::<f64>() / n).sqrt();
    idx.iter().map(|&i| (x[i] - mean) / (std + 1e-8)).collect()
}

/// An f32 tensor of `x[idx]`.
pub fn gather_f32(x: &[f64], idx: &[usize]) -> candle_core::Result<Tensor> {
    Tensor::from_vec(idx.iter().map(|&i| x[i] as f32).collect::<Vec<f32>>(), idx.len(), &Device::Cpu)
}

/// Splits `n` shuffled indices into near-equal minibatches of at most `size` (so no
/// minibatch is a tiny remainder).
pub fn minibatches(order: &[usize], size: usize) -> Vec<&[usize]> {
    if order.is_empty() {
        return Vec::new();
    }
    let count = order.len().div_ceil(size);
    let base = order.len() / count;
    let extra = order.len() % count;
    let mut out = Vec::with_capacity(count);
    let mut start = 0;
    for k in 0..count {
        let len = base + usize::from(k < extra);
        out.push(&order[start..start + len]);
        start += len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shield_lesson_is_the_cross_entropy_of_the_two_closable_actions() {
        let refs = [[true, true, false], [true; 3]];
        // Row 0: CRUISE open at odds σ(2), SPEED_UP (closed) at σ(1): a miss. Row 1: σ(0), σ(−1).
        let logits = Tensor::new(&[[5.0f32, 2.0, 1.0], [-3.0, 0.0, -1.0]], &Device::Cpu).unwrap();
        let lesson = shield_lesson(Some(&logits), &refs, &[0, 1]).unwrap().unwrap();
        let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
        let want = -(sig(2.0).ln() + (1.0 - sig(1.0)).ln() + sig(0.0).ln() + sig(-1.0).ln()) / 4.0;
        let got = f64::from(lesson.loss.to_scalar::<f32>().unwrap());
        assert!((got - want).abs() < 1e-6, "{got} against {want}");
        assert_eq!((lesson.closures, lesson.missed), (1, 1));
        assert!(shield_lesson(None, &refs, &[0, 1]).unwrap().is_none(), "no head: no lesson");
    }

    #[test]
    fn minibatches_cover_every_index_once_in_near_equal_parts() {
        let order: Vec<usize> = (0..130).collect();
        let parts = minibatches(&order, 64);
        assert_eq!(parts.iter().map(|p| p.len()).collect::<Vec<_>>(), vec![44, 43, 43]);
        assert_eq!(parts.concat(), order);
        assert_eq!(minibatches(&order[..64], 64).len(), 1);
    }
}

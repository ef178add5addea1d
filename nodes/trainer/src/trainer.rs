//! The trainer: one network, its optimiser, the trainer's generator and (DQN) the target
//! network and replay buffer; `update` runs the configured algorithm on a rollout's episodes
//! and makes the next policy version.

use crate::a2c::a2c_update;
use crate::config::{Algorithm, TrainerConfig};
use crate::dqn::{DqnState, ReplayBuffer, dqn_update};
use crate::episode::{Episode, current_version};
use crate::error::TrainerError;
use crate::metrics::UpdateMetrics;
use crate::normalize::ReturnNormalizer;
use crate::optim::Adam;
use crate::ppo::ppo_update;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use socialdrive_params::Validate;
use socialdrive_planner::policy::{PolicyFile, PolicyNet};

/// Everything a run needs to continue bit for bit: saved and loaded by
/// [`TrainerState::save`] / [`TrainerState::load`].
#[derive(Debug, Clone)]
pub struct TrainerState {
    pub config: TrainerConfig,
    /// The network being trained (its own storage, shared with no planner).
    pub net: PolicyNet,
    pub adam: Adam,
    /// Minibatch order (PPO) and replay sampling (DQN).
    pub rng: ChaCha8Rng,
    /// Target network and replay buffer (DQN only).
    pub dqn: Option<DqnState>,
    /// The version of `net` [-].
    pub version: u32,
    /// Updates done [-].
    pub updates: u64,
    /// Decisions learned from so far (DQN: added to the buffer) [-].
    pub decisions: u64,
    /// λ, the safety multiplier the next update penalises cost with [reward units per cost
    /// unit].
    pub multiplier: f64,
    /// Running statistics of the discounted (penalised) returns (PPO, A2C).
    pub returns: ReturnNormalizer,
}

/// A trainer (see the crate docs for the algorithms).
#[derive(Debug, Clone)]
pub struct Trainer {
    pub state: TrainerState,
}

impl Trainer {
    /// A trainer starting from `policy` (its weights are copied, so a planner holding the same
    /// file is not changed by training) with a generator seeded from `config.seed`.
    pub fn new(config: TrainerConfig, policy: &PolicyFile) -> Result<Self, TrainerError> {
        let mut v = socialdrive_params::Validator::new();
        config.validate(&mut v);
        if let Err(errors) = v.finish("trainer config") {
            let message = errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ");
            return Err(TrainerError::Data(message));
        }
        let net = policy.net.detached_copy()?;
        let (lr, eps) = match config.algorithm {
            Algorithm::Ppo => (config.ppo.learning_rate, config.ppo.adam_epsilon),
            Algorithm::A2c => (config.a2c.learning_rate, config.a2c.adam_epsilon),
            Algorithm::Dqn => (config.dqn.learning_rate, config.dqn.adam_epsilon),
        };
        let adam = Adam::new(&net, lr, eps)?;
        let dqn = match config.algorithm {
            Algorithm::Dqn => Some(DqnState {
                target: net.detached_copy()?,
                replay: ReplayBuffer::new(config.dqn.buffer_capacity),
                step_carry: 0.0,
            }),
            _ => None,
        };
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Ok(Trainer {
            state: TrainerState {
                multiplier: config.safety.multiplier_init,
                config,
                net,
                adam,
                rng,
                dqn,
                version: policy.version,
                updates: 0,
                decisions: 0,
                returns: ReturnNormalizer::default(),
            },
        })
    }

    pub fn from_state(state: TrainerState) -> Self {
        Trainer { state }
    }

    pub fn config(&self) -> &TrainerConfig {
        &self.state.config
    }

    pub fn net(&self) -> &PolicyNet {
        &self.state.net
    }

    /// The version of the current weights (what the next rollout's actions must carry for PPO
    /// and A2C to learn from them) [-].
    pub fn version(&self) -> u32 {
        self.state.version
    }

    /// Whether the run's budget of decisions is spent.
    pub fn finished(&self) -> bool {
        self.state.decisions >= self.state.config.total_decisions
    }

    /// The ε the next DQN rollout acts with (`None` for PPO and A2C) [-].
    pub fn epsilon(&self) -> Option<f64> {
        (self.state.config.algorithm == Algorithm::Dqn).then(|| self.state.config.dqn.epsilon_at(self.state.decisions))
    }

    /// The current weights as a policy file (a copy) of the current version.
    pub fn policy_file(&self, dpl_weights: Option<String>) -> Result<PolicyFile, TrainerError> {
        Ok(PolicyFile { net: self.state.net.detached_copy()?, version: self.state.version, dpl_weights, reward: None })
    }

    /// λ, the multiplier the next update penalises cost with (0 without the constraint).
    pub fn multiplier(&self) -> f64 {
        if self.state.config.safety.enabled { self.state.multiplier } else { 0.0 }
    }

    /// One update on a rollout's episodes; the weights become version + 1.
    ///
    /// The rewards learned from are R_global + shaping − λ·cost (λ: [`Trainer::multiplier`]); PPO and
    /// A2C then scale them by the running return normaliser (or PPO's fixed `reward_scale`).
    /// After the update λ moves towards the cost budget on the rollout's mean episode cost.
    ///
    /// PPO and A2C learn only from episodes whose every decision carries the current version
    /// (the rest are counted in `data/stale_decisions`); with none, the update is refused with
    /// [`TrainerError::NoCurrentData`] and nothing changes. DQN adds every episode to its
    /// replay buffer.
    pub fn update(&mut self, episodes: &[Episode]) -> Result<UpdateMetrics, TrainerError> {
        let multiplier = self.multiplier();
        let penalised = |t: &crate::episode::Transition| t.reward + t.shaping - multiplier * t.cost;
        let s = &mut self.state;
        let (mut m, costed) = match s.config.algorithm {
            Algorithm::Ppo | Algorithm::A2c => {
                let (kept, count) = current_version(episodes, s.version);
                if count.decisions == 0 {
                    return Err(TrainerError::NoCurrentData {
                        version: s.version,
                        stale_decisions: count.stale_decisions,
                    });
                }
                let gamma = s.config.gamma();
                let scale = if s.config.normalize_returns {
                    s.returns.observe(kept.iter().copied(), gamma, penalised);
                    s.returns.scale()
                } else if s.config.algorithm == Algorithm::Ppo {
                    s.config.ppo.reward_scale
                } else {
                    1.0
                };
                let scaled = |t: &crate::episode::Transition| scale * penalised(t);
                let mut m = if s.config.algorithm == Algorithm::Ppo {
                    let advisor_coef = s.config.ppo.advisor_coef_at(s.decisions);
                    ppo_update(&s.net, &mut s.adam, &mut s.rng, &s.config.ppo, &kept, advisor_coef, &scaled)?
                } else {
                    a2c_update(&s.net, &mut s.adam, &s.config.a2c, &kept, &scaled)?
                };
                m.stale_decisions = count.stale_decisions;
                m.reward_scale = Some(scale);
                (m, mean_cost(kept.iter().copied()))
            }
            Algorithm::Dqn => {
                let dqn = s.dqn.as_mut().ok_or_else(|| TrainerError::Data("DQN state missing".into()))?;
                let m = dqn_update(&s.net, &mut s.adam, &mut s.rng, &s.config.dqn, dqn, episodes, &penalised)?;
                (m, mean_cost(episodes.iter()))
            }
        };
        if s.config.safety.enabled {
            m.multiplier = Some(multiplier);
            m.episode_cost = costed;
            if let Some(c) = costed {
                s.multiplier = s.config.safety.next_multiplier(s.multiplier, c);
            }
        }
        s.updates += 1;
        s.version += 1;
        s.decisions += m.decisions as u64;
        m.update = s.updates;
        m.policy_version = s.version;
        m.epsilon = self.epsilon();
        Ok(m)
    }
}

/// Mean cost per episode (`None` for no episodes) [cost units].
fn mean_cost<'a>(episodes: impl Iterator<Item = &'a Episode>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for e in episodes {
        sum += e.cost();
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

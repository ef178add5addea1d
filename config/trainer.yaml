# Trainer parameters (ROS 2 params-file form) for `socialdrive train` and the trainer node.
# Every value here equals the built-in default (a test checks it); pass a copy with
# `--params-file FILE` or override with `-p key:=value`. Units are in brackets; [-] is
# dimensionless. The paper (Table II) fixes N_t, PPO's lr, ε, γ, c_v, c_e and DQN's τ; the
# rest is chosen, and the reason is in nodes/trainer/src/config.rs.
/**:
  ros__parameters:
    # Update rule: ppo (PA-PPO or plain PPO: the network and priors come from the policy
    # file), a2c or dqn.
    algorithm: ppo
    # Coordination tendency φ of R_global = cos φ·R_E + sin φ·R_C, recomputed from the bags'
    # R_E and R_C (π/12, the paper's PA-PPO setting) [rad].
    phi: 0.2617993877991494
    # Decisions of the whole run, N_t (paper: 10⁵) [-].
    total_decisions: 100000
    # Seed of the trainer's generator (minibatch order, replay sampling) [-].
    seed: 0
    # Stored and recomputed R_global may differ by this much (relative above 1) when the
    # bag's φ equals the trainer's [reward units].
    reward_tolerance: 1.0e-9
    # PPO and A2C divide the rewards by the running standard deviation of the discounted
    # return (SB3's VecNormalize, CleanRL's NormalizeReward) instead of multiplying them by
    # ppo.reward_scale [-].
    normalize_returns: true
    # Safety as a constraint (PPO-Lagrangian, Ray, Achiam and Amodei 2019): the learner
    # maximises R_global − λ·cost, cost 1 in a step where the AV collides; after each rollout
    # λ ← clamp(λ + multiplier_lr·(mean episode cost − cost_budget), 0, multiplier_max).
    safety:
      # Use the constraint [-].
      enabled: true
      # Collision probability per episode allowed (the learning issue's goal: 0.5 %) [cost units].
      cost_budget: 0.005
      # Step of λ per rollout per unit of excess cost (at 100, λ rose to 568 while the early,
      # near-uniform policy crashed, and the run settled on standing still) [reward units
      # per cost unit].
      multiplier_lr: 10.0
      # λ at the start [reward units per cost unit].
      multiplier_init: 0.0
      # λ's bound: at most doubling a crash's −200 [reward units per cost unit].
      multiplier_max: 200.0
    # The learner's near-miss penalty (shaping computed from the bags' states, not part of
    # R_global): at each decision, the AV's closest approach to each HV over the next
    # near_miss_horizon seconds at constant velocities.
    shaping:
      # Penalty per decision at the worst risk, 0 for none [reward units].
      near_miss_penalty: 0.0
      # How far ahead the closest approach is predicted [s].
      near_miss_horizon: 2.0
      # Closest approaches below this count, linearly worse towards 0 m [m].
      near_miss_distance: 4.0
    ppo:
      # Adam step size (paper: 1e-4) [-].
      learning_rate: 0.0001
      # Adam's ε (CleanRL's 1e-5) [-].
      adam_epsilon: 1.0e-5
      # Clip range ε of the probability ratio (paper: 0.2) [-].
      clip_epsilon: 0.2
      # Discount γ per decision (0.95 per second in the paper's 1 Hz steps ≈ 0.99 per
      # decision at our 5 Hz) [-].
      gamma: 0.99
      # With normalize_returns false: rewards are multiplied by this before GAE and the critic
      # see them (chosen: 0.1; the policy's advantages are normalised, so only the critic's
      # scale changes) [-].
      reward_scale: 0.1
      # GAE λ (chosen: 0.95) [-].
      gae_lambda: 0.95
      # Weight of the value loss, a mean squared error (paper: 0.5) [-].
      value_coef: 0.5
      # Weight of the entropy bonus (paper: 0.01) [-].
      entropy_coef: 0.01
      # Passes over each rollout (chosen: 4) [-].
      epochs: 4
      # Decisions per minibatch (chosen: 64) [-].
      minibatch_size: 64
      # Gradients are scaled down to this global L2 norm (chosen: 0.5) [-].
      max_grad_norm: 0.5
      # Normalise advantages per minibatch to mean 0, standard deviation 1 (chosen) [-].
      normalize_advantages: true
      # Decisions of the current policy version per update, whole episodes (the paper's
      # "S_u = 30 forward steps" is ambiguous; see config.rs) [-].
      rollout_decisions: 1024
      # Weight, at decision 0 of the run, of the cross-entropy pulling the policy towards
      # the rule-based advisor's action (only with `socialdrive train --advisor imitation`;
      # the other modes set it and its end value to 0) [-].
      advisor_coef: 1.0
      # The weight after advisor_decay_decisions decisions (linear in between) [-].
      advisor_coef_end: 0.0
      # Decisions over which the weight decays [-].
      advisor_decay_decisions: 50000
      # Weight of the shield head's loss: the binary cross-entropy of its odds that each
      # action is open against the shield's choice (only with `socialdrive train
      # --shield-teacher`; the other modes set it to 0) [-].
      shield_coef: 1.0
    a2c:
      # Adam step size (SB3's A2C default) [-].
      learning_rate: 0.0007
      # Adam's ε [-].
      adam_epsilon: 1.0e-5
      # Discount γ per decision (as PPO's) [-].
      gamma: 0.99
      # GAE λ (1: n-step returns to the episode's end, bootstrapped at a time-out) [-].
      gae_lambda: 1.0
      # Weight of the value loss (mean squared error) [-].
      value_coef: 0.5
      # Weight of the entropy bonus [-].
      entropy_coef: 0.01
      # Gradients are scaled down to this global L2 norm [-].
      max_grad_norm: 0.5
      # Normalise advantages over the rollout [-].
      normalize_advantages: false
      # Decisions per (single-step) update [-].
      rollout_decisions: 128
      # Weight of the shield head's loss, as ppo.shield_coef [-].
      shield_coef: 1.0
    dqn:
      # Adam step size [-].
      learning_rate: 0.0005
      # Adam's ε [-].
      adam_epsilon: 1.0e-8
      # Discount γ per decision (as PPO's) [-].
      gamma: 0.99
      # Decisions the replay buffer holds, oldest overwritten first [-].
      buffer_capacity: 15000
      # Decisions per gradient step [-].
      batch_size: 32
      # No gradient step before the buffer holds this many decisions [-].
      learning_starts: 200
      # Gradient steps per decision added to the buffer [-].
      gradient_steps_per_decision: 1.0
      # Soft target update θ' ← τθ + (1 − τ)θ' after every gradient step (paper: 0.01) [-].
      tau: 0.01
      # The Huber loss is quadratic within ±δ of the target, linear outside [reward units].
      huber_delta: 1.0
      # Gradients are scaled down to this global L2 norm [-].
      max_grad_norm: 10.0
      # Exploration rate ε at decision 0 of the run [-].
      epsilon_start: 1.0
      # Exploration rate after the decay [-].
      epsilon_end: 0.05
      # Decisions over which ε falls linearly from epsilon_start to epsilon_end [-].
      epsilon_decay_decisions: 30000
      # Decisions collected between updates [-].
      rollout_decisions: 256

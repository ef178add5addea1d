//! The update rules learn problems with a known optimum, and a run resumed from a saved state
//! continues bit for bit.
//!
//! - a contextual bandit for PPO and A2C: one HV row whose x decides the best action;
//! - a 5-state chain for DQN: moving right reaches the goal, time-outs are truncations.

use candle_core::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::net::{greedy, learned_open, probabilities, sample};
use socialdrive_planner::policy::{
    Advice, PolicyBatch, PolicyConfig, PolicyFile, PolicyInput, PolicyKind, PolicyNet, PriorsKind, RowFrame,
};
use socialdrive_trainer::{Algorithm, Episode, EpisodeEnd, Trainer, TrainerConfig, TrainerState, Transition};

/// Rows of [x, y, vx, vy] alone (no second frame, set speed or advice).
fn small(kind: PolicyKind, rows: usize) -> PolicyConfig {
    PolicyConfig {
        kind,
        priors: PriorsKind::None,
        frame: RowFrame::Relative,
        set_speed: false,
        advisor: false,
        rows,
        hidden_size: 32,
        attention_size: 32,
        ..Default::default()
    }
}

fn policy(config: &PolicyConfig, seed: u64) -> PolicyFile {
    PolicyFile {
        net: PolicyNet::init(config, seed, &Device::Cpu).unwrap(),
        version: 0,
        dpl_weights: None,
        reward: None,
    }
}

/// Logits and values of `inputs`, as the planner computes them.
fn forward(net: &PolicyNet, inputs: &[PolicyInput]) -> (Vec<Vec<f32>>, Vec<f32>) {
    let refs: Vec<&PolicyInput> = inputs.iter().collect();
    let out = net.forward(&PolicyBatch::new(&net.config, &refs, &Device::Cpu).unwrap()).unwrap();
    (out.logits.to_vec2().unwrap(), out.value.to_vec1().unwrap())
}

fn transition(input: PolicyInput, action: usize, logits: &[f32], value: f32, version: u32, reward: f64) -> Transition {
    let p = probabilities(logits);
    Transition {
        stamp_ns: 0,
        input,
        action: action as u32,
        probabilities: p.map(|x| x as f32),
        log_prob: p[action].max(f64::MIN_POSITIVE).ln() as f32,
        value,
        policy_version: version,
        reward,
        r_ego: reward,
        r_coord: 0.0,
        advice: None,
        cost: 0.0,
        shaping: 0.0,
        shield_open: None,
    }
}

// ---- the contextual bandit -------------------------------------------------------------------

/// Three rows (AV, one HV, padding); the HV's x in [−1, 1] picks the best action:
/// SLOW_DOWN below −1/3, CRUISE in between, SPEED_UP above 1/3.
fn bandit_input(x: f32) -> PolicyInput {
    let mut features = vec![0.0; 3 * 4];
    features[2] = 0.5; // the AV's vx
    features[4] = x;
    features[5] = 0.3;
    PolicyInput { features, mask: vec![1.0, 1.0, 0.0], rows_without_prior: 0, allowed: None }
}

fn best_action(x: f32) -> usize {
    if x < -1.0 / 3.0 {
        0
    } else if x > 1.0 / 3.0 {
        2
    } else {
        1
    }
}

/// One rollout of `n` one-decision episodes, acting by sampling from the trainer's policy.
fn bandit_rollout(trainer: &Trainer, n: usize, seed: u64) -> Vec<Episode> {
    contextual_rollout(trainer, n, seed, bandit_input, best_action)
}

/// `n` one-decision episodes on contexts x uniform in [−1, 1), each the input `input_of(x)`,
/// acting by sampling from the trainer's (masked) policy; reward 1 for `best_of(x)`, else 0.
fn contextual_rollout(
    trainer: &Trainer,
    n: usize,
    seed: u64,
    input_of: fn(f32) -> PolicyInput,
    best_of: fn(f32) -> usize,
) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let xs: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let inputs: Vec<PolicyInput> = xs.iter().map(|&x| input_of(x)).collect();
    let (logits, values) = forward(trainer.net(), &inputs);
    inputs
        .into_iter()
        .enumerate()
        .map(|(k, input)| {
            let a = sample(&probabilities(&logits[k]), &mut rng);
            let reward = f64::from(u8::from(a == best_of(xs[k])));
            Episode {
                index: k as u32,
                transitions: vec![transition(input, a, &logits[k], values[k], trainer.version(), reward)],
                end: EpisodeEnd::Terminal,
                collided: false,
                arrived: reward > 0.0,
            }
        })
        .collect()
}

/// Share of 600 evenly spaced contexts (off the boundaries) where the greedy action is best.
fn greedy_accuracy(net: &PolicyNet) -> f64 {
    let xs: Vec<f32> =
        (0..600).map(|k| -0.999 + 1.998 * k as f32 / 599.0).filter(|x| (x.abs() - 1.0 / 3.0).abs() > 0.02).collect();
    let inputs: Vec<PolicyInput> = xs.iter().map(|&x| bandit_input(x)).collect();
    let (logits, _) = forward(net, &inputs);
    let right = xs.iter().zip(&logits).filter(|(x, l)| greedy(&probabilities(l)) == best_action(**x)).count();
    right as f64 / xs.len() as f64
}

fn bandit_config(algorithm: Algorithm) -> TrainerConfig {
    let mut c = TrainerConfig { algorithm, seed: 5, ..Default::default() };
    // A larger step than the paper's 1e-4 keeps the test short; everything else is the default.
    c.ppo.learning_rate = 1e-3;
    c.a2c.learning_rate = 3e-3;
    c
}

#[test]
fn ppo_learns_a_contextual_bandit() {
    let config = bandit_config(Algorithm::Ppo);
    let mut trainer = Trainer::new(config, &policy(&small(PolicyKind::Attention, 3), 1)).unwrap();
    let before = greedy_accuracy(trainer.net());
    let mut last = None;
    for u in 0..40 {
        let episodes = bandit_rollout(&trainer, 256, 100 + u);
        last = Some(trainer.update(&episodes).unwrap());
    }
    let after = greedy_accuracy(trainer.net());
    let m = last.unwrap();
    eprintln!("PPO bandit: greedy accuracy {before:.3} → {after:.3}; last update {m:?}");
    assert!(before < 0.7, "the untrained policy is not already optimal ({before})");
    assert!(after > 0.95, "greedy action optimal in {after:.3} of contexts");
    assert_eq!(trainer.version(), 40);
    assert!(m.approx_kl.unwrap() >= 0.0 && m.clipfrac.unwrap() >= 0.0);
}

#[test]
fn a2c_learns_a_contextual_bandit() {
    let mut trainer = Trainer::new(bandit_config(Algorithm::A2c), &policy(&small(PolicyKind::Mlp, 3), 2)).unwrap();
    for u in 0..150 {
        let episodes = bandit_rollout(&trainer, 128, 500 + u);
        trainer.update(&episodes).unwrap();
    }
    let after = greedy_accuracy(trainer.net());
    eprintln!("A2C bandit: greedy accuracy {after:.3}");
    assert!(after > 0.9, "greedy action optimal in {after:.3} of contexts");
}

#[test]
fn on_policy_updates_leave_out_other_versions() {
    let mut trainer = Trainer::new(bandit_config(Algorithm::Ppo), &policy(&small(PolicyKind::Mlp, 3), 3)).unwrap();
    let mut episodes = bandit_rollout(&trainer, 64, 1);
    for e in episodes.iter_mut().take(10) {
        e.transitions[0].policy_version = 7;
    }
    let m = trainer.update(&episodes).unwrap();
    assert_eq!((m.decisions, m.stale_decisions), (54, 10));
    // Now every episode is of version 0, the trainer's is 1: refused, nothing changes.
    let err = trainer.update(&episodes[10..]).unwrap_err();
    assert!(err.to_string().contains("current policy version 1"), "{err}");
    assert_eq!(trainer.version(), 1);
}

// ---- the chain -------------------------------------------------------------------------------

/// States 0..=3 one-hot in the AV row; state 4 is the goal (terminal, reward 1).
fn chain_input(s: usize) -> PolicyInput {
    let mut features = vec![0.0; 2 * 4];
    features[s] = 1.0;
    PolicyInput { features, mask: vec![1.0, 0.0], rows_without_prior: 0, allowed: None }
}

/// Episodes from random starts, ε-greedy on Q = logits, 8 decisions at most (then a time-out).
fn chain_rollout(trainer: &Trainer, decisions: usize, seed: u64) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let eps = trainer.epsilon().unwrap();
    let mut episodes = Vec::new();
    let mut n = 0;
    while n < decisions {
        let mut s = rng.random_range(0..4usize);
        let mut transitions = Vec::new();
        let end = loop {
            let (logits, values) = forward(trainer.net(), &[chain_input(s)]);
            let a = if rng.random::<f64>() < eps {
                rng.random_range(0..3usize)
            } else {
                greedy(&probabilities(&logits[0]))
            };
            let next = match a {
                0 => s.saturating_sub(1),
                1 => s,
                _ => s + 1,
            };
            let reward = f64::from(u8::from(next == 4));
            transitions.push(transition(chain_input(s), a, &logits[0], values[0], trainer.version(), reward));
            s = next;
            if s == 4 {
                break EpisodeEnd::Terminal;
            }
            if transitions.len() == 8 {
                break EpisodeEnd::Truncated;
            }
        };
        n += transitions.len();
        let arrived = end == EpisodeEnd::Terminal;
        episodes.push(Episode { index: episodes.len() as u32, transitions, end, collided: false, arrived });
    }
    episodes
}

fn chain_config() -> TrainerConfig {
    let mut c = TrainerConfig { algorithm: Algorithm::Dqn, seed: 9, ..Default::default() };
    c.dqn.learning_rate = 1e-3;
    c.dqn.gamma = 0.95;
    c.dqn.learning_starts = 100;
    c.dqn.epsilon_decay_decisions = 1500;
    c.dqn.epsilon_end = 0.1;
    c
}

#[test]
fn dqn_learns_a_five_state_chain() {
    let mut trainer = Trainer::new(chain_config(), &policy(&small(PolicyKind::Mlp, 2), 4)).unwrap();
    for u in 0..50 {
        let episodes = chain_rollout(&trainer, 64, 1000 + u);
        trainer.update(&episodes).unwrap();
    }
    let inputs: Vec<PolicyInput> = (0..4).map(chain_input).collect();
    let (q, _) = forward(trainer.net(), &inputs);
    eprintln!("DQN chain Q: {q:?}");
    for (s, row) in q.iter().enumerate() {
        assert_eq!(greedy(&probabilities(row)), 2, "state {s}: Q {row:?}");
        let optimum = (chain_config().dqn.gamma as f32).powi(3 - s as i32);
        assert!((row[2] - optimum).abs() < 0.1, "state {s}: Q(right) {} vs {optimum}", row[2]);
    }
}

// ---- resume ----------------------------------------------------------------------------------

fn weights(net: &PolicyNet) -> Vec<Vec<f32>> {
    net.vars.values().map(|v| v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()).collect()
}

/// `updates` updates of `trainer`, each on a rollout drawn by `rollout(trainer, update index)`.
fn run(trainer: &mut Trainer, from: u64, to: u64, rollout: &dyn Fn(&Trainer, u64) -> Vec<Episode>) -> Vec<String> {
    (from..to).map(|u| serde_json::to_string(&trainer.update(&rollout(trainer, u)).unwrap()).unwrap()).collect()
}

fn resume_equals_uninterrupted(
    config: TrainerConfig,
    policy: PolicyFile,
    rollout: &dyn Fn(&Trainer, u64) -> Vec<Episode>,
) {
    let dir = tempfile::tempdir().unwrap();
    let mut straight = Trainer::new(config.clone(), &policy).unwrap();
    let metrics = run(&mut straight, 0, 6, rollout);

    let mut first = Trainer::new(config, &policy).unwrap();
    let mut resumed_metrics = run(&mut first, 0, 3, rollout);
    let path = dir.path().join("state.safetensors");
    first.state.save(&path).unwrap();
    drop(first);
    let mut resumed = Trainer::from_state(TrainerState::load(&path).unwrap());
    resumed_metrics.extend(run(&mut resumed, 3, 6, rollout));

    assert_eq!(metrics, resumed_metrics);
    assert_eq!(weights(straight.net()), weights(resumed.net()), "weights bit for bit");
    assert_eq!(straight.state.adam.steps, resumed.state.adam.steps);
    assert_eq!(straight.state.rng, resumed.state.rng);
}

#[test]
fn a_resumed_ppo_run_equals_an_uninterrupted_one() {
    let cfg = bandit_config(Algorithm::Ppo);
    resume_equals_uninterrupted(cfg, policy(&small(PolicyKind::Attention, 3), 7), &|t, u| bandit_rollout(t, 200, u));
}

#[test]
fn a_resumed_dqn_run_equals_an_uninterrupted_one() {
    let mut cfg = chain_config();
    cfg.dqn.learning_starts = 50;
    cfg.dqn.gradient_steps_per_decision = 0.3; // a fractional carry crosses the save
    resume_equals_uninterrupted(cfg, policy(&small(PolicyKind::Mlp, 2), 8), &|t, u| chain_rollout(t, 40, u));
}

#[test]
fn a_damaged_state_file_is_refused_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.safetensors");
    std::fs::write(&path, b"not a state").unwrap();
    let e = TrainerState::load(&path).unwrap_err().to_string();
    assert!(e.contains("state.safetensors") && e.contains("not a safetensors file"), "{e}");
}

// ---- the advisor term ------------------------------------------------------------------------

/// Episodes of one decision with reward 0 whose advice brakes (acceleration 6x m/s²) for the
/// context x: the advised action is SLOW_DOWN below x = −1/12 (−0.5 m/s²), else SPEED_UP.
fn advised_rollout(trainer: &Trainer, n: usize, seed: u64) -> Vec<Episode> {
    let mut episodes = bandit_rollout(trainer, n, seed);
    for e in &mut episodes {
        let t = &mut e.transitions[0];
        t.reward = 0.0;
        let x = f64::from(t.input.features[4]);
        t.advice = Some(Advice { acceleration: 6.0 * x, yielding: x < 0.0, committed: false });
    }
    episodes
}

fn advice_agreement(net: &PolicyNet) -> f64 {
    let xs: Vec<f32> =
        (0..400).map(|k| -0.999 + 1.998 * k as f32 / 399.0).filter(|x| (x + 1.0 / 12.0).abs() > 0.02).collect();
    let inputs: Vec<PolicyInput> = xs.iter().map(|&x| bandit_input(x)).collect();
    let (logits, _) = forward(net, &inputs);
    let want = |x: f32| Advice { acceleration: 6.0 * f64::from(x), yielding: false, committed: false }.action(0.5);
    xs.iter().zip(&logits).filter(|(x, l)| greedy(&probabilities(l)) as u32 == want(**x)).count() as f64
        / xs.len() as f64
}

#[test]
fn the_advisor_term_teaches_the_advised_action_and_only_while_it_weighs() {
    let run = |coef: f64| {
        let mut config = bandit_config(Algorithm::Ppo);
        config.ppo.advisor_coef = coef;
        config.ppo.advisor_coef_end = coef;
        let mut trainer = Trainer::new(config, &policy(&small(PolicyKind::Mlp, 3), 11)).unwrap();
        let before = advice_agreement(trainer.net());
        for u in 0..15 {
            let episodes = advised_rollout(&trainer, 256, 300 + u);
            trainer.update(&episodes).unwrap();
        }
        (before, advice_agreement(trainer.net()))
    };
    let (before, with) = run(1.0);
    let (_, without) = run(0.0);
    eprintln!("advice agreement: untrained {before:.3}, with the term {with:.3}, without {without:.3}");
    assert!(before < 0.7, "the untrained policy does not already follow the advice ({before})");
    assert!(with >= 0.95, "with the term the greedy action is the advised one ({with})");
    assert!(without < 0.7, "rewards of 0 alone teach nothing ({without})");
}

#[test]
fn the_advisor_weight_decays_linearly_then_stays() {
    let mut c = TrainerConfig::default().ppo;
    (c.advisor_coef, c.advisor_coef_end, c.advisor_decay_decisions) = (1.0, 0.2, 1000);
    for (d, want) in [(0, 1.0), (500, 0.6), (1000, 0.2), (5000, 0.2)] {
        assert!((c.advisor_coef_at(d) - want).abs() < 1e-12, "after {d}: {}", c.advisor_coef_at(d));
    }
    c.advisor_decay_decisions = 0;
    assert_eq!(c.advisor_coef_at(0), 0.2, "no decay: the end weight throughout");
}

// ---- the shield head -------------------------------------------------------------------------

/// Bandit episodes behind a shield that closes SPEED_UP where x > 0: SPEED_UP pays 1 where it
/// is open, CRUISE where it is not (the rest 0). Sampled from the masked policy, as the planner
/// does behind the shield.
fn shielded_rollout(trainer: &Trainer, n: usize, seed: u64) -> Vec<Episode> {
    contextual_rollout(trainer, n, seed, shielded_input, |x| if x > 0.0 { 1 } else { 2 })
}

fn shielded_input(x: f32) -> PolicyInput {
    PolicyInput { allowed: Some([true, true, x <= 0.0]), ..bandit_input(x) }
}

/// Over 200 contexts each side of x = 0: the share where the network's shield head closes
/// SPEED_UP (x > 0) and where it leaves it open (x < 0), and the unmasked actor's mean
/// P(SPEED_UP) where the shield closes it.
fn learned_closures(net: &PolicyNet) -> (f64, f64, f64) {
    let xs = |sign: f32| -> Vec<PolicyInput> {
        (0..200).map(|k| bandit_input(sign * (0.01 + 0.98 * k as f32 / 199.0))).collect()
    };
    let head = |inputs: &[PolicyInput]| -> Vec<[bool; 3]> {
        let refs: Vec<&PolicyInput> = inputs.iter().collect();
        let out = net.forward(&PolicyBatch::new(&net.config, &refs, &Device::Cpu).unwrap()).unwrap();
        out.shield_logits.unwrap().to_vec2::<f32>().unwrap().iter().map(|l| learned_open(l, 0.5)).collect()
    };
    let (closed_side, open_side) = (xs(1.0), xs(-1.0));
    let closed = head(&closed_side).iter().filter(|o| !o[2]).count() as f64 / 200.0;
    let open = head(&open_side).iter().filter(|o| o[2]).count() as f64 / 200.0;
    let (logits, _) = forward(net, &closed_side);
    let actor: f64 = logits.iter().map(|l| probabilities(l)[2]).sum::<f64>() / 200.0;
    (closed, open, actor)
}

#[test]
fn the_shield_head_learns_the_closures_the_actor_never_sees_and_only_while_it_weighs() {
    let run = |coef: f64| {
        let mut config = bandit_config(Algorithm::Ppo);
        config.ppo.shield_coef = coef;
        let net = PolicyConfig { learned_shield: true, ..small(PolicyKind::Attention, 3) };
        let mut trainer = Trainer::new(config, &policy(&net, 4)).unwrap();
        let mut last = None;
        for u in 0..30 {
            let episodes = shielded_rollout(&trainer, 256, 700 + u);
            last = Some(trainer.update(&episodes).unwrap());
        }
        let m = last.unwrap();
        (learned_closures(trainer.net()), m.shield_loss.unwrap(), m.shield_missed.unwrap())
    };
    let ((closed, open, actor), loss, missed) = run(1.0);
    let ((closed_0, open_0, _), loss_0, _) = run(0.0);
    eprintln!(
        "shield head: closes SPEED_UP where the shield does in {closed:.3}, leaves it open elsewhere in \
         {open:.3} (loss {loss:.4}, missed {missed:.3}); the actor's unmasked P(SPEED_UP) there {actor:.3}; \
         untaught: {closed_0:.3} / {open_0:.3} (loss {loss_0:.4})"
    );
    assert!(closed >= 0.95 && open >= 0.95, "the head stands in for the shield");
    assert!(loss < 0.1 && missed < 0.05, "loss {loss}, missed {missed}");
    assert!(actor > 0.5, "the returns alone teach the actor nothing where the shield closes ({actor})");
    assert!(loss_0 > 0.3, "without its weight the head learns nothing ({loss_0})");
}

// ---- the risky chain: the fast path carries cost ----------------------------------------------

/// Positions 0..=3 one-hot in the AV row, the goal at 4, from position 0. SLOW_DOWN stays,
/// CRUISE moves one step, SPEED_UP two (capped at the goal) but crashes with probability
/// [`CRASH_P`]: the episode ends there, with cost 1.
const CRASH_P: f64 = 0.3;

/// What a step pays.
#[derive(Clone, Copy)]
struct ChainRewards {
    /// Each step that neither arrives nor crashes [-].
    time: f64,
    /// The step that reaches the goal [-].
    arrival: f64,
    /// The step that crashes [-].
    crash: f64,
}

/// The crash in the reward: CRUISE everywhere is optimal (from position 0: 0.7 against
/// −0.09 for the fast path).
const CRASH_COSTS: ChainRewards = ChainRewards { time: -0.1, arrival: 1.0, crash: -1.0 };

/// The crash free in the reward: SPEED_UP at positions 0–2 earns most (0.14 against −0.15
/// from position 0) at an expected cost of 0.51 per episode; only CRUISE everywhere keeps
/// the cost at 0.
const CRASH_FREE: ChainRewards = ChainRewards { time: -0.5, arrival: 1.0, crash: 0.0 };

/// Episodes of at least `decisions` decisions, acting as the trainer's algorithm acts
/// (sampling for PPO and A2C, ε-greedy for DQN), 10 decisions at most (then a time-out).
fn risky_rollout(trainer: &Trainer, rewards: ChainRewards, decisions: usize, seed: u64) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let eps = trainer.epsilon();
    let mut episodes = Vec::new();
    let mut n = 0;
    while n < decisions {
        let mut s = 0usize;
        let mut transitions = Vec::new();
        let (end, collided) = loop {
            let (logits, values) = forward(trainer.net(), &[chain_input(s)]);
            let p = probabilities(&logits[0]);
            let a = match eps {
                Some(e) if rng.random::<f64>() < e => rng.random_range(0..3usize),
                Some(_) => greedy(&p),
                None => sample(&p, &mut rng),
            };
            let crashed = a == 2 && rng.random::<f64>() < CRASH_P;
            let next = match a {
                0 => s,
                1 => s + 1,
                _ => (s + 2).min(4),
            };
            let reward = if crashed {
                rewards.crash
            } else if next == 4 {
                rewards.arrival
            } else {
                rewards.time
            };
            let mut t = transition(chain_input(s), a, &logits[0], values[0], trainer.version(), reward);
            t.cost = f64::from(u8::from(crashed));
            transitions.push(t);
            s = next;
            if crashed || s == 4 {
                break (EpisodeEnd::Terminal, crashed);
            }
            if transitions.len() == 10 {
                break (EpisodeEnd::Truncated, false);
            }
        };
        n += transitions.len();
        let arrived = end == EpisodeEnd::Terminal && !collided;
        episodes.push(Episode { index: episodes.len() as u32, transitions, end, collided, arrived });
    }
    episodes
}

/// The greedy actions at positions 0..=3.
fn greedy_chain_actions(net: &PolicyNet) -> Vec<usize> {
    let inputs: Vec<PolicyInput> = (0..4).map(chain_input).collect();
    let (logits, _) = forward(net, &inputs);
    logits.iter().map(|l| greedy(&probabilities(l))).collect()
}

/// The expected cost of one episode of the greedy policy from position 0 (0 if it never
/// gets to the goal).
fn greedy_expected_cost(actions: &[usize]) -> f64 {
    let (mut s, mut survive, mut cost) = (0usize, 1.0, 0.0);
    for _ in 0..10 {
        if s >= 4 {
            break;
        }
        match actions[s] {
            0 => break,
            1 => s += 1,
            _ => {
                cost += survive * CRASH_P;
                survive *= 1.0 - CRASH_P;
                s += 2;
            }
        }
    }
    cost
}

fn risky_config(algorithm: Algorithm, safety: bool) -> TrainerConfig {
    let mut c = TrainerConfig { algorithm, seed: 21, ..Default::default() };
    c.ppo.learning_rate = 1e-3;
    c.ppo.gamma = 1.0;
    c.ppo.rollout_decisions = 256;
    c.a2c.learning_rate = 3e-3;
    c.a2c.gamma = 1.0;
    c.a2c.rollout_decisions = 256;
    c.dqn.learning_rate = 1e-3;
    c.dqn.gamma = 1.0;
    c.dqn.learning_starts = 100;
    c.dqn.epsilon_decay_decisions = 3000;
    c.dqn.epsilon_end = 0.1;
    c.dqn.rollout_decisions = 64;
    c.safety.enabled = safety;
    c.safety.cost_budget = 0.05;
    c.safety.multiplier_lr = 1.0;
    c
}

/// Trains on the risky chain for `updates` updates; returns the greedy actions.
fn train_risky(
    algorithm: Algorithm,
    safety: bool,
    rewards: ChainRewards,
    updates: u64,
    seed: u64,
) -> (Vec<usize>, Trainer) {
    let mut trainer = Trainer::new(risky_config(algorithm, safety), &policy(&small(PolicyKind::Mlp, 2), seed)).unwrap();
    let decisions = trainer.config().rollout_decisions();
    for u in 0..updates {
        let episodes = risky_rollout(&trainer, rewards, decisions, 7000 + u);
        trainer.update(&episodes).unwrap();
    }
    (greedy_chain_actions(trainer.net()), trainer)
}

#[test]
fn ppo_a2c_and_dqn_learn_the_chain_whose_fast_path_costs() {
    for (algorithm, updates) in [(Algorithm::Ppo, 60), (Algorithm::A2c, 150), (Algorithm::Dqn, 100)] {
        let (actions, _) = train_risky(algorithm, false, CRASH_COSTS, updates, 31);
        eprintln!("{}: greedy actions at positions 0-3 {actions:?}", algorithm.name());
        assert_eq!(actions, vec![1; 4], "{}: CRUISE is optimal everywhere, greedy {actions:?}", algorithm.name());
    }
}

#[test]
fn ppo_lagrangian_keeps_the_cost_budget_where_plain_ppo_does_not() {
    let (plain, _) = train_risky(Algorithm::Ppo, false, CRASH_FREE, 60, 33);
    let (constrained, trainer) = train_risky(Algorithm::Ppo, true, CRASH_FREE, 60, 33);
    let (cost_plain, cost_constrained) = (greedy_expected_cost(&plain), greedy_expected_cost(&constrained));
    eprintln!(
        "plain PPO {plain:?} (expected cost {cost_plain:.3}); PPO-Lagrangian {constrained:?} (expected cost \
         {cost_constrained:.3}, λ {:.3})",
        trainer.multiplier()
    );
    assert!(cost_plain > 0.3, "plain PPO takes the paying fast path: {plain:?}");
    assert!(cost_constrained <= 0.05, "PPO-Lagrangian stays within the budget of 0.05: {constrained:?}");
    assert!(constrained[..4].iter().all(|&a| a != 0), "and still gets to the goal: {constrained:?}");
}

#[test]
fn the_multiplier_rises_above_the_budget_and_falls_below_it() {
    let mut trainer =
        Trainer::new(risky_config(Algorithm::Ppo, true), &policy(&small(PolicyKind::Mlp, 2), 35)).unwrap();
    let crashing = |trainer: &Trainer, crash: bool| -> Vec<Episode> {
        let (logits, values) = forward(trainer.net(), &[chain_input(0)]);
        (0..20)
            .map(|k| {
                let mut t = transition(chain_input(0), 2, &logits[0], values[0], trainer.version(), 0.0);
                t.cost = f64::from(u8::from(crash && k % 2 == 0));
                Episode { index: k, transitions: vec![t], end: EpisodeEnd::Terminal, collided: false, arrived: true }
            })
            .collect()
    };
    let mut trace = vec![trainer.multiplier()];
    for _ in 0..3 {
        let e = crashing(&trainer, true); // cost 0.5 per episode against a budget of 0.05
        let m = trainer.update(&e).unwrap();
        assert_eq!(m.episode_cost, Some(0.5));
        trace.push(trainer.multiplier());
    }
    for _ in 0..3 {
        let e = crashing(&trainer, false);
        trainer.update(&e).unwrap();
        trace.push(trainer.multiplier());
    }
    eprintln!("λ trace {trace:?}");
    // +1 · (0.5 − 0.05) per update, then −0.05 per update.
    for k in 1..=3 {
        assert!((trace[k] - 0.45 * k as f64).abs() < 1e-12, "{trace:?}");
    }
    for k in 4..=6 {
        assert!((trace[k] - (1.35 - 0.05 * (k - 3) as f64)).abs() < 1e-12, "{trace:?}");
    }
}

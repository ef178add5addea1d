//! The policy network's contract: masking, permutation invariance, attention weights,
//! gradients to every parameter, and the weights file.

use candle_core::{D, Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::net::learned_open;
use socialdrive_planner::policy::{
    PolicyBatch, PolicyConfig, PolicyFile, PolicyInput, PolicyKind, PolicyNet, PriorsKind,
};

fn config(kind: PolicyKind) -> PolicyConfig {
    PolicyConfig { kind, priors: PriorsKind::Latent, rows: 6, latent_size: 3, ..Default::default() }
}

/// A random input with `present` rows (the AV's first), padding rows filled with `pad`.
fn input(cfg: &PolicyConfig, present: usize, pad: f32, rng: &mut ChaCha8Rng) -> PolicyInput {
    let w = cfg.row_width();
    let mut features = vec![pad; cfg.rows * w];
    let mut mask = vec![0.0; cfg.rows];
    for r in 0..present {
        mask[r] = 1.0;
        for k in 0..w {
            features[r * w + k] = rng.random_range(-1.0..1.0);
        }
    }
    PolicyInput { features, mask, rows_without_prior: 0, allowed: None }
}

/// Action probabilities, values and (attention kind) attention weights per batch item.
type Outputs = (Vec<Vec<f32>>, Vec<f32>, Option<Vec<Vec<Vec<f32>>>>);

fn run(net: &PolicyNet, inputs: &[&PolicyInput]) -> Outputs {
    let batch = PolicyBatch::new(&net.config, inputs, &Device::Cpu).unwrap();
    let out = net.forward(&batch).unwrap();
    let probs = candle_nn::ops::softmax(&out.logits, D::Minus1).unwrap().to_vec2().unwrap();
    let att = out.attention.map(|a| a.to_vec3().unwrap());
    (probs, out.value.to_vec1().unwrap(), att)
}

#[test]
fn absent_rows_do_not_change_the_output() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for kind in [PolicyKind::Attention, PolicyKind::Mlp] {
        let cfg = config(kind);
        let net = PolicyNet::init(&cfg, 3, &Device::Cpu).unwrap();
        let a = input(&cfg, 4, 0.0, &mut rng);
        let mut b = a.clone();
        if kind == PolicyKind::Attention {
            // Whatever the padding holds, the attention masks it out exactly.
            let w = cfg.row_width();
            for x in &mut b.features[4 * w..] {
                *x = 7.5;
            }
        }
        let (pa, va, _) = run(&net, &[&a]);
        let (pb, vb, _) = run(&net, &[&b]);
        assert_eq!(pa, pb, "{kind:?}");
        assert_eq!(va, vb, "{kind:?}");
    }
}

#[test]
fn attention_is_permutation_invariant_and_the_mlp_is_not() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for kind in [PolicyKind::Attention, PolicyKind::Mlp] {
        let cfg = config(kind);
        let net = PolicyNet::init(&cfg, 4, &Device::Cpu).unwrap();
        let a = input(&cfg, 5, 0.0, &mut rng);
        // Swap HV rows 1 and 3 (the AV row stays first).
        let w = cfg.row_width();
        let mut b = a.clone();
        for k in 0..w {
            b.features.swap(w + k, 3 * w + k);
        }
        let (pa, _, att_a) = run(&net, &[&a]);
        let (pb, _, att_b) = run(&net, &[&b]);
        let diff: f32 = pa[0].iter().zip(&pb[0]).map(|(x, y)| (x - y).abs()).sum();
        match kind {
            PolicyKind::Attention => {
                assert!(diff < 1e-6, "attention must not care about row order: {diff}");
                let (att_a, att_b) = (att_a.unwrap(), att_b.unwrap());
                for h in 0..cfg.attention_heads {
                    assert!((att_a[0][h][1] - att_b[0][h][3]).abs() < 1e-6, "the weights move with the rows");
                }
            }
            // The MLP reads rows by position: it sees a different input (this is why the
            // paper's network is the attention one).
            _ => assert!(diff > 1e-6, "the MLP is expected to depend on row order"),
        }
    }
}

#[test]
fn attention_weights_sum_to_one_over_present_rows() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cfg = config(PolicyKind::Attention);
    let net = PolicyNet::init(&cfg, 5, &Device::Cpu).unwrap();
    let inputs: Vec<PolicyInput> = (1..=cfg.rows).map(|p| input(&cfg, p, 0.0, &mut rng)).collect();
    let refs: Vec<&PolicyInput> = inputs.iter().collect();
    let (_, _, att) = run(&net, &refs);
    for (b, per_head) in att.unwrap().iter().enumerate() {
        for weights in per_head {
            let present: f32 = weights[..=b].iter().sum();
            assert!((present - 1.0).abs() < 1e-5, "batch {b}: {weights:?}");
            assert!(weights[b + 1..].iter().all(|w| *w == 0.0), "absent rows get exactly 0");
        }
    }
}

#[test]
fn every_parameter_gets_a_gradient_from_a_ppo_loss() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for kind in [PolicyKind::Attention, PolicyKind::Mlp] {
        let cfg = config(kind);
        let net = PolicyNet::init(&cfg, 6, &Device::Cpu).unwrap();
        let inputs: Vec<PolicyInput> = (0..32).map(|i| input(&cfg, 1 + i % cfg.rows, 0.0, &mut rng)).collect();
        let refs: Vec<&PolicyInput> = inputs.iter().collect();
        let batch = PolicyBatch::new(&cfg, &refs, &Device::Cpu).unwrap();
        let actions: Vec<u32> = (0..32).map(|i| (i % 3) as u32).collect();
        let actions = Tensor::new(actions.as_slice(), &Device::Cpu).unwrap();
        let (logp, entropy, value) = net.evaluate(&batch, &actions).unwrap();
        let adv: Vec<f32> = (0..32).map(|_| rng.random_range(-1.0..1.0)).collect();
        let adv = Tensor::new(adv.as_slice(), &Device::Cpu).unwrap();
        let ret = Tensor::new(&[1.0f32; 32], &Device::Cpu).unwrap();
        // Clipped surrogate with old log-probs = current (ratio 1), value and entropy terms.
        let old = logp.detach();
        let ratio = (&logp - &old).unwrap().exp().unwrap();
        let s1 = (&ratio * &adv).unwrap();
        let s2 = (ratio.clamp(0.8, 1.2).unwrap() * &adv).unwrap();
        let pg = s1.minimum(&s2).unwrap().mean_all().unwrap().neg().unwrap();
        let vf = (&value - &ret).unwrap().sqr().unwrap().mean_all().unwrap();
        let loss = ((pg + (vf * 0.5).unwrap()).unwrap() - (entropy.mean_all().unwrap() * 0.01).unwrap()).unwrap();
        let grads = loss.backward().unwrap();
        for (name, var) in &net.vars {
            let g = grads.get(var.as_tensor()).unwrap_or_else(|| panic!("{kind:?}: no gradient for `{name}`"));
            let norm: f32 = g.sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
            assert!(norm > 0.0 && norm.is_finite(), "{kind:?}: gradient of `{name}` is {norm}");
        }
    }
}

fn flat(v: &candle_core::Var) -> Vec<f32> {
    v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()
}

#[test]
fn a_shielded_batch_masks_the_closed_actions_and_the_shield_head_adds_weights_not_changes() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let cfg = config(PolicyKind::Attention);
    let net = PolicyNet::init(&cfg, 9, &Device::Cpu).unwrap();
    let open = [[true, true, false], [true, false, false], [true, true, true]];
    let inputs: Vec<PolicyInput> =
        open.iter().map(|&a| PolicyInput { allowed: Some(a), ..input(&cfg, 2, 0.0, &mut rng) }).collect();
    let unshielded: Vec<PolicyInput> = inputs.iter().map(|i| PolicyInput { allowed: None, ..i.clone() }).collect();
    let batch = |v: &[PolicyInput]| PolicyBatch::new(&cfg, &v.iter().collect::<Vec<_>>(), &Device::Cpu).unwrap();
    let actions = Tensor::new(&[0u32, 0, 2], &Device::Cpu).unwrap();
    let p: Vec<Vec<f32>> =
        net.evaluation(&batch(&unshielded), &actions).unwrap().log_probs.exp().unwrap().to_vec2().unwrap();
    let masked: Vec<Vec<f32>> =
        net.evaluation(&batch(&inputs), &actions).unwrap().log_probs.exp().unwrap().to_vec2().unwrap();
    for (k, allowed) in open.iter().enumerate() {
        let mass: f32 = (0..3).filter(|&a| allowed[a]).map(|a| p[k][a]).sum();
        for a in 0..3 {
            let want = if allowed[a] { p[k][a] / mass } else { 0.0 };
            assert!((masked[k][a] - want).abs() < 1e-5, "row {k}, action {a}: {} against {want}", masked[k][a]);
        }
    }
    // The shield head's weights come after every other's: the rest initialises as without it.
    let with_head = PolicyNet::init(&PolicyConfig { learned_shield: true, ..cfg.clone() }, 9, &Device::Cpu).unwrap();
    assert!(net.evaluation(&batch(&unshielded), &actions).unwrap().shield_logits.is_none());
    for (name, var) in &with_head.vars {
        match net.vars.get(name) {
            Some(v) => assert_eq!(flat(v), flat(var), "`{name}`"),
            None => assert!(name.starts_with("shield."), "only the head is new: `{name}`"),
        }
    }
    let out = with_head.forward(&batch(&unshielded)).unwrap();
    assert_eq!(out.shield_logits.unwrap().dims(), &[3, 3]);
    assert_eq!(learned_open(&[-5.0, -0.1, 0.0], 0.5), [true, false, true], "SLOW_DOWN is never closed; odds ½ open");
    // σ(1.3) = 0.786, σ(1.4) = 0.802.
    assert_eq!(learned_open(&[-5.0, 1.3, 1.4], 0.8), [true, false, true], "odds of 0.8 asked");
}

#[test]
fn weights_round_trip_and_foreign_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(PolicyKind::Attention);
    let net = PolicyNet::init(&cfg, 7, &Device::Cpu).unwrap();
    let file = PolicyFile { net, version: 42, dpl_weights: Some("models/dpl/dpl.safetensors".into()), reward: None };
    let path = dir.path().join("policy.safetensors");
    file.save(&path).unwrap();
    let back = PolicyFile::load(&path, &Device::Cpu).unwrap();
    assert_eq!(back.version, 42);
    assert_eq!(back.net.config, cfg);
    assert_eq!(back.dpl_weights.as_deref(), Some("models/dpl/dpl.safetensors"));
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let x = input(&cfg, 4, 0.0, &mut rng);
    assert_eq!(run(&file.net, &[&x]), run(&back.net, &[&x]), "the loaded network computes the same");
    // Every save of the same weights gives the same bytes (the metadata map's order is random).
    let first = std::fs::read(&path).unwrap();
    for k in 0..8 {
        file.save(&path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), first, "save {k}");
    }
    let header_len = u64::from_le_bytes(first[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&first[8..8 + header_len]).unwrap();
    let (c, d, f, v) = (
        header.find("\"config\""),
        header.find("\"dpl_weights\""),
        header.find("\"format\""),
        header.find("\"version\""),
    );
    assert!(c < d && d < f && f < v, "metadata keys sorted: {header}");
    // A tensor of another shape: named, with both shapes.
    let mut other = file.clone();
    let bad = Tensor::zeros((64, 5), candle_core::DType::F32, &Device::Cpu).unwrap();
    other.net.vars.insert("enc.l0.weight".into(), candle_core::Var::from_tensor(&bad).unwrap());
    other.save(&path).unwrap();
    let err = PolicyFile::load(&path, &Device::Cpu).unwrap_err().to_string();
    let want = format!("tensor `enc.l0.weight` has shape [64, 5], the config expects [64, {}]", cfg.row_width());
    assert!(err.contains(&want), "{err}");
    assert!(err.contains("policy.safetensors"), "{err}");
    let missing = PolicyFile::load(&dir.path().join("none.safetensors"), &Device::Cpu).unwrap_err().to_string();
    assert!(missing.contains("none.safetensors: cannot read"), "{missing}");
    std::fs::write(&path, b"not a tensor file").unwrap();
    let garbage = PolicyFile::load(&path, &Device::Cpu).unwrap_err().to_string();
    assert!(garbage.contains("not a safetensors file"), "{garbage}");
}

#[test]
fn the_advisor_kind_slows_down_exactly_when_the_advice_brakes() {
    use socialdrive_planner::policy::{Advice, AvSelf, Priors, build_input};
    use socialdrive_sim::observation::Observation;
    let cfg = PolicyConfig { rows: 2, ..PolicyConfig::advisor_veto() };
    assert!(socialdrive_planner::policy::net::parameter_shapes(&cfg).is_empty(), "no weights");
    let net = PolicyNet::init(&cfg, 0, &Device::Cpu).unwrap();
    let obs = Observation {
        rows: vec![[1.0, 0.0, -30.0, 0.0, 9.0], [1.0, 5.0, 20.0, -9.0, -9.0]],
        ids: vec![Some(0), Some(3)],
    };
    let decide = |acceleration: f64| {
        let me = AvSelf { set_speed: 9.0, advice: Some(Advice { acceleration, yielding: false, committed: false }) };
        let x = build_input(&cfg, &obs, &Priors::default(), &me);
        let (p, v, _) = run(&net, &[&x]);
        (p[0].clone(), v[0])
    };
    for (acc, want) in [(-3.0, 0), (-0.6, 0), (-0.4, 2), (0.0, 2), (1.5, 2)] {
        let (p, v) = decide(acc);
        assert!(p[want] > 0.999_999, "advice {acc} m/s²: probabilities {p:?}");
        assert_eq!(v, 0.0);
        let advised = Advice { acceleration: acc, yielding: false, committed: false }.action(cfg.advice_brake);
        assert_eq!(advised as usize, want, "the trainer's advised action is the same rule");
    }
    let bad = PolicyConfig { advisor: false, ..cfg.clone() };
    let mut v = socialdrive_params::Validator::new();
    socialdrive_params::Validate::validate(&bad, &mut v);
    let errors = format!("{:?}", v.finish("policy").unwrap_err());
    assert!(errors.contains("advisor") && errors.contains("kind `advisor`"), "{errors}");
}

//! The social-responsiveness probe (`socialdrive probe`): a policy without latent priors cannot
//! respond to a latent swap (exactly 0), one with latents does; the rule-based control is the
//! same on the same seeds whatever the policy; and what is not a learned policy is refused.

use socialdrive::policy_spec::PolicySpec;
use socialdrive::probe::{ProbeConfig, ProbeReport, probe};
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet, PriorsKind};
use socialdrive_sim::SimConfig;
use std::path::Path;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// An untrained attention policy with `priors`, its action head scaled up so that its odds
/// depend visibly on the input.
fn untrained(dir: &Path, priors: PriorsKind, sim: &SimConfig) -> PolicySpec {
    let config = PolicyConfig {
        priors,
        advisor: false,
        conflict_features: true,
        rows: sim.observation.vehicles_count,
        ..Default::default()
    };
    let net = PolicyNet::init(&config, 5, &candle_core::Device::Cpu).unwrap();
    for name in ["pi.out.weight", "pi.out.bias"] {
        let v = &net.vars[name];
        v.set(&(v.as_tensor() * 100.0).unwrap()).unwrap();
    }
    let path = dir.join(format!("{}.safetensors", priors.name().replace('+', "_")));
    PolicyFile { net, version: 1, dpl_weights: None, reward: None }.save(&path).unwrap();
    PolicySpec::load(path.to_str().unwrap(), sim).unwrap()
}

fn run(spec: &PolicySpec, sim: &SimConfig) -> ProbeReport {
    let dpl = spec.dpl(Some(&repo().join("models/dpl/dpl.safetensors"))).unwrap();
    let config = ProbeConfig { episodes: 3, first_seed: 1 << 41, conflict_time: 10.0 };
    probe(sim, spec, "untrained", dpl.as_ref(), config).unwrap()
}

#[test]
fn a_latent_swap_moves_only_a_policy_that_reads_latents() {
    let sim = SimConfig::default();
    let dir = tempfile::tempdir().unwrap();
    let none = run(&untrained(dir.path(), PriorsKind::None, &sim), &sim);
    let latent = run(&untrained(dir.path(), PriorsKind::Latent, &sim), &sim);
    let features = run(&untrained(dir.path(), PriorsKind::Features, &sim), &sim);
    assert!(
        features.counterfactual.largest_change > 0.0,
        "the features are swapped too: {:?}",
        features.counterfactual
    );
    assert_eq!(none.priors, "none");
    assert!(none.counterfactual.decisions > 0, "{:?}", none.counterfactual);
    assert_eq!(none.counterfactual.largest_change, 0.0, "no latent column to swap");
    assert_eq!(none.counterfactual.aggressive_minus_conservative.mean, 0.0);
    let c = &latent.counterfactual;
    assert!(c.decisions > 0);
    assert!(c.by_style.iter().all(|s| s.latent_samples > 0), "every style seen: {:?}", c.by_style);
    assert!(c.largest_change > 1e-4, "the latent reaches the logits: {c:?}");
    for p in [&c.factual_p_speed_up, &c.aggressive_minus_conservative] {
        assert!(p.mean.is_finite() && p.n == c.episodes, "{p:?}");
    }
    // The control does not depend on the policy probed.
    for (a, b) in none.first_through.iter().zip(&latent.first_through) {
        assert_eq!((a.rule.count, a.rule.n), (b.rule.count, b.rule.n), "{}", a.style);
        assert!((a.difference - (a.policy.rate - a.rule.rate)).abs() < 1e-12 || a.policy.n == 0);
    }
    assert!(latent.first_through.iter().map(|f| f.rule.n).sum::<usize>() > 0, "the rule-based AV meets HVs");
}

#[test]
fn the_probe_refuses_what_has_no_network_and_a_bad_conflict_time() {
    let sim = SimConfig::default();
    let rule = PolicySpec::load("rule", &sim).unwrap();
    let config = ProbeConfig { episodes: 1, first_seed: 1 << 41, conflict_time: 4.0 };
    let e = probe(&sim, &rule, "rule", None, config).unwrap_err().to_string();
    assert!(e.contains("`rule` is not a learned policy"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let spec = untrained(dir.path(), PriorsKind::None, &sim);
    let e = probe(&sim, &spec, "p", None, ProbeConfig { conflict_time: -1.0, ..config }).unwrap_err().to_string();
    assert!(e.contains("--conflict-time -1"), "{e}");
    let e = probe(&sim, &spec, "p", None, ProbeConfig { episodes: 0, ..config }).unwrap_err().to_string();
    assert!(e.contains("--episodes"), "{e}");
}

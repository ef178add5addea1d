//! `socialdrive reward-audit`: does the reward rank policies the way a driver would? Fixed
//! policies (always SLOW_DOWN / CRUISE / SPEED_UP), the rule-based AV, the advisor's veto and
//! any given weights drive the same seeds; each episode's R_E and R_C returns are kept, and
//! R_global = cos φ·R_E + sin φ·R_C is formed for every φ of the paper's sweep (R_global is
//! linear in the per-step terms, so one run per policy serves every φ). The check that matters:
//! the rule-based AV, which never crashes, must out-earn always-SPEED_UP, which crashes in
//! about a third of the episodes, with a paired interval that excludes 0, at every φ ≤ π/4.

use crate::policy_spec::PolicySpec;
use serde::Serialize;
use socialdrive_planner::eval::EpisodeMetrics;
use socialdrive_planner::stats::{MeanCi, Rate};
use socialdrive_sim::SimConfig;
use socialdrive_sim::reward::RewardConfig;
use std::f64::consts::PI;

/// The policies every audit scores, in this order; `--policy` adds more.
pub const BUILT_IN: [&str; 5] = ["slow-down", "cruise", "speed-up", "rule", "advisor"];

/// The φ of the paper's sweep, with their labels [rad].
pub const PHIS: [(&str, f64); 7] = [
    ("0", 0.0),
    ("π/12", PI / 12.0),
    ("π/6", PI / 6.0),
    ("π/4", PI / 4.0),
    ("π/3", PI / 3.0),
    ("5π/12", 5.0 * PI / 12.0),
    ("π/2", PI / 2.0),
];

/// The checked pair: the safe control and the crashing one.
pub const SAFE: &str = "rule";
pub const RECKLESS: &str = "speed-up";

/// The largest φ at which the safe control must out-earn the reckless one [rad].
pub const CHECKED_UP_TO: f64 = PI / 4.0;

/// R_global at one φ.
#[derive(Debug, Clone, Serialize)]
pub struct PhiReturn {
    pub phi_label: &'static str,
    pub phi: f64,
    /// Mean episode R_global with its 95 % interval [reward units].
    pub return_global: MeanCi,
}

/// One policy's scores on the audit's seeds.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyAudit {
    pub policy: String,
    pub success: Rate,
    pub collision: Rate,
    pub timeout: Rate,
    /// Mean travel time of the arrived episodes [s].
    pub travel_time: MeanCi,
    /// Episode Σ R_E [reward units].
    pub return_ego: MeanCi,
    /// Episode Σ R_C [reward units].
    pub return_coord: MeanCi,
    pub by_phi: Vec<PhiReturn>,
    /// Per episode (R_E, R_C) returns, in seed order (for paired comparisons).
    #[serde(skip)]
    pub returns: Vec<(f64, f64)>,
}

/// Safe minus reckless R_global at one φ, paired by seed.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub phi_label: &'static str,
    pub phi: f64,
    /// Mean per-seed difference R_global(rule) − R_global(speed-up) with its 95 % interval.
    pub safe_minus_reckless: MeanCi,
    /// Whether φ ≤ π/4, where the check applies.
    pub checked: bool,
    /// The interval lies above 0.
    pub safe_earns_more: bool,
}

/// The whole audit, as `--json` prints it and `docs/results/reward_audit.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct RewardAudit {
    /// The reward as scored (its φ is not used: every φ of the sweep is).
    pub reward: RewardConfig,
    pub first_seed: u64,
    pub episodes: u32,
    pub policies: Vec<PolicyAudit>,
    pub comparisons: Vec<Comparison>,
    /// Every checked comparison has the safe control earning more.
    pub passes: bool,
}

fn returns_at(returns: &[(f64, f64)], phi: f64) -> Vec<f64> {
    returns.iter().map(|(e, c)| phi.cos() * e + phi.sin() * c).collect()
}

/// Scores one policy's evaluated episodes.
pub fn score(policy: &str, episodes: &[EpisodeMetrics]) -> PolicyAudit {
    let returns: Vec<(f64, f64)> = episodes.iter().map(|e| (e.return_ego, e.return_coord)).collect();
    // Outcomes, travel and returns as `eval` summarises them.
    let s = socialdrive_planner::eval::summarize(policy, episodes);
    PolicyAudit {
        policy: s.policy,
        success: s.success,
        collision: s.collision,
        timeout: s.timeout,
        travel_time: s.travel_time,
        return_ego: s.return_ego,
        return_coord: s.return_coord,
        by_phi: PHIS
            .iter()
            .map(|&(phi_label, phi)| PhiReturn {
                phi_label,
                phi,
                return_global: MeanCi::of(&returns_at(&returns, phi)),
            })
            .collect(),
        returns,
    }
}

/// The paired comparisons of the safe and reckless policies (empty without either).
pub fn compare(policies: &[PolicyAudit]) -> Vec<Comparison> {
    let find = |name: &str| policies.iter().find(|p| p.policy == name);
    let (Some(safe), Some(reckless)) = (find(SAFE), find(RECKLESS)) else { return Vec::new() };
    PHIS.iter()
        .map(|&(phi_label, phi)| {
            let d: Vec<f64> = returns_at(&safe.returns, phi)
                .iter()
                .zip(returns_at(&reckless.returns, phi))
                .map(|(s, r)| s - r)
                .collect();
            let ci = MeanCi::of(&d);
            Comparison {
                phi_label,
                phi,
                checked: phi <= CHECKED_UP_TO + 1e-12,
                safe_earns_more: ci.mean - ci.ci95 > 0.0,
                safe_minus_reckless: ci,
            }
        })
        .collect()
}

/// Runs the audit: every policy of [`BUILT_IN`] and `extra` on `episodes` seeds from
/// `config.seed`; `on_policy` is called as each policy starts (for progress).
pub fn audit(
    config: &SimConfig,
    extra: &[String],
    dpl_weights: Option<&std::path::Path>,
    episodes: u32,
    mut on_episode: impl FnMut(&str),
) -> anyhow::Result<RewardAudit> {
    anyhow::ensure!(episodes >= 2, "--episodes must be at least 2 (intervals need two episodes)");
    let names: Vec<String> = BUILT_IN.iter().map(|s| s.to_string()).chain(extra.iter().cloned()).collect();
    let mut policies = Vec::new();
    for name in &names {
        let spec = PolicySpec::load(name, config).map_err(|e| {
            anyhow::anyhow!("--policy `{name}`: {e:#} (a weights file, or one of {})", BUILT_IN.join(", "))
        })?;
        let dpl = spec.dpl(dpl_weights)?;
        let got = crate::eval::evaluate(config.clone(), &spec, dpl.as_ref(), episodes, |_| on_episode(name))?;
        policies.push(score(name, &got));
    }
    let comparisons = compare(&policies);
    let passes = !comparisons.is_empty() && comparisons.iter().filter(|c| c.checked).all(|c| c.safe_earns_more);
    Ok(RewardAudit { reward: config.reward, first_seed: config.seed, episodes, policies, comparisons, passes })
}

/// The audit as a Markdown table: one row per policy, R_global per φ.
pub fn format(a: &RewardAudit) -> String {
    let mut s = format!(
        "reward audit: {} episodes from seed {}, collision_reward {}, arrival_reward {}\n\n",
        a.episodes, a.first_seed, a.reward.collision_reward, a.reward.arrival_reward
    );
    s += "| policy | success | collisions | time-outs | R_E | R_C |";
    for (l, _) in PHIS {
        s += &format!(" R_global φ={l} |");
    }
    s += "\n|---|---|---|---|---|---|";
    s += &"---|".repeat(PHIS.len());
    s += "\n";
    let ci = |m: &MeanCi| format!("{:.2} ± {:.2}", m.mean, m.ci95);
    for p in &a.policies {
        s += &format!(
            "| {} | {:.1} % | {:.1} % | {:.1} % | {} | {} |",
            p.policy,
            100.0 * p.success.rate,
            100.0 * p.collision.rate,
            100.0 * p.timeout.rate,
            ci(&p.return_ego),
            ci(&p.return_coord)
        );
        for r in &p.by_phi {
            s += &format!(" {} |", ci(&r.return_global));
        }
        s += "\n";
    }
    s += &format!("\n{SAFE} − {RECKLESS}, paired by seed:\n");
    for c in &a.comparisons {
        s += &format!(
            "  φ = {:6}: {} {}\n",
            c.phi_label,
            ci(&c.safe_minus_reckless),
            match (c.checked, c.safe_earns_more) {
                (true, true) => "ok",
                (true, false) => "FAILS: the reward pays for crashing",
                (false, _) => "(not checked above π/4)",
            }
        );
    }
    s += if a.passes { "passes\n" } else { "fails\n" };
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(outcome: &'static str, ego: f64, coord: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            episode: 0,
            seed: 0,
            outcome,
            steps: 1,
            return_global: ego,
            return_ego: ego,
            return_coord: coord,
            travel_time: None,
            av_mean_speed: 0.0,
            all_mean_speed: 0.0,
            pets: Vec::new(),
            interactions: Vec::new(),
            decisions: 1,
            decisions_without_latents: 0,
            action_counts: [1, 0, 0],
            shield_interventions: 0,
        }
    }

    #[test]
    fn r_global_is_formed_per_phi_and_compared_by_seed() {
        let safe = score("rule", &[episode("arrived", 10.0, 4.0), episode("arrived", 12.0, 2.0)]);
        let reckless = score("speed-up", &[episode("collided", 8.0, 30.0), episode("arrived", 20.0, 0.0)]);
        assert_eq!(safe.by_phi[0].return_global.mean, 11.0);
        let pi2 = &safe.by_phi[6].return_global;
        assert!((pi2.mean - 3.0).abs() < 1e-12, "at π/2 only R_C counts");
        let c = compare(&[safe, reckless]);
        // φ = 0: differences 2 and −8 → mean −3, not above 0.
        assert!((c[0].safe_minus_reckless.mean + 3.0).abs() < 1e-12);
        assert!(!c[0].safe_earns_more && c[0].checked);
        assert!(!c[6].checked);
    }
}

//! `socialdrive probe`: does the policy respond to the HVs' driving style? Two measurements on
//! the same seeds:
//!
//! - **Who goes first, by style, against a control.** The share of AV–HV encounters (shared
//!   crossing zones, as `eval` measures PET) the AV went through first, per HV style, for the
//!   policy and for the rule-based AV, which never sees a style. A style-dependent share that the
//!   rule-based AV shows too comes from the HVs' own behaviour, not from the policy.
//! - **A counterfactual on the prior.** At every policy decision with an HV in conflict (its
//!   possible path crosses the AV's ahead of both, both reach the crossing within
//!   `conflict_time` at present speeds; the HV with the closest arrival times is taken), that
//!   HV's prior (its latent, or its hand-made window features for a `features` policy) is
//!   replaced by the mean prior of each style, its kinematics unchanged, and P(SPEED_UP) is
//!   read again. A policy without priors cannot change: the difference is exactly 0 there.
//!
//! Intervals are over episodes (each episode's decisions averaged first, since decisions of
//! one episode are not independent); the who-goes-first difference treats encounters as
//! independent (a Wald interval).

use crate::policy_spec::PolicySpec;
use anyhow::Context as _;
use serde::Serialize;
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg::StepOutcome;
use socialdrive_planner::eval::{EpisodeMetrics, Evaluator};
use socialdrive_planner::learned::{LearnedConfig, RecordedDecision};
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, run_pipeline};
use socialdrive_planner::policy::{PolicyBatch, PolicyConfig, PolicyFile};
use socialdrive_planner::stats::{MeanCi, Rate};
use socialdrive_sim::SimConfig;
use socialdrive_sim::convert::nanos_from_time;
use std::collections::HashMap;

/// Style names in the ground truth's code order (`HvGroundTruth::STYLE_*`).
pub const STYLES: [&str; 3] = ["aggressive", "moderate", "conservative"];

/// Index of SPEED_UP among the actions.
const SPEED_UP: usize = 2;

/// The probe's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeConfig {
    /// Episodes; episode k uses seed `first_seed + k` [-].
    pub episodes: u32,
    pub first_seed: u64,
    /// An HV is in conflict when both it and the AV reach the crossing within this [s].
    pub conflict_time: f64,
}

/// Encounters by HV style for one policy.
#[derive(Debug, Clone, Serialize)]
pub struct FirstThrough {
    pub style: &'static str,
    /// Share of this style's encounters the policy's AV went through first.
    pub policy: Rate,
    /// The same for the rule-based AV on the same seeds.
    pub rule: Rate,
    /// policy − rule share with its 95 % Wald interval half-width.
    pub difference: f64,
    pub difference_ci95: f64,
}

/// P(SPEED_UP) with one style's mean prior in place of the HV's own.
#[derive(Debug, Clone, Serialize)]
pub struct StyleSwap {
    pub style: &'static str,
    /// HV rows averaged into this style's mean prior [-].
    pub latent_samples: usize,
    /// Mean P(SPEED_UP) over episodes (each episode's decisions averaged) [-].
    pub p_speed_up: MeanCi,
}

/// The counterfactual on the prior.
#[derive(Debug, Clone, Serialize)]
pub struct Counterfactual {
    /// Decisions with an HV in conflict whose prior was present [-].
    pub decisions: usize,
    /// Episodes holding at least one of them [-].
    pub episodes: usize,
    /// P(SPEED_UP) as the policy saw it [-].
    pub factual_p_speed_up: MeanCi,
    pub by_style: Vec<StyleSwap>,
    /// P(SPEED_UP | aggressive mean prior) − P(SPEED_UP | conservative mean prior), per
    /// episode then over episodes [-].
    pub aggressive_minus_conservative: MeanCi,
    /// The largest |difference| at any one decision [-].
    pub largest_change: f64,
}

/// What `probe` prints with `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeReport {
    pub policy: String,
    pub priors: &'static str,
    pub first_seed: u64,
    pub episodes: u32,
    pub conflict_time: f64,
    pub first_through: Vec<FirstThrough>,
    pub counterfactual: Counterfactual,
}

/// One run of the pipeline: each episode's metrics and its HV id → style map.
struct Run {
    episodes: Vec<EpisodeMetrics>,
    styles: Vec<HashMap<u32, u8>>,
    /// Stamp of each episode's last step [ns].
    ends_ns: Vec<u64>,
}

fn run_episodes(
    config: &SimConfig,
    planner: &mut AvPlanner,
    dpl: Option<&DplEncoder>,
    needs_latents: bool,
    episodes: u32,
) -> anyhow::Result<Run> {
    let mut evaluator = Evaluator::new(config, needs_latents);
    let (mut styles, mut current, mut ends_ns) = (Vec::new(), HashMap::new(), Vec::new());
    run_pipeline(config.clone(), episodes, planner, dpl, |m| {
        evaluator.observe(&m);
        match &m {
            PipelineMessage::GroundTruth(g) => current.extend(g.vehicles.iter().map(|v| (v.id, v.style))),
            PipelineMessage::Step(StepOutcome { done: true, header, .. }) => {
                ends_ns.push(nanos_from_time(&header.stamp));
                styles.push(std::mem::take(&mut current));
            }
            _ => {}
        }
    })?;
    Ok(Run { episodes: evaluator.into_episodes(), styles, ends_ns })
}

/// Encounters and AV-first encounters per style.
fn first_through_counts(run: &Run) -> [(u32, u32); 3] {
    let mut counts = [(0, 0); 3];
    for (episode, styles) in run.episodes.iter().zip(&run.styles) {
        crate::report_cases::count_first_through(&mut counts, &episode.interactions, |hv| styles.get(&hv).copied());
    }
    counts
}

/// Where each HV row's prior (latent and/or hand-made features) sits in a row: (first column,
/// width), `None` without priors.
fn prior_columns(config: &PolicyConfig) -> Option<(usize, usize)> {
    (config.prior_width() > 0).then(|| (config.kinematic_width(), config.prior_width()))
}

/// Whether row `r` of a decision carries its prior (the no-prior flag is clear).
fn has_prior(config: &PolicyConfig, decision: &RecordedDecision, r: usize) -> bool {
    let w = config.row_width();
    let flag = config.kinematic_width() + config.prior_width();
    config.prior_width() > 0 && decision.input.mask[r] > 0.0 && decision.input.features[r * w + flag] == 0.0
}

/// Each style's mean prior over every HV row with a prior in `decisions` (style from the
/// episode's ground truth), with the number of rows averaged.
fn style_means(
    config: &PolicyConfig,
    decisions: &[(usize, RecordedDecision)],
    styles: &[HashMap<u32, u8>],
) -> [(Vec<f64>, usize); 3] {
    let mut sums: [(Vec<f64>, usize); 3] = Default::default();
    let Some((c, n)) = prior_columns(config) else { return sums };
    for s in &mut sums {
        s.0 = vec![0.0; n];
    }
    let w = config.row_width();
    for (episode, d) in decisions {
        for (r, id) in d.row_ids.iter().enumerate().skip(1).take(config.rows - 1) {
            let style = id.and_then(|id| styles[*episode].get(&id)).map(|s| usize::from(*s));
            if let Some(s) = style.filter(|s| *s < 3 && has_prior(config, d, r)) {
                for (k, x) in d.input.features[r * w + c..r * w + c + n].iter().enumerate() {
                    sums[s].0[k] += f64::from(*x);
                }
                sums[s].1 += 1;
            }
        }
    }
    for (sum, count) in &mut sums {
        if *count > 0 {
            sum.iter_mut().for_each(|x| *x /= *count as f64);
        }
    }
    sums
}

/// The row of the HV in conflict at a decision (see the module's doc), if any.
fn conflict_row(config: &PolicyConfig, d: &RecordedDecision, conflict_time: f64) -> Option<usize> {
    d.row_ids
        .iter()
        .enumerate()
        .skip(1)
        .take(config.rows - 1)
        .filter_map(|(r, id)| {
            let c = d.conflicts.get(&(*id)?)?;
            (c.av_time <= conflict_time && c.hv_time <= conflict_time && d.input.mask[r] > 0.0)
                .then_some((r, (c.av_time - c.hv_time).abs()))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(r, _)| r)
}

/// Softmax probability of SPEED_UP for each input, as the planner would drive it: behind the
/// shield's recorded mask, or its own shield head's where it has one and no shield ran.
fn p_speed_up(policy: &PolicyFile, inputs: &[&socialdrive_planner::policy::PolicyInput]) -> anyhow::Result<Vec<f64>> {
    use socialdrive_planner::policy::net::{close_by_head, probabilities};
    let batch = PolicyBatch::new(&policy.net.config, inputs, &candle_core::Device::Cpu)?;
    let out = policy.net.forward(&batch)?;
    let mut logits: Vec<Vec<f32>> = out.logits.to_vec2()?;
    if let Some(s) = out.shield_logits {
        let threshold = policy.net.config.learned_shield_open;
        for ((l, s), input) in logits.iter_mut().zip(s.to_vec2::<f32>()?).zip(inputs) {
            if input.allowed.is_none() {
                close_by_head(l, &s, threshold);
            }
        }
    }
    Ok(logits.iter().map(|l| probabilities(l)[SPEED_UP]).collect())
}

/// The counterfactual over `decisions` (tagged with their episode index).
fn counterfactual(
    policy: &PolicyFile,
    decisions: &[(usize, RecordedDecision)],
    styles: &[HashMap<u32, u8>],
    conflict_time: f64,
) -> anyhow::Result<Counterfactual> {
    let config = &policy.net.config;
    let means = style_means(config, decisions, styles);
    let w = config.row_width();
    // Per episode: sums of factual, per-style and aggressive − conservative P(SPEED_UP), count.
    let mut per_episode: HashMap<usize, ([f64; 5], usize)> = HashMap::new();
    let (mut count, mut largest) = (0usize, 0.0f64);
    for (episode, d) in decisions {
        let Some(r) = conflict_row(config, d, conflict_time) else { continue };
        if config.prior_width() > 0 && !has_prior(config, d, r) {
            continue;
        }
        let mut inputs = vec![d.input.clone(); 4];
        if let Some((c, n)) = prior_columns(config) {
            for (s, (mean, samples)) in means.iter().enumerate() {
                if *samples > 0 {
                    let row = &mut inputs[1 + s].features[r * w + c..r * w + c + n];
                    row.iter_mut().zip(mean).for_each(|(x, m)| *x = *m as f32);
                }
            }
        }
        let p = p_speed_up(policy, &inputs.iter().collect::<Vec<_>>())?;
        let diff = p[1] - p[3];
        largest = largest.max(diff.abs());
        let e = per_episode.entry(*episode).or_default();
        for (k, x) in [p[0], p[1], p[2], p[3], diff].iter().enumerate() {
            e.0[k] += x;
        }
        e.1 += 1;
        count += 1;
    }
    let mut keys: Vec<_> = per_episode.keys().copied().collect();
    keys.sort_unstable();
    let column = |k: usize| -> MeanCi {
        MeanCi::of(&keys.iter().map(|e| per_episode[e].0[k] / per_episode[e].1 as f64).collect::<Vec<_>>())
    };
    let by_style = STYLES
        .iter()
        .enumerate()
        .map(|(s, style)| StyleSwap { style, latent_samples: means[s].1, p_speed_up: column(1 + s) })
        .collect();
    Ok(Counterfactual {
        decisions: count,
        episodes: keys.len(),
        factual_p_speed_up: column(0),
        by_style,
        aggressive_minus_conservative: column(4),
        largest_change: largest,
    })
}

/// Assigns each decision to its episode by stamp (episodes' stamps never overlap).
fn tag_episodes(decisions: Vec<RecordedDecision>, ends_ns: &[u64]) -> Vec<(usize, RecordedDecision)> {
    decisions.into_iter().map(|d| (ends_ns.partition_point(|end| *end < d.stamp_ns), d)).collect()
}

/// Runs the probe for the learned policy `spec` (its `label` names it in the report).
pub fn probe(
    config: &SimConfig,
    spec: &PolicySpec,
    label: &str,
    dpl: Option<&DplEncoder>,
    probe: ProbeConfig,
) -> anyhow::Result<ProbeReport> {
    anyhow::ensure!(probe.episodes > 0, "--episodes must be > 0");
    anyhow::ensure!(
        probe.conflict_time.is_finite() && probe.conflict_time > 0.0,
        "--conflict-time {}: must be a positive number of seconds",
        probe.conflict_time
    );
    let mut config = config.clone();
    config.seed = probe.first_seed;
    let mut planner = spec.planner(&config, LearnedConfig::default())?;
    let AvPlanner::Learned(learned) = &mut planner else {
        anyhow::bail!("probe: `{label}` is not a learned policy (the probe reads a network's inputs)");
    };
    learned.record_decisions(true);
    let run = run_episodes(&config, &mut planner, dpl, spec.needs_latents(), probe.episodes)?;
    let AvPlanner::Learned(learned) = &mut planner else { unreachable!("matched above") };
    let decisions = tag_episodes(learned.take_recorded(), &run.ends_ns);
    let policy = learned.policy().clone();
    let mut rule = AvPlanner::rule(&config, socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND);
    let control = run_episodes(&config, &mut rule, None, false, probe.episodes).context("the rule-based control")?;
    let (mine, theirs) = (first_through_counts(&run), first_through_counts(&control));
    let first_through = STYLES
        .iter()
        .enumerate()
        .map(|(s, style)| {
            let rate = |(n, first): (u32, u32)| Rate::of(first as usize, n as usize);
            let (p, q) = (rate(mine[s]), rate(theirs[s]));
            let se = (p.rate * (1.0 - p.rate) / p.n as f64 + q.rate * (1.0 - q.rate) / q.n as f64).sqrt();
            FirstThrough { style, policy: p, rule: q, difference: p.rate - q.rate, difference_ci95: 1.959_964 * se }
        })
        .collect();
    Ok(ProbeReport {
        policy: label.to_owned(),
        priors: policy.net.config.priors.name(),
        first_seed: probe.first_seed,
        episodes: probe.episodes,
        conflict_time: probe.conflict_time,
        first_through,
        counterfactual: counterfactual(&policy, &decisions, &run.styles, probe.conflict_time)?,
    })
}

/// The report as text.
pub fn format_report(r: &ProbeReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "probe of {} (priors: {}), {} episodes from seed {}",
        r.policy, r.priors, r.episodes, r.first_seed
    );
    let _ = writeln!(out, "AV first through, by HV style (policy vs the rule-based AV on the same seeds):");
    for f in &r.first_through {
        let _ = writeln!(
            out,
            "  {:<12} {:5.1} % of {:4}   rule {:5.1} % of {:4}   difference {:+5.1} ± {:4.1} points",
            f.style,
            100.0 * f.policy.rate,
            f.policy.n,
            100.0 * f.rule.rate,
            f.rule.n,
            100.0 * f.difference,
            100.0 * f.difference_ci95
        );
    }
    let c = &r.counterfactual;
    let _ = writeln!(
        out,
        "prior swap at {} decisions with an HV in conflict ({} episodes; both within {} s of the crossing):",
        c.decisions, c.episodes, r.conflict_time
    );
    let _ = writeln!(out, "  P(SPEED_UP) as seen {:.3} ± {:.3}", c.factual_p_speed_up.mean, c.factual_p_speed_up.ci95);
    for s in &c.by_style {
        let _ =
            writeln!(out, "  with the {:<12} mean prior {:.3} ± {:.3}", s.style, s.p_speed_up.mean, s.p_speed_up.ci95);
    }
    let d = &c.aggressive_minus_conservative;
    let _ = writeln!(
        out,
        "  aggressive − conservative {:+.4} ± {:.4} (largest at one decision {:.4})",
        d.mean, d.ci95, c.largest_change
    );
    out
}

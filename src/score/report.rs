//! Summaries of scored scenarios, the paired comparison of a policy against a baseline on the
//! same scenarios, the text tables and the JUnit XML of `socialdrive score`.

use anyhow::Context as _;
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
use serde::Serialize;
use socialdrive_planner::stats::{MeanCi, Rate};

use super::ScenarioScore;

/// The mean score falling by more than this fails a comparison by default [-].
pub const DEFAULT_MAX_DROP: f64 = 0.02;

/// One policy over all scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub policy: String,
    pub scenarios: usize,
    /// Mean scenario score with its 95 % interval (Student t).
    pub score: MeanCi,
    pub at_fault_collision: Rate,
    pub collision: Rate,
    pub arrival: Rate,
    pub timeout: Rate,
    /// Scenarios with any instant below the time-to-collision bound.
    pub ttc_below_bound: Rate,
    pub comfortable: Rate,
    pub progress_ratio: MeanCi,
    pub travel_time: MeanCi,
    pub return_global: MeanCi,
    /// Scenarios whose log replay diverged from the log or was cut (listed by name).
    pub diverged: Vec<String>,
}

fn rate(scores: &[ScenarioScore], f: impl Fn(&ScenarioScore) -> bool) -> Rate {
    Rate::of(scores.iter().filter(|s| f(s)).count(), scores.len())
}

fn mean(scores: &[ScenarioScore], f: impl Fn(&ScenarioScore) -> Option<f64>) -> MeanCi {
    MeanCi::of(&scores.iter().filter_map(f).collect::<Vec<_>>())
}

pub fn summarize(policy: &str, scores: &[ScenarioScore]) -> Summary {
    Summary {
        policy: policy.to_owned(),
        scenarios: scores.len(),
        score: mean(scores, |s| Some(s.score)),
        at_fault_collision: rate(scores, |s| s.at_fault_collision),
        collision: rate(scores, |s| s.collision),
        arrival: rate(scores, |s| s.arrived),
        timeout: rate(scores, |s| s.timed_out),
        ttc_below_bound: rate(scores, |s| s.time_below_ttc_bound > 0.0),
        comfortable: rate(scores, |s| s.comfort.comfortable),
        progress_ratio: mean(scores, |s| Some(s.progress_ratio)),
        travel_time: mean(scores, |s| s.travel_time),
        return_global: mean(scores, |s| s.return_global),
        diverged: scores.iter().filter(|s| s.diverged).map(|s| s.name.clone()).collect(),
    }
}

/// The metrics compared pair by pair: name and value (booleans as 0 / 1; a time to collision
/// never projected counts as `horizon`; `None` leaves the pair out).
fn paired_metrics(s: &ScenarioScore, ttc_horizon: f64) -> Vec<(&'static str, Option<f64>)> {
    let flag = |b: bool| Some(f64::from(u8::from(b)));
    vec![
        ("score", Some(s.score)),
        ("at_fault_collision", flag(s.at_fault_collision)),
        ("collision", flag(s.collision)),
        ("min_ttc", Some(s.min_ttc.unwrap_or(ttc_horizon))),
        ("time_below_ttc_bound", Some(s.time_below_ttc_bound)),
        ("min_pet", s.min_pet),
        ("progress", Some(s.progress)),
        ("progress_ratio", Some(s.progress_ratio)),
        ("max_abs_lon_jerk", Some(s.comfort.max_abs_lon_jerk)),
        ("min_lon_accel", Some(s.comfort.min_lon_accel)),
        ("max_lon_accel", Some(s.comfort.max_lon_accel)),
        ("comfortable", flag(s.comfort.comfortable)),
        ("arrived", flag(s.arrived)),
        ("timed_out", flag(s.timed_out)),
        ("travel_time", s.travel_time),
        ("return_ego", s.return_ego),
        ("return_coord", s.return_coord),
        ("return_global", s.return_global),
    ]
}

/// One metric's differences, policy minus baseline, over the scenarios where both have it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedDifference {
    pub metric: &'static str,
    /// Mean of the differences with its 95 % interval.
    pub difference: MeanCi,
}

/// A scenario whose score fell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worse {
    pub name: String,
    pub score: f64,
    pub baseline_score: f64,
    pub outcome: String,
    pub baseline_outcome: String,
}

/// A policy against a baseline on the same scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub policy: Summary,
    pub baseline: Summary,
    pub paired: Vec<PairedDifference>,
    /// Scenarios whose score fell, the largest fall first.
    pub worse: Vec<Worse>,
    /// Mean score of the baseline minus the policy's (positive: the policy is worse) [-].
    pub score_drop: f64,
    pub max_drop: f64,
    /// `score_drop > max_drop`: the command exits 1.
    pub regressed: bool,
}

/// Pairs `policy`'s scores with `baseline`'s scenario by scenario (both replayed from the same
/// bags, so in the same order; refused otherwise).
pub fn compare(
    policy: Summary,
    scores: &[ScenarioScore],
    baseline: Summary,
    baseline_scores: &[ScenarioScore],
    max_drop: f64,
    ttc_horizon: f64,
) -> anyhow::Result<Comparison> {
    anyhow::ensure!(
        scores.len() == baseline_scores.len() && scores.iter().zip(baseline_scores).all(|(a, b)| a.name == b.name),
        "the policy and the baseline were scored on different scenarios"
    );
    let pairs: Vec<_> = scores
        .iter()
        .zip(baseline_scores)
        .map(|(a, b)| (paired_metrics(a, ttc_horizon), paired_metrics(b, ttc_horizon)))
        .collect();
    let names: Vec<&'static str> = pairs.first().map(|(a, _)| a.iter().map(|(n, _)| *n).collect()).unwrap_or_default();
    let paired = names
        .iter()
        .enumerate()
        .map(|(i, &metric)| {
            let diffs: Vec<f64> = pairs.iter().filter_map(|(a, b)| Some(a[i].1? - b[i].1?)).collect();
            PairedDifference { metric, difference: MeanCi::of(&diffs) }
        })
        .collect();
    let mut worse: Vec<Worse> = scores
        .iter()
        .zip(baseline_scores)
        .filter(|(a, b)| a.score < b.score)
        .map(|(a, b)| Worse {
            name: a.name.clone(),
            score: a.score,
            baseline_score: b.score,
            outcome: a.outcome.clone(),
            baseline_outcome: b.outcome.clone(),
        })
        .collect();
    worse.sort_by(|a, b| (a.score - a.baseline_score).total_cmp(&(b.score - b.baseline_score)));
    let score_drop = if scores.is_empty() { 0.0 } else { baseline.score.mean - policy.score.mean };
    Ok(Comparison { policy, baseline, paired, worse, score_drop, max_drop, regressed: score_drop > max_drop })
}

/// `--max-drop`: a finite, non-negative score difference.
pub fn check_max_drop(max_drop: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(
        max_drop.is_finite() && max_drop >= 0.0,
        "--max-drop {max_drop}: must be a finite score difference ≥ 0 (scores are in [0, 1])"
    );
    Ok(max_drop)
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map_or_else(|| "–".to_owned(), |x| format!("{x:.2}{unit}"))
}

/// One line per scenario.
pub fn format_scenario(s: &ScenarioScore) -> String {
    let fault = match (s.collision, s.collision_kind) {
        (false, _) => String::new(),
        (true, Some(k)) => format!(
            " collision with HV {} ({k:?}, {})",
            s.collided_with.map_or("?".to_owned(), |id| id.to_string()),
            if s.at_fault_collision { "AV at fault" } else { "not the AV's fault" }
        ),
        (true, None) => " collision (partner unknown: counted as the AV's fault)".to_owned(),
    };
    format!(
        "{}: score {:.3}  {}{}  min TTC {}  below {:.2} s  min PET {}  progress {:.1} m ({:.2} of logged)  \
         a [{:.2}, {:.2}] m/s² |jerk| ≤ {:.2} m/s³{}  travel {}  R_global {}{}",
        s.name,
        s.score,
        s.outcome,
        fault,
        opt(s.min_ttc, " s"),
        s.time_below_ttc_bound,
        opt(s.min_pet, " s"),
        s.progress,
        s.progress_ratio,
        s.comfort.min_lon_accel,
        s.comfort.max_lon_accel,
        s.comfort.max_abs_lon_jerk,
        if s.comfort.comfortable { "" } else { " (uncomfortable)" },
        opt(s.travel_time, " s"),
        opt(s.return_global, ""),
        if s.diverged {
            format!(
                "  DIVERGED from the log ({} m, {} vehicles missing)",
                opt(s.log_divergence, ""),
                s.log_vehicles_missing
            )
        } else {
            String::new()
        },
    )
}

fn format_rate(r: &Rate) -> String {
    format!("{:.1} % [{:.1}, {:.1}] ({}/{})", 100.0 * r.rate, 100.0 * r.low, 100.0 * r.high, r.count, r.n)
}

fn format_mean(m: &MeanCi) -> String {
    format!("{:.3} ± {:.3}", m.mean, m.ci95)
}

pub fn format_summary(s: &Summary) -> String {
    let mut out = format!(
        "{}: {} scenarios, score {} (95 %)\n  at-fault collisions {}, any collision {}\n  arrived {}, timed out {}\n  \
         TTC below bound {}, comfortable {}\n  progress ratio {}, travel time {} s, R_global {}\n",
        s.policy,
        s.scenarios,
        format_mean(&s.score),
        format_rate(&s.at_fault_collision),
        format_rate(&s.collision),
        format_rate(&s.arrival),
        format_rate(&s.timeout),
        format_rate(&s.ttc_below_bound),
        format_rate(&s.comfortable),
        format_mean(&s.progress_ratio),
        format_mean(&s.travel_time),
        format_mean(&s.return_global),
    );
    if !s.diverged.is_empty() {
        out.push_str(&format!("  log replay diverged or cut: {}\n", s.diverged.join(", ")));
    }
    out
}

pub fn format_comparison(c: &Comparison) -> String {
    let mut out = String::new();
    if c.worse.is_empty() {
        out.push_str("no scenario got worse\n");
    } else {
        out.push_str(&format!("{} scenarios got worse (largest fall first):\n", c.worse.len()));
        for w in &c.worse {
            out.push_str(&format!(
                "  {}: {:.3} → {:.3} ({} → {})\n",
                w.name, w.baseline_score, w.score, w.baseline_outcome, w.outcome
            ));
        }
    }
    out.push_str(&format_summary(&c.policy));
    out.push_str(&format_summary(&c.baseline));
    out.push_str(&format!("paired differences, {} minus {} (mean ± 95 %):\n", c.policy.policy, c.baseline.policy));
    for p in &c.paired {
        out.push_str(&format!(
            "  {:<22} {:+.3} ± {:.3} (n {})\n",
            p.metric, p.difference.mean, p.difference.ci95, p.difference.n
        ));
    }
    out.push_str(&format!(
        "mean score fell by {:+.4} (limit {}): {}\n",
        c.score_drop,
        c.max_drop,
        if c.regressed { "REGRESSION" } else { "ok" }
    ));
    out
}

/// JUnit XML, one test case per scenario: it fails on an at-fault collision or a diverged log
/// replay, and, against a baseline, when its score fell by more than `max_drop`.
pub fn junit(
    policy: &str,
    scores: &[ScenarioScore],
    baseline: Option<(&[ScenarioScore], f64)>,
) -> anyhow::Result<String> {
    let mut report = Report::new("socialdrive score");
    let mut suite = TestSuite::new(policy.to_owned());
    for (i, s) in scores.iter().enumerate() {
        let mut failures = Vec::new();
        if s.at_fault_collision {
            failures.push(format!("at-fault collision ({:?}) with HV {:?}", s.collision_kind, s.collided_with));
        }
        if s.diverged {
            failures.push(format!("log replay diverged from the log ({})", s.outcome));
        }
        if let Some((base, max_drop)) = baseline
            && let Some(b) = base.get(i)
            && b.score - s.score > max_drop
        {
            failures.push(format!("score fell from {:.3} to {:.3} (more than {max_drop})", b.score, s.score));
        }
        let status = if failures.is_empty() {
            TestCaseStatus::success()
        } else {
            let mut st = TestCaseStatus::non_success(NonSuccessKind::Failure);
            st.set_message(failures.join("; "));
            st.set_type("score");
            st
        };
        let mut case = TestCase::new(s.name.clone(), status);
        case.set_classname(s.bag.display().to_string());
        case.set_system_out(format_scenario(s));
        suite.add_test_case(case);
    }
    report.add_test_suite(suite);
    report.to_string().context("writing JUnit XML")
}

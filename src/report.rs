//! `socialdrive report DIR --out REPORT`: the figures and `report.md` of an experiment.
//!
//! Every number comes from the run folders (`metrics.csv` of training, `eval.json` of the
//! evaluation on unseen seeds). Intervals are 95 % over training seeds (Student's t); a
//! difference between two variants gets Welch's interval. The training return of a run is the
//! mean episode return R_global over the updates of its last half (the paper's "mean training
//! reward over the last 5×10⁴ steps" at N_t = 10⁵), with R_E and R_C likewise.

use crate::experiment::{EVAL_FILE, EXPERIMENT_FILE, ExperimentFile, Group, PHIS, Variant, run_dir};
use crate::report_plot::{Chart, PALETTE, Series, Style};
use anyhow::Context as _;
use socialdrive_planner::stats::{MeanCi, t_quantile_95};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Points on the training curves' common grid [-].
const GRID: usize = 40;

/// The paper's numbers (single runs), by variant: training reward (Fig. 7; in the φ sweep,
/// Fig. 9, where PA-PPO at π/12 reads 29.44).
fn paper_return(name: &str, group: Group) -> Option<f64> {
    Some(match name {
        "pa-ppo" if group == Group::Phi => 29.44,
        "pa-ppo" => 28.13,
        "pa-ppo-no-priors" => 24.79,
        "ppo" => 25.73,
        "a2c" => 25.70,
        "dqn" => 24.15,
        "phi-0" => 26.49,
        "phi-pi6" => 22.29,
        "phi-pi4" => 26.81,
        "phi-pi3" => 28.96,
        _ => return None,
    })
}

/// What one seed's run gave.
struct SeedRun {
    rows: Vec<serde_json::Value>,
    eval: Option<serde_json::Value>,
    /// When its `eval.json` was written: the run's end [s since the Unix epoch].
    finished_at: Option<f64>,
}

/// A finished run's training + evaluation wall time (its last sitting's, if resumed) [s].
fn run_wall(eval: &serde_json::Value) -> f64 {
    f(eval, &["timing", "train_wall_s"]) + f(eval, &["timing", "eval_wall_s"])
}

/// A variant's runs.
struct VariantRuns {
    variant: Variant,
    runs: Vec<SeedRun>,
}

fn f(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64().unwrap_or(f64::NAN)
}

impl VariantRuns {
    /// Per seed, the mean of `column` over the updates after `from` decisions.
    fn late_means(&self, column: &str, from: f64) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| {
                let late: Vec<f64> = r
                    .rows
                    .iter()
                    .filter(|row| f(row, &["decisions_total"]) > from)
                    .map(|row| f(row, &[column]))
                    .filter(|x| x.is_finite())
                    .collect();
                (!late.is_empty()).then(|| late.iter().sum::<f64>() / late.len() as f64)
            })
            .collect()
    }

    /// Per seed, one figure of the evaluation summary (runs with an evaluation).
    fn eval_values(&self, path: &[&str]) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.eval.as_ref())
            .map(|e| f(&e["summary"], path))
            .filter(|x| x.is_finite())
            .collect()
    }

    fn evaluated(&self) -> usize {
        self.runs.iter().filter(|r| r.eval.is_some()).count()
    }

    /// Per finished run that trained in one sitting, its training + evaluation wall time [s].
    fn run_walls(&self) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.eval.as_ref())
            .filter(|e| e["timing"]["resumed"] != true)
            .map(run_wall)
            .filter(|x| x.is_finite())
            .collect()
    }

    /// The training curve of `column` on a grid of `GRID` points up to `steps`: per point the
    /// mean over seeds (each seed's value: its last update at or before the point).
    fn curve(&self, column: &str, steps: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let xs: Vec<f64> = (1..=GRID).map(|k| steps * k as f64 / GRID as f64).collect();
        let mut means = Vec::with_capacity(GRID);
        let mut halves = Vec::with_capacity(GRID);
        for &x in &xs {
            let at: Vec<f64> = self
                .runs
                .iter()
                .filter_map(|r| {
                    r.rows.iter().rev().find(|row| f(row, &["decisions_total"]) <= x).map(|row| f(row, &[column]))
                })
                .filter(|v| v.is_finite())
                .collect();
            let m = MeanCi::of(&at);
            means.push(m.mean);
            halves.push(m.ci95);
        }
        (xs, means, halves)
    }
}

/// Welch's 95 % interval of mean(a) − mean(b): (difference, half-width).
fn welch(a: &[f64], b: &[f64]) -> (f64, f64) {
    let (ma, mb) = (MeanCi::of(a), MeanCi::of(b));
    let var = |x: &[f64], m: f64| x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len().max(2) - 1) as f64;
    let (va, vb) = (var(a, ma.mean) / a.len() as f64, var(b, mb.mean) / b.len() as f64);
    let se = (va + vb).sqrt();
    let df = if a.len() < 2 || b.len() < 2 || se == 0.0 {
        0
    } else {
        ((va + vb).powi(2) / (va.powi(2) / (a.len() - 1) as f64 + vb.powi(2) / (b.len() - 1) as f64)).floor() as usize
    };
    (ma.mean - mb.mean, if df == 0 { f64::NAN } else { t_quantile_95(df) * se })
}

fn pm(m: &MeanCi, digits: usize) -> String {
    if m.n == 0 {
        "–".to_owned()
    } else if m.ci95.is_finite() {
        format!("{:.*} ± {:.*}", digits, m.mean, digits, m.ci95)
    } else {
        format!("{:.*}", digits, m.mean)
    }
}

/// A rate's mean over seeds with its interval, clipped to [0, 100] %.
fn pct(m: &MeanCi) -> String {
    if m.n == 0 {
        "–".to_owned()
    } else if m.ci95.is_finite() {
        let (lo, hi) = ((m.mean - m.ci95).max(0.0), (m.mean + m.ci95).min(1.0));
        format!("{:.1} % [{:.1}, {:.1}]", 100.0 * m.mean, 100.0 * lo, 100.0 * hi)
    } else {
        format!("{:.1} %", 100.0 * m.mean)
    }
}

/// Where an interval `d.0 ± d.1` lies against 0: wholly above (`Greater`), wholly below
/// (`Less`), around it (`Equal`), or `None` without an interval (too few seeds).
fn interval_side(d: (f64, f64)) -> Option<std::cmp::Ordering> {
    use std::cmp::Ordering::*;
    d.1.is_finite().then(|| {
        if d.0 - d.1 > 0.0 {
            Greater
        } else if d.0 + d.1 < 0.0 {
            Less
        } else {
            Equal
        }
    })
}

/// The verdict on "a > b" from Welch's interval of a − b.
pub(crate) fn verdict_greater(d: (f64, f64)) -> &'static str {
    match interval_side(d) {
        None => "undecided (too few seeds for an interval)",
        Some(std::cmp::Ordering::Greater) => "**reproduced**",
        Some(std::cmp::Ordering::Less) => "**reversed**",
        Some(std::cmp::Ordering::Equal) => "**not reproduced** (the interval holds 0)",
    }
}

/// The report's figures as JSON, beside `report.md`.
pub const SUMMARY_FILE: &str = "summary.json";

/// Seconds from the first run's start to the last evaluation's end: each run ends when its
/// `eval.json` was written and starts its wall time before.
fn run_span(all: &[VariantRuns]) -> Option<f64> {
    all.iter()
        .flat_map(|r| r.runs.iter())
        .filter_map(|r| {
            let (end, eval) = (r.finished_at?, r.eval.as_ref()?);
            let took = run_wall(eval);
            Some((end - if took.is_finite() { took } else { 0.0 }, end))
        })
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
        .map(|(start, end)| end - start)
}

/// Reads the experiment in `dir` and writes `report.md` and its figures into `out`.
pub fn write_report(dir: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    let file_path = dir.join(EXPERIMENT_FILE);
    let text = std::fs::read_to_string(&file_path)
        .with_context(|| format!("{}: not an experiment folder (no {EXPERIMENT_FILE})", dir.display()))?;
    let exp: ExperimentFile =
        serde_json::from_str(&text).with_context(|| format!("reading {}", file_path.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let steps = exp.options.steps as f64;
    let late_from = steps / 2.0;
    let mut all = Vec::new();
    for v in &exp.variants {
        let mut runs = Vec::new();
        for seed in 0..exp.options.seeds {
            let d = run_dir(dir, &v.name, seed);
            let rows = crate::train::read_rows(&d.join("metrics.csv"));
            if rows.is_empty() {
                continue;
            }
            let finished_at = std::fs::metadata(d.join(EVAL_FILE))
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map(|t| t.as_secs_f64());
            let eval = match std::fs::read_to_string(d.join(EVAL_FILE)) {
                Ok(t) => Some(
                    serde_json::from_str::<serde_json::Value>(&t)
                        .with_context(|| format!("reading {}", d.join(EVAL_FILE).display()))?,
                ),
                Err(_) => None,
            };
            runs.push(SeedRun { rows, eval, finished_at });
        }
        all.push(VariantRuns { variant: v.clone(), runs });
    }
    let by_name = |n: &str| all.iter().find(|r| r.variant.name == n);
    let group = |g: Group| all.iter().filter(move |r| r.variant.groups.contains(&g));
    let phi_label = |phi: f64| {
        PHIS.iter()
            .find(|(_, _, p)| (p - phi).abs() < 1e-9)
            .map_or_else(|| format!("{phi:.3}"), |(n, _, _)| (*n).to_owned())
    };
    let label_of = |r: &VariantRuns, g: Group| {
        if g == Group::Phi { format!("φ = {}", phi_label(r.variant.phi)) } else { r.variant.name.clone() }
    };

    // Training curves (Figs. 7a, 7b, 8).
    let curves = |name: &str, title: &str, runs: Vec<&VariantRuns>, label: &dyn Fn(&VariantRuns) -> String| {
        let series = runs
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let (x, y, h) = r.curve("charts/return_global", steps);
                Series { label: label(r), rgb: PALETTE[k % PALETTE.len()], x, y, half_width: h }
            })
            .collect();
        Chart {
            title: title.to_owned(),
            x_label: "decisions trained on".into(),
            y_label: "episode return R_global (mean, 95 % band over seeds)".into(),
            x_ticks: Vec::new(),
            style: Style::Lines,
            series,
        }
        .save(&out.join(name))
    };
    curves("fig7a_priors.png", "Driving priors (Fig. 7a)", group(Group::Priors).collect(), &|r| {
        r.variant.name.clone()
    })?;
    curves("fig7b_algorithms.png", "Algorithms (Fig. 7b)", group(Group::Algorithms).collect(), &|r| {
        r.variant.name.clone()
    })?;
    let mut phi_runs: Vec<&VariantRuns> = group(Group::Phi).collect();
    phi_runs.sort_by(|a, b| a.variant.phi.total_cmp(&b.variant.phi));
    curves("fig8_phi_curves.png", "Coordination tendency φ (Fig. 8)", phi_runs.clone(), &|r| {
        format!("φ = {}", phi_label(r.variant.phi))
    })?;

    // The φ sweep (Fig. 9) in R_global, R_E and R_C, and its safety figures.
    let xs: Vec<f64> = phi_runs.iter().map(|r| r.variant.phi).collect();
    let ticks: Vec<(f64, String)> = phi_runs.iter().map(|r| (r.variant.phi, phi_label(r.variant.phi))).collect();
    // One series over φ: per variant, the mean of its per-seed values with the interval.
    let over_phi = |label: &str, k: usize, per_seed: &dyn Fn(&VariantRuns) -> Vec<f64>| {
        let ms: Vec<MeanCi> = phi_runs.iter().map(|r| MeanCi::of(&per_seed(r))).collect();
        Series {
            label: label.to_owned(),
            rgb: PALETTE[k],
            x: xs.clone(),
            y: ms.iter().map(|m| m.mean).collect(),
            half_width: ms.iter().map(|m| m.ci95).collect(),
        }
    };
    let sweep = |column: &str, label: &str, k: usize| over_phi(label, k, &|r| r.late_means(column, late_from));
    Chart {
        title: "Training return over the last half, by φ (Fig. 9)".into(),
        x_label: "coordination tendency φ [rad]".into(),
        y_label: "return (mean, 95 % interval over seeds)".into(),
        x_ticks: ticks.clone(),
        style: Style::Points,
        series: vec![
            sweep("charts/return_global", "R_global", 0),
            sweep("charts/return_ego", "R_E", 2),
            sweep("charts/return_coord", "R_C", 1),
        ],
    }
    .save(&out.join("fig9_phi.png"))?;
    let rate = |path: [&str; 2], label: &str, k: usize| over_phi(label, k, &|r| r.eval_values(&path));
    Chart {
        title: "Unseen-seed outcomes by φ".into(),
        x_label: "coordination tendency φ [rad]".into(),
        y_label: "share of evaluation episodes".into(),
        x_ticks: ticks,
        style: Style::Points,
        series: vec![
            rate(["success", "rate"], "success", 2),
            rate(["collision", "rate"], "collision", 3),
            rate(["timeout", "rate"], "time-out", 1),
        ],
    }
    .save(&out.join("fig_phi_outcomes.png"))?;

    // The report.
    let mut md = String::new();
    let o = &exp.options;
    writeln!(md, "# socialdrive — the paper's experiments\n")?;
    writeln!(
        md,
        "Made by `socialdrive report` from `{}` ({} training seeds per variant asked for, {} decisions per run, \
         {} unseen evaluation episodes per trained policy from seed 2^40{}).\n",
        dir.display(),
        o.seeds,
        o.steps,
        o.eval_episodes,
        if o.quick { "; the **--quick** preset: the numbers below mean nothing" } else { "" }
    )?;
    writeln!(
        md,
        "Training return: the mean episode return over the updates of each run's last half (the paper: over the \
         last 5×10⁴ of 10⁵ steps). ± is the 95 % interval over seeds; \"paper\" is its single run. R_global's scale \
         changes with φ (cos φ·R_E + sin φ·R_C), so compare R_E and R_C too.\n"
    )?;
    let train_wall: f64 = all
        .iter()
        .flat_map(|r| r.runs.iter())
        .filter_map(|r| r.eval.as_ref())
        .map(run_wall)
        .filter(|x| x.is_finite())
        .sum();
    let done: usize = all.iter().map(VariantRuns::evaluated).sum();
    let span = run_span(&all);
    writeln!(
        md,
        "Runs done: {done} of {} ({:.2} h of training and evaluation wall time, run after run; {:.2} h from the \
         first run's start to the last evaluation's end{}).\n",
        all.len() * o.seeds as usize,
        train_wall / 3600.0,
        span.unwrap_or(f64::NAN) / 3600.0,
        if all
            .iter()
            .flat_map(|r| r.runs.iter())
            .any(|r| r.eval.as_ref().is_some_and(|e| e["timing"]["resumed"] == true))
        {
            ", across sittings: a resumed run counts its last sitting only"
        } else {
            ""
        }
    )?;
    // The cost: per variant the median run, and the whole experiment projected from them (a
    // variant with no finished run takes the median of its algorithm's).
    let median = |v: Vec<f64>| socialdrive_sim::stats::median(&v).unwrap_or(f64::NAN);
    let algo_walls = |algo| all.iter().filter(|r| r.variant.algo == algo).flat_map(|r| r.run_walls()).collect();
    let cost: Vec<(String, usize, f64)> = all
        .iter()
        .map(|r| {
            let own = r.run_walls();
            let n = own.len();
            (r.variant.name.clone(), n, if n > 0 { median(own) } else { median(algo_walls(r.variant.algo)) })
        })
        .collect();
    let projected: f64 = cost.iter().map(|c| c.2 * f64::from(o.seeds)).sum();
    let summary = serde_json::json!({
        "projected_s": projected.is_finite().then_some(projected),
        "median_run_s": cost.iter().map(|c| (c.0.clone(), serde_json::json!({"runs": c.1, "median_s": c.2}))).collect::<serde_json::Map<_, _>>(),
        "runs_done": done,
        "runs_total": all.len() * o.seeds as usize,
        "run_wall_s": train_wall,
        "span_s": span,
        "options": o,
        "variants": all.iter().map(|r| {
            let late = |c: &str| MeanCi::of(&r.late_means(c, late_from));
            let ev = |p: &[&str]| MeanCi::of(&r.eval_values(p));
            serde_json::json!({
                "name": r.variant.name,
                "phi": r.variant.phi,
                "seeds": r.runs.len(),
                "evaluated": r.evaluated(),
                "training_return_global": late("charts/return_global"),
                "training_return_ego": late("charts/return_ego"),
                "training_return_coord": late("charts/return_coord"),
                "success_rate": ev(&["success", "rate"]),
                "collision_rate": ev(&["collision", "rate"]),
                "timeout_rate": ev(&["timeout", "rate"]),
                "travel_time": ev(&["travel_time", "mean"]),
            })
        }).collect::<Vec<_>>(),
    });
    let summary_path = out.join(SUMMARY_FILE);
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", summary_path.display()))?;
    let table = |md: &mut String, runs: &[&VariantRuns], g: Group| -> std::fmt::Result {
        writeln!(
            md,
            "| variant | seeds | training R_global | paper | R_E | R_C | success | collision | time-out | travel [s] | AV speed [m/s] | all speed [m/s] | PET p5 [s] |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|")?;
        for r in runs {
            let late = |c: &str| MeanCi::of(&r.late_means(c, late_from));
            let ev = |p: &[&str]| MeanCi::of(&r.eval_values(p));
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                label_of(r, g),
                r.runs.len(),
                pm(&late("charts/return_global"), 2),
                paper_return(&r.variant.name, g).map_or("–".into(), |p| format!("{p:.2}")),
                pm(&late("charts/return_ego"), 2),
                pm(&late("charts/return_coord"), 2),
                pct(&ev(&["success", "rate"])),
                pct(&ev(&["collision", "rate"])),
                pct(&ev(&["timeout", "rate"])),
                pm(&ev(&["travel_time", "mean"]), 2),
                pm(&ev(&["av_mean_speed", "mean"]), 2),
                pm(&ev(&["all_mean_speed", "mean"]), 2),
                pm(&ev(&["pet", "p5"]), 2),
            )?;
        }
        Ok(())
    };
    writeln!(
        md,
        "Cost: the median run (training and evaluation, one sitting) per variant, and the whole experiment \
         projected from them at {} seeds: **{:.2} h** (a variant with no finished run takes its algorithm's median).\n",
        o.seeds,
        projected / 3600.0
    )?;
    writeln!(md, "| variant | runs timed | median run [min] |\n|---|---|---|")?;
    for (name, n, m) in &cost {
        writeln!(md, "| {name} | {n} | {:.1} |", m / 60.0)?;
    }
    writeln!(md)?;
    writeln!(md, "## Driving priors (Fig. 7a)\n\n![](fig7a_priors.png)\n")?;
    table(&mut md, &group(Group::Priors).collect::<Vec<_>>(), Group::Priors)?;
    writeln!(md, "\n## Algorithms (Fig. 7b)\n\n![](fig7b_algorithms.png)\n")?;
    table(&mut md, &group(Group::Algorithms).collect::<Vec<_>>(), Group::Algorithms)?;
    writeln!(
        md,
        "\n## Coordination tendency φ (Figs. 8, 9)\n\n![](fig8_phi_curves.png)\n\n![](fig9_phi.png)\n\n![](fig_phi_outcomes.png)\n"
    )?;
    table(&mut md, &phi_runs, Group::Phi)?;
    let phi_of = |name: &str| exp.variants.iter().find(|v| v.name == name).map(|v| v.phi);
    crate::report_cases::write_cases(&mut md, dir, out, &phi_of, &exp.options.dpl_weights, exp.options.seeds)?;

    // The claims.
    writeln!(md, "\n## The paper's claims\n")?;
    let late = |n: &str, c: &str| by_name(n).map(|r| r.late_means(c, late_from)).unwrap_or_default();
    let success = |n: &str| by_name(n).map(|r| r.eval_values(&["success", "rate"])).unwrap_or_default();
    // The paper ranks by training return alone; a policy can out-earn another and still
    // crash more, so each pair is compared on what the unseen seeds say too.
    let success_line = |md: &mut String, a: &str, b: &str| -> std::fmt::Result {
        let (sa, sb) = (success(a), success(b));
        let s = welch(&sa, &sb);
        writeln!(
            md,
            "  - on unseen seeds, success {} vs {}: {:+.1} ± {:.1} points, {a} {}",
            pct(&MeanCi::of(&sa)),
            pct(&MeanCi::of(&sb)),
            100.0 * s.0,
            100.0 * s.1,
            match interval_side(s) {
                None => "undecided (too few seeds)",
                Some(std::cmp::Ordering::Greater) => "arrives more often",
                Some(std::cmp::Ordering::Less) => "arrives less often",
                Some(std::cmp::Ordering::Equal) => "no different (the interval holds 0)",
            }
        )
    };
    let diff_line = |md: &mut String, claim: &str, a: &str, b: &str| -> std::fmt::Result {
        let d = welch(&late(a, "charts/return_global"), &late(b, "charts/return_global"));
        let (pa, pb) = (paper_return(a, Group::Algorithms), paper_return(b, Group::Algorithms));
        let paper = match (pa, pb) {
            (Some(x), Some(y)) => format!("paper {x:.2} vs {y:.2}"),
            _ => "paper: –".into(),
        };
        writeln!(md, "- {claim}: {a} − {b} = {:.2} ± {:.2} ({paper}): {}", d.0, d.1, verdict_greater(d))?;
        success_line(md, a, b)
    };
    diff_line(&mut md, "Driving priors help", "pa-ppo", "pa-ppo-no-priors")?;
    diff_line(&mut md, "Latents beat hand-made features (not a paper claim; ours)", "pa-ppo", "pa-ppo-features")?;
    diff_line(&mut md, "PA-PPO beats PPO", "pa-ppo", "ppo")?;
    diff_line(&mut md, "PA-PPO beats A2C", "pa-ppo", "a2c")?;
    diff_line(&mut md, "A2C beats DQN", "a2c", "dqn")?;
    let ppo_a2c = welch(&late("ppo", "charts/return_global"), &late("a2c", "charts/return_global"));
    writeln!(
        md,
        "- PPO ≈ A2C (paper 25.73 vs 25.70): PPO − A2C = {:.2} ± {:.2}: {}",
        ppo_a2c.0,
        ppo_a2c.1,
        if !ppo_a2c.1.is_finite() {
            "undecided (too few seeds)"
        } else if (ppo_a2c.0).abs() <= ppo_a2c.1 {
            "**reproduced** (the interval holds 0)"
        } else {
            "**not reproduced**"
        }
    )?;
    success_line(&mut md, "ppo", "a2c")?;
    let means: Vec<(String, f64, f64)> = phi_runs
        .iter()
        .map(|r| {
            (
                phi_label(r.variant.phi),
                MeanCi::of(&r.late_means("charts/return_global", late_from)).mean,
                MeanCi::of(&r.late_means("charts/return_ego", late_from)).mean,
            )
        })
        .collect();
    let best = |k: usize| {
        means
            .iter()
            .filter(|m| if k == 0 { m.1.is_finite() } else { m.2.is_finite() })
            .max_by(|a, b| if k == 0 { a.1.total_cmp(&b.1) } else { a.2.total_cmp(&b.2) })
            .map_or("–".to_owned(), |m| m.0.clone())
    };
    writeln!(
        md,
        "- Best φ near π/12 (paper: π/12, 29.44): the highest R_global is at φ = {}, the highest R_E at φ = {}: {}",
        best(0),
        best(1),
        if best(0) == "π/12" { "**reproduced**" } else { "**not reproduced**" }
    )?;
    let r_of = |label: &str| means.iter().find(|m| m.0 == label).map_or(f64::NAN, |m| m.1);
    let dip = r_of("π/6") < r_of("π/12") && r_of("π/6") < r_of("π/4");
    writeln!(
        md,
        "- A dip at π/6 (paper 22.29 between 29.44 and 26.81): R_global {:.2} at π/12, {:.2} at π/6, {:.2} at π/4: {}",
        r_of("π/12"),
        r_of("π/6"),
        r_of("π/4"),
        if dip { "**reproduced** (means; see the intervals above)" } else { "**not reproduced**" }
    )?;
    let stands_still = |label: &str| {
        phi_runs
            .iter()
            .find(|r| phi_label(r.variant.phi) == label)
            .map(|r| MeanCi::of(&r.eval_values(&["timeout", "rate"])).mean)
            .unwrap_or(f64::NAN)
    };
    let (t5, t6) = (stands_still("5π/12"), stands_still("π/2"));
    writeln!(
        md,
        "- No convergence from 5π/12, the AV stands still (paper): evaluation time-outs {:.1} % at 5π/12 and {:.1} % at \
         π/2: {}",
        100.0 * t5,
        100.0 * t6,
        if t5 > 0.5 && t6 > 0.5 { "**reproduced**" } else { "**not reproduced**" }
    )?;
    writeln!(
        md,
        "\nWhat differs from the paper's setup: 5 decisions a second (the paper's highway-env: 1), our own simulator \
         (HVs that yield to a committed AV, three styles), the rule-based advisor in PA-PPO's input and loss \
         (README, \"The learned AV\"), γ = 0.99 per decision, α = 1 and λ = 0.1 m⁻¹ in R_C (ARCHITECTURE.md). \
         Evaluation seeds are never trained on and nothing was tuned on them."
    )?;
    let path = out.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_interval_by_hand() {
        // a = 1, 2, 3 (mean 2, var 1); b = 0, 0, 0 (var 0): se = √(1/3), df = 2, t = 4.303.
        let (d, h) = welch(&[1.0, 2.0, 3.0], &[0.0, 0.0, 0.0]);
        assert!((d - 2.0).abs() < 1e-12);
        assert!((h - 4.303 * (1.0f64 / 3.0).sqrt()).abs() < 1e-9, "{h}");
        assert_eq!(verdict_greater((d, h)), "**not reproduced** (the interval holds 0)");
        assert_eq!(verdict_greater((3.0, 1.0)), "**reproduced**");
        assert_eq!(verdict_greater((-3.0, 1.0)), "**reversed**");
        assert!(welch(&[1.0], &[2.0]).1.is_nan(), "one seed each: no interval");
    }
}

//! The case analysis of `socialdrive report` (the paper's Figs. 10–11): five evaluation
//! episodes of trained policies, each picked by a rule stated in the report (never by eye),
//! with the AV's speed curve beside the HV it came closest to, that encounter's PET and who
//! went first, and a top-down frame strip around it.

use crate::animate::frame_of_states;
use crate::render::{Frame, RenderOptions, render_strip, save_png};
use crate::report_plot::{Chart, PALETTE, Series, Style as ChartStyle};
use anyhow::Context as _;
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg::{HvGroundTruth, VehicleState, VehicleStateArray};
use socialdrive_planner::eval::{EVAL_SEED_START, EpisodeMetrics, Evaluator, Interaction};
use socialdrive_planner::learned::LearnedConfig;
use socialdrive_planner::lockstep::{PipelineMessage, run_pipeline};
use socialdrive_sim::SimConfig;
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::layout::Layout;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// Evaluation episodes searched per case, in seed order from 2^40 [-].
pub const SEARCH_EPISODES: u32 = 200;

/// Frames in a case's strip, one a second, the closest encounter at the fourth [-].
const STRIP_OFFSETS_S: [f64; 6] = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0];

/// One of the paper's cases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub title: &'static str,
    /// The experiment variant whose seed-0 policy drives.
    pub variant: &'static str,
    /// The style (`HvGroundTruth::STYLE_*`) the closest HV must have; `None`: any.
    pub style: Option<u8>,
    /// What the paper shows for it.
    pub paper: &'static str,
}

/// The paper's five cases.
pub const CASES: [Case; 5] = [
    Case {
        title: "φ = 0",
        variant: "phi-0",
        style: None,
        paper: "an egoistic AV (speed curve and PET in Figs. 10–11)",
    },
    Case {
        title: "φ = π/12, a conservative HV",
        variant: "pa-ppo",
        style: Some(HvGroundTruth::STYLE_CONSERVATIVE),
        paper: "the AV goes ahead of the conservative HV",
    },
    Case {
        title: "φ = π/12, an aggressive HV",
        variant: "pa-ppo",
        style: Some(HvGroundTruth::STYLE_AGGRESSIVE),
        paper: "the AV gives way to the aggressive HV",
    },
    Case { title: "φ = π/3", variant: "phi-pi3", style: None, paper: "a more courteous AV (Figs. 10–11)" },
    Case { title: "φ = 5π/12", variant: "phi-5pi12", style: None, paper: "no convergence: the AV stands still" },
];

/// The rule every case is picked by, as the report states it.
pub fn rule() -> String {
    format!(
        "Each case is the first evaluation episode, in seed order from 2^40 (the seeds `eval` uses; never trained \
         on), of the variant's training-seed-0 policy whose closest encounter (the HV with the smallest PET among \
         those that crossed the AV's path through a shared crossing zone) is with an HV of the case's style; for the \
         cases without a style, the first episode with any such encounter. If none of the first {SEARCH_EPISODES} \
         episodes qualifies, the first episode is shown."
    )
}

/// One traced evaluation episode.
pub struct Trace {
    pub metrics: EpisodeMetrics,
    /// Every states message, time from the episode's start [s].
    states: Vec<(f64, VehicleStateArray)>,
    /// HV id → style code, from the ground truth.
    styles: HashMap<u32, u8>,
}

impl Trace {
    /// The encounter with the smallest PET.
    pub fn closest(&self) -> Option<&Interaction> {
        self.metrics.interactions.iter().min_by(|a, b| a.pet.total_cmp(&b.pet))
    }

    fn style_of(&self, hv: u32) -> Option<u8> {
        self.styles.get(&hv).copied()
    }

    /// The speed of vehicle `pick` over time: (times [s], speeds [m/s]).
    fn speed_curve(&self, pick: impl Fn(&VehicleState) -> bool) -> (Vec<f64>, Vec<f64>) {
        self.states.iter().filter_map(|(t, s)| s.vehicles.iter().find(|v| pick(v)).map(|v| (*t, v.speed))).unzip()
    }

    /// The frames of the strip: around the closest encounter, else spread over the episode.
    fn frames(&self) -> Vec<Frame> {
        let end = self.states.last().map_or(0.0, |(t, _)| *t);
        let times: Vec<f64> = match self.closest() {
            Some(i) => STRIP_OFFSETS_S.iter().map(|o| (i.time + o).clamp(0.0, end)).collect(),
            None => (0..STRIP_OFFSETS_S.len()).map(|k| end * k as f64 / (STRIP_OFFSETS_S.len() - 1) as f64).collect(),
        };
        let mut frames: Vec<Frame> = Vec::new();
        for t in times {
            let nearest = self.states.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()));
            if let Some((ts, s)) = nearest
                && frames.last().is_none_or(|f| f.time != *ts)
            {
                frames.push(frame_of_states(s, &self.styles, *ts));
            }
        }
        frames
    }
}

/// Runs the evaluation episode of `seed` with a fresh planner of `spec`, tracing it.
pub fn trace_episode(
    config: &SimConfig,
    spec: &crate::policy_spec::PolicySpec,
    dpl: Option<&DplEncoder>,
    seed: u64,
) -> anyhow::Result<Trace> {
    let mut config = config.clone();
    config.seed = seed;
    let mut planner = spec.planner(&config, LearnedConfig::default())?;
    let mut evaluator = Evaluator::new(&config, spec.needs_latents());
    let (mut states, mut styles, mut start) = (Vec::new(), HashMap::new(), None);
    run_pipeline(config, 1, &mut planner, dpl, |m| {
        evaluator.observe(&m);
        match &m {
            PipelineMessage::VehicleStates(s) => {
                let stamp = nanos_from_time(&s.header.stamp);
                let t0 = *start.get_or_insert(stamp);
                states.push((stamp.saturating_sub(t0) as f64 * 1e-9, s.clone()));
            }
            PipelineMessage::GroundTruth(g) => styles.extend(g.vehicles.iter().map(|v| (v.id, v.style))),
            _ => {}
        }
    })?;
    let metrics = evaluator.into_episodes().into_iter().next().context("the episode did not end")?;
    Ok(Trace { metrics, states, styles })
}

/// The first of `SEARCH_EPISODES` evaluation episodes that fits `case` (see [`rule`]).
pub fn pick(
    case: &Case,
    config: &SimConfig,
    spec: &crate::policy_spec::PolicySpec,
    dpl: Option<&DplEncoder>,
) -> anyhow::Result<Trace> {
    let mut first = None;
    for k in 0..u64::from(SEARCH_EPISODES) {
        let trace = trace_episode(config, spec, dpl, EVAL_SEED_START + k)?;
        let fits = trace.closest().is_some_and(|i| case.style.is_none_or(|s| trace.style_of(i.hv) == Some(s)));
        if fits {
            return Ok(trace);
        }
        first.get_or_insert(trace);
    }
    first.context("no episodes searched")
}

/// Evaluation episodes per training seed for the who-goes-first table [-].
pub const ENCOUNTER_EPISODES: u32 = 100;

/// Over the first `episodes` evaluation episodes: per HV style (aggressive, moderate,
/// conservative), (encounters, encounters the AV went through first).
pub fn first_through_by_style(
    config: &SimConfig,
    spec: &crate::policy_spec::PolicySpec,
    dpl: Option<&DplEncoder>,
    episodes: u32,
) -> anyhow::Result<[(u32, u32); 3]> {
    let mut counts = [(0, 0); 3];
    for k in 0..u64::from(episodes) {
        let trace = trace_episode(config, spec, dpl, EVAL_SEED_START + k)?;
        count_first_through(&mut counts, &trace.metrics.interactions, |hv| trace.style_of(hv));
    }
    Ok(counts)
}

/// Adds each of `interactions` to its HV's style (`style_of`, a `HvGroundTruth::STYLE_*`
/// code) in `counts`: (encounters, encounters the AV went through first).
pub fn count_first_through(
    counts: &mut [(u32, u32); 3],
    interactions: &[Interaction],
    style_of: impl Fn(u32) -> Option<u8>,
) {
    for i in interactions {
        if let Some(c) = style_of(i.hv).and_then(|s| counts.get_mut(usize::from(s))) {
            c.0 += 1;
            c.1 += u32::from(i.av_first);
        }
    }
}

/// The who-goes-first table of the φ = π/12 policy over its training seeds, and the paper's
/// claim that the AV goes ahead of conservative HVs and gives way to aggressive ones.
fn write_first_through(
    md: &mut String,
    dir: &Path,
    seeds: u32,
    config: &SimConfig,
    dpl_weights: &Path,
) -> anyhow::Result<()> {
    let mut per_seed: Vec<[(u32, u32); 3]> = Vec::new();
    for seed in 0..seeds {
        let weights = crate::experiment::run_dir(dir, "pa-ppo", seed).join(crate::train::POLICY_FILE);
        if !weights.exists() {
            continue;
        }
        let spec = crate::policy_spec::PolicySpec::load(&weights.display().to_string(), config)?;
        let dpl = spec.dpl(Some(dpl_weights))?;
        per_seed.push(first_through_by_style(config, &spec, dpl.as_ref(), ENCOUNTER_EPISODES)?);
    }
    writeln!(
        md,
        "\n### Who goes first, by the HV's style\n\nEvery encounter (an HV crossing the AV's path through a shared \
         crossing zone, both through) of the φ = π/12 policy in the first {ENCOUNTER_EPISODES} evaluation episodes, \
         for each of its {} trained seeds; the share is the AV's going through first, mean ± 95 % interval over \
         seeds.
",
        per_seed.len()
    )?;
    writeln!(md, "| HV style | encounters | AV first |\n|---|---|---|")?;
    let share = |c: (u32, u32)| if c.0 == 0 { f64::NAN } else { f64::from(c.1) / f64::from(c.0) };
    for (k, name) in ["aggressive", "moderate", "conservative"].iter().enumerate() {
        let n: u32 = per_seed.iter().map(|c| c[k].0).sum();
        let shares: Vec<f64> = per_seed.iter().map(|c| share(c[k])).filter(|x| x.is_finite()).collect();
        let m = socialdrive_planner::stats::MeanCi::of(&shares);
        let ci = if m.ci95.is_finite() { format!(" ± {:.1}", 100.0 * m.ci95) } else { String::new() };
        writeln!(md, "| {name} | {n} | {:.1}{ci} % |", 100.0 * m.mean)?;
    }
    let diffs: Vec<f64> = per_seed.iter().map(|c| share(c[2]) - share(c[0])).filter(|x| x.is_finite()).collect();
    let d = socialdrive_planner::stats::MeanCi::of(&diffs);
    let verdict = crate::report::verdict_greater((d.mean, d.ci95));
    writeln!(
        md,
        "\nThe paper's cases 2–3 (the AV goes ahead of a conservative HV and gives way to an aggressive one), as a \
         rate over all encounters: AV-first share with conservative HVs − with aggressive HVs = {:.1} ± {:.1} \
         points: {verdict}.",
        100.0 * d.mean,
        100.0 * d.ci95
    )?;
    Ok(())
}

fn style_name(code: Option<u8>) -> &'static str {
    match code {
        Some(HvGroundTruth::STYLE_AGGRESSIVE) => "aggressive",
        Some(HvGroundTruth::STYLE_MODERATE) => "moderate",
        Some(HvGroundTruth::STYLE_CONSERVATIVE) => "conservative",
        _ => "unknown",
    }
}

/// Writes the case section of the report (and its PNGs into `out`) for the experiment in
/// `dir`: `phi_of` gives each variant's φ, `dpl_weights` the encoder the policies were trained
/// with. A case whose variant has no trained seed 0 says so.
pub fn write_cases(
    md: &mut String,
    dir: &Path,
    out: &Path,
    phi_of: &dyn Fn(&str) -> Option<f64>,
    dpl_weights: &Path,
    seeds: u32,
) -> anyhow::Result<()> {
    writeln!(md, "\n## Cases (Figs. 10–11)\n\n{}\n", rule())?;
    writeln!(
        md,
        "| case | policy | seed | outcome | travel [s] | closest HV | its PET [s] | first through the zone | paper |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
    let mut figures = String::new();
    let base = SimConfig::default();
    let layout = Layout::new(base.layout.clone());
    for (k, case) in CASES.iter().enumerate() {
        let weights = crate::experiment::run_dir(dir, case.variant, 0).join(crate::train::POLICY_FILE);
        let Some(phi) = phi_of(case.variant).filter(|_| weights.exists()) else {
            writeln!(
                md,
                "| {} | {} seed 0: not trained | – | – | – | – | – | – | {} |",
                case.title, case.variant, case.paper
            )?;
            continue;
        };
        let mut config = base.clone();
        config.reward.phi = phi;
        let spec = crate::policy_spec::PolicySpec::load(&weights.display().to_string(), &config)?;
        let dpl = spec.dpl(Some(dpl_weights))?;
        let trace = pick(case, &config, &spec, dpl.as_ref())?;
        let m = &trace.metrics;
        let closest = trace.closest();
        let (hv, pet, first) = match closest {
            Some(i) => (
                format!("{} (id {})", style_name(trace.style_of(i.hv)), i.hv),
                format!("{:.2}", i.pet),
                if i.av_first { "the AV" } else { "the HV" }.to_owned(),
            ),
            None => ("none".into(), "–".into(), "–".into()),
        };
        writeln!(
            md,
            "| {} | {} seed 0 | 2^40 + {} | {} | {} | {hv} | {pet} | {first} | {} |",
            case.title,
            case.variant,
            m.seed - EVAL_SEED_START,
            m.outcome,
            m.travel_time.map_or("–".into(), |t| format!("{t:.2}")),
            case.paper
        )?;
        let n = k + 1;
        let (tx, av) = trace.speed_curve(|v| v.role == VehicleState::ROLE_AV);
        let mut series = vec![Series { label: "AV".into(), rgb: PALETTE[0], half_width: vec![], x: tx, y: av }];
        if let Some(i) = closest {
            let (hx, hs) = trace.speed_curve(|v| v.id == i.hv && v.role != VehicleState::ROLE_AV);
            series.push(Series {
                label: format!("{} HV {}", style_name(trace.style_of(i.hv)), i.hv),
                rgb: PALETTE[3],
                half_width: vec![],
                x: hx,
                y: hs,
            });
        }
        let speed_png = format!("case{n}_speed.png");
        Chart {
            title: format!("Case {n}: {} (seed 2^40 + {})", case.title, m.seed - EVAL_SEED_START),
            x_label: match closest {
                Some(i) => format!("time [s]; the second one entered the shared zone at {:.1} s", i.time),
                None => "time [s]".into(),
            },
            y_label: "speed [m/s]".into(),
            x_ticks: Vec::new(),
            style: ChartStyle::Lines,
            series,
        }
        .save(&out.join(&speed_png))?;
        let frames_png = format!("case{n}_frames.png");
        let strip = render_strip(
            &layout,
            &trace.frames(),
            &RenderOptions { columns: 6, pixels_per_metre: 3.0, ..RenderOptions::default() },
        )?;
        save_png(&strip, out.join(&frames_png))?;
        writeln!(figures, "### Case {n}: {}\n\n![]({speed_png})\n\n![]({frames_png})\n", case.title)?;
    }
    writeln!(
        md,
        "\nFrames are one second apart with the closest encounter in the fourth; HVs are coloured by their \
         ground-truth style (red aggressive, amber moderate, blue conservative), which the AV never sees.\n"
    )?;
    if let Some(phi) = phi_of("pa-ppo") {
        let mut config = base.clone();
        config.reward.phi = phi;
        write_first_through(md, dir, seeds, &config, dpl_weights)?;
    }
    writeln!(md)?;
    md.push_str(&figures);
    Ok(())
}

//! `socialdrive experiment paper`: the paper's experiments, each over several training seeds.
//!
//! One training run per (variant, seed) into `OUT/runs/<variant>/seed<k>/` (weights,
//! `metrics.csv`, `curves.png`, `run.json`), then `socialdrive eval`'s measurement of its final
//! weights on unseen seeds into `eval.json` beside them. A run with an `eval.json` is done; a
//! run with a trainer state but none is resumed (bit for bit, see `train --resume`); so a
//! stopped experiment continues where it stopped. Bags are deleted once a run is done (they
//! are the bulk of the disk and the weights, curves and metrics stay).

use crate::policy_spec::PolicySpec;
use crate::train::{Algo, STATE_FILE, TrainOptions};
use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use socialdrive_planner::eval::EVAL_SEED_START;
use socialdrive_planner::policy::PriorsKind;
use socialdrive_sim::SimConfig;
use socialdrive_trainer::TrainerConfig;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The figure a variant takes part in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    /// Fig. 7a: PA-PPO with and without driving priors (and with hand-made features).
    Priors,
    /// Fig. 7b: PA-PPO against PPO, A2C and DQN at the same budget.
    Algorithms,
    /// Figs. 8–9: PA-PPO over the coordination tendency φ.
    Phi,
}

/// One trained configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// Folder name and label.
    pub name: String,
    pub algo: Algo,
    /// Per-HV priors (`None`: the algorithm's).
    pub priors: Option<PriorsKind>,
    /// Coordination tendency φ [rad].
    pub phi: f64,
    pub groups: Vec<Group>,
}

/// The φ values of the paper's sweep, with their names and folder names [rad].
pub const PHIS: [(&str, &str, f64); 7] = [
    ("0", "phi-0", 0.0),
    ("π/12", "phi-pi12", PI / 12.0),
    ("π/6", "phi-pi6", PI / 6.0),
    ("π/4", "phi-pi4", PI / 4.0),
    ("π/3", "phi-pi3", PI / 3.0),
    ("5π/12", "phi-5pi12", 5.0 * PI / 12.0),
    ("π/2", "phi-pi2", PI / 2.0),
];

/// The paper's variants: PA-PPO at φ = π/12 serves all three figures.
pub fn paper_variants() -> Vec<Variant> {
    let v = |name: &str, algo, priors, phi, groups: &[Group]| Variant {
        name: name.to_owned(),
        algo,
        priors,
        phi,
        groups: groups.to_vec(),
    };
    let base = PI / 12.0;
    let mut out = vec![
        v("pa-ppo", Algo::PaPpo, None, base, &[Group::Priors, Group::Algorithms, Group::Phi]),
        v("pa-ppo-no-priors", Algo::PaPpo, Some(PriorsKind::None), base, &[Group::Priors]),
        v("pa-ppo-features", Algo::PaPpo, Some(PriorsKind::Features), base, &[Group::Priors]),
        v("ppo", Algo::Ppo, None, base, &[Group::Algorithms]),
        v("a2c", Algo::A2c, None, base, &[Group::Algorithms]),
        v("dqn", Algo::Dqn, None, base, &[Group::Algorithms]),
    ];
    for (_, slug, phi) in PHIS {
        if phi != base {
            out.push(v(slug, Algo::PaPpo, None, phi, &[Group::Phi]));
        }
    }
    out
}

/// How the experiment runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentOptions {
    /// Training seeds per variant: 0..seeds [-].
    pub seeds: u32,
    /// Decisions per training run (paper: 10⁵) [-].
    pub steps: u64,
    /// Unseen evaluation episodes per trained policy, from seed 2^40 [-].
    pub eval_episodes: u32,
    /// Rollout workers per run [-].
    pub workers: u32,
    pub dpl_weights: PathBuf,
    /// Variants to run (names; empty: all).
    pub only: Vec<String>,
    pub quick: bool,
}

impl ExperimentOptions {
    /// The paper's budget, five seeds, 500 evaluation episodes.
    pub fn full(seeds: u32, dpl_weights: PathBuf) -> Self {
        Self { seeds, steps: 100_000, eval_episodes: 500, workers: 2, dpl_weights, only: Vec::new(), quick: false }
    }

    /// The reduced preset CI runs end to end: two seeds, two updates of PPO per run, 20
    /// evaluation episodes. Its numbers mean nothing; that it runs and reports does.
    pub fn quick(dpl_weights: PathBuf) -> Self {
        Self { seeds: 2, steps: 2048, eval_episodes: 20, workers: 2, dpl_weights, only: Vec::new(), quick: true }
    }
}

/// `OUT/experiment.json`: what was asked for, so `report` and `--resume` know.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExperimentFile {
    pub options: ExperimentOptions,
    pub variants: Vec<Variant>,
}

pub const EXPERIMENT_FILE: &str = "experiment.json";
pub const EVAL_FILE: &str = "eval.json";

/// The folder of one run.
pub fn run_dir(out: &Path, variant: &str, seed: u32) -> PathBuf {
    out.join("runs").join(variant).join(format!("seed{seed}"))
}

/// What happened to one run in this invocation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    AlreadyDone,
    Trained,
    Resumed,
}

/// Runs every (variant, seed) not yet done; `on_run` hears of each as it finishes.
pub fn run(
    options: &ExperimentOptions,
    out: &Path,
    sim: SimConfig,
    base: TrainerConfig,
    mut on_run: impl FnMut(&Variant, u32, &RunStatus, f64),
) -> anyhow::Result<()> {
    anyhow::ensure!(options.seeds > 0, "--seeds must be > 0");
    anyhow::ensure!(options.steps > 0 && options.eval_episodes > 0, "the budget and the evaluation must be > 0");
    let variants: Vec<Variant> =
        paper_variants().into_iter().filter(|v| options.only.is_empty() || options.only.contains(&v.name)).collect();
    for name in &options.only {
        anyhow::ensure!(
            variants.iter().any(|v| &v.name == name),
            "--only `{name}`: no such variant (there are {})",
            paper_variants().iter().map(|v| v.name.clone()).collect::<Vec<_>>().join(", ")
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let file_path = out.join(EXPERIMENT_FILE);
    if let Ok(text) = std::fs::read_to_string(&file_path) {
        let old: ExperimentFile =
            serde_json::from_str(&text).with_context(|| format!("reading {}", file_path.display()))?;
        anyhow::ensure!(
            old.options.steps == options.steps && old.options.eval_episodes == options.eval_episodes,
            "{} was started with {} decisions and {} evaluation episodes per run; continue it with the same \
             (--quick or not) or choose another --out",
            out.display(),
            old.options.steps,
            old.options.eval_episodes
        );
    }
    let file = ExperimentFile { options: options.clone(), variants: variants.clone() };
    std::fs::write(&file_path, serde_json::to_string_pretty(&file)?)
        .with_context(|| format!("writing {}", file_path.display()))?;
    let total = variants.len() * options.seeds as usize;
    let mut k = 0;
    for seed in 0..options.seeds {
        for v in &variants {
            k += 1;
            let dir = run_dir(out, &v.name, seed);
            let started = std::time::Instant::now();
            let status = run_one(options, v, seed, &dir, &sim, &base)
                .with_context(|| format!("run {k} of {total}: {} seed {seed} in {}", v.name, dir.display()))?;
            on_run(v, seed, &status, started.elapsed().as_secs_f64());
        }
    }
    Ok(())
}

fn run_one(
    options: &ExperimentOptions,
    v: &Variant,
    seed: u32,
    dir: &Path,
    sim: &SimConfig,
    base: &TrainerConfig,
) -> anyhow::Result<RunStatus> {
    if dir.join(EVAL_FILE).exists() {
        return Ok(RunStatus::AlreadyDone);
    }
    let resume = dir.join(STATE_FILE).exists();
    let train = TrainOptions {
        priors: v.priors,
        phi: Some(v.phi),
        steps: Some(options.steps),
        workers: options.workers,
        seed: u64::from(seed),
        ..TrainOptions::new(v.algo, dir.to_owned(), options.dpl_weights.clone())
    };
    let started = std::time::Instant::now();
    crate::train::train(&train, sim.clone(), base.clone(), resume, |_| {})?;
    let train_wall_s = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    // The evaluation scores with the variant's φ, so its R_global is the one it trained for.
    let mut config = sim.clone();
    config.seed = EVAL_SEED_START;
    config.reward.phi = v.phi;
    let weights = dir.join(crate::train::POLICY_FILE);
    let spec = PolicySpec::load(&weights.display().to_string(), &config)?;
    let dpl = spec.dpl(Some(&options.dpl_weights))?;
    let episodes = crate::eval::evaluate(config, &spec, dpl.as_ref(), options.eval_episodes, |_| {})?;
    let summary = socialdrive_planner::eval::summarize(&spec.name(), &episodes);
    let timing = serde_json::json!({
        // A resumed run's figure is this sitting's part only.
        "train_wall_s": train_wall_s,
        "eval_wall_s": started.elapsed().as_secs_f64(),
        "resumed": resume,
    });
    let doc = serde_json::json!({ "summary": summary, "episodes": episodes, "timing": timing });
    // Written last and atomically: its presence marks the run done.
    let tmp = dir.join(format!("{EVAL_FILE}.tmp"));
    std::fs::write(&tmp, serde_json::to_string_pretty(&doc)?)?;
    std::fs::rename(&tmp, dir.join(EVAL_FILE))?;
    let bags = dir.join("bags");
    if bags.exists() {
        std::fs::remove_dir_all(&bags).with_context(|| format!("removing {}", bags.display()))?;
    }
    Ok(if resume { RunStatus::Resumed } else { RunStatus::Trained })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variants_cover_the_three_figures_once_each() {
        let v = paper_variants();
        let names: std::collections::BTreeSet<_> = v.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names.len(), v.len(), "unique names");
        let phis: Vec<f64> = v.iter().filter(|v| v.groups.contains(&Group::Phi)).map(|v| v.phi).collect();
        assert_eq!(phis.len(), PHIS.len(), "one PA-PPO run per φ of the sweep");
        for (_, _, phi) in PHIS {
            assert!(phis.contains(&phi), "φ = {phi}");
        }
        let algos: Vec<Algo> = v.iter().filter(|v| v.groups.contains(&Group::Algorithms)).map(|v| v.algo).collect();
        assert_eq!(algos.len(), 4);
        let priors = v.iter().filter(|v| v.groups.contains(&Group::Priors)).count();
        assert_eq!(priors, 3);
        assert_eq!(v.len(), 12, "PA-PPO at π/12 is shared by the figures");
    }
}

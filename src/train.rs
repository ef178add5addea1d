//! `socialdrive train`: collect → train → collect. K rollout workers (threads, each with its
//! own seed stream) run the in-process pipeline with the current policy and write bags; the
//! trainer reads the new bags, updates, and writes the next weights atomically; the workers
//! collect again with them. Training data are bags, the very bags a DDS recording holds.
//!
//! Layout of `--out DIR`: `policy.safetensors` (the current weights, replaced atomically after
//! every update), `trainer_state.bin` (everything `--resume` needs to continue bit for bit),
//! `metrics.csv` and `curves.png` (one row / point per update), `bags/uNNNNN_wK/` (the rollouts;
//! only the last `--keep-bags` updates' are kept), `run.json` (the command's settings).

use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use socialdrive_bags::BagWriter;
use socialdrive_dpl::DplEncoder;
use socialdrive_planner::eval::training_seed;
use socialdrive_planner::learned::{ActionSelection, LearnedConfig, LearnedPlanner};
use socialdrive_planner::lockstep::{
    AvPlanner, PipelineMessage, PipelineOptions, dpl_seconds, dpl_windows_encoded, run_episodes_with,
};
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyKind, PolicyNet, PriorsKind};
use socialdrive_planner::shield::ShieldConfig;
use socialdrive_sim::SimConfig;
use socialdrive_trainer::{
    Algorithm, RolloutStats, Trainer, TrainerConfig, TrainerState, TransitionConfig, UpdateMetrics,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's algorithms and baselines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// PPO with the ego-attention network and DPL latents (the paper's method).
    PaPpo,
    /// PPO with the MLP over the flat observation and no priors (the paper's PPO baseline).
    Ppo,
    /// A2C on PA-PPO's network and inputs.
    A2c,
    /// DQN on PA-PPO's network and inputs (its logits are Q-values).
    Dqn,
}

impl Algo {
    pub fn algorithm(self) -> Algorithm {
        match self {
            Algo::PaPpo | Algo::Ppo => Algorithm::Ppo,
            Algo::A2c => Algorithm::A2c,
            Algo::Dqn => Algorithm::Dqn,
        }
    }

    fn network(self) -> (PolicyKind, PriorsKind) {
        match self {
            Algo::Ppo => (PolicyKind::Mlp, PriorsKind::None),
            _ => (PolicyKind::Attention, PriorsKind::Latent),
        }
    }
}

/// Whether and how the policy leans on the rule-based advisor (`--advisor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum AdvisorMode {
    /// The paper's inputs only: observed vehicles, own set speed, priors (the default).
    #[default]
    None,
    /// The advisor's acceleration and yield/commit flags as three more AV-row inputs.
    Input,
    /// As `input`, plus PPO's cross-entropy pulling the policy towards the advisor's action
    /// over the first `ppo.advisor_decay_decisions` (the shipped policy's recipe).
    Imitation,
}

impl AdvisorMode {
    /// The policy reads the advice.
    pub fn reads_advice(self) -> bool {
        self != AdvisorMode::None
    }
}

/// What `train` runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainOptions {
    pub algo: Algo,
    /// Per-HV priors, overriding the algorithm's (`--no-priors` is `none`).
    pub priors: Option<PriorsKind>,
    /// The rule-based advisor's part (`--advisor`).
    pub advisor: AdvisorMode,
    /// Coordination tendency φ [rad]; `None` keeps the trainer config's.
    pub phi: Option<f64>,
    /// Decision budget; `None` keeps the trainer config's.
    pub steps: Option<u64>,
    pub workers: u32,
    pub seed: u64,
    pub out: PathBuf,
    pub dpl_weights: PathBuf,
    /// Updates whose bags are kept (older ones are deleted) [-].
    pub keep_bags: usize,
    /// The untrained policy's CRUISE logit (the others start at 0): a start that keeps the
    /// AV at its set speed and explores slowing and speeding up, instead of a uniform random
    /// walk of the set speed [-].
    #[serde(default)]
    pub initial_cruise_logit: f32,
    /// Each HV row also carries its constant-velocity closest approach to the AV (time and
    /// distance; `PolicyConfig::interaction_features`).
    #[serde(default)]
    pub interaction_features: bool,
    /// Each HV row also carries where its possible path meets the AV's route, from the map
    /// (`PolicyConfig::conflict_features`).
    #[serde(default)]
    pub conflict_features: bool,
    /// The shield closes actions that meet an HV in a conflict zone, in the rollouts and
    /// wherever the policy drives later (`PolicyConfig::shield`).
    #[serde(default)]
    pub shield: bool,
    /// The rollouts run behind the shield, and the network's shield head learns its closures
    /// (`PolicyConfig::learned_shield`, weighted by the trainer config's `shield_coef`): the
    /// policy drives without the shield, its head closing what it predicts the shield would.
    #[serde(default)]
    pub shield_teacher: bool,
    /// With `shield_teacher`: once this share of the budget is done, the odd-numbered workers
    /// drive with the network's shield head instead of the shield (DAgger, Ross et al. 2011:
    /// the head then learns on the states its own mistakes lead to; every decision is
    /// labelled with the shield's choice recomputed from the recorded states). 1: never [-].
    #[serde(default = "never")]
    pub shield_handover: f64,
    /// The settings of the shield the rollouts run behind and the head learns (`--shield`,
    /// `--shield-teacher`); the planner's defaults unless asked.
    #[serde(default)]
    pub shield_settings: socialdrive_planner::shield::ShieldConfig,
    /// Windows messages per DPL encoding in the rollouts, as the DPL node's
    /// `node.refresh_decisions` (1: every message) [-].
    #[serde(default = "every_message")]
    pub latent_refresh: u32,
}

/// Runs written before the setting existed drove behind the shield throughout.
fn never() -> f64 {
    1.0
}

/// Runs written before the setting existed encoded every message.
fn every_message() -> u32 {
    1
}

/// The rollouts' latent refresh unless asked otherwise: every 5th windows message (and any
/// with a new vehicle). Measured on validation seeds (`docs/results/latent_refresh/`): the
/// shipped policy's outcomes at 1 and 5 are equivalent within ±2 points, a policy trained at 5
/// drives as its twin trained at 1 on every seed, and the DPL's worker-seconds fall by 3/4.
pub const TRAINING_LATENT_REFRESH: u32 = 5;

/// Refuses `--latent-refresh` outside 1..=[`MAX_REFRESH_DECISIONS`], naming the flag.
///
/// [`MAX_REFRESH_DECISIONS`]: socialdrive_dpl::refresh::MAX_REFRESH_DECISIONS
pub fn check_latent_refresh(latent_refresh: u32) -> anyhow::Result<()> {
    let max = socialdrive_dpl::refresh::MAX_REFRESH_DECISIONS;
    anyhow::ensure!(
        (1..=max).contains(&latent_refresh),
        "--latent-refresh {latent_refresh}: must be in 1..={max} (windows messages per DPL encoding)"
    );
    Ok(())
}

impl TrainOptions {
    /// A run of `algo` into `out`, with the settings' defaults: priors by the algorithm, no
    /// advisor, φ and the budget from the trainer config, 2 workers, seed 0, the last update's
    /// bags kept, latents refreshed every [`TRAINING_LATENT_REFRESH`] messages.
    pub fn new(algo: Algo, out: PathBuf, dpl_weights: PathBuf) -> Self {
        TrainOptions {
            algo,
            priors: None,
            advisor: AdvisorMode::None,
            phi: None,
            steps: None,
            workers: 2,
            seed: 0,
            out,
            dpl_weights,
            keep_bags: 1,
            initial_cruise_logit: 0.0,
            interaction_features: false,
            conflict_features: false,
            shield: false,
            shield_teacher: false,
            shield_handover: 1.0,
            shield_settings: Default::default(),
            latent_refresh: TRAINING_LATENT_REFRESH,
        }
    }
}

/// Wall time spent per part of the loop [s] (worker parts summed over workers, so they can
/// exceed the wall time with several workers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSplit {
    /// Rollouts: simulator and planner (the DPL and bag parts excluded), worker-seconds.
    pub rollout: f64,
    /// DPL encoder inference, worker-seconds.
    pub dpl: f64,
    /// Encoding and writing the bags, worker-seconds.
    pub bag_write: f64,
    /// Reading the bags back into transitions.
    pub bag_read: f64,
    /// The update itself.
    pub update: f64,
    /// Wall time of the whole update cycle.
    pub wall: f64,
}

/// What a worker's rollout did besides taking time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RolloutWork {
    /// Simulator sub-steps [-].
    pub substeps: u64,
    /// HV windows the DPL encoder encoded [-].
    pub windows_encoded: u64,
}

/// One row of `metrics.csv`.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub update: u64,
    pub policy_version: u32,
    pub decisions_total: u64,
    #[serde(flatten)]
    pub rollout: RolloutStats,
    #[serde(flatten)]
    pub metrics: UpdateMetrics,
    #[serde(rename = "charts/SPS")]
    pub decisions_per_s: f64,
    #[serde(rename = "time/rollout")]
    pub t_rollout: f64,
    #[serde(rename = "time/dpl")]
    pub t_dpl: f64,
    #[serde(rename = "time/bag_write")]
    pub t_bag_write: f64,
    #[serde(rename = "time/bag_read")]
    pub t_bag_read: f64,
    #[serde(rename = "time/update")]
    pub t_update: f64,
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub updates: u64,
    pub decisions: u64,
    pub wall_s: f64,
    pub time: TimeSplit,
    /// The rollouts' work, summed over workers and updates.
    pub work: RolloutWork,
    pub final_version: u32,
    pub last: Option<RolloutStats>,
    pub machine: Machine,
}

pub const POLICY_FILE: &str = "policy.safetensors";
pub const STATE_FILE: &str = "trainer_state.bin";
/// The run's [`TrainReport`] (wall time, its split, the machine), written when it finishes.
pub const REPORT_FILE: &str = "train_report.json";

fn policy_config(options: &TrainOptions, dpl: Option<&DplEncoder>) -> PolicyConfig {
    let (kind, mut priors) = options.algo.network();
    if let Some(p) = options.priors {
        priors = p;
    }
    let latent_size = dpl.map_or(PolicyConfig::default().latent_size, |d| d.model().config.latent_size);
    PolicyConfig {
        kind,
        priors,
        latent_size,
        advisor: options.advisor.reads_advice(),
        // The actor's gradient is not to be drowned by the value loss (see the key's doc).
        separate_critic: true,
        interaction_features: options.interaction_features,
        conflict_features: options.conflict_features,
        shield: options.shield,
        learned_shield: options.shield_teacher,
        ..Default::default()
    }
}

/// One worker's rollout of at least `quota` decisions into the bag `dir`.
#[allow(clippy::too_many_arguments)]
fn collect(
    sim: &SimConfig,
    policy: &PolicyFile,
    dpl: Option<&DplEncoder>,
    selection: ActionSelection,
    epsilon: f64,
    run_seed: u64,
    worker: u32,
    update: u64,
    quota: usize,
    latent_refresh: u32,
    shield: ShieldConfig,
    dir: &Path,
) -> anyhow::Result<(TimeSplit, RolloutWork)> {
    let start = Instant::now();
    let dpl_before = dpl_seconds();
    let windows_before = dpl_windows_encoded();
    let mut substeps = 0u64;
    let learned = LearnedConfig {
        action_selection: selection,
        seed: run_seed ^ (update << 16) ^ u64::from(worker),
        epsilon,
        shield,
        ..Default::default()
    };
    let mut planner = AvPlanner::Learned(Box::new(LearnedPlanner::new(sim, policy.clone(), learned)));
    let mut w = BagWriter::create(dir, crate::rollout::rollout_writer_options())
        .with_context(|| format!("creating {}", dir.display()))?;
    crate::rollout::add_topics(&mut w, dpl.is_some())?;
    // Episode seeds: this run's, this worker's, numbered from the update (below the
    // evaluation range by construction).
    let mut seeds = (0u64..).map(|j| training_seed(run_seed, worker, update, j));
    let decisions = std::cell::Cell::new(0usize);
    let mut write_s = 0.0;
    let mut error = None;
    run_episodes_with(
        sim.clone(),
        &mut seeds,
        &mut planner,
        dpl,
        PipelineOptions { latent_refresh, ..Default::default() },
        |m| {
            if error.is_some() {
                return;
            }
            match &m {
                PipelineMessage::Action(_) => decisions.set(decisions.get() + 1),
                PipelineMessage::Clock(_) => substeps += 1,
                _ => {}
            }
            let t = Instant::now();
            if let Err(e) = crate::rollout::write_message(&mut w, &m) {
                error = Some(e);
            }
            write_s += t.elapsed().as_secs_f64();
        },
        |_| decisions.get() < quota,
    )?;
    if let Some(e) = error {
        return Err(e).context("writing a rollout bag");
    }
    let t = Instant::now();
    w.finish()?;
    write_s += t.elapsed().as_secs_f64();
    let dpl_s = dpl_seconds() - dpl_before;
    let total = start.elapsed().as_secs_f64();
    let split =
        TimeSplit { rollout: (total - write_s - dpl_s).max(0.0), dpl: dpl_s, bag_write: write_s, ..Default::default() };
    Ok((split, RolloutWork { substeps, windows_encoded: dpl_windows_encoded() - windows_before }))
}

/// The trainer config with the command line's φ, budget and seed applied.
pub fn trainer_config(base: TrainerConfig, options: &TrainOptions) -> TrainerConfig {
    let mut c = base;
    c.algorithm = options.algo.algorithm();
    if let Some(phi) = options.phi {
        c.phi = phi;
    }
    if let Some(steps) = options.steps {
        c.total_decisions = steps;
    }
    c.seed = options.seed;
    if options.advisor != AdvisorMode::Imitation {
        // The imitation term exists only in the `imitation` mode.
        c.ppo.advisor_coef = 0.0;
        c.ppo.advisor_coef_end = 0.0;
    }
    if !options.shield_teacher {
        // Only a network with a shield head learns from it.
        c.ppo.shield_coef = 0.0;
        c.a2c.shield_coef = 0.0;
    }
    c
}

/// Runs (or, with `resume`, continues) a training run; `on_update` sees every row.
pub fn train(
    options: &TrainOptions,
    sim: SimConfig,
    base: TrainerConfig,
    resume: bool,
    mut on_update: impl FnMut(&Row),
) -> anyhow::Result<TrainReport> {
    use socialdrive_planner::eval::{MAX_EPISODES_PER_UPDATE, MAX_TRAINING_UPDATES, MAX_TRAINING_WORKERS};
    check_latent_refresh(options.latent_refresh)?;
    anyhow::ensure!(
        !(options.shield_teacher && options.algo == Algo::Dqn),
        "--shield-teacher: the shield head learns beside PPO's or A2C's loss (--algo pa-ppo, ppo or a2c); DQN \
         has none"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&options.shield_handover) && (options.shield_teacher || options.shield_handover == 1.0),
        "--shield-handover {}: a share of the budget in [0, 1], with --shield-teacher",
        options.shield_handover
    );
    anyhow::ensure!(
        (1..=MAX_TRAINING_WORKERS).contains(&options.workers),
        "--workers {}: must be in 1..={MAX_TRAINING_WORKERS} (the episode seeds' worker field)",
        options.workers
    );
    std::fs::create_dir_all(options.out.join("bags"))
        .with_context(|| format!("creating the output directory {}", options.out.display()))?;
    let state_path = options.out.join(STATE_FILE);
    let policy_path = options.out.join(POLICY_FILE);
    let mut trainer = if resume {
        let mut state =
            TrainerState::load(&state_path).with_context(|| format!("--resume: reading {}", state_path.display()))?;
        // The budget is the one setting a resumed run may change (to extend it); the safety
        // constraint is refused if it changed, since λ's trace would mean another run.
        let asked = trainer_config(base.clone(), options);
        anyhow::ensure!(
            asked.safety == state.config.safety,
            "--resume: the safety settings differ from the checkpoint's ({:?} asked, {:?} in {}): resume with \
             the same `safety.*` values, or start a new run",
            asked.safety,
            state.config.safety,
            state_path.display()
        );
        if let Some(steps) = options.steps {
            state.config.total_decisions = steps;
        }
        Trainer::from_state(state)
    } else {
        anyhow::ensure!(
            !state_path.exists(),
            "{} holds a run already: pass --resume to continue it, or choose another --out",
            options.out.display()
        );
        let config = trainer_config(base, options);
        let probe = if policy_config(options, None).priors.uses_latent() {
            Some(
                DplEncoder::from_checkpoint(&options.dpl_weights)
                    .with_context(|| format!("loading the DPL weights {}", options.dpl_weights.display()))?,
            )
        } else {
            None
        };
        let pc = policy_config(options, probe.as_ref());
        let net = PolicyNet::init(&pc, options.seed, &candle_core::Device::Cpu)?;
        if options.initial_cruise_logit != 0.0 {
            net.set_action_bias([0.0, options.initial_cruise_logit, 0.0])?;
        }
        let trainer = Trainer::new(config, &PolicyFile { net, version: 0, dpl_weights: None, reward: None })?;
        std::fs::write(options.out.join("run.json"), serde_json::to_string_pretty(options)?)?;
        trainer
    };
    let pc = trainer.net().config.clone();
    let uses_latents = pc.priors.uses_latent();
    let dpl_name = uses_latents.then(|| options.dpl_weights.display().to_string());
    let load_dpl = || -> anyhow::Result<Option<DplEncoder>> {
        Ok(if uses_latents {
            Some(
                DplEncoder::from_checkpoint(&options.dpl_weights)
                    .with_context(|| format!("loading the DPL weights {}", options.dpl_weights.display()))?,
            )
        } else {
            None
        })
    };
    // The stored R_global then equals the trainer's.
    let mut sim = sim;
    sim.reward.phi = trainer.config().phi;
    let mut transitions = TransitionConfig::new(trainer.config(), &pc, &sim);
    if options.shield_teacher {
        // The head learns the rollouts' shield, recomputed on whatever states were reached.
        transitions.shield_labels = Some(options.shield_settings);
    }
    let selection = match trainer.config().algorithm {
        Algorithm::Dqn => ActionSelection::EpsilonGreedy,
        _ => ActionSelection::Sample,
    };
    let dpls: Vec<Option<DplEncoder>> = (0..options.workers).map(|_| load_dpl()).collect::<anyhow::Result<_>>()?;
    let csv_path = options.out.join("metrics.csv");
    let mut csv = CsvLog::open(&csv_path, resume.then_some(trainer.state.updates))?;
    let mut rows: Vec<serde_json::Value> = read_rows(&csv_path);
    let run_start = Instant::now();
    let mut total = TimeSplit::default();
    let mut work = RolloutWork::default();
    let mut last = None;
    let budget = trainer.config().total_decisions;
    let bar = indicatif::ProgressBar::new(budget);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} decisions  {per_sec}  ETA {eta}  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(trainer.state.decisions);
    while !trainer.finished() {
        let cycle = Instant::now();
        let update = trainer.state.updates;
        let mut policy = trainer.policy_file(dpl_name.clone())?;
        policy.reward = Some(sim.reward);
        policy.save(&policy_path)?;
        // The teacher's shield stands in front of the rollouts only, not in the policy file;
        // after the handover the odd-numbered workers drive with the head alone.
        let mut shielded = policy.clone();
        shielded.net.config.shield |= options.shield_teacher;
        let handed_over =
            trainer.state.decisions as f64 >= options.shield_handover * trainer.config().total_decisions as f64;
        let head_drives = |k: u32| options.shield_teacher && options.shield_handover < 1.0 && handed_over && k % 2 == 1;
        let quota = trainer.config().rollout_decisions().div_ceil(options.workers as usize);
        // Each episode has at least one decision, so a worker runs at most `quota` episodes.
        anyhow::ensure!(
            (quota as u64) <= MAX_EPISODES_PER_UPDATE && update < MAX_TRAINING_UPDATES,
            "rollout_decisions per worker ({quota}) must be at most {MAX_EPISODES_PER_UPDATE}, and a run at most \
             {MAX_TRAINING_UPDATES} updates, for every episode seed of the run to be its own"
        );
        let epsilon = trainer.epsilon().unwrap_or(0.0);
        let dirs: Vec<PathBuf> =
            (0..options.workers).map(|k| options.out.join("bags").join(format!("u{update:05}_w{k}"))).collect();
        for d in &dirs {
            if d.exists() {
                std::fs::remove_dir_all(d)?; // a resumed run redoes the interrupted rollout
            }
        }
        let splits: Vec<anyhow::Result<(TimeSplit, RolloutWork)>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..options.workers)
                .map(|k| {
                    let policy = if head_drives(k) { &policy } else { &shielded };
                    let (sim, dpl, dir) = (&sim, dpls[k as usize].as_ref(), &dirs[k as usize]);
                    s.spawn(move || {
                        let refresh = options.latent_refresh;
                        let shield = options.shield_settings;
                        collect(
                            sim,
                            policy,
                            dpl,
                            selection,
                            epsilon,
                            options.seed,
                            k,
                            update,
                            quota,
                            refresh,
                            shield,
                            dir,
                        )
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a rollout worker panicked"))))
                .collect()
        });
        let mut split = TimeSplit::default();
        for s in splits {
            let (s, w) = s?;
            work.substeps += w.substeps;
            work.windows_encoded += w.windows_encoded;
            split.rollout += s.rollout;
            split.dpl += s.dpl;
            split.bag_write += s.bag_write;
        }
        let t = Instant::now();
        let mut episodes = Vec::new();
        for d in &dirs {
            let got =
                socialdrive_trainer::read_bag(d, &transitions).with_context(|| format!("reading {}", d.display()))?;
            episodes.extend(got.episodes);
        }
        split.bag_read = t.elapsed().as_secs_f64();
        let stats = RolloutStats::of(&episodes);
        let t = Instant::now();
        let metrics = trainer.update(&episodes)?;
        split.update = t.elapsed().as_secs_f64();
        // Weights, then the metrics row, then the state: a run killed between any two redoes
        // this update on --resume (the state is the last thing written), and the row a
        // killed run wrote for it is dropped then (see `CsvLog::open`).
        let mut trained = trainer.policy_file(dpl_name.clone())?;
        trained.reward = Some(sim.reward);
        trained.save(&policy_path)?;
        split.wall = cycle.elapsed().as_secs_f64();
        for (k, v) in [
            (&mut total.rollout, split.rollout),
            (&mut total.dpl, split.dpl),
            (&mut total.bag_write, split.bag_write),
            (&mut total.bag_read, split.bag_read),
            (&mut total.update, split.update),
            (&mut total.wall, split.wall),
        ] {
            *k += v;
        }
        let row = Row {
            update: trainer.state.updates,
            policy_version: trainer.version(),
            decisions_total: trainer.state.decisions,
            decisions_per_s: metrics.decisions as f64 / split.wall.max(1e-9),
            rollout: stats.clone(),
            metrics,
            t_rollout: split.rollout,
            t_dpl: split.dpl,
            t_bag_write: split.bag_write,
            t_bag_read: split.bag_read,
            t_update: split.update,
        };
        let value = serde_json::to_value(&row)?;
        csv.append(&value)?;
        trainer.state.save(&state_path)?;
        rows.push(value);
        crate::train_plot::plot_curves(&rows, &options.out.join("curves.png"))?;
        prune_bags(&options.out.join("bags"), options.keep_bags, trainer.state.updates)?;
        bar.set_position(trainer.state.decisions.min(budget));
        bar.set_message(format!("R {:.2}  success {:.0} %", stats.return_global, 100.0 * stats.success_rate));
        on_update(&row);
        last = Some(stats);
    }
    bar.finish_and_clear();
    let report = TrainReport {
        updates: trainer.state.updates,
        decisions: trainer.state.decisions,
        wall_s: run_start.elapsed().as_secs_f64(),
        time: total,
        work,
        final_version: trainer.version(),
        last,
        machine: Machine::here(),
    };
    // Beside the weights: how long this sitting took, and where (a resumed run: its last part).
    std::fs::write(options.out.join(REPORT_FILE), serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", options.out.join(REPORT_FILE).display()))?;
    Ok(report)
}

/// Where a run ran: enough to compare wall times.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// Logical CPUs the process could use [-].
    pub cpus: usize,
    /// `/proc/cpuinfo`'s model name (Linux), else empty.
    pub cpu_model: String,
    pub os: String,
    /// The project version that trained.
    pub socialdrive_version: String,
}

impl Machine {
    pub fn here() -> Self {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_owned())
            })
            .unwrap_or_default();
        Machine {
            cpus: std::thread::available_parallelism().map_or(1, usize::from),
            cpu_model,
            os: std::env::consts::OS.to_owned(),
            socialdrive_version: env!("CARGO_PKG_VERSION").to_owned(),
        }
    }
}

/// Deletes the bag folders of updates older than the last `keep`.
fn prune_bags(dir: &Path, keep: usize, updates: u64) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(u) = name.strip_prefix('u').and_then(|s| s.split('_').next()).and_then(|s| s.parse::<u64>().ok())
            && u + (keep as u64) < updates
        {
            std::fs::remove_dir_all(entry.path())?;
        }
    }
    Ok(())
}

/// `metrics.csv`, appended one row per update (a resumed run keeps the rows already written,
/// byte for byte).
struct CsvLog {
    file: std::fs::File,
    columns: Option<Vec<String>>,
}

impl CsvLog {
    /// A new log, or with `resume_after: Some(n)` the existing one cut to the rows of updates
    /// 1..=n: a run killed after writing a row but before its state redoes that update, and a
    /// row cut short by the kill is no row.
    fn open(path: &Path, resume_after: Option<u64>) -> anyhow::Result<Self> {
        let existing = resume_after.and_then(|_| std::fs::read_to_string(path).ok());
        let header = existing.as_deref().and_then(|t| t.lines().next()).filter(|h| !h.is_empty());
        let columns: Option<Vec<String>> = header.map(|h| h.split(',').map(str::to_owned).collect());
        if let (Some(text), Some(cols), Some(keep)) = (&existing, &columns, resume_after) {
            let update = cols.iter().position(|c| c == "update");
            let mut kept = format!("{}\n", cols.join(","));
            for line in text.split_inclusive('\n').skip(1) {
                let fields: Vec<&str> = line.trim_end_matches('\n').split(',').collect();
                let complete = line.ends_with('\n') && fields.len() == cols.len();
                let n = update.and_then(|i| fields.get(i)).and_then(|f| f.parse::<u64>().ok());
                if complete && n.is_some_and(|n| n <= keep) {
                    kept.push_str(line);
                }
            }
            if kept != *text {
                tracing::info!(file = %path.display(), "metrics rows after the saved state dropped: those updates run again");
                let tmp = path.with_extension("csv.tmp");
                std::fs::write(&tmp, &kept).with_context(|| format!("writing {}", tmp.display()))?;
                std::fs::rename(&tmp, path).with_context(|| format!("replacing {}", path.display()))?;
            }
        }
        let resume = resume_after.is_some();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(resume)
            .write(true)
            .truncate(!resume)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(CsvLog { file, columns })
    }

    fn append(&mut self, row: &serde_json::Value) -> anyhow::Result<()> {
        use std::io::Write as _;
        let object = row.as_object().ok_or_else(|| anyhow::anyhow!("a metrics row is not an object"))?;
        if self.columns.is_none() {
            let cols: Vec<String> = object.keys().cloned().collect();
            writeln!(self.file, "{}", cols.join(","))?;
            self.columns = Some(cols);
        }
        let cols = self.columns.as_ref().expect("set above");
        let line: Vec<String> = cols
            .iter()
            .map(|c| match object.get(c) {
                Some(serde_json::Value::Null) | None => String::new(),
                Some(v) => v.to_string(),
            })
            .collect();
        writeln!(self.file, "{}", line.join(","))?;
        self.file.flush()?;
        Ok(())
    }
}

/// Rows of an existing `metrics.csv` (for a resumed run), as JSON values.
pub fn read_rows(path: &Path) -> Vec<serde_json::Value> {
    let Ok(text) = std::fs::read_to_string(path) else { return Vec::new() };
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return Vec::new() };
    let cols: Vec<&str> = header.split(',').collect();
    lines
        .map(|l| {
            let mut o = serde_json::Map::new();
            for (c, v) in cols.iter().zip(l.split(',')) {
                let value = if v.is_empty() {
                    serde_json::Value::Null
                } else {
                    serde_json::from_str(v).unwrap_or(serde_json::Value::Null)
                };
                o.insert((*c).to_owned(), value);
            }
            serde_json::Value::Object(o)
        })
        .collect()
}

#[cfg(test)]
mod csv_tests {
    use super::CsvLog;

    #[test]
    fn a_resumed_log_keeps_exactly_the_rows_up_to_the_saved_state() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        // Rows of updates 1–3, then a row cut short by a kill.
        std::fs::write(&path, "a,update\n0.5,1\n0.25,2\n0.125,3\n0.0625,").unwrap();
        let mut log = CsvLog::open(&path, Some(2)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,update\n0.5,1\n0.25,2\n", "rows 3 and the cut one go");
        log.append(&serde_json::json!({"a": 1.0, "update": 3})).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,update\n0.5,1\n0.25,2\n1.0,3\n");
        // Nothing to cut: the file stays as it is; a fresh log starts empty.
        CsvLog::open(&path, Some(3)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,update\n0.5,1\n0.25,2\n1.0,3\n");
        CsvLog::open(&path, None).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "");
    }
}

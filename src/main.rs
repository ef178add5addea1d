use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use socialdrive::params_args::ParamsArgs;
use socialdrive::policy_spec::PolicySpec;
use socialdrive::{animate, bench, render, run};
use socialdrive_sim::SimConfig;
use std::io::Write;

/// Socially responsive autonomous driving at an unsignalized intersection.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run episodes of the AV among human drivers and print each outcome.
    Run {
        /// `rule` (the rule-based AV), `advisor` (SPEED_UP unless the rule-based planner brakes) or learned policy weights.
        #[arg(long, default_value = socialdrive::policy_spec::SHIPPED_POLICY)]
        policy: String,
        /// DPL weights for a policy with latent priors (default: those its file names, else
        /// models/dpl/dpl.safetensors).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Number of episodes; episode k uses seed `seed + k`.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// First seed (overrides the `seed` parameter).
        #[arg(long)]
        seed: Option<u64>,
        /// Print JSON lines instead of text.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Measure a policy on unseen seeds: returns with 95 % intervals, success / collision /
    /// time-out rates, travel time, speeds, post-encroachment times.
    Eval {
        /// `rule` (the rule-based AV), `advisor` (SPEED_UP unless the rule-based planner brakes) or learned policy weights.
        #[arg(long, default_value = "rule")]
        policy: String,
        /// DPL weights for a policy with latent priors (default: those its file names, else
        /// models/dpl/dpl.safetensors).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Number of episodes; episode k uses seed `seed + k`.
        #[arg(long, default_value_t = 100)]
        episodes: u32,
        /// First seed; the default is the start of the evaluation range, which training never
        /// draws from (2^40).
        #[arg(long, default_value_t = socialdrive_planner::eval::EVAL_SEED_START)]
        seed: u64,
        /// Print one JSON object (summary and episodes) instead of text.
        #[arg(long)]
        json: bool,
        /// Print only the summary.
        #[arg(long)]
        quiet: bool,
        /// Run the episodes over DDS (simulator, DPL node, planner and recorder in a loopback
        /// namespace, as `launch`) and measure the recording.
        #[arg(long)]
        over_dds: bool,
        /// With --over-dds: keep the recording here (default: a temporary folder).
        #[arg(long, requires = "over_dds")]
        record: Option<std::path::PathBuf>,
        /// Also evaluate with actions sampled from the policy (as in training), beside the
        /// greedy evaluation, on the same seeds; sampler seeded by `--sample-seed`.
        #[arg(long, conflicts_with = "over_dds")]
        sample: bool,
        /// Seed of the sampled evaluation's action sampler.
        #[arg(long, default_value_t = 0, requires = "sample")]
        sample_seed: u64,
        /// Put the shield in front of the policy (a policy trained behind it has it already):
        /// actions that would meet an HV in a conflict zone are closed; the summary counts the
        /// decisions it narrowed.
        #[arg(long)]
        shield: bool,
        /// Drive a policy trained behind the shield without it (the control for a shield
        /// head: what the actor alone does).
        #[arg(long, conflicts_with = "shield")]
        no_shield: bool,
        /// For a policy with a shield head (`train --shield-teacher`): the odds of being open
        /// below which the head closes an action (default: the policy file's, 0.5 unless set).
        #[arg(long)]
        learned_shield_open: Option<f64>,
        /// Windows messages per DPL encoding (1..=10), as the DPL node's
        /// `node.refresh_decisions`: in between, each HV keeps its last latent.
        #[arg(long, default_value_t = 1, conflicts_with = "over_dds")]
        latent_refresh: u32,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Simulator, DPL and planner in lockstep, in-process, written to a bag with the topics a
    /// `launch` recording has.
    Rollout {
        /// `rule` (the rule-based AV), `advisor` (SPEED_UP unless the rule-based planner brakes) or learned policy weights.
        #[arg(long, default_value = "rule")]
        policy: String,
        /// DPL weights for a policy with latent priors.
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Sample the learned policy's actions (seeded by --sample-seed) instead of taking the
        /// most probable one.
        #[arg(long)]
        sample: bool,
        /// Seed of the action sampler.
        #[arg(long, default_value_t = 0)]
        sample_seed: u64,
        /// Number of episodes; episode k uses seed `seed + k`.
        #[arg(long, default_value_t = 1)]
        episodes: u32,
        /// First seed (overrides the `seed` parameter).
        #[arg(long)]
        seed: Option<u64>,
        /// Bag directory to create.
        #[arg(long, short = 'o')]
        out: std::path::PathBuf,
        /// Chunk compression.
        #[arg(long, value_enum, default_value = "zstd")]
        compression: CompressionArg,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Simulator, planner (and DPL node for a policy with latents) as ROS 2 nodes
    /// (synchronous mode), recording every topic, printing each episode.
    Launch {
        /// `rule` (the rule-based AV), `advisor` (SPEED_UP unless the rule-based planner brakes) or learned policy weights.
        #[arg(long, default_value = socialdrive::policy_spec::SHIPPED_POLICY)]
        policy: String,
        /// DPL weights for a policy with latent priors (default: those its file names, else
        /// models/dpl/dpl.safetensors).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Number of episodes.
        #[arg(long, default_value_t = 3)]
        episodes: u32,
        /// First seed (overrides the `seed` parameter).
        #[arg(long)]
        seed: Option<u64>,
        /// Run here instead of in a fresh loopback-only network namespace.
        #[arg(long)]
        no_netns: bool,
        /// Print JSON lines instead of text.
        #[arg(long)]
        json: bool,
        /// Record the topics into this bag directory (default: a new one under bags/runs/).
        #[arg(long, value_name = "DIR")]
        record: Option<std::path::PathBuf>,
        /// Record nothing.
        #[arg(long, conflicts_with = "record")]
        no_record: bool,
        /// Simulated seconds per wall-clock second (0: as fast as possible); sets the
        /// simulator's `node.real_time_factor`.
        #[arg(long, default_value_t = 1.0)]
        real_time_factor: f64,
        /// `--ros-args ...` for both nodes.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        ros_args: Vec<String>,
    },
    /// The simulator as a ROS 2 node: `socialdrive simulator --ros-args -p ...`.
    Simulator {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// The trainer as a ROS 2 node: trains on each finished bag in a folder, writes weights
    /// planners hot-reload: `socialdrive trainer --ros-args -p node.bag_dir:=DIR ...`.
    Trainer {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// The rule-based planner as a ROS 2 node: `socialdrive planner --ros-args ...`.
    Planner {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Score fixed policies (always slow-down / cruise / speed-up), the rule-based AV, the
    /// advisor and any given weights under the reward, at every φ of the sweep, on the same
    /// seeds; checks that the rule-based AV out-earns always-SPEED_UP at every φ ≤ π/4.
    RewardAudit {
        /// More policies to score (weights files), besides the built-in ones.
        #[arg(long)]
        policy: Vec<String>,
        /// DPL weights for policies with latent priors (default: those each file names).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Episodes per policy; episode k uses seed `seed + k`.
        #[arg(long, default_value_t = 500)]
        episodes: u32,
        /// First seed: the validation block (2^41), on which reward choices are made.
        #[arg(long, default_value_t = socialdrive_planner::eval::VALIDATION_SEED_START)]
        seed: u64,
        /// Print the audit as JSON.
        #[arg(long)]
        json: bool,
        /// Exit with status 1 when the check fails.
        #[arg(long)]
        check: bool,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Does the policy respond to the HVs' style? Who goes first by style against the
    /// rule-based AV on the same seeds, and P(SPEED_UP) when an HV in conflict gets each
    /// style's mean latent in place of its own.
    Probe {
        /// Learned policy weights.
        #[arg(long)]
        policy: String,
        /// DPL weights for a policy with latent priors (default: those its file names).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Episodes; episode k uses seed `seed + k`.
        #[arg(long, default_value_t = 300)]
        episodes: u32,
        /// First seed (default: the validation block, 2^41).
        #[arg(long, default_value_t = socialdrive_planner::eval::VALIDATION_SEED_START)]
        seed: u64,
        /// An HV is in conflict when it and the AV both reach the crossing within this [s].
        #[arg(long, default_value_t = 4.0)]
        conflict_time: f64,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Draw an episode top-down: a panel per time to a PNG, or with `--gif` an animation.
    /// The episode is the rule-based AV's on `--seed`, or the one recorded in `--bag`.
    Render {
        /// Episode seed (the rule-based AV).
        #[arg(long, default_value_t = 0, conflicts_with = "bag")]
        seed: u64,
        /// Draw the episode of this bag (its /simulator/vehicle_states, styles from
        /// /simulator/ground_truth; times from its first states) instead of simulating one.
        #[arg(long)]
        bag: Option<std::path::PathBuf>,
        /// Times to draw [s], comma-separated (PNG).
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 3.0, 6.0, 9.0, 12.0, 15.0])]
        times: Vec<f64>,
        /// Panels per row (PNG).
        #[arg(long, default_value_t = 3)]
        columns: usize,
        /// Write an animated GIF, one frame every `--frame-period`, in real time.
        #[arg(long)]
        gif: bool,
        /// Simulated time between GIF frames [s]; a multiple of 0.01 s.
        #[arg(long, default_value_t = 0.2)]
        frame_period: f64,
        /// Output file [default: episode.png, or episode.gif with --gif].
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Print a node's parameters (defaults merged with any files and overrides) as a params file.
    Params {
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Record topics into a bag, like `ros2 bag record` (`socialdrive record --help`).
    #[command(disable_help_flag = true)]
    Record {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Play a bag back onto the topics, publishing /clock, like `ros2 bag play` (`socialdrive play --help`).
    #[command(disable_help_flag = true)]
    Play {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Driving prior learning: data, training, evaluation, the DPL node.
    Dpl {
        #[command(subcommand)]
        what: DplCommand,
    },
    /// Train a policy: rollouts to bags, updates from the bags, new weights, again.
    Train {
        /// The algorithm: pa-ppo (the paper's), ppo (MLP, no priors), a2c, dqn.
        #[arg(long, value_enum, default_value = "pa-ppo")]
        algo: socialdrive::train::Algo,
        /// Coordination tendency φ [rad] (default: the trainer config's, π/12).
        #[arg(long)]
        phi: Option<f64>,
        /// Train without DPL latents (the ablation).
        #[arg(long, conflicts_with = "priors")]
        no_priors: bool,
        /// The rule-based advisor's part: none (the paper's inputs only, the default), input
        /// (its advice as three more inputs) or imitation (input, plus PPO's term pulling the
        /// policy towards its action early in training: the shipped policy's recipe).
        #[arg(long, value_enum, default_value = "none")]
        advisor: socialdrive::train::AdvisorMode,
        /// The same as `--advisor none` (kept for older scripts).
        #[arg(long, conflicts_with = "advisor")]
        no_advisor: bool,
        /// The untrained policy's CRUISE logit (others 0): start by keeping the set speed.
        #[arg(long, default_value_t = 0.0)]
        initial_cruise_logit: f32,
        /// Each HV row also carries its constant-velocity closest approach to the AV (time and
        /// distance), computed from the observed states.
        #[arg(long)]
        interaction_features: bool,
        /// Each HV row also carries where its possible path meets the AV's route (distances
        /// and times of both to that conflict zone, its apparent commitment), from the map.
        #[arg(long)]
        conflict_features: bool,
        /// Train behind the shield: actions that would meet an HV in a conflict zone are closed
        /// (probability 0), in the rollouts and wherever the policy drives later.
        #[arg(long)]
        shield: bool,
        /// Train behind the shield and drive without it: the rollouts are shielded, and a head
        /// of the network learns the shield's closures (`ppo.shield_coef`) to close what it
        /// predicts the shield would. PPO and A2C.
        #[arg(long, conflicts_with = "shield")]
        shield_teacher: bool,
        /// With --shield-teacher: the share of the budget after which every second worker
        /// drives with the shield head alone (DAgger), the head still learning the shield's
        /// choice on the states reached; 1: never.
        #[arg(long, default_value_t = 1.0, requires = "shield_teacher")]
        shield_handover: f64,
        /// The shield's time from an action to the braking the next decisions can ask for
        /// (default: the planner's, 0.6) [s]; longer widens the band of decisions it closes.
        #[arg(long)]
        shield_reaction: Option<f64>,
        /// Per-HV priors instead of the algorithm's: none, latent, features, latent+features.
        #[arg(long)]
        priors: Option<String>,
        /// Decision budget (default: the trainer config's, 10^5).
        #[arg(long)]
        steps: Option<u64>,
        /// Rollout workers (threads, each its own seed stream).
        #[arg(long, default_value_t = 2)]
        workers: u32,
        /// Seed of the run (initial weights, rollouts, minibatches).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (weights, state, metrics, curves, bags).
        #[arg(long, short = 'o')]
        out: std::path::PathBuf,
        /// Continue the run in --out where it stopped.
        #[arg(long)]
        resume: bool,
        /// DPL weights the latents come from.
        #[arg(long, default_value = socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)]
        dpl_weights: std::path::PathBuf,
        /// Keep the bags of this many most recent updates (older ones are deleted).
        #[arg(long, default_value_t = 2)]
        keep_bags: usize,
        /// Windows messages per DPL encoding in the rollouts (1..=10), as the DPL node's
        /// `node.refresh_decisions`: in between, each HV keeps its last latent.
        #[arg(long, default_value_t = socialdrive::train::TRAINING_LATENT_REFRESH)]
        latent_refresh: u32,
        /// Trainer params file (default: built-in defaults, as config/trainer.yaml).
        #[arg(long = "trainer-params", value_name = "FILE")]
        trainer_params: Vec<std::path::PathBuf>,
        /// Override one trainer parameter, e.g. `-t ppo.epochs:=4`.
        #[arg(short = 't', long = "trainer-param", value_name = "NAME:=VALUE")]
        trainer_overrides: Vec<String>,
        /// Print each update's metrics as JSON lines.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Policy weights: create an untrained one, or show what a file holds.
    Policy {
        #[command(subcommand)]
        what: PolicyCommand,
    },
    /// Remake each golden bag's scenario from what the bag says made it (seed, parameters,
    /// policy), run it with the given planner and compare with the bag topic by topic and
    /// episode by episode; exits 1 on a regression.
    Regress {
        /// Golden bag directories (written by `rollout` or `launch`).
        #[arg(required = true)]
        golden: Vec<std::path::PathBuf>,
        /// `rule`, `advisor` or learned policy weights (default: the policy each bag names).
        #[arg(long)]
        policy: Option<String>,
        /// DPL weights for a policy with latent priors (default: those each bag names).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// Tolerance of numeric fields, in the field's unit: `ABS` for every field or
        /// `FIELD=ABS` (field name `x`, path `vehicles[].x`, or `TOPIC:PATH`); repeatable;
        /// default exact.
        #[arg(long, value_name = "[FIELD=]ABS")]
        tolerance: Vec<String>,
        /// Print one JSON object instead of the tables.
        #[arg(long)]
        json: bool,
        /// Also write the results as JUnit XML to FILE.
        #[arg(long, value_name = "FILE")]
        junit: Option<std::path::PathBuf>,
        /// Re-record the golden bags with the given planner (after an intended change), printing
        /// what changed; exits 0.
        #[arg(long)]
        update: bool,
    },
    /// Log replay: the HVs follow the states recorded in a bag (non-reactive), the AV is driven
    /// by the planner from the recorded start; prints the evaluation metrics of `eval`, and the
    /// AV's collisions with log-replayed HVs (which could not react) separately.
    Replay {
        /// A bag with `socialdrive_msgs/msg/VehicleStateArray` on /simulator/vehicle_states.
        bag: std::path::PathBuf,
        /// `rule` (the rule-based AV), `advisor` or learned policy weights.
        #[arg(long, default_value = "rule")]
        policy: String,
        /// DPL weights for a policy with latent priors (default: those its file names, else
        /// models/dpl/dpl.safetensors).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// How the HVs move: `log` (as recorded, non-reactive) or `reactive` (as recorded at the
        /// episode's start, then driven by their models).
        #[arg(long, value_enum, default_value = "log")]
        hv: HvMode,
        /// Write the replayed run to this bag directory.
        #[arg(long, value_name = "DIR")]
        record: Option<std::path::PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Parameters for a bag that does not record its own (this suite's bags do).
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Score a planner closed-loop on each bag's episodes (scenarios), the way nuPlan scores
    /// planners: at-fault collisions, time to collision, progress against the logged AV,
    /// comfort, arrival, returns, one score per scenario and their mean (README, "Scoring a
    /// planner"); with `--against`, paired differences and exit 1 when the mean score falls by
    /// more than `--max-drop`.
    Score {
        /// Bags with `socialdrive_msgs/msg/VehicleStateArray` on /simulator/vehicle_states.
        #[arg(required = true)]
        bags: Vec<std::path::PathBuf>,
        /// `rule`, `advisor`, `slow-down` / `cruise` / `speed-up` or learned policy weights.
        #[arg(long)]
        policy: String,
        /// The baseline to compare with, scored on the same scenarios (same forms as --policy).
        #[arg(long, value_name = "POLICY")]
        against: Option<String>,
        /// DPL weights for a policy with latent priors (default: those its file names, else
        /// models/dpl/dpl.safetensors).
        #[arg(long)]
        dpl_weights: Option<std::path::PathBuf>,
        /// How the HVs move: `log` (as recorded, non-reactive) or `reactive` (as recorded at the
        /// episode's start, then driven by their models).
        #[arg(long, value_enum, default_value = "log")]
        hv: HvMode,
        /// With --against: exit 1 when the mean score falls by more than this (scores are in
        /// [0, 1]).
        #[arg(long, default_value_t = socialdrive::score::report::DEFAULT_MAX_DROP)]
        max_drop: f64,
        /// Log replay: an HV further than this from where the log has it flags its scenario [m].
        #[arg(long, default_value_t = socialdrive::score::ScoreConfig::default().divergence_tolerance)]
        divergence_tolerance: f64,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Also write JUnit XML to FILE, one test case per scenario.
        #[arg(long, value_name = "FILE")]
        junit: Option<std::path::PathBuf>,
        /// Parameters for a bag that does not record its own (this suite's bags do).
        #[command(flatten)]
        params: ParamsArgs,
    },
    /// Inspect and repair bags (rosbag2 MCAP).
    Bag {
        #[command(subcommand)]
        what: BagCommand,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// DDS Security keystores and enclaves, laid out as sros2 lays them out (run the nodes
    /// with ROS_SECURITY_ENABLE=true, ROS_SECURITY_KEYSTORE=DIR and `--ros-args --enclave`).
    Security {
        #[command(subcommand)]
        what: SecurityCommand,
    },
    /// The paper's experiments over training seeds (resumable).
    Experiment {
        #[command(subcommand)]
        what: ExperimentCommand,
    },
    /// Figures and a Markdown report from an experiment's folder.
    Report {
        /// The experiment's output folder (`experiment paper --out`).
        dir: std::path::PathBuf,
        /// Where the report (report.md and the PNG figures) goes.
        #[arg(long)]
        out: std::path::PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum ExperimentCommand {
    /// The DPL ablation, the algorithms and the φ sweep, each over `--seeds` training seeds,
    /// every trained policy then evaluated on unseen seeds. Continues a stopped run in `--out`.
    Paper {
        /// Training seeds per variant (the report's intervals are over them).
        #[arg(long, default_value_t = 5)]
        seeds: u32,
        /// The reduced preset (2 seeds, 2,048 decisions per run, 20 evaluation episodes):
        /// minutes, for CI; its numbers mean nothing.
        #[arg(long)]
        quick: bool,
        /// Only these variants (repeat; names as `report` prints them).
        #[arg(long)]
        only: Vec<String>,
        /// Output folder (one subfolder per run; re-running continues).
        #[arg(short, long)]
        out: std::path::PathBuf,
        /// DPL weights the latents come from.
        #[arg(long, default_value = socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)]
        dpl_weights: std::path::PathBuf,
        #[command(flatten)]
        params: ParamsArgs,
    },
}

#[derive(Debug, Subcommand)]
enum DplCommand {
    /// Simulate HV-only episodes and write every HV's trajectory windows with ground truth as an MCAP bag.
    Data(socialdrive_dpl::DataArgs),
    /// Train the GRU-VAE (early stopping, checkpoints, loss curve).
    Train(socialdrive_dpl::TrainArgs),
    /// Measure the latents on the test split against a hand-made-feature baseline.
    Eval(socialdrive_dpl::EvalArgs),
    /// The DPL node: latents for every HV trajectory message, `socialdrive dpl node --ros-args ...`.
    Node {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

#[derive(Debug, Subcommand)]
enum PolicyCommand {
    /// Write freshly initialised (untrained) policy weights, version 0.
    Init {
        /// Network: attention or mlp.
        #[arg(long, default_value = "attention")]
        kind: String,
        /// Per-HV priors: none, latent, features or latent+features.
        #[arg(long, default_value = "latent")]
        priors: String,
        /// Initialisation seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// DPL weights whose latent size the policy reads (recorded in the file).
        #[arg(long, default_value = socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)]
        dpl_weights: std::path::PathBuf,
        /// Output weights file.
        #[arg(long, short = 'o')]
        out: std::path::PathBuf,
    },
    /// The network, priors, version and parameter count of a weights file.
    Info { weights: std::path::PathBuf },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum HvMode {
    /// The HVs follow the log and never react to the AV.
    Log,
    /// The HVs are handed back to their driver models from the recorded state.
    Reactive,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CompressionArg {
    Zstd,
    None,
}

#[derive(Debug, Subcommand)]
enum BagCommand {
    /// Summary of a bag, like `ros2 bag info`: files, duration, topics with types and counts.
    /// Every chunk's CRC is checked. On a damaged bag (cut short, a chunk that fails its CRC)
    /// it says so, where (the chunk and its byte offset), and how many messages are readable,
    /// and exits 3 (`bag recover` copies those messages to a clean bag).
    Info {
        /// A bag directory (with metadata.yaml) or a bare .mcap file.
        bag: std::path::PathBuf,
        /// Skip the chunk CRC check (faster on a large bag: no chunk is decompressed); a file
        /// with an intact summary is then summarised from it alone, damaged chunks unseen.
        #[arg(long)]
        no_verify: bool,
    },
    /// Compare two bags topic by topic: counts, the first differing message (stamp, field,
    /// both values) and the largest deviation per numeric field; exits 1 when they differ.
    Diff {
        /// The first bag (directory or .mcap).
        a: std::path::PathBuf,
        /// The second bag.
        b: std::path::PathBuf,
        /// Only these topics (comma-separated; default: every topic of either bag).
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Tolerance of numeric fields: `ABS` or `FIELD=ABS` (repeatable; default exact).
        #[arg(long, value_name = "[FIELD=]ABS")]
        tolerance: Vec<String>,
        /// Drop a message equal to the one before it on its topic (synchronous-mode
        /// recordings re-publish while waiting).
        #[arg(long)]
        drop_repeats: bool,
        /// Compare log times too (field `<log_time>`, ns).
        #[arg(long)]
        log_times: bool,
        /// Let header stamps (`header.stamp.sec`, `.nanosec`) be a topic's largest deviation;
        /// by default they are left out of it (still compared).
        #[arg(long)]
        include_stamps: bool,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Write a clean bag holding every intact message of a damaged one (cut or corrupted),
    /// the complete messages of a chunk cut short included; prints the damage found. Exits 3
    /// when no message could be salvaged (the bag written is then empty).
    Recover {
        /// The damaged bag (directory or .mcap).
        damaged: std::path::PathBuf,
        /// Directory for the recovered bag (must not exist or be empty).
        out: std::path::PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum SecurityCommand {
    /// A new keystore: one CA (identity and permissions, EC P-256) and the signed governance
    /// (authenticated participants only; discovery and every topic encrypted).
    CreateKeystore {
        /// The keystore directory (created; refused if it holds a keystore already).
        dir: std::path::PathBuf,
    },
    /// An enclave of a keystore: key, certificate `CN=<name>` and signed permissions (publish
    /// and subscribe on every topic unless denied below).
    CreateEnclave {
        /// The keystore directory.
        dir: std::path::PathBuf,
        /// The enclave, an absolute path: `/socialdrive/planner`.
        name: String,
        /// A DDS topic (ROS name with `rt/` in front, e.g. `rt/planner/control`, or a glob)
        /// the enclave may not publish on; repeatable.
        #[arg(long, value_name = "DDS_TOPIC")]
        deny_publish: Vec<String>,
        /// A DDS topic the enclave may not subscribe to; repeatable.
        #[arg(long, value_name = "DDS_TOPIC")]
        deny_subscribe: Vec<String>,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// What rollout bags cost to write, keep and read back, per zstd level and chunk size:
    /// the same training rollout's messages written with each, read back by the trainer.
    Bags {
        /// Episodes of the rollout (the shipped policy's).
        #[arg(long, default_value_t = 12)]
        episodes: u32,
        /// Writes and reads per setting (the median is reported).
        #[arg(long, default_value_t = 7)]
        repeats: usize,
        /// Learned policy weights the rollout drives with and the bags are read back for.
        #[arg(long, default_value = socialdrive::policy_spec::SHIPPED_POLICY)]
        policy: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Simulator throughput in policy steps per second, one thread, random AV actions.
    Sim {
        /// Policy steps per run.
        #[arg(long, default_value_t = 20_000)]
        steps: u64,
        /// Runs per density (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// DPL encoder inference and training step, one thread (set RAYON_NUM_THREADS=1 to pin it).
    Dpl(socialdrive_dpl::BenchArgs),
    /// One decision of the learned planner with 15 observed vehicles: policy forward, and DPL
    /// encoding plus policy (set RAYON_NUM_THREADS=1 to pin one thread).
    Planner {
        /// Decisions timed per measurement.
        #[arg(long, default_value_t = 2000)]
        iterations: usize,
        /// DPL weights.
        #[arg(long, default_value = socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)]
        dpl_weights: std::path::PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// A full PA-PPO training run (rollouts, DPL inference, bag I/O, updates) into a temporary
    /// folder, with the wall-time split, each part's floor on this machine, and the machine
    /// (goal: 10^6 decisions in ≤ 6 minutes on 2 cores).
    Train {
        /// Decisions to train on.
        #[arg(long, alias = "steps", default_value_t = 100_000)]
        decisions: u64,
        /// Rollout workers.
        #[arg(long, default_value_t = 2)]
        workers: u32,
        /// DPL weights.
        #[arg(long, default_value = socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)]
        dpl_weights: std::path::PathBuf,
        /// Windows messages per DPL encoding (as `train --latent-refresh`).
        #[arg(long, default_value_t = socialdrive::train::TRAINING_LATENT_REFRESH)]
        latent_refresh: u32,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Synchronous simulator ⇄ planner step round trip over DDS on loopback.
    Dds {
        /// Sub-steps measured.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Run here instead of in a fresh loopback-only network namespace.
        #[arg(long)]
        no_netns: bool,
        /// Both nodes secured with DDS Security (a keystore made for the run).
        #[arg(long)]
        secured: bool,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

/// Exit status of `bag info` on a damaged bag (its readable part was summarised) and of `bag
/// recover` when it salvaged nothing; 2 stays the status of an error, 1 that of a difference
/// (`bag diff`, `regress`).
const BAG_DAMAGED: u8 = 3;

fn main() -> std::process::ExitCode {
    end_quietly_on_closed_pipes();
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            // Shown as a message, not a backtrace: these are the user's input errors.
            eprintln!("error: {}", error_chain(&e));
            std::process::ExitCode::from(2)
        }
    }
}

/// The error and its causes joined by `: `, leaving out a cause whose text the message before
/// it already quotes (error types that print their source as well as returning it).
fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !out.is_empty() && out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// A command whose output goes to a pipe that closes (`socialdrive bag info BAG | head`) ends
/// as coreutils do, by SIGPIPE and without a word, instead of panicking in `println!` (Rust
/// ignores SIGPIPE by default, so writes fail with EPIPE).
fn end_quietly_on_closed_pipes() {
    // SAFETY: called first thing in `main`, before any thread exists; restoring the default
    // disposition of a signal has no other effect on the process.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Moves this process into a loopback-only network namespace (re-running it there) unless it
/// is in one already or `no_netns`; returns the exit code to leave with when it did.
fn isolate(no_netns: bool) -> Result<Option<std::process::ExitCode>> {
    if no_netns || socialdrive_ros::netns::inside() {
        return Ok(None);
    }
    let status = socialdrive_ros::netns::rerun_self()?;
    // A child ended by a signal exits as a shell reports it: 128 + the signal.
    use std::os::unix::process::ExitStatusExt;
    let code = status.code().or_else(|| status.signal().map(|s| 128 + s)).unwrap_or(1);
    Ok(Some(std::process::ExitCode::from(code.clamp(0, 255) as u8)))
}

fn real_main() -> Result<std::process::ExitCode> {
    let cli = Cli::parse();
    // candle's matrix products use every core by default; the policy's and the DPL encoder's
    // small products run faster on one thread here (50 evaluation episodes: 11.6 s on one,
    // 24.5 s on two, this 2-core machine), and training parallelises over rollout workers.
    // RAYON_NUM_THREADS set by the user wins.
    if matches!(
        cli.command,
        Command::Run { .. }
            | Command::Eval { .. }
            | Command::RewardAudit { .. }
            | Command::Probe { .. }
            | Command::Train { .. }
            | Command::Rollout { .. }
            | Command::Launch { .. }
            | Command::Experiment { .. }
            | Command::Bench { what: BenchCommand::Planner { .. } | BenchCommand::Train { .. } }
    ) && std::env::var_os("RAYON_NUM_THREADS").is_none()
    {
        // SAFETY: no other thread exists yet (nothing has been spawned before this point).
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
    // Nodes set up their own logging from `--ros-args --log-level`.
    if !matches!(
        cli.command,
        Command::Simulator { .. }
            | Command::Planner { .. }
            | Command::Trainer { .. }
            | Command::Dpl { what: DplCommand::Node { .. } }
    ) {
        // Reloadable: the recorder's and the player's `log_level` parameter changes it.
        let filter = std::env::var("RUST_LOG").unwrap_or_else(|_| socialdrive_ros::launch::DEFAULT_LOG_FILTER.into());
        socialdrive_ros::logging::init(&filter);
    }
    match cli.command {
        Command::Simulator { args } => socialdrive_ros::run_simulator_node(&args)?,
        Command::Record { args } => socialdrive_ros::record_command(&args)?,
        Command::Play { args } => socialdrive_ros::play_command(&args)?,
        Command::Planner { args } => socialdrive_ros::run_planner_node(&args)?,
        Command::Trainer { args } => socialdrive_ros::run_trainer_node(&args)?,
        Command::Launch {
            policy,
            dpl_weights,
            episodes,
            seed,
            no_netns,
            json,
            record,
            no_record,
            real_time_factor,
            ros_args,
        } => {
            let (ros, rest) = socialdrive_ros::parse_ros_args(&ros_args)?;
            anyhow::ensure!(
                rest.is_empty(),
                "launch: unexpected argument `{}` (node settings go after --ros-args)",
                rest[0]
            );
            if let Some(code) = isolate(no_netns)? {
                return Ok(code);
            }
            let record =
                if no_record { None } else { Some(record.unwrap_or_else(socialdrive::launch::default_bag_dir)) };
            let sim_config: SimConfig = socialdrive_params::load(&ros.params_files, &ros.param_overrides, "/simulator")
                .map(|p: socialdrive_ros::params::ScenarioParams| p.0)?;
            let spec = PolicySpec::load(&policy, &sim_config)?;
            let dpl_weights = spec.dpl_weights_path(dpl_weights.as_deref());
            let report = socialdrive::launch::launch(&socialdrive::launch::LaunchOptions {
                episodes,
                seed,
                real_time_factor,
                record,
                ros,
                policy,
                dpl_weights,
                planner_overrides: Vec::new(),
            })?;
            if let Some(bag) = &report.bag {
                tracing::info!(bag = %bag.dir.display(), messages = bag.message_count, "recorded");
            }
            let report = report.sim;
            let mut out = std::io::stdout().lock();
            for r in &report.outcomes {
                let line = if json { serde_json::to_string(r)? } else { run::format_report(r) };
                writeln!(out, "{line}")?;
            }
            let summary = run::summarize(&report.outcomes);
            let line = if json { serde_json::to_string(&summary)? } else { run::format_summary(&summary) };
            writeln!(out, "{line}")?;
        }
        Command::Run { policy, dpl_weights, episodes, seed, json, params } => {
            let mut config: SimConfig = params.load("/simulator")?;
            if let Some(s) = seed {
                config.seed = s;
            }
            let spec = PolicySpec::load(&policy, &config)?;
            spec.apply_scoring_phi(&mut config, params.overrides.iter().any(|(k, _)| k == "reward.phi"));
            let dpl = spec.dpl(dpl_weights.as_deref())?;
            tracing::info!(episodes, seed = config.seed, policy = %spec.name(), "running");
            let bar = indicatif::ProgressBar::new(episodes as u64);
            let mut planner = spec.planner(&config, socialdrive_planner::LearnedConfig::default())?;
            // A learned policy is shown beside the rule-based AV on the same seeds.
            let baseline = if matches!(spec, PolicySpec::Rule) {
                None
            } else {
                let mut rule = socialdrive_planner::lockstep::AvPlanner::rule(
                    &config,
                    socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND,
                );
                let r = socialdrive_planner::lockstep::run_pipeline(
                    config.clone(),
                    episodes as u32,
                    &mut rule,
                    None,
                    |_| {},
                )?;
                Some(run::summarize(&r))
            };
            let reports = socialdrive_planner::lockstep::run_pipeline(
                config,
                episodes as u32,
                &mut planner,
                dpl.as_ref(),
                |m| {
                    if let socialdrive_planner::lockstep::PipelineMessage::Step(s) = &m
                        && s.done
                    {
                        bar.inc(1);
                    }
                },
            )?;
            bar.finish_and_clear();
            let mut out = std::io::stdout().lock();
            for r in &reports {
                let line = if json { serde_json::to_string(r)? } else { run::format_report(r) };
                writeln!(out, "{line}")?;
            }
            let summary = run::summarize(&reports);
            if json {
                let mut doc = serde_json::to_value(&summary)?;
                if let Some(b) = &baseline {
                    doc["rule_based_same_seeds"] = serde_json::to_value(b)?;
                }
                writeln!(out, "{}", serde_json::to_string(&doc)?)?;
            } else {
                writeln!(out, "{}: {}", spec.name(), run::format_summary(&summary))?;
                if let Some(b) = &baseline {
                    writeln!(out, "rule-based AV, same seeds: {}", run::format_summary(b))?;
                }
            }
        }
        Command::Eval {
            policy,
            dpl_weights,
            episodes,
            seed,
            json,
            quiet,
            over_dds,
            record,
            sample,
            sample_seed,
            shield,
            no_shield,
            learned_shield_open,
            latent_refresh,
            params,
        } => {
            anyhow::ensure!(episodes > 0, "--episodes must be > 0");
            socialdrive::train::check_latent_refresh(latent_refresh)?;
            let pipeline = socialdrive_planner::lockstep::PipelineOptions { latent_refresh, ..Default::default() };
            if over_dds && let Some(code) = isolate(false)? {
                return Ok(code);
            }
            let mut config: SimConfig = params.load("/simulator")?;
            config.seed = seed;
            if seed < socialdrive_planner::eval::EVAL_SEED_START {
                tracing::warn!(
                    seed,
                    "this seed is in the range training draws from: the policy may have seen these episodes"
                );
            }
            let mut spec = PolicySpec::load(&policy, &config)?;
            if shield {
                anyhow::ensure!(!over_dds, "--shield: not with --over-dds (the planner node reads its policy file)");
                spec.put_shield()?;
            }
            if no_shield {
                anyhow::ensure!(!over_dds, "--no-shield: not with --over-dds (the planner node reads its policy file)");
                spec.remove_shield()?;
            }
            if let Some(p) = learned_shield_open {
                anyhow::ensure!(
                    !over_dds,
                    "--learned-shield-open: not with --over-dds (the planner node reads its policy file)"
                );
                spec.set_learned_shield_open(p)?;
            }
            spec.apply_scoring_phi(&mut config, params.overrides.iter().any(|(k, _)| k == "reward.phi"));
            let dpl = spec.dpl(dpl_weights.as_deref())?;
            let episode_count = episodes;
            let bar = indicatif::ProgressBar::new(u64::from(episodes) * if sample { 2 } else { 1 });
            let mut out = std::io::stdout().lock();
            let mut lines = Vec::new();
            let episodes = if over_dds {
                let tmp = tempfile::tempdir().context("creating a temporary folder")?;
                let bag = record.unwrap_or_else(|| tmp.path().join("eval"));
                let ros = socialdrive_ros::RosArgs {
                    params_files: params.params_files.clone(),
                    param_overrides: params.overrides.clone(),
                    ..Default::default()
                };
                socialdrive::launch::launch(&socialdrive::launch::LaunchOptions {
                    episodes,
                    seed: Some(seed),
                    real_time_factor: 0.0,
                    record: Some(bag.clone()),
                    ros,
                    policy: policy.clone(),
                    dpl_weights: spec.dpl_weights_path(dpl_weights.as_deref()),
                    planner_overrides: Vec::new(),
                })?;
                let got = socialdrive::eval::evaluate_recording(&config, spec.needs_latents(), &bag)?;
                if !json && !quiet {
                    lines.extend(got.iter().map(socialdrive_planner::eval::format_episode));
                }
                got
            } else {
                let greedy = socialdrive_planner::LearnedConfig::default();
                socialdrive::eval::evaluate_with(
                    config.clone(),
                    &spec,
                    dpl.as_ref(),
                    episodes,
                    greedy,
                    pipeline,
                    |e| {
                        if !json && !quiet {
                            lines.push(socialdrive_planner::eval::format_episode(e));
                        }
                        bar.inc(1);
                    },
                )?
            };
            let sampled = if sample {
                let learned = socialdrive_planner::LearnedConfig {
                    action_selection: socialdrive_planner::learned::ActionSelection::Sample,
                    seed: sample_seed,
                    ..Default::default()
                };
                let got = socialdrive::eval::evaluate_with(
                    config.clone(),
                    &spec,
                    dpl.as_ref(),
                    episode_count,
                    learned,
                    pipeline,
                    |_| bar.inc(1),
                )?;
                Some(socialdrive_planner::eval::summarize(&format!("{} (sampled)", spec.name()), &got))
            } else {
                None
            };
            bar.finish_and_clear();
            let summary = socialdrive_planner::eval::summarize(&spec.name(), &episodes);
            if json {
                let mut doc = serde_json::json!({ "summary": summary, "phi": config.reward.phi, "episodes": episodes });
                if let Some(s) = &sampled {
                    doc["sampled_summary"] = serde_json::to_value(s)?;
                }
                writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
            } else {
                for l in &lines {
                    writeln!(out, "{l}")?;
                }
                write!(out, "{}", socialdrive_planner::eval::format_summary(&summary))?;
                if let Some(s) = &sampled {
                    write!(out, "{}", socialdrive_planner::eval::format_summary(s))?;
                }
            }
        }
        Command::Probe { policy, dpl_weights, episodes, seed, conflict_time, json, params } => {
            let config: SimConfig = params.load("/simulator")?;
            let spec = PolicySpec::load(&policy, &config)?;
            let dpl = spec.dpl(dpl_weights.as_deref())?;
            let probe = socialdrive::probe::ProbeConfig { episodes, first_seed: seed, conflict_time };
            let report = socialdrive::probe::probe(&config, &spec, &policy, dpl.as_ref(), probe)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", socialdrive::probe::format_report(&report));
            }
        }
        Command::RewardAudit { policy, dpl_weights, episodes, seed, json, check, params } => {
            let mut config: SimConfig = params.load("/simulator")?;
            config.seed = seed;
            let total = episodes as u64 * (socialdrive::reward_audit::BUILT_IN.len() + policy.len()) as u64;
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} episodes  ETA {eta}  {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let audit = socialdrive::reward_audit::audit(&config, &policy, dpl_weights.as_deref(), episodes, |name| {
                bar.set_message(name.to_owned());
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            let mut out = std::io::stdout().lock();
            if json {
                writeln!(out, "{}", serde_json::to_string_pretty(&audit)?)?;
            } else {
                write!(out, "{}", socialdrive::reward_audit::format(&audit))?;
            }
            if check && !audit.passes {
                return Ok(std::process::ExitCode::from(1));
            }
        }
        Command::Render { seed, bag, times, columns, gif, frame_period, out, params } => {
            anyhow::ensure!(times.iter().all(|t| t.is_finite() && *t >= 0.0), "--times must be finite and >= 0");
            let config: SimConfig = params.load("/simulator")?;
            let layout = socialdrive_sim::layout::Layout::new(config.layout.clone());
            let out = out.unwrap_or_else(|| if gif { "episode.gif".into() } else { "episode.png".into() });
            let frames = match (&bag, gif) {
                (Some(bag), true) => animate::frames_from_bag(bag, frame_period)?,
                (Some(bag), false) => {
                    // The bag's frames nearest each time (every states message is a candidate).
                    let all = animate::frames_from_bag(bag, 0.02)?;
                    let mut wanted = times.clone();
                    wanted.sort_by(f64::total_cmp);
                    wanted.iter().filter_map(|&t| all.iter().find(|f| f.time + 1e-9 >= t).cloned()).collect::<Vec<_>>()
                }
                (None, true) => {
                    let duration = config.max_episode_time;
                    run::capture_episode(config.clone(), seed, &animate::frame_times(duration, frame_period)?)?
                }
                (None, false) => run::capture_episode(config.clone(), seed, &times)?,
            };
            if gif {
                let options = animate::GifOptions { frame_period, ..Default::default() };
                animate::save_gif(&layout, &frames, &options, &out)?;
            } else {
                let options = render::RenderOptions { columns, ..Default::default() };
                let pixmap = render::render_strip(&layout, &frames, &options)?;
                render::save_png(&pixmap, &out)?;
            }
            tracing::info!(path = %out.display(), frames = frames.len(), "wrote");
        }
        Command::Params { params } => {
            let config: SimConfig = params.load("/simulator")?;
            print!("{}", socialdrive_params::to_params_yaml(&config)?);
        }
        Command::Rollout { policy, dpl_weights, sample, sample_seed, episodes, seed, out, compression, params } => {
            let mut config: SimConfig = params.load("/simulator")?;
            if let Some(s) = seed {
                config.seed = s;
            }
            let spec = PolicySpec::load(&policy, &config)?;
            let dpl = spec.dpl(dpl_weights.as_deref())?;
            let learned = socialdrive_planner::LearnedConfig {
                action_selection: if sample {
                    socialdrive_planner::ActionSelection::Sample
                } else {
                    socialdrive_planner::ActionSelection::Greedy
                },
                seed: sample_seed,
                ..Default::default()
            };
            let mut planner = spec.planner(&config, learned.clone())?;
            let compression = match compression {
                CompressionArg::Zstd => socialdrive_bags::Compression::Zstd,
                CompressionArg::None => socialdrive_bags::Compression::None,
            };
            let provenance = socialdrive::provenance::scenario_provenance(
                "rollout",
                &config,
                episodes,
                &policy,
                &spec,
                &learned,
                spec.dpl_weights_path(dpl_weights.as_deref()).as_deref(),
            )?;
            let options = socialdrive_bags::WriterOptions {
                compression,
                custom_data: provenance.to_custom_data(),
                ..Default::default()
            };
            let (reports, bag) =
                socialdrive::rollout::rollout(config, episodes, &mut planner, dpl.as_ref(), &out, options)?;
            for r in &reports {
                println!("{}", run::format_report(r));
            }
            println!("wrote {} messages to {}", bag.message_count, out.display());
        }
        Command::Dpl { what: DplCommand::Data(a) } => socialdrive_dpl::data_command(a)?,
        Command::Dpl { what: DplCommand::Train(a) } => socialdrive_dpl::train_command(a)?,
        Command::Dpl { what: DplCommand::Eval(a) } => socialdrive_dpl::eval_command(a)?,
        Command::Dpl { what: DplCommand::Node { args } } => socialdrive_ros::run_dpl_node(&args)?,
        Command::Bench { what: BenchCommand::Dpl(a) } => socialdrive_dpl::bench_command(a)?,
        Command::Bench { what: BenchCommand::Train { decisions, workers, dpl_weights, latent_refresh, json } } => {
            let config = socialdrive::bench_train::BenchTrainConfig { decisions, workers, latent_refresh, dpl_weights };
            let report = socialdrive::bench_train::bench_train(&config)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", socialdrive::bench_train::format_report(&report));
            }
        }
        Command::Bench { what: BenchCommand::Bags { episodes, repeats, policy, json } } => {
            let scratch = tempfile::tempdir()?;
            let report = socialdrive::bench_bags::bench_bags(&policy, None, episodes, repeats, scratch.path())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", socialdrive::bench_bags::format_table(&report));
            }
        }
        Command::Bench { what: BenchCommand::Planner { iterations, dpl_weights, json } } => {
            anyhow::ensure!(iterations > 0, "--iterations must be > 0");
            let dpl = socialdrive_dpl::DplEncoder::from_checkpoint(&dpl_weights)
                .with_context(|| format!("loading the DPL weights {}", dpl_weights.display()))?;
            let report = socialdrive::bench_planner::bench_planner(&dpl, iterations)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", socialdrive::bench_planner::format_table(&report));
            }
        }
        Command::Experiment { what: ExperimentCommand::Paper { seeds, quick, only, out, dpl_weights, params } } => {
            let sim: SimConfig = params.load("/simulator")?;
            let mut options = if quick {
                socialdrive::experiment::ExperimentOptions::quick(dpl_weights)
            } else {
                socialdrive::experiment::ExperimentOptions::full(seeds, dpl_weights)
            };
            options.only = only;
            let started = std::time::Instant::now();
            socialdrive::experiment::run(&options, &out, sim, Default::default(), |v, seed, status, wall| {
                println!("{:<18} seed {seed}: {status:?} in {wall:.1} s", v.name);
            })?;
            println!("experiment done in {:.1} s wall: {}", started.elapsed().as_secs_f64(), out.display());
        }
        Command::Report { dir, out } => {
            let report = socialdrive::report::write_report(&dir, &out)?;
            println!("{}", report.display());
        }
        Command::Train {
            algo,
            phi,
            no_priors,
            advisor,
            no_advisor,
            initial_cruise_logit,
            interaction_features,
            conflict_features,
            shield,
            shield_teacher,
            shield_handover,
            shield_reaction,
            priors,
            steps,
            workers,
            seed,
            out,
            resume,
            dpl_weights,
            keep_bags,
            latent_refresh,
            trainer_params,
            trainer_overrides,
            json,
            params,
        } => {
            let sim: SimConfig = params.load("/simulator")?;
            let overrides = trainer_overrides
                .iter()
                .map(|o| {
                    o.split_once(":=")
                        .map(|(k, v)| (k.to_owned(), v.to_owned()))
                        .ok_or_else(|| anyhow::anyhow!("-t `{o}`: expected NAME:=VALUE"))
                })
                .collect::<Result<Vec<_>>>()?;
            let base = socialdrive_trainer::TrainerConfig::load(&trainer_params, &overrides)?;
            let priors = if no_priors {
                Some(socialdrive_planner::policy::PriorsKind::None)
            } else {
                priors
                    .map(|p| {
                        serde_json::from_value(serde_json::Value::String(p.clone())).map_err(|_| {
                            anyhow::anyhow!("--priors `{p}`: one of none, latent, features, latent+features")
                        })
                    })
                    .transpose()?
            };
            if let Some(p) = phi {
                anyhow::ensure!(
                    (0.0..=std::f64::consts::FRAC_PI_2).contains(&p),
                    "--phi {p}: must be in [0, π/2] [rad]"
                );
            }
            let options = socialdrive::train::TrainOptions {
                algo,
                priors,
                advisor: if no_advisor { socialdrive::train::AdvisorMode::None } else { advisor },
                initial_cruise_logit,
                interaction_features,
                conflict_features,
                shield,
                shield_teacher,
                shield_handover,
                shield_settings: {
                    let mut s = socialdrive_planner::shield::ShieldConfig::default();
                    if let Some(r) = shield_reaction {
                        anyhow::ensure!(
                            shield || shield_teacher,
                            "--shield-reaction: with --shield or --shield-teacher (there is no shield otherwise)"
                        );
                        anyhow::ensure!(r.is_finite() && r >= 0.0, "--shield-reaction {r}: must be ≥ 0 [s]");
                        s.reaction = r;
                    }
                    s
                },
                phi,
                steps,
                workers,
                seed,
                out,
                dpl_weights,
                keep_bags,
                latent_refresh,
            };
            let report = socialdrive::train::train(&options, sim, base, resume, |row| {
                if json {
                    println!("{}", serde_json::to_string(row).unwrap_or_default());
                }
            })?;
            let t = &report.time;
            println!(
                "trained {} decisions in {} updates, {:.1} s wall (rollout {:.1} s, DPL {:.1} s, bag write {:.1} s — worker-seconds; bag read {:.1} s, update {:.1} s); weights v{} in {}",
                report.decisions,
                report.updates,
                report.wall_s,
                t.rollout,
                t.dpl,
                t.bag_write,
                t.bag_read,
                t.update,
                report.final_version,
                options.out.join(socialdrive::train::POLICY_FILE).display()
            );
            if let Some(l) = &report.last {
                println!(
                    "last rollout: {} episodes, return {:.2} (R_E {:.2}, R_C {:.2}), success {:.1} %, collisions {:.1} %",
                    l.episodes,
                    l.return_global,
                    l.return_ego,
                    l.return_coord,
                    100.0 * l.success_rate,
                    100.0 * l.collision_rate
                );
            }
        }
        Command::Policy { what: PolicyCommand::Init { kind, priors, seed, dpl_weights, out } } => {
            fn parse<T: serde::de::DeserializeOwned>(what: &str, v: &str) -> Result<T> {
                serde_json::from_value(serde_json::Value::String(v.to_owned()))
                    .map_err(|_| anyhow::anyhow!("{what} `{v}` is not one of the accepted values (see --help)"))
            }
            let kind: socialdrive_planner::policy::PolicyKind = parse("--kind", &kind)?;
            anyhow::ensure!(kind != socialdrive_planner::policy::PolicyKind::Rule, "--kind rule has no weights");
            let priors: socialdrive_planner::policy::PriorsKind = parse("--priors", &priors)?;
            let mut config = socialdrive_planner::policy::PolicyConfig { kind, priors, ..Default::default() };
            let mut dpl = None;
            if priors.uses_latent() {
                let side = socialdrive_dpl::checkpoint::Sidecar::load(&dpl_weights)
                    .with_context(|| format!("reading the DPL sidecar of {}", dpl_weights.display()))?;
                config.latent_size = side.model.latent_size;
                dpl = Some(dpl_weights.display().to_string());
            }
            let net = socialdrive_planner::policy::PolicyNet::init(&config, seed, &candle_core::Device::Cpu)?;
            let file = socialdrive_planner::policy::PolicyFile { net, version: 0, dpl_weights: dpl, reward: None };
            file.save(&out)?;
            println!(
                "wrote an untrained {kind:?} policy ({} priors, {} parameters) to {}",
                priors.name(),
                file.net.parameter_count(),
                out.display()
            );
        }
        Command::Policy { what: PolicyCommand::Info { weights } } => {
            let f = socialdrive_planner::policy::PolicyFile::load(&weights, &candle_core::Device::Cpu)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "version": f.version,
                    "dpl_weights": f.dpl_weights,
                    "parameters": f.net.parameter_count(),
                    "config": f.net.config,
                }))?
            );
        }
        Command::Bag { what: BagCommand::Info { bag, no_verify } } => {
            let reader = if no_verify {
                socialdrive_bags::BagReader::open(&bag)?
            } else {
                socialdrive_bags::BagReader::open_verified(&bag)?
            };
            let info = reader.info();
            print!("{info}");
            if info.is_damaged() {
                println!(
                    "This bag is damaged (see `Damaged:` above): {} messages are readable. To copy them to a clean bag, run `socialdrive bag recover {} <out>`.",
                    info.message_count,
                    bag.display()
                );
                return Ok(std::process::ExitCode::from(BAG_DAMAGED));
            }
        }
        Command::Bag {
            what: BagCommand::Diff { a, b, topics, tolerance, drop_repeats, log_times, include_stamps, json },
        } => {
            let tolerances = socialdrive_bags::Tolerances::parse(&tolerance).map_err(anyhow::Error::msg)?;
            let ra = socialdrive_bags::BagReader::open(&a)?;
            let rb = socialdrive_bags::BagReader::open(&b)?;
            let options = socialdrive_bags::DiffOptions {
                topics: (!topics.is_empty()).then_some(topics),
                tolerances,
                drop_repeats,
                log_times,
                include_stamps,
            };
            let diff = socialdrive_bags::diff_bags(&ra, &rb, &options)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&diff)?);
            } else {
                print!("{diff}");
            }
            if !diff.same() {
                return Ok(std::process::ExitCode::from(1));
            }
        }
        Command::Replay { bag, policy, dpl_weights, hv, record, json, params } => {
            let fallback: SimConfig = params.load("/simulator")?;
            let spec = PolicySpec::load(&policy, &fallback)?;
            let dpl = spec.dpl(dpl_weights.as_deref())?;
            let mode = match hv {
                HvMode::Log => socialdrive::replay::HvMode::Log,
                HvMode::Reactive => socialdrive::replay::HvMode::Reactive,
            };
            let episodes =
                socialdrive::replay::replay_bag(&bag, mode, fallback, &spec, dpl.as_ref(), record.as_deref())?;
            let measured: Vec<_> = episodes.iter().filter_map(|e| e.metrics.clone()).collect();
            let summary = socialdrive_planner::eval::summarize(&spec.name(), &measured);
            let log_collisions: u32 = episodes.iter().map(|e| e.collisions_with_log_hvs).sum();
            let unfinished = episodes.iter().filter(|e| e.metrics.is_none()).count();
            if json {
                let doc = serde_json::json!({
                    "summary": summary,
                    "collisions_with_log_hvs": log_collisions,
                    "episodes_cut_by_the_log_end": unfinished,
                    "episodes": episodes,
                });
                println!("{}", serde_json::to_string_pretty(&doc)?);
            } else {
                for e in &episodes {
                    match &e.metrics {
                        Some(m) => println!(
                            "{}{}",
                            socialdrive_planner::eval::format_episode(m),
                            if e.collisions_with_log_hvs > 0 { "  (collision with a log-replayed HV)" } else { "" }
                        ),
                        None => println!("the log ended after {} sub-steps, before the episode did", e.logged_substeps),
                    }
                }
                if measured.is_empty() {
                    println!("no episode ended within the log: nothing to measure");
                } else {
                    print!("{}", socialdrive_planner::eval::format_summary(&summary));
                }
                println!(
                    "collisions with log-replayed HVs (which could not react): {log_collisions}; episodes cut by the log's end: {unfinished}"
                );
            }
        }
        Command::Score {
            bags,
            policy,
            against,
            dpl_weights,
            hv,
            max_drop,
            divergence_tolerance,
            json,
            junit,
            params,
        } => {
            use socialdrive::score::{self, report};
            let max_drop = report::check_max_drop(max_drop)?;
            anyhow::ensure!(
                divergence_tolerance.is_finite() && divergence_tolerance >= 0.0,
                "--divergence-tolerance {divergence_tolerance}: must be a finite distance ≥ 0 m"
            );
            let fallback: SimConfig = params.load("/simulator")?;
            let config = score::ScoreConfig { divergence_tolerance, ..Default::default() };
            let ttc_horizon = config.ttc_horizon;
            let mode = match hv {
                HvMode::Log => socialdrive::replay::HvMode::Log,
                HvMode::Reactive => socialdrive::replay::HvMode::Reactive,
            };
            let options = score::ScoreOptions { mode, fallback: fallback.clone(), config };
            let run = |arg: &str, flag: &str| -> Result<(String, Vec<score::ScenarioScore>)> {
                let spec = PolicySpec::load(arg, &fallback).with_context(|| format!("{flag} {arg}"))?;
                let dpl = spec.dpl(dpl_weights.as_deref())?;
                Ok((spec.name(), score::score_bags(&bags, &spec, dpl.as_ref(), &options)?))
            };
            let (name, scores) = run(&policy, "--policy")?;
            let summary = report::summarize(&name, &scores);
            let baseline = against.as_deref().map(|q| run(q, "--against")).transpose()?;
            let comparison = match &baseline {
                Some((base_name, base_scores)) => Some(report::compare(
                    summary.clone(),
                    &scores,
                    report::summarize(base_name, base_scores),
                    base_scores,
                    max_drop,
                    ttc_horizon,
                )?),
                None => None,
            };
            if json {
                let doc = serde_json::json!({
                    "summary": summary,
                    "scenarios": scores,
                    "comparison": comparison,
                    "baseline_scenarios": baseline.as_ref().map(|(_, b)| b),
                });
                println!("{}", serde_json::to_string_pretty(&doc)?);
            } else {
                for s in &scores {
                    println!("{}", report::format_scenario(s));
                }
                match &comparison {
                    Some(c) => print!("{}", report::format_comparison(c)),
                    None => print!("{}", report::format_summary(&summary)),
                }
            }
            if let Some(file) = &junit {
                let xml = report::junit(&name, &scores, baseline.as_ref().map(|(_, b)| (b.as_slice(), max_drop)))?;
                std::fs::write(file, xml).with_context(|| format!("--junit: writing {}", file.display()))?;
            }
            if comparison.as_ref().is_some_and(|c| c.regressed) {
                return Ok(std::process::ExitCode::from(1));
            }
        }
        Command::Regress { golden, policy, dpl_weights, tolerance, json, junit, update } => {
            let tolerances = socialdrive_bags::Tolerances::parse(&tolerance).map_err(anyhow::Error::msg)?;
            let options = socialdrive::regress::RegressOptions { policy, dpl_weights, tolerances };
            let bar = indicatif::ProgressBar::new(golden.len() as u64);
            let mut reports = Vec::new();
            for g in &golden {
                let report = if update {
                    socialdrive::regress::update(g, &options)?
                } else {
                    socialdrive::regress::regress(g, &options)?
                };
                bar.inc(1);
                reports.push(report);
            }
            bar.finish_and_clear();
            let passed = reports.iter().all(socialdrive::regress::GoldenReport::passed);
            if json {
                let doc = serde_json::json!({
                    "passed": passed,
                    "bags": reports.iter().map(|r| serde_json::json!({"passed": r.passed(), "report": r})).collect::<Vec<_>>(),
                });
                println!("{}", serde_json::to_string_pretty(&doc)?);
            } else {
                for r in &reports {
                    print!("{}", socialdrive::regress::format_report(r));
                }
            }
            if let Some(file) = &junit {
                std::fs::write(file, socialdrive::regress::junit(&reports)?)
                    .with_context(|| format!("--junit: writing {}", file.display()))?;
            }
            if update {
                for r in &reports {
                    tracing::info!(bag = %r.bag.display(), changed = !r.passed(), "re-recorded");
                }
            } else if !passed {
                return Ok(std::process::ExitCode::from(1));
            }
        }
        Command::Bag { what: BagCommand::Recover { damaged, out } } => {
            let report = socialdrive_bags::recover(&damaged, &out)?;
            for d in &report.damage {
                tracing::warn!("{d}");
            }
            println!(
                "recovered {} messages from {} into {}",
                report.messages_recovered,
                damaged.display(),
                out.display()
            );
            for d in &report.damage {
                println!("  damage: {d}");
            }
            if let Some(why) = report.nothing_salvaged() {
                println!(
                    "nothing salvaged from {}: {why}; the bag written to {} is empty",
                    damaged.display(),
                    out.display()
                );
                return Ok(std::process::ExitCode::from(BAG_DAMAGED));
            }
        }
        Command::Security { what: SecurityCommand::CreateKeystore { dir } } => {
            let written = socialdrive_ros::security::create_keystore(&dir)?;
            println!("created keystore {} ({} files)", dir.display(), written.len());
        }
        Command::Security { what: SecurityCommand::CreateEnclave { dir, name, deny_publish, deny_subscribe } } => {
            let policy =
                socialdrive_ros::security::EnclavePolicy { deny_publish, deny_subscribe, ..Default::default() };
            let enclave = socialdrive_ros::security::create_enclave(&dir, &name, &policy)?;
            println!("created enclave {name} in {}", enclave.display());
        }
        Command::Bench { what: BenchCommand::Dds { steps, no_netns, secured, json } } => {
            anyhow::ensure!(steps > 0, "--steps must be > 0");
            if let Some(code) = isolate(no_netns)? {
                return Ok(code);
            }
            let config = socialdrive_ros::DdsBenchConfig { steps, secured, ..Default::default() };
            let report = socialdrive_ros::bench_dds(&config)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "{} sync sim ⇄ planner round trip over {} sub-steps: median {:.3} ms, p99 {:.3} ms, max {:.3} ms (goal: median ≤ {} ms), {:.0} sub-steps/s, {} timeouts",
                    if report.secured { "secured" } else { "plain" },
                    report.steps,
                    report.median_ms,
                    report.p99_ms,
                    report.max_ms,
                    report.goal_median_ms,
                    report.substeps_per_s,
                    report.timeouts
                );
            }
        }
        Command::Bench { what: BenchCommand::Sim { steps, repeats, json } } => {
            anyhow::ensure!(steps > 0 && repeats > 0, "--steps and --repeats must be > 0");
            let rows = bench::bench_sim(&[1.0, 2.0, 4.0], steps, repeats);
            if json {
                println!("{}", serde_json::to_string_pretty(&rows).context("serialising the table")?);
            } else {
                print!("{}", bench::format_table(&rows));
            }
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}

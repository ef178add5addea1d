use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use socialdrive::params_args::ParamsArgs;
use socialdrive::{bench, render, run};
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
    /// Simulator and rule-based planner in lockstep, in-process, written to a bag with the
    /// topics a `launch` recording has.
    Rollout {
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
    /// Simulator and rule-based planner as ROS 2 nodes (synchronous mode), printing each episode.
    Launch {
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
    /// The rule-based planner as a ROS 2 node: `socialdrive planner --ros-args ...`.
    Planner {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Draw an episode of the rule-based AV top-down, a panel per time, to a PNG.
    Render {
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Times to draw [s], comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 3.0, 6.0, 9.0, 12.0, 15.0])]
        times: Vec<f64>,
        /// Panels per row.
        #[arg(long, default_value_t = 3)]
        columns: usize,
        /// Output PNG.
        #[arg(long, default_value = "episode.png")]
        out: std::path::PathBuf,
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

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CompressionArg {
    Zstd,
    None,
}

#[derive(Debug, Subcommand)]
enum BagCommand {
    /// Summary of a bag, like `ros2 bag info`: files, duration, topics with types and counts.
    Info {
        /// A bag directory (with metadata.yaml) or a bare .mcap file.
        bag: std::path::PathBuf,
    },
    /// Write a clean bag holding every intact message of a damaged one (cut or corrupted).
    Recover {
        /// The damaged bag (directory or .mcap).
        damaged: std::path::PathBuf,
        /// Directory for the recovered bag (must not exist or be empty).
        out: std::path::PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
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
    /// Synchronous simulator ⇄ planner step round trip over DDS on loopback.
    Dds {
        /// Sub-steps measured.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Run here instead of in a fresh loopback-only network namespace.
        #[arg(long)]
        no_netns: bool,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> std::process::ExitCode {
    end_quietly_on_closed_pipes();
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            // Shown as a message, not a backtrace: these are the user's input errors.
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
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
    // Nodes set up their own logging from `--ros-args --log-level`.
    if !matches!(
        cli.command,
        Command::Simulator { .. } | Command::Planner { .. } | Command::Dpl { what: DplCommand::Node { .. } }
    ) {
        tracing_subscriber::fmt()
            .with_env_filter(
                tracing_subscriber::EnvFilter::try_from_default_env()
                    .unwrap_or_else(|_| socialdrive_ros::launch::DEFAULT_LOG_FILTER.into()),
            )
            .with_writer(std::io::stderr)
            .init();
    }
    match cli.command {
        Command::Simulator { args } => socialdrive_ros::run_simulator_node(&args)?,
        Command::Record { args } => socialdrive_ros::record_command(&args)?,
        Command::Play { args } => socialdrive_ros::play_command(&args)?,
        Command::Planner { args } => socialdrive_ros::run_planner_node(&args)?,
        Command::Launch { episodes, seed, no_netns, json, record, no_record, real_time_factor, ros_args } => {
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
            let report = socialdrive::launch::launch(&socialdrive::launch::LaunchOptions {
                episodes,
                seed,
                real_time_factor,
                record,
                ros,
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
        Command::Run { episodes, seed, json, params } => {
            let mut config: SimConfig = params.load("/simulator")?;
            if let Some(s) = seed {
                config.seed = s;
            }
            tracing::info!(episodes, seed = config.seed, "running the rule-based AV");
            let bar = indicatif::ProgressBar::new(episodes as u64);
            let mut out = std::io::stdout().lock();
            let reports = run::run_rule_based(config, episodes, |r| {
                let line = if json { serde_json::to_string(r).unwrap_or_default() } else { run::format_report(r) };
                bar.suspend(|| {
                    let _ = writeln!(out, "{line}");
                });
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            let summary = run::summarize(&reports);
            if json {
                writeln!(out, "{}", serde_json::to_string(&summary)?)?;
            } else {
                writeln!(out, "{}", run::format_summary(&summary))?;
            }
        }
        Command::Render { seed, times, columns, out, params } => {
            anyhow::ensure!(times.iter().all(|t| t.is_finite() && *t >= 0.0), "--times must be finite and >= 0");
            let config: SimConfig = params.load("/simulator")?;
            let frames = run::capture_episode(config.clone(), seed, &times)?;
            let options = render::RenderOptions { columns, ..Default::default() };
            let pixmap = render::render_strip(&socialdrive_sim::layout::Layout::new(config.layout), &frames, &options)?;
            render::save_png(&pixmap, &out)?;
            tracing::info!(path = %out.display(), frames = frames.len(), "wrote");
        }
        Command::Params { params } => {
            let config: SimConfig = params.load("/simulator")?;
            print!("{}", socialdrive_params::to_params_yaml(&config)?);
        }
        Command::Rollout { episodes, seed, out, compression, params } => {
            let mut config: SimConfig = params.load("/simulator")?;
            if let Some(s) = seed {
                config.seed = s;
            }
            let compression = match compression {
                CompressionArg::Zstd => socialdrive_bags::Compression::Zstd,
                CompressionArg::None => socialdrive_bags::Compression::None,
            };
            let options = socialdrive_bags::WriterOptions { compression, ..Default::default() };
            let (reports, bag) = socialdrive::rollout::rollout(config, episodes, &out, options)?;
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
        Command::Bag { what: BagCommand::Info { bag } } => {
            let reader = socialdrive_bags::BagReader::open(&bag)?;
            print!("{}", reader.info());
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
        }
        Command::Bench { what: BenchCommand::Dds { steps, no_netns, json } } => {
            anyhow::ensure!(steps > 0, "--steps must be > 0");
            if let Some(code) = isolate(no_netns)? {
                return Ok(code);
            }
            let report = socialdrive_ros::bench_dds(&socialdrive_ros::DdsBenchConfig { steps, ..Default::default() })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "sync sim ⇄ planner round trip over {} sub-steps: median {:.3} ms, p99 {:.3} ms, max {:.3} ms (goal: median ≤ {} ms), {} timeouts",
                    report.steps,
                    report.median_ms,
                    report.p99_ms,
                    report.max_ms,
                    report.goal_median_ms,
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

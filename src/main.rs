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
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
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
}

fn main() -> std::process::ExitCode {
    match real_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // Shown as a message, not a backtrace: these are the user's input errors.
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn real_main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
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
    Ok(())
}

//! Entry points of `socialdrive dpl {data,train,eval}` and `socialdrive bench dpl`, with
//! their clap `Args`; the root CLI (and this crate's `dpl` binary) call these.

use crate::checkpoint::{BEST_FILE, Sidecar};
use crate::config::{DataConfig, DplConfig, ModelConfig};
use crate::data::{Sample, generate, generate_samples, link_futures, samples_of};
use crate::encoder::DplEncoder;
use crate::gru::GruImpl;
use crate::overrides::{overlay, refuse_replaced, refuse_unread};
use crate::{bag_io, bench, eval, train};
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};

/// Node name the params files are matched against.
pub const NODE_NAME: &str = "/dpl";

/// `--params-file` and `-p name:=value`, as for a ROS 2 node.
#[derive(Debug, Clone, Default, Args)]
pub struct ConfigArgs {
    /// ROS 2 params file(s) with the DPL config (e.g. config/dpl.yaml), applied in order.
    #[arg(long = "params-file", value_name = "FILE")]
    pub params_files: Vec<PathBuf>,
    /// Override one parameter, e.g. `-p train.kl_weight:=0.01`.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE", value_parser = socialdrive_params::parse_assignment)]
    pub overrides: Vec<(String, String)>,
}

impl ConfigArgs {
    pub fn load(&self) -> anyhow::Result<DplConfig> {
        socialdrive_params::load::<DplConfig>(&self.params_files, &self.overrides, NODE_NAME)
            .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// [`ConfigArgs::load`], refusing `-p` overrides of sections `command` does not read.
    pub fn load_for(&self, command: &str, reads: &[&str]) -> anyhow::Result<DplConfig> {
        refuse_unread(command, &self.overrides, reads)?;
        self.load()
    }
}

#[derive(Debug, Clone, Args)]
pub struct DataArgs {
    /// Episodes to simulate (default: `data.episodes`, the paper's 10⁴).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Seed of episode 0 (default: `data.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output bag directory (must not exist).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Where training / evaluation windows come from.
#[derive(Debug, Clone, Args)]
pub struct SourceArgs {
    /// Data set directory written by `dpl data`.
    #[arg(long, conflicts_with = "episodes")]
    pub data: Option<PathBuf>,
    /// Simulate this many episodes in memory instead of reading a data set.
    #[arg(long)]
    pub episodes: Option<u32>,
}

#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Output directory: dpl.safetensors (best) + .json sidecar, last.* for resuming, loss.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Layer sizes: `default` (model.embedding_size / hidden_size from the config) or `paper`
    /// (128 / 256); the other model.* parameters come from the config.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Continue from OUT/last.safetensors and its optimiser state.
    #[arg(long)]
    pub resume: bool,
    #[command(flatten)]
    pub config: ConfigArgs,
}

#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// Weights to evaluate (their sidecar `<file>.json` gives the model config).
    #[arg(long)]
    pub weights: PathBuf,
    #[command(flatten)]
    pub source: SourceArgs,
    /// Write the 2-D projection of the latents here (PNG).
    #[arg(long)]
    pub projection: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub config: ConfigArgs,
}

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Encoder passes timed per preset (≥ 1).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeats: u32,
    /// Training steps timed per preset (0 skips them; the paper preset takes seconds each).
    #[arg(long, default_value_t = 3)]
    pub train_repeats: usize,
    /// Also time the op-by-op reference GRU (the paper preset's step takes ~10 s).
    #[arg(long)]
    pub reference: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `dpl data`: simulates the data set (HV-only episodes) and writes it as an MCAP bag of
/// `HvTrajectoryArray` + `GroundTruthArray`, with `dataset.json` (its data config) beside it.
pub fn data_command(args: DataArgs) -> anyhow::Result<()> {
    let mut cfg = args.config.load_for("dpl data", &["data"])?.data;
    if let Some(e) = args.episodes {
        cfg.episodes = e;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    let mut writer = bag_io::DatasetWriter::create(&args.out, &cfg)?;
    let mut windows = Vec::new();
    generate(&cfg, |r| {
        samples_of(&r, cfg.min_valid, &mut windows);
        writer.write(&r)
    })?;
    let messages = writer.finish()?;
    println!(
        "{}: {} episodes (seed {}), {} windows with ≥ {} valid positions, {} messages",
        args.out.display(),
        cfg.episodes,
        cfg.seed,
        windows.len(),
        cfg.min_valid,
        messages
    );
    Ok(())
}

/// The data source of windows simulated by the trainer (no data set on disk).
pub const IN_MEMORY: &str = "in-memory";

/// Windows and the data config they were made with. A data set on disk comes with its own
/// data config: a `data.*` value the user set (`user`, `overrides`) that differs from it is
/// refused. Simulated in memory, the windows follow `base` with the user's `data.*` values on
/// top and `--episodes`.
pub fn load_samples(
    source: &SourceArgs,
    base: &DataConfig,
    user: &DataConfig,
    overrides: &[(String, String)],
) -> anyhow::Result<(Vec<Sample>, DataConfig, String)> {
    match (&source.data, source.episodes) {
        (Some(dir), _) => {
            let data = bag_io::read_dataset_config(dir)?;
            refuse_replaced("data", user, overrides, &data, &format!("data set {}", dir.display()))
                .with_context(|| format!("the windows come from {} as they were made", dir.display()))?;
            let mut samples = Vec::new();
            for r in bag_io::read_records(dir)? {
                samples_of(&r, data.min_valid, &mut samples);
            }
            link_futures(&mut samples, &data);
            Ok((samples, data, dir.display().to_string()))
        }
        (None, episodes) => {
            let data = overlay("data", base, user, overrides)?;
            let data = DataConfig { episodes: episodes.unwrap_or(data.episodes), ..data };
            Ok((generate_samples(&data)?, data, IN_MEMORY.to_string()))
        }
    }
}

/// The model a preset trains: `paper` fixes the layer sizes; everything else (and
/// `default`'s sizes) comes from `config`.
pub fn model_for_preset(preset: &str, config: &ModelConfig) -> anyhow::Result<ModelConfig> {
    let sizes = ModelConfig::preset(preset).with_context(|| format!("unknown preset `{preset}` (default, paper)"))?;
    Ok(if preset == "default" {
        config.clone()
    } else {
        ModelConfig { embedding_size: sizes.embedding_size, hidden_size: sizes.hidden_size, ..config.clone() }
    })
}

/// `dpl train`.
pub fn train_command(args: TrainArgs) -> anyhow::Result<()> {
    crate::alloc::keep_freed_memory();
    let cfg = args.config.load_for("dpl train", &["model", "data", "train"])?;
    let overrides = &args.config.overrides;
    let model = model_for_preset(&args.preset, &cfg.model)?;
    refuse_replaced("model", &cfg.model, overrides, &model, &format!("--preset {}", args.preset))?;
    let (samples, data, source) = load_samples(&args.source, &cfg.data, &cfg.data, overrides)?;
    tracing::info!(windows = samples.len(), source, "data loaded");
    let report = train::train(train::TrainJob {
        model,
        train: cfg.train.clone(),
        data,
        data_source: source,
        samples: &samples,
        out: &args.out,
        resume: args.resume,
    })?;
    println!(
        "{}: best validation loss {:.6} at epoch {} of {}; {:.0} s; {}",
        args.out.join(BEST_FILE).display(),
        report.best_validation_loss,
        report.best_epoch,
        report.epochs,
        report.wall_time,
        report.stopped
    );
    Ok(())
}

/// `dpl eval`.
pub fn eval_command(args: EvalArgs) -> anyhow::Result<()> {
    crate::alloc::keep_freed_memory();
    let cfg = args.config.load_for("dpl eval", &["data", "eval"])?;
    let overrides = &args.config.overrides;
    let side = Sidecar::load(&args.weights)?;
    refuse_replaced("model", &cfg.model, overrides, &side.model, "the weights' sidecar")?;
    let encoder = DplEncoder::from_safetensors(&args.weights, &side.model)?;
    // By default evaluate on the data the weights were trained on (its test split).
    let source = if args.source.data.is_none() && args.source.episodes.is_none() && side.data_source != IN_MEMORY {
        SourceArgs { data: Some(PathBuf::from(&side.data_source)), episodes: None }
    } else {
        args.source.clone()
    };
    // Simulated windows follow the training data's config, with the user's `data.*` on top.
    let (samples, data, _) = load_samples(&source, &side.data, &cfg.data, overrides)?;
    let report =
        eval::evaluate(encoder.model(), &samples, &data, &cfg.eval, side.train.kl_weight, args.projection.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report, &args.weights);
    }
    Ok(())
}

fn print_report(r: &eval::EvalReport, weights: &Path) {
    println!("weights: {}", weights.display());
    println!(
        "test windows: {} (probes trained on {} training windows; k-NN: {} test windows against {} reference windows)",
        r.test_windows, r.probe_train_windows, r.knn_test_windows, r.knn_reference_windows
    );
    println!("reconstruction RMSE at z = μ: {:.3} m; KL {:.3} nats; loss {:.6}", r.reconstruction_rmse_m, r.kl, r.loss);
    println!(
        "majority-class accuracy: style {:.3}, intention {:.3}",
        r.majority_style_accuracy, r.majority_intention_accuracy
    );
    println!("{:<16} {:<10} {:<7} {:>8}  confusion [truth][predicted]", "probe inputs", "target", "probe", "accuracy");
    for p in &r.probes {
        println!("{:<16} {:<10} {:<7} {:>8.3}  {:?}", p.inputs, p.target, p.probe, p.score.accuracy, p.score.confusion);
    }
}

/// `bench dpl`.
pub fn bench_command(args: BenchArgs) -> anyhow::Result<()> {
    crate::alloc::keep_freed_memory();
    let grus: &[GruImpl] = if args.reference { &[GruImpl::Fused, GruImpl::Reference] } else { &[GruImpl::Fused] };
    let report = bench::run(args.repeats as usize, args.train_repeats, grus)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{report}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_fix_sizes_and_keep_the_rest_of_the_config() {
        let cfg = ModelConfig { hidden_size: 48, latent_size: 5, ..ModelConfig::default() };
        assert_eq!(model_for_preset("default", &cfg).unwrap(), cfg);
        let paper = model_for_preset("paper", &cfg).unwrap();
        assert_eq!((paper.embedding_size, paper.hidden_size, paper.latent_size), (128, 256, 5));
        assert!(model_for_preset("huge", &cfg).unwrap_err().to_string().contains("unknown preset `huge`"));
    }
}

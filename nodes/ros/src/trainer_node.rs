//! The trainer node: a thin adapter over `socialdrive_trainer::BagDirTrainer`. It watches a
//! folder of bags (`node.bag_dir`, where a recorder or rollout workers write), trains on each
//! finished bag as it appears, writes the next weights atomically to `node.weights` (which a
//! planner node with `node.policy` set to that path hot-reloads), and publishes `~/status`
//! (`TrainerStatus`) after every bag.
//!
//! Its tree: `node.*` below, and the trainer's settings (`algorithm`, `phi`, `ppo.*`, …, as
//! `config/trainer.yaml`) at the top level. It starts from `node.state` when that file exists
//! (a resumed trainer), else from `node.initial_weights`.

use crate::context::{RosNode, RosPublisher};
use crate::params::{NodeParams, TopLevel};
use crate::qos;
use crate::shutdown::Shutdown;
use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use socialdrive_msgs::msg::TrainerStatus;
use socialdrive_msgs::std_msgs::Header;
use socialdrive_params::{Validate, Validator};
use socialdrive_planner::policy::PolicyFile;
use socialdrive_sim::SimConfig;
use socialdrive_sim::observation::ObservationConfig;
use socialdrive_trainer::{BagDirTrainer, BagOutcome, Trainer, TrainerConfig, TransitionConfig};
use std::path::PathBuf;
use std::time::Duration;
use tracing::info;

/// The node's default name.
pub const NODE_NAME: &str = "trainer";

/// The node's parameter check ([`crate::launch::CheckParams`]).
pub(crate) fn check_params(
    files: &[std::path::PathBuf],
    overrides: &[(String, String)],
    fqn: &str,
) -> Result<(), socialdrive_params::ParamsErrors> {
    socialdrive_params::load::<NodeParams<TrainerNodeConfig>>(files, overrides, fqn)
        .and_then(|_| socialdrive_params::load::<TopLevel<TrainerConfig>>(files, overrides, fqn))
        .map(drop)
}

/// Settings of the trainer node (params under `node:`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainerNodeConfig {
    /// Folder of bags to train on (each subfolder with a metadata.yaml is a finished bag).
    pub bag_dir: PathBuf,
    /// Where the weights are written after every update (atomically).
    pub weights: PathBuf,
    /// Weights to start from when there is no state file yet.
    pub initial_weights: PathBuf,
    /// The trainer's state (resume point), written after every update.
    pub state: PathBuf,
    /// How often the folder is checked for new bags [s].
    pub poll_period: f64,
    /// Vehicles farther than this from the AV are not observed: must be the scenario's
    /// `observation.range` [m].
    pub observation_range: f64,
    /// The AV's target-speed ladder: must be the scenario's `av.target_speeds` [m/s].
    pub target_speeds: Vec<f64>,
}

impl Default for TrainerNodeConfig {
    fn default() -> Self {
        Self {
            bag_dir: PathBuf::from("bags/runs"),
            weights: PathBuf::from("models/live/policy.safetensors"),
            initial_weights: PathBuf::from("models/live/initial.safetensors"),
            state: PathBuf::from("models/live/trainer_state.bin"),
            poll_period: 0.5,
            observation_range: ObservationConfig::default().range,
            target_speeds: socialdrive_sim::config::AvConfig::default().target_speeds,
        }
    }
}

impl Validate for TrainerNodeConfig {
    fn validate(&self, v: &mut Validator) {
        for (k, p) in [("bag_dir", &self.bag_dir), ("weights", &self.weights), ("state", &self.state)] {
            v.check(k, !p.as_os_str().is_empty(), "must name a path");
        }
        v.positive("poll_period", self.poll_period, "s");
        v.positive("observation_range", self.observation_range, "m");
        socialdrive_sim::config::check_target_speeds(v, &self.target_speeds);
    }
}

/// What a run of the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainerRunReport {
    pub bags_trained: u64,
    pub bags_skipped: u64,
    pub final_version: u32,
}

/// The trainer node.
pub struct TrainerNode {
    watcher: BagDirTrainer,
    config: TrainerNodeConfig,
    status: RosPublisher<TrainerStatus>,
    /// Its parameters, read-only, on the parameter services.
    _params: crate::param_services::ParamServices,
    _node: RosNode,
}

impl TrainerNode {
    pub fn new(mut node: RosNode) -> anyhow::Result<Self> {
        let params: NodeParams<TrainerNodeConfig> = node.load_params()?;
        let TopLevel(trainer_config): TopLevel<TrainerConfig> = node.load_params()?;
        let services = {
            let mut flat = socialdrive_params::flatten(&params).map_err(anyhow::Error::msg)?;
            flat.extend(socialdrive_params::flatten(&trainer_config).map_err(anyhow::Error::msg)?);
            let mut ranges = socialdrive_params::constraints(&params);
            ranges.extend(socialdrive_params::constraints(&TopLevel(trainer_config.clone())));
            let (files, base, fqn) =
                (node.args().params_files.clone(), node.args().param_overrides.clone(), node.fqn().to_owned());
            let check: crate::param_services::CheckFn = Box::new(move |extra: &[(String, String)]| {
                let overrides = [base.clone(), extra.to_vec()].concat();
                check_params(&files, &overrides, &fqn).map_err(|e| e.to_string())
            });
            let table =
                crate::param_services::node_table(flat, &ranges, &[crate::param_services::docs::TRAINER], &[], check);
            crate::param_services::ParamServices::start(&mut node, table)?
        };
        let config = params.node;
        let trainer = if config.state.is_file() {
            info!(state = %config.state.display(), "resuming the trainer");
            BagDirTrainer::resume_trainer(&config.state)?
        } else {
            let policy = PolicyFile::load(&config.initial_weights, &candle_core::Device::Cpu)
                .with_context(|| "parameter `node.initial_weights`".to_string())?;
            Trainer::new(trainer_config, &policy)?
        };
        let pc = trainer.net().config.clone();
        // The default scenario's geometry (the advisor's), with the observation and ladder the
        // node's parameters give.
        let mut scenario = SimConfig {
            observation: ObservationConfig { vehicles_count: pc.rows, range: config.observation_range },
            ..Default::default()
        };
        scenario.av.target_speeds = config.target_speeds.clone();
        let transitions =
            TransitionConfig::for_scenario(trainer.config().phi, &pc, trainer.config().reward_tolerance, &scenario);
        if let Some(parent) = config.weights.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        }
        let watcher = BagDirTrainer::new(trainer, transitions, &config.bag_dir, &config.weights, &config.state, None);
        watcher.publish_weights()?;
        let status = node.publisher("~/status", &qos::state())?;
        info!(node = %node.fqn(), bags = %config.bag_dir.display(), weights = %config.weights.display(), "trainer node ready");
        Ok(Self { watcher, config, status, _params: services, _node: node })
    }

    /// Trains on bags as they appear until `shutdown`.
    pub fn run(mut self, shutdown: &Shutdown) -> anyhow::Result<TrainerRunReport> {
        while !shutdown.requested() {
            for outcome in self.watcher.poll() {
                let t = &self.watcher.trainer;
                let mut msg = TrainerStatus {
                    header: Header { stamp: wall_stamp(), frame_id: String::new() },
                    policy_version: t.version(),
                    updates: t.state.updates,
                    decisions: t.state.decisions,
                    bags_trained: self.watcher.trained as u32,
                    bags_skipped: self.watcher.skipped as u32,
                    approx_kl: f64::NAN,
                    ..Default::default()
                };
                match outcome {
                    BagOutcome::Trained { bag, stats, metrics } => {
                        msg.last_bag = bag.display().to_string();
                        msg.mean_return = stats.return_global;
                        msg.success_rate = stats.success_rate;
                        msg.approx_kl = metrics.approx_kl.unwrap_or(f64::NAN);
                    }
                    BagOutcome::Skipped { bag, .. } => msg.last_bag = bag.display().to_string(),
                }
                self.status.publish(msg)?;
            }
            std::thread::sleep(Duration::from_secs_f64(self.config.poll_period));
        }
        Ok(TrainerRunReport {
            bags_trained: self.watcher.trained,
            bags_skipped: self.watcher.skipped,
            final_version: self.watcher.trainer.version(),
        })
    }
}

fn wall_stamp() -> socialdrive_msgs::builtin_interfaces::Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    socialdrive_msgs::builtin_interfaces::Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
}

/// `socialdrive trainer [--ros-args ...]`: runs the trainer node until SIGINT / SIGTERM.
pub fn run_trainer_node(args: &[String]) -> anyhow::Result<()> {
    let ros = crate::launch::node_args(args, "trainer")?;
    crate::launch::init_logging(&ros);
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let r = trainer_in_thread(&ros, &shutdown)?;
    info!(trained = r.bags_trained, skipped = r.bags_skipped, version = r.final_version, "trainer node done");
    Ok(())
}

/// Runs the trainer node on `ros` in this thread until `shutdown`.
pub fn trainer_in_thread(ros: &crate::args::RosArgs, shutdown: &Shutdown) -> anyhow::Result<TrainerRunReport> {
    crate::launch::preflight(NODE_NAME, ros, check_params)?;
    let context = crate::context::ContextConfig::for_node(ros)?.create()?;
    let node = RosNode::new(&context, NODE_NAME, ros)?;
    TrainerNode::new(node)?.run(shutdown)
}

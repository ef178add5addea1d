//! The DPL node: a thin adapter that runs `socialdrive_dpl::DplEncoder::latents` — one batched
//! encoder pass over every HV of a message — on each `HvTrajectoryArray` it receives, and
//! publishes `~/latents` (`DrivingPriorArray`, stamped with the trajectories' stamp).
//!
//! The weights file is loaded (and its shapes checked against its sidecar's model config)
//! before the node starts: a missing file or a tensor of the wrong shape stops it with an
//! error naming the tensor and both shapes. A message the encoder cannot process is logged and
//! skipped.

use crate::args::RosArgs;
use crate::context::{ContextConfig, RosNode, RosPublisher, RosSubscription};
use crate::qos;
use crate::shutdown::Shutdown;
use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use socialdrive_dpl::encoder::DplEncoder;
use socialdrive_dpl::refresh::{LatentRefresh, MAX_REFRESH_DECISIONS};
use socialdrive_msgs::msg::{DrivingPriorArray, HvTrajectoryArray};
use socialdrive_params::{Validate, Validator};
use std::path::PathBuf;
use std::time::Duration;
use tracing::{info, warn};

/// The node's default name.
pub const NODE_NAME: &str = "dpl";

/// Settings of the DPL node (params under `node:`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DplNodeConfig {
    /// Encoder weights (safetensors, with its `.json` sidecar beside it).
    pub weights: PathBuf,
    /// The simulator's `HvTrajectoryArray` topic.
    pub trajectories_topic: String,
    /// Windows messages per encoding: between encodings each HV keeps its last latent, and a
    /// message with a vehicle the last encoding lacked is encoded at once
    /// (`socialdrive_dpl::refresh`); 1: every message [-].
    pub refresh_decisions: u32,
}

impl Default for DplNodeConfig {
    fn default() -> Self {
        Self {
            weights: PathBuf::from(socialdrive_dpl::config::SHIPPED_WEIGHTS),
            trajectories_topic: "/simulator/hv_trajectories".into(),
            refresh_decisions: 1,
        }
    }
}

impl Validate for DplNodeConfig {
    fn validate(&self, v: &mut Validator) {
        v.check("weights", !self.weights.as_os_str().is_empty(), "must name a safetensors file");
        v.check("trajectories_topic", !self.trajectories_topic.is_empty(), "must not be empty");
        v.check(
            "refresh_decisions",
            (1..=MAX_REFRESH_DECISIONS).contains(&self.refresh_decisions),
            format!("must be in 1..={MAX_REFRESH_DECISIONS} (windows messages per encoding)"),
        );
    }
}

/// Every parameter the DPL node reads: the standard `use_sim_time` and its own `node.*`. It
/// has no scenario, so any other key (e.g. a `model.*` of `config/dpl.yaml`, which is for `dpl
/// train`) is refused by name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DplNodeParams {
    /// Follow `/clock` (the node stamps its output with its input's stamp either way) [-].
    pub use_sim_time: bool,
    /// The node's settings.
    pub node: DplNodeConfig,
}

impl Validate for DplNodeParams {
    fn validate(&self, v: &mut Validator) {
        v.nested("node", &self.node);
    }
}

/// What a run of the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DplRunReport {
    /// Trajectory messages answered.
    pub messages: u64,
    /// Priors published (one per HV).
    pub priors: u64,
    /// Messages encoded (the others answered with the HVs' last latents).
    pub encodings: u64,
    /// Messages the encoder failed on (logged and skipped).
    pub failures: u64,
}

/// The DPL node.
pub struct DplNode {
    encoder: DplEncoder,
    refresh: LatentRefresh,
    trajectories: RosSubscription<HvTrajectoryArray>,
    latents: RosPublisher<DrivingPriorArray>,
    /// Its parameters, read-only, on the parameter services.
    _params: crate::param_services::ParamServices,
    // Kept last: the publisher and subscription above belong to it.
    _node: RosNode,
}

impl DplNode {
    /// Loads the node's parameters and the weights, and creates its topics.
    pub fn new(mut node: RosNode) -> anyhow::Result<Self> {
        let params: DplNodeParams = node.load_params()?;
        let services = {
            let flat = socialdrive_params::flatten(&params).map_err(anyhow::Error::msg)?;
            let ranges = socialdrive_params::constraints(&params);
            let (files, base, fqn) =
                (node.args().params_files.clone(), node.args().param_overrides.clone(), node.fqn().to_owned());
            let check: crate::param_services::CheckFn = Box::new(move |extra: &[(String, String)]| {
                let overrides = [base.clone(), extra.to_vec()].concat();
                check_params(&files, &overrides, &fqn).map_err(|e| e.to_string())
            });
            let table =
                crate::param_services::node_table(flat, &ranges, &[crate::param_services::docs::DPL], &[], check);
            crate::param_services::ParamServices::start(&mut node, table)?
        };
        let config = params.node;
        let encoder = DplEncoder::from_checkpoint(&config.weights)
            .with_context(|| format!("loading the DPL weights {}", config.weights.display()))?;
        let trajectories = node.subscription(&config.trajectories_topic, &qos::state())?;
        let latents = node.publisher("~/latents", &qos::state())?;
        info!(node = %node.fqn(), weights = %config.weights.display(), input = %trajectories.topic(), "DPL node ready");
        let refresh = LatentRefresh::new(config.refresh_decisions);
        Ok(Self { encoder, refresh, trajectories, latents, _params: services, _node: node })
    }

    /// Answers trajectories until `shutdown`.
    pub fn run(mut self, shutdown: &Shutdown) -> anyhow::Result<DplRunReport> {
        let mut report = DplRunReport::default();
        while !shutdown.requested() {
            let Some(msg) = self.trajectories.recv_timeout(Duration::from_millis(50)) else { continue };
            match self.refresh.latents(&self.encoder, &msg) {
                Ok((priors, encoded)) => {
                    report.messages += 1;
                    report.priors += priors.priors.len() as u64;
                    report.encodings += u64::from(encoded);
                    self.latents.publish(priors)?;
                }
                Err(e) => {
                    report.failures += 1;
                    warn!(error = %e, hvs = msg.trajectories.len(), "encoder failed on a message: skipped");
                }
            }
        }
        Ok(report)
    }
}

/// The node's parameter check ([`crate::launch::CheckParams`]).
pub(crate) fn check_params(
    files: &[PathBuf],
    overrides: &[(String, String)],
    fqn: &str,
) -> Result<(), socialdrive_params::ParamsErrors> {
    socialdrive_params::load::<DplNodeParams>(files, overrides, fqn).map(drop)
}

/// Runs the DPL node on `ros` in this thread until `shutdown`, calling `started` once its topics
/// exist (for launchers that must not step the simulator before it listens).
pub fn dpl_in_thread(ros: &RosArgs, shutdown: &Shutdown, started: impl FnOnce()) -> anyhow::Result<DplRunReport> {
    crate::launch::preflight(NODE_NAME, ros, check_params)?;
    let context = ContextConfig::for_node(ros)?.create()?;
    let node = RosNode::new(&context, NODE_NAME, ros)?;
    let dpl = DplNode::new(node)?;
    started();
    dpl.run(shutdown)
}

/// `socialdrive dpl node [--ros-args ...]`: runs the DPL node until SIGINT/SIGTERM.
pub fn run_dpl_node(args: &[String]) -> anyhow::Result<()> {
    // One encoder pass per message: reuse freed buffers instead of fresh pages each time.
    socialdrive_dpl::alloc::keep_freed_memory();
    let ros = crate::launch::node_args(args, "dpl node")?;
    crate::launch::init_logging(&ros);
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    crate::launch::preflight(NODE_NAME, &ros, check_params)?;
    let context = ContextConfig::for_node(&ros)?.create()?;
    let node = RosNode::new(&context, NODE_NAME, &ros)?;
    let r = DplNode::new(node)?.run(&shutdown)?;
    info!(messages = r.messages, priors = r.priors, failures = r.failures, "DPL node done");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(overrides: &[(&str, &str)]) -> Result<DplNodeParams, String> {
        let o: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        socialdrive_params::load::<DplNodeParams>(&[] as &[&str], &o, "/dpl").map_err(|e| e.to_string())
    }

    #[test]
    fn the_node_reads_node_keys_and_refuses_others_by_name() {
        let p = load(&[("node.weights", "w.safetensors"), ("use_sim_time", "true")]).unwrap();
        assert_eq!((p.node.weights, p.use_sim_time), (PathBuf::from("w.safetensors"), true));
        let e = load(&[("weights", "w.safetensors")]).unwrap_err();
        assert!(e.contains("weights"), "{e}");
        let e = load(&[("model.hidden_size", "8")]).unwrap_err();
        assert!(e.contains("model"), "{e}");
    }

    #[test]
    fn the_latent_refresh_is_bounded_and_named_when_refused() {
        assert_eq!(load(&[]).unwrap().node.refresh_decisions, 1, "every message by default");
        assert_eq!(load(&[("node.refresh_decisions", "10")]).unwrap().node.refresh_decisions, 10);
        for bad in ["0", "11"] {
            let e = load(&[("node.refresh_decisions", bad)]).unwrap_err();
            assert!(e.contains("node.refresh_decisions") && e.contains("1..=10"), "{e}");
        }
    }
}

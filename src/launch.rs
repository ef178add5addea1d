//! `socialdrive launch`: the simulator, the planner (rule-based or a learned policy) and, for a
//! policy with latent priors, the DPL node as ROS 2 nodes (threads of this process, each its
//! own participant) in synchronous mode for N episodes, with a recorder writing every
//! socialdrive topic to a bag, then printing each episode's outcome. The CLI
//! first moves the process into a loopback-only network namespace unless told otherwise.

use anyhow::Context as _;
use socialdrive_bags::BagSummary;
use socialdrive_ros::{RecordConfig, RosArgs, Shutdown, SimRunOptions, SimRunReport};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

/// The topics a launch records (names as the default launch resolves them).
pub const RECORDED_TOPICS: &[&str] = &[
    "/clock",
    "/simulator/vehicle_states",
    "/simulator/hv_trajectories",
    "/simulator/step",
    "/simulator/ground_truth",
    "/planner/control",
    "/planner/action",
];

/// The scene topics a launch records when its simulator publishes them (`node.publish_markers`).
pub const SCENE_TOPICS: &[&str] = &["/simulator/markers", "/simulator/map_markers"];

/// The node settings the launch's nodes will load from `args` (their params files and `-p`
/// overrides) under the node name `fqn`: the recorder waits only for topics that will appear.
fn node_config<C>(args: &RosArgs, fqn: &str) -> anyhow::Result<C>
where
    C: serde::de::DeserializeOwned + Default + socialdrive_params::Validate,
{
    let (params, _): (socialdrive_ros::params::NodeParams<C>, socialdrive_sim::SimConfig) =
        socialdrive_ros::params::load_node_params(&args.params_files, &args.param_overrides, fqn)?;
    Ok(params.node)
}

/// How long the recorder keeps listening after the simulator finished, so that the last
/// messages in flight reach the bag.
const RECORD_LINGER: Duration = Duration::from_millis(700);

/// How long the recorder's readers get to match their writers once created.
const READER_SETTLE: Duration = Duration::from_millis(300);

/// Opens the gate (if the simulator never started, nothing will) and waits for its thread.
fn shutdown_gate(ready: &AtomicBool, gate: Option<std::thread::JoinHandle<()>>) {
    ready.store(true, Ordering::SeqCst);
    if let Some(g) = gate {
        let _ = g.join();
    }
}

/// What `launch` runs.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    pub episodes: u32,
    pub seed: Option<u64>,
    /// Simulated seconds per wall-clock second (0: as fast as possible).
    pub real_time_factor: f64,
    /// Bag directory to record into; `None` records nothing.
    pub record: Option<PathBuf>,
    /// `--ros-args` for every node (params files, `-p` overrides, remaps).
    pub ros: RosArgs,
    /// `rule` or learned policy weights (the planner's `node.policy`).
    pub policy: String,
    /// DPL weights: when set, the DPL node runs and `/dpl/latents` is recorded.
    pub dpl_weights: Option<PathBuf>,
    /// Planner settings for this launch only (e.g. `node.action_selection`), as `-p` pairs.
    pub planner_overrides: Vec<(String, String)>,
}

/// How long the DPL node's reader gets to match the simulator's writer before the first step.
const DPL_SETTLE: Duration = Duration::from_millis(500);

/// What a launch did.
#[derive(Debug)]
pub struct LaunchReport {
    pub sim: SimRunReport,
    pub bag: Option<BagSummary>,
}

/// A fresh bag directory under `bags/runs/` named after the UTC time.
pub fn default_bag_dir() -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from(format!("bags/runs/launch_{secs}"))
}

/// What a launch's recording was made with: the simulator's effective parameters (its params
/// files and `-p` overrides, the seed included), the episodes, the policy and its action
/// selection (`node.action_selection` / `node.seed` among the planner's `-p` overrides), the DPL
/// weights.
fn launch_provenance(
    options: &LaunchOptions,
    sim_args: &RosArgs,
    planner_args: &RosArgs,
) -> anyhow::Result<socialdrive_bags::Provenance> {
    let config: socialdrive_sim::SimConfig =
        socialdrive_params::load(&sim_args.params_files, &sim_args.param_overrides, "/simulator")
            .map(|p: socialdrive_ros::params::ScenarioParams| p.0)?;
    let spec = crate::policy_spec::PolicySpec::load(&options.policy, &config)?;
    let mut learned = socialdrive_planner::LearnedConfig::default();
    for (k, v) in &planner_args.param_overrides {
        match k.as_str() {
            "node.action_selection" => learned.action_selection = crate::provenance::parse_action_selection(v)?,
            "node.seed" => {
                learned.seed = v.parse().with_context(|| format!("-p node.seed:={v}: not an unsigned integer"))?
            }
            _ => {}
        }
    }
    let mut p = crate::provenance::scenario_provenance(
        "launch",
        &config,
        options.episodes,
        &options.policy,
        &spec,
        &learned,
        options.dpl_weights.as_deref(),
    )?;
    if options.dpl_weights.is_some() {
        // Recorded only when it is not every message, so older recordings read the same.
        let dpl: socialdrive_ros::dpl_node::DplNodeParams =
            socialdrive_params::load(&options.ros.params_files, &options.ros.param_overrides, "/dpl")
                .map_err(|e| anyhow::anyhow!("the DPL node's parameters: {e}"))?;
        p.dpl_refresh_decisions = (dpl.node.refresh_decisions != 1).then_some(dpl.node.refresh_decisions);
    }
    Ok(p)
}

/// Runs the nodes (and the recorder); returns the simulator's report and the bag's summary.
pub fn launch(options: &LaunchOptions) -> anyhow::Result<LaunchReport> {
    let mut sim_args = options.ros.clone();
    // `-p` applies to every node of the process, so simulator-only settings go to its args alone.
    sim_args.param_overrides.push(("node.episodes".into(), options.episodes.to_string()));
    sim_args.param_overrides.push(("node.real_time_factor".into(), options.real_time_factor.to_string()));
    if let Some(seed) = options.seed {
        sim_args.param_overrides.push(("seed".into(), seed.to_string()));
    }
    let mut planner_args = options.ros.clone();
    planner_args.param_overrides.push(("node.policy".into(), options.policy.clone()));
    planner_args.param_overrides.extend(options.planner_overrides.iter().cloned());
    let mut topics: Vec<String> = RECORDED_TOPICS.iter().map(|t| t.to_string()).collect();
    let sim_node: socialdrive_ros::sim_node::SimNodeConfig = node_config(&sim_args, "/simulator")?;
    if sim_node.publish_markers {
        topics.extend(SCENE_TOPICS.iter().map(|t| t.to_string()));
    }
    let planner_node: socialdrive_ros::planner_node::PlannerNodeConfig = node_config(&planner_args, "/planner")?;
    if options.policy != "rule" && planner_node.publish_attention_markers {
        topics.push("/planner/attention_markers".into());
    }
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    // The DPL node first: its reader must hear the windows of the first decision.
    let dpl_stop = Shutdown::new();
    let dpl = match &options.dpl_weights {
        Some(weights) => {
            topics.push("/dpl/latents".into());
            let mut args = options.ros.clone();
            args.param_overrides.push(("node.weights".into(), weights.display().to_string()));
            let (tx, rx) = std::sync::mpsc::channel();
            let stop = dpl_stop.clone();
            let handle = std::thread::Builder::new().name("dpl".into()).spawn(move || {
                socialdrive_ros::dpl_node::dpl_in_thread(&args, &stop, move || {
                    let _ = tx.send(());
                })
            })?;
            if rx.recv_timeout(Duration::from_secs(30)).is_err() {
                dpl_stop.request();
                let err = handle.join().map_err(|_| anyhow::anyhow!("the DPL thread panicked"))?;
                return Err(err.err().unwrap_or_else(|| anyhow::anyhow!("the DPL node did not start")));
            }
            std::thread::sleep(DPL_SETTLE);
            Some(handle)
        }
        None => None,
    };
    let recorder_stop = Shutdown::new();
    let subscribed = Arc::new(AtomicUsize::new(0));
    let ready = Arc::new(AtomicBool::new(options.record.is_none()));
    let recorder = match &options.record {
        Some(dir) => {
            if let Some(parent) = dir.parent() {
                std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
            }
            let provenance = launch_provenance(options, &sim_args, &planner_args)?;
            let config = RecordConfig {
                output: dir.clone(),
                topics: topics.clone(),
                subscribed_topics: Some(subscribed.clone()),
                writer: socialdrive_bags::WriterOptions {
                    custom_data: provenance.to_custom_data(),
                    ..Default::default()
                },
                ..Default::default()
            };
            let stop = recorder_stop.clone();
            Some(
                std::thread::Builder::new()
                    .name("recorder".into())
                    .spawn(move || socialdrive_ros::record(&config, &stop))?,
            )
        }
        None => None,
    };
    // The simulator starts once the recorder reads every topic (the planner's appear once its
    // node is up), and the recorder's readers have had a moment to match their writers.
    let gate = recorder.is_some().then(|| {
        let (subscribed, ready, stop) = (subscribed.clone(), ready.clone(), shutdown.clone());
        let wanted = topics.len();
        std::thread::spawn(move || {
            while subscribed.load(Ordering::SeqCst) < wanted && !stop.requested() {
                if ready.load(Ordering::SeqCst) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            std::thread::sleep(READER_SETTLE);
            ready.store(true, Ordering::SeqCst);
        })
    });
    // The planner and, when recording, the recorder must hear every state and step.
    let options_run = SimRunOptions {
        min_state_subscribers: 1 + usize::from(recorder.is_some()),
        ready: Some(ready.clone()),
        ..Default::default()
    };
    let result = socialdrive_ros::run_in_threads(&sim_args, &planner_args, &shutdown, &options_run);
    dpl_stop.request();
    let dpl_report = match dpl {
        Some(h) => Some(h.join().map_err(|_| anyhow::anyhow!("the DPL thread panicked"))?),
        None => None,
    };
    if recorder.is_some() {
        std::thread::sleep(RECORD_LINGER);
    }
    recorder_stop.request();
    // Release the gate thread if the simulator never started.
    shutdown_gate(&ready, gate);
    let bag = match recorder {
        Some(handle) => Some(
            handle
                .join()
                .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?
                .context("recording the launch")?,
        ),
        None => None,
    };
    let (sim, planner) = result?;
    if let Some(r) = dpl_report {
        let r = r.context("the DPL node")?;
        tracing::info!(messages = r.messages, priors = r.priors, failures = r.failures, "DPL node done");
    }
    tracing::info!(
        episodes = sim.episodes,
        policy_steps = sim.policy_steps,
        timeouts = sim.timeouts,
        planned = planner.planned,
        decisions = planner.decisions,
        missing_priors = planner.missing_priors,
        fallbacks = planner.fallbacks,
        reloads = planner.reloads,
        "launch done"
    );
    Ok(LaunchReport { sim, bag })
}

//! Entry points for the `socialdrive` CLI: each node as its own process, or simulator and
//! planner in threads of one process, each with its own participant and node.

use crate::args::{RosArgs, parse_ros_args};
use crate::context::{ContextConfig, RosNode, check_args};
use crate::planner_node::{self, PlannerNode, PlannerRunReport};
use crate::shutdown::Shutdown;
use crate::sim_node::{self, SimNode, SimRunOptions, SimRunReport};
use anyhow::{Context as _, bail};
use tracing::info;

/// Parses `args` (everything after the subcommand); only `--ros-args` sections are accepted.
pub fn node_args(args: &[String], what: &str) -> anyhow::Result<RosArgs> {
    let (ros, rest) = parse_ros_args(args)?;
    if let Some(extra) = rest.first() {
        bail!("{what}: unexpected argument `{extra}` (node settings go in `--ros-args -p name:=value ...`)");
    }
    Ok(ros)
}

/// The log filter when neither `--log-level` nor `RUST_LOG` says otherwise. It quietens known,
/// harmless complaints of the DDS stack: ros2-client's own `/clock` reader is typed
/// `builtin_interfaces/Time`, so RustDDS reports an "inconsistent topic" once our `Clock`
/// writer appears; ros2-client logs an error whenever a matched-count is asked before
/// discovery has finished (which our start-up waits do on purpose) and when a node is dropped;
/// it warns that `ROS_DISTRO` is unset; RustDDS warns about every datagram above the MTU (they
/// go out fragmented, as DDS does) and logs its socket shutdown at info.
/// `RUST_LOG=debug` shows everything.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=warn,rustdds::discovery::discovery_db=off,rustdds::network::udp_sender=error,ros2_client=warn,ros2_client::node=off,ros2_client::distributions=error";

/// Sets up `tracing` to stderr from `RUST_LOG` or the `--log-level` arguments (once per
/// process), with a filter the node's `log_level` parameter can change.
pub fn init_logging(ros: &RosArgs) {
    let filter =
        ros.log_filter().or_else(|| std::env::var("RUST_LOG").ok()).unwrap_or_else(|| DEFAULT_LOG_FILTER.to_owned());
    crate::logging::init(&filter);
}

/// A node's parameter check: loads its parameters from params files and `-p` overrides for
/// the node's fully qualified name, as the node itself does (and as its `set_parameters`
/// service does for a proposed change).
pub(crate) type CheckParams =
    fn(&[std::path::PathBuf], &[(String, String)], &str) -> Result<(), socialdrive_params::ParamsErrors>;

/// Refuses bad names, remaps and parameters of node `default_name` before any DDS entity
/// exists.
pub(crate) fn preflight(default_name: &str, ros: &RosArgs, check_params: CheckParams) -> anyhow::Result<()> {
    let id = check_args(default_name, ros)?;
    check_params(&ros.params_files, &ros.param_overrides, &id.fqn)?;
    Ok(())
}

/// Runs the simulator node on `ros` until its episodes are done or `shutdown`.
pub fn simulator(ros: &RosArgs, shutdown: &Shutdown, options: &SimRunOptions) -> anyhow::Result<SimRunReport> {
    simulator_on(&ContextConfig::for_node(ros)?, ros, shutdown, options)
}

/// [`simulator`] on a participant made from `context` rather than from the environment.
pub fn simulator_on(
    context: &ContextConfig,
    ros: &RosArgs,
    shutdown: &Shutdown,
    options: &SimRunOptions,
) -> anyhow::Result<SimRunReport> {
    preflight(sim_node::NODE_NAME, ros, sim_node::check_params)?;
    let context = context.create()?;
    let node = RosNode::new(&context, sim_node::NODE_NAME, ros)?;
    SimNode::new(node)?.run(shutdown, options)
}

/// Runs the planner node on `ros` until `shutdown`.
pub fn planner(ros: &RosArgs, shutdown: &Shutdown) -> anyhow::Result<PlannerRunReport> {
    planner_on(&ContextConfig::for_node(ros)?, ros, shutdown)
}

/// [`planner`] on a participant made from `context`.
pub fn planner_on(context: &ContextConfig, ros: &RosArgs, shutdown: &Shutdown) -> anyhow::Result<PlannerRunReport> {
    preflight(planner_node::NODE_NAME, ros, planner_node::check_params)?;
    let context = context.create()?;
    let node = RosNode::new(&context, planner_node::NODE_NAME, ros)?;
    PlannerNode::new(node)?.run(shutdown)
}

/// `socialdrive simulator [--ros-args ...]`: runs the episodes, then exits; SIGINT / SIGTERM
/// stop it cleanly.
pub fn run_simulator_node(args: &[String]) -> anyhow::Result<()> {
    let ros = node_args(args, "simulator")?;
    init_logging(&ros);
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let r = simulator(&ros, &shutdown, &SimRunOptions::default())?;
    info!(episodes = r.episodes, policy_steps = r.policy_steps, timeouts = r.timeouts, "simulator done");
    Ok(())
}

/// `socialdrive planner [--ros-args ...]`: runs until SIGINT / SIGTERM.
pub fn run_planner_node(args: &[String]) -> anyhow::Result<()> {
    let ros = node_args(args, "planner")?;
    init_logging(&ros);
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let r = planner(&ros, &shutdown)?;
    info!(planned = r.planned, resets = r.resets, "planner done");
    Ok(())
}

/// Simulator and planner in threads of this process, each its own participant and node (the
/// simulator's arguments `sim`, the planner's `planner`). Returns when the simulator is done
/// (or `shutdown`), after stopping the planner.
pub fn run_in_threads(
    sim: &RosArgs,
    planner: &RosArgs,
    shutdown: &Shutdown,
    options: &SimRunOptions,
) -> anyhow::Result<(SimRunReport, PlannerRunReport)> {
    let contexts = (ContextConfig::for_node(sim)?, ContextConfig::for_node(planner)?);
    run_in_threads_on(contexts, sim, planner, shutdown, options)
}

/// [`run_in_threads`] with the participants made from `contexts` (simulator's, planner's)
/// rather than from the environment: e.g. each with its own security enclave.
pub fn run_in_threads_on(
    contexts: (ContextConfig, ContextConfig),
    sim: &RosArgs,
    planner: &RosArgs,
    shutdown: &Shutdown,
    options: &SimRunOptions,
) -> anyhow::Result<(SimRunReport, PlannerRunReport)> {
    let (sim_context, planner_context) = contexts;
    let planner_stop = Shutdown::new();
    let planner_thread = {
        let (args, stop, outer) = (planner.clone(), planner_stop.clone(), shutdown.clone());
        std::thread::Builder::new().name("planner".into()).spawn(move || {
            // Stop with the process-wide flag as well as with the simulator.
            let watcher_stop = stop.clone();
            let watched = outer.clone();
            let watcher = std::thread::spawn(move || {
                while !watcher_stop.requested() {
                    if watched.requested() {
                        watcher_stop.request();
                    }
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            });
            let r = planner_on(&planner_context, &args, &stop);
            if r.is_err() {
                // Without its planner the simulator would only time out: stop it too.
                outer.request();
            }
            stop.request();
            let _ = watcher.join();
            r
        })?
    };
    let sim_result = simulator_on(&sim_context, sim, shutdown, options);
    planner_stop.request();
    let planner_result = planner_thread.join().map_err(|_| anyhow::anyhow!("the planner thread panicked"))?;
    Ok((sim_result?, planner_result?))
}

/// `socialdrive launch`-style entry: both nodes in this process from one argument list (the
/// same `--ros-args` for both; node-prefixed rules like `-r simulator:__ns:=/a` address one).
pub fn run_launch(args: &[String]) -> anyhow::Result<()> {
    let ros = node_args(args, "launch")?;
    init_logging(&ros);
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let (s, p) = run_in_threads(&ros, &ros, &shutdown, &SimRunOptions::default())?;
    info!(episodes = s.episodes, policy_steps = s.policy_steps, planned = p.planned, "launch done");
    Ok(())
}

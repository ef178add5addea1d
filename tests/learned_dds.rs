//! The learned planner over DDS (each test in its own loopback-only network namespace): a
//! launch with the DPL node and the learned policy records exactly the in-process pipeline's
//! messages, and the planner node picks up a new weights version between decisions.

use candle_core::Device;
use socialdrive_bags::BagReader;
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_planner::learned::{ActionSelection, LearnedConfig, LearnedPlanner};
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, PipelineOptions, run_pipeline_with};
use socialdrive_planner::policy::{PolicyConfig, PolicyFile, PolicyNet, PriorsKind};
use socialdrive_ros::RosArgs;
use socialdrive_ros::testing::in_loopback_netns;
use socialdrive_sim::SimConfig;
use std::path::{Path, PathBuf};

fn dpl_weights() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/dpl/dpl.safetensors")
}

fn policy_file(dir: &Path, version: u32, seed: u64) -> PathBuf {
    let latent_size = DplEncoder::from_checkpoint(&dpl_weights()).unwrap().model().config.latent_size;
    let cfg = PolicyConfig { priors: PriorsKind::Latent, latent_size, ..Default::default() };
    let file = PolicyFile {
        net: PolicyNet::init(&cfg, seed, &Device::Cpu).unwrap(),
        version,
        dpl_weights: None,
        reward: None,
    };
    let path = dir.join("policy.safetensors");
    file.save(&path).unwrap();
    path
}

fn topic<M: RosMessage>(bag: &BagReader, name: &str) -> Vec<M> {
    bag.messages::<M>(name).map(|r| r.expect("intact bag").1).collect()
}

fn dedup<M: PartialEq>(mut v: Vec<M>) -> Vec<M> {
    v.dedup();
    v
}

fn assert_same<M: PartialEq + std::fmt::Debug>(what: &str, got: &[M], want: &[M]) {
    assert_eq!(got.len(), want.len(), "{what}: message counts differ");
    if let Some(k) = got.iter().zip(want).position(|(a, b)| a != b) {
        panic!("{what}: message {k} differs:\n got  {:?}\n want {:?}", got[k], want[k]);
    }
}

/// A recorded launch of `weights` with the DPL node, as the tests here run it.
fn launch_options(bag_dir: &Path, weights: &Path, episodes: u32, seed: u64) -> socialdrive::launch::LaunchOptions {
    socialdrive::launch::LaunchOptions {
        episodes,
        seed: Some(seed),
        real_time_factor: 0.0,
        record: Some(bag_dir.to_path_buf()),
        ros: RosArgs::default(),
        policy: weights.display().to_string(),
        dpl_weights: Some(dpl_weights()),
        planner_overrides: Vec::new(),
    }
}

/// A launch whose planner samples its actions (seed 5) and checks its weights every 0.1 s.
fn launch(bag_dir: &Path, weights: &Path, episodes: u32, seed: u64, rtf: f64) -> socialdrive::launch::LaunchReport {
    let options = socialdrive::launch::LaunchOptions {
        real_time_factor: rtf,
        planner_overrides: vec![
            ("node.action_selection".into(), "sample".into()),
            ("node.seed".into(), "5".into()),
            ("node.reload_period".into(), "0.1".into()),
        ],
        ..launch_options(bag_dir, weights, episodes, seed)
    };
    socialdrive::launch::launch(&options).unwrap()
}

#[test]
fn a_dds_launch_of_the_learned_planner_equals_the_in_process_pipeline() {
    if in_loopback_netns("a_dds_launch_of_the_learned_planner_equals_the_in_process_pipeline") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let weights = policy_file(dir.path(), 3, 11);
    let bag_dir = dir.path().join("launch");
    let report = launch(&bag_dir, &weights, 2, 4, 0.0);
    assert_eq!(report.sim.timeouts, 0, "synchronous mode never timed out");

    let config = SimConfig { seed: 4, ..Default::default() };
    let policy = PolicyFile::load(&weights, &Device::Cpu).unwrap();
    let learned = LearnedConfig { action_selection: ActionSelection::Sample, seed: 5, ..Default::default() };
    let mut planner = AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, policy, learned.clone())));
    let dpl = DplEncoder::from_checkpoint(&dpl_weights()).unwrap();
    let (mut actions, mut latents, mut steps, mut control) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut attention = Vec::new();
    run_pipeline_with(
        config,
        2,
        &mut planner,
        Some(&dpl),
        PipelineOptions { markers: true, ..Default::default() },
        |m| match m {
            PipelineMessage::Action(a) => actions.push(a),
            PipelineMessage::Latents(l) => latents.push(l),
            PipelineMessage::Step(s) => steps.push(s),
            PipelineMessage::Control(c) => control.push(c),
            PipelineMessage::AttentionMarkers(m) => attention.push(m),
            _ => {}
        },
    )
    .unwrap();

    let bag = BagReader::open(&bag_dir).unwrap();
    let got_actions: Vec<msg::HighLevelAction> = topic(&bag, "/planner/action");
    assert!(!got_actions.is_empty() && got_actions.iter().all(|a| a.policy_version == 3));
    assert_same("/planner/action", &got_actions, &actions);
    assert_same("/dpl/latents", &topic(&bag, "/dpl/latents"), &latents);
    assert_same("/simulator/step", &topic(&bag, "/simulator/step"), &steps);
    assert_same("/planner/control", &dedup(topic(&bag, "/planner/control")), &control);
    // The attention lines: one array per decision, the same from the node as in-process.
    assert!(!attention.is_empty() && attention.len() <= actions.len(), "{} of {}", attention.len(), actions.len());
    let got_attention: Vec<MarkerArray> = topic(&bag, "/planner/attention_markers");
    assert_same("/planner/attention_markers", &got_attention, &attention);
    // The recording says how it was made (weights and their hash, DPL weights, sampled actions
    // with seed 5), and `regress` remakes it in-process exactly.
    let report = socialdrive::regress::regress(&bag_dir, &Default::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
    assert!(report.diff.topics.iter().any(|t| t.topic == "/dpl/latents" && t.count_a > 0));

    // The trainer reads the same transitions from the DDS recording as from an in-process bag.
    let policy = PolicyFile::load(&weights, &Device::Cpu).unwrap();
    let config = SimConfig { seed: 4, ..Default::default() };
    let mut planner = AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, policy.clone(), learned)));
    let in_process = dir.path().join("in_process");
    socialdrive::rollout::rollout(config.clone(), 2, &mut planner, Some(&dpl), &in_process, Default::default())
        .unwrap();
    let tc = socialdrive_trainer::TransitionConfig::new(
        &socialdrive_trainer::TrainerConfig { phi: 0.0, ..Default::default() },
        &policy.net.config,
        &config,
    );
    let a = socialdrive_trainer::read_bag(&bag_dir, &tc).unwrap();
    let b = socialdrive_trainer::read_bag(&in_process, &tc).unwrap();
    assert_eq!(a.episodes.len(), 2);
    assert_eq!((a.incomplete_episodes, a.fallback_episodes), (0, 0));
    assert_eq!(a.episodes, b.episodes, "DDS recording and in-process bag give identical transitions");
}

/// A DPL node that encodes every 4th windows message (and any with a new vehicle) answers
/// each one as its in-process twin does: the same latents, so the same decisions.
#[test]
fn a_dds_dpl_node_that_refreshes_its_latents_equals_the_in_process_pipeline() {
    if in_loopback_netns("a_dds_dpl_node_that_refreshes_its_latents_equals_the_in_process_pipeline") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let weights = policy_file(dir.path(), 1, 12);
    let params = dir.path().join("dpl.yaml");
    std::fs::write(&params, "/dpl:\n  ros__parameters:\n    node:\n      refresh_decisions: 4\n").unwrap();
    let bag_dir = dir.path().join("launch");
    let options = socialdrive::launch::LaunchOptions {
        ros: RosArgs { params_files: vec![params], ..Default::default() },
        ..launch_options(&bag_dir, &weights, 2, 6)
    };
    let report = socialdrive::launch::launch(&options).unwrap();
    assert_eq!(report.sim.timeouts, 0, "the planner got latents for every decision");

    let config = SimConfig { seed: 6, ..Default::default() };
    let policy = PolicyFile::load(&weights, &Device::Cpu).unwrap();
    let mut planner = AvPlanner::Learned(Box::new(LearnedPlanner::new(&config, policy, LearnedConfig::default())));
    let dpl = DplEncoder::from_checkpoint(&dpl_weights()).unwrap();
    let (mut actions, mut latents, mut windows) = (Vec::new(), Vec::new(), Vec::new());
    let options = PipelineOptions { latent_refresh: 4, ..Default::default() };
    run_pipeline_with(config, 2, &mut planner, Some(&dpl), options, |m| match m {
        PipelineMessage::Action(a) => actions.push(a),
        PipelineMessage::Latents(l) => latents.push(l),
        PipelineMessage::HvTrajectories(t) => windows.push(t),
        _ => {}
    })
    .unwrap();
    let bag = BagReader::open(&bag_dir).unwrap();
    assert_same("/dpl/latents", &topic(&bag, "/dpl/latents"), &latents);
    assert_same("/planner/action", &topic(&bag, "/planner/action"), &actions);
    // Refreshed: some latents are carried over, not those of a fresh encoding.
    let carried = windows.iter().zip(&latents).filter(|(w, l)| dpl.latents(w).unwrap() != **l).count();
    assert!(carried > 0 && carried < latents.len(), "{carried} of {} latents carried over", latents.len());
    // The recording says its DPL refreshed every 4, and `regress` remakes it so.
    let report = socialdrive::regress::regress(&bag_dir, &Default::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
}

#[test]
fn the_planner_node_loads_a_new_weights_version_between_decisions() {
    if in_loopback_netns("the_planner_node_loads_a_new_weights_version_between_decisions") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let weights = policy_file(dir.path(), 1, 21);
    let bag_dir = dir.path().join("launch");
    // The untrained policy dawdles into 20 s time-outs: two episodes at 10× real time give the
    // writer below about 4 s of wall time.
    let writer = {
        let weights = weights.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(1500));
            let mut next = PolicyFile::load(&weights, &Device::Cpu).unwrap();
            next.version = 2;
            next.net = PolicyNet::init(&next.net.config, 22, &Device::Cpu).unwrap();
            next.save(&weights).unwrap();
        })
    };
    let report = launch(&bag_dir, &weights, 2, 8, 10.0);
    writer.join().unwrap();
    assert_eq!(report.sim.timeouts, 0);
    let versions: Vec<u32> = topic::<msg::HighLevelAction>(&BagReader::open(&bag_dir).unwrap(), "/planner/action")
        .iter()
        .map(|a| a.policy_version)
        .collect();
    let first_v2 = versions.iter().position(|v| *v == 2).expect("the new version drives after the reload");
    assert!(first_v2 > 0, "version 1 drove first: {versions:?}");
    assert!(versions[first_v2..].iter().all(|v| *v == 2), "no return to the old weights: {versions:?}");
    assert!(versions[..first_v2].iter().all(|v| *v == 1));
}

#[test]
fn the_trainer_node_trains_on_recorded_bags_and_the_planner_drives_the_new_version() {
    if in_loopback_netns("the_trainer_node_trains_on_recorded_bags_and_the_planner_drives_the_new_version") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let initial = policy_file(dir.path(), 0, 31);
    let (bags, live) = (dir.path().join("bags"), dir.path().join("live/policy.safetensors"));
    std::fs::create_dir_all(&bags).unwrap();
    let mut args = RosArgs::default();
    for (k, v) in [
        ("node.bag_dir", bags.display().to_string()),
        ("node.weights", live.display().to_string()),
        ("node.initial_weights", initial.display().to_string()),
        ("node.state", dir.path().join("live/state.bin").display().to_string()),
        ("node.poll_period", "0.1".into()),
        ("ppo.epochs", "1".into()),
    ] {
        args.param_overrides.push((k.into(), v));
    }
    // A listener for the trainer's status.
    let context = socialdrive_ros::ContextConfig::from_env().unwrap().create().unwrap();
    let mut listener = socialdrive_ros::RosNode::new(&context, "status_listener", &RosArgs::default()).unwrap();
    let status =
        listener.subscription::<msg::TrainerStatus>("/trainer/status", &socialdrive_ros::qos::state()).unwrap();
    let stop = socialdrive_ros::Shutdown::new();
    let trainer = {
        let stop = stop.clone();
        std::thread::spawn(move || socialdrive_ros::trainer_node::trainer_in_thread(&args, &stop))
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !live.is_file() {
        assert!(std::time::Instant::now() < deadline, "the trainer never wrote its first weights");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    launch(&bags.join("run1"), &live, 2, 12, 0.0);
    // The trainer sees the finished bag and writes version 1.
    let mut seen = Vec::new();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while !seen.iter().any(|s: &msg::TrainerStatus| s.policy_version == 1) {
        assert!(std::time::Instant::now() < deadline, "no status with version 1: {seen:?}");
        if let Some(s) = status.recv_timeout(std::time::Duration::from_millis(100)) {
            seen.push(s);
        }
    }
    launch(&bags.join("run2"), &live, 1, 13, 0.0);
    stop.request();
    let report = trainer.join().unwrap().unwrap();
    assert!(report.bags_trained >= 1, "{report:?}");
    let versions = |run: &str| -> std::collections::BTreeSet<u32> {
        topic::<msg::HighLevelAction>(&BagReader::open(bags.join(run)).unwrap(), "/planner/action")
            .iter()
            .map(|a| a.policy_version)
            .collect()
    };
    assert_eq!(versions("run1"), [0].into());
    assert!(
        versions("run2").iter().all(|v| *v >= 1),
        "the second launch drives the trained weights: {:?}",
        versions("run2")
    );
    let last = seen.last().unwrap();
    assert!(last.last_bag.ends_with("run1") && last.success_rate.is_finite() && last.decisions > 0, "{last:?}");
}

/// SIGKILL of the DPL node mid-run: the advisor's veto decides without latents (flagged, counted),
/// the AV stays safe, and once the node is restarted the planner has latents again.
#[test]
fn the_planner_survives_a_killed_dpl_node_and_uses_latents_again_after_its_restart() {
    use socialdrive_ros::{ContextConfig, RosNode, Shutdown, SimRunOptions, run_in_threads};
    use std::sync::{Arc, Mutex};
    use std::time::{Duration, Instant};
    if in_loopback_netns("the_planner_survives_a_killed_dpl_node_and_uses_latents_again_after_its_restart") {
        return;
    }
    let dpl = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_socialdrive"))
            .args(["dpl", "node", "--ros-args", "-p"])
            .arg(format!("node.weights:={}", dpl_weights().display()))
            .env("RUST_LOG", "warn")
            .spawn()
            .unwrap()
    };
    let args = |pairs: &[(&str, String)]| RosArgs {
        param_overrides: pairs.iter().map(|(k, v)| ((*k).to_owned(), v.clone())).collect(),
        ..Default::default()
    };
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/policy/pa-ppo/policy.safetensors");
    let sim = args(&[
        ("seed", "11".into()),
        ("node.episodes", "3".into()),
        ("node.real_time_factor", "2".into()),
        ("node.startup_timeout", "30".into()),
    ]);
    let planner = args(&[("node.policy", shipped.display().to_string()), ("node.prior_wait", "0.2".into())]);
    // Every latents and action stamp, as they arrive.
    let (latents, actions) = (Arc::new(Mutex::new(Vec::<(Instant, u64)>::new())), Arc::new(Mutex::new(Vec::new())));
    let watch = Shutdown::new();
    let watcher = {
        let (latents, actions, watch) = (latents.clone(), actions.clone(), watch.clone());
        std::thread::spawn(move || {
            let ctx = ContextConfig::from_env().unwrap().create().unwrap();
            let mut node = RosNode::new(&ctx, "watcher", &RosArgs::default()).unwrap();
            let qos = socialdrive_ros::qos::state();
            let l = node.subscription::<msg::DrivingPriorArray>("/dpl/latents", &qos).unwrap();
            let a = node.subscription::<msg::HighLevelAction>("/planner/action", &qos).unwrap();
            let stamp = |t: &socialdrive_msgs::builtin_interfaces::Time| socialdrive_sim::convert::nanos_from_time(t);
            while !watch.requested() {
                while let Some(m) = l.try_recv() {
                    latents.lock().unwrap().push((Instant::now(), stamp(&m.header.stamp)));
                }
                if let Some(m) = a.recv_timeout(Duration::from_millis(5)) {
                    actions.lock().unwrap().push((Instant::now(), stamp(&m.header.stamp)));
                }
            }
        })
    };
    let mut first_dpl = dpl();
    let run = std::thread::spawn(move || run_in_threads(&sim, &planner, &Shutdown::new(), &SimRunOptions::default()));
    // Kill the DPL node once latents flow, restart it two seconds later.
    let started = Instant::now();
    while latents.lock().unwrap().len() < 20 {
        assert!(started.elapsed() < Duration::from_secs(60), "no latents from the DPL node");
        std::thread::sleep(Duration::from_millis(20));
    }
    first_dpl.kill().unwrap(); // SIGKILL
    first_dpl.wait().unwrap();
    let killed_at = Instant::now();
    std::thread::sleep(Duration::from_secs(2));
    let restarted_at = Instant::now();
    let mut second_dpl = dpl();
    let (sim_report, planner_report) = run.join().unwrap().unwrap();
    let _ = second_dpl.kill();
    second_dpl.wait().unwrap();
    watch.request();
    watcher.join().unwrap();

    assert_eq!(sim_report.episodes, 3, "{sim_report:?}");
    assert!(
        sim_report.outcomes.iter().all(|o| o.outcome != "collided"),
        "the AV stays safe: {:?}",
        sim_report.outcomes
    );
    let latents = latents.lock().unwrap().clone();
    let actions = actions.lock().unwrap().clone();
    let with_latents = |from: Instant, to: Instant| {
        let window: Vec<u64> = actions.iter().filter(|(t, _)| *t > from && *t < to).map(|(_, s)| *s).collect();
        let covered = window.iter().filter(|s| latents.iter().any(|(_, l)| l == *s)).count();
        (window.len(), covered)
    };
    let (during, covered_during) = with_latents(killed_at + Duration::from_millis(300), restarted_at);
    assert!(
        during >= 3 && covered_during == 0,
        "decisions without the DPL node: {during}, with latents {covered_during}"
    );
    assert!(planner_report.missing_priors >= during as u64, "each of them flagged and counted: {planner_report:?}");
    let (after, covered_after) = with_latents(restarted_at + Duration::from_secs(3), Instant::now());
    assert!(
        after >= 5 && covered_after * 10 >= after * 9,
        "latents again after the restart: {covered_after} of {after}"
    );
}

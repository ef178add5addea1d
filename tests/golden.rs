//! Bag regression: the golden bags under `bags/golden/` against their remake by `regress` and a
//! fresh simulation, against a replay over DDS, and a DDS launch's recording against the
//! in-process pipeline.

use socialdrive_bags::BagReader;
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg;
use socialdrive_msgs::visualization_msgs::MarkerArray;
use socialdrive_planner::lockstep::{AvPlanner, PipelineMessage, PipelineOptions, run_lockstep, run_pipeline_with};
use socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND;
use socialdrive_ros::testing::in_loopback_netns;
use socialdrive_ros::{ContextConfig, PlayConfig, RosArgs, RosNode, Shutdown};
use socialdrive_sim::SimConfig;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/golden").join(name)
}

/// Every message of a topic of a bag, decoded, in order.
fn topic<M: RosMessage>(bag: &BagReader, name: &str) -> Vec<M> {
    bag.messages::<M>(name).map(|r| r.expect("intact golden bag").1).collect()
}

/// The messages of the lockstep run, split by topic.
#[derive(Default)]
struct Streams {
    clock: Vec<socialdrive_msgs::rosgraph_msgs::Clock>,
    states: Vec<msg::VehicleStateArray>,
    control: Vec<msg::ControlCommand>,
    action: Vec<msg::HighLevelAction>,
    step: Vec<msg::StepOutcome>,
    trajectories: Vec<msg::HvTrajectoryArray>,
    ground_truth: Vec<msg::GroundTruthArray>,
}

fn lockstep(seed: u64, episodes: u32) -> Streams {
    let mut s = Streams::default();
    run_lockstep(SimConfig { seed, ..Default::default() }, episodes, DEFAULT_CRUISE_BAND, |m| match m {
        PipelineMessage::Clock(x) => s.clock.push(x),
        PipelineMessage::VehicleStates(x) => s.states.push(x),
        PipelineMessage::Control(x) => s.control.push(x),
        PipelineMessage::Action(x) => s.action.push(x),
        PipelineMessage::Step(x) => s.step.push(x),
        PipelineMessage::HvTrajectories(x) => s.trajectories.push(x),
        PipelineMessage::GroundTruth(x) => s.ground_truth.push(x),
        PipelineMessage::Latents(_) => unreachable!("the rule-based pipeline runs no DPL encoder"),
        PipelineMessage::Markers(_) | PipelineMessage::MapMarkers(_) | PipelineMessage::AttentionMarkers(_) => {
            unreachable!("run_lockstep emits no markers")
        }
    })
    .unwrap();
    s
}

/// Sync mode re-publishes states (and the planner its answer) while waiting: a recording may
/// hold a message twice in a row. Drop such repeats.
fn dedup<M: PartialEq>(mut v: Vec<M>) -> Vec<M> {
    v.dedup();
    v
}

fn assert_same<M: PartialEq + std::fmt::Debug>(what: &str, got: &[M], want: &[M]) {
    assert_eq!(got.len(), want.len(), "{what}: {} messages, expected {}", got.len(), want.len());
    if let Some(k) = got.iter().zip(want).position(|(a, b)| a != b) {
        panic!("{what}: message {k} differs:\n got  {:?}\n want {:?}", got[k], want[k]);
    }
}

/// What a user's CI runs: `socialdrive regress bags/golden/seed0`, the bag remade from its own
/// metadata and compared topic by topic, field by field, exactly.
#[test]
fn golden_bag_passes_regress() {
    let report =
        socialdrive::regress::regress(&golden("seed0"), &socialdrive::regress::RegressOptions::default()).unwrap();
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
    assert_eq!(report.diff.topics.len(), 9, "every topic of a recording, the scene topics included");
    assert!(report.diff.topics.iter().all(|t| t.count_a > 0 && t.count_a == t.count_b));
    assert_eq!((report.command.as_str(), report.seed, report.episodes), ("rollout", 0, 1));
    let ends = &report.outcomes_golden;
    assert_eq!(ends.len(), 1);
    assert!(ends[0].arrived && !ends[0].collided && ends[0].steps == 64, "{ends:?}");
    assert!((ends[0].duration_s - 12.8).abs() < 1e-9);
}

#[test]
fn golden_bag_equals_a_fresh_simulation_of_its_seed() {
    let bag = BagReader::open(golden("seed0")).unwrap();
    let want = lockstep(0, 1);
    assert_same("/clock", &topic(&bag, "/clock"), &want.clock);
    assert_same("/simulator/vehicle_states", &topic(&bag, "/simulator/vehicle_states"), &want.states);
    assert_same("/planner/control", &topic(&bag, "/planner/control"), &want.control);
    assert_same("/planner/action", &topic(&bag, "/planner/action"), &want.action);
    assert_same("/simulator/step", &topic(&bag, "/simulator/step"), &want.step);
    assert_same("/simulator/hv_trajectories", &topic(&bag, "/simulator/hv_trajectories"), &want.trajectories);
    assert_same("/simulator/ground_truth", &topic(&bag, "/simulator/ground_truth"), &want.ground_truth);
    // The episode itself, as the README of the golden bags states it.
    let last = want.step.last().unwrap();
    assert!(last.done && last.arrived && last.step == 64, "{last:?}");
}

#[test]
fn replaying_the_golden_bag_delivers_every_step_to_a_subscriber() {
    if in_loopback_netns("replaying_the_golden_bag_delivers_every_step_to_a_subscriber") {
        return;
    }
    let bag_path = golden("seed0");
    let want: Vec<msg::StepOutcome> = topic(&BagReader::open(&bag_path).unwrap(), "/simulator/step");
    let context = ContextConfig::from_env().unwrap().create().unwrap();
    let mut node = RosNode::new(&context, "golden_listener", &RosArgs::default()).unwrap();
    let steps = node.subscription::<msg::StepOutcome>("/simulator/step", &socialdrive_ros::qos::state()).unwrap();
    let clock =
        node.subscription::<socialdrive_msgs::rosgraph_msgs::Clock>("/clock", &socialdrive_ros::qos::clock()).unwrap();
    let player = std::thread::spawn(move || {
        // At rate 0 the whole bag goes out in milliseconds, so a reader that matches the
        // player's writers late gets nothing of a volatile topic. The player waits for a
        // reader of each topic's type (not ros2-client's stray `/clock` reader of
        // builtin_interfaces/Time, nodes/ros/README.md), then settles for the listener to
        // match its writers in turn: 1 s, since a loaded CI machine once missed /clock.
        let config =
            PlayConfig { bag: bag_path, rate: 0.0, match_settle: Duration::from_secs(1), ..Default::default() };
        socialdrive_ros::play(&config, &Shutdown::new())
    });
    let mut got = Vec::new();
    let mut clocks = 0;
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while (got.len() < want.len() || clocks == 0) && std::time::Instant::now() < deadline {
        if let Some(m) = steps.recv_timeout(Duration::from_millis(10)) {
            got.push(m);
        }
        while clock.try_recv().is_some() {
            clocks += 1;
        }
    }
    let report = player.join().unwrap().expect("the golden bag plays");
    assert!(report.published >= 64 * 3, "{report:?}");
    assert_same("/simulator/step replayed", &got, &want);
    assert!(clocks > 0, "the player publishes /clock");
}

#[test]
fn a_dds_launch_recording_equals_the_in_process_pipeline() {
    if in_loopback_netns("a_dds_launch_recording_equals_the_in_process_pipeline") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("launch");
    let options = socialdrive::launch::LaunchOptions {
        episodes: 2,
        seed: Some(3),
        real_time_factor: 0.0,
        record: Some(bag_dir.clone()),
        ros: RosArgs::default(),
        policy: "rule".into(),
        dpl_weights: None,
        planner_overrides: Vec::new(),
    };
    let report = socialdrive::launch::launch(&options).unwrap();
    assert_eq!(report.sim.timeouts, 0);
    let bag = BagReader::open(&bag_dir).unwrap();
    let want = lockstep(3, 2);
    assert_same("/simulator/step", &topic(&bag, "/simulator/step"), &want.step);
    assert_same("/simulator/vehicle_states", &dedup(topic(&bag, "/simulator/vehicle_states")), &want.states);
    assert_same("/planner/control", &dedup(topic(&bag, "/planner/control")), &want.control);
    assert_same("/planner/action", &dedup(topic(&bag, "/planner/action")), &want.action);
    assert_same("/simulator/hv_trajectories", &topic(&bag, "/simulator/hv_trajectories"), &want.trajectories);
    assert_same("/simulator/ground_truth", &topic(&bag, "/simulator/ground_truth"), &want.ground_truth);
    assert_same("/clock", &dedup(topic(&bag, "/clock")), &want.clock);
    // The scene the simulator node publishes is the pipeline's, marker for marker.
    let (mut vehicles, mut map) = (Vec::new(), Vec::new());
    let config = SimConfig { seed: 3, ..Default::default() };
    let mut planner = AvPlanner::rule(&config, DEFAULT_CRUISE_BAND);
    run_pipeline_with(config, 2, &mut planner, None, PipelineOptions { markers: true, ..Default::default() }, |m| {
        match m {
            PipelineMessage::Markers(x) => vehicles.push(x),
            PipelineMessage::MapMarkers(x) => map.push(x),
            _ => {}
        }
    })
    .unwrap();
    assert_eq!(vehicles.len(), want.states.len());
    assert_same("/simulator/markers", &topic::<MarkerArray>(&bag, "/simulator/markers"), &vehicles);
    assert_same("/simulator/map_markers", &topic::<MarkerArray>(&bag, "/simulator/map_markers"), &map);
    // And the QoS the recorder stored is what in-process bags store.
    for t in bag.topics() {
        let expected = socialdrive_ros::recorder::qos_map::socialdrive_bag_qos(&t.name, &t.type_name).unwrap();
        assert_eq!(t.qos, vec![expected], "{}", t.name);
    }
    // The recording says how to remake it, and `regress` remakes it in-process, exactly.
    let report = socialdrive::regress::regress(&bag_dir, &socialdrive::regress::RegressOptions::default()).unwrap();
    assert_eq!((report.command.as_str(), report.seed, report.episodes), ("launch", 3, 2));
    assert!(report.passed(), "{}", socialdrive::regress::format_report(&report));
}

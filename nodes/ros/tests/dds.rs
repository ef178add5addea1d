//! DDS tests of the simulator and planner nodes, each in its own loopback-only network
//! namespace (see `socialdrive_ros::testing`).

use ros2_client::QosProfile;
use ros2_client::qos::{History, WhenFull};
use socialdrive_msgs::msg::{StepOutcome, VehicleState, VehicleStateArray};
use socialdrive_msgs::std_msgs::Header;
use socialdrive_planner::PlannerDriver;
use socialdrive_ros::testing::{in_loopback_netns, init_test_logs, ros_args_with};
use socialdrive_ros::{ContextConfig, RosArgs, RosNode, Shutdown, SimRunOptions, run_in_threads};
use socialdrive_sim::kinematics::Control;
use socialdrive_sim::{AvCommand, SimConfig, Simulator, convert};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

mod capture;
mod peers;

/// Collects every message of `/simulator/vehicle_states` and `/simulator/step` until stopped.
struct Observer {
    states: Arc<Mutex<Vec<VehicleStateArray>>>,
    steps: Arc<Mutex<Vec<StepOutcome>>>,
    stop: Shutdown,
    thread: Option<JoinHandle<()>>,
}

impl Observer {
    fn start() -> Self {
        let states = Arc::new(Mutex::new(Vec::new()));
        let steps = Arc::new(Mutex::new(Vec::new()));
        let stop = Shutdown::new();
        let (st, sp, s) = (states.clone(), steps.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let ctx = ContextConfig::from_env().unwrap().create().unwrap();
            let mut node = RosNode::new(&ctx, "observer", &RosArgs::default()).unwrap();
            // Deep history: the test must see every message.
            let qos = QosProfile::subscription_default()
                .reliability_reliable(WhenFull::Block)
                .history(History::KeepLast { depth: 10 });
            let a = node.subscription::<VehicleStateArray>("/simulator/vehicle_states", &qos).unwrap();
            let b = node.subscription::<StepOutcome>("/simulator/step", &qos).unwrap();
            while !s.requested() {
                while let Some(m) = b.try_recv() {
                    sp.lock().unwrap().push(m);
                }
                if let Some(m) = a.recv_timeout(Duration::from_millis(2)) {
                    st.lock().unwrap().push(m);
                }
            }
            while let Some(m) = b.try_recv() {
                sp.lock().unwrap().push(m);
            }
            while let Some(m) = a.try_recv() {
                st.lock().unwrap().push(m);
            }
        });
        Self { states, steps, stop, thread: Some(thread) }
    }

    fn finish(mut self) -> (Vec<VehicleStateArray>, Vec<StepOutcome>) {
        std::thread::sleep(Duration::from_millis(300));
        self.stop.request();
        self.thread.take().unwrap().join().unwrap();
        (std::mem::take(&mut self.states.lock().unwrap()), std::mem::take(&mut self.steps.lock().unwrap()))
    }
}

fn without_header<T: Clone>(m: &T, header: impl Fn(&mut T) -> &mut Header) -> T {
    let mut m = m.clone();
    *header(&mut m) = Header::default();
    m
}

/// The in-process loop: states before every sub-step and every step outcome.
fn in_process(config: SimConfig, episodes: u32) -> (Vec<VehicleStateArray>, Vec<StepOutcome>) {
    let phi = config.reward.phi;
    let base = config.seed;
    let mut sim = Simulator::new(config).unwrap();
    let (mut states, mut steps) = (Vec::new(), Vec::new());
    for k in 0..episodes {
        if k > 0 {
            sim.reset(base + u64::from(k));
        }
        let mut driver = PlannerDriver::new(&sim);
        loop {
            states.push(convert::vehicle_states(&sim, Default::default()));
            if let Some(out) = sim.advance(&mut driver) {
                let m = convert::step_outcome(&out, phi, Default::default());
                steps.push(without_header(&m, |m| &mut m.header));
                if out.done {
                    break;
                }
            }
        }
    }
    (states, steps)
}

#[test]
fn sync_mode_over_dds_equals_the_in_process_loop() {
    if in_loopback_netns("sync_mode_over_dds_equals_the_in_process_loop") {
        return;
    }
    init_test_logs();
    let seed = 11u64;
    let sim_args = ros_args_with(&[
        ("seed", "11"),
        ("node.episodes", "2"),
        ("node.real_time_factor", "0"),
        ("node.synchronous", "true"),
        ("node.startup_timeout", "20"),
    ]);
    let observer = Observer::start();
    let options = SimRunOptions { min_state_subscribers: 2, ..Default::default() };
    let (report, planner) = run_in_threads(&sim_args, &RosArgs::default(), &Shutdown::new(), &options).unwrap();
    let (states, steps) = observer.finish();
    assert_eq!(report.episodes, 2);
    assert_eq!(report.timeouts, 0, "{report:?}");
    assert_eq!(planner.resets, 1, "one reset, at the second episode: {planner:?}");

    let (ref_states, ref_steps) = in_process(SimConfig { seed, ..SimConfig::default() }, 2);
    let steps: Vec<_> = steps.iter().map(|s| without_header(s, |m| &mut m.header)).collect();
    let ids = |v: &[StepOutcome]| v.iter().map(|s| (s.episode, s.step, s.done)).collect::<Vec<_>>();
    assert_eq!(ids(&steps), ids(&ref_steps), "{report:?}, {} states vs {}", states.len(), ref_states.len());
    assert!(steps.iter().filter(|s| s.done).count() == 2);
    for (i, (a, b)) in steps.iter().zip(&ref_steps).enumerate() {
        assert_eq!(a, b, "step outcome {i} differs");
    }
    // Every sub-step's states, bit for bit (each published once: no re-sends were needed).
    assert_eq!(states.len(), ref_states.len());
    for (i, (a, b)) in states.iter().zip(&ref_states).enumerate() {
        assert_eq!(a.vehicles, b.vehicles, "states of sub-step {i} differ");
    }
    // Stamps are sim time, increasing over both episodes.
    assert!(
        states
            .windows(2)
            .all(|w| convert::nanos_from_time(&w[0].header.stamp) < convert::nanos_from_time(&w[1].header.stamp))
    );
}

fn av_speed(s: &VehicleStateArray) -> f64 {
    s.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV).map(|v| v.speed).unwrap()
}

/// The first of each run of messages with one stamp (sync mode re-sends states while waiting).
fn distinct_stamps(states: &[VehicleStateArray]) -> Vec<&VehicleStateArray> {
    let mut firsts: Vec<&VehicleStateArray> = Vec::new();
    for s in states {
        if firsts.last().is_none_or(|l| l.header.stamp != s.header.stamp) {
            firsts.push(s);
        }
    }
    firsts
}

#[test]
fn without_a_planner_the_sync_simulator_times_out_and_the_av_stops() {
    if in_loopback_netns("without_a_planner_the_sync_simulator_times_out_and_the_av_stops") {
        return;
    }
    init_test_logs();
    let observer = Observer::start();
    let sim_args = ros_args_with(&[
        ("seed", "5"),
        ("node.real_time_factor", "0"),
        ("node.sync_timeout", "0.03"),
        ("node.resend_period", "0.01"),
        ("node.startup_timeout", "3"),
    ]);
    let options = SimRunOptions { max_substeps: Some(45), min_state_subscribers: 1, ..Default::default() };
    let started = Instant::now();
    let report = socialdrive_ros::launch::simulator(&sim_args, &Shutdown::new(), &options).unwrap();
    assert!(started.elapsed() < Duration::from_secs(15), "the simulator must never hang");
    let (states, _) = observer.finish();
    assert_eq!(report.substeps, 45);
    assert_eq!(report.timeouts, 45, "{report:?}");
    let firsts = distinct_stamps(&states);
    assert_eq!(firsts.len(), 45);
    // What the node must have done: hold the last command (none yet: zero) on the first
    // timeout, brake on every later one. The same commands in-process give the same states,
    // bit for bit; holding differs from braking in the very first sub-step.
    let mut sim = Simulator::new(SimConfig { seed: 5, ..SimConfig::default() }).unwrap();
    let brake = Control { acceleration: -sim.config().behavior.max_braking, steering: 0.0 };
    let spp = sim.config().substeps_per_step();
    for (k, got) in firsts.iter().enumerate() {
        assert_eq!(got.vehicles, convert::vehicle_states(&sim, Default::default()).vehicles, "sub-step {k}");
        let control = if k == 0 { Control::default() } else { brake };
        sim.substep(Some(AvCommand { control, committed: None }));
        if (k + 1) % spp == 0 {
            sim.end_step();
        }
    }
    let (v0, v1) = (av_speed(firsts[0]), av_speed(firsts[1]));
    assert!(v0 > 3.0 && v1 == v0, "the first timeout holds the zero command: {v0} → {v1}");
    let last = av_speed(firsts[44]);
    assert!(last.abs() < 1e-6, "after 3 s of braking the AV stands still, speed {last}");
}

mod raw {
    //! Garbage on a typed topic, through RustDDS directly.
    use bytes::Bytes;
    use rustdds::RepresentationIdentifier;
    use rustdds::no_key::SerializerAdapter;

    pub struct Raw(pub Vec<u8>);
    pub struct RawAdapter;

    impl SerializerAdapter<Raw> for RawAdapter {
        type Error = std::io::Error;
        fn output_encoding() -> RepresentationIdentifier {
            RepresentationIdentifier::CDR_LE
        }
        fn to_bytes(value: &Raw) -> Result<Bytes, Self::Error> {
            Ok(Bytes::from(value.0.clone()))
        }
    }
}

#[test]
fn malformed_commands_are_skipped_and_the_simulator_keeps_stepping() {
    if in_loopback_netns("malformed_commands_are_skipped_and_the_simulator_keeps_stepping") {
        return;
    }
    init_test_logs();
    let stop = Shutdown::new();
    let garbage = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let ctx = ContextConfig::from_env().unwrap().create().unwrap();
            let dp = ctx.domain_participant();
            let qos = rustdds::QosPolicies::from(&socialdrive_ros::qos::control());
            let topic = dp
                .create_topic(
                    "rt/planner/control".into(),
                    "socialdrive_msgs::msg::dds_::ControlCommand_".into(),
                    &qos,
                    rustdds::TopicKind::NoKey,
                )
                .unwrap();
            let publisher = dp.create_publisher(&qos).unwrap();
            let writer = publisher.create_datawriter_no_key::<raw::Raw, raw::RawAdapter>(&topic, None).unwrap();
            let mut sent = 0u32;
            while !stop.requested() {
                // Too short for a header; then a std_msgs/String "hello" on the same topic.
                let bytes =
                    if sent.is_multiple_of(2) { vec![0xde, 0xad] } else { b"\x06\x00\x00\x00hello\x00".to_vec() };
                let _ = writer.write(raw::Raw(bytes), None);
                sent += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
            sent
        })
    };
    let sim_args = ros_args_with(&[
        ("seed", "2"),
        ("node.real_time_factor", "6"),
        ("node.startup_timeout", "20"),
        ("node.sync_timeout", "2"),
    ]);
    let observer = Observer::start();
    let options = SimRunOptions { min_state_subscribers: 2, ..Default::default() };
    let (report, _) = run_in_threads(&sim_args, &RosArgs::default(), &Shutdown::new(), &options).unwrap();
    let (states, steps) = observer.finish();
    stop.request();
    let sent = garbage.join().unwrap();
    assert!(sent > 10);
    assert_eq!(report.episodes, 1);
    assert!(report.malformed_commands >= 5, "garbage must reach the node and be skipped: {report:?}");
    assert_eq!(report.timeouts, 0, "real commands still arrive: {report:?}");
    // The same episode as without the garbage: every step outcome and every sub-step's states.
    let (ref_states, ref_steps) = in_process(SimConfig { seed: 2, ..SimConfig::default() }, 1);
    let steps: Vec<_> = steps.iter().map(|s| without_header(s, |m| &mut m.header)).collect();
    assert_eq!(steps, ref_steps, "step outcomes differ from the run without garbage");
    let states = distinct_stamps(&states);
    assert_eq!(states.len(), ref_states.len());
    for (i, (a, b)) in states.iter().zip(&ref_states).enumerate() {
        assert_eq!(a.vehicles, b.vehicles, "states of sub-step {i} differ from the run without garbage");
    }
}

fn python() -> String {
    std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// What a braking peer (`brake` mode of the C/C++ peers, `cyclone_peer.py`) reported, `v`,
/// against the same run in-process with seed `seed`: per state the AV's speed, the vehicle
/// count and the stamp, bit for bit, while every command brakes at 6 m/s²; the header's
/// frame_id decoded.
fn assert_braked_from_the_start(v: &serde_json::Value, n: u64, seed: u64) {
    let line = v.to_string();
    let mut sim = Simulator::new(SimConfig { seed, ..SimConfig::default() }).unwrap();
    let speeds: Vec<f64> = v["speeds"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let counts: Vec<u64> = v["counts"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    let stamps: Vec<u64> = v["stamps"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    assert_eq!(v["frame_ids"], serde_json::json!([convert::FRAME_ID]), "the header's string decoded: {line}");
    let brake = socialdrive_sim::kinematics::Control { acceleration: -6.0, steering: 0.0 };
    let spp = sim.config().substeps_per_step();
    for k in 0..n as usize {
        let av = sim.av().unwrap().state.speed;
        assert_eq!(speeds[k], av, "AV speed at sub-step {k}");
        assert_eq!(counts[k] as usize, sim.vehicles().len());
        assert_eq!(stamps[k], convert::nanos_from_time(&convert::time_from_secs(sim.time())), "stamp of sub-step {k}");
        sim.substep(Some(socialdrive_sim::AvCommand { control: brake, committed: None }));
        if (k + 1) % spp == 0 {
            sim.end_step();
        }
    }
    assert!(speeds[0] > 3.0 && speeds[n as usize - 1] == 0.0, "braking stops the AV: {speeds:?}");
}

#[test]
fn a_cyclone_dds_peer_decodes_the_states_and_brakes_the_av() {
    if in_loopback_netns("a_cyclone_dds_peer_decodes_the_states_and_brakes_the_av") {
        return;
    }
    init_test_logs();
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scripts = here.join("tests/python");
    let msgs = here.join("../../msgs");
    let py = python();
    let check = std::process::Command::new(&py).args(["-c", "import cyclonedds"]).output();
    match check {
        Ok(o) if o.status.success() => {}
        _ => panic!(
            "Python with the `cyclonedds` module is needed (interpreter `{py}`): \
             python3 -m venv /tmp/sd-venv && /tmp/sd-venv/bin/pip install -r {} && \
             SOCIALDRIVE_PYTHON=/tmp/sd-venv/bin/python cargo test -p socialdrive_ros",
            scripts.join("requirements.txt").display()
        ),
    }
    let n = 45;
    let peer = std::process::Command::new(&py)
        .arg(scripts.join("cyclone_peer.py"))
        .args([msgs.to_str().unwrap(), &n.to_string(), "40", "6.0"])
        .current_dir(&scripts)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let sim_args = ros_args_with(&[
        ("seed", "4"),
        ("node.real_time_factor", "0"),
        ("node.startup_timeout", "30"),
        ("node.sync_timeout", "2"),
    ]);
    let options = SimRunOptions { max_substeps: Some(n), ..Default::default() };
    let report = socialdrive_ros::launch::simulator(&sim_args, &Shutdown::new(), &options).unwrap();
    let out = peer.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().expect("the peer prints a JSON line");
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    assert_eq!(v["received"].as_u64().unwrap(), n, "{line}");
    assert_eq!(report.timeouts, 0, "the Cyclone peer answered every sub-step: {report:?}");
    assert_braked_from_the_start(&v, n, 4);
    let counts: Vec<u64> = v["counts"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    let stamps: Vec<u64> = v["stamps"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    // The scene decoded by Cyclone too: per sub-step a DELETEALL, a box and a label per vehicle,
    // stamped like the states. The simulator waits only for the peer's state reader, so the
    // (volatile) markers reader may match a few sub-steps late: the arrays it got are the last
    // ones, in order.
    let marker_counts: Vec<u64> = v["marker_counts"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    let marker_stamps: Vec<u64> = v["marker_stamps"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    let missed = (n as usize).checked_sub(marker_counts.len()).expect("no more arrays than sub-steps");
    assert!(missed <= 10, "the peer decoded {} marker arrays of {n}: {line}", marker_counts.len());
    assert_eq!(marker_stamps, stamps[missed..]);
    for (m, c) in marker_counts.iter().zip(&counts[missed..]) {
        assert_eq!(*m, 1 + 2 * c, "{line}");
    }
}

/// Issue 13 §5: a C or C++ peer on another DDS implementation (`tests/peers`, types built
/// from the IDL our code generator emits) in the planner's place: it decodes every state and
/// answers with full braking, and the simulator steps on its commands — the AV stops.
fn a_native_peer_decodes_the_states_and_brakes_the_av(peer: &peers::Peer) {
    let n = 45u64;
    let child = peer.spawn(&["brake", &n.to_string(), "40", "6.0"]);
    // Fast DDS matches our endpoints about a second after we match its own, so its first
    // answers may be lost: the simulator's re-sends (every 0.1 s) repair that well within a
    // 5 s wait.
    let sim_args = ros_args_with(&[
        ("seed", "4"),
        ("node.real_time_factor", "0"),
        ("node.startup_timeout", "30"),
        ("node.sync_timeout", "5"),
    ]);
    let options = SimRunOptions { max_substeps: Some(n), ..Default::default() };
    let report = socialdrive_ros::launch::simulator(&sim_args, &Shutdown::new(), &options).unwrap();
    let v = peer.result(child);
    assert_eq!(v["received"].as_u64().unwrap(), n, "{}: {v}", peer.name);
    assert_eq!(report.substeps, n, "{report:?}");
    assert_eq!(report.timeouts, 0, "the {} peer answered every sub-step: {report:?}", peer.name);
    assert_braked_from_the_start(&v, n, 4);
}

#[test]
fn a_fast_dds_cpp_peer_decodes_the_states_and_brakes_the_av() {
    let peer = peers::fastdds();
    if in_loopback_netns("a_fast_dds_cpp_peer_decodes_the_states_and_brakes_the_av") {
        return;
    }
    init_test_logs();
    a_native_peer_decodes_the_states_and_brakes_the_av(&peer);
}

#[test]
fn a_cyclone_dds_c_peer_decodes_the_states_and_brakes_the_av() {
    let peer = peers::cyclone();
    if in_loopback_netns("a_cyclone_dds_c_peer_decodes_the_states_and_brakes_the_av") {
        return;
    }
    init_test_logs();
    a_native_peer_decodes_the_states_and_brakes_the_av(&peer);
}

/// `cargo test --release -p socialdrive_ros --test dds -- --ignored --nocapture bench`
#[test]
#[ignore = "a benchmark: run on purpose"]
fn bench_dds_round_trip() {
    if in_loopback_netns("bench_dds_round_trip") {
        return;
    }
    let r = socialdrive_ros::bench_dds(&socialdrive_ros::DdsBenchConfig::default()).unwrap();
    println!("dds round trip: {r:?}");
    assert_eq!(r.timeouts, 0);
}

/// Issue 13 §4: a recorder started before the simulator, a run as fast as possible. With
/// `node.min_subscribers: 1` the simulator waits until the recorder reads every one of its
/// topics (besides the planner), so the bag holds every message the simulator sent.
#[test]
fn a_recorder_started_first_gets_every_message_of_a_fast_run() {
    if in_loopback_netns("a_recorder_started_first_gets_every_message_of_a_fast_run") {
        return;
    }
    init_test_logs();
    let dir = tempfile::tempdir().unwrap();
    let config = socialdrive_ros::RecordConfig {
        output: dir.path().join("bag"),
        all: true,
        discovery_interval: Duration::from_millis(20),
        max_duration: Some(Duration::from_secs(60)),
        ..Default::default()
    };
    let stop = Shutdown::new();
    let recorder = {
        let stop = stop.clone();
        std::thread::spawn(move || socialdrive_ros::record(&config, &stop))
    };
    let sim_args = ros_args_with(&[
        ("seed", "3"),
        ("node.episodes", "2"),
        ("node.real_time_factor", "0"),
        ("node.min_subscribers", "1"),
        ("node.startup_timeout", "20"),
    ]);
    let started = Instant::now();
    let (report, _) =
        run_in_threads(&sim_args, &RosArgs::default(), &Shutdown::new(), &SimRunOptions::default()).unwrap();
    assert!(started.elapsed() < Duration::from_secs(40), "bounded wait");
    // The simulator lingers after its last message; give the recorder a moment to write it.
    std::thread::sleep(Duration::from_millis(300));
    stop.request();
    let summary = recorder.join().unwrap().unwrap();
    assert_eq!(report.episodes, 2);
    assert_eq!(report.timeouts, 0, "{report:?}");
    let count = |t: &str| summary.topic_message_counts.get(t).copied().unwrap_or(0);
    let starts = u64::from(report.episodes);
    assert_eq!(count("/clock"), report.substeps, "{summary:?}");
    assert_eq!(count("/simulator/step"), report.policy_steps, "{summary:?}");
    assert_eq!(count("/simulator/hv_trajectories"), report.policy_steps + starts, "{summary:?}");
    assert_eq!(count("/simulator/ground_truth"), report.policy_steps + starts, "{summary:?}");
    // States may be re-sent while waiting for a command: every sub-step's stamp is there,
    // the very first one included.
    let reader = socialdrive_bags::BagReader::open(dir.path().join("bag")).unwrap();
    let states: Vec<VehicleStateArray> =
        reader.messages::<VehicleStateArray>("/simulator/vehicle_states").map(|m| m.unwrap().1).collect();
    assert_eq!(distinct_stamps(&states).len() as u64, report.substeps);
    assert_eq!(convert::nanos_from_time(&states[0].header.stamp), 0);
}

/// Issue 13 §4 with the stack that showed the problem: a Fast DDS C++ recorder of the
/// simulator's topics (`peers/fastdds/peer.cpp`, mode `record`) started before a fast run.
/// Fast DDS matches its readers about a second after discovery; with `node.min_subscribers: 1`
/// the simulator waits until it has matched the peer's readers, then `node.match_settle` (the
/// default, 1.5 s) for the peer to match its writers in turn, so the peer gets every message
/// the simulator sent. Without the pause the simulator once started 40 ms after the peer's
/// readers showed up (CI) and the peer got nothing of the 0.1 s run.
#[test]
fn a_fast_dds_recorder_started_first_gets_every_message_of_a_fast_run() {
    let peer = peers::fastdds();
    if in_loopback_netns("a_fast_dds_recorder_started_first_gets_every_message_of_a_fast_run") {
        return;
    }
    init_test_logs();
    let child = peer.spawn(&["record", "60", "1.5"]);
    let sim_args = ros_args_with(&[
        ("seed", "3"),
        ("node.episodes", "2"),
        ("node.real_time_factor", "0"),
        ("node.min_subscribers", "1"),
        ("node.startup_timeout", "20"),
    ]);
    let started = Instant::now();
    let (report, _) =
        run_in_threads(&sim_args, &RosArgs::default(), &Shutdown::new(), &SimRunOptions::default()).unwrap();
    assert!(started.elapsed() < Duration::from_secs(40), "bounded wait");
    let v = peer.result(child);
    assert_eq!(report.episodes, 2);
    assert_eq!(report.timeouts, 0, "{report:?}");
    let starts = u64::from(report.episodes);
    let count = |t: &str| v[t].as_u64().unwrap();
    assert_eq!(count("clock"), report.substeps, "{v}");
    assert_eq!(count("step"), report.policy_steps, "{v}");
    assert_eq!(count("hv_trajectories"), report.policy_steps + starts, "{v}");
    assert_eq!(count("ground_truth"), report.policy_steps + starts, "{v}");
    // States may be re-sent while waiting for a command: every sub-step's stamp is there,
    // the very first one included.
    let mut stamps: Vec<u64> = v["stamps"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    assert_eq!(stamps.first(), Some(&0), "the first state arrived");
    stamps.dedup();
    assert_eq!(stamps.len() as u64, report.substeps, "{report:?}");
}

/// Issue 13 §1: a parameter client on Cyclone DDS (`tests/python/param_client.py`) lists,
/// gets, describes and sets the simulator's parameters while it runs, as `ros2 param` would.
#[test]
fn a_cyclone_dds_client_uses_the_simulators_parameter_services() {
    if in_loopback_netns("a_cyclone_dds_client_uses_the_simulators_parameter_services") {
        return;
    }
    init_test_logs();
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scripts = here.join("tests/python");
    let py = python();
    let check = std::process::Command::new(&py).args(["-c", "import cyclonedds"]).output();
    assert!(
        matches!(&check, Ok(o) if o.status.success()),
        "Python with the `cyclonedds` module is needed (interpreter `{py}`): python3 -m venv /tmp/sd-venv && \
         /tmp/sd-venv/bin/pip install -r {} && SOCIALDRIVE_PYTHON=/tmp/sd-venv/bin/python cargo test -p socialdrive_ros",
        scripts.join("requirements.txt").display()
    );
    let mut client = std::process::Command::new(&py);
    client.arg(scripts.join("param_client.py")).current_dir(&scripts);
    a_parameter_client_uses_the_simulators_parameter_services(client);
}

/// Issue 13 §1: the same calls from a Fast DDS C++ client (`tests/peers/fastdds/param_client.cpp`,
/// on rcl_interfaces types generated from the Jazzy `.srv` files), with the request ids of
/// rmw_fastrtps: Jazzy's default RMW's `ros2 param`.
#[test]
fn a_fast_dds_client_uses_the_simulators_parameter_services() {
    let client = peers::fastdds_param_client();
    if in_loopback_netns("a_fast_dds_client_uses_the_simulators_parameter_services") {
        return;
    }
    init_test_logs();
    a_parameter_client_uses_the_simulators_parameter_services(std::process::Command::new(&client.exe));
}

/// Issue 13 §1: `log_level` changes a node's log filter while it runs, as `ros2 param set`
/// gives it (a Fast DDS C++ client, the recorder as the node, its logging set up as the nodes'
/// commands set it up); a value that is no filter is refused with the reason.
#[test]
fn a_fast_dds_client_changes_a_nodes_log_level_while_it_runs() {
    let client = peers::fastdds_param_client();
    if in_loopback_netns("a_fast_dds_client_changes_a_nodes_log_level_while_it_runs") {
        return;
    }
    socialdrive_ros::logging::init("info");
    assert!(!tracing::enabled!(tracing::Level::DEBUG) && tracing::enabled!(tracing::Level::INFO));
    let dir = tempfile::tempdir().unwrap();
    let config = socialdrive_ros::RecordConfig {
        output: dir.path().join("bag"),
        topics: vec!["/simulator/vehicle_states".into()],
        max_duration: Some(Duration::from_secs(40)),
        ..Default::default()
    };
    let stop = Shutdown::new();
    let recorder = {
        let stop = stop.clone();
        std::thread::spawn(move || socialdrive_ros::record(&config, &stop))
    };
    let set = |value: &str| client.result(client.spawn(&["set", "/socialdrive_recorder", "log_level", value, "20"]));
    let bad = set("info,socialdrive=[");
    let good = set("debug");
    let debug_after = tracing::enabled!(tracing::Level::DEBUG);
    stop.request();
    recorder.join().unwrap().unwrap();
    assert_eq!(bad["before"], serde_json::json!(["info"]), "{bad}");
    assert_eq!(bad["result"][0][0], false, "{bad}");
    let reason = bad["result"][0][1].as_str().unwrap();
    assert!(reason.contains("log_level") && reason.contains("is not a log filter"), "{bad}");
    assert_eq!(bad["after"], serde_json::json!(["info"]), "{bad}");
    assert_eq!(good["result"], serde_json::json!([[true, ""]]), "{good}");
    assert_eq!(good["after"], serde_json::json!(["debug"]), "{good}");
    assert!(debug_after, "debug events are enabled once the client set log_level");
}

/// Runs the simulator while `client NODE TIMEOUT_S` calls its parameter services, then checks
/// every answer the client printed (one JSON document, the same from both clients).
fn a_parameter_client_uses_the_simulators_parameter_services(mut client: std::process::Command) {
    let peer = client.args(["/simulator", "40"]).stdout(std::process::Stdio::piped()).spawn().unwrap();
    // Without an AV nothing waits for a planner. 150 sub-steps (10 s simulated) at a
    // real-time factor of 0.05 take 200 s; the client sets it to 0 once it is done.
    let overrides = [("seed", "4"), ("av.enabled", "false"), ("node.real_time_factor", "0.05")];
    let sim_args = ros_args_with(&overrides);
    let options = SimRunOptions { max_substeps: Some(150), ..Default::default() };
    let started = Instant::now();
    let report = socialdrive_ros::launch::simulator(&sim_args, &Shutdown::new(), &options).unwrap();
    let elapsed = started.elapsed();
    let out = peer.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.lines().last().expect("a JSON line")).unwrap();
    assert_eq!(report.substeps, 150);
    assert!(elapsed < Duration::from_secs(100), "the new real-time factor took effect: {elapsed:?}, {v}");

    // Every effective parameter, by its dotted name.
    let (node, sim) = socialdrive_ros::params::load_node_params::<socialdrive_ros::SimNodeConfig>(
        &[],
        &sim_args.param_overrides,
        "/simulator",
    )
    .unwrap();
    let mut expected: Vec<String> = socialdrive_params::flatten(&node).unwrap().into_iter().map(|(n, _)| n).collect();
    expected.extend(socialdrive_params::flatten(&sim).unwrap().into_iter().map(|(n, _)| n));
    // And the one every node has: the log filter.
    expected.push(socialdrive_ros::param_services::LOG_LEVEL.to_owned());
    expected.sort();
    let names: Vec<String> = serde_json::from_value(v["names"].clone()).unwrap();
    assert_eq!(names, expected, "{v}");
    assert!(names.contains(&"node.min_subscribers".to_owned()) && names.contains(&"reward.phi".to_owned()));
    let node_names: Vec<String> = serde_json::from_value(v["node_names"].clone()).unwrap();
    assert_eq!(node_names, expected.iter().filter(|n| n.starts_with("node.")).cloned().collect::<Vec<_>>());
    assert!(v["prefixes"].as_array().unwrap().contains(&serde_json::json!("node")));

    // get / get_types: rtf, episodes, control_topic, seed, an undeclared name.
    assert_eq!(v["values"], serde_json::json!([0.05, 1, "/planner/control", 4, null]), "{v}");
    assert_eq!(v["types"], serde_json::json!([3, 2, 4, 2, 0]), "{v}");

    // describe: the params file's comment with its unit, the range, read-only or not.
    let d = &v["descriptors"];
    assert_eq!(d[0]["type"], 3);
    assert_eq!(d[0]["read_only"], false);
    let description = d[0]["description"].as_str().unwrap();
    assert!(description.contains("as fast as possible [-]") && description.contains("Range: >= 0 [-]"), "{d}");
    assert_eq!(d[0]["floating_point_range"], serde_json::json!([[0.0, f64::MAX]]));
    assert_eq!(d[1]["read_only"], true);
    assert!(d[1]["additional_constraints"].as_str().unwrap().contains("read at start-up only"), "{d}");
    assert!(d[2]["description"].as_str().unwrap().contains("[rad]"), "{d}");
    assert_eq!(d[2]["floating_point_range"], serde_json::json!([[0.0, std::f64::consts::FRAC_PI_2]]));

    // Refused, each with its reason; out of range with the params file's own message.
    let mut bad = sim_args.param_overrides.clone();
    bad.push(("node.real_time_factor".into(), "-1.0".into()));
    let file_message =
        socialdrive_ros::params::load_node_params::<socialdrive_ros::SimNodeConfig>(&[], &bad, "/simulator")
            .unwrap_err()
            .to_string();
    assert!(file_message.contains("`node.real_time_factor` = -1: must be >= 0 [-]"), "{file_message}");
    let read_only =
        format!("parameter `node.episodes` is read-only: {}", socialdrive_ros::param_services::AT_START_ONLY);
    assert_eq!(
        v["refused"],
        serde_json::json!([
            [false, read_only],
            [false, file_message],
            [false, "parameter `node.real_time_factor` is of type double, setting it to integer is not allowed"],
            [false, "parameter `no.such` is not declared by this node"],
        ]),
        "{v}"
    );
    // Atomically: one read-only parameter refuses the whole set.
    assert_eq!(v["atomic_refused"][0], false);
    assert!(v["atomic_refused"][1].as_str().unwrap().contains("`seed` is read-only"), "{v}");
    assert_eq!(v["accepted"], serde_json::json!([true, ""]));
    assert_eq!(v["events"], serde_json::json!([{"node": "/simulator", "changed": [["node.real_time_factor", 0.0]]}]));
}

/// The README's topic table as (topic, the node its "from" column names), for the nodes as
/// they run in the node-graph test: the learned planner's topics are left out (the planner
/// there is the rule-based one).
fn readme_topic_writers() -> Vec<(String, String)> {
    let readme =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).unwrap();
    let start = readme.find("| topic | type | from | QoS |").expect("the README's topic table");
    let mut rows = Vec::new();
    for line in readme[start..].lines().skip(2).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let topic = cells[1].trim_matches('`').to_owned();
        let from = cells[3];
        let node = if from.starts_with("simulator") {
            "/simulator"
        } else if from.starts_with("planner") {
            "/planner"
        } else if from.starts_with("learned planner") {
            continue;
        } else if from.starts_with("DPL node") {
            "/dpl"
        } else if from.starts_with("trainer node") {
            "/trainer"
        } else {
            panic!("the README's topic table names an unknown node: {line}")
        };
        rows.push((topic, node.to_owned()));
    }
    assert!(rows.len() >= 11, "{rows:?}");
    rows
}

/// Issue 13 §2: what `ros2 node list` / `ros2 node info` read, checked by a Cyclone DDS reader
/// of `ros_discovery_info` (`tests/python/node_graph.py`): each node with the topics of its
/// readers and writers, against the README's topic table.
#[test]
fn a_cyclone_dds_reader_of_ros_discovery_info_sees_each_node_with_its_topics() {
    if in_loopback_netns("a_cyclone_dds_reader_of_ros_discovery_info_sees_each_node_with_its_topics") {
        return;
    }
    init_test_logs();
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scripts = here.join("tests/python");
    let py = python();
    let check = std::process::Command::new(&py).args(["-c", "import cyclonedds"]).output();
    assert!(matches!(&check, Ok(o) if o.status.success()), "Python with `cyclonedds` is needed (`{py}`)");
    let peer = std::process::Command::new(&py)
        .arg(scripts.join("node_graph.py"))
        .arg("9")
        .current_dir(&scripts)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The recorder (raw RustDDS readers) records every topic, and the player (raw writers)
    // plays a bag of one topic in a loop, while the simulator and planner run.
    let dir = tempfile::tempdir().unwrap();
    let played = dir.path().join("played");
    let mut w = socialdrive_bags::BagWriter::create(&played, Default::default()).unwrap();
    w.add_topic::<StepOutcome>("/replayed/step", &socialdrive_bags::QosProfile::reliable(10)).unwrap();
    for k in 0..20u64 {
        w.write("/replayed/step", k * 50_000_000, &StepOutcome::default()).unwrap();
    }
    w.finish().unwrap();
    let stop_bag_nodes = Shutdown::new();
    let recorder = {
        let config = socialdrive_ros::RecordConfig {
            output: dir.path().join("recorded"),
            all: true,
            discovery_interval: Duration::from_millis(20),
            max_duration: Some(Duration::from_secs(60)),
            ..Default::default()
        };
        let stop = stop_bag_nodes.clone();
        std::thread::spawn(move || socialdrive_ros::record(&config, &stop))
    };
    let player = {
        let config = socialdrive_ros::PlayConfig {
            bag: played,
            loop_playback: true,
            publish_clock: false,
            ..Default::default()
        };
        let stop = stop_bag_nodes.clone();
        std::thread::spawn(move || socialdrive_ros::play(&config, &stop))
    };
    // The DPL node (the shipped weights) and the trainer node (the shipped policy to start
    // from, an empty bag directory) live as long as the bag nodes.
    let models = here.join("../../models");
    let dpl = {
        let mut args = RosArgs::default();
        args.param_overrides.push(("node.weights".into(), models.join("dpl/dpl.safetensors").display().to_string()));
        let stop = stop_bag_nodes.clone();
        std::thread::spawn(move || socialdrive_ros::dpl_node::dpl_in_thread(&args, &stop, || {}))
    };
    let trainer = {
        let mut args = RosArgs::default();
        let live = dir.path().join("live");
        for (k, v) in [
            ("node.bag_dir", dir.path().join("bags")),
            ("node.weights", live.join("policy.safetensors")),
            ("node.initial_weights", models.join("policy/pa-ppo/policy.safetensors")),
            ("node.state", live.join("state.bin")),
        ] {
            args.param_overrides.push((k.into(), v.display().to_string()));
        }
        std::fs::create_dir_all(dir.path().join("bags")).unwrap();
        let stop = stop_bag_nodes.clone();
        std::thread::spawn(move || socialdrive_ros::trainer_node::trainer_in_thread(&args, &stop))
    };
    // 90 sub-steps in real time: the nodes live ~6 s while the reader listens.
    let sim_args = ros_args_with(&[("seed", "2"), ("node.startup_timeout", "20")]);
    let options = SimRunOptions { max_substeps: Some(90), ..Default::default() };
    let (report, _) = run_in_threads(&sim_args, &RosArgs::default(), &Shutdown::new(), &options).unwrap();
    assert_eq!(report.substeps, 90);
    stop_bag_nodes.request();
    let recorded = recorder.join().unwrap().unwrap();
    let play_report = player.join().unwrap().unwrap();
    let dpl_report = dpl.join().unwrap().unwrap();
    assert!(dpl_report.messages > 0, "{dpl_report:?}");
    trainer.join().unwrap().unwrap();
    assert!(play_report.published >= 20, "{play_report:?}");
    let out = peer.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let graph: serde_json::Value = serde_json::from_str(text.lines().last().expect("a JSON line")).unwrap();
    // As `ros2 node info` lists them: the ROS topics and services (DDS names `rt/`, `rq/`,
    // `rr/`), each once (ros2-client's node also holds a `/parameter_events` writer of its
    // own and the participant's `ros_discovery_info` writer).
    let topics = |node: &str, kind: &str| -> Vec<String> {
        let all: Vec<String> =
            serde_json::from_value(graph[node][kind].clone()).unwrap_or_else(|_| panic!("{node} {kind}: {graph}"));
        let ros: std::collections::BTreeSet<String> =
            all.into_iter().filter(|t| ["rt/", "rq/", "rr/"].iter().any(|p| t.starts_with(p))).collect();
        ros.into_iter().collect()
    };
    let services = |node: &str| -> Vec<String> {
        [
            "describe_parameters",
            "get_parameter_types",
            "get_parameters",
            "list_parameters",
            "set_parameters",
            "set_parameters_atomically",
        ]
        .iter()
        .map(|s| format!("rq{node}/{s}Request"))
        .collect()
    };
    let replies = |node: &str| -> Vec<String> {
        services(node).iter().map(|s| s.replacen("rq", "rr", 1).replace("Request", "Reply")).collect()
    };
    let sorted = |mut v: Vec<String>| {
        v.sort();
        v
    };
    // The README's topic table names the node that writes each topic: those are its writers,
    // with `/parameter_events` and its service replies.
    let table = readme_topic_writers();
    let writers = |node: &str| -> Vec<String> {
        let mut w: Vec<String> =
            table.iter().filter(|(_, n)| n == node).map(|(t, _)| format!("rt{t}")).collect::<Vec<_>>();
        assert!(!w.is_empty(), "the README names no topic of {node}");
        w.push("rt/parameter_events".to_owned());
        w.extend(replies(node));
        sorted(w)
    };
    assert_eq!(topics("/simulator", "writers"), writers("/simulator"), "{graph}");
    let mut r = vec!["rt/planner/control".to_owned()];
    r.extend(services("/simulator"));
    assert_eq!(topics("/simulator", "readers"), sorted(r), "{graph}");
    // The planner (rule-based, wall clock: no attention markers) reads the states and steps.
    assert_eq!(topics("/planner", "writers"), writers("/planner"), "{graph}");
    let mut r =
        vec!["rt/simulator/vehicle_states", "rt/simulator/step"].into_iter().map(String::from).collect::<Vec<_>>();
    r.extend(services("/planner"));
    assert_eq!(topics("/planner", "readers"), sorted(r), "{graph}");
    // The recorder: a reader of each topic it recorded (its raw RustDDS readers, announced by
    // the recorder itself); the player: a writer of the topic it played.
    let recorded_topics: Vec<String> = recorded.topic_message_counts.keys().map(|t| format!("rt{t}")).collect();
    assert!(recorded_topics.contains(&"rt/simulator/vehicle_states".to_owned()), "{recorded:?}");
    assert!(recorded_topics.contains(&"rt/replayed/step".to_owned()), "{recorded:?}");
    // Both also serve the parameter services.
    let mut r = recorded_topics;
    r.extend(services("/socialdrive_recorder"));
    assert_eq!(topics("/socialdrive_recorder", "readers"), sorted(r), "{graph}");
    let mut w = vec!["rt/parameter_events".to_owned()];
    w.extend(replies("/socialdrive_recorder"));
    assert_eq!(topics("/socialdrive_recorder", "writers"), sorted(w), "{graph}");
    let mut w = vec!["rt/parameter_events".to_owned(), "rt/replayed/step".to_owned()];
    w.extend(replies("/socialdrive_player"));
    assert_eq!(topics("/socialdrive_player", "writers"), sorted(w), "{graph}");
    assert_eq!(topics("/socialdrive_player", "readers"), sorted(services("/socialdrive_player")), "{graph}");
    // The DPL node reads the HVs' windows and writes the latents; the trainer node (bags from
    // disk) writes its status.
    assert_eq!(topics("/dpl", "writers"), writers("/dpl"), "{graph}");
    let mut r = vec!["rt/simulator/hv_trajectories".to_owned()];
    r.extend(services("/dpl"));
    assert_eq!(topics("/dpl", "readers"), sorted(r), "{graph}");
    assert_eq!(topics("/trainer", "writers"), writers("/trainer"), "{graph}");
    assert_eq!(topics("/trainer", "readers"), sorted(services("/trainer")), "{graph}");
}

#[test]
fn the_planner_brakes_while_states_stop_and_plans_again_when_they_return() {
    use socialdrive_msgs::msg::{ControlCommand, HighLevelAction};
    if in_loopback_netns("the_planner_brakes_while_states_stop_and_plans_again_when_they_return") {
        return;
    }
    init_test_logs();
    // Real states of one episode, stamped a sub-step (1/15 s) apart.
    let (mut states, _) = in_process(SimConfig { seed: 3, ..SimConfig::default() }, 1);
    assert!(states.len() >= 40);
    for (k, s) in states.iter_mut().enumerate() {
        s.header.stamp = convert::time_from_nanos(k as u64 * 66_666_667);
    }
    let stop = Shutdown::new();
    let planner = {
        let stop = stop.clone();
        std::thread::spawn(move || socialdrive_ros::launch::planner(&RosArgs::default(), &stop))
    };
    let ctx = ContextConfig::from_env().unwrap().create().unwrap();
    let mut node = RosNode::new(&ctx, "feeder", &RosArgs::default()).unwrap();
    let publisher =
        node.publisher::<VehicleStateArray>("/simulator/vehicle_states", &socialdrive_ros::qos::state()).unwrap();
    let deep = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Block)
        .history(History::KeepLast { depth: 100 });
    let controls = node.subscription::<ControlCommand>("/planner/control", &deep).unwrap();
    let actions = node.subscription::<HighLevelAction>("/planner/action", &deep).unwrap();
    let started = Instant::now();
    while node.subscription_count(&publisher) == 0 || node.publisher_count(&controls) == 0 {
        assert!(started.elapsed() < Duration::from_secs(20), "the planner never matched");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let mut got: Vec<ControlCommand> = Vec::new();
    let mut got_actions: Vec<HighLevelAction> = Vec::new();
    let feed = |batch: &[VehicleStateArray], got: &mut Vec<ControlCommand>, got_actions: &mut Vec<HighLevelAction>| {
        for s in batch {
            publisher.publish(s.clone()).unwrap();
            std::thread::sleep(Duration::from_millis(66));
            got.extend(std::iter::from_fn(|| controls.try_recv()));
            got_actions.extend(std::iter::from_fn(|| actions.try_recv()));
        }
    };
    feed(&states[..20], &mut got, &mut got_actions);
    let before_gap = got.len();
    // The simulator goes quiet for 1.6 s.
    let gap = Instant::now();
    while gap.elapsed() < Duration::from_millis(1600) {
        got.extend(std::iter::from_fn(|| controls.try_recv()));
        got_actions.extend(std::iter::from_fn(|| actions.try_recv()));
        std::thread::sleep(Duration::from_millis(10));
    }
    let after_gap = got.len();
    feed(&states[20..40], &mut got, &mut got_actions);
    std::thread::sleep(Duration::from_millis(200));
    got.extend(std::iter::from_fn(|| controls.try_recv()));
    got_actions.extend(std::iter::from_fn(|| actions.try_recv()));
    stop.request();
    let report = planner.join().unwrap().unwrap();

    let stamps = |batch: &[VehicleStateArray]| -> Vec<u64> {
        batch.iter().map(|s| convert::nanos_from_time(&s.header.stamp)).collect()
    };
    let (first, second) = (stamps(&states[..20]), stamps(&states[20..40]));
    let answers = |cmds: &[ControlCommand], of: &[u64]| {
        cmds.iter().filter(|c| of.contains(&convert::nanos_from_time(&c.header.stamp))).count()
    };
    assert!(answers(&got[..before_gap], &first) >= 18, "planned while states came: {report:?}");
    let brakes = &got[before_gap..after_gap];
    assert!((2..=4).contains(&brakes.len()), "one braking command per 0.5 s of the 1.6 s gap: {brakes:?}");
    let max_braking = SimConfig::default().behavior.max_braking;
    for b in brakes {
        assert_eq!((b.acceleration, b.steering), (-max_braking, 0.0), "full braking, straight wheels");
        assert!(!first.contains(&convert::nanos_from_time(&b.header.stamp)), "stamped now, not as an answer");
    }
    let slow_downs = got_actions.iter().filter(|a| a.action == HighLevelAction::SLOW_DOWN && a.probabilities[0] == 1.0);
    assert!(slow_downs.count() >= brakes.len(), "each brake is reported as SLOW_DOWN");
    assert!(answers(&got[after_gap..], &second) >= 18, "plans again once states return: {report:?}");
    assert_eq!(report.state_outages, 1, "{report:?}");
    assert_eq!(report.stale_input_brakes as usize, brakes.len(), "{report:?}");
}

/// UDP datagrams seen on interface `name` while `run` runs (what leaves through it and what
/// arrives).
fn udp_datagrams_on(name: &str, run: impl FnOnce()) -> usize {
    capture::frames_on(name, 0usize, |n, frame| *n += usize::from(capture::is_udp(frame)), run)
}

/// With `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` a node sends nothing through an interface
/// other than loopback; with the default range it does (which shows the capture sees DDS).
#[test]
fn with_localhost_discovery_nothing_leaves_through_another_interface() {
    if in_loopback_netns("with_localhost_discovery_nothing_leaves_through_another_interface") {
        return;
    }
    init_test_logs();
    // A second, multicast-capable interface, as a host's Ethernet would be.
    let ip = |args: &str| {
        let ok = std::process::Command::new("ip").args(args.split(' ')).status().unwrap().success();
        assert!(ok, "ip {args}");
    };
    ip("link add sdtest0 type veth peer name sdtest1");
    ip("addr add 10.203.0.1/24 dev sdtest0");
    ip("link set sdtest0 up");
    ip("link set sdtest1 up");
    std::thread::sleep(Duration::from_millis(300));
    let publish_for = |range: &str| {
        let config = ContextConfig::from_vars(None, Some(range), None).unwrap();
        move || {
            let ctx = config.create().unwrap();
            let mut node = RosNode::new(&ctx, "leak_probe", &RosArgs::default()).unwrap();
            let p = node.publisher::<StepOutcome>("/leak_probe", &socialdrive_ros::qos::state()).unwrap();
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(3) {
                p.publish(StepOutcome::default()).unwrap();
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    };
    let localhost = udp_datagrams_on("sdtest0", publish_for("LOCALHOST"));
    let subnet = udp_datagrams_on("sdtest0", publish_for("SUBNET"));
    eprintln!("UDP datagrams through sdtest0 in 3 s: LOCALHOST {localhost}, SUBNET {subnet}");
    assert!(subnet > 0, "the default range discovers through sdtest0 (else the capture sees nothing)");
    assert_eq!(localhost, 0, "LOCALHOST: nothing through sdtest0 (the default sent {subnet} datagrams)");
}

/// A node refuses a bad remap or parameter before its participant exists: not one datagram goes
/// out on loopback. A good start on the same capture does send (so the capture sees DDS).
#[test]
fn bad_remaps_and_parameters_stop_every_node_before_it_sends_anything() {
    if in_loopback_netns("bad_remaps_and_parameters_stop_every_node_before_it_sends_anything") {
        return;
    }
    init_test_logs();
    let bad_remap = |node: &str| RosArgs {
        remaps: socialdrive_ros::parse_ros_args(&[
            "--ros-args".to_owned(),
            "-r".to_owned(),
            format!("{node}:/somewhere:=bad name"),
        ])
        .unwrap()
        .0
        .remaps,
        ..Default::default()
    };
    type Start = Box<dyn Fn(&RosArgs) -> anyhow::Result<()>>;
    let starts: Vec<(&str, Start, (&str, &str))> = vec![
        (
            "simulator",
            Box::new(|a: &RosArgs| {
                socialdrive_ros::launch::simulator(a, &Shutdown::new(), &SimRunOptions::default()).map(drop)
            }),
            ("node.sync_timeout", "-1"),
        ),
        (
            "planner",
            Box::new(|a: &RosArgs| socialdrive_ros::launch::planner(a, &Shutdown::new()).map(drop)),
            ("node.state_timeout", "-1"),
        ),
        (
            "dpl",
            Box::new(|a: &RosArgs| socialdrive_ros::dpl_node::dpl_in_thread(a, &Shutdown::new(), || ()).map(drop)),
            ("node.no_such_key", "1"),
        ),
        (
            "trainer",
            Box::new(|a: &RosArgs| socialdrive_ros::trainer_node::trainer_in_thread(a, &Shutdown::new()).map(drop)),
            ("node.no_such_key", "1"),
        ),
    ];
    for (node, start, (key, value)) in &starts {
        for (what, a) in [("remap", bad_remap(node)), ("parameter", ros_args_with(&[(key, value)]))] {
            let mut error = None;
            let sent = udp_datagrams_on("lo", || error = start(&a).err().map(|e| format!("{e:#}")));
            let error = error.unwrap_or_else(|| panic!("{node} started with a bad {what}"));
            let named = if what == "remap" { "bad name".to_owned() } else { key.to_string() };
            assert!(error.contains(&named), "{node}'s error names the bad {what}: {error}");
            assert_eq!(sent, 0, "{node} sent {sent} datagrams before refusing its {what}: {error}");
        }
    }
    // The control: a participant that does start is seen on the same capture.
    let sent = udp_datagrams_on("lo", || {
        let ctx = ContextConfig::from_env().unwrap().create().unwrap();
        let _node = RosNode::new(&ctx, "probe", &RosArgs::default()).unwrap();
        std::thread::sleep(Duration::from_millis(500));
    });
    assert!(sent > 0, "a node that starts announces itself on loopback");
}

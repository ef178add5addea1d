//! Issue 12 §5: DDS Security with sros2-style enclaves. The keystore of each test is made in a
//! temporary directory with `socialdrive_ros::security` (the `openssl` tool); every DDS test
//! runs in a loopback-only network namespace of its own.

mod capture;

use ros2_client::QosProfile;
use ros2_client::qos::{History, WhenFull};
use socialdrive_msgs::msg::{ControlCommand, VehicleStateArray};
use socialdrive_msgs::std_msgs::Header;
use socialdrive_planner::PlannerDriver;
use socialdrive_ros::context::ContextConfig;
use socialdrive_ros::security::{self, Enclave, EnclavePolicy, SecuritySettings};
use socialdrive_ros::testing::{in_loopback_netns, init_test_logs, ros_args_with};
use socialdrive_ros::{RosArgs, RosNode, Shutdown, SimRunOptions, run_in_threads_on};
use socialdrive_sim::{SimConfig, Simulator, convert};
use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

/// A keystore with the enclaves `/socialdrive/{simulator,planner,monitor}` (every topic) and
/// `/socialdrive/no_control` (every topic but publishing on `rt/planner/control`).
fn keystore() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    security::create_keystore(dir.path()).unwrap();
    for e in ["/socialdrive/simulator", "/socialdrive/planner", "/socialdrive/monitor"] {
        security::create_enclave(dir.path(), e, &EnclavePolicy::default()).unwrap();
    }
    let deny = EnclavePolicy { deny_publish: vec!["rt/planner/control".into()], ..Default::default() };
    security::create_enclave(dir.path(), "/socialdrive/no_control", &deny).unwrap();
    dir
}

/// A participant secured with enclave `name` of `keystore` (Enforce: the enclave must be
/// complete).
fn secured(keystore: &Path, name: &str) -> ContextConfig {
    let ks = keystore.to_str().unwrap();
    let settings = SecuritySettings::from_vars(Some("true"), Some("Enforce"), Some(ks), None).unwrap();
    let enclave = settings.resolve(Some(name)).unwrap().expect("a complete enclave");
    ContextConfig { security: Some(enclave), ..ContextConfig::from_vars(None, None, None).unwrap() }
}

fn plain() -> ContextConfig {
    ContextConfig::from_vars(None, None, None).unwrap()
}

/// Policy steps of the episode of seed `seed` with the rule-based planner, in-process.
fn in_process_policy_steps(seed: u64) -> u64 {
    let mut sim = Simulator::new(SimConfig { seed, ..SimConfig::default() }).unwrap();
    let mut driver = PlannerDriver::new(&sim);
    let mut steps = 0;
    loop {
        if let Some(out) = sim.advance(&mut driver) {
            steps += 1;
            if out.done {
                return steps;
            }
        }
    }
}

/// How many frames seen on `lo` while `run` runs contain each of `needles` (loopback shows
/// each datagram once per direction).
fn datagrams_containing(needles: &[&[u8]], run: impl FnOnce()) -> Vec<usize> {
    let needles: Vec<Vec<u8>> = needles.iter().map(|n| n.to_vec()).collect();
    let hits = vec![0usize; needles.len()];
    capture::frames_on(
        "lo",
        hits,
        move |hits, frame| {
            for (h, needle) in hits.iter_mut().zip(&needles) {
                *h += usize::from(frame.windows(needle.len()).any(|w| w == needle.as_slice()));
            }
        },
        run,
    )
}

#[test]
fn create_keystore_and_enclave_lay_out_signed_sros2_files_and_refuse_bad_input() {
    let ks = keystore();
    let root = ks.path();
    for f in ["public/ca.cert.pem", "public/identity_ca.cert.pem", "public/permissions_ca.cert.pem"] {
        assert!(root.join(f).is_file(), "{f}");
    }
    for f in ["private/ca.key.pem", "private/identity_ca.key.pem", "private/permissions_ca.key.pem"] {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = std::fs::metadata(root.join(f)).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "{f} readable by its owner only: {mode:o}");
    }
    let dir = root.join("enclaves/socialdrive/no_control");
    for f in security::ENCLAVE_FILES.iter().chain(&["permissions.xml"]) {
        assert!(dir.join(f).is_file(), "enclave file {f}");
    }
    let openssl = |args: &[&str]| {
        let out = std::process::Command::new("openssl").args(args).current_dir(root).output().unwrap();
        assert!(out.status.success(), "openssl {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    // The certificate is the enclave's, signed by the keystore's identity CA.
    let subject = openssl(&["x509", "-noout", "-subject", "-in", "enclaves/socialdrive/no_control/cert.pem"]);
    assert_eq!(subject.trim(), "subject=CN = /socialdrive/no_control");
    let verified =
        openssl(&["verify", "-CAfile", "public/identity_ca.cert.pem", "enclaves/socialdrive/no_control/cert.pem"]);
    assert!(verified.contains(": OK"), "{verified}");
    // Permissions and governance are S/MIME signed by the permissions CA, and say what we wrote.
    for doc in ["permissions", "governance"] {
        let content = openssl(&[
            "smime",
            "-verify",
            "-text",
            "-CAfile",
            "public/permissions_ca.cert.pem",
            "-in",
            &format!("enclaves/socialdrive/no_control/{doc}.p7s"),
        ]);
        let xml =
            std::fs::read_to_string(root.join(format!(
                "enclaves/{}{doc}.xml",
                if doc == "permissions" { "socialdrive/no_control/" } else { "" }
            )))
            .unwrap();
        // S/MIME signs the canonical (CRLF) form of the text.
        assert_eq!(content.replace("\r\n", "\n").trim(), xml.trim(), "{doc}.p7s signs {doc}.xml");
    }
    let perms = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
    assert!(perms.contains("<subject_name>CN=/socialdrive/no_control</subject_name>"));
    assert!(perms.contains("<deny_rule>") && perms.contains("<topic>rt/planner/control</topic>"));
    // Refusals, each naming the problem.
    let again = security::create_keystore(root).unwrap_err().to_string();
    assert!(again.contains("exists already"), "{again}");
    let bad = security::create_enclave(root, "/a/../b", &EnclavePolicy::default()).unwrap_err().to_string();
    assert!(bad.contains("enclave name `/a/../b`"), "{bad}");
    let empty = tempfile::tempdir().unwrap();
    let none = security::create_enclave(empty.path(), "/x", &EnclavePolicy::default()).unwrap_err().to_string();
    assert!(none.contains("is not a keystore (no public/ca.cert.pem)"), "{none}");
    assert!(!empty.path().join("enclaves").exists(), "nothing written into a non-keystore");
}

/// Simulator and planner, each with its own enclave, run a whole synchronous episode over
/// secured DDS — the same episode as in-process — and no topic name, type name or frame id
/// crosses loopback in the clear. A plain writer of the same topic afterwards is seen by the
/// same capture (so it would have seen them).
#[test]
fn a_secured_simulator_and_planner_run_an_episode_with_nothing_in_the_clear() {
    if in_loopback_netns("a_secured_simulator_and_planner_run_an_episode_with_nothing_in_the_clear") {
        return;
    }
    init_test_logs();
    let ks = keystore();
    let contexts = (secured(ks.path(), "/socialdrive/simulator"), secured(ks.path(), "/socialdrive/planner"));
    let sim_args = ros_args_with(&[
        ("seed", "3"),
        ("node.real_time_factor", "0"),
        ("node.startup_timeout", "30"),
        ("node.sync_timeout", "2"),
    ]);
    let needles: [&[u8]; 3] = [b"rt/simulator/step", b"VehicleStateArray_", convert::FRAME_ID.as_bytes()];
    let mut result = None;
    let secured_hits = datagrams_containing(&needles, || {
        result = Some(
            run_in_threads_on(contexts, &sim_args, &RosArgs::default(), &Shutdown::new(), &SimRunOptions::default())
                .unwrap(),
        );
    });
    let (report, planner) = result.unwrap();
    assert_eq!(report.episodes, 1, "{report:?}");
    assert_eq!(report.policy_steps, in_process_policy_steps(3), "the in-process episode: {report:?}");
    // A state re-sent while the endpoints still exchange their keys may be answered once per
    // copy: each answer after the first is stale, so there are at most as many as re-sends
    // (how many depends on how long the exchange takes, longer on a loaded machine). No
    // timeout, nothing malformed.
    assert_eq!((report.timeouts, report.malformed_commands), (0, 0), "{report:?}");
    assert!(report.stale_commands <= report.resends, "a stale command per re-sent state at most: {report:?}");
    assert!(planner.planned >= report.policy_steps, "{planner:?}");
    assert_eq!(secured_hits, vec![0, 0, 0], "secured: no {needles:?} in any datagram");
    // The control: the same capture sees a plain participant's topic, type and payload.
    let plain_hits = datagrams_containing(&needles, || {
        let ctx = plain().create().unwrap();
        let mut node = RosNode::new(&ctx, "plain_probe", &RosArgs::default()).unwrap();
        let qos = socialdrive_ros::qos::state();
        let step = node.publisher::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &qos).unwrap();
        let states = node.publisher::<VehicleStateArray>("/simulator/vehicle_states", &qos).unwrap();
        // A second participant, so that discovery and data go over loopback.
        let ctx2 = plain().create().unwrap();
        let mut node2 = RosNode::new(&ctx2, "plain_listener", &RosArgs::default()).unwrap();
        let _states_reader = node2.subscription::<VehicleStateArray>("/simulator/vehicle_states", &qos).unwrap();
        let _step_reader = node2.subscription::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &qos).unwrap();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(3) {
            let header = Header { frame_id: convert::FRAME_ID.into(), ..Default::default() };
            states.publish(VehicleStateArray { header, ..Default::default() }).unwrap();
            step.publish(Default::default()).unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    eprintln!("datagrams with topic name, type name, frame id: secured {secured_hits:?}, plain {plain_hits:?}");
    assert!(plain_hits.iter().all(|&h| h > 0), "plain: the capture sees {needles:?}: {plain_hits:?}");
}

/// What the plain RustDDS intruder saw and did.
#[derive(Debug, Default)]
struct IntruderReport {
    states: usize,
    command_frame_ids: BTreeSet<String>,
    state_writers: usize,
    control_readers: usize,
    written: usize,
}

/// A ros2-client / RustDDS node without security: listens to the states and the commands and
/// publishes braking commands (frame id `rustdds_intruder`) every 20 ms until `stop`.
fn rustdds_intruder(stop: Shutdown) -> IntruderReport {
    let ctx = plain().create().unwrap();
    let mut node = RosNode::new(&ctx, "intruder", &RosArgs::default()).unwrap();
    let qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Block)
        .history(History::KeepLast { depth: 10 });
    let states = node.subscription::<VehicleStateArray>("/simulator/vehicle_states", &qos).unwrap();
    let commands = node.subscription::<ControlCommand>("/planner/control", &qos).unwrap();
    let control = node.publisher::<ControlCommand>("/planner/control", &socialdrive_ros::qos::control()).unwrap();
    let mut r = IntruderReport::default();
    while !stop.requested() {
        while states.try_recv().is_some() {
            r.states += 1;
        }
        while let Some(c) = commands.try_recv() {
            r.command_frame_ids.insert(c.header.frame_id);
        }
        let header = Header { frame_id: "rustdds_intruder".into(), ..Default::default() };
        let _ = control.publish(ControlCommand { header, acceleration: -6.0, steering: 0.0 });
        r.written += 1;
        r.state_writers = r.state_writers.max(node.remote_writers(&states).len());
        r.control_readers = r.control_readers.max(node.remote_readers(&control).len());
        std::thread::sleep(Duration::from_millis(20));
    }
    r
}

fn python() -> String {
    std::env::var("SOCIALDRIVE_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Participants without credentials — plain RustDDS and Cyclone DDS — next to a secured
/// simulator, planner and monitor: they find no secured reader or writer, receive no state and
/// no command of the secured system, and their braking commands reach no secured reader (the
/// monitor sees only the planner's, the simulator no stray stamp). Each does see the other
/// (so discovery and delivery work for them).
#[test]
fn participants_without_credentials_neither_discover_nor_inject() {
    if in_loopback_netns("participants_without_credentials_neither_discover_nor_inject") {
        return;
    }
    init_test_logs();
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scripts = here.join("tests/python");
    let py = python();
    let check = std::process::Command::new(&py).args(["-c", "import cyclonedds"]).output();
    assert!(
        matches!(&check, Ok(o) if o.status.success()),
        "Python with `cyclonedds` is needed (`{py}`): pip install -r {}",
        scripts.join("requirements.txt").display()
    );
    let ks = keystore();
    let cyclone = std::process::Command::new(&py)
        .arg(scripts.join("cyclone_intruder.py"))
        .args([here.join("../../msgs").to_str().unwrap(), "12"])
        .current_dir(&scripts)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stop = Shutdown::new();
    let intruder = {
        let stop = stop.clone();
        std::thread::spawn(move || rustdds_intruder(stop))
    };
    // The secured monitor: every command and state it gets.
    let monitor_stop = Shutdown::new();
    let monitor = {
        let (stop, ctx) = (monitor_stop.clone(), secured(ks.path(), "/socialdrive/monitor"));
        std::thread::spawn(move || {
            let ctx = ctx.create().unwrap();
            let mut node = RosNode::new(&ctx, "monitor", &RosArgs::default()).unwrap();
            let qos = QosProfile::subscription_default()
                .reliability_reliable(WhenFull::Block)
                .history(History::KeepLast { depth: 50 });
            let states = node.subscription::<VehicleStateArray>("/simulator/vehicle_states", &qos).unwrap();
            let commands = node.subscription::<ControlCommand>("/planner/control", &qos).unwrap();
            // The simulator waits for two readers of its steps too.
            let steps = node.subscription::<socialdrive_msgs::msg::StepOutcome>("/simulator/step", &qos).unwrap();
            // Stamps of the states and of the planner's commands, and every command's frame id.
            let (mut state_stamps, mut frame_ids, mut command_stamps) =
                (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
            let mut drain = || {
                while let Some(s) = states.try_recv() {
                    state_stamps.insert(convert::nanos_from_time(&s.header.stamp));
                }
                while let Some(c) = commands.try_recv() {
                    if c.header.frame_id == convert::FRAME_ID {
                        command_stamps.insert(convert::nanos_from_time(&c.header.stamp));
                    }
                    frame_ids.insert(c.header.frame_id);
                }
                while steps.try_recv().is_some() {}
            };
            while !stop.requested() {
                drain();
                std::thread::sleep(Duration::from_millis(2));
            }
            std::thread::sleep(Duration::from_millis(200));
            drain();
            (state_stamps, command_stamps, frame_ids)
        })
    };
    let contexts = (secured(ks.path(), "/socialdrive/simulator"), secured(ks.path(), "/socialdrive/planner"));
    let sim_args = ros_args_with(&[
        ("seed", "5"),
        ("node.real_time_factor", "3"),
        ("node.startup_timeout", "30"),
        ("node.sync_timeout", "2"),
    ]);
    // Planner and monitor on the states before the first sub-step; 150 sub-steps = 10 s
    // simulated, over 3 s of wall time while the intruders write.
    let options = SimRunOptions { max_substeps: Some(150), min_state_subscribers: 2, ..Default::default() };
    let (report, _) = run_in_threads_on(contexts, &sim_args, &RosArgs::default(), &Shutdown::new(), &options).unwrap();
    monitor_stop.request();
    let (state_stamps, command_stamps, monitor_ids) = monitor.join().unwrap();
    let (n_states, n_commands) = (state_stamps.len(), command_stamps.len());
    // The states from the monitor's first planner command on: by then its handshake with the
    // planner is done, and each of those states has its command.
    let first_command = command_stamps.first().copied().unwrap_or(u64::MAX);
    let after: Vec<u64> = state_stamps.iter().copied().filter(|&t| t >= first_command).collect();
    let answered = after.iter().filter(|t| command_stamps.contains(t)).count();
    let out = cyclone.wait_with_output().unwrap();
    stop.request();
    let plain = intruder.join().unwrap();
    assert!(out.status.success(), "the Cyclone intruder failed");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().expect("the Cyclone intruder prints a JSON line");
    let cy: serde_json::Value = serde_json::from_str(line).unwrap();
    eprintln!(
        "sim {report:?}\nplain intruder {plain:?}\ncyclone intruder {line}\nmonitor: {n_states} states, {n_commands} commands \
         ({answered} of the {} states from the first on) {monitor_ids:?}",
        after.len()
    );

    // The secured system ran undisturbed.
    assert_eq!(report.substeps, 150, "{report:?}");
    // The intruders wrote hundreds of commands with stamps the simulator never awaits: had
    // they arrived, each would count as stale, beyond the one answer per re-sent state that
    // the planner may give during the key exchange.
    assert_eq!((report.timeouts, report.malformed_commands), (0, 0), "{report:?}");
    assert!(report.stale_commands <= report.resends, "a stale command per re-sent state at most: {report:?}");
    // The simulator waits for the monitor's state reader, so the monitor gets (nearly) every
    // state. Nobody waits for its handshake with the planner, which can take half the run on a
    // loaded 2-core machine (96 commands of 150 once in CI): counted is that, from the first
    // command on, the planner's commands reach it.
    assert!(n_states >= 140, "the secured monitor gets the states: {n_states} of 150");
    assert!(
        n_commands >= 10 && answered * 10 >= after.len() * 9,
        "the secured monitor gets the planner's commands once matched: {n_commands} commands, \
         {answered} of the {} states from the first on",
        after.len()
    );
    let expected: BTreeSet<String> = [convert::FRAME_ID.to_owned()].into();
    assert_eq!(monitor_ids, expected, "only the planner's commands reach a secured reader");
    // Plain RustDDS: nothing of the secured system, but the Cyclone intruder's reader and data.
    assert!(plain.written > 100, "{plain:?}");
    assert!(plain.written as u64 > 10 * report.resends, "more injected than re-sent: {plain:?} {report:?}");
    assert_eq!(plain.states, 0, "{plain:?}");
    assert_eq!(plain.state_writers, 0, "no secured state writer discovered: {plain:?}");
    assert_eq!(plain.control_readers, 1, "only the Cyclone intruder's command reader: {plain:?}");
    assert!(plain.command_frame_ids.contains("cyclone_intruder"), "{plain:?}");
    assert!(!plain.command_frame_ids.contains(convert::FRAME_ID), "no planner command: {plain:?}");
    // Cyclone DDS: the same.
    assert!(cy["written"].as_u64().unwrap() > 100, "{line}");
    assert_eq!(cy["states"].as_u64(), Some(0), "{line}");
    let cy_ids: Vec<&str> = cy["command_frame_ids"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(cy_ids.contains(&"rustdds_intruder"), "{line}");
    assert!(!cy_ids.contains(&convert::FRAME_ID), "no planner command: {line}");
    // Its own reader and the RustDDS intruder's; the simulator's and monitor's would make 4.
    assert!(cy["matched_readers"].as_u64().unwrap() <= 2, "{line}");
}

/// An enclave whose permissions deny publishing on `rt/planner/control` cannot run the
/// planner: creating its command publisher is refused (named in the error). The same enclave
/// may still subscribe to the topic and publish elsewhere, and a full enclave may publish it.
#[test]
fn an_enclave_without_control_publish_rights_is_refused() {
    if in_loopback_netns("an_enclave_without_control_publish_rights_is_refused") {
        return;
    }
    init_test_logs();
    let ks = keystore();
    let denied = secured(ks.path(), "/socialdrive/no_control");
    let err = socialdrive_ros::launch::planner_on(&denied, &RosArgs::default(), &Shutdown::new()).unwrap_err();
    let err = format!("{err:#}");
    assert!(err.contains("publisher on /planner/control"), "{err}");
    assert!(err.to_lowercase().contains("security"), "refused by security: {err}");
    let ctx = denied.create().unwrap();
    let mut node = RosNode::new(&ctx, "no_control", &RosArgs::default()).unwrap();
    let qos = socialdrive_ros::qos::control();
    assert!(node.publisher::<ControlCommand>("/planner/control", &qos).is_err());
    assert!(node.subscription::<ControlCommand>("/planner/control", &qos).is_ok(), "subscribing is allowed");
    assert!(node.publisher::<ControlCommand>("/planner/other", &qos).is_ok(), "other topics are allowed");
    drop(node);
    let full = secured(ks.path(), "/socialdrive/planner").create().unwrap();
    let mut node = RosNode::new(&full, "planner_probe", &RosArgs::default()).unwrap();
    assert!(node.publisher::<ControlCommand>("/planner/control", &qos).is_ok(), "a full enclave may publish");
}

/// `ROS_SECURITY_*` as the nodes read them: Enforce refuses a node whose enclave is missing,
/// naming it and its files, before any participant exists; Permissive runs it unsecured;
/// `--enclave` picks the enclave unless `ROS_SECURITY_ENCLAVE_OVERRIDE` is set.
#[test]
fn the_security_strategy_decides_what_a_node_without_an_enclave_does() {
    if in_loopback_netns("the_security_strategy_decides_what_a_node_without_an_enclave_does") {
        return;
    }
    init_test_logs();
    let ks = keystore();
    let set = |k: &str, v: &str| {
        // SAFETY: this process is the namespaced child running this one test alone
        // (`--test-threads 1`); no other thread reads the environment meanwhile.
        unsafe { std::env::set_var(k, v) }
    };
    set("ROS_SECURITY_ENABLE", "true");
    set("ROS_SECURITY_STRATEGY", "Enforce");
    set("ROS_SECURITY_KEYSTORE", ks.path().to_str().unwrap());
    let mut ros = RosArgs { enclave: Some("/socialdrive/missing".into()), ..Default::default() };
    let err = format!("{:#}", socialdrive_ros::launch::planner(&ros, &Shutdown::new()).unwrap_err());
    assert!(err.contains("enclave `/socialdrive/missing`"), "{err}");
    assert!(err.contains("lacks identity_ca.cert.pem, cert.pem, key.pem"), "{err}");
    ros.enclave = Some("/socialdrive/planner".into());
    let c = ContextConfig::for_node(&ros).unwrap();
    assert_eq!(c.security.as_ref().map(|e| e.name.as_str()), Some("/socialdrive/planner"));
    set("ROS_SECURITY_ENCLAVE_OVERRIDE", "/socialdrive/monitor");
    let c = ContextConfig::for_node(&ros).unwrap();
    let monitor = Enclave { name: "/socialdrive/monitor".into(), dir: ks.path().join("enclaves/socialdrive/monitor") };
    assert_eq!(c.security, Some(monitor));
    set("ROS_SECURITY_ENCLAVE_OVERRIDE", "");
    set("ROS_SECURITY_STRATEGY", "Permissive");
    ros.enclave = Some("/socialdrive/missing".into());
    assert_eq!(ContextConfig::for_node(&ros).unwrap().security, None, "Permissive: unsecured");
    set("ROS_SECURITY_STRATEGY", "Lenient");
    let err = format!("{:#}", ContextConfig::for_node(&ros).unwrap_err());
    assert!(err.contains("ROS_SECURITY_STRATEGY=`Lenient`"), "{err}");
    set("ROS_SECURITY_ENABLE", "yes");
    let err = format!("{:#}", ContextConfig::for_node(&ros).unwrap_err());
    assert!(err.contains("ROS_SECURITY_ENABLE=`yes`"), "{err}");
    set("ROS_SECURITY_STRATEGY", "Enforce");
    set("ROS_SECURITY_ENABLE", "false");
    assert_eq!(ContextConfig::for_node(&ros).unwrap().security, None, "security off: no enclave needed");
}

/// The cost of security: `bench dds` plain, then secured, in one namespace.
/// `cargo test -p socialdrive_ros --test security -- --ignored --nocapture bench`
#[test]
#[ignore = "a benchmark: run on purpose"]
fn bench_dds_secured_vs_plain() {
    if in_loopback_netns("bench_dds_secured_vs_plain") {
        return;
    }
    for secured in [false, true] {
        let config = socialdrive_ros::DdsBenchConfig { secured, ..Default::default() };
        let r = socialdrive_ros::bench_dds(&config).unwrap();
        println!("dds round trip: {}", serde_json::to_string(&r).unwrap());
        assert_eq!(r.timeouts, 0);
        assert_eq!(r.secured, secured);
    }
}

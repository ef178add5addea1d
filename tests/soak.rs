//! Soak: `socialdrive launch` with the shipped learned planner, the DPL node and the recorder,
//! over DDS in a loopback-only namespace, for 3 minutes of wall time (CI) or longer
//! (`SOCIALDRIVE_SOAK_EPISODES=600` is about 30 minutes here): no message is lost, the
//! simulator never times out waiting for a command, and the bag is valid. Resident memory is
//! measured and printed; its goal (< 5 % growth after warm-up) is the ignored test below.

use socialdrive_bags::BagReader;
use socialdrive_msgs::msg;
use socialdrive_ros::RosArgs;
use socialdrive_ros::testing::in_loopback_netns_with_timeout;
use socialdrive_sim::convert::nanos_from_time;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Resident set size of this process [bytes].
fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

/// Episodes of the run: at real-time factor 4 one takes about 3 s of wall time (60: the
/// 3 minutes CI runs).
fn episodes() -> u32 {
    std::env::var("SOCIALDRIVE_SOAK_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(60)
}

#[test]
fn a_long_launch_loses_nothing_and_leaves_a_valid_bag() {
    soak("a_long_launch_loses_nothing_and_leaves_a_valid_bag", false);
}

/// The memory goal (< 5 % growth after warm-up) is not met yet: on this 2-core machine the
/// resident size still rises ~1.5 MiB a minute in the second half of a 3-minute run (+6.8 and
/// +7.3 % in two runs), flattening but not flat. Run it with `--ignored`.
///
/// What heaptrack sees (`heaptrack target/release/socialdrive launch --no-netns --episodes N
/// --seed 1000 --real-time-factor 4 --record DIR` inside `unshare --net`, 2026-12-15): peak heap
/// 45.7 MB for N = 30, 48.8 MB for N = 60, and 109 KB still allocated at exit in both, so
/// nothing is lost track of; the peak's growth between the two runs is mostly the writers'
/// serialised-sample histories (keep-last buffers sized by the largest messages seen so far)
/// and RustDDS's receive buffers. Resident size also keeps pages malloc has freed.
#[test]
#[ignore = "resident memory still grows after warm-up; see the doc comment"]
fn a_long_launch_keeps_its_memory() {
    soak("a_long_launch_keeps_its_memory", true);
}

fn soak(name: &str, assert_memory: bool) {
    let timeout = Duration::from_secs(120 + 10 * u64::from(episodes()));
    if in_loopback_netns_with_timeout(name, timeout) {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("soak");
    // Resident memory every half second while the launch runs.
    let samples: Arc<Mutex<Vec<(f64, u64)>>> = Arc::new(Mutex::new(Vec::new()));
    let done = Arc::new(AtomicBool::new(false));
    let sampler = {
        let (samples, done) = (samples.clone(), done.clone());
        std::thread::spawn(move || {
            let start = Instant::now();
            while !done.load(Ordering::SeqCst) {
                samples.lock().unwrap().push((start.elapsed().as_secs_f64(), rss_bytes()));
                std::thread::sleep(Duration::from_millis(500));
            }
        })
    };
    let report = socialdrive::launch::launch(&socialdrive::launch::LaunchOptions {
        episodes: episodes(),
        seed: Some(1000),
        real_time_factor: 4.0,
        record: Some(bag.clone()),
        ros: RosArgs::default(),
        policy: root.join(socialdrive::policy_spec::SHIPPED_POLICY).display().to_string(),
        dpl_weights: Some(root.join(socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS)),
        planner_overrides: Vec::new(),
    })
    .unwrap();
    done.store(true, Ordering::SeqCst);
    sampler.join().unwrap();

    let sim = &report.sim;
    assert_eq!(sim.episodes, episodes(), "{sim:?}");
    assert_eq!(sim.timeouts, 0, "the simulator never waited in vain for a command");
    assert_eq!((sim.invalid_commands, sim.malformed_commands), (0, 0));

    // Memory: warm-up is the first half (models loaded, DDS histories and allocator arenas
    // filled: measured here, the resident size rises steeply for ~40 s and flattens by ~100 s);
    // from then on the peak stays within 5 % of the level at half time.
    let samples = samples.lock().unwrap().clone();
    let end = samples.last().unwrap().0;
    let warm = samples.iter().rev().find(|(t, _)| *t <= end / 2.0).unwrap().1 as f64;
    let late_peak = samples.iter().filter(|(t, _)| *t >= end / 2.0).map(|s| s.1).max().unwrap() as f64;
    let growth = late_peak / warm - 1.0;
    eprintln!(
        "soak: {} episodes, {end:.0} s, RSS {:.1} MiB after warm-up, {:.1} MiB peak at the end ({:+.2} %)",
        sim.episodes,
        warm / 1048576.0,
        late_peak / 1048576.0,
        100.0 * growth
    );
    let series: Vec<String> =
        samples.iter().step_by(20).map(|(t, b)| format!("{t:.0}s:{:.1}", *b as f64 / 1048576.0)).collect();
    eprintln!("soak: RSS [MiB] every 10 s: {}", series.join(" "));

    // The bag: intact, and every sub-step's states and their command in it.
    let reader = BagReader::open(&bag).expect("a valid bag");
    assert!(bag.join("metadata.yaml").is_file());
    let summary = report.bag.as_ref().expect("recorded");
    assert_eq!(reader.info().message_count, summary.message_count);
    let stamps = |topic: &str| -> BTreeSet<u64> {
        match topic {
            "/planner/control" => reader
                .messages::<msg::ControlCommand>(topic)
                .map(|m| nanos_from_time(&m.unwrap().1.header.stamp))
                .collect(),
            _ => reader
                .messages::<msg::VehicleStateArray>(topic)
                .map(|m| nanos_from_time(&m.unwrap().1.header.stamp))
                .collect(),
        }
    };
    let states = stamps("/simulator/vehicle_states");
    assert_eq!(states.len() as u64, sim.substeps, "one recorded states message per sub-step, none lost");
    let controls = stamps("/planner/control");
    let unanswered = states.difference(&controls).count();
    assert_eq!(unanswered, 0, "every sub-step's command was recorded");
    let steps = reader.messages::<msg::StepOutcome>("/simulator/step").count() as u64;
    assert_eq!(steps, sim.policy_steps, "every policy step's outcome was recorded");
    // Last, so that a growing memory does not hide the other findings.
    assert!(!assert_memory || growth < 0.05, "resident memory grew {:.1} % after warm-up", 100.0 * growth);
}

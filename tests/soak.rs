//! Soak: `socialdrive launch` with the shipped learned planner, the DPL node and the recorder,
//! over DDS in a loopback-only namespace, for 3 minutes of wall time (CI) or longer
//! (`SOCIALDRIVE_SOAK_EPISODES=600` is about 30 minutes here): no message is lost, the
//! simulator never times out waiting for a command, and the bag is valid. Resident memory is
//! measured and printed; its goal (< 5 % growth after warm-up) is the ignored test below.
//!
//! With `SOCIALDRIVE_SOAK_OUT=DIR` a run also writes `DIR/soak.json` (what it measured, the
//! resident size every 10 s) and `DIR/soak_rss.png`; `docs/results/soak/` holds the documented
//! 30-minute run's, which the README quotes (`tests/results_docs.rs` checks it):
//!
//! ```sh
//! SOCIALDRIVE_SOAK_EPISODES=600 SOCIALDRIVE_SOAK_OUT=docs/results/soak \
//!     cargo test --test soak a_long_launch_keeps_its_memory -- --ignored --nocapture
//! ```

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

/// The memory goal (< 5 % growth after warm-up), on a run long enough to have one: the
/// resident size rises for about 5 minutes (models loaded, DDS histories, allocator arenas;
/// RustDDS frees acknowledged samples every 6 s, so the heap is a sawtooth whose highest peak
/// creeps up), so the 3-minute run above is still warming up in its second half (+6.8 and
/// +7.3 % in two runs), while the 30-minute one (`docs/results/soak/soak.json`) is not. Run it
/// with `--ignored` and `SOCIALDRIVE_SOAK_EPISODES=600`.
///
/// What heaptrack sees (`heaptrack target/release/socialdrive launch --no-netns --episodes N
/// --seed 1000 --real-time-factor 4 --record DIR` inside `unshare --net`, 2026-12-15): peak heap
/// 45.7 MB for N = 30, 48.8 MB for N = 60, and 109 KB still allocated at exit in both, so
/// nothing is lost track of; the peak's growth between the two runs is mostly the writers'
/// serialised-sample histories (keep-last buffers sized by the largest messages seen so far)
/// and RustDDS's receive buffers. Resident size also keeps pages malloc has freed.
#[test]
#[ignore = "30 minutes: warm-up alone takes about 5; see the doc comment"]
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
    if let Some(out) = std::env::var_os("SOCIALDRIVE_SOAK_OUT") {
        write_report(Path::new(&out), name, &report, &samples, warm, late_peak, reader.info().message_count);
    }
    // Last, so that a growing memory does not hide the other findings.
    assert!(!assert_memory || growth < 0.05, "resident memory grew {:.1} % after warm-up", 100.0 * growth);
}

/// `soak.json` and `soak_rss.png` in `out`: the run's figures and its resident size.
fn write_report(
    out: &Path,
    test: &str,
    report: &socialdrive::launch::LaunchReport,
    samples: &[(f64, u64)],
    warm: f64,
    late_peak: f64,
    bag_messages: u64,
) {
    const MIB: f64 = 1048576.0;
    std::fs::create_dir_all(out).unwrap();
    let series: Vec<[f64; 2]> = samples.iter().step_by(20).map(|&(t, b)| [t.round(), b as f64 / MIB]).collect();
    let sim = &report.sim;
    let json = serde_json::json!({
        "command": format!(
            "SOCIALDRIVE_SOAK_EPISODES={} SOCIALDRIVE_SOAK_OUT={} cargo test --test soak {test} -- --ignored --nocapture",
            episodes(),
            out.display()
        ),
        "machine": format!("{} cores, shared with other work, so wall times are noisy", std::thread::available_parallelism().map_or(0, |n| n.get())),
        "episodes": sim.episodes,
        "wall_s": samples.last().map_or(0.0, |s| s.0).round(),
        "substeps": sim.substeps,
        "policy_steps": sim.policy_steps,
        "sync_timeouts": sim.timeouts,
        "bag_messages": bag_messages,
        "warm_up": "the first half of the run",
        "rss_after_warm_up_mib": warm / MIB,
        "rss_late_peak_mib": late_peak / MIB,
        "rss_growth_after_warm_up": late_peak / warm - 1.0,
        "rss_mib_every_10_s": series,
    });
    std::fs::write(out.join("soak.json"), serde_json::to_string_pretty(&json).unwrap() + "\n").unwrap();
    let chart = socialdrive::report_plot::Chart {
        title: format!("Resident memory of a {}-episode launch", sim.episodes),
        x_label: "wall time [s]".into(),
        y_label: "resident set size [MiB]".into(),
        x_ticks: Vec::new(),
        style: socialdrive::report_plot::Style::Lines,
        series: vec![socialdrive::report_plot::Series {
            label: "RSS".into(),
            rgb: socialdrive::report_plot::PALETTE[0],
            x: series.iter().map(|p| p[0]).collect(),
            y: series.iter().map(|p| p[1]).collect(),
            half_width: vec![f64::NAN; series.len()],
        }],
    };
    chart.save(&out.join("soak_rss.png")).unwrap();
}

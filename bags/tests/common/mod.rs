//! Shared fixtures of the bag tests.
#![allow(dead_code)]

use std::path::Path;

use socialdrive_bags::{BagWriter, Compression, QosProfile, WriterOptions};
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, VehicleState, VehicleStateArray};
use socialdrive_msgs::std_msgs::Header;

pub const CONTROL: &str = "/planner/control";
pub const STATES: &str = "/sim/vehicle_states";
pub const ACTION: &str = "/planner/action";

pub fn header(i: u32) -> Header {
    Header { stamp: Time { sec: i as i32, nanosec: 500_000_000 }, frame_id: format!("map{i}") }
}

pub fn control(i: u32) -> ControlCommand {
    ControlCommand { header: header(i), acceleration: f64::from(i) * 0.5 - 2.0, steering: f64::from(i) * -0.125 }
}

pub fn states(i: u32) -> VehicleStateArray {
    VehicleStateArray {
        header: header(i),
        vehicles: (0..(i % 4))
            .map(|k| VehicleState {
                id: k,
                role: u8::from(k != 0),
                x: f64::from(i) + 0.25 * f64::from(k),
                y: -f64::from(k),
                vx: 1.5,
                vy: -0.5,
                heading: 0.75,
                speed: 2.5,
                length: 5.0,
                width: 2.0,
            })
            .collect(),
    }
}

pub fn action(i: u32) -> HighLevelAction {
    HighLevelAction {
        header: header(i),
        action: (i % 3) as u8,
        probabilities: [0.25, 0.5, 0.25],
        value: 1.5,
        log_prob: -0.75,
        policy_version: i,
    }
}

/// Log time of message `i` [ns].
pub fn log_time(i: u32) -> u64 {
    1_700_000_000_000_000_000 + u64::from(i) * 100_000_000
}

/// What the sample bag holds, in order: (topic, log time, CDR with header).
pub type Expected = Vec<(String, u64, Vec<u8>)>;

/// Writes `n` rounds of (control, states, action) to a bag at `dir`; flushes every
/// `flush_every` rounds (0: never) and returns, besides the messages, the file length after
/// each flush with the number of messages written by then.
pub fn write_sample(dir: &Path, n: u32, compression: Compression, flush_every: u32) -> (Expected, Vec<(u64, usize)>) {
    write_sample_flushing(dir, n, WriterOptions { compression, ..Default::default() }, flush_every)
}

/// [`write_sample`] with writer options of the caller's (no flushes).
pub fn write_sample_with(dir: &Path, n: u32, options: WriterOptions) -> Expected {
    write_sample_flushing(dir, n, options, 0).0
}

fn write_sample_flushing(
    dir: &Path,
    n: u32,
    options: WriterOptions,
    flush_every: u32,
) -> (Expected, Vec<(u64, usize)>) {
    let mut w = BagWriter::create(dir, options).unwrap();
    w.add_topic::<ControlCommand>(CONTROL, &QosProfile::reliable(10)).unwrap();
    w.add_topic::<VehicleStateArray>(STATES, &QosProfile::reliable(5)).unwrap();
    w.add_topic::<HighLevelAction>(ACTION, &QosProfile::transient_local(1)).unwrap();
    let mut expected = Vec::new();
    let mut flushes = Vec::new();
    for i in 0..n {
        let t = log_time(i);
        w.write(CONTROL, t, &control(i)).unwrap();
        w.write(STATES, t + 1, &states(i)).unwrap();
        w.write(ACTION, t + 2, &action(i)).unwrap();
        expected.push((CONTROL.to_string(), t, socialdrive_msgs::to_cdr(&control(i))));
        expected.push((STATES.to_string(), t + 1, socialdrive_msgs::to_cdr(&states(i))));
        expected.push((ACTION.to_string(), t + 2, socialdrive_msgs::to_cdr(&action(i))));
        if flush_every > 0 && (i + 1) % flush_every == 0 {
            w.flush().unwrap();
            flushes.push((std::fs::metadata(w.mcap_path()).unwrap().len(), expected.len()));
        }
    }
    w.finish().unwrap();
    (expected, flushes)
}

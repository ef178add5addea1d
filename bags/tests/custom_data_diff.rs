//! A bag's custom_data (where this suite records what produced it) and the topic-by-topic
//! comparison of two bags.

mod common;

use std::collections::BTreeMap;

use common::*;
use socialdrive_bags::{BagReader, BagWriter, DiffOptions, QosProfile, Tolerances, WriterOptions, diff_bags};
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, VehicleStateArray};

fn data() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("socialdrive.seed".to_string(), "7".to_string()),
        ("socialdrive.params".to_string(), "/**:\n  ros__parameters:\n    seed: 7\n".to_string()),
    ])
}

#[test]
fn custom_data_is_in_metadata_yaml_and_in_the_mcap_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("b");
    write_sample_with(&dir, 4, WriterOptions { custom_data: data(), ..Default::default() });
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("socialdrive.seed: '7'") || yaml.contains("socialdrive.seed: \"7\""), "{yaml}");
    // Directory bag (from metadata.yaml) and bare .mcap (from the Metadata record).
    assert_eq!(BagReader::open(&dir).unwrap().custom_data(), &data());
    assert_eq!(BagReader::open(dir.join("b_0.mcap")).unwrap().custom_data(), &data());
    // `bag info` shows it, the multi-line value indented under its key.
    let info = BagReader::open(&dir).unwrap().info().to_string();
    assert!(info.contains("Custom data:\n  socialdrive.params:\n    /**:\n      ros__parameters:\n"), "{info}");
    assert!(info.contains("  socialdrive.seed: 7\n"), "{info}");
}

#[test]
fn a_cut_bag_still_says_what_made_it_and_recover_keeps_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cut");
    write_sample_with(&dir, 50, WriterOptions { custom_data: data(), chunk_size: 512, ..Default::default() });
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let mcap = dir.join("cut_0.mcap");
    let len = std::fs::metadata(&mcap).unwrap().len();
    let f = std::fs::OpenOptions::new().write(true).open(&mcap).unwrap();
    f.set_len(len / 2).unwrap();
    assert_eq!(BagReader::open(&dir).unwrap().custom_data(), &data());
    let out = tmp.path().join("clean");
    socialdrive_bags::recover(&dir, &out).unwrap();
    assert_eq!(BagReader::open(&out).unwrap().custom_data(), &data());
}

#[test]
fn a_bag_without_custom_data_reads_as_empty() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("plain");
    write_sample(&dir, 2, socialdrive_bags::Compression::None, 0);
    assert!(BagReader::open(&dir).unwrap().custom_data().is_empty());
    assert!(!BagReader::open(&dir).unwrap().info().to_string().contains("Custom data"));
}

#[test]
fn a_bag_compared_with_itself_is_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("self");
    write_sample(&dir, 6, socialdrive_bags::Compression::Zstd, 0);
    let bag = BagReader::open(&dir).unwrap();
    let diff = diff_bags(&bag, &bag, &DiffOptions::default()).unwrap();
    assert!(diff.same(), "{diff}");
    assert_eq!(diff.topics.len(), 3);
    for t in &diff.topics {
        assert_eq!((t.count_a, t.count_b), (6, 6), "{}", t.topic);
        assert!(t.fields.iter().all(|f| f.max_deviation == 0.0), "{t:?}");
        assert!(t.first_difference.is_none());
    }
}

/// The sample bag, with message `changed` of the states changed by `f`, and `drop_last` fewer
/// control commands.
fn variant(dir: &std::path::Path, changed: u32, f: impl Fn(&mut VehicleStateArray), drop_last: u32) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
    w.add_topic::<ControlCommand>(CONTROL, &QosProfile::reliable(10)).unwrap();
    w.add_topic::<VehicleStateArray>(STATES, &QosProfile::reliable(5)).unwrap();
    w.add_topic::<HighLevelAction>(ACTION, &QosProfile::transient_local(1)).unwrap();
    let n = 6;
    for i in 0..n {
        let t = log_time(i);
        if i < n - drop_last {
            w.write(CONTROL, t, &control(i)).unwrap();
        }
        let mut s = states(i);
        if i == changed {
            f(&mut s);
        }
        w.write(STATES, t + 1, &s).unwrap();
        w.write(ACTION, t + 2, &action(i)).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_changed_field_is_named_with_its_message_stamp_and_both_values() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    variant(&a, 99, |_| {}, 0);
    // Message 3 has vehicles 0..3; move vehicle 1 by 1 mm and vehicle 2 by 4 mm.
    variant(
        &b,
        3,
        |s| {
            s.vehicles[1].x += 0.001;
            s.vehicles[2].x += 0.004;
        },
        1,
    );
    let (ra, rb) = (BagReader::open(&a).unwrap(), BagReader::open(&b).unwrap());
    let diff = diff_bags(&ra, &rb, &DiffOptions::default()).unwrap();
    assert!(!diff.same());
    let states = diff.topics.iter().find(|t| t.topic == STATES).unwrap();
    let first = states.first_difference.as_ref().expect("the states differ");
    assert_eq!(first.index, 3);
    assert_eq!(first.field, "vehicles[1].x");
    assert_eq!(first.log_time_ns, log_time(3) + 1);
    assert_eq!(first.stamp_ns, Some(3_500_000_000), "header stamp 3.5 s");
    assert_eq!((first.a.as_str(), first.b.as_str()), ("3.25", "3.251"));
    let x = states.fields.iter().find(|f| f.field == "vehicles[].x").unwrap();
    assert!((x.max_deviation - 0.004).abs() < 1e-12, "{x:?}");
    assert_eq!(x.at_log_time_ns, log_time(3) + 1);
    // One control command fewer: a count difference at the missing message.
    let control = diff.topics.iter().find(|t| t.topic == CONTROL).unwrap();
    assert_eq!((control.count_a, control.count_b), (6, 5));
    let d = control.first_difference.as_ref().unwrap();
    assert_eq!((d.index, d.field.as_str()), (5, "<count>"));
    assert!(diff.topics.iter().find(|t| t.topic == ACTION).unwrap().same());
    // The table names all of it.
    let table = diff.to_string();
    assert!(table.contains("vehicles[1].x: 3.25 vs 3.251"), "{table}");
    assert!(table.contains("stamp 3.500000000 s"), "{table}");

    // Within a tolerance on x the states are the same.
    let options = DiffOptions {
        tolerances: Tolerances::parse(&["x=0.005".into()]).unwrap(),
        topics: Some(vec![STATES.into()]),
        ..Default::default()
    };
    let diff = diff_bags(&ra, &rb, &options).unwrap();
    assert_eq!(diff.topics.len(), 1, "only the topics asked for");
    assert!(diff.same(), "{diff}");
    // 3 mm is not enough for the 4 mm: the first difference is then vehicle 2.
    let options = DiffOptions { tolerances: Tolerances::parse(&["x=0.003".into()]).unwrap(), ..options };
    let diff = diff_bags(&ra, &rb, &options).unwrap();
    assert_eq!(diff.topics[0].first_difference.as_ref().unwrap().field, "vehicles[2].x");
}

#[test]
fn a_vehicle_more_is_an_array_length_difference() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    variant(&a, 99, |_| {}, 0);
    variant(&b, 2, |s| s.vehicles.push(s.vehicles[0].clone()), 0);
    let diff =
        diff_bags(&BagReader::open(&a).unwrap(), &BagReader::open(&b).unwrap(), &DiffOptions::default()).unwrap();
    let states = diff.topics.iter().find(|t| t.topic == STATES).unwrap();
    let d = states.first_difference.as_ref().unwrap();
    assert_eq!((d.index, d.field.as_str(), d.a.as_str(), d.b.as_str()), (2, "vehicles.len()", "2", "3"));
}

#[test]
fn stamps_are_left_out_of_the_largest_deviation_unless_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    variant(&a, 99, |_| {}, 0);
    // Message 3: the stamp 0.5 s earlier (nanosec 5e8 → 0) and vehicle 1 moved by 4 mm.
    variant(
        &b,
        3,
        |s| {
            s.header.stamp.nanosec = 0;
            s.vehicles[1].x += 0.004;
        },
        0,
    );
    let (ra, rb) = (BagReader::open(&a).unwrap(), BagReader::open(&b).unwrap());
    let states = |options: &DiffOptions| {
        let diff = diff_bags(&ra, &rb, options).unwrap();
        let t = diff.topics.iter().find(|t| t.topic == STATES).unwrap().clone();
        (t, diff.to_string())
    };
    let (t, table) = states(&DiffOptions::default());
    let worst = t.largest_deviation.as_ref().expect("x deviates");
    assert_eq!(worst.field, "vehicles[].x");
    assert!((worst.max_deviation - 0.004).abs() < 1e-12, "{worst:?}");
    assert!(table.contains("vehicles[].x 4.000e-3 (exact)"), "{table}");
    // Still measured and compared: the stamp is the first difference (fields in name order).
    let stamp = t.fields.iter().find(|f| f.field == "header.stamp.nanosec").unwrap();
    assert_eq!(stamp.max_deviation, 5e8);
    assert_eq!(t.first_difference.as_ref().unwrap().field, "header.stamp.nanosec");

    let (t, table) = states(&DiffOptions { include_stamps: true, ..Default::default() });
    let worst = t.largest_deviation.as_ref().unwrap();
    assert_eq!((worst.field.as_str(), worst.max_deviation), ("header.stamp.nanosec", 5e8));
    assert!(table.contains("header.stamp.nanosec 5.000e8 (exact)"), "{table}");
}

//! Writing and reading bags: values, order, counts, metadata, errors.

mod common;

use common::*;
use socialdrive_bags::{BagError, BagReader, BagWriter, Compression, History, QosProfile, Reliability, WriterOptions};
use socialdrive_msgs::RosMessage;
use socialdrive_msgs::msg::{ControlCommand, HighLevelAction, VehicleStateArray};
use socialdrive_msgs::rosgraph_msgs::Clock;

#[test]
fn typed_messages_come_back_equal_and_in_order() {
    for compression in [Compression::Zstd, Compression::None] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run1");
        write_sample(&dir, 25, compression, 0);
        let reader = BagReader::open(&dir).unwrap();
        let controls: Vec<(u64, ControlCommand)> = reader.messages(CONTROL).map(Result::unwrap).collect();
        assert_eq!(controls.len(), 25);
        for (i, (t, m)) in controls.iter().enumerate() {
            assert_eq!(*t, log_time(i as u32));
            assert_eq!(*m, control(i as u32));
        }
        let states_back: Vec<VehicleStateArray> = reader.messages(STATES).map(|r| r.unwrap().1).collect();
        assert_eq!(states_back, (0..25).map(states).collect::<Vec<_>>());
        let actions: Vec<HighLevelAction> = reader.messages(ACTION).map(|r| r.unwrap().1).collect();
        assert_eq!(actions[7], action(7));

        let raw: Vec<_> = reader.raw_messages().map(Result::unwrap).collect();
        assert_eq!(raw.len(), 75);
        assert!(raw.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
        assert_eq!(raw[1].topic, STATES);
        assert_eq!(raw[1].type_name, VehicleStateArray::TYPE_NAME);
        assert_eq!(&raw[1].data[..4], &[0, 1, 0, 0]);
        assert_eq!(raw[1].data, socialdrive_msgs::to_cdr(&states(0)));
    }
}

#[test]
fn topics_and_info_describe_the_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("info_bag");
    write_sample(&dir, 10, Compression::Zstd, 0);
    let reader = BagReader::open(&dir).unwrap();
    let topics = reader.topics();
    assert_eq!(topics.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(), [CONTROL, STATES, ACTION]);
    let states_topic = &topics[1];
    assert_eq!(states_topic.type_name, "socialdrive_msgs/msg/VehicleStateArray");
    assert_eq!(states_topic.schema_text, VehicleStateArray::schema_text());
    assert_eq!(states_topic.schema_encoding, "ros2msg");
    assert_eq!(states_topic.serialization_format, "cdr");
    assert_eq!(states_topic.message_count, 10);
    assert_eq!(states_topic.qos, vec![QosProfile::reliable(5)]);
    assert_eq!(topics[2].qos, vec![QosProfile::transient_local(1)]);

    let info = reader.info();
    assert_eq!(info.files, ["info_bag_0.mcap"]);
    assert_eq!(info.message_count, 30);
    assert_eq!(info.start_time_ns, log_time(0));
    assert_eq!(info.end_time_ns, log_time(9) + 2);
    assert_eq!(info.duration_ns(), 900_000_002);
    assert_eq!(info.size_bytes, std::fs::metadata(dir.join("info_bag_0.mcap")).unwrap().len());
    let text = info.to_string();
    assert!(text.contains("Files:             info_bag_0.mcap"), "{text}");
    assert!(text.contains("Storage id:        mcap"), "{text}");
    assert!(text.contains("Duration:          0.900000002s"), "{text}");
    assert!(text.contains("Messages:          30"), "{text}");
    assert!(
        text.contains("Topic: /sim/vehicle_states | Type: socialdrive_msgs/msg/VehicleStateArray | Count: 10 | Serialization Format: cdr"),
        "{text}"
    );
    assert!(text.contains("Start:             Nov 14 2023 22:13:20.000000000 (1700000000.000000000)"), "{text}");
}

#[test]
fn metadata_yaml_is_rosbag2_version_9() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("meta");
    write_sample(&dir, 3, Compression::Zstd, 0);
    let text = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    let doc: serde_norway::Value = serde_norway::from_str(&text).unwrap();
    let info = &doc["rosbag2_bagfile_information"];
    assert_eq!(info["version"].as_u64(), Some(9));
    assert_eq!(info["storage_identifier"].as_str(), Some("mcap"));
    assert_eq!(info["relative_file_paths"][0].as_str(), Some("meta_0.mcap"));
    assert_eq!(info["message_count"].as_u64(), Some(9));
    assert_eq!(info["starting_time"]["nanoseconds_since_epoch"].as_u64(), Some(log_time(0)));
    assert_eq!(info["duration"]["nanoseconds"].as_u64(), Some(200_000_002));
    assert_eq!(info["compression_format"].as_str(), Some(""));
    assert_eq!(info["compression_mode"].as_str(), Some(""));
    assert_eq!(info["ros_distro"].as_str(), Some("jazzy"));
    assert_eq!(info["files"][0]["message_count"].as_u64(), Some(9));
    let t = &info["topics_with_message_count"][0];
    assert_eq!(t["message_count"].as_u64(), Some(3));
    assert_eq!(t["topic_metadata"]["name"].as_str(), Some(CONTROL));
    assert_eq!(t["topic_metadata"]["type"].as_str(), Some(ControlCommand::TYPE_NAME));
    assert_eq!(t["topic_metadata"]["serialization_format"].as_str(), Some("cdr"));
    let q = &t["topic_metadata"]["offered_qos_profiles"][0];
    assert_eq!(q["history"].as_str(), Some("keep_last"));
    assert_eq!(q["depth"].as_u64(), Some(10));
    assert_eq!(q["reliability"].as_str(), Some("reliable"));
    assert_eq!(q["deadline"]["sec"].as_u64(), Some(9_223_372_036));
    assert_eq!(q["deadline"]["nsec"].as_u64(), Some(854_775_807));
}

#[test]
fn a_bare_mcap_file_reads_like_the_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bare");
    let (expected, _) = write_sample(&dir, 4, Compression::None, 0);
    let reader = BagReader::open(dir.join("bare_0.mcap")).unwrap();
    let got: Vec<_> = reader.raw_messages().map(|m| m.map(|m| (m.topic, m.log_time_ns, m.data)).unwrap()).collect();
    assert_eq!(got, expected);
    assert_eq!(reader.info().message_count, 12);
}

#[test]
fn refuses_a_non_empty_directory_and_accepts_an_empty_one() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("x"), b"keep me").unwrap();
    let err = BagWriter::create(tmp.path(), WriterOptions::default()).err().expect("must refuse");
    assert!(matches!(err, BagError::DirectoryNotEmpty { .. }), "{err}");
    assert!(err.to_string().contains(&tmp.path().display().to_string()), "{err}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    BagWriter::create(&empty, WriterOptions::default()).unwrap().finish().unwrap();
    assert!(empty.join("metadata.yaml").exists());
}

#[test]
fn a_type_mismatch_names_both_types() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("mismatch");
    write_sample(&dir, 2, Compression::Zstd, 0);
    let reader = BagReader::open(&dir).unwrap();
    let items: Vec<_> = reader.messages::<Clock>(CONTROL).collect();
    assert_eq!(items.len(), 1);
    let err = items.into_iter().next().unwrap().unwrap_err().to_string();
    assert!(err.contains("rosgraph_msgs/msg/Clock") && err.contains("socialdrive_msgs/msg/ControlCommand"), "{err}");
    let err = reader.messages::<Clock>("/nope").next().unwrap().unwrap_err();
    assert!(err.to_string().contains("/nope"), "{err}");

    let mut w = BagWriter::create(tmp.path().join("w"), WriterOptions::default()).unwrap();
    w.add_topic::<ControlCommand>(CONTROL, &QosProfile::reliable(1)).unwrap();
    let err = w.write(CONTROL, 1, &Clock::default()).unwrap_err().to_string();
    assert!(err.contains("rosgraph_msgs/msg/Clock") && err.contains("ControlCommand"), "{err}");
    let err = w.add_topic::<Clock>(CONTROL, &QosProfile::reliable(1)).unwrap_err().to_string();
    assert!(err.contains("already registered"), "{err}");
    let err = w.write(CONTROL, 1, &control(0)).and_then(|_| w.write_raw("/other", 1, &[0, 1, 0, 0], true));
    assert!(err.unwrap_err().to_string().contains("unknown topic `/other`"));
}

#[test]
fn write_raw_adds_the_encapsulation_header_when_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("raw");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    w.add_raw_topic(
        CONTROL,
        ControlCommand::TYPE_NAME,
        ControlCommand::schema_text(),
        &QosProfile::reliable_keep_all(),
    )
    .unwrap();
    let payload = socialdrive_msgs::to_cdr_payload(&control(3));
    w.write_raw(CONTROL, 10, &payload, false).unwrap();
    w.write_raw(CONTROL, 11, &socialdrive_msgs::to_cdr(&control(4)), true).unwrap();
    assert!(w.write_raw(CONTROL, 12, &[0, 1], true).unwrap_err().to_string().contains("4-byte"));
    let summary = w.finish().unwrap();
    assert_eq!(summary.message_count, 2);
    let reader = BagReader::open(&dir).unwrap();
    let got: Vec<_> = reader.messages::<ControlCommand>(CONTROL).map(Result::unwrap).collect();
    assert_eq!(got, vec![(10, control(3)), (11, control(4))]);
    let q = &reader.topics()[0].qos[0];
    assert_eq!((q.history, q.reliability), (History::KeepAll, Reliability::Reliable));
}

#[test]
fn dropping_a_writer_finishes_the_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("dropped");
    {
        let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
        w.add_topic::<ControlCommand>(CONTROL, &QosProfile::reliable(1)).unwrap();
        w.write(CONTROL, 5, &control(1)).unwrap();
    }
    let reader = BagReader::open(&dir).unwrap();
    assert_eq!(reader.info().message_count, 1);
    assert!(reader.raw_messages().all(|m| m.is_ok()));
}

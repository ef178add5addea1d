//! The DDS recorder: subscribes to ROS 2 topics of any type through raw RustDDS readers and
//! writes what arrives, byte for byte, to a rosbag2 MCAP bag.
//!
//! - **Topics**: the ones named, or `all` discovered ROS topics (`rt/…`); ROS's plumbing
//!   (`/rosout`, `/parameter_events`, `ros_discovery_info`) and service topics (`rq/`, `rr/`)
//!   only when asked. Topics are found by polling DDS discovery, so a publisher that appears
//!   late is recorded from when it appears.
//! - **Types**: from discovery (`pkg::msg::dds_::Type_` → `pkg/msg/Type`); the schema text
//!   from `socialdrive_msgs` for its types, else empty (with a warning naming the type).
//! - **Bytes**: the recorder never decodes; each sample is stored with the encapsulation
//!   header its publisher sent, so a malformed sample is stored as it came.
//! - **QoS**: see [`qos_map`]; the subscription is reliable keep-last with a deep history.
//! - **Times**: log time = receive time on the recorder's clock (wall clock, or the latest
//!   `/clock` with `use_sim_time`); publish time = the DDS source timestamp when the sample
//!   carries one, else the log time.
//! - **Durability of the file**: the chunk is closed and flushed to the operating system at
//!   least every `flush_interval` (500 ms by default; `--flush-interval-ms`, or the ROS
//!   parameter `flush_interval_ms`), by the wall clock while messages are scarce and by their
//!   log times while they stream in (the writer's `max_chunk_duration_ns` is capped at it). A
//!   SIGKILL so loses at most the messages of the open chunk, those logged in the last
//!   `flush_interval` (fewer when the chunk reaches its `chunk_size`, 1 MiB, first; `bag
//!   recover` also salvages the part of the open chunk that reached the file), plus the samples
//!   received but not yet written (queued between the reader threads and the writer). On
//!   SIGINT / SIGTERM (via [`Shutdown`]), `max_duration` or `max_messages` the bag and
//!   `metadata.yaml` are finished.
//!
//! Each subscribed topic has a reader thread that hands samples to the writing thread over a
//! channel, so compressing a chunk never holds up reception.

mod cli;
pub(crate) mod names;
pub mod qos_map;
pub(crate) mod raw;

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};
use rustdds::{DomainParticipant, QosPolicies, Subscriber, Timestamp, TopicKind};
use socialdrive_bags::{BagError, BagSummary, BagWriter, QosProfile, WriterOptions};
use tracing::{debug, info, warn};

pub use cli::{RecordArgs, record_command};

use crate::args::RosArgs;
use crate::bag_node_error::BagNodeError;
use crate::clock::RosClock;
use crate::context::{ContextConfig, RosNode};
use crate::shutdown::Shutdown;
use names::DdsTopic;
use raw::{RawAdapter, RawSample};

/// What to record, where, and when to stop.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    /// The bag directory to create (it must not exist, or be empty).
    pub output: PathBuf,
    /// ROS topic names to record, e.g. `/simulator/vehicle_states` (relative names are taken
    /// from the root namespace). Ignored with `all`.
    pub topics: Vec<String>,
    /// Record every discovered ROS topic (`rt/…`) instead of `topics`.
    pub all: bool,
    /// With `all`: also `/rosout`, `/parameter_events` and non-ROS DDS topics such as
    /// `ros_discovery_info` (stored under their DDS names).
    pub include_hidden_topics: bool,
    /// With `all`: also service request / reply topics (`rq/…`, `rr/…`, stored under their
    /// DDS names with `avoid_ros_namespace_conventions`).
    pub include_services: bool,
    /// Chunk compression and size of the bag.
    pub writer: WriterOptions,
    /// Subscription history depth, keep-last [samples]: how many samples a topic may queue
    /// in the DDS reader before the oldest is lost.
    pub history_depth: u32,
    /// Longest time between chunk flushes [s]: what a SIGKILL can lose at most (see the
    /// module's documentation). It also caps `writer.max_chunk_duration_ns`, so that a steady
    /// stream of messages, which keeps the writing loop busy, still closes chunks this often.
    pub flush_interval: Duration,
    /// How often DDS discovery is polled for new topics [s].
    pub discovery_interval: Duration,
    /// Stop after this long [s] (`None`: until shut down).
    pub max_duration: Option<Duration>,
    /// Stop after this many messages (`None`: no limit).
    pub max_messages: Option<u64>,
    /// Log times from the latest `/clock` instead of the wall clock (ROS 2's `use_sim_time`).
    pub use_sim_time: bool,
    /// The recorder's node name (as `ros2 bag record`'s `rosbag2_recorder`).
    pub node_name: String,
    /// ROS arguments of the recorder node (`-r __ns:=`, `-r __node:=`).
    pub ros_args: RosArgs,
    /// The DDS participant (`None`: from `ROS_DOMAIN_ID` / `ROS_AUTOMATIC_DISCOVERY_RANGE`).
    pub context: Option<ContextConfig>,
    /// Incremented each time the recorder starts reading a topic, so that a launcher can wait
    /// for it before the first messages flow.
    pub subscribed_topics: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            output: PathBuf::from("rosbag2"),
            topics: Vec::new(),
            all: false,
            include_hidden_topics: false,
            include_services: false,
            writer: WriterOptions::default(),
            history_depth: 1000,
            flush_interval: Duration::from_millis(500),
            discovery_interval: Duration::from_millis(100),
            max_duration: None,
            max_messages: None,
            use_sim_time: false,
            node_name: "socialdrive_recorder".into(),
            ros_args: RosArgs::default(),
            context: None,
            subscribed_topics: None,
        }
    }
}

impl RecordConfig {
    /// The settings as the node's (read-only) ROS parameters, named after the options.
    pub fn parameters(&self) -> crate::param_services::ParamTable {
        use socialdrive_params::ParamValue::{Bool, Double, Integer, String as Str, StringArray};
        let secs = |d: Option<Duration>| d.map_or(0.0, |d| d.as_secs_f64());
        crate::param_services::read_only_table(vec![
            ("output", Str(self.output.display().to_string()), "The bag directory being written."),
            ("topics", StringArray(self.topics.clone()), "The topics recorded (ignored with `all`)."),
            ("all", Bool(self.all), "Record every discovered ROS topic."),
            (
                "include_hidden_topics",
                Bool(self.include_hidden_topics),
                "With `all`: also /rosout, /parameter_events and non-ROS DDS topics.",
            ),
            ("include_services", Bool(self.include_services), "With `all`: also service request / reply topics."),
            (
                "compression",
                Str(match self.writer.compression {
                    socialdrive_bags::Compression::Zstd => "zstd".into(),
                    socialdrive_bags::Compression::None => "none".into(),
                }),
                "Chunk compression: zstd or none.",
            ),
            ("history_depth", Integer(i64::from(self.history_depth)), "Subscription history depth [samples]."),
            (
                "flush_interval_ms",
                Integer(self.flush_interval.as_millis() as i64),
                "Longest time between flushes to disk [ms]: what a SIGKILL of the recorder can lose at most.",
            ),
            ("max_duration", Double(secs(self.max_duration)), "Stop after this long [s] (0: no limit)."),
            (
                "max_messages",
                Integer(self.max_messages.map_or(0, |m| m as i64)),
                "Stop after this many messages (0: no limit).",
            ),
            ("use_sim_time", Bool(self.use_sim_time), "Log times from /clock instead of the wall clock."),
        ])
    }

    fn check(&self) -> Result<Vec<String>, BagError> {
        let invalid = |reason: String| BagError::Invalid { path: self.output.clone(), reason };
        if !self.all && self.topics.is_empty() {
            return Err(invalid("nothing to record: name topics or record all of them".into()));
        }
        if self.history_depth == 0 {
            return Err(invalid("history_depth must be ≥ 1 sample".into()));
        }
        if self.flush_interval.is_zero() || self.discovery_interval.is_zero() {
            return Err(invalid("flush_interval and discovery_interval must be > 0 s".into()));
        }
        if self.all {
            return Ok(Vec::new());
        }
        self.topics.iter().map(|t| names::absolute_topic_name(t).map_err(invalid)).collect()
    }

    /// The bag's writer options: `writer`, with `max_chunk_duration_ns` capped at
    /// `flush_interval`.
    fn writer_options(&self) -> WriterOptions {
        let mut options = self.writer.clone();
        let flush_ns = u64::try_from(self.flush_interval.as_nanos()).unwrap_or(u64::MAX);
        options.max_chunk_duration_ns = Some(options.max_chunk_duration_ns.map_or(flush_ns, |d| d.min(flush_ns)));
        options
    }
}

/// What a reader thread hands to the writing thread.
struct Received {
    /// Index into the subscribed topics.
    topic: usize,
    sample: RawSample,
    /// DDS source timestamp [ns since the Unix epoch].
    source_time_ns: Option<u64>,
}

/// One subscribed topic.
struct Subscribed {
    name: String,
    thread: Option<JoinHandle<()>>,
}

/// Why recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StopReason {
    Shutdown,
    MaxDuration,
    MaxMessages,
}

/// The DDS participant (from `context`, or the environment) and a node `name` on it, for the
/// recorder or the player (`role`, named in errors).
pub(crate) fn open_node(
    context: Option<ContextConfig>,
    name: &str,
    ros_args: &RosArgs,
    role: &str,
) -> Result<(ros2_client::Context, RosNode), BagNodeError> {
    let dds = |what: &str, e: &dyn std::fmt::Display| BagNodeError::Dds(format!("{what}: {e}"));
    let context_config = match context {
        Some(c) => c,
        None => ContextConfig::for_node(ros_args).map_err(|e| dds("DDS configuration", &e))?,
    };
    let context = context_config.create().map_err(|e| dds("creating the DDS participant", &format!("{e:#}")))?;
    let node = RosNode::new(&context, name, ros_args)
        .map_err(|e| dds(&format!("creating the {role} node"), &format!("{e:#}")))?;
    Ok((context, node))
}

/// Records until shut down (or `max_duration` / `max_messages`), then finishes the bag.
pub fn record(config: &RecordConfig, shutdown: &Shutdown) -> Result<BagSummary, BagNodeError> {
    let wanted = config.check()?;
    let dds = |what: &str, e: &dyn std::fmt::Display| BagNodeError::Dds(format!("{what}: {e}"));
    let (context, mut node) = open_node(config.context.clone(), &config.node_name, &config.ros_args, "recorder")?;
    let _params = crate::param_services::ParamServices::start(&mut node, config.parameters())
        .map_err(|e| dds("starting the parameter services", &format!("{e:#}")))?;
    let mut clock =
        RosClock::new(&mut node, config.use_sim_time).map_err(|e| dds("subscribing to /clock", &format!("{e:#}")))?;
    let participant = context.domain_participant();
    let subscriber =
        participant.create_subscriber(&QosPolicies::qos_none()).map_err(|e| dds("creating the DDS subscriber", &e))?;
    // The raw readers, announced as this node's in ros_discovery_info (`ros2 node info`).
    let announcer = crate::graph_info::EndpointAnnouncer::start(&context, node.fqn())
        .map_err(|e| dds("announcing the recorder node", &e))?;

    let mut writer = BagWriter::create(&config.output, config.writer_options())?;
    let (tx, rx) = mpsc::channel::<Received>();
    let stop_readers = Shutdown::new();
    let mut subscribed: Vec<Subscribed> = Vec::new();
    let mut known_dds_topics: BTreeSet<String> = BTreeSet::new();
    info!(bag = %config.output.display(), topics = ?wanted, all = config.all, "recording");

    let start = Instant::now();
    let mut last_flush = Instant::now();
    let mut last_discovery: Option<Instant> = None;
    let mut written: u64 = 0;
    let tick = Duration::from_millis(20).min(config.flush_interval).min(config.discovery_interval);
    let stop = loop {
        if shutdown.requested() {
            break StopReason::Shutdown;
        }
        if config.max_duration.is_some_and(|d| start.elapsed() >= d) {
            break StopReason::MaxDuration;
        }
        if config.max_messages.is_some_and(|m| written >= m) {
            break StopReason::MaxMessages;
        }
        if last_discovery.is_none_or(|t| t.elapsed() >= config.discovery_interval) {
            let found = discover(&participant, config, &wanted, &mut known_dds_topics);
            for topic in found {
                let index = subscribed.len();
                match subscribe(&participant, &subscriber, &mut writer, topic, config, index, &tx, &stop_readers) {
                    Ok((s, reader)) => {
                        announcer.add_reader(reader);
                        subscribed.push(s);
                        if let Some(count) = &config.subscribed_topics {
                            count.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        }
                    }
                    Err(e) => warn!("not recording a topic: {e}"),
                }
            }
            last_discovery = Some(Instant::now());
        }
        match rx.recv_timeout(tick) {
            Ok(first) => {
                // Write what is queued, up to the message limit, without re-checking the rest.
                let mut next = Some(first);
                while let Some(m) = next.take() {
                    store(&mut writer, &subscribed, &mut clock, m)?;
                    written += 1;
                    if config.max_messages.is_some_and(|max| written >= max) {
                        break;
                    }
                    next = rx.try_recv().ok();
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => unreachable!("the recorder holds a sender"),
        }
        if last_flush.elapsed() >= config.flush_interval {
            writer.flush()?;
            last_flush = Instant::now();
        }
    };

    stop_readers.request();
    drop(tx);
    for s in subscribed.iter_mut() {
        if s.thread.take().is_some_and(|t| t.join().is_err()) {
            warn!(topic = %s.name, "the topic's reader thread panicked");
        }
    }
    // Samples received before the stop are kept (up to the message limit).
    while let Ok(m) = rx.try_recv() {
        if config.max_messages.is_some_and(|max| written >= max) {
            break;
        }
        store(&mut writer, &subscribed, &mut clock, m)?;
        written += 1;
    }
    for t in &wanted {
        if !subscribed.iter().any(|s| &s.name == t) {
            warn!(topic = %t, "requested topic was never published: nothing recorded");
        }
    }
    let summary = writer.finish()?;
    info!(
        bag = %summary.dir.display(),
        messages = summary.message_count,
        topics = summary.topic_message_counts.len(),
        ?stop,
        seconds = start.elapsed().as_secs_f64(),
        "recording finished"
    );
    Ok(summary)
}

fn store(writer: &mut BagWriter, subscribed: &[Subscribed], clock: &mut RosClock, m: Received) -> Result<(), BagError> {
    let log_time_ns = time_ns(&clock.now());
    let topic = &subscribed[m.topic].name;
    writer.write_raw_at(topic, log_time_ns, m.source_time_ns.unwrap_or(log_time_ns), &m.sample.with_header(), true)
}

fn time_ns(t: &socialdrive_msgs::builtin_interfaces::Time) -> u64 {
    u64::try_from(t.sec).unwrap_or(0) * 1_000_000_000 + u64::from(t.nanosec)
}

/// A DDS timestamp as ns since the Unix epoch (`None` for the invalid / infinite values).
fn timestamp_ns(t: Timestamp) -> Option<u64> {
    if t == Timestamp::INVALID || t == Timestamp::INFINITE || t == Timestamp::ZERO {
        return None;
    }
    let ticks = t.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xffff_ffff;
    Some(secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32))
}

/// A topic found in discovery and chosen for recording.
struct FoundTopic {
    /// The bag topic name (ROS name, or the DDS name for non-ROS topics).
    name: String,
    dds_name: String,
    dds_type: String,
    type_name: String,
    /// What its publishers offered.
    offered: Vec<QosProfile>,
    avoid_ros_namespace_conventions: bool,
}

/// The topics with publishers that are wanted and not yet subscribed.
fn discover(
    participant: &DomainParticipant,
    config: &RecordConfig,
    wanted: &[String],
    known: &mut BTreeSet<String>,
) -> Vec<FoundTopic> {
    // DDS topic name → (its type, each publisher's offered QoS).
    let mut topics: BTreeMap<String, (String, Vec<QosProfile>)> = BTreeMap::new();
    for w in participant.discovered_writers() {
        let data = &w.publication_topic_data;
        if known.contains(&data.topic_name) {
            continue;
        }
        let entry = topics.entry(data.topic_name.clone()).or_insert_with(|| (data.type_name.clone(), Vec::new()));
        if entry.0 != data.type_name {
            warn!(topic = %data.topic_name, first = %entry.0, other = %data.type_name, "publishers disagree on the type; recording the first");
            continue;
        }
        entry.1.push(qos_map::offered_qos(data));
    }
    let mut found = Vec::new();
    for (dds_name, (dds_type, offered)) in topics {
        let (name, avoid, ros) = match names::classify_dds_topic(&dds_name) {
            DdsTopic::Ros(n) => (n, false, true),
            DdsTopic::RosInternal(n) => {
                if !(wanted.contains(&n) || config.all && config.include_hidden_topics) {
                    continue;
                }
                (n, false, true)
            }
            DdsTopic::Service(n) => {
                if !(config.all && config.include_services) {
                    continue;
                }
                (n, true, true)
            }
            DdsTopic::Other(n) => {
                if !(config.all && config.include_hidden_topics) {
                    continue;
                }
                (n, true, false)
            }
        };
        if !config.all && !wanted.contains(&name) {
            continue;
        }
        let type_name = match names::ros_type_name(&dds_type) {
            Some(t) => t,
            None => {
                if ros {
                    warn!(topic = %name, dds_type = %dds_type, "the DDS type name is not ROS 2-mangled; stored as it is");
                }
                dds_type.clone()
            }
        };
        known.insert(dds_name.clone());
        found.push(FoundTopic { name, dds_name, dds_type, type_name, offered, avoid_ros_namespace_conventions: avoid });
    }
    found
}

/// Registers `topic` in the bag and starts its reader thread; also gives the reader's GUID.
#[allow(clippy::too_many_arguments)]
fn subscribe(
    participant: &DomainParticipant,
    subscriber: &Subscriber,
    writer: &mut BagWriter,
    topic: FoundTopic,
    config: &RecordConfig,
    index: usize,
    tx: &mpsc::Sender<Received>,
    stop: &Shutdown,
) -> Result<(Subscribed, rustdds::GUID), BagNodeError> {
    let schema = match socialdrive_msgs::type_info(&topic.type_name) {
        Some(info) => info.schema_text,
        None => {
            warn!(topic = %topic.name, r#type = %topic.type_name, "type unknown to socialdrive_msgs: recorded with an empty schema");
            ""
        }
    };
    let stored_qos = match qos_map::socialdrive_profile(&topic.name, &topic.type_name) {
        Some(p) => qos_map::bag_qos(&p),
        None => topic.offered.first().copied().unwrap_or_else(|| QosProfile::reliable(10)),
    };
    let stored_qos =
        QosProfile { avoid_ros_namespace_conventions: topic.avoid_ros_namespace_conventions, ..stored_qos };
    writer.add_raw_topic(&topic.name, &topic.type_name, schema, &stored_qos)?;

    let sub_qos = QosPolicies::from(&qos_map::subscription_qos(&topic.offered, config.history_depth));
    let dds_err = |what: &str, e: &dyn std::fmt::Display| BagNodeError::Dds(format!("{}: {what}: {e}", topic.name));
    let dds_topic = participant
        .create_topic(topic.dds_name.clone(), topic.dds_type.clone(), &sub_qos, TopicKind::NoKey)
        .map_err(|e| dds_err("creating the DDS topic", &e))?;
    let reader = subscriber
        .create_simple_datareader_no_key::<RawSample, RawAdapter>(&dds_topic, Some(sub_qos))
        .map_err(|e| dds_err("creating the reader", &e))?;
    let guid = reader.guid();
    let (tx, stop) = (tx.clone(), stop.clone());
    let name = topic.name.clone();
    let thread = std::thread::Builder::new()
        .name(format!("rec{}", topic.name))
        .spawn(move || read_topic(reader, index, &name, &tx, &stop))
        .map_err(|e| BagNodeError::Dds(format!("{}: starting the reader thread: {e}", topic.name)))?;
    info!(topic = %topic.name, r#type = %topic.type_name, publishers = topic.offered.len(), qos = ?stored_qos.reliability, "recording topic");
    Ok((Subscribed { name: topic.name, thread: Some(thread) }, guid))
}

/// A reader thread: forwards every sample until `stop`, then what is left in the reader.
fn read_topic(
    reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
    index: usize,
    name: &str,
    tx: &mpsc::Sender<Received>,
    stop: &Shutdown,
) {
    let forward = |dcc: rustdds::no_key::DeserializedCacheChange<RawSample>| {
        let source_time_ns = dcc.source_timestamp().and_then(timestamp_ns);
        tx.send(Received { topic: index, sample: dcc.into_value(), source_time_ns }).is_ok()
    };
    let mut errors: u64 = 0;
    smol::block_on(async {
        let stream = reader.as_async_stream();
        futures::pin_mut!(stream);
        loop {
            if stop.requested() {
                break;
            }
            let timer = FutureExt::fuse(smol::Timer::after(Duration::from_millis(50)));
            futures::pin_mut!(timer);
            futures::select! {
                item = stream.next() => match item {
                    Some(Ok(dcc)) => if !forward(dcc) { return },
                    Some(Err(e)) => {
                        errors += 1;
                        warn!(topic = %name, "a sample could not be taken from DDS: {e}");
                    }
                    None => break,
                },
                _ = timer => {}
            }
        }
    });
    while let Ok(Some(dcc)) = reader.try_take_one() {
        if !forward(dcc) {
            break;
        }
    }
    debug!(topic = %name, errors, "reader stopped");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_timestamps_become_unix_nanoseconds() {
        let t = Timestamp::from_ticks((1_700_000_000u64 << 32) | (1u64 << 31));
        assert_eq!(timestamp_ns(t), Some(1_700_000_000_500_000_000));
        assert_eq!(timestamp_ns(Timestamp::INVALID), None);
        assert_eq!(timestamp_ns(Timestamp::ZERO), None);
    }

    #[test]
    fn chunks_span_at_most_the_flush_interval() {
        let c = RecordConfig::default();
        assert_eq!(c.writer_options().max_chunk_duration_ns, Some(500_000_000), "500 ms, under the writer's 1 s");
        let c = RecordConfig {
            flush_interval: Duration::from_secs(5),
            writer: WriterOptions { max_chunk_duration_ns: None, ..Default::default() },
            ..Default::default()
        };
        assert_eq!(c.writer_options().max_chunk_duration_ns, Some(5_000_000_000));
        let c = RecordConfig { flush_interval: Duration::from_secs(5), ..Default::default() };
        assert_eq!(c.writer_options().max_chunk_duration_ns, Some(1_000_000_000), "the writer's own limit is kept");
    }

    #[test]
    fn a_config_without_topics_is_refused_by_name() {
        let e = record(&RecordConfig::default(), &Shutdown::new()).unwrap_err();
        assert!(e.to_string().contains("nothing to record"), "{e}");
        let c = RecordConfig { topics: vec!["/a b".into()], ..Default::default() };
        assert!(record(&c, &Shutdown::new()).unwrap_err().to_string().contains("not allowed"));
    }
}

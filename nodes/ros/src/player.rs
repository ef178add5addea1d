//! The DDS player: republishes a bag's messages, byte for byte, each topic with its own type
//! name and the QoS profile the bag recorded, at the original timing scaled by `rate`.
//!
//! - **Timing**: message *i* goes out `(log_i − log_0) / rate` after the start (`rate = 0`:
//!   as fast as possible). Messages come in log-time order ([`BagReader::raw_messages`]).
//! - **`/clock`**: unless the bag has a `/clock` topic of its own (which is then replayed like
//!   any other), `rosgraph_msgs/Clock` is published from the log times: before the first
//!   message, at `clock_rate_hz` of wall time while playing (never ahead of the next message),
//!   and the last log time at the end. It never goes backwards: with `loop`, each pass is
//!   shifted by the bag's duration plus one clock period.
//! - **Start**: waits, bounded by `wait_for_subscribers`, until every topic has a matched
//!   subscription of the topic's own type, so that the first messages are not lost; `/clock`
//!   at most `clock_wait` longer than the others. (RustDDS matches by topic name alone: every
//!   ros2-client node's `builtin_interfaces/msg/Time` reader of `/clock` would otherwise count
//!   as a `/clock` subscriber.)
//! - **End**: waits, bounded by `ack_timeout`, until reliable subscribers have acknowledged
//!   everything.
//! - **Damage**: every intact message is played, then the bag's error is returned.

mod cli;

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bytes::Bytes;
use rustdds::no_key::DataWriter;
use rustdds::{DataWriterStatus, Publisher, QosPolicies, RTPSEntity, StatusEvented, TopicKind};
use socialdrive_bags::{BagError, BagReader, QosProfile, TopicInfo};
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::rosgraph_msgs::Clock;
use tracing::{debug, info, warn};

pub use cli::{PlayArgs, play_command};

use crate::args::RosArgs;
use crate::bag_node_error::BagNodeError;
use crate::context::{ContextConfig, RosNode, RosPublisher};
use crate::graph_info::EndpointAnnouncer;
use crate::recorder::raw::{CdrBe, CdrLe, Encapsulation, RawPayload, RawSerializer, Representation, split_header};
use crate::recorder::{names, qos_map};
use crate::shutdown::Shutdown;

/// The topic the clock is published on.
pub const CLOCK_TOPIC: &str = "/clock";

/// What to play and how.
#[derive(Debug, Clone)]
pub struct PlayConfig {
    /// The bag: a rosbag2 directory or a bare `.mcap`.
    pub bag: PathBuf,
    /// Playback speed factor [-]: 1 = original timing, 2 = twice as fast, 0 = as fast as
    /// possible.
    pub rate: f64,
    /// Topics to play (empty: all of the bag's).
    pub topics: Vec<String>,
    /// Play the bag again and again until shut down.
    pub loop_playback: bool,
    /// Publish `/clock` from the log times (unless the bag has `/clock`, which is replayed).
    pub publish_clock: bool,
    /// `/clock` publication rate while playing [Hz] (wall time).
    pub clock_rate_hz: f64,
    /// Longest wait for every topic to have a matched subscription before starting [s]
    /// (zero: start at once).
    pub wait_for_subscribers: Duration,
    /// Longest wait for a `/clock` subscriber once every other topic has one [s] (within
    /// `wait_for_subscribers`): nodes that do not use simulated time never read `/clock`.
    pub clock_wait: Duration,
    /// Pause after the subscriptions matched, for the subscribers to match the publishers in
    /// turn [s].
    pub match_settle: Duration,
    /// Longest wait at the end for reliable subscribers to acknowledge everything [s].
    pub ack_timeout: Duration,
    /// Smallest history depth of the publishers [samples] (the bag's depth if larger; a
    /// transient-local topic keeps the bag's depth): how far a reliable subscriber may lag
    /// before messages are lost.
    pub min_history_depth: u32,
    /// How long a reliable publish waits for room in a full send window [s].
    pub publish_block: Duration,
    /// The player's node name.
    pub node_name: String,
    /// ROS arguments of the player node (`-r __ns:=`, `-r __node:=`).
    pub ros_args: RosArgs,
    /// The DDS participant (`None`: from `ROS_DOMAIN_ID` / `ROS_AUTOMATIC_DISCOVERY_RANGE`).
    pub context: Option<ContextConfig>,
}

impl Default for PlayConfig {
    fn default() -> Self {
        Self {
            bag: PathBuf::new(),
            rate: 1.0,
            topics: Vec::new(),
            loop_playback: false,
            publish_clock: true,
            clock_rate_hz: 40.0,
            wait_for_subscribers: Duration::from_secs(3),
            clock_wait: Duration::from_secs(1),
            match_settle: Duration::from_millis(200),
            ack_timeout: Duration::from_secs(5),
            min_history_depth: 1000,
            publish_block: Duration::from_millis(500),
            node_name: "socialdrive_player".into(),
            ros_args: RosArgs::default(),
            context: None,
        }
    }
}

impl PlayConfig {
    /// The settings as the node's (read-only) ROS parameters, named after the options.
    pub fn parameters(&self) -> crate::param_services::ParamTable {
        use socialdrive_params::ParamValue::{Bool, Double, String as Str, StringArray};
        crate::param_services::read_only_table(vec![
            ("bag", Str(self.bag.display().to_string()), "The bag played: a rosbag2 directory or an .mcap file."),
            ("rate", Double(self.rate), "Playback speed factor [-] (1: original timing, 0: as fast as possible)."),
            ("topics", StringArray(self.topics.clone()), "The topics played (empty: all of the bag's)."),
            ("loop", Bool(self.loop_playback), "Play again and again until stopped."),
            ("publish_clock", Bool(self.publish_clock), "Publish /clock from the log times (unless the bag has it)."),
            ("clock_rate_hz", Double(self.clock_rate_hz), "/clock publication rate while playing [Hz]."),
            (
                "wait_for_subscribers",
                Double(self.wait_for_subscribers.as_secs_f64()),
                "Longest wait for subscribers before starting [s].",
            ),
        ])
    }

    fn check(&self) -> Result<(), BagError> {
        let invalid = |reason: String| Err(BagError::Invalid { path: self.bag.clone(), reason });
        if !(self.rate.is_finite() && self.rate >= 0.0) {
            return invalid(format!("rate {}: must be ≥ 0 (0: as fast as possible)", self.rate));
        }
        if !(self.clock_rate_hz.is_finite() && self.clock_rate_hz > 0.0) {
            return invalid(format!("clock rate {} Hz: must be > 0", self.clock_rate_hz));
        }
        if self.min_history_depth == 0 {
            return invalid("min_history_depth must be ≥ 1 sample".into());
        }
        Ok(())
    }
}

/// What was played.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PlayReport {
    /// Messages published, all topics and passes.
    pub published: u64,
    /// Messages published per topic.
    pub per_topic: BTreeMap<String, u64>,
    /// `/clock` messages published by the player (0 when the bag's own are replayed).
    pub clock_published: u64,
    /// Messages not published: an encapsulation other than plain CDR, or a publish error.
    pub failed: u64,
    /// Passes over the bag begun (1 without `loop`).
    pub passes: u32,
    /// Whether playback was cut short by the shutdown flag.
    pub interrupted: bool,
    /// Wall time from the first message to the last [ns].
    pub wall_ns: u64,
    /// Topics (`/clock` included) that had no subscriber of their type when playback began:
    /// `wait_for_subscribers` (or, for `/clock`, `clock_wait`) ran out, or was zero, before one
    /// matched.
    pub unmatched_at_start: Vec<String>,
}

/// A raw writer of one encapsulation.
enum RawWriter {
    Le(DataWriter<RawPayload, RawSerializer<CdrLe>>),
    Be(DataWriter<RawPayload, RawSerializer<CdrBe>>),
}

impl RawWriter {
    fn write(&self, payload: Bytes) -> Result<(), String> {
        let r = match self {
            Self::Le(w) => w.write(RawPayload(payload), None),
            Self::Be(w) => w.write(RawPayload(payload), None),
        };
        r.map_err(|e| e.to_string())
    }

    /// Drains the writer's status events; the current matched-subscription count if one
    /// said so.
    fn matched_update(&self) -> Option<i32> {
        let mut latest = None;
        loop {
            let status = match self {
                Self::Le(w) => w.try_recv_status(),
                Self::Be(w) => w.try_recv_status(),
            };
            match status {
                Some(DataWriterStatus::PublicationMatched { current, .. }) => latest = Some(current.count()),
                Some(_) => {}
                None => return latest,
            }
        }
    }

    fn guid(&self) -> rustdds::GUID {
        match self {
            Self::Le(w) => w.guid(),
            Self::Be(w) => w.guid(),
        }
    }

    fn wait_for_acknowledgments(&self, max_wait: Duration) -> bool {
        let r = match self {
            Self::Le(w) => w.wait_for_acknowledgments(max_wait),
            Self::Be(w) => w.wait_for_acknowledgments(max_wait),
        };
        matches!(r, Ok(true))
    }
}

/// One played topic: its DDS topic and a writer per encapsulation met.
struct PlayTopic {
    name: String,
    reliable: bool,
    dds_topic: rustdds::Topic,
    /// The DDS topic and type names, to tell this topic's readers from other types' ones.
    dds_name: String,
    dds_type: String,
    qos: QosPolicies,
    le: RawWriter,
    be: Option<RawWriter>,
    matched: i32,
}

impl PlayTopic {
    fn writer(
        &mut self,
        publisher: &Publisher,
        announcer: &EndpointAnnouncer,
        representation: Representation,
    ) -> Result<&RawWriter, String> {
        match representation {
            Representation::CdrLe => Ok(&self.le),
            Representation::CdrBe => {
                if self.be.is_none() {
                    warn!(topic = %self.name, "big-endian CDR in the bag: adding a big-endian publisher");
                    let be = create_writer::<CdrBe>(publisher, &self.dds_topic, &self.qos, RawWriter::Be)?;
                    announcer.add_writer(be.guid());
                    self.be = Some(be);
                }
                Ok(self.be.as_ref().expect("just created"))
            }
        }
    }
}

fn create_writer<E: Encapsulation>(
    publisher: &Publisher,
    topic: &rustdds::Topic,
    qos: &QosPolicies,
    wrap: fn(DataWriter<RawPayload, RawSerializer<E>>) -> RawWriter,
) -> Result<RawWriter, String> {
    publisher
        .create_datawriter_no_key::<RawPayload, RawSerializer<E>>(topic, Some(qos.clone()))
        .map(wrap)
        .map_err(|e| format!("creating the publisher: {e}"))
}

/// Plays the bag (again and again with `loop_playback`) until its end or the shutdown flag.
pub fn play(config: &PlayConfig, shutdown: &Shutdown) -> Result<PlayReport, BagNodeError> {
    config.check()?;
    let reader = BagReader::open(&config.bag)?;
    let selected = select_topics(&reader, &config.topics)?;
    let dds = |what: &str, e: &dyn std::fmt::Display| BagNodeError::Dds(format!("{what}: {e}"));
    let (context, mut node) =
        crate::recorder::open_node(config.context.clone(), &config.node_name, &config.ros_args, "player")?;
    let _params = crate::param_services::ParamServices::start(&mut node, config.parameters())
        .map_err(|e| dds("starting the parameter services", &format!("{e:#}")))?;
    let participant = context.domain_participant();
    let publisher =
        participant.create_publisher(&QosPolicies::qos_none()).map_err(|e| dds("creating the DDS publisher", &e))?;

    let mut topics: Vec<PlayTopic> = Vec::new();
    for t in &selected {
        match create_topic(&participant, &publisher, t, config) {
            Ok(p) => topics.push(p),
            Err(e) => warn!(topic = %t.name, "not playing the topic: {e}"),
        }
    }
    let has_clock = selected.iter().any(|t| t.name == CLOCK_TOPIC);
    let mut clock = if config.publish_clock && !has_clock {
        let p = node
            .publisher::<Clock>(CLOCK_TOPIC, &crate::qos::clock())
            .map_err(|e| dds("creating the /clock publisher", &format!("{e:#}")))?;
        Some(ClockPublisher::new(p, config.clock_rate_hz))
    } else {
        None
    };
    // The raw writers, announced as this node's in ros_discovery_info (`ros2 node info`).
    let announcer =
        EndpointAnnouncer::start(&context, node.fqn()).map_err(|e| dds("announcing the player node", &e))?;
    for t in &topics {
        announcer.add_writer(t.le.guid());
    }
    let unmatched_at_start = wait_for_subscribers(&node, &mut topics, clock.as_ref(), config, shutdown);

    let index: HashMap<String, usize> = topics.iter().enumerate().map(|(i, t)| (t.name.clone(), i)).collect();
    let period_ns = (1e9 / config.clock_rate_hz) as u64;
    let shift_per_pass = reader.info().duration_ns() + period_ns;
    let mut report = PlayReport { unmatched_at_start, ..PlayReport::default() };
    let started = Instant::now();
    let outcome = loop {
        report.passes += 1;
        let before = report.published;
        let offset = u64::from(report.passes - 1) * shift_per_pass;
        let pass = Pass {
            reader: &reader,
            index: &index,
            publisher: &publisher,
            announcer: &announcer,
            config,
            shutdown,
            clock_offset_ns: offset,
        };
        match pass.run(&mut topics, clock.as_mut(), &mut report) {
            Err(e) => break Err(e),
            Ok(()) if report.interrupted || !config.loop_playback || shutdown.requested() => break Ok(()),
            // An empty pass would loop without end.
            Ok(()) if report.published == before => break Ok(()),
            Ok(()) => {}
        }
    };
    report.wall_ns = started.elapsed().as_nanos() as u64;
    report.clock_published = clock.as_ref().map_or(0, |c| c.published);
    await_acknowledgments(&topics, config.ack_timeout);
    for t in &topics {
        report.per_topic.entry(t.name.clone()).or_insert(0);
    }
    info!(
        bag = %config.bag.display(),
        published = report.published,
        failed = report.failed,
        clock = report.clock_published,
        passes = report.passes,
        interrupted = report.interrupted,
        seconds = report.wall_ns as f64 * 1e-9,
        "playback finished"
    );
    drop(announcer);
    drop(node);
    outcome.map(|()| report).map_err(BagNodeError::from)
}

/// The bag's topics to play: all, or the ones named (each must be in the bag).
fn select_topics(reader: &BagReader, wanted: &[String]) -> Result<Vec<TopicInfo>, BagError> {
    let all = reader.topics();
    if wanted.is_empty() {
        return Ok(all);
    }
    let mut out = Vec::new();
    for w in wanted {
        let found = all.iter().find(|t| &t.name == w).or_else(|| {
            let abs = names::absolute_topic_name(w).ok()?;
            all.iter().find(|t| t.name == abs)
        });
        match found {
            Some(t) => out.push(t.clone()),
            None => return Err(BagError::UnknownTopic { path: reader.path().to_path_buf(), topic: w.clone() }),
        }
    }
    Ok(out)
}

fn create_topic(
    participant: &rustdds::DomainParticipant,
    publisher: &Publisher,
    t: &TopicInfo,
    config: &PlayConfig,
) -> Result<PlayTopic, String> {
    let stored = match t.qos.first() {
        Some(q) => *q,
        None => {
            warn!(topic = %t.name, "the bag has no QoS for the topic: playing it reliable, keep-last 10");
            QosProfile::reliable(10)
        }
    };
    let dds_name = names::dds_topic_name(&t.name, stored.avoid_ros_namespace_conventions);
    let dds_type = match names::dds_type_name(&t.type_name) {
        Ok(n) => n,
        Err(_) if stored.avoid_ros_namespace_conventions => t.type_name.clone(),
        Err(e) => return Err(e),
    };
    let ros_qos = qos_map::publisher_qos(&stored, config.min_history_depth, config.publish_block);
    let qos = QosPolicies::from(&ros_qos);
    let dds_topic = participant
        .create_topic(dds_name.clone(), dds_type.clone(), &qos, TopicKind::NoKey)
        .map_err(|e| format!("creating DDS topic {dds_name}: {e}"))?;
    let le = create_writer::<CdrLe>(publisher, &dds_topic, &qos, RawWriter::Le)?;
    debug!(topic = %t.name, %dds_name, %dds_type, ?stored.reliability, "publisher");
    Ok(PlayTopic {
        name: t.name.clone(),
        reliable: matches!(ros_qos.reliability, ros2_client::qos::Reliability::Reliable { .. }),
        dds_topic,
        dds_name,
        dds_type,
        qos,
        le,
        be: None,
        matched: 0,
    })
}

/// Waits, at most `wait_for_subscribers`, until every topic has a matched subscription of its
/// type; `/clock` (ours or the bag's) at most `clock_wait` longer than the other topics, as
/// nodes that do not use simulated time never read it. Then `match_settle`. Returns the topics
/// still without a subscriber.
fn wait_for_subscribers(
    node: &RosNode,
    topics: &mut [PlayTopic],
    clock: Option<&ClockPublisher>,
    config: &PlayConfig,
    shutdown: &Shutdown,
) -> Vec<String> {
    let deadline = Instant::now() + config.wait_for_subscribers;
    let only_clock = topics.iter().all(|t| t.name == CLOCK_TOPIC);
    let mut clock_deadline = None;
    loop {
        for t in topics.iter_mut() {
            if let Some(n) = t.le.matched_update() {
                t.matched = n;
            }
        }
        // Matched (QoS compatible) and of the topic's type: RustDDS matches by name alone.
        let mut unmatched: Vec<String> = topics
            .iter()
            .filter(|t| t.matched <= 0 || node.discovered_reader_count(&t.dds_name, &t.dds_type) == 0)
            .map(|t| t.name.clone())
            .collect();
        if clock.is_some_and(|c| {
            node.subscription_count(&c.publisher) == 0 || node.typed_subscription_count(&c.publisher) == 0
        }) {
            unmatched.push(CLOCK_TOPIC.to_string());
        }
        let now = Instant::now();
        let waiting_for_clock_only = unmatched.iter().all(|t| t == CLOCK_TOPIC);
        let clock_gave_up =
            waiting_for_clock_only && !only_clock && now >= *clock_deadline.get_or_insert(now + config.clock_wait);
        if unmatched.is_empty() || clock_gave_up {
            if !unmatched.is_empty() {
                info!(after_s = config.clock_wait.as_secs_f64(), "starting without a /clock subscriber");
            }
            std::thread::sleep(config.match_settle);
            debug!(?unmatched, "subscribers matched");
            return unmatched;
        }
        if now >= deadline || shutdown.requested() {
            if !config.wait_for_subscribers.is_zero() {
                info!(?unmatched, "starting without subscribers on some topics");
            }
            return unmatched;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn await_acknowledgments(topics: &[PlayTopic], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    for t in topics.iter().filter(|t| t.reliable) {
        for w in std::iter::once(&t.le).chain(t.be.as_ref()) {
            let left = deadline.saturating_duration_since(Instant::now());
            if !w.wait_for_acknowledgments(left) {
                warn!(topic = %t.name, "not every reliable subscriber acknowledged every message");
            }
        }
    }
}

/// One pass over the bag.
struct Pass<'a> {
    reader: &'a BagReader,
    index: &'a HashMap<String, usize>,
    publisher: &'a Publisher,
    announcer: &'a EndpointAnnouncer,
    config: &'a PlayConfig,
    shutdown: &'a Shutdown,
    /// Added to every `/clock` value of this pass [ns].
    clock_offset_ns: u64,
}

impl Pass<'_> {
    fn run(
        &self,
        topics: &mut [PlayTopic],
        mut clock: Option<&mut ClockPublisher>,
        report: &mut PlayReport,
    ) -> Result<(), BagError> {
        let start = Instant::now();
        let rate = self.config.rate;
        let mut first_log_ns: Option<u64> = None;
        let mut last_log_ns = 0;
        for item in self.reader.raw_messages() {
            let m = item?;
            let Some(&i) = self.index.get(&m.topic) else { continue };
            let first = *first_log_ns.get_or_insert(m.log_time_ns);
            if rate > 0.0 {
                let offset = Duration::from_secs_f64(m.log_time_ns.saturating_sub(first) as f64 * 1e-9 / rate);
                let due = start + offset;
                let now_bag = |now: Instant| first + (now.duration_since(start).as_secs_f64() * rate * 1e9) as u64;
                if !self.wait_until(due, clock.as_deref_mut(), m.log_time_ns, now_bag) {
                    report.interrupted = true;
                    break;
                }
            }
            if self.shutdown.requested() {
                report.interrupted = true;
                break;
            }
            if let Some(c) = clock.as_deref_mut() {
                c.tick(m.log_time_ns + self.clock_offset_ns);
            }
            last_log_ns = m.log_time_ns;
            let topic = &mut topics[i];
            let sent = split_header(&m.data).and_then(|(rep, payload)| {
                topic.writer(self.publisher, self.announcer, rep)?.write(Bytes::copy_from_slice(payload))
            });
            match sent {
                Ok(()) => {
                    report.published += 1;
                    *report.per_topic.entry(m.topic.clone()).or_insert(0) += 1;
                }
                Err(e) => {
                    report.failed += 1;
                    warn!(topic = %m.topic, log_time_ns = m.log_time_ns, "message not published: {e}");
                }
            }
        }
        if let (Some(c), Some(_)) = (clock, first_log_ns) {
            c.publish(last_log_ns + self.clock_offset_ns);
        }
        Ok(())
    }

    /// Sleeps until `due`, publishing `/clock` meanwhile (the bag time `now_bag(now)`, never
    /// past `next_log_ns`); `false` if shut down first.
    fn wait_until(
        &self,
        due: Instant,
        mut clock: Option<&mut ClockPublisher>,
        next_log_ns: u64,
        now_bag: impl Fn(Instant) -> u64,
    ) -> bool {
        let max_sleep = Duration::from_secs_f64(1.0 / self.config.clock_rate_hz).min(Duration::from_millis(50));
        loop {
            let now = Instant::now();
            if now >= due {
                return true;
            }
            if self.shutdown.requested() {
                return false;
            }
            if let Some(c) = clock.as_deref_mut() {
                c.tick(now_bag(now).min(next_log_ns) + self.clock_offset_ns);
            }
            std::thread::sleep((due - now).min(max_sleep));
        }
    }
}

/// Publishes `/clock`, at most once per period of wall time (except [`publish`](Self::publish)),
/// never going backwards.
struct ClockPublisher {
    publisher: RosPublisher<Clock>,
    period: Duration,
    last_wall: Option<Instant>,
    last_ns: u64,
    published: u64,
}

impl ClockPublisher {
    fn new(publisher: RosPublisher<Clock>, rate_hz: f64) -> Self {
        Self { publisher, period: Duration::from_secs_f64(1.0 / rate_hz), last_wall: None, last_ns: 0, published: 0 }
    }

    /// Publishes `ns` if a period has passed since the last one (or none was published).
    fn tick(&mut self, ns: u64) {
        if self.last_wall.is_none_or(|t| t.elapsed() >= self.period) {
            self.publish(ns);
        }
    }

    /// Publishes `ns` (or the last value, if `ns` is older) now.
    fn publish(&mut self, ns: u64) {
        let ns = ns.max(self.last_ns);
        let clock = Clock { clock: time_of(ns) };
        match self.publisher.publish(clock) {
            Ok(()) => self.published += 1,
            Err(e) => warn!("publishing /clock: {e:#}"),
        }
        self.last_ns = ns;
        self.last_wall = Some(Instant::now());
    }
}

fn time_of(ns: u64) -> Time {
    Time { sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32, nanosec: (ns % 1_000_000_000) as u32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_times_from_nanoseconds() {
        assert_eq!(time_of(1_500_000_001), Time { sec: 1, nanosec: 500_000_001 });
        assert_eq!(time_of(0), Time { sec: 0, nanosec: 0 });
    }

    #[test]
    fn bad_rates_are_refused_by_value() {
        let c = PlayConfig { rate: -1.0, ..Default::default() };
        assert!(c.check().unwrap_err().to_string().contains("rate -1"));
        let c = PlayConfig { clock_rate_hz: 0.0, ..Default::default() };
        assert!(c.check().unwrap_err().to_string().contains("clock rate"));
        assert!(PlayConfig { rate: 0.0, ..Default::default() }.check().is_ok());
    }
}

//! The DDS context (one participant) from ROS 2's environment variables, and [`RosNode`]: a
//! ros2-client node with its resolved name, remap rules and parameters, and typed
//! publishers / subscriptions of `socialdrive_msgs` types.
//!
//! Environment:
//! - `ROS_DOMAIN_ID` (0–232, default 0). ros2-client's `Context::new()` ignores it; here it is
//!   passed as the participant's domain.
//! - `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (or `OFF`, or the older `ROS_LOCALHOST_ONLY=1`):
//!   the participant is built with RustDDS's `with_only_networks([127.0.0.1])`: it joins
//!   multicast, sends discovery and advertises its locators on loopback only, so peers on
//!   other hosts do not learn of it. It is **not** a firewall: RustDDS still binds its unicast
//!   sockets to the wildcard address, so a remote host that knows the ports can send to them.
//!   For a hard guarantee run in a network namespace with only `lo`, as the tests do.
//! - `ROS_SECURITY_*` and the node's `--enclave`: DDS Security (see [`crate::security`]); a
//!   secured participant authenticates peers, checks its own and their permissions and
//!   encrypts discovery and data.

use crate::args::RosArgs;
use crate::message::{Wire, type_name};
use crate::names::{self, NameError};
use crate::security::{Enclave, SecuritySettings};
use anyhow::{Context as _, bail};
use ros2_client::{Context, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use rustdds::RTPSEntity as _;
use socialdrive_msgs::RosMessage;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tracing::{debug, warn};

/// Highest domain id ROS 2 allows.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Where DDS discovery may reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Every interface (ROS 2's default, `SUBNET`).
    Subnet,
    /// Loopback only (see the module docs for what that does and does not guarantee).
    Localhost,
}

/// How to build the participant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ContextConfig {
    /// DDS domain (`ROS_DOMAIN_ID`) [-].
    pub domain_id: u16,
    pub discovery: DiscoveryRange,
    /// The enclave to secure the participant with (`None`: unsecured).
    pub security: Option<Enclave>,
}

impl ContextConfig {
    /// From `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_LOCALHOST_ONLY` and the
    /// `ROS_SECURITY_*` variables, for a participant without `--enclave` (enclave
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` or `/`).
    pub fn from_env() -> anyhow::Result<Self> {
        Self::from_env_with_enclave(None)
    }

    /// [`Self::from_env`] for a node started with `ros` (its `--enclave`).
    pub fn for_node(ros: &RosArgs) -> anyhow::Result<Self> {
        Self::from_env_with_enclave(ros.enclave.as_deref())
    }

    /// [`Self::from_env`] with enclave `enclave` unless `ROS_SECURITY_ENCLAVE_OVERRIDE` says
    /// otherwise.
    pub fn from_env_with_enclave(enclave: Option<&str>) -> anyhow::Result<Self> {
        let get = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        let mut c = Self::from_vars(
            get("ROS_DOMAIN_ID").as_deref(),
            get("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
            get("ROS_LOCALHOST_ONLY").as_deref(),
        )?;
        c.security = SecuritySettings::from_env()?.resolve(enclave)?;
        Ok(c)
    }

    /// From the values of the domain and discovery variables (`None`: unset), unsecured.
    pub fn from_vars(domain: Option<&str>, range: Option<&str>, localhost_only: Option<&str>) -> anyhow::Result<Self> {
        let domain_id = match domain {
            None => 0,
            Some(d) => match d.trim().parse::<u16>() {
                Ok(n) if n <= MAX_DOMAIN_ID => n,
                _ => bail!("ROS_DOMAIN_ID=`{d}`: must be an integer in 0..={MAX_DOMAIN_ID}"),
            },
        };
        let discovery = match range.map(|r| r.trim().to_ascii_uppercase()) {
            None => {
                if localhost_only.map(str::trim) == Some("1") {
                    DiscoveryRange::Localhost
                } else {
                    DiscoveryRange::Subnet
                }
            }
            Some(r) => match r.as_str() {
                "SUBNET" | "SYSTEM_DEFAULT" => DiscoveryRange::Subnet,
                // `OFF` (no discovery beyond the process) cannot be had from RustDDS; loopback
                // is the nearest.
                "LOCALHOST" | "OFF" => DiscoveryRange::Localhost,
                _ => bail!("ROS_AUTOMATIC_DISCOVERY_RANGE=`{r}`: expected SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT"),
            },
        };
        Ok(Self { domain_id, discovery, security: None })
    }

    /// Creates the participant.
    pub fn create(&self) -> anyhow::Result<Context> {
        let mut b = rustdds::DomainParticipantBuilder::new(self.domain_id);
        if self.discovery == DiscoveryRange::Localhost {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let dp = match &self.security {
            None => b.build().with_context(|| format!("creating the DDS participant on domain {}", self.domain_id))?,
            Some(enclave) => {
                // sros2 keys carry no password.
                let files =
                    rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(&enclave.dir, String::new());
                b.builtin_security(files).build().with_context(|| {
                    format!(
                        "creating the secured DDS participant on domain {} with enclave `{}` ({})",
                        self.domain_id,
                        enclave.name,
                        enclave.dir.display()
                    )
                })?
            }
        };
        Context::from_domain_participant(dp).context("creating the ROS 2 context")
    }
}

/// Who a node is, as its `--ros-args` make it: name, namespace and `/ns/name`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    pub namespace: String,
    pub name: String,
    pub fqn: String,
}

/// Checks what `args` ask of node `default_name` without touching DDS: its name, its namespace
/// and every topic remap that applies to it. Nodes run it before they create their participant,
/// so a typo stops them before they announce themselves on the network.
pub fn check_args(default_name: &str, args: &RosArgs) -> anyhow::Result<NodeIdentity> {
    let name = args.node_name_for(default_name).unwrap_or(default_name).to_owned();
    names::validate_node_name(&name)?;
    let namespace = names::normalize_namespace(args.namespace_for(default_name).unwrap_or("/"))?;
    // Rules may name the node by its original or its new name (or by none: all nodes).
    let applies = |r: &&crate::args::RemapRule| r.node.as_deref().is_none_or(|n| n == default_name || n == name);
    for rule in args.remaps.iter().filter(|r| !r.from.starts_with("__")).filter(applies) {
        names::expand_topic_name(&rule.from, &namespace, &name)?;
        names::expand_topic_name(&rule.to, &namespace, &name)?;
    }
    let fqn = names::node_fqn(&namespace, &name);
    Ok(NodeIdentity { namespace, name, fqn })
}

/// A ROS 2 node: a ros2-client `Node` (its graph spinner in a thread of its own), its fully
/// qualified name, the remap rules that apply to it and its parameter sources.
pub struct RosNode {
    node: Node,
    namespace: String,
    name: String,
    fqn: String,
    args: RosArgs,
    participant: rustdds::DomainParticipant,
    spinner: Option<JoinHandle<()>>,
}

impl RosNode {
    /// Creates node `default_name` (renamed / moved by `-r __node:=` / `-r __ns:=` in `args`).
    pub fn new(context: &Context, default_name: &str, args: &RosArgs) -> anyhow::Result<Self> {
        let NodeIdentity { namespace, name, fqn } = check_args(default_name, args)?;
        // Parameter services use only the Fast DDS service mapping and rosout would duplicate
        // the `tracing` logs: both stay off.
        let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
        let mut node = context
            .new_node(NodeName::new(&namespace, &name).map_err(|e| anyhow::anyhow!("node name {fqn}: {e}"))?, options)
            .with_context(|| format!("creating node {fqn}"))?;
        let spinner = node.spinner().with_context(|| format!("starting the spinner of {fqn}"))?;
        let spinner = spawn_initialised_spinner(spinner, format!("spin{fqn}"))?;
        // Remap rules may name the node by its original or its new name.
        let mut args = args.clone();
        for r in &mut args.remaps {
            if r.node.as_deref() == Some(default_name) {
                r.node = Some(name.clone());
            }
        }
        let participant = context.domain_participant();
        Ok(Self { node, namespace, name, fqn, args, participant, spinner: Some(spinner) })
    }

    /// `/ns/name`.
    pub fn fqn(&self) -> &str {
        &self.fqn
    }

    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The ROS arguments the node was started with.
    pub fn args(&self) -> &RosArgs {
        &self.args
    }

    /// The ros2-client node.
    pub fn inner(&self) -> &Node {
        &self.node
    }

    /// The ros2-client node, to create services and other entities on it.
    pub fn inner_mut(&mut self) -> &mut Node {
        &mut self.node
    }

    /// The resolved (expanded and remapped) name of `topic`.
    pub fn resolve(&self, topic: &str) -> Result<String, NameError> {
        names::resolve_topic_name(topic, &self.namespace, &self.name, self.args.topic_remaps_for(&self.name))
    }

    /// Loads the node's config from its params files and `-p` overrides.
    pub fn load_params<T: serde::de::DeserializeOwned + Default + socialdrive_params::Validate>(
        &self,
    ) -> Result<T, socialdrive_params::ParamsErrors> {
        socialdrive_params::load(&self.args.params_files, &self.args.param_overrides, &self.fqn)
    }

    fn topic<M: RosMessage>(&self, topic: &str, qos: &QosProfile) -> anyhow::Result<(String, rustdds::Topic)> {
        let resolved = self.resolve(topic)?;
        let name = Name::parse(&resolved).map_err(|e| anyhow::anyhow!("topic {resolved}: {e}"))?;
        let t = self
            .node
            .create_topic(&name, type_name::<M>(), qos)
            .with_context(|| format!("creating topic {resolved} ({})", M::TYPE_NAME))?;
        Ok((resolved, t))
    }

    /// A publisher of `M` on `topic` (resolved as a ROS 2 name) with `qos`.
    pub fn publisher<M: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> anyhow::Result<RosPublisher<M>> {
        let (resolved, t) = self.topic::<M>(topic, qos)?;
        let inner = self
            .node
            .create_publisher::<Wire<M>>(&t, Some(qos.clone()))
            .with_context(|| format!("creating a publisher on {resolved}"))?;
        debug!(node = %self.fqn, topic = %resolved, r#type = M::TYPE_NAME, "publisher");
        Ok(RosPublisher { inner, topic: resolved })
    }

    /// A subscription to `M` on `topic` with `qos`.
    pub fn subscription<M: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> anyhow::Result<RosSubscription<M>> {
        let (resolved, t) = self.topic::<M>(topic, qos)?;
        let inner = self
            .node
            .create_subscription::<Wire<M>>(&t, Some(qos.clone()))
            .with_context(|| format!("creating a subscription to {resolved}"))?;
        debug!(node = %self.fqn, topic = %resolved, r#type = M::TYPE_NAME, "subscription");
        Ok(RosSubscription { inner, topic: resolved, rejected: AtomicU64::new(0) })
    }

    /// Matched subscriptions of `publisher` (as the graph spinner has seen them).
    pub fn subscription_count<M: RosMessage>(&self, publisher: &RosPublisher<M>) -> usize {
        publisher.inner.get_subscription_count(&self.node)
    }

    /// Readers of `publisher`'s topic *and type* that discovery has seen in other participants.
    /// RustDDS matches endpoints by topic name alone, so
    /// [`subscription_count`](Self::subscription_count) also counts readers of another type,
    /// such as the `builtin_interfaces/msg/Time` reader of `/clock` that ros2-client's spinner
    /// creates in every node.
    pub fn typed_subscription_count<M: RosMessage>(&self, publisher: &RosPublisher<M>) -> usize {
        self.discovered_reader_count(&names::dds_topic_name(&publisher.topic), &type_name::<M>().dds_msg_type())
    }

    /// Readers that discovery has seen in other participants on the DDS topic `dds_topic` with
    /// the DDS type `dds_type` (`pkg::msg::dds_::Name_`).
    pub fn discovered_reader_count(&self, dds_topic: &str, dds_type: &str) -> usize {
        self.participant
            .discovered_readers()
            .iter()
            .filter(|r| {
                let data = &r.subscription_topic_data;
                data.topic_name() == dds_topic && data.type_name() == dds_type
            })
            .count()
    }

    /// Matched publishers of `subscription`.
    pub fn publisher_count<M: RosMessage>(&self, subscription: &RosSubscription<M>) -> usize {
        subscription.inner.get_publisher_count(&self.node)
    }

    /// The participants of every reader that discovery has seen on `publisher`'s topic in
    /// other participants, one entry per reader, matched or not.
    pub fn remote_readers<M: RosMessage>(&self, publisher: &RosPublisher<M>) -> Vec<ParticipantKey> {
        let dds_name = names::dds_topic_name(&publisher.topic);
        let own = participant_key(&self.participant.guid());
        self.participant
            .discovered_readers()
            .into_iter()
            .filter(|r| *r.subscription_topic_data.topic_name() == dds_name)
            .map(|r| participant_key(&r.reader_proxy.remote_reader_guid))
            .filter(|p| *p != own)
            .collect()
    }

    /// The participants of every writer that discovery has seen on `subscription`'s topic in
    /// other participants, one entry per writer.
    pub fn remote_writers<M: RosMessage>(&self, subscription: &RosSubscription<M>) -> Vec<ParticipantKey> {
        let dds_name = names::dds_topic_name(&subscription.topic);
        let own = participant_key(&self.participant.guid());
        self.participant
            .discovered_writers()
            .into_iter()
            .filter(|w| w.publication_topic_data.topic_name == dds_name)
            .map(|w| participant_key(&w.writer_proxy.remote_writer_guid))
            .filter(|p| *p != own)
            .collect()
    }
}

/// A DDS participant: the GUID prefix (first 12 bytes) its endpoints share.
pub type ParticipantKey = [u8; 12];

/// Runs `spinner` in a thread named `thread_name`, having first polled it once here.
///
/// The spinner creates its graph and clock readers on its first poll, before its first
/// `await`. RustDDS 0.15.1 takes its security-plugins lock and then the participant's lock to
/// create a reader, but the participant's lock and then the security-plugins lock to create a
/// topic: a secured node whose spinner created its readers in another thread while this one
/// created its first topics deadlocked (1 run in 6 of `tests/security.rs`, both threads
/// waiting for ever). Polled here, the readers exist before this thread creates anything else.
fn spawn_initialised_spinner(spinner: ros2_client::Spinner, thread_name: String) -> anyhow::Result<JoinHandle<()>> {
    let mut spin = Box::pin(spinner.spin());
    let first = spin.as_mut().poll(&mut std::task::Context::from_waker(std::task::Waker::noop()));
    if let std::task::Poll::Ready(Err(e)) = first {
        bail!("the node spinner could not start: {e:?}");
    }
    let handle = std::thread::Builder::new().name(thread_name).spawn(move || {
        if first.is_pending()
            && let Err(e) = smol::block_on(spin)
        {
            warn!("node spinner stopped: {e:?}");
        }
    })?;
    Ok(handle)
}

fn participant_key(guid: &rustdds::GUID) -> ParticipantKey {
    let bytes = guid.to_bytes();
    let mut key = [0; 12];
    key.copy_from_slice(&bytes[..12]);
    key
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.node.stop_spinner();
        if let Some(h) = self.spinner.take() {
            let _ = h.join();
        }
    }
}

/// A typed publisher.
pub struct RosPublisher<M: RosMessage> {
    inner: Publisher<Wire<M>>,
    topic: String,
}

impl<M: RosMessage> RosPublisher<M> {
    /// Publishes `msg`; a failure (e.g. a full reliable send window) is returned with the topic.
    pub fn publish(&self, msg: M) -> anyhow::Result<()> {
        self.inner.publish(Wire(msg)).map_err(|e| anyhow::anyhow!("publishing on {}: {e}", self.topic))
    }

    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A typed subscription. Samples that do not decode as `M` (malformed CDR, another type on the
/// same topic) are logged, counted and skipped.
pub struct RosSubscription<M: RosMessage> {
    inner: Subscription<Wire<M>>,
    topic: String,
    rejected: AtomicU64,
}

impl<M: RosMessage> RosSubscription<M> {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Samples skipped because they could not be decoded.
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }

    fn reject(&self, e: &dyn std::fmt::Debug) {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        warn!(topic = %self.topic, "skipping a sample that is not a valid {}: {e:?}", M::TYPE_NAME);
    }

    /// The next received message, if one is waiting.
    pub fn try_recv(&self) -> Option<M> {
        loop {
            match self.inner.take() {
                Ok(Some((Wire(m), _))) => return Some(m),
                Ok(None) => return None,
                Err(e) => self.reject(&e),
            }
        }
    }

    /// The next message, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<M> {
        if let Some(m) = self.try_recv() {
            return Some(m);
        }
        let deadline = Instant::now() + timeout;
        smol::block_on(async {
            use futures::FutureExt;
            loop {
                let now = Instant::now();
                if now >= deadline {
                    return None;
                }
                let take = self.inner.async_take().fuse();
                let timer = smol::Timer::at(deadline).fuse();
                futures::pin_mut!(take, timer);
                futures::select! {
                    r = take => match r {
                        Ok((Wire(m), _)) => return Some(m),
                        Err(e) => self.reject(&e),
                    },
                    _ = timer => return self.try_recv(),
                }
            }
        })
    }
}

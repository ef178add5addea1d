//! Raw RustDDS endpoints announced under their node in `ros_discovery_info`, so that
//! `ros2 node info` lists the recorder's readers and the player's writers.
//!
//! ROS 2 tools learn which node owns a DDS reader or writer only from `ros_discovery_info`
//! (rmw_dds_common's `ParticipantEntitiesInfo`: per participant, each node with the GIDs of its
//! endpoints). ros2-client announces the endpoints it creates itself, but the recorder and the
//! player use raw RustDDS readers and writers (any type, any encapsulation), which it never
//! hears of, and it has no public way to add them. [`EndpointAnnouncer`] therefore publishes
//! the participant's announcement itself, on a second writer of the topic with the same QoS
//! (reliable, transient-local, keep last 1): ros2-client's current list of the participant's
//! nodes (`Context::participant_entities_info`), with the raw endpoints added to the node
//! they belong to. A reader keeps the latest announcement of each participant, so ours must
//! come last: it is sent whenever an endpoint is added and again every second, which also
//! puts it after ros2-client's in a late joiner's history within a second.

use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use ros2_client::builtin_topics::ros_discovery;
use ros2_client::entities_info::ParticipantEntitiesInfo;
use ros2_client::gid::Gid;
use rustdds::{GUID, TopicKind};
use tracing::warn;

/// How often the announcement is repeated [s].
const REPEAT: Duration = Duration::from_secs(1);

#[derive(Default)]
struct State {
    readers: Vec<Gid>,
    writers: Vec<Gid>,
    changed: bool,
    stop: bool,
}

/// Announces raw endpoints as the node `fqn`'s, until dropped.
pub(crate) struct EndpointAnnouncer {
    state: Arc<(Mutex<State>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl EndpointAnnouncer {
    /// Starts announcing for node `fqn` (`/namespace/name`) of `context`.
    pub(crate) fn start(context: &ros2_client::Context, fqn: &str) -> Result<Self, String> {
        let participant = context.domain_participant();
        let topic = participant
            .create_topic(
                ros_discovery::TOPIC_NAME.to_string(),
                ros_discovery::TYPE_NAME.to_string(),
                &ros_discovery::QOS_PUB,
                TopicKind::NoKey,
            )
            .map_err(|e| format!("creating the ros_discovery_info topic: {e}"))?;
        let publisher = participant
            .create_publisher(&ros_discovery::QOS_PUB)
            .map_err(|e| format!("creating the ros_discovery_info publisher: {e}"))?;
        let writer = publisher
            .create_datawriter_no_key_cdr::<ParticipantEntitiesInfo>(&topic, None)
            .map_err(|e| format!("creating the ros_discovery_info writer: {e}"))?;
        let state = Arc::new((Mutex::new(State::default()), Condvar::new()));
        let (s, context, fqn) = (state.clone(), context.clone(), fqn.to_owned());
        let thread = std::thread::Builder::new()
            .name("ros_discovery".into())
            .spawn(move || {
                let (lock, wake) = &*s;
                let mut st = lock.lock().unwrap_or_else(|e| e.into_inner());
                loop {
                    if st.stop {
                        return;
                    }
                    st.changed = false;
                    let info = context.participant_entities_info();
                    let nodes = info
                        .nodes()
                        .iter()
                        .cloned()
                        .map(|mut n| {
                            if n.fully_qualified_name() == fqn {
                                st.readers.iter().for_each(|g| n.add_reader(*g));
                                st.writers.iter().for_each(|g| n.add_writer(*g));
                            }
                            n
                        })
                        .collect();
                    if let Err(e) = writer.write(ParticipantEntitiesInfo::new(info.gid(), nodes), None) {
                        warn!(node = %fqn, "announcing the node's endpoints on ros_discovery_info: {e}");
                    }
                    while !st.changed && !st.stop {
                        let (guard, timeout) = wake.wait_timeout(st, REPEAT).unwrap_or_else(|e| e.into_inner());
                        st = guard;
                        if timeout.timed_out() {
                            break;
                        }
                    }
                }
            })
            .map_err(|e| format!("starting the ros_discovery_info thread: {e}"))?;
        Ok(Self { state, thread: Some(thread) })
    }

    fn update(&self, f: impl FnOnce(&mut State)) {
        let (lock, wake) = &*self.state;
        let mut st = lock.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut st);
        st.changed = true;
        wake.notify_all();
    }

    /// Announces the reader `guid` as the node's.
    pub(crate) fn add_reader(&self, guid: GUID) {
        self.update(|s| s.readers.push(Gid::from(guid)));
    }

    /// Announces the writer `guid` as the node's.
    pub(crate) fn add_writer(&self, guid: GUID) {
        self.update(|s| s.writers.push(Gid::from(guid)));
    }
}

impl Drop for EndpointAnnouncer {
    fn drop(&mut self) {
        self.update(|s| s.stop = true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

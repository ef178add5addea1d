//! QoS between ros2-client / RustDDS and the profiles a bag stores.
//!
//! - the recorder stores, per topic, the profile the socialdrive nodes publish it with
//!   (`socialdrive_ros::qos`) when the topic is one of theirs, else the profile its first
//!   publisher offered in discovery (DDS discovery carries no history: stored as
//!   `history: unknown, depth: 0`, as rosbag2 does);
//! - it subscribes reliable unless every publisher is best-effort (a reliable reader does not
//!   match a best-effort writer), transient-local only if every publisher is, with a deep
//!   keep-last history;
//! - the player publishes with the stored profile.

use std::time::Duration;

use ros2_client::qos as rq;
use rustdds::discovery::PublicationBuiltinTopicData;

use socialdrive_bags::{Durability, History, Liveliness, QosDuration, QosProfile, Reliability};

/// A ros2-client profile as rosbag2 stores it.
pub fn bag_qos(q: &rq::QosProfile) -> QosProfile {
    let (history, depth) = match q.history {
        rq::History::KeepLast { depth } => (History::KeepLast, u32::try_from(depth).unwrap_or(u32::MAX)),
        rq::History::KeepAll => (History::KeepAll, 0),
    };
    QosProfile {
        history,
        depth,
        reliability: match q.reliability {
            rq::Reliability::BestEffort => Reliability::BestEffort,
            rq::Reliability::Reliable { .. } => Reliability::Reliable,
        },
        durability: match q.durability {
            rq::Durability::Volatile => Durability::Volatile,
            rq::Durability::TransientLocal => Durability::TransientLocal,
        },
        deadline: qos_duration(q.deadline),
        lifespan: qos_duration(q.lifespan),
        liveliness: match q.liveliness {
            rq::Liveliness::Automatic => Liveliness::Automatic,
            rq::Liveliness::ManualByTopic => Liveliness::ManualByTopic,
        },
        liveliness_lease_duration: qos_duration(q.liveliness_lease),
        avoid_ros_namespace_conventions: false,
    }
}

fn qos_duration(d: Option<Duration>) -> QosDuration {
    match d {
        None => QosDuration::INFINITE,
        Some(d) => {
            let sec = i64::try_from(d.as_secs()).unwrap_or(i64::MAX);
            if sec >= QosDuration::INFINITE.sec {
                QosDuration::INFINITE
            } else {
                QosDuration { sec, nsec: d.subsec_nanos() }
            }
        }
    }
}

/// The profile a publisher offered, from its discovery data (history unknown, depth 0).
pub fn offered_qos(writer: &PublicationBuiltinTopicData) -> QosProfile {
    let ros = rq::QosProfile::from(&writer.qos());
    QosProfile { history: History::Unknown, depth: 0, ..bag_qos(&ros) }
}

/// The profile the socialdrive nodes publish `topic` of type `type_name` with, if it is one of
/// theirs (`/clock`, or a `socialdrive_msgs` type — or the scenes' `MarkerArray` — on a topic
/// whose last segment is one of `crate::qos::profiles()`'s `~/name`s).
const MARKER_ARRAY: &str = "visualization_msgs/msg/MarkerArray";

pub fn socialdrive_profile(topic: &str, type_name: &str) -> Option<rq::QosProfile> {
    let last = topic.rsplit('/').next().unwrap_or(topic);
    crate::qos::profiles().into_iter().find_map(|(name, profile)| {
        let matches = match name.strip_prefix("~/") {
            Some(rel) => rel == last && (type_name.starts_with("socialdrive_msgs/") || type_name == MARKER_ARRAY),
            None => name == topic && type_name == "rosgraph_msgs/msg/Clock",
        };
        matches.then_some(profile)
    })
}

/// The profile a bag stores for a socialdrive topic (what the recorder writes for it, so that
/// in-process bags and recorded ones agree).
pub fn socialdrive_bag_qos(topic: &str, type_name: &str) -> Option<QosProfile> {
    socialdrive_profile(topic, type_name).map(|q| bag_qos(&q))
}

/// The recorder's subscription to a topic its publishers offer `offered` on: reliable unless
/// all are best-effort, transient-local only if all are, keep-last `depth`.
pub fn subscription_qos(offered: &[QosProfile], depth: u32) -> rq::QosProfile {
    let all = |f: &dyn Fn(&QosProfile) -> bool| !offered.is_empty() && offered.iter().all(f);
    let reliability = if all(&|q| q.reliability == Reliability::BestEffort) {
        rq::Reliability::BestEffort
    } else {
        rq::Reliability::Reliable { when_full: rq::WhenFull::DEFAULT }
    };
    let durability = if all(&|q| q.durability == Durability::TransientLocal) {
        rq::Durability::TransientLocal
    } else {
        rq::Durability::Volatile
    };
    rq::QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(rq::History::KeepLast { depth: depth.max(1) as usize })
}

/// The player's publisher for a topic stored with `q`: its reliability, durability, deadline,
/// lifespan and liveliness; keep-last with the stored depth, at least `min_depth` unless the
/// topic is transient-local (where the depth is what late joiners get); a reliable `publish`
/// waits up to `publish_block` for room in the send window.
pub fn publisher_qos(q: &QosProfile, min_depth: u32, publish_block: Duration) -> rq::QosProfile {
    let transient = q.durability == Durability::TransientLocal;
    let stored_depth = match q.history {
        History::KeepLast => q.depth,
        _ => 0,
    };
    let depth = if transient && stored_depth > 0 { stored_depth } else { stored_depth.max(min_depth).max(1) };
    rq::QosProfile {
        reliability: match q.reliability {
            Reliability::BestEffort => rq::Reliability::BestEffort,
            _ => rq::Reliability::Reliable { when_full: rq::WhenFull::Wait(publish_block) },
        },
        durability: if transient { rq::Durability::TransientLocal } else { rq::Durability::Volatile },
        history: if q.history == History::KeepAll {
            rq::History::KeepAll
        } else {
            rq::History::KeepLast { depth: depth as usize }
        },
        deadline: q.deadline.as_std(),
        lifespan: q.lifespan.as_std(),
        liveliness: match q.liveliness {
            Liveliness::ManualByTopic => rq::Liveliness::ManualByTopic,
            _ => rq::Liveliness::Automatic,
        },
        liveliness_lease: q.liveliness_lease_duration.as_std(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn socialdrive_state_profile_is_stored_as_reliable_keep_last_10() {
        let q = bag_qos(&crate::qos::state());
        assert_eq!(q, QosProfile::reliable(10));
        assert_eq!(bag_qos(&crate::qos::clock()), QosProfile::clock());
    }

    #[test]
    fn known_topics_are_found_by_last_segment_and_package() {
        let state = crate::qos::state();
        assert_eq!(
            socialdrive_profile("/simulator/vehicle_states", "socialdrive_msgs/msg/VehicleStateArray"),
            Some(state.clone())
        );
        assert_eq!(socialdrive_profile("/x/vehicle_states", "other_msgs/msg/VehicleStateArray"), None);
        assert_eq!(socialdrive_profile("/clock", "rosgraph_msgs/msg/Clock"), Some(crate::qos::clock()));
        assert_eq!(socialdrive_profile("/sim/clock", "rosgraph_msgs/msg/Clock"), None);
    }

    #[test]
    fn every_topic_a_socialdrive_node_publishes_has_its_profile() {
        // (topic as the default launch resolves it, type): the simulator's, the planner's and
        // the DPL node's outputs.
        let published = [
            ("/simulator/vehicle_states", "VehicleStateArray"),
            ("/simulator/hv_trajectories", "HvTrajectoryArray"),
            ("/simulator/step", "StepOutcome"),
            ("/simulator/ground_truth", "GroundTruthArray"),
            ("/planner/control", "ControlCommand"),
            ("/planner/action", "HighLevelAction"),
            ("/dpl/latents", "DrivingPriorArray"),
        ];
        for (topic, ty) in published {
            let q = socialdrive_bag_qos(topic, &format!("socialdrive_msgs/msg/{ty}"));
            assert_eq!(q, Some(QosProfile::reliable(10)), "{topic}");
        }
    }

    #[test]
    fn the_recorder_follows_its_publishers() {
        let be = QosProfile::best_effort(1);
        let rel = QosProfile::reliable(1);
        let sub = subscription_qos(&[be, be], 500);
        assert_eq!(sub.reliability, rq::Reliability::BestEffort);
        assert_eq!(sub.history, rq::History::KeepLast { depth: 500 });
        assert!(matches!(subscription_qos(&[be, rel], 5).reliability, rq::Reliability::Reliable { .. }));
        assert!(matches!(subscription_qos(&[], 5).reliability, rq::Reliability::Reliable { .. }));
        assert_eq!(subscription_qos(&[QosProfile::transient_local(1)], 5).durability, rq::Durability::TransientLocal);
        assert_eq!(subscription_qos(&[QosProfile::transient_local(1), rel], 5).durability, rq::Durability::Volatile);
    }

    #[test]
    fn the_player_publishes_what_the_bag_says_with_a_deep_history() {
        let block = Duration::from_millis(50);
        let p = publisher_qos(&QosProfile::reliable(10), 1000, block);
        assert_eq!(p.reliability, rq::Reliability::Reliable { when_full: rq::WhenFull::Wait(block) });
        assert_eq!(p.history, rq::History::KeepLast { depth: 1000 });
        assert_eq!(p.deadline, None);
        let p = publisher_qos(&QosProfile::transient_local(3), 1000, block);
        assert_eq!((p.durability, p.history), (rq::Durability::TransientLocal, rq::History::KeepLast { depth: 3 }));
        let unknown = QosProfile { history: History::Unknown, depth: 0, ..QosProfile::best_effort(0) };
        let p = publisher_qos(&unknown, 7, block);
        assert_eq!((p.reliability, p.history), (rq::Reliability::BestEffort, rq::History::KeepLast { depth: 7 }));
        let round = bag_qos(&publisher_qos(&QosProfile::reliable(10), 10, block));
        assert_eq!(round, QosProfile::reliable(10));
    }
}

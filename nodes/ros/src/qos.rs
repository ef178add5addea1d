//! The QoS profile of every socialdrive topic, chosen explicitly (ros2-client's defaults are
//! not ROS 2's: its publisher default is reliable depth 1, its subscription default best-effort
//! depth 1). Publishers and subscriptions of a topic use the same profile, so they always
//! match; the bag recorder records with these profiles too.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, WhenFull};
use std::time::Duration;

/// How long a reliable `publish` waits for room in a full send window before failing.
pub const PUBLISH_BLOCK: Duration = Duration::from_millis(100);

/// State topics (`~/vehicle_states`, `~/hv_trajectories`, `~/step`, `~/ground_truth`,
/// `~/latents`, `~/action`, and the per-frame scenes `~/markers`, `~/attention_markers`): reliable, volatile, keep-last 10 — ROS 2's default profile
/// ("reliable, volatile, keep last 10"), so rclcpp / rclpy nodes with default QoS match and a
/// slow reader may lag up to 10 messages without losing any.
pub fn state() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(PUBLISH_BLOCK))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// `/clock`: reliable, volatile, keep-last 1. Only the newest time matters; a reliable
/// writer also matches rclcpp's best-effort clock subscriptions (a best-effort reader accepts
/// a reliable writer, not the other way round).
pub fn clock() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(PUBLISH_BLOCK))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// `~/control` (the AV's `ControlCommand`): reliable, volatile, keep-last 10. In synchronous
/// mode the simulator waits for the command of each sub-step: none may be lost, and the
/// history depth lets it skip stale ones rather than miss the awaited one.
pub fn control() -> QosProfile {
    state()
}

/// Static scenes (`~/map_markers`: lane edges and conflict zones, published once): reliable,
/// transient-local, keep-last 1 — the ROS convention for latched topics, so RViz or a recorder
/// that joins later still gets the one message.
pub fn latched() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(PUBLISH_BLOCK))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Parameter services (`~/get_parameters`, …): ROS 2's `rmw_qos_profile_services_default`,
/// reliable, volatile, keep-last 10.
pub fn services() -> QosProfile {
    state()
}

/// `/parameter_events`: ROS 2's `rmw_qos_profile_parameter_events`, reliable, volatile,
/// keep-last 1000.
pub fn parameter_events() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(PUBLISH_BLOCK))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1000 })
}

/// Every topic the socialdrive nodes publish, `(topic relative to its node, profile)`, for
/// tools such as the bag recorder.
pub fn profiles() -> Vec<(&'static str, QosProfile)> {
    vec![
        ("/clock", clock()),
        ("~/vehicle_states", state()),
        ("~/hv_trajectories", state()),
        ("~/step", state()),
        ("~/ground_truth", state()),
        ("~/latents", state()),
        ("~/control", control()),
        ("~/action", state()),
        ("~/markers", state()),
        ("~/map_markers", latched()),
        ("~/attention_markers", state()),
    ]
}

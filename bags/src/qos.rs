//! ROS 2 QoS profiles as rosbag2 stores them (`offered_qos_profiles`, metadata version 9).
//!
//! Version 9 writes each profile as a map with named values (`history: keep_last`) and
//! durations as `{sec, nsec}`, "infinite" being `{sec: 9223372036, nsec: 854775807}`. Version 8
//! wrote the enum values as integers; both are accepted when reading.

use serde::{Deserialize, Serialize};

macro_rules! named_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $num:literal => $text:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// The rosbag2 version 9 name, e.g. `keep_last`.
            pub fn as_str(self) -> &'static str {
                match self { $(Self::$variant => $text),+ }
            }
            /// The rmw enum value (rosbag2 version 8 stored these).
            pub fn as_number(self) -> u8 {
                match self { $(Self::$variant => $num),+ }
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                #[derive(Deserialize)]
                #[serde(untagged)]
                enum NameOrNumber { Name(String), Number(u64) }
                match NameOrNumber::deserialize(d)? {
                    NameOrNumber::Name(n) => match n.to_ascii_lowercase().as_str() {
                        $($text => Ok(Self::$variant),)+
                        other => Err(serde::de::Error::custom(format!(
                            concat!("unknown ", stringify!($name), " `{}` (expected one of: ", $($text, " ",)+ ")"), other))),
                    },
                    NameOrNumber::Number(v) => match v {
                        $($num => Ok(Self::$variant),)+
                        other => Err(serde::de::Error::custom(format!(
                            concat!("unknown ", stringify!($name), " value {}"), other))),
                    },
                }
            }
        }
    };
}

named_enum! {
    /// History policy.
    History {
        /// The middleware's default.
        SystemDefault = 0 => "system_default",
        /// Keep the last `depth` samples.
        KeepLast = 1 => "keep_last",
        /// Keep every sample (up to resource limits).
        KeepAll = 2 => "keep_all",
        /// Not known.
        Unknown = 3 => "unknown",
    }
}

named_enum! {
    /// Reliability policy.
    Reliability {
        /// The middleware's default.
        SystemDefault = 0 => "system_default",
        /// Retransmit until acknowledged.
        Reliable = 1 => "reliable",
        /// Send once.
        BestEffort = 2 => "best_effort",
        /// Not known.
        Unknown = 3 => "unknown",
        /// Match the publishers (subscriptions only).
        BestAvailable = 4 => "best_available",
    }
}

named_enum! {
    /// Durability policy.
    Durability {
        /// The middleware's default.
        SystemDefault = 0 => "system_default",
        /// Late joiners get the last `depth` samples.
        TransientLocal = 1 => "transient_local",
        /// Late joiners get nothing from before.
        Volatile = 2 => "volatile",
        /// Not known.
        Unknown = 3 => "unknown",
        /// Match the publishers (subscriptions only).
        BestAvailable = 4 => "best_available",
    }
}

named_enum! {
    /// Liveliness policy.
    Liveliness {
        /// The middleware's default.
        SystemDefault = 0 => "system_default",
        /// Asserted by the middleware.
        Automatic = 1 => "automatic",
        /// Deprecated in ROS 2; kept for reading old bags.
        ManualByNode = 2 => "manual_by_node",
        /// Asserted by the publisher.
        ManualByTopic = 3 => "manual_by_topic",
        /// Not known.
        Unknown = 4 => "unknown",
        /// Match the publishers (subscriptions only).
        BestAvailable = 5 => "best_available",
    }
}

/// A duration as rosbag2 writes it in QoS profiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QosDuration {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl QosDuration {
    /// rmw's "infinite" duration (`RMW_DURATION_INFINITE` = i64::MAX ns, split).
    pub const INFINITE: QosDuration = QosDuration { sec: 9_223_372_036, nsec: 854_775_807 };

    /// Whether this is [`QosDuration::INFINITE`] (or longer, or the "unspecified" zero).
    pub fn is_infinite_or_unset(&self) -> bool {
        *self == Self::INFINITE || (self.sec == 0 && self.nsec == 0) || self.sec >= Self::INFINITE.sec
    }

    /// As a [`std::time::Duration`], `None` where infinite or unset.
    pub fn as_std(&self) -> Option<std::time::Duration> {
        if self.is_infinite_or_unset() || self.sec < 0 {
            None
        } else {
            Some(std::time::Duration::new(self.sec as u64, self.nsec))
        }
    }
}

/// One offered QoS profile, with every field rosbag2 records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QosProfile {
    /// History policy.
    pub history: History,
    /// History depth [samples] (used with `keep_last`).
    pub depth: u32,
    /// Reliability policy.
    pub reliability: Reliability,
    /// Durability policy.
    pub durability: Durability,
    /// Deadline period.
    pub deadline: QosDuration,
    /// How long a sample stays valid.
    pub lifespan: QosDuration,
    /// Liveliness policy.
    pub liveliness: Liveliness,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosDuration,
    /// Whether ROS name mangling (`rt/`) is bypassed.
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// Reliable, volatile, keep-last `depth`; infinite deadline, lifespan and lease.
    pub fn reliable(depth: u32) -> Self {
        Self {
            history: History::KeepLast,
            depth,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline: QosDuration::INFINITE,
            lifespan: QosDuration::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosDuration::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// Best-effort, volatile, keep-last `depth` (sensor data style).
    pub fn best_effort(depth: u32) -> Self {
        Self { reliability: Reliability::BestEffort, ..Self::reliable(depth) }
    }

    /// Reliable keep-all (a recorder's or a lossless stream's choice); `depth` is reported as 0.
    pub fn reliable_keep_all() -> Self {
        Self { history: History::KeepAll, depth: 0, ..Self::reliable(0) }
    }

    /// Reliable, transient-local, keep-last `depth` (latched topics).
    pub fn transient_local(depth: u32) -> Self {
        Self { durability: Durability::TransientLocal, ..Self::reliable(depth) }
    }

    /// The `/clock` publisher's profile: reliable, volatile, keep-last 1 (a reliable writer
    /// also matches rclcpp's best-effort clock readers).
    pub fn clock() -> Self {
        Self::reliable(1)
    }

    /// A list of profiles as the YAML text MCAP channel metadata `offered_qos_profiles` holds.
    pub fn list_to_yaml(profiles: &[QosProfile]) -> String {
        if profiles.is_empty() {
            return String::new();
        }
        // Serialising plain structs of strings and numbers cannot fail.
        serde_norway::to_string(profiles).unwrap_or_default().trim_end().to_string()
    }

    /// Parses the channel metadata / metadata.yaml form (v9 names or v8 numbers); an empty
    /// string is an empty list.
    pub fn list_from_yaml(text: &str) -> Result<Vec<QosProfile>, String> {
        if text.trim().is_empty() {
            return Ok(Vec::new());
        }
        serde_norway::from_str(text).map_err(|e| format!("offered_qos_profiles: {e}"))
    }
}

impl Default for QosProfile {
    /// [`QosProfile::reliable`] with depth 10 (rclcpp's default profile).
    fn default() -> Self {
        Self::reliable(10)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_round_trip_uses_names_and_infinite_durations() {
        let list = vec![QosProfile::reliable(7), QosProfile::best_effort(1)];
        let text = QosProfile::list_to_yaml(&list);
        assert!(text.contains("history: keep_last"), "{text}");
        assert!(text.contains("reliability: best_effort"), "{text}");
        assert!(text.contains("sec: 9223372036"), "{text}");
        assert!(text.contains("nsec: 854775807"), "{text}");
        assert_eq!(QosProfile::list_from_yaml(&text).unwrap(), list);
    }

    #[test]
    fn version_8_numbers_are_read() {
        let text = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n  avoid_ros_namespace_conventions: false\n";
        let list = QosProfile::list_from_yaml(text).unwrap();
        assert_eq!(list[0].history, History::KeepLast);
        assert_eq!(list[0].depth, 5);
        assert_eq!(list[0].reliability, Reliability::BestEffort);
        assert_eq!(list[0].durability, Durability::TransientLocal);
    }

    #[test]
    fn unknown_names_are_errors_naming_the_value() {
        let text = QosProfile::list_to_yaml(&[QosProfile::reliable(1)]).replace("reliable", "sometimes");
        let err = QosProfile::list_from_yaml(&text).unwrap_err();
        assert!(err.contains("sometimes"), "{err}");
    }
}

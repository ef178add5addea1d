//! ROS 2 ⇄ DDS names: topics (`/a/b` ⇄ `rt/a/b`) and types (`pkg/msg/Type` ⇄
//! `pkg::msg::dds_::Type_`), and which discovered DDS topics are ROS internals.

/// The DDS name of a bag topic: `rt/<name without the leading slash>`, or the name itself
/// when the topic was recorded with `avoid_ros_namespace_conventions` (a raw DDS name).
pub fn dds_topic_name(topic: &str, avoid_ros_namespace_conventions: bool) -> String {
    if avoid_ros_namespace_conventions { topic.to_string() } else { format!("rt/{}", topic.trim_start_matches('/')) }
}

/// A ROS topic name from the command line: relative names are taken from the root namespace
/// (`a/b` → `/a/b`), as `ros2 bag record` resolves them; a trailing slash is dropped.
pub fn absolute_topic_name(topic: &str) -> Result<String, String> {
    let t = topic.trim();
    let body = t.trim_start_matches('/').trim_end_matches('/');
    if body.is_empty() {
        return Err(format!("topic `{topic}`: empty name"));
    }
    if let Some(bad) = body.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/')) {
        return Err(format!("topic `{topic}`: character `{bad}` is not allowed in a ROS 2 topic name"));
    }
    if body.contains("//") {
        return Err(format!("topic `{topic}`: empty name segment"));
    }
    Ok(format!("/{body}"))
}

/// What a discovered DDS topic is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DdsTopic {
    /// A ROS topic (`rt/…`), by its ROS name.
    Ros(String),
    /// A ROS topic that is ROS's own plumbing (`/rosout`, `/parameter_events`).
    RosInternal(String),
    /// A service request / reply topic (`rq/…`, `rr/…`), by its DDS name.
    Service(String),
    /// Anything else (`ros_discovery_info`, DDS built-ins, foreign topics), by its DDS name.
    Other(String),
}

/// Classifies a discovered DDS topic name.
pub fn classify_dds_topic(dds_name: &str) -> DdsTopic {
    if let Some(rest) = dds_name.strip_prefix("rt/") {
        let ros = format!("/{rest}");
        if ros == "/rosout" || ros == "/parameter_events" { DdsTopic::RosInternal(ros) } else { DdsTopic::Ros(ros) }
    } else if dds_name.starts_with("rq/") || dds_name.starts_with("rr/") {
        DdsTopic::Service(dds_name.to_string())
    } else {
        DdsTopic::Other(dds_name.to_string())
    }
}

/// The ROS type name of a DDS type name: `pkg::msg::dds_::Type_` → `pkg/msg/Type` (also
/// `srv` / `action` interfaces); `None` if it does not follow ROS 2's mangling.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] if !pkg.is_empty() && !kind.is_empty() => {
            let name = name.strip_suffix('_').filter(|n| !n.is_empty())?;
            Some(format!("{pkg}/{kind}/{name}"))
        }
        _ => None,
    }
}

/// The DDS type name of a ROS type name: `pkg/msg/Type` → `pkg::msg::dds_::Type_`.
pub fn dds_type_name(ros_type: &str) -> Result<String, String> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] if !pkg.is_empty() && !kind.is_empty() && !name.is_empty() => {
            Ok(format!("{pkg}::{kind}::dds_::{name}_"))
        }
        _ => Err(format!("type `{ros_type}` is not a ROS 2 type name of the form `pkg/msg/Type`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_map_both_ways() {
        let dds = "socialdrive_msgs::msg::dds_::VehicleStateArray_";
        assert_eq!(ros_type_name(dds).as_deref(), Some("socialdrive_msgs/msg/VehicleStateArray"));
        assert_eq!(dds_type_name("socialdrive_msgs/msg/VehicleStateArray").unwrap(), dds);
        assert_eq!(ros_type_name("example::srv::dds_::Add_Request_").as_deref(), Some("example/srv/Add_Request"));
        assert_eq!(ros_type_name("DDS::ParticipantBuiltinTopicData"), None);
        assert_eq!(ros_type_name("pkg::msg::dds_::_"), None);
        assert!(dds_type_name("Clock").unwrap_err().contains("Clock"));
    }

    #[test]
    fn topics_are_classified_and_mapped() {
        assert_eq!(classify_dds_topic("rt/simulator/step"), DdsTopic::Ros("/simulator/step".into()));
        assert_eq!(classify_dds_topic("rt/rosout"), DdsTopic::RosInternal("/rosout".into()));
        assert_eq!(
            classify_dds_topic("rq/sim/get_parametersRequest"),
            DdsTopic::Service("rq/sim/get_parametersRequest".into())
        );
        assert_eq!(classify_dds_topic("ros_discovery_info"), DdsTopic::Other("ros_discovery_info".into()));
        assert_eq!(dds_topic_name("/simulator/step", false), "rt/simulator/step");
        assert_eq!(dds_topic_name("ros_discovery_info", true), "ros_discovery_info");
    }

    #[test]
    fn command_line_topics_become_absolute_or_are_refused() {
        assert_eq!(absolute_topic_name("simulator/step").unwrap(), "/simulator/step");
        assert_eq!(absolute_topic_name("/clock/").unwrap(), "/clock");
        assert!(absolute_topic_name("/").unwrap_err().contains("empty"));
        assert!(absolute_topic_name("/a b").unwrap_err().contains("` `"));
        assert!(absolute_topic_name("/a//b").is_err());
    }
}

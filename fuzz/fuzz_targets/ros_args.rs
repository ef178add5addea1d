//! The `--ros-args` parser on an arbitrary argument list (`\0`-separated), then what a node does
//! with the result (`RosNode::new` and topic resolution): its name and namespace from the
//! remaps, checked; its topics resolved through the remap rules; the log filter. Bad arguments
//! and names are errors, never panics.
#![no_main]

// socialdrive_ros puts these pure modules next to RustDDS, which the fuzzer does not need:
// they are compiled in by path.
#[allow(dead_code)]
#[path = "../../nodes/ros/src/args.rs"]
mod args;
#[allow(dead_code)]
#[path = "../../nodes/ros/src/names.rs"]
mod names;

use libfuzzer_sys::fuzz_target;
use socialdrive_fuzz::split;

/// Topic names as the nodes spell them.
const TOPICS: &[&str] = &["~/vehicle_states", "/clock", "control", "{node}/markers", "~"];

fuzz_target!(|data: &[u8]| {
    let Ok(argv) = split(data, 0).map(|a| std::str::from_utf8(a).map(str::to_owned)).collect::<Result<Vec<_>, _>>()
    else {
        return;
    };
    let Ok((ros, _rest)) = args::parse_ros_args(&argv) else { return };
    let _ = ros.log_filter();
    for default_name in ["simulator", "planner"] {
        let name = ros.node_name_for(default_name).unwrap_or(default_name);
        if names::validate_node_name(name).is_err() {
            continue;
        }
        let Ok(namespace) = names::normalize_namespace(ros.namespace_for(default_name).unwrap_or("/")) else {
            continue;
        };
        let _ = names::node_fqn(&namespace, name);
        for topic in TOPICS {
            if let Ok(resolved) = names::resolve_topic_name(topic, &namespace, name, ros.topic_remaps_for(name)) {
                assert!(resolved.starts_with('/'), "resolved topic `{resolved}` is not absolute");
                let _ = names::dds_topic_name(&resolved);
            }
        }
    }
});

//! The generated types against the `.msg` files: fields, wire shapes, constants, rosbag2
//! schemas, names and the ament package files.

mod support;

use std::collections::BTreeMap;

use socialdrive_msgs::msg::{HighLevelAction, HvGroundTruth, VehicleState};
use socialdrive_msgs::{RosMessage, all_types, type_info};
use support::msgfile::{MsgFile, all_msg_files, rosbag2_full_text, split_array};
use support::shape::{Shape, shape_of};

fn key_of<T: RosMessage>() -> String {
    format!("{}/{}", T::PACKAGE, T::NAME)
}

#[test]
fn all_types_listed() {
    let listed: Vec<&'static str> = for_each_type!(type_name_of);
    let mut listed_sorted = listed.clone();
    listed_sorted.sort_unstable();
    let registry: Vec<&str> = all_types().iter().map(|t| t.type_name).collect();
    assert_eq!(listed_sorted, registry);
    let files: Vec<String> = all_msg_files().keys().cloned().collect();
    let mut from_types: Vec<String> = listed.iter().map(|t| t.replace("/msg/", "/")).collect();
    from_types.sort_unstable();
    assert_eq!(from_types, files, "every .msg file has exactly one Rust type");
}

fn type_name_of<T: RosMessage>() -> &'static str {
    T::TYPE_NAME
}

#[test]
fn fields_match_msg_files() {
    fn check<T: RosMessage>() {
        let files = all_msg_files();
        let file = &files[&key_of::<T>()];
        let generated: Vec<(String, String)> = T::FIELDS.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
        assert_eq!(generated, file.fields, "{}", T::TYPE_NAME);
        assert_eq!(T::MSG_TEXT, file.text, "{}", T::TYPE_NAME);
    }
    for_each_type!(check);
}

/// The shape a `.msg` type must have in Rust, from the test's own reading of the files.
fn expected_shape(ty: &str, package: &str, files: &BTreeMap<String, MsgFile>) -> Shape {
    let (elem, array) = split_array(ty);
    let base = match elem {
        "bool" => Shape::Prim("bool"),
        "byte" | "char" | "uint8" => Shape::Prim("u8"),
        "int8" => Shape::Prim("i8"),
        "int16" => Shape::Prim("i16"),
        "uint16" => Shape::Prim("u16"),
        "int32" => Shape::Prim("i32"),
        "uint32" => Shape::Prim("u32"),
        "int64" => Shape::Prim("i64"),
        "uint64" => Shape::Prim("u64"),
        "float32" => Shape::Prim("f32"),
        "float64" => Shape::Prim("f64"),
        "string" => Shape::Str,
        nested => {
            let key = if nested.contains('/') { nested.to_string() } else { format!("{package}/{nested}") };
            struct_shape(&key, files)
        }
    };
    match array {
        None => base,
        Some("") => Shape::Seq(Box::new(base)),
        Some(bound) if bound.starts_with("<=") => Shape::Seq(Box::new(base)),
        Some(n) => Shape::Array(n.parse().unwrap(), Box::new(base)),
    }
}

fn struct_shape(key: &str, files: &BTreeMap<String, MsgFile>) -> Shape {
    let file = &files[key];
    let name: &'static str = Box::leak(file.name.clone().into_boxed_str());
    let fields = file
        .fields
        .iter()
        .map(|(fname, ty)| {
            let fname: &'static str = Box::leak(fname.clone().into_boxed_str());
            (fname, expected_shape(ty, &file.package, files))
        })
        .collect();
    Shape::Struct(name, fields)
}

#[test]
fn rust_wire_shape_matches_msg_files() {
    fn check<T: RosMessage>() {
        let files = all_msg_files();
        assert_eq!(shape_of::<T>(), struct_shape(&key_of::<T>(), &files), "{}", T::TYPE_NAME);
    }
    for_each_type!(check);
}

#[test]
fn wire_shape_spot_check() {
    // One shape spelled out by hand, so the probe itself is checked too.
    use socialdrive_msgs::msg::HvTrajectory;
    let position = Shape::Struct("Position2D", vec![("x", Shape::Prim("f64")), ("y", Shape::Prim("f64"))]);
    let expected = Shape::Struct(
        "HvTrajectory",
        vec![
            ("id", Shape::Prim("u32")),
            ("valid", Shape::Prim("u8")),
            ("positions", Shape::Array(20, Box::new(position))),
        ],
    );
    assert_eq!(shape_of::<HvTrajectory>(), expected);
}

#[test]
fn schema_text_matches_rosbag2_algorithm() {
    fn check<T: RosMessage>() {
        let files = all_msg_files();
        assert_eq!(T::schema_text(), rosbag2_full_text(&key_of::<T>(), &files), "{}", T::TYPE_NAME);
    }
    for_each_type!(check);
}

#[test]
fn clock_schema_exact() {
    use socialdrive_msgs::rosgraph_msgs::Clock;
    let expected = "# This message communicates the current time.\n\
        #\n\
        # For more information, see https://design.ros2.org/articles/clock_and_time.html\n\
        builtin_interfaces/Time clock\n\
        \n\
        ================================================================================\n\
        MSG: builtin_interfaces/Time\n\
        # This message communicates ROS Time defined here:\n\
        # https://design.ros2.org/articles/clock_and_time.html\n\
        \n\
        # The seconds component, valid over all int32 values.\n\
        int32 sec\n\
        \n\
        # The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.\n\
        # e.g.\n\
        # The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n\
        # The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n\
        uint32 nanosec\n";
    assert_eq!(Clock::schema_text(), expected);
}

/// The `MSG:` lines of a schema, in order.
fn msg_lines(schema: &str) -> Vec<&str> {
    schema.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect()
}

#[test]
fn schema_dependency_order() {
    use socialdrive_msgs::msg::{HvTrajectoryArray, StepOutcome, VehicleStateArray};
    // Sorted per level (rosbag2's std::set), depth first, each once.
    assert_eq!(
        msg_lines(VehicleStateArray::schema_text()),
        ["socialdrive_msgs/VehicleState", "std_msgs/Header", "builtin_interfaces/Time"]
    );
    assert_eq!(
        msg_lines(HvTrajectoryArray::schema_text()),
        ["socialdrive_msgs/HvTrajectory", "socialdrive_msgs/Position2D", "std_msgs/Header", "builtin_interfaces/Time"]
    );
    assert_eq!(msg_lines(StepOutcome::schema_text()), ["std_msgs/Header", "builtin_interfaces/Time"]);
    assert!(msg_lines(VehicleState::schema_text()).is_empty());
    // Every separator is exactly 80 '=' and is preceded by a blank line.
    let schema = VehicleStateArray::schema_text();
    let sep = format!("\n\n{}\nMSG: ", "=".repeat(80));
    assert_eq!(schema.matches(&sep).count(), 3);
    assert!(schema.starts_with(VehicleStateArray::MSG_TEXT));
    // Constants are part of the text.
    assert!(VehicleStateArray::schema_text().contains("uint8 ROLE_AV=0"));
}

#[test]
fn names() {
    use socialdrive_msgs::msg::VehicleStateArray;
    use socialdrive_msgs::std_msgs::Header;
    assert_eq!(VehicleStateArray::TYPE_NAME, "socialdrive_msgs/msg/VehicleStateArray");
    assert_eq!(VehicleStateArray::dds_type_name(), "socialdrive_msgs::msg::dds_::VehicleStateArray_");
    assert_eq!(Header::TYPE_NAME, "std_msgs/msg/Header");
    assert_eq!(Header::dds_type_name(), "std_msgs::msg::dds_::Header_");
    fn registry_agrees<T: RosMessage>() {
        let info = type_info(T::TYPE_NAME).expect("registered");
        assert_eq!(info.dds_type_name, T::dds_type_name());
        assert_eq!(info.schema_text, T::schema_text());
        assert_eq!(T::TYPE_NAME, format!("{}/msg/{}", T::PACKAGE, T::NAME));
    }
    for_each_type!(registry_agrees);
    assert!(type_info("socialdrive_msgs/msg/Nope").is_none());
    assert!(type_info("std_msgs/Header").is_none(), "only the pkg/msg/Type spelling is a type name");
}

#[test]
fn constants() {
    assert_eq!((VehicleState::ROLE_AV, VehicleState::ROLE_HV), (0, 1));
    assert_eq!(
        (HvGroundTruth::STYLE_AGGRESSIVE, HvGroundTruth::STYLE_MODERATE, HvGroundTruth::STYLE_CONSERVATIVE),
        (0, 1, 2)
    );
    assert_eq!(
        (HvGroundTruth::INTENTION_LEFT, HvGroundTruth::INTENTION_STRAIGHT, HvGroundTruth::INTENTION_RIGHT),
        (0, 1, 2)
    );
    assert_eq!((HighLevelAction::SLOW_DOWN, HighLevelAction::CRUISE, HighLevelAction::SPEED_UP), (0, 1, 2));
    // The same constants, read from the files.
    let files = all_msg_files();
    let consts = |k: &str| -> Vec<(String, String, String)> { files[k].constants.clone() };
    let s = |a: &str, b: &str, c: &str| (a.to_string(), b.to_string(), c.to_string());
    assert_eq!(consts("socialdrive_msgs/VehicleState"), [s("uint8", "ROLE_AV", "0"), s("uint8", "ROLE_HV", "1")]);
    assert_eq!(
        consts("socialdrive_msgs/HighLevelAction"),
        [s("uint8", "SLOW_DOWN", "0"), s("uint8", "CRUISE", "1"), s("uint8", "SPEED_UP", "2")]
    );
    assert_eq!(consts("socialdrive_msgs/HvGroundTruth").len(), 6);
}

#[test]
fn cmake_lists_every_msg_file() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cmake = std::fs::read_to_string(dir.join("CMakeLists.txt")).unwrap();
    let mut listed: Vec<String> =
        cmake.split('"').filter(|s| s.starts_with("msg/") && s.ends_with(".msg")).map(str::to_string).collect();
    listed.sort();
    let mut on_disk: Vec<String> = all_msg_files()
        .values()
        .filter(|f| f.package == "socialdrive_msgs")
        .map(|f| format!("msg/{}.msg", f.name))
        .collect();
    on_disk.sort();
    assert_eq!(listed, on_disk);
    assert!(cmake.contains("DEPENDENCIES builtin_interfaces std_msgs"));
    assert!(cmake.contains("project(socialdrive_msgs)"));
}

#[test]
fn package_xml() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let xml = std::fs::read_to_string(dir.join("package.xml")).unwrap();
    for needle in [
        "<package format=\"3\">",
        "<name>socialdrive_msgs</name>",
        "<buildtool_depend>ament_cmake</buildtool_depend>",
        "<buildtool_depend>rosidl_default_generators</buildtool_depend>",
        "<depend>std_msgs</depend>",
        "<depend>builtin_interfaces</depend>",
        "<exec_depend>rosidl_default_runtime</exec_depend>",
        "<member_of_group>rosidl_interface_packages</member_of_group>",
        "<build_type>ament_cmake</build_type>",
    ] {
        assert!(xml.contains(needle), "package.xml lacks {needle}");
    }
    let version = format!("<version>{}</version>", env!("CARGO_PKG_VERSION"));
    assert!(xml.contains(&version), "package.xml version differs from the crate's");
}

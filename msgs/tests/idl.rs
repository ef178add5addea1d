//! The OMG IDL emitted from the `.msg` files (`codegen/idl.rs`): one file per type, in the DDS
//! form (`pkg::msg::dds_::Type_`), fields in `.msg` order. The C and C++ interop peers
//! (`nodes/ros/tests/peers`) compile it with `idlc` and `fastddsgen` and prove it on the wire;
//! this checks its shape without them.

use socialdrive_msgs::RosMessage;
use socialdrive_msgs::idl::{IDL_FILES, closure};
use socialdrive_msgs::msg::{HighLevelAction, VehicleState, VehicleStateArray};

fn idl(path: &str) -> &'static str {
    IDL_FILES.iter().find(|(p, _)| *p == path).unwrap_or_else(|| panic!("no {path}")).1
}

/// The member names of `struct Name_ { … };` in `text`, in order.
fn members(text: &str, name: &str) -> Vec<String> {
    let start = text.find(&format!("struct {name}_ {{")).unwrap_or_else(|| panic!("no struct {name}_"));
    let body = &text[start..text[start..].find("};").unwrap() + start];
    body.lines()
        .skip(1)
        .filter_map(|l| l.trim().strip_suffix(';'))
        .map(|l| {
            let last = l.rsplit(' ').next().unwrap();
            last.split('[').next().unwrap().to_owned()
        })
        .collect()
}

#[test]
fn every_type_has_an_idl_file_with_its_dds_name() {
    for t in socialdrive_msgs::all_types() {
        let (package, name) = t.type_name.split_once("/msg/").unwrap();
        let text = idl(&format!("{package}/msg/{name}.idl"));
        assert!(text.contains(&format!("module {package} {{ module msg {{ module dds_ {{")), "{}", t.type_name);
        assert!(text.contains(&format!("struct {name}_ {{")), "{}", t.type_name);
        assert_eq!(t.dds_type_name, format!("{package}::msg::dds_::{name}_"));
    }
    // Beside them only rcl_interfaces' parameter messages and services, which get IDL alone.
    let extra: Vec<&str> = IDL_FILES
        .iter()
        .map(|(p, _)| *p)
        .filter(|p| !socialdrive_msgs::all_types().iter().any(|t| format!("{}.idl", t.type_name) == *p))
        .collect();
    assert_eq!(extra.len(), 8 + 6, "{extra:?}");
    assert!(extra.iter().all(|p| p.starts_with("rcl_interfaces/")), "{extra:?}");
}

#[test]
fn a_service_is_one_file_with_its_request_and_response_structs() {
    let text = idl("rcl_interfaces/srv/ListParameters.idl");
    assert!(text.contains("module rcl_interfaces { module srv { module dds_ {"), "{text}");
    assert_eq!(members(text, "ListParameters_Request"), ["prefixes", "depth"]);
    assert!(text.contains("sequence<string> prefixes;") && text.contains("unsigned long long depth;"), "{text}");
    assert!(text.contains("module ListParameters_Request_Constants {") && text.contains("DEPTH_RECURSIVE = 0;"));
    assert_eq!(members(text, "ListParameters_Response"), ["result"]);
    assert!(text.contains("#include \"rcl_interfaces/msg/ListParametersResult.idl\""), "{text}");
    let text = idl("rcl_interfaces/srv/SetParametersAtomically.idl");
    assert_eq!(members(text, "SetParametersAtomically_Request"), ["parameters"]);
    assert!(text.contains("rcl_interfaces::msg::dds_::SetParametersResult_ result;"), "{text}");
    // Jazzy's wire order of the value union and the descriptor (the peers prove it on the wire).
    let text = idl("rcl_interfaces/msg/ParameterValue.idl");
    assert_eq!(
        members(text, "ParameterValue"),
        [
            "type",
            "bool_value",
            "integer_value",
            "double_value",
            "string_value",
            "byte_array_value",
            "bool_array_value",
            "integer_array_value",
            "double_array_value",
            "string_array_value"
        ]
    );
    let text = idl("rcl_interfaces/msg/ParameterDescriptor.idl");
    assert!(text.contains("sequence<rcl_interfaces::msg::dds_::FloatingPointRange_, 1> floating_point_range;"));
    let files: Vec<&str> = closure(&["rcl_interfaces/srv/DescribeParameters"]).iter().map(|f| f.0).collect();
    assert_eq!(
        files,
        [
            "rcl_interfaces/msg/FloatingPointRange.idl",
            "rcl_interfaces/msg/IntegerRange.idl",
            "rcl_interfaces/msg/ParameterDescriptor.idl",
            "rcl_interfaces/srv/DescribeParameters.idl"
        ]
    );
}

#[test]
fn members_follow_the_msg_fields_with_sequences_arrays_and_constants() {
    let names = |fields: &[(&str, &str)]| fields.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>();
    let text = idl("socialdrive_msgs/msg/VehicleStateArray.idl");
    assert_eq!(members(text, "VehicleStateArray"), names(VehicleStateArray::FIELDS));
    assert!(text.contains("#include \"std_msgs/msg/Header.idl\""));
    assert!(text.contains("sequence<socialdrive_msgs::msg::dds_::VehicleState_> vehicles;"), "{text}");
    let text = idl("socialdrive_msgs/msg/VehicleState.idl");
    assert_eq!(members(text, "VehicleState"), names(VehicleState::FIELDS));
    assert!(text.contains("const octet ROLE_AV = 0;") && text.contains("unsigned long id;"), "{text}");
    let text = idl("socialdrive_msgs/msg/HighLevelAction.idl");
    assert_eq!(members(text, "HighLevelAction"), names(HighLevelAction::FIELDS));
    assert!(text.contains("float probabilities[3];"), "{text}");
}

#[test]
fn the_closure_lists_dependencies_first_each_once() {
    let files: Vec<&str> = closure(&["socialdrive_msgs/msg/VehicleStateArray", "socialdrive_msgs/msg/ControlCommand"])
        .iter()
        .map(|f| f.0)
        .collect();
    assert_eq!(
        files,
        [
            "socialdrive_msgs/msg/VehicleState.idl",
            "builtin_interfaces/msg/Time.idl",
            "std_msgs/msg/Header.idl",
            "socialdrive_msgs/msg/VehicleStateArray.idl",
            "socialdrive_msgs/msg/ControlCommand.idl",
        ]
    );
}

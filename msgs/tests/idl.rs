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
    assert_eq!(IDL_FILES.len(), socialdrive_msgs::all_types().len());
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

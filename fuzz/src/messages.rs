//! Every message type of `socialdrive_msgs`, callable by index (the CDR target) or by ROS type
//! name (the bag target), with the decode → encode → decode property checked.

use socialdrive_msgs::{
    CdrError, RosMessage, builtin_interfaces, from_cdr, from_cdr_payload, from_cdr_payload_be, geometry_msgs, msg,
    rosgraph_msgs, sensor_msgs, std_msgs, to_cdr, to_cdr_payload, visualization_msgs,
};

/// How the bytes are framed.
#[derive(Debug, Clone, Copy)]
pub enum Framing {
    /// With the 4-byte encapsulation header (a bag's message data).
    Header,
    /// A little-endian payload (what RustDDS hands over).
    PayloadLe,
    /// A big-endian payload.
    PayloadBe,
}

/// Decodes `bytes` as `T`; when that succeeds, the re-encoded message must decode again and
/// re-encode to the same bytes (compared as bytes, so NaN payloads compare equal), and the
/// payload framing must be the header framing less its header.
pub fn round_trip<T: RosMessage>(framing: Framing, bytes: &[u8]) -> Result<(), CdrError> {
    let value: T = match framing {
        Framing::Header => from_cdr(bytes),
        Framing::PayloadLe => from_cdr_payload(bytes),
        Framing::PayloadBe => from_cdr_payload_be(bytes),
    }?;
    let encoded = to_cdr(&value);
    let again: T = from_cdr(&encoded)
        .unwrap_or_else(|e| panic!("{}: a decoded message, re-encoded, does not decode: {e}", T::TYPE_NAME));
    assert_eq!(to_cdr(&again), encoded, "{}: decode → encode → decode → encode changed the bytes", T::TYPE_NAME);
    assert_eq!(to_cdr_payload(&value), encoded[4..], "{}: payload and header framings differ", T::TYPE_NAME);
    Ok(())
}

macro_rules! types {
    ($($ty:ty),* $(,)?) => {
        /// ROS type names, in the order of [`round_trip_by_index`].
        pub const TYPE_NAMES: &[&str] = &[$(<$ty as RosMessage>::TYPE_NAME),*];

        /// [`round_trip`] on the `index`-th type (modulo their number).
        pub fn round_trip_by_index(index: usize, framing: Framing, bytes: &[u8]) -> Result<(), CdrError> {
            let fns: &[fn(Framing, &[u8]) -> Result<(), CdrError>] = &[$(round_trip::<$ty>),*];
            fns[index % fns.len()](framing, bytes)
        }

        /// The CDR bytes (with header) of the `index`-th type's default value, for seeds.
        pub fn default_cdr_by_index(index: usize) -> Vec<u8> {
            let fns: &[fn() -> Vec<u8>] = &[$(|| to_cdr(&<$ty>::default())),*];
            fns[index % fns.len()]()
        }

        /// [`round_trip`] on the type called `type_name`; `None` when it is not one of ours.
        pub fn round_trip_by_name(type_name: &str, framing: Framing, bytes: &[u8]) -> Option<Result<(), CdrError>> {
            $(if type_name == <$ty as RosMessage>::TYPE_NAME {
                return Some(round_trip::<$ty>(framing, bytes));
            })*
            None
        }
    };
}

types!(
    msg::ControlCommand,
    msg::DrivingPrior,
    msg::DrivingPriorArray,
    msg::GroundTruthArray,
    msg::HighLevelAction,
    msg::HvGroundTruth,
    msg::HvTrajectory,
    msg::HvTrajectoryArray,
    msg::Position2D,
    msg::StepOutcome,
    msg::TrainerStatus,
    msg::VehicleState,
    msg::VehicleStateArray,
    builtin_interfaces::Duration,
    builtin_interfaces::Time,
    geometry_msgs::Point,
    geometry_msgs::Pose,
    geometry_msgs::Quaternion,
    geometry_msgs::Vector3,
    rosgraph_msgs::Clock,
    sensor_msgs::CompressedImage,
    std_msgs::ColorRGBA,
    std_msgs::Header,
    visualization_msgs::Marker,
    visualization_msgs::MarkerArray,
    visualization_msgs::MeshFile,
    visualization_msgs::UVCoordinate,
);

/// Panics unless [`TYPE_NAMES`] is exactly the crate's registry: a type added to `msgs/`
/// must be added here too, or the CDR target would silently skip it.
pub fn check_complete() {
    let mut ours: Vec<&str> = TYPE_NAMES.to_vec();
    ours.sort_unstable();
    let registry: Vec<&str> = socialdrive_msgs::all_types().iter().map(|t| t.type_name).collect();
    assert_eq!(ours, registry, "fuzz/src/messages.rs lists other types than socialdrive_msgs::all_types()");
}

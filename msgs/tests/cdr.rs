//! CDR encoding: round trips of every type, hand-computed bytes, and errors on bad input.

mod support;

use socialdrive_msgs::builtin_interfaces::Duration;
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use socialdrive_msgs::msg::*;
use socialdrive_msgs::rosgraph_msgs::Clock;
use socialdrive_msgs::sensor_msgs::CompressedImage;
use socialdrive_msgs::std_msgs::{ColorRGBA, Header};
use socialdrive_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use socialdrive_msgs::{
    CdrError, ENCAPSULATION_CDR_LE, RosMessage, from_cdr, from_cdr_payload, from_cdr_payload_be, to_cdr, to_cdr_payload,
};

/// A value with every field non-default, for round trips.
trait Sample: Sized {
    fn sample() -> Self;
}

fn header() -> Header {
    Header { stamp: Time { sec: 12, nanosec: 345_678_901 }, frame_id: "intersection".into() }
}

impl Sample for Time {
    fn sample() -> Self {
        Time { sec: -2, nanosec: 300_000_000 }
    }
}
impl Sample for Header {
    fn sample() -> Self {
        header()
    }
}
impl Sample for Clock {
    fn sample() -> Self {
        Clock { clock: Time { sec: 7, nanosec: 66_666_667 } }
    }
}
impl Sample for VehicleState {
    fn sample() -> Self {
        VehicleState {
            id: 3,
            role: VehicleState::ROLE_HV,
            x: -12.5,
            y: 3.25,
            vx: 0.1,
            vy: -7.9,
            heading: -std::f64::consts::FRAC_PI_2,
            speed: 7.9,
            length: 5.0,
            width: 2.0,
        }
    }
}
impl Sample for VehicleStateArray {
    fn sample() -> Self {
        let av = VehicleState { id: 0, role: VehicleState::ROLE_AV, ..VehicleState::sample() };
        VehicleStateArray { header: header(), vehicles: vec![av, VehicleState::sample()] }
    }
}
impl Sample for Position2D {
    fn sample() -> Self {
        Position2D { x: 1.25, y: -40.0 }
    }
}
impl Sample for HvTrajectory {
    fn sample() -> Self {
        let mut positions = <[Position2D; 20]>::default();
        for (i, p) in positions.iter_mut().take(13).enumerate() {
            *p = Position2D { x: i as f64 * 0.5, y: -(i as f64) };
        }
        HvTrajectory { id: 9, valid: 13, positions }
    }
}
impl Sample for HvTrajectoryArray {
    fn sample() -> Self {
        HvTrajectoryArray {
            header: header(),
            sample_period: 1.0 / 15.0,
            trajectories: vec![HvTrajectory::sample(), HvTrajectory { id: 4, ..HvTrajectory::sample() }],
        }
    }
}
impl Sample for StepOutcome {
    fn sample() -> Self {
        StepOutcome {
            header: header(),
            episode: 17,
            step: 42,
            r_c: -1.0,
            r_e: 0.4,
            r_a: 1.0,
            r_ego: 0.4,
            r_coord: 0.13,
            r_global: 0.42,
            phi: std::f64::consts::PI / 12.0,
            collided: true,
            arrived: false,
            timed_out: true,
            done: true,
        }
    }
}
impl Sample for HvGroundTruth {
    fn sample() -> Self {
        HvGroundTruth {
            id: 5,
            style: HvGroundTruth::STYLE_CONSERVATIVE,
            intention: HvGroundTruth::INTENTION_RIGHT,
            origin_arm: 3,
        }
    }
}
impl Sample for GroundTruthArray {
    fn sample() -> Self {
        GroundTruthArray { header: header(), vehicles: vec![HvGroundTruth::sample(); 3] }
    }
}
impl Sample for DrivingPrior {
    fn sample() -> Self {
        DrivingPrior { id: 2, mu: vec![0.5, -1.5, 2.25], sigma: vec![0.1, 0.2, 0.3] }
    }
}
impl Sample for DrivingPriorArray {
    fn sample() -> Self {
        DrivingPriorArray { header: header(), priors: vec![DrivingPrior::sample(), DrivingPrior::default()] }
    }
}
impl Sample for HighLevelAction {
    fn sample() -> Self {
        HighLevelAction {
            header: header(),
            action: HighLevelAction::SPEED_UP,
            probabilities: [0.25, 0.25, 0.5],
            value: 3.5,
            log_prob: -std::f32::consts::LN_2,
            policy_version: 11,
        }
    }
}
impl Sample for ControlCommand {
    fn sample() -> Self {
        ControlCommand { header: header(), acceleration: -3.0, steering: 0.2 }
    }
}

impl Sample for TrainerStatus {
    fn sample() -> Self {
        TrainerStatus {
            header: header(),
            policy_version: 7,
            updates: 7,
            decisions: 7_168,
            bags_trained: 7,
            bags_skipped: 1,
            last_bag: "bags/runs/launch_1".into(),
            mean_return: 31.5,
            success_rate: 0.75,
            approx_kl: 0.004,
        }
    }
}

impl Sample for Duration {
    fn sample() -> Self {
        Duration { sec: 1, nanosec: 700_000_000 }
    }
}
impl Sample for ColorRGBA {
    fn sample() -> Self {
        ColorRGBA { r: 0.25, g: 0.5, b: 0.75, a: 1.0 }
    }
}
impl Sample for Point {
    fn sample() -> Self {
        Point { x: 1.0, y: -2.0, z: 0.75 }
    }
}
impl Sample for Quaternion {
    fn sample() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.5f64.sin(), w: 0.5f64.cos() }
    }
}
impl Sample for Pose {
    fn sample() -> Self {
        Pose { position: Point::sample(), orientation: Quaternion::sample() }
    }
}
impl Sample for Vector3 {
    fn sample() -> Self {
        Vector3 { x: 4.5, y: 2.0, z: 1.5 }
    }
}
impl Sample for CompressedImage {
    fn sample() -> Self {
        CompressedImage { header: header(), format: "png".into(), data: vec![0x89, b'P', b'N', b'G'] }
    }
}
impl Sample for UVCoordinate {
    fn sample() -> Self {
        UVCoordinate { u: 0.25, v: 0.5 }
    }
}
impl Sample for MeshFile {
    fn sample() -> Self {
        MeshFile { filename: "car.stl".into(), data: vec![1, 2, 3] }
    }
}
impl Sample for Marker {
    fn sample() -> Self {
        Marker {
            header: header(),
            ns: "hv_style_ground_truth".into(),
            id: 7,
            r#type: Marker::CUBE,
            action: Marker::ADD,
            pose: Pose::sample(),
            scale: Vector3::sample(),
            color: ColorRGBA::sample(),
            lifetime: Duration::sample(),
            frame_locked: true,
            points: vec![Point::sample(), Point::default()],
            colors: vec![ColorRGBA::sample(), ColorRGBA::default()],
            texture_resource: "embedded://t".into(),
            texture: CompressedImage::sample(),
            uv_coordinates: vec![UVCoordinate::sample()],
            text: "HV 7".into(),
            mesh_resource: "embedded://m".into(),
            mesh_file: MeshFile::sample(),
            mesh_use_embedded_materials: true,
        }
    }
}
impl Sample for MarkerArray {
    fn sample() -> Self {
        MarkerArray { markers: vec![Marker::sample(), Marker { id: 8, ..Marker::default() }] }
    }
}

#[test]
fn upstream_defaults_hold_in_rust() {
    // `float64 w 1` in geometry_msgs/Quaternion: the default is the identity rotation, so a
    // default marker pose is valid for RViz.
    assert_eq!(Quaternion::default(), Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 });
    assert_eq!(Marker::default().pose.orientation.w, 1.0);
    assert_eq!((Marker::CUBE, Marker::LINE_LIST, Marker::TEXT_VIEW_FACING, Marker::DELETEALL), (1, 5, 9, 3));
}

fn roundtrip<T: RosMessage + Sample + PartialEq + std::fmt::Debug + Default>() {
    let value = T::sample();
    assert_ne!(value, T::default(), "{}: the sample must not be the default", T::TYPE_NAME);
    let bytes = to_cdr(&value);
    assert_eq!(bytes[..4], ENCAPSULATION_CDR_LE, "{}", T::TYPE_NAME);
    assert_eq!(from_cdr::<T>(&bytes).unwrap(), value, "{}", T::TYPE_NAME);
    let payload = to_cdr_payload(&value);
    assert_eq!(payload, bytes[4..], "{}", T::TYPE_NAME);
    assert_eq!(from_cdr_payload::<T>(&payload).unwrap(), value, "{}", T::TYPE_NAME);
    // Any truncation is an error, never a panic.
    for len in 0..bytes.len() {
        assert!(from_cdr::<T>(&bytes[..len]).is_err(), "{} cut to {len} bytes decoded", T::TYPE_NAME);
    }
}

#[test]
fn roundtrip_every_type() {
    for_each_type!(roundtrip);
}

#[test]
fn control_command_hand_computed() {
    let msg = ControlCommand {
        header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "intersection".into() },
        acceleration: 1.5,
        steering: -0.25,
    };
    #[rustfmt::skip]
    let expected: Vec<u8> = vec![
        0x00, 0x01, 0x00, 0x00,                         // encapsulation: CDR_LE
        0x01, 0x00, 0x00, 0x00,                         // @0  stamp.sec = 1
        0x02, 0x00, 0x00, 0x00,                         // @4  stamp.nanosec = 2
        0x0d, 0x00, 0x00, 0x00,                         // @8  frame_id length 12 + NUL
        b'i', b'n', b't', b'e', b'r', b's', b'e', b'c', // @12 "intersection"
        b't', b'i', b'o', b'n', 0x00,                   // @20 ... NUL, ends @25
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,       // @25 pad to 8
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf8, 0x3f, // @32 acceleration = 1.5
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd0, 0xbf, // @40 steering = -0.25
    ];
    assert_eq!(to_cdr(&msg), expected);
    assert_eq!(from_cdr::<ControlCommand>(&expected).unwrap(), msg);
}

#[test]
fn vehicle_state_array_hand_computed() {
    let msg = VehicleStateArray {
        header: Header { stamp: Time { sec: 3, nanosec: 500_000_000 }, frame_id: "map".into() },
        vehicles: vec![VehicleState {
            id: 7,
            role: VehicleState::ROLE_HV,
            x: 2.0,
            y: -1.0,
            vx: 0.5,
            vy: 0.0,
            heading: 1.5,
            speed: 0.5,
            length: 4.5,
            width: 2.0,
        }],
    };
    #[rustfmt::skip]
    let expected: Vec<u8> = vec![
        0x00, 0x01, 0x00, 0x00,                         // encapsulation: CDR_LE
        0x03, 0x00, 0x00, 0x00,                         // @0  stamp.sec = 3
        0x00, 0x65, 0xcd, 0x1d,                         // @4  stamp.nanosec = 500000000
        0x04, 0x00, 0x00, 0x00,                         // @8  frame_id length 3 + NUL
        b'm', b'a', b'p', 0x00,                         // @12 "map" NUL
        0x01, 0x00, 0x00, 0x00,                         // @16 vehicles: 1 element
        0x07, 0x00, 0x00, 0x00,                         // @20 id = 7
        0x01,                                           // @24 role = ROLE_HV
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,       // @25 pad to 8
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // @32 x = 2.0
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0xbf, // @40 y = -1.0
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // @48 vx = 0.5
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // @56 vy = 0.0
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf8, 0x3f, // @64 heading = 1.5
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // @72 speed = 0.5
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x12, 0x40, // @80 length = 4.5
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, // @88 width = 2.0
    ];
    assert_eq!(to_cdr(&msg), expected);
    assert_eq!(from_cdr::<VehicleStateArray>(&expected).unwrap(), msg);
}

#[test]
fn fixed_arrays_have_no_length_prefix() {
    // id @0, valid @4, pad to 8, 20 positions x 16 bytes: 328 payload bytes, no count.
    let bytes = to_cdr_payload(&HvTrajectory::default());
    assert_eq!(bytes.len(), 4 + 1 + 3 + 20 * 16);
    // float32[3] after a Header with an empty frame_id (@0..13), action @13, array @16..28.
    let action = HighLevelAction { probabilities: [1.0, 0.0, 0.0], ..Default::default() };
    let bytes = to_cdr_payload(&action);
    assert_eq!(bytes[8..12], [1, 0, 0, 0], "empty string = length 1, then NUL");
    assert_eq!(bytes[16..20], 1.0f32.to_le_bytes());
    assert_eq!(bytes.len(), 16 + 12 + 4 + 4 + 4);
}

#[test]
fn big_endian_accepted() {
    #[rustfmt::skip]
    let bytes = [
        0x00, 0x00, 0x00, 0x00, // encapsulation: CDR_BE
        0xff, 0xff, 0xff, 0xff, // sec = -1
        0x00, 0x00, 0x00, 0x02, // nanosec = 2
        0x00, 0x00, 0x00, 0x02, // frame_id length 1 + NUL
        b'a', 0x00,
    ];
    let expected = Header { stamp: Time { sec: -1, nanosec: 2 }, frame_id: "a".into() };
    assert_eq!(from_cdr::<Header>(&bytes).unwrap(), expected);
    assert_eq!(from_cdr_payload_be::<Header>(&bytes[4..]).unwrap(), expected);
}

#[test]
fn header_errors() {
    assert_eq!(from_cdr::<Time>(&[0x00, 0x01]), Err(CdrError::MissingHeader { len: 2 }));
    let xcdr2 = [0x00, 0x07, 0x00, 0x00, 1, 0, 0, 0, 2, 0, 0, 0];
    assert_eq!(from_cdr::<Time>(&xcdr2), Err(CdrError::UnsupportedEncapsulation([0x00, 0x07])));
    let ok = [0x00, 0x01, 0x00, 0x00, 1, 0, 0, 0, 2, 0, 0, 0];
    assert_eq!(from_cdr::<Time>(&ok), Ok(Time { sec: 1, nanosec: 2 }));
}

#[test]
fn truncated_is_an_error() {
    let bytes = to_cdr(&ControlCommand::sample());
    assert_eq!(from_cdr::<ControlCommand>(&bytes[..bytes.len() - 1]), Err(CdrError::Truncated));
    assert_eq!(from_cdr::<ControlCommand>(&bytes[..4]), Err(CdrError::Truncated));
    assert_eq!(from_cdr_payload::<ControlCommand>(&[]), Err(CdrError::Truncated));
}

#[test]
fn absurd_sequence_count_is_an_error_not_an_allocation() {
    // frame_id "" then a claimed 2^32-1 vehicles with no data behind them.
    let mut bytes = ENCAPSULATION_CDR_LE.to_vec();
    bytes.extend([0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff]);
    assert_eq!(from_cdr::<VehicleStateArray>(&bytes), Err(CdrError::Truncated));
    // Same for a string length.
    let mut bytes = ENCAPSULATION_CDR_LE.to_vec();
    bytes.extend([0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, b'x']);
    assert_eq!(from_cdr::<Header>(&bytes), Err(CdrError::Truncated));
}

#[test]
fn malformed_values_are_errors() {
    let mut bytes = to_cdr(&StepOutcome::sample());
    let last = bytes.len() - 1; // `done`, the last byte
    bytes[last] = 2;
    let err = from_cdr::<StepOutcome>(&bytes).unwrap_err();
    assert!(matches!(err, CdrError::Malformed(ref m) if m.contains("Boolean")), "{err}");

    let mut bytes = to_cdr(&Header { frame_id: "ab".into(), ..Default::default() });
    bytes[4 + 12] = 0xff; // first byte of frame_id: invalid UTF-8
    let err = from_cdr::<Header>(&bytes).unwrap_err();
    assert!(matches!(err, CdrError::Malformed(ref m) if m.contains("UTF-8")), "{err}");
}

#[test]
fn trailing_bytes() {
    let mut bytes = to_cdr(&HvGroundTruth::sample()); // 7-byte payload
    bytes.push(0); // 1 byte of end padding, as a DDS writer may add
    assert_eq!(from_cdr::<HvGroundTruth>(&bytes), Ok(HvGroundTruth::sample()));
    bytes.extend([0, 0, 0]);
    assert_eq!(from_cdr::<HvGroundTruth>(&bytes), Err(CdrError::TrailingBytes { consumed: 7, trailing: 4 }));
}

#[test]
fn error_messages_are_readable() {
    let msg = CdrError::UnsupportedEncapsulation([0x00, 0x07]).to_string();
    assert_eq!(msg, "unsupported CDR encapsulation 00 07 (expected 00 01 or 00 00, plain CDR)");
    assert_eq!(CdrError::Truncated.to_string(), "CDR data ended before the message was complete");
}

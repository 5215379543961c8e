use super::*;
use crate::cdr::{CdrWriter, DecodeError, Endianness};
use crate::dynamic::{StructValue, Value};
use crate::ros2msg::{Plan, SchemaError};
use proptest::prelude::*;

const ALL_MSGS: &[(&str, &str)] = &[
    ("Contact", CONTACT_MSG),
    ("TactileProbe", TACTILE_PROBE_MSG),
    ("ControllerEvent", CONTROLLER_EVENT_MSG),
    ("ObjectDescription", OBJECT_DESCRIPTION_MSG),
    ("TrialEvent", TRIAL_EVENT_MSG),
    ("HandJoints", HAND_JOINTS_MSG),
];

#[test]
fn ros2_package_copies_match() {
    let pkg = concat!(env!("CARGO_MANIFEST_DIR"), "/ros2/graspbag_msgs");
    let cmake = std::fs::read_to_string(format!("{pkg}/CMakeLists.txt")).unwrap();
    for (name, text) in ALL_MSGS {
        let copy = std::fs::read_to_string(format!("{pkg}/msg/{name}.msg")).unwrap();
        assert_eq!(
            &copy, text,
            "schemas/ros2/graspbag_msgs/msg/{name}.msg drifted from schemas/msg"
        );
        assert!(
            cmake.contains(&format!("\"msg/{name}.msg\"")),
            "CMakeLists.txt lacks {name}"
        );
    }
    let xml = std::fs::read_to_string(format!("{pkg}/package.xml")).unwrap();
    for needle in [
        "<package format=\"3\">",
        "<name>graspbag_msgs</name>",
        "rosidl_default_generators",
        "rosidl_default_runtime",
        "<member_of_group>rosidl_interface_packages</member_of_group>",
        "<depend>std_msgs</depend>",
        "<depend>geometry_msgs</depend>",
    ] {
        assert!(xml.contains(needle), "package.xml lacks {needle}");
    }
}

/// The .msg files are docs/design.md §2's blocks, verbatim.
#[test]
fn msg_files_match_the_design() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/design.md");
    let design = std::fs::read_to_string(path).expect("docs/design.md");
    let start = design
        .find("```\n# graspbag_msgs/msg/Contact")
        .expect("§2 message block")
        + 4;
    let end = start + design[start..].find("```").unwrap();
    let blocks: Vec<String> = design[start..end]
        .split("\n\n")
        .map(|b| format!("{}\n", b.trim_matches('\n')))
        .collect();
    assert_eq!(blocks.len(), ALL_MSGS.len());
    for (block, (name, text)) in blocks.iter().zip(ALL_MSGS) {
        assert_eq!(block, text, "{name}.msg differs from docs/design.md §2");
    }
}

fn section(name: &str, text: &str) -> String {
    format!("\n{RULE}\nMSG: {name}\n{text}")
}

/// A schema text: `msg`, then a section for each of `deps` (`pkg/Type`, `.msg` text).
fn with_sections(msg: &str, deps: &[(&str, &str)]) -> String {
    let mut text = msg.to_string();
    for (name, dep) in deps {
        text.push_str(&section(name, dep));
    }
    text
}

/// Asserts that `schema_text(type_name)` is `msg` with `deps`'s sections; returns it.
fn assert_schema_text(type_name: &str, msg: &str, deps: &[(&str, &str)]) -> String {
    let expected = with_sections(msg, deps);
    assert_eq!(schema_text(type_name).unwrap(), expected, "{type_name}");
    expected
}

#[test]
fn schema_text_is_what_rosbag2_writes() {
    assert_eq!(RULE.len(), 80);
    // Each type's `.msg` text, then its dependencies depth-first, direct ones sorted.
    // TactileProbe's direct dependencies, sorted: graspbag_msgs/Contact, std_msgs/Header.
    let probe = assert_schema_text(
        "graspbag_msgs/msg/TactileProbe",
        TACTILE_PROBE_MSG,
        &[
            ("graspbag_msgs/Contact", CONTACT_MSG),
            ("geometry_msgs/Point", POINT_MSG),
            ("geometry_msgs/Vector3", VECTOR3_MSG),
            ("std_msgs/Header", HEADER_MSG),
            ("builtin_interfaces/Time", TIME_MSG),
        ],
    );
    assert_eq!(schema_text("graspbag_msgs/TactileProbe").unwrap(), probe);
    assert_eq!(TactileProbe::schema_text(), probe);
    assert_schema_text(
        "graspbag_msgs/msg/TrialEvent",
        TRIAL_EVENT_MSG,
        &[
            ("graspbag_msgs/ObjectDescription", OBJECT_DESCRIPTION_MSG),
            ("geometry_msgs/Pose", POSE_MSG),
            ("geometry_msgs/Point", POINT_MSG),
            ("geometry_msgs/Quaternion", QUATERNION_MSG),
            ("std_msgs/Header", HEADER_MSG),
            ("builtin_interfaces/Time", TIME_MSG),
        ],
    );
    assert_schema_text(
        "graspbag_msgs/msg/ControllerEvent",
        CONTROLLER_EVENT_MSG,
        &[
            ("std_msgs/Header", HEADER_MSG),
            ("builtin_interfaces/Time", TIME_MSG),
        ],
    );
    assert_schema_text(
        "graspbag_msgs/msg/Contact",
        CONTACT_MSG,
        &[
            ("geometry_msgs/Point", POINT_MSG),
            ("geometry_msgs/Vector3", VECTOR3_MSG),
        ],
    );
    assert_schema_text(
        "graspbag_msgs/msg/ObjectDescription",
        OBJECT_DESCRIPTION_MSG,
        &[
            ("geometry_msgs/Pose", POSE_MSG),
            ("geometry_msgs/Point", POINT_MSG),
            ("geometry_msgs/Quaternion", QUATERNION_MSG),
        ],
    );

    assert_eq!(schema_text("sensor_msgs/msg/JointState"), None);
    assert_eq!(schema_text("nonsense"), None);
}

#[test]
fn schema_text_of_another_type_takes_our_dependencies() {
    assert_eq!(
        schema_text_of(TactileProbe::TYPE_NAME, TACTILE_PROBE_MSG).unwrap(),
        TactileProbe::schema_text()
    );
    let own = "std_msgs/Header header\nContact[] contacts\nuint8[] data\n";
    let text = schema_text_of("graspbag_msgs/msg/Bulk", own).unwrap();
    let expected = with_sections(
        own,
        &[
            // A bare type name is taken to be in the type's own package.
            ("graspbag_msgs/Contact", CONTACT_MSG),
            ("geometry_msgs/Point", POINT_MSG),
            ("geometry_msgs/Vector3", VECTOR3_MSG),
            ("std_msgs/Header", HEADER_MSG),
            ("builtin_interfaces/Time", TIME_MSG),
        ],
    );
    assert_eq!(text, expected);
    assert!(Plan::from_schema("graspbag_msgs/msg/Bulk", &text).is_ok());
    assert_eq!(schema_text_of("p/msg/X", "sensor_msgs/Image image\n"), None);
    assert_eq!(schema_text_of("nonsense", "int32 x\n"), None);
}

#[test]
fn every_schema_text_parses_into_the_fast_path() {
    fn check<M: RosMessage>() {
        let d = TypedDecoder::<M>::for_schema(&M::schema_text()).unwrap();
        assert!(d.is_fast_path(), "{}", M::TYPE_NAME);
        assert!(!d.has_extra_fields());
    }
    check::<Contact>();
    check::<TactileProbe>();
    check::<ControllerEvent>();
    check::<ObjectDescription>();
    check::<TrialEvent>();
    check::<Header>();
    check::<Time>();
    check::<Point>();
    check::<Vector3>();
    check::<Pose>();
    check::<Quaternion>();
}

fn contact() -> Contact {
    Contact {
        finger: Contact::FINGER_2,
        in_contact: true,
        position: Point {
            x: 0.01,
            y: -0.02,
            z: 0.03,
        },
        normal: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 1.0,
        },
        normal_force: 0.075,
    }
}

fn probe() -> TactileProbe {
    TactileProbe {
        header: Header {
            stamp: Time {
                sec: 12,
                nanosec: 345,
            },
            frame_id: "hand".into(),
        },
        trial_id: 7,
        probe_index: 3,
        contacts: vec![contact(), Contact::default()],
    }
}

fn le_f64s(out: &mut Vec<u8>, vs: &[f64]) {
    for v in vs {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

#[test]
fn contact_layout_aligns_the_point_after_uint8_and_bool() {
    let bytes = contact().to_cdr();
    let mut expected = vec![0x00, 0x01, 0x00, 0x00];
    expected.extend_from_slice(&[2, 1, 0, 0, 0, 0, 0, 0]); // finger, in_contact, pad to 8
    le_f64s(&mut expected, &[0.01, -0.02, 0.03, 0.0, 0.0, 1.0, 0.075]);
    assert_eq!(bytes, expected);
    assert_eq!(Contact::from_cdr(&bytes).unwrap(), contact());
}

#[test]
fn tactile_probe_layout() {
    let bytes = probe().to_cdr();
    let mut e = vec![0x00, 0x01, 0x00, 0x00];
    e.extend_from_slice(&12i32.to_le_bytes()); // body 0: stamp.sec
    e.extend_from_slice(&345u32.to_le_bytes()); // 4: stamp.nanosec
    e.extend_from_slice(&5u32.to_le_bytes()); // 8: frame_id length incl. NUL
    e.extend_from_slice(b"hand\0"); // 12..17
    e.extend_from_slice(&[0, 0, 0]); // pad to 20
    e.extend_from_slice(&7u32.to_le_bytes()); // 20: trial_id
    e.extend_from_slice(&3u32.to_le_bytes()); // 24: probe_index
    e.extend_from_slice(&2u32.to_le_bytes()); // 28: contacts count
    e.extend_from_slice(&[2, 1, 0, 0, 0, 0, 0, 0]); // 32: finger, in_contact, pad to 40
    le_f64s(&mut e, &[0.01, -0.02, 0.03, 0.0, 0.0, 1.0, 0.075]); // 40..96
    e.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 0]); // 96: second contact
    le_f64s(&mut e, &[0.0; 7]);
    assert_eq!(bytes, e);
    assert_eq!(TactileProbe::from_cdr(&bytes).unwrap(), probe());
}

#[test]
fn big_endian_is_written_and_read() {
    let bytes = probe().to_cdr_with(Endianness::Big);
    assert_eq!(&bytes[..4], &[0, 0, 0, 0]);
    assert_eq!(&bytes[4..8], &12i32.to_be_bytes());
    assert_eq!(&bytes[44..52], &0.01f64.to_be_bytes());
    assert_eq!(TactileProbe::from_cdr(&bytes).unwrap(), probe());
    let plan = TactileProbe::plan();
    let v = plan.decode(&bytes).unwrap();
    assert_eq!(
        TactileProbe::from_struct(v.as_struct().unwrap()).unwrap(),
        probe()
    );
}

/// A robot's Contact carries an extra `pressure` field, and its probe a `sensor` string.
const EXTRA_FIELD_SCHEMA: &str = "\
std_msgs/Header header
string sensor
uint32 trial_id
uint32 probe_index
graspbag_msgs/Contact[] contacts
================================================================================
MSG: graspbag_msgs/Contact
uint8 finger
bool in_contact
float32 pressure
geometry_msgs/Point position
geometry_msgs/Vector3 normal
float64 normal_force
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

fn extra_field_payload(p: &TactileProbe, endianness: Endianness) -> Vec<u8> {
    let mut w = CdrWriter::new(endianness);
    p.header.write_fields(&mut w);
    w.write_string("fingertip-v2");
    w.write_u32(p.trial_id);
    w.write_u32(p.probe_index);
    w.write_seq_len(p.contacts.len());
    for c in &p.contacts {
        w.write_u8(c.finger);
        w.write_bool(c.in_contact);
        w.write_f32(1.25);
        c.position.write_fields(&mut w);
        c.normal.write_fields(&mut w);
        w.write_f64(c.normal_force);
    }
    w.finish()
}

#[test]
fn a_contact_with_an_extra_field_still_decodes() {
    let d = TypedDecoder::<TactileProbe>::for_schema(EXTRA_FIELD_SCHEMA).unwrap();
    assert!(!d.is_fast_path());
    assert!(d.has_extra_fields());
    assert_eq!(
        d.extra_fields(),
        [
            "graspbag_msgs/msg/Contact.pressure",
            "graspbag_msgs/msg/TactileProbe.sensor"
        ]
    );
    for endianness in [Endianness::Little, Endianness::Big] {
        let bytes = extra_field_payload(&probe(), endianness);
        assert_eq!(d.decode(&bytes).unwrap(), probe());
    }
}

#[test]
fn a_stripped_schema_in_field_order_takes_the_fast_path() {
    // As Python rosbags writes it: no comments, dependencies in field order, `/msg/` names.
    let text = "\
uint8 STARTED=0
uint8 ENDED=1
std_msgs/msg/Header header
uint32 trial_id
uint8 event
graspbag_msgs/msg/ObjectDescription object
float64 mu0
float64 score
string end_reason
================================================================================
MSG: std_msgs/msg/Header
builtin_interfaces/msg/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/msg/Time
int32 sec
uint32 nanosec
================================================================================
MSG: graspbag_msgs/msg/ObjectDescription
string label
float64[] dimensions
geometry_msgs/msg/Pose pose
string mesh_uri
================================================================================
MSG: geometry_msgs/msg/Pose
geometry_msgs/msg/Point position
geometry_msgs/msg/Quaternion orientation
================================================================================
MSG: geometry_msgs/msg/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/msg/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1";
    let d = TypedDecoder::<TrialEvent>::for_schema(text).unwrap();
    assert!(d.is_fast_path());
    let ev = TrialEvent {
        event: TrialEvent::ENDED,
        mu0: f64::INFINITY,
        score: 0.0,
        end_reason: "probe_limit".into(),
        ..TrialEvent::default()
    };
    assert_eq!(d.decode(&ev.to_cdr()).unwrap(), ev);
}

#[test]
fn missing_or_retyped_fields_are_named() {
    let missing = EXTRA_FIELD_SCHEMA.replace("float64 normal_force\n", "");
    let e = TypedDecoder::<TactileProbe>::for_schema(&missing).unwrap_err();
    assert_eq!(
        e,
        SchemaError::MissingField {
            type_name: "graspbag_msgs/msg/Contact".into(),
            field: "normal_force".into(),
            expected: "float64".into()
        }
    );
    let retyped = EXTRA_FIELD_SCHEMA.replace("uint32 probe_index", "int32 probe_index");
    let e = TypedDecoder::<TactileProbe>::for_schema(&retyped).unwrap_err();
    assert_eq!(
        e,
        SchemaError::FieldType {
            type_name: "graspbag_msgs/msg/TactileProbe".into(),
            field: "probe_index".into(),
            expected: "uint32".into(),
            got: "int32".into()
        }
    );
    let e = TypedDecoder::<TactileProbe>::for_schema("std_msgs/Header header\nuint32 trial_id")
        .unwrap_err();
    assert!(e.to_string().contains("std_msgs/Header"), "{e}");
}

#[test]
fn converting_a_hand_built_value_names_the_missing_field() {
    let v = StructValue::new("builtin_interfaces/msg/Time", &["sec"], vec![Value::I32(1)]);
    let e = Time::from_struct(&v).unwrap_err();
    assert_eq!(
        e.to_string(),
        "builtin_interfaces/msg/Time: field `nanosec` should be uint32, got nothing"
    );
}

#[test]
fn truncated_payloads_are_errors_on_both_paths() {
    let plan_decoder = TypedDecoder::<TactileProbe>::for_schema(EXTRA_FIELD_SCHEMA).unwrap();
    let fast = probe().to_cdr();
    let slow = extra_field_payload(&probe(), Endianness::Little);
    // A probe's payload ends on a float64, so every cut fails (and none panics).
    for n in 0..fast.len() {
        assert!(
            TactileProbe::from_cdr(&fast[..n]).is_err(),
            "fast path, {n} bytes"
        );
    }
    for n in 0..slow.len() {
        assert!(
            plan_decoder.decode(&slow[..n]).is_err(),
            "plan path, {n} bytes"
        );
    }
    let e = TactileProbe::from_cdr(&fast[..50]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("in field `contacts`: at byte 32: sequence length 2"),
        "{e}"
    );
    let one = TactileProbe {
        contacts: vec![contact()],
        ..probe()
    }
    .to_cdr();
    let e = TactileProbe::from_cdr(&one[..one.len() - 1]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "in field `contacts[0].normal_force`: truncated at byte 92: float64 needs 8 bytes, 7 remain"
    );
}

#[test]
fn a_contacts_length_of_2_pow_31_is_an_error() {
    let mut bytes = probe().to_cdr();
    bytes[32..36].copy_from_slice(&(1u32 << 31).to_le_bytes());
    let e = TactileProbe::from_cdr(&bytes).unwrap_err();
    assert!(
        matches!(&e, DecodeError::InField { path, source }
            if path == "contacts"
            && matches!(**source, DecodeError::LengthExceedsData { len, offset: 32, .. } if len == 1 << 31)),
        "{e:?}"
    );
    let e = TactileProbe::plan().decode(&bytes).unwrap_err();
    assert_eq!(e.offset(), Some(32));
    // A frame_id length of 2^31.
    let mut bytes = probe().to_cdr();
    bytes[12..16].copy_from_slice(&(1u32 << 31).to_le_bytes());
    assert!(TactileProbe::from_cdr(&bytes).is_err());
    assert!(TactileProbe::plan().decode(&bytes).is_err());
}

#[test]
fn a_bad_encapsulation_is_refused_by_name() {
    let mut bytes = probe().to_cdr();
    bytes[1] = 0x11;
    let e = TactileProbe::from_cdr(&bytes).unwrap_err();
    assert!(e.to_string().contains("XCDR2_LE"), "{e}");
    let e = TypedDecoder::<TactileProbe>::for_schema(EXTRA_FIELD_SCHEMA)
        .unwrap()
        .decode(&bytes)
        .unwrap_err();
    assert!(matches!(
        e,
        DecodeError::UnsupportedEncapsulation { id: 0x11, .. }
    ));
}

#[test]
fn trailing_padding_is_accepted_up_to_3_bytes() {
    let ev = ControllerEvent {
        contact_set: "T12".into(),
        ..ControllerEvent::default()
    };
    let mut bytes = ev.to_cdr();
    bytes.extend_from_slice(&[0, 0, 0]);
    assert_eq!(ControllerEvent::from_cdr(&bytes).unwrap(), ev);
    bytes.push(0);
    assert!(matches!(
        ControllerEvent::from_cdr(&bytes),
        Err(DecodeError::TrailingBytes { got: 4, .. })
    ));
}

#[test]
fn time_nanos() {
    assert_eq!(
        Time::from_nanos(-1_700_000_000),
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
    );
    assert_eq!(Time::from_nanos(1_700_000_000).as_nanos(), 1_700_000_000);
}

#[test]
fn typed_decoders_cross_threads() {
    fn is_send_sync<T: Send + Sync>() {}
    is_send_sync::<TypedDecoder<TactileProbe>>();
    is_send_sync::<Plan>();
    is_send_sync::<Value>();
}

// ---- property tests ----

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-0.0),
    ]
}

fn any_text() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        "[a-zA-Z0-9_]{1,12}",
        "\\PC{0,40}", // any printable Unicode: multibyte UTF-8
        "[μεπ∞é漢字🤖]{1,20}",
        any::<String>(),
    ]
}

fn any_header() -> impl Strategy<Value = Header> {
    (any::<i32>(), any::<u32>(), any_text()).prop_map(|(sec, nanosec, frame_id)| Header {
        stamp: Time { sec, nanosec },
        frame_id,
    })
}

fn any_point() -> impl Strategy<Value = [f64; 3]> {
    [any_f64(), any_f64(), any_f64()]
}

fn any_contact() -> impl Strategy<Value = Contact> {
    (
        any::<u8>(),
        any::<bool>(),
        any_point(),
        any_point(),
        any_f64(),
    )
        .prop_map(|(finger, in_contact, p, n, normal_force)| Contact {
            finger,
            in_contact,
            position: Point::from_array(p),
            normal: Vector3::from_array(n),
            normal_force,
        })
}

fn any_probe() -> impl Strategy<Value = TactileProbe> {
    (
        any_header(),
        any::<u32>(),
        any::<u32>(),
        prop_oneof![
            prop::collection::vec(any_contact(), 0..4),
            prop::collection::vec(any_contact(), 0..200),
        ],
    )
        .prop_map(|(header, trial_id, probe_index, contacts)| TactileProbe {
            header,
            trial_id,
            probe_index,
            contacts,
        })
}

fn any_controller_event() -> impl Strategy<Value = ControllerEvent> {
    (
        any_header(),
        any::<u32>(),
        any::<u32>(),
        any::<u8>(),
        any_text(),
    )
        .prop_map(
            |(header, trial_id, probe_index, event, contact_set)| ControllerEvent {
                header,
                trial_id,
                probe_index,
                event,
                contact_set,
            },
        )
}

fn any_object() -> impl Strategy<Value = ObjectDescription> {
    (
        any_text(),
        prop::collection::vec(any_f64(), 0..300),
        any_point(),
        [any_f64(), any_f64(), any_f64(), any_f64()],
        any_text(),
    )
        .prop_map(
            |(label, dimensions, p, [x, y, z, w], mesh_uri)| ObjectDescription {
                label,
                dimensions,
                pose: Pose {
                    position: Point::from_array(p),
                    orientation: Quaternion { x, y, z, w },
                },
                mesh_uri,
            },
        )
}

fn any_trial_event() -> impl Strategy<Value = TrialEvent> {
    (
        any_header(),
        any::<u32>(),
        any::<u8>(),
        any_object(),
        any_f64(),
        any_f64(),
        any_text(),
    )
        .prop_map(
            |(header, trial_id, event, object, mu0, score, end_reason)| TrialEvent {
                header,
                trial_id,
                event,
                object,
                mu0,
                score,
                end_reason,
            },
        )
}

fn any_endianness() -> impl Strategy<Value = Endianness> {
    prop_oneof![Just(Endianness::Little), Just(Endianness::Big)]
}

/// Typed encode → typed decode, and typed encode → plan decode → typed, compared bit for bit
/// (re-encoding compares NaN payloads by their bits).
fn round_trip<M: RosMessage + std::fmt::Debug>(m: &M, e: Endianness) -> Result<(), TestCaseError> {
    let bytes = m.to_cdr_with(e);
    let fast = M::from_cdr(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(fast.to_cdr_with(e), bytes.clone());
    let value = M::plan()
        .decode(&bytes)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let slow = M::from_struct(value.as_struct().unwrap())
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(slow.to_cdr_with(e), bytes);
    Ok(())
}

proptest! {
    #[test]
    fn tactile_probes_round_trip(p in any_probe(), e in any_endianness()) {
        round_trip(&p, e)?;
        // And through a recording's schema with extra fields.
        let d = TypedDecoder::<TactileProbe>::for_schema(EXTRA_FIELD_SCHEMA).unwrap();
        let got = d.decode(&extra_field_payload(&p, e)).unwrap();
        prop_assert_eq!(got.to_cdr(), p.to_cdr());
    }

    #[test]
    fn trial_events_round_trip(t in any_trial_event(), e in any_endianness()) {
        round_trip(&t, e)?;
    }

    #[test]
    fn controller_events_round_trip(c in any_controller_event(), e in any_endianness()) {
        round_trip(&c, e)?;
        prop_assert_eq!(ControllerEvent::from_cdr(&c.to_cdr_with(e)).unwrap(), c);
    }

    #[test]
    fn random_bytes_never_panic_the_decoders(
        kind in 0u8..4,
        body in prop::collection::vec(any::<u8>(), 0..400),
    ) {
        let mut bytes = match kind {
            0 => vec![0, 1, 0, 0],
            1 => vec![0, 0, 0, 0],
            2 => vec![],
            _ => vec![0, 0x11, 0, 0],
        };
        bytes.extend_from_slice(&body);
        let _ = TactileProbe::plan().decode(&bytes);
        let _ = TrialEvent::plan().decode(&bytes);
        let _ = ControllerEvent::plan().decode(&bytes);
        let _ = TactileProbe::from_cdr(&bytes);
        let _ = TrialEvent::from_cdr(&bytes);
        let every_type = crate::ros2msg::Plan::from_schema(
            "p/msg/All",
            "bool a\nint8 b\nuint8[] c\nint16 d\nuint16[3] e\nint32 f\nuint32 g\nint64 h\n\
             uint64[] i\nfloat32 j\nfloat64[<=4] k\nstring l\nwstring m\nstring<=3[] n\nInner[] o\n\
             ===\nMSG: p/Inner\nchar x\nbyte[2] y\nfloat64 z",
        )
        .unwrap();
        let _ = every_type.decode(&bytes);
    }

    #[test]
    fn corrupted_valid_payloads_never_panic(
        p in any_probe(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut bytes = p.to_cdr();
        for (i, b) in flips {
            let i = i.index(bytes.len());
            bytes[i] = b;
        }
        let _ = TactileProbe::from_cdr(&bytes);
        let _ = TactileProbe::plan().decode(&bytes);
    }
}

/// Decoding throughput of the fast path, the plan, and the plan through a schema with extra
/// fields. `cargo test --release -p schemas decode_throughput -- --ignored --nocapture`
#[test]
#[ignore = "a measurement, not a check"]
fn decode_throughput() {
    use std::time::Instant;
    let payloads: Vec<Vec<u8>> = (0..200_000u32)
        .map(|i| {
            TactileProbe {
                probe_index: i,
                contacts: vec![contact(); 3],
                ..probe()
            }
            .to_cdr()
        })
        .collect();
    let extra: Vec<Vec<u8>> = payloads
        .iter()
        .map(|p| extra_field_payload(&TactileProbe::from_cdr(p).unwrap(), Endianness::Little))
        .collect();
    let bytes: usize = payloads.iter().map(Vec::len).sum();
    let report = |name: &str, f: &dyn Fn() -> u64| {
        let t = Instant::now();
        let n = f();
        let s = t.elapsed().as_secs_f64();
        println!(
            "{name}: {:.0} MB/s, {:.2} M messages/s ({n})",
            bytes as f64 / s / 1e6,
            payloads.len() as f64 / s / 1e6
        );
    };
    let fast = TypedDecoder::<TactileProbe>::native();
    report("typed fast path", &|| {
        payloads
            .iter()
            .map(|p| fast.decode(p).unwrap().probe_index as u64)
            .sum()
    });
    let plan = TactileProbe::plan();
    report("plan → Value", &|| {
        payloads
            .iter()
            .map(|p| plan.decode(p).unwrap().as_struct().unwrap().len() as u64)
            .sum()
    });
    let slow = TypedDecoder::<TactileProbe>::for_schema(EXTRA_FIELD_SCHEMA).unwrap();
    report("plan → Value → typed (extra fields)", &|| {
        extra
            .iter()
            .map(|p| slow.decode(p).unwrap().probe_index as u64)
            .sum()
    });
}

#[test]
fn reordered_fields_and_a_fixed_array_decode_by_name() {
    // Contact's position and normal swapped, and contacts a fixed array of 2.
    let text = EXTRA_FIELD_SCHEMA
        .replace(
            "geometry_msgs/Point position\ngeometry_msgs/Vector3 normal\n",
            "geometry_msgs/Vector3 normal\ngeometry_msgs/Point position\n",
        )
        .replace(
            "graspbag_msgs/Contact[] contacts",
            "graspbag_msgs/Contact[2] contacts",
        );
    let d = TypedDecoder::<TactileProbe>::for_schema(&text).unwrap();
    assert!(!d.is_fast_path());
    let p = probe();
    let mut w = CdrWriter::new(Endianness::Little);
    p.header.write_fields(&mut w);
    w.write_string("s");
    w.write_u32(p.trial_id);
    w.write_u32(p.probe_index);
    for c in &p.contacts {
        w.write_u8(c.finger);
        w.write_bool(c.in_contact);
        w.write_f32(0.5);
        c.normal.write_fields(&mut w);
        c.position.write_fields(&mut w);
        w.write_f64(c.normal_force);
    }
    assert_eq!(d.decode(&w.finish()).unwrap(), p);
}

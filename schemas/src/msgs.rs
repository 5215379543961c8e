//! The `graspbag_msgs` messages (DESIGN.md §2) and the standard ROS 2 types they use, as Rust
//! types with a hand-written CDR codec, their `.msg` texts, and their schema texts as rosbag2
//! writes them.
//!
//! The `.msg` texts are the files in `schemas/msg/` (embedded with `include_str!`); the standard
//! ones (`std_msgs/Header`, `builtin_interfaces/Time`, `geometry_msgs/Point`, `Vector3`, `Pose`,
//! `Quaternion`) are the upstream ROS 2 Jazzy files, comments included.
//!
//! Decoding a recording goes through a [`TypedDecoder`], built once per channel from the schema
//! text found in the file. When that schema lays the message out exactly as ours does (comments,
//! defaults, blank lines and section order do not matter) it uses the hand-written fast path;
//! otherwise it decodes with the schema's [`Plan`] and takes our fields from the dynamic value by
//! name, ignoring fields we do not know ([`TypedDecoder::has_extra_fields`] says so, for a
//! warning per topic). A field we need that is missing or has another type is a
//! [`SchemaError`] when the decoder is built, naming the type and the field.
//!
//! ```
//! use schemas::msgs::{Contact, Header, Point, RosMessage, TactileProbe, TypedDecoder, Vector3};
//!
//! let probe = TactileProbe {
//!     header: Header { frame_id: "hand".into(), ..Header::default() },
//!     trial_id: 7,
//!     probe_index: 0,
//!     contacts: vec![Contact {
//!         finger: Contact::FINGER_T,
//!         in_contact: true,
//!         position: Point { x: 0.02, y: 0.0, z: 0.1 },
//!         normal: Vector3 { x: -1.0, y: 0.0, z: 0.0 },
//!         normal_force: 0.08,
//!     }],
//! };
//! let payload = probe.to_cdr(); // little-endian CDR, 4-byte encapsulation header first
//! assert_eq!(&payload[..2], &[0x00, 0x01]);
//!
//! // Reading a recording: plan once per channel from the schema found in the file.
//! let decoder = TypedDecoder::<TactileProbe>::for_schema(&TactileProbe::schema_text())?;
//! assert!(decoder.is_fast_path() && !decoder.has_extra_fields());
//! assert_eq!(decoder.decode(&payload)?, probe);
//!
//! // Any schema decodes to dynamic values too.
//! let value = TactileProbe::plan().decode(&payload)?;
//! let probe_value = value.as_struct().unwrap();
//! assert_eq!(probe_value.get("trial_id"), Some(&schemas::dynamic::Value::U32(7)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::BTreeSet;
use std::marker::PhantomData;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::cdr::{CdrReader, CdrWriter, DecodeError, Endianness};
use crate::dynamic::{StructValue, Value};
use crate::ros2msg::{Arity, ElemType, Plan, SchemaError};

/// `graspbag_msgs/msg/Contact`, as in `schemas/msg/Contact.msg`.
pub const CONTACT_MSG: &str = include_str!("../msg/Contact.msg");
/// `graspbag_msgs/msg/TactileProbe`, as in `schemas/msg/TactileProbe.msg`.
pub const TACTILE_PROBE_MSG: &str = include_str!("../msg/TactileProbe.msg");
/// `graspbag_msgs/msg/ControllerEvent`, as in `schemas/msg/ControllerEvent.msg`.
pub const CONTROLLER_EVENT_MSG: &str = include_str!("../msg/ControllerEvent.msg");
/// `graspbag_msgs/msg/ObjectDescription`, as in `schemas/msg/ObjectDescription.msg`.
pub const OBJECT_DESCRIPTION_MSG: &str = include_str!("../msg/ObjectDescription.msg");
/// `graspbag_msgs/msg/TrialEvent`, as in `schemas/msg/TrialEvent.msg`.
pub const TRIAL_EVENT_MSG: &str = include_str!("../msg/TrialEvent.msg");
/// `std_msgs/msg/Header` (ROS 2 Jazzy).
pub const HEADER_MSG: &str = include_str!("../msg/std_msgs/Header.msg");
/// `builtin_interfaces/msg/Time` (ROS 2 Jazzy).
pub const TIME_MSG: &str = include_str!("../msg/builtin_interfaces/Time.msg");
/// `geometry_msgs/msg/Point` (ROS 2 Jazzy).
pub const POINT_MSG: &str = include_str!("../msg/geometry_msgs/Point.msg");
/// `geometry_msgs/msg/Vector3` (ROS 2 Jazzy).
pub const VECTOR3_MSG: &str = include_str!("../msg/geometry_msgs/Vector3.msg");
/// `geometry_msgs/msg/Pose` (ROS 2 Jazzy).
pub const POSE_MSG: &str = include_str!("../msg/geometry_msgs/Pose.msg");
/// `geometry_msgs/msg/Quaternion` (ROS 2 Jazzy).
pub const QUATERNION_MSG: &str = include_str!("../msg/geometry_msgs/Quaternion.msg");

/// Every definition we know: (`pkg/Type`, `.msg` text).
const DEFINITIONS: &[(&str, &str)] = &[
    ("graspbag_msgs/Contact", CONTACT_MSG),
    ("graspbag_msgs/TactileProbe", TACTILE_PROBE_MSG),
    ("graspbag_msgs/ControllerEvent", CONTROLLER_EVENT_MSG),
    ("graspbag_msgs/ObjectDescription", OBJECT_DESCRIPTION_MSG),
    ("graspbag_msgs/TrialEvent", TRIAL_EVENT_MSG),
    ("std_msgs/Header", HEADER_MSG),
    ("builtin_interfaces/Time", TIME_MSG),
    ("geometry_msgs/Point", POINT_MSG),
    ("geometry_msgs/Vector3", VECTOR3_MSG),
    ("geometry_msgs/Pose", POSE_MSG),
    ("geometry_msgs/Quaternion", QUATERNION_MSG),
];

/// `pkg/msg/Type` or `pkg/Type` → `pkg/Type`.
fn short_name(type_name: &str) -> Option<String> {
    let parts: Vec<&str> = type_name.split('/').collect();
    match parts.as_slice() {
        [p, n] | [p, "msg", n] => Some(format!("{p}/{n}")),
        _ => None,
    }
}

fn definition(short: &str) -> Option<&'static str> {
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == short)
        .map(|(_, t)| *t)
}

/// The line rosbag2 puts between the sections of a schema text (80 `=`).
pub(crate) const RULE: &str =
    "================================================================================";

/// The field types a `.msg` text refers to, as rosbag2 finds them: the first word of each line
/// (array suffix removed), primitives left out, bare names taken to be in `package`; sorted.
fn msg_dependencies(text: &str, package: &str) -> BTreeSet<String> {
    const PRIMITIVES: &[&str] = &[
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string",
    ];
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim_start();
        let end = line
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(line.len());
        let (ty, mut rest) = line.split_at(end);
        if ty.is_empty() {
            continue;
        }
        if let Some(r) = rest.strip_prefix('[') {
            match r.find(']') {
                Some(close) => rest = &r[close + 1..],
                None => continue,
            }
        }
        if !rest.starts_with(char::is_whitespace) || PRIMITIVES.contains(&ty) {
            continue;
        }
        deps.insert(if ty.contains('/') {
            ty.to_string()
        } else {
            format!("{package}/{ty}")
        });
    }
    deps
}

/// The schema text of one of our types as rosbag2 (since 2023) writes it: the type's `.msg` text
/// verbatim, then each dependency once, depth-first with each type's direct dependencies in
/// sorted order, each introduced by `"\n"`, a line of 80 `=` and `MSG: pkg/Type`.
///
/// Takes `pkg/msg/Type` or `pkg/Type`; `None` for a type that is not ours (or a standard type
/// ours use).
///
/// ```
/// let text = schemas::msgs::schema_text("graspbag_msgs/msg/ControllerEvent").unwrap();
/// assert!(text.starts_with(schemas::msgs::CONTROLLER_EVENT_MSG));
/// assert!(text.contains("\nMSG: std_msgs/Header\n"));
/// ```
pub fn schema_text(type_name: &str) -> Option<String> {
    schema_text_of(type_name, definition(&short_name(type_name)?)?)
}

/// The schema text rosbag2 writes for a type `type_name` whose `.msg` text is `msg_text`, when
/// its dependencies are ours or the standard types ours use: `msg_text` verbatim, then each
/// dependency as [`schema_text`] writes it. For a topic of another type beside ours (a camera's
/// `sensor_msgs/msg/Image` needs only `std_msgs/Header`), or a version of one of ours with
/// fields added or taken away.
///
/// `None` for a malformed `type_name` or a dependency we do not know.
///
/// ```
/// let image = "std_msgs/Header header\nuint32 height\nuint32 width\nuint8[] data\n";
/// let text = schemas::msgs::schema_text_of("sensor_msgs/msg/Image", image).unwrap();
/// assert!(text.starts_with(image));
/// assert!(text.contains("\nMSG: std_msgs/Header\n"));
/// assert!(text.contains("\nMSG: builtin_interfaces/Time\n"));
/// let plan = schemas::ros2msg::Plan::from_schema("sensor_msgs/msg/Image", &text).unwrap();
/// assert_eq!(plan.root().fields.len(), 4);
/// ```
pub fn schema_text_of(type_name: &str, msg_text: &str) -> Option<String> {
    let root = short_name(type_name)?;
    let mut seen = BTreeSet::new();
    let mut out = String::new();
    append_recursive(&root, msg_text, &mut seen, &mut out)?;
    Some(out)
}

fn append_recursive(
    name: &str,
    text: &str,
    seen: &mut BTreeSet<String>,
    out: &mut String,
) -> Option<()> {
    out.push_str(text);
    let package = name.split('/').next()?;
    for dep in msg_dependencies(text, package) {
        if seen.insert(dep.clone()) {
            let dep_text = definition(&dep)?;
            out.push('\n');
            out.push_str(RULE);
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append_recursive(&dep, dep_text, seen, out)?;
        }
    }
    Some(())
}

/// The decoding plan of one of our types, parsed once from its own schema text.
fn our_plan(type_name: &'static str) -> &'static Plan {
    static PLANS: OnceLock<Vec<(String, Plan)>> = OnceLock::new();
    let plans = PLANS.get_or_init(|| {
        DEFINITIONS
            .iter()
            .map(|(short, _)| {
                let (pkg, name) = short.split_once('/').expect("pkg/Type");
                let full = format!("{pkg}/msg/{name}");
                let text = schema_text(&full).expect("our definitions are complete");
                let plan = Plan::from_schema(&full, &text).expect("our schemas parse");
                (full, plan)
            })
            .collect()
    });
    plans
        .iter()
        .find(|(n, _)| n == type_name)
        .map(|(_, p)| p)
        .expect("a RosMessage's TYPE_NAME is in DEFINITIONS")
}

/// A ROS 2 message type with a hand-written CDR codec.
///
/// Implemented by this module's types. A type defined elsewhere can implement it too, but must
/// then override [`schema_text`](Self::schema_text) and [`plan`](Self::plan), whose defaults
/// know only the definitions of this module.
pub trait RosMessage: Sized + Clone + Send + Sync + 'static {
    /// Full type name, `pkg/msg/Type` (what MCAP channels and rosbag2 metadata carry).
    const TYPE_NAME: &'static str;
    /// The type's own `.msg` text.
    const MSG_TEXT: &'static str;

    /// Writes the fields at the writer's position.
    fn write_fields(&self, w: &mut CdrWriter);

    /// Reads the fields at the reader's position (the fast path: our layout assumed).
    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError>;

    /// Takes the fields from a dynamic value by name, ignoring others.
    fn from_struct(v: &StructValue) -> Result<Self, DecodeError>;

    /// A little-endian CDR payload, encapsulation header included.
    fn to_cdr(&self) -> Vec<u8> {
        self.to_cdr_with(Endianness::Little)
    }

    /// A CDR payload in the given byte order, encapsulation header included.
    fn to_cdr_with(&self, endianness: Endianness) -> Vec<u8> {
        let mut w = CdrWriter::new(endianness);
        self.write_fields(&mut w);
        w.finish()
    }

    /// Decodes a payload laid out by our own schema (either byte order). For a recording, whose
    /// schema may differ, use a [`TypedDecoder`].
    fn from_cdr(payload: &[u8]) -> Result<Self, DecodeError> {
        let mut r = CdrReader::new(payload)?;
        let m = Self::read_fields(&mut r)?;
        r.finish()?;
        Ok(m)
    }

    /// The schema text rosbag2 would write for this type (see [`schema_text`]).
    fn schema_text() -> String {
        schema_text(Self::TYPE_NAME).expect("our definitions are complete")
    }

    /// The decoding plan of our own schema.
    fn plan() -> &'static Plan {
        our_plan(Self::TYPE_NAME)
    }
}

/// Decodes the payloads of one channel into `M`, planned once from the channel's schema.
#[derive(Debug, Clone)]
pub struct TypedDecoder<M> {
    /// `None`: the schema is laid out as ours, the fast path applies.
    plan: Option<Plan>,
    extra_fields: Vec<String>,
    _message: PhantomData<fn() -> M>,
}

impl<M: RosMessage> TypedDecoder<M> {
    /// A decoder for payloads written with our own schema.
    pub fn native() -> Self {
        TypedDecoder {
            plan: None,
            extra_fields: Vec::new(),
            _message: PhantomData,
        }
    }

    /// Plans decoding from a recording's `ros2msg` schema text whose top-level type is
    /// `M::TYPE_NAME`. Errors when the text does not parse, or when a field `M` needs is missing
    /// or has another type.
    pub fn for_schema(schema_text: &str) -> Result<Self, SchemaError> {
        Self::for_named_schema(M::TYPE_NAME, schema_text)
    }

    /// As [`for_schema`](Self::for_schema), for a schema whose top-level type has another name
    /// (`type_name` is the MCAP Schema record's name; bare type names in the text resolve in
    /// its package).
    pub fn for_named_schema(type_name: &str, schema_text: &str) -> Result<Self, SchemaError> {
        Self::from_plan(Plan::from_schema(type_name, schema_text)?)
    }

    /// Plans decoding from an already parsed schema.
    pub fn from_plan(plan: Plan) -> Result<Self, SchemaError> {
        let ours = M::plan();
        if plan.same_layout(ours) {
            return Ok(Self::native());
        }
        let mut extra_fields = Vec::new();
        check_compatible(ours, ours.root, &plan, plan.root, &mut extra_fields)?;
        Ok(TypedDecoder {
            plan: Some(plan),
            extra_fields,
            _message: PhantomData,
        })
    }

    /// Whether the recording's schema has fields that `M` lacks (they are decoded and dropped).
    pub fn has_extra_fields(&self) -> bool {
        !self.extra_fields.is_empty()
    }

    /// The fields that `M` lacks, as `pkg/msg/Type.field`.
    pub fn extra_fields(&self) -> &[String] {
        &self.extra_fields
    }

    /// Whether payloads take the hand-written path (the schema is laid out as ours).
    pub fn is_fast_path(&self) -> bool {
        self.plan.is_none()
    }

    /// Decodes one payload (encapsulation header included).
    pub fn decode(&self, payload: &[u8]) -> Result<M, DecodeError> {
        match &self.plan {
            None => M::from_cdr(payload),
            Some(plan) => match plan.decode(payload)? {
                Value::Struct(s) => M::from_struct(&s),
                other => Err(mismatch(M::TYPE_NAME, "", "a message", &other)),
            },
        }
    }
}

fn compatible_elem(ours: ElemType, theirs: ElemType) -> bool {
    match (ours, theirs) {
        (ElemType::Primitive(a), ElemType::Primitive(b)) => {
            a == b || (a.is_octet() && b.is_octet())
        }
        (ElemType::String { .. }, ElemType::String { .. }) => true,
        (ElemType::WString { .. }, ElemType::WString { .. }) => true,
        (ElemType::Struct(_), ElemType::Struct(_)) => true,
        _ => false,
    }
}

/// Checks that every field of our type `oi` is in their type `ti` with a type our conversion
/// accepts, recursively; collects their fields that we lack.
fn check_compatible(
    ours: &Plan,
    oi: usize,
    theirs: &Plan,
    ti: usize,
    extra: &mut Vec<String>,
) -> Result<(), SchemaError> {
    let (os, ts) = (ours.struct_at(oi), theirs.struct_at(ti));
    for of in &os.fields {
        let Some(tf) = ts.fields.iter().find(|f| f.name == of.name) else {
            return Err(SchemaError::MissingField {
                type_name: ts.name.to_string(),
                field: of.name.to_string(),
                expected: ours.describe(of),
            });
        };
        let arity_ok = match (of.arity, tf.arity) {
            (Arity::Single, Arity::Single) => true,
            (Arity::Sequence { .. }, Arity::Sequence { .. } | Arity::Fixed(_)) => true,
            (Arity::Fixed(n), Arity::Fixed(m)) => n == m,
            _ => false,
        };
        if !arity_ok || !compatible_elem(of.elem, tf.elem) {
            return Err(SchemaError::FieldType {
                type_name: ts.name.to_string(),
                field: of.name.to_string(),
                expected: ours.describe(of),
                got: theirs.describe(tf),
            });
        }
        if let (ElemType::Struct(a), ElemType::Struct(b)) = (of.elem, tf.elem) {
            check_compatible(ours, a, theirs, b, extra)?;
        }
    }
    for tf in &ts.fields {
        if !os.fields.iter().any(|f| f.name == tf.name) {
            let name = format!("{}.{}", ts.name, tf.name);
            if !extra.contains(&name) {
                extra.push(name);
            }
        }
    }
    Ok(())
}

fn mismatch(type_name: &str, field: &str, expected: &str, got: &Value) -> DecodeError {
    DecodeError::FieldMismatch {
        type_name: type_name.to_string(),
        field: field.to_string(),
        expected: expected.to_string(),
        got: got.kind().to_string(),
    }
}

fn field<'a>(
    s: &'a StructValue,
    ty: &str,
    name: &str,
    expected: &str,
) -> Result<&'a Value, DecodeError> {
    s.get(name).ok_or_else(|| DecodeError::FieldMismatch {
        type_name: ty.to_string(),
        field: name.to_string(),
        expected: expected.to_string(),
        got: "nothing".to_string(),
    })
}

macro_rules! scalar_getter {
    ($fn_name:ident, $ty:ty, $variant:ident, $expected:literal) => {
        fn $fn_name(s: &StructValue, ty: &str, name: &str) -> Result<$ty, DecodeError> {
            match field(s, ty, name, $expected)? {
                Value::$variant(v) => Ok(*v),
                other => Err(mismatch(ty, name, $expected, other)),
            }
        }
    };
}

scalar_getter!(get_bool, bool, Bool, "bool");
scalar_getter!(get_u8, u8, U8, "uint8");
scalar_getter!(get_i32, i32, I32, "int32");
scalar_getter!(get_u32, u32, U32, "uint32");
scalar_getter!(get_f64, f64, F64, "float64");

fn get_string(s: &StructValue, ty: &str, name: &str) -> Result<String, DecodeError> {
    match field(s, ty, name, "string")? {
        Value::String(v) => Ok(v.clone()),
        other => Err(mismatch(ty, name, "string", other)),
    }
}

fn get_f64_seq(s: &StructValue, ty: &str, name: &str) -> Result<Vec<f64>, DecodeError> {
    match field(s, ty, name, "float64[]")? {
        Value::Array(items) => items
            .iter()
            .map(|v| v.as_f64().ok_or_else(|| mismatch(ty, name, "float64[]", v)))
            .collect(),
        other => Err(mismatch(ty, name, "float64[]", other)),
    }
}

fn get_msg<M: RosMessage>(s: &StructValue, ty: &str, name: &str) -> Result<M, DecodeError> {
    match field(s, ty, name, M::TYPE_NAME)? {
        Value::Struct(inner) => M::from_struct(inner).map_err(|e| e.in_field(name)),
        other => Err(mismatch(ty, name, M::TYPE_NAME, other)),
    }
}

fn get_msg_seq<M: RosMessage>(
    s: &StructValue,
    ty: &str,
    name: &str,
) -> Result<Vec<M>, DecodeError> {
    let expected = format!("{}[]", M::TYPE_NAME);
    match field(s, ty, name, &expected)? {
        Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Struct(inner) => {
                    M::from_struct(inner).map_err(|e| e.in_field(&format!("[{i}]")).in_field(name))
                }
                other => Err(mismatch(ty, name, &expected, other)),
            })
            .collect(),
        other => Err(mismatch(ty, name, &expected, other)),
    }
}

/// Reads a field on the fast path, putting its name on any error.
macro_rules! read {
    ($name:literal, $e:expr) => {
        $e.map_err(|e: DecodeError| e.in_field($name))?
    };
}

fn read_msg_seq<M: RosMessage>(r: &mut CdrReader<'_>) -> Result<Vec<M>, DecodeError> {
    let n = r.read_seq_len(M::plan().root().min_size, None)?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        out.push(M::read_fields(r).map_err(|e| e.in_field(&format!("[{i}]")))?);
    }
    Ok(out)
}

fn read_f64_seq(r: &mut CdrReader<'_>) -> Result<Vec<f64>, DecodeError> {
    let n = r.read_seq_len(8, None)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        out.push(r.read_f64()?);
    }
    Ok(out)
}

/// `builtin_interfaces/msg/Time`: ROS time as seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds, valid over all int32 values.
    pub sec: i32,
    /// Nanoseconds in [0, 1e9), added to `sec`.
    pub nanosec: u32,
}

impl Time {
    /// The time in nanoseconds: `sec·1e9 + nanosec` (DESIGN.md §4's `stamp_ns`).
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The time `ns` nanoseconds after the epoch (negative before it), `nanosec` in [0, 1e9).
    /// Saturates at the int32 range of `sec`.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Time {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec,
        }
    }
}

impl RosMessage for Time {
    const TYPE_NAME: &'static str = "builtin_interfaces/msg/Time";
    const MSG_TEXT: &'static str = TIME_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.write_i32(self.sec);
        w.write_u32(self.nanosec);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Time {
            sec: read!("sec", r.read_i32()),
            nanosec: read!("nanosec", r.read_u32()),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(Time {
            sec: get_i32(v, ty, "sec")?,
            nanosec: get_u32(v, ty, "nanosec")?,
        })
    }
}

/// `std_msgs/msg/Header`: a timestamp and a coordinate frame.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The coordinate frame the data is in.
    pub frame_id: String,
}

impl RosMessage for Header {
    const TYPE_NAME: &'static str = "std_msgs/msg/Header";
    const MSG_TEXT: &'static str = HEADER_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.stamp.write_fields(w);
        w.write_string(&self.frame_id);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Header {
            stamp: read!("stamp", Time::read_fields(r)),
            frame_id: read!("frame_id", r.read_string(None)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(Header {
            stamp: get_msg(v, ty, "stamp")?,
            frame_id: get_string(v, ty, "frame_id")?,
        })
    }
}

macro_rules! xyz_message {
    ($(#[$doc:meta])* $name:ident, $type_name:literal, $text:ident, $unit:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
        pub struct $name {
            #[doc = concat!("x component, ", $unit, ".")]
            pub x: f64,
            #[doc = concat!("y component, ", $unit, ".")]
            pub y: f64,
            #[doc = concat!("z component, ", $unit, ".")]
            pub z: f64,
        }

        impl $name {
            /// The components as an array `[x, y, z]`.
            pub fn to_array(self) -> [f64; 3] {
                [self.x, self.y, self.z]
            }

            /// From an array `[x, y, z]`.
            pub fn from_array([x, y, z]: [f64; 3]) -> Self {
                $name { x, y, z }
            }
        }

        impl RosMessage for $name {
            const TYPE_NAME: &'static str = $type_name;
            const MSG_TEXT: &'static str = $text;

            fn write_fields(&self, w: &mut CdrWriter) {
                w.write_f64(self.x);
                w.write_f64(self.y);
                w.write_f64(self.z);
            }

            fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
                Ok($name {
                    x: read!("x", r.read_f64()),
                    y: read!("y", r.read_f64()),
                    z: read!("z", r.read_f64()),
                })
            }

            fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
                let ty = Self::TYPE_NAME;
                Ok($name {
                    x: get_f64(v, ty, "x")?,
                    y: get_f64(v, ty, "y")?,
                    z: get_f64(v, ty, "z")?,
                })
            }
        }
    };
}

xyz_message!(
    /// `geometry_msgs/msg/Point`: a position in free space.
    Point,
    "geometry_msgs/msg/Point",
    POINT_MSG,
    "metres in graspbag's messages"
);
xyz_message!(
    /// `geometry_msgs/msg/Vector3`: a direction or free vector (rotated, never translated).
    Vector3,
    "geometry_msgs/msg/Vector3",
    VECTOR3_MSG,
    "in the units of the field that holds it"
);

/// `geometry_msgs/msg/Quaternion`: an orientation, `(x, y, z, w)` with `w` the scalar part.
/// The default is the identity (w = 1), as in ROS 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x of the vector part.
    pub x: f64,
    /// y of the vector part.
    pub y: f64,
    /// z of the vector part.
    pub z: f64,
    /// The scalar part.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl RosMessage for Quaternion {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Quaternion";
    const MSG_TEXT: &'static str = QUATERNION_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.write_f64(self.x);
        w.write_f64(self.y);
        w.write_f64(self.z);
        w.write_f64(self.w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Quaternion {
            x: read!("x", r.read_f64()),
            y: read!("y", r.read_f64()),
            z: read!("z", r.read_f64()),
            w: read!("w", r.read_f64()),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(Quaternion {
            x: get_f64(v, ty, "x")?,
            y: get_f64(v, ty, "y")?,
            z: get_f64(v, ty, "z")?,
            w: get_f64(v, ty, "w")?,
        })
    }
}

/// `geometry_msgs/msg/Pose`: a position and an orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// The frame's origin, metres.
    pub position: Point,
    /// The frame's orientation.
    pub orientation: Quaternion,
}

impl RosMessage for Pose {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Pose";
    const MSG_TEXT: &'static str = POSE_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.position.write_fields(w);
        self.orientation.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Pose {
            position: read!("position", Point::read_fields(r)),
            orientation: read!("orientation", Quaternion::read_fields(r)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(Pose {
            position: get_msg(v, ty, "position")?,
            orientation: get_msg(v, ty, "orientation")?,
        })
    }
}

/// `graspbag_msgs/msg/Contact`: one fingertip's tactile estimate, in the hand frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Contact {
    /// Which finger: [`Contact::FINGER_T`], [`Contact::FINGER_1`] or [`Contact::FINGER_2`].
    pub finger: u8,
    /// Whether the fingertip touches the object.
    pub in_contact: bool,
    /// The fingertip's position, metres, hand frame; in contact or not.
    pub position: Point,
    /// Unit outward surface normal at the contact, hand frame; zeros when not in contact.
    pub normal: Vector3,
    /// Normal force, newtons (the supervisor keeps it in [0.05, 0.1] while probing).
    pub normal_force: f64,
}

impl Contact {
    /// The thumb.
    pub const FINGER_T: u8 = 0;
    /// Finger 1.
    pub const FINGER_1: u8 = 1;
    /// Finger 2.
    pub const FINGER_2: u8 = 2;
}

impl RosMessage for Contact {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/Contact";
    const MSG_TEXT: &'static str = CONTACT_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.write_u8(self.finger);
        w.write_bool(self.in_contact);
        self.position.write_fields(w);
        self.normal.write_fields(w);
        w.write_f64(self.normal_force);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Contact {
            finger: read!("finger", r.read_u8()),
            in_contact: read!("in_contact", r.read_bool()),
            position: read!("position", Point::read_fields(r)),
            normal: read!("normal", Vector3::read_fields(r)),
            normal_force: read!("normal_force", r.read_f64()),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(Contact {
            finger: get_u8(v, ty, "finger")?,
            in_contact: get_bool(v, ty, "in_contact")?,
            position: get_msg(v, ty, "position")?,
            normal: get_msg(v, ty, "normal")?,
            normal_force: get_f64(v, ty, "normal_force")?,
        })
    }
}

/// `graspbag_msgs/msg/TactileProbe`: one probe, the supervisor's settled measurement
/// (topic `/tactile/probe`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TactileProbe {
    /// Stamp of the measurement; frame: the hand.
    pub header: Header,
    /// The trial, unique within a recording.
    pub trial_id: u32,
    /// 0-based index of the probe within the trial.
    pub probe_index: u32,
    /// One entry per finger of the hand.
    pub contacts: Vec<Contact>,
}

impl TactileProbe {
    /// The topic it is published on by default (DESIGN.md §2; every reader takes another).
    pub const DEFAULT_TOPIC: &str = "/tactile/probe";
}

impl RosMessage for TactileProbe {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/TactileProbe";
    const MSG_TEXT: &'static str = TACTILE_PROBE_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.write_u32(self.trial_id);
        w.write_u32(self.probe_index);
        w.write_seq_len(self.contacts.len());
        for c in &self.contacts {
            c.write_fields(w);
        }
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(TactileProbe {
            header: read!("header", Header::read_fields(r)),
            trial_id: read!("trial_id", r.read_u32()),
            probe_index: read!("probe_index", r.read_u32()),
            contacts: read!("contacts", read_msg_seq::<Contact>(r)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(TactileProbe {
            header: get_msg(v, ty, "header")?,
            trial_id: get_u32(v, ty, "trial_id")?,
            probe_index: get_u32(v, ty, "probe_index")?,
            contacts: get_msg_seq(v, ty, "contacts")?,
        })
    }
}

/// `graspbag_msgs/msg/ControllerEvent`: a controller activated or converged
/// (topic `/grasp/controller`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ControllerEvent {
    /// Stamp of the event.
    pub header: Header,
    /// The trial.
    pub trial_id: u32,
    /// ACTIVATED: the first probe under the controller; CONVERGED: the probe at which it
    /// converged.
    pub probe_index: u32,
    /// [`ControllerEvent::ACTIVATED`] or [`ControllerEvent::CONVERGED`].
    pub event: u8,
    /// The fingers enlisted, in the order T, 1, 2: `"T1"`, `"T2"`, `"12"` or `"T12"`.
    pub contact_set: String,
}

impl ControllerEvent {
    /// The controller starts at `probe_index`.
    pub const ACTIVATED: u8 = 0;
    /// The controller declared |ε̇| < δ at `probe_index`.
    pub const CONVERGED: u8 = 1;
    /// The topic it is published on by default (DESIGN.md §2; every reader takes another).
    pub const DEFAULT_TOPIC: &str = "/grasp/controller";
}

impl RosMessage for ControllerEvent {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/ControllerEvent";
    const MSG_TEXT: &'static str = CONTROLLER_EVENT_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.write_u32(self.trial_id);
        w.write_u32(self.probe_index);
        w.write_u8(self.event);
        w.write_string(&self.contact_set);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(ControllerEvent {
            header: read!("header", Header::read_fields(r)),
            trial_id: read!("trial_id", r.read_u32()),
            probe_index: read!("probe_index", r.read_u32()),
            event: read!("event", r.read_u8()),
            contact_set: read!("contact_set", r.read_string(None)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(ControllerEvent {
            header: get_msg(v, ty, "header")?,
            trial_id: get_u32(v, ty, "trial_id")?,
            probe_index: get_u32(v, ty, "probe_index")?,
            event: get_u8(v, ty, "event")?,
            contact_set: get_string(v, ty, "contact_set")?,
        })
    }
}

/// `graspbag_msgs/msg/ObjectDescription`: the object of a trial, when known.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectDescription {
    /// `"cylinder"`, `"cube"`, `"prism"`, `"mesh"`, or `""` when unknown.
    pub label: String,
    /// Metres. Cylinder `[radius, height]`; cube `[x, y, z]` edges; prism `[a, b, c, height]`.
    pub dimensions: Vec<f64>,
    /// The object frame in the hand frame (DESIGN.md §2 fixes each shape's frame).
    pub pose: Pose,
    /// For `"mesh"` only.
    pub mesh_uri: String,
}

impl RosMessage for ObjectDescription {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/ObjectDescription";
    const MSG_TEXT: &'static str = OBJECT_DESCRIPTION_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.write_string(&self.label);
        w.write_seq_len(self.dimensions.len());
        for d in &self.dimensions {
            w.write_f64(*d);
        }
        self.pose.write_fields(w);
        w.write_string(&self.mesh_uri);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(ObjectDescription {
            label: read!("label", r.read_string(None)),
            dimensions: read!("dimensions", read_f64_seq(r)),
            pose: read!("pose", Pose::read_fields(r)),
            mesh_uri: read!("mesh_uri", r.read_string(None)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(ObjectDescription {
            label: get_string(v, ty, "label")?,
            dimensions: get_f64_seq(v, ty, "dimensions")?,
            pose: get_msg(v, ty, "pose")?,
            mesh_uri: get_string(v, ty, "mesh_uri")?,
        })
    }
}

/// `graspbag_msgs/msg/TrialEvent`: a trial started or ended (topic `/grasp/trial`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialEvent {
    /// Stamp of the event.
    pub header: Header,
    /// The trial.
    pub trial_id: u32,
    /// [`TrialEvent::STARTED`] or [`TrialEvent::ENDED`].
    pub event: u8,
    /// At STARTED: the object (label `""` when unknown).
    pub object: ObjectDescription,
    /// At ENDED: μ0 of the final grasp; NaN when not computed, +inf when infinite.
    pub mu0: f64,
    /// At ENDED: max(0, 1 − μ0); NaN when not computed.
    pub score: f64,
    /// At ENDED: `"terminated"`, `"probe_limit"` or `"aborted"`.
    pub end_reason: String,
}

impl TrialEvent {
    /// The trial starts; `object` is set.
    pub const STARTED: u8 = 0;
    /// The trial ended; `mu0`, `score` and `end_reason` are set.
    pub const ENDED: u8 = 1;
    /// The topic it is published on by default (DESIGN.md §2; every reader takes another).
    pub const DEFAULT_TOPIC: &str = "/grasp/trial";
}

impl RosMessage for TrialEvent {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/TrialEvent";
    const MSG_TEXT: &'static str = TRIAL_EVENT_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.write_u32(self.trial_id);
        w.write_u8(self.event);
        self.object.write_fields(w);
        w.write_f64(self.mu0);
        w.write_f64(self.score);
        w.write_string(&self.end_reason);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(TrialEvent {
            header: read!("header", Header::read_fields(r)),
            trial_id: read!("trial_id", r.read_u32()),
            event: read!("event", r.read_u8()),
            object: read!("object", ObjectDescription::read_fields(r)),
            mu0: read!("mu0", r.read_f64()),
            score: read!("score", r.read_f64()),
            end_reason: read!("end_reason", r.read_string(None)),
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(TrialEvent {
            header: get_msg(v, ty, "header")?,
            trial_id: get_u32(v, ty, "trial_id")?,
            event: get_u8(v, ty, "event")?,
            object: get_msg(v, ty, "object")?,
            mu0: get_f64(v, ty, "mu0")?,
            score: get_f64(v, ty, "score")?,
            end_reason: get_string(v, ty, "end_reason")?,
        })
    }
}

#[cfg(test)]
mod tests;

//! The message types: `graspbag_msgs` (the robot's protocol) and the standard ROS 2 types they
//! use, each with its hand-written CDR codec.

use serde::{Deserialize, Serialize};

use super::RosMessage;
use super::definitions::*;
use super::fields::*;
use crate::cdr::{CdrReader, CdrWriter, DecodeError};
use crate::dynamic::StructValue;

/// `builtin_interfaces/msg/Time`: ROS time as seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds, valid over all int32 values.
    pub sec: i32,
    /// Nanoseconds in [0, 1e9), added to `sec`.
    pub nanosec: u32,
}

impl Time {
    /// The time in nanoseconds: `sec·1e9 + nanosec` (docs/design.md §4's `stamp_ns`).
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
    /// The topic it is published on by default (docs/design.md §2; every reader takes another).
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
    /// The topic it is published on by default (docs/design.md §2; every reader takes another).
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
    /// The object frame in the hand frame (docs/design.md §2 fixes each shape's frame).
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
    /// The topic it is published on by default (docs/design.md §2; every reader takes another).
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

/// `graspbag_msgs/msg/HandJoints`: a hand of kinematic chains as a probe measured it — its
/// joints, and which fingers' reach stopped their last move (topic `/hand/joints`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct HandJoints {
    /// Stamped 1 µs before the probe it goes with.
    pub header: Header,
    /// The trial.
    pub trial_id: u32,
    /// The probe measured with the hand in this configuration.
    pub probe_index: u32,
    /// The joints, finger T then 1 then 2, each palm first (as `sensor_msgs/JointState`).
    pub name: Vec<String>,
    /// Radians, as `name`.
    pub position: Vec<f64>,
    /// Per finger T, 1, 2: its last move (or its placement) stopped short, out of its reach.
    pub clamped: Vec<bool>,
}

impl HandJoints {
    /// The topic it is published on by default.
    pub const DEFAULT_TOPIC: &str = "/hand/joints";
}

impl RosMessage for HandJoints {
    const TYPE_NAME: &'static str = "graspbag_msgs/msg/HandJoints";
    const MSG_TEXT: &'static str = HAND_JOINTS_MSG;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.write_u32(self.trial_id);
        w.write_u32(self.probe_index);
        w.write_seq_len(self.name.len());
        for n in &self.name {
            w.write_string(n);
        }
        w.write_seq_len(self.position.len());
        for p in &self.position {
            w.write_f64(*p);
        }
        w.write_seq_len(self.clamped.len());
        for c in &self.clamped {
            w.write_bool(*c);
        }
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let header = read!("header", Header::read_fields(r));
        let trial_id = read!("trial_id", r.read_u32());
        let probe_index = read!("probe_index", r.read_u32());
        // A string is at least its 4-byte length and its terminator.
        let n = read!("name", r.read_seq_len(5, None));
        let mut name = Vec::with_capacity(n);
        for _ in 0..n {
            name.push(read!("name", r.read_string(None)));
        }
        let position = read!("position", read_f64_seq(r));
        let n = read!("clamped", r.read_seq_len(1, None));
        let mut clamped = Vec::with_capacity(n);
        for _ in 0..n {
            clamped.push(read!("clamped", r.read_bool()));
        }
        Ok(HandJoints {
            header,
            trial_id,
            probe_index,
            name,
            position,
            clamped,
        })
    }

    fn from_struct(v: &StructValue) -> Result<Self, DecodeError> {
        let ty = Self::TYPE_NAME;
        Ok(HandJoints {
            header: get_msg(v, ty, "header")?,
            trial_id: get_u32(v, ty, "trial_id")?,
            probe_index: get_u32(v, ty, "probe_index")?,
            name: get_seq(v, ty, "name", "string[]", |v| match v {
                crate::dynamic::Value::String(s) => Some(s.clone()),
                _ => None,
            })?,
            position: get_f64_seq(v, ty, "position")?,
            clamped: get_seq(v, ty, "clamped", "bool[]", |v| match v {
                crate::dynamic::Value::Bool(b) => Some(*b),
                _ => None,
            })?,
        })
    }
}

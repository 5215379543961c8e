//! The `graspbag_msgs` messages (docs/design.md §2) and the standard ROS 2 types they use, as Rust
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
//! otherwise it decodes with the schema's [`Plan`](crate::ros2msg::Plan) and takes our fields
//! from the dynamic value by name, ignoring fields we do not know
//! ([`TypedDecoder::has_extra_fields`] says so, for a warning per topic). A field we need that
//! is missing or has another type is a [`SchemaError`](crate::ros2msg::SchemaError) when the
//! decoder is built, naming the type and the field.
//!
//! The module's files: `definitions` (the `.msg` texts and the schema texts rosbag2 writes for
//! them), `decoder` ([`RosMessage`] and [`TypedDecoder`]), `types` (the message types and their
//! hand-written codecs) and `fields` (what those codecs share).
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

mod decoder;
mod definitions;
mod fields;
mod types;

pub use decoder::{RosMessage, TypedDecoder};
#[cfg(test)]
pub(crate) use definitions::RULE;
pub use definitions::{
    CONTACT_MSG, CONTROLLER_EVENT_MSG, HAND_JOINTS_MSG, HEADER_MSG, OBJECT_DESCRIPTION_MSG,
    POINT_MSG, POSE_MSG, QUATERNION_MSG, TACTILE_PROBE_MSG, TIME_MSG, TRIAL_EVENT_MSG, VECTOR3_MSG,
    schema_text, schema_text_of,
};
pub use types::{
    Contact, ControllerEvent, HandJoints, Header, ObjectDescription, Point, Pose, Quaternion,
    TactileProbe, Time, TrialEvent, Vector3,
};

#[cfg(test)]
mod tests;

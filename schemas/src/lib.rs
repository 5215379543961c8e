//! # schemas — the messages graspbag records and reads
//!
//! The `graspbag_msgs` ROS 2 message definitions (the `.msg` files in `schemas/msg/`), their Rust
//! types, the CDR codec, a decoder driven by any `ros2msg` schema text, and rosbag2-compatible
//! MCAP reading and writing (docs/design.md §2).
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md.
//!
//! - [`msgs`]: the message types, their schema texts as rosbag2 writes them, and
//!   [`msgs::TypedDecoder`] (a fast path when a recording's layout is ours, by field name
//!   otherwise); [`cdr`]: the plain-CDR codec, bounded against hostile lengths.
//! - [`ros2msg`]: any schema text parsed once into a [`ros2msg::Plan`] that decodes payloads to
//!   [`dynamic`] values, or straight to Arrow arrays ([`arrow`]); [`rihs01`]: its type hash.
//! - [`bag`]: the [`bag::Recorder`] (rosbag2 directory or bare .mcap, atomic) and the streaming
//!   [`bag::BagReader`] (split bags, damage reported and skipped); [`inspect`] summarises one.
//! - [`atomic`]: the atomic writers of outputs (a file, a directory written whole); [`input`]:
//!   bounded reading of text inputs, refusing special files by kind.
//! - [`dataset`]: the dataset contract — the Arrow schemas of the tables, manifest.json and a
//!   typed column reader (docs/design.md §4); [`topics`]: the default
//!   topic names.
//!
//! ```
//! use schemas::bag::{BagReader, Event, ReadOptions, RecordOptions, Recorder};
//! use schemas::msgs::{RosMessage, TactileProbe, TypedDecoder};
//! use schemas::topics::Topics;
//!
//! let dir = tempfile::tempdir().unwrap();
//! let session = dir.path().join("session");
//! let mut rec = Recorder::create_bag(&session, RecordOptions::default()).unwrap();
//! let channels = Topics::default().add_channels(&mut rec).unwrap();
//! let probe = TactileProbe { trial_id: 7, probe_index: 3, ..TactileProbe::default() };
//! rec.write(channels.probe, 1_000, 1_000, &probe.to_cdr()).unwrap();
//! rec.finish().unwrap();
//!
//! let decoder = TypedDecoder::<TactileProbe>::native();
//! let reader = BagReader::open(&session, ReadOptions::default().with_topics(["/tactile/probe"]));
//! for event in reader.unwrap() {
//!     let Event::Message(m) = event.unwrap() else { panic!("undamaged") };
//!     assert_eq!(decoder.decode(&m.data).unwrap(), probe);
//! }
//! ```
#![deny(missing_docs)]

pub mod arrow;
pub mod atomic;
pub mod bag;
pub mod cdr;
pub mod dataset;
pub mod dynamic;
pub mod error;
/// Bounded reading of input files (the `input` crate, re-exported).
pub use input;
pub mod inspect;
pub mod interop;
pub mod msgs;
pub mod rihs01;
pub mod ros2msg;
pub mod topics;

#[cfg(test)]
mod test_support;

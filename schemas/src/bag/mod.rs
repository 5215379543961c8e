//! rosbag2-compatible MCAP recordings: the [`Recorder`] that writes them and the [`BagReader`]
//! that streams them back (docs/design.md §2).
//!
//! A recording is a bare `.mcap` file or a rosbag2 directory (`metadata.yaml` plus one or more
//! `.mcap` files, in `relative_file_paths` order). The layer is byte-level: it moves CDR payloads
//! and `ros2msg` schema texts and knows nothing of their contents; the message layer
//! ([`crate`]'s CDR codec and schema parser) decodes them.
//!
//! # What is written
//! - MCAP header profile `ros2`, library [`LIBRARY`]; schema encoding `ros2msg` with the type's
//!   full name (`graspbag_msgs/msg/TactileProbe`) as schema name; message encoding `cdr`;
//!   zstd chunks; a summary section with chunk indexes, message indexes and statistics.
//! - Channel metadata `offered_qos_profiles` = [`DEFAULT_QOS_PROFILES`] unless set otherwise:
//!   the text rosbag2 (Humble/Iron) records for a reliable, volatile publisher — rosbag2 reads the
//!   offered profile from the ROS graph, which reports history as UNKNOWN (3) and depth 0
//!   whatever the publisher's keep-last depth; durations are "infinite".
//! - metadata.yaml version 8 ([`metadata_yaml`]) with the same QoS string, and each topic's
//!   `type_description_hash`: its type's true RIHS01 hash ([`crate::rihs01`]), or empty for a
//!   type that has none we can vouch for (rosbags refuses a wrong hash; an empty one it
//!   accepts).
//! - The `graspbag` MCAP Metadata record, through [`Recorder::set_metadata`].
//!
//! # Reading
//! [`BagReader`] yields [`Event`]s: the chosen topics' messages in log-time order across the
//! whole recording (all files of a split bag), and [`Problem`]s for recoverable damage. It reads
//! one chunk at a time with seek and read (no mmap, no whole-file buffers); with a summary it
//! plans from the chunk indexes and never decompresses a chunk whose message indexes show none
//! of the wanted channels; without one (a recording still being written, or cut short) it scans
//! the file once to plan, then reads as above. A chunk whose CRC or decompression fails is
//! reported with its file and byte offset and skipped; a truncated tail is reported and all
//! whole records before it are read. Every length is checked against the bytes left in the file
//! before anything is allocated, and chunk sizes are capped ([`ReadOptions::max_chunk_bytes`]).
//!
//! Decisions the contract left open:
//! - Problems found while opening (truncation, damaged chunks found by the planning scan, a bad
//!   summary) come first from the iterator; problems found while reading come as they happen,
//!   before the messages that follow them. All of them carry the damaged chunk's log-time range
//!   when it is known, so that ingest can drop the trials it overlaps.
//! - Messages with equal log times keep file order (file by file, chunk by chunk).
//! - Memory holds the chunks whose log-time ranges overlap the message being yielded: one or two
//!   for a recording written in log-time order (what rosbag2 and [`Recorder`] do); a file whose
//!   chunks all span the whole recording would be held whole.
//! - A file with a summary but messages outside chunks (unchunked MCAP) is read by scanning.
//! - The summary plans a file alone only when it is complete and agrees with itself: a
//!   Statistics record, a chunk index per chunk, the Channel and Schema records repeated, a
//!   metadata index per Metadata record, per-channel counts that add up and name the channels
//!   the chunk indexes name, and the time range the chunk indexes give. The MCAP spec makes
//!   every one of these optional, and some writers' statistics are off (libmcap's once left out
//!   a message at log time 0); any other file is scanned, which is slower but finds all of it,
//!   and is no problem (foxglove's conformance suite, `schemas/tests/conformance.rs`).
//! - Two things are refused with an error rather than reported as damage, since the file is
//!   whole and skipping would read it as empty: a chunk compression the reader lacks
//!   ([`Error::UnsupportedCompression`](crate::error::Error::UnsupportedCompression), at open
//!   when the chunk indexes or the scan find it), and a message of a `cdr` channel that is a
//!   zstd or LZ4 frame, i.e. a recording with per-message compression
//!   ([`Error::MessageCompressed`](crate::error::Error::MessageCompressed), when the message is
//!   read), as a rosbag2 directory whose metadata.yaml says `compression_mode: message` is.
//!
//! # Files
//! The reader is written by idea: `types` (the public types) and `problems` ([`Problem`]);
//! `reader` (opening a recording, a bare file or a directory of files); `plan` (what to read of
//! each file), planned from the summary by `summary` or by one walk over the records by `scan`;
//! `chunk` (decoding a chunk); `merge` (the plans of all files loaded as log time reaches them and
//! their messages handed out in order); `layout` (the record bytes the reader reads itself),
//! `file` (one open file) and `lengths` (records parsed with their lengths checked first).

mod chunk;
mod file;
mod layout;
mod lengths;
mod merge;
pub mod metadata_yaml;
mod plan;
mod problems;
mod reader;
mod scan;
mod summary;
mod types;
mod writer;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_foreign;

pub use problems::{Problem, ProblemKind};
pub use reader::{BagReader, RecordingFiles, recording_files};
pub use types::{BagInfo, BagMessage, ChannelInfo, Event, ReadOptions, ReadStats, TopicInfo};
pub use writer::{ChannelId, LIBRARY, RecordOptions, Recorder, RecordingSummary};

/// The MCAP header profile of ROS 2 recordings.
pub const PROFILE: &str = "ros2";
/// The schema encoding of ROS 2 `.msg` schema text.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 payloads.
pub const MESSAGE_ENCODING: &str = "cdr";
/// The name of graspbag's MCAP Metadata record (docs/design.md §2).
pub const GRASPBAG_METADATA: &str = "graspbag";

/// The `offered_qos_profiles` text rosbag2 Humble/Iron records for a reliable, volatile,
/// keep-last publisher: a one-element YAML list with numeric enums (history 3 = unknown, as the
/// ROS graph reports it, depth 0; reliability 1 = reliable; durability 2 = volatile; liveliness
/// 1 = automatic; infinite durations as 9223372036 s 854775807 ns).
pub const DEFAULT_QOS_PROFILES: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

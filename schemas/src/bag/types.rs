//! The reader's public types: what to read ([`ReadOptions`]), what a recording holds
//! ([`BagInfo`], [`TopicInfo`], [`ChannelInfo`]), what it yields ([`Event`], [`BagMessage`]) and
//! counters of its work ([`ReadStats`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::GRASPBAG_METADATA;
use super::Problem;
use super::metadata_yaml::BagMetadata;
use crate::error::Error;

/// What to read.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    /// Topics whose messages to yield; `None` for all. Chunks holding none of them are not
    /// decompressed when the file has a summary.
    pub topics: Option<BTreeSet<String>>,
    /// The largest chunk (compressed or decompressed) the reader accepts, in bytes; a larger one
    /// is reported as damage. 256 MiB by default.
    pub max_chunk_bytes: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            topics: None,
            max_chunk_bytes: 256 << 20,
        }
    }
}

impl ReadOptions {
    /// Reads only these topics.
    pub fn with_topics<I, S>(mut self, topics: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.topics = Some(topics.into_iter().map(Into::into).collect());
        self
    }

    /// Sets the chunk size cap.
    pub fn with_max_chunk_bytes(mut self, bytes: u64) -> Self {
        self.max_chunk_bytes = bytes;
        self
    }
}

/// A channel of one file of the recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic name.
    pub topic: String,
    /// ROS type, from the schema name (e.g. `graspbag_msgs/msg/TactileProbe`); empty when the
    /// channel has no schema.
    pub type_name: String,
    /// Schema encoding (`ros2msg` for ROS 2).
    pub schema_encoding: String,
    /// Schema text (the `.msg` text and its dependencies); empty when there is none or it is not
    /// UTF-8.
    pub schema_text: String,
    /// The schema's id in its file (0: none).
    pub schema_id: u16,
    /// The channel's id in its file.
    pub channel_id: u16,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Channel metadata (`offered_qos_profiles` for ROS 2).
    pub metadata: BTreeMap<String, String>,
    /// Index of the file in [`BagInfo::files`].
    pub file_index: usize,
}

/// One message as stored: raw payload bytes, not decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Its channel: topic, type, schema.
    pub channel: Arc<ChannelInfo>,
    /// When it was recorded, ns since the epoch.
    pub log_time: u64,
    /// When it was published, ns since the epoch.
    pub publish_time: u64,
    /// The recorder's sequence number.
    pub sequence: u32,
    /// The serialized message (for ROS 2: CDR with its 4-byte encapsulation header).
    pub data: Vec<u8>,
    /// The file it is in.
    pub file: Arc<Path>,
    /// Byte offset in `file` of the message record, or of the chunk record that holds it.
    pub offset: u64,
    /// For a message in a chunk: its record's offset in the chunk's decompressed records.
    pub offset_in_chunk: Option<u64>,
}

impl BagMessage {
    /// Topic name.
    pub fn topic(&self) -> &str {
        &self.channel.topic
    }
    /// ROS type name.
    pub fn type_name(&self) -> &str {
        &self.channel.type_name
    }
    /// Schema text.
    pub fn schema_text(&self) -> &str {
        &self.channel.schema_text
    }

    /// Wraps the message layer's decode error with where this message is (file, topic, offset,
    /// log time).
    pub fn decode_error(&self, source: crate::cdr::DecodeError) -> Error {
        Error::Decode {
            path: self.file.to_path_buf(),
            topic: self.channel.topic.clone(),
            offset: self.offset,
            offset_in_chunk: self.offset_in_chunk,
            log_time: self.log_time,
            source: Box::new(source),
        }
    }
}

impl ChannelInfo {
    /// Wraps a schema parser error with this channel's topic and type, in `file`
    /// ([`BagInfo::files`]`[self.file_index]`).
    pub fn schema_error(&self, file: &Path, source: crate::ros2msg::SchemaError) -> Error {
        Error::Schema {
            path: file.to_path_buf(),
            topic: self.topic.clone(),
            type_name: self.type_name.clone(),
            source: Box::new(source),
        }
    }
}

/// What the reader yields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A message of a chosen topic.
    Message(BagMessage),
    /// Recoverable damage; reading goes on.
    Problem(Problem),
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// ROS type name.
    pub type_name: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Messages, from the summary statistics when present, else counted.
    pub message_count: u64,
    /// The channel's `offered_qos_profiles` metadata (empty when absent).
    pub offered_qos_profiles: String,
}

/// What a recording holds, known after [`BagReader::open`](super::BagReader::open) without reading any message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagInfo {
    /// The recording as given.
    pub path: PathBuf,
    /// Its .mcap files, in order.
    pub files: Vec<PathBuf>,
    /// Topics, sorted by name (one entry per topic and type).
    pub topics: Vec<TopicInfo>,
    /// All messages.
    pub message_count: u64,
    /// First log time, ns.
    pub start_time: Option<u64>,
    /// Last log time, ns.
    pub end_time: Option<u64>,
    /// MCAP Metadata records by name (the last record of a name wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Damage found while opening. Files with a summary are not read through at open, so a
    /// chunk with a bad CRC there shows only while reading (read all topics to find all).
    pub problems: Vec<Problem>,
    /// The parsed metadata.yaml of a rosbag2 directory.
    pub bag_metadata: Option<BagMetadata>,
}

impl BagInfo {
    /// The `graspbag` Metadata record: keys `hand`, `controller`, `noise`, `simulator`, each a
    /// JSON object as a string.
    pub fn graspbag_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.get(GRASPBAG_METADATA)
    }

    /// Last minus first log time, ns (0 without messages).
    pub fn duration_ns(&self) -> u64 {
        match (self.start_time, self.end_time) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => 0,
        }
    }
}

/// Counters of the reader's work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Chunks decompressed by the planning scan of files without a summary.
    pub chunks_scanned: u64,
    /// Chunks decompressed while reading.
    pub chunks_decompressed: u64,
    /// Chunks skipped without decompression because they hold no wanted channel.
    pub chunks_skipped: u64,
    /// Bytes read from files while reading (planning excluded).
    pub bytes_read: u64,
}

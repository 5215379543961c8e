//! The crate's error type.
//!
//! Every variant carries where the fault is: the file, and where it makes sense the byte offset,
//! the topic, and what was expected against what was found. Recoverable damage inside a recording
//! (a truncated tail, a chunk whose CRC or decompression fails) is not an error: the reader reports
//! it as a [`crate::bag::Problem`] and reads on.

use std::path::PathBuf;

/// Everything that can go wrong in `schemas`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An I/O operation on `path` failed.
    #[error("{path}", path = .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The recording (file or directory) is not there.
    #[error("{path}: no such file or directory", path = .path.display())]
    NotFound {
        /// What was asked for.
        path: PathBuf,
    },

    /// The file does not start with the MCAP magic bytes.
    #[error(
        "{path}: not an MCAP file: bad magic at byte {offset} (expected 89 4d 43 41 50 30 0d 0a, got {got})",
        path = .path.display(),
        got = hex(.got)
    )]
    BadMagic {
        /// The file.
        path: PathBuf,
        /// Where the magic was expected.
        offset: u64,
        /// The bytes found there (at most 8).
        got: Vec<u8>,
    },

    /// A directory that is not a rosbag2 bag: it has no `metadata.yaml`.
    #[error("{path}: not a rosbag2 directory (no metadata.yaml)", path = .path.display())]
    NotABag {
        /// The directory.
        path: PathBuf,
    },

    /// `metadata.yaml` does not parse, or lacks a field the reader needs.
    #[error("{path}: {what}", path = .path.display())]
    Metadata {
        /// The metadata.yaml file.
        path: PathBuf,
        /// What is wrong (a YAML syntax error with its line and column, a missing or mistyped
        /// field with its key).
        what: String,
    },

    /// `metadata.yaml` names bag files that are not there.
    #[error(
        "{path}: names files that are missing: {missing}",
        path = .path.display(),
        missing = .missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    MissingBagFiles {
        /// The metadata.yaml file.
        path: PathBuf,
        /// The files it names that do not exist.
        missing: Vec<PathBuf>,
    },

    /// `metadata.yaml` describes a bag this reader cannot read (another storage plugin, or
    /// whole-file / per-message compression).
    #[error("{path}: unsupported {field}: expected {expected}, got {got:?}", path = .path.display())]
    Unsupported {
        /// The metadata.yaml file.
        path: PathBuf,
        /// The field (`storage_identifier`, `compression_mode`, …).
        field: &'static str,
        /// What this reader supports.
        expected: &'static str,
        /// What the file says.
        got: String,
    },

    /// A chunk is compressed with a codec this reader does not have. The file is not damaged;
    /// the reader refuses it rather than skip its chunks.
    #[error(
        "{path}: at byte {offset}: chunk compression {compression:?} is not one this reader \
         has (it reads \"\" (none), \"zstd\" and \"lz4\"); the file is not damaged",
        path = .path.display()
    )]
    UnsupportedCompression {
        /// The file.
        path: PathBuf,
        /// The byte offset of the chunk (or of the chunk index that names it).
        offset: u64,
        /// The chunk's compression string.
        compression: String,
    },

    /// A message of a `cdr` channel is a compressed frame ([`crate::cdr::compression_of`]),
    /// not CDR: the recording was written with per-message compression (rosbag2 and rosbags
    /// compression mode `message`), which this reader refuses, as it refuses a rosbag2
    /// directory whose metadata.yaml says so.
    #[error(
        "{path}: at byte {offset}: topic {topic}: the message is a {compression} frame, not \
         CDR: the recording is message-compressed (compression mode `message`), which graspbag \
         does not read; convert it without message compression",
        path = .path.display()
    )]
    MessageCompressed {
        /// The file.
        path: PathBuf,
        /// Byte offset of the message record, or of the chunk holding it.
        offset: u64,
        /// The message's topic.
        topic: String,
        /// `"zstd"` or `"lz4"`.
        compression: &'static str,
    },

    /// The MCAP library refused an operation on `path` at byte `offset`.
    #[error("{path}: at byte {offset}", path = .path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The byte offset of the record concerned (the write position for the writer).
        offset: u64,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },

    /// The recording destination exists already; recorders never overwrite.
    #[error("{path}: exists already; not overwriting", path = .path.display())]
    DestinationExists {
        /// The destination.
        path: PathBuf,
    },

    /// A topic was added twice with different types or schema texts.
    #[error(
        "{path}: topic {topic} added twice: expected type {expected}, got {got}",
        path = .path.display()
    )]
    ConflictingTopic {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The type (and schema) it was first added with.
        expected: String,
        /// The type it was then added with.
        got: String,
    },

    /// A write named a channel this recorder did not hand out.
    #[error("{path}: unknown channel id {channel}", path = .path.display())]
    UnknownChannel {
        /// The recording.
        path: PathBuf,
        /// The channel id given.
        channel: u16,
    },

    /// A message payload did not decode (the message layer's error, with where the message is).
    #[error(
        "{path}: topic {topic}: message at byte {offset}{in_chunk} (log time {log_time} ns)",
        path = .path.display(),
        in_chunk = .offset_in_chunk.map(|o| format!(" (record {o} of its chunk)")).unwrap_or_default()
    )]
    Decode {
        /// The file.
        path: PathBuf,
        /// The message's topic.
        topic: String,
        /// Byte offset of the message record, or of the chunk holding it.
        offset: u64,
        /// Offset of the record in its chunk's decompressed records.
        offset_in_chunk: Option<u64>,
        /// The message's log time.
        log_time: u64,
        /// What the decoder found (its offsets count from the payload's first byte).
        #[source]
        source: Box<crate::cdr::DecodeError>,
    },

    /// A channel's schema text did not parse, or lacks a field that is needed.
    #[error(
        "{path}: topic {topic}: schema of {type_name}",
        path = .path.display()
    )]
    Schema {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The schema's type name.
        type_name: String,
        /// What the schema parser found.
        #[source]
        source: Box<crate::ros2msg::SchemaError>,
    },

    /// A dataset whose manifest and tables disagree, or of another layout (docs/design.md §4):
    /// `path` is the file (or directory) at fault, `what` says what disagrees.
    #[error("{path}: {what}", path = .path.display())]
    Dataset {
        /// The manifest, a table's directory or part, or the dataset directory.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },

    /// A dataset's manifest.json is not the JSON of docs/design.md §4.
    #[error("{path}: {source}", path = .path.display())]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What the JSON parser said.
        #[source]
        source: serde_json::Error,
    },

    /// A dataset table is not readable Parquet.
    #[error("{path}: {source}", path = .path.display())]
    Parquet {
        /// The table.
        path: PathBuf,
        /// The parquet error.
        #[source]
        source: parquet::errors::ParquetError,
    },

    /// A record batch of a dataset table did not decode.
    #[error("{path}: {source}", path = .path.display())]
    TableBatch {
        /// The table.
        path: PathBuf,
        /// The arrow error.
        #[source]
        source: arrow_schema::ArrowError,
    },

    /// A column of a dataset table is missing or has another type than docs/design.md §4's.
    #[error("{path}: column {column}: {what}", path = .path.display())]
    Column {
        /// The table.
        path: PathBuf,
        /// The column.
        column: &'static str,
        /// What is wrong.
        what: String,
    },

    /// A dataset table's schema is not docs/design.md §4's (up to what
    /// [`crate::dataset::check_schema`] accepts): the first column that differs.
    #[error("{path}: column {column}: {what}", path = .path.display())]
    TableSchema {
        /// The table.
        path: PathBuf,
        /// The column (a dotted path for a field inside it).
        column: String,
        /// What differs.
        what: String,
    },

    /// A value of a dataset table is unusable (a null in a non-null column, an unknown name…).
    #[error("{path}: row {row}, column {column}: {what}", path = .path.display())]
    Value {
        /// The table.
        path: PathBuf,
        /// The 0-based row in the file.
        row: u64,
        /// The column.
        column: &'static str,
        /// What is wrong.
        what: String,
    },

    /// A topic the caller named (other than the protocol's default) is not in the recording.
    #[error(
        "{path}: no topic {topic:?}; the recording has: {}",
        if found.is_empty() { "no topics".to_string() } else { found.join(", ") },
        path = .path.display()
    )]
    NoSuchTopic {
        /// The recording.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics it has, with their types.
        found: Vec<String>,
    },

    /// An earlier operation on this recorder failed; it stays failed and writes nothing more.
    #[error("{path}: the recorder failed earlier and accepts no more writes", path = .path.display())]
    RecorderFailed {
        /// The recording.
        path: PathBuf,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        let path = path.into();
        if source.kind() == std::io::ErrorKind::NotFound {
            Error::NotFound { path }
        } else {
            Error::Io { path, source }
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    if bytes.is_empty() {
        return "nothing (the file is shorter)".to_string();
    }
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

//! The crate's error type: every variant says where (file, topic, trial).

use std::path::{Path, PathBuf};

/// Everything that can make an ingest fail. The previous dataset is left intact whatever fails.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An I/O operation on `path` failed. (Display names the path; the cause is the source,
    /// which `{:#}` prints after it.)
    #[error("{path}", path = .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The recording could not be opened or read; the reader's error names the file and the
    /// byte offset.
    #[error(transparent)]
    Read {
        /// The reader's error.
        #[from]
        source: schemas::error::Error,
    },

    /// The recording carries none of the topics ingest reads.
    #[error(
        "{path}: none of the topics {probe} (graspbag_msgs/msg/TactileProbe), {controller} \
         (graspbag_msgs/msg/ControllerEvent), {trial} (graspbag_msgs/msg/TrialEvent) is in the \
         recording (it has: {found}); see --topic-probe, --topic-controller, --topic-trial",
        path = .path.display(),
        found = if .found.is_empty() { "no topics".to_string() } else { .found.join(", ") }
    )]
    NoTopics {
        /// The recording.
        path: PathBuf,
        /// The probe topic looked for.
        probe: String,
        /// The controller topic looked for.
        controller: String,
        /// The trial topic looked for.
        trial: String,
        /// The topics the recording has.
        found: Vec<String>,
    },

    /// A topic's schema cannot give what ingest needs: a missing field, or a field of another
    /// type (`expected` / `got`).
    #[error(
        "{path}: topic {topic} (type {type_name}): field {field}: {problem}",
        path = .path.display()
    )]
    Schema {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The schema's type name.
        type_name: String,
        /// The field (dotted path inside the message).
        field: String,
        /// What is wrong with it (missing; expected X, got Y).
        problem: String,
    },

    /// A message on a wanted topic does not decode.
    #[error(
        "{path}: topic {topic} (type {type_name}): message at log time {log_time} ns: {problem}",
        path = .path.display()
    )]
    Decode {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The schema's type name.
        type_name: String,
        /// The message's log time.
        log_time: u64,
        /// What the decoder said.
        problem: String,
    },

    /// The same (trial_id, probe_index) is logged twice with different contents.
    #[error(
        "{path}: trial {trial_id}: probe {probe_index} is logged twice with different contents \
         (trial ids must be unique within a recording)",
        path = .path.display()
    )]
    ProbeTwice {
        /// The recording.
        path: PathBuf,
        /// The trial.
        trial_id: u32,
        /// The probe.
        probe_index: u32,
    },

    /// A trial id is started (or ended) twice.
    #[error(
        "{path}: trial {trial_id}: two {event} events (trial ids must be unique within a recording)",
        path = .path.display()
    )]
    TrialTwice {
        /// The recording.
        path: PathBuf,
        /// The trial.
        trial_id: u32,
        /// "STARTED" or "ENDED".
        event: &'static str,
    },

    /// Two different recordings have the same session name (or one path, the dataset's
    /// source, changed since it was ingested: the message says so).
    #[error("{}", session_conflict(session, first, second))]
    SessionConflict {
        /// The session name.
        session: String,
        /// One source (from the manifest or this call).
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },

    /// `--strict`: the recording is damaged.
    #[error("{path}: damaged recording (--strict): {what}", path = .path.display())]
    Damaged {
        /// The recording.
        path: PathBuf,
        /// What the reader reported.
        what: String,
    },

    /// Not one message of the protocol topics decoded: there is nothing to ingest (an empty
    /// session, every chunk damaged, every payload undecodable).
    #[error("{path}: no message of {} decoded{}", topics.join(", "), first_problem.as_ref().map(|p| format!(" (first problem: {p})")).unwrap_or_default(), path = .path.display())]
    NothingDecoded {
        /// The recording.
        path: PathBuf,
        /// The topics read.
        topics: Vec<String>,
        /// The first thing the reader had to say, if anything.
        first_problem: Option<String>,
    },

    /// `export`: the recording is damaged (export reads whole recordings only).
    #[error("{path}: damaged recording: {what} (export reads whole recordings only)", path = .path.display())]
    ExportDamaged {
        /// The recording.
        path: PathBuf,
        /// What the reader reported.
        what: String,
    },

    /// The recording has no such topic: `export`'s topic, or a topic ingest was told to read
    /// (other than the protocol's default) that the recording lacks.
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

    /// `export`: the topic is declared but carries no message.
    #[error("{path}: topic {topic:?} has no message", path = .path.display())]
    NoMessages {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
    },

    /// `export`: a message does not decode by its channel's schema.
    #[error("{path}: at byte {offset}: topic {topic} message at log time {log_time} does not decode: {what}", path = .path.display())]
    Undecodable {
        /// The file it is in.
        path: PathBuf,
        /// Byte offset of its record (or of its chunk).
        offset: u64,
        /// The topic.
        topic: String,
        /// Its log time (ns).
        log_time: u64,
        /// What the decoder said.
        what: String,
    },

    /// Parquet failed on `path`.
    #[error("{path}: Parquet", path = .path.display())]
    Parquet {
        /// The table file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: parquet::errors::ParquetError,
    },

    /// Arrow failed building or reading a table.
    #[error("{path}: Arrow", path = .path.display())]
    Arrow {
        /// The table file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: arrow_schema::ArrowError,
    },

    /// Another ingest holds the dataset's lock.
    #[error(
        "another ingest is writing {dir} (it holds {dir}/.lock); try again when it has finished",
        dir = .dir.display()
    )]
    Locked {
        /// The dataset directory.
        dir: PathBuf,
    },

    /// A path given as a recording is not one, and is refused before it is read.
    #[error("{path}: {what}", path = .path.display())]
    NotARecording {
        /// The path.
        path: PathBuf,
        /// Why.
        what: String,
    },

    /// A recording shares some, but not all, of its files with a recording the dataset (or
    /// this ingest) has already.
    #[error(
        "{path}: its file {file} is already in the dataset as part of session {session:?}          ({other}); a recording's files can be added once, whole",
        path = .path.display(), other = .other.display()
    )]
    FilesOverlap {
        /// The recording being added.
        path: PathBuf,
        /// The sha256 of the shared file.
        file: String,
        /// The session that has it.
        session: String,
        /// That session's recording.
        other: PathBuf,
    },

    /// The spill of a recording read whole (an unnamed temporary file in the dataset directory
    /// `dir`) could not be written or read back; the cause is the source.
    #[error("{path}: reading it whole: its spill file in {dir}", path = .path.display(), dir = .dir.display())]
    Spill {
        /// The recording.
        path: PathBuf,
        /// The directory of the spill file.
        dir: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    #[cfg(test)]
    /// The crash test's hook stopped the ingest after its first
    /// temporary file, as a crash would.
    #[error("{path}: ingest aborted after writing this temporary file", path = .path.display())]
    AbortedForTest {
        /// The temporary file left behind.
        path: PathBuf,
    },
}

/// [`Error::SessionConflict`]'s message: "A and B are different recordings…", or, when A and
/// B are one path, that its content changed since it was ingested.
fn session_conflict(session: &str, first: &Path, second: &Path) -> String {
    if first == second {
        format!(
            "{}: its content differs from the recording of that path already in the dataset \
             (session {session:?}; its sha256 changed since it was ingested): a changed \
             recording is a new one; ingest it under another name or into a new dataset",
            first.display()
        )
    } else {
        format!(
            "{} and {} are different recordings with the same session name {session:?}",
            first.display(),
            second.display()
        )
    }
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

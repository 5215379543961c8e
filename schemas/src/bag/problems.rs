//! Recoverable damage: a [`Problem`] names the file, the byte offset and the [`ProblemKind`].

use std::fmt;
use std::path::{Path, PathBuf};

/// What kind of damage.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ProblemKind {
    /// The file ends inside a record: the record at the offset needs `needed` bytes after its
    /// 9-byte opcode and length, and only `available` are left. Nothing after it is read.
    Truncated {
        /// Bytes the record claims.
        needed: u64,
        /// Bytes left in the file.
        available: u64,
    },
    /// The file ends at the offset, after whole records, without a footer: the recording was
    /// not finished.
    NoFooter,
    /// The file's data section (up to and including its DataEnd record, at the offset) is
    /// whole, but what follows — the summary, the footer — is cut or missing: every message is
    /// there (a warning, not damage).
    SummaryCut,
    /// A chunk's CRC does not match its records.
    ChunkCrc {
        /// The CRC stored in the chunk.
        expected: u32,
        /// The CRC of its decompressed records.
        got: u32,
    },
    /// A chunk could not be decompressed or its records did not parse.
    BadChunk {
        /// What failed.
        detail: String,
    },
    /// A chunk larger than [`ReadOptions::max_chunk_bytes`](super::ReadOptions::max_chunk_bytes).
    ChunkTooLarge {
        /// The chunk's (compressed or decompressed) size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// A record outside chunks that does not parse or is too large.
    BadRecord {
        /// Its opcode.
        opcode: u8,
        /// What is wrong.
        detail: String,
    },
    /// The summary section could not be used; the file was scanned instead.
    BadSummary {
        /// What is wrong.
        detail: String,
    },
    /// A chunk or metadata index points outside the file or at the wrong record.
    BadIndex {
        /// What is wrong.
        detail: String,
    },
    /// Messages name a channel the file never defines.
    UnknownChannel {
        /// The channel id.
        channel_id: u16,
    },
}

/// Recoverable damage found in a recording: where, and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The file.
    pub file: PathBuf,
    /// Byte offset of the damaged record (or of the end of the readable data).
    pub offset: u64,
    /// The log-time range the damage may cover, when known: a damaged chunk's message times, or
    /// for a truncation, from the last whole message's time to `u64::MAX`.
    pub time_range: Option<(u64, u64)>,
    /// What is wrong.
    pub kind: ProblemKind,
}

impl Problem {
    /// The problem as text for a message that names the recording at `recording` already
    /// (ingest's warnings, `F: …`): the file is left out when it is the recording itself (a
    /// bare `.mcap`), named by its file name when it is one of the recording's files (a rosbag2
    /// directory's), and by its path otherwise. [`Display`](fmt::Display) always names it.
    ///
    /// ```
    /// use std::path::{Path, PathBuf};
    /// use schemas::bag::{Problem, ProblemKind};
    /// let p = Problem {
    ///     file: PathBuf::from("bag/bag_0.mcap"),
    ///     offset: 9,
    ///     time_range: None,
    ///     kind: ProblemKind::NoFooter,
    /// };
    /// assert!(p.to_string().starts_with("bag/bag_0.mcap: at byte 9: file ends"));
    /// assert!(p.within(Path::new("bag")).to_string().starts_with("bag_0.mcap: at byte 9: "));
    /// assert!(p.within(Path::new("bag/bag_0.mcap")).to_string().starts_with("at byte 9: "));
    /// ```
    pub fn within<'a>(&'a self, recording: &'a Path) -> impl fmt::Display + 'a {
        ProblemWithin {
            problem: self,
            recording,
        }
    }

    /// "at byte N: what (log times …)".
    fn write_where_and_what(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at byte {}: ", self.offset)?;
        match &self.kind {
            ProblemKind::Truncated { needed, available } => write!(
                f,
                "truncated: record needs {needed} bytes, only {available} left in the file"
            ),
            ProblemKind::NoFooter => write!(f, "file ends without a footer (unfinished recording)"),
            ProblemKind::SummaryCut => write!(
                f,
                "the summary and footer after the data section are cut or missing (every message \
                 is whole; scanned the file)"
            ),
            ProblemKind::ChunkCrc { expected, got } => {
                write!(
                    f,
                    "chunk CRC mismatch: expected {expected:08x}, got {got:08x}"
                )
            }
            ProblemKind::BadChunk { detail } => write!(f, "damaged chunk: {detail}"),
            ProblemKind::ChunkTooLarge { size, limit } => {
                write!(f, "chunk of {size} bytes exceeds the {limit}-byte limit")
            }
            ProblemKind::BadRecord { opcode, detail } => {
                write!(f, "bad record (opcode {opcode:#04x}): {detail}")
            }
            ProblemKind::BadSummary { detail } => {
                write!(f, "summary unusable ({detail}); scanned the file instead")
            }
            ProblemKind::BadIndex { detail } => write!(f, "bad index: {detail}"),
            ProblemKind::UnknownChannel { channel_id } => {
                write!(f, "messages on undefined channel {channel_id}")
            }
        }?;
        if let Some((a, b)) = self.time_range {
            if b == u64::MAX {
                write!(f, " (log times from {a} on)")?;
            } else {
                write!(f, " (log times {a}..={b})")?;
            }
        }
        Ok(())
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.file.display())?;
        self.write_where_and_what(f)
    }
}

/// [`Problem::within`].
struct ProblemWithin<'a> {
    problem: &'a Problem,
    recording: &'a Path,
}

impl fmt::Display for ProblemWithin<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = &self.problem.file;
        if file != self.recording {
            match file.file_name() {
                Some(name) if file.parent() == Some(self.recording) => {
                    write!(f, "{}: ", Path::new(name).display())?
                }
                _ => write!(f, "{}: ", file.display())?,
            }
        }
        self.problem.write_where_and_what(f)
    }
}

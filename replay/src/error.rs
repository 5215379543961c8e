//! The crate's errors: every variant says where (file, trial, expression).

use std::path::PathBuf;

/// What can make a replay fail before it has a summary. A trial that cannot be re-probed is not
/// an error: it is counted not evaluable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading a recording or a dataset's manifest failed; ingest's error names the file.
    #[error(transparent)]
    Read {
        /// Ingest's error (boxed: it is large).
        source: Box<ingest::Error>,
    },

    /// A dataset's manifest could not be read; the error names the file.
    #[error(transparent)]
    Dataset(#[from] schemas::error::Error),

    /// A source a dataset's manifest lists is not where the manifest says.
    #[error(
        "{dataset}: the manifest lists the recording {path}, which is not there (the manifest's \
         paths are relative to the dataset directory); replay reads a dataset's recordings, not \
         its tables",
        dataset = .dataset.display()
    )]
    MissingSource {
        /// The dataset directory.
        dataset: PathBuf,
        /// The path as the manifest has it.
        path: String,
    },

    /// A source of a dataset is not the recording the dataset was made from.
    #[error(
        "{dataset}: the recording {path} has sha256 {got}, the manifest says {expected}: it changed \
         since it was ingested",
        dataset = .dataset.display(),
        path = .path.display()
    )]
    SourceChanged {
        /// The dataset directory.
        dataset: PathBuf,
        /// The recording as found.
        path: PathBuf,
        /// The manifest's sha256.
        expected: String,
        /// The recording's sha256 now.
        got: String,
    },

    /// Two recordings share some, but not all, of their files.
    #[error(
        "{second} shares some of its files with {first}, but not all: give each recording once, \
         whole",
        first = .first.display(),
        second = .second.display()
    )]
    RecordingsOverlap {
        /// The recording met first.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },

    /// Two different recordings have one session name (the per-trial rows are keyed by it).
    #[error(
        "two recordings have the session name {session:?}: {first} and {second}",
        first = .first.display(),
        second = .second.display()
    )]
    SessionConflict {
        /// The session name.
        session: String,
        /// The first recording.
        first: PathBuf,
        /// The second.
        second: PathBuf,
    },

    /// An I/O operation on `path` failed.
    #[error("{path}", path = .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },

    /// Writing the per-trial Parquet rows failed.
    #[error("{path}: writing the per-trial rows", path = .path.display())]
    Parquet {
        /// The output file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: parquet::errors::ParquetError,
    },

    /// Building the per-trial Arrow batch failed.
    #[error("{path}: building the per-trial rows", path = .path.display())]
    Arrow {
        /// The output file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: arrow_schema::ArrowError,
    },
}

impl From<ingest::Error> for Error {
    fn from(source: ingest::Error) -> Error {
        Error::Read {
            source: Box::new(source),
        }
    }
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// A `--require` expression that cannot be checked: bad input (exit 2), not a failed check.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequireError {
    /// The expression is not `PATH OP NUMBER`.
    #[error(
        "--require {expr:?}: {reason} (expected PATH OP NUMBER, OP one of >= > <= < ==, e.g. frac_above_0.8>=0.85)",
        expr = grasp::show::echo(.expr)
    )]
    Syntax {
        /// The expression as given.
        expr: String,
        /// What is wrong.
        reason: String,
    },
    /// PATH names nothing in the summary.
    #[error(
        "--require {expr:?}: {path:?} is not in the summary (known: {known})",
        expr = grasp::show::echo(.expr),
        path = grasp::show::echo(.path)
    )]
    UnknownPath {
        /// The expression as given.
        expr: String,
        /// The path.
        path: String,
        /// The paths that exist where resolution stopped.
        known: String,
    },
    /// PATH names an object or a list, not a figure.
    #[error(
        "--require {expr:?}: {path} is not a number but {what}",
        expr = grasp::show::echo(.expr),
        path = grasp::show::echo(.path),
        what = grasp::show::echo(.what)
    )]
    NotAFigure {
        /// The expression as given.
        expr: String,
        /// The resolved path.
        path: String,
        /// What it is.
        what: String,
    },
}

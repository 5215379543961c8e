//! What `ingest` reads and how strict it is.

use schemas::topics::Topics;

/// Options of [`crate::ingest`] and [`crate::read_recording`]: the three topics
/// (`--topic-probe`, `--topic-controller`, `--topic-trial`) and `--strict`.
///
/// ```
/// use schemas::topics::Topics;
/// let topics = Topics { probe: "/hand/probe".into(), ..Topics::default() };
/// let opts = ingest::IngestOptions::default().with_topics(topics).with_strict(true);
/// assert_eq!(opts.topics.probe, "/hand/probe");
/// assert_eq!(opts.topics.trial, "/grasp/trial");
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct IngestOptions {
    /// The topics of the recording protocol (recorded in the manifest with each source).
    pub topics: Topics,
    /// Damage (a truncated tail, a damaged chunk, a message that does not decode) is an error
    /// instead of a warning with the touched trials dropped.
    pub strict: bool,
}

impl IngestOptions {
    /// Reads these topics.
    pub fn with_topics(mut self, topics: Topics) -> Self {
        self.topics = topics;
        self
    }

    /// Makes damage an error.
    pub fn with_strict(mut self, strict: bool) -> Self {
        self.strict = strict;
        self
    }
}

/// Where a recording's reading and Parquet encoding run (docs/decisions.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pipeline {
    /// On the thread that assembles the recording: every core has a recording already.
    Inline,
    /// On threads of their own beside it (fewer recordings than threads): the reading,
    /// hashing and decoding of its messages a few batches ahead ([`crate::ahead::Ahead`]), the
    /// probes part's encoding a batch behind ([`crate::table::TableWriter`]).
    Apart,
}

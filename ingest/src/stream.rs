//! One recording read, assembled and written as it streams: each trial's rows go to the parts
//! (or, for [`crate::TrialReader`], its trial to the next batch) when it has ended and every
//! trial of a lower id has, so memory holds the trials in progress and the repeat check of
//! theirs, not the recording (issue 14).
//!
//! The rows are those of assembling the whole recording ([`crate::assemble::assemble`]), byte
//! for byte: where streaming could give others, [`stream`] answers `None` and the caller reads
//! the recording whole. That is the case for damage (a trial is dropped for damage anywhere in
//! its span, which may be reported later), a message that does not decode (damage too), an
//! event of a trial already written (a late one, or a repeat of one of its messages, since its
//! payloads are no longer remembered), a trial id below one written (the rows are in trial-id
//! order), and a conflict (so that a recording broken twice gets the error the whole read gives).

use std::path::Path;

use crate::ahead::Ahead;
use crate::assemble::{Assembled, Streamed, Streaming};
use crate::dataset::PartWriters;
use crate::error::Error;
use crate::events::{Event, EventBody, TrialKind};
use crate::options::IngestOptions;
use crate::options::Pipeline;
use crate::source::{self, Decoded, Messages, Seen};

/// Where a recording's rows go as they are assembled: a new source's three parts (ingest), or
/// its trials handed out in batches ([`crate::TrialReader`]).
pub(crate) trait RowSink {
    /// Whether the rows come with each trial's log ([`crate::assemble::assemble`]'s
    /// `keep_logs`).
    fn keep_logs(&self) -> bool;
    /// Takes the rows of `rows` (of `session`), leaving them empty; their warnings stay.
    fn take(&mut self, session: &str, rows: &mut Assembled) -> Result<(), Error>;
}

impl RowSink for PartWriters {
    fn keep_logs(&self) -> bool {
        false
    }
    fn take(&mut self, session: &str, rows: &mut Assembled) -> Result<(), Error> {
        self.append(session, rows)
    }
}

/// A recording streamed into its sink (a new source's parts, not yet staged).
pub(crate) struct Written<S> {
    /// The sink, every row handed to it.
    pub parts: S,
    /// What reading and assembly had to say, in the order of a whole read.
    pub warnings: Vec<String>,
    /// The `graspbag` Metadata record as a JSON object.
    pub metadata: Option<serde_json::Value>,
}

/// Streams the recording at `path` into new parts of the dataset `dir`; `None` where the
/// recording must be read whole instead (module docs). Errors are those of reading it whole.
pub(crate) fn stream(
    path: &Path,
    options: &IngestOptions,
    dir: &Path,
    pipeline: Pipeline,
) -> Result<Option<Written<PartWriters>>, Error> {
    let messages = Messages::open(path, options)?;
    stream_into(
        messages,
        path,
        options,
        || PartWriters::new(dir, pipeline),
        pipeline,
    )
}

/// Streams the recording at `path`, opened as `messages`, into the sink that `sink` makes;
/// `None` where the recording must be read whole instead (module docs), the sink then holding
/// rows that a whole read would not give. Errors are those of reading it whole.
pub(crate) fn stream_into<S: RowSink>(
    messages: Messages,
    path: &Path,
    options: &IngestOptions,
    sink: impl FnOnce() -> Result<S, Error>,
    pipeline: Pipeline,
) -> Result<Option<Written<S>>, Error> {
    let metadata = messages.metadata_record().map(source::metadata_json);
    let session = source::session_name(path);
    let mut parts = sink()?;
    let mut seen = Seen::default();
    let mut streaming = Streaming::new(parts.keep_logs());
    let mut rows = Assembled::default();
    let mut warnings = Vec::new();
    let items: Box<dyn Iterator<Item = Result<Decoded, Error>>> = match pipeline {
        Pipeline::Inline => Box::new(messages.into_decoded()),
        // Without a thread to read on, the recording is read where it is assembled.
        Pipeline::Apart => match Ahead::new(messages.into_decoded()) {
            Ok(ahead) => Box::new(ahead),
            Err(items) => Box::new(items),
        },
    };
    for item in items {
        let (hash, log_time, body) = match item? {
            Decoded::Message {
                hash,
                log_time,
                body,
            } => (hash, log_time, body),
            Decoded::Damage(_) => return Ok(None),
            Decoded::Warning(w) => {
                warnings.push(w);
                continue;
            }
        };
        if !seen.insert(hash) {
            continue;
        }
        let Ok(body) = body else {
            return Ok(None);
        };
        let ended = matches!(&body, EventBody::Trial(t) if t.kind == Ok(TrialKind::Ended));
        match streaming.push(Event { log_time, body }, hash) {
            Ok(Streamed::More) => {}
            Ok(Streamed::Whole) | Err(_) => return Ok(None),
        }
        if ended {
            for hash in streaming.ready(crate::measured_mu0, &mut rows) {
                seen.remove(hash);
            }
            parts.take(&session, &mut rows)?;
        }
    }
    if streaming.events() == 0 {
        let first = warnings.first();
        return Err(source::nothing_decoded(
            path,
            &source::wanted(options),
            first,
        ));
    }
    streaming.finish(crate::measured_mu0, &mut rows);
    parts.take(&session, &mut rows)?;
    warnings.append(&mut rows.warnings);
    Ok(Some(Written {
        parts,
        warnings,
        metadata,
    }))
}

//! One recording read, assembled and written as it streams: each trial's rows go to the parts
//! when it has ended (and every trial of a lower id has), so ingest holds the trials in progress
//! and the repeat check of theirs, not the recording (issue 14).
//!
//! The rows are those of assembling the whole recording ([`crate::assemble::assemble`]), byte
//! for byte: where streaming could give others, [`stream`] answers `None` and the caller reads
//! the recording whole. That is the case for damage (a trial is dropped for damage anywhere in
//! its span, which may be reported later), a message that does not decode (damage too), an
//! event of a trial already written (a late one, or a repeat of one of its messages, since its
//! payloads are no longer remembered), a trial id below one written (the rows are in trial-id
//! order), and a conflict (so that a recording broken twice gets the error the whole read gives).

use std::path::Path;

use crate::assemble::{Assembled, Streamed, Streaming};
use crate::dataset::PartWriters;
use crate::error::Error;
use crate::events::{Event, EventBody, TrialKind};
use crate::options::IngestOptions;
use crate::source::{self, Item, Messages, Seen, payload_hash};

/// A recording streamed into its three parts, not yet staged.
pub(crate) struct Written {
    /// The parts, open.
    pub parts: PartWriters,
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
) -> Result<Option<Written>, Error> {
    let mut messages = Messages::open(path, options)?;
    let metadata = messages.metadata_record().map(source::metadata_json);
    let session = source::session_name(path);
    let mut parts = PartWriters::new(dir)?;
    let mut seen = Seen::default();
    let mut streaming = Streaming::default();
    let mut rows = Assembled::default();
    let mut warnings = Vec::new();
    while let Some(item) = messages.next_item()? {
        let m = match item {
            Item::Message(m) => m,
            Item::Damage(_) => return Ok(None),
            Item::Warning(w) => {
                warnings.push(w);
                continue;
            }
        };
        let hash = payload_hash(m.topic, &m.data);
        if !seen.insert(hash) {
            continue;
        }
        let Ok(body) = m.decode(path) else {
            return Ok(None);
        };
        let ended = matches!(&body, EventBody::Trial(t) if t.kind == Ok(TrialKind::Ended));
        let event = Event {
            log_time: m.log_time,
            body,
        };
        match streaming.push(event, hash) {
            Ok(Streamed::More) => {}
            Ok(Streamed::Whole) | Err(_) => return Ok(None),
        }
        if ended {
            for hash in streaming.ready(crate::measured_mu0, &mut rows) {
                seen.remove(hash);
            }
            parts.append(&session, &mut rows)?;
        }
    }
    if streaming.events() == 0 {
        return Err(messages.nothing_decoded(warnings.first()));
    }
    streaming.finish(crate::measured_mu0, &mut rows);
    parts.append(&session, &mut rows)?;
    warnings.append(&mut rows.warnings);
    Ok(Some(Written {
        parts,
        warnings,
        metadata,
    }))
}

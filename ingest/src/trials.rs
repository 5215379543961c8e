//! A recording's trials read back with their logs, as the tables would hold them (the same
//! readback, the same trials dropped for damage), for replay and re-probing.
//!
//! [`TrialReader`] hands them out in batches as the recording streams, so that memory holds a
//! batch of trials, not the recording (issue 14): it goes the way ingest goes (`stream.rs`,
//! `whole.rs`). Where streaming could give other trials than a whole read, it says so
//! ([`Delivery::Restart`]) and the recording is read again whole, spilled to an unnamed file in
//! the system's temporary directory and merged back one trial at a time; a recording whose
//! channels of one topic have different schemas is read whole in memory. Whatever the way, the
//! trials that stand and the warnings are those of [`read_recording`], which collects them.

use std::path::{Path, PathBuf};

use grasp::log::LoggedTrial;

use crate::assemble::{self, Assembled};
use crate::dataset::Faults;
use crate::error::Error;
use crate::options::{IngestOptions, Pipeline};
use crate::source::{self, Messages};
use crate::stream::{self, RowSink};
use crate::whole;

/// One recorded trial as read back: its log and what its trial row says.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedTrial {
    /// The log: object (`None` when unknown), every recorded probe's contacts, the timeline of
    /// its controllers and how it ended ([`grasp::log`]).
    pub log: LoggedTrial,
    /// The object's label as recorded ("" when unknown or when the trial has no STARTED).
    pub label: String,
    /// The ENDED event's end_reason as recorded; `None` without ENDED.
    pub end_reason: Option<String>,
    /// The score of the final grasp: logged, or measured from its contacts when ENDED carries
    /// no μ0 (`mu0_source`); NaN when unknown.
    pub score: f64,
    /// "logged" or "measured"; `None` without ENDED.
    pub mu0_source: Option<&'static str>,
}

/// One recording read into its trials, as the tables would hold them (the same readback, the
/// same trials dropped for damage), with their logs.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The recording (a rosbag2 directory or a bare .mcap file).
    pub path: PathBuf,
    /// Its session name.
    pub session: String,
    /// Its `graspbag` Metadata record as a JSON object (each key's JSON text parsed).
    pub metadata: Option<serde_json::Value>,
    /// The trials, by trial id.
    pub trials: Vec<RecordedTrial>,
    /// What reading and assembly had to say (damage, dropped trials and events).
    pub warnings: Vec<String>,
    /// Whether damage was found (some trials may be missing).
    pub partial: bool,
}

/// Reads one recording (a rosbag2 directory or a bare .mcap file) into its trials and their
/// logs, on the topics of `options` (`strict` is not consulted: damage is reported in
/// `warnings` and `partial`). Memory holds the trials; [`TrialReader`] hands them out in
/// batches instead.
pub fn read_recording(path: &Path, options: &IngestOptions) -> Result<Recording, Error> {
    let reader = TrialReader::open(path, options)?;
    let metadata = reader.metadata().cloned();
    let (trials, read) = reader.read_all()?;
    Ok(Recording {
        path: path.to_owned(),
        session: source::session_name(path),
        metadata,
        trials,
        warnings: read.warnings,
        partial: read.partial,
    })
}

/// What [`TrialReader::read`] hands out, in order.
#[derive(Debug)]
pub enum Delivery {
    /// The next trials, in trial-id order.
    Trials(Vec<RecordedTrial>),
    /// The trials handed out so far do not stand: the recording is read again whole, and its
    /// trials are handed out again from the first (streaming met damage, or an event it cannot
    /// place as a whole read would).
    Restart,
}

/// What reading a recording had to say, once its trials are all handed out.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadOutcome {
    /// What reading and assembly had to say (damage, dropped trials and events), in the order
    /// of [`read_recording`].
    pub warnings: Vec<String>,
    /// Whether damage was found (some trials may be missing).
    pub partial: bool,
}

/// The trials handed out in one [`Delivery::Trials`] (the last may hold fewer): a few
/// megabytes of logs, and enough to keep every core of a walk over them busy.
pub const TRIAL_BATCH: usize = 512;

/// A recording opened for its trials, handed out a batch at a time (module docs).
pub struct TrialReader {
    path: PathBuf,
    options: IngestOptions,
    messages: Messages,
    metadata: Option<serde_json::Value>,
}

impl TrialReader {
    /// Opens the recording at `path` (a rosbag2 directory or a bare .mcap file) on the topics
    /// of `options` and checks them; its metadata record is read, its messages not yet.
    pub fn open(path: &Path, options: &IngestOptions) -> Result<TrialReader, Error> {
        let options = IngestOptions {
            strict: false,
            ..options.clone()
        };
        let messages = Messages::open(path, &options)?;
        let metadata = messages.metadata_record().map(source::metadata_json);
        Ok(TrialReader {
            path: path.to_owned(),
            options,
            messages,
            metadata,
        })
    }

    /// The recording's `graspbag` Metadata record as a JSON object (each key's JSON text
    /// parsed).
    pub fn metadata(&self) -> Option<&serde_json::Value> {
        self.metadata.as_ref()
    }

    /// Reads the trials, handing them to `deliver` in trial-id order, [`TRIAL_BATCH`] at a
    /// time, as the recording streams. After a [`Delivery::Restart`] they are handed out again
    /// from the first. Errors are those of [`read_recording`].
    pub fn read(self, deliver: &mut dyn FnMut(Delivery)) -> Result<ReadOutcome, Error> {
        self.read_with(&Faults::default(), deliver)
    }

    /// Reads every trial into memory ([`TrialReader::read`], collected).
    pub fn read_all(self) -> Result<(Vec<RecordedTrial>, ReadOutcome), Error> {
        let mut trials = Vec::new();
        let read = self.read(&mut |delivery| match delivery {
            Delivery::Trials(mut batch) => trials.append(&mut batch),
            Delivery::Restart => trials.clear(),
        })?;
        Ok((trials, read))
    }

    /// [`TrialReader::read`], the way `faults` forces (the tests').
    pub(crate) fn read_with(
        self,
        faults: &Faults,
        deliver: &mut dyn FnMut(Delivery),
    ) -> Result<ReadOutcome, Error> {
        let TrialReader {
            path,
            options,
            messages,
            ..
        } = self;
        if faults.may_stream() {
            let streamed = stream::stream_into(
                messages,
                &path,
                &options,
                || Ok(Batches::new(&mut *deliver)),
                Pipeline::Inline,
            )?;
            match streamed {
                Some(mut written) => {
                    written.parts.flush();
                    return Ok(ReadOutcome {
                        warnings: written.warnings,
                        partial: false,
                    });
                }
                None => deliver(Delivery::Restart),
            }
        }
        if let Some(run_bytes) = faults.spill_runs() {
            let spill_dir = std::env::temp_dir();
            let read = whole::read_whole_into(
                &path,
                &options,
                &spill_dir,
                || Ok(Batches::new(&mut *deliver)),
                run_bytes,
            )?;
            if let Some(mut read) = read {
                read.parts.flush();
                return Ok(ReadOutcome {
                    warnings: read.warnings,
                    partial: read.partial,
                });
            }
        }
        // A recording whose channels of one topic differ in schema: read whole in memory.
        let rec = source::read(&path, &options)?;
        let partial = !rec.damage.is_empty();
        let mut assembled = assemble::assemble(rec.events, &rec.damage, crate::measured_mu0, true)
            .map_err(|c| crate::conflict_error(&path, c))?;
        let mut warnings = rec.warnings;
        warnings.append(&mut assembled.warnings);
        let mut batches = Batches::new(deliver);
        batches.take("", &mut assembled)?;
        batches.flush();
        Ok(ReadOutcome { warnings, partial })
    }
}

/// The sink that hands a recording's trials out in batches.
struct Batches<'a> {
    batch: Vec<RecordedTrial>,
    deliver: &'a mut dyn FnMut(Delivery),
}

impl<'a> Batches<'a> {
    fn new(deliver: &'a mut dyn FnMut(Delivery)) -> Batches<'a> {
        Batches {
            batch: Vec::new(),
            deliver,
        }
    }

    /// Hands out the trials held.
    fn flush(&mut self) {
        if !self.batch.is_empty() {
            (self.deliver)(Delivery::Trials(std::mem::take(&mut self.batch)));
        }
    }
}

impl RowSink for Batches<'_> {
    fn keep_logs(&self) -> bool {
        true
    }

    fn take(&mut self, _session: &str, rows: &mut Assembled) -> Result<(), Error> {
        rows.probes.clear();
        rows.segments.clear();
        let trials = rows.trials.drain(..).zip(rows.logs.drain(..));
        self.batch.extend(trials.map(|(row, log)| RecordedTrial {
            label: row.object.map(|o| o.label).unwrap_or_default(),
            log,
            end_reason: row.end_reason,
            score: row.score,
            mu0_source: row.mu0_source,
        }));
        if self.batch.len() >= TRIAL_BATCH {
            self.flush();
        }
        Ok(())
    }
}

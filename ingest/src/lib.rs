//! # ingest — recordings to Parquet observation tables
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! Turns rosbag2/MCAP grasp recordings into the probes, segments and trials tables of
//! docs/design.md §4, plus manifest.json, in one dataset directory. Every probe row carries ε of the
//! active controller's enlisted contacts and ε̇ within its segment, recomputed from the recorded
//! contacts (§3); segments are the stretches of one controller, from its ACTIVATED probe to its
//! CONVERGED probe (or the probe before the next ACTIVATED, or the trial's last probe); each
//! trial carries its object, how it ended and μ0 of its final grasp — logged, or measured from
//! the final grasp's contacts when the log carries none.
//!
//! ```no_run
//! use std::path::PathBuf;
//! let report = ingest::ingest(
//!     &[PathBuf::from("native-s1-0000")],
//!     "dataset".as_ref(),
//!     &ingest::IngestOptions::default(),
//! )?;
//! println!("{} probe rows added", report.rows_added.probes);
//! # Ok::<(), ingest::Error>(())
//! ```
//!
//! How it goes: every recording is hashed (its identity is its sha256, §4) and, unless the
//! manifest holds it already, read and assembled, recordings in parallel (rayon; a recording the
//! manifest does not list by path is read while it is hashed); then the three
//! tables are rewritten — old rows streamed from the old tables, new rows appended, sorted by
//! session — into temporary files that replace the old ones only when all are complete
//! (`dataset.rs`). Nothing is written when every source is in the manifest already. The tables,
//! the manifest and their column reader are the dataset contract of [`schemas::dataset`]; the
//! segments, observations and choices of each trial are the one readback of [`grasp::log`].
//!
//! Decisions the contract left open are written where the code makes them (and gathered in
//! docs/decisions.md): `assemble.rs` (the corner cases of events), `source.rs` (what counts as
//! damage), `dataset.rs` (the commit).
//! The recorded `ℓ` is not consulted: ε uses the hand's characteristic length of §3,
//! [`grasp::epsilon::ELL`]. The new rows of one call are held in memory (they are the §2 topics
//! only: a few hundred bytes per probe), and so are the payloads of the §2 topics for dropping
//! repeats; old rows are streamed. `--strict` turns damage (a truncated or unfinished tail, a
//! damaged chunk, a §2 message that does not decode) into an error; other warnings (a dropped
//! event, extra schema fields) stay warnings.
//!
//! Throughput: `cargo bench -p ingest --bench ingest`; the figures are in docs/results.md.

#![deny(missing_docs)]

mod assemble;
mod dataset;
mod error;
mod events;
mod export;
mod options;
mod source;
mod table;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use grasp::log::LoggedTrial;
use rayon::prelude::*;

pub use crate::error::Error;
pub use crate::export::{ExportReport, export_topic};
pub use crate::options::IngestOptions;
pub use crate::source::{Identity, identify, session_name};
pub use schemas::dataset::{Manifest, RowCounts, SourceEntry};

use crate::assemble::{Assembled, Conflict};

/// What one ingest did.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestReport {
    /// The dataset directory.
    pub out: PathBuf,
    /// Rows added to each table by this call.
    pub rows_added: RowCounts,
    /// Rows in each table now.
    pub row_counts: RowCounts,
    /// The sources added, as their manifest entries (warnings and `partial` included).
    pub added: Vec<SourceEntry>,
    /// Sources skipped because the dataset holds them already (same sha256), as given.
    pub skipped: Vec<PathBuf>,
}

impl IngestReport {
    /// Every warning of the added sources, each prefixed with its source's path.
    pub fn warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.added
            .iter()
            .flat_map(|s| s.warnings.iter().map(move |w| format!("{}: {w}", s.path)))
    }
}

// What crosses rayon's threads is Send.
const _: fn() = || {
    fn is_send<T: Send>() {}
    is_send::<IngestReport>();
    is_send::<Error>();
    is_send::<IngestOptions>();
    is_send::<Assembled>();
    is_send::<Identity>();
};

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
/// `warnings` and `partial`).
pub fn read_recording(path: &Path, options: &IngestOptions) -> Result<Recording, Error> {
    let rec = source::read(path, options)?;
    let partial = !rec.damage.is_empty();
    let assembled = assemble::assemble(rec.events, &rec.damage, measured_mu0, true)
        .map_err(|c| conflict_error(path, c))?;
    let mut warnings = rec.warnings;
    warnings.extend(assembled.warnings);
    let trials = assembled
        .trials
        .into_iter()
        .zip(assembled.logs)
        .map(|(row, log)| RecordedTrial {
            label: row.object.map(|o| o.label).unwrap_or_default(),
            log,
            end_reason: row.end_reason,
            score: row.score,
            mu0_source: row.mu0_source,
        })
        .collect();
    Ok(Recording {
        path: path.to_owned(),
        session: source::session_name(path),
        metadata: rec.metadata,
        trials,
        warnings,
        partial,
    })
}

/// μ0 of a final grasp through [`grasp::mu0::mu0`].
fn measured_mu0(points: &[grasp::contact::ContactPoint]) -> Result<Option<f64>, String> {
    grasp::mu0::mu0(points).map_err(|e| e.to_string())
}

fn conflict_error(path: &Path, c: Conflict) -> Error {
    let path = path.to_owned();
    match c {
        Conflict::Probe {
            trial_id,
            probe_index,
        } => Error::ProbeTwice {
            path,
            trial_id,
            probe_index,
        },
        Conflict::Started { trial_id } => Error::TrialTwice {
            path,
            trial_id,
            event: "STARTED",
        },
        Conflict::Ended { trial_id } => Error::TrialTwice {
            path,
            trial_id,
            event: "ENDED",
        },
    }
}

/// Reads and assembles one recording into its rows and manifest entry.
fn ingest_one(
    id: &Identity,
    read: Option<Result<source::Recording, Error>>,
    options: &IngestOptions,
) -> Result<(SourceEntry, Assembled), Error> {
    let rec = match read {
        Some(read) => read?,
        None => source::read(&id.path, options)?,
    };
    if let Some(d) = rec.damage.first().filter(|_| options.strict) {
        return Err(Error::Damaged {
            path: id.path.clone(),
            what: d.what.clone(),
        });
    }
    let partial = !rec.damage.is_empty();
    let mut rows = assemble::assemble(rec.events, &rec.damage, measured_mu0, false)
        .map_err(|c| conflict_error(&id.path, c))?;
    let mut warnings = rec.warnings;
    warnings.append(&mut rows.warnings);
    let entry = SourceEntry {
        path: id.path.to_string_lossy().into_owned(),
        session: id.session.clone(),
        size: id.size,
        sha256: id.sha256.clone(),
        topics: options.topics.clone(),
        partial,
        warnings,
        metadata: rec.metadata,
    };
    Ok((entry, rows))
}

/// The first error in input order, else all values.
fn first_error<T>(results: Vec<Result<T, Error>>) -> Result<Vec<T>, Error> {
    results.into_iter().collect()
}

/// Ingests `recordings` (bare .mcap files or rosbag2 directories) into the dataset directory
/// `out` (created if absent), per docs/design.md §4.
///
/// A recording whose sha256 the manifest holds already is skipped; the others are added, and
/// the tables are rewritten with the old rows and the new, sorted. Errors name the file and,
/// where it applies, the topic, type, field or trial; on any error the previous dataset is left
/// as it was. The output does not depend on the number of threads.
pub fn ingest(
    recordings: &[PathBuf],
    out: &Path,
    options: &IngestOptions,
) -> Result<IngestReport, Error> {
    ingest_with(recordings, out, options, false)
}

/// [`ingest`], stopping after the first temporary file as a crash would when
/// `abort_after_temp` (the crash test's hook).
fn ingest_with(
    recordings: &[PathBuf],
    out: &Path,
    options: &IngestOptions,
    abort_after_temp: bool,
) -> Result<IngestReport, Error> {
    let old = dataset::read_manifest(out)?;
    let had_tables = old.is_some();
    let mut manifest = old.unwrap_or_default();

    // Hash every recording. One that the manifest does not list by path is most likely new:
    // read it while it is hashed (two passes over the file at once instead of one after the
    // other); the read is thrown away if its sha256 shows it known after all.
    let listed: HashMap<&str, u64> = manifest
        .sources
        .iter()
        .map(|s| (s.path.as_str(), s.size))
        .collect();
    let identified = first_error(
        recordings
            .par_iter()
            .map(|p| {
                let known = listed
                    .get(p.to_string_lossy().as_ref())
                    .is_some_and(|&size| {
                        std::fs::metadata(p).is_ok_and(|m| m.is_dir() || m.len() == size)
                    });
                if known {
                    source::identify(p).map(|id| (id, None))
                } else {
                    let (id, read) =
                        rayon::join(|| source::identify(p), || source::read(p, options));
                    id.map(|id| (id, Some(read)))
                }
            })
            .collect(),
    )?;

    // Decide what is new: by sha256; two different sources with one session are an error.
    let mut by_sha: HashMap<String, PathBuf> = manifest
        .sources
        .iter()
        .map(|s| (s.sha256.clone(), PathBuf::from(&s.path)))
        .collect();
    let mut by_session: HashMap<String, (String, PathBuf)> = manifest
        .sources
        .iter()
        .map(|s| {
            (
                s.session.clone(),
                (s.sha256.clone(), PathBuf::from(&s.path)),
            )
        })
        .collect();
    let mut new_ids = Vec::new();
    let mut skipped = Vec::new();
    for (id, read) in identified {
        if by_sha.contains_key(&id.sha256) {
            skipped.push(id.path.clone());
            continue;
        }
        if let Some((_, first)) = by_session
            .get(&id.session)
            .filter(|(sha, _)| *sha != id.sha256)
        {
            return Err(Error::SessionConflict {
                session: id.session.clone(),
                first: first.clone(),
                second: id.path.clone(),
            });
        }
        by_sha.insert(id.sha256.clone(), id.path.clone());
        by_session.insert(id.session.clone(), (id.sha256.clone(), id.path.clone()));
        new_ids.push((id, read));
    }

    let before = manifest.row_counts;
    if new_ids.is_empty() {
        return Ok(IngestReport {
            out: out.to_owned(),
            rows_added: RowCounts::default(),
            row_counts: before,
            added: Vec::new(),
            skipped,
        });
    }

    let results = first_error(
        new_ids
            .into_par_iter()
            .map(|(id, read)| ingest_one(&id, read, options))
            .collect(),
    )?;

    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    dataset::remove_stale_temporaries(out)?;
    let mut added = Vec::new();
    let mut rows = Vec::new();
    for (entry, assembled) in results {
        rows.push((entry.session.clone(), assembled));
        added.push(entry);
    }
    manifest.sources.extend(added.iter().cloned());
    let sessions = dataset::sorted_sessions(&rows);
    let row_counts =
        dataset::write_dataset(out, had_tables, &sessions, manifest, abort_after_temp)?;
    Ok(IngestReport {
        out: out.to_owned(),
        rows_added: RowCounts {
            probes: row_counts.probes.saturating_sub(before.probes),
            segments: row_counts.segments.saturating_sub(before.segments),
            trials: row_counts.trials.saturating_sub(before.trials),
        },
        row_counts,
        added,
        skipped,
    })
}

/// The recordings the integration tests write, for the crash test below.
#[cfg(test)]
#[path = "../tests/support/mod.rs"]
#[allow(dead_code, missing_docs)]
mod test_support;

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    use crate::test_support as support;

    /// Every file of `dir`, hidden ones included, with its bytes.
    fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                let name = e.file_name().to_string_lossy().into_owned();
                (name, std::fs::read(e.path()).unwrap())
            })
            .collect()
    }

    fn bag(path: &Path, trials: std::ops::Range<u32>) {
        let mut r = support::Rec::new(path);
        for id in trials {
            r.trial(id, 6, (id % 2 == 0).then_some(3), 0.25);
        }
        r.finish();
    }

    #[test]
    fn an_interrupted_ingest_leaves_the_previous_dataset_intact() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a.mcap");
        let b = tmp.path().join("b.mcap");
        bag(&a, 0..2);
        bag(&b, 0..3);
        let out = tmp.path().join("ds");
        let options = IngestOptions::default();
        ingest(std::slice::from_ref(&a), &out, &options).unwrap();
        let before = files(&out);
        let err = ingest_with(std::slice::from_ref(&b), &out, &options, true).unwrap_err();
        assert!(matches!(err, Error::AbortedForTest { .. }), "{err}");
        let after = files(&out);
        // The tables and the manifest are untouched; only the temporary file is new.
        for (name, bytes) in &before {
            assert_eq!(after.get(name), Some(bytes), "{name}");
        }
        assert_eq!(after.len(), before.len() + 1);
        // The next ingest cleans up and adds b.
        let report = ingest(std::slice::from_ref(&b), &out, &options).unwrap();
        assert_eq!(report.rows_added.trials, 3);
        assert_eq!(files(&out).len(), 4);
        assert_eq!(report.row_counts.trials, 5);
    }
}

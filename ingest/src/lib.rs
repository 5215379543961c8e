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
//! How it goes: the dataset is locked (a second ingest of it fails at once), what an
//! interrupted ingest left is undone, and the dataset is checked (its manifest against its
//! tables). Every recording is hashed (its identity is its sha256, and that of each of its files,
//! §4) and, unless the dataset holds it already, read, assembled and written as one new part of
//! each table, under a hidden name — recordings in parallel (rayon), each one streamed
//! (`stream.rs`): a trial's rows are written when it has ended, so memory holds the trials in
//! progress, not the recording. Where streaming could give other rows than assembling the whole
//! recording (damage, a late or out-of-order event, a conflict), the recording is read again
//! whole, spilled to disk in runs sorted by trial and merged back one trial at a time
//! (`whole.rs`). Nothing is renamed until every recording is read; then the parts
//! are renamed into place and manifest.json is replaced in one rename, the dataset's commit
//! point (`dataset.rs`). Old parts are never rewritten. Nothing is written when every source is
//! in the manifest already. The tables, the manifest and their reader are the dataset contract
//! of [`schemas::dataset`]; the segments, observations and choices of each trial are the one
//! readback of [`grasp::log`].
//!
//! Decisions the contract left open are written where the code makes them (and gathered in
//! docs/decisions.md): `assemble.rs` (the corner cases of events), `source.rs` (what counts as
//! damage), `stream.rs` (when a recording is read whole), `dataset.rs` (the commit).
//! The recorded `ℓ` is not consulted: ε uses the hand's characteristic length of §3,
//! [`grasp::epsilon::ELL`]. Repeats are dropped by the 128-bit hash of each payload, not by
//! keeping the payloads. `--strict` turns damage (a truncated or unfinished tail, a
//! damaged chunk, a §2 message that does not decode) into an error; other warnings (a dropped
//! event, extra schema fields) stay warnings.
//!
//! [`conform`] checks a recording against §2 and §2a as it streams (`graspbag conform`).
//!
//! Throughput: `cargo bench -p ingest --bench ingest`; the figures are in docs/results.md.

#![deny(missing_docs)]

mod ahead;
mod assemble;
pub mod conform;
mod dataset;
mod error;
mod events;
mod export;
mod options;
mod source;
mod stream;
mod table;
mod trials;
mod whole;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

pub use crate::error::Error;
pub use crate::export::{ExportReport, export_topic};
pub use crate::options::IngestOptions;
pub use crate::source::{Identity, identify, session_name};
pub use crate::table::{BATCH_ROWS, writer_properties};
pub use crate::trials::{
    Delivery, ReadOutcome, RecordedTrial, Recording, TRIAL_BATCH, TrialReader, read_recording,
};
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
    /// The sources added, with their manifest entries (warnings and `partial` included).
    pub added: Vec<AddedSource>,
    /// Sources skipped because the dataset holds them already (same sha256, or every file of
    /// theirs), as given.
    pub skipped: Vec<PathBuf>,
    /// What an interrupted ingest had left and this one removed first (its temporary files,
    /// and the parts of a commit that did not happen).
    pub recovered: Vec<PathBuf>,
}

/// One source an ingest added.
#[derive(Debug, Clone, PartialEq)]
pub struct AddedSource {
    /// The path as given.
    pub given: PathBuf,
    /// Its manifest entry (its `path` relative to the dataset).
    pub entry: SourceEntry,
}

impl IngestReport {
    /// Every warning of the added sources, each prefixed with its source's path as given.
    pub fn warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.added.iter().flat_map(|s| {
            s.entry
                .warnings
                .iter()
                .map(move |w| format!("{}: {w}", s.given.display()))
        })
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

/// μ0 of a final grasp through [`grasp::mu0::mu0`].
pub(crate) fn measured_mu0(points: &[grasp::contact::ContactPoint]) -> Result<Option<f64>, String> {
    grasp::mu0::mu0(points).map_err(|e| e.to_string())
}

pub(crate) fn conflict_error(path: &Path, c: Conflict) -> Error {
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

/// The manifest entry of the new source `id` (its path relative to the dataset directory
/// `base`, canonical; rows not yet counted), its metadata record kept in `records`.
fn source_entry(
    id: &Identity,
    options: &IngestOptions,
    base: &Path,
    partial: bool,
    warnings: Vec<String>,
    metadata: Option<serde_json::Value>,
    records: &dataset::Records,
) -> Result<SourceEntry, Error> {
    Ok(SourceEntry {
        path: manifest_path(&id.path, base)?,
        session: id.session.clone(),
        size: id.size,
        sha256: id.sha256.clone(),
        files: id.files.clone(),
        topics: options.topics.clone(),
        partial,
        warnings,
        metadata: metadata.map(|record| records.keep(record)),
        rows: RowCounts::default(),
    })
}

/// Assembles one recording, read whole, into its rows and manifest entry.
fn ingest_one(
    id: &Identity,
    rec: source::Recording,
    options: &IngestOptions,
    base: &Path,
    records: &dataset::Records,
) -> Result<(SourceEntry, Assembled), Error> {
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
    let entry = source_entry(id, options, base, partial, warnings, rec.metadata, records)?;
    Ok((entry, rows))
}

/// A recording's path as the manifest holds it: relative to the dataset directory `base`
/// (canonical), or absolute when no relative path leads there.
fn manifest_path(path: &Path, base: &Path) -> Result<String, Error> {
    let canonical = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
    let relative = pathdiff::diff_paths(&canonical, base).unwrap_or(canonical);
    Ok(relative.to_string_lossy().into_owned())
}

/// The first error in input order, else all values.
fn first_error<T>(results: Vec<Result<T, Error>>) -> Result<Vec<T>, Error> {
    results.into_iter().collect()
}

/// Ingests `recordings` (bare .mcap files or rosbag2 directories) into the dataset directory
/// `out` (created if absent), per docs/design.md §4.
///
/// A recording whose sha256 the manifest holds already, or whose every file it holds already
/// (a bag directory's file given alone, or the other way round), is skipped; the others are
/// added, each as one new part per table. Errors name the file and, where it applies, the
/// topic, type, field or trial; on any error the previous dataset is left as it was. A dataset
/// whose manifest and tables disagree is refused ([`schemas::dataset::Dataset::open_if_any`]),
/// and so is a dataset another ingest is writing ([`Error::Locked`]). The output does not
/// depend on the number of threads, nor on how the recordings were split between calls.
pub fn ingest(
    recordings: &[PathBuf],
    out: &Path,
    options: &IngestOptions,
) -> Result<IngestReport, Error> {
    ingest_with(recordings, out, options, &dataset::Faults::default())
}

/// [`ingest`], stopped where `faults` says as a kill would (the crash test's hook).
fn ingest_with(
    recordings: &[PathBuf],
    out: &Path,
    options: &IngestOptions,
    faults: &dataset::Faults,
) -> Result<IngestReport, Error> {
    let (lock, created) = dataset::lock(out)?;
    let result = ingest_locked(recordings, out, options, faults);
    #[cfg(test)]
    let killed = matches!(result, Err(Error::AbortedForTest { .. }));
    #[cfg(not(test))]
    let killed = false;
    if result.is_err() && created && !killed {
        // Leave no empty dataset behind where there was none.
        drop(lock);
        for table in schemas::dataset::TableKind::ALL {
            let _ = std::fs::remove_dir(out.join(table.name()));
        }
        let _ = std::fs::remove_file(out.join(schemas::dataset::LOCK_FILE));
        let _ = std::fs::remove_dir(out);
    }
    result
}

/// [`ingest`] with the dataset locked.
fn ingest_locked(
    recordings: &[PathBuf],
    out: &Path,
    options: &IngestOptions,
    faults: &dataset::Faults,
) -> Result<IngestReport, Error> {
    let recovered = dataset::recover(out)?;
    let manifest = schemas::dataset::Dataset::open_if_any(out)?
        .map(schemas::dataset::Dataset::into_manifest)
        .unwrap_or_default();
    let base = std::fs::canonicalize(out).map_err(|e| Error::io(out, e))?;

    // What the dataset has: by sha256, by file digest, by session, and by where it is.
    let mut by_sha: HashMap<String, PathBuf> = HashMap::new();
    let mut by_file: HashMap<String, (String, PathBuf)> = HashMap::new();
    let mut by_session: HashMap<String, (String, PathBuf)> = HashMap::new();
    let mut listed: HashMap<PathBuf, u64> = HashMap::new();
    for s in &manifest.sources {
        let path = base.join(&s.path);
        let path = std::fs::canonicalize(&path).unwrap_or(path);
        by_sha.insert(s.sha256.clone(), path.clone());
        for f in &s.files {
            by_file.insert(f.clone(), (s.session.clone(), path.clone()));
        }
        by_session.insert(s.session.clone(), (s.sha256.clone(), path.clone()));
        listed.insert(path, s.size);
    }
    // Every file already there (a recording of no file is never "known": it is read, and
    // refused for what it is).
    let all_files_in = |id: &Identity, by_file: &HashMap<String, (String, PathBuf)>| {
        !id.files.is_empty() && id.files.iter().all(|f| by_file.contains_key(f))
    };
    let known = |id: &Identity| by_sha.contains_key(&id.sha256) || all_files_in(id, &by_file);

    // Each recording: hashed, and unless the dataset has it, read, assembled and staged as it
    // goes (recordings in parallel, one at a time per thread, streamed or spilled). One
    // that the manifest does not list by where it is is most likely new: it is read while it
    // is hashed, and the read is thrown away if its sha256 shows it known after all. Fewer
    // recordings than threads would leave cores idle: each is then read and decoded, assembled,
    // and encoded on three threads (`Pipeline::Apart`).
    let records = dataset::Records::default();
    let pipeline = faults.pipeline(if recordings.len() < rayon::current_num_threads() {
        options::Pipeline::Apart
    } else {
        options::Pipeline::Inline
    });
    let outcomes = first_error(
        recordings
            .par_iter()
            .map(|p| -> Result<(Identity, Option<dataset::Staged>), Error> {
                let listed_here = std::fs::canonicalize(p).ok().and_then(|c| listed.get(&c));
                let likely_known = listed_here.is_some_and(|&size| {
                    std::fs::metadata(p).is_ok_and(|m| m.is_dir() || m.len() == size)
                });
                let (id, streamed) = if likely_known || !faults.may_stream() {
                    (source::identify(p)?, None)
                } else {
                    let (id, streamed) = rayon::join(
                        || source::identify(p),
                        || stream::stream(p, options, out, pipeline),
                    );
                    (id?, Some(streamed))
                };
                if known(&id) {
                    return Ok((id, None));
                }
                if let Some(written) = streamed.transpose()?.flatten() {
                    let entry = source_entry(
                        &id,
                        options,
                        &base,
                        false,
                        written.warnings,
                        written.metadata,
                        &records,
                    )?;
                    faults.streamed();
                    return Ok((id, Some(written.parts.stage(out, entry, faults)?)));
                }
                // Damage, or a recording streaming cannot assemble as a whole read would: read
                // whole, spilled to disk.
                let spilled = match faults.spill_runs() {
                    Some(run_bytes) => whole::write_whole(p, options, out, pipeline, run_bytes)?,
                    None => None,
                };
                if let Some(whole) = spilled {
                    let entry = source_entry(
                        &id,
                        options,
                        &base,
                        whole.partial,
                        whole.warnings,
                        whole.metadata,
                        &records,
                    )?;
                    return Ok((id, Some(whole.parts.stage(out, entry, faults)?)));
                }
                // A recording whose channels of one topic differ in schema: read whole in
                // memory.
                let read = source::read(p, options)?;
                let (entry, mut rows) = ingest_one(&id, read, options, &base, &records)?;
                let staged = dataset::stage(out, entry, &mut rows, pipeline, faults)?;
                Ok((id, Some(staged)))
            })
            .collect(),
    )?;

    // Decide what is new, in input order: by sha256 and by file; two different sources with
    // one session are an error, and so is a recording that shares only some of its files.
    let mut staged = Vec::new();
    let mut skipped = Vec::new();
    let mut added = Vec::new();
    for (id, stage) in outcomes {
        let overlap = id.files.iter().find_map(|f| by_file.get(f).map(|o| (f, o)));
        let whole = all_files_in(&id, &by_file);
        let (Some(stage), false, false) = (stage, by_sha.contains_key(&id.sha256), whole) else {
            skipped.push(id.path.clone());
            continue;
        };
        if let Some((file, (session, other))) = overlap {
            return Err(Error::FilesOverlap {
                path: id.path.clone(),
                file: file.clone(),
                session: session.clone(),
                other: other.clone(),
            });
        }
        if let Some((_, first)) = by_session
            .get(&id.session)
            .filter(|(sha, _)| *sha != id.sha256)
        {
            // The same place, changed since: the message says so (it compares the paths).
            let second = match std::fs::canonicalize(&id.path) {
                Ok(c) if c == *first => c,
                _ => id.path.clone(),
            };
            return Err(Error::SessionConflict {
                session: id.session.clone(),
                first: first.clone(),
                second,
            });
        }
        by_sha.insert(id.sha256.clone(), id.path.clone());
        for f in &id.files {
            by_file.insert(f.clone(), (id.session.clone(), id.path.clone()));
        }
        by_session.insert(id.session.clone(), (id.sha256.clone(), id.path.clone()));
        added.push(AddedSource {
            given: id.path.clone(),
            entry: stage.entry.clone(),
        });
        staged.push(stage);
    }

    let before = manifest.row_counts;
    let row_counts = if staged.is_empty() {
        before
    } else {
        dataset::commit(out, manifest, staged, records, faults)?
    };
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
        recovered,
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

    use crate::options::Pipeline;
    use crate::test_support as support;

    /// Every file under `dir` (hidden ones included, the lock aside), by relative path, with its
    /// bytes.
    fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
        fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let e = e.unwrap();
                let path = e.path();
                if path.is_dir() {
                    walk(root, &path, out);
                } else if e.file_name() != schemas::dataset::LOCK_FILE {
                    let rel = path
                        .strip_prefix(root)
                        .unwrap()
                        .to_string_lossy()
                        .into_owned();
                    out.insert(rel, std::fs::read(&path).unwrap());
                }
            }
        }
        let mut out = BTreeMap::new();
        walk(dir, dir, &mut out);
        out
    }

    /// What a reader of the dataset sees: the manifest and the parts it names, by path.
    fn readable(dir: &Path) -> BTreeMap<String, Vec<u8>> {
        let dataset = schemas::dataset::Dataset::open(dir).unwrap();
        let mut out = BTreeMap::new();
        out.insert(
            "manifest.json".into(),
            std::fs::read(dir.join("manifest.json")).unwrap(),
        );
        for table in schemas::dataset::TableKind::ALL {
            for part in dataset.parts(table) {
                let rel = part
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(rel, std::fs::read(&part).unwrap());
            }
        }
        out
    }

    fn bag(path: &Path, trials: std::ops::Range<u32>) {
        let mut r = support::Rec::new(path);
        for id in trials {
            r.trial(id, 6, (id % 2 == 0).then_some(3), 0.25);
        }
        r.finish();
    }

    fn stopped_at(n: usize) -> dataset::Faults {
        dataset::Faults {
            stop_at: Some(n),
            ..dataset::Faults::default()
        }
    }

    /// Issue 17.3: a kill at every write and rename of an append leaves the previous dataset
    /// readable and byte-identical, or the new one complete; the retry never adds a source twice
    /// and ends with the dataset that one uninterrupted ingest makes.
    #[test]
    fn finding_03_a_kill_at_any_write_or_rename_leaves_the_old_dataset_or_the_new() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a.mcap");
        let b = tmp.path().join("b.mcap");
        let c = tmp.path().join("c.mcap");
        bag(&a, 0..2);
        bag(&b, 0..3);
        bag(&c, 0..4);
        let options = IngestOptions::default();
        let whole = tmp.path().join("whole");
        ingest(&[a.clone(), b.clone(), c.clone()], &whole, &options).unwrap();
        let expected = readable(&whole);

        // Writes and renames of the append of b and c: 6 staged parts, the journal, 6 renames,
        // the manifest, the journal's removal.
        let steps = 6 + 1 + 6 + 1 + 1;
        let mut outcomes = (0, 0);
        for n in 0..steps + 1 {
            let out = tmp.path().join(format!("ds{n}"));
            ingest(std::slice::from_ref(&a), &out, &options).unwrap();
            let before = readable(&out);
            let result = ingest_with(&[b.clone(), c.clone()], &out, &options, &stopped_at(n));
            let after = readable(&out);
            if n < steps {
                assert!(
                    matches!(result, Err(Error::AbortedForTest { .. })),
                    "step {n}: {result:?}"
                );
            } else {
                assert!(result.is_ok(), "past the last step: {result:?}");
            }
            if after == before {
                outcomes.0 += 1;
            } else {
                assert_eq!(
                    after, expected,
                    "step {n}: neither the old dataset nor the new"
                );
                outcomes.1 += 1;
            }
            // The retry completes it, never twice.
            let retry = ingest(&[b.clone(), c.clone()], &out, &options).unwrap();
            assert_eq!(readable(&out), expected, "step {n}: after the retry");
            assert_eq!(retry.row_counts.trials, 9, "step {n}");
            let left: Vec<String> = files(&out)
                .into_keys()
                .filter(|f| f.contains(schemas::dataset::TEMP_PREFIX) || f.contains("pending"))
                .collect();
            assert!(left.is_empty(), "step {n}: left behind {left:?}");
        }
        // Kills before the manifest's rename keep the old dataset; after it, the new.
        assert_eq!(outcomes, (steps - 2, 3), "(old, new) outcomes");
    }

    /// Issue 14/17.3: appending costs the new recordings only, and a dataset built in two
    /// appends is the dataset built at once, file for file.
    #[test]
    fn appends_write_only_new_parts_and_equal_one_ingest() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a.mcap");
        let b = tmp.path().join("b.mcap");
        bag(&a, 0..2);
        bag(&b, 0..3);
        let options = IngestOptions::default();
        let once = tmp.path().join("once");
        ingest(&[b.clone(), a.clone()], &once, &options).unwrap();
        let twice = tmp.path().join("twice");
        ingest(std::slice::from_ref(&b), &twice, &options).unwrap();
        let first = files(&twice);
        ingest(std::slice::from_ref(&a), &twice, &options).unwrap();
        let second = files(&twice);
        for (name, bytes) in &first {
            if name != "manifest.json" {
                assert_eq!(second.get(name), Some(bytes), "{name} was rewritten");
            }
        }
        assert_eq!(files(&once), second);
    }

    /// Issue 14: a recording streamed into its parts makes the dataset a whole read makes, byte
    /// for byte (manifest, warnings and parts), and the whole read takes over wherever
    /// streaming could differ.
    #[test]
    fn streaming_writes_what_a_whole_read_writes() {
        use schemas::msgs::{Contact, ControllerEvent, ObjectDescription, RosMessage, TrialEvent};
        type Case = (&'static str, bool, fn(&mut support::Rec));
        let cases: [Case; 13] = [
            ("in order", true, |r| {
                for id in 0..5 {
                    r.trial(id, 6 + id, (id % 2 == 0).then_some(3), 0.25);
                }
            }),
            ("ids out of order", false, |r| {
                for id in [3, 1, 2] {
                    r.trial(id, 5, Some(2), 0.2);
                }
            }),
            ("interleaved trials, the later ended first", true, |r| {
                r.started(4);
                r.started(5);
                r.controller(4, 0, ControllerEvent::ACTIVATED, "T12");
                r.controller(5, 0, ControllerEvent::ACTIVATED, "T1");
                for k in 0..4 {
                    r.probe(5, k);
                    r.probe(4, k);
                }
                r.ended(5, 0.3, "probe_limit");
                r.ended(4, 0.1, "probe_limit");
                r.trial(6, 3, None, 0.5);
            }),
            ("an event after its trial ended", false, |r| {
                r.trial(0, 5, None, 0.2);
                r.trial(1, 5, None, 0.2);
                r.controller(0, 4, ControllerEvent::CONVERGED, "T1");
            }),
            ("a repeat of an ended trial's message", false, |r| {
                let probe = r.probe_msg(0, 9).to_cdr();
                r.trial(0, 4, None, 0.2);
                r.put(r.ch.probe, 0, &probe);
                r.trial(1, 4, None, 0.2);
                r.put(r.ch.probe, 0, &probe);
            }),
            ("repeats within a trial", true, |r| {
                r.started(0);
                r.controller(0, 0, ControllerEvent::ACTIVATED, "T1");
                let probe = r.probe_msg(0, 0).to_cdr();
                r.put(r.ch.probe, 0, &probe);
                r.put(r.ch.probe, 0, &probe);
                r.probe(0, 1);
                r.ended(0, 0.2, "probe_limit");
                r.trial(1, 3, None, 0.2);
            }),
            ("unknown codes and contact sets", true, |r| {
                r.trial(0, 3, None, 0.2);
                r.started(1);
                r.controller(1, 0, ControllerEvent::ACTIVATED, "T9");
                r.controller(1, 0, 7, "T1");
                r.controller(1, 0, ControllerEvent::ACTIVATED, "12");
                let odd = TrialEvent {
                    header: r.header(),
                    trial_id: 1,
                    event: 9,
                    ..TrialEvent::default()
                };
                r.put(r.ch.trial, 1, &odd.to_cdr());
                r.probe(1, 0);
                r.ended(1, f64::NAN, "bogus_reason");
                r.trial(2, 3, None, 2e3);
            }),
            ("μ0 measured and a trial without ENDED", true, |r| {
                r.trial(0, 4, Some(2), f64::NAN);
                r.started(1);
                r.controller(1, 0, ControllerEvent::ACTIVATED, "T2");
                r.probe(1, 0);
                r.trial(2, 3, None, 0.1);
            }),
            ("a trial of no ENDED before later ones", true, |r| {
                r.started(0);
                r.probe(0, 0);
                for id in 1..4 {
                    r.trial(id, 3, None, 0.1);
                }
            }),
            ("two probes of one index", false, |r| {
                r.trial(0, 3, None, 0.2);
                r.started(1);
                r.probe(1, 0);
                r.probe(1, 0);
            }),
            (
                "two conflicts, the higher trial's first in the file",
                false,
                |r| {
                    r.trial(0, 3, None, 0.2);
                    r.started(5);
                    r.probe(5, 0);
                    r.probe(5, 0);
                    r.started(2);
                    r.probe(2, 0);
                    r.started(2);
                },
            ),
            (
                "a gap before a switch, a finger the hand lacks, an unknown object",
                true,
                |r| {
                    r.started(0);
                    r.controller(0, 0, ControllerEvent::ACTIVATED, "T1");
                    for k in [0, 1, 3, 4] {
                        if k == 3 {
                            r.controller(0, 3, ControllerEvent::ACTIVATED, "T2");
                        }
                        let mut probe = r.probe_msg(0, k);
                        if k == 1 {
                            let sixth = Contact {
                                finger: 7,
                                ..probe.contacts[0]
                            };
                            probe.contacts.push(sixth);
                        }
                        r.put(r.ch.probe, 0, &probe.to_cdr());
                    }
                    r.ended(0, 0.2, "probe_limit");
                    let unknown = TrialEvent {
                        header: r.header(),
                        trial_id: 1,
                        event: TrialEvent::STARTED,
                        object: ObjectDescription::default(),
                        mu0: f64::NAN,
                        score: f64::NAN,
                        end_reason: String::new(),
                    };
                    r.put(r.ch.trial, 1, &unknown.to_cdr());
                    r.controller(1, 0, ControllerEvent::ACTIVATED, "T12");
                    for k in 0..3 {
                        r.probe(1, k);
                    }
                    r.ended(1, 0.3, "probe_limit");
                },
            ),
            ("a message that does not decode, twice", false, |r| {
                r.trial(0, 3, None, 0.2);
                r.put(r.ch.probe, 1, &[0, 1, 0, 0, 9]);
                r.trial(1, 3, None, 0.2);
                r.put(r.ch.probe, 1, &[0, 1, 0, 0, 9]);
                r.trial(2, 3, None, 0.2);
            }),
        ];
        let tmp = tempfile::tempdir().unwrap();
        // The trials `TrialReader` hands out the way `faults` says (their Debug text, for the
        // NaNs), its warnings and `partial`, and the restarts it made.
        let read_trials = |rec: &Path, faults: &dataset::Faults| {
            let reader =
                TrialReader::open(rec, &IngestOptions::default()).map_err(|e| e.to_string())?;
            let (mut trials, mut restarts) = (Vec::new(), 0);
            let outcome = reader
                .read_with(faults, &mut |delivery| match delivery {
                    Delivery::Trials(batch) => trials.extend(batch),
                    Delivery::Restart => {
                        restarts += 1;
                        trials.clear();
                    }
                })
                .map_err(|e| e.to_string())?;
            Ok::<_, String>((format!("{trials:#?} {outcome:?}"), restarts))
        };
        // Ingests `rec` read whole in memory (the reference), read whole and spilled (in runs
        // of 200 bytes, and in one run), and streamed (on one thread, and with its reading and
        // encoding apart): all must agree, and each streamed ingest must have streamed exactly
        // when `streams`. Returns the dataset of the last.
        // Trials whose logs learn rebuilt from a dataset, compared with the trial reader's.
        let mut compared = 0;
        let mut every_way = |name: &str, n: usize, rec: &Path, streams: bool| {
            let options = IngestOptions::default();
            let reference = dataset::Faults {
                whole: true,
                in_memory: true,
                ..dataset::Faults::default()
            };
            let w = tmp.path().join(format!("w{n}"));
            let read = ingest_with(&[rec.to_owned()], &w, &options, &reference);
            if read.is_ok() {
                compared += logs_agree(name, rec, &w);
            }
            let ways = [
                (
                    "spilled in runs of 200 bytes",
                    dataset::Faults {
                        whole: true,
                        run_bytes: Some(200),
                        ..dataset::Faults::default()
                    },
                ),
                (
                    "spilled in one run",
                    dataset::Faults {
                        whole: true,
                        ..dataset::Faults::default()
                    },
                ),
                (
                    "streamed inline",
                    dataset::Faults {
                        pipeline: Some(Pipeline::Inline),
                        ..dataset::Faults::default()
                    },
                ),
                (
                    "streamed apart",
                    dataset::Faults {
                        pipeline: Some(Pipeline::Apart),
                        ..dataset::Faults::default()
                    },
                ),
            ];
            let trials_reference = read_trials(rec, &reference);
            let mut last = None;
            for (k, (way, faults)) in ways.into_iter().enumerate() {
                // The trial reader, read every way, hands out what it hands out read whole
                // in memory (the old `read_recording`), and restarts only where ingest
                // stopped streaming.
                match (read_trials(rec, &faults), &trials_reference) {
                    (Ok((got, restarts)), Ok((want, _))) => {
                        assert_eq!(got, *want, "{name} ({way}): the trials read differ");
                        let restarted = faults.may_stream() && !streams;
                        assert_eq!(restarts, usize::from(restarted), "{name} ({way})");
                    }
                    (Err(x), Err(y)) => assert_eq!(x, *y, "{name} ({way})"),
                    (x, y) => panic!("{name} ({way}): {x:?}, {y:?} read whole in memory"),
                }
                let a = tmp.path().join(format!("{k}-{n}"));
                let result = ingest_with(&[rec.to_owned()], &a, &options, &faults);
                if faults.may_stream() {
                    let count = faults.streamed.load(std::sync::atomic::Ordering::SeqCst);
                    assert_eq!(count, usize::from(streams), "{name} ({way}): streamed");
                }
                match (result, &read) {
                    (Ok(_), Ok(_)) => {
                        assert!(
                            files(&a) == files(&w),
                            "{name} ({way}): the datasets differ"
                        );
                    }
                    (Err(x), Err(y)) => {
                        assert_eq!(x.to_string(), y.to_string(), "{name} ({way})");
                    }
                    (x, y) => panic!("{name} ({way}): {x:?}, {y:?} read whole in memory"),
                }
                last = Some(a);
            }
            last.expect("four ways")
        };
        for (n, (name, streams, write)) in cases.iter().enumerate() {
            let rec = tmp.path().join(format!("case{n}.mcap"));
            let mut r = support::Rec::new(&rec);
            write(&mut r);
            r.finish();
            every_way(name, n, &rec, *streams);
        }
        // Damage: a truncated tail, and a damaged chunk in the middle, are read whole and give
        // what the whole read in memory gives.
        let rec = tmp.path().join("cut.mcap");
        let mut r = support::Rec::new(&rec);
        for id in 0..400 {
            r.trial(id, 8, None, 0.2);
        }
        r.finish();
        let bytes = std::fs::read(&rec).unwrap();
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&rec, &bytes[..bytes.len() / 2]).unwrap();
        let cut = every_way("a truncated tail", cases.len(), &rec, false);
        let dataset = schemas::dataset::Dataset::open(&cut).unwrap();
        assert!(dataset.manifest().sources[0].partial, "the cut is damage");

        let rec = tmp.path().join("chunk.mcap");
        let options = schemas::bag::RecordOptions::default().with_chunk_size(3000);
        let mut r = support::Rec::create(&rec, options);
        // Trials interleaved and without STARTED or ENDED, so that the damage rule reads
        // neighbours, and out of id order, so that streaming gives up before the damage.
        for id in [9, 3, 5, 1, 7, 2, 8, 0, 6, 4] {
            if id % 3 == 0 {
                r.started(id);
            }
            r.controller(id, 0, ControllerEvent::ACTIVATED, "T12");
            for k in 0..8 {
                r.probe(id, k);
            }
            if id % 4 != 1 {
                r.ended(id, 0.2, "probe_limit");
            }
        }
        r.finish();
        let mut bytes = std::fs::read(&rec).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
        let at = (chunk.chunk_start_offset + chunk.chunk_length - 20) as usize;
        bytes[at] ^= 0xff;
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&rec, &bytes).unwrap();
        let damaged = every_way("a damaged chunk", cases.len() + 1, &rec, false);
        let dataset = schemas::dataset::Dataset::open(&damaged).unwrap();
        let source = &dataset.manifest().sources[0];
        assert!(source.partial, "the chunk is damage");
        assert!(
            (1..10).contains(&source.rows.trials),
            "some trials dropped, not all: {:?}",
            source.rows
        );
        assert!(compared > 200, "{compared} logs compared");
    }

    /// Issue 14: the log of every trial learn hands on from the dataset `ds` of the one
    /// recording `rec`, rebuilt from the tables (re-probing continues it), is the trial
    /// reader's log of it. Returns the number of trials compared.
    fn logs_agree(name: &str, rec: &Path, ds: &Path) -> usize {
        let reader = TrialReader::open(rec, &IngestOptions::default()).unwrap();
        let (trials, _) = reader.read_all().unwrap();
        let logs: BTreeMap<u32, &grasp::log::LoggedTrial> =
            trials.iter().map(|t| (t.log.trial_id, &t.log)).collect();
        let mut compared = 0;
        learn::offline::for_each_logged_trial_with_logs::<learn::offline::OfflineError>(ds, |t| {
            let log = t.log.as_ref().expect("the log was asked for");
            assert_eq!(
                Some(&log),
                logs.get(&t.trial_id),
                "{name}: trial {}",
                t.trial_id
            );
            compared += 1;
            Ok(())
        })
        .unwrap();
        compared
    }

    /// Issue 14: the trial reader hands a recording's trials out in batches of
    /// [`TRIAL_BATCH`] as it streams, the trials `read_recording` collects.
    #[test]
    fn the_trial_reader_hands_out_batches_as_it_streams() {
        let tmp = tempfile::tempdir().unwrap();
        let rec = tmp.path().join("many.mcap");
        let n = 2 * TRIAL_BATCH as u32 + 76;
        bag(&rec, 0..n);
        let reader = TrialReader::open(&rec, &IngestOptions::default()).unwrap();
        let mut sizes = Vec::new();
        let mut ids = Vec::new();
        let outcome = reader
            .read(&mut |delivery| match delivery {
                Delivery::Trials(batch) => {
                    sizes.push(batch.len());
                    ids.extend(batch.iter().map(|t| t.log.trial_id));
                }
                Delivery::Restart => panic!("an undamaged recording in order streams"),
            })
            .unwrap();
        assert_eq!(sizes, [TRIAL_BATCH, TRIAL_BATCH, 76]);
        assert_eq!(ids, (0..n).collect::<Vec<_>>());
        let whole = read_recording(&rec, &IngestOptions::default()).unwrap();
        assert_eq!(whole.warnings, outcome.warnings);
        assert!(!outcome.partial && !whole.partial);
        let whole_ids: Vec<u32> = whole.trials.iter().map(|t| t.log.trial_id).collect();
        assert_eq!(whole_ids, ids);
    }

    /// Issue 17.4: a second ingest of a dataset that another is writing fails at once, naming
    /// the dataset, and changes nothing.
    #[test]
    fn finding_04_a_second_ingest_of_a_locked_dataset_fails_with_the_lock_message() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a.mcap");
        let b = tmp.path().join("b.mcap");
        bag(&a, 0..2);
        bag(&b, 0..3);
        let out = tmp.path().join("ds");
        let options = IngestOptions::default();
        ingest(std::slice::from_ref(&a), &out, &options).unwrap();
        let before = files(&out);
        let (held, _) = dataset::lock(&out).unwrap();
        let err = ingest(std::slice::from_ref(&b), &out, &options).unwrap_err();
        assert!(matches!(err, Error::Locked { .. }), "{err}");
        assert!(
            err.to_string().contains("another ingest is writing"),
            "{err}"
        );
        assert_eq!(files(&out), before);
        drop(held);
        ingest(std::slice::from_ref(&b), &out, &options).unwrap();
    }

    /// Issue 17.7: a bag directory's file given alone is the same content, and is not added
    /// twice.
    #[test]
    fn finding_07_a_recording_is_identified_by_content_not_by_path() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a.mcap");
        bag(&a, 0..2);
        let copy = tmp.path().join("copy.mcap");
        std::fs::copy(&a, &copy).unwrap();
        let out = tmp.path().join("ds");
        let report = ingest(&[a.clone(), copy], &out, &IngestOptions::default()).unwrap();
        assert_eq!(report.added.len(), 1);
        assert_eq!(report.skipped.len(), 1);
        assert_eq!(report.row_counts.trials, 2);
    }
}

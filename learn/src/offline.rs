//! Offline learning from a dataset directory — the Parquet tables of docs/design.md §4 that
//! `graspbag ingest` writes.
//!
//! - [`read_segments`] / [`fit_dataset`] (`graspbag fit`): every **converged** segment of
//!   segments.parquet becomes a [`SegmentObservations`] of its probes' (ε, ε̇) from
//!   probes.parquet (pairs with a non-finite ε or ε̇ left out — ε̇ is NaN at a segment's first
//!   probe), labelled with its trial's `object_label` from trials.parquet ("" and a missing or
//!   null label are unknown); then [`ModelSet::build`].
//! - [`for_each_logged_trial`] / [`learn_dataset`] (`graspbag learn`): every trial with an
//!   ENDED event (a non-null `end_reason`, not "aborted") as its probes' (observation, action)
//!   pairs, the log's choices read back by docs/design.md §2a — after probe k the choice is
//!   `Switch(X)` when a segment of X starts at k + 1, `Terminate` when the trial ended
//!   "terminated" at k (its last probe) before the 50th probe, and `Keep` otherwise; no action
//!   after the last probe. Their transitions ([`transitions_from_steps`], source `log`) are learned
//!   in batch ([`learn_batch`]).
//! - Re-probing ([`Reprobers`], docs/design.md §5): for a logged trial whose recording can be
//!   re-probed (its session has a `graspbag` metadata record and the trial's object is known;
//!   the caller hands in each session's [`Reprober`] and the [`LoggedTrial`] of each of its
//!   trials — replay's `dataset_reprobers` builds them from the dataset's recordings), at each
//!   decision point of the logged trial ([`DecisionTracker`]) before its last probe, every legal
//!   action the log did not take there (Switch to each other controller; Terminate at a
//!   converged probe; Keep at a q change) is re-probed once, and the continuation's transitions
//!   from that decision on ([`transitions_from_reprobe`], source `reprobe`) join the logged ones.
//!   The continuation policy is the behaviour policy [`Explore`] (seeded per trial by the
//!   re-prober): offline Q-learning is off-policy, so the continuation only has to visit states
//!   the way the log's own behaviour does, and it needs no Q-table while the table is still being
//!   learned. The work is capped at [`Reprobing::max_per_trial`] re-probes per trial, the
//!   earliest decision points first (default [`DEFAULT_MAX_REPROBES_PER_TRIAL`], `graspbag learn
//!   --max-reprobes`), so learning stays fast; a re-probe that fails (the re-prober's
//!   [`grasp::trial::ReprobeError`]) is counted and skipped.
//!
//! Reading is streamed by record batch, and only the columns used are read (the heavy
//! `contacts` column never is). What is kept is what learning needs: the trials' labels, end
//! reasons and scores, the converged segments' observations (for fitting), one trial's steps at a
//! time (for learning). Columns are found by name and must have the types of §4; an error names
//! the file and the column (and the row, for a bad value).
//!
//! Probes outside every segment (null `segment`: before the first ACTIVATED, or idle between a
//! CONVERGED and the next ACTIVATED) are no observation of any controller and are skipped; the
//! choice after the last probe before such a gap is read from the next segment's start as if the
//! gap were not there.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use arrow_array::{BooleanArray, Float64Array, Int32Array, StringArray, UInt32Array};
use grasp::contact::ContactSet;
use grasp::log::{LoggedTrial, Segment, Timeline};
use grasp::policies::Explore;
use grasp::trial::{Action, EndReason, Observation, ReprobeError, Reprober};
use schemas::dataset::{MANIFEST_FILE, Manifest, PROBES_FILE, SEGMENTS_FILE, TRIALS_FILE, Table};
use serde::Serialize;

use crate::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};
use crate::policy::{FirstController, PolicyFile, Provenance, dataset_sha256};
use crate::qlearn::{BatchReport, BatchSettings, LearnSettings, Source, learn_batch};
use crate::qlearn::{Transition, transitions_from_reprobe, transitions_from_steps};
use crate::state::{DecisionTracker, Estimator};

/// What can go wrong reading a dataset; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// A table or the manifest could not be read, or is not of docs/design.md §4's types
    /// (the error names the file, and the column and row where it applies).
    #[error(transparent)]
    Dataset(#[from] schemas::error::Error),
    /// The dataset has no manifest.json.
    #[error("{}: no {MANIFEST_FILE}: not a dataset", dir.display())]
    NoManifest {
        /// The directory.
        dir: PathBuf,
    },
}

/// A trial's row of trials.parquet, as learning needs it.
#[derive(Debug, Clone, PartialEq)]
struct TrialRow {
    label: Option<String>,
    end_reason: Option<String>,
    score: f64,
}

/// (session, trial id) → what is known of the trial.
type Trials = HashMap<String, HashMap<u32, TrialRow>>;

fn read_trials(dir: &Path) -> Result<Trials, OfflineError> {
    let mut table = Table::open(
        dir,
        TRIALS_FILE,
        &["session", "trial_id", "object_label", "end_reason", "score"],
    )?;
    let mut trials: Trials = HashMap::new();
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let label = batch.column::<StringArray>("object_label", "utf8")?;
        let end = batch.column::<StringArray>("end_reason", "utf8")?;
        let score = batch.column::<Float64Array>("score", "double")?;
        for i in 0..batch.rows() {
            let s = session.str(i)?;
            let row = TrialRow {
                label: label.opt(i).filter(|l| !l.is_empty()).map(str::to_owned),
                end_reason: end.opt(i).map(str::to_owned),
                score: score.get(i)?,
            };
            let id = trial.get(i)?;
            match trials.get_mut(s) {
                Some(m) => {
                    m.insert(id, row);
                }
                None => {
                    trials.insert(s.to_owned(), HashMap::from([(id, row)]));
                }
            }
        }
    }
    Ok(trials)
}

/// Counts of what [`read_segments`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SegmentCounts {
    /// Rows of trials.parquet.
    pub trials: usize,
    /// Rows of segments.parquet.
    pub segments: usize,
    /// Of those, the converged ones (each given to the model builder).
    pub converged: usize,
    /// Of the converged ones, those whose trial has a known object label.
    pub labelled: usize,
}

/// The converged segments of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSegments {
    /// One per converged segment, in (session, trial_id, segment) order.
    pub segments: Vec<SegmentObservations>,
    /// What was read.
    pub counts: SegmentCounts,
}

/// Reads the converged segments of the dataset in `dir` with their (ε, ε̇) observations
/// (module docs).
pub fn read_segments(dir: &Path) -> Result<DatasetSegments, OfflineError> {
    let trials = read_trials(dir)?;
    let mut counts = SegmentCounts {
        trials: trials.values().map(HashMap::len).sum(),
        ..SegmentCounts::default()
    };

    // (session → (trial_id, segment) → index into `segments`) of the converged segments.
    let mut index: HashMap<String, HashMap<(u32, i32), usize>> = HashMap::new();
    let mut segments = Vec::new();
    let mut table = Table::open(
        dir,
        SEGMENTS_FILE,
        &["session", "trial_id", "segment", "contact_set", "converged"],
    )?;
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let segment = batch.column::<Int32Array>("segment", "int32")?;
        let set = batch.column::<StringArray>("contact_set", "utf8")?;
        let converged = batch.column::<BooleanArray>("converged", "bool")?;
        for i in 0..batch.rows() {
            counts.segments += 1;
            if !converged.get(i)? {
                continue;
            }
            let s = session.str(i)?;
            let id = trial.get(i)?;
            let label = trials
                .get(s)
                .and_then(|m| m.get(&id))
                .and_then(|t| t.label.clone());
            counts.converged += 1;
            counts.labelled += usize::from(label.is_some());
            index
                .entry(s.to_owned())
                .or_default()
                .insert((id, segment.get(i)?), segments.len());
            segments.push(SegmentObservations {
                controller: set.parse::<ContactSet>(i)?,
                label,
                observations: Vec::new(),
            });
        }
    }

    let mut table = Table::open(
        dir,
        PROBES_FILE,
        &[
            "session",
            "trial_id",
            "segment",
            "contact_set",
            "epsilon",
            "epsilon_dot",
        ],
    )?;
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let segment = batch.column::<Int32Array>("segment", "int32")?;
        let set = batch.column::<StringArray>("contact_set", "utf8")?;
        let epsilon = batch.column::<Float64Array>("epsilon", "double")?;
        let epsilon_dot = batch.column::<Float64Array>("epsilon_dot", "double")?;
        for i in 0..batch.rows() {
            let Some(seg) = segment.opt(i) else { continue };
            let key = (trial.get(i)?, seg);
            let Some(&k) = index.get(session.str(i)?).and_then(|m| m.get(&key)) else {
                continue;
            };
            let c = set.parse::<ContactSet>(i)?;
            if c != segments[k].controller {
                return Err(set
                    .error(
                        i,
                        format!(
                            "{c}, but segments.parquet gives segment {seg} of this trial to {}",
                            segments[k].controller
                        ),
                    )
                    .into());
            }
            let (e, d) = (epsilon.get(i)?, epsilon_dot.get(i)?);
            if e.is_finite() && d.is_finite() {
                segments[k].observations.push((e, d));
            }
        }
    }
    Ok(DatasetSegments { segments, counts })
}

/// Models before and after merging, of one controller.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ControllerModels {
    /// Segments fitted (one model each before merging).
    pub before: usize,
    /// Models after merging.
    pub after: usize,
}

/// What [`fit_dataset`] made.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The models (models.json).
    pub models: ModelSet,
    /// What the dataset held.
    pub counts: SegmentCounts,
    /// Models before and after merging per controller, T1, T2, 12, T12 (all four listed).
    pub per_controller: BTreeMap<ContactSet, ControllerModels>,
}

/// Fits and merges the models of the dataset in `dir` (module docs).
pub fn fit_dataset(
    dir: &Path,
    fit: &FitSettings,
    merge: &MergeSettings,
) -> Result<FitReport, OfflineError> {
    let data = read_segments(dir)?;
    let models = ModelSet::build(&data.segments, fit, merge);
    let per_controller = ContactSet::ALL
        .into_iter()
        .map(|c| {
            let before = models.of(c).map(|m| m.support as usize).sum();
            let after = models.of(c).count();
            (c, ControllerModels { before, after })
        })
        .collect();
    Ok(FitReport {
        models,
        counts: data.counts,
        per_controller,
    })
}

/// One logged trial as offline learning reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedSteps {
    /// The session.
    pub session: String,
    /// The trial id.
    pub trial_id: u32,
    /// Its object label, when known.
    pub label: Option<String>,
    /// Its final score (NaN when not computed: it teaches nothing at its end).
    pub score: f64,
    /// Its in-segment probes' observations and the log's choices after them (`None` after the
    /// last probe), in probe order.
    pub steps: Vec<(Observation, Option<Action>)>,
}

/// Counts of what [`for_each_logged_trial`] read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LogCounts {
    /// Trials handed on.
    pub trials: usize,
    /// Trials left out: no ENDED (null end_reason), aborted, or no probe in a segment.
    pub skipped: usize,
    /// Probes handed on.
    pub probes: usize,
}

/// A probe row of a trial, before its action is known: its observation when it is in a
/// segment.
struct ProbeRow {
    probe_index: u32,
    in_segment: Option<(i32, Observation)>,
}

/// The segments of a trial as probes.parquet materialises them: each segment's first and last
/// probe row, its contact set, whether its last probe converged. `None` when a segment
/// ordinal runs twice.
fn segments_of(rows: &[ProbeRow]) -> Option<Vec<Segment>> {
    let mut segments: Vec<(i32, Segment)> = Vec::new();
    for row in rows {
        let Some((ordinal, obs)) = row.in_segment else {
            continue;
        };
        match segments.last_mut() {
            Some((o, seg)) if *o == ordinal => {
                seg.last_probe = row.probe_index;
                seg.converged = obs.converged;
            }
            Some((o, _)) if *o > ordinal => return None,
            _ => segments.push((
                ordinal,
                Segment {
                    contact_set: obs.contact_set,
                    first_probe: row.probe_index,
                    last_probe: row.probe_index,
                    converged: obs.converged,
                },
            )),
        }
    }
    Some(segments.into_iter().map(|(_, s)| s).collect())
}

/// Turns one trial's probe rows into its in-segment probes' (observation, action) pairs: the
/// log's choices read back by [`Timeline::choice_across_gaps`] (docs/design.md §2a).
fn steps_of(rows: Vec<ProbeRow>, end: Option<EndReason>) -> Vec<(Observation, Option<Action>)> {
    let Some(segments) = segments_of(&rows) else {
        return Vec::new();
    };
    let timeline = Timeline::from_segments(rows.iter().map(|r| r.probe_index), segments, end);
    rows.iter()
        .filter_map(|r| r.in_segment)
        .map(|(_, obs)| (obs, timeline.choice_across_gaps(obs.probe_index)))
        .collect()
}

/// Streams the dataset's logged trials, one at a time, in (session, trial_id) order, to `f`
/// (module docs); stops at the first error of `f` or of the reading.
pub fn for_each_logged_trial<E: From<OfflineError> + From<schemas::error::Error>>(
    dir: &Path,
    mut f: impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<LogCounts, E> {
    let trials = read_trials(dir)?;
    let mut counts = LogCounts::default();
    let mut table = Table::open(
        dir,
        PROBES_FILE,
        &[
            "session",
            "trial_id",
            "probe_index",
            "segment",
            "contact_set",
            "epsilon",
            "epsilon_dot",
            "converged",
        ],
    )?;
    let mut seen: HashSet<(String, u32)> = HashSet::new();
    let mut current: Option<(String, u32)> = None;
    let mut rows: Vec<ProbeRow> = Vec::new();
    let mut flush = |key: Option<(String, u32)>,
                     rows: Vec<ProbeRow>,
                     counts: &mut LogCounts|
     -> Result<(), E> {
        let Some((session, trial_id)) = key else {
            return Ok(());
        };
        let trial = trials.get(&session).and_then(|m| m.get(&trial_id));
        // A trial with an ENDED that was not aborted.
        let usable = trial.filter(|t| {
            t.end_reason
                .as_deref()
                .is_some_and(|r| r != EndReason::Aborted.as_str())
        });
        let end = usable.and_then(|t| t.end_reason.as_deref()?.parse::<EndReason>().ok());
        let steps = match usable {
            Some(_) => steps_of(rows, end),
            None => Vec::new(),
        };
        match usable {
            Some(t) if !steps.is_empty() => {
                counts.trials += 1;
                counts.probes += steps.len();
                f(LoggedSteps {
                    session,
                    trial_id,
                    label: t.label.clone(),
                    score: t.score,
                    steps,
                })
            }
            _ => {
                counts.skipped += 1;
                Ok(())
            }
        }
    };
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let probe = batch.column::<UInt32Array>("probe_index", "uint32")?;
        let segment = batch.column::<Int32Array>("segment", "int32")?;
        let set = batch.column::<StringArray>("contact_set", "utf8")?;
        let epsilon = batch.column::<Float64Array>("epsilon", "double")?;
        let epsilon_dot = batch.column::<Float64Array>("epsilon_dot", "double")?;
        let converged = batch.column::<BooleanArray>("converged", "bool")?;
        for i in 0..batch.rows() {
            let (s, id) = (session.str(i)?, trial.get(i)?);
            if current
                .as_ref()
                .is_none_or(|(cs, cid)| cs.as_str() != s || *cid != id)
            {
                let key = (s.to_owned(), id);
                if !seen.insert(key.clone()) {
                    return Err(session
                        .error(i, format!("trial {s}/{id} again: rows must be sorted by (session, trial_id, probe_index)"))
                        .into());
                }
                flush(current.replace(key), std::mem::take(&mut rows), &mut counts)?;
            }
            let probe_index = probe.get(i)?;
            if rows.last().is_some_and(|r| r.probe_index >= probe_index) {
                return Err(probe
                    .error(i, "probe_index not increasing within the trial")
                    .into());
            }
            let in_segment = match segment.opt(i) {
                None => None,
                Some(seg) => Some((
                    seg,
                    Observation {
                        probe_index,
                        contact_set: set.parse::<ContactSet>(i)?,
                        epsilon: epsilon.get(i)?,
                        epsilon_dot: epsilon_dot.get(i)?,
                        converged: converged.get(i)?,
                    },
                )),
            };
            rows.push(ProbeRow {
                probe_index,
                in_segment,
            });
        }
    }
    flush(current.take(), rows, &mut counts)?;
    Ok(counts)
}

/// The dataset's manifest (an error when there is none).
pub fn manifest(dir: &Path) -> Result<Manifest, OfflineError> {
    Manifest::read(dir)?.ok_or_else(|| OfflineError::NoManifest {
        dir: dir.to_owned(),
    })
}

/// The controller settings the dataset's sources were recorded with (their `graspbag` metadata
/// records' `controller`), when every source that has a record states the same ones; `None`
/// when no source has one, or they disagree.
pub fn manifest_controller(
    dir: &Path,
) -> Result<Option<grasp::controller::ControllerSettings>, OfflineError> {
    let mut found = None;
    for source in &manifest(dir)?.sources {
        let c = source
            .metadata
            .as_ref()
            .and_then(|m| m.get("controller"))
            .unwrap_or(&serde_json::Value::Null);
        if c.is_null() {
            continue;
        }
        // The record's values as JSON objects, or as the JSON text the MCAP record holds.
        let parsed = match c.as_str() {
            Some(text) => serde_json::from_str(text),
            None => serde_json::from_value(c.clone()),
        };
        let Ok(c) = parsed else {
            return Ok(None);
        };
        match found {
            None => found = Some(c),
            Some(f) if f == c => {}
            Some(_) => return Ok(None),
        }
    }
    Ok(found)
}

/// What [`learn_dataset`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineRun {
    /// The learned policy (first controller random, controller settings unstated: the caller
    /// adds those it knows, from the dataset's metadata).
    pub policy: PolicyFile,
    /// The trials read.
    pub log: LogCounts,
    /// Transitions from the log.
    pub transitions_log: usize,
    /// Transitions from re-probing.
    pub transitions_reprobe: usize,
    /// Re-probing's counts.
    pub reprobe: ReprobeCounts,
    /// Distinct states in the Q-table.
    pub states: usize,
    /// Batch learning's report.
    pub batch: BatchReport,
}

/// The default cap on re-probes per logged trial (module docs); see docs/results.md (Offline
/// learning).
pub const DEFAULT_MAX_REPROBES_PER_TRIAL: usize = 12;

/// Where and how much to re-probe (module docs).
#[derive(Clone, Copy)]
pub struct Reprobing<'a> {
    /// The sessions that can be re-probed.
    pub sessions: &'a Reprobers,
    /// At most this many re-probes per logged trial, the earliest decision points first.
    pub max_per_trial: usize,
}

/// One session's re-prober, or why it has none, and its logged trials by trial id.
pub struct SessionReprober {
    /// The re-prober (the session's world), or why the session cannot be re-probed.
    pub reprober: Result<Box<dyn Reprober>, ReprobeError>,
    /// The session's trials, as logged.
    pub trials: HashMap<u32, LoggedTrial>,
}

/// The sessions that can be re-probed, by session name.
pub type Reprobers = HashMap<String, SessionReprober>;

/// What re-probing did.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct ReprobeCounts {
    /// Logged trials that could be re-probed.
    pub trials: usize,
    /// Logged trials that could not, by reason: a [`ReprobeError::name`] ("no_world",
    /// "unknown_object", …), or "no_recording" when the dataset's recordings do not hold the
    /// trial.
    pub not_reprobable: BTreeMap<String, usize>,
    /// Re-probes run.
    pub reprobes: usize,
    /// Re-probes the re-prober refused.
    pub failed: usize,
    /// Re-probes left out by the per-trial cap.
    pub capped: usize,
}

/// The re-probed transitions of one logged trial (module docs).
fn reprobe_trial(
    steps: &[(Observation, Option<Action>)],
    logged: &LoggedTrial,
    reprober: &dyn Reprober,
    estimator: &Estimator,
    max_reprobes: usize,
    counts: &mut ReprobeCounts,
    out: &mut Vec<Transition>,
) {
    counts.trials += 1;
    let mut tracker = DecisionTracker::new();
    let mut done = 0;
    for (obs, action) in steps {
        let decision = tracker.observe(estimator, obs);
        if let Some(Action::Switch(_)) = action {
            tracker.switched();
        }
        let (Some(decision), Some(taken)) = (decision, action) else {
            continue;
        };
        for alternative in decision.legal_actions() {
            if alternative == *taken {
                continue;
            }
            if done == max_reprobes {
                counts.capped += 1;
                continue;
            }
            done += 1;
            let mut policy = Explore::new();
            match reprober.reprobe(logged, obs.probe_index, alternative, &mut policy) {
                Ok(record) => {
                    counts.reprobes += 1;
                    out.extend(transitions_from_reprobe(
                        &record,
                        obs.probe_index,
                        estimator,
                    ));
                }
                Err(_) => counts.failed += 1,
            }
        }
    }
}

/// Learns a policy from the logged transitions of the dataset in `dir` under `models`, plus
/// the re-probed ones of the trials `reprobing` can continue (module docs; `None`: logged
/// transitions only); `seed` is recorded in the provenance (batch learning itself draws
/// nothing).
pub fn learn_dataset(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    batch: &BatchSettings,
    seed: u64,
    reprobing: Option<Reprobing<'_>>,
) -> Result<OfflineRun, OfflineError> {
    let manifest = manifest(dir)?;
    let estimator = Estimator::new(models, settings.estimator);
    let mut transitions: Vec<Transition> = Vec::new();
    let mut reprobed: Vec<Transition> = Vec::new();
    let mut reprobe = ReprobeCounts::default();
    let log = for_each_logged_trial::<OfflineError>(dir, |trial| {
        if let Some(reprobing) = reprobing {
            let session = reprobing.sessions.get(&trial.session);
            let logged = session.and_then(|s| s.trials.get(&trial.trial_id));
            let refused = match (session, logged) {
                (Some(s), Some(logged)) => match &s.reprober {
                    Err(e) => Some(e.name()),
                    Ok(_) if logged.object.is_none() => Some("unknown_object"),
                    Ok(reprober) => {
                        reprobe_trial(
                            &trial.steps,
                            logged,
                            reprober.as_ref(),
                            &estimator,
                            reprobing.max_per_trial,
                            &mut reprobe,
                            &mut reprobed,
                        );
                        None
                    }
                },
                _ => Some("no_recording"),
            };
            if let Some(reason) = refused {
                *reprobe.not_reprobable.entry(reason.to_owned()).or_default() += 1;
            }
        }
        transitions.extend(transitions_from_steps(
            trial.steps,
            trial.score,
            &estimator,
            Source::Log,
            0,
        ));
        Ok(())
    })?;
    let n_log = transitions.len();
    let n_reprobe = reprobed.len();
    transitions.extend(reprobed);
    let (table, report) = learn_batch(&transitions, &settings.q, batch);
    let states = table.len();
    let mut counts = BTreeMap::from([
        ("trials".to_owned(), log.trials as u64),
        ("transitions_log".to_owned(), n_log as u64),
        ("transitions_reprobe".to_owned(), n_reprobe as u64),
        ("states".to_owned(), states as u64),
        ("sources".to_owned(), manifest.sources.len() as u64),
    ]);
    if let Some(r) = reprobing {
        counts.insert("max_reprobes_per_trial".to_owned(), r.max_per_trial as u64);
    }
    let provenance = Provenance {
        method: "offline".into(),
        dataset_sha256: Some(dataset_sha256(manifest.source_ids())),
        seeds: BTreeMap::from([("learn".to_owned(), seed)]),
        counts,
    };
    let policy = PolicyFile::learned(
        FirstController::Random,
        models.clone(),
        settings.estimator,
        table,
        settings.q,
    )
    .with_provenance(provenance);
    Ok(OfflineRun {
        policy,
        log,
        transitions_log: n_log,
        transitions_reprobe: n_reprobe,
        reprobe,
        states,
        batch: report,
    })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use std::fs::File;

    use arrow_array::{ArrayRef, RecordBatch};
    use arrow_schema::{Field, Schema};
    use parquet::arrow::ArrowWriter;

    use super::*;

    /// Writes a table of the given columns (a subset of §4's: the reader needs no more).
    fn write(dir: &Path, file: &str, columns: Vec<(&str, ArrayRef)>) {
        let schema = Schema::new(
            columns
                .iter()
                .map(|(n, a)| Field::new(*n, a.data_type().clone(), true))
                .collect::<Vec<_>>(),
        );
        let batch = RecordBatch::try_new(
            Arc::new(schema),
            columns.into_iter().map(|(_, a)| a).collect(),
        )
        .unwrap();
        let f = File::create(dir.join(file)).unwrap();
        let mut w = ArrowWriter::try_new(f, batch.schema(), None).unwrap();
        w.write(&batch).unwrap();
        w.close().unwrap();
    }

    fn strs(v: &[Option<&str>]) -> ArrayRef {
        Arc::new(StringArray::from(v.to_vec()))
    }
    fn u32s(v: &[u32]) -> ArrayRef {
        Arc::new(UInt32Array::from(v.to_vec()))
    }
    fn i32s(v: &[Option<i32>]) -> ArrayRef {
        Arc::new(Int32Array::from(v.to_vec()))
    }
    fn f64s(v: &[f64]) -> ArrayRef {
        Arc::new(Float64Array::from(v.to_vec()))
    }
    fn bools(v: &[bool]) -> ArrayRef {
        Arc::new(BooleanArray::from(v.to_vec()))
    }

    /// Two trials of session "s": trial 0 runs T1 (probes 0–3, converged at 3) then T12
    /// (probes 4–5, converged at 5, terminated); trial 1 runs 12 from probe 1 (probe 0 outside
    /// every segment) and is aborted; trial 2 has no ENDED.
    fn dataset() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write(
            d,
            TRIALS_FILE,
            vec![
                ("session", strs(&[Some("s"), Some("s"), Some("s")])),
                ("trial_id", u32s(&[0, 1, 2])),
                ("object_label", strs(&[Some("cube"), Some(""), None])),
                (
                    "end_reason",
                    strs(&[Some("terminated"), Some("aborted"), None]),
                ),
                ("score", f64s(&[0.9, f64::NAN, f64::NAN])),
            ],
        );
        write(
            d,
            SEGMENTS_FILE,
            vec![
                ("session", strs(&[Some("s"); 4])),
                ("trial_id", u32s(&[0, 0, 1, 2])),
                ("segment", i32s(&[Some(0), Some(1), Some(0), Some(0)])),
                (
                    "contact_set",
                    strs(&[Some("T1"), Some("T12"), Some("12"), Some("T2")]),
                ),
                ("converged", bools(&[true, true, true, false])),
            ],
        );
        let nan = f64::NAN;
        write(
            d,
            PROBES_FILE,
            vec![
                ("session", strs(&[Some("s"); 10])),
                ("trial_id", u32s(&[0, 0, 0, 0, 0, 0, 1, 1, 1, 2])),
                ("probe_index", u32s(&[0, 1, 2, 3, 4, 5, 0, 1, 2, 0])),
                (
                    "segment",
                    i32s(&[
                        Some(0),
                        Some(0),
                        Some(0),
                        Some(0),
                        Some(1),
                        Some(1),
                        None,
                        Some(0),
                        Some(0),
                        Some(0),
                    ]),
                ),
                (
                    "contact_set",
                    strs(&[
                        Some("T1"),
                        Some("T1"),
                        Some("T1"),
                        Some("T1"),
                        Some("T12"),
                        Some("T12"),
                        None,
                        Some("12"),
                        Some("12"),
                        Some("T2"),
                    ]),
                ),
                (
                    "epsilon",
                    f64s(&[1.0, 0.6, 0.4, 0.395, 0.3, 0.295, nan, 0.5, 0.49, 0.7]),
                ),
                (
                    "epsilon_dot",
                    f64s(&[nan, -0.4, -0.2, -0.005, nan, -0.005, nan, nan, -0.01, nan]),
                ),
                (
                    "converged",
                    bools(&[
                        false, false, false, true, false, true, false, false, true, false,
                    ]),
                ),
            ],
        );
        dir
    }

    #[test]
    fn converged_segments_carry_their_finite_observations_and_labels() {
        let dir = dataset();
        let data = read_segments(dir.path()).unwrap();
        assert_eq!(
            data.counts,
            SegmentCounts {
                trials: 3,
                segments: 4,
                converged: 3,
                labelled: 2
            }
        );
        let s = &data.segments;
        assert_eq!(s.len(), 3);
        assert_eq!(s[0].controller, ContactSet::T1);
        assert_eq!(s[0].label.as_deref(), Some("cube"));
        assert_eq!(
            s[0].observations,
            vec![(0.6, -0.4), (0.4, -0.2), (0.395, -0.005)]
        );
        assert_eq!(s[1].observations, vec![(0.295, -0.005)]);
        assert_eq!(s[2].controller, ContactSet::F12);
        assert_eq!(s[2].label, None, "\"\" is unknown");
        assert_eq!(s[2].observations, vec![(0.49, -0.01)]);

        let report = fit_dataset(
            dir.path(),
            &FitSettings::default(),
            &MergeSettings::default(),
        )
        .unwrap();
        assert_eq!(report.models.counts.before, 1, "one segment has 3 pairs");
        assert_eq!(report.per_controller[&ContactSet::T1].before, 1);
        assert_eq!(report.per_controller[&ContactSet::T12].after, 0);
    }

    #[test]
    fn the_logs_choices_are_read_back_by_2a() {
        let dir = dataset();
        let mut trials = Vec::new();
        let counts = for_each_logged_trial::<OfflineError>(dir.path(), |t| {
            trials.push(t);
            Ok(())
        })
        .unwrap();
        assert_eq!(
            counts,
            LogCounts {
                trials: 1,
                skipped: 2,
                probes: 6
            }
        );
        let actions: Vec<Option<Action>> = trials[0].steps.iter().map(|s| s.1).collect();
        assert_eq!(
            actions,
            [
                Some(Action::Keep),
                Some(Action::Keep),
                Some(Action::Keep),
                Some(Action::Switch(ContactSet::T12)),
                Some(Action::Keep),
                Some(Action::Terminate),
            ]
        );
        assert!(trials[0].steps[3].0.converged);
        assert_eq!(trials[0].label.as_deref(), Some("cube"));
    }

    #[test]
    fn the_last_probe_asks_no_action() {
        let row = |k, converged| ProbeRow {
            probe_index: k,
            in_segment: Some((
                0,
                Observation {
                    probe_index: k,
                    contact_set: ContactSet::T2,
                    epsilon: 0.1,
                    epsilon_dot: -0.001,
                    converged,
                },
            )),
        };
        let steps = steps_of(
            vec![row(48, false), row(49, true)],
            Some(EndReason::Terminated),
        );
        assert_eq!(steps[0].1, Some(Action::Keep));
        assert_eq!(steps[1].1, None);
        let steps = steps_of(vec![row(7, false)], Some(EndReason::ProbeLimit));
        assert_eq!(steps[0].1, None);
    }

    #[test]
    fn errors_name_the_file_and_the_column() {
        let dir = dataset();
        // A missing table.
        std::fs::remove_file(dir.path().join(SEGMENTS_FILE)).unwrap();
        let e = read_segments(dir.path()).unwrap_err().to_string();
        assert!(e.contains("segments.parquet"), "{e}");
        // A retyped column.
        write(
            dir.path(),
            SEGMENTS_FILE,
            vec![
                ("session", strs(&[Some("s")])),
                ("trial_id", u32s(&[0])),
                ("segment", u32s(&[0])),
                ("contact_set", strs(&[Some("T1")])),
                ("converged", bools(&[true])),
            ],
        );
        let e = read_segments(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("segments.parquet") && e.contains("column segment") && e.contains("int32"),
            "{e}"
        );
        // A missing column.
        write(
            dir.path(),
            TRIALS_FILE,
            vec![("session", strs(&[Some("s")])), ("trial_id", u32s(&[0]))],
        );
        let e = read_segments(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("trials.parquet") && e.contains("column object_label"),
            "{e}"
        );
    }

    #[test]
    fn a_bad_value_names_its_row() {
        let dir = dataset();
        write(
            dir.path(),
            SEGMENTS_FILE,
            vec![
                ("session", strs(&[Some("s"), Some("s")])),
                ("trial_id", u32s(&[0, 0])),
                ("segment", i32s(&[Some(0), Some(1)])),
                ("contact_set", strs(&[Some("T1"), Some("T3")])),
                ("converged", bools(&[true, true])),
            ],
        );
        let e = read_segments(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("row 1") && e.contains("contact_set") && e.contains("T3"),
            "{e}"
        );
    }
}

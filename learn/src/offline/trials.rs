//! the trials table as offline learning reads it: each trial's object label, end reason and score,
//! by (session, trial id) — what both the fit's segments ([`super::read_segments`]) and the
//! logged trials ([`super::for_each_logged_trial`]) need of a trial — and the checks that the
//! three tables refer to each other ([`References`]).
//!
//! A score outside [0, 1] (§3: max(0, 1 − μ0); NaN when unknown) is refused, naming its row, and
//! so is a (session, trial id) listed twice. While the probes are streamed, [`References`]
//! refuses a probe row whose trial has no row in the trials table, a probe in a segment that
//! the segments table lacks or gives to another controller; at the end, a segment that no probe row
//! names and a trial whose `n_probes` is not its number of probe rows. Each error names the file
//! and the row.

use std::cell::Cell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    BooleanArray, FixedSizeListArray, Float64Array, Int32Array, ListArray, StringArray, UInt32Array,
};
use grasp::contact::ContactSet;
use grasp::math::pose_from_xyz_quaternion;
use grasp::trial::ObjectInfo;
use schemas::dataset::{Col, Table, TableKind};

use super::OfflineError;

/// A trial's row of the trials table, as learning needs it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TrialOutcome {
    pub(super) label: Option<String>,
    pub(super) end_reason: Option<String>,
    pub(super) score: f64,
    /// Its object, when asked for ([`References::read`]) and known (a label that is not "").
    pub(super) object: Option<ObjectInfo>,
    /// Its part of the trials table, and its row there.
    at: Row,
    /// Its `n_probes`.
    n_probes: u32,
    /// The probe rows seen so far ([`References::probe`]).
    seen: Cell<u32>,
}

/// A row of a table: its part and its row within it.
type Row = (Arc<Path>, u64);

/// (session, trial id) → what is known of the trial.
pub(super) type Trials = HashMap<String, HashMap<u32, TrialOutcome>>;

pub(super) struct TrialsTable {
    pub(super) trials: Trials,
    /// The table's directory, to name it.
    pub(super) path: PathBuf,
}

/// Reads the trials table; each trial's object too when `objects`.
pub(super) fn read_trials(dir: &Path, objects: bool) -> Result<TrialsTable, OfflineError> {
    let mut columns = vec![
        "session",
        "trial_id",
        "object_label",
        "n_probes",
        "end_reason",
        "score",
    ];
    if objects {
        columns.extend(["object_dimensions", "object_pose", "object_mesh_uri"]);
    }
    let mut table = Table::open(dir, TableKind::Trials, &columns)?;
    let mut trials: Trials = HashMap::new();
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let part: Arc<Path> = Arc::from(batch.path());
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let label = batch.column::<StringArray>("object_label", "utf8")?;
        let n_probes = batch.column::<UInt32Array>("n_probes", "uint32")?;
        let end = batch.column::<StringArray>("end_reason", "utf8")?;
        let score_col = batch.column::<Float64Array>("score", "double")?;
        let object_columns = match objects {
            false => None,
            true => Some((
                batch.column::<ListArray>("object_dimensions", "list<double>")?,
                batch.column::<FixedSizeListArray>("object_pose", "fixed_size_list<double, 7>")?,
                batch.column::<StringArray>("object_mesh_uri", "utf8")?,
            )),
        };
        for i in 0..batch.rows() {
            let s = session.str(i)?;
            let score = score_col.get(i)?;
            if !(score.is_nan() || (0.0..=1.0).contains(&score)) {
                return Err(score_col
                    .error(
                        i,
                        format!(
                            "score {score:e} is outside [0, 1] (docs/design.md §3: \
                             max(0, 1 − μ0), NaN when unknown)"
                        ),
                    )
                    .into());
            }
            let known = label.opt(i).filter(|l| !l.is_empty());
            let object = match (&object_columns, known) {
                (Some((dimensions, pose, mesh_uri)), Some(known)) => Some(ObjectInfo {
                    label: known.to_owned(),
                    dimensions: dimensions.doubles(i)?,
                    pose: pose_from_xyz_quaternion(pose.doubles::<7>(i)?),
                    mesh_uri: mesh_uri.str(i)?.to_owned(),
                }),
                _ => None,
            };
            let outcome = TrialOutcome {
                label: known.map(str::to_owned),
                object,
                end_reason: end.opt(i).map(str::to_owned),
                score,
                at: (part.clone(), batch.row(i)),
                n_probes: n_probes.get(i)?,
                seen: Cell::new(0),
            };
            let id = trial.get(i)?;
            let of_session = match trials.get_mut(s) {
                Some(m) => m,
                None => trials.entry(s.to_owned()).or_default(),
            };
            if let Some(first) = of_session.get(&id) {
                return Err(trial
                    .error(
                        i,
                        format!(
                            "trial {s}/{id} again (first at {} row {})",
                            first.at.0.display(),
                            first.at.1
                        ),
                    )
                    .into());
            }
            of_session.insert(id, outcome);
        }
    }
    Ok(TrialsTable {
        trials,
        path: dir.join(TableKind::Trials.name()),
    })
}

/// A row of the segments table, as the cross-references need it.
#[derive(Debug, Clone)]
pub(super) struct SegmentEntry {
    /// The controller.
    pub(super) controller: ContactSet,
    /// Whether it converged.
    pub(super) converged: bool,
    /// Its first and last probe, when asked for ([`References::read`]).
    pub(super) probes_from: Option<(u32, u32)>,
    /// Whatever the reader attaches (the fit: the index of its observations).
    pub(super) slot: Option<usize>,
    at: Row,
    probes: Cell<u32>,
}

/// The cross-references of a dataset's three tables (module docs): the trials, and the segments
/// by (session, (trial id, segment)).
pub(super) struct References {
    pub(super) trials: TrialsTable,
    segments: HashMap<String, HashMap<(u32, i32), SegmentEntry>>,
    segments_path: PathBuf,
    /// Rows of the segments table.
    pub(super) segment_rows: usize,
}

impl References {
    /// Reads the trials table and the segments table, with what rebuilding the trials' logs
    /// needs when `logs` (each trial's object, each segment's probes); `attach` gives each
    /// segment's [`SegmentEntry::slot`] (it sees the session, the trial and the entry).
    pub(super) fn read(
        dir: &Path,
        logs: bool,
        mut attach: impl FnMut(&str, &TrialOutcome, &SegmentEntry) -> Option<usize>,
    ) -> Result<References, OfflineError> {
        let trials = read_trials(dir, logs)?;
        let mut segments: HashMap<String, HashMap<(u32, i32), SegmentEntry>> = HashMap::new();
        let mut columns = vec!["session", "trial_id", "segment", "contact_set", "converged"];
        if logs {
            columns.extend(["first_probe", "last_probe"]);
        }
        let mut table = Table::open(dir, TableKind::Segments, &columns)?;
        let mut rows = 0usize;
        while let Some(batch) = table.next_batch() {
            let batch = batch?;
            let part: Arc<Path> = Arc::from(batch.path());
            let session = batch.column::<StringArray>("session", "utf8")?;
            let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
            let segment = batch.column::<Int32Array>("segment", "int32")?;
            let set = batch.column::<StringArray>("contact_set", "utf8")?;
            let converged = batch.column::<BooleanArray>("converged", "bool")?;
            let probe_columns = match logs {
                false => None,
                true => Some((
                    batch.column::<UInt32Array>("first_probe", "uint32")?,
                    batch.column::<UInt32Array>("last_probe", "uint32")?,
                )),
            };
            for i in 0..batch.rows() {
                let (s, id, seg) = (session.str(i)?, trial.get(i)?, segment.get(i)?);
                let probes_from = match &probe_columns {
                    None => None,
                    Some((first, last)) => {
                        let (first_probe, last_probe) = (first.get(i)?, last.get(i)?);
                        if first_probe > last_probe {
                            return Err(last
                                .error(i, format!("before first_probe {first_probe}"))
                                .into());
                        }
                        Some((first_probe, last_probe))
                    }
                };
                let mut entry = SegmentEntry {
                    controller: set.parse::<ContactSet>(i)?,
                    converged: converged.get(i)?,
                    probes_from,
                    slot: None,
                    at: (part.clone(), batch.row(i)),
                    probes: Cell::new(0),
                };
                rows += 1;
                let outcome = trials.trials.get(s).and_then(|m| m.get(&id));
                let Some(outcome) = outcome else {
                    return Err(no_trial(&trial, i, s, id, &trials.path));
                };
                let of_session = match segments.get_mut(s) {
                    Some(m) => m,
                    None => segments.entry(s.to_owned()).or_default(),
                };
                if let Some(first) = of_session.get(&(id, seg)) {
                    return Err(segment
                        .error(
                            i,
                            format!(
                                "segment {seg} of trial {s}/{id} again (first at {} row {})",
                                first.at.0.display(),
                                first.at.1
                            ),
                        )
                        .into());
                }
                entry.slot = attach(s, outcome, &entry);
                of_session.insert((id, seg), entry);
            }
        }
        Ok(References {
            trials,
            segments,
            segments_path: dir.join(TableKind::Segments.name()),
            segment_rows: rows,
        })
    }

    /// The trial of a probe row (`trial`'s row `i`, of session `s`, trial `id`), and the segment
    /// it names (`segment`, with the probe's `contact_set`), counted as seen; an error naming
    /// the probe row when either is missing or the contact sets disagree.
    pub(super) fn probe(
        &self,
        trial: &Col<'_, UInt32Array>,
        i: usize,
        (s, id): (&str, u32),
        segment: Option<(i32, ContactSet, &Col<'_, StringArray>)>,
    ) -> Result<(&TrialOutcome, Option<&SegmentEntry>), OfflineError> {
        let Some(outcome) = self.trials.trials.get(s).and_then(|m| m.get(&id)) else {
            return Err(no_trial(trial, i, s, id, &self.trials.path));
        };
        outcome.seen.set(outcome.seen.get().saturating_add(1));
        let Some((seg, c, set)) = segment else {
            return Ok((outcome, None));
        };
        let Some(entry) = self.segments.get(s).and_then(|m| m.get(&(id, seg))) else {
            return Err(set
                .error(
                    i,
                    format!(
                        "segment {seg} of trial {s}/{id} has no row in {}",
                        self.segments_path.display()
                    ),
                )
                .into());
        };
        if c != entry.controller {
            return Err(set
                .error(
                    i,
                    format!(
                        "{c}, but {} gives segment {seg} of this trial to {}",
                        self.segments_path.display(),
                        entry.controller
                    ),
                )
                .into());
        }
        entry.probes.set(entry.probes.get().saturating_add(1));
        Ok((outcome, Some(entry)))
    }

    /// After every probe row: a segment that no probe names, or a trial whose `n_probes` is not
    /// its number of probe rows, is an error naming its row (the first such, by row).
    pub(super) fn finish(&self) -> Result<(), OfflineError> {
        let lonely = self
            .segments
            .iter()
            .flat_map(|(s, m)| m.iter().map(move |(k, e)| (s, k, e)))
            .filter(|(_, _, e)| e.probes.get() == 0)
            .min_by_key(|(_, _, e)| e.at.clone());
        if let Some((s, (id, seg), e)) = lonely {
            return Err(schemas::error::Error::Value {
                path: e.at.0.to_path_buf(),
                row: e.at.1,
                column: "segment",
                what: format!("segment {seg} of trial {s}/{id} has no probe row"),
            }
            .into());
        }
        let miscounted = self
            .trials
            .trials
            .iter()
            .flat_map(|(s, m)| m.iter().map(move |(id, t)| (s, id, t)))
            .filter(|(_, _, t)| t.seen.get() != t.n_probes)
            .min_by_key(|(_, _, t)| t.at.clone());
        if let Some((s, id, t)) = miscounted {
            return Err(schemas::error::Error::Value {
                path: t.at.0.to_path_buf(),
                row: t.at.1,
                column: "n_probes",
                what: format!(
                    "trial {s}/{id} has n_probes {} but {} probe rows",
                    t.n_probes,
                    t.seen.get()
                ),
            }
            .into());
        }
        Ok(())
    }
}

/// A row naming a trial that the trials table lacks.
fn no_trial(col: &Col<'_, UInt32Array>, i: usize, s: &str, id: u32, trials: &Path) -> OfflineError {
    col.error(
        i,
        format!("trial {s}/{id} has no row in {}", trials.display()),
    )
    .into()
}

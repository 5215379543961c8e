//! the trials table as offline learning reads it: each trial's object label, end reason and score,
//! by trial id — what both the fit's segments ([`super::read_segments`]) and the logged trials
//! ([`super::for_each_logged_trial`]) need of a trial — and the checks that the three tables
//! refer to each other ([`References`]), one source at a time ([`for_each_source`]).
//!
//! Every part holds the rows of its own source's session (docs/design.md §4): a row of another
//! session is refused, so a trial or a segment can be looked for in its own source's parts alone,
//! and memory holds one source's rows. A score outside [0, 1] (§3: max(0, 1 − μ0); NaN when
//! unknown) is refused, naming its row, and so is a trial id listed twice. While the probes are
//! streamed, [`References`] refuses a probe row whose trial has no row in the trials table, a
//! probe in a segment that the segments table lacks or gives to another controller; at the end
//! of the source, a segment that no probe row names and a trial whose `n_probes` is not its
//! number of probe rows. Each error names the file and the row.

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
use schemas::dataset::{Batch, Col, Dataset, SourceEntry, Table, TableKind};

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

/// The rows of one source's trials part, by trial id ([`References::read`]).
fn read_trials(
    part: &Path,
    session: &str,
    objects: bool,
) -> Result<HashMap<u32, TrialOutcome>, OfflineError> {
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
    let mut table = Table::from_parts(TableKind::Trials, vec![part.to_owned()], &columns)?;
    let mut trials: HashMap<u32, TrialOutcome> = HashMap::new();
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let part: Arc<Path> = Arc::from(batch.path());
        let session_col = batch.column::<StringArray>("session", "utf8")?;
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
            of_session(&session_col, i, session)?;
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
            if let Some(first) = trials.get(&id) {
                return Err(trial
                    .error(
                        i,
                        format!(
                            "trial {session}/{id} again (first at {} row {})",
                            first.at.0.display(),
                            first.at.1
                        ),
                    )
                    .into());
            }
            trials.insert(id, outcome);
        }
    }
    Ok(trials)
}

/// Checks that row `i` of a part (its `session` column) is of the part's source, `session`:
/// a part holds the rows of its source's session alone (docs/design.md §4).
pub(super) fn of_session(
    column: &Col<'_, StringArray>,
    i: usize,
    session: &str,
) -> Result<(), OfflineError> {
    let s = column.str(i)?;
    if s != session {
        return Err(column
            .error(
                i,
                format!(
                    "session {s:?} in a part of session {session:?} (a part holds its own \
                     source's rows)"
                ),
            )
            .into());
    }
    Ok(())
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
    at: Row,
    probes: Cell<u32>,
}

/// The cross-references of one source's parts of the three tables (module docs): its trials,
/// and its segments by (trial id, segment). Each source is read apart ([`for_each_source`]), so
/// memory holds the rows of one source, not of the dataset.
pub(super) struct References {
    /// The source's session.
    pub(super) session: String,
    /// Its trials, by trial id.
    pub(super) trials: HashMap<u32, TrialOutcome>,
    trials_path: PathBuf,
    segments: HashMap<(u32, i32), SegmentEntry>,
    segments_path: PathBuf,
    /// Rows of its segments part.
    pub(super) segment_rows: usize,
}

/// The columns of a probes batch that say whose each row is: its session, trial, segment and
/// contact set ([`References::probe`]).
pub(super) struct ProbeKeys<'a> {
    session: Col<'a, StringArray>,
    trial: Col<'a, UInt32Array>,
    segment: Col<'a, Int32Array>,
    set: Col<'a, StringArray>,
}

impl<'a> ProbeKeys<'a> {
    /// The key columns of `batch`.
    pub(super) fn of(batch: &'a Batch<'_>) -> Result<ProbeKeys<'a>, schemas::error::Error> {
        Ok(ProbeKeys {
            session: batch.column::<StringArray>("session", "utf8")?,
            trial: batch.column::<UInt32Array>("trial_id", "uint32")?,
            segment: batch.column::<Int32Array>("segment", "int32")?,
            set: batch.column::<StringArray>("contact_set", "utf8")?,
        })
    }

    /// The session column (to name a row in an error).
    pub(super) fn session(&self) -> &Col<'a, StringArray> {
        &self.session
    }
}

/// Whose a probe row is ([`References::probe`]).
pub(super) struct ProbeOf<'r> {
    /// Its trial.
    pub(super) trial_id: u32,
    /// The segment it names: its ordinal and its row of the segments table (whose controller is
    /// the probe's `contact_set`).
    pub(super) segment: Option<(i32, &'r SegmentEntry)>,
}

/// Streams the dataset in `dir` one source at a time, in manifest (session) order: reads the
/// source's trials and segments parts ([`References::read`], with `logs` as there), hands them to `f` with the source's probes part opened for `columns`, and then checks
/// that every segment and trial of the source was seen ([`References::finish`]). The dataset is
/// opened (its manifest and parts checked) once.
pub(super) fn for_each_source<E: From<OfflineError> + From<schemas::error::Error>>(
    dir: &Path,
    logs: bool,
    columns: &[&'static str],
    mut f: impl FnMut(&References, Table) -> Result<(), E>,
) -> Result<(), E> {
    let dataset = Dataset::open(dir)?;
    for source in &dataset.manifest().sources {
        let refs = References::read(&dataset, source, logs)?;
        let probes = Table::from_parts(
            TableKind::Probes,
            vec![dataset.part_path(TableKind::Probes, source)],
            columns,
        )?;
        f(&refs, probes)?;
        refs.finish()?;
    }
    Ok(())
}

impl References {
    /// Reads `source`'s parts of the trials table and the segments table, with what rebuilding
    /// the trials' logs needs when `logs` (each trial's object, each segment's probes).
    pub(super) fn read(
        dataset: &Dataset,
        source: &SourceEntry,
        logs: bool,
    ) -> Result<References, OfflineError> {
        let session = source.session.as_str();
        let trials_path = dataset.part_path(TableKind::Trials, source);
        let trials = read_trials(&trials_path, session, logs)?;
        let mut segments: HashMap<(u32, i32), SegmentEntry> = HashMap::new();
        let mut columns = vec!["session", "trial_id", "segment", "contact_set", "converged"];
        if logs {
            columns.extend(["first_probe", "last_probe"]);
        }
        let segments_path = dataset.part_path(TableKind::Segments, source);
        let mut table =
            Table::from_parts(TableKind::Segments, vec![segments_path.clone()], &columns)?;
        let mut rows = 0usize;
        while let Some(batch) = table.next_batch() {
            let batch = batch?;
            let part: Arc<Path> = Arc::from(batch.path());
            let session_col = batch.column::<StringArray>("session", "utf8")?;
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
                of_session(&session_col, i, session)?;
                let (id, seg) = (trial.get(i)?, segment.get(i)?);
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
                let entry = SegmentEntry {
                    controller: set.parse::<ContactSet>(i)?,
                    converged: converged.get(i)?,
                    probes_from,
                    at: (part.clone(), batch.row(i)),
                    probes: Cell::new(0),
                };
                rows += 1;
                if !trials.contains_key(&id) {
                    return Err(no_trial(&trial, i, session, id, &trials_path));
                }
                if let Some(first) = segments.get(&(id, seg)) {
                    return Err(segment
                        .error(
                            i,
                            format!(
                                "segment {seg} of trial {session}/{id} again (first at {} row {})",
                                first.at.0.display(),
                                first.at.1
                            ),
                        )
                        .into());
                }
                segments.insert((id, seg), entry);
            }
        }
        Ok(References {
            session: session.to_owned(),
            trials,
            trials_path,
            segments,
            segments_path,
            segment_rows: rows,
        })
    }

    /// The source's segments, each with its (trial id, segment), in the order of their rows.
    pub(super) fn segments_by_row(&self) -> Vec<(&(u32, i32), &SegmentEntry)> {
        let mut segments: Vec<_> = self.segments.iter().collect();
        segments.sort_by_key(|(_, e)| e.at.1);
        segments
    }

    /// Whose probe row `i` of `keys` is: its trial and the segment it names (with the probe's
    /// `contact_set`), both counted as seen; an error naming the probe row when it is of another
    /// session, when the trial or the segment is missing, or when the contact sets disagree.
    pub(super) fn probe(
        &self,
        keys: &ProbeKeys<'_>,
        i: usize,
    ) -> Result<ProbeOf<'_>, OfflineError> {
        let ProbeKeys {
            session,
            trial,
            segment,
            set,
        } = keys;
        let named = match segment.opt(i) {
            Some(seg) => Some((seg, set.parse::<ContactSet>(i)?)),
            None => None,
        };
        of_session(session, i, &self.session)?;
        let (s, id) = (self.session.as_str(), trial.get(i)?);
        let Some(outcome) = self.trials.get(&id) else {
            return Err(no_trial(trial, i, s, id, &self.trials_path));
        };
        outcome.seen.set(outcome.seen.get().saturating_add(1));
        let Some((seg, c)) = named else {
            return Ok(ProbeOf {
                trial_id: id,
                segment: None,
            });
        };
        let Some(entry) = self.segments.get(&(id, seg)) else {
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
        Ok(ProbeOf {
            trial_id: id,
            segment: Some((seg, entry)),
        })
    }

    /// After every probe row of the source: a segment that no probe names, or a trial whose
    /// `n_probes` is not its number of probe rows, is an error naming its row (the first such,
    /// by row).
    pub(super) fn finish(&self) -> Result<(), OfflineError> {
        let s = &self.session;
        let lonely = self
            .segments
            .iter()
            .filter(|(_, e)| e.probes.get() == 0)
            .min_by_key(|(_, e)| e.at.clone());
        if let Some(((id, seg), e)) = lonely {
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
            .iter()
            .filter(|(_, t)| t.seen.get() != t.n_probes)
            .min_by_key(|(_, t)| t.at.clone());
        if let Some((id, t)) = miscounted {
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

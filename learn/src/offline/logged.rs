//! The logged trials of a dataset for learning (`graspbag learn`): each usable trial's in-segment
//! probes as (observation, action) pairs, the log's choices read back by docs/design.md §2a
//! through [`grasp::log::Timeline`], streamed one trial at a time ([`for_each_logged_trial`]);
//! with each trial's [`LoggedTrial`] rebuilt from the tables for re-probing
//! ([`for_each_logged_trial_with_logs`]).
//!
//! A rebuilt log is the one ingest's trial reader reads from the recording: the probes table's
//! rows give the recorded probes and their contacts (fingers the hand does not have left out),
//! the segments table the timeline's segments (their first and last probes as the segment rules
//! set them, §2a), the trials table the object (a label of "" or null: unknown) and the end
//! reason. A probe row outside its segment's `first_probe..=last_probe`, or in a segment that
//! overlaps the one before, is refused, naming the row.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use arrow_array::{BooleanArray, Float64Array, ListArray, UInt32Array};
use grasp::contact::Contact;
use grasp::log::{LoggedTrial, Segment, Timeline};
use grasp::trial::{Action, EndReason, Observation};
use schemas::dataset::Table;
use serde::Serialize;

use super::OfflineError;
use super::trials::{ProbeKeys, References, for_each_source};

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
    /// Its log rebuilt from the tables (module docs), when asked for
    /// ([`for_each_logged_trial_with_logs`]): what re-probing continues from.
    pub log: Option<LoggedTrial>,
}

/// Counts of what [`for_each_logged_trial`] read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct LogCounts {
    /// Trials handed on.
    pub trials: usize,
    /// Trials left out: no ENDED (null end_reason), aborted, or no probe in a segment.
    pub skipped: usize,
    /// Probes handed on.
    pub probes: usize,
}

impl LogCounts {
    /// Adds another part's counts.
    pub fn add(&mut self, other: &LogCounts) {
        self.trials += other.trials;
        self.skipped += other.skipped;
        self.probes += other.probes;
    }
}

/// A probe row of a trial, before its action is known: its observation when it is in a
/// segment.
pub(super) struct ProbeReading {
    pub(super) probe_index: u32,
    pub(super) in_segment: Option<(i32, Observation)>,
    /// Its contacts and its segment, when the log is rebuilt.
    pub(super) log: Option<(Vec<Contact>, Option<TableSegment>)>,
}

/// A segment's ordinal, and the segment as the segments table has it.
type TableSegment = (i32, Segment);

/// The segments of a trial as the probes table materialises them: each segment's first and last
/// probe row, its contact set, whether its last probe converged. `None` when a segment
/// ordinal runs twice.
fn segments_of(rows: &[ProbeReading]) -> Option<Vec<Segment>> {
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
pub(super) fn steps_of(
    rows: Vec<ProbeReading>,
    end: Option<EndReason>,
) -> Vec<(Observation, Option<Action>)> {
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
    f: impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<LogCounts, E> {
    read_logged(dir, false, f)
}

/// [`for_each_logged_trial`], each trial with its [`LoggedSteps::log`] rebuilt from the tables
/// (module docs): the probes' `contacts` and the trials' object columns are read too.
pub fn for_each_logged_trial_with_logs<E: From<OfflineError> + From<schemas::error::Error>>(
    dir: &Path,
    f: impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<LogCounts, E> {
    read_logged(dir, true, f)
}

/// The log of trial `trial_id` from its probe rows (each with its contacts and its segment as
/// the segments table has it), its object and its end; `None` when the rows carry no log.
fn log_of(
    trial_id: u32,
    rows: &mut [ProbeReading],
    object: Option<grasp::trial::ObjectInfo>,
    end: Option<EndReason>,
) -> Option<LoggedTrial> {
    let mut contacts = BTreeMap::new();
    let mut segments: Vec<TableSegment> = Vec::new();
    for row in rows.iter_mut() {
        let (probe_contacts, segment) = row.log.take()?;
        contacts.insert(row.probe_index, probe_contacts);
        if let Some((ordinal, segment)) = segment
            && segments.last().is_none_or(|(o, _)| *o != ordinal)
        {
            segments.push((ordinal, segment));
        }
    }
    let segments = segments.into_iter().map(|(_, s)| s).collect();
    let timeline = Timeline::from_segments(contacts.keys().copied(), segments, end);
    Some(LoggedTrial {
        trial_id,
        object,
        contacts,
        timeline,
    })
}

fn read_logged<E: From<OfflineError> + From<schemas::error::Error>>(
    dir: &Path,
    logs: bool,
    mut f: impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<LogCounts, E> {
    let mut counts = LogCounts::default();
    let mut columns = vec![
        "session",
        "trial_id",
        "probe_index",
        "segment",
        "contact_set",
        "epsilon",
        "epsilon_dot",
        "converged",
    ];
    if logs {
        columns.push("contacts");
    }
    for_each_source(dir, logs, &columns, |refs, table| {
        read_source(refs, table, logs, &mut counts, &mut f)
    })?;
    Ok(counts)
}

/// Hands trial `trial_id` of `refs`' source, from its probe rows, to `f` when it is usable (an
/// ENDED that was not aborted, and a probe in a segment); counts it either way.
fn hand_on<E>(
    refs: &References,
    trial_id: u32,
    mut rows: Vec<ProbeReading>,
    counts: &mut LogCounts,
    f: &mut impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<(), E> {
    // A trial with an ENDED that was not aborted.
    let usable = refs.trials.get(&trial_id).filter(|t| {
        t.end_reason
            .as_deref()
            .is_some_and(|r| r != EndReason::Aborted.as_str())
    });
    let Some(t) = usable else {
        counts.skipped += 1;
        return Ok(());
    };
    let end = t
        .end_reason
        .as_deref()
        .and_then(|r| r.parse::<EndReason>().ok());
    let log = log_of(trial_id, &mut rows, t.object.clone(), end);
    let steps = steps_of(rows, end);
    if steps.is_empty() {
        counts.skipped += 1;
        return Ok(());
    }
    counts.trials += 1;
    counts.probes += steps.len();
    f(LoggedSteps {
        session: refs.session.clone(),
        trial_id,
        label: t.label.clone(),
        score: t.score,
        steps,
        log,
    })
}

/// The logged trials of one source ([`read_logged`]): its probes part is `table`.
fn read_source<E: From<OfflineError> + From<schemas::error::Error>>(
    refs: &References,
    mut table: Table,
    logs: bool,
    counts: &mut LogCounts,
    f: &mut impl FnMut(LoggedSteps) -> Result<(), E>,
) -> Result<(), E> {
    let mut seen: HashSet<u32> = HashSet::new();
    let mut current: Option<u32> = None;
    let mut rows: Vec<ProbeReading> = Vec::new();
    let mut probe_contacts = Vec::new();
    // The segment of the trial's last in-segment probe row, when the log is rebuilt.
    let mut previous_segment: Option<TableSegment> = None;
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let keys = ProbeKeys::of(&batch)?;
        let probe = batch.column::<UInt32Array>("probe_index", "uint32")?;
        let epsilon = batch.column::<Float64Array>("epsilon", "double")?;
        let epsilon_dot = batch.column::<Float64Array>("epsilon_dot", "double")?;
        let converged = batch.column::<BooleanArray>("converged", "bool")?;
        let contacts = match logs {
            true => Some(batch.column::<ListArray>("contacts", "list<struct<…>>")?),
            false => None,
        };
        for i in 0..batch.rows() {
            let of = refs.probe(&keys, i)?;
            let id = of.trial_id;
            if current != Some(id) {
                if !seen.insert(id) {
                    let s = &refs.session;
                    return Err(keys
                        .session()
                        .error(i, format!("trial {s}/{id} again: rows must be sorted by (session, trial_id, probe_index)"))
                        .into());
                }
                if let Some(done) = current.replace(id) {
                    hand_on(refs, done, std::mem::take(&mut rows), counts, f)?;
                }
                previous_segment = None;
            }
            let probe_index = probe.get(i)?;
            if rows.last().is_some_and(|r| r.probe_index >= probe_index) {
                return Err(probe
                    .error(i, "probe_index not increasing within the trial")
                    .into());
            }
            let in_segment = match of.segment {
                None => None,
                Some((ordinal, entry)) => Some((
                    ordinal,
                    Observation {
                        probe_index,
                        // The probe's contact_set, which `probe` found to be the segment's.
                        contact_set: entry.controller,
                        epsilon: epsilon.get(i)?,
                        epsilon_dot: epsilon_dot.get(i)?,
                        converged: converged.get(i)?,
                    },
                )),
            };
            let log = match &contacts {
                None => None,
                Some(column) => {
                    probe_contacts.clear();
                    column.contacts(i, &mut probe_contacts)?;
                    let recorded = probe_contacts
                        .iter()
                        .filter_map(|c| {
                            Contact::from_recorded(
                                c.finger,
                                c.in_contact,
                                c.position,
                                c.normal,
                                c.normal_force,
                            )
                        })
                        .collect();
                    let segment = of.segment.and_then(|(ordinal, e)| {
                        let (first_probe, last_probe) = e.probes_from?;
                        let seg = Segment {
                            contact_set: e.controller,
                            first_probe,
                            last_probe,
                            converged: e.converged,
                        };
                        Some((ordinal, seg))
                    });
                    if let Some(seg) = segment {
                        check_segment(seg, probe_index, previous_segment)
                            .map_err(|what| probe.error(i, what))?;
                        previous_segment = Some(seg);
                    }
                    Some((recorded, segment))
                }
            };
            rows.push(ProbeReading {
                probe_index,
                in_segment,
                log,
            });
        }
    }
    match current {
        Some(done) => hand_on(refs, done, rows, counts, f),
        None => Ok(()),
    }
}

/// Whether probe `k` may be in segment `(ordinal, segment)` (the segments table's), the
/// trial's previous in-segment probe being in `before`: `k` within the segment's probes, and a
/// later segment than the one before starting after it. (A segment ordinal that runs twice
/// leaves the trial out, [`steps_of`].)
fn check_segment(
    (ordinal, segment): TableSegment,
    k: u32,
    before: Option<TableSegment>,
) -> Result<(), String> {
    if !(segment.first_probe..=segment.last_probe).contains(&k) {
        return Err(format!(
            "probe {k} is outside its segment's probes {}..={} (the segments table's)",
            segment.first_probe, segment.last_probe
        ));
    }
    match before {
        Some((o, b)) if o < ordinal && b.last_probe >= segment.first_probe => Err(format!(
            "segment {ordinal}'s probes {}..={} overlap segment {o}'s {}..={} (the segments \
             table's)",
            segment.first_probe, segment.last_probe, b.first_probe, b.last_probe
        )),
        _ => Ok(()),
    }
}

//! The converged segments of a dataset for fitting (`graspbag fit`): each converged segment of
//! segments.parquet with its probes' finite (ε, ε̇) from probes.parquet and its trial's object
//! label ([`read_segments`]), and the models fitted and merged from them ([`fit_dataset`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use arrow_array::{BooleanArray, Float64Array, Int32Array, StringArray, UInt32Array};
use grasp::contact::ContactSet;
use schemas::dataset::{PROBES_FILE, SEGMENTS_FILE, Table};
use serde::Serialize;

use super::OfflineError;
use super::trials::read_trials;
use crate::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};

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
    fit_dataset_with_progress(dir, fit, merge, &crate::silent)
}

/// [`fit_dataset`], reporting its progress to `progress` (`graspbag fit`'s progress bar).
pub fn fit_dataset_with_progress(
    dir: &Path,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> Result<FitReport, OfflineError> {
    progress(crate::Progress::of("reading the dataset", 0, None));
    let data = read_segments(dir)?;
    let models = ModelSet::build_with_progress(&data.segments, fit, merge, progress);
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

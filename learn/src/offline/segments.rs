//! The converged segments of a dataset for fitting (`graspbag fit`): each converged segment of
//! the segments table with its probes' finite (ε, ε̇) from the probes table and its trial's object
//! label ([`read_segments`]), and the models fitted and merged from them ([`fit_dataset`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use arrow_array::{Float64Array, Int32Array, StringArray, UInt32Array};
use grasp::contact::ContactSet;
use schemas::dataset::{Table, TableKind};
use serde::Serialize;

use super::OfflineError;
use super::trials::References;
use crate::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};

/// Counts of what [`read_segments`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SegmentCounts {
    /// Rows of the trials table.
    pub trials: usize,
    /// Rows of the segments table.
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
/// (module docs), checking that the three tables refer to each other (`References` in `trials.rs`).
pub fn read_segments(dir: &Path) -> Result<DatasetSegments, OfflineError> {
    let mut counts = SegmentCounts::default();
    let mut segments = Vec::new();
    let refs = References::read(dir, |_, trial, entry| {
        if !entry.converged {
            return None;
        }
        counts.converged += 1;
        counts.labelled += usize::from(trial.label.is_some());
        segments.push(SegmentObservations {
            controller: entry.controller,
            label: trial.label.clone(),
            observations: Vec::new(),
        });
        Some(segments.len() - 1)
    })?;
    counts.trials = refs.trials.trials.values().map(HashMap::len).sum();
    counts.segments = refs.segment_rows;

    let mut table = Table::open(
        dir,
        TableKind::Probes,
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
            let seg = match segment.opt(i) {
                Some(seg) => Some((seg, set.parse::<ContactSet>(i)?, &set)),
                None => None,
            };
            let key = (session.str(i)?, trial.get(i)?);
            let (_, entry) = refs.probe(&trial, i, key, seg)?;
            let Some(k) = entry.and_then(|e| e.slot) else {
                continue;
            };
            let (e, d) = (epsilon.get(i)?, epsilon_dot.get(i)?);
            if e.is_finite() && d.is_finite() {
                segments[k].observations.push((e, d));
            }
        }
    }
    refs.finish()?;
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
    let c = &data.counts;
    if c.converged == 0 {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: format!(
                "nothing to fit: no converged segment ({} trials, {} segments)",
                c.trials, c.segments
            ),
        });
    }
    let models = crate::model::build_with_progress(&data.segments, fit, merge, progress);
    if models.models.is_empty() {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: format!(
                "nothing to fit: none of the {} converged segments has {} finite (ε, ε̇) \
                 observations",
                c.converged, fit.min_observations
            ),
        });
    }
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

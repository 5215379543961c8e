//! The converged segments of a dataset for fitting (`graspbag fit`): each converged segment of
//! the segments table with its probes' finite (ε, ε̇) from the probes table and its trial's object
//! label ([`read_segments`]), and the models fitted and merged from them ([`fit_dataset`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use arrow_array::Float64Array;
use grasp::contact::ContactSet;
use serde::Serialize;

use super::OfflineError;
use super::trials::{ProbeKeys, for_each_source};
use crate::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};

/// Counts of what [`read_segments`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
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

impl SegmentCounts {
    /// Adds another part's counts.
    pub fn add(&mut self, other: &SegmentCounts) {
        self.trials += other.trials;
        self.segments += other.segments;
        self.converged += other.converged;
        self.labelled += other.labelled;
    }
}

/// The converged segments of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSegments {
    /// One per converged segment, in (session, trial_id, segment) order.
    pub segments: Vec<SegmentObservations>,
    /// The sessions of `segments`, in order, with how many consecutive segments are theirs.
    pub sessions: Vec<(String, usize)>,
    /// What was read.
    pub counts: SegmentCounts,
}

/// Reads the converged segments of the dataset in `dir` with their (ε, ε̇) observations
/// (module docs), checking that the three tables refer to each other (`References` in `trials.rs`).
pub fn read_segments(dir: &Path) -> Result<DatasetSegments, OfflineError> {
    let mut counts = SegmentCounts::default();
    let mut segments = Vec::new();
    let mut sessions: Vec<(String, usize)> = Vec::new();
    let columns = [
        "session",
        "trial_id",
        "segment",
        "contact_set",
        "epsilon",
        "epsilon_dot",
    ];
    for_each_source::<OfflineError>(dir, false, &columns, |refs, mut table| {
        counts.trials += refs.trials.len();
        counts.segments += refs.segment_rows;
        // Each converged segment's index in `segments`.
        let mut slots: HashMap<(u32, i32), usize> = HashMap::new();
        for (&key, entry) in refs.segments_by_row() {
            if !entry.converged {
                continue;
            }
            let label = refs.trials.get(&key.0).and_then(|t| t.label.clone());
            match sessions.last_mut() {
                Some((s, n)) if *s == refs.session => *n += 1,
                _ => sessions.push((refs.session.clone(), 1)),
            }
            counts.converged += 1;
            counts.labelled += usize::from(label.is_some());
            slots.insert(key, segments.len());
            segments.push(SegmentObservations {
                controller: entry.controller,
                label,
                observations: Vec::new(),
            });
        }
        while let Some(batch) = table.next_batch() {
            let batch = batch?;
            let keys = ProbeKeys::of(&batch)?;
            let epsilon = batch.column::<Float64Array>("epsilon", "double")?;
            let epsilon_dot = batch.column::<Float64Array>("epsilon_dot", "double")?;
            for i in 0..batch.rows() {
                let probe = refs.probe(&keys, i)?;
                let slot = probe
                    .segment
                    .and_then(|(ordinal, _)| slots.get(&(probe.trial_id, ordinal)));
                let Some(&k) = slot else {
                    continue;
                };
                let (e, d) = (epsilon.get(i)?, epsilon_dot.get(i)?);
                if e.is_finite() && d.is_finite() {
                    segments[k].observations.push((e, d));
                }
            }
        }
        Ok(())
    })?;
    Ok(DatasetSegments {
        segments,
        sessions,
        counts,
    })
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
    let fits = crate::model::fit_segments(&data.segments, fit, progress);
    let part = SourceFits::of(dir, &data.sessions, fits)?;
    fit_read(dir, data.counts, part, fit, merge, progress)
}

/// Checks what was read, builds the models and counts them: the one ending of
/// [`fit_dataset`] and [`merge_fit_parts`].
fn fit_read(
    dir: &Path,
    counts: SegmentCounts,
    sources: Vec<SourceFits>,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> Result<FitReport, OfflineError> {
    let c = &counts;
    if c.converged == 0 {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: format!(
                "nothing to fit: no converged segment ({} trials, {} segments)",
                c.trials, c.segments
            ),
        });
    }
    let segments = sources.iter().map(|s| s.segments).sum();
    let fits = sources.into_iter().flat_map(|s| s.fits).collect();
    let models = crate::model::build_from_fits(fits, segments, fit, merge, progress);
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
        counts,
        per_controller,
    })
}

/// `graspbag fit --part`'s file format name.
pub const FIT_PART_FORMAT: &str = "graspbag.fit-part";
/// Its version.
pub const FIT_PART_VERSION: u32 = 1;

/// What fitting read of one dataset, kept for a merge ([`fit_part`], [`merge_fit_parts`]): each
/// source's segment fits (sufficient statistics) in order, and the counts. Parts of disjoint
/// datasets merge into the models fitted from the dataset of all their sources, byte for byte
/// (docs/design.md §5 Shards).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FitPart {
    /// [`FIT_PART_FORMAT`].
    pub format: String,
    /// [`FIT_PART_VERSION`].
    pub version: u32,
    /// The fit settings the segments were fitted with.
    pub fit: FitSettings,
    /// What the dataset held.
    pub counts: SegmentCounts,
    /// Per source, in the dataset's order.
    pub sources: Vec<SourceFits>,
}

/// One source's segments in a [`FitPart`].
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SourceFits {
    /// The session.
    pub session: String,
    /// Its converged segments.
    pub segments: usize,
    /// The fits of those with enough observations, in order.
    pub fits: Vec<crate::model::SegmentFit>,
}

impl SourceFits {
    /// The fits of consecutive segments (`None`: too few observations), cut by `sessions` (each
    /// with its count of segments, in order), for every session of the dataset in `dir` (those
    /// without a converged segment too, so that a merge knows every session a part holds).
    fn of(
        dir: &Path,
        sessions: &[(String, usize)],
        fits: Vec<Option<crate::model::SegmentFit>>,
    ) -> Result<Vec<Self>, OfflineError> {
        let mut fits = fits.into_iter();
        let mut out: Vec<SourceFits> = super::manifest(dir)?
            .sources
            .iter()
            .map(|s| SourceFits {
                session: s.session.clone(),
                segments: 0,
                fits: Vec::new(),
            })
            .collect();
        let index: HashMap<String, usize> = out
            .iter()
            .enumerate()
            .map(|(i, s)| (s.session.clone(), i))
            .collect();
        for (session, n) in sessions {
            let Some(&i) = index.get(session) else {
                return Err(OfflineError::Part {
                    path: dir.to_owned(),
                    what: format!(
                        "the tables hold session {session:?}, which the manifest does not list"
                    ),
                });
            };
            out[i].segments += n;
            out[i].fits.extend(fits.by_ref().take(*n).flatten());
        }
        Ok(out)
    }
}

/// What fitting reads of the dataset in `dir`, for a later [`merge_fit_parts`].
pub fn fit_part(dir: &Path, fit: &FitSettings) -> Result<FitPart, OfflineError> {
    let data = read_segments(dir)?;
    let fits = crate::model::fit_segments(&data.segments, fit, &crate::silent);
    Ok(FitPart {
        format: FIT_PART_FORMAT.to_owned(),
        version: FIT_PART_VERSION,
        fit: *fit,
        counts: data.counts,
        sources: SourceFits::of(dir, &data.sessions, fits)?,
    })
}

/// Fits the models of parts ([`fit_part`]) of disjoint datasets as [`fit_dataset`] fits the
/// dataset of all their sources: the same models, byte for byte. Each part comes with its file,
/// named in errors; every part must have been fitted with `fit`, and no session may come twice.
pub fn merge_fit_parts(
    parts: Vec<(std::path::PathBuf, FitPart)>,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> Result<FitReport, OfflineError> {
    let Some(dir) = parts.first().map(|(path, _)| path.clone()) else {
        return Err(OfflineError::Part {
            path: std::path::PathBuf::new(),
            what: "no part to merge".into(),
        });
    };
    let mut counts = SegmentCounts::default();
    let mut sources: Vec<SourceFits> = Vec::new();
    let mut sessions = super::PartSessions::default();
    for (path, part) in parts {
        super::check_part_format(
            &path,
            (&part.format, part.version),
            (FIT_PART_FORMAT, FIT_PART_VERSION),
        )?;
        if part.fit != *fit {
            return Err(OfflineError::Part {
                path,
                what: format!(
                    "fitted with other settings (regressor {:?}) than asked (regressor {:?}): \
                     pass the part's --regressor",
                    part.fit.regressor, fit.regressor
                ),
            });
        }
        sessions.claim(&path, part.sources.iter().map(|s| s.session.as_str()))?;
        counts.add(&part.counts);
        sources.extend(part.sources);
    }
    // The order of a dataset of all of them: by session (the manifest's order).
    sources.sort_by(|a, b| a.session.cmp(&b.session));
    fit_read(&dir, counts, sources, fit, merge, progress)
}

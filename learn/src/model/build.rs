//! Building a model set from segments: one fit per segment with enough observations, one L per
//! controller, the redundant models merged (the module docs give the rules).

use std::collections::BTreeMap;

use grasp::contact::ContactSet;

use super::merge::{Candidate, merge_in_rounds};
use super::{
    FitSettings, MODELS_FORMAT, MODELS_VERSION, MergeSettings, Model, ModelCounts, ModelSet,
    ModelSettings, SegmentObservations,
};

/// Fits a model to every segment with enough observations and merges the redundant ones.
pub fn build(
    segments: &[SegmentObservations],
    fit: &FitSettings,
    merge: &MergeSettings,
) -> ModelSet {
    build_with_progress(segments, fit, merge, &crate::silent)
}

/// [`build`], reporting its progress (segments fitted, pairs compared, merges)
/// to `progress`.
pub fn build_with_progress(
    segments: &[SegmentObservations],
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> ModelSet {
    let fits = fit_segments(segments, fit, progress)
        .into_iter()
        .flatten()
        .collect();
    build_from_fits(fits, segments.len(), fit, merge, progress)
}

/// One segment's fit before merging: its controller, its trial's object label and the sufficient
/// statistics of its (ε, ε̇) observations. What `graspbag fit --part` keeps of a segment for a
/// merge; [`build_from_fits`] of a dataset's fits in order is [`build`] of its segments.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentFit {
    /// The segment's controller.
    pub controller: ContactSet,
    /// Its trial's object label.
    pub label: Option<String>,
    /// Its observations' sufficient statistics.
    pub stats: super::SufficientStats,
}

/// The fit of each segment ([`fit_segment`]), in order, reporting "segments fitted" to
/// `progress`.
pub fn fit_segments(
    segments: &[SegmentObservations],
    fit: &FitSettings,
    progress: crate::Report<'_>,
) -> Vec<Option<SegmentFit>> {
    let total = Some(segments.len() as u64);
    progress(crate::Progress::of("segments fitted", 0, total));
    segments
        .iter()
        .enumerate()
        .map(|(k, segment)| {
            if k % 1024 == 0 {
                progress(crate::Progress::of("segments fitted", k as u64, total));
            }
            fit_segment(segment, fit)
        })
        .collect()
}

/// The statistics of one segment; `None` when it has too few observations to regress on
/// (a segment whose statistics [`build_from_fits`] cannot fit is skipped there).
pub fn fit_segment(segment: &SegmentObservations, fit: &FitSettings) -> Option<SegmentFit> {
    let stats = super::SufficientStats::from_regression(&segment.observations, fit.regressor)?;
    Some(SegmentFit {
        controller: segment.controller,
        label: segment.label.clone(),
        stats,
    })
}

/// [`build`] from the fits of `segments` segments (those not among `fits` had too few
/// observations, and those whose statistics cannot be fitted are skipped too), in the
/// segments' order.
pub fn build_from_fits(
    fits: Vec<SegmentFit>,
    segments: usize,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> ModelSet {
    let mut candidates: Vec<Candidate> = Vec::with_capacity(fits.len());
    for f in fits {
        candidates.extend(Candidate::from_fit(f, fit));
    }
    let skipped = segments - candidates.len();
    let before = candidates.len();

    let mut l = BTreeMap::new();
    for c in &candidates {
        let (lo, hi) = l
            .entry(c.controller)
            .or_insert((f64::INFINITY, f64::NEG_INFINITY));
        *lo = f64::min(*lo, c.stats.epsilon_min);
        *hi = f64::max(*hi, c.stats.epsilon_max);
    }
    let l: BTreeMap<ContactSet, f64> = l
        .into_iter()
        .map(|(c, (lo, hi))| (c, (hi - lo).max(fit.l_floor)))
        .collect();

    let merged = merge_in_rounds(candidates, fit, merge, progress);

    let mut models: Vec<Model> = merged
        .into_iter()
        .map(|c| Model {
            id: 0,
            controller: c.controller,
            theta: c.theta,
            l: l[&c.controller],
            support: c.support,
            labels: c.labels,
            stats: c.stats,
        })
        .collect();
    models.sort_by(|a, b| {
        a.controller
            .cmp(&b.controller)
            .then(b.support.cmp(&a.support))
            .then(a.theta.epsilon0.total_cmp(&b.theta.epsilon0))
            .then(a.theta.k.total_cmp(&b.theta.k))
    });
    for (i, m) in models.iter_mut().enumerate() {
        m.id = i as u32;
    }
    ModelSet {
        format: MODELS_FORMAT.to_owned(),
        version: MODELS_VERSION,
        settings: ModelSettings {
            fit: *fit,
            merge: *merge,
            l,
        },
        counts: ModelCounts {
            segments,
            skipped,
            before,
            after: models.len(),
        },
        models,
    }
}

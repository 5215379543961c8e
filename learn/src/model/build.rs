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
    let total = Some(segments.len() as u64);
    progress(crate::Progress::of("segments fitted", 0, total));
    // One model per segment.
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut skipped = 0;
    for (k, segment) in segments.iter().enumerate() {
        if k % 1024 == 0 {
            progress(crate::Progress::of("segments fitted", k as u64, total));
        }
        match Candidate::of(segment, fit) {
            Some(c) => candidates.push(c),
            None => skipped += 1,
        }
    }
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
            segments: segments.len(),
            skipped,
            before,
            after: models.len(),
        },
        models,
    }
}

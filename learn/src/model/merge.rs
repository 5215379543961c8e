//! Merging redundant models (the paper's "elimination of redundant models"): the likelihood-ratio
//! statistic Λ of a pair of one controller's models, and greedy agglomerative merging of the
//! closest pair first with a heap of candidate pairs, until Λ exceeds the threshold or a target
//! count is reached ([`MergeSettings`]).
//!
//! The exact merge holds every pair of one controller's candidates: O(m²) memory, which a fleet's
//! 50,000 segments a controller turn into tens of gigabytes. Above [`MERGE_CHUNK`] candidates of
//! a controller, [`merge_in_rounds`] first merges them in rounds of chunks of that size (in
//! input order, in parallel), each chunk by the threshold alone, until the controller has at
//! most that many or a round merges less than a tenth; then the exact merge runs on what is left.
//! A chunk's merges are merges the exact run could make (two candidates whose Λ is under the
//! threshold); what changes is the order, and with it which pairs end up pooled. At or under the
//! chunk size — the study's size — nothing changes.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::{FitSettings, MergeSettings, SufficientStats, Theta};
use grasp::contact::ContactSet;

/// The most candidates of one controller the exact merge takes at once (1024: half a million
/// pairs, ≈ 20 MB of heap); more are merged in rounds of chunks first ([`merge_in_rounds`]).
pub const MERGE_CHUNK: usize = 1024;

/// [`merge_candidates`], in rounds of [`MERGE_CHUNK`]-sized chunks first for a controller with
/// more candidates than that (module docs). With [`MergeSettings::target_models`] set, the
/// rounds merge by the threshold, so the models left are the target or what the threshold
/// leaves, whichever is fewer.
pub(super) fn merge_in_rounds(
    candidates: Vec<Candidate>,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> Vec<Candidate> {
    if !by_controller_exceeds(&candidates) {
        return merge_candidates(candidates, fit, merge, progress);
    }
    let mut by_controller: BTreeMap<ContactSet, Vec<Candidate>> = BTreeMap::new();
    for c in candidates {
        by_controller.entry(c.controller).or_default().push(c);
    }
    let by_threshold = MergeSettings {
        target_models: None,
        ..*merge
    };
    let mut left = Vec::new();
    for (_, mut list) in by_controller {
        let mut round = 0;
        while list.len() > MERGE_CHUNK {
            round += 1;
            let before = list.len();
            progress(crate::Progress::of(
                "candidates merged in chunks (round)",
                round,
                None,
            ));
            let mut chunks: Vec<Vec<Candidate>> = Vec::new();
            for c in list {
                match chunks.last_mut() {
                    Some(chunk) if chunk.len() < MERGE_CHUNK => chunk.push(c),
                    _ => chunks.push(vec![c]),
                }
            }
            list = chunks
                .into_par_iter()
                .map(|chunk| merge_candidates(chunk, fit, &by_threshold, &crate::silent))
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect();
            if list.len() * 10 > before * 9 {
                break;
            }
        }
        left.extend(list);
    }
    merge_candidates(left, fit, merge, progress)
}

/// Whether some controller has more than [`MERGE_CHUNK`] candidates.
fn by_controller_exceeds(candidates: &[Candidate]) -> bool {
    let mut counts: BTreeMap<ContactSet, usize> = BTreeMap::new();
    candidates.iter().any(|c| {
        let n = counts.entry(c.controller).or_default();
        *n += 1;
        *n > MERGE_CHUNK
    })
}

/// A model in the making: one segment's fit, or the pooled fit of the segments merged into it.
pub(super) struct Candidate {
    pub(super) controller: ContactSet,
    pub(super) stats: SufficientStats,
    pub(super) theta: Theta,
    pub(super) support: u32,
    pub(super) labels: BTreeMap<String, u32>,
}

impl Candidate {
    /// The candidate of one segment's fit; `None` when its statistics cannot be fitted.
    pub(super) fn from_fit(f: super::build::SegmentFit, fit: &FitSettings) -> Option<Candidate> {
        let theta = fit.fit(&f.stats)?;
        let mut labels = BTreeMap::new();
        labels.insert(f.label.unwrap_or_default(), 1);
        Some(Candidate {
            controller: f.controller,
            stats: f.stats,
            theta,
            support: 1,
            labels,
        })
    }
}

/// Λ of merging `a` and `b`, and the pooled fit.
pub(super) fn merge_statistic(
    a: &Candidate,
    b: &Candidate,
    fit: &FitSettings,
) -> (f64, SufficientStats, Theta) {
    let pooled = a.stats.pool(&b.stats);
    let theta = fit
        .fit(&pooled)
        .expect("a pool of fitted segments has enough observations");
    let lambda = 2.0
        * (a.stats.log_likelihood(&a.theta) + b.stats.log_likelihood(&b.theta)
            - pooled.log_likelihood(&theta));
    (lambda.max(0.0), pooled, theta)
}

/// A candidate pair for merging in the heap: Λ, the two indices, and the versions of the two
/// models when Λ was computed (an entry is stale once either model has changed).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PairEntry {
    lambda: f64,
    i: usize,
    j: usize,
    version_i: u32,
    version_j: u32,
}

impl Eq for PairEntry {}

impl Ord for PairEntry {
    /// Reversed, so that `BinaryHeap` pops the smallest Λ first, ties to the lowest (i, j).
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other
            .lambda
            .total_cmp(&self.lambda)
            .then(other.i.cmp(&self.i))
            .then(other.j.cmp(&self.j))
    }
}

impl PartialOrd for PairEntry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// Greedy agglomerative merging (module docs), the closest pair first, with a heap of candidate
/// pairs and lazy invalidation: O(m² log m) time and O(m²) memory for m segments of one
/// controller.
pub(super) fn merge_candidates(
    mut models: Vec<Candidate>,
    fit: &FitSettings,
    merge: &MergeSettings,
    progress: crate::Report<'_>,
) -> Vec<Candidate> {
    use crate::Progress;
    use std::collections::BinaryHeap;
    let n = models.len();
    let mut alive = vec![true; n];
    let mut version = vec![0u32; n];
    let mut count = n;
    let entry = |models: &[Candidate], version: &[u32], i: usize, j: usize| PairEntry {
        lambda: merge_statistic(&models[i], &models[j], fit).0,
        i,
        j,
        version_i: version[i],
        version_j: version[j],
    };
    let mut heap = BinaryHeap::new();
    for i in 0..n {
        progress(Progress::of(
            "models compared pairwise",
            i as u64,
            Some(n as u64),
        ));
        for j in i + 1..n {
            if models[i].controller == models[j].controller {
                heap.push(entry(&models, &version, i, j));
            }
        }
    }
    progress(Progress::of(
        "models compared pairwise",
        n as u64,
        Some(n as u64),
    ));
    let most_merges = merge.target_models.map(|t| n.saturating_sub(t) as u64);
    progress(Progress::of("models merged", 0, most_merges));
    while let Some(best) = heap.pop() {
        if merge.target_models.is_some_and(|t| count <= t) {
            break;
        }
        let (i, j) = (best.i, best.j);
        let current =
            alive[i] && alive[j] && version[i] == best.version_i && version[j] == best.version_j;
        if !current {
            continue;
        }
        if merge.target_models.is_none() && best.lambda > merge.lr_threshold {
            break;
        }
        absorb(&mut models, i, j, fit);
        alive[j] = false;
        version[i] += 1;
        count -= 1;
        progress(Progress::of(
            "models merged",
            (n - count) as u64,
            most_merges,
        ));
        for k in (0..n).filter(|&k| alive[k] && k != i) {
            if models[k].controller == models[i].controller {
                heap.push(entry(&models, &version, k.min(i), k.max(i)));
            }
        }
    }
    models
        .into_iter()
        .zip(alive)
        .filter_map(|(m, a)| a.then_some(m))
        .collect()
}

/// Merges model `j` into model `i`: the pooled fit, the summed support and labels.
pub(super) fn absorb(models: &mut [Candidate], i: usize, j: usize, fit: &FitSettings) {
    let (_, stats, theta) = merge_statistic(&models[i], &models[j], fit);
    let absorbed = std::mem::take(&mut models[j].labels);
    let absorbed_support = models[j].support;
    let target = &mut models[i];
    target.stats = stats;
    target.theta = theta;
    target.support += absorbed_support;
    for (label, k) in absorbed {
        *target.labels.entry(label).or_default() += k;
    }
}

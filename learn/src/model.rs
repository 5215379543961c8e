//! Generative models of a controller's (ε, ε̇) dynamics (docs/design.md §5; the paper's §5.2.1, eq. 3).
//!
//! Each converged segment of a controller π_c gives observations oⱼ = (εⱼ, ε̇ⱼ). Its model
//! M = M_πc(θ, o), θ = [σ², K, ε0], says
//!
//! ```text
//!     P(o | M) = N(ε̇; −K(ε − ε0), σ²) / L
//! ```
//!
//! — the line ε̇ = −K(ε − ε0) through the equilibrium [ε0, 0] with Gaussian residuals of variance
//! σ², and a uniform density 1/L over the ε axis.
//!
//! # Fitting (closed form)
//!
//! The maximum-likelihood θ is the least-squares line of ε̇ on ε: slope b = S_εε̇ / S_εε, intercept
//! a = mean(ε̇) − b·mean(ε); then K = −b, ε0 = a / K, and σ² = RSS / n (the ML variance, dividing
//! by n). All of it comes from the segment's [`SufficientStats`] (n, the means, the centred sums of
//! squares and products, the ε range), which pool exactly when models merge.
//!
//! Degenerate segments, by rule:
//! - fewer than [`FitSettings::min_observations`] (default 3) finite observations: no model (the
//!   segment is counted in [`ModelCounts::skipped`]). Observations with a NaN ε or ε̇ — ε̇ is NaN
//!   at a segment's first probe — are dropped first;
//! - no variance of ε (S_εε / n ≤ [`FitSettings::epsilon_var_min`], default 1e-12) or a rate
//!   |K| < [`FitSettings::k_min`] (default 1e-6): the controller did not move the residual, and the
//!   model is K = 0, ε0 = mean(ε) (the equilibrium is where it sat), σ² = mean(ε̇²);
//! - σ² is floored at [`FitSettings::sigma2_floor`] (default 1e-6, a per-probe standard deviation
//!   of 1e-3, a tenth of the convergence threshold δ = 1e-2), so that a segment that happens to
//!   lie on a line does not become a spike that swallows every posterior.
//!
//! # The constant L
//!
//! L is the width of the ε range of **all** the segments of the controller that were fitted
//! (max ε − min ε, at least [`FitSettings::l_floor`] = 0.01): every model of π_c is then a proper
//! density over the same strip of the (ε, ε̇) plane (uniform in ε over the controller's observed
//! range, Gaussian in ε̇ around the model's line). One L per controller cancels in the posterior
//! over that controller's models and in the merge test, so the state estimate and merging depend
//! on the dynamics alone, not on where a segment happened to start. (A per-model L — the range of
//! the model's own data — would make narrow models win every posterior by the ratio of widths,
//! whatever the observation.)
//!
//! # Merging (the paper's "elimination of redundant models")
//!
//! Greedy agglomerative merging within each controller: the pair of models A, B of one
//! controller whose likelihood-ratio statistic
//!
//! ```text
//!     Λ = 2 [ ℓ(A; θ_A) + ℓ(B; θ_B) − ℓ(A ∪ B; θ_AB) ]
//! ```
//!
//! is smallest is merged — θ_AB refitted from the pooled sufficient statistics, ℓ the
//! log-likelihood of a model's data under θ — and the statistics of the merged model's pairs are
//! recomputed. Under "A and B come from one model" Λ is asymptotically χ² with 3 degrees of
//! freedom (θ has 3 parameters). Merging stops when the smallest Λ exceeds
//! [`MergeSettings::lr_threshold`], or, when [`MergeSettings::target_models`] is set, when that
//! many models are left (the threshold is then ignored). See [`MergeSettings`] for the defaults.

use std::collections::BTreeMap;

use grasp::contact::ContactSet;
use grasp::log::{Timeline, protocol_events};
use grasp::trial::TrialRecord;
use serde::{Deserialize, Serialize};

/// The observations of one segment of one controller — the input of model fitting, from a live
/// [`TrialRecord`] ([`SegmentObservations::from_record`]) or from a dataset's tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentObservations {
    /// The segment's controller π_c.
    pub controller: ContactSet,
    /// The object label of the trial ("cylinder", "cube", …), when known.
    pub label: Option<String>,
    /// (εⱼ, ε̇ⱼ) per probe of the segment, in probe order. Pairs with a NaN are skipped by the fit.
    pub observations: Vec<(f64, f64)>,
}

impl SegmentObservations {
    /// The **converged** segments of a trial as it ran: the segments its log has
    /// ([`grasp::log`], docs/design.md §4), each with the observations of its probes up to its
    /// convergence. The label is the object's, `None` when it is "".
    pub fn from_record(record: &TrialRecord) -> Vec<SegmentObservations> {
        let label = (!record.object.label.is_empty()).then(|| record.object.label.clone());
        let (timeline, _) = Timeline::from_events(
            record.steps.iter().map(|s| s.observation.probe_index),
            protocol_events(record),
            None,
        );
        timeline
            .segments()
            .iter()
            .filter(|seg| seg.converged)
            .map(|seg| SegmentObservations {
                controller: seg.contact_set,
                label: label.clone(),
                observations: record
                    .steps
                    .iter()
                    .filter(|s| seg.contains(s.observation.probe_index))
                    .map(|s| (s.observation.epsilon, s.observation.epsilon_dot))
                    .collect(),
            })
            .collect()
    }
}

/// Sufficient statistics of a set of (ε, ε̇) observations: everything the fit, the likelihood and
/// the merge need. Centred sums, so that pooling stays accurate (Chan et al.'s parallel update).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SufficientStats {
    /// Number of observations.
    pub n: u64,
    /// mean(ε).
    pub mean_epsilon: f64,
    /// mean(ε̇).
    pub mean_epsilon_dot: f64,
    /// Σ (ε − mean ε)².
    pub sxx: f64,
    /// Σ (ε − mean ε)(ε̇ − mean ε̇).
    pub sxy: f64,
    /// Σ (ε̇ − mean ε̇)².
    pub syy: f64,
    /// The smallest ε.
    pub epsilon_min: f64,
    /// The largest ε.
    pub epsilon_max: f64,
}

impl SufficientStats {
    /// The statistics of the finite pairs of `observations` (`None` when there are none).
    pub fn from_observations(observations: &[(f64, f64)]) -> Option<SufficientStats> {
        let finite: Vec<(f64, f64)> = observations
            .iter()
            .copied()
            .filter(|(e, d)| e.is_finite() && d.is_finite())
            .collect();
        if finite.is_empty() {
            return None;
        }
        let n = finite.len() as f64;
        let mx = finite.iter().map(|p| p.0).sum::<f64>() / n;
        let my = finite.iter().map(|p| p.1).sum::<f64>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in &finite {
            sxx += (x - mx) * (x - mx);
            sxy += (x - mx) * (y - my);
            syy += (y - my) * (y - my);
            lo = lo.min(x);
            hi = hi.max(x);
        }
        Some(SufficientStats {
            n: finite.len() as u64,
            mean_epsilon: mx,
            mean_epsilon_dot: my,
            sxx,
            sxy,
            syy,
            epsilon_min: lo,
            epsilon_max: hi,
        })
    }

    /// The statistics of the union of two sets of observations.
    pub fn pool(&self, other: &SufficientStats) -> SufficientStats {
        let (na, nb) = (self.n as f64, other.n as f64);
        let n = na + nb;
        let dx = other.mean_epsilon - self.mean_epsilon;
        let dy = other.mean_epsilon_dot - self.mean_epsilon_dot;
        let w = na * nb / n;
        SufficientStats {
            n: self.n + other.n,
            mean_epsilon: self.mean_epsilon + dx * nb / n,
            mean_epsilon_dot: self.mean_epsilon_dot + dy * nb / n,
            sxx: self.sxx + other.sxx + dx * dx * w,
            sxy: self.sxy + other.sxy + dx * dy * w,
            syy: self.syy + other.syy + dy * dy * w,
            epsilon_min: self.epsilon_min.min(other.epsilon_min),
            epsilon_max: self.epsilon_max.max(other.epsilon_max),
        }
    }

    /// Σ (ε̇ − ε̇̂(ε))² of these observations about the line of `theta`.
    pub fn rss(&self, theta: &Theta) -> f64 {
        let b = -theta.k;
        let a = theta.k * theta.epsilon0;
        let n = self.n as f64;
        let offset = self.mean_epsilon_dot - a - b * self.mean_epsilon;
        (self.syy - 2.0 * b * self.sxy + b * b * self.sxx + n * offset * offset).max(0.0)
    }

    /// The Gaussian part of the log-likelihood of these observations under `theta`:
    /// Σⱼ ln N(ε̇ⱼ; −K(εⱼ − ε0), σ²) (the −n ln L of the 1/L factor left out).
    pub fn log_likelihood(&self, theta: &Theta) -> f64 {
        let n = self.n as f64;
        -0.5 * n * (2.0 * std::f64::consts::PI * theta.sigma2).ln()
            - self.rss(theta) / (2.0 * theta.sigma2)
    }
}

/// θ = [σ², K, ε0] of a model: ε̇ = −K(ε − ε0) + N(0, σ²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Theta {
    /// σ², the residual variance of ε̇ (per probe², ε units²).
    pub sigma2: f64,
    /// K, the rate per probe at which ε approaches ε0 (dimensionless; negative = diverging).
    pub k: f64,
    /// ε0, the equilibrium residual.
    pub epsilon0: f64,
}

impl Theta {
    /// The predicted ε̇ at `epsilon`.
    pub fn predict(&self, epsilon: f64) -> f64 {
        -self.k * (epsilon - self.epsilon0)
    }
}

/// The rules of the closed-form fit (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitSettings {
    /// Fewest finite (ε, ε̇) observations a segment needs to get a model (default 3).
    pub min_observations: u64,
    /// The floor on σ² (default 1e-6).
    pub sigma2_floor: f64,
    /// Below this S_εε / n, ε did not vary and K = 0 (default 1e-12).
    pub epsilon_var_min: f64,
    /// A fitted |K| below this is taken as K = 0 (default 1e-6).
    pub k_min: f64,
    /// The floor on L, a controller's ε range (default 0.01).
    pub l_floor: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            min_observations: 3,
            sigma2_floor: 1e-6,
            epsilon_var_min: 1e-12,
            k_min: 1e-6,
            l_floor: 1e-2,
        }
    }
}

impl FitSettings {
    /// The settings with another minimum number of observations.
    pub fn with_min_observations(mut self, n: u64) -> Self {
        self.min_observations = n;
        self
    }

    /// The settings with another floor on σ².
    pub fn with_sigma2_floor(mut self, floor: f64) -> Self {
        self.sigma2_floor = floor;
        self
    }

    /// The maximum-likelihood θ of observations with statistics `stats` (module docs), or `None`
    /// when there are too few of them.
    pub fn fit(&self, stats: &SufficientStats) -> Option<Theta> {
        if stats.n < self.min_observations.max(1) {
            return None;
        }
        let n = stats.n as f64;
        let flat = stats.sxx / n <= self.epsilon_var_min;
        let slope = if flat { 0.0 } else { stats.sxy / stats.sxx };
        let mut theta = if flat || slope.abs() < self.k_min {
            Theta {
                sigma2: 0.0,
                k: 0.0,
                epsilon0: stats.mean_epsilon,
            }
        } else {
            let intercept = stats.mean_epsilon_dot - slope * stats.mean_epsilon;
            Theta {
                sigma2: 0.0,
                k: -slope,
                epsilon0: intercept / -slope,
            }
        };
        theta.sigma2 = (stats.rss(&theta) / n).max(self.sigma2_floor);
        Some(theta)
    }
}

/// How redundant models are merged (module docs).
///
/// The default threshold on Λ is **16.27**, the 0.999 quantile of χ²(3). `target_models` fixes
/// the count instead: the closest pair is merged until that many models are left, whatever Λ.
/// Greedy merging may leave near-duplicate models of one generator; that is harmless for the
/// state, since two models with one θ share every membership pattern. How many models each
/// setting leaves, and how well they learn: docs/results.md (Models).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MergeSettings {
    /// Merge while the smallest likelihood-ratio statistic Λ is at most this (default 16.27).
    pub lr_threshold: f64,
    /// When set, merge the closest pair until this many models are left, whatever Λ.
    pub target_models: Option<usize>,
}

/// The 0.999 quantile of χ² with 3 degrees of freedom (the default merge threshold).
pub const CHI2_3_999: f64 = 16.266;
/// The 1 − 10⁻⁵ quantile of χ² with 3 degrees of freedom (a stricter merge threshold).
pub const CHI2_3_1E5: f64 = 25.902;

impl Default for MergeSettings {
    fn default() -> Self {
        MergeSettings {
            lr_threshold: CHI2_3_999,
            target_models: None,
        }
    }
}

impl MergeSettings {
    /// Merge until `n` models are left.
    pub fn with_target_models(mut self, n: usize) -> Self {
        self.target_models = Some(n);
        self
    }

    /// Merge while Λ ≤ `threshold`.
    pub fn with_lr_threshold(mut self, threshold: f64) -> Self {
        self.lr_threshold = threshold;
        self.target_models = None;
        self
    }
}

/// One generative model M_πc(θ, o).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Its index in [`ModelSet::models`]: the id that membership patterns name.
    pub id: u32,
    /// The controller whose dynamics it describes.
    pub controller: ContactSet,
    /// θ = [σ², K, ε0].
    pub theta: Theta,
    /// L, the normalising width of the ε axis (the controller's ε range).
    pub l: f64,
    /// How many segments were merged into it; the prior P(M) is proportional to it.
    pub support: u32,
    /// The object labels of those segments, label → count ("" for unknown objects).
    pub labels: BTreeMap<String, u32>,
    /// The pooled sufficient statistics of its data.
    pub stats: SufficientStats,
}

impl Model {
    /// ln P(o | M) = ln N(ε̇; −K(ε − ε0), σ²) − ln L.
    pub fn log_density(&self, epsilon: f64, epsilon_dot: f64) -> f64 {
        let r = epsilon_dot - self.theta.predict(epsilon);
        -0.5 * (2.0 * std::f64::consts::PI * self.theta.sigma2).ln()
            - r * r / (2.0 * self.theta.sigma2)
            - self.l.ln()
    }
}

/// How many segments and models model building saw and kept.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelCounts {
    /// Segments given to the builder.
    pub segments: usize,
    /// Segments with too few finite observations: no model.
    pub skipped: usize,
    /// Models before merging (one per fitted segment).
    pub before: usize,
    /// Models after merging.
    pub after: usize,
}

/// The settings a model set was built with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSettings {
    /// The fit's rules.
    pub fit: FitSettings,
    /// The merge rule.
    pub merge: MergeSettings,
    /// L of each controller that has models.
    pub l: BTreeMap<ContactSet, f64>,
}

/// The format name in models.json.
pub const MODELS_FORMAT: &str = "graspbag-models";
/// The version of the models.json format.
pub const MODELS_VERSION: u32 = 1;

/// All the models of the control basis — the content of models.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSet {
    /// Always [`MODELS_FORMAT`].
    pub format: String,
    /// [`MODELS_VERSION`].
    pub version: u32,
    /// How they were built.
    pub settings: ModelSettings,
    /// Segment and model counts.
    pub counts: ModelCounts,
    /// The models, ordered by controller (T1, T2, 12, T12), then by decreasing support; a model's
    /// `id` is its index here.
    pub models: Vec<Model>,
}

impl ModelSet {
    /// Fits a model to every segment with enough observations and merges the redundant ones.
    pub fn build(
        segments: &[SegmentObservations],
        fit: &FitSettings,
        merge: &MergeSettings,
    ) -> ModelSet {
        // One model per segment.
        let mut candidates: Vec<Candidate> = Vec::new();
        let mut skipped = 0;
        for segment in segments {
            let stats = SufficientStats::from_observations(&segment.observations);
            match stats.and_then(|s| fit.fit(&s).map(|theta| (s, theta))) {
                Some((stats, theta)) => {
                    let mut labels = BTreeMap::new();
                    labels.insert(segment.label.clone().unwrap_or_default(), 1);
                    candidates.push(Candidate {
                        controller: segment.controller,
                        stats,
                        theta,
                        support: 1,
                        labels,
                    });
                }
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

        let merged = merge_candidates(candidates, fit, merge);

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

    /// A model set with no models (for policies that need none, such as "always π_T12").
    pub fn empty() -> ModelSet {
        ModelSet::build(&[], &FitSettings::default(), &MergeSettings::default())
    }

    /// The models of controller `c`.
    pub fn of(&self, c: ContactSet) -> impl Iterator<Item = &Model> {
        self.models.iter().filter(move |m| m.controller == c)
    }

    /// Checks what serde cannot: the format, the version, ids equal to positions, finite
    /// parameters, σ² > 0, L > 0, support ≥ 1.
    pub fn validate(&self) -> Result<(), String> {
        if self.format != MODELS_FORMAT {
            return Err(format!(
                "format is {:?}, expected {MODELS_FORMAT:?}",
                self.format
            ));
        }
        if self.version != MODELS_VERSION {
            return Err(format!(
                "version is {}, this build reads {MODELS_VERSION}",
                self.version
            ));
        }
        for (i, m) in self.models.iter().enumerate() {
            if m.id as usize != i {
                return Err(format!("model at position {i} has id {}", m.id));
            }
            let t = &m.theta;
            let finite = t.k.is_finite() && t.epsilon0.is_finite() && t.sigma2.is_finite();
            if !finite || t.sigma2 <= 0.0 || !(m.l.is_finite() && m.l > 0.0) || m.support == 0 {
                return Err(format!(
                    "model {i}: θ = [{}, {}, {}], L = {}, support {}: parameters must be finite, \
                     σ² and L positive, support at least 1",
                    t.sigma2, t.k, t.epsilon0, m.l, m.support
                ));
            }
        }
        Ok(())
    }
}

struct Candidate {
    controller: ContactSet,
    stats: SufficientStats,
    theta: Theta,
    support: u32,
    labels: BTreeMap<String, u32>,
}

/// Λ of merging `a` and `b`, and the pooled fit.
fn merge_statistic(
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
fn merge_candidates(
    mut models: Vec<Candidate>,
    fit: &FitSettings,
    merge: &MergeSettings,
) -> Vec<Candidate> {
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
        for j in i + 1..n {
            if models[i].controller == models[j].controller {
                heap.push(entry(&models, &version, i, j));
            }
        }
    }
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
fn absorb(models: &mut [Candidate], i: usize, j: usize, fit: &FitSettings) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The plain O(m³) search the heap replaces: the reference it must agree with.
    fn merge_candidates_brute(
        mut models: Vec<Candidate>,
        fit: &FitSettings,
        merge: &MergeSettings,
    ) -> Vec<Candidate> {
        let n = models.len();
        let mut alive = vec![true; n];
        let mut count = n;
        // Λ of every same-controller pair (i < j); NaN for pairs of different controllers.
        let mut lambda = vec![f64::NAN; n * n];
        for i in 0..n {
            for j in i + 1..n {
                if models[i].controller == models[j].controller {
                    lambda[i * n + j] = merge_statistic(&models[i], &models[j], fit).0;
                }
            }
        }
        loop {
            if merge.target_models.is_some_and(|t| count <= t) {
                break;
            }
            let mut best: Option<(usize, usize, f64)> = None;
            for i in (0..n).filter(|&i| alive[i]) {
                for j in (i + 1..n).filter(|&j| alive[j]) {
                    let l = lambda[i * n + j];
                    if !l.is_nan() && best.is_none_or(|(_, _, b)| l < b) {
                        best = Some((i, j, l));
                    }
                }
            }
            let Some((i, j, l)) = best else { break };
            if merge.target_models.is_none() && l > merge.lr_threshold {
                break;
            }
            absorb(&mut models, i, j, fit);
            alive[j] = false;
            count -= 1;
            for k in (0..n).filter(|&k| alive[k] && k != i) {
                if models[k].controller == models[i].controller {
                    let (lo, hi) = (k.min(i), k.max(i));
                    lambda[lo * n + hi] = merge_statistic(&models[lo], &models[hi], fit).0;
                }
            }
        }
        models
            .into_iter()
            .zip(alive)
            .filter_map(|(m, a)| a.then_some(m))
            .collect()
    }

    #[test]
    fn heap_merging_agrees_with_the_plain_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut segments = Vec::new();
        let generators: Vec<Theta> = (0..4)
            .map(|_| Theta {
                sigma2: 1e-4 * rng.random_range(0.5..2.0),
                k: rng.random_range(0.1..0.7),
                epsilon0: rng.random_range(0.0..0.5),
            })
            .collect();
        for i in 0..60 {
            let c = ContactSet::ALL[i % 2];
            let theta = generators[rng.random_range(0..4)];
            let n = rng.random_range(4..15);
            segments.push(synthetic(&mut rng, c, theta, n, (0.1, 1.4)));
        }
        let fit = FitSettings::default();
        let candidates = || -> Vec<Candidate> {
            segments
                .iter()
                .map(|s| {
                    let stats = SufficientStats::from_observations(&s.observations).unwrap();
                    Candidate {
                        controller: s.controller,
                        stats,
                        theta: fit.fit(&stats).unwrap(),
                        support: 1,
                        labels: BTreeMap::new(),
                    }
                })
                .collect()
        };
        for merge in [
            MergeSettings::default(),
            MergeSettings::default().with_lr_threshold(1e9),
            MergeSettings::default().with_target_models(7),
        ] {
            let fast = merge_candidates(candidates(), &fit, &merge);
            let slow = merge_candidates_brute(candidates(), &fit, &merge);
            assert_eq!(fast.len(), slow.len(), "{merge:?}");
            for (a, b) in fast.iter().zip(&slow) {
                assert_eq!((a.controller, a.support), (b.controller, b.support));
                assert_eq!(a.stats, b.stats);
            }
        }
    }

    /// A segment generated by ε̇ = −K(ε − ε0) + N(0, σ²), ε sampled across a range.
    fn synthetic(
        rng: &mut ChaCha8Rng,
        controller: ContactSet,
        theta: Theta,
        n: usize,
        range: (f64, f64),
    ) -> SegmentObservations {
        let observations = (0..n)
            .map(|_| {
                let e = rng.random_range(range.0..range.1);
                (e, theta.predict(e) + gaussian(rng) * theta.sigma2.sqrt())
            })
            .collect();
        SegmentObservations {
            controller,
            label: Some("toy".into()),
            observations,
        }
    }

    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        // Box–Muller.
        let u: f64 = rng.random_range(f64::EPSILON..1.0);
        let v: f64 = rng.random();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    #[test]
    fn closed_form_fit_recovers_the_generator() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let truth = Theta {
            sigma2: 4e-4,
            k: 0.35,
            epsilon0: 0.2,
        };
        let seg = synthetic(&mut rng, ContactSet::T1, truth, 4000, (0.1, 1.5));
        let stats = SufficientStats::from_observations(&seg.observations).unwrap();
        let theta = FitSettings::default().fit(&stats).unwrap();
        assert!((theta.k - truth.k).abs() < 0.01, "K = {}", theta.k);
        assert!(
            (theta.epsilon0 - truth.epsilon0).abs() < 0.01,
            "ε0 = {}",
            theta.epsilon0
        );
        assert!(
            (theta.sigma2 / truth.sigma2 - 1.0).abs() < 0.06,
            "σ² = {}",
            theta.sigma2
        );
    }

    #[test]
    fn nan_observations_are_skipped_and_short_segments_get_no_model() {
        let fit = FitSettings::default();
        let obs = [(1.0, f64::NAN), (0.8, -0.2), (0.66, -0.14)];
        let stats = SufficientStats::from_observations(&obs).unwrap();
        assert_eq!(stats.n, 2);
        assert!(fit.fit(&stats).is_none());
        assert!(fit.with_min_observations(2).fit(&stats).is_some());
        assert!(SufficientStats::from_observations(&[(f64::NAN, 0.0)]).is_none());
    }

    #[test]
    fn degenerate_segments_follow_the_documented_rules() {
        let fit = FitSettings::default();
        // ε never moves: K = 0, ε0 = that ε, σ² floored.
        let flat = SufficientStats::from_observations(&[(0.5, 0.0); 5]).unwrap();
        let theta = fit.fit(&flat).unwrap();
        assert_eq!(theta.k, 0.0);
        assert!((theta.epsilon0 - 0.5).abs() < 1e-12);
        assert_eq!(theta.sigma2, fit.sigma2_floor);
        // Points exactly on a line: σ² floored, the line exact.
        let line: Vec<(f64, f64)> = (0..6)
            .map(|i| {
                let e = 0.1 * i as f64;
                (e, -0.5 * (e - 0.2))
            })
            .collect();
        let theta = fit
            .fit(&SufficientStats::from_observations(&line).unwrap())
            .unwrap();
        assert!((theta.k - 0.5).abs() < 1e-9 && (theta.epsilon0 - 0.2).abs() < 1e-9);
        assert_eq!(theta.sigma2, fit.sigma2_floor);
    }

    #[test]
    fn pooled_statistics_equal_the_statistics_of_the_union() {
        let a = [(0.1, 0.3), (0.5, -0.2), (0.9, 0.05)];
        let b = [(1.5, -0.4), (2.0, 0.1), (0.2, 0.0), (0.7, -0.3)];
        let all: Vec<_> = a.iter().chain(&b).copied().collect();
        let pooled = SufficientStats::from_observations(&a)
            .unwrap()
            .pool(&SufficientStats::from_observations(&b).unwrap());
        let direct = SufficientStats::from_observations(&all).unwrap();
        for (x, y) in [
            (pooled.mean_epsilon, direct.mean_epsilon),
            (pooled.mean_epsilon_dot, direct.mean_epsilon_dot),
            (pooled.sxx, direct.sxx),
            (pooled.sxy, direct.sxy),
            (pooled.syy, direct.syy),
            (pooled.epsilon_min, direct.epsilon_min),
            (pooled.epsilon_max, direct.epsilon_max),
        ] {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        assert_eq!(pooled.n, direct.n);
    }

    #[test]
    fn merging_joins_one_generator_and_keeps_two_apart() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let slow = Theta {
            sigma2: 1e-4,
            k: 0.2,
            epsilon0: 0.1,
        };
        let fast = Theta {
            sigma2: 1e-4,
            k: 0.6,
            epsilon0: 0.4,
        };
        let mut segments = Vec::new();
        let labelled = |mut s: SegmentObservations, label: &str| {
            s.label = Some(label.to_owned());
            s
        };
        for _ in 0..20 {
            let s = synthetic(&mut rng, ContactSet::T12, slow, 10, (0.1, 1.2));
            segments.push(labelled(s, "slow"));
            let s = synthetic(&mut rng, ContactSet::T12, fast, 10, (0.4, 1.5));
            segments.push(labelled(s, "fast"));
        }
        // The same dynamics under another controller never merge with π_T12's.
        for _ in 0..5 {
            let s = synthetic(&mut rng, ContactSet::T1, slow, 10, (0.1, 1.2));
            segments.push(labelled(s, "slow"));
        }
        segments.push(SegmentObservations {
            controller: ContactSet::T1,
            label: None,
            observations: vec![(1.0, f64::NAN), (0.9, -0.1)],
        });
        // The strict test: one model per generator.
        let strict = MergeSettings::default().with_lr_threshold(CHI2_3_1E5);
        let set = ModelSet::build(&segments, &FitSettings::default(), &strict);
        set.validate().unwrap();
        assert_eq!(set.counts.segments, 46);
        assert_eq!(set.counts.skipped, 1);
        assert_eq!(set.counts.before, 45);
        assert_eq!(set.counts.after, 3, "{:#?}", set.models);
        let t12: Vec<&Model> = set.of(ContactSet::T12).collect();
        assert_eq!(t12.len(), 2);
        assert!(t12.iter().all(|m| m.support == 20));
        let mut ks: Vec<f64> = t12.iter().map(|m| m.theta.k).collect();
        ks.sort_by(f64::total_cmp);
        assert!(
            (ks[0] - 0.2).abs() < 0.02 && (ks[1] - 0.6).abs() < 0.02,
            "{ks:?}"
        );
        let t1: Vec<&Model> = set.of(ContactSet::T1).collect();
        assert_eq!(t1.len(), 1);
        assert_eq!(t1[0].support, 5);
        assert_eq!(t1[0].labels["slow"], 5);
        // The default test: never a model that mixes the generators, at most two of each.
        let set = ModelSet::build(
            &segments,
            &FitSettings::default(),
            &MergeSettings::default(),
        );
        assert!(set.of(ContactSet::T12).count() <= 4, "{:?}", set.counts);
        for m in set.of(ContactSet::T12) {
            assert_eq!(m.labels.len(), 1, "{:?}", m.labels);
            let want = if m.labels.contains_key("slow") {
                slow
            } else {
                fast
            };
            assert!(
                (m.theta.k - want.k).abs() < 0.03,
                "{:?} vs {want:?}",
                m.theta
            );
        }
        // A target count overrides the test.
        let set = ModelSet::build(
            &segments,
            &FitSettings::default(),
            &MergeSettings::default().with_target_models(2),
        );
        assert_eq!(set.counts.after, 2);
        assert_eq!(set.of(ContactSet::T1).count(), 1);
    }

    #[test]
    fn converged_segments_are_read_from_a_trial_record() {
        use grasp::math::Pose;
        use grasp::trial::{Action, EndReason, ObjectInfo, Observation, Outcome, Step};
        let step = |probe, c, e: f64, d: f64, converged, action| Step {
            contacts: Vec::new(),
            observation: Observation {
                probe_index: probe,
                contact_set: c,
                epsilon: e,
                epsilon_dot: d,
                converged,
            },
            action,
        };
        let (t1, t12) = (ContactSet::T1, ContactSet::T12);
        let nan = f64::NAN;
        let steps = vec![
            // π_T1 converges at probe 2 and the agent switches: a converged segment of 3 probes.
            step(0, t1, 1.0, nan, false, Some(Action::Keep)),
            step(1, t1, 0.5, -0.5, false, Some(Action::Keep)),
            step(2, t1, 0.495, -0.005, true, Some(Action::Switch(t12))),
            // π_T12 switched away before converging: no model.
            step(3, t12, 0.495, nan, false, Some(Action::Keep)),
            step(4, t12, 0.3, -0.195, false, Some(Action::Switch(t1))),
            // π_T1 again, converged at the last probe.
            step(5, t1, 0.3, nan, false, Some(Action::Keep)),
            step(6, t1, 0.2, -0.1, false, Some(Action::Keep)),
            step(7, t1, 0.195, -0.005, true, None),
        ];
        let record = TrialRecord {
            trial_id: 4,
            family: None,
            object: ObjectInfo {
                label: "prism".into(),
                dimensions: Vec::new(),
                pose: Pose::identity(),
                mesh_uri: String::new(),
            },
            steps,
            outcome: Outcome {
                trial_id: 4,
                end_reason: EndReason::Terminated,
                mu0: Some(0.1),
                score: 0.9,
                n_probes: 8,
            },
        };
        let segments = SegmentObservations::from_record(&record);
        assert_eq!(segments.len(), 2);
        assert!(segments.iter().all(|s| s.controller == t1));
        assert!(segments.iter().all(|s| s.label.as_deref() == Some("prism")));
        assert_eq!(segments[0].observations.len(), 3);
        assert_eq!(segments[0].observations[2], (0.495, -0.005));
        assert_eq!(segments[1].observations.len(), 3);
        assert_eq!(segments[1].observations[0].0, 0.3);
    }

    #[test]
    fn models_json_round_trips() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let theta = Theta {
            sigma2: 1e-4,
            k: 0.3,
            epsilon0: 0.2,
        };
        let segments: Vec<_> = (0..4)
            .map(|_| synthetic(&mut rng, ContactSet::F12, theta, 8, (0.2, 1.0)))
            .collect();
        let set = ModelSet::build(
            &segments,
            &FitSettings::default(),
            &MergeSettings::default(),
        );
        let json = serde_json::to_string_pretty(&set).unwrap();
        assert!(json.contains("\"12\""), "{json}");
        let back: ModelSet = serde_json::from_str(&json).unwrap();
        assert_eq!(back, set);
    }
}

//! The data of the figures of `graspbag experiment` (docs/design.md §7), shaped from a
//! [`StudyResult`]: every point, line, bin and axis range in data units. The binary draws them
//! (colours, fonts, pixels); nothing here knows about pixels.
//!
//! - **Learning curves** ([`learning_curves`]), the paper's figure 4: the grasp score 1 − μ0 of
//!   each online learning trial against its 1-based trial number, for all objects and for each
//!   family, smoothed over a trailing window of [`SMOOTHING_WINDOW`] trials (the point at trial i
//!   is the mean of the finite scores of the window's last trial i and the 9 before it; per
//!   family, the window runs over that family's trials in order, and the point sits at the global
//!   number of its last trial). A [`TREND_WINDOW`]-trial mean and the native and learned mean
//!   scores on the evaluation objects are there for reference.
//! - **Score histograms** ([`score_histograms`]), figure 5: the score distributions of native and
//!   learned on the shared evaluation objects, [`HISTOGRAM_BINS`] bins over [0, 1], as fractions
//!   of the finite scores, with the [`ScoreSummary`] (the same `frac_above_0.8` as summary.json)
//!   of each.
//! - **Phase portraits** ([`phase_portraits`]), figure 1: per controller π_c, each of its models
//!   as the line ε̇ = −K(ε − ε0) over the ε range of its data, with a ±σ band, labelled with the
//!   object family seen most often with it; and the (ε, ε̇) trajectories of
//!   [`TRAJECTORIES_PER_FAMILY`] model-building trials per family run by that controller.
//! - **Transition graphs** ([`transition_graphs`]), figure 1's right panel: per controller, the
//!   membership patterns q the learned policy's evaluation trials visited and the changes of q
//!   between them, counted ([`TransitionGraph`]).
//! - **Haptic categories**: drawn from summary.json's `categories` ([`crate::categories`]).
//!
//! ```
//! use learn::figures::{histogram, sliding_mean};
//!
//! let m = sliding_mean(&[0.2, 0.4, 0.9], 2);
//! assert_eq!(m[0], None);
//! assert!((m[1].unwrap() - 0.3).abs() < 1e-12);
//! let h = histogram(&[0.05, 0.95, 1.0], 2);
//! assert!((h[1] - 2.0 / 3.0).abs() < 1e-12);
//! ```

use grasp::contact::ContactSet;
use grasp::stats::ScoreSummary;
use grasp::trial::{ObjectFamily, TrialRecord};

use crate::model::{Model, ModelSet, Regressor};
use crate::state::Estimator;
use crate::study::StudyResult;

/// The window of the smoothed learning curves (the paper's 10 data points).
pub const SMOOTHING_WINDOW: usize = 10;

/// The window of the longer reference mean on the learning curves.
pub const TREND_WINDOW: usize = 100;

/// Bins of the score histograms over [0, 1].
pub const HISTOGRAM_BINS: usize = 20;

/// Model-building trials shown per family in each phase portrait.
pub const TRAJECTORIES_PER_FAMILY: usize = 2;

/// The panels of the learning curves, in order: all objects (`None`), then each family.
pub const LEARNING_CURVE_PANELS: [Option<ObjectFamily>; 4] = [
    None,
    Some(ObjectFamily::Cylinder),
    Some(ObjectFamily::Cube),
    Some(ObjectFamily::Prism),
];

/// Trailing means over `window` consecutive values: entry i is the mean of the finite values
/// among `values[i + 1 − window ..= i]`, `None` for i < window − 1 or when none is finite.
pub fn sliding_mean(values: &[f64], window: usize) -> Vec<Option<f64>> {
    let window = window.max(1);
    (0..values.len())
        .map(|i| {
            if i + 1 < window {
                return None;
            }
            mean(&values[i + 1 - window..=i])
        })
        .collect()
}

/// The fraction of the finite `scores` in each of `bins` equal bins over [0, 1]; a score of
/// exactly 1 falls in the last bin, scores outside [0, 1] are clamped into the end bins.
pub fn histogram(scores: &[f64], bins: usize) -> Vec<f64> {
    let bins = bins.max(1);
    let mut counts = vec![0u64; bins];
    let mut n = 0u64;
    for &s in scores.iter().filter(|s| s.is_finite()) {
        let b = ((s * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        counts[b] += 1;
        n += 1;
    }
    counts
        .into_iter()
        .map(|c| if n == 0 { 0.0 } else { c as f64 / n as f64 })
        .collect()
}

/// The mean of the finite `values`; `None` when none is finite.
pub fn mean(values: &[f64]) -> Option<f64> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64)
}

/// `[lo, hi]` widened by `frac` of its span on each side (the span at least 1e-3); `[0, 1]`
/// widened when either end is not finite.
pub fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(1e-3);
    (lo - frac * span, hi + frac * span)
}

/// The smallest and largest of `values` (∞ and −∞ when there are none).
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    })
}

/// Whether `record` belongs to the panel of `family` (`None`: every record).
fn of_family(record: &TrialRecord, family: Option<ObjectFamily>) -> bool {
    family.is_none() || record.family == family
}

/// The mean score of `records` (of `family`, or all); `None` when no score is finite.
pub fn mean_score(records: &[TrialRecord], family: Option<ObjectFamily>) -> Option<f64> {
    let scores: Vec<f64> = records
        .iter()
        .filter(|r| of_family(r, family))
        .map(|r| r.outcome.score)
        .collect();
    mean(&scores)
}

// ---------------------------------------------------------------------------------------------
// Figure 4: learning curves.

/// The learning curves: one panel per entry of [`LEARNING_CURVE_PANELS`].
#[derive(Debug, Clone, PartialEq)]
pub struct LearningCurves {
    /// Online learning trials in all.
    pub trials: usize,
    /// The right end of every panel's trial-number axis (the trial count, at least 1); the
    /// axis starts at 0 and the score axis is [0, 1].
    pub x_max: f64,
    /// The panels.
    pub panels: Vec<LearningCurve>,
}

/// One panel of the learning curves: the trials of one family (or all), in order.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningCurve {
    /// The family; `None` for all objects.
    pub family: Option<ObjectFamily>,
    /// (1-based global trial number, score) of each of the panel's trials, in order; the score
    /// is NaN where it was not computed.
    pub points: Vec<(f64, f64)>,
    /// The mean of the panel's finite scores.
    pub mean: Option<f64>,
    /// Native's mean score on the evaluation objects of the family (or all).
    pub native_eval: Option<f64>,
    /// The learned policy's mean score on the evaluation objects of the family (or all).
    pub learned_eval: Option<f64>,
    /// The [`SMOOTHING_WINDOW`]-trial trailing mean, at the trial number of each window's last
    /// trial, where it is defined.
    pub smoothed: Vec<(f64, f64)>,
    /// The [`TREND_WINDOW`]-trial trailing mean, likewise.
    pub trend: Vec<(f64, f64)>,
}

impl LearningCurve {
    /// The panel of `family` (`None`: all objects) from the online `learning` trials (in order)
    /// and the `native` and `learned` evaluation trials.
    pub fn of(
        learning: &[TrialRecord],
        native: &[TrialRecord],
        learned: &[TrialRecord],
        family: Option<ObjectFamily>,
    ) -> LearningCurve {
        let points: Vec<(f64, f64)> = learning
            .iter()
            .enumerate()
            .filter(|(_, r)| of_family(r, family))
            .map(|(i, r)| ((i + 1) as f64, r.outcome.score))
            .collect();
        let scores: Vec<f64> = points.iter().map(|p| p.1).collect();
        let smoothed = |window: usize| -> Vec<(f64, f64)> {
            sliding_mean(&scores, window)
                .into_iter()
                .zip(&points)
                .filter_map(|(m, p)| m.map(|m| (p.0, m)))
                .collect()
        };
        LearningCurve {
            family,
            mean: mean(&scores),
            native_eval: mean_score(native, family),
            learned_eval: mean_score(learned, family),
            smoothed: smoothed(SMOOTHING_WINDOW),
            trend: smoothed(TREND_WINDOW),
            points,
        }
    }
}

/// The learning curves of a study (module docs).
pub fn learning_curves(result: &StudyResult) -> LearningCurves {
    let trials = &result.learning;
    LearningCurves {
        trials: trials.len(),
        x_max: (trials.len().max(1)) as f64,
        panels: LEARNING_CURVE_PANELS
            .into_iter()
            .map(|family| {
                LearningCurve::of(
                    trials,
                    &result.native.records,
                    &result.learned.records,
                    family,
                )
            })
            .collect(),
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 5: score histograms.

/// The score histograms of native and learned on the same evaluation objects.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreHistograms {
    /// Native: one random controller to convergence.
    pub native: ScoreHistogram,
    /// The learned policy.
    pub learned: ScoreHistogram,
    /// The top of both panels' fraction axis: the highest bin rounded up to a multiple of 0.05,
    /// plus 0.02, within [0.05, 1] (the score axis is [0, 1]).
    pub y_max: f64,
}

/// One policy's score distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreHistogram {
    /// The fraction above 0.8 with its interval, the mean score, the trials.
    pub summary: ScoreSummary,
    /// The fraction of the finite scores in each of [`HISTOGRAM_BINS`] bins ([`histogram`]).
    pub fractions: Vec<f64>,
}

impl ScoreHistogram {
    /// The histogram of the scores of `records`.
    pub fn of(records: &[TrialRecord]) -> ScoreHistogram {
        let scores: Vec<f64> = records.iter().map(|r| r.outcome.score).collect();
        ScoreHistogram {
            summary: ScoreSummary::of(&scores),
            fractions: histogram(&scores, HISTOGRAM_BINS),
        }
    }

    /// Each bin as (its lower score, its upper score, the fraction in it), in score order.
    pub fn bins(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let width = 1.0 / self.fractions.len() as f64;
        self.fractions.iter().enumerate().map(move |(b, &f)| {
            let lo = b as f64 * width;
            (lo, lo + width, f)
        })
    }
}

impl ScoreHistograms {
    /// The histograms of the `native` and `learned` evaluation trials.
    pub fn of(native: &[TrialRecord], learned: &[TrialRecord]) -> ScoreHistograms {
        let (native, learned) = (ScoreHistogram::of(native), ScoreHistogram::of(learned));
        let peak = native
            .fractions
            .iter()
            .chain(&learned.fractions)
            .copied()
            .fold(0.0, f64::max);
        ScoreHistograms {
            native,
            learned,
            y_max: ((peak / 0.05).ceil() * 0.05 + 0.02).clamp(0.05, 1.0),
        }
    }
}

/// The score histograms of a study (module docs).
pub fn score_histograms(result: &StudyResult) -> ScoreHistograms {
    ScoreHistograms::of(&result.native.records, &result.learned.records)
}

// ---------------------------------------------------------------------------------------------
// Figure 1: phase portraits.

/// One controller's panel of the phase portraits, in the (ε, ε̇) plane.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasePortrait {
    /// The controller π_c.
    pub controller: ContactSet,
    /// Its models.
    pub models: usize,
    /// The segments merged into them (their supports added up).
    pub segments: u32,
    /// The line of each model whose parameters and ε range are finite.
    pub lines: Vec<ModelLine>,
    /// Per family in [`ObjectFamily::ALL`] order, up to [`TRAJECTORIES_PER_FAMILY`] of the first
    /// model-building trials of π_c with at least two points: converged ones first, topped up with
    /// unconverged ones when too few converged.
    pub trajectories: Vec<Trajectory>,
    /// The ε axis: from 0 (or the smallest ε shown, if below) to the largest, widened by 4%.
    pub x_range: (f64, f64),
    /// The ε̇ axis: over every band, trajectory point and 0, widened by 6%.
    pub y_range: (f64, f64),
}

/// A model's line ε̇ = −K(ε − ε0) and its ±σ band over the ε range of its data.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelLine {
    /// The family seen most often with the model (ties to the first in label order); `None`
    /// when none of its labels is a family.
    pub family: Option<ObjectFamily>,
    /// Segments merged into the model.
    pub support: u32,
    /// (ε, ε̇) at the smallest and at the largest ε of its data.
    pub line: [(f64, f64); 2],
    /// The band's corners: the line + σ from the smallest ε to the largest, then − σ back.
    pub band: [(f64, f64); 4],
}

impl ModelLine {
    /// The line of `model`, fitted on `regressor` x = ε − w·ε̇, in the (ε, ε̇) plane (a point
    /// at x with ε̇ = −K(x − ε0) lies at ε = x + w·ε̇); `None` when its range, σ, K or ε0 is not
    /// finite.
    pub fn of(model: &Model, regressor: Regressor) -> Option<ModelLine> {
        let (lo, hi) = (model.stats.epsilon_min, model.stats.epsilon_max);
        let sigma = model.theta.sigma2.max(0.0).sqrt();
        let finite = [lo, hi, sigma, model.theta.k, model.theta.epsilon0]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return None;
        }
        let (a, b) = (model.theta.predict(lo), model.theta.predict(hi));
        let w = regressor.weight();
        let at = |x: f64, epsilon_dot: f64| (x + w * epsilon_dot, epsilon_dot);
        Some(ModelLine {
            family: dominant_family(model),
            support: model.support,
            line: [at(lo, a), at(hi, b)],
            band: [
                at(lo, a + sigma),
                at(hi, b + sigma),
                at(hi, b - sigma),
                at(lo, a - sigma),
            ],
        })
    }
}

/// A model-building trial's (ε, ε̇) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The object's family.
    pub family: ObjectFamily,
    /// The finite (ε, ε̇) observations, probe by probe, up to and including the first converged
    /// probe.
    pub points: Vec<(f64, f64)>,
    /// Whether the controller converged (the last point is the converged probe's).
    pub converged: bool,
}

/// The (ε, ε̇) observations of a model-building trial, up to and including its first converged
/// probe, finite pairs only, and whether it converged.
fn trajectory(record: &TrialRecord) -> (Vec<(f64, f64)>, bool) {
    let mut out = Vec::new();
    for step in &record.steps {
        let o = &step.observation;
        if o.epsilon.is_finite() && o.epsilon_dot.is_finite() {
            out.push((o.epsilon, o.epsilon_dot));
        }
        if o.converged {
            return (out, true);
        }
    }
    (out, false)
}

/// The controller a model-building trial ran (its first probe's contact set).
fn controller_of(record: &TrialRecord) -> Option<ContactSet> {
    record.steps.first().map(|s| s.observation.contact_set)
}

/// The family seen most often with a model (ties to the first in label order).
fn dominant_family(model: &Model) -> Option<ObjectFamily> {
    model
        .labels
        .iter()
        .filter_map(|(l, n)| ObjectFamily::from_label(l).map(|f| (f, *n)))
        .fold(None::<(ObjectFamily, u32)>, |best, x| match best {
            Some(b) if b.1 >= x.1 => Some(b),
            _ => Some(x),
        })
        .map(|(f, _)| f)
}

impl PhasePortrait {
    /// The panel of `controller` from the `models` (of every controller) and the
    /// model-building trials `records` (module docs).
    pub fn of(models: &ModelSet, records: &[TrialRecord], controller: ContactSet) -> PhasePortrait {
        let regressor = models.settings.fit.regressor;
        let models: Vec<&Model> = models.of(controller).collect();
        let lines: Vec<ModelLine> = models
            .iter()
            .filter_map(|m| ModelLine::of(m, regressor))
            .collect();
        let segments: u32 = models.iter().map(|m| m.support).sum();
        let mut trajectories: Vec<Trajectory> = Vec::new();
        for family in ObjectFamily::ALL {
            let candidates: Vec<(Vec<(f64, f64)>, bool)> = records
                .iter()
                .filter(|r| r.family == Some(family) && controller_of(r) == Some(controller))
                .map(trajectory)
                .filter(|(t, _)| t.len() >= 2)
                .collect();
            let converged = candidates.iter().filter(|c| c.1);
            let unconverged = candidates.iter().filter(|c| !c.1);
            trajectories.extend(
                converged
                    .chain(unconverged)
                    .take(TRAJECTORIES_PER_FAMILY)
                    .map(|(t, c)| Trajectory {
                        family,
                        points: t.clone(),
                        converged: *c,
                    }),
            );
        }
        let (x_lo, x_hi) = bounds(
            lines.iter().flat_map(|l| [l.line[0].0, l.line[1].0]).chain(
                trajectories
                    .iter()
                    .flat_map(|t| t.points.iter().map(|p| p.0)),
            ),
        );
        let (y_lo, y_hi) = bounds(
            lines
                .iter()
                .flat_map(|l| l.band.iter().map(|p| p.1))
                .chain(
                    trajectories
                        .iter()
                        .flat_map(|t| t.points.iter().map(|p| p.1)),
                )
                .chain([0.0]),
        );
        PhasePortrait {
            controller,
            models: models.len(),
            segments,
            lines,
            trajectories,
            // ε ≥ 0: the axis starts at ε = 0 (less a margin).
            x_range: padded(x_lo.min(0.0), x_hi, 0.04),
            y_range: padded(y_lo, y_hi, 0.06),
        }
    }
}

/// The phase portraits of a study, one per controller in [`ContactSet::ALL`] order (module docs).
pub fn phase_portraits(result: &StudyResult) -> Vec<PhasePortrait> {
    ContactSet::ALL
        .into_iter()
        .map(|c| PhasePortrait::of(&result.models, &result.model_records, c))
        .collect()
}

/// Patterns drawn per transition graph: the most visited ones.
pub const GRAPH_NODES: usize = 10;

/// One membership pattern q of a transition graph.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternNode {
    /// q as its models' letters within the controller (A = the most supported model), "B,C".
    pub name: String,
    /// Times a trial entered q (at a segment's first defined pattern or by a change of q).
    pub visits: u64,
    /// Where it is drawn: on the unit circle, in pattern order from the top, clockwise.
    pub position: (f64, f64),
}

/// The graph of transitions between the membership patterns of one controller (the right panel
/// of the paper's figure 1), as the learned policy's evaluation trials took them.
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionGraph {
    /// The controller π_c.
    pub controller: ContactSet,
    /// The [`GRAPH_NODES`] most visited patterns, in pattern order.
    pub nodes: Vec<PatternNode>,
    /// (from, to, count): changes of q from one drawn pattern to another within a segment.
    pub edges: Vec<(usize, usize, u64)>,
    /// Distinct patterns visited (drawn or not).
    pub patterns: usize,
    /// Changes of q counted (between drawn patterns or not).
    pub transitions: u64,
}

/// A model's letter within its controller: A … Z, then M26, M27, ….
fn letter(index: usize) -> String {
    match u8::try_from(index) {
        Ok(i) if i < 26 => char::from(b'A' + i).to_string(),
        _ => format!("M{index}"),
    }
}

impl TransitionGraph {
    /// The graph of `controller` from the trials `records` under the estimator of `models`
    /// (module docs): within each run of consecutive probes of π_c, every change of the defined
    /// pattern q is a transition; probes where q is undefined are passed over.
    pub fn of(
        models: &ModelSet,
        estimator: &Estimator,
        records: &[TrialRecord],
        controller: ContactSet,
    ) -> TransitionGraph {
        use std::collections::BTreeMap;
        let first_id = models
            .models
            .iter()
            .position(|m| m.controller == controller)
            .unwrap_or(0);
        let mut visits: BTreeMap<Vec<u32>, u64> = BTreeMap::new();
        let mut changes: BTreeMap<(Vec<u32>, Vec<u32>), u64> = BTreeMap::new();
        for record in records {
            let mut current: Option<Vec<u32>> = None;
            for step in &record.steps {
                let o = &step.observation;
                if o.contact_set != controller {
                    current = None;
                    continue;
                }
                // Undefined, or empty (a controller without models): passed over.
                let Some(q) = estimator
                    .pattern(controller, o.epsilon, o.epsilon_dot)
                    .filter(|q| !q.is_empty())
                else {
                    continue;
                };
                let q = q.ids().to_vec();
                if current.as_ref() == Some(&q) {
                    continue;
                }
                *visits.entry(q.clone()).or_default() += 1;
                if let Some(previous) = current.replace(q.clone()) {
                    *changes.entry((previous, q)).or_default() += 1;
                }
            }
        }
        let mut drawn: Vec<(&Vec<u32>, u64)> = visits.iter().map(|(q, n)| (q, *n)).collect();
        drawn.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
        drawn.truncate(GRAPH_NODES);
        drawn.sort_by(|a, b| a.0.cmp(b.0));
        let n = drawn.len().max(1) as f64;
        let nodes = drawn
            .iter()
            .enumerate()
            .map(|(i, (q, visits))| {
                let angle = std::f64::consts::TAU * i as f64 / n;
                PatternNode {
                    name: q
                        .iter()
                        .map(|id| letter((*id as usize).saturating_sub(first_id)))
                        .collect::<Vec<_>>()
                        .join(","),
                    visits: *visits,
                    position: (angle.sin(), angle.cos()),
                }
            })
            .collect();
        let index = |q: &Vec<u32>| drawn.iter().position(|(d, _)| *d == q);
        let edges = changes
            .iter()
            .filter_map(|((a, b), count)| Some((index(a)?, index(b)?, *count)))
            .collect();
        TransitionGraph {
            controller,
            nodes,
            edges,
            patterns: visits.len(),
            transitions: changes.values().sum(),
        }
    }
}

/// The transition graphs of a study's learned policy on its evaluation objects, one per
/// controller in [`ContactSet::ALL`] order.
pub fn transition_graphs(result: &StudyResult) -> Vec<TransitionGraph> {
    let estimator = Estimator::new(&result.models, result.settings.learn.estimator);
    ContactSet::ALL
        .into_iter()
        .map(|c| TransitionGraph::of(&result.models, &estimator, &result.learned.records, c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::math::Pose;
    use grasp::trial::{EndReason, ObjectInfo, Observation, Outcome, Step};

    use crate::model::{FitSettings, MergeSettings, SegmentObservations};

    /// A trial of `family` that scored `score`, run by `controller` through `observations`
    /// (ε, ε̇, converged).
    fn record(
        family: Option<ObjectFamily>,
        score: f64,
        controller: ContactSet,
        observations: &[(f64, f64, bool)],
    ) -> TrialRecord {
        TrialRecord {
            trial_id: 0,
            family,
            object: ObjectInfo {
                label: family.map_or("", |f| f.label()).to_owned(),
                dimensions: vec![],
                pose: Pose::identity(),
                mesh_uri: String::new(),
            },
            steps: observations
                .iter()
                .enumerate()
                .map(|(i, &(epsilon, epsilon_dot, converged))| Step {
                    contacts: vec![],
                    observation: Observation {
                        probe_index: i as u32,
                        contact_set: controller,
                        epsilon,
                        epsilon_dot,
                        converged,
                    },
                    action: None,
                    hand: None,
                })
                .collect(),
            outcome: Outcome {
                trial_id: 0,
                end_reason: EndReason::Terminated,
                mu0: Some(1.0 - score),
                score,
                n_probes: observations.len() as u32,
            },
        }
    }

    /// A converged segment of π_T1 on the line ε̇ = −K(ε − ε0), ε from 0.2 to 1.1, ±0.003 noise.
    fn line_segment(label: Option<&str>, k: f64, e0: f64) -> SegmentObservations {
        SegmentObservations {
            controller: ContactSet::T1,
            label: label.map(str::to_owned),
            observations: (0..10)
                .map(|i| {
                    let e = 0.2 + 0.1 * i as f64;
                    (e, -k * (e - e0) + if i % 2 == 0 { 0.003 } else { -0.003 })
                })
                .collect(),
        }
    }

    fn scored(family: ObjectFamily, score: f64) -> TrialRecord {
        record(Some(family), score, ContactSet::T12, &[])
    }

    #[test]
    fn sliding_mean_is_trailing_and_skips_nan() {
        let m = sliding_mean(&[1.0, 2.0, 3.0, f64::NAN, 5.0], 2);
        assert_eq!(m[0], None);
        assert!((m[1].unwrap() - 1.5).abs() < 1e-12);
        assert!((m[2].unwrap() - 2.5).abs() < 1e-12);
        assert!((m[3].unwrap() - 3.0).abs() < 1e-12);
        assert!((m[4].unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(sliding_mean(&[1.0], 10), vec![None]);
        assert_eq!(sliding_mean(&[f64::NAN, f64::NAN], 2), vec![None, None]);
    }

    #[test]
    fn histogram_puts_one_in_the_last_bin_and_sums_to_one() {
        let h = histogram(&[0.0, 0.04, 0.05, 0.81, 1.0, f64::NAN], 20);
        assert_eq!(h.len(), 20);
        assert!((h[0] - 0.4).abs() < 1e-12);
        assert!((h[1] - 0.2).abs() < 1e-12);
        assert!((h[16] - 0.2).abs() < 1e-12);
        assert!((h[19] - 0.2).abs() < 1e-12);
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(histogram(&[], 20).iter().all(|f| f.abs() < 1e-12));
    }

    #[test]
    fn padding_widens_by_the_span_and_falls_back_to_the_unit_range() {
        let (lo, hi) = padded(0.0, 2.0, 0.25);
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 2.5).abs() < 1e-12);
        let (lo, hi) = padded(f64::INFINITY, f64::NEG_INFINITY, 0.1);
        assert!((lo + 0.1).abs() < 1e-12 && (hi - 1.1).abs() < 1e-12);
        // A single value is widened as if its span were 1e-3.
        let (lo, hi) = padded(3.0, 3.0, 0.5);
        assert!((lo - 2.9995).abs() < 1e-12 && (hi - 3.0005).abs() < 1e-12);
    }

    #[test]
    fn a_family_panel_numbers_its_trials_globally_and_smooths_over_its_own() {
        use ObjectFamily::{Cube, Cylinder};
        // Cubes at trials 2, 4, …, 40 scoring 0.5; cylinders between them scoring 1.
        let learning: Vec<TrialRecord> = (0..40)
            .map(|i| {
                if i % 2 == 0 {
                    scored(Cylinder, 1.0)
                } else {
                    scored(Cube, 0.5)
                }
            })
            .collect();
        let native = [scored(Cube, 0.2), scored(Cylinder, 0.4)];
        let learned = [scored(Cube, 0.6), scored(Cube, f64::NAN)];
        let cubes = LearningCurve::of(&learning, &native, &learned, Some(Cube));
        assert_eq!(cubes.points.len(), 20);
        assert_eq!(cubes.points[0].0, 2.0);
        assert_eq!(cubes.points[19].0, 40.0);
        // The first smoothed point is at the 10th cube, trial 20.
        assert_eq!(cubes.smoothed.len(), 20 - SMOOTHING_WINDOW + 1);
        assert_eq!(cubes.smoothed[0].0, 20.0);
        assert!(cubes.smoothed.iter().all(|p| (p.1 - 0.5).abs() < 1e-12));
        assert!(cubes.trend.is_empty(), "fewer trials than the trend window");
        assert!((cubes.mean.unwrap() - 0.5).abs() < 1e-12);
        assert!((cubes.native_eval.unwrap() - 0.2).abs() < 1e-12);
        assert!(
            (cubes.learned_eval.unwrap() - 0.6).abs() < 1e-12,
            "NaN left out"
        );

        let all = LearningCurve::of(&learning, &native, &learned, None);
        assert_eq!(all.points.len(), 40);
        assert!((all.mean.unwrap() - 0.75).abs() < 1e-12);
        assert!((all.native_eval.unwrap() - 0.3).abs() < 1e-12);
        let prisms = LearningCurve::of(&learning, &native, &learned, Some(ObjectFamily::Prism));
        assert!(prisms.points.is_empty() && prisms.smoothed.is_empty());
        assert_eq!((prisms.mean, prisms.native_eval), (None, None));
    }

    #[test]
    fn histograms_share_a_rounded_up_axis_and_bin_the_unit_interval() {
        // Native: 3 of 4 in one bin (0.75); learned spread out.
        let native: Vec<TrialRecord> = [0.1, 0.11, 0.12, 0.9]
            .map(|s| scored(ObjectFamily::Cube, s))
            .into();
        let learned: Vec<TrialRecord> = [0.85, 0.95, f64::NAN]
            .map(|s| scored(ObjectFamily::Cube, s))
            .into();
        let h = ScoreHistograms::of(&native, &learned);
        assert!((h.y_max - 0.77).abs() < 1e-12, "{}", h.y_max);
        assert_eq!(h.native.summary.trials, 4);
        assert_eq!(h.learned.summary.trials, 2, "NaN left out");
        assert!((h.learned.summary.frac_above - 1.0).abs() < 1e-12);
        let bins: Vec<(f64, f64, f64)> = h.native.bins().collect();
        assert_eq!(bins.len(), HISTOGRAM_BINS);
        assert!(bins[0].0.abs() < 1e-12 && (bins[19].1 - 1.0).abs() < 1e-12);
        assert!((bins[2].2 - 0.75).abs() < 1e-12 && (bins[18].2 - 0.25).abs() < 1e-12);
        for w in bins.windows(2) {
            assert!((w[0].1 - w[1].0).abs() < 1e-12, "bins are contiguous");
        }
        // Nothing at all: the smallest axis.
        assert!((ScoreHistograms::of(&[], &[]).y_max - 0.05).abs() < 1e-12);
    }

    #[test]
    fn a_phase_portrait_shows_its_controllers_models_and_first_trials() {
        use ObjectFamily::{Cube, Prism};
        let segment = |label: &str, k: f64, e0: f64| line_segment(Some(label), k, e0);
        let models = crate::model::build(
            &[
                segment("cube", 0.5, 0.1),
                segment("prism", 0.5, 0.1),
                segment("cube", 0.5, 0.1),
            ],
            &FitSettings::default(),
            &MergeSettings::default(),
        );
        assert_eq!(models.models.len(), 1);
        let unconverged = [
            (0.9, f64::NAN, false),
            (0.8, -0.1, false),
            (0.75, -0.05, false),
        ];
        let converged = [(0.9, -0.2, false), (0.5, -0.4, false), (0.49, -0.01, true)];
        let records = [
            record(Some(Cube), 0.5, ContactSet::T1, &unconverged),
            // Points after the first converged probe are not shown.
            record(
                Some(Cube),
                0.5,
                ContactSet::T1,
                &[converged.as_slice(), &[(0.3, -0.2, false)]].concat(),
            ),
            record(Some(Cube), 0.5, ContactSet::T1, &converged),
            record(Some(Cube), 0.5, ContactSet::T1, &converged),
            // Too short, and another controller's.
            record(Some(Prism), 0.5, ContactSet::T1, &[(0.9, -0.2, true)]),
            record(Some(Prism), 0.5, ContactSet::T2, &converged),
        ];
        let p = PhasePortrait::of(&models, &records, ContactSet::T1);
        assert_eq!((p.models, p.segments), (1, 3));
        assert_eq!(p.lines.len(), 1);
        let line = &p.lines[0];
        assert_eq!((line.family, line.support), (Some(Cube), 3));
        assert!((line.line[0].0 - 0.2).abs() < 1e-9 && (line.line[1].0 - 1.1).abs() < 1e-9);
        assert!(line.band[0].1 > line.line[0].1 && line.band[3].1 < line.line[0].1);
        // Two cube trials, the converged ones first; none of the prisms.
        assert_eq!(p.trajectories.len(), 2);
        assert!(
            p.trajectories
                .iter()
                .all(|t| t.family == Cube && t.converged && t.points.len() == 3)
        );
        // ε from 0, less 4% of the span; ε̇ over the bands and points and 0.
        assert!(p.x_range.0 < 0.0 && p.x_range.1 > 1.1);
        assert!(p.y_range.0 < -0.4 && p.y_range.1 > 0.0);

        let t2 = PhasePortrait::of(&models, &records, ContactSet::T2);
        assert_eq!((t2.models, t2.lines.len()), (0, 0));
        assert_eq!(t2.trajectories.len(), 1);
        let t12 = PhasePortrait::of(&models, &records, ContactSet::T12);
        assert!(t12.trajectories.is_empty());
        // Nothing to show: the unit range, widened.
        assert!((t12.x_range.0 + 0.04).abs() < 1e-12 && (t12.x_range.1 - 1.04).abs() < 1e-12);
    }

    #[test]
    fn a_transition_graph_counts_changes_of_q_within_a_controllers_run() {
        // Two models of π_T1 far apart: a fast approach to 0.1 (A, more support) and a slow
        // creep to 0.9 (B).
        let segment = |k: f64, e0: f64| line_segment(None, k, e0);
        let models = crate::model::build(
            &[segment(0.5, 0.1), segment(0.5, 0.1), segment(0.05, 0.9)],
            &FitSettings::default(),
            &MergeSettings::default(),
        );
        assert_eq!(models.models.len(), 2);
        let estimator = Estimator::new(&models, Default::default());
        let (fast, slow) = ((0.5, -0.2, false), (0.5, 0.02, false));
        let undefined = (0.5, f64::NAN, false);
        let records = [
            // A → B (the undefined probe passed over) → A.
            record(
                None,
                0.5,
                ContactSet::T1,
                &[fast, undefined, slow, slow, fast],
            ),
            // A, then B.
            record(None, 0.5, ContactSet::T1, &[fast, slow]),
            // Another controller's probes: nothing.
            record(None, 0.5, ContactSet::T2, &[fast, slow]),
        ];
        let g = TransitionGraph::of(&models, &estimator, &records, ContactSet::T1);
        let names: Vec<&str> = g.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["A", "B"]);
        assert_eq!(g.nodes.iter().map(|n| n.visits).collect::<Vec<_>>(), [3, 2]);
        assert_eq!(g.edges, [(0, 1, 2), (1, 0, 1)]);
        assert_eq!((g.patterns, g.transitions), (2, 3));
        assert!((g.nodes[0].position.1 - 1.0).abs() < 1e-12);
        let t2 = TransitionGraph::of(&models, &estimator, &records, ContactSet::T2);
        assert!(t2.nodes.is_empty() && t2.edges.is_empty());
    }

    #[test]
    fn a_models_family_is_its_most_frequent_label_ties_to_the_first() {
        let models = crate::model::build(
            &[SegmentObservations {
                controller: ContactSet::T1,
                label: Some("cube".into()),
                observations: (0..10).map(|i| (0.2 + 0.1 * i as f64, -0.1)).collect(),
            }],
            &FitSettings::default(),
            &MergeSettings::default(),
        );
        let mut model = models.models[0].clone();
        model.labels = [
            ("prism".to_owned(), 2),
            ("cube".to_owned(), 2),
            ("".to_owned(), 9),
        ]
        .into_iter()
        .collect();
        assert_eq!(dominant_family(&model), Some(ObjectFamily::Cube));
        model.labels = [("mesh".to_owned(), 1)].into_iter().collect();
        assert_eq!(dominant_family(&model), None);
    }
}

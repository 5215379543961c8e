//! The summary of docs/design.md §6: the policy's predicted figures beside the log's, the decisions
//! by how they were made, per object family, with intervals that stay honest at small n.
//!
//! - `policy` figures cover the evaluable trials (a finite predicted score); `logged` figures
//!   cover every trial with a logged score, evaluable or not — what the recordings did. Each says
//!   how many trials and decisions it rests on.
//! - Intervals (issue 13): a fraction's is Wilson's 95% score interval
//!   ([`grasp::stats::wilson`]); a mean score's is the Wilson interval with the mean in place of
//!   the fraction ([`grasp::stats::wilson_bounded`]: a score in [0, 1] with mean μ varies at
//!   most as a fraction μ does), so that neither collapses to a point on a handful of trials, as
//!   a percentile bootstrap of one trial did ([1, 1]). No resampling: the summary of a replay
//!   does not depend on a seed.
//! - `decisions` are shares of all decisions of all trials (a trial's decisions are its first
//!   controller and one per `act` call); `trials` says how many trials were scored from the log
//!   alone and how many through re-probing.
//! - `min_evaluable`: the fewest evaluable trials a `--require` may rest on
//!   ([`crate::require::MIN_EVALUABLE`] by default).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use grasp::math::Real;
use grasp::stats::{
    GOOD_SCORE, WILSON, WILSON_BOUNDED, Z95, frac_above, mean, wilson, wilson_bounded,
    wilson_effective,
};
use grasp::trial::Residuals;
use serde::Serialize;

use crate::walk::{Source, TrialResult};

/// How a set of trials scored (the `policy` and `logged` objects).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figures {
    /// Fraction of trials scoring above 0.8 (`null` for no trials).
    #[serde(rename = "frac_above_0.8")]
    pub frac_above: Real,
    /// Its 95% Wilson interval ((0, 1) for no trials).
    #[serde(rename = "frac_above_0.8_ci")]
    pub frac_above_ci: (Real, Real),
    /// "wilson".
    pub ci_method: &'static str,
    /// Mean score (`null` for no trials).
    pub mean_score: Real,
    /// Its 95% interval ((0, 1) for no trials).
    pub mean_score_ci: (Real, Real),
    /// "wilson_bounded".
    pub mean_score_ci_method: &'static str,
    /// Trials counted.
    pub trials: u64,
    /// The decisions of those trials.
    pub decisions: u64,
}

impl Figures {
    /// The figures of the finite scores of `scores`, each with its trial's decisions.
    pub fn of(scores: &[(Real, u64)]) -> Figures {
        let finite: Vec<(Real, u64)> = scores
            .iter()
            .copied()
            .filter(|(s, _)| s.is_finite())
            .collect();
        let values: Vec<Real> = finite.iter().map(|(s, _)| *s).collect();
        let n = values.len() as u64;
        let (frac, mean_score) = if values.is_empty() {
            (Real::NAN, Real::NAN)
        } else {
            (frac_above(&values, GOOD_SCORE), mean(&values))
        };
        let above = values.iter().filter(|s| **s > GOOD_SCORE).count() as u64;
        Figures {
            frac_above: frac,
            frac_above_ci: wilson(above, n, Z95),
            ci_method: WILSON,
            mean_score,
            mean_score_ci: wilson_bounded(mean_score, n, Z95),
            mean_score_ci_method: WILSON_BOUNDED,
            trials: n,
            decisions: finite.iter().map(|(_, d)| d).sum(),
        }
    }
}

/// An off-policy estimate of the policy's figures from the log alone (issue 13): `is`, weighted
/// importance sampling, and `dr`, the doubly-robust estimate with the re-probed values as its
/// model (`crate::walk::off_policy` has the terms).
///
/// - IS: Σ W_T·y / Σ W_T over the trials, its interval Wilson's at Kish's effective sample size
///   (Σ W)² / Σ W² (`wilson_kish`): the trials that followed the log all the way, reweighted.
/// - DR: the mean of the trials' DR values, its interval Student's t of those values clipped to
///   [0, 1] (`student_t`); `ess` is the number of independent trials whose fraction would be
///   as precise, p(1 − p) / Var, at most `trials`.
/// - Both are unbiased whatever the re-prober's world, provided the recording names its
///   behaviour policy truly, and only where the policy never chose what the behaviour never
///   does (`unsupported` counts the trials where it did; a requirement on them then fails).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Fraction above 0.8 (`null` when it cannot be computed).
    #[serde(rename = "frac_above_0.8")]
    pub frac_above: Real,
    /// Its 95% interval.
    #[serde(rename = "frac_above_0.8_ci")]
    pub frac_above_ci: (Real, Real),
    /// `wilson_kish` (IS) or `student_t` (DR).
    pub ci_method: &'static str,
    /// Mean score.
    pub mean_score: Real,
    /// Its 95% interval (same method).
    pub mean_score_ci: (Real, Real),
    /// Trials it is computed from.
    pub trials: u64,
    /// Its effective sample size (what a `--require` on it rests on).
    pub ess: Real,
    /// Trials where the policy chose an action the behaviour policy never takes there.
    pub unsupported: u64,
    /// Trials without terms, by why (`behaviour_unknown`, `log_…`, `reprobe_…`, …).
    pub failed: BTreeMap<String, u64>,
}

impl Estimate {
    fn failed(results: &[TrialResult]) -> BTreeMap<String, u64> {
        let mut failed = BTreeMap::new();
        for r in results {
            if let Err(why) = &r.off_policy {
                *failed.entry(why.clone()).or_default() += 1;
            }
        }
        failed
    }

    fn unsupported(results: &[TrialResult]) -> u64 {
        results
            .iter()
            .filter(|r| r.off_policy.as_ref().is_ok_and(|o| o.unsupported))
            .count() as u64
    }

    /// Weighted importance sampling.
    pub fn importance_sampling(results: &[TrialResult]) -> Estimate {
        let terms: Vec<_> = results
            .iter()
            .filter_map(|r| r.off_policy.as_ref().ok())
            .collect();
        let (mut w, mut w2, mut above, mut score) = (0.0, 0.0, 0.0, 0.0);
        for t in &terms {
            if t.weight > 0.0 {
                w += t.weight;
                w2 += t.weight * t.weight;
                above += t.weight * Real::from(u8::from(t.logged_score > GOOD_SCORE));
                score += t.weight * t.logged_score;
            }
        }
        let (frac, mean_score, ess) = if w > 0.0 {
            (above / w, score / w, w * w / w2)
        } else {
            (Real::NAN, Real::NAN, 0.0)
        };
        Estimate {
            frac_above: frac,
            frac_above_ci: wilson_effective(frac, ess, Z95),
            ci_method: "wilson_kish",
            mean_score,
            mean_score_ci: wilson_effective(mean_score, ess, Z95),
            trials: terms.len() as u64,
            ess,
            unsupported: Estimate::unsupported(results),
            failed: Estimate::failed(results),
        }
    }

    /// The doubly-robust estimate.
    pub fn doubly_robust(results: &[TrialResult]) -> Estimate {
        let terms: Vec<_> = results
            .iter()
            .filter_map(|r| r.off_policy.as_ref().ok())
            .collect();
        let above: Vec<Real> = terms.iter().map(|t| t.dr_above).collect();
        let scores: Vec<Real> = terms.iter().map(|t| t.dr_score).collect();
        let n = terms.len();
        let clipped = |values: &[Real]| {
            let (lo, hi) = mean_t_interval(values);
            (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0))
        };
        let (frac, mean_score) = if n == 0 {
            (Real::NAN, Real::NAN)
        } else {
            (mean(&above), mean(&scores))
        };
        let ess = if n < 2 {
            n as Real
        } else {
            let var = above.iter().map(|a| (a - frac) * (a - frac)).sum::<Real>()
                / (n - 1) as Real
                / n as Real;
            let edge = 1.0 / n as Real;
            let p = frac.clamp(edge, 1.0 - edge);
            if var > 0.0 {
                (p * (1.0 - p) / var).min(n as Real)
            } else {
                n as Real
            }
        };
        Estimate {
            frac_above: frac.clamp(0.0, 1.0),
            frac_above_ci: if n < 2 { (0.0, 1.0) } else { clipped(&above) },
            ci_method: "student_t",
            mean_score: mean_score.clamp(0.0, 1.0),
            mean_score_ci: if n < 2 { (0.0, 1.0) } else { clipped(&scores) },
            trials: n as u64,
            ess,
            unsupported: Estimate::unsupported(results),
            failed: Estimate::failed(results),
        }
    }
}

/// The score bias taken for a mismatch when its interval lies wholly beyond it: a policy's
/// replay in a matched world would otherwise be flagged one time in twenty by chance, and a
/// bias under two points does not move a gate.
pub const SCORE_BIAS_TOLERANCE: Real = 0.02;

/// The tolerance band of the contact residuals: the re-prober's world is taken to differ from
/// the log's when an interval lies wholly outside it. A mean offset of a quarter σ_p, or an
/// rms 25% off, is what a miscalibrated noise model or an object a few percent off its
/// description gives; within it, the curvature of the surfaces (a noisy point off a cylinder
/// lies farther out on average by σ²/2R) is not taken for a mismatch.
pub const RESIDUAL_BIAS_TOLERANCE: Real = 0.25;
/// The band of the residuals' rms, in σ_p.
pub const RESIDUAL_RMS_TOLERANCE: (Real, Real) = (0.8, 1.25);
/// The largest fraction of contacts beyond reach taken for chance.
pub const BEYOND_REACH_TOLERANCE: Real = 0.01;

/// Calibration without a policy: every recorded contact against the re-prober's measurement
/// model ([`grasp::trial::Reprober::residuals`]), in units of its position noise σ_p. In the
/// world that made the log the residuals are that noise: bias 0, rms 1, nothing beyond reach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactCalibration {
    /// Trials it rests on.
    pub trials: u64,
    /// Contacts it rests on.
    pub contacts: u64,
    /// Trials without residuals, by why (`reprobe_no_world`, `reprobe_unknown_object`, …).
    pub failed: BTreeMap<String, u64>,
    /// Mean signed offset of the measured positions from the object's surface (outward), /σ_p.
    pub normal_bias: Real,
    /// Its 95% interval.
    pub normal_bias_ci: (Real, Real),
    /// Rms of that offset, /σ_p.
    pub normal_rms: Real,
    /// Its 95% interval.
    pub normal_rms_ci: (Real, Real),
    /// Rms of the offset from the working plane, /σ_p (NaN when the world's fingertips are
    /// free in 3-D: there is no working plane).
    pub plane_rms: Real,
    /// Its 95% interval.
    pub plane_rms_ci: (Real, Real),
    /// Fraction of contacts more than 3σ_p beyond their finger's reach.
    pub beyond_reach: Real,
    /// Its 95% Wilson interval.
    pub beyond_reach_ci: (Real, Real),
    /// Which figures lie wholly outside the tolerance band.
    pub mismatch: Vec<&'static str>,
}

impl ContactCalibration {
    /// Of the trials' residuals.
    pub fn of(results: &[TrialResult]) -> ContactCalibration {
        let mut total = Residuals::default();
        let mut failed = BTreeMap::new();
        let mut trials = 0;
        for r in results {
            match &r.residuals {
                Ok(x) => {
                    trials += 1;
                    total.merge(x);
                }
                Err(why) => *failed.entry(why.clone()).or_default() += 1,
            }
        }
        let rms = |m: &grasp::trial::Moments| {
            let (ms, (lo, hi)) = m.mean_ci();
            (ms.sqrt(), (lo.max(0.0).sqrt(), hi.max(0.0).sqrt()))
        };
        let (normal_bias, normal_bias_ci) = total.normal.mean_ci();
        let (normal_rms, normal_rms_ci) = rms(&total.normal_sq);
        let (plane_rms, plane_rms_ci) = rms(&total.plane_sq);
        let contacts = total.contacts();
        let beyond_reach = if contacts == 0 {
            Real::NAN
        } else {
            total.beyond_reach as Real / contacts as Real
        };
        let beyond_reach_ci = wilson(total.beyond_reach, contacts, Z95);
        let (lo, hi) = RESIDUAL_RMS_TOLERANCE;
        let outside_rms = |(a, b): (Real, Real)| b < lo || a > hi;
        let mut mismatch = Vec::new();
        if normal_bias_ci.0 > RESIDUAL_BIAS_TOLERANCE || normal_bias_ci.1 < -RESIDUAL_BIAS_TOLERANCE
        {
            mismatch.push("normal_bias");
        }
        if contacts > 1 && outside_rms(normal_rms_ci) {
            mismatch.push("normal_rms");
        }
        if contacts > 1 && outside_rms(plane_rms_ci) {
            mismatch.push("plane_rms");
        }
        if contacts > 0 && beyond_reach_ci.0 > BEYOND_REACH_TOLERANCE {
            mismatch.push("beyond_reach");
        }
        ContactCalibration {
            trials,
            contacts,
            failed,
            normal_bias,
            normal_bias_ci,
            normal_rms,
            normal_rms_ci,
            plane_rms,
            plane_rms_ci,
            beyond_reach,
            beyond_reach_ci,
            mismatch,
        }
    }
}

/// Calibration against the log (issue 13): at each trial's first disagreement, the log's own
/// choice re-probed and run on by the recording's behaviour policy, against what the log
/// recorded — the simulator's gap on exactly these recordings. In a world that matches the
/// log's, the bias is zero within its interval (the flips and the distance are not: a
/// re-probed continuation draws other noise than the logged one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Pairs it rests on: trials with a logged score and a re-probed one.
    pub trials: u64,
    /// Trials where it was tried (the policy disagreed with the log).
    pub attempted: u64,
    /// Tried but not scored, by why (`behaviour_unknown`, `reprobe_no_world`, `unscored`, …, and
    /// `no_logged_score`).
    pub failed: BTreeMap<String, u64>,
    /// Mean of (re-probed − logged) score (`null` for no pairs).
    pub score_bias: Real,
    /// Its 95% Student t interval (paired differences; (−1, 1) with fewer than two pairs).
    pub score_bias_ci: (Real, Real),
    /// "student_t".
    pub score_bias_ci_method: &'static str,
    /// |score_bias|: the gate figure (`calibration.score_error<=0.05`).
    pub score_error: Real,
    /// Fraction of pairs whose verdict "above 0.8" differs.
    pub flips: Real,
    /// Its 95% Wilson interval.
    pub flips_ci: (Real, Real),
    /// "wilson" (flips).
    pub ci_method: &'static str,
    /// The two-sample Kolmogorov–Smirnov distance of the re-probed and the logged scores.
    pub ks_distance: Real,
    /// The recorded contacts against the re-prober's measurement model.
    pub contacts: ContactCalibration,
    /// Whether the re-prober's world differs from the log's: the score bias's interval
    /// lies wholly beyond ±[`SCORE_BIAS_TOLERANCE`], or a contact figure outside its tolerance
    /// band (`mismatch_by` says
    /// which).
    pub mismatch: bool,
    /// The figures that say so: `score_bias`, and the contact figures'
    /// ([`ContactCalibration::mismatch`]).
    pub mismatch_by: Vec<&'static str>,
    /// How many figures say so: the gate figure (`--require 'calibration.mismatches==0'`).
    pub mismatches: u64,
}

impl Calibration {
    /// Of the trials' calibration re-probes.
    pub fn of(results: &[TrialResult]) -> Calibration {
        let mut failed: BTreeMap<String, u64> = BTreeMap::new();
        let mut pairs: Vec<(Real, Real)> = Vec::new();
        let mut attempted = 0;
        for r in results {
            let Some(c) = &r.calibration else { continue };
            attempted += 1;
            match c {
                Ok(_) if !r.logged_score.is_finite() => {
                    *failed.entry("no_logged_score".into()).or_default() += 1
                }
                Ok(s) => pairs.push((*s, r.logged_score)),
                Err(why) => *failed.entry(why.clone()).or_default() += 1,
            }
        }
        let n = pairs.len() as u64;
        let differences: Vec<Real> = pairs.iter().map(|(a, b)| a - b).collect();
        let bias = if n == 0 {
            Real::NAN
        } else {
            mean(&differences)
        };
        let score_bias_ci = student_t_interval(&differences);
        let flipped = pairs
            .iter()
            .filter(|(a, b)| (*a > GOOD_SCORE) != (*b > GOOD_SCORE))
            .count() as u64;
        let reprobed: Vec<Real> = pairs.iter().map(|p| p.0).collect();
        let logged: Vec<Real> = pairs.iter().map(|p| p.1).collect();
        let contacts = ContactCalibration::of(results);
        let mut mismatch_by = Vec::new();
        if n > 0
            && (score_bias_ci.0 > SCORE_BIAS_TOLERANCE || score_bias_ci.1 < -SCORE_BIAS_TOLERANCE)
        {
            mismatch_by.push("score_bias");
        }
        mismatch_by.extend(contacts.mismatch.iter().copied());
        Calibration {
            trials: n,
            attempted,
            failed,
            score_bias: bias,
            score_bias_ci,
            score_bias_ci_method: "student_t",
            score_error: bias.abs(),
            flips: if n == 0 {
                Real::NAN
            } else {
                flipped as Real / n as Real
            },
            flips_ci: wilson(flipped, n, Z95),
            ci_method: WILSON,
            ks_distance: ks_distance(&reprobed, &logged),
            contacts,
            mismatch: !mismatch_by.is_empty(),
            mismatches: mismatch_by.len() as u64,
            mismatch_by,
        }
    }
}

/// The 95% Student t interval of the mean of `values` (differences in [−1, 1]), clipped to
/// [−1, 1]; (−1, 1) for fewer than two values. The t quantile is Cornish–Fisher's expansion to
/// 1/df² (within 0.2% of the exact quantile from 3 degrees of freedom on).
pub fn student_t_interval(values: &[Real]) -> (Real, Real) {
    if values.len() < 2 {
        return (-1.0, 1.0);
    }
    let (lo, hi) = mean_t_interval(values);
    (lo.max(-1.0), hi.min(1.0))
}

/// The 95% Student t interval of the mean of two or more `values`, unclipped (the t quantile
/// by Cornish–Fisher's expansion to 1/df²).
fn mean_t_interval(values: &[Real]) -> (Real, Real) {
    let n = values.len();
    let m = mean(values);
    let var = values.iter().map(|v| (v - m) * (v - m)).sum::<Real>() / (n - 1) as Real;
    let df = (n - 1) as Real;
    let z = Z95;
    let t = z
        + (z.powi(3) + z) / (4.0 * df)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * df * df);
    let half = t * (var / n as Real).sqrt();
    (m - half, m + half)
}

/// The two-sample Kolmogorov–Smirnov distance sup |F_a − F_b| (NaN when either is empty).
pub fn ks_distance(a: &[Real], b: &[Real]) -> Real {
    if a.is_empty() || b.is_empty() {
        return Real::NAN;
    }
    let sorted = |v: &[Real]| {
        let mut v = v.to_vec();
        v.sort_by(Real::total_cmp);
        v
    };
    let (a, b) = (sorted(a), sorted(b));
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0 as Real);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as Real / a.len() as Real - j as Real / b.len() as Real).abs());
    }
    d
}

/// Decisions by how they were made: shares of all decisions (`count`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decisions {
    /// Made before a trial's first disagreement: the policy chose what the log did.
    pub agreed: Real,
    /// Made in re-probed continuations (the first disagreement included).
    pub reprobed: Real,
    /// The log's remaining decisions in trials that could not be re-probed.
    pub not_evaluable: Real,
    /// All decisions.
    pub count: u64,
}

/// Trial counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trials {
    /// Every trial replayed.
    pub total: u64,
    /// With a predicted score.
    pub evaluable: u64,
    /// Predicted from the log alone (the policy agreed to the end).
    pub from_log: u64,
    /// Predicted through re-probing.
    pub reprobed: u64,
    /// Trials without a predicted score, by why ([`crate::NotEvaluable::name`]:
    /// "reprobe_no_world", "log_missing", …).
    pub not_evaluable: BTreeMap<String, u64>,
}

/// One family's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyFigures {
    /// The policy's, over the family's evaluable trials.
    pub policy: Figures,
    /// The log's, over the family's trials with a logged score.
    pub logged: Figures,
}

/// The controller settings in play.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerNote {
    /// δ of the policy (what re-probing used).
    pub delta: Real,
    /// ℓ of the policy (what the observations and re-probing used).
    pub ell: Real,
}

/// The summary (`--json`): the keys of docs/design.md §6, and a few more.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The policy's predicted figures (evaluable trials).
    pub policy: Figures,
    /// The recordings' own figures (trials with a logged score).
    pub logged: Figures,
    /// Decisions by how they were made.
    pub decisions: Decisions,
    /// Trial counts.
    pub trials: Trials,
    /// States the policy's Q-table lacked (kept at a q change, terminated at convergence).
    pub fallbacks: u64,
    /// By object label ("" for unknown objects).
    pub per_family: BTreeMap<String, FamilyFigures>,
    /// Recordings replayed.
    pub recordings: u64,
    /// The policy's controller settings.
    pub controller: ControllerNote,
    /// The fewest evaluable trials a `--require` may rest on.
    pub min_evaluable: u64,
    /// Weighted importance sampling from the log alone.
    pub is: Estimate,
    /// The doubly-robust estimate (re-probed values as its model).
    pub dr: Estimate,
    /// The log's own choices re-probed, and its contacts, against the log: the simulator's gap.
    pub calibration: Calibration,
    /// What the reader and the walk had to say (controller settings that differ, recordings
    /// that cannot be re-probed, dropped trials).
    pub notes: Vec<String>,
}

impl Summary {
    /// The summary of `results`.
    pub fn of(
        results: &[TrialResult],
        min_evaluable: u64,
        recordings: u64,
        controller: ControllerNote,
        notes: Vec<String>,
    ) -> Summary {
        let policy_scores = |it: &mut dyn Iterator<Item = &TrialResult>| -> Vec<(Real, u64)> {
            it.filter_map(|r| Some((r.policy_score()?, r.decisions.total())))
                .collect()
        };
        let logged_scores = |it: &mut dyn Iterator<Item = &TrialResult>| -> Vec<(Real, u64)> {
            it.map(|r| (r.logged_score, r.decisions.total())).collect()
        };
        let mut counts = [0u64; 3];
        for r in results {
            counts[0] += r.decisions.agreed;
            counts[1] += r.decisions.reprobed;
            counts[2] += r.decisions.not_evaluable;
        }
        let all: u64 = counts.iter().sum();
        let share = |n: u64| {
            if all == 0 {
                Real::NAN
            } else {
                n as Real / all as Real
            }
        };
        let mut labels: BTreeMap<&str, ()> = BTreeMap::new();
        for r in results {
            labels.insert(&r.label, ());
        }
        let per_family = labels
            .keys()
            .map(|&label| {
                let of = || results.iter().filter(move |r| r.label == label);
                (
                    label.to_owned(),
                    FamilyFigures {
                        policy: Figures::of(&policy_scores(&mut of())),
                        logged: Figures::of(&logged_scores(&mut of())),
                    },
                )
            })
            .collect();
        let evaluable = results.iter().filter(|r| r.policy_score().is_some());
        Summary {
            policy: Figures::of(&policy_scores(&mut results.iter())),
            logged: Figures::of(&logged_scores(&mut results.iter())),
            decisions: Decisions {
                agreed: share(counts[0]),
                reprobed: share(counts[1]),
                not_evaluable: share(counts[2]),
                count: all,
            },
            trials: Trials {
                total: results.len() as u64,
                evaluable: evaluable.clone().count() as u64,
                from_log: evaluable
                    .clone()
                    .filter(|r| r.source == Source::Log)
                    .count() as u64,
                reprobed: evaluable.filter(|r| r.source == Source::Reprobe).count() as u64,
                not_evaluable: results.iter().filter(|r| r.policy_score().is_none()).fold(
                    BTreeMap::new(),
                    |mut m, r| {
                        let name = r
                            .reason
                            .as_ref()
                            .map_or_else(|| "unscored".to_owned(), |why| why.name());
                        *m.entry(name).or_insert(0) += 1;
                        m
                    },
                ),
            },
            fallbacks: results.iter().map(|r| r.fallbacks).sum(),
            per_family,
            recordings,
            controller,
            min_evaluable,
            is: Estimate::importance_sampling(results),
            dr: Estimate::doubly_robust(results),
            calibration: Calibration::of(results),
            notes,
        }
    }

    /// The summary as JSON (non-finite figures are `null`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a summary serialises")
    }

    /// The table for people.
    pub fn to_table(&self) -> String {
        let pct = |x: Real| {
            if x.is_finite() {
                format!("{:.1}%", 100.0 * x)
            } else {
                "–".to_owned()
            }
        };
        let num = |x: Real| {
            if x.is_finite() {
                format!("{x:.3}")
            } else {
                "–".to_owned()
            }
        };
        let interval = |(lo, hi): (Real, Real), f: &dyn Fn(Real) -> String| {
            if lo.is_finite() && hi.is_finite() {
                format!("{}–{}", f(lo), f(hi))
            } else {
                "–".to_owned()
            }
        };
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<10} {:<7} {:>7} {:>9} {:>10} {:>15} {:>7} {:>15}",
            "family", "", "trials", "decisions", "above 0.8", "95% CI", "mean", "95% CI"
        );
        let row = |s: &mut String, family: &str, who: &str, f: &Figures| {
            let _ = writeln!(
                s,
                "{family:<10} {who:<7} {:>7} {:>9} {:>10} {:>15} {:>7} {:>15}",
                f.trials,
                f.decisions,
                pct(f.frac_above),
                interval(f.frac_above_ci, &pct),
                num(f.mean_score),
                interval(f.mean_score_ci, &num),
            );
        };
        for (label, f) in &self.per_family {
            let label = grasp::trial::label_for_people(label);
            row(&mut s, label, "policy", &f.policy);
            row(&mut s, label, "logged", &f.logged);
        }
        row(&mut s, "all", "policy", &self.policy);
        row(&mut s, "all", "logged", &self.logged);
        let _ = writeln!(
            s,
            "intervals: Wilson (fractions), Wilson with the mean for the fraction (mean scores); \
             a --require needs {} evaluable trials",
            self.min_evaluable
        );
        let d = &self.decisions;
        let _ = writeln!(
            s,
            "decisions: {} agreed with the log, {} re-probed, {} not evaluable (of {})",
            pct(d.agreed),
            pct(d.reprobed),
            pct(d.not_evaluable),
            d.count
        );
        let t = &self.trials;
        let _ = writeln!(
            s,
            "trials: {} in {} recordings, {} evaluable ({} scored from the log, {} re-probed)",
            t.total, self.recordings, t.evaluable, t.from_log, t.reprobed
        );
        if !t.not_evaluable.is_empty() {
            let why: Vec<String> = t
                .not_evaluable
                .iter()
                .map(|(name, n)| format!("{n} {name}"))
                .collect();
            let _ = writeln!(s, "not evaluable: {}", why.join(", "));
        }
        let _ = writeln!(
            s,
            "fallbacks (states the policy's Q-table lacks): {}",
            self.fallbacks
        );
        for (name, e) in [
            ("importance sampling", &self.is),
            ("doubly robust", &self.dr),
        ] {
            let _ = write!(
                s,
                "{name}: above 0.8 {} [{}], mean {} [{}], on {} trials (effective {:.1})",
                pct(e.frac_above),
                interval(e.frac_above_ci, &pct),
                num(e.mean_score),
                interval(e.mean_score_ci, &num),
                e.trials,
                e.ess
            );
            if !e.failed.is_empty() {
                let why: Vec<String> = e.failed.iter().map(|(k, n)| format!("{n} {k}")).collect();
                let _ = write!(s, "; without terms: {}", why.join(", "));
            }
            let _ = writeln!(s);
            if e.unsupported > 0 {
                let _ = writeln!(
                    s,
                    "WARNING: {name} is biased: in {} trials the policy chose what the behaviour \
                     policy never does there",
                    e.unsupported
                );
            }
        }
        let c = &self.calibration;
        let k = &c.contacts;
        if k.contacts > 0 {
            // A 3-D world whose fingertips are free has no working plane to be off.
            let plane = if k.plane_rms.is_nan() {
                String::new()
            } else {
                format!(", off the working plane rms {:.2}", k.plane_rms)
            };
            let _ = writeln!(
                s,
                "calibration: {} recorded contacts against the simulator's measurement model \
                 (units of its position noise): offset from the surface {:+.2} [{:+.2}, {:+.2}], \
                 rms {:.2}{plane}, beyond reach {}",
                k.contacts,
                k.normal_bias,
                k.normal_bias_ci.0,
                k.normal_bias_ci.1,
                k.normal_rms,
                pct(k.beyond_reach)
            );
        }
        if c.trials > 0 {
            let _ = writeln!(
                s,
                "calibration: the log's own choices re-probed score {:+.3} [{:+.3}, {:+.3}] from \
                 the logged scores on {} trials; {} of the above-0.8 verdicts flip; KS distance \
                 {:.3}",
                c.score_bias,
                c.score_bias_ci.0,
                c.score_bias_ci.1,
                c.trials,
                pct(c.flips),
                c.ks_distance
            );
        } else {
            let why: Vec<String> = c.failed.iter().map(|(k, n)| format!("{n} {k}")).collect();
            let _ = writeln!(
                s,
                "calibration: none ({} tried{}{})",
                c.attempted,
                if why.is_empty() { "" } else { ": " },
                why.join(", ")
            );
        }
        if c.mismatch {
            let _ = writeln!(
                s,
                "WARNING: the simulator's world differs from the recordings' ({}): the re-probed \
                 predictions carry that gap; importance sampling and doubly robust do not",
                c.mismatch_by.join(", ")
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_carry_the_contract_keys_and_say_what_they_rest_on() {
        let f = Figures::of(&[(0.9, 3), (0.5, 2), (1.0, 4), (Real::NAN, 7)]);
        let v = serde_json::to_value(&f).unwrap();
        assert!((v["frac_above_0.8"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(v["ci_method"], "wilson");
        assert_eq!(v["mean_score_ci_method"], "wilson_bounded");
        assert_eq!(v["frac_above_0.8_ci"].as_array().unwrap().len(), 2);
        assert_eq!(v["mean_score_ci"].as_array().unwrap().len(), 2);
        assert_eq!(
            (v["trials"].clone(), v["decisions"].clone()),
            (3.into(), 9.into())
        );
        let none = serde_json::to_value(Figures::of(&[])).unwrap();
        assert!(none["frac_above_0.8"].is_null() && none["mean_score"].is_null());
        assert_eq!(none["frac_above_0.8_ci"], serde_json::json!([0.0, 1.0]));
    }

    #[test]
    fn the_ks_distance_and_the_t_interval_match_worked_cases() {
        assert_eq!(ks_distance(&[0.1, 0.2], &[0.1, 0.2]), 0.0);
        assert_eq!(ks_distance(&[0.1, 0.2], &[0.8, 0.9]), 1.0);
        // F_a − F_b is largest after 0.3: 2/3 of a against 1/4 of b.
        let d = ks_distance(&[0.1, 0.3, 0.9], &[0.2, 0.5, 0.6, 0.7]);
        assert!((d - (2.0 / 3.0 - 1.0 / 4.0)).abs() < 1e-12, "{d}");
        assert!(ks_distance(&[], &[0.5]).is_nan());
        // Ten values ±0.1: mean 0, sd 0.1054, t(9) = 2.262: ±0.0754.
        let values: Vec<Real> = (0..10)
            .map(|i| if i % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let (lo, hi) = student_t_interval(&values);
        assert!(
            (hi - 0.0754).abs() < 5e-4 && (lo + hi).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(student_t_interval(&[0.3]), (-1.0, 1.0));
    }

    /// Issue 13: one evaluable trial that scored 1 is not an interval of [1, 1].
    #[test]
    fn one_trial_gives_a_wide_interval() {
        let f = Figures::of(&[(1.0, 2)]);
        assert_eq!(f.frac_above, 1.0);
        assert!(
            f.frac_above_ci.0 < 0.25 && f.frac_above_ci.1 == 1.0,
            "{f:?}"
        );
        assert!(f.mean_score_ci.0 < 0.25, "{f:?}");
    }
}

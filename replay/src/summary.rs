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
};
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
    /// Whether the bias's interval excludes 0: the simulator's world differs from the log's.
    pub mismatch: bool,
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
            mismatch: n > 0 && (score_bias_ci.0 > 0.0 || score_bias_ci.1 < 0.0),
        }
    }
}

/// The 95% Student t interval of the mean of `values` (differences in [−1, 1]), clipped to
/// [−1, 1]; (−1, 1) for fewer than two values. The t quantile is Cornish–Fisher's expansion to
/// 1/df² (within 0.2% of the exact quantile from 3 degrees of freedom on).
pub fn student_t_interval(values: &[Real]) -> (Real, Real) {
    let n = values.len();
    if n < 2 {
        return (-1.0, 1.0);
    }
    let m = mean(values);
    let var = values.iter().map(|v| (v - m) * (v - m)).sum::<Real>() / (n - 1) as Real;
    let df = (n - 1) as Real;
    let z = Z95;
    let t = z
        + (z.powi(3) + z) / (4.0 * df)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * df * df);
    let half = t * (var / n as Real).sqrt();
    ((m - half).max(-1.0), (m + half).min(1.0))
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
    /// The log's own choices re-probed, against the log: the simulator's gap.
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
        let c = &self.calibration;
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
            if c.mismatch {
                let _ = writeln!(
                    s,
                    "WARNING: the simulator's world differs from the recordings' (the bias's \
                     interval excludes 0): the re-probed predictions carry that gap"
                );
            }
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

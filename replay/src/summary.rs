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

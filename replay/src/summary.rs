//! The summary of docs/design.md §6: the policy's predicted figures beside the log's, the decisions
//! by how they were made, per object family, with percentile-bootstrap intervals.
//!
//! - `policy` figures cover the evaluable trials (a finite predicted score); `logged` figures
//!   cover every trial with a logged score, evaluable or not — what the recordings did.
//! - Intervals: [`grasp::stats::bootstrap_percentile`], 95%, `resamples` resamples (2000) of the
//!   trials, seeded by the replay's seed mixed with the group's name (`all`, `family/cube`, …),
//!   so each group's interval is reproducible on its own; `policy` and `logged` of one group
//!   share the seed, so equal scores (a policy replayed against its own recordings) give
//!   equal intervals.
//! - `decisions` are shares of all decisions of all trials (a trial's decisions are its first
//!   controller and one per `act` call); `trials` says how many trials were scored from the log
//!   alone and how many through re-probing.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use grasp::math::Real;
use grasp::stats::{BOOTSTRAP_PERCENTILE, GOOD_SCORE, bootstrap_percentile, frac_above, mean};
use serde::Serialize;

use crate::walk::{Source, TrialResult};

/// The resamples of every interval.
pub const RESAMPLES: usize = 2000;
/// Their confidence level.
pub const LEVEL: Real = 0.95;

/// How a set of trials scored (the `policy` and `logged` objects).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figures {
    /// Fraction of trials scoring above 0.8 (`null` for no trials).
    #[serde(rename = "frac_above_0.8")]
    pub frac_above: Real,
    /// Its 95% percentile-bootstrap interval.
    #[serde(rename = "frac_above_0.8_ci")]
    pub frac_above_ci: (Real, Real),
    /// "bootstrap_percentile".
    pub ci_method: &'static str,
    /// Mean score.
    pub mean_score: Real,
    /// Its 95% percentile-bootstrap interval.
    pub mean_score_ci: (Real, Real),
    /// Trials counted.
    pub trials: u64,
}

fn seed_of(seed: u64, group: &str) -> u64 {
    // FNV-1a of the group name, mixed with the seed (splitmix64's finaliser).
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in group.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut x = seed ^ h;
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

impl Figures {
    /// The figures of `scores` (finite ones), intervals seeded by (`seed`, `group`).
    pub fn of(scores: &[Real], seed: u64, group: &str, resamples: usize) -> Figures {
        let scores: Vec<Real> = scores.iter().copied().filter(|s| s.is_finite()).collect();
        let s = seed_of(seed, group);
        let frac = |v: &[Real]| frac_above(v, GOOD_SCORE);
        let nan = (Real::NAN, Real::NAN);
        let empty = scores.is_empty();
        Figures {
            frac_above: if empty { Real::NAN } else { frac(&scores) },
            frac_above_ci: if empty {
                nan
            } else {
                bootstrap_percentile(&scores, frac, resamples, LEVEL, s)
            },
            ci_method: BOOTSTRAP_PERCENTILE,
            mean_score: if empty { Real::NAN } else { mean(&scores) },
            mean_score_ci: if empty {
                nan
            } else {
                bootstrap_percentile(&scores, mean, resamples, LEVEL, s)
            },
            trials: scores.len() as u64,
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

/// The bootstrap behind every interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bootstrap {
    /// Resamples.
    pub resamples: usize,
    /// Confidence level.
    pub level: Real,
    /// The replay's seed.
    pub seed: u64,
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
    /// The intervals' bootstrap.
    pub bootstrap: Bootstrap,
    /// What the reader and the walk had to say (controller settings that differ, recordings
    /// that cannot be re-probed, dropped trials).
    pub notes: Vec<String>,
}

impl Summary {
    /// The summary of `results`.
    pub fn of(
        results: &[TrialResult],
        seed: u64,
        resamples: usize,
        recordings: u64,
        controller: ControllerNote,
        notes: Vec<String>,
    ) -> Summary {
        let policy_scores = |it: &mut dyn Iterator<Item = &TrialResult>| -> Vec<Real> {
            it.filter_map(TrialResult::policy_score).collect()
        };
        let logged_scores = |it: &mut dyn Iterator<Item = &TrialResult>| -> Vec<Real> {
            it.map(|r| r.logged_score)
                .filter(|s| s.is_finite())
                .collect()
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
                        policy: Figures::of(
                            &policy_scores(&mut of()),
                            seed,
                            &format!("family/{label}"),
                            resamples,
                        ),
                        logged: Figures::of(
                            &logged_scores(&mut of()),
                            seed,
                            &format!("family/{label}"),
                            resamples,
                        ),
                    },
                )
            })
            .collect();
        let evaluable = results.iter().filter(|r| r.policy_score().is_some());
        Summary {
            policy: Figures::of(&policy_scores(&mut results.iter()), seed, "all", resamples),
            logged: Figures::of(&logged_scores(&mut results.iter()), seed, "all", resamples),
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
            bootstrap: Bootstrap {
                resamples,
                level: LEVEL,
                seed,
            },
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
            "{:<10} {:<7} {:>7} {:>10} {:>15} {:>7} {:>15}",
            "family", "", "trials", "above 0.8", "95% CI", "mean", "95% CI"
        );
        let row = |s: &mut String, family: &str, who: &str, f: &Figures| {
            let _ = writeln!(
                s,
                "{family:<10} {who:<7} {:>7} {:>10} {:>15} {:>7} {:>15}",
                f.trials,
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
            "intervals: percentile bootstrap, {} resamples, seed {}",
            self.bootstrap.resamples, self.bootstrap.seed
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
    fn figures_carry_the_contract_keys_and_null_for_none() {
        let f = Figures::of(&[0.9, 0.5, 1.0, Real::NAN], 1, "policy", 200);
        let v = serde_json::to_value(&f).unwrap();
        assert!((v["frac_above_0.8"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(v["ci_method"], "bootstrap_percentile");
        assert_eq!(v["frac_above_0.8_ci"].as_array().unwrap().len(), 2);
        assert_eq!(v["mean_score_ci"].as_array().unwrap().len(), 2);
        assert_eq!(v["trials"], 3);
        let none = serde_json::to_value(Figures::of(&[], 1, "policy", 200)).unwrap();
        assert!(none["frac_above_0.8"].is_null() && none["mean_score_ci"][0].is_null());
    }

    #[test]
    fn groups_get_their_own_seeds() {
        assert_ne!(seed_of(0, "all"), seed_of(0, "family/cube"));
        assert_ne!(seed_of(0, "all"), seed_of(1, "all"));
        assert_eq!(seed_of(5, "family/cube"), seed_of(5, "family/cube"));
    }
}

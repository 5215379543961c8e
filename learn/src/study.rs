//! The paper's study (`graspbag experiment`, docs/design.md §5): models, online learning, and the
//! evaluation of native, learned, best-single and oracle policies on the same objects.
//!
//! Protocol, for a seed S:
//! 1. **Models** from `model_trials` trials per family per controller, each run by π_c alone to
//!    convergence ([`grasp::policies::Always`]), from the stream of seed S + 2 (trial indices
//!    laid out family by family, controller by controller), in parallel; every converged
//!    segment gives a model; redundant ones are merged ([`crate::model::build`]).
//! 2. **Online learning** over trials 0 … `trials` − 1 of seed S, in order
//!    ([`crate::qlearn::learn_online`]).
//! 3. **Evaluation** on trials 0 … `eval_trials` − 1 of seed S + 1 — the objects that
//!    `graspbag simulate --seed S+1` draws — under native (a random controller to convergence),
//!    the learned policy (greedy, first controller at random), and each single controller; the
//!    best single controller is the one with the highest fraction above 0.8 over all objects,
//!    the oracle takes per family the controller with the highest fraction on that family.
//!    Every policy sees the same objects, so learned and native are compared pairwise (McNemar).
//!
//! The study drives an [`Environment`] made for each seed by the caller (learn never depends on
//! the simulator).

use std::collections::BTreeMap;
use std::time::Instant;

use grasp::contact::ContactSet;
use grasp::mu0::Mu0Method;
use grasp::policies::{Always, Native};
use grasp::stats::{
    GOOD_SCORE, NEWCOMBE_PAIRED, ScoreSummary, Z95, mcnemar_exact, paired_difference_ci,
};
use grasp::trial::{Environment, ObjectFamily, Policy, TrialRecord, TrialSpec};
use rayon::prelude::*;
use serde::Serialize;

use crate::categories::{Categorizer, CategoryReport, POOLED_GRASPS};
use crate::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};
use crate::policy::{
    FallbackCounter, FirstController, LearnedPolicy, ModelsSource, PolicyFile, Provenance,
};
use crate::qlearn::{LearnSettings, learn_online};
use crate::state::EstimatorSettings;

/// What the study runs.
#[derive(Debug, Clone)]
pub struct StudySettings {
    /// Online learning trials (the paper's 1600).
    pub trials: u32,
    /// Trials per family per controller for the models (the paper's 35).
    pub model_trials: u32,
    /// Shared evaluation objects.
    pub eval_trials: u32,
    /// The seed S.
    pub seed: u64,
    /// Model fitting.
    pub fit: FitSettings,
    /// Model merging.
    pub merge: MergeSettings,
    /// The estimator and Q-learning.
    pub learn: LearnSettings,
    /// How the environments score a grasp (the caller's environments must score this way; it is
    /// reported in summary.json).
    pub mu0: Mu0Method,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings {
            trials: 1600,
            model_trials: 35,
            eval_trials: 600,
            seed: 0,
            fit: FitSettings::default(),
            merge: MergeSettings::default(),
            learn: LearnSettings::default(),
            mu0: Mu0Method::Bisection,
        }
    }
}

/// One evaluated policy's scores on the shared objects, in trial order.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The policy's name.
    pub name: String,
    /// The records of trials 0 … eval_trials − 1.
    pub records: Vec<TrialRecord>,
}

impl Evaluation {
    fn scores(&self) -> Vec<f64> {
        self.records.iter().map(|r| r.outcome.score).collect()
    }

    /// The scores on objects labelled `label` (a family's, or "mesh").
    fn scores_of(&self, label: &str) -> Vec<f64> {
        self.records
            .iter()
            .filter(|r| r.object.label == label)
            .map(|r| r.outcome.score)
            .collect()
    }

    /// The object labels evaluated, in order: the families', then "mesh" when a world's meshes
    /// were drawn.
    fn labels(&self) -> Vec<String> {
        let labels: std::collections::BTreeSet<&str> = self
            .records
            .iter()
            .map(|r| r.object.label.as_str())
            .collect();
        labels.into_iter().map(str::to_owned).collect()
    }

    fn good(&self) -> Vec<bool> {
        self.records
            .iter()
            .map(|r| r.outcome.score > GOOD_SCORE)
            .collect()
    }

    fn good_of(&self, label: &str) -> Vec<bool> {
        self.records
            .iter()
            .filter(|r| r.object.label == label)
            .map(|r| r.outcome.score > GOOD_SCORE)
            .collect()
    }
}

/// The paired difference of two policies' fractions above 0.8 on the same objects, with its 95%
/// interval ([`paired_difference_ci`]: Newcombe's hybrid score interval for paired proportions).
#[derive(Debug, Clone, Serialize)]
pub struct PairedDifference {
    /// First policy's fraction minus the second's.
    pub difference: f64,
    /// Its 95% interval.
    pub ci: (f64, f64),
    /// "newcombe_paired".
    pub ci_method: String,
}

impl PairedDifference {
    /// The difference of `first` and `second`, success flags on the same objects in one order.
    pub fn of(first: &[bool], second: &[bool]) -> PairedDifference {
        let mut cells = [0u64; 4];
        for (a, b) in first.iter().zip(second) {
            cells[usize::from(!*a) * 2 + usize::from(!*b)] += 1;
        }
        let [both, first_only, second_only, neither] = cells;
        let n = (both + first_only + second_only + neither).max(1) as f64;
        PairedDifference {
            difference: (first_only as f64 - second_only as f64) / n,
            ci: paired_difference_ci(both, first_only, second_only, neither, Z95),
            ci_method: NEWCOMBE_PAIRED.to_owned(),
        }
    }
}

/// One family's line of summary.json: each policy's fraction above 0.8 and more, keyed
/// `native`, `learned`, `best_single`, `oracle`, and the paired learned − native difference.
#[derive(Debug, Clone, Serialize)]
pub struct FamilySummary {
    /// By policy.
    #[serde(flatten)]
    pub policies: BTreeMap<String, ScoreSummary>,
    /// Learned − native on this family's objects, paired.
    pub learned_minus_native: PairedDifference,
}

impl std::ops::Index<&str> for FamilySummary {
    type Output = ScoreSummary;
    fn index(&self, policy: &str) -> &ScoreSummary {
        &self.policies[policy]
    }
}

/// Everything the study produced: the data behind summary.json and the figures.
#[derive(Debug, Clone)]
pub struct StudyResult {
    /// The settings it ran with.
    pub settings: StudySettings,
    /// The models.
    pub models: ModelSet,
    /// The model-building trials.
    pub model_records: Vec<TrialRecord>,
    /// The online learning trials, in order.
    pub learning: Vec<TrialRecord>,
    /// The learned policy.
    pub policy: PolicyFile,
    /// Distinct states in the learned Q-table.
    pub states_visited: usize,
    /// Native on the shared objects.
    pub native: Evaluation,
    /// The learned policy on the shared objects.
    pub learned: Evaluation,
    /// Each single controller on the shared objects, in the order T1, T2, 12, T12.
    pub singles: Vec<(ContactSet, Evaluation)>,
    /// Fallbacks the learned policy took during evaluation.
    pub fallbacks: u64,
    /// Wall time, seconds.
    pub wall_s: f64,
}

fn evaluate<P, F>(env: &dyn Environment, n: u32, name: &str, make: F) -> Evaluation
where
    P: Policy,
    F: Fn() -> P + Sync,
{
    let records = (0..n)
        .into_par_iter()
        .map(|index| {
            env.run_trial(
                TrialSpec {
                    index,
                    family: None,
                },
                &mut make(),
            )
        })
        .collect();
    Evaluation {
        name: name.to_owned(),
        records,
    }
}

/// The model-building trials: `per` trials per family per controller.
fn model_trials(env: &dyn Environment, per: u32) -> Vec<TrialRecord> {
    let mut specs = Vec::new();
    for (fi, family) in ObjectFamily::ALL.into_iter().enumerate() {
        for (ci, c) in ContactSet::ALL.into_iter().enumerate() {
            for k in 0..per {
                let index = k + per * (ci as u32 + 4 * fi as u32);
                specs.push((
                    c,
                    TrialSpec {
                        index,
                        family: Some(family),
                    },
                ));
            }
        }
    }
    specs
        .into_par_iter()
        .map(|(c, spec)| env.run_trial(spec, &mut Always(c)))
        .collect()
}

/// Runs the study; `env_for_seed(s)` is the environment whose trial stream is seed `s`.
pub fn run_study(
    env_for_seed: &(dyn Fn(u64) -> Box<dyn Environment> + Sync),
    settings: &StudySettings,
) -> StudyResult {
    let start = Instant::now();
    let s = settings.seed;

    let model_env = env_for_seed(s.wrapping_add(2));
    let model_records = model_trials(model_env.as_ref(), settings.model_trials);
    let segments: Vec<SegmentObservations> = model_records
        .iter()
        .flat_map(SegmentObservations::from_record)
        .collect();
    let models = crate::model::build(&segments, &settings.fit, &settings.merge);

    let learn_env = env_for_seed(s);
    let online = learn_online(
        learn_env.as_ref(),
        &models,
        &settings.learn,
        settings.trials,
        s,
    );
    let states_visited = online.table.len();
    let provenance = Provenance {
        method: "online".into(),
        dataset_sha256: None,
        seeds: BTreeMap::from([
            ("learn".to_owned(), s),
            ("evaluation".to_owned(), s.wrapping_add(1)),
            ("models".to_owned(), s.wrapping_add(2)),
        ]),
        counts: BTreeMap::from([
            ("trials".to_owned(), u64::from(settings.trials)),
            ("model_trials".to_owned(), model_records.len() as u64),
            ("segments".to_owned(), segments.len() as u64),
            ("models_before".to_owned(), models.counts.before as u64),
            ("models_after".to_owned(), models.counts.after as u64),
            ("states".to_owned(), states_visited as u64),
            ("eval_trials".to_owned(), u64::from(settings.eval_trials)),
        ]),
        models: Some(ModelsSource {
            method: "study".into(),
            sha256: crate::models_sha256(&models),
            seed: Some(s.wrapping_add(2)),
            trials_per_family_per_controller: Some(settings.model_trials),
        }),
        world: BTreeMap::new(),
    };
    let policy = PolicyFile::learned(
        FirstController::Random,
        models.clone(),
        settings.learn.estimator,
        online.table,
        settings.learn.q,
    )
    .with_provenance(provenance);

    let eval_env = env_for_seed(s.wrapping_add(1));
    let n = settings.eval_trials;
    let native = evaluate(eval_env.as_ref(), n, "native", Native::new);
    let learned_policy = LearnedPolicy::new(&policy);
    let fallbacks = FallbackCounter::new();
    let learned_records = (0..n)
        .into_par_iter()
        .map(|index| {
            let spec = TrialSpec {
                index,
                family: None,
            };
            eval_env.run_trial(spec, &mut fallbacks.policy(&learned_policy))
        })
        .collect();
    let learned = Evaluation {
        name: "learned".to_owned(),
        records: learned_records,
    };
    let singles = ContactSet::ALL
        .into_iter()
        .map(|c| (c, evaluate(eval_env.as_ref(), n, c.as_str(), || Always(c))))
        .collect();

    StudyResult {
        settings: settings.clone(),
        models,
        model_records,
        learning: online.trials,
        policy,
        states_visited,
        native,
        learned,
        singles,
        fallbacks: fallbacks.fallbacks().total(),
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// A policy's line in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct PolicySummary {
    /// Fraction above 0.8, interval, method, mean score, trials.
    #[serde(flatten)]
    pub summary: ScoreSummary,
    /// The controller, for `best_single`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// The controller per family, for `oracle`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controllers: Option<BTreeMap<String, String>>,
}

/// summary.json (docs/design.md §5: the keys listed there are the contract).
#[derive(Debug, Clone, Serialize)]
pub struct StudySummary {
    /// Native controllers (a random one to convergence).
    pub native: PolicySummary,
    /// The learned policy.
    pub learned: PolicySummary,
    /// The best single controller used on every object.
    pub best_single: PolicySummary,
    /// The best controller per family, chosen knowing the family.
    pub oracle: PolicySummary,
    /// Per family: each policy's fraction above 0.8 and more, and learned − native paired.
    pub per_family: BTreeMap<String, FamilySummary>,
    /// The paired comparison of learned against native.
    pub learned_vs_native: Comparison,
    /// Haptic categories (docs/paper.md §6): the object family predicted from the models the
    /// evaluation grasps of `learned` and of `native` visit, from 1, 2, 3 and 5 pooled grasps
    /// ([`crate::categories`]).
    pub categories: BTreeMap<String, Categories>,
    /// Models before and after merging.
    pub models: crate::model::ModelCounts,
    /// Distinct states in the Q-table.
    pub states_visited: usize,
    /// Fallbacks of the learned policy on the evaluation objects.
    pub fallbacks: u64,
    /// Online learning trials.
    pub trials: u32,
    /// Model trials per family per controller.
    pub model_trials: u32,
    /// Evaluation objects.
    pub eval_trials: u32,
    /// The seed S.
    pub seed: u64,
    /// How μ0 was computed for the scores and the reward: "exact" or "heuristic".
    pub mu0: &'static str,
    /// Wall time, seconds.
    pub wall_s: f64,
}

/// A policy's haptic categories in summary.json, or why there are none.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Categories {
    /// The accuracies.
    Report(CategoryReport),
    /// Why the grasps could not be categorised (e.g. models of fewer than two labels).
    Unavailable {
        /// The reason.
        unavailable: String,
    },
}

impl Categories {
    /// Categorises `records` (evaluation grasps, held out from the models' trials) by `models`.
    pub fn of(models: &ModelSet, settings: EstimatorSettings, records: &[TrialRecord]) -> Self {
        match Categorizer::new(models, settings) {
            Ok(categorizer) => Categories::Report(CategoryReport::of(
                &categorizer,
                records.iter().map(|r| {
                    (
                        Some(r.object.label.as_str()).filter(|l| !l.is_empty()),
                        r.steps.iter().map(|s| &s.observation),
                    )
                }),
                &POOLED_GRASPS,
            )),
            Err(e) => Categories::Unavailable {
                unavailable: e.to_string(),
            },
        }
    }
}

/// McNemar's exact test of two policies on the same objects.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Objects where learned scored above 0.8 and native did not.
    pub learned_only: u64,
    /// Objects where native scored above 0.8 and learned did not.
    pub native_only: u64,
    /// Two-sided exact p-value.
    pub p_value: f64,
    /// "mcnemar_exact".
    pub test: String,
    /// Paired difference of the fractions above 0.8 (learned − native).
    pub difference: f64,
}

impl StudyResult {
    /// The best single controller and its evaluation.
    pub fn best_single(&self) -> &(ContactSet, Evaluation) {
        let frac = |e: &Evaluation| ScoreSummary::of(&e.scores()).frac_above;
        self.singles
            .iter()
            .fold(None::<&(ContactSet, Evaluation)>, |best, x| match best {
                Some(b) if frac(&b.1) >= frac(&x.1) => Some(b),
                _ => Some(x),
            })
            .expect("four single controllers")
    }

    /// The oracle: per family (and for a world's meshes, "mesh"), the single controller with
    /// the highest fraction above 0.8 there.
    pub fn oracle(&self) -> BTreeMap<String, ContactSet> {
        self.native
            .labels()
            .into_iter()
            .map(|f| {
                let frac = |e: &Evaluation| ScoreSummary::of(&e.scores_of(&f)).frac_above;
                let best = self
                    .singles
                    .iter()
                    .fold(None::<&(ContactSet, Evaluation)>, |best, x| match best {
                        Some(b) if frac(&b.1) >= frac(&x.1) => Some(b),
                        _ => Some(x),
                    })
                    .expect("four single controllers");
                (f, best.0)
            })
            .collect()
    }

    /// The oracle's score on each shared object.
    pub fn oracle_scores(&self) -> Vec<f64> {
        let choice = self.oracle();
        let by_set: BTreeMap<ContactSet, &Evaluation> =
            self.singles.iter().map(|(c, e)| (*c, e)).collect();
        (0..self.native.records.len())
            .map(|i| {
                let label = &self.native.records[i].object.label;
                by_set[&choice[label]].records[i].outcome.score
            })
            .collect()
    }

    /// summary.json.
    pub fn summary(&self) -> StudySummary {
        let (best_c, best) = self.best_single();
        let oracle = self.oracle();
        let oracle_scores = self.oracle_scores();
        let plain = |summary| PolicySummary {
            summary,
            controller: None,
            controllers: None,
        };
        let mut per_family = BTreeMap::new();
        for label in self.native.labels() {
            let f = label.as_str();
            let by_set: BTreeMap<ContactSet, &Evaluation> =
                self.singles.iter().map(|(c, e)| (*c, e)).collect();
            let oracle_f: Vec<f64> = by_set[&oracle[f]].scores_of(f);
            let entry = BTreeMap::from([
                (
                    "native".to_owned(),
                    ScoreSummary::of(&self.native.scores_of(f)),
                ),
                (
                    "learned".to_owned(),
                    ScoreSummary::of(&self.learned.scores_of(f)),
                ),
                (
                    "best_single".to_owned(),
                    ScoreSummary::of(&best.scores_of(f)),
                ),
                ("oracle".to_owned(), ScoreSummary::of(&oracle_f)),
            ]);
            let learned_minus_native =
                PairedDifference::of(&self.learned.good_of(f), &self.native.good_of(f));
            per_family.insert(
                label.clone(),
                FamilySummary {
                    policies: entry,
                    learned_minus_native,
                },
            );
        }
        let (l, nat) = (self.learned.good(), self.native.good());
        let learned_only = l.iter().zip(&nat).filter(|(a, b)| **a && !**b).count() as u64;
        let native_only = l.iter().zip(&nat).filter(|(a, b)| !**a && **b).count() as u64;
        let n = l.len().max(1) as f64;
        StudySummary {
            native: plain(ScoreSummary::of(&self.native.scores())),
            learned: plain(ScoreSummary::of(&self.learned.scores())),
            best_single: PolicySummary {
                summary: ScoreSummary::of(&best.scores()),
                controller: Some(best_c.as_str().to_owned()),
                controllers: None,
            },
            oracle: PolicySummary {
                summary: ScoreSummary::of(&oracle_scores),
                controller: None,
                controllers: Some(
                    oracle
                        .iter()
                        .map(|(f, c)| (f.clone(), c.as_str().to_owned()))
                        .collect(),
                ),
            },
            per_family,
            learned_vs_native: Comparison {
                learned_only,
                native_only,
                p_value: mcnemar_exact(learned_only, native_only),
                test: "mcnemar_exact".to_owned(),
                difference: (learned_only as f64 - native_only as f64) / n,
            },
            categories: [&self.learned, &self.native]
                .into_iter()
                .map(|e| {
                    let estimator = self.settings.learn.estimator;
                    let c = Categories::of(&self.models, estimator, &e.records);
                    (e.name.clone(), c)
                })
                .collect(),
            models: self.models.counts,
            states_visited: self.states_visited,
            fallbacks: self.fallbacks,
            trials: self.settings.trials,
            model_trials: self.settings.model_trials,
            eval_trials: self.settings.eval_trials,
            seed: self.settings.seed,
            mu0: self.settings.mu0.as_str(),
            wall_s: self.wall_s,
        }
    }
}

//! Online Q-learning (the paper's protocol): [`QLearner`], a [`Policy`] that explores by
//! Boltzmann and backs up each transition as it happens, and [`learn_online`], which drives it
//! through an [`Environment`] trial by trial in order.

use grasp::contact::ContactSet;
use grasp::trial::{
    Action, Environment, Observation, Outcome, Policy, TrialContext, TrialRecord, TrialSpec,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{LearnSettings, QSettings, QTable, Source, Transition, TransitionBuilder};
use crate::model::ModelSet;
use crate::state::{Decision, DecisionTracker, Estimator};

/// Mixes two seeds into one (splitmix64 of their combination).
fn mix_seed(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Counts of one learner's experience.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnCounts {
    /// Trials learned from.
    pub trials: u64,
    /// Decisions taken.
    pub decisions: u64,
    /// Q updates made (transitions learned from).
    pub updates: u64,
}

/// The online Q-learner: a [`Policy`] that explores (Boltzmann) and learns as it acts.
#[derive(Debug, Clone)]
pub struct QLearner {
    estimator: Estimator,
    table: QTable,
    settings: QSettings,
    seed: u64,
    rng: ChaCha8Rng,
    tracker: DecisionTracker,
    builder: TransitionBuilder,
    counts: LearnCounts,
}

impl QLearner {
    /// A learner over `models` with an empty Q-table; `seed` and each trial's
    /// [`TrialContext::seed`] seed its choices.
    pub fn new(models: &ModelSet, settings: &LearnSettings, seed: u64) -> QLearner {
        QLearner::with_table(models, settings, seed, QTable::new())
    }

    /// A learner that goes on from `table`.
    pub fn with_table(
        models: &ModelSet,
        settings: &LearnSettings,
        seed: u64,
        table: QTable,
    ) -> QLearner {
        QLearner {
            estimator: Estimator::new(models, settings.estimator),
            table,
            settings: settings.q,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            tracker: DecisionTracker::new(),
            builder: TransitionBuilder::new(),
            counts: LearnCounts::default(),
        }
    }

    /// The Q-table learned so far.
    pub fn table(&self) -> &QTable {
        &self.table
    }

    /// The Q-table, giving up the learner.
    pub fn into_table(self) -> QTable {
        self.table
    }

    /// What the learner has seen.
    pub fn counts(&self) -> LearnCounts {
        self.counts
    }

    /// The current exploration temperature.
    pub fn temperature(&self) -> f64 {
        self.settings.temperature.at(self.counts.trials)
    }

    fn learn(&mut self, t: Transition) {
        let target = t.reward
            + t.next_state.as_ref().map_or(0.0, |d| {
                self.settings.gamma * self.table.max_value(d, self.settings.q_init)
            });
        self.table.update(
            &t.state,
            t.action,
            target,
            self.settings.learning_rate_exponent,
        );
        self.counts.updates += 1;
    }

    /// Draws an action at `decision` from exp(Q / T).
    fn explore(&mut self, decision: &Decision) -> Action {
        let t = self.temperature().max(1e-9);
        let actions: Vec<(Action, f64)> = decision
            .legal_actions()
            .map(|a| {
                (
                    a,
                    self.table
                        .value_or(&decision.state, a, self.settings.q_init),
                )
            })
            .collect();
        let max = actions
            .iter()
            .map(|a| a.1)
            .fold(f64::NEG_INFINITY, f64::max);
        let weights: Vec<f64> = actions.iter().map(|a| ((a.1 - max) / t).exp()).collect();
        let mut u = self.rng.random::<f64>() * weights.iter().sum::<f64>();
        for (a, w) in actions.iter().zip(&weights) {
            if u < *w {
                return a.0;
            }
            u -= w;
        }
        actions.last().expect("a decision has legal actions").0
    }
}

impl Policy for QLearner {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        self.rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, context.seed));
        self.tracker.reset();
        self.builder = TransitionBuilder::new();
        ContactSet::ALL[self.rng.random_range(0..ContactSet::ALL.len())]
    }

    fn act(&mut self, observation: &Observation) -> Action {
        let Some(decision) = self.tracker.observe(&self.estimator, observation) else {
            return Action::Keep;
        };
        let action = self.explore(&decision);
        self.counts.decisions += 1;
        if let Some(t) = self.builder.decide(&decision, action, Source::Online) {
            self.learn(t);
        }
        if matches!(action, Action::Switch(_)) {
            self.tracker.switched();
        }
        action
    }

    fn end_trial(&mut self, outcome: &Outcome) {
        if let Some(t) = self.builder.end(outcome.score, Source::Online) {
            self.learn(t);
        }
        self.counts.trials += 1;
    }
}

/// What online learning produced.
#[derive(Debug, Clone)]
pub struct OnlineRun {
    /// The learned Q-table.
    pub table: QTable,
    /// Every learning trial as it ran, in order (scores for the learning curve, trajectories for
    /// phase portraits).
    pub trials: Vec<TrialRecord>,
    /// Experience counts.
    pub counts: LearnCounts,
}

/// Online Q-learning through `env`: trials 0 … n_trials − 1 of its stream, in order, objects of
/// every family (the paper's 1600-trial protocol).
pub fn learn_online(
    env: &dyn Environment,
    models: &ModelSet,
    settings: &LearnSettings,
    n_trials: u32,
    seed: u64,
) -> OnlineRun {
    let mut learner = QLearner::new(models, settings, seed);
    let trials = (0..n_trials)
        .map(|index| {
            env.run_trial(
                TrialSpec {
                    index,
                    family: None,
                },
                &mut learner,
            )
        })
        .collect();
    let counts = learner.counts();
    OnlineRun {
        table: learner.into_table(),
        trials,
        counts,
    }
}

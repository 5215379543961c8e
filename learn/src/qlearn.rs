//! Tabular Q-learning of controller switching (docs/design.md §5; the paper's §5.2 and §6).
//!
//! The agent learns Q(s, a) over states s = (π_c, q) and the actions legal at a decision point
//! ([`Decision::legal_actions`]). Between two decision points it keeps the active controller.
//!
//! - **Reward**: the score max(0, 1 − μ0) of the final grasp at the end of the trial, and nothing
//!   else. A trial whose score was not computed (NaN) teaches nothing at its end.
//! - **Discount** γ per decision, default **γ = 0.9** ([`QSettings::gamma`]): the backup after
//!   decision t is r + γ·max_{a′} Q(s_{t+1}, a′), the max over the actions legal at the next
//!   decision point. With γ = 1 a prototype of this design switched back and forth about 17 times a
//!   trial and learned worse (78% of grasps above 0.8 against 90% at γ = 0.9; docs/design.md §5):
//!   γ < 1 makes every detour cost.
//! - **Learning rate** α = n^(−ω) with n the number of updates of (s, a) so far, this one included,
//!   ω = [`QSettings::learning_rate_exponent`], default **0.6** (polynomial rate; the first update
//!   sets Q to its target). Untried actions count as Q = [`QSettings::q_init`] (default 0) in
//!   the backups' max.
//! - **Exploration**: Boltzmann, P(a | s) ∝ exp(Q(s, a) / T), with the temperature decaying per
//!   trial: T(n) = T_min + (T_0 − T_min)·2^(−n / h), n the number of trials learned so far;
//!   defaults T_0 = **0.4**, T_min = **0.01**, half-life h = **400** trials ([`Temperature`]).
//!   Scores lie in [0, 1], so at T_0 an advantage of 0.4 makes an action e ≈ 2.7 times likelier;
//!   by the 1600th trial T = 0.034 and the agent is nearly greedy. The schedule was chosen by
//!   measurement: docs/results.md (Learning settings).
//! - **The first controller** of a trial is drawn uniformly at random (it is not learned).
//!
//! The online learner [`QLearner`] implements [`Policy`]: it updates from each decision and from
//! [`Policy::end_trial`], and [`learn_online`] drives it through an [`Environment`] trial by trial
//! in order (the paper's protocol). The batch learner [`learn_batch`] learns from a set of
//! [`Transition`]s — logged and re-probed ones, each carrying its [`Source`] — by synchronous
//! sweeps of sample-average backups (value iteration on the empirical transitions, see
//! [`BatchSettings`]).

use std::collections::{BTreeMap, HashMap};

use grasp::contact::ContactSet;
use grasp::trial::{
    Action, Environment, Observation, Outcome, Policy, TrialContext, TrialRecord, TrialSpec,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::ModelSet;
use crate::state::{Decision, DecisionKind, DecisionTracker, Estimator, EstimatorSettings, State};

/// The number of action slots of a Q-table row.
pub const ACTION_SLOTS: usize = 6;

/// The slot of `action` in a row: Switch(T1), Switch(T2), Switch(12), Switch(T12), Keep,
/// Terminate — the order greedy ties are broken in.
pub fn slot(action: Action) -> usize {
    match action {
        Action::Switch(c) => c.index(),
        Action::Keep => 4,
        Action::Terminate => 5,
    }
}

/// The action of slot `i` (see [`slot`]).
pub fn action_of_slot(i: usize) -> Action {
    match i {
        0..=3 => Action::Switch(ContactSet::ALL[i]),
        4 => Action::Keep,
        5 => Action::Terminate,
        _ => panic!("no action slot {i}"),
    }
}

/// Q(s, ·) of one state: a value and an update count per action slot ([`slot`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Q(s, a) per slot (meaningful where `visits` > 0).
    pub values: [f64; ACTION_SLOTS],
    /// How many updates each Q(s, a) had; 0 = untried.
    pub visits: [u32; ACTION_SLOTS],
}

impl Row {
    /// Q(s, a) when (s, a) was tried.
    pub fn value(&self, action: Action) -> Option<f64> {
        let i = slot(action);
        (self.visits[i] > 0).then_some(self.values[i])
    }
}

/// The Q-table: a [`Row`] per visited state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QTable {
    rows: HashMap<State, Row>,
}

impl QTable {
    /// An empty table.
    pub fn new() -> QTable {
        QTable::default()
    }

    /// The number of states with a row (states visited at a decision point).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no state has a row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The row of `state`.
    pub fn row(&self, state: &State) -> Option<&Row> {
        self.rows.get(state)
    }

    /// The rows, in no particular order.
    pub fn rows(&self) -> impl Iterator<Item = (&State, &Row)> {
        self.rows.iter()
    }

    /// The number of (state, action) pairs tried.
    pub fn pairs(&self) -> usize {
        self.rows
            .values()
            .map(|r| r.visits.iter().filter(|&&v| v > 0).count())
            .sum()
    }

    /// Q(s, a), or `default` when (s, a) was never tried.
    pub fn value_or(&self, state: &State, action: Action, default: f64) -> f64 {
        self.row(state)
            .and_then(|r| r.value(action))
            .unwrap_or(default)
    }

    /// max over the legal actions of `decision` of Q, untried actions counting as `default`.
    pub fn max_value(&self, decision: &Decision, default: f64) -> f64 {
        decision
            .legal_actions()
            .map(|a| self.value_or(&decision.state, a, default))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The greedy action at `decision` among the legal actions that were tried, ties broken in
    /// the order of [`Decision::legal_actions`]; `None` when no legal action was tried (the state
    /// is unknown to the table).
    pub fn greedy(&self, decision: &Decision) -> Option<Action> {
        let row = self.row(&decision.state)?;
        let mut best: Option<(Action, f64)> = None;
        for a in decision.legal_actions() {
            if let Some(v) = row.value(a)
                && best.is_none_or(|(_, b)| v > b)
            {
                best = Some((a, v));
            }
        }
        best.map(|(a, _)| a)
    }

    /// Moves Q(s, a) towards `target` with the rate n^(−ω); returns the new value.
    pub fn update(&mut self, state: &State, action: Action, target: f64, exponent: f64) -> f64 {
        let row = self.rows.entry(state.clone()).or_default();
        let i = slot(action);
        row.visits[i] = row.visits[i].saturating_add(1);
        let alpha = f64::from(row.visits[i]).powf(-exponent);
        // α = 1 at the first update: Q becomes its target.
        row.values[i] += alpha * (target - row.values[i]);
        row.values[i]
    }

    /// Sets Q(s, a) and its count outright.
    pub fn set(&mut self, state: &State, action: Action, value: f64, visits: u32) {
        let row = self.rows.entry(state.clone()).or_default();
        row.values[slot(action)] = value;
        row.visits[slot(action)] = visits;
    }

    /// The model ids that appear in the table's states, with their controllers.
    pub fn referenced_models(&self) -> impl Iterator<Item = (ContactSet, u32)> + '_ {
        self.rows
            .keys()
            .flat_map(|s| s.pattern.ids().iter().map(move |&id| (s.controller, id)))
    }
}

/// One tried action of a state, as a file holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct QEntry {
    value: f64,
    visits: u32,
}

/// One row of a Q-table, as a file holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct QRow {
    state: State,
    actions: BTreeMap<String, QEntry>,
}

impl Serialize for QTable {
    /// A list of rows `{"state": "T12:3,7", "actions": {"switch:T1": {"value", "visits"}, …}}`
    /// sorted by state, tried actions only.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut states: Vec<&State> = self.rows.keys().collect();
        states.sort();
        let rows: Vec<QRow> = states
            .into_iter()
            .map(|state| {
                let row = &self.rows[state];
                let actions = (0..ACTION_SLOTS)
                    .filter(|&i| row.visits[i] > 0)
                    .map(|i| {
                        (
                            action_of_slot(i).to_string(),
                            QEntry {
                                value: row.values[i],
                                visits: row.visits[i],
                            },
                        )
                    })
                    .collect();
                QRow {
                    state: state.clone(),
                    actions,
                }
            })
            .collect();
        rows.serialize(s)
    }
}

impl<'de> Deserialize<'de> for QTable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let rows = Vec::<QRow>::deserialize(d)?;
        let mut table = QTable::new();
        for row in rows {
            if table.rows.contains_key(&row.state) {
                return Err(D::Error::custom(format!(
                    "state {} appears twice",
                    row.state
                )));
            }
            let mut r = Row::default();
            for (name, entry) in row.actions {
                let action = name.parse::<Action>().map_err(|_| {
                    D::Error::custom(format!("state {}: unknown action {name:?}", row.state))
                })?;
                if action == Action::Switch(row.state.controller) {
                    return Err(D::Error::custom(format!(
                        "state {}: {name} switches to the active controller",
                        row.state
                    )));
                }
                if !entry.value.is_finite() || entry.visits == 0 {
                    return Err(D::Error::custom(format!(
                        "state {}: {name} needs a finite value and visits ≥ 1",
                        row.state
                    )));
                }
                r.values[slot(action)] = entry.value;
                r.visits[slot(action)] = entry.visits;
            }
            table.rows.insert(row.state, r);
        }
        Ok(table)
    }
}

/// The Boltzmann temperature schedule T(n) = T_min + (T_0 − T_min)·2^(−n / h).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Temperature {
    /// T_0, at the first trial (default 0.4).
    pub initial: f64,
    /// T_min, approached as trials accumulate (default 0.01).
    pub floor: f64,
    /// h, the trials over which T − T_min halves (default 400).
    pub half_life_trials: f64,
}

impl Default for Temperature {
    fn default() -> Self {
        Temperature {
            initial: 0.4,
            floor: 0.01,
            half_life_trials: 400.0,
        }
    }
}

impl Temperature {
    /// T after `trials` learning trials.
    pub fn at(&self, trials: u64) -> f64 {
        self.floor + (self.initial - self.floor) * (-(trials as f64) / self.half_life_trials).exp2()
    }
}

/// The settings of Q-learning (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct QSettings {
    /// γ, the discount per decision (default 0.9).
    pub gamma: f64,
    /// ω of the learning rate α = n^(−ω) (default 0.6).
    pub learning_rate_exponent: f64,
    /// The exploration schedule.
    pub temperature: Temperature,
    /// Q of untried actions in backups and in exploration (default 0).
    pub q_init: f64,
}

impl Default for QSettings {
    fn default() -> Self {
        QSettings {
            gamma: 0.9,
            learning_rate_exponent: 0.6,
            temperature: Temperature::default(),
            q_init: 0.0,
        }
    }
}

impl QSettings {
    /// The settings with another discount.
    pub fn with_gamma(mut self, gamma: f64) -> Self {
        self.gamma = gamma;
        self
    }

    /// The settings with another temperature schedule.
    pub fn with_temperature(mut self, temperature: Temperature) -> Self {
        self.temperature = temperature;
        self
    }
}

/// The settings of learning: the estimator's and Q-learning's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct LearnSettings {
    /// The state estimator.
    pub estimator: EstimatorSettings,
    /// Q-learning.
    pub q: QSettings,
}

/// Where a transition came from (docs/design.md §5 Provenance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Read back from a recording's logged choices (§2a).
    Log,
    /// Simulated by re-probing a recording for an action the log lacks.
    Reprobe,
    /// Experienced live through an [`Environment`] (online learning).
    Online,
}

impl Source {
    /// "log", "reprobe" or "online".
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Log => "log",
            Source::Reprobe => "reprobe",
            Source::Online => "online",
        }
    }
}

/// One step of experience between two decision points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The state where the action was taken.
    pub state: State,
    /// The action, legal at that decision point.
    pub action: Action,
    /// The reward: the trial's score when the trial ended before another decision, else 0.
    pub reward: f64,
    /// The next decision point, `None` when the trial ended first.
    pub next_state: Option<Decision>,
    /// Where it came from.
    pub source: Source,
}

/// Cuts one trial into [`Transition`]s as its decisions come: the bookkeeping shared by the
/// online learner and by offline readers of logged or re-probed trials.
#[derive(Debug, Clone, Default)]
pub struct TransitionBuilder {
    pending: Option<(State, Action)>,
}

impl TransitionBuilder {
    /// A builder at the start of a trial.
    pub fn new() -> TransitionBuilder {
        TransitionBuilder::default()
    }

    /// Records that `action` was taken at `decision`; returns the transition that ends here (the
    /// previous decision's), if any.
    pub fn decide(
        &mut self,
        decision: &Decision,
        action: Action,
        source: Source,
    ) -> Option<Transition> {
        let previous = self.pending.replace((decision.state.clone(), action));
        previous.map(|(state, action)| Transition {
            state,
            action,
            reward: 0.0,
            next_state: Some(decision.clone()),
            source,
        })
    }

    /// The trial ended with `score`; returns the last decision's transition, if there was a
    /// decision and the score is finite.
    pub fn end(&mut self, score: f64, source: Source) -> Option<Transition> {
        let (state, action) = self.pending.take()?;
        score.is_finite().then_some(Transition {
            state,
            action,
            reward: score,
            next_state: None,
            source,
        })
    }
}

/// The transitions of a trial as it ran (or as a log records it), its decision points found by
/// the estimator and its actions read from `record.steps[k].action`; see
/// [`transitions_from_steps`].
pub fn transitions_from_record(
    record: &TrialRecord,
    estimator: &Estimator,
    source: Source,
) -> Vec<Transition> {
    transitions_from_steps(
        record.steps.iter().map(|s| (s.observation, s.action)),
        record.outcome.score,
        estimator,
        source,
        0,
    )
}

/// The transitions of a re-probed trial (the logged steps up to `at_probe`, simulated ones
/// after, as [`grasp::trial::Reprober::reprobe`] returns it) from the decision at `at_probe` on,
/// marked [`Source::Reprobe`]: the counterfactual experience the log lacks.
pub fn transitions_from_reprobe(
    record: &TrialRecord,
    at_probe: u32,
    estimator: &Estimator,
) -> Vec<Transition> {
    transitions_from_steps(
        record.steps.iter().map(|s| (s.observation, s.action)),
        record.outcome.score,
        estimator,
        Source::Reprobe,
        at_probe,
    )
}

/// The transitions of one trial given as its probes' (observation, action) pairs in probe order
/// (`None` after the last probe) and its final score — from a [`TrialRecord`] or from a
/// dataset's tables. Transitions whose state was decided before probe `from_probe` are left out
/// (the estimator still follows those probes).
///
/// Reading a behaviour policy's choices:
/// - a logged action at a decision point that is legal there is a decision;
/// - a logged switch at a probe that is no decision point (`explore` switches anywhere) is taken
///   as a decision of kind [`DecisionKind::PatternChanged`] with the probe's q (empty when
///   undefined): the experience is kept, and a run-time policy meets such a state only where q
///   changed too;
/// - a logged action illegal at its decision point (Keep at a converged probe) ends the chain:
///   the previous decision's transition leads to this decision point, and nothing is learned
///   from the illegal action or until the next decision.
pub fn transitions_from_steps<I>(
    steps: I,
    score: f64,
    estimator: &Estimator,
    source: Source,
    from_probe: u32,
) -> Vec<Transition>
where
    I: IntoIterator<Item = (Observation, Option<Action>)>,
{
    let mut tracker = DecisionTracker::new();
    let mut builder = TransitionBuilder::new();
    let mut pending_probe = 0;
    let mut out = Vec::new();
    let emit = |t: Option<Transition>, decided_at: u32, out: &mut Vec<Transition>| {
        if decided_at >= from_probe {
            out.extend(t);
        }
    };
    for (obs, action) in steps {
        let decision = tracker.observe(estimator, &obs);
        let Some(action) = action else { continue };
        let decision = match decision {
            Some(d) => Some(d),
            None if matches!(action, Action::Switch(c) if c != obs.contact_set) => Some(Decision {
                state: State {
                    controller: obs.contact_set,
                    pattern: estimator
                        .pattern(obs.contact_set, obs.epsilon, obs.epsilon_dot)
                        .unwrap_or_default(),
                },
                kind: DecisionKind::PatternChanged,
            }),
            None => None,
        };
        if let Some(d) = decision {
            let legal = d.is_legal(action);
            let t = builder.decide(&d, action, source);
            emit(t, pending_probe, &mut out);
            pending_probe = obs.probe_index;
            if !legal {
                builder = TransitionBuilder::new();
            }
        }
        if matches!(action, Action::Switch(_)) {
            tracker.switched();
        }
    }
    emit(builder.end(score, source), pending_probe, &mut out);
    out
}

/// Mixes two seeds into one (splitmix64 of their combination).
pub(crate) fn mix_seed(a: u64, b: u64) -> u64 {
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

/// How the batch learner sweeps its transitions.
///
/// Each sweep replaces every tried Q(s, a) at once by the mean over the transitions from (s, a)
/// of r + γ·max_{a′} Q(s′, a′), the max over the actions legal at s′ and tried in the data
/// (untried ones count as [`QSettings::q_init`]); Q starts at `q_init`. This is value iteration on
/// the empirical transition model, so it converges geometrically (by γ per sweep) to the fixed
/// point regardless of the order of the transitions; it stops after [`BatchSettings::max_sweeps`]
/// sweeps (default 200: 0.9²⁰⁰ ≈ 7e-10) or when no value moved by more than
/// [`BatchSettings::tolerance`] (default 1e-9). The stored visit count is the number of
/// transitions from (s, a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BatchSettings {
    /// The most sweeps (default 200).
    pub max_sweeps: usize,
    /// Stop when a sweep moves no value by more than this (default 1e-9).
    pub tolerance: f64,
}

impl Default for BatchSettings {
    fn default() -> Self {
        BatchSettings {
            max_sweeps: 200,
            tolerance: 1e-9,
        }
    }
}

/// What batch learning used and did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchReport {
    /// Transitions used, by source ("log", "reprobe", "online").
    pub transitions: BTreeMap<Source, usize>,
    /// Sweeps made.
    pub sweeps: usize,
    /// The largest change in the last sweep.
    pub last_change: f64,
}

/// Learns a Q-table from `transitions` by sweeps of sample-average backups ([`BatchSettings`]).
/// Every transition given is used: reading them right (legal actions, finite rewards) is the
/// caller's business, as [`transitions_from_record`] does it.
pub fn learn_batch(
    transitions: &[Transition],
    q: &QSettings,
    batch: &BatchSettings,
) -> (QTable, BatchReport) {
    let mut by_source = BTreeMap::new();
    for t in transitions {
        *by_source.entry(t.source).or_insert(0) += 1;
    }
    // Group the transitions by (state, action slot).
    let mut groups: HashMap<(State, usize), Vec<usize>> = HashMap::new();
    for (i, t) in transitions.iter().enumerate() {
        groups
            .entry((t.state.clone(), slot(t.action)))
            .or_default()
            .push(i);
    }
    let mut keys: Vec<(State, usize)> = groups.keys().cloned().collect();
    keys.sort();
    let mut table = QTable::new();
    for (state, i) in &keys {
        let n = groups[&(state.clone(), *i)].len() as u32;
        table.set(state, action_of_slot(*i), q.q_init, n);
    }
    let mut sweeps = 0;
    let mut last_change = 0.0;
    while sweeps < batch.max_sweeps {
        let mut next = table.clone();
        let mut change: f64 = 0.0;
        for key in &keys {
            let members = &groups[key];
            let total: f64 = members
                .iter()
                .map(|&j| {
                    let t = &transitions[j];
                    t.reward
                        + t.next_state
                            .as_ref()
                            .map_or(0.0, |d| q.gamma * table.max_value(d, q.q_init))
                })
                .sum();
            let value = total / members.len() as f64;
            let old = table.value_or(&key.0, action_of_slot(key.1), q.q_init);
            change = change.max((value - old).abs());
            next.set(&key.0, action_of_slot(key.1), value, members.len() as u32);
        }
        table = next;
        sweeps += 1;
        last_change = change;
        if change <= batch.tolerance {
            break;
        }
    }
    (
        table,
        BatchReport {
            transitions: by_source,
            sweeps,
            last_change,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(s: &str) -> State {
        s.parse().unwrap()
    }

    fn decision(s: &str, kind: DecisionKind) -> Decision {
        Decision { state: st(s), kind }
    }

    #[test]
    fn action_slots_and_names_round_trip() {
        for i in 0..ACTION_SLOTS {
            let a = action_of_slot(i);
            assert_eq!(slot(a), i);
            assert_eq!(a.to_string().parse::<Action>(), Ok(a));
        }
        assert!("switch:T3".parse::<Action>().is_err());
        assert!("Keep".parse::<Action>().is_err());
    }

    #[test]
    fn greedy_breaks_ties_in_the_documented_order() {
        let mut table = QTable::new();
        let s = st("T12:1");
        for a in [
            Action::Keep,
            Action::Switch(ContactSet::F12),
            Action::Switch(ContactSet::T2),
            Action::Switch(ContactSet::T1),
        ] {
            table.set(&s, a, 0.5, 1);
        }
        let d = decision("T12:1", DecisionKind::PatternChanged);
        assert_eq!(table.greedy(&d), Some(Action::Switch(ContactSet::T1)));
        table.set(&s, Action::Switch(ContactSet::T1), 0.4, 1);
        assert_eq!(table.greedy(&d), Some(Action::Switch(ContactSet::T2)));
        table.set(&s, Action::Switch(ContactSet::T2), 0.4, 1);
        table.set(&s, Action::Switch(ContactSet::F12), 0.4, 1);
        assert_eq!(table.greedy(&d), Some(Action::Keep));
        // Keep is not legal at convergence, and Terminate was never tried: unknown there.
        let c = decision("T12:1", DecisionKind::Converged);
        assert_eq!(table.greedy(&c), Some(Action::Switch(ContactSet::T1)));
        table.set(&s, Action::Terminate, 0.4, 1);
        assert_eq!(table.greedy(&c), Some(Action::Switch(ContactSet::T1)));
        table.set(&s, Action::Switch(ContactSet::T1), 0.3, 1);
        table.set(&s, Action::Switch(ContactSet::T2), 0.3, 1);
        table.set(&s, Action::Switch(ContactSet::F12), 0.3, 1);
        assert_eq!(table.greedy(&c), Some(Action::Terminate));
        assert_eq!(
            table.greedy(&decision("T12:2", DecisionKind::Converged)),
            None
        );
        let mut only_terminate = QTable::new();
        only_terminate.set(&st("T1:"), Action::Terminate, 0.9, 3);
        assert_eq!(
            only_terminate.greedy(&decision("T1:", DecisionKind::PatternChanged)),
            None,
            "a row with no legal tried action is unknown"
        );
    }

    #[test]
    fn update_uses_the_polynomial_rate() {
        let mut table = QTable::new();
        let s = st("T1:0");
        assert_eq!(table.update(&s, Action::Keep, 1.0, 0.6), 1.0);
        let v = table.update(&s, Action::Keep, 0.0, 0.6);
        assert!((v - (1.0 - 2f64.powf(-0.6))).abs() < 1e-12);
        assert_eq!(table.row(&s).unwrap().visits[slot(Action::Keep)], 2);
    }

    #[test]
    fn q_table_json_round_trips_and_rejects_bad_rows() {
        let mut table = QTable::new();
        table.set(&st("T12:1,4"), Action::Keep, 0.25, 3);
        table.set(&st("T12:1,4"), Action::Switch(ContactSet::T1), 0.75, 1);
        table.set(&st("12:"), Action::Terminate, 0.5, 2);
        let json = serde_json::to_string(&table).unwrap();
        assert!(json.contains("\"switch:T1\""), "{json}");
        let back: QTable = serde_json::from_str(&json).unwrap();
        assert_eq!(back, table);
        for bad in [
            r#"[{"state":"T1:","actions":{"switch:T1":{"value":0.1,"visits":1}}}]"#,
            r#"[{"state":"T1:","actions":{"jump":{"value":0.1,"visits":1}}}]"#,
            r#"[{"state":"T1:","actions":{"keep":{"value":0.1,"visits":0}}}]"#,
            r#"[{"state":"T1:","actions":{}},{"state":"T1:","actions":{}}]"#,
            r#"[{"state":"X:","actions":{}}]"#,
        ] {
            assert!(serde_json::from_str::<QTable>(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn temperature_decays_to_its_floor() {
        let t = Temperature::default();
        assert!((t.at(0) - 0.4).abs() < 1e-12);
        assert!((t.at(400) - (0.01 + 0.195)).abs() < 1e-12);
        assert!((t.at(100_000) - 0.01).abs() < 1e-9);
    }

    #[test]
    fn the_batch_learner_solves_a_small_mdp_exactly() {
        // From s0 (a q change under T12): keep leads to s1 (convergence), where terminate scores
        // 0.4 and switching to T1 leads on to convergence in s2 and then 1.0. Switching to T1 at
        // s0 scores 0.2 right away (the trial ran out).
        let s0 = decision("T12:0", DecisionKind::PatternChanged);
        let s1 = decision("T12:1", DecisionKind::Converged);
        let s2 = decision("T1:2", DecisionKind::Converged);
        let t = |d: &Decision, action, reward, next: Option<&Decision>, source| Transition {
            state: d.state.clone(),
            action,
            reward,
            next_state: next.cloned(),
            source,
        };
        let transitions = vec![
            t(&s0, Action::Keep, 0.0, Some(&s1), Source::Log),
            t(&s1, Action::Terminate, 0.4, None, Source::Log),
            t(
                &s1,
                Action::Switch(ContactSet::T1),
                0.0,
                Some(&s2),
                Source::Reprobe,
            ),
            t(&s2, Action::Terminate, 1.0, None, Source::Reprobe),
            t(&s2, Action::Terminate, 0.8, None, Source::Reprobe),
            t(
                &s0,
                Action::Switch(ContactSet::T1),
                0.2,
                None,
                Source::Reprobe,
            ),
        ];
        let (table, report) = learn_batch(
            &transitions,
            &QSettings::default(),
            &BatchSettings::default(),
        );
        assert_eq!(report.transitions[&Source::Log], 2);
        assert_eq!(report.transitions[&Source::Reprobe], 4);
        assert!(report.sweeps < 10, "{report:?}");
        let v = |d: &Decision, a| table.value_or(&d.state, a, f64::NAN);
        assert!((v(&s2, Action::Terminate) - 0.9).abs() < 1e-12);
        assert!((v(&s1, Action::Switch(ContactSet::T1)) - 0.81).abs() < 1e-12);
        assert!((v(&s0, Action::Keep) - 0.729).abs() < 1e-12);
        assert_eq!(table.greedy(&s0), Some(Action::Keep));
        assert_eq!(table.greedy(&s1), Some(Action::Switch(ContactSet::T1)));
        assert_eq!(
            table.row(&s2.state).unwrap().visits[slot(Action::Terminate)],
            2
        );
    }

    #[test]
    fn logged_choices_are_read_back_into_transitions() {
        use crate::model::ModelSet;
        use crate::state::EstimatorSettings;
        let estimator = Estimator::new(&ModelSet::empty(), EstimatorSettings::default());
        let (t1, t2, t12) = (ContactSet::T1, ContactSet::T2, ContactSet::T12);
        let step = |probe, c, converged, action| {
            let d = if converged { 0.001 } else { -0.2 };
            let observation = Observation {
                probe_index: probe,
                contact_set: c,
                epsilon: 0.5,
                epsilon_dot: d,
                converged,
            };
            (observation, action)
        };
        let steps = vec![
            step(0, t1, false, Some(Action::Keep)),
            // explore switches where no decision is asked: a decision all the same.
            step(1, t1, false, Some(Action::Switch(t2))),
            step(2, t2, false, Some(Action::Keep)),
            // Keep at convergence is illegal: the chain ends here.
            step(3, t2, true, Some(Action::Keep)),
            step(4, t2, true, Some(Action::Switch(t12))),
            step(5, t12, false, Some(Action::Keep)),
            step(6, t12, true, Some(Action::Terminate)),
        ];
        let all = transitions_from_steps(steps.clone(), 0.8, &estimator, Source::Log, 0);
        let summary: Vec<(String, Action, f64, Option<String>)> = all
            .iter()
            .map(|t| {
                let next = t
                    .next_state
                    .as_ref()
                    .map(|d| format!("{} {:?}", d.state, d.kind));
                (t.state.to_string(), t.action, t.reward, next)
            })
            .collect();
        assert_eq!(
            summary,
            vec![
                (
                    "T1:".into(),
                    Action::Switch(t2),
                    0.0,
                    Some("T2: Converged".into())
                ),
                (
                    "T2:".into(),
                    Action::Switch(t12),
                    0.0,
                    Some("T12: Converged".into())
                ),
                ("T12:".into(), Action::Terminate, 0.8, None),
            ]
        );
        assert!(all.iter().all(|t| t.source == Source::Log));
        // From probe 4 on (a re-probe from there): the first transition is the log's, not ours.
        let later = transitions_from_steps(steps.clone(), 0.8, &estimator, Source::Reprobe, 4);
        assert_eq!(later.len(), 2);
        assert_eq!(later[0].state.to_string(), "T2:");
        // No score, no terminal transition.
        let unscored = transitions_from_steps(steps, f64::NAN, &estimator, Source::Log, 0);
        assert_eq!(unscored.len(), 2);
    }

    #[test]
    fn the_transition_builder_chains_decisions_and_ends_with_the_score() {
        let mut b = TransitionBuilder::new();
        let d0 = decision("T1:0", DecisionKind::PatternChanged);
        let d1 = decision("T1:1", DecisionKind::Converged);
        assert!(b.decide(&d0, Action::Keep, Source::Online).is_none());
        let t = b.decide(&d1, Action::Terminate, Source::Online).unwrap();
        assert_eq!(
            (t.state.clone(), t.action, t.reward),
            (d0.state.clone(), Action::Keep, 0.0)
        );
        assert_eq!(t.next_state, Some(d1.clone()));
        let t = b.end(0.7, Source::Online).unwrap();
        assert_eq!(
            (t.state, t.action, t.reward, t.next_state),
            (d1.state, Action::Terminate, 0.7, None)
        );
        assert!(b.end(0.7, Source::Online).is_none());
        b.decide(&d0, Action::Keep, Source::Online);
        assert!(
            b.end(f64::NAN, Source::Online).is_none(),
            "no score, no reward"
        );
    }
}

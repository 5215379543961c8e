//! Experience as transitions between decision points: a [`Transition`] carries its [`Source`]
//! (log, re-probe, online); [`TransitionBuilder`] cuts a trial into them as its decisions come,
//! and [`transitions_from_steps`] reads them from a trial's (observation, action) pairs — a
//! trial record, a dataset's logged steps or a re-probed continuation.

use grasp::trial::{Action, Observation, TrialRecord};
use serde::{Deserialize, Serialize};

use crate::state::{Decision, DecisionKind, DecisionTracker, Estimator, State};

/// Where a transition came from (docs/design.md §5 Provenance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Read back from a recording's logged choices (§2a).
    Log,
    /// Simulated by re-probing a recording for an action the log lacks.
    Reprobe,
    /// Experienced live through an [`Environment`](grasp::trial::Environment) (online learning).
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

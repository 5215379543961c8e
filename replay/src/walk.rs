//! The walk of DESIGN.md §6: follow a recorded trial while the policy agrees with the log, and
//! re-probe from the first disagreement.
//!
//! A *decision* is the choice of the first controller or one [`Policy::act`] call. The log's
//! decisions are its first controller and its choice after every recorded probe but the 50th
//! (§2a: Switch(X) when an ACTIVATED(X) names the next probe, Terminate when the trial ended
//! "terminated" after this probe, else Keep).
//!
//! - **First controller.** It agrees when the policy draws it at random
//!   ([`ReplayPolicy::random_first`]) or names the logged one. Otherwise the trial is re-probed
//!   from probe 0 under the policy's controller: probe 0 is the measurement of the initial
//!   contacts, taken before any controller has moved a finger and with every finger measured
//!   (§2a), so it is what the policy's own first controller would have seen; the re-prober is
//!   handed the log cut to that probe with the policy's controller activated at it, and the
//!   policy's action after it.
//! - **Observations** are the log's (§3): ε of the active controller's enlisted fingers from the
//!   recorded contacts with the policy's ℓ, ε̇ = εₖ − εₖ₋₁ within a segment (NaN at its first
//!   probe and after an undefined ε), `converged` from the CONVERGED events — exactly what
//!   [`sim::Simulator::logged_steps`] rebuilds, so a policy brought up to date by the re-prober
//!   sees what it saw here.
//! - **Comparison.** A `Terminate` at a probe the log did not mark converged is illegal and taken
//!   as `Keep`, as in a live trial, before it is compared.
//! - **Re-probing** is [`grasp::trial::Reprober::reprobe`] on the recording's simulator with a
//!   fresh clone of the policy; its outcome is the policy's. When the recording has no world, or
//!   the re-prober refuses (unknown object, an object it cannot rebuild), the trial is not
//!   evaluable from the disagreement on: that decision and every decision the log has after it.
//! - **The log running out.** Following the log to a probe it does not have (a gap in
//!   probe_index), or to its last probe when the trial did not end "terminated" there (aborted,
//!   cut short, no ENDED), leaves the policy's choice with nothing to compare: not evaluable from
//!   there. A trial that agrees to its end takes the logged score; without one (NaN) it is not
//!   evaluable.
//! - **Seeds.** The policy's [`TrialContext`] is the recording's simulator's
//!   ([`sim::Simulator::trial_context`]: the seed in the metadata record and the trial id), the
//!   one `simulate` handed it, so a policy replayed against its own recordings draws what it
//!   drew then. Without a world the seed is derived from the replay's seed and the trial id.

use grasp::contact::ContactSet;
use grasp::epsilon::epsilon_of;
use grasp::math::Real;
use grasp::policies::{Always, Explore, Native};
use grasp::trial::{
    Action, EndReason, LoggedTrial, MAX_PROBES, Observation, Policy, Reprober, TrialContext,
};
use learn::policy::{FirstController, LearnedPolicy};
use sim::Simulator;
use sim::simulator::{Stream, stream_seed};

/// A policy replay can walk: cloned fresh for every trial (and again for a re-probe).
pub trait ReplayPolicy: Policy + Clone + Send + Sync {
    /// Whether the first controller is drawn at random: then whatever the log's first
    /// controller was, the policy could have drawn it, and it agrees.
    fn random_first(&self) -> bool;
    /// Fallbacks (states a Q-table lacks) counted since the policy was cloned from its template.
    fn fallbacks(&self) -> u64 {
        0
    }
}

impl ReplayPolicy for LearnedPolicy {
    fn random_first(&self) -> bool {
        self.first_controller() == FirstController::Random
    }
    fn fallbacks(&self) -> u64 {
        LearnedPolicy::fallbacks(self).total()
    }
}

impl ReplayPolicy for Native {
    fn random_first(&self) -> bool {
        true
    }
}

impl ReplayPolicy for Explore {
    fn random_first(&self) -> bool {
        true
    }
}

impl ReplayPolicy for Always {
    fn random_first(&self) -> bool {
        false
    }
}

/// A choice, the log's or the policy's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// The first controller.
    First(ContactSet),
    /// An action after a probe.
    Act(Action),
}

impl std::fmt::Display for Choice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Choice::First(c) => write!(f, "{c}"),
            Choice::Act(Action::Keep) => f.write_str("keep"),
            Choice::Act(Action::Terminate) => f.write_str("terminate"),
            Choice::Act(Action::Switch(c)) => write!(f, "switch {c}"),
        }
    }
}

/// Where the walk stopped following the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Disagreement {
    /// `None`: the first controller; `Some(k)`: the action after probe k.
    pub after_probe: Option<u32>,
    /// The log's choice.
    pub logged: Choice,
    /// The policy's.
    pub policy: Choice,
}

/// Where a trial's prediction came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Source {
    /// The policy agreed with the log to the end: the logged outcome is the policy's.
    Log,
    /// The policy disagreed and the trial was continued in simulation.
    Reprobe,
    /// It could not be evaluated (see [`TrialResult::reason`]).
    NotEvaluable,
}

impl Source {
    /// "log", "reprobe" or "not_evaluable".
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Log => "log",
            Source::Reprobe => "reprobe",
            Source::NotEvaluable => "not_evaluable",
        }
    }
}

/// Decisions of one trial, by how they were made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecisionCounts {
    /// Before the first disagreement (the policy chose what the log did).
    pub agreed: u64,
    /// In the re-probed continuation, the first disagreement included.
    pub reprobed: u64,
    /// The log's decisions from where it could not be followed or re-probed on.
    pub not_evaluable: u64,
}

impl DecisionCounts {
    /// All three.
    pub fn total(&self) -> u64 {
        self.agreed + self.reprobed + self.not_evaluable
    }
}

/// How the policy's trial came out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyOutcome {
    /// The score of its final grasp (NaN when it could not be computed).
    pub score: Real,
    /// How it ended.
    pub end_reason: EndReason,
    /// Probes it made.
    pub n_probes: u32,
}

/// One trial replayed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// The recording's session name.
    pub session: String,
    /// The trial id.
    pub trial_id: u32,
    /// The object's label ("" when unknown).
    pub label: String,
    /// The logged score (NaN when unknown).
    pub logged_score: Real,
    /// The logged end reason (`None` without ENDED).
    pub logged_end_reason: Option<String>,
    /// The policy's outcome; `None` when not evaluable.
    pub policy: Option<PolicyOutcome>,
    /// Where the policy's outcome came from.
    pub source: Source,
    /// The first disagreement, if any.
    pub disagreement: Option<Disagreement>,
    /// The trial's decisions.
    pub decisions: DecisionCounts,
    /// Fallbacks of the policy in this trial.
    pub fallbacks: u64,
    /// Why the trial is not evaluable.
    pub reason: Option<String>,
}

impl TrialResult {
    /// The policy's score when the trial is evaluable (a finite score).
    pub fn policy_score(&self) -> Option<Real> {
        self.policy.map(|p| p.score).filter(|s| s.is_finite())
    }
}

/// What the walk needs of one recording: its simulator (the world of the metadata record with
/// the policy's controllers), or why there is none.
#[derive(Debug, Clone)]
pub struct RecordingContext {
    /// The session name.
    pub session: String,
    /// The re-prober.
    pub simulator: Result<Simulator, String>,
    /// ℓ of the observations (the policy's).
    pub ell: Real,
    /// Seeds the policy's trial context when there is no simulator.
    pub seed: u64,
}

impl RecordingContext {
    fn trial_context(&self, trial_id: u32) -> TrialContext {
        match &self.simulator {
            Ok(sim) => sim.trial_context(trial_id),
            Err(_) => TrialContext {
                trial_id,
                seed: stream_seed(self.seed, trial_id, Stream::Policy),
            },
        }
    }
}

/// The active controller at each probe of the log (the latest ACTIVATED at or before it).
fn active_sets(log: &LoggedTrial) -> Vec<Option<ContactSet>> {
    let mut set = None;
    (0..log.probes.len() as u32)
        .map(|k| {
            if let Some(&(_, s)) = log.activations.iter().rev().find(|(p, _)| *p == k) {
                set = Some(s);
            }
            set
        })
        .collect()
}

/// The observations of the log's probes (module docs), as far as a controller is active.
pub fn observations(log: &LoggedTrial, ell: Real) -> Vec<Observation> {
    let sets = active_sets(log);
    let mut out = Vec::with_capacity(log.probes.len());
    let mut previous: Option<Real> = None;
    for (k, contacts) in log.probes.iter().enumerate() {
        let k = k as u32;
        let Some(set) = sets[k as usize] else {
            break;
        };
        if log.activations.iter().any(|(p, _)| *p == k) {
            previous = None;
        }
        let epsilon = epsilon_of(contacts, set, ell);
        let epsilon_dot = match previous {
            Some(p) if epsilon.is_finite() => epsilon - p,
            _ => Real::NAN,
        };
        previous = epsilon.is_finite().then_some(epsilon);
        out.push(Observation {
            probe_index: k,
            contact_set: set,
            epsilon,
            epsilon_dot,
            converged: log.convergences.contains(&k),
        });
    }
    out
}

/// The log's choice after probe `k`, or why there is none to compare with.
fn logged_choice(trial: &crate::input::RecordedTrial, k: u32) -> Result<Action, String> {
    let log = &trial.log;
    if let Some(&(_, s)) = log.activations.iter().rev().find(|(p, _)| *p == k + 1) {
        return Ok(Action::Switch(s));
    }
    if (k as usize + 1) < log.probes.len() {
        return Ok(Action::Keep);
    }
    if trial.n_recorded > k + 1 {
        return Err(format!("probe {} is missing from the log", k + 1));
    }
    match trial.end_reason.as_deref() {
        Some("terminated") => Ok(Action::Terminate),
        Some(other) => Err(format!(
            "the log ends after probe {k} ({other}) without a choice to compare with"
        )),
        None => Err(format!(
            "the log ends after probe {k} without an ENDED event"
        )),
    }
}

/// A Terminate at a probe that did not converge is taken as Keep (a live trial does the same).
fn legal(action: Action, observation: &Observation) -> Action {
    match action {
        Action::Terminate if !observation.converged => Action::Keep,
        a => a,
    }
}

/// Replays one trial under a fresh clone of `template`.
pub fn walk<P: ReplayPolicy>(
    template: &P,
    trial: &crate::input::RecordedTrial,
    cx: &RecordingContext,
) -> TrialResult {
    let log = &trial.log;
    // The log's decisions: the first controller and one after every recorded probe but the 50th.
    let log_decisions = 1 + u64::from(trial.n_recorded.min(MAX_PROBES - 1));
    let mut result = TrialResult {
        session: cx.session.clone(),
        trial_id: trial.trial_id,
        label: trial.label.clone(),
        logged_score: trial.score,
        logged_end_reason: trial.end_reason.clone(),
        policy: None,
        source: Source::NotEvaluable,
        disagreement: None,
        decisions: DecisionCounts::default(),
        fallbacks: 0,
        reason: None,
    };
    let not_evaluable =
        |result, agreed, reason| not_evaluable_from(result, agreed, log_decisions, reason);

    let mut policy = template.clone();
    let context = cx.trial_context(trial.trial_id);
    let first = policy.begin_trial(&context);
    let Some(&(0, logged_first)) = log.activations.first() else {
        return not_evaluable(
            result,
            0,
            "no controller is ACTIVATED at probe 0".to_owned(),
        );
    };
    if log.probes.is_empty() {
        return not_evaluable(result, 0, "the log has no probe 0".to_owned());
    }

    // The first controller.
    if !policy.random_first() && first != logged_first {
        let contacts = &log.probes[0];
        let observation = Observation {
            probe_index: 0,
            contact_set: first,
            epsilon: epsilon_of(contacts, first, cx.ell),
            epsilon_dot: Real::NAN,
            converged: false,
        };
        let action = legal(policy.act(&observation), &observation);
        let cut = LoggedTrial {
            trial_id: log.trial_id,
            object: log.object.clone(),
            probes: vec![contacts.clone()],
            activations: vec![(0, first)],
            convergences: Vec::new(),
        };
        result.disagreement = Some(Disagreement {
            after_probe: None,
            logged: Choice::First(logged_first),
            policy: Choice::First(first),
        });
        return reprobe(template, result, &cut, 0, action, cx, 0, log_decisions, 0);
    }

    // Follow the log.
    let observations = observations(log, cx.ell);
    let mut agreed = 1;
    for k in 0..MAX_PROBES {
        let Some(observation) = observations.get(k as usize) else {
            let reason = if (k as usize) < log.probes.len() {
                format!("no controller is active at probe {k}")
            } else {
                format!("probe {k} is missing from the log")
            };
            return not_evaluable(result, agreed, reason);
        };
        if k + 1 == MAX_PROBES {
            break;
        }
        let action = legal(policy.act(observation), observation);
        let logged = match logged_choice(trial, k) {
            Ok(a) => a,
            Err(reason) => {
                result.fallbacks = policy.fallbacks();
                return not_evaluable(result, agreed, reason);
            }
        };
        if action != logged {
            result.disagreement = Some(Disagreement {
                after_probe: Some(k),
                logged: Choice::Act(logged),
                policy: Choice::Act(action),
            });
            result.fallbacks = policy.fallbacks();
            return reprobe(
                template,
                result,
                log,
                k,
                action,
                cx,
                agreed,
                log_decisions,
                k as usize + 1,
            );
        }
        agreed += 1;
        if action == Action::Terminate {
            break;
        }
    }
    result.fallbacks = policy.fallbacks();
    result.decisions.agreed = agreed;
    if !trial.score.is_finite() {
        result.reason = Some("the log agrees to its end but has no score".to_owned());
        return result;
    }
    let end_reason = trial
        .end_reason
        .as_deref()
        .and_then(EndReason::parse)
        .unwrap_or(EndReason::Terminated);
    result.policy = Some(PolicyOutcome {
        score: trial.score,
        end_reason,
        n_probes: trial.n_recorded,
    });
    result.source = Source::Log;
    result
}

/// `result` counted not evaluable after its first `agreed` decisions, of the log's
/// `log_decisions`, for `reason`.
fn not_evaluable_from(
    mut result: TrialResult,
    agreed: u64,
    log_decisions: u64,
    reason: String,
) -> TrialResult {
    result.decisions = DecisionCounts {
        agreed,
        reprobed: 0,
        not_evaluable: log_decisions - agreed,
    };
    result.reason = Some(reason);
    result
}

/// Continues `log` from `at_probe` with `action` in the recording's simulator.
#[allow(clippy::too_many_arguments)]
fn reprobe<P: ReplayPolicy>(
    template: &P,
    mut result: TrialResult,
    log: &LoggedTrial,
    at_probe: u32,
    action: Action,
    cx: &RecordingContext,
    agreed: u64,
    log_decisions: u64,
    continuation_from: usize,
) -> TrialResult {
    let fail = |result, reason| not_evaluable_from(result, agreed, log_decisions, reason);
    let sim = match &cx.simulator {
        Ok(sim) => sim,
        Err(why) => return fail(result, format!("cannot be re-probed: {why}")),
    };
    let mut policy = template.clone();
    match sim.reprobe(log, at_probe, action, &mut policy) {
        Err(e) => fail(result, format!("cannot be re-probed: {e}")),
        Ok(record) => {
            let continuation = record
                .steps
                .iter()
                .skip(continuation_from)
                .filter(|s| s.action.is_some())
                .count() as u64;
            result.decisions = DecisionCounts {
                agreed,
                reprobed: 1 + continuation,
                not_evaluable: 0,
            };
            result.fallbacks = policy.fallbacks();
            result.policy = Some(PolicyOutcome {
                score: record.outcome.score,
                end_reason: record.outcome.end_reason,
                n_probes: record.outcome.n_probes,
            });
            result.source = Source::Reprobe;
            if !record.outcome.score.is_finite() {
                result.reason = Some("the re-probed final grasp could not be scored".to_owned());
            }
            result
        }
    }
}

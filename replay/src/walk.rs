//! The walk of docs/design.md §6: follow a recorded trial while the policy agrees with the log, and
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
//! - **Observations and the log's choices** are the one readback of docs/design.md §2a
//!   ([`grasp::log`]): ε of the active controller's enlisted fingers from the recorded contacts
//!   with the policy's ℓ, ε̇ within a segment, `converged` from the CONVERGED events; the log's
//!   choice after probe k by [`grasp::log::Timeline::choice_after`] — exactly what the
//!   re-prober rebuilds ([`LoggedTrial::steps_to`]), so a policy brought up to date by it sees
//!   what it saw here, and what the tables hold for offline learning.
//! - **Comparison.** A `Terminate` at a probe the log did not mark converged is illegal and taken
//!   as `Keep`, as in a live trial ([`grasp::log::legal`]), before it is compared.
//! - **Re-probing** is [`grasp::trial::Reprober::reprobe`] on the recording's re-prober with a
//!   fresh clone of the policy; its outcome is the policy's. When the recording has no world, or
//!   the re-prober refuses (unknown object, an object it cannot rebuild), the trial is not
//!   evaluable from the disagreement on: that decision and every decision the log has after it.
//! - **The log running out.** Following the log to a probe it does not have (a gap in
//!   probe_index), or to its last probe when the trial did not end "terminated" there (aborted,
//!   cut short, no ENDED), leaves the policy's choice with nothing to compare: not evaluable from
//!   there. A trial that agrees to its end takes the logged score; without one (NaN) it is not
//!   evaluable.
//! - **Seeds.** The policy's [`TrialContext`] is the recording's re-prober's
//!   ([`Reprober::trial_context`]; the simulator's: the seed in the metadata record and the trial
//!   id), the one `simulate` handed it, so a policy replayed against its own recordings draws what it
//!   drew then. Without a world the seed is derived from the replay's seed and the trial id.

use std::collections::BTreeMap;

use grasp::contact::ContactSet;
use grasp::log::{LoggedTrial, NoChoice, legal};
use grasp::math::Real;
use grasp::policies::{Always, BehaviourPolicy, Explore, Native, UNIFORM_FIRST};
use grasp::stats::GOOD_SCORE;
use grasp::trial::{
    Action, EndReason, MAX_PROBES, Observation, Policy, ReprobeError, Reprober, Residuals,
    TrialContext,
};
use ingest::RecordedTrial;
use learn::policy::{FirstController, LearnedPolicy};
use sim::{Stream, stream_seed};

/// A policy replay can walk: cloned fresh for every trial (and again for a re-probe).
pub trait ReplayPolicy: Policy + Clone + Send + Sync {
    /// Whether the first controller is drawn at random: then whatever the log's first
    /// controller was, the policy could have drawn it, and it agrees.
    fn random_first(&self) -> bool;
    /// Fallbacks (states a Q-table lacks) counted since the policy was cloned from its template.
    fn fallbacks(&self) -> u64 {
        0
    }
    /// The probability that it begins with `logged` when it drew `drawn` (off-policy
    /// evaluation): ¼ when it draws at random, else 1 or 0.
    fn first_probability(&self, drawn: ContactSet, logged: ContactSet) -> Real {
        if self.random_first() {
            UNIFORM_FIRST
        } else {
            Real::from(u8::from(drawn == logged))
        }
    }
    /// The probability that it answers `logged` after `observation`, having just answered
    /// `chosen` there (its `act`, made legal): a policy whose answer is a function of what it
    /// has seen says 1 or 0.
    fn probability(&self, _observation: &Observation, chosen: Action, logged: Action) -> Real {
        Real::from(u8::from(chosen == logged))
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
    fn probability(&self, observation: &Observation, _chosen: Action, logged: Action) -> Real {
        Explore::probability(self, observation, logged)
    }
}

impl ReplayPolicy for Always {
    fn random_first(&self) -> bool {
        false
    }
}

impl ReplayPolicy for BehaviourPolicy {
    fn random_first(&self) -> bool {
        true
    }
    fn probability(&self, observation: &Observation, chosen: Action, logged: Action) -> Real {
        match self {
            BehaviourPolicy::Native(p) => p.probability(observation, chosen, logged),
            BehaviourPolicy::Explore(p) => Explore::probability(p, observation, logged),
        }
    }
}

/// The policy that made a recording, rebuilt: native or explore from the metadata record's
/// description, or the policy file it names by sha256 when replay is handed that file
/// (`--behaviour FILE`). Calibration runs it on from the log's own choices; off-policy
/// evaluation takes its action probabilities, running it along the log (a policy file's are
/// 1 for its own answer and ¼ for a random first controller).
#[derive(Debug, Clone)]
pub enum Behaviour {
    /// Native or explore.
    Builtin(BehaviourPolicy),
    /// A policy file.
    File(Box<LearnedPolicy>),
}

impl Policy for Behaviour {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        match self {
            Behaviour::Builtin(p) => p.begin_trial(context),
            Behaviour::File(p) => p.begin_trial(context),
        }
    }
    fn act(&mut self, observation: &Observation) -> Action {
        match self {
            Behaviour::Builtin(p) => p.act(observation),
            Behaviour::File(p) => p.act(observation),
        }
    }
    fn end_trial(&mut self, outcome: &grasp::trial::Outcome) {
        match self {
            Behaviour::Builtin(p) => p.end_trial(outcome),
            Behaviour::File(p) => p.end_trial(outcome),
        }
    }
}

impl ReplayPolicy for Behaviour {
    fn random_first(&self) -> bool {
        match self {
            Behaviour::Builtin(p) => p.random_first(),
            Behaviour::File(p) => p.random_first(),
        }
    }
    fn probability(&self, observation: &Observation, chosen: Action, logged: Action) -> Real {
        match self {
            Behaviour::Builtin(p) => p.probability(observation, chosen, logged),
            Behaviour::File(p) => p.probability(observation, chosen, logged),
        }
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
            Choice::Act(a) => write!(f, "{a}"),
        }
    }
}

/// Why a trial, or the rest of it, could not be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub enum NotEvaluable {
    /// No controller is ACTIVATED at probe 0: there is no first controller to compare with.
    NoFirstController,
    /// The log cannot be followed on: it has no choice to compare with after a probe.
    Log(NoChoice),
    /// The trial could not be re-probed from its first disagreement.
    Reprobe(ReprobeError),
    /// The policy agreed with the log to its end, but the log has no score.
    NoLoggedScore,
    /// The re-probed final grasp could not be scored.
    Unscored,
}

impl NotEvaluable {
    /// A name to count the reason by ("no_first_controller", "log_missing", "reprobe_no_world", …).
    pub fn name(&self) -> String {
        match self {
            NotEvaluable::NoFirstController => "no_first_controller".into(),
            NotEvaluable::Log(why) => match why {
                NoChoice::LastProbe => "log_last_probe",
                NoChoice::NotObserved { .. } => "log_no_controller",
                NoChoice::Missing { .. } => "log_missing",
                NoChoice::Idle { .. } => "log_idle",
                NoChoice::Ended { .. } => "log_ended",
            }
            .into(),
            NotEvaluable::Reprobe(e) => format!("reprobe_{}", e.name()),
            NotEvaluable::NoLoggedScore => "no_logged_score".into(),
            NotEvaluable::Unscored => "unscored".into(),
        }
    }
}

impl std::fmt::Display for NotEvaluable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotEvaluable::NoFirstController => f.write_str("no controller is ACTIVATED at probe 0"),
            NotEvaluable::Log(why) => write!(f, "{why}"),
            NotEvaluable::Reprobe(e) => write!(f, "cannot be re-probed: {e}"),
            NotEvaluable::NoLoggedScore => {
                f.write_str("the log agrees to its end but has no score")
            }
            NotEvaluable::Unscored => f.write_str("the re-probed final grasp could not be scored"),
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
    pub reason: Option<NotEvaluable>,
    /// Calibration (issue 13): at the first disagreement, the log's own choice re-probed and
    /// run on by the recording's behaviour policy — its score, to hold against the logged
    /// one — or why it could not be; `None` where the policy never disagreed.
    pub calibration: Option<Result<Real, String>>,
    /// The recorded contacts against the re-prober's measurement model (calibration without a
    /// policy), or why there is no re-prober.
    pub residuals: Result<Residuals, String>,
    /// The trial's terms of the importance-sampling and doubly-robust estimates, or why it
    /// has none (by name: `behaviour_unknown`, `log_…`, `reprobe_…`, …).
    pub off_policy: Result<OffPolicyTrial, String>,
}

/// One trial's terms of the off-policy estimates (walk.rs, `off_policy`): with W_t the product of
/// π(a_j | s_j) / b(a_j | s_j) over the log's decisions j ≤ t (W_{−1} = 1) and V̂(s_t) the
/// re-probed outcome of the policy from decision t,
/// DR = Σ_t (W_{t−1} − W_t) V̂(s_t) + W_T · r, summed while W_t > 0 (T: the log's last
/// decision, r: its score); IS weighs r by W_T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffPolicyTrial {
    /// W_T: the trial's importance weight (0 when the policy would not have taken the log's
    /// path).
    pub weight: Real,
    /// r: the logged score (NaN when the weight is 0 and the score is unknown).
    pub logged_score: Real,
    /// The doubly-robust value of the score.
    pub dr_score: Real,
    /// The doubly-robust value of "scores above 0.8".
    pub dr_above: Real,
    /// Whether the policy chose, where it left the log, an action the behaviour policy never
    /// takes there: then no logged trial can stand for what it did, and the estimates are
    /// biased.
    pub unsupported: bool,
    /// Re-probes made for V̂ beyond the walk's own.
    pub reprobes: u32,
}

impl TrialResult {
    /// The policy's score when the trial is evaluable (a finite score).
    pub fn policy_score(&self) -> Option<Real> {
        self.policy.map(|p| p.score).filter(|s| s.is_finite())
    }
}

/// What the walk needs of one recording: its re-prober (the world of the metadata record with
/// the policy's controllers), or why there is none.
pub struct RecordingContext {
    /// The session name.
    pub session: String,
    /// The re-prober.
    pub reprober: Result<Box<dyn Reprober>, ReprobeError>,
    /// ℓ of the observations (the policy's).
    pub ell: Real,
    /// Seeds the policy's trial context when there is no re-prober.
    pub seed: u64,
    /// The recording's behaviour policy (for calibration), or why there is none.
    pub behaviour: Result<Behaviour, String>,
    /// Whether to compute the off-policy terms and the residuals.
    pub off_policy: bool,
    /// Re-probes averaged into each of DR's V̂.
    pub replicates: u32,
}

impl RecordingContext {
    fn trial_context(&self, trial_id: u32) -> TrialContext {
        match &self.reprober {
            Ok(reprober) => reprober.trial_context(trial_id),
            Err(_) => TrialContext {
                trial_id,
                seed: stream_seed(self.seed, trial_id, Stream::Policy),
            },
        }
    }
}

/// Replays one trial under a fresh clone of `template`: the walk, the residuals of its contacts,
/// and its off-policy terms.
pub fn walk<P: ReplayPolicy>(
    template: &P,
    trial: &RecordedTrial,
    cx: &RecordingContext,
) -> TrialResult {
    // The log's observations with the policy's ℓ: read once, for the walk and the terms.
    let observations = trial.log.observations(cx.ell);
    let mut result = follow(template, trial, &observations, cx);
    if !cx.off_policy {
        result.residuals = Err("not_asked".to_owned());
        result.off_policy = Err("not_asked".to_owned());
        return result;
    }
    result.residuals = match &cx.reprober {
        Ok(reprober) => reprober
            .residuals(&trial.log)
            .map_err(|e| format!("reprobe_{}", e.name())),
        Err(e) => Err(format!("reprobe_{}", e.name())),
    };
    result.off_policy = off_policy(
        template,
        &trial.log,
        &observations,
        trial.score,
        cx,
        &result,
    );
    result
}

/// The walk of one trial (the module's docs).
fn follow<P: ReplayPolicy>(
    template: &P,
    trial: &RecordedTrial,
    observations: &BTreeMap<u32, Observation>,
    cx: &RecordingContext,
) -> TrialResult {
    let log = &trial.log;
    let timeline = &log.timeline;
    let n_recorded = timeline.probes().len() as u32;
    // The log's decisions: the first controller and one after every recorded probe but the 50th.
    let log_decisions = 1 + u64::from(n_recorded.min(MAX_PROBES - 1));
    let result = TrialResult {
        session: cx.session.clone(),
        trial_id: log.trial_id,
        label: trial.label.clone(),
        logged_score: trial.score,
        logged_end_reason: trial.end_reason.clone(),
        policy: None,
        source: Source::NotEvaluable,
        disagreement: None,
        decisions: DecisionCounts::default(),
        fallbacks: 0,
        reason: None,
        calibration: None,
        residuals: Err("not_computed".to_owned()),
        off_policy: Err("not_computed".to_owned()),
    };
    let not_evaluable =
        |result, agreed, reason| not_evaluable_from(result, agreed, log_decisions, reason);

    let mut policy = template.clone();
    let context = cx.trial_context(log.trial_id);
    let first = policy.begin_trial(&context);
    let Some(logged_first) = timeline
        .segments()
        .first()
        .filter(|s| s.first_probe == 0 && timeline.recorded(0))
        .map(|s| s.contact_set)
    else {
        return not_evaluable(result, 0, NotEvaluable::NoFirstController);
    };

    // The first controller.
    if !policy.random_first() && first != logged_first {
        let cut = log.first_probe_under(first).expect("probe 0 is recorded");
        let observation = cut
            .observation(0, cx.ell)
            .expect("probe 0 is under `first`");
        let action = legal(policy.act(&observation), &observation);
        let result = TrialResult {
            disagreement: Some(Disagreement {
                after_probe: None,
                logged: Choice::First(logged_first),
                policy: Choice::First(first),
            }),
            calibration: Some(
                timeline
                    .choice_after(0)
                    .map_err(|_| "log_no_choice".to_owned())
                    .and_then(|logged| calibrate(log, 0, logged, cx)),
            ),
            ..result
        };
        return reprobe(template, result, &cut, 0, action, cx, 0, log_decisions, 0);
    }

    // Follow the log.
    let mut agreed = 1;
    for k in 0..MAX_PROBES {
        let Some(&observation) = observations.get(&k) else {
            let why = if timeline.recorded(k) {
                NoChoice::NotObserved { probe_index: k }
            } else {
                NoChoice::Missing { probe_index: k }
            };
            return not_evaluable(result, agreed, NotEvaluable::Log(why));
        };
        if k + 1 == MAX_PROBES {
            break;
        }
        let action = legal(policy.act(&observation), &observation);
        let logged = match timeline.choice_after(k) {
            Ok(a) => a,
            Err(why) => {
                let result = TrialResult {
                    fallbacks: policy.fallbacks(),
                    ..result
                };
                return not_evaluable(result, agreed, NotEvaluable::Log(why));
            }
        };
        if action != logged {
            let result = TrialResult {
                disagreement: Some(Disagreement {
                    after_probe: Some(k),
                    logged: Choice::Act(logged),
                    policy: Choice::Act(action),
                }),
                fallbacks: policy.fallbacks(),
                calibration: Some(calibrate(log, k, logged, cx)),
                ..result
            };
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
    let mut result = TrialResult {
        fallbacks: policy.fallbacks(),
        decisions: DecisionCounts {
            agreed,
            ..DecisionCounts::default()
        },
        ..result
    };
    if !trial.score.is_finite() {
        result.reason = Some(NotEvaluable::NoLoggedScore);
        return result;
    }
    result.policy = Some(PolicyOutcome {
        score: trial.score,
        end_reason: timeline.end().unwrap_or(EndReason::Terminated),
        n_probes: n_recorded,
    });
    result.source = Source::Log;
    result
}

/// The trial's off-policy terms ([`OffPolicyTrial`]), following the log from its start with a
/// fresh clone of `template` (the walk's own re-probe serves as V̂ where the walk disagreed).
///
/// - b(a | s) is the recording's behaviour policy's probability of the log's choice, run along
///   the log beside the policy ([`Behaviour`]'s [`ReplayPolicy::probability`]: explore's are
///   its parameters, native's and a policy file's 1 for their one answer), π(a | s) the
///   policy's. The first controller is
///   a decision too (¼ each for both when both draw it).
/// - Reward comes only at the end, so per-decision weighting is the trial's: the terms stop
///   where W_t = 0 (a deterministic policy's first disagreement) and every V̂ after it would be
///   multiplied by 0.
/// - V̂(s_t) is the policy re-probed from decision t with its own choice there, one re-probe
///   per decision where W moves (π/b ≠ 1); at decision 0 (before the first controller, probe 0's
///   contacts being measured before any controller moves) it is the re-probe from probe 0
///   under the policy's first controller, shared with decision 1 when that is the log's.
///   Whatever V̂ is, E[DR] is the policy's value when b is right: the re-probes only reduce
///   its variance; when they are right too the weights' noise cancels.
/// - A log choice that the behaviour policy gives probability 0 means the behaviour is not
///   what the recording says: `log_outside_behaviour`.
fn off_policy<P: ReplayPolicy>(
    template: &P,
    log: &LoggedTrial,
    observations: &BTreeMap<u32, Observation>,
    logged_score: Real,
    cx: &RecordingContext,
    walked: &TrialResult,
) -> Result<OffPolicyTrial, String> {
    let mut behaviour = cx
        .behaviour
        .clone()
        .map_err(|_| "behaviour_unknown".to_owned())?;
    let timeline = &log.timeline;
    let mut policy = template.clone();
    let drawn = policy.begin_trial(&cx.trial_context(log.trial_id));
    let behaviour_drew = behaviour.begin_trial(&cx.trial_context(log.trial_id));
    let logged_first = timeline
        .segments()
        .first()
        .filter(|s| s.first_probe == 0 && timeline.recorded(0))
        .map(|s| s.contact_set)
        .ok_or_else(|| NotEvaluable::NoFirstController.name())?;
    let walked_value = |at: Option<u32>| -> Option<Real> {
        let d = walked.disagreement?;
        (d.after_probe == at).then(|| walked.policy_score())?
    };
    let mut out = OffPolicyTrial {
        weight: 1.0,
        logged_score,
        dr_score: 0.0,
        dr_above: 0.0,
        unsupported: false,
        reprobes: 0,
    };
    // V̂ at a decision: the mean of `cx.replicates` re-probes of `action` after `at_probe` of
    // `from` (the walk's own, replicate 0, where it has one), as (score, above 0.8).
    let value = |from: &LoggedTrial,
                 at_probe: u32,
                 action: Action,
                 walked: Option<Real>,
                 out: &mut OffPolicyTrial|
     -> Result<(Real, Real), String> {
        let reprober = cx
            .reprober
            .as_ref()
            .map_err(|e| format!("reprobe_{}", e.name()))?;
        let mut scores: Vec<Real> = walked.into_iter().collect();
        for replicate in scores.len() as u32..cx.replicates.max(1) {
            out.reprobes += 1;
            let record = reprober
                .reprobe_replicate(from, at_probe, action, &mut template.clone(), replicate)
                .map_err(|e| format!("reprobe_{}", e.name()))?;
            let score = record.outcome.score;
            if !score.is_finite() {
                return Err(NotEvaluable::Unscored.name());
            }
            scores.push(score);
        }
        let n = scores.len() as Real;
        let above = scores.iter().filter(|s| **s > GOOD_SCORE).count() as Real;
        Ok((scores.iter().sum::<Real>() / n, above / n))
    };
    let add = |out: &mut OffPolicyTrial, coefficient: Real, (score, above): (Real, Real)| {
        out.dr_score += coefficient * score;
        out.dr_above += coefficient * above;
    };
    let walk_failed = || {
        walked
            .reason
            .as_ref()
            .map_or_else(|| NotEvaluable::Unscored.name(), NotEvaluable::name)
    };

    // Decision 0: the first controller.
    let b = behaviour.first_probability(behaviour_drew, logged_first);
    if b <= 0.0 {
        return Err("log_outside_behaviour".to_owned());
    }
    let rho = policy.first_probability(drawn, logged_first) / b;
    // V̂ after probe 0 under the log's first controller, when the policy's first is the log's.
    let mut after_first: Option<(Action, (Real, Real))> = None;
    if rho != 1.0 {
        let at = if drawn == logged_first {
            None
        } else {
            Some(log.first_probe_under(drawn).ok_or_else(walk_failed)?)
        };
        let from = at.as_ref().unwrap_or(log);
        let observation = from
            .observation(0, cx.ell)
            .ok_or_else(|| NotEvaluable::Log(NoChoice::NotObserved { probe_index: 0 }).name())?;
        let mut probe = template.clone();
        let _ = probe.begin_trial(&cx.trial_context(log.trial_id));
        let action = legal(probe.act(&observation), &observation);
        let walked_here = if drawn == logged_first {
            walked_value(Some(0))
        } else {
            Some(walked_value(None).ok_or_else(walk_failed)?)
        };
        let v = value(from, 0, action, walked_here, &mut out)?;
        if drawn == logged_first {
            // Shared with decision 1 when the policy's choice there is this one.
            after_first = Some((action, v));
        }
        add(&mut out, 1.0 - rho, v);
    }
    out.weight = rho;
    if out.weight == 0.0 {
        out.unsupported = behaviour.first_probability(behaviour_drew, drawn) <= 0.0;
        return Ok(out);
    }

    // The decisions after each probe.
    for k in 0..MAX_PROBES - 1 {
        let Some(observation) = observations.get(&k) else {
            let why = if timeline.recorded(k) {
                NoChoice::NotObserved { probe_index: k }
            } else {
                NoChoice::Missing { probe_index: k }
            };
            return Err(NotEvaluable::Log(why).name());
        };
        let chosen = legal(policy.act(observation), observation);
        let logged = timeline
            .choice_after(k)
            .map_err(|why| NotEvaluable::Log(why).name())?;
        let behaviour_chose = legal(behaviour.act(observation), observation);
        let b = behaviour.probability(observation, behaviour_chose, logged);
        if b <= 0.0 {
            return Err("log_outside_behaviour".to_owned());
        }
        let rho = policy.probability(observation, chosen, logged) / b;
        if rho != 1.0 {
            let v = match (k, after_first) {
                (0, Some((action, v))) if action == chosen => v,
                _ => {
                    let walked_here = walked_value(Some(k)).filter(|_| {
                        walked
                            .disagreement
                            .is_some_and(|d| d.policy == Choice::Act(chosen))
                    });
                    value(log, k, chosen, walked_here, &mut out)?
                }
            };
            let coefficient = out.weight * (1.0 - rho);
            add(&mut out, coefficient, v);
        }
        out.weight *= rho;
        if out.weight == 0.0 {
            out.unsupported = behaviour.probability(observation, behaviour_chose, chosen) <= 0.0;
            return Ok(out);
        }
        if logged == Action::Terminate {
            break;
        }
    }
    // The log's own end, weighed.
    if !logged_score.is_finite() {
        return Err(NotEvaluable::NoLoggedScore.name());
    }
    let w = out.weight;
    let above = Real::from(u8::from(logged_score > GOOD_SCORE));
    add(&mut out, w, (logged_score, above));
    Ok(out)
}

/// Calibration: `logged`, the log's own choice after probe `at_probe`, re-probed and run on by
/// the recording's behaviour policy (brought up to date by the re-prober with the trial's
/// context, so that it draws what the log's behaviour drew up to there); its final score, or
/// why there is none, by name (`behaviour_unknown`, `reprobe_…`, `unscored`).
fn calibrate(
    log: &LoggedTrial,
    at_probe: u32,
    logged: Action,
    cx: &RecordingContext,
) -> Result<Real, String> {
    let reprober = cx
        .reprober
        .as_ref()
        .map_err(|why| format!("reprobe_{}", why.name()))?;
    let mut behaviour = cx
        .behaviour
        .clone()
        .map_err(|_| "behaviour_unknown".to_owned())?;
    let record = reprober
        .reprobe(log, at_probe, logged, &mut behaviour)
        .map_err(|e| format!("reprobe_{}", e.name()))?;
    Some(record.outcome.score)
        .filter(|s| s.is_finite())
        .ok_or_else(|| "unscored".to_owned())
}

/// `result` counted not evaluable after its first `agreed` decisions, of the log's
/// `log_decisions`, for `reason`.
fn not_evaluable_from(
    mut result: TrialResult,
    agreed: u64,
    log_decisions: u64,
    reason: NotEvaluable,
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
    let reprober = match &cx.reprober {
        Ok(reprober) => reprober,
        Err(why) => return fail(result, NotEvaluable::Reprobe(why.clone())),
    };
    let mut policy = template.clone();
    match reprober.reprobe(log, at_probe, action, &mut policy) {
        Err(e) => fail(result, NotEvaluable::Reprobe(e)),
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
                result.reason = Some(NotEvaluable::Unscored);
            }
            result
        }
    }
}

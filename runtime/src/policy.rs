//! The learned policy at run time and its file, policy.json (docs/design.md §5).
//!
//! [`LearnedPolicy`] is greedy in the learned Q-table: at a decision point
//! ([`crate::state::DecisionTracker`]) it takes the tried legal action of highest Q, ties broken
//! in the order **Switch(T1), Switch(T2), Switch(12), Switch(T12), Keep, Terminate** (the current
//! controller is never a switch target; Keep is legal only at a q change, Terminate only at
//! convergence). Between decision points it keeps. In a state the Q-table lacks — no row, or no
//! tried legal action in its row, or no Q-table at all — it **keeps at a q change and terminates at
//! convergence**, and counts the fallback ([`Fallbacks`]).
//!
//! Trials run in parallel (`rayon`), one policy clone each, add their fallbacks up in a
//! [`FallbackCounter`]: [`FallbackCounter::policy`] makes a trial's clone, which adds what it
//! counted when the trial ends.
//!
//! Its first controller is `first_controller`: a contact set, or "random" — uniform over the
//! four, drawn from a ChaCha8 generator seeded with the trial's [`TrialContext::seed`], so a
//! trial's first controller does not depend on which thread runs it.
//!
//! policy.json is self-contained: the models, the estimator's settings, the Q-table,
//! `first_controller`, the controller settings it assumes, and its provenance. "Always π_T12" is
//! `{"format": "graspbag-policy", "version": 1, "first_controller": "T12"}`: no models, no
//! Q-table, so it runs π_T12 to convergence and terminates ([`PolicyFile::always`]).

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use grasp::contact::ContactSet;
use grasp::controller::ControllerSettings;
use grasp::trial::{Action, Observation, Outcome, Policy, TrialContext};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::model::{ModelSet, UncheckedModelSet};
use crate::qlearn::{QSettings, QTable};
use crate::state::{DecisionKind, DecisionTracker, Estimator, EstimatorSettings};

/// The format name in policy.json.
pub const POLICY_FORMAT: &str = "graspbag-policy";
/// The version of the policy.json format.
pub const POLICY_VERSION: u32 = 1;

/// How a trial's first controller is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FirstController {
    /// Uniformly at random, seeded by the trial's context ("random").
    Random,
    /// Always this one ("T1", "T2", "12" or "T12").
    Fixed(ContactSet),
}

impl FirstController {
    /// The first controller of the trial with `context`.
    pub fn choose(self, context: &TrialContext) -> ContactSet {
        match self {
            FirstController::Fixed(c) => c,
            FirstController::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(context.seed);
                ContactSet::ALL[rng.random_range(0..ContactSet::ALL.len())]
            }
        }
    }
}

impl fmt::Display for FirstController {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FirstController::Random => f.write_str("random"),
            FirstController::Fixed(c) => write!(f, "{c}"),
        }
    }
}

impl FromStr for FirstController {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "random" {
            return Ok(FirstController::Random);
        }
        s.parse().map(FirstController::Fixed).map_err(|_| {
            format!(
                "first_controller {s:?}: expected \"random\", \"T1\", \"T2\", \"12\" or \"T12\""
            )
        })
    }
}

impl Serialize for FirstController {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for FirstController {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// Where a policy came from: enough to say what it was trained on and to train it again.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Provenance {
    /// How it was made: "online" (through an environment), "offline" (from a dataset), "fixed".
    pub method: String,
    /// The sha256 of the training dataset's sorted (session, sha256) pairs; `None` when it was
    /// not trained on a dataset.
    pub dataset_sha256: Option<String>,
    /// The seeds used, by role ("learn", "models", …).
    pub seeds: BTreeMap<String, u64>,
    /// Counts, by name ("trials", "transitions_log", "transitions_reprobe", "states", …).
    pub counts: BTreeMap<String, u64>,
    /// Where its models came from; `None` when unstated (and for a policy without models).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub models: Option<ModelsSource>,
    /// The world it was trained in, as the recordings' `graspbag` metadata record has it
    /// (`hand`, `noise`, `simulator`, … as JSON objects); empty when unstated.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub world: BTreeMap<String, serde_json::Value>,
}

/// Where a policy's models came from ([`Provenance::models`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelsSource {
    /// "study" (fitted by the study from its own trials of each controller alone) or "file"
    /// (a models.json, as `graspbag fit` wrote it).
    pub method: String,
    /// The lowercase hex sha256 of the models as models.json holds them (the pretty JSON of
    /// [`crate::model::ModelSet::to_json`], the bytes `graspbag fit` writes).
    pub sha256: String,
    /// For "study": the seed of the model trials' stream.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// For "study": trials per object family per controller.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trials_per_family_per_controller: Option<u32>,
}

/// The content of policy.json.
///
/// Deserialising one validates it ([`PolicyFile::validate`]: format, version, controller
/// settings, models, estimator, Q-table), so every reader of a policy — `simulate`, `replay`,
/// the study, a library user's `serde_json::from_str` — refuses the same files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "UncheckedPolicyFile")]
pub struct PolicyFile {
    /// Always [`POLICY_FORMAT`].
    pub format: String,
    /// [`POLICY_VERSION`].
    pub version: u32,
    /// The first controller of every trial.
    pub first_controller: FirstController,
    /// The generative models the state is estimated with; `None` for a policy that needs none.
    #[serde(default)]
    pub models: Option<ModelSet>,
    /// The membership estimator's settings.
    #[serde(default)]
    pub estimator: EstimatorSettings,
    /// The learned Q-table; `None` for a fixed policy (fallbacks everywhere).
    #[serde(default)]
    pub q_table: Option<QTable>,
    /// The Q-learning settings it was learned with (informational).
    #[serde(default)]
    pub learning: Option<QSettings>,
    /// The controller settings it assumes (δ, ℓ, gains, curvature prior); `None` (`null`) when
    /// unstated, and then whoever runs it uses the controllers' defaults.
    #[serde(default)]
    pub controller: Option<ControllerSettings>,
    /// Where it came from.
    #[serde(default)]
    pub provenance: Provenance,
}

/// A [`PolicyFile`] as serde reads it, before [`PolicyFile::validate`]: the fields of
/// policy.json, with the models not yet validated either.
#[derive(Debug, Clone, Deserialize)]
struct UncheckedPolicyFile {
    format: String,
    version: u32,
    first_controller: FirstController,
    #[serde(default)]
    models: Option<UncheckedModelSet>,
    #[serde(default)]
    estimator: EstimatorSettings,
    #[serde(default)]
    q_table: Option<QTable>,
    #[serde(default)]
    learning: Option<QSettings>,
    #[serde(default)]
    controller: Option<ControllerSettings>,
    #[serde(default)]
    provenance: Provenance,
}

impl TryFrom<UncheckedPolicyFile> for PolicyFile {
    type Error = String;
    fn try_from(raw: UncheckedPolicyFile) -> Result<PolicyFile, String> {
        let file = PolicyFile {
            format: raw.format,
            version: raw.version,
            first_controller: raw.first_controller,
            models: raw.models.map(UncheckedModelSet::unchecked),
            estimator: raw.estimator,
            q_table: raw.q_table,
            learning: raw.learning,
            controller: raw.controller,
            provenance: raw.provenance,
        };
        file.validate()?;
        Ok(file)
    }
}

impl PolicyFile {
    /// "Always π_c": first controller `c`, no models, no Q-table — run π_c to convergence, then
    /// terminate.
    pub fn always(c: ContactSet) -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.to_owned(),
            version: POLICY_VERSION,
            first_controller: FirstController::Fixed(c),
            models: None,
            estimator: EstimatorSettings::default(),
            q_table: None,
            learning: None,
            controller: None,
            provenance: Provenance {
                method: "fixed".into(),
                ..Provenance::default()
            },
        }
    }

    /// A learned policy: `models` and `q_table` as learned, with `estimator` and `learning` the
    /// settings used.
    pub fn learned(
        first_controller: FirstController,
        models: ModelSet,
        estimator: EstimatorSettings,
        q_table: QTable,
        learning: QSettings,
    ) -> PolicyFile {
        PolicyFile {
            format: POLICY_FORMAT.to_owned(),
            version: POLICY_VERSION,
            first_controller,
            models: Some(models),
            estimator,
            q_table: Some(q_table),
            learning: Some(learning),
            controller: None,
            provenance: Provenance::default(),
        }
    }

    /// The file with these controller settings.
    pub fn with_controller(mut self, controller: ControllerSettings) -> PolicyFile {
        self.controller = Some(controller);
        self
    }

    /// The file with this provenance.
    pub fn with_provenance(mut self, provenance: Provenance) -> PolicyFile {
        self.provenance = provenance;
        self
    }

    /// Checks what serde cannot: format and version, the controller settings
    /// ([`ControllerSettings::validate`]), the models ([`ModelSet::validate`]), the threshold, the
    /// Q-table's values (finite), and that every model the Q-table names exists under the
    /// controller of its state. The one validation of a policy: parsing runs it.
    pub fn validate(&self) -> Result<(), String> {
        if self.format != POLICY_FORMAT {
            return Err(format!(
                "format is {:?}, expected {POLICY_FORMAT:?}",
                self.format
            ));
        }
        if self.version != POLICY_VERSION {
            return Err(format!(
                "version is {}, this build reads {POLICY_VERSION}",
                self.version
            ));
        }
        if let Some(controller) = &self.controller {
            controller.validate()?;
        }
        let tau = self.estimator.membership_threshold;
        if !(tau > 0.0 && tau <= 1.0) {
            return Err(format!(
                "membership_threshold {} is not in (0, 1]",
                grasp::show::real(tau)
            ));
        }
        if let Some(models) = &self.models {
            models.validate().map_err(|e| format!("models: {e}"))?;
        }
        if let Some(table) = &self.q_table {
            for (state, row) in table.rows() {
                for (i, (&value, &visits)) in row.values.iter().zip(&row.visits).enumerate() {
                    if visits > 0 && !value.is_finite() {
                        return Err(format!(
                            "q_table: state {state}, action {}: value {value} is not finite",
                            crate::qlearn::action_of_slot(i)
                        ));
                    }
                }
            }
            let models = self.models.as_ref().map_or(&[][..], |m| &m.models[..]);
            for (controller, id) in table.referenced_models() {
                match models.get(id as usize) {
                    Some(m) if m.controller == controller => {}
                    Some(m) => {
                        return Err(format!(
                            "q_table: a state of {controller} names model {id}, a model of {}",
                            m.controller
                        ));
                    }
                    None => {
                        return Err(format!(
                            "q_table: a state of {controller} names model {id}, which the \
                             policy does not have"
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Parses and validates policy.json text.
    pub fn from_json(text: &str) -> Result<PolicyFile, Error> {
        let raw: UncheckedPolicyFile = crate::from_json(text, POLICY_FORMAT)?;
        PolicyFile::try_from(raw).map_err(|reason| Error::Invalid {
            path: None,
            reason: format!("invalid policy: {reason}"),
        })
    }

    /// The JSON of the policy, checked to be a file its readers accept: no more than
    /// `max_bytes` ([`crate::MAX_FILE_BYTES`] for `learn::write_policy`), and reading back
    /// through [`PolicyFile::from_json`] as exactly this policy (finite Q-values, valid models
    /// and settings). An error says why, and nothing is written.
    pub fn checked_json(&self, max_bytes: u64) -> Result<String, Error> {
        crate::checked_json(
            "policy",
            self.validate(),
            self.to_json(),
            max_bytes,
            |text| PolicyFile::from_json(text).map(|back| back.to_json()),
        )
    }

    /// The pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a policy serialises")
    }

    /// Reads and validates a policy file.
    pub fn read(path: &Path) -> Result<PolicyFile, Error> {
        let text = crate::read_text(path)?;
        PolicyFile::from_json(&text).map_err(|e| e.at(path))
    }
}

/// How often a learned policy met a state its Q-table lacks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fallbacks {
    /// At a q change: it kept.
    pub at_pattern_change: u64,
    /// At convergence: it terminated.
    pub at_convergence: u64,
}

impl Fallbacks {
    /// Both together.
    pub fn total(&self) -> u64 {
        self.at_pattern_change + self.at_convergence
    }
}

/// A [`PolicyFile`] ready to run: greedy in its Q-table (module docs). Cheap to clone (the
/// Q-table is shared), one clone per thread.
#[derive(Debug, Clone)]
pub struct LearnedPolicy {
    first: FirstController,
    estimator: Estimator,
    table: Option<Arc<QTable>>,
    tracker: DecisionTracker,
    fallbacks: Fallbacks,
    decisions: u64,
}

impl LearnedPolicy {
    /// The policy of `file` (which should have been validated: [`PolicyFile::read`] does).
    pub fn new(file: &PolicyFile) -> LearnedPolicy {
        let empty;
        let models = match &file.models {
            Some(m) => m,
            None => {
                empty = ModelSet::empty();
                &empty
            }
        };
        let estimator = Estimator::new(models, file.estimator);
        LearnedPolicy {
            first: file.first_controller,
            tracker: DecisionTracker::with_capacity(estimator.max_models()),
            estimator,
            table: file.q_table.clone().map(Arc::new),
            fallbacks: Fallbacks::default(),
            decisions: 0,
        }
    }

    /// The fallbacks counted since the policy was made (or last [`LearnedPolicy::reset_counts`]).
    pub fn fallbacks(&self) -> Fallbacks {
        self.fallbacks
    }

    /// The decisions taken since the policy was made, fallbacks included.
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// Zeroes the fallback and decision counts.
    pub fn reset_counts(&mut self) {
        self.fallbacks = Fallbacks::default();
        self.decisions = 0;
    }

    /// The first-controller rule.
    pub fn first_controller(&self) -> FirstController {
        self.first
    }
}

impl Policy for LearnedPolicy {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        self.tracker.reset();
        self.first.choose(context)
    }

    fn act(&mut self, observation: &Observation) -> Action {
        let Some(kind) = self.tracker.step(&self.estimator, observation) else {
            return Action::Keep;
        };
        self.decisions += 1;
        let controller = observation.contact_set;
        let greedy = self
            .table
            .as_deref()
            .and_then(|t| t.row_of(controller, self.tracker.pattern()))
            .and_then(|row| row.greedy(controller, kind));
        let action = match greedy {
            Some(a) => a,
            None => match kind {
                DecisionKind::PatternChanged => {
                    self.fallbacks.at_pattern_change += 1;
                    Action::Keep
                }
                DecisionKind::Converged => {
                    self.fallbacks.at_convergence += 1;
                    Action::Terminate
                }
            },
        };
        if matches!(action, Action::Switch(_)) {
            self.tracker.switched();
        }
        action
    }

    fn end_trial(&mut self, _outcome: &Outcome) {}
}

/// The fallbacks of many trials added up across threads: each trial runs a
/// [`CountingPolicy`] made by [`FallbackCounter::policy`], which adds the trial's fallbacks here
/// when the trial ends ([`Policy::end_trial`]). A trial that never ends is not counted.
///
/// ```
/// use grasp::contact::ContactSet;
/// use runtime::policy::{FallbackCounter, LearnedPolicy, PolicyFile};
///
/// let policy = LearnedPolicy::new(&PolicyFile::always(ContactSet::T12));
/// let counter = FallbackCounter::new();
/// let _trial_policy = counter.policy(&policy); // one per trial, on any thread
/// assert_eq!(counter.fallbacks().total(), 0);
/// ```
#[derive(Debug, Default)]
pub struct FallbackCounter {
    at_pattern_change: AtomicU64,
    at_convergence: AtomicU64,
}

impl FallbackCounter {
    /// A counter at zero.
    pub fn new() -> FallbackCounter {
        FallbackCounter::default()
    }

    /// A clone of `policy` that adds its fallbacks to this counter at the end of every trial it
    /// runs (its own counts are zeroed at the start of each trial).
    pub fn policy(&self, policy: &LearnedPolicy) -> CountingPolicy<'_> {
        CountingPolicy {
            policy: policy.clone(),
            counter: self,
        }
    }

    /// The fallbacks of every trial that has ended so far.
    pub fn fallbacks(&self) -> Fallbacks {
        Fallbacks {
            at_pattern_change: self.at_pattern_change.load(Ordering::Relaxed),
            at_convergence: self.at_convergence.load(Ordering::Relaxed),
        }
    }

    fn add(&self, f: Fallbacks) {
        self.at_pattern_change
            .fetch_add(f.at_pattern_change, Ordering::Relaxed);
        self.at_convergence
            .fetch_add(f.at_convergence, Ordering::Relaxed);
    }
}

/// A [`LearnedPolicy`] that adds each trial's fallbacks to a [`FallbackCounter`]
/// ([`FallbackCounter::policy`]); it acts exactly as the policy it wraps.
#[derive(Debug, Clone)]
pub struct CountingPolicy<'a> {
    policy: LearnedPolicy,
    counter: &'a FallbackCounter,
}

impl Policy for CountingPolicy<'_> {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        self.policy.reset_counts();
        self.policy.begin_trial(context)
    }

    fn act(&mut self, observation: &Observation) -> Action {
        self.policy.act(observation)
    }

    fn end_trial(&mut self, outcome: &Outcome) {
        self.policy.end_trial(outcome);
        self.counter.add(self.policy.fallbacks());
        self.policy.reset_counts();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_controller_names_round_trip() {
        for s in ["random", "T1", "T2", "12", "T12"] {
            let f: FirstController = s.parse().unwrap();
            assert_eq!(f.to_string(), s);
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<FirstController>(&json).unwrap(), f);
        }
        assert!("T3".parse::<FirstController>().is_err());
    }

    #[test]
    fn random_first_controller_depends_on_the_trial_seed_only() {
        let pick = |seed| FirstController::Random.choose(&TrialContext { trial_id: 0, seed });
        assert_eq!(pick(5), pick(5));
        let mut seen = [0; 4];
        for seed in 0..400 {
            seen[pick(seed).index()] += 1;
        }
        assert!(seen.iter().all(|&n| n > 60), "{seen:?}");
    }

    #[test]
    fn the_minimal_t12_file_loads_and_runs_t12_to_convergence() {
        let file = PolicyFile::from_json(
            r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T12"}"#,
        )
        .unwrap();
        assert_eq!(file.models, None);
        assert_eq!(file.q_table, None);
        let mut policy = LearnedPolicy::new(&file);
        let ctx = TrialContext {
            trial_id: 3,
            seed: 99,
        };
        assert_eq!(policy.begin_trial(&ctx), ContactSet::T12);
        let obs = |probe, e, d, converged| Observation {
            probe_index: probe,
            contact_set: ContactSet::T12,
            epsilon: e,
            epsilon_dot: d,
            converged,
        };
        assert_eq!(policy.act(&obs(0, 1.0, f64::NAN, false)), Action::Keep);
        assert_eq!(policy.act(&obs(1, 0.6, -0.4, false)), Action::Keep);
        assert_eq!(policy.act(&obs(2, 0.4, -0.2, false)), Action::Keep);
        assert_eq!(policy.act(&obs(3, 0.395, -0.005, true)), Action::Terminate);
        assert_eq!(
            policy.fallbacks(),
            Fallbacks {
                at_pattern_change: 0,
                at_convergence: 1
            }
        );
        assert_eq!(
            PolicyFile::always(ContactSet::T12).first_controller,
            file.first_controller
        );
        let back = PolicyFile::from_json(&PolicyFile::always(ContactSet::T12).to_json()).unwrap();
        assert_eq!(back, PolicyFile::always(ContactSet::T12));
    }

    /// π_T12 from a file without a Q-table, run through one trial by hand: it keeps, then
    /// terminates at convergence (one fallback), and returns its actions.
    fn run_t12_trial(policy: &mut impl Policy, trial_id: u32, end: bool) -> Vec<Action> {
        let ctx = TrialContext { trial_id, seed: 7 };
        assert_eq!(policy.begin_trial(&ctx), ContactSet::T12);
        let obs = |probe, e, d, converged| Observation {
            probe_index: probe,
            contact_set: ContactSet::T12,
            epsilon: e,
            epsilon_dot: d,
            converged,
        };
        let actions = [
            obs(0, 1.0, f64::NAN, false),
            obs(1, 0.6, -0.4, false),
            obs(2, 0.4, -0.2, false),
            obs(3, 0.395, -0.005, true),
        ]
        .iter()
        .map(|o| policy.act(o))
        .collect();
        if end {
            policy.end_trial(&Outcome {
                trial_id,
                end_reason: grasp::trial::EndReason::Terminated,
                mu0: Some(0.5),
                score: 0.5,
                n_probes: 4,
            });
        }
        actions
    }

    #[test]
    fn a_fallback_counter_adds_up_the_ended_trials_of_every_thread() {
        let plain = LearnedPolicy::new(&PolicyFile::always(ContactSet::T12));
        let expected = run_t12_trial(&mut plain.clone(), 0, true);
        // A clone that already counted something: its counts do not leak into the counter.
        let mut used = plain.clone();
        run_t12_trial(&mut used, 0, true);
        assert_eq!(used.fallbacks().total(), 1);

        let counter = FallbackCounter::new();
        std::thread::scope(|scope| {
            for t in 0..4 {
                let (counter, used) = (&counter, &used);
                let expected = &expected;
                scope.spawn(move || {
                    let mut policy = counter.policy(used);
                    for k in 0..3 {
                        assert_eq!(&run_t12_trial(&mut policy, 3 * t + k, true), expected);
                    }
                });
            }
        });
        assert_eq!(
            counter.fallbacks(),
            Fallbacks {
                at_pattern_change: 0,
                at_convergence: 12
            }
        );
        // A trial that does not end is not counted, and does not spill into the next.
        let mut policy = counter.policy(&plain);
        run_t12_trial(&mut policy, 99, false);
        assert_eq!(counter.fallbacks().total(), 12);
        run_t12_trial(&mut policy, 100, true);
        assert_eq!(counter.fallbacks().total(), 13);
    }

    /// Issue 17.18: `replay --policy models.json` said "invalid JSON: invalid type: map…";
    /// the `format` field is read first and names the kind of file. Valid JSON that is not a
    /// valid policy is "invalid policy" naming the field, never "invalid JSON".
    #[test]
    fn finding_18_a_wrong_kind_of_file_is_named_by_its_format() {
        let models = crate::model::ModelSet::empty().to_json();
        let e = PolicyFile::from_json(&models).unwrap_err().to_string();
        assert_eq!(
            e,
            "a models file (format \"graspbag-models\"), not a policy"
        );
        let policy = PolicyFile::always(ContactSet::T12).to_json();
        let e = crate::model::ModelSet::from_json(&policy)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "a policy (format \"graspbag-policy\"), not a models file"
        );
        let e = PolicyFile::from_json(r#"{"sources": []}"#)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("not a policy: no \"format\" field"), "{e}");

        let e = PolicyFile::from_json(
            r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T12",
                "q_table": {"T1:": 3}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("invalid policy: q_table: invalid type: map"),
            "{e}"
        );
        assert!(!e.contains("JSON"), "{e}");
        let e = PolicyFile::from_json(
            r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T4"}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("invalid policy: first_controller \"T4\""),
            "{e}"
        );
        let e = PolicyFile::from_json(r#"{"format": "graspbag-policy", "#)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("invalid JSON: "), "{e}");
    }

    #[test]
    fn finding_12_a_policys_controller_settings_are_validated_when_parsed() {
        for (setting, name) in [
            (r#"{"delta": 0}"#, "controller.delta"),
            (r#"{"gain": -5}"#, "controller.gain"),
            (r#"{"max_step": 0}"#, "controller.max_step"),
        ] {
            let text = format!(
                r#"{{"format": "graspbag-policy", "version": 1, "first_controller": "T12",
                    "controller": {setting}}}"#
            );
            let e = PolicyFile::from_json(&text).unwrap_err();
            assert!(matches!(e, Error::Invalid { .. }), "{e}");
            assert!(e.to_string().contains(name), "{e} should name {name}");
            // No reader skips it: plain serde refuses the file too.
            let e = serde_json::from_str::<PolicyFile>(&text).unwrap_err();
            assert!(e.to_string().contains(name), "{e}");
        }
    }

    #[test]
    fn bad_policy_files_are_refused_with_a_reason() {
        for (text, needle) in [
            (
                r#"{"format": "x", "version": 1, "first_controller": "T12"}"#,
                "format",
            ),
            (
                r#"{"format": "graspbag-policy", "version": 9, "first_controller": "T12"}"#,
                "version",
            ),
            (
                r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T4"}"#,
                "first_controller",
            ),
            (
                r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T1",
                    "q_table": [{"state": "T1:3", "actions": {"keep": {"value": 0.5, "visits": 1}}}]}"#,
                "model 3",
            ),
            (
                r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T1",
                    "estimator": {"membership_threshold": 0}}"#,
                "membership_threshold",
            ),
        ] {
            let e = PolicyFile::from_json(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{e} should name {needle}");
        }
    }
}

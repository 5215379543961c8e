//! What crosses crates (DESIGN.md §1): observations, actions, trial records, and the `Policy`,
//! `Environment` and `Reprober` traits.
//!
//! A trial is a sequence of probes. After every probe but the last the policy sees an
//! [`Observation`] — what touch tells, never the object — and answers with an [`Action`].

use serde::{Deserialize, Serialize};

use crate::contact::{Contact, ContactSet};
use crate::math::{Pose, Real};

/// The probe limit of a trial: probe_index 49 is the last (DESIGN.md §2a).
pub const MAX_PROBES: u32 = 50;

/// What a policy sees after a probe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// 0-based probe index within the trial.
    pub probe_index: u32,
    /// The active controller's contact set.
    pub contact_set: ContactSet,
    /// ε of the enlisted contacts at this probe (NaN when undefined, §3).
    pub epsilon: Real,
    /// ε̇ at this probe (NaN at a segment's first probe).
    pub epsilon_dot: Real,
    /// Whether the controller declared |ε̇| < δ at this probe.
    pub converged: bool,
}

/// A policy's answer after a probe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// Let the active controller go on.
    Keep,
    /// Activate another controller from the next probe on.
    Switch(ContactSet),
    /// End the trial with the current grasp; legal only at a converged probe.
    Terminate,
}

/// How a trial ended (TrialEvent.end_reason).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The policy terminated at a converged probe (or the controller converged at the last probe).
    Terminated,
    /// The 50th probe was reached without convergence.
    ProbeLimit,
    /// The trial was given up: no grasp.
    Aborted,
}

impl EndReason {
    /// The name used in messages and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::Terminated => "terminated",
            EndReason::ProbeLimit => "probe_limit",
            EndReason::Aborted => "aborted",
        }
    }

    /// The end reason named `s`, if any.
    pub fn parse(s: &str) -> Option<EndReason> {
        match s {
            "terminated" => Some(EndReason::Terminated),
            "probe_limit" => Some(EndReason::ProbeLimit),
            "aborted" => Some(EndReason::Aborted),
            _ => None,
        }
    }
}

/// The object families of the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectFamily {
    /// A circular cylinder: dimensions [radius, height].
    Cylinder,
    /// A box with independently drawn edges: dimensions [x, y, z].
    Cube,
    /// A triangular prism: dimensions [a, b, c, height].
    Prism,
}

impl ObjectFamily {
    /// The three families.
    pub const ALL: [ObjectFamily; 3] = [
        ObjectFamily::Cylinder,
        ObjectFamily::Cube,
        ObjectFamily::Prism,
    ];

    /// The ObjectDescription label.
    pub fn label(self) -> &'static str {
        match self {
            ObjectFamily::Cylinder => "cylinder",
            ObjectFamily::Cube => "cube",
            ObjectFamily::Prism => "prism",
        }
    }

    /// The family labelled `label`, if any.
    pub fn from_label(label: &str) -> Option<ObjectFamily> {
        ObjectFamily::ALL.into_iter().find(|f| f.label() == label)
    }
}

/// An object as a recording describes it (graspbag_msgs/ObjectDescription).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectInfo {
    /// "cylinder" | "cube" | "prism" | "mesh" | "" (unknown).
    pub label: String,
    /// Cylinder [radius, height]; cube [x, y, z]; prism [a, b, c, height] (metres).
    pub dimensions: Vec<Real>,
    /// The object frame in the hand frame.
    pub pose: Pose,
    /// For "mesh" only.
    pub mesh_uri: String,
}

/// The seed-derived context of one trial, handed to [`Policy::begin_trial`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrialContext {
    /// The trial's index in its seeded stream (= trial_id in recordings).
    pub trial_id: u32,
    /// An RNG seed derived from the stream's seed and the trial id, so that results do not
    /// depend on which thread runs the trial.
    pub seed: u64,
}

/// How a trial came out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The trial id.
    pub trial_id: u32,
    /// How it ended.
    pub end_reason: EndReason,
    /// μ0 of the final grasp; `None` when infinite (no μ allows equilibrium) or not computed.
    pub mu0: Option<Real>,
    /// max(0, 1 − μ0); 0 when μ0 is infinite; NaN when not computed.
    pub score: Real,
    /// Probes made.
    pub n_probes: u32,
}

/// One probe of a trial as it ran: the measured contacts, what the policy saw, what it did.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Every finger's measured contact, in T, 1, 2 order.
    pub contacts: Vec<Contact>,
    /// What the policy saw after this probe.
    pub observation: Observation,
    /// The policy's action after this probe; `None` after the last probe.
    pub action: Option<Action>,
}

/// A trial as it ran: the object, every probe, and the outcome. A recorder turns it into the
/// messages of the recording protocol (DESIGN.md §2a).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// The trial id (its index in the seed's stream).
    pub trial_id: u32,
    /// The object's family, when the environment knows it.
    pub family: Option<ObjectFamily>,
    /// The object as a recording describes it.
    pub object: ObjectInfo,
    /// One entry per probe, probe_index 0, 1, 2, …
    pub steps: Vec<Step>,
    /// How it ended.
    pub outcome: Outcome,
}

/// Which trial an [`Environment`] should run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrialSpec {
    /// Index in the environment's seeded stream.
    pub index: u32,
    /// Draw the object from this family only.
    pub family: Option<ObjectFamily>,
}

/// A grasping policy: chooses the first controller, then acts after every probe but the last.
pub trait Policy {
    /// The first controller of a trial.
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet;
    /// The action after a probe (not asked after the last probe).
    fn act(&mut self, observation: &Observation) -> Action;
    /// Feedback at the end of a trial (online learning).
    fn end_trial(&mut self, outcome: &Outcome);
}

/// A boxed policy is a policy (so runners generic over `P: Policy` take `Box<dyn Policy>`).
impl<P: Policy + ?Sized> Policy for Box<P> {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        (**self).begin_trial(context)
    }
    fn act(&mut self, observation: &Observation) -> Action {
        (**self).act(observation)
    }
    fn end_trial(&mut self, outcome: &Outcome) {
        (**self).end_trial(outcome)
    }
}

/// A world that runs trials: the simulator, or a robot driver.
pub trait Environment: Sync {
    /// Runs trial `spec.index` of the seeded stream under `policy`.
    fn run_trial(&self, spec: TrialSpec, policy: &mut dyn Policy) -> TrialRecord;
}

/// An object label as reports print it: the label, or "unlabelled" for "" (an unknown object,
/// DESIGN.md §2).
pub fn label_for_people(label: &str) -> &str {
    if label.is_empty() {
        "unlabelled"
    } else {
        label
    }
}

/// A recorded trial as a re-prober needs it: the object and the logged probes.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedTrial {
    /// The trial id.
    pub trial_id: u32,
    /// The recorded object; `None` (or label "") when unknown, and then it cannot be re-probed.
    pub object: Option<ObjectInfo>,
    /// The logged probes' contacts, by probe_index 0, 1, 2, …
    pub probes: Vec<Vec<Contact>>,
    /// The logged ACTIVATED events: (probe_index, contact set), in order.
    pub activations: Vec<(u32, ContactSet)>,
    /// The probe indices of the logged CONVERGED events, in order (logged events are the
    /// truth: a re-prober takes convergence from them, never by re-thresholding ε̇).
    pub convergences: Vec<u32>,
}

impl LoggedTrial {
    /// The log a recorder makes of `record` (DESIGN.md §2a): its object (label "" → `None`),
    /// every probe's contacts, ACTIVATED at 0 and at k + 1 after each switch, CONVERGED where
    /// an observation says converged.
    pub fn from_record(record: &TrialRecord) -> LoggedTrial {
        let mut activations = Vec::new();
        if let Some(first) = record.steps.first() {
            activations.push((0, first.observation.contact_set));
        }
        for (k, step) in record.steps.iter().enumerate() {
            if let (Some(Action::Switch(_)), Some(next)) = (step.action, record.steps.get(k + 1)) {
                activations.push((k as u32 + 1, next.observation.contact_set));
            }
        }
        LoggedTrial {
            trial_id: record.trial_id,
            object: (!record.object.label.is_empty()).then(|| record.object.clone()),
            probes: record.steps.iter().map(|s| s.contacts.clone()).collect(),
            activations,
            convergences: record
                .steps
                .iter()
                .filter(|s| s.observation.converged)
                .map(|s| s.observation.probe_index)
                .collect(),
        }
    }
}

/// Why a trial cannot be continued in simulation.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReprobeError {
    /// The recording does not say what the object was.
    #[error("trial {trial_id}: the object is unknown, so it cannot be re-probed")]
    UnknownObject {
        /// The trial id.
        trial_id: u32,
    },
    /// The recording carries no world description (no `graspbag` metadata record).
    #[error("the recording has no graspbag metadata record, so it cannot be re-probed")]
    NoWorld,
    /// The logged trial does not contain the requested probe.
    #[error("trial {trial_id}: no probe {probe_index} to continue from")]
    NoSuchProbe {
        /// The trial id.
        trial_id: u32,
        /// The probe asked for.
        probe_index: u32,
    },
    /// No logged ACTIVATED event precedes the requested probe: no controller memory to rebuild.
    #[error("trial {trial_id}: no controller was active at probe {probe_index}")]
    NoController {
        /// The trial id.
        trial_id: u32,
        /// The probe asked for.
        probe_index: u32,
    },
    /// The recorded object is not one the re-prober can rebuild (an unknown label, or
    /// dimensions that do not fit it).
    #[error("trial {trial_id}: cannot rebuild the object {label:?} from its description")]
    BadObject {
        /// The trial id.
        trial_id: u32,
        /// The recorded label.
        label: String,
    },
}

/// Continues recorded trials in simulation (the simulator implements it).
pub trait Reprober: Sync {
    /// Rebuilds the scene of `trial` at probe `at_probe` (the measured contacts projected onto
    /// the object, controller memory rebuilt from the segment's logged probes), applies `action`
    /// — the policy's choice after that probe, which the log did not take — and runs `policy`
    /// on to the end. The returned record holds the logged steps up to `at_probe` and the
    /// simulated ones after it.
    fn reprobe(
        &self,
        trial: &LoggedTrial,
        at_probe: u32,
        action: Action,
        policy: &mut dyn Policy,
    ) -> Result<TrialRecord, ReprobeError>;
}

//! What crosses crates (docs/design.md §1): observations, actions, trial records, and the `Policy`,
//! `Environment` and `Reprober` traits.
//!
//! A trial is a sequence of probes. After every probe but the last the policy sees an
//! [`Observation`] — what touch tells, never the object — and answers with an [`Action`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::contact::{Contact, ContactSet};
use crate::log::LoggedTrial;
use crate::math::{Pose, Real};

/// The probe limit of a trial: probe_index 49 is the last (docs/design.md §2a).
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

/// A policy's answer after a probe. Its one spelling, in files, tables and reports, is
/// "keep", "terminate" and "switch:T1" … "switch:T12" (`Display`, `FromStr`, serde).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    /// Let the active controller go on.
    Keep,
    /// Activate another controller from the next probe on.
    Switch(ContactSet),
    /// End the trial with the current grasp; legal only at a converged probe.
    Terminate,
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Keep => f.write_str("keep"),
            Action::Terminate => f.write_str("terminate"),
            Action::Switch(c) => write!(f, "switch:{c}"),
        }
    }
}

impl Serialize for Action {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Action {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// A name that is none of [`Action`]'s spellings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is no action (keep, terminate, switch:T1, switch:T2, switch:12, switch:T12)")]
pub struct UnknownAction(pub String);

impl FromStr for Action {
    type Err = UnknownAction;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "keep" => Ok(Action::Keep),
            "terminate" => Ok(Action::Terminate),
            _ => s
                .strip_prefix("switch:")
                .and_then(|c| c.parse().ok())
                .map(Action::Switch)
                .ok_or_else(|| UnknownAction(s.to_owned())),
        }
    }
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
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is none of [`EndReason`]'s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is no end reason (terminated, probe_limit, aborted)")]
pub struct UnknownEndReason(pub String);

impl FromStr for EndReason {
    type Err = UnknownEndReason;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "terminated" => Ok(EndReason::Terminated),
            "probe_limit" => Ok(EndReason::ProbeLimit),
            "aborted" => Ok(EndReason::Aborted),
            _ => Err(UnknownEndReason(s.to_owned())),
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

impl TrialContext {
    /// The context of trial `trial_id` of a session seeded `seed`, derived as the simulator
    /// derives it (its policy stream, [`stream_seed`]), so that a policy run on the hand with a
    /// session's seed chooses what it chose in `graspbag simulate --seed` with that seed.
    pub fn in_session(seed: u64, trial_id: u32) -> TrialContext {
        TrialContext {
            trial_id,
            seed: stream_seed(seed, trial_id, POLICY_STREAM),
        }
    }
}

/// The stream of a trial's policy seed in [`stream_seed`].
pub const POLICY_STREAM: u64 = 4;

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The seed of stream `stream` of trial `trial` of the stream seeded `seed`: a hash of the
/// three, so that each trial's draws are a pure function of (seed, trial), independent of the
/// order in which trials run and of the thread that runs them.
pub fn stream_seed(seed: u64, trial: u32, stream: u64) -> u64 {
    splitmix(splitmix(splitmix(seed) ^ u64::from(trial)) ^ stream)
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
    /// The hand's joints as this probe measured them, in a world whose hand is kinematic
    /// chains (`None` otherwise, and for steps read back from a log).
    pub hand: Option<HandConfiguration>,
}

/// A hand of kinematic chains at a probe: its joints, and which fingers' reach stopped them.
#[derive(Debug, Clone, PartialEq)]
pub struct HandConfiguration {
    /// The joints' names, finger T then 1 then 2, each palm first.
    pub names: std::sync::Arc<[String]>,
    /// Their positions (radians), as `names`.
    pub positions: Vec<Real>,
    /// Per finger T, 1, 2: whether its last move (or its placement) was clamped by its reach.
    pub clamped: [bool; 3],
}

/// A trial as it ran: the object, every probe, and the outcome. A recorder turns it into the
/// messages of the recording protocol (docs/design.md §2a).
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

/// A policy borrowed mutably is a policy (so the run time can drive one it does not own).
impl<P: Policy + ?Sized> Policy for &mut P {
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
/// docs/design.md §2).
pub fn label_for_people(label: &str) -> &str {
    if label.is_empty() {
        "unlabelled"
    } else {
        label
    }
}

/// Why a trial cannot be continued in simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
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
    /// The recording's world description is one the re-prober cannot rebuild.
    #[error(
        "its graspbag metadata record does not describe a world the re-prober can rebuild: {what}"
    )]
    BadWorld {
        /// What is wrong with it.
        what: String,
    },
    /// A probe before the requested one is missing from the log.
    #[error("trial {trial_id}: probe {probe_index} is missing from the log")]
    Gap {
        /// The trial id.
        trial_id: u32,
        /// The missing probe.
        probe_index: u32,
    },
    /// The logged trial does not contain the requested probe.
    #[error("trial {trial_id}: no probe {probe_index} to continue from")]
    NoSuchProbe {
        /// The trial id.
        trial_id: u32,
        /// The probe asked for.
        probe_index: u32,
    },
    /// No controller is active at a probe up to the requested one: no controller memory to
    /// rebuild.
    #[error("trial {trial_id}: no controller was active at probe {probe_index}")]
    NoController {
        /// The trial id.
        trial_id: u32,
        /// The probe asked for.
        probe_index: u32,
    },
    /// The recorded object is a mesh, which the planar world cannot represent.
    #[error(
        "trial {trial_id}: the object is a mesh ({mesh_uri:?}), which the planar world cannot \
         simulate"
    )]
    MeshObject {
        /// The trial id.
        trial_id: u32,
        /// The recorded mesh URI.
        mesh_uri: String,
    },
    /// The recorded object is a mesh whose file cannot be found or read.
    #[error("trial {trial_id}: the object's mesh {mesh_uri:?} cannot be used: {what}")]
    UnknownMesh {
        /// The trial id.
        trial_id: u32,
        /// The recorded mesh URI.
        mesh_uri: String,
        /// Why (where it was looked for, and what went wrong).
        what: String,
    },
    /// The recorded object stands tilted: the planar world's objects stand upright, and
    /// simulating a tilted one as upright would be wrong.
    #[error(
        "trial {trial_id}: the object is tilted {tilt_degrees:.1}° from upright (the planar world \
         simulates at most {limit_degrees}°)"
    )]
    TiltedObject {
        /// The trial id.
        trial_id: u32,
        /// The angle between the object's z axis and the hand's vertical.
        tilt_degrees: Real,
        /// The most the world simulates as upright.
        limit_degrees: Real,
    },
    /// The grasp centre lies outside the recorded object in its recorded pose: the 3-D world's
    /// fingertips, placed along directions from the centre, cannot be put on it.
    #[error(
        "trial {trial_id}: the grasp centre lies outside the object in its recorded pose, so \
         the 3-D world cannot place the fingertips on it"
    )]
    CentreOutsideObject {
        /// The trial id.
        trial_id: u32,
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

impl ReprobeError {
    /// The variant's name, for counting refusals by reason.
    pub fn name(&self) -> &'static str {
        match self {
            ReprobeError::UnknownObject { .. } => "unknown_object",
            ReprobeError::NoWorld => "no_world",
            ReprobeError::BadWorld { .. } => "bad_world",
            ReprobeError::Gap { .. } => "gap",
            ReprobeError::NoSuchProbe { .. } => "no_such_probe",
            ReprobeError::NoController { .. } => "no_controller",
            ReprobeError::BadObject { .. } => "bad_object",
            ReprobeError::MeshObject { .. } => "mesh_object",
            ReprobeError::UnknownMesh { .. } => "unknown_mesh",
            ReprobeError::TiltedObject { .. } => "tilted_object",
            ReprobeError::CentreOutsideObject { .. } => "centre_outside_object",
        }
    }
}

/// Running sums of a quantity: count, Σx and Σx², which add across trials.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    /// Values added.
    pub n: u64,
    /// Σx.
    pub sum: Real,
    /// Σx².
    pub sum_sq: Real,
}

impl Moments {
    /// Adds `x`.
    pub fn add(&mut self, x: Real) {
        self.n += 1;
        self.sum += x;
        self.sum_sq += x * x;
    }

    /// Both sets of values.
    pub fn merge(&mut self, other: &Moments) {
        self.n += other.n;
        self.sum += other.sum;
        self.sum_sq += other.sum_sq;
    }

    /// The mean and its 95% normal-approximation interval (NaN and (−∞, ∞) for fewer than two
    /// values): what a sum of thousands of contacts needs.
    pub fn mean_ci(&self) -> (Real, (Real, Real)) {
        if self.n < 2 {
            let m = if self.n == 0 { Real::NAN } else { self.sum };
            return (m, (Real::NEG_INFINITY, Real::INFINITY));
        }
        let n = self.n as Real;
        let mean = self.sum / n;
        let var = ((self.sum_sq - n * mean * mean) / (n - 1.0)).max(0.0);
        let half = crate::stats::Z95 * (var / n).sqrt();
        (mean, (mean - half, mean + half))
    }
}

/// The recorded contacts of a trial held against a re-prober's measurement model: how far each
/// measured position lies from where the re-prober's world can put a fingertip, in units of
/// that world's position noise σ_p (docs/design.md §6, calibration). In the world that made
/// the log, the offsets are the noise: mean 0 and mean square 1 along the surface normal and
/// off the working plane, and no contact far outside a finger's reach.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Residuals {
    /// The signed distance (outward) of each measured position from the object's surface, /σ_p.
    pub normal: Moments,
    /// Its square.
    pub normal_sq: Moments,
    /// The square of each measured position's offset from the fingers' working surface, /σ_p.
    pub plane_sq: Moments,
    /// Contacts more than 3σ_p outside their finger's reach.
    pub beyond_reach: u64,
}

impl Residuals {
    /// Contacts counted.
    pub fn contacts(&self) -> u64 {
        self.normal.n
    }

    /// Both trials' residuals.
    pub fn merge(&mut self, other: &Residuals) {
        self.normal.merge(&other.normal);
        self.normal_sq.merge(&other.normal_sq);
        self.plane_sq.merge(&other.plane_sq);
        self.beyond_reach += other.beyond_reach;
    }
}

/// Continues recorded trials in simulation (the simulator implements it).
pub trait Reprober: Send + Sync {
    /// The recorded contacts of `trial` against this world's measurement model (the object
    /// from its description, the hand's reach, the noise): the calibration of the re-prober's
    /// world against the log's that needs no policy. A world without position noise has no
    /// measurement model to hold them against: [`ReprobeError::BadWorld`].
    fn residuals(&self, trial: &LoggedTrial) -> Result<Residuals, ReprobeError>;

    /// The context a policy gets at the start of recorded trial `trial_id`: the one the
    /// recorder handed the policy that made the log, when the re-prober knows it (the
    /// simulator: its seed and the trial id), so that a policy replayed against its own
    /// recordings draws what it drew then.
    fn trial_context(&self, trial_id: u32) -> TrialContext;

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
    ) -> Result<TrialRecord, ReprobeError> {
        self.reprobe_replicate(trial, at_probe, action, policy, 0)
    }

    /// [`Reprober::reprobe`] with the continuation's noise drawn from replicate `replicate`'s
    /// own stream (replicate 0 is `reprobe`'s): independent continuations of one scene, for an
    /// average over several.
    fn reprobe_replicate(
        &self,
        trial: &LoggedTrial,
        at_probe: u32,
        action: Action,
        policy: &mut dyn Policy,
        replicate: u32,
    ) -> Result<TrialRecord, ReprobeError>;
}

//! Conformance: does a recording follow the messages of docs/design.md §2 and the recording
//! protocol of §2a? `graspbag conform` is its face; labs run it on their first robot
//! recordings.
//!
//! ```no_run
//! let report = ingest::conform::conform(
//!     "robot-session-0001".as_ref(),
//!     &ingest::conform::ConformOptions::default(),
//! )?;
//! for v in &report.violations {
//!     println!("trial {:?} probe {:?}: {}: expected {}, found {}",
//!              v.trial_id, v.probe_index, v.kind.name(), v.expected, v.found);
//! }
//! assert_eq!(report.total(), report.counts.values().sum::<u64>());
//! # Ok::<(), ingest::Error>(())
//! ```
//!
//! The recording is read through ingest's own reader (the three topics, decoded message by
//! message, in log-time order) and checked as it streams: memory holds one trial's messages
//! (at most [`MAX_TRIAL_MESSAGES`] of them), the trial ids seen so far, and the violations
//! listed (at most [`ConformOptions::listed_per_kind`] of each kind; the counts are complete).
//! Each trial is checked when its last message has been read: a trial is the run of
//! consecutive messages of one trial id (trials of one hand do not interleave).
//!
//! Which controller is active where, and the observation at a converged probe, come from the
//! one readback of §2a, [`grasp::log`]; μ0 and score are held to ingest's check
//! (`assemble.rs`'s `quality_problem`). The checks, by [`Kind`]:
//!
//! - **Order** (§2a, in log-time order within a trial): STARTED first (`no_started`,
//!   `before_started`), once (`started_twice`: also across the recording, ids being unique);
//!   nothing after ENDED (`after_ended`); every trial ENDED (`not_ended`); a trial's messages
//!   in one run (`trials_interleaved`); ACTIVATED at probe 0 (`activated_missing`), and each
//!   ACTIVATED naming the next probe to come (`activated_wrong_probe`) — or the probe of the
//!   CONVERGED just before it, the layout §4 reads — and never twice at one probe
//!   (`activated_twice`); CONVERGED naming the last probe published (`converged_wrong_probe`),
//!   inside a segment (`converged_outside_segment`) and of the active set
//!   (`converged_other_set`); known event codes and contact sets (`unknown_event`,
//!   `unknown_contact_set`).
//! - **Probes**: indices 0, 1, 2, … (`probe_index_gap`, `probe_index_back`), one probe per
//!   index (`probe_twice`; an exact repeat of a message, same topic and bytes, is dropped as
//!   §4 drops it, and counted in a note), at most 50 (`too_many_probes`); each finger T, 1, 2
//!   exactly once (`finger_missing`, `finger_twice`, `unknown_finger`); finite positions
//!   (`position_not_finite`); in contact, a finite normal (`normal_not_finite`) of unit length,
//!   |‖n‖ − 1| ≤ [`NORMAL_TOLERANCE`] (`normal_not_unit`), pointing out of the object when
//!   STARTED describes a cylinder, cube or prism: n · (p − c) > 0, c the object's origin
//!   (`normal_inward`; the objects are convex about their origins); not in contact, a zero
//!   normal (`normal_not_zero`); a finite, non-negative normal force (`bad_normal_force`);
//!   header stamps that never go back from one probe to the next, across the recording
//!   (`stamp_backwards`).
//! - **Convergence**: at every converged probe of the readback, |ε̇| < δ, ε̇ from the recorded
//!   contacts by §3 (`converged_above_delta`; an undefined ε̇ fails too). δ is `--delta`, else
//!   the metadata record's `controller.delta`, else 1e-2; ℓ the record's `controller.ell`, else
//!   0.05.
//! - **ENDED**: a known end_reason (`unknown_end_reason`); μ0 NaN, +inf or in [0, 1e3]
//!   (`bad_mu0`); score max(0, 1 − μ0), NaN when μ0 is (`score_mismatch`); "terminated" only
//!   when the controller converged at the last probe (`terminated_unconverged`); "probe_limit"
//!   only after an unconverged 50th probe (`end_reason_mismatch`).
//! - **STARTED's object**: a known label, the dimensions its family has, finite and positive,
//!   a finite pose with a unit quaternion, a mesh_uri for a mesh (`bad_object`).
//! - **The metadata record** (when present: a robot's recording may lack it, which is a note):
//!   keys `hand`, `controller`, `noise` (`metadata_key_missing`), each key a JSON object, and
//!   `controller.delta` and `.ell` finite and positive where given (`metadata_unparsable`).
//! - **Reading**: damage the reader reports (`damage`) and messages that do not decode
//!   (`undecodable`); a summary the reader could not use is a note.

use std::collections::btree_map::Entry;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

use grasp::contact::{ContactSet, Finger};
use grasp::epsilon::ELL;
use grasp::log::{ControllerEvent, ControllerEventKind, LoggedTrial};
use grasp::math::Real;
use grasp::trial::{EndReason, MAX_PROBES};
use schemas::topics::Topics;

use crate::assemble::{QualityProblem, quality_problem, to_contact};
use crate::error::Error;
use crate::events::{
    ControllerKind, ControllerMsg, EventBody, ObjectMsg, ProbeMsg, TrialKind, TrialMsg,
};
use crate::options::IngestOptions;
use crate::source::{Item, Messages, Seen, Topic, payload_hash};

/// How far a recorded normal's length may be from 1: |‖n‖ − 1| ≤ 1e-3 (a normal written in
/// single precision, or normalised before noise was added, passes; a normal of length 0.9 or
/// a force vector does not).
pub const NORMAL_TOLERANCE: Real = 1e-3;

/// δ when neither `--delta` nor the metadata record gives one (docs/design.md §3).
pub const DEFAULT_DELTA: Real = 1e-2;

/// The messages of one trial that are kept for its check; the rest are counted in a note
/// (a conforming trial has at most 50 probes and a few events per probe).
pub const MAX_TRIAL_MESSAGES: usize = 10_000;

/// What conform reads and how much it lists.
#[derive(Debug, Clone, PartialEq)]
pub struct ConformOptions {
    /// The topics of the recording protocol.
    pub topics: Topics,
    /// δ for the convergence check, over the metadata record's.
    pub delta: Option<Real>,
    /// How many violations of each kind are listed (the counts are complete); default 20.
    pub listed_per_kind: usize,
}

impl Default for ConformOptions {
    fn default() -> Self {
        ConformOptions {
            topics: Topics::default(),
            delta: None,
            listed_per_kind: 20,
        }
    }
}

macro_rules! kinds {
    ($($variant:ident => $name:literal, $what:literal;)*) => {
        /// A kind of violation, with a stable snake_case name (module docs).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Kind {
            $(#[doc = $what] $variant,)*
        }

        impl Kind {
            /// Every kind, in the order of the module docs.
            pub const ALL: &[Kind] = &[$(Kind::$variant,)*];

            /// The stable name (JSON and tables).
            pub fn name(self) -> &'static str {
                match self {
                    $(Kind::$variant => $name,)*
                }
            }

            /// What it means, in a few words.
            pub fn what(self) -> &'static str {
                match self {
                    $(Kind::$variant => $what,)*
                }
            }
        }
    };
}

kinds! {
    NoStarted => "no_started", "A trial has no TrialEvent STARTED.";
    BeforeStarted => "before_started", "A trial's message comes before its STARTED.";
    StartedTwice => "started_twice", "A second STARTED for one trial id.";
    AfterEnded => "after_ended", "A trial's message comes after its ENDED.";
    NotEnded => "not_ended", "A trial has no ENDED before the next trial or the end of the recording.";
    TrialsInterleaved => "trials_interleaved", "A trial's messages resume after another trial's began.";
    ActivatedMissing => "activated_missing", "No ACTIVATED at probe 0.";
    ActivatedWrongProbe => "activated_wrong_probe", "An ACTIVATED names another probe than the next one to come.";
    ActivatedTwice => "activated_twice", "Two ACTIVATED at one probe.";
    ConvergedWrongProbe => "converged_wrong_probe", "A CONVERGED names another probe than the last one published.";
    ConvergedOutsideSegment => "converged_outside_segment", "A CONVERGED while no controller is active.";
    ConvergedOtherSet => "converged_other_set", "A CONVERGED names another contact set than the active one.";
    UnknownEvent => "unknown_event", "An event code that is neither of the two of its message.";
    UnknownContactSet => "unknown_contact_set", "A contact set other than T1, T2, 12, T12.";
    ProbeIndexGap => "probe_index_gap", "A probe index skips ahead (or the first is not 0).";
    ProbeIndexBack => "probe_index_back", "A probe index goes back.";
    ProbeTwice => "probe_twice", "Two different probes with one index.";
    TooManyProbes => "too_many_probes", "More than 50 probes, or an index past 49.";
    FingerMissing => "finger_missing", "A finger of the hand is missing from a probe.";
    FingerTwice => "finger_twice", "A finger appears twice in a probe.";
    UnknownFinger => "unknown_finger", "A finger id other than T=0, 1, 2.";
    PositionNotFinite => "position_not_finite", "A fingertip position that is not finite.";
    NormalNotFinite => "normal_not_finite", "A contact's normal that is not finite.";
    NormalNotUnit => "normal_not_unit", "A contact's normal whose length is not 1.";
    NormalInward => "normal_inward", "A contact's normal that points into the described object.";
    NormalNotZero => "normal_not_zero", "A normal that is not zeros while not in contact.";
    BadNormalForce => "bad_normal_force", "A normal force that is negative or not finite.";
    StampBackwards => "stamp_backwards", "A probe's header stamp is before the previous probe's.";
    ConvergedAboveDelta => "converged_above_delta", "A converged probe where |ε̇| ≥ δ of the recorded ε.";
    UnknownEndReason => "unknown_end_reason", "An end_reason other than terminated, probe_limit, aborted.";
    BadMu0 => "bad_mu0", "A μ0 that is negative, above 1e3 but finite, or −inf.";
    ScoreMismatch => "score_mismatch", "A score that is not max(0, 1 − μ0).";
    TerminatedUnconverged => "terminated_unconverged", "\"terminated\" without a convergence at the last probe.";
    EndReasonMismatch => "end_reason_mismatch", "\"probe_limit\" before the 50th probe, or after a convergence at it.";
    BadObject => "bad_object", "STARTED's object description is not one §2 describes.";
    MetadataKeyMissing => "metadata_key_missing", "The graspbag metadata record lacks hand, controller or noise.";
    MetadataUnparsable => "metadata_unparsable", "A metadata key that is not a JSON object, or a bad controller.delta/ell.";
    Damage => "damage", "Damage the reader reported (a cut, a bad chunk).";
    Undecodable => "undecodable", "A message of a protocol topic that does not decode.";
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One violation: where, of what kind, what was expected and what was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// The kind.
    pub kind: Kind,
    /// The trial; `None` for the recording as a whole (metadata, damage).
    pub trial_id: Option<u32>,
    /// The probe, where one is concerned.
    pub probe_index: Option<u32>,
    /// What §2/§2a asks for there.
    pub expected: String,
    /// What the recording holds.
    pub found: String,
}

impl Violation {
    fn new(
        kind: Kind,
        trial_id: Option<u32>,
        probe_index: Option<u32>,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> Violation {
        Violation {
            kind,
            trial_id,
            probe_index,
            expected: expected.into(),
            found: found.into(),
        }
    }
}

/// What conform found in one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ConformReport {
    /// The recording.
    pub path: PathBuf,
    /// Trials (runs of one trial id) checked.
    pub trials: u64,
    /// Probe messages read (exact repeats excluded).
    pub probes: u64,
    /// δ of the convergence check.
    pub delta: Real,
    /// Where δ came from: "--delta", "metadata" or "default".
    pub delta_source: &'static str,
    /// ℓ of ε (the metadata record's `controller.ell`, else 0.05).
    pub ell: Real,
    /// The violations listed: the first [`ConformOptions::listed_per_kind`] of each kind, in
    /// the order found.
    pub violations: Vec<Violation>,
    /// Every violation, counted by kind (only kinds found).
    pub counts: BTreeMap<Kind, u64>,
    /// What is worth saying but is no violation (no metadata record, repeats dropped, …).
    pub notes: Vec<String>,
}

impl ConformReport {
    /// All violations found.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// Violations found but not listed.
    pub fn unlisted(&self) -> u64 {
        self.total() - self.violations.len() as u64
    }
}

/// Checks one recording (a rosbag2 directory or a bare .mcap file). An error only when it
/// cannot be read at all (not a recording, none of the topics, a schema that lacks a field
/// the protocol needs, not one protocol message that decodes): exit 2; everything else is a
/// violation in the report.
pub fn conform(path: &Path, options: &ConformOptions) -> Result<ConformReport, Error> {
    let ingest_options = IngestOptions::default().with_topics(options.topics.clone());
    let mut messages = Messages::open(path, &ingest_options)?;
    let mut sink = Sink::new(options.listed_per_kind);
    let meta = check_metadata(messages.metadata_record(), &mut sink);
    let (delta, delta_source) = match (options.delta, meta.delta) {
        (Some(d), _) => (d, "--delta"),
        (None, Some(d)) => (d, "metadata"),
        (None, None) => (DEFAULT_DELTA, "default"),
    };
    let ell = meta.ell.unwrap_or(ELL);
    let mut checker = Checker::new(Settings { delta, ell }, sink);
    checker.notes.extend(meta.notes);
    let mut decoded = 0u64;
    let mut first_problem = None;
    while let Some(item) = messages.next_item()? {
        match item {
            Item::Message(m) => match m.decode(path) {
                Ok(body) => {
                    decoded += 1;
                    checker.push(m.topic, m.log_time, &m.data, body);
                }
                Err(d) => {
                    first_problem.get_or_insert_with(|| d.what.clone());
                    checker.sink.push(Violation::new(
                        Kind::Undecodable,
                        None,
                        None,
                        "a message that decodes",
                        d.what,
                    ));
                }
            },
            Item::Damage(d) => {
                first_problem.get_or_insert_with(|| d.what.clone());
                checker.sink.push(Violation::new(
                    Kind::Damage,
                    None,
                    None,
                    "a whole recording",
                    d.what,
                ));
            }
            Item::Warning(w) => checker.notes.push(w),
        }
    }
    // As for ingest (§2): never a verdict on nothing read.
    if decoded == 0 {
        return Err(messages.nothing_decoded(first_problem.as_ref()));
    }
    let checker = checker.finish();
    Ok(ConformReport {
        path: path.to_owned(),
        trials: checker.trials,
        probes: checker.probes,
        delta,
        delta_source,
        ell,
        violations: checker.sink.listed,
        counts: checker.sink.counts,
        notes: checker.notes,
    })
}

/// The violations: listed up to a cap per kind, all counted.
#[derive(Debug)]
pub(crate) struct Sink {
    listed_per_kind: usize,
    listed: Vec<Violation>,
    counts: BTreeMap<Kind, u64>,
}

impl Sink {
    pub(crate) fn new(listed_per_kind: usize) -> Sink {
        Sink {
            listed_per_kind,
            listed: Vec::new(),
            counts: BTreeMap::new(),
        }
    }

    pub(crate) fn push(&mut self, v: Violation) {
        let n = self.counts.entry(v.kind).or_insert(0);
        *n += 1;
        if *n <= self.listed_per_kind as u64 {
            self.listed.push(v);
        }
    }

    /// The kinds found, by name (the tests' view).
    #[cfg(test)]
    pub(crate) fn names(&self) -> Vec<&'static str> {
        self.counts.keys().map(|k| k.name()).collect()
    }
}

/// δ and ℓ of the convergence check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Settings {
    pub delta: Real,
    pub ell: Real,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            delta: DEFAULT_DELTA,
            ell: ELL,
        }
    }
}

/// What the metadata record says that the checks use.
#[derive(Debug, Default)]
pub(crate) struct MetadataSettings {
    pub delta: Option<Real>,
    pub ell: Option<Real>,
    pub notes: Vec<String>,
}

/// The keys every `graspbag` metadata record holds (§2; `simulator` is for simulated sessions
/// only).
const METADATA_KEYS: [&str; 3] = ["hand", "controller", "noise"];

/// Checks the `graspbag` metadata record (module docs) and takes δ and ℓ from it.
pub(crate) fn check_metadata(
    record: Option<&BTreeMap<String, String>>,
    sink: &mut Sink,
) -> MetadataSettings {
    let mut out = MetadataSettings::default();
    let Some(record) = record else {
        out.notes.push(
            "no `graspbag` metadata record (a robot's recording may lack it): δ is --delta or \
             1e-2, and the recording cannot be re-probed"
                .to_owned(),
        );
        return out;
    };
    let bad = |found: String| {
        Violation::new(
            Kind::MetadataUnparsable,
            None,
            None,
            "each key of the `graspbag` metadata record a JSON object (§2)",
            found,
        )
    };
    for key in METADATA_KEYS {
        if !record.contains_key(key) {
            sink.push(Violation::new(
                Kind::MetadataKeyMissing,
                None,
                None,
                format!("key `{key}` in the `graspbag` metadata record (§2)"),
                format!(
                    "keys {}",
                    record.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            ));
        }
    }
    for (key, text) in record {
        match serde_json::from_str::<serde_json::Value>(text) {
            Err(e) => sink.push(bad(format!("`{key}` is not JSON: {e}"))),
            Ok(serde_json::Value::Object(object)) if key == "controller" => {
                for (name, slot) in [("delta", &mut out.delta), ("ell", &mut out.ell)] {
                    match object.get(name) {
                        None => {}
                        Some(v) => match v.as_f64().filter(|x| x.is_finite() && *x > 0.0) {
                            Some(x) => *slot = Some(x),
                            None => sink.push(bad(format!(
                                "controller.{name} = {v}, not a finite positive number"
                            ))),
                        },
                    }
                }
            }
            Ok(serde_json::Value::Object(_)) => {}
            Ok(other) => sink.push(bad(format!(
                "`{key}` is JSON {}, not an object",
                json_kind(&other)
            ))),
        }
    }
    out
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// A message as the checks name it: "probe 3", "ACTIVATED(T1) at probe 0", "ENDED".
fn describe(body: &EventBody) -> String {
    match body {
        EventBody::Probe(p) => format!("probe {}", p.probe_index),
        EventBody::Controller(c) => match c.kind {
            Ok(ControllerKind::Activated) => {
                format!("ACTIVATED({}) at probe {}", c.contact_set, c.probe_index)
            }
            Ok(ControllerKind::Converged) => {
                format!("CONVERGED({}) at probe {}", c.contact_set, c.probe_index)
            }
            Err(code) => format!("ControllerEvent of code {code}"),
        },
        EventBody::Trial(t) => match t.kind {
            Ok(TrialKind::Started) => "STARTED".to_owned(),
            Ok(TrialKind::Ended) => format!("ENDED({})", t.end_reason),
            Err(code) => format!("TrialEvent of code {code}"),
        },
    }
}

/// One trial's messages as kept for its check.
#[derive(Default)]
struct TrialRun {
    trial_id: u32,
    messages: Vec<(u64, EventBody)>,
    seen: Seen,
    repeats: u64,
    cut: u64,
    /// An ENDED has been taken in.
    ended: bool,
}

/// What the stream is in the middle of.
enum Run {
    /// A trial being collected.
    Trial(Box<TrialRun>),
    /// Messages of a trial that was closed before (reported once, not checked again).
    Resumed { trial_id: u32 },
}

impl Run {
    fn trial_id(&self) -> u32 {
        match self {
            Run::Trial(t) => t.trial_id,
            Run::Resumed { trial_id } => *trial_id,
        }
    }
}

/// The streaming check of one recording: messages in, one at a time, in log-time order.
pub(crate) struct Checker {
    settings: Settings,
    pub(crate) sink: Sink,
    pub(crate) notes: Vec<String>,
    run: Option<Run>,
    /// Every trial id closed so far, and whether it had ENDED.
    closed: HashMap<u32, bool>,
    /// The last probe's (stamp, trial, probe), across the recording.
    last_stamp: Option<(i64, u32, u32)>,
    trials: u64,
    probes: u64,
    repeats: u64,
    cut: u64,
}

impl Checker {
    pub(crate) fn new(settings: Settings, sink: Sink) -> Checker {
        Checker {
            settings,
            sink,
            notes: Vec::new(),
            run: None,
            closed: HashMap::new(),
            last_stamp: None,
            trials: 0,
            probes: 0,
            repeats: 0,
            cut: 0,
        }
    }

    /// Takes in the next message (its topic, log time and payload, for dropping exact repeats).
    pub(crate) fn push(&mut self, topic: Topic, log_time: u64, data: &[u8], body: EventBody) {
        let id = body.trial_id();
        let is_started = matches!(&body, EventBody::Trial(t) if t.kind == Ok(TrialKind::Started));
        // Another trial's message ends the run; so does a STARTED after an ENDED (an id used
        // again).
        let ends_run = |r: &Run| match r {
            Run::Trial(t) if t.trial_id == id => is_started && t.ended,
            r => r.trial_id() != id,
        };
        if self.run.as_ref().is_some_and(ends_run) {
            self.close(Some(format!(
                "trial {id}'s {} at log time {log_time}",
                describe(&body)
            )));
        }
        if self.run.is_none() {
            match self.closed.get(&id) {
                Some(&ended) if !is_started => {
                    let (kind, expected) = if ended {
                        (
                            Kind::AfterEnded,
                            "nothing of the trial after its ENDED (§2a)",
                        )
                    } else {
                        (
                            Kind::TrialsInterleaved,
                            "a trial's messages together, from STARTED to ENDED (§2a)",
                        )
                    };
                    self.sink.push(Violation::new(
                        kind,
                        Some(id),
                        probe_of(&body),
                        expected,
                        format!(
                            "{} at log time {log_time}, after another trial's messages",
                            describe(&body)
                        ),
                    ));
                    self.run = Some(Run::Resumed { trial_id: id });
                }
                seen => {
                    if seen.is_some() {
                        self.sink.push(Violation::new(
                            Kind::StartedTwice,
                            Some(id),
                            None,
                            "one STARTED per trial id in a recording (§4)",
                            format!("a second STARTED at log time {log_time}"),
                        ));
                    }
                    self.run = Some(Run::Trial(Box::new(TrialRun {
                        trial_id: id,
                        ..TrialRun::default()
                    })));
                }
            }
        }
        let Some(Run::Trial(run)) = &mut self.run else {
            return;
        };
        let hash = payload_hash(topic, data);
        if run.seen.contains(hash) {
            run.repeats += 1;
            return;
        }
        if run.messages.len() >= MAX_TRIAL_MESSAGES {
            run.cut += 1;
            return;
        }
        run.seen.insert(hash);
        run.ended |= matches!(&body, EventBody::Trial(t) if t.kind == Ok(TrialKind::Ended));
        if let EventBody::Probe(p) = &body {
            self.probes += 1;
            if let Some((stamp, trial, probe)) = self.last_stamp
                && p.stamp_ns < stamp
            {
                self.sink.push(Violation::new(
                    Kind::StampBackwards,
                    Some(id),
                    Some(p.probe_index),
                    format!(
                        "a header stamp at or after {stamp} ns (trial {trial}'s probe {probe})"
                    ),
                    format!("{} ns", p.stamp_ns),
                ));
            }
            self.last_stamp = Some((p.stamp_ns, id, p.probe_index));
        }
        run.messages.push((log_time, body));
    }

    /// Checks the trial being collected; `next` names what came after it (`None`: the end).
    fn close(&mut self, next: Option<String>) {
        match self.run.take() {
            None => {}
            Some(Run::Resumed { .. }) => {}
            Some(Run::Trial(run)) => {
                self.trials += 1;
                self.repeats += run.repeats;
                self.cut += run.cut;
                let ended = check_trial(
                    run.trial_id,
                    &run.messages,
                    next.as_deref(),
                    self.settings,
                    &mut self.sink,
                );
                let was = self.closed.entry(run.trial_id).or_insert(false);
                *was |= ended;
            }
        }
    }

    /// Checks the last trial and says what was dropped.
    pub(crate) fn finish(mut self) -> Checker {
        self.close(None);
        if self.repeats > 0 {
            self.notes.push(format!(
                "{} exact repeats of a message (same topic, same bytes) dropped, as ingest drops them (§4)",
                self.repeats
            ));
        }
        if self.cut > 0 {
            self.notes.push(format!(
                "{} messages past the first {MAX_TRIAL_MESSAGES} of their trial not checked",
                self.cut
            ));
        }
        self
    }
}

fn probe_of(body: &EventBody) -> Option<u32> {
    match body {
        EventBody::Probe(p) => Some(p.probe_index),
        EventBody::Controller(c) => Some(c.probe_index),
        EventBody::Trial(_) => None,
    }
}

/// Checks one trial's messages, in log-time order (module docs); `next` names what followed
/// the trial (`None`: the recording's end). Returns whether it ENDED.
pub(crate) fn check_trial(
    trial_id: u32,
    messages: &[(u64, EventBody)],
    next: Option<&str>,
    settings: Settings,
    sink: &mut Sink,
) -> bool {
    let id = Some(trial_id);
    let mut v = |kind, probe, expected: String, found: String| {
        sink.push(Violation::new(kind, id, probe, expected, found))
    };
    let mut started = false;
    let mut before_started: Option<(u64, String)> = None;
    let mut object: Option<&ObjectMsg> = None;
    let mut ended: Option<&TrialMsg> = None;
    let mut probes: BTreeMap<u32, &ProbeMsg> = BTreeMap::new();
    let mut n_probes = 0usize;
    // The highest probe index published so far.
    let mut last_probe: Option<u32> = None;
    let mut activated: BTreeSet<u32> = BTreeSet::new();
    // The active controller, while a segment is open (between ACTIVATED and CONVERGED).
    let mut open: Option<ContactSet> = None;
    let mut last_event: Option<ControllerEvent> = None;
    let mut events: Vec<ControllerEvent> = Vec::new();

    for (log_time, body) in messages {
        if ended.is_some() {
            v(
                Kind::AfterEnded,
                probe_of(body),
                "nothing of the trial after its ENDED (§2a)".into(),
                format!("{} at log time {log_time}", describe(body)),
            );
            continue;
        }
        let is_started = matches!(body, EventBody::Trial(t) if t.kind == Ok(TrialKind::Started));
        if !started && !is_started && before_started.is_none() {
            before_started = Some((*log_time, describe(body)));
        }
        match body {
            EventBody::Trial(m) => match m.kind {
                Err(code) => v(
                    Kind::UnknownEvent,
                    None,
                    "TrialEvent STARTED=0 or ENDED=1".into(),
                    format!("event code {code} at log time {log_time}"),
                ),
                Ok(TrialKind::Started) => {
                    if started {
                        v(
                            Kind::StartedTwice,
                            None,
                            "one STARTED per trial (§2a)".into(),
                            format!("a second STARTED at log time {log_time}"),
                        );
                    } else {
                        started = true;
                        object = Some(&m.object);
                        if let Some(found) = object_problem(&m.object) {
                            v(
                                Kind::BadObject,
                                None,
                                "an ObjectDescription as §2 describes it".into(),
                                found,
                            );
                        }
                    }
                }
                Ok(TrialKind::Ended) => {
                    ended = Some(m);
                    check_ended(m, &mut v);
                }
            },
            EventBody::Controller(c) => {
                let Some((kind, set)) = controller_event(c, &mut v) else {
                    continue;
                };
                let k = c.probe_index;
                let event = ControllerEvent::new(k, kind, set);
                match kind {
                    ControllerEventKind::Activated => {
                        let next_probe = last_probe.map_or(0, |p| p + 1);
                        let at_convergence = last_event.is_some_and(|e| {
                            e.kind == ControllerEventKind::Converged && e.probe_index == k
                        }) && last_probe == Some(k);
                        if k != next_probe && !at_convergence {
                            v(
                                Kind::ActivatedWrongProbe,
                                Some(k),
                                format!(
                                    "ACTIVATED naming probe {next_probe}, the next probe (§2a)"
                                ),
                                format!("ACTIVATED({set}) at probe {k} at log time {log_time}"),
                            );
                        }
                        if !activated.insert(k) {
                            v(
                                Kind::ActivatedTwice,
                                Some(k),
                                "one ACTIVATED per probe (§2a)".into(),
                                format!("a second ACTIVATED({set}) at probe {k}"),
                            );
                        }
                        open = Some(set);
                    }
                    ControllerEventKind::Converged => {
                        match open {
                            None => v(
                                Kind::ConvergedOutsideSegment,
                                Some(k),
                                "CONVERGED only while a controller is active (after its ACTIVATED, before its CONVERGED)".into(),
                                format!("CONVERGED({set}) at probe {k} with no controller active"),
                            ),
                            Some(active) => {
                                if active != set {
                                    v(
                                        Kind::ConvergedOtherSet,
                                        Some(k),
                                        format!("CONVERGED({active}), the active controller"),
                                        format!("CONVERGED({set})"),
                                    );
                                }
                                if last_probe != Some(k) {
                                    v(
                                        Kind::ConvergedWrongProbe,
                                        Some(k),
                                        match last_probe {
                                            Some(p) => format!("CONVERGED naming probe {p}, the last probe published (§2a)"),
                                            None => "CONVERGED after the probe it names (§2a)".into(),
                                        },
                                        format!("CONVERGED({set}) at probe {k} at log time {log_time}"),
                                    );
                                }
                            }
                        }
                        open = None;
                    }
                }
                last_event = Some(event);
                events.push(event);
            }
            EventBody::Probe(p) => {
                n_probes += 1;
                let k = p.probe_index;
                let next_probe = last_probe.map_or(0, |p| p + 1);
                if let Entry::Vacant(slot) = probes.entry(k) {
                    if k > next_probe {
                        v(
                            Kind::ProbeIndexGap,
                            Some(k),
                            format!("probe {next_probe} (indices 0, 1, 2, …)"),
                            format!("probe {k}"),
                        );
                    } else if k < next_probe {
                        v(
                            Kind::ProbeIndexBack,
                            Some(k),
                            format!("probe {next_probe} (indices 0, 1, 2, …)"),
                            format!("probe {k}"),
                        );
                    }
                    slot.insert(p);
                } else {
                    v(
                        Kind::ProbeTwice,
                        Some(k),
                        "one probe per probe_index (§2a, §4)".into(),
                        format!("a second, different probe {k} at log time {log_time}"),
                    );
                }
                for (kind, found) in probe_problems(p, object) {
                    v(kind, Some(k), kind_expectation(kind), found);
                }
                last_probe = Some(last_probe.map_or(k, |l| l.max(k)));
            }
        }
    }

    // STARTED and ENDED.
    if !started {
        v(
            Kind::NoStarted,
            None,
            "TrialEvent STARTED first (§2a)".into(),
            "no STARTED".into(),
        );
    } else if let Some((t, what)) = before_started {
        v(
            Kind::BeforeStarted,
            None,
            "TrialEvent STARTED first (§2a)".into(),
            format!("{what} at log time {t} before STARTED"),
        );
    }
    if ended.is_none() {
        v(
            Kind::NotEnded,
            None,
            "TrialEvent ENDED last (§2a)".into(),
            match next {
                Some(next) => format!("no ENDED before {next}"),
                None => "no ENDED before the recording ends".into(),
            },
        );
    }
    let max_index = probes.keys().next_back().copied();
    if n_probes > MAX_PROBES as usize || max_index.is_some_and(|k| k >= MAX_PROBES) {
        v(
            Kind::TooManyProbes,
            max_index,
            format!(
                "at most {MAX_PROBES} probes, indices 0–{} (§2a)",
                MAX_PROBES - 1
            ),
            format!(
                "{n_probes} probes, the last index {}",
                max_index.unwrap_or(0)
            ),
        );
    }
    if !probes.is_empty() && !activated.contains(&0) {
        v(
            Kind::ActivatedMissing,
            Some(0),
            "ControllerEvent ACTIVATED naming the first controller at probe 0 (§2a)".into(),
            match events
                .iter()
                .find(|e| e.kind == ControllerEventKind::Activated)
            {
                Some(e) => format!("the first ACTIVATED at probe {}", e.probe_index),
                None => "no ACTIVATED".into(),
            },
        );
    }

    // The readback: segments, the observations at converged probes, the final probe.
    let end = ended.and_then(|m| m.end_reason.parse::<EndReason>().ok());
    let contacts = probes
        .iter()
        .map(|(&k, p)| (k, p.contacts.iter().filter_map(to_contact).collect()))
        .collect();
    let (log, _notes) = LoggedTrial::new(trial_id, None, contacts, events.iter().copied(), end);
    let timeline = &log.timeline;
    let observations = log.observations(settings.ell);
    for seg in timeline.segments().iter().filter(|s| s.converged) {
        let k = seg.last_probe;
        let Some(o) = observations.get(&k) else {
            continue;
        };
        // NaN is not below δ either.
        let below = o.epsilon_dot.abs() < settings.delta;
        if !below {
            v(
                Kind::ConvergedAboveDelta,
                Some(k),
                format!(
                    "|ε̇| < δ = {} at a converged probe (§2a, §3)",
                    settings.delta
                ),
                format!(
                    "ε̇ = {} (ε = {}, controller {})",
                    o.epsilon_dot, o.epsilon, seg.contact_set
                ),
            );
        }
    }
    let last = timeline.last_probe();
    if let Some(last_event) = events.last()
        && last_event.kind == ControllerEventKind::Activated
        && last.is_none_or(|l| last_event.probe_index > l)
        && ended.is_some()
        && end != Some(EndReason::Aborted)
    {
        v(
            Kind::ActivatedWrongProbe,
            Some(last_event.probe_index),
            format!(
                "probe {} under the controller it activated (or ENDED \"aborted\")",
                last_event.probe_index
            ),
            format!(
                "ENDED after probe {}",
                last.map_or("none".into(), |l| l.to_string())
            ),
        );
    }
    match end {
        Some(EndReason::Terminated) if !last.is_some_and(|l| timeline.converged_at(l)) => v(
            Kind::TerminatedUnconverged,
            last,
            "\"terminated\" only at a probe where the controller converged (§2a)".into(),
            match last {
                Some(l) => format!("\"terminated\" after probe {l}, which did not converge"),
                None => "\"terminated\" without a probe".into(),
            },
        ),
        Some(EndReason::ProbeLimit) => {
            let fiftieth = MAX_PROBES - 1;
            if last != Some(fiftieth) {
                v(
                    Kind::EndReasonMismatch,
                    last,
                    format!("\"probe_limit\" only after the 50th probe (probe_index {fiftieth})"),
                    format!(
                        "\"probe_limit\" after probe {}",
                        last.map_or("none".into(), |l| l.to_string())
                    ),
                );
            } else if timeline.converged_at(fiftieth) {
                v(
                    Kind::EndReasonMismatch,
                    last,
                    "\"terminated\": the controller converged at the 50th probe (§2a)".into(),
                    "\"probe_limit\"".into(),
                );
            }
        }
        _ => {}
    }
    ended.is_some()
}

/// A controller event's kind and set; `None` (with its violation) when either is unknown.
fn controller_event(
    c: &ControllerMsg,
    v: &mut impl FnMut(Kind, Option<u32>, String, String),
) -> Option<(ControllerEventKind, ContactSet)> {
    let k = c.probe_index;
    let kind = match c.kind {
        Ok(ControllerKind::Activated) => ControllerEventKind::Activated,
        Ok(ControllerKind::Converged) => ControllerEventKind::Converged,
        Err(code) => {
            v(
                Kind::UnknownEvent,
                Some(k),
                "ControllerEvent ACTIVATED=0 or CONVERGED=1".into(),
                format!("event code {code}"),
            );
            return None;
        }
    };
    match c.contact_set.parse::<ContactSet>() {
        Ok(set) => Some((kind, set)),
        Err(_) => {
            v(
                Kind::UnknownContactSet,
                Some(k),
                "contact set \"T1\", \"T2\", \"12\" or \"T12\"".into(),
                format!("{kind}({:?})", c.contact_set),
            );
            None
        }
    }
}

/// ENDED's end_reason, μ0 and score (module docs).
fn check_ended(m: &TrialMsg, v: &mut impl FnMut(Kind, Option<u32>, String, String)) {
    if m.end_reason.parse::<EndReason>().is_err() {
        v(
            Kind::UnknownEndReason,
            None,
            "end_reason \"terminated\", \"probe_limit\" or \"aborted\"".into(),
            format!("{:?}", m.end_reason),
        );
    }
    let (mu0, score) = (m.mu0, m.score);
    match quality_problem(mu0, score) {
        Some(QualityProblem::Mu0Out) => v(
            Kind::BadMu0,
            None,
            "μ0 NaN (not computed), +inf (infinite) or in [0, 1e3] (§2, §3)".into(),
            format!("μ0 = {mu0:e}"),
        ),
        Some(QualityProblem::ScoreOut) => v(
            Kind::ScoreMismatch,
            None,
            "a score NaN or in [0, 1], max(0, 1 − μ0) (§3)".into(),
            format!("score = {score}"),
        ),
        Some(QualityProblem::ScoreMismatch { derived }) => v(
            Kind::ScoreMismatch,
            None,
            format!("score max(0, 1 − μ0) = {derived} for μ0 = {mu0}"),
            format!("score = {score}"),
        ),
        None if mu0.is_nan() && !score.is_nan() => v(
            Kind::ScoreMismatch,
            None,
            "score NaN when μ0 is NaN (not computed), else a μ0 beside the score".into(),
            format!("score = {score} beside μ0 NaN"),
        ),
        None => {}
    }
}

/// What a probe's problem of `kind` should have been.
fn kind_expectation(kind: Kind) -> String {
    match kind {
        Kind::FingerMissing | Kind::FingerTwice | Kind::UnknownFinger => {
            "one contact for each finger T=0, 1, 2 (§2a)".into()
        }
        Kind::PositionNotFinite => "a finite fingertip position".into(),
        Kind::NormalNotFinite => "a finite normal at a contact".into(),
        Kind::NormalNotUnit => format!("a unit normal, |‖n‖ − 1| ≤ {NORMAL_TOLERANCE:e} (§2)"),
        Kind::NormalInward => "an outward normal, n · (p − c) > 0 for the object's origin c".into(),
        Kind::NormalNotZero => "a zero normal when not in contact (§2)".into(),
        Kind::BadNormalForce => "a finite, non-negative normal force".into(),
        other => other.what().into(),
    }
}

/// The problems of one probe's contacts (module docs): fingers, positions, normals, forces;
/// `object` is the trial's STARTED object, for the outward check.
pub(crate) fn probe_problems(p: &ProbeMsg, object: Option<&ObjectMsg>) -> Vec<(Kind, String)> {
    let mut out = Vec::new();
    let mut count = [0u32; 3];
    let centre = object
        .filter(|o| matches!(o.label.as_str(), "cylinder" | "cube" | "prism"))
        .map(|o| [o.pose[0], o.pose[1], o.pose[2]])
        .filter(|c| c.iter().all(|x| x.is_finite()));
    for c in &p.contacts {
        let name = match Finger::from_id(c.finger) {
            Some(f) => {
                count[f.index()] += 1;
                format!("finger {}", finger_name(f))
            }
            None => {
                out.push((Kind::UnknownFinger, format!("finger id {}", c.finger)));
                format!("finger id {}", c.finger)
            }
        };
        if !c.position.iter().all(|x| x.is_finite()) {
            out.push((
                Kind::PositionNotFinite,
                format!("{name}: position {:?}", c.position),
            ));
        }
        let n = c.normal;
        let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if c.in_contact {
            if !n.iter().all(|x| x.is_finite()) {
                out.push((Kind::NormalNotFinite, format!("{name}: normal {n:?}")));
            } else if (length - 1.0).abs() > NORMAL_TOLERANCE {
                out.push((
                    Kind::NormalNotUnit,
                    format!("{name}: normal {n:?} of length {length}"),
                ));
            } else if let Some(centre) = centre
                && c.position.iter().all(|x| x.is_finite())
            {
                let outward: Real = (0..3).map(|i| n[i] * (c.position[i] - centre[i])).sum();
                if outward <= 0.0 {
                    out.push((
                        Kind::NormalInward,
                        format!(
                            "{name}: normal {n:?} at {:?}, n · (p − c) = {outward:e}",
                            c.position
                        ),
                    ));
                }
            }
        } else if n != [0.0; 3] {
            out.push((
                Kind::NormalNotZero,
                format!("{name}: not in contact, normal {n:?}"),
            ));
        }
        if !(c.normal_force.is_finite() && c.normal_force >= 0.0) {
            out.push((
                Kind::BadNormalForce,
                format!("{name}: normal_force {}", c.normal_force),
            ));
        }
    }
    for f in Finger::ALL {
        match count[f.index()] {
            0 => out.push((
                Kind::FingerMissing,
                format!("no contact of finger {}", finger_name(f)),
            )),
            1 => {}
            n => out.push((
                Kind::FingerTwice,
                format!("{n} contacts of finger {}", finger_name(f)),
            )),
        }
    }
    out
}

/// A finger as §2 names it: T, 1, 2.
fn finger_name(f: Finger) -> &'static str {
    match f {
        Finger::T => "T",
        Finger::F1 => "1",
        Finger::F2 => "2",
    }
}

/// What is wrong with a STARTED object description, if anything (module docs).
pub(crate) fn object_problem(o: &ObjectMsg) -> Option<String> {
    let dims = match o.label.as_str() {
        "cylinder" => Some(2),
        "cube" => Some(3),
        "prism" => Some(4),
        "mesh" | "" => None,
        other => return Some(format!("label {other:?}")),
    };
    if let Some(n) = dims
        && (o.dimensions.len() != n || !o.dimensions.iter().all(|d| d.is_finite() && *d > 0.0))
    {
        return Some(format!(
            "{} with dimensions {:?} ({n} finite positive expected)",
            o.label, o.dimensions
        ));
    }
    if o.label == "mesh" && o.mesh_uri.is_empty() {
        return Some("a mesh without mesh_uri".into());
    }
    // An unknown object's pose is no one's business.
    let q = &o.pose[3..];
    let norm = q.iter().map(|x| x * x).sum::<Real>().sqrt();
    if !o.label.is_empty() && (!o.pose.iter().all(|x| x.is_finite()) || (norm - 1.0).abs() > 1e-6) {
        return Some(format!(
            "pose {:?} (a finite position and unit quaternion expected)",
            o.pose
        ));
    }
    None
}

#[cfg(test)]
mod tests;

//! The run time over JSON lines, for any language (`graspbag drive`; docs/design.md §7): one
//! output line per input line.
//!
//! Input lines:
//!
//! ```text
//! {"begin": {"trial_id": N, "object": {…}, "seed": S, "first_controller": "T1"|"T2"|"12"|"T12"}}
//! {"probe": {"trial_id": N, "probe_index": k, "contacts": [{"finger": "T"|"1"|"2",
//!            "in_contact": true, "position": [x,y,z], "normal": [x,y,z], "normal_force": f}, …]}}
//! ```
//!
//! `object` (an ObjectDescription as in §2), `seed` and `first_controller` are optional. `seed`
//! is the session's seed, as `graspbag simulate --seed` takes it (default: the driver's); the
//! trial's policy seed is derived from it and the trial id ([`TrialContext::in_session`]), so a
//! policy driven with a session's seed chooses what it chose in that session.
//!
//! A begin line answers `{"trial_id", "first_controller", "events": [STARTED, ACTIVATED]}`; a
//! probe line `{"trial_id", "probe_index", "epsilon", "epsilon_dot", "converged", "action",
//! "switch_to", "contact_set", "commands", "events", "fallbacks"}` — `epsilon` and
//! `epsilon_dot` null when undefined, `action` "keep" | "switch" | "terminate" (null after the
//! last probe), `switch_to` the new contact set of a switch, `contact_set` the set active after
//! the action, `commands` {finger: [dx, dy, dz]} (metres, hand frame) for its enlisted fingers,
//! `fallbacks` the policy's fallbacks so far. Each event has `topic`, `event`, `probe_index`,
//! and `contact_set` (ACTIVATED, CONVERGED), `end_reason`, `mu0` (null when infinite) and
//! `score` (ENDED), `object` (STARTED, when the begin line gave one). The probe that ends the
//! trial carries ENDED, with μ0 and score of the measured contacts of the final grasp.
//!
//! A line that is not one of these, or out of order (a probe of another trial, a probe index
//! other than the next), answers `{"error": "…", "line": n}` and abandons the running trial;
//! the driver goes on with the next begin. Nothing panics.

use std::collections::BTreeMap;

use grasp::contact::{Contact, ContactSet, Finger};
use grasp::math::{Point, Real, Vector};
use grasp::trial::{Action, TrialContext};
use serde::{Deserialize, Serialize};

use crate::trial::{Event, Runtime, RuntimePolicy, StepError};

/// The topic of TrialEvent messages (docs/design.md §2's default).
pub const TRIAL_TOPIC: &str = "/grasp/trial";
/// The topic of ControllerEvent messages (docs/design.md §2's default).
pub const CONTROLLER_TOPIC: &str = "/grasp/controller";
/// The most contacts a probe line may list (a hand has three fingers; a few more are refused
/// by count, not by allocation).
pub const MAX_CONTACTS: usize = 16;

/// A finger's name on the wire (and in the C API's messages): "T", "1", "2".
pub fn finger_name(finger: Finger) -> &'static str {
    match finger {
        Finger::T => "T",
        Finger::F1 => "1",
        Finger::F2 => "2",
    }
}

/// One input line.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Input {
    /// Begin a trial.
    Begin(Begin),
    /// One probe of the running trial.
    Probe(Probe),
}

/// A begin line's fields.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Begin {
    /// The trial.
    pub trial_id: u32,
    /// The object, echoed in STARTED.
    #[serde(default)]
    pub object: Option<serde_json::Value>,
    /// The session's seed (module docs).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Imposes the first controller.
    #[serde(default)]
    pub first_controller: Option<ContactSet>,
}

/// A probe line's fields.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probe {
    /// The trial.
    pub trial_id: u32,
    /// The probe's index.
    pub probe_index: u32,
    /// Every finger's contact.
    pub contacts: Vec<WireContact>,
}

/// One finger's contact on the wire.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireContact {
    /// "T", "1" or "2".
    pub finger: WireFinger,
    /// Whether the finger touches.
    pub in_contact: bool,
    /// Position (metres, hand frame).
    pub position: [Real; 3],
    /// Outward normal.
    pub normal: [Real; 3],
    /// Normal force (N).
    #[serde(default)]
    pub normal_force: Real,
}

/// A finger named "T", "1" or "2".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WireFinger {
    /// The thumb.
    #[serde(rename = "T")]
    T,
    /// Finger 1.
    #[serde(rename = "1")]
    F1,
    /// Finger 2.
    #[serde(rename = "2")]
    F2,
}

impl From<WireFinger> for Finger {
    fn from(f: WireFinger) -> Finger {
        match f {
            WireFinger::T => Finger::T,
            WireFinger::F1 => Finger::F1,
            WireFinger::F2 => Finger::F2,
        }
    }
}

impl From<Finger> for WireFinger {
    fn from(f: Finger) -> WireFinger {
        match f {
            Finger::T => WireFinger::T,
            Finger::F1 => WireFinger::F1,
            Finger::F2 => WireFinger::F2,
        }
    }
}

impl From<WireContact> for Contact {
    fn from(c: WireContact) -> Contact {
        Contact {
            finger: c.finger.into(),
            in_contact: c.in_contact,
            position: Point::from(c.position),
            normal: Vector::from(c.normal),
            normal_force: c.normal_force,
        }
    }
}

impl From<&Contact> for WireContact {
    fn from(c: &Contact) -> WireContact {
        WireContact {
            finger: c.finger.into(),
            in_contact: c.in_contact,
            position: c.position.coords.into(),
            normal: c.normal.into(),
            normal_force: c.normal_force,
        }
    }
}

/// An event on the wire.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WireEvent {
    /// The topic it is published on.
    pub topic: &'static str,
    /// "STARTED", "ACTIVATED", "CONVERGED" or "ENDED".
    pub event: &'static str,
    /// The probe it refers to (0 for STARTED).
    pub probe_index: u32,
    /// ACTIVATED, CONVERGED: the contact set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_set: Option<ContactSet>,
    /// ENDED: how the trial ended.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_reason: Option<&'static str>,
    /// ENDED: μ0, null when infinite.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu0: Option<Option<Real>>,
    /// ENDED: the score, null when not computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<Option<Real>>,
    /// STARTED: the object the begin line gave.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object: Option<serde_json::Value>,
}

impl WireEvent {
    /// The wire form of `event`.
    pub fn of(event: &Event) -> WireEvent {
        let blank = |topic, probe_index| WireEvent {
            topic,
            event: event.name(),
            probe_index,
            contact_set: None,
            end_reason: None,
            mu0: None,
            score: None,
            object: None,
        };
        match *event {
            Event::Started { .. } => blank(TRIAL_TOPIC, 0),
            Event::Activated {
                probe_index,
                contact_set,
            }
            | Event::Converged {
                probe_index,
                contact_set,
            } => WireEvent {
                contact_set: Some(contact_set),
                ..blank(CONTROLLER_TOPIC, probe_index)
            },
            Event::Ended {
                probe_index,
                end_reason,
                mu0,
                score,
                ..
            } => WireEvent {
                end_reason: Some(end_reason.as_str()),
                mu0: Some(mu0),
                score: Some(score.is_finite().then_some(score)),
                ..blank(TRIAL_TOPIC, probe_index)
            },
        }
    }
}

/// The answer to a begin line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BeginReply {
    /// The trial.
    pub trial_id: u32,
    /// The first controller.
    pub first_controller: ContactSet,
    /// STARTED and ACTIVATED.
    pub events: Vec<WireEvent>,
}

/// The answer to a probe line (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepReply {
    /// The trial.
    pub trial_id: u32,
    /// The probe.
    pub probe_index: u32,
    /// ε of the active controller; null when undefined.
    pub epsilon: Option<Real>,
    /// ε̇; null when undefined.
    pub epsilon_dot: Option<Real>,
    /// |ε̇| < δ.
    pub converged: bool,
    /// "keep", "switch" or "terminate"; null after the last probe.
    pub action: Option<&'static str>,
    /// The new contact set of a switch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub switch_to: Option<ContactSet>,
    /// The contact set active after the action.
    pub contact_set: ContactSet,
    /// Finger name → [dx, dy, dz] (metres, hand frame).
    pub commands: BTreeMap<&'static str, [Real; 3]>,
    /// The events to publish.
    pub events: Vec<WireEvent>,
    /// The policy's fallbacks so far.
    pub fallbacks: u64,
}

/// An error line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorReply {
    /// What is wrong.
    pub error: String,
    /// The input line's number (1-based).
    pub line: u64,
}

/// One answer line.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Reply {
    /// To a begin line.
    Begun(BeginReply),
    /// To a probe line.
    Step(StepReply),
    /// To a bad line.
    Error(ErrorReply),
}

/// Runs the run time over input lines (module docs).
#[derive(Debug)]
pub struct Driver {
    runtime: Runtime<RuntimePolicy>,
    seed: u64,
    /// The running trial and its next probe.
    running: Option<(u32, u32)>,
    lines: u64,
}

fn finite(x: Real) -> Option<Real> {
    x.is_finite().then_some(x)
}

impl Driver {
    /// A driver of `runtime`, with `seed` the session seed of begin lines that give none.
    pub fn new(runtime: Runtime<RuntimePolicy>, seed: u64) -> Driver {
        Driver {
            runtime,
            seed,
            running: None,
            lines: 0,
        }
    }

    /// An error line for the next input line, which could not be read as text (`what`): it
    /// abandons the running trial like any other refusal.
    pub fn refuse(&mut self, what: String) -> Reply {
        self.lines += 1;
        self.running = None;
        Reply::Error(ErrorReply {
            error: what,
            line: self.lines,
        })
    }

    /// The answer to the next input line.
    pub fn handle(&mut self, line: &str) -> Reply {
        self.lines += 1;
        let at = self.lines;
        match self.answer(line) {
            Ok(reply) => reply,
            Err(error) => {
                self.running = None;
                Reply::Error(ErrorReply { error, line: at })
            }
        }
    }

    fn answer(&mut self, line: &str) -> Result<Reply, String> {
        let input: Input = serde_json::from_str(line).map_err(|e| e.to_string())?;
        match input {
            Input::Begin(begin) => {
                let trial_id = begin.trial_id;
                let reply = self::begin(&mut self.runtime, begin, self.seed);
                self.running = Some((trial_id, 0));
                Ok(Reply::Begun(reply))
            }
            Input::Probe(probe) => {
                let Some((trial_id, next)) = self.running else {
                    return Err(format!(
                        "probe {} of trial {}: no trial is running (begin one first)",
                        probe.probe_index, probe.trial_id
                    ));
                };
                if probe.trial_id != trial_id || probe.probe_index != next {
                    return Err(format!(
                        "probe {} of trial {}: expected probe {next} of trial {trial_id}",
                        probe.probe_index, probe.trial_id
                    ));
                }
                if probe.contacts.len() > MAX_CONTACTS {
                    return Err(format!(
                        "probe {next} of trial {trial_id}: {} contacts, more than {MAX_CONTACTS}",
                        probe.contacts.len()
                    ));
                }
                let contacts: Vec<Contact> = probe.contacts.iter().map(|&c| c.into()).collect();
                let reply =
                    step(&mut self.runtime, trial_id, &contacts).map_err(|e| e.to_string())?;
                let ended = reply.events.iter().any(|e| e.event == "ENDED");
                self.running = (!ended).then_some((trial_id, next + 1));
                Ok(Reply::Step(reply))
            }
        }
    }
}

/// Begins the trial of `begin` on `runtime` and answers it: `begin.seed` (else `default_seed`)
/// is the session's seed (module docs), `begin.object` goes into STARTED. What a begin line
/// does, for the bindings too.
pub fn begin(runtime: &mut Runtime<RuntimePolicy>, begin: Begin, default_seed: u64) -> BeginReply {
    let seed = begin.seed.unwrap_or(default_seed);
    let context = TrialContext::in_session(seed, begin.trial_id);
    let begun = runtime.begin(begin.trial_id, context.seed, begin.first_controller);
    let mut events: Vec<WireEvent> = begun.events.iter().map(WireEvent::of).collect();
    events[0].object = begin.object;
    BeginReply {
        trial_id: begin.trial_id,
        first_controller: begun.contact_set,
        events,
    }
}

/// The next probe of trial `trial_id` (the one running on `runtime`), every finger's measured
/// contact, and its answer; when the probe ends the trial, the trial is finished with μ0 and
/// score of the measured contacts, and ENDED comes last among the events. What a probe line
/// does once it is known to be in order, for the bindings too.
pub fn step(
    runtime: &mut Runtime<RuntimePolicy>,
    trial_id: u32,
    contacts: &[Contact],
) -> Result<StepReply, StepError> {
    let out = runtime.step(contacts)?;
    let mut events: Vec<WireEvent> = out.events.iter().map(WireEvent::of).collect();
    if out.end.is_some() {
        let outcome = runtime.finish(None)?;
        events.push(WireEvent::of(&Runtime::<RuntimePolicy>::ended(&outcome)));
    }
    let o = &out.observation;
    Ok(StepReply {
        trial_id,
        probe_index: o.probe_index,
        epsilon: finite(o.epsilon),
        epsilon_dot: finite(o.epsilon_dot),
        converged: o.converged,
        action: out.action.map(|a| match a {
            Action::Keep => "keep",
            Action::Switch(_) => "switch",
            Action::Terminate => "terminate",
        }),
        switch_to: match out.action {
            Some(Action::Switch(c)) => Some(c),
            _ => None,
        },
        contact_set: out.contact_set,
        commands: out
            .commands
            .iter()
            .map(|d| (finger_name(d.finger), d.displacement.into()))
            .collect(),
        events,
        fallbacks: runtime.policy().fallbacks().total(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::PolicyFile;

    fn contact(finger: &str, a: f64) -> String {
        format!(
            r#"{{"finger": "{finger}", "in_contact": true, "position": [{}, {}, 0.0],
               "normal": [{}, {}, 0.0], "normal_force": 0.07}}"#,
            0.03 * a.cos(),
            0.03 * a.sin(),
            a.cos(),
            a.sin()
        )
    }

    fn probe(trial: u32, k: u32) -> String {
        format!(
            r#"{{"probe": {{"trial_id": {trial}, "probe_index": {k}, "contacts": [{}, {}, {}]}}}}"#,
            contact("T", -1.4),
            contact("1", 1.2),
            contact("2", 2.0)
        )
        .replace('\n', " ")
    }

    #[test]
    fn a_trial_runs_to_its_end_and_bad_lines_get_numbered_errors() {
        let mut d = Driver::new(
            Runtime::new(RuntimePolicy::by_name("always:T12").unwrap()),
            3,
        );
        let Reply::Begun(b) =
            d.handle(r#"{"begin": {"trial_id": 4, "object": {"label": "cube"}}}"#)
        else {
            panic!("not begun")
        };
        assert_eq!(b.first_controller, ContactSet::T12);
        assert_eq!(
            b.events[0].object,
            Some(serde_json::json!({"label": "cube"}))
        );
        let mut ended = false;
        let mut lines = 1;
        for k in 0..50 {
            lines += 1;
            match d.handle(&probe(4, k)) {
                Reply::Step(s) => {
                    assert_eq!(s.probe_index, k);
                    if s.events.iter().any(|e| e.event == "ENDED") {
                        ended = true;
                        break;
                    }
                }
                other => panic!("{other:?}"),
            }
        }
        assert!(ended, "the trial ends by probe 49");
        // The same contacts again: ε̇ = 0 at the second probe, which converges and terminates.
        assert_eq!(lines, 3);
        let Reply::Error(e) = d.handle(&probe(4, 9)) else {
            panic!("a probe after the end")
        };
        assert!(e.error.contains("no trial is running"), "{}", e.error);
        for bad in [
            "",
            "{",
            r#"{"begin": {}}"#,
            r#"{"probe": {"trial_id": 1}}"#,
            "[1]",
        ] {
            let Reply::Error(e) = d.handle(bad) else {
                panic!("{bad:?} accepted")
            };
            assert!(!e.error.is_empty());
        }
        let Reply::Error(e) = d.handle(r#"{"nope": 1}"#) else {
            panic!()
        };
        assert_eq!(e.line, lines + 1 + 5 + 1);
    }

    #[test]
    #[allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly
    fn a_policy_spec_is_a_built_in_or_a_policy_file() {
        for name in ["native", "explore", "always:T1", "builtin:always:12"] {
            assert!(Runtime::load(name).is_ok(), "{name}");
        }
        let e = Runtime::load("builtin:nope").unwrap_err().to_string();
        assert!(
            e.contains("builtin:nope") && e.contains("always:T12"),
            "{e}"
        );
        let e = Runtime::load("/nonexistent/policy.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/nonexistent/policy.json: "), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.json");
        let mut file = PolicyFile::always(ContactSet::T2);
        let settings = grasp::controller::ControllerSettings {
            delta: 0.02,
            ..Default::default()
        };
        file = file.with_controller(settings);
        std::fs::write(&path, file.to_json()).unwrap();
        let runtime = Runtime::load(path.to_str().unwrap()).unwrap();
        assert_eq!(runtime.settings().delta, 0.02);
        std::fs::write(&path, "{").unwrap();
        let e = Runtime::load(path.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("policy.json: invalid JSON"), "{e}");
    }
}

//! The trial log: the recording protocol (docs/design.md §2a) read back, once.
//!
//! A recorder publishes, per trial, the probes and the controller events (ACTIVATED, CONVERGED);
//! everything downstream — ingest's tables, offline learning, replay, the re-prober — needs the
//! same few answers from them, and this module is the only place that gives them:
//!
//! - **Segments** ([`Timeline::from_events`]): which controller was active at which probe, and
//!   whether it converged (the segment rules of docs/design.md §4).
//! - **Observations** ([`LoggedTrial::observation`]): ε of the active controller's enlisted
//!   fingers from the recorded contacts, ε̇ within the segment, `converged` from the events.
//! - **The log's choice** after probe k ([`Timeline::choice_after`]), or why it has none
//!   ([`NoChoice`]).
//! - **Legality** of an action at an observation ([`legal`]).
//!
//! The rules, in order (events taken in (probe_index, log time) order):
//!
//! 1. An event that names no recorded probe is dropped ([`EventNote::NoSuchProbe`]).
//! 2. ACTIVATED at k makes probe k the first probe of a new segment. Two ACTIVATED at one k: the
//!    later wins ([`EventNote::ActivatedTwice`]).
//! 3. CONVERGED at k closes the open segment at k, converged. One with no open segment is dropped
//!    ([`EventNote::ConvergedOutside`]); one naming another contact set than the active one
//!    still closes it ([`EventNote::ConvergedOtherSet`]).
//! 4. **When an ACTIVATED names the same probe k as the CONVERGED before it, the new segment owns
//!    probe k and the old one ends at k − 1, converged**: the observation at k − 1 is the
//!    converged one, and the log's choice after k − 1 is the switch. (A recorder that publishes
//!    the switch at the probe where it decided it, rather than at the next, is read as if the
//!    old controller had converged one probe earlier; probe k, measured under the new
//!    controller's first command, belongs to the new one.)
//! 5. Otherwise a segment ends at the probe before the next ACTIVATED (even when that probe was
//!    not recorded), or at the trial's last probe.
//! 6. Probes in no segment (before the first ACTIVATED, or idle between a CONVERGED and the next
//!    ACTIVATED) are observations of no controller.
//!
//! The log's choice after probe k is `Switch(X)` when the segment of X starts at k + 1,
//! `Keep` when probe k + 1 is in k's segment, `Terminate` when k is the trial's last probe and
//! the trial ended "terminated" before the 50th probe; otherwise there is none to read, and
//! [`NoChoice`] says why. Offline learning, which needs no observation at every probe, may read
//! across a gap in the log ([`Timeline::choice_across_gaps`]); replay, which must, may not.
//!
//! ```
//! use grasp::contact::ContactSet;
//! use grasp::log::{ControllerEvent, ControllerEventKind::*, Timeline};
//! use grasp::trial::{Action, EndReason};
//! // T1 from probe 0, converged at 2, then T12 from probe 3; terminated after probe 4.
//! let events = [
//!     ControllerEvent::new(0, Activated, ContactSet::T1),
//!     ControllerEvent::new(2, Converged, ContactSet::T1),
//!     ControllerEvent::new(3, Activated, ContactSet::T12),
//! ];
//! let (timeline, notes) = Timeline::from_events(0..5, events, Some(EndReason::Terminated));
//! assert!(notes.is_empty());
//! assert_eq!(timeline.choice_after(1), Ok(Action::Keep));
//! assert_eq!(timeline.choice_after(2), Ok(Action::Switch(ContactSet::T12)));
//! assert_eq!(timeline.choice_after(4), Ok(Action::Terminate));
//! ```

use std::collections::BTreeMap;
use std::fmt;

use crate::contact::{Contact, ContactSet};
use crate::epsilon::epsilon_of;
use crate::math::Real;
use crate::trial::{
    Action, EndReason, MAX_PROBES, ObjectInfo, Observation, ReprobeError, Step, TrialRecord,
};

/// `ControllerEvent.event`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerEventKind {
    /// ACTIVATED: probe_index is the first probe under the controller.
    Activated,
    /// CONVERGED: probe_index is the probe at which it declared |ε̇| < δ.
    Converged,
}

impl fmt::Display for ControllerEventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ControllerEventKind::Activated => "ACTIVATED",
            ControllerEventKind::Converged => "CONVERGED",
        })
    }
}

/// One controller event as logged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerEvent {
    /// The probe it names.
    pub probe_index: u32,
    /// ACTIVATED or CONVERGED.
    pub kind: ControllerEventKind,
    /// The controller's contact set.
    pub contact_set: ContactSet,
}

impl ControllerEvent {
    /// An event.
    pub fn new(probe_index: u32, kind: ControllerEventKind, contact_set: ContactSet) -> Self {
        ControllerEvent {
            probe_index,
            kind,
            contact_set,
        }
    }
}

/// One controller's stretch of a trial: a row of the segments table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// The controller's contact set.
    pub contact_set: ContactSet,
    /// Its ACTIVATED probe.
    pub first_probe: u32,
    /// Its CONVERGED probe, the probe before the next ACTIVATED, or the trial's last probe
    /// (rule 4 moves it one back).
    pub last_probe: u32,
    /// It ended with a CONVERGED.
    pub converged: bool,
}

impl Segment {
    /// Whether probe `k` is in the segment.
    pub fn contains(&self, k: u32) -> bool {
        self.first_probe <= k && k <= self.last_probe
    }
}

/// An event the segment rules dropped or took on trust (the caller words it as a warning).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventNote {
    /// An event names a probe the log does not have: dropped.
    NoSuchProbe {
        /// The event.
        event: ControllerEvent,
    },
    /// Two ACTIVATED at one probe: the earlier is dropped.
    ActivatedTwice {
        /// The probe.
        probe_index: u32,
        /// The dropped one's set.
        dropped: ContactSet,
        /// The kept one's set.
        kept: ContactSet,
    },
    /// A CONVERGED while no segment is open: dropped.
    ConvergedOutside {
        /// The event.
        event: ControllerEvent,
    },
    /// A CONVERGED naming another set than the active controller's: taken as its convergence.
    ConvergedOtherSet {
        /// The event.
        event: ControllerEvent,
        /// The active controller's set.
        active: ContactSet,
    },
}

impl fmt::Display for EventNote {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EventNote::NoSuchProbe { event } => write!(
                f,
                "{}({}) at probe {} names no recorded probe; dropped",
                event.kind, event.contact_set, event.probe_index
            ),
            EventNote::ActivatedTwice {
                probe_index,
                dropped,
                kept,
            } => write!(
                f,
                "two ACTIVATED at probe {probe_index} ({dropped}, then {kept}); the earlier is dropped"
            ),
            EventNote::ConvergedOutside { event } => write!(
                f,
                "CONVERGED({}) at probe {} is outside any segment; dropped",
                event.contact_set, event.probe_index
            ),
            EventNote::ConvergedOtherSet { event, active } => write!(
                f,
                "CONVERGED({}) at probe {} while {active} is active; taken as its convergence",
                event.contact_set, event.probe_index
            ),
        }
    }
}

/// Why the log has no choice after a probe to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoChoice {
    /// The probe is the 50th: no action is asked after it.
    LastProbe,
    /// The probe is not in the log, or no controller is active at it.
    NotObserved {
        /// The probe.
        probe_index: u32,
    },
    /// The next probe is missing from the log, though later ones are there.
    Missing {
        /// The missing probe.
        probe_index: u32,
    },
    /// The next probe is in the log but no controller is active at it (idle after a CONVERGED).
    Idle {
        /// The idle probe.
        probe_index: u32,
    },
    /// The log ends after the probe without a Terminate: it ended otherwise, or has no ENDED.
    Ended {
        /// The probe.
        after_probe: u32,
        /// How it ended; `None` without ENDED.
        end_reason: Option<EndReason>,
    },
}

impl fmt::Display for NoChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NoChoice::LastProbe => f.write_str("no action is asked after the 50th probe"),
            NoChoice::NotObserved { probe_index } => {
                write!(f, "no controller is active at probe {probe_index}")
            }
            NoChoice::Missing { probe_index } => {
                write!(f, "probe {probe_index} is missing from the log")
            }
            NoChoice::Idle { probe_index } => write!(
                f,
                "no controller is active at probe {probe_index} (the log idles after a CONVERGED)"
            ),
            NoChoice::Ended {
                after_probe,
                end_reason: Some(reason),
            } => write!(
                f,
                "the log ends after probe {after_probe} ({reason}) without a choice to compare with"
            ),
            NoChoice::Ended {
                after_probe,
                end_reason: None,
            } => write!(
                f,
                "the log ends after probe {after_probe} without an ENDED event"
            ),
        }
    }
}

/// Which controller ran when in one trial, and how it ended: what the log's choices are read
/// from (module docs). Needs no contacts, so a table reader can build it too.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Timeline {
    probes: Vec<u32>,
    segments: Vec<Segment>,
    end: Option<EndReason>,
}

impl Timeline {
    /// Applies the segment rules (module docs) to `events` — in log-time order within each
    /// probe (they are sorted by probe_index here, stably) — over the recorded probe indices `probes` (any order, repeats ignored).
    /// `end` is the ENDED event's end reason (`None` without ENDED).
    pub fn from_events(
        probes: impl IntoIterator<Item = u32>,
        events: impl IntoIterator<Item = ControllerEvent>,
        end: Option<EndReason>,
    ) -> (Timeline, Vec<EventNote>) {
        let mut probes: Vec<u32> = probes.into_iter().collect();
        probes.sort_unstable();
        probes.dedup();
        let recorded = |k: u32| probes.binary_search(&k).is_ok();
        // Stable: the caller's log-time order stands within a probe.
        let mut events: Vec<ControllerEvent> = events.into_iter().collect();
        events.sort_by_key(|e| e.probe_index);
        let mut notes = Vec::new();
        // (segment, closed)
        let mut segments: Vec<(Segment, bool)> = Vec::new();
        for event in events {
            let k = event.probe_index;
            if !recorded(k) {
                notes.push(EventNote::NoSuchProbe { event });
                continue;
            }
            match event.kind {
                ControllerEventKind::Activated => {
                    if let Some((prev, closed)) = segments.last_mut() {
                        if prev.first_probe == k {
                            notes.push(EventNote::ActivatedTwice {
                                probe_index: k,
                                dropped: prev.contact_set,
                                kept: event.contact_set,
                            });
                            segments.pop();
                        } else if !*closed || (prev.converged && prev.last_probe == k) {
                            // Rule 5, and rule 4: ACTIVATED at the CONVERGED probe owns it.
                            prev.last_probe = k - 1;
                            *closed = true;
                        }
                    }
                    segments.push((
                        Segment {
                            contact_set: event.contact_set,
                            first_probe: k,
                            last_probe: k,
                            converged: false,
                        },
                        false,
                    ));
                }
                ControllerEventKind::Converged => match segments.last_mut() {
                    Some((seg, closed @ false)) => {
                        if seg.contact_set != event.contact_set {
                            notes.push(EventNote::ConvergedOtherSet {
                                event,
                                active: seg.contact_set,
                            });
                        }
                        seg.last_probe = k;
                        seg.converged = true;
                        *closed = true;
                    }
                    _ => notes.push(EventNote::ConvergedOutside { event }),
                },
            }
        }
        let last = probes.last().copied().unwrap_or(0);
        let segments = segments
            .into_iter()
            .map(|(mut seg, closed)| {
                if !closed {
                    seg.last_probe = last;
                }
                seg
            })
            .collect();
        (
            Timeline {
                probes,
                segments,
                end,
            },
            notes,
        )
    }

    /// A timeline of segments already applied (a table's rows): `segments` disjoint and in
    /// probe order, `probes` the recorded probe indices.
    pub fn from_segments(
        probes: impl IntoIterator<Item = u32>,
        segments: Vec<Segment>,
        end: Option<EndReason>,
    ) -> Timeline {
        let mut probes: Vec<u32> = probes.into_iter().collect();
        probes.sort_unstable();
        probes.dedup();
        Timeline {
            probes,
            segments,
            end,
        }
    }

    /// The recorded probe indices, ascending.
    pub fn probes(&self) -> &[u32] {
        &self.probes
    }

    /// The segments, in probe order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// How the trial ended; `None` without ENDED.
    pub fn end(&self) -> Option<EndReason> {
        self.end
    }

    /// Whether probe `k` is in the log.
    pub fn recorded(&self, k: u32) -> bool {
        self.probes.binary_search(&k).is_ok()
    }

    /// The last recorded probe.
    pub fn last_probe(&self) -> Option<u32> {
        self.probes.last().copied()
    }

    /// The ordinal and the segment that owns probe `k` (whether or not `k` was recorded).
    pub fn segment_at(&self, k: u32) -> Option<(usize, &Segment)> {
        self.segments
            .iter()
            .enumerate()
            .find(|(_, s)| s.contains(k))
    }

    /// The active controller at recorded probe `k`.
    pub fn active_set(&self, k: u32) -> Option<ContactSet> {
        self.recorded(k)
            .then(|| self.segment_at(k).map(|(_, s)| s.contact_set))
            .flatten()
    }

    /// Whether the observation at `k` is converged: `k` is the last probe of a converged
    /// segment.
    pub fn converged_at(&self, k: u32) -> bool {
        self.segment_at(k)
            .is_some_and(|(_, s)| s.converged && s.last_probe == k)
    }

    /// The log's choice after probe `k`, or why there is none (module docs).
    pub fn choice_after(&self, k: u32) -> Result<Action, NoChoice> {
        if k + 1 >= MAX_PROBES {
            return Err(NoChoice::LastProbe);
        }
        let Some((i, seg)) = self.segment_at(k).filter(|_| self.recorded(k)) else {
            return Err(NoChoice::NotObserved { probe_index: k });
        };
        if let Some(next) = self.segments.get(i + 1).filter(|n| n.first_probe == k + 1) {
            return Ok(Action::Switch(next.contact_set));
        }
        if self.recorded(k + 1) {
            return if seg.contains(k + 1) {
                Ok(Action::Keep)
            } else {
                Err(NoChoice::Idle { probe_index: k + 1 })
            };
        }
        if self.last_probe() == Some(k) {
            return match self.end {
                Some(EndReason::Terminated) => Ok(Action::Terminate),
                end_reason => Err(NoChoice::Ended {
                    after_probe: k,
                    end_reason,
                }),
            };
        }
        Err(NoChoice::Missing { probe_index: k + 1 })
    }

    /// The log's choice after in-segment probe `k` read across gaps: from the next recorded
    /// probe that is in a segment (a switch when its segment is another, else keep), as if the
    /// missing or idle probes in between were not there; `Terminate` after the last such probe
    /// when the trial ended "terminated" before the 50th probe; `None` after the 50th probe,
    /// after a probe in no segment, or at the end of a trial that did not end "terminated".
    pub fn choice_across_gaps(&self, k: u32) -> Option<Action> {
        if k + 1 >= MAX_PROBES {
            return None;
        }
        let (i, _) = self.segment_at(k).filter(|_| self.recorded(k))?;
        let next = self.probes[self.probes.partition_point(|&p| p <= k)..]
            .iter()
            .find_map(|&p| self.segment_at(p));
        match next {
            Some((j, seg)) if j != i => Some(Action::Switch(seg.contact_set)),
            Some(_) => Some(Action::Keep),
            None => (self.end == Some(EndReason::Terminated)).then_some(Action::Terminate),
        }
    }
}

/// The action a live trial takes for `action` at `observation`: a Terminate at a probe that did
/// not converge is illegal and taken as Keep (docs/design.md §1); everything else stands.
pub fn legal(action: Action, observation: &Observation) -> Action {
    match action {
        Action::Terminate if !observation.converged => Action::Keep,
        a => a,
    }
}

/// A recorded trial: its object, every recorded probe's contacts and its [`Timeline`] — what
/// replay walks and a [`crate::trial::Reprober`] continues from.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedTrial {
    /// The trial id.
    pub trial_id: u32,
    /// The recorded object; `None` when unknown (label ""), and then it cannot be re-probed.
    pub object: Option<ObjectInfo>,
    /// Every recorded probe's contacts, by probe_index.
    pub contacts: BTreeMap<u32, Vec<Contact>>,
    /// Which controller ran when, and how the trial ended.
    pub timeline: Timeline,
}

impl LoggedTrial {
    /// The log of a trial from its recorded probes, its controller events (in (probe_index,
    /// log time) order) and its end reason, with the segment rules' notes.
    pub fn new(
        trial_id: u32,
        object: Option<ObjectInfo>,
        contacts: BTreeMap<u32, Vec<Contact>>,
        events: impl IntoIterator<Item = ControllerEvent>,
        end: Option<EndReason>,
    ) -> (LoggedTrial, Vec<EventNote>) {
        let (timeline, notes) = Timeline::from_events(contacts.keys().copied(), events, end);
        (
            LoggedTrial {
                trial_id,
                object: object.filter(|o| !o.label.is_empty()),
                contacts,
                timeline,
            },
            notes,
        )
    }

    /// The log a recorder makes of `record` (docs/design.md §2a): ACTIVATED at 0 and at k + 1
    /// after each switch, CONVERGED where an observation says converged, ENDED as it ended.
    pub fn from_record(record: &TrialRecord) -> LoggedTrial {
        LoggedTrial::new(
            record.trial_id,
            Some(record.object.clone()),
            record
                .steps
                .iter()
                .map(|s| (s.observation.probe_index, s.contacts.clone()))
                .collect(),
            protocol_events(record),
            Some(record.outcome.end_reason),
        )
        .0
    }

    /// The observation the log makes at probe `k` with the characteristic length `ell`: ε of
    /// the active controller's enlisted fingers from the recorded contacts, ε̇ = εₖ − εₖ₋₁ within
    /// the segment (NaN at its first probe, after a missing probe or an undefined ε),
    /// `converged` from the events. `None` when `k` is not recorded or in no segment.
    pub fn observation(&self, k: u32, ell: Real) -> Option<Observation> {
        self.observations(ell).remove(&k)
    }

    /// Every observation the log makes ([`LoggedTrial::observation`]), by probe_index, in one
    /// pass (each probe's ε computed once): the recorded probes that are in a segment.
    pub fn observations(&self, ell: Real) -> BTreeMap<u32, Observation> {
        let mut out = BTreeMap::new();
        // (probe, segment ordinal, ε) of the previous in-segment probe.
        let mut previous: Option<(u32, usize, Real)> = None;
        for (&k, contacts) in &self.contacts {
            let Some((ordinal, seg)) = self.timeline.segment_at(k) else {
                previous = None;
                continue;
            };
            let epsilon = epsilon_of(contacts, seg.contact_set, ell);
            let epsilon_dot = match previous {
                Some((p, o, e)) if o == ordinal && p + 1 == k => epsilon - e,
                _ => Real::NAN,
            };
            previous = Some((k, ordinal, epsilon));
            out.insert(
                k,
                Observation {
                    probe_index: k,
                    contact_set: seg.contact_set,
                    epsilon,
                    epsilon_dot,
                    converged: seg.converged && seg.last_probe == k,
                },
            );
        }
        out
    }

    /// The logged steps 0 ..= `at_probe` as a trial record holds them: contacts, observations
    /// ([`LoggedTrial::observation`]) and the log's choices ([`Timeline::choice_after`]), the
    /// last step without an action. Every probe up to `at_probe` must be recorded and under a
    /// controller.
    pub fn steps_to(&self, at_probe: u32, ell: Real) -> Result<Vec<Step>, ReprobeError> {
        let trial_id = self.trial_id;
        if at_probe >= MAX_PROBES || !self.timeline.recorded(at_probe) {
            return Err(ReprobeError::NoSuchProbe {
                trial_id,
                probe_index: at_probe,
            });
        }
        let observations = self.observations(ell);
        let mut steps = Vec::with_capacity(at_probe as usize + 1);
        for k in 0..=at_probe {
            let Some(contacts) = self.contacts.get(&k) else {
                return Err(ReprobeError::Gap {
                    trial_id,
                    probe_index: k,
                });
            };
            let observation = *observations.get(&k).ok_or(ReprobeError::NoController {
                trial_id,
                probe_index: k,
            })?;
            let action = if k < at_probe {
                match self.timeline.choice_after(k) {
                    Ok(a) => Some(a),
                    Err(_) => {
                        return Err(ReprobeError::NoController {
                            trial_id,
                            probe_index: k + 1,
                        });
                    }
                }
            } else {
                None
            };
            steps.push(Step {
                contacts: contacts.clone(),
                observation,
                action,
                hand: None,
            });
        }
        Ok(steps)
    }

    /// The log cut to its probe 0 with `set` activated at it: where a policy whose first
    /// controller differs from the log's is continued from (probe 0 is measured before any
    /// controller moves a finger). `None` without a probe 0.
    pub fn first_probe_under(&self, set: ContactSet) -> Option<LoggedTrial> {
        let contacts = self.contacts.get(&0)?.clone();
        Some(LoggedTrial {
            trial_id: self.trial_id,
            object: self.object.clone(),
            contacts: BTreeMap::from([(0, contacts)]),
            timeline: Timeline::from_segments(
                [0],
                vec![Segment {
                    contact_set: set,
                    first_probe: 0,
                    last_probe: 0,
                    converged: false,
                }],
                None,
            ),
        })
    }
}

/// The controller events a recorder publishes for `record` (docs/design.md §2a), in protocol
/// order: ACTIVATED at probe 0, CONVERGED at each probe whose observation converged,
/// ACTIVATED at k + 1 after a switch decided after probe k.
pub fn protocol_events(record: &TrialRecord) -> Vec<ControllerEvent> {
    let mut events = Vec::new();
    if let Some(first) = record.steps.first() {
        events.push(ControllerEvent::new(
            first.observation.probe_index,
            ControllerEventKind::Activated,
            first.observation.contact_set,
        ));
    }
    for step in &record.steps {
        let o = &step.observation;
        if o.converged {
            events.push(ControllerEvent::new(
                o.probe_index,
                ControllerEventKind::Converged,
                o.contact_set,
            ));
        }
        if let Some(Action::Switch(next)) = step.action {
            events.push(ControllerEvent::new(
                o.probe_index + 1,
                ControllerEventKind::Activated,
                next,
            ));
        }
    }
    events
}

#[cfg(test)]
mod tests;

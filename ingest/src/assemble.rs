//! Assembly: one recording's decoded, de-duplicated events → probe, segment and trial rows
//! (docs/design.md §4). Pure: no I/O.
//!
//! Decisions the contract leaves open, made here:
//! - A CONVERGED that names no recorded probe is dropped with a warning, like such an ACTIVATED;
//!   so is an ACTIVATED or CONVERGED whose contact set is not one of "T1", "T2", "12", "T12",
//!   and any event with an unknown event code. A CONVERGED whose contact set differs from the
//!   active controller's still ends the segment, with a warning.
//! - A segment that ends "at the probe before the next ACTIVATED" ends at k − 1 even when probe
//!   k − 1 was not recorded (a gap); its `epsilon_final` is then NaN.
//! - When the final grasp (§2a) cannot be scored (no segment, an enlisted finger off or with a
//!   bad normal, or the solver failed), μ0 and score stay NaN and `mu0_source` stays "logged",
//!   with a warning.
//! - Two ENDED for one trial id are an error too (trial ids are unique within a recording).
//! - Trials are ordered for the damage spans by the log time of their first message.

use std::collections::BTreeMap;

use grasp::contact::{Contact, ContactPoint, ContactSet, enlisted_points};
use grasp::epsilon::ELL;
use grasp::log::{ControllerEvent, ControllerEventKind, LoggedTrial};
use grasp::math::Real;
use grasp::mu0::MU_INFINITE;
use grasp::trial::EndReason;

use crate::events::{
    ContactItem, ControllerKind, ControllerMsg, Damage, Event, EventBody, ObjectMsg, ProbeMsg,
    TrialKind, TrialMsg,
};

/// One row of the probes table (without the session).
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeRow {
    /// The trial.
    pub trial_id: u32,
    /// The probe's index in the trial.
    pub probe_index: u32,
    /// header.stamp (ns).
    pub stamp_ns: i64,
    /// Ordinal of the segment that owns the probe; `None` outside segments.
    pub segment: Option<i32>,
    /// The owning segment's contact set; `None` outside segments.
    pub contact_set: Option<ContactSet>,
    /// The contacts in message order.
    pub contacts: Vec<ContactItem>,
    /// ε of the enlisted contacts (§3); NaN outside segments or when undefined.
    pub epsilon: Real,
    /// εₖ − εₖ₋₁ within the segment; NaN at its first probe, across a gap, outside segments.
    pub epsilon_dot: Real,
    /// The probe is the last probe of a converged segment.
    pub converged: bool,
}

/// One row of the segments table (without the session).
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentRow {
    /// The trial.
    pub trial_id: u32,
    /// 0-based ordinal of the trial's (kept) ACTIVATED events.
    pub segment: i32,
    /// The controller's contact set.
    pub contact_set: ContactSet,
    /// The ACTIVATED probe.
    pub first_probe: u32,
    /// The CONVERGED probe, the probe before the next ACTIVATED, or the trial's last probe.
    pub last_probe: u32,
    /// last − first + 1.
    pub n_probes: u32,
    /// The segment ended with a CONVERGED.
    pub converged: bool,
    /// ε at `last_probe` (NaN when undefined or not recorded).
    pub epsilon_final: Real,
}

/// One row of the trials table (without the session).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// The trial.
    pub trial_id: u32,
    /// The object from STARTED; `None` without STARTED.
    pub object: Option<ObjectMsg>,
    /// The trial's probe rows.
    pub n_probes: u32,
    /// From ENDED; `None` without ENDED.
    pub end_reason: Option<String>,
    /// μ0 of the final grasp (+inf when infinite, NaN when unknown).
    pub mu0: Real,
    /// max(0, 1 − μ0) (NaN when unknown).
    pub score: Real,
    /// "logged" or "measured"; `None` without ENDED.
    pub mu0_source: Option<&'static str>,
}

/// The rows of one recording and what assembly had to say about it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Assembled {
    /// Sorted by (trial_id, probe_index).
    pub probes: Vec<ProbeRow>,
    /// Sorted by (trial_id, segment).
    pub segments: Vec<SegmentRow>,
    /// Sorted by trial_id.
    pub trials: Vec<TrialRow>,
    /// Human-readable warnings, in a deterministic order.
    pub warnings: Vec<String>,
    /// Trials dropped because damage could have touched them.
    pub dropped_trials: Vec<u32>,
    /// Each kept trial's log (object, contacts, timeline), by trial_id, when asked for
    /// ([`assemble`]'s `keep_logs`).
    pub logs: Vec<LoggedTrial>,
}

/// Ids are unique within a recording: these make it an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Conflict {
    /// The same (trial_id, probe_index) logged twice with different contents.
    Probe {
        /// The trial.
        trial_id: u32,
        /// The probe.
        probe_index: u32,
    },
    /// Two STARTED for one trial id.
    Started {
        /// The trial.
        trial_id: u32,
    },
    /// Two ENDED (with different contents) for one trial id.
    Ended {
        /// The trial.
        trial_id: u32,
    },
}

/// Computes μ0 of the final grasp: `Ok(None)` when infinite.
pub type Mu0Fn = fn(&[ContactPoint]) -> Result<Option<Real>, String>;

#[derive(Default)]
struct TrialEvents {
    probes: BTreeMap<u32, ProbeMsg>,
    controller: Vec<(u64, ControllerMsg)>,
    started: Option<(u64, ObjectMsg)>,
    ended: Option<(u64, TrialMsg)>,
    first_time: u64,
    last_time: u64,
    first_seq: u64,
}

/// Assembles one recording. `events` in file order, duplicates already dropped; `damage` as the
/// reader reported it; `mu0` scores a final grasp when ENDED carries no μ0; `keep_logs` keeps
/// every trial's [`LoggedTrial`] beside its rows.
pub fn assemble(
    events: Vec<Event>,
    damage: &[Damage],
    mu0: Mu0Fn,
    keep_logs: bool,
) -> Result<Assembled, Conflict> {
    let mut out = Assembled::default();
    let mut trials: BTreeMap<u32, TrialEvents> = BTreeMap::new();
    for (seq, event) in (0u64..).zip(events) {
        add_event(&mut trials, seq, event, &mut out.warnings)?;
    }

    drop_damaged(&mut trials, damage, &mut out);

    for (trial_id, t) in trials {
        assemble_trial(trial_id, t, mu0, keep_logs, &mut out);
    }
    Ok(out)
}

/// Files one event under its trial (the rules of the module docs and §4): the `seq`-th event of
/// the recording, in file order.
fn add_event(
    trials: &mut BTreeMap<u32, TrialEvents>,
    seq: u64,
    event: Event,
    warnings: &mut Vec<String>,
) -> Result<(), Conflict> {
    trials
        .entry(event.body.trial_id())
        .or_insert_with(|| TrialEvents::starting(seq, event.log_time))
        .add(event, warnings)
}

impl TrialEvents {
    /// A trial whose first event is the `seq`-th of the recording, logged at `log_time`.
    fn starting(seq: u64, log_time: u64) -> TrialEvents {
        TrialEvents {
            first_time: log_time,
            last_time: log_time,
            first_seq: seq,
            ..TrialEvents::default()
        }
    }

    /// Files one event of the trial.
    fn add(&mut self, event: Event, warnings: &mut Vec<String>) -> Result<(), Conflict> {
        let trial_id = event.body.trial_id();
        let t = self;
        t.first_time = t.first_time.min(event.log_time);
        t.last_time = t.last_time.max(event.log_time);
        match event.body {
            EventBody::Probe(p) => {
                if t.probes.contains_key(&p.probe_index) {
                    return Err(Conflict::Probe {
                        trial_id,
                        probe_index: p.probe_index,
                    });
                }
                t.probes.insert(p.probe_index, p);
            }
            EventBody::Controller(c) => t.controller.push((event.log_time, c)),
            EventBody::Trial(m) => match m.kind {
                Ok(TrialKind::Started) => {
                    if t.started.is_some() {
                        return Err(Conflict::Started { trial_id });
                    }
                    t.started = Some((event.log_time, m.object));
                }
                Ok(TrialKind::Ended) => {
                    if t.ended.is_some() {
                        return Err(Conflict::Ended { trial_id });
                    }
                    t.ended = Some((event.log_time, m));
                }
                Err(code) => warnings.push(format!(
                    "trial {trial_id}: TrialEvent with unknown event code {code} dropped"
                )),
            },
        }
        Ok(())
    }
}

/// [`assemble`] as the events stream, for a recording without damage: each trial is assembled
/// as soon as it has ended and every trial of a lower id has too, so only the trials in
/// progress are held. The rows come out in trial-id order, as [`assemble`]'s do, and the same:
/// whenever streaming could differ from assembling the whole recording — an event of a trial
/// already assembled (a late or repeated one), a trial id below one assembled — it says so
/// ([`Streamed::Whole`]) and the caller assembles the whole recording instead. Damage is the
/// caller's to see: it, too, means the whole recording.
#[derive(Default)]
pub struct Streaming {
    trials: BTreeMap<u32, TrialEvents>,
    /// The payload hashes of each trial in progress (dropped from the repeat check with it).
    hashes: BTreeMap<u32, Vec<u128>>,
    /// The highest trial id assembled.
    done: Option<u32>,
    seq: u64,
    /// Warnings of the events themselves, which [`assemble`] gives before every trial's.
    event_warnings: Vec<String>,
    /// Whether each trial's [`LoggedTrial`] is kept beside its rows ([`assemble`]'s
    /// `keep_logs`).
    keep_logs: bool,
}

/// What [`Streaming::push`] asks of its caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Streamed {
    /// Go on.
    More,
    /// Assemble the whole recording instead: streaming could give other rows.
    Whole,
}

impl Streaming {
    /// Streaming that keeps each trial's [`LoggedTrial`] beside its rows when `keep_logs`.
    pub fn new(keep_logs: bool) -> Streaming {
        Streaming {
            keep_logs,
            ..Streaming::default()
        }
    }

    /// Files the next event (in file order, repeats dropped), whose payload hash is `hash`.
    pub fn push(&mut self, event: Event, hash: u128) -> Result<Streamed, Conflict> {
        let id = event.body.trial_id();
        if self.done.is_some_and(|done| id <= done) {
            return Ok(Streamed::Whole);
        }
        add_event(&mut self.trials, self.seq, event, &mut self.event_warnings)?;
        self.seq += 1;
        self.hashes.entry(id).or_default().push(hash);
        Ok(Streamed::More)
    }

    /// Assembles into `out` the ended trials that no trial of a lower id is still waiting
    /// for; returns the payload hashes of their events.
    pub fn ready(&mut self, mu0: Mu0Fn, out: &mut Assembled) -> Vec<u128> {
        let mut hashes = Vec::new();
        while let Some(entry) = self.trials.first_entry() {
            if entry.get().ended.is_none() {
                break;
            }
            let (id, t) = entry.remove_entry();
            assemble_trial(id, t, mu0, self.keep_logs, out);
            hashes.extend(self.hashes.remove(&id).unwrap_or_default());
            self.done = Some(id);
        }
        hashes
    }

    /// Assembles every trial left into `out` (the recording has ended) and puts the events' own
    /// warnings before the trials' ones in `out.warnings`, as [`assemble`] gives them. `out` is
    /// the one buffer that every [`Streaming::ready`] filled (its rows may have been taken out
    /// since, its warnings not).
    pub fn finish(mut self, mu0: Mu0Fn, out: &mut Assembled) {
        for (id, t) in std::mem::take(&mut self.trials) {
            assemble_trial(id, t, mu0, self.keep_logs, out);
        }
        self.event_warnings.append(&mut out.warnings);
        out.warnings = self.event_warnings;
    }

    /// Events filed so far.
    pub fn events(&self) -> u64 {
        self.seq
    }
}

/// Where a trial lies in log time, as the damage rule (§4) reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TrialSpan {
    /// The trial.
    pub trial_id: u32,
    /// The log time of its first message (after repeats are dropped).
    pub first_time: u64,
    /// Its first message's position in file order (any increasing numbering).
    pub first_seq: u64,
    /// The log time of its last message.
    pub last_time: u64,
    /// The log time of its STARTED.
    pub started: Option<u64>,
    /// The log time of its ENDED.
    pub ended: Option<u64>,
}

impl TrialEvents {
    fn span(&self, trial_id: u32) -> TrialSpan {
        TrialSpan {
            trial_id,
            first_time: self.first_time,
            first_seq: self.first_seq,
            last_time: self.last_time,
            started: self.started.as_ref().map(|(t, _)| *t),
            ended: self.ended.as_ref().map(|(t, _)| *t),
        }
    }
}

/// The trials whose span overlaps a damaged stretch of log time (§4), each with the first such
/// damage's description, by trial id. Trials are ordered by the log time of their first
/// message (then file order) to find a span's ends where STARTED or ENDED is missing.
pub(crate) fn damaged(spans: &mut [TrialSpan], damage: &[Damage]) -> Vec<(u32, String)> {
    if damage.is_empty() {
        return Vec::new();
    }
    spans.sort_unstable_by_key(|s| (s.first_time, s.first_seq, s.trial_id));
    let mut drop = Vec::new();
    for (i, t) in spans.iter().enumerate() {
        let start = match t.started {
            Some(time) => time,
            None if i > 0 => spans[i - 1].last_time,
            None => 0,
        };
        let end = match t.ended {
            Some(time) => time,
            None => spans.get(i + 1).map_or(u64::MAX, |next| next.first_time),
        };
        if let Some(d) = damage.iter().find(|d| start <= d.end && d.start <= end) {
            drop.push((t.trial_id, d.what.clone()));
        }
    }
    drop.sort_unstable();
    drop
}

/// The warning of a trial dropped for `damage`.
pub(crate) fn dropped_warning(trial_id: u32, damage: &str) -> String {
    format!("trial {trial_id} dropped: its span overlaps damage ({damage})")
}

/// Drops every trial whose span overlaps a damaged stretch of log time ([`damaged`]).
fn drop_damaged(trials: &mut BTreeMap<u32, TrialEvents>, damage: &[Damage], out: &mut Assembled) {
    if damage.is_empty() {
        return;
    }
    let mut spans: Vec<TrialSpan> = trials.iter().map(|(&id, t)| t.span(id)).collect();
    for (id, what) in damaged(&mut spans, damage) {
        trials.remove(&id);
        out.dropped_trials.push(id);
        out.warnings.push(dropped_warning(id, &what));
    }
}

/// One trial's events filed as [`assemble`] files a whole recording's, for a reader that has
/// a recording's events grouped by trial, each trial's in file order (`whole.rs`). Repeats are
/// the caller's to drop. The first conflict is kept, with its position, and what follows it is
/// ignored: the whole recording's error is the conflict met first in file order.
pub(crate) struct TrialFiler {
    trial_id: u32,
    trial: Option<TrialEvents>,
    /// The events' own warnings, each with its event's position in file order.
    pub warnings: Vec<(u64, String)>,
    /// The trial's first conflict and its position in file order.
    pub conflict: Option<(u64, Conflict)>,
}

impl TrialFiler {
    /// A trial with nothing filed yet.
    pub fn new(trial_id: u32) -> TrialFiler {
        TrialFiler {
            trial_id,
            trial: None,
            warnings: Vec::new(),
            conflict: None,
        }
    }

    /// The trial.
    pub fn trial_id(&self) -> u32 {
        self.trial_id
    }

    /// Files the trial's event at position `seq` in file order (positions increasing).
    pub fn push(&mut self, seq: u64, event: Event) {
        debug_assert_eq!(event.body.trial_id(), self.trial_id);
        if self.conflict.is_some() {
            return;
        }
        let mut warnings = Vec::new();
        let trial = self
            .trial
            .get_or_insert_with(|| TrialEvents::starting(seq, event.log_time));
        if let Err(c) = trial.add(event, &mut warnings) {
            self.conflict = Some((seq, c));
        }
        self.warnings.extend(warnings.into_iter().map(|w| (seq, w)));
    }

    /// Where the trial lies in log time; `None` when nothing was filed.
    pub fn span(&self) -> Option<TrialSpan> {
        self.trial.as_ref().map(|t| t.span(self.trial_id))
    }

    /// Assembles the trial's rows into `out` (its warnings into `out.warnings`), its
    /// [`LoggedTrial`] too when `keep_logs`.
    pub fn assemble(self, mu0: Mu0Fn, keep_logs: bool, out: &mut Assembled) {
        if let Some(t) = self.trial {
            assemble_trial(self.trial_id, t, mu0, keep_logs, out);
        }
    }
}

/// A message's contact as the mechanics see it; `None` for a finger id the hand does not have.
pub fn to_contact(c: &ContactItem) -> Option<Contact> {
    Contact::from_recorded(c.finger, c.in_contact, c.position, c.normal, c.normal_force)
}

/// The trial's controller events as the log's rules take them (docs/design.md §4, through
/// [`grasp::log`]): sorted by (probe_index, log time); one with an unknown event code or contact
/// set is dropped with a warning.
fn controller_events(
    trial_id: u32,
    controller: &mut [(u64, ControllerMsg)],
    warnings: &mut Vec<String>,
) -> Vec<ControllerEvent> {
    // (probe_index, log time); the sort is stable, so file order breaks ties.
    controller.sort_by_key(|(time, c)| (c.probe_index, *time));
    let mut events = Vec::with_capacity(controller.len());
    for (_, c) in controller.iter() {
        let k = c.probe_index;
        let kind = match c.kind {
            Ok(ControllerKind::Activated) => ControllerEventKind::Activated,
            Ok(ControllerKind::Converged) => ControllerEventKind::Converged,
            Err(code) => {
                warnings.push(format!(
                    "trial {trial_id}: ControllerEvent with unknown event code {code} at probe {k} dropped"
                ));
                continue;
            }
        };
        let Ok(set) = c.contact_set.parse::<ContactSet>() else {
            warnings.push(format!(
                "trial {trial_id}: {kind} at probe {k} names an unknown contact set {:?}; dropped",
                c.contact_set
            ));
            continue;
        };
        events.push(ControllerEvent::new(k, kind, set));
    }
    events
}

/// The log of one trial: its probes' contacts (fingers the hand does not have left out), its
/// segments and how it ended, with the segment rules' notes as warnings.
fn trial_log(trial_id: u32, t: &mut TrialEvents, warnings: &mut Vec<String>) -> LoggedTrial {
    let events = controller_events(trial_id, &mut t.controller, warnings);
    let end = t.ended.as_ref().and_then(|(_, m)| {
        let parsed = m.end_reason.parse::<EndReason>();
        if let Err(e) = &parsed {
            warnings.push(format!(
                "trial {trial_id}: ENDED: {e}; the log's choice after its last probe is unread"
            ));
        }
        parsed.ok()
    });
    let contacts = t
        .probes
        .iter()
        .map(|(&k, p)| (k, p.contacts.iter().filter_map(to_contact).collect()))
        .collect();
    let (log, notes) = LoggedTrial::new(trial_id, None, contacts, events, end);
    warnings.extend(notes.iter().map(|n| format!("trial {trial_id}: {n}")));
    log
}

fn assemble_trial(
    trial_id: u32,
    mut t: TrialEvents,
    mu0: Mu0Fn,
    keep_logs: bool,
    out: &mut Assembled,
) {
    let mut log = trial_log(trial_id, &mut t, &mut out.warnings);
    let timeline = &log.timeline;
    let observations = log.observations(ELL);

    let n_probes = t.probes.len() as u32;
    for (k, probe) in std::mem::take(&mut t.probes) {
        let observation = observations.get(&k);
        let segment = timeline.segment_at(k).map(|(ordinal, _)| ordinal as i32);
        out.probes.push(ProbeRow {
            trial_id,
            probe_index: k,
            stamp_ns: probe.stamp_ns,
            segment,
            contact_set: observation.map(|o| o.contact_set),
            contacts: probe.contacts,
            epsilon: observation.map_or(Real::NAN, |o| o.epsilon),
            epsilon_dot: observation.map_or(Real::NAN, |o| o.epsilon_dot),
            converged: observation.is_some_and(|o| o.converged),
        });
    }

    for (ordinal, seg) in timeline.segments().iter().enumerate() {
        out.segments.push(SegmentRow {
            trial_id,
            segment: ordinal as i32,
            contact_set: seg.contact_set,
            first_probe: seg.first_probe,
            last_probe: seg.last_probe,
            n_probes: seg.last_probe - seg.first_probe + 1,
            converged: seg.converged,
            epsilon_final: observations
                .get(&seg.last_probe)
                .map_or(Real::NAN, |o| o.epsilon),
        });
    }

    let object = t.started.map(|(_, o)| o);
    if keep_logs {
        log.object = object.as_ref().and_then(ObjectMsg::to_info);
    }
    let row = match t.ended {
        None => TrialRow {
            trial_id,
            object,
            n_probes,
            end_reason: None,
            mu0: Real::NAN,
            score: Real::NAN,
            mu0_source: None,
        },
        Some((_, ended)) => {
            let (logged_mu0, logged_score) = logged_quality(trial_id, &ended, &mut out.warnings);
            let mut row = TrialRow {
                trial_id,
                object,
                n_probes,
                end_reason: Some(ended.end_reason.clone()),
                mu0: logged_mu0,
                score: logged_score,
                mu0_source: Some("logged"),
            };
            if logged_mu0.is_nan() && timeline.end() != Some(EndReason::Aborted) {
                match final_grasp(&log) {
                    Err(why) => out.warnings.push(format!(
                        "trial {trial_id}: ENDED carries no μ0 and the final grasp cannot be scored ({why}); μ0 left NaN"
                    )),
                    Ok(pts) => match mu0(&pts) {
                        Ok(m) => {
                            let m = m.unwrap_or(Real::INFINITY);
                            row.mu0 = m;
                            row.score = (1.0 - m).max(0.0);
                            row.mu0_source = Some("measured");
                        }
                        Err(e) => out.warnings.push(format!(
                            "trial {trial_id}: μ0 of the final grasp failed ({e}); μ0 left NaN"
                        )),
                    },
                }
            }
            row
        }
    };
    out.trials.push(row);
    if keep_logs {
        out.logs.push(log);
    }
}

/// What is wrong with an ENDED event's μ0 and score against §3 ([`quality_problem`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QualityProblem {
    /// μ0 is neither NaN (not computed), +inf (infinite), nor in [0, 1e3].
    Mu0Out,
    /// The score is neither NaN nor in [0, 1].
    ScoreOut,
    /// μ0 is known and the score is not max(0, 1 − μ0) (within 1e-12): the score it should be.
    ScoreMismatch {
        /// max(0, 1 − μ0).
        derived: Real,
    },
}

/// Checks an ENDED event's μ0 and score against §3 (the one check, for ingest and conform):
/// μ0 is NaN (not computed), +inf (infinite), or in [0, 1e3]; the score is NaN or in [0, 1];
/// when μ0 is known the score is max(0, 1 − μ0) within 1e-12. A NaN μ0 beside a score passes
/// (ingest then measures μ0 from the final grasp).
pub fn quality_problem(mu0: Real, score: Real) -> Option<QualityProblem> {
    let mu0_ok = mu0.is_nan() || mu0 == Real::INFINITY || (0.0..=MU_INFINITE).contains(&mu0);
    if !mu0_ok {
        return Some(QualityProblem::Mu0Out);
    }
    if !(score.is_nan() || (0.0..=1.0).contains(&score)) {
        return Some(QualityProblem::ScoreOut);
    }
    if mu0.is_nan() {
        return None;
    }
    let derived = grasp::mu0::score((mu0 != Real::INFINITY).then_some(mu0));
    // NaN (a score not computed beside a known μ0) is not close either.
    let close = (score - derived).abs() <= 1e-12;
    (!close).then_some(QualityProblem::ScoreMismatch { derived })
}

/// ENDED's μ0 and score as the trial row takes them, checked by [`quality_problem`]. A μ0 or
/// a score out of range is a warning naming the trial, and both are taken as not computed (μ0
/// and score NaN, "unknown": the final grasp is then scored from its measured contacts, as for
/// any ENDED without μ0). A score that disagrees with a valid μ0 is replaced by
/// max(0, 1 − μ0), with a warning.
fn logged_quality(trial_id: u32, ended: &TrialMsg, warnings: &mut Vec<String>) -> (Real, Real) {
    let (mu0, score) = (ended.mu0, ended.score);
    let what = match quality_problem(mu0, score) {
        None => return (mu0, score),
        Some(QualityProblem::ScoreMismatch { derived }) => {
            warnings.push(format!(
                "trial {trial_id}: ENDED's score {score} is not max(0, 1 − μ0) = {derived} for its μ0 \
                 {mu0}; the score is taken as {derived}"
            ));
            return (mu0, derived);
        }
        Some(QualityProblem::Mu0Out) => format!("a μ0 of {mu0:e} outside [0, 1e3] ∪ {{+inf}}"),
        Some(QualityProblem::ScoreOut) => format!("a score of {score:e} outside [0, 1]"),
    };
    warnings.push(format!(
        "trial {trial_id}: ENDED carries {what} (docs/design.md §3); μ0 and score taken as unknown"
    ));
    (Real::NAN, Real::NAN)
}

/// The final grasp (§2a): the contacts of the last ACTIVATED contact set at the trial's last probe.
fn final_grasp(log: &LoggedTrial) -> Result<Vec<ContactPoint>, String> {
    let seg = log
        .timeline
        .segments()
        .last()
        .ok_or("no controller was activated")?;
    let (k, contacts) = log
        .contacts
        .last_key_value()
        .ok_or("no probe was recorded")?;
    enlisted_points(contacts, seg.contact_set).ok_or_else(|| {
        format!(
            "at probe {k} an enlisted finger of {} is missing, off the object, or has a bad normal",
            seg.contact_set
        )
    })
}

#[cfg(test)]
mod tests;

use super::ControllerEventKind::{Activated, Converged};
use super::*;
use crate::contact::Finger;
use crate::math::{Point, Vector};

fn ev(k: u32, kind: ControllerEventKind, set: ContactSet) -> ControllerEvent {
    ControllerEvent::new(k, kind, set)
}

fn seg(set: ContactSet, first: u32, last: u32, converged: bool) -> Segment {
    Segment {
        contact_set: set,
        first_probe: first,
        last_probe: last,
        converged,
    }
}

/// Contacts of every finger, the fingertips moving in by `k` millimetres on a 3 cm cylinder.
fn contacts(k: u32) -> Vec<Contact> {
    Finger::ALL
        .iter()
        .enumerate()
        .map(|(i, &finger)| {
            let angle = [-1.5f64, 0.6, 2.5][i] + 0.01 * f64::from(k);
            let n = Vector::new(angle.cos(), angle.sin(), 0.0);
            Contact {
                finger,
                in_contact: true,
                position: Point::from(n * 0.03),
                normal: n,
                normal_force: 0.07,
            }
        })
        .collect()
}

fn log_of(n: u32, events: &[ControllerEvent], end: Option<EndReason>) -> LoggedTrial {
    let probes = (0..n).map(|k| (k, contacts(k))).collect();
    LoggedTrial::new(7, None, probes, events.iter().copied(), end).0
}

#[test]
fn a_protocol_trial_gives_its_segments_and_choices() {
    use ContactSet::*;
    let events = [
        ev(0, Activated, T1),
        ev(2, Converged, T1),
        ev(3, Activated, T12),
    ];
    let (t, notes) = Timeline::from_events(0..6, events, Some(EndReason::ProbeLimit));
    assert!(notes.is_empty());
    assert_eq!(t.segments(), [seg(T1, 0, 2, true), seg(T12, 3, 5, false)]);
    assert_eq!(t.choice_after(0), Ok(Action::Keep));
    assert_eq!(t.choice_after(2), Ok(Action::Switch(T12)));
    assert_eq!(t.choice_after(4), Ok(Action::Keep));
    assert_eq!(
        t.choice_after(5),
        Err(NoChoice::Ended {
            after_probe: 5,
            end_reason: Some(EndReason::ProbeLimit)
        })
    );
    assert!(t.converged_at(2) && !t.converged_at(5));
    assert_eq!(t.active_set(4), Some(T12));
}

/// The case the five old readbacks disagreed on: ACTIVATED at the CONVERGED probe.
#[test]
fn activated_at_the_converged_probe_owns_it_and_the_old_segment_converges_one_earlier() {
    use ContactSet::*;
    let events = [
        ev(0, Activated, T1),
        ev(3, Converged, T1),
        ev(3, Activated, T12),
    ];
    let log = log_of(6, &events, Some(EndReason::Terminated));
    let t = &log.timeline;
    assert_eq!(t.segments(), [seg(T1, 0, 2, true), seg(T12, 3, 5, false)]);
    let o2 = log.observation(2, 0.05).unwrap();
    assert!(o2.converged && o2.contact_set == T1);
    let o3 = log.observation(3, 0.05).unwrap();
    assert!(!o3.converged && o3.contact_set == T12 && o3.epsilon_dot.is_nan());
    assert_eq!(t.choice_after(2), Ok(Action::Switch(T12)));
    assert_eq!(t.choice_after(5), Ok(Action::Terminate));
    // Events in another file order, same log times: the same.
    let swapped = [
        ev(3, Converged, T1),
        ev(0, Activated, T1),
        ev(3, Activated, T12),
    ];
    assert_eq!(
        log_of(6, &swapped, Some(EndReason::Terminated)).timeline,
        *t
    );
}

#[test]
fn a_converged_after_an_activated_at_one_probe_converges_the_new_segment_there() {
    use ContactSet::*;
    let events = [
        ev(0, Activated, T1),
        ev(3, Activated, T2),
        ev(3, Converged, T2),
    ];
    let (t, notes) = Timeline::from_events(0..5, events, None);
    assert!(notes.is_empty());
    assert_eq!(t.segments(), [seg(T1, 0, 2, false), seg(T2, 3, 3, true)]);
    assert_eq!(t.choice_after(3), Err(NoChoice::Idle { probe_index: 4 }));
}

#[test]
fn the_segment_rules_notes() {
    use ContactSet::*;
    let events = [
        ev(0, Activated, T1),
        ev(0, Activated, T2),
        ev(1, Converged, T1),
        ev(2, Converged, T2),
        ev(9, Activated, F12),
    ];
    let (t, notes) = Timeline::from_events(0..4, events, None);
    assert_eq!(t.segments(), [seg(T2, 0, 1, true)]);
    assert_eq!(
        notes,
        [
            EventNote::ActivatedTwice {
                probe_index: 0,
                dropped: T1,
                kept: T2
            },
            EventNote::ConvergedOtherSet {
                event: ev(1, Converged, T1),
                active: T2
            },
            EventNote::ConvergedOutside {
                event: ev(2, Converged, T2)
            },
            EventNote::NoSuchProbe {
                event: ev(9, Activated, F12)
            },
        ]
    );
    assert_eq!(
        notes[0].to_string(),
        "two ACTIVATED at probe 0 (T1, then T2); the earlier is dropped"
    );
    assert_eq!(t.choice_after(1), Err(NoChoice::Idle { probe_index: 2 }));
    assert_eq!(
        t.choice_after(2),
        Err(NoChoice::NotObserved { probe_index: 2 })
    );
}

#[test]
fn a_gap_has_no_choice_but_learning_reads_across_it() {
    use ContactSet::*;
    let events = [ev(0, Activated, T1), ev(4, Activated, T12)];
    let (t, _) = Timeline::from_events([0, 1, 3, 4, 5], events, Some(EndReason::Terminated));
    assert_eq!(t.segments(), [seg(T1, 0, 3, false), seg(T12, 4, 5, false)]);
    assert_eq!(t.choice_after(1), Err(NoChoice::Missing { probe_index: 2 }));
    assert_eq!(t.choice_across_gaps(1), Some(Action::Keep));
    assert_eq!(t.choice_after(3), Ok(Action::Switch(T12)));
    assert_eq!(t.choice_across_gaps(5), Some(Action::Terminate));
    // Idle probes after a CONVERGED: across them, the next segment's start is a switch.
    let events = [
        ev(0, Activated, T1),
        ev(1, Converged, T1),
        ev(3, Activated, T2),
    ];
    let (t, _) = Timeline::from_events(0..5, events, Some(EndReason::ProbeLimit));
    assert_eq!(t.choice_after(1), Err(NoChoice::Idle { probe_index: 2 }));
    assert_eq!(t.choice_across_gaps(1), Some(Action::Switch(T2)));
    assert_eq!(t.choice_across_gaps(4), None, "ended probe_limit");
}

#[test]
fn no_action_is_read_after_the_50th_probe() {
    let events = [
        ev(0, Activated, ContactSet::T2),
        ev(49, Converged, ContactSet::T2),
    ];
    let (t, _) = Timeline::from_events(0..50, events, Some(EndReason::Terminated));
    assert_eq!(t.choice_after(48), Ok(Action::Keep));
    assert_eq!(t.choice_after(49), Err(NoChoice::LastProbe));
    assert_eq!(t.choice_across_gaps(49), None);
}

#[test]
fn observations_follow_the_segment() {
    use ContactSet::*;
    let events = [ev(0, Activated, T1), ev(2, Activated, T12)];
    let log = log_of(4, &events, None);
    let o = |k| log.observation(k, 0.05).unwrap();
    assert!(o(0).epsilon_dot.is_nan() && o(2).epsilon_dot.is_nan());
    let e1 = epsilon_of(&contacts(1), T1, 0.05);
    let e0 = epsilon_of(&contacts(0), T1, 0.05);
    assert_eq!(o(1).epsilon, e1);
    assert_eq!(o(1).epsilon_dot, e1 - e0);
    assert_eq!(o(3).contact_set, T12);
    assert!(log.observation(4, 0.05).is_none());
    // Before the first ACTIVATED: no observation.
    let late = log_of(3, &[ev(1, Activated, T2)], None);
    assert!(late.observation(0, 0.05).is_none());
    assert_eq!(
        late.steps_to(1, 0.05).unwrap_err(),
        ReprobeError::NoController {
            trial_id: 7,
            probe_index: 0
        }
    );
}

#[test]
fn an_illegal_terminate_is_keep() {
    let o = |converged| Observation {
        probe_index: 3,
        contact_set: ContactSet::T1,
        epsilon: 0.1,
        epsilon_dot: -0.001,
        converged,
    };
    assert_eq!(legal(Action::Terminate, &o(false)), Action::Keep);
    assert_eq!(legal(Action::Terminate, &o(true)), Action::Terminate);
    let s = Action::Switch(ContactSet::T2);
    assert_eq!(legal(s, &o(false)), s);
}

#[test]
fn a_record_reads_back_as_it_ran() {
    use crate::trial::{Outcome, TrialRecord};
    use ContactSet::*;
    let obs = |k, set, converged| Observation {
        probe_index: k,
        contact_set: set,
        epsilon: f64::NAN,
        epsilon_dot: f64::NAN,
        converged,
    };
    let step = |k, set, converged, action| Step {
        contacts: contacts(k),
        observation: obs(k, set, converged),
        action,
        hand: None,
    };
    let record = TrialRecord {
        trial_id: 7,
        family: None,
        object: ObjectInfo {
            label: String::new(),
            dimensions: vec![],
            pose: crate::math::Pose::identity(),
            mesh_uri: String::new(),
        },
        steps: vec![
            step(0, T1, false, Some(Action::Keep)),
            step(1, T1, true, Some(Action::Switch(F12))),
            step(2, F12, false, Some(Action::Switch(T12))),
            step(3, T12, true, Some(Action::Terminate)),
        ],
        outcome: Outcome {
            trial_id: 7,
            end_reason: EndReason::Terminated,
            mu0: Some(0.1),
            score: 0.9,
            n_probes: 4,
        },
    };
    let log = LoggedTrial::from_record(&record);
    assert!(log.object.is_none(), "label \"\" is unknown");
    let steps = log.steps_to(3, 0.05).unwrap();
    for (got, want) in steps.iter().zip(&record.steps) {
        assert_eq!(got.observation.contact_set, want.observation.contact_set);
        assert_eq!(got.observation.converged, want.observation.converged);
    }
    let actions: Vec<_> = (0..4).map(|k| log.timeline.choice_after(k)).collect();
    assert_eq!(
        actions,
        record
            .steps
            .iter()
            .map(|s| Ok(s.action.unwrap()))
            .collect::<Vec<_>>()
    );
    assert_eq!(steps[3].action, None);
}

#[test]
fn the_first_probe_under_another_controller() {
    let log = log_of(3, &[ev(0, Activated, ContactSet::T1)], None);
    let cut = log.first_probe_under(ContactSet::T12).unwrap();
    assert_eq!(cut.contacts.len(), 1);
    assert_eq!(cut.timeline.active_set(0), Some(ContactSet::T12));
    assert_eq!(cut.steps_to(0, 0.05).unwrap().len(), 1);
}

use super::*;

fn contact(finger: u8, x: f64, nx: f64) -> ContactItem {
    ContactItem {
        finger,
        in_contact: true,
        position: [x, 0.01 * finger as f64, 0.0],
        normal: [nx, 0.1 * finger as f64, 0.0],
        normal_force: 0.07,
    }
}

/// A probe whose ε differs with `k` (the thumb drifts along y).
fn probe(trial_id: u32, k: u32) -> Event {
    let mut contacts = vec![
        contact(0, -0.03, -1.0),
        contact(1, 0.03, 1.0),
        contact(2, 0.03, 1.0),
    ];
    contacts[0].position[1] = 0.001 * k as f64;
    Event {
        log_time: 1000 + 10 * k as u64,
        body: EventBody::Probe(ProbeMsg {
            trial_id,
            probe_index: k,
            stamp_ns: 5_000 + k as i64,
            contacts,
        }),
    }
}

fn ctl(trial_id: u32, k: u32, kind: ControllerKind, set: &str, log_time: u64) -> Event {
    Event {
        log_time,
        body: EventBody::Controller(ControllerMsg {
            trial_id,
            probe_index: k,
            kind: Ok(kind),
            contact_set: set.into(),
        }),
    }
}

fn act(trial_id: u32, k: u32, set: &str) -> Event {
    ctl(
        trial_id,
        k,
        ControllerKind::Activated,
        set,
        999 + 10 * k as u64,
    )
}

fn conv(trial_id: u32, k: u32, set: &str) -> Event {
    ctl(
        trial_id,
        k,
        ControllerKind::Converged,
        set,
        1001 + 10 * k as u64,
    )
}

fn object() -> ObjectMsg {
    ObjectMsg {
        label: "cube".into(),
        dimensions: vec![0.05, 0.06, 0.07],
        pose: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0],
        mesh_uri: String::new(),
    }
}

fn trial(trial_id: u32, kind: TrialKind, log_time: u64, mu0: f64, reason: &str) -> Event {
    Event {
        log_time,
        body: EventBody::Trial(TrialMsg {
            trial_id,
            kind: Ok(kind),
            object: object(),
            mu0,
            score: if mu0.is_nan() {
                f64::NAN
            } else {
                (1.0 - mu0).max(0.0)
            },
            end_reason: reason.into(),
        }),
    }
}

fn started(trial_id: u32) -> Event {
    trial(trial_id, TrialKind::Started, 0, f64::NAN, "")
}

fn ended(trial_id: u32, mu0: f64, reason: &str) -> Event {
    trial(trial_id, TrialKind::Ended, 1_000_000, mu0, reason)
}

fn no_mu0(_: &[ContactPoint]) -> Result<Option<Real>, String> {
    Err("not called".into())
}

fn fixed_mu0(pts: &[ContactPoint]) -> Result<Option<Real>, String> {
    Ok(Some(0.1 * pts.len() as f64))
}

fn run(events: Vec<Event>) -> Assembled {
    assemble(events, &[], fixed_mu0, false).unwrap()
}

fn seg_of(a: &Assembled) -> Vec<(Option<i32>, bool)> {
    a.probes.iter().map(|p| (p.segment, p.converged)).collect()
}

fn spans(a: &Assembled) -> Vec<(i32, &'static str, u32, u32, bool)> {
    a.segments
        .iter()
        .map(|s| {
            (
                s.segment,
                s.contact_set.as_str(),
                s.first_probe,
                s.last_probe,
                s.converged,
            )
        })
        .collect()
}

#[test]
fn a_protocol_trial_gives_its_segments() {
    // ACT T1 @0, CONV @2, ACT T12 @3, ended at probe 5 "probe_limit".
    let mut ev = vec![started(1), act(1, 0, "T1")];
    ev.extend((0..6).map(|k| probe(1, k)));
    ev.push(conv(1, 2, "T1"));
    ev.push(act(1, 3, "T12"));
    ev.push(ended(1, 0.4, "probe_limit"));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 2, true), (1, "T12", 3, 5, false)]);
    assert_eq!(
        seg_of(&a),
        [
            (Some(0), false),
            (Some(0), false),
            (Some(0), true),
            (Some(1), false),
            (Some(1), false),
            (Some(1), false)
        ]
    );
    assert_eq!(a.segments[1].n_probes, 3);
    assert!(a.probes[0].epsilon_dot.is_nan());
    assert!(a.probes[3].epsilon_dot.is_nan(), "a segment's first probe");
    let d = a.probes[1].epsilon - a.probes[0].epsilon;
    assert!((a.probes[1].epsilon_dot - d).abs() < 1e-12);
    assert!((a.segments[0].epsilon_final - a.probes[2].epsilon).abs() < 1e-12);
    assert_eq!(a.probes[4].contact_set, Some(ContactSet::T12));
    assert_eq!(a.probes[0].stamp_ns, 5000);
    let t = &a.trials[0];
    assert_eq!(t.n_probes, 6);
    assert_eq!(t.mu0_source, Some("logged"));
    assert!((t.mu0 - 0.4).abs() < 1e-12);
    assert_eq!(t.end_reason.as_deref(), Some("probe_limit"));
    assert_eq!(t.object.as_ref().unwrap().label, "cube");
    assert!(a.warnings.is_empty(), "{:?}", a.warnings);
}

#[test]
fn epsilon_uses_the_enlisted_fingers_by_finger_id() {
    let mut ev = vec![act(1, 0, "T1")];
    ev.extend((0..2).map(|k| probe(1, k)));
    let mut shuffled = probe(1, 1);
    if let EventBody::Probe(p) = &mut shuffled.body {
        p.contacts.reverse();
        p.probe_index = 2;
    }
    ev.push(shuffled);
    let a = run(ev);
    let contacts: Vec<Contact> = match &probe(1, 1).body {
        EventBody::Probe(p) => p.contacts.iter().filter_map(to_contact).collect(),
        _ => unreachable!(),
    };
    let expected = grasp::epsilon::epsilon_of(&contacts, ContactSet::T1, ELL);
    assert!((a.probes[1].epsilon - expected).abs() < 1e-12);
    assert!((a.probes[2].epsilon - expected).abs() < 1e-12);
    // contacts keep message order
    assert_eq!(a.probes[2].contacts[0].finger, 2);
}

#[test]
fn activated_at_the_converged_probe_owns_it() {
    let mut ev = vec![act(1, 0, "T1")];
    ev.extend((0..5).map(|k| probe(1, k)));
    ev.push(conv(1, 2, "T1"));
    // logged before the CONVERGED in log time order, but the same probe: (k, log time)
    ev.push(ctl(1, 2, ControllerKind::Activated, "T2", 1025));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 1, true), (1, "T2", 2, 4, false)]);
    assert!(a.probes[1].converged, "the old segment's last probe");
    assert!(!a.probes[2].converged);
    assert!((a.segments[0].epsilon_final - a.probes[1].epsilon).abs() < 1e-12);
}

#[test]
fn two_activated_at_one_probe_the_later_wins() {
    let mut ev = vec![
        ctl(1, 0, ControllerKind::Activated, "T1", 5),
        ctl(1, 0, ControllerKind::Activated, "12", 7),
    ];
    ev.extend((0..3).map(|k| probe(1, k)));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "12", 0, 2, false)]);
    assert_eq!(a.warnings.len(), 1);
    assert!(a.warnings[0].contains("two ACTIVATED at probe 0"));
}

#[test]
fn later_in_log_time_wins_even_when_logged_first() {
    let mut ev = vec![
        ctl(1, 0, ControllerKind::Activated, "T1", 9),
        ctl(1, 0, ControllerKind::Activated, "12", 7),
    ];
    ev.extend((0..2).map(|k| probe(1, k)));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 1, false)]);
}

#[test]
fn converged_outside_any_segment_is_dropped() {
    let mut ev = vec![conv(1, 0, "T1"), act(1, 1, "T1")];
    ev.extend((0..5).map(|k| probe(1, k)));
    ev.push(conv(1, 2, "T1"));
    ev.push(conv(1, 3, "T1")); // idle: after the segment converged
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 1, 2, true)]);
    assert_eq!(a.warnings.len(), 2, "{:?}", a.warnings);
    assert!(a.warnings.iter().all(|w| w.contains("outside any segment")));
    // probe 0 before the first ACTIVATED, probes 3, 4 idle
    assert_eq!(
        seg_of(&a),
        [
            (None, false),
            (Some(0), false),
            (Some(0), true),
            (None, false),
            (None, false)
        ]
    );
    for k in [0, 3, 4] {
        let p = &a.probes[k];
        assert!(p.epsilon.is_nan() && p.epsilon_dot.is_nan() && p.contact_set.is_none());
    }
}

#[test]
fn activated_naming_no_recorded_probe_is_dropped() {
    let mut ev = vec![act(1, 0, "T1"), act(1, 7, "T2")];
    ev.extend((0..3).map(|k| probe(1, k)));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 2, false)]);
    assert!(a.warnings[0].contains("names no recorded probe"));
    assert_eq!(a.segments.len(), 1);
}

#[test]
fn gaps_in_probe_index_break_epsilon_dot() {
    let mut ev = vec![act(1, 0, "T1")];
    ev.extend([0, 1, 3, 4].map(|k| probe(1, k)));
    let a = run(ev);
    let dots: Vec<bool> = a.probes.iter().map(|p| p.epsilon_dot.is_nan()).collect();
    assert_eq!(dots, [true, false, true, false]);
    assert_eq!(spans(&a), [(0, "T1", 0, 4, false)]);
    assert_eq!(a.segments[0].n_probes, 5);
    assert_eq!(a.trials[0].n_probes, 4);
}

#[test]
fn segment_ending_before_a_gap_has_nan_epsilon_final() {
    let mut ev = vec![act(1, 0, "T1"), act(1, 3, "T2")];
    ev.extend([0, 1, 3].map(|k| probe(1, k)));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 2, false), (1, "T2", 3, 3, false)]);
    assert!(a.segments[0].epsilon_final.is_nan());
}

#[test]
fn events_are_taken_in_probe_index_then_log_time_order() {
    // Logged out of order: the ACTIVATED at 3 comes first in the file, with an earlier time.
    let mut ev = vec![
        ctl(1, 3, ControllerKind::Activated, "T2", 1),
        act(1, 0, "T1"),
    ];
    ev.extend((0..5).rev().map(|k| probe(1, k)));
    ev.push(ctl(1, 1, ControllerKind::Converged, "T1", 2));
    let a = run(ev);
    assert_eq!(spans(&a), [(0, "T1", 0, 1, true), (1, "T2", 3, 4, false)]);
    assert_eq!(
        a.probes.iter().map(|p| p.probe_index).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4]
    );
}

#[test]
fn nan_inf_and_zero_normals_keep_the_probe_with_nan_epsilon() {
    let mut ev = vec![act(1, 0, "T1")];
    for (k, bad) in [[f64::NAN, 0.0, 0.0], [f64::INFINITY, 0.0, 0.0], [0.0; 3]]
        .into_iter()
        .enumerate()
    {
        let mut p = probe(1, k as u32);
        if let EventBody::Probe(p) = &mut p.body {
            p.contacts[1].normal = bad;
        }
        ev.push(p);
    }
    ev.push(probe(1, 3));
    let a = run(ev);
    assert_eq!(a.probes.len(), 4);
    assert!(a.probes[..3].iter().all(|p| p.epsilon.is_nan()));
    assert!(a.probes[3].epsilon.is_finite());
    assert!(a.probes[3].epsilon_dot.is_nan());
}

#[test]
fn a_probe_logged_twice_with_other_contents_names_the_trial() {
    let mut second = probe(4, 1);
    if let EventBody::Probe(p) = &mut second.body {
        p.stamp_ns += 1;
    }
    let ev = vec![probe(4, 0), probe(4, 1), second];
    assert_eq!(
        assemble(ev, &[], no_mu0, false),
        Err(Conflict::Probe {
            trial_id: 4,
            probe_index: 1
        })
    );
}

#[test]
fn two_started_for_one_trial_id_is_an_error() {
    let mut again = started(9);
    again.log_time = 77;
    let ev = vec![started(9), probe(9, 0), again];
    assert_eq!(
        assemble(ev, &[], no_mu0, false),
        Err(Conflict::Started { trial_id: 9 })
    );
}

#[test]
fn measured_mu0_when_ended_has_none() {
    let mut ev = vec![started(1), act(1, 0, "T1")];
    ev.extend((0..3).map(|k| probe(1, k)));
    ev.push(act(1, 2, "T12"));
    ev.push(ended(1, f64::NAN, "terminated"));
    let a = run(ev);
    let t = &a.trials[0];
    assert_eq!(t.mu0_source, Some("measured"));
    assert!(
        (t.mu0 - 0.3).abs() < 1e-12,
        "three fingers of T12: {}",
        t.mu0
    );
    assert!((t.score - 0.7).abs() < 1e-12);
}

#[test]
fn measured_infinite_mu0_scores_zero() {
    fn inf(_: &[ContactPoint]) -> Result<Option<Real>, String> {
        Ok(None)
    }
    let ev = vec![
        act(1, 0, "T1"),
        probe(1, 0),
        ended(1, f64::NAN, "probe_limit"),
    ];
    let a = assemble(ev, &[], inf, false).unwrap();
    assert_eq!(a.trials[0].mu0, f64::INFINITY);
    assert_eq!(a.trials[0].score, 0.0);
    assert_eq!(a.trials[0].mu0_source, Some("measured"));
}

#[test]
fn aborted_trials_are_not_scored() {
    let ev = vec![act(1, 0, "T1"), probe(1, 0), ended(1, f64::NAN, "aborted")];
    let a = assemble(ev, &[], no_mu0, false).unwrap();
    let t = &a.trials[0];
    assert!(t.mu0.is_nan() && t.score.is_nan());
    assert_eq!(t.mu0_source, Some("logged"));
    assert_eq!(t.end_reason.as_deref(), Some("aborted"));
}

#[test]
fn trials_without_ended_or_started() {
    let ev = vec![act(1, 0, "T1"), probe(1, 0), started(2), probe(2, 0)];
    let a = run(ev);
    assert_eq!(a.trials.len(), 2);
    let t1 = &a.trials[0];
    assert!(t1.object.is_none());
    assert!(t1.end_reason.is_none() && t1.mu0_source.is_none());
    assert!(t1.mu0.is_nan() && t1.score.is_nan());
    let t2 = &a.trials[1];
    assert_eq!(t2.object, Some(object()));
    assert!(t2.end_reason.is_none());
    // trial 2 has a probe but no segment
    assert_eq!(a.probes[1].segment, None);
}

#[test]
fn unscorable_final_grasp_warns_and_stays_logged() {
    let mut p = probe(1, 0);
    if let EventBody::Probe(p) = &mut p.body {
        p.contacts[0].in_contact = false;
    }
    let ev = vec![act(1, 0, "T1"), p, ended(1, f64::NAN, "terminated")];
    let a = assemble(ev, &[], no_mu0, false).unwrap();
    assert!(a.trials[0].mu0.is_nan());
    assert_eq!(a.trials[0].mu0_source, Some("logged"));
    assert_eq!(a.warnings.len(), 1);
}

fn timed_trial(id: u32, t0: u64, with_start: bool, with_end: bool) -> Vec<Event> {
    let mut ev = Vec::new();
    let at = |mut e: Event, t: u64| {
        e.log_time = t;
        e
    };
    if with_start {
        ev.push(at(started(id), t0));
    }
    ev.push(at(act(id, 0, "T1"), t0 + 1));
    ev.push(at(probe(id, 0), t0 + 2));
    ev.push(at(probe(id, 1), t0 + 3));
    if with_end {
        ev.push(at(ended(id, 0.2, "probe_limit"), t0 + 4));
    }
    ev
}

fn damage(start: u64, end: u64) -> Damage {
    Damage {
        start,
        end,
        what: "test".into(),
    }
}

#[test]
fn damage_drops_the_trials_whose_span_overlaps_it() {
    let mut ev = timed_trial(1, 100, true, true);
    ev.extend(timed_trial(2, 200, true, true));
    ev.extend(timed_trial(3, 300, true, true));
    let a = assemble(ev.clone(), &[damage(203, 210)], fixed_mu0, false).unwrap();
    assert_eq!(a.dropped_trials, [2]);
    assert_eq!(
        a.trials.iter().map(|t| t.trial_id).collect::<Vec<_>>(),
        [1, 3]
    );
    assert!(a.probes.iter().all(|p| p.trial_id != 2));
    assert!(a.segments.iter().all(|s| s.trial_id != 2));
    // between trials: touches none
    let a = assemble(ev, &[damage(150, 190)], fixed_mu0, false).unwrap();
    assert!(a.dropped_trials.is_empty());
}

#[test]
fn spans_without_started_or_ended_reach_the_neighbours() {
    // Trial 2 lacks STARTED (span from trial 1's last message, 104) and ENDED (span to
    // trial 3's first message, 300).
    let mut ev = timed_trial(1, 100, true, true);
    ev.extend(timed_trial(2, 200, false, false));
    ev.extend(timed_trial(3, 300, true, true));
    let a = assemble(ev.clone(), &[damage(150, 160)], fixed_mu0, false).unwrap();
    assert_eq!(a.dropped_trials, [2]);
    let a = assemble(ev.clone(), &[damage(250, 260)], fixed_mu0, false).unwrap();
    assert_eq!(a.dropped_trials, [2]);
    // a truncated tail cuts only the open last trial
    let mut ev = timed_trial(1, 100, true, true);
    ev.extend(timed_trial(2, 200, true, false));
    let a = assemble(ev, &[damage(204, u64::MAX)], fixed_mu0, false).unwrap();
    assert_eq!(a.dropped_trials, [2]);
    assert_eq!(a.trials.len(), 1);
}

/// An ENDED with μ0 `mu0` and score `score`, whatever they are.
fn ended_with(trial_id: u32, mu0: f64, score: f64) -> Event {
    let mut e = ended(trial_id, f64::NAN, "terminated");
    if let EventBody::Trial(m) = &mut e.body {
        m.mu0 = mu0;
        m.score = score;
    }
    e
}

#[test]
fn finding_13_logged_scores_outside_the_definition_are_unknown() {
    let one = |end: Event, mu0_fn: super::Mu0Fn| {
        let ev = vec![started(1), act(1, 0, "T1"), probe(1, 0), end];
        assemble(ev, &[], mu0_fn, false).unwrap()
    };
    fn unscorable(_: &[ContactPoint]) -> Result<Option<Real>, String> {
        Err("no".into())
    }
    // A score of ±1e308 or +inf, a μ0 below 0 or of −inf, a finite μ0 above 1e3: a warning
    // naming the trial, and μ0 and score unknown (here the final grasp cannot be scored either).
    for (mu0, score) in [
        (0.2, 1e308),
        (0.2, -1e308),
        (0.2, f64::INFINITY),
        (f64::NAN, 5.0),
        (-3.0, 1.0),
        (f64::NEG_INFINITY, 0.0),
        (2e3, 0.0),
    ] {
        let a = one(ended_with(1, mu0, score), unscorable);
        let t = &a.trials[0];
        assert!(t.mu0.is_nan() && t.score.is_nan(), "{mu0} {score}: {t:?}");
        assert!(
            a.warnings
                .iter()
                .any(|w| w.starts_with("trial 1: ENDED carries")),
            "{mu0} {score}: {:?}",
            a.warnings
        );
    }
    // Taken as not computed, the final grasp is scored from its contacts.
    let a = one(ended_with(1, 0.2, 5.0), fixed_mu0);
    assert_eq!(a.trials[0].mu0_source, Some("measured"));
    assert!((a.trials[0].score - 0.8).abs() < 1e-12, "{:?}", a.trials[0]);
    // A score that disagrees with a valid μ0 is max(0, 1 − μ0).
    let a = one(ended_with(1, 0.25, 0.5), unscorable);
    assert_eq!((a.trials[0].mu0, a.trials[0].score), (0.25, 0.75));
    assert!(a.warnings.iter().any(|w| w.contains("not max(0, 1 − μ0)")));
    // Valid ones pass untouched and silently: +inf scores 0, NaN stays NaN.
    for (mu0, score) in [(0.25, 0.75), (f64::INFINITY, 0.0), (1e3, 0.0), (0.0, 1.0)] {
        let a = one(ended_with(1, mu0, score), unscorable);
        assert_eq!((a.trials[0].mu0, a.trials[0].score), (mu0, score));
        assert!(a.warnings.is_empty(), "{:?}", a.warnings);
    }
}

use super::*;
use crate::events::ContactItem;

type Msgs = Vec<(u64, EventBody)>;

fn contact(finger: u8, position: [f64; 3], normal: [f64; 3]) -> ContactItem {
    ContactItem {
        finger,
        in_contact: true,
        position,
        normal,
        normal_force: 0.07,
    }
}

/// A thumb facing two fingers across a 6 cm cube at the origin: outward unit normals.
fn contacts() -> Vec<ContactItem> {
    vec![
        contact(0, [-0.03, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        contact(1, [0.03, 0.01, 0.0], [1.0, 0.0, 0.0]),
        contact(2, [0.03, -0.01, 0.0], [1.0, 0.0, 0.0]),
    ]
}

fn probe(trial_id: u32, probe_index: u32) -> EventBody {
    EventBody::Probe(ProbeMsg {
        trial_id,
        probe_index,
        stamp_ns: 1_000 + i64::from(trial_id) * 1_000_000 + i64::from(probe_index) * 100,
        contacts: contacts(),
    })
}

fn controller(trial_id: u32, probe_index: u32, kind: ControllerKind, set: &str) -> EventBody {
    EventBody::Controller(ControllerMsg {
        trial_id,
        probe_index,
        kind: Ok(kind),
        contact_set: set.into(),
    })
}

fn cube() -> ObjectMsg {
    ObjectMsg {
        label: "cube".into(),
        dimensions: vec![0.06, 0.06, 0.06],
        pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        mesh_uri: String::new(),
    }
}

fn trial_event(
    trial_id: u32,
    kind: TrialKind,
    end_reason: &str,
    mu0: f64,
    score: f64,
) -> EventBody {
    EventBody::Trial(TrialMsg {
        trial_id,
        kind: Ok(kind),
        object: if kind == TrialKind::Started {
            cube()
        } else {
            ObjectMsg {
                label: String::new(),
                dimensions: vec![],
                pose: [0.0; 7],
                mesh_uri: String::new(),
            }
        },
        mu0,
        score,
        end_reason: end_reason.into(),
    })
}

/// A conforming trial: STARTED, ACTIVATED(T12) at 0, probes 0–2 (the same contacts, so ε̇ = 0),
/// CONVERGED at 2, ENDED "terminated" with μ0 0.25 and score 0.75.
fn good(trial_id: u32) -> Msgs {
    let bodies = vec![
        trial_event(trial_id, TrialKind::Started, "", f64::NAN, f64::NAN),
        controller(trial_id, 0, ControllerKind::Activated, "T12"),
        probe(trial_id, 0),
        probe(trial_id, 1),
        probe(trial_id, 2),
        controller(trial_id, 2, ControllerKind::Converged, "T12"),
        trial_event(trial_id, TrialKind::Ended, "terminated", 0.25, 0.75),
    ];
    bodies
        .into_iter()
        .enumerate()
        .map(|(i, b)| (u64::from(trial_id) * 1_000_000 + i as u64 * 10, b))
        .collect()
}

/// The kinds `check_trial` finds in `msgs`, by name.
fn kinds(msgs: &Msgs) -> Vec<&'static str> {
    let mut sink = Sink::new(100);
    check_trial(7, msgs, None, Settings::default(), &mut sink);
    sink.names()
}

fn probe_mut(msgs: &mut Msgs, k: u32) -> &mut ProbeMsg {
    msgs.iter_mut()
        .find_map(|(_, b)| match b {
            EventBody::Probe(p) if p.probe_index == k => Some(p),
            _ => None,
        })
        .unwrap()
}

fn converged_mut(msgs: &mut Msgs) -> &mut ControllerMsg {
    msgs.iter_mut()
        .find_map(|(_, b)| match b {
            EventBody::Controller(c) if c.kind == Ok(ControllerKind::Converged) => Some(c),
            _ => None,
        })
        .unwrap()
}

fn ended_mut(msgs: &mut Msgs) -> &mut TrialMsg {
    msgs.iter_mut()
        .find_map(|(_, b)| match b {
            EventBody::Trial(t) if t.kind == Ok(TrialKind::Ended) => Some(t),
            _ => None,
        })
        .unwrap()
}

#[test]
fn a_good_trial_conforms() {
    assert_eq!(kinds(&good(7)), Vec::<&str>::new());
    // The layout §4 reads (an ACTIVATED at the probe of the CONVERGED before it) conforms.
    let mut m = good(7);
    m.insert(6, (55, controller(7, 2, ControllerKind::Activated, "T1")));
    m.insert(7, (56, probe(7, 3)));
    m.insert(8, (57, controller(7, 3, ControllerKind::Converged, "T1")));
    assert_eq!(kinds(&m), Vec::<&str>::new());
}

/// Each broken trial names its kind, and only it.
#[test]
fn each_check_names_its_kind() {
    type Break = fn(&mut Msgs);
    let cases: Vec<(&[&str], Break)> = vec![
        (&["no_started"], |m| {
            m.remove(0);
        }),
        (&["before_started"], |m| m.swap(0, 1)),
        (&["started_twice"], |m| {
            let s = m[0].1.clone();
            m.insert(1, (1, s));
        }),
        (&["after_ended"], |m| m.push((999, probe(7, 3)))),
        (&["not_ended"], |m| {
            m.pop();
        }),
        (&["activated_missing"], |m| {
            m.retain(|(_, b)| !matches!(b, EventBody::Controller(_)));
            ended_mut(m).end_reason = "aborted".into();
        }),
        (&["activated_wrong_probe"], |m| {
            // A switch naming probe 3 after probe 1 (probe 2 is next).
            m.insert(4, (31, controller(7, 3, ControllerKind::Activated, "T1")));
            m.retain(|(_, b)| !matches!(b, EventBody::Controller(c) if c.kind == Ok(ControllerKind::Converged)));
            ended_mut(m).end_reason = "aborted".into();
        }),
        (&["activated_twice"], |m| {
            m.insert(2, (21, controller(7, 0, ControllerKind::Activated, "T1")));
            converged_mut(m).contact_set = "T1".into();
        }),
        (&["converged_wrong_probe"], |m| {
            converged_mut(m).probe_index = 1;
            // A probe 1 under a converged segment: the trial then idles at 2.
            ended_mut(m).end_reason = "aborted".into();
        }),
        (&["converged_outside_segment"], |m| {
            let c = m[5].1.clone();
            m.insert(6, (61, c));
        }),
        (&["converged_other_set"], |m| {
            converged_mut(m).contact_set = "T1".into();
        }),
        (&["unknown_event"], |m| {
            m.insert(
                5,
                (51, {
                    let mut c = controller(7, 2, ControllerKind::Converged, "T12");
                    if let EventBody::Controller(c) = &mut c {
                        c.kind = Err(9);
                    }
                    c
                }),
            );
        }),
        (&["unknown_contact_set"], |m| {
            m.insert(5, (51, controller(7, 3, ControllerKind::Activated, "T3")));
        }),
        (&["probe_index_gap"], |m| {
            // indices 0, 1, 3, 4, converged at 4
            probe_mut(m, 2).probe_index = 3;
            m.insert(5, (41, probe(7, 4)));
            converged_mut(m).probe_index = 4;
        }),
        // Going back to an index not recorded needs a gap first.
        (&["probe_index_gap", "probe_index_back"], |m| {
            // indices 0, 2, 1
            m.swap(3, 4);
        }),
        (&["probe_twice"], |m| {
            let mut p = probe(7, 1);
            if let EventBody::Probe(p) = &mut p {
                p.contacts[0].normal_force = 0.08;
            }
            m.insert(4, (31, p));
        }),
        (&["finger_missing"], |m| {
            probe_mut(m, 0).contacts.pop();
        }),
        (&["finger_twice"], |m| {
            let c = probe_mut(m, 0).contacts[1];
            probe_mut(m, 0).contacts.push(c);
        }),
        (&["unknown_finger"], |m| {
            let mut c = probe_mut(m, 1).contacts[1];
            c.finger = 3;
            probe_mut(m, 1).contacts.push(c);
        }),
        (&["position_not_finite"], |m| {
            probe_mut(m, 0).contacts[0].position[1] = f64::NAN
        }),
        (&["normal_not_finite"], |m| {
            probe_mut(m, 0).contacts[0].normal[2] = f64::INFINITY
        }),
        (&["normal_not_unit"], |m| {
            probe_mut(m, 0).contacts[0].normal = [-0.9, 0.0, 0.0]
        }),
        (&["normal_inward"], |m| {
            probe_mut(m, 0).contacts[0].normal = [1.0, 0.0, 0.0]
        }),
        (&["normal_not_zero"], |m| {
            let p = probe_mut(m, 0);
            p.contacts[1].in_contact = false;
            p.contacts[1].normal_force = 0.0;
            // ε at probe 0 is NaN; probe 1 is then the segment's first defined ε.
        }),
        (&["bad_normal_force"], |m| {
            probe_mut(m, 0).contacts[0].normal_force = -0.1
        }),
        (&["converged_above_delta"], |m| {
            // Probe 2's thumb turned: ε jumps.
            probe_mut(m, 2).contacts[0].normal = [-0.8, 0.6, 0.0];
        }),
        (&["unknown_end_reason"], |m| {
            ended_mut(m).end_reason = "done".into()
        }),
        (&["bad_mu0"], |m| ended_mut(m).mu0 = -0.5),
        (&["score_mismatch"], |m| ended_mut(m).score = 0.5),
        (&["terminated_unconverged"], |m| {
            m.retain(|(_, b)| !matches!(b, EventBody::Controller(c) if c.kind == Ok(ControllerKind::Converged)));
        }),
        (&["end_reason_mismatch"], |m| {
            ended_mut(m).end_reason = "probe_limit".into()
        }),
        (&["bad_object"], |m| {
            if let EventBody::Trial(t) = &mut m[0].1 {
                t.object.dimensions.pop();
            }
        }),
    ];
    for (names, break_it) in cases {
        let mut m = good(7);
        break_it(&mut m);
        assert_eq!(kinds(&m), names, "{names:?}");
    }
}

#[test]
fn too_many_probes_and_a_50th_probe() {
    // 51 probes, T12 active throughout, converged at the last.
    let mut m: Msgs = vec![
        (
            0,
            trial_event(7, TrialKind::Started, "", f64::NAN, f64::NAN),
        ),
        (1, controller(7, 0, ControllerKind::Activated, "T12")),
    ];
    for k in 0..51 {
        m.push((10 + u64::from(k), probe(7, k)));
    }
    m.push((100, controller(7, 50, ControllerKind::Converged, "T12")));
    m.push((
        101,
        trial_event(7, TrialKind::Ended, "terminated", 0.25, 0.75),
    ));
    assert_eq!(kinds(&m), vec!["too_many_probes"]);
    // 50 probes that end "probe_limit" without convergence conform; with one, they are
    // "terminated".
    m.retain(|(_, b)| !matches!(b, EventBody::Probe(p) if p.probe_index == 50));
    m.retain(
        |(_, b)| !matches!(b, EventBody::Controller(c) if c.kind == Ok(ControllerKind::Converged)),
    );
    ended_mut(&mut m).end_reason = "probe_limit".into();
    assert_eq!(kinds(&m), Vec::<&str>::new());
    m.insert(
        52,
        (99, controller(7, 49, ControllerKind::Converged, "T12")),
    );
    assert_eq!(kinds(&m), vec!["end_reason_mismatch"]);
}

#[test]
fn mu0_and_score_follow_section_3() {
    let ok = |mu0: f64, score: f64| {
        let mut m = good(7);
        let e = ended_mut(&mut m);
        e.mu0 = mu0;
        e.score = score;
        kinds(&m)
    };
    assert!(ok(f64::INFINITY, 0.0).is_empty());
    assert!(ok(f64::NAN, f64::NAN).is_empty());
    assert!(ok(1.5, 0.0).is_empty());
    assert_eq!(ok(f64::NAN, 0.75), vec!["score_mismatch"]);
    assert_eq!(ok(0.25, f64::NAN), vec!["score_mismatch"]);
    assert_eq!(ok(f64::NEG_INFINITY, 0.0), vec!["bad_mu0"]);
    assert_eq!(ok(5e3, 0.0), vec!["bad_mu0"]);
}

#[test]
fn delta_decides_convergence() {
    let mut m = good(7);
    probe_mut(&mut m, 2).contacts[0].normal = [-0.999, 0.0447, 0.0];
    let with = |delta| {
        let mut sink = Sink::new(10);
        check_trial(7, &m, None, Settings { delta, ell: ELL }, &mut sink);
        sink.names()
    };
    assert_eq!(with(1e-2), Vec::<&str>::new());
    assert_eq!(with(1e-4), vec!["converged_above_delta"]);
}

fn stream(runs: &[Msgs]) -> Checker {
    let mut checker = Checker::new(Settings::default(), Sink::new(100));
    for run in runs {
        for (t, body) in run {
            // Distinct payloads per message: its log time (repeats are tested apart).
            checker.push(Topic::Probe, *t, &t.to_le_bytes(), body.clone());
        }
    }
    checker.finish()
}

#[test]
fn across_trials() {
    let names = |runs: &[Msgs]| stream(runs).sink.names();
    assert_eq!(names(&[good(1), good(2), good(3)]), Vec::<&str>::new());
    // Trial 1 again after trial 2: after its ENDED.
    let late: Msgs = vec![(2_500_000, probe(1, 3))];
    assert_eq!(names(&[good(1), good(2), late]), vec!["after_ended"]);
    // Trial 1's ENDED after trial 2 began: not ended, then interleaved.
    let mut one = good(1);
    let ended = one.pop().unwrap();
    let resumed = vec![(2_500_000, ended.1)];
    assert_eq!(
        names(&[one, good(2), resumed]),
        vec!["not_ended", "trials_interleaved"]
    );
    // One id started twice in a recording.
    let mut again = good(1);
    for (t, _) in &mut again {
        *t += 5_000_000;
    }
    assert_eq!(
        names(&[good(1), good(2), again]),
        vec!["started_twice", "stamp_backwards"]
    );
}

#[test]
fn stamps_never_go_back() {
    let mut m = good(1);
    probe_mut(&mut m, 2).stamp_ns = 0;
    assert_eq!(stream(&[m]).sink.names(), vec!["stamp_backwards"]);
}

#[test]
fn exact_repeats_are_dropped_and_noted() {
    let mut checker = Checker::new(Settings::default(), Sink::new(100));
    for (t, body) in good(1) {
        checker.push(Topic::Probe, t, &t.to_le_bytes(), body.clone());
        if matches!(body, EventBody::Probe(_)) {
            checker.push(Topic::Probe, t, &t.to_le_bytes(), body);
        }
    }
    let checker = checker.finish();
    assert_eq!(checker.sink.names(), Vec::<&str>::new());
    assert!(
        checker.notes[0].starts_with("3 exact repeats"),
        "{:?}",
        checker.notes
    );
}

#[test]
fn listing_is_capped_and_counting_is_not() {
    let mut sink = Sink::new(2);
    for _ in 0..5 {
        sink.push(Violation::new(Kind::Damage, None, None, "", ""));
    }
    assert_eq!(sink.listed.len(), 2);
    assert_eq!(sink.counts[&Kind::Damage], 5);
}

#[test]
fn the_metadata_record() {
    let record = |pairs: &[(&str, &str)]| -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    let check = |r: Option<&BTreeMap<String, String>>| {
        let mut sink = Sink::new(10);
        let m = check_metadata(r, &mut sink);
        (sink.names(), m.delta, m.ell, m.notes.len())
    };
    let good = record(&[
        ("hand", "{}"),
        ("controller", r#"{"delta": 0.02, "ell": 0.04}"#),
        ("noise", "{}"),
    ]);
    assert_eq!(check(Some(&good)), (vec![], Some(0.02), Some(0.04), 0));
    // Absent: a note, no violation.
    assert_eq!(check(None), (vec![], None, None, 1));
    let no_noise = record(&[("hand", "{}"), ("controller", "{}")]);
    assert_eq!(check(Some(&no_noise)).0, vec!["metadata_key_missing"]);
    let bad_json = record(&[("hand", "{"), ("controller", "{}"), ("noise", "[1]")]);
    assert_eq!(check(Some(&bad_json)).0, vec!["metadata_unparsable"]);
    let bad_delta = record(&[
        ("hand", "{}"),
        ("controller", r#"{"delta": -1}"#),
        ("noise", "{}"),
    ]);
    assert_eq!(
        check(Some(&bad_delta)),
        (vec!["metadata_unparsable"], None, None, 0)
    );
}

#[test]
fn kinds_have_unique_snake_case_names() {
    let mut names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
    assert!(names.iter().all(|n| {
        n.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    }));
    let n = names.len();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), n);
    assert!(n >= 10);
}

#[test]
fn objects() {
    assert_eq!(object_problem(&cube()), None);
    let unknown = ObjectMsg {
        label: String::new(),
        dimensions: vec![],
        pose: [0.0; 7],
        mesh_uri: String::new(),
    };
    assert_eq!(object_problem(&unknown), None);
    let mut bad = cube();
    bad.label = "sphere".into();
    assert!(object_problem(&bad).is_some());
    let mut bad = cube();
    bad.pose[6] = 0.5;
    assert!(object_problem(&bad).is_some());
    let mut mesh = unknown.clone();
    mesh.label = "mesh".into();
    mesh.pose[6] = 1.0;
    assert!(object_problem(&mesh).is_some());
    mesh.mesh_uri = "package://m.stl".into();
    assert_eq!(object_problem(&mesh), None);
}

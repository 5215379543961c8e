//! The hand's run time against recordings (issue 11): each recorded trial's probes, fed to the
//! run time with the session's seed, reproduce every logged decision and every logged event —
//! through the Rust API and through `graspbag drive` — for recordings of native, explore and a
//! learned policy. (The C and Python bindings have their own tests of the same.)

use std::path::Path;

use grasp::contact::ContactSet;
use grasp::log::LoggedTrial;
use grasp::trial::{Action, TrialContext};
use runtime::trial::{Event, Runtime, RuntimePolicy};
use runtime::wire::WireContact;

use crate::support::*;

/// An event as both sides write it: name, probe index, contact set or end reason.
type Ev = (String, u32, Option<String>);

/// What the run time did on one trial: the action after each probe, and the events in order.
#[derive(Debug, PartialEq)]
struct Run {
    actions: Vec<Option<Action>>,
    events: Vec<Ev>,
}

/// What the log says the run time must do.
fn expected(log: &LoggedTrial) -> Run {
    let t = &log.timeline;
    let last = t.last_probe().expect("a probe");
    let first = t.segments()[0].contact_set;
    let mut events: Vec<Ev> = vec![
        ("STARTED".into(), 0, None),
        ("ACTIVATED".into(), 0, Some(first.to_string())),
    ];
    let mut actions = Vec::new();
    for k in 0..=last {
        let set = t.active_set(k).expect("a controller").to_string();
        if t.converged_at(k) {
            events.push(("CONVERGED".into(), k, Some(set)));
        }
        if k + 1 == grasp::trial::MAX_PROBES {
            actions.push(None); // no action is asked after the 50th probe
        } else {
            let choice = t.choice_after(k).expect("a choice");
            if let Action::Switch(next) = choice {
                events.push(("ACTIVATED".into(), k + 1, Some(next.to_string())));
            }
            actions.push(Some(choice));
        }
    }
    let end = t.end().expect("ENDED");
    events.push(("ENDED".into(), last, Some(end.as_str().into())));
    Run { actions, events }
}

fn ev(event: &Event) -> Ev {
    match *event {
        Event::Started { .. } => ("STARTED".into(), 0, None),
        Event::Activated {
            probe_index,
            contact_set,
        } => (
            "ACTIVATED".into(),
            probe_index,
            Some(contact_set.to_string()),
        ),
        Event::Converged {
            probe_index,
            contact_set,
        } => (
            "CONVERGED".into(),
            probe_index,
            Some(contact_set.to_string()),
        ),
        Event::Ended {
            probe_index,
            end_reason,
            ..
        } => (
            "ENDED".into(),
            probe_index,
            Some(end_reason.as_str().into()),
        ),
    }
}

/// Recordings of `policy` (30 trials, seed `seed`), read back: the session seed and the logs.
fn recorded(dir: &Path, policy: &str, seed: u64) -> Vec<LoggedTrial> {
    let out = dir.join(format!("rec-{}", policy.replace(['/', '.'], "_")));
    simulate(
        &out,
        &[
            "--trials",
            "30",
            "--policy",
            policy,
            "--seed",
            &seed.to_string(),
        ],
    );
    let mut logs = Vec::new();
    for session in sessions_in(&out) {
        let rec = ingest::read_recording(&out.join(session), &Default::default()).unwrap();
        let recorded_seed = rec.metadata.as_ref().unwrap()["simulator"]["seed"]
            .as_u64()
            .unwrap();
        assert_eq!(recorded_seed, seed);
        logs.extend(rec.trials.into_iter().map(|t| t.log));
    }
    assert_eq!(logs.len(), 30);
    logs
}

fn policies() -> Vec<(String, Option<RuntimePolicy>)> {
    let learned = fixture("replay/policy.json");
    let file = learn::policy::PolicyFile::read(&learned).unwrap();
    vec![
        ("native".into(), RuntimePolicy::by_name("native")),
        ("explore".into(), RuntimePolicy::by_name("explore")),
        (
            path(&learned).to_owned(),
            Some(RuntimePolicy::from_file(&file)),
        ),
    ]
}

#[test]
fn recorded_trials_replay_exactly_through_the_rust_api() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, (spec, policy)) in [5u64, 6, 7].into_iter().zip(policies()) {
        let mut runtime = Runtime::new(policy.unwrap());
        let (mut decisions, mut switches) = (0, 0);
        for log in recorded(dir.path(), &spec, seed) {
            let context = TrialContext::in_session(seed, log.trial_id);
            let begun = runtime.begin(log.trial_id, context.seed, None);
            let mut run = Run {
                actions: Vec::new(),
                events: begun.events.iter().map(ev).collect(),
            };
            for contacts in log.contacts.values() {
                let out = runtime.step(contacts).unwrap();
                run.actions.push(out.action);
                run.events.extend(out.events.iter().map(ev));
                if out.end.is_some() {
                    let outcome = runtime.finish(None).unwrap();
                    run.events
                        .push(ev(&Runtime::<RuntimePolicy>::ended(&outcome)));
                    break;
                }
            }
            decisions += run.actions.len();
            switches += run
                .actions
                .iter()
                .filter(|a| matches!(a, Some(Action::Switch(_))))
                .count();
            assert_eq!(run, expected(&log), "{spec}, trial {}", log.trial_id);
        }
        assert!(decisions > 100, "{spec}: {decisions} decisions");
        if spec != "native" {
            assert!(switches > 5, "{spec}: {switches} switches");
        }
    }
}

#[test]
fn recorded_trials_replay_exactly_through_drive() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, (spec, _)) in [5u64, 6, 7].into_iter().zip(policies()) {
        let logs = recorded(dir.path(), &spec, seed);
        let mut input = String::new();
        for log in &logs {
            input += &serde_json::json!({"begin": {"trial_id": log.trial_id}}).to_string();
            input += "\n";
            for (&k, contacts) in &log.contacts {
                let contacts: Vec<WireContact> = contacts.iter().map(WireContact::from).collect();
                input += &serde_json::json!({"probe": {
                    "trial_id": log.trial_id, "probe_index": k, "contacts": contacts}})
                .to_string();
                input += "\n";
            }
        }
        let out = run_with_stdin(
            &["drive", "--policy", &spec, "--seed", &seed.to_string()],
            &input,
        );
        let text = stdout(ok(&out));
        let mut lines = text
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap());
        for log in &logs {
            let begun = lines.next().unwrap();
            let mut run = Run {
                actions: Vec::new(),
                events: Vec::new(),
            };
            let push_events = |run: &mut Run, reply: &serde_json::Value| {
                for e in reply["events"].as_array().unwrap() {
                    let name = e["event"].as_str().unwrap().to_owned();
                    let detail = e
                        .get("contact_set")
                        .or(e.get("end_reason"))
                        .map(|v| v.as_str().unwrap().to_owned());
                    run.events
                        .push((name, e["probe_index"].as_u64().unwrap() as u32, detail));
                }
            };
            push_events(&mut run, &begun);
            for _ in &log.contacts {
                let reply = lines.next().unwrap();
                assert!(reply.get("error").is_none(), "{reply}");
                let action = match reply["action"].as_str() {
                    None => None,
                    Some("keep") => Some(Action::Keep),
                    Some("terminate") => Some(Action::Terminate),
                    Some("switch") => Some(Action::Switch(
                        reply["switch_to"]
                            .as_str()
                            .unwrap()
                            .parse::<ContactSet>()
                            .unwrap(),
                    )),
                    Some(other) => panic!("action {other}"),
                };
                run.actions.push(action);
                push_events(&mut run, &reply);
                // The ENDED event of the last probe carries μ0 and score of the measured grasp.
                if let Some(end) = reply["events"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|e| e["event"] == "ENDED")
                {
                    let score = end["score"].as_f64().unwrap();
                    let mu0 = end["mu0"].as_f64();
                    assert_eq!(score, grasp::mu0::score(mu0), "{end}");
                }
            }
            assert_eq!(run, expected(log), "drive {spec}, trial {}", log.trial_id);
        }
        assert!(lines.next().is_none());
    }
}

/// `drive --world` with a hand of kinematic chains answers each probe with the joint targets of
/// its commands: the commanded fingertip centres (contact + fingertip radius along the normal +
/// displacement) where reachable, within the joint limits always (issue 12).
#[test]
fn drive_with_a_hand_answers_joint_targets() {
    use crate::support::run_with_stdin;
    let contacts = r#"[{"finger": "T", "in_contact": true, "position": [0.0, -0.035, 0.0], "normal": [0, -1, 0]}, {"finger": "1", "in_contact": true, "position": [0.025, 0.025, 0.0], "normal": [0.7071067811865476, 0.7071067811865476, 0]}, {"finger": "2", "in_contact": true, "position": [-0.025, 0.025, 0.0], "normal": [-0.7071067811865476, 0.7071067811865476, 0]}]"#;
    let input = format!(
        "{{\"begin\": {{\"trial_id\": 1}}}}\n{{\"probe\": {{\"trial_id\": 1, \"probe_index\": 0, \"contacts\": {contacts}}}}}\n{{\"probe\": {{\"trial_id\": 1, \"probe_index\": 1, \"contacts\": {contacts}}}}}\n"
    );
    let out = run_with_stdin(
        &[
            "drive",
            "--policy",
            "always:T12",
            "--world",
            "stanford-jpl-3d",
        ],
        &input,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        crate::support::stderr(&out)
    );
    let hand = hand::Hand::new(&hand::stanford_jpl()).unwrap();
    let given: serde_json::Value = serde_json::from_str(contacts).unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert!(lines[0].get("joint_targets").is_none());
    // The second probe repeats the first: ε̇ = 0, the controller converged and terminates,
    // and commands nothing.
    assert_eq!(lines[1]["commands"].as_object().unwrap().len(), 3);
    assert_eq!(lines[2]["action"], "terminate");
    for answer in &lines[1..] {
        let commands = answer["commands"].as_object().unwrap();
        let targets = answer["joint_targets"].as_object().unwrap();
        assert_eq!(
            commands.keys().collect::<Vec<_>>(),
            targets.keys().collect::<Vec<_>>()
        );
        for (name, t) in targets {
            let (i, finger) = match name.as_str() {
                "T" => (0, grasp::contact::Finger::T),
                "1" => (1, grasp::contact::Finger::F1),
                _ => (2, grasp::contact::Finger::F2),
            };
            let joints: Vec<f64> = serde_json::from_value(t["joints"].clone()).unwrap();
            for (q, j) in joints.iter().zip(hand.joints(finger)) {
                assert!(j.limits[0] <= *q && *q <= j.limits[1]);
            }
            assert_eq!(t["clamped"], false, "{name}: {t}");
            let v = |x: &serde_json::Value| {
                let a: [f64; 3] = serde_json::from_value(x.clone()).unwrap();
                grasp::math::Vector::new(a[0], a[1], a[2])
            };
            let c = &given[i];
            let expected =
                v(&c["position"]) + v(&c["normal"]) * hand.fingertip_radius() + v(&commands[name]);
            let tip = hand.fingertip(finger, &joints);
            assert!(
                (tip.coords - expected).norm() < 1e-5,
                "{name}: {tip} vs {expected}"
            );
        }
    }
    let planar = run_with_stdin(&["drive", "--policy", "native", "--world", "planar"], "");
    assert_eq!(planar.status.code(), Some(2));
    assert!(crate::support::stderr(&planar).contains("no hand of kinematic chains"));
}

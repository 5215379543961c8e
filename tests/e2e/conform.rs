//! `graspbag conform` (docs/design.md §2, §2a, §7): every recording the project writes
//! conforms; the rosbags fixture does where it applies; and recordings broken on purpose — a
//! simulated session written with the project's own writer, one thing broken in each — fail
//! with exit 1, naming what is wrong.

use std::collections::BTreeMap;
use std::path::Path;

use grasp::trial::{EndReason, TrialRecord};
use schemas::bag::{RecordOptions, Recorder};
use schemas::msgs::{ControllerEvent, Time, TrialEvent};
use schemas::topics::Topics;
use sim::record::{Message, TrialMessage, trial_messages};

use crate::support::*;

/// `graspbag conform --json ARGS…`: its exit code and JSON.
fn conform(args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let mut all = vec!["conform", "--json"];
    all.extend(args);
    let out = run(all);
    let json = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: stdout {} stderr {}", stdout(&out), stderr(&out)));
    (out.status.code(), json)
}

/// The kinds a conform JSON counts, by name.
fn kinds(json: &serde_json::Value) -> Vec<String> {
    json["counts"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect()
}

#[test]
fn what_the_project_writes_conforms() {
    let tmp = tempfile::tempdir().unwrap();
    let always = first_controller_policy(tmp.path(), "always-t12.json", "T12");
    let learned = fixture("replay/policy.json");
    let mut recordings = vec![path(&fixture("replay/recordings/explore-s11-0000")).to_owned()];
    for (name, policy) in [
        ("native", "native"),
        ("explore", "explore"),
        ("learned", path(&learned)),
        ("always", path(&always)),
    ] {
        let out = tmp.path().join(name);
        simulate(
            &out,
            &[
                "--trials",
                "150",
                "--trials-per-session",
                "75",
                "--policy",
                policy,
                "--seed",
                "21",
            ],
        );
        recordings.extend(sessions_in(&out));
    }
    let args: Vec<&str> = recordings.iter().map(String::as_str).collect();
    let (code, json) = conform(&args);
    assert_eq!(code, Some(0), "{json:#}");
    assert_eq!(json["conforms"], true);
    assert_eq!(json["violations"], 0);
    let reports = json["recordings"].as_array().unwrap();
    assert_eq!(reports.len(), 9);
    for r in reports {
        assert_eq!(r["delta_source"], "metadata", "{r:#}");
        assert!(r["trials"].as_u64().unwrap() > 0);
        assert_eq!(r["notes"], serde_json::json!([]), "{r:#}");
    }
    // The table says so too.
    let out = run(["conform", args[0]]);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        stdout(&out).contains("conforms: no violations in 1 recording\n"),
        "{}",
        stdout(&out)
    );
}

/// The rosbags fixture was written by hand by the protocol, without a metadata record and with
/// contacts made up rather than measured: it conforms except where its made-up contacts do not
/// give |ε̇| < δ at trial 0's two CONVERGED, and with a δ they meet it conforms.
#[test]
fn the_rosbags_fixture_conforms_where_it_applies() {
    let bag = fixture("rosbags/rosbags_session");
    let (code, json) = conform(&[path(&bag)]);
    assert_eq!(code, Some(1));
    assert_eq!(kinds(&json), ["converged_above_delta"]);
    let r = &json["recordings"][0];
    let listed = r["listed"].as_array().unwrap();
    let at: Vec<(u64, u64)> = listed
        .iter()
        .map(|v| {
            (
                v["trial_id"].as_u64().unwrap(),
                v["probe_index"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(at, [(0, 5), (0, 9)]);
    assert_eq!(r["delta_source"], "default");
    assert!(
        r["notes"][0]
            .as_str()
            .unwrap()
            .contains("no `graspbag` metadata record")
    );
    let (code, json) = conform(&[path(&bag), "--delta", "0.2"]);
    assert_eq!(code, Some(0), "{json:#}");
    assert_eq!(json["recordings"][0]["delta_source"], "--delta");
}

/// Two native trials of seed 4 that terminated after at least four probes: what is broken.
fn good_trials() -> Vec<TrialRecord> {
    let (_, records) = simulated_trials(4, 20, grasp::policies::Native::new);
    let good: Vec<TrialRecord> = records
        .into_iter()
        .filter(|r| r.outcome.end_reason == EndReason::Terminated && r.steps.len() >= 4)
        .take(2)
        .collect();
    assert_eq!(good.len(), 2);
    good
}

/// Writes the trials' messages as a bare .mcap with the project's writer, log time = the
/// `stamp_ns` of each (headers as the messages say), with `metadata` as the record.
fn write(path: &Path, trials: &[Vec<TrialMessage>], metadata: BTreeMap<String, String>) {
    write_with(path, trials, metadata, RecordOptions::default());
}

fn write_with(
    path: &Path,
    trials: &[Vec<TrialMessage>],
    metadata: BTreeMap<String, String>,
    options: RecordOptions,
) {
    let mut rec = Recorder::create(path, options).unwrap();
    let ch = Topics::default().add_channels(&mut rec).unwrap();
    rec.set_metadata("graspbag", metadata).unwrap();
    let mut all: Vec<&TrialMessage> = trials.iter().flatten().collect();
    all.sort_by_key(|m| m.stamp_ns);
    for m in all {
        let channel = match m.message {
            Message::Trial(_) => ch.trial,
            Message::Controller(_) => ch.controller,
            Message::Probe(_) => ch.probe,
            // Not a protocol topic: conformance is about the three.
            Message::Hand(_) => continue,
        };
        let t = m.stamp_ns as u64;
        rec.write(channel, t, t, &m.message.to_cdr()).unwrap();
    }
    rec.finish().unwrap();
}

fn probes(msgs: &mut [TrialMessage]) -> impl Iterator<Item = &mut schemas::msgs::TactileProbe> {
    msgs.iter_mut().filter_map(|m| match &mut m.message {
        Message::Probe(p) => Some(p),
        _ => None,
    })
}

fn probe(msgs: &mut [TrialMessage], k: u32) -> &mut schemas::msgs::TactileProbe {
    probes(msgs).find(|p| p.probe_index == k).unwrap()
}

fn ended(msgs: &mut [TrialMessage]) -> &mut TrialEvent {
    match &mut msgs.last_mut().unwrap().message {
        Message::Trial(e) if e.event == TrialEvent::ENDED => e,
        _ => panic!("the last message is ENDED"),
    }
}

fn position_of(msgs: &[TrialMessage], f: impl Fn(&Message) -> bool) -> usize {
    msgs.iter().position(|m| f(&m.message)).unwrap()
}

fn is_converged(m: &Message) -> bool {
    matches!(m, Message::Controller(c) if c.event == ControllerEvent::CONVERGED)
}

/// A message's copy `after_ns` later.
fn later(m: &TrialMessage, after_ns: i64) -> TrialMessage {
    let mut m = m.clone();
    m.stamp_ns += after_ns;
    m
}

type Metadata = BTreeMap<String, String>;
type Break = fn(&mut Vec<TrialMessage>, &mut Vec<TrialMessage>, &mut Metadata);

/// Recordings broken on purpose, one thing each (in the first of two trials, or in the
/// metadata record), and the kinds conform names for each: the one broken first, then any
/// that follow from it.
#[test]
fn broken_recordings_name_their_violation() {
    let cases: Vec<(&str, &[&str], Break)> = vec![
        ("STARTED after ACTIVATED", &["before_started"], |a, _, _| {
            a[0].stamp_ns += 1_500;
        }),
        (
            "a second STARTED of one trial id",
            &["started_twice"],
            |a, b, _| {
                let id = match &a[0].message {
                    Message::Trial(e) => e.trial_id,
                    _ => unreachable!(),
                };
                for m in b.iter_mut() {
                    match &mut m.message {
                        Message::Trial(e) => e.trial_id = id,
                        Message::Controller(c) => c.trial_id = id,
                        Message::Probe(p) => p.trial_id = id,
                        Message::Hand(h) => h.trial_id = id,
                    }
                }
            },
        ),
        ("a probe after ENDED", &["after_ended"], |a, _, _| {
            let last_probe = a
                .iter()
                .rposition(|m| matches!(m.message, Message::Probe(_)))
                .unwrap();
            let mut extra = later(&a[last_probe], 10_000);
            extra.stamp_ns = a.last().unwrap().stamp_ns + 10_000;
            if let Message::Probe(p) = &mut extra.message {
                p.probe_index += 1;
            }
            a.push(extra);
        }),
        ("no ENDED", &["not_ended"], |a, _, _| {
            a.pop();
        }),
        (
            "no ACTIVATED at probe 0",
            &[
                "activated_missing",
                "converged_outside_segment",
                "terminated_unconverged",
            ],
            |a, _, _| {
                a.remove(1);
            },
        ),
        (
            "ACTIVATED of an unknown contact set",
            &[
                "unknown_contact_set",
                "activated_missing",
                "converged_outside_segment",
                "terminated_unconverged",
            ],
            |a, _, _| {
                if let Message::Controller(c) = &mut a[1].message {
                    c.contact_set = "T3".into();
                }
            },
        ),
        ("probe 1 missing", &["probe_index_gap"], |a, _, _| {
            let at = position_of(a, |m| matches!(m, Message::Probe(p) if p.probe_index == 1));
            a.remove(at);
        }),
        ("probe 1 twice, different", &["probe_twice"], |a, _, _| {
            let at = position_of(a, |m| matches!(m, Message::Probe(p) if p.probe_index == 1));
            let mut twice = later(&a[at], 10);
            if let Message::Probe(p) = &mut twice.message {
                p.contacts[0].normal_force += 0.01;
            }
            a.insert(at + 1, twice);
        }),
        (
            "finger 2 missing from probe 0",
            &["finger_missing"],
            |a, _, _| {
                probe(a, 0).contacts.retain(|c| c.finger != 2);
            },
        ),
        ("a normal of length 2", &["normal_not_unit"], |a, _, _| {
            let n = &mut probe(a, 0).contacts[0].normal;
            (n.x, n.y, n.z) = (2.0 * n.x, 2.0 * n.y, 2.0 * n.z);
        }),
        ("an inward normal", &["normal_inward"], |a, _, _| {
            let n = &mut probe(a, 0).contacts[1].normal;
            (n.x, n.y, n.z) = (-n.x, -n.y, -n.z);
        }),
        (
            "a header stamp going back",
            &["stamp_backwards"],
            |a, _, _| {
                let stamp = probe(a, 0).header.stamp;
                probe(a, 2).header.stamp = Time {
                    sec: stamp.sec - 1,
                    ..stamp
                };
            },
        ),
        (
            "CONVERGED removed",
            &["terminated_unconverged"],
            |a, _, _| {
                a.retain(|m| !is_converged(&m.message));
            },
        ),
        (
            "δ in the record far below the recorded |ε̇|",
            &["converged_above_delta"],
            |_, _, meta| {
                let mut controller: serde_json::Value =
                    serde_json::from_str(&meta["controller"]).unwrap();
                controller["delta"] = serde_json::json!(1e-12);
                meta.insert("controller".into(), controller.to_string());
            },
        ),
        (
            "an unknown end_reason",
            &["unknown_end_reason"],
            |a, _, _| {
                ended(a).end_reason = "success".into();
            },
        ),
        (
            "a score that is not max(0, 1 − μ0)",
            &["score_mismatch"],
            |a, _, _| {
                let e = ended(a);
                e.score = (e.score + 0.1) % 1.0;
            },
        ),
        ("a negative μ0", &["bad_mu0"], |a, _, _| {
            ended(a).mu0 = -0.25;
        }),
        (
            "51 probes",
            &["too_many_probes", "end_reason_mismatch"],
            |a, _, _| {
                // Probes copied on to index 50 after the convergence; ENDED "probe_limit".
                let last = a.len() - 1;
                let at = position_of(a, is_converged);
                let template = a[at - 1].clone();
                let first = match &template.message {
                    Message::Probe(p) => p.probe_index + 1,
                    _ => unreachable!(),
                };
                let mut extra = Vec::new();
                for k in first..=50 {
                    let mut m = later(&template, i64::from(k - first + 1) * 10_000);
                    if let Message::Probe(p) = &mut m.message {
                        p.probe_index = k;
                        p.header.stamp = Time::from_nanos(m.stamp_ns);
                    }
                    extra.push(m);
                }
                a.remove(at);
                let mut end = a.remove(last - 1);
                end.stamp_ns = extra.last().unwrap().stamp_ns + 10;
                a.extend(extra);
                a.push(end);
                ended(a).end_reason = "probe_limit".into();
            },
        ),
        (
            "no `noise` in the metadata record",
            &["metadata_key_missing"],
            |_, _, meta| {
                meta.remove("noise");
            },
        ),
        (
            "a metadata key that is not JSON",
            &["metadata_unparsable"],
            |_, _, meta| {
                meta.insert("hand".into(), "{fingers: 3".into());
            },
        ),
    ];
    let tmp = tempfile::tempdir().unwrap();
    let trials = good_trials();
    let settings = sim::SimSettings::default().with_seed(4);
    let good = || {
        (
            trial_messages(&trials[0]),
            trial_messages(&trials[1]),
            settings.to_metadata_record(),
        )
    };
    // Unbroken, the two trials conform.
    let (a, b, meta) = good();
    let file = tmp.path().join("good.mcap");
    write(&file, &[a, b], meta);
    let (code, json) = conform(&[path(&file)]);
    assert_eq!(code, Some(0), "{json:#}");

    let mut named = std::collections::BTreeSet::new();
    for (i, (what, expected, break_it)) in cases.iter().enumerate() {
        let (mut a, mut b, mut meta) = good();
        break_it(&mut a, &mut b, &mut meta);
        let file = tmp.path().join(format!("broken-{i:02}.mcap"));
        write(&file, &[a, b], meta);
        let (code, json) = conform(&[path(&file)]);
        assert_eq!(code, Some(1), "{what}: {json:#}");
        let mut want: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(kinds(&json), want, "{what}: {json:#}");
        // The first kind named is listed, with the trial and what was expected and found.
        let listed = &json["recordings"][0]["listed"];
        let first = listed
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["kind"] == expected[0])
            .unwrap_or_else(|| panic!("{what}: {listed:#}"));
        assert!(!first["expected"].as_str().unwrap().is_empty());
        assert!(!first["found"].as_str().unwrap().is_empty());
        if !first["kind"].as_str().unwrap().starts_with("metadata") {
            assert_eq!(first["trial_id"], trials[0].trial_id, "{what}: {first:#}");
        }
        named.insert(expected[0]);
    }
    assert!(named.len() >= 10, "{named:?}");
}

/// The table names file, trial, probe, kind, expected and found, and the count by kind; the
/// listing is capped per kind while the counts stay complete.
#[test]
fn the_listing_is_capped_and_the_counts_are_complete() {
    let tmp = tempfile::tempdir().unwrap();
    let trials = good_trials();
    let (mut a, b) = (trial_messages(&trials[0]), trial_messages(&trials[1]));
    // Every probe of the first trial has a normal of length 2.
    let n = probes(&mut a)
        .map(|p| {
            let n = &mut p.contacts[2].normal;
            (n.x, n.y, n.z) = (2.0 * n.x, 2.0 * n.y, 2.0 * n.z);
        })
        .count() as u64;
    let file = tmp.path().join("long.mcap");
    write(
        &file,
        &[a, b],
        sim::SimSettings::default()
            .with_seed(4)
            .to_metadata_record(),
    );
    let (code, json) = conform(&[path(&file), "--max-per-kind", "2"]);
    assert_eq!(code, Some(1));
    assert_eq!(json["counts"]["normal_not_unit"], n);
    let r = &json["recordings"][0];
    assert_eq!(r["listed"].as_array().unwrap().len(), 2);
    assert_eq!(r["unlisted"], n - 2);
    let v = &r["listed"][1];
    assert_eq!(v["probe_index"], 1);

    let out = run(["conform", path(&file), "--max-per-kind", "2"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    let id = trials[0].trial_id;
    assert!(
        text.contains(&format!("trial {id:>5}  probe   1  normal_not_unit")),
        "{text}"
    );
    assert!(text.contains("expected a unit normal"), "{text}");
    assert!(
        text.contains(&format!("… and {} more normal_not_unit", n - 2)),
        "{text}"
    );
    assert!(
        text.contains(&format!("{n} violations in 1 recording:\n")),
        "{text}"
    );
}

#[test]
fn an_unreadable_recording_is_exit_2_naming_it_and_a_cut_one_a_violation() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("notes.mcap");
    std::fs::write(&file, "not a recording").unwrap();
    let good = fixture("replay/recordings/explore-s11-0000");
    let out = run(["conform", path(&good), path(&file)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains(path(&file)), "{}", stderr(&out));
    // A recording of the three topics with no message on them: nothing to judge.
    let empty = tmp.path().join("empty.mcap");
    write(
        &empty,
        &[],
        sim::SimSettings::default().to_metadata_record(),
    );
    let out = run(["conform", path(&empty)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains(path(&empty)), "{}", stderr(&out));
    // A recording cut short is read as far as it goes, and the cut is a violation.
    let trials = good_trials();
    let whole = tmp.path().join("whole.mcap");
    write_with(
        &whole,
        &[trial_messages(&trials[0]), trial_messages(&trials[1])],
        sim::SimSettings::default().to_metadata_record(),
        RecordOptions::default().with_chunk_size(2048),
    );
    let bytes = std::fs::read(&whole).unwrap();
    let cut = tmp.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let (code, json) = conform(&[path(&cut)]);
    assert_eq!(code, Some(1), "{json:#}");
    assert!(kinds(&json).contains(&"damage".to_owned()), "{json:#}");
    let out = run(["conform", path(&good), "--delta", "-1"]);
    assert_eq!(out.status.code(), Some(2));
}

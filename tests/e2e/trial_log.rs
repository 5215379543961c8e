//! The one trial log (docs/design.md §2a, `grasp::log`) as the three readers of a recording see
//! it: ingest's tables, offline learning (which reads the tables) and replay (which reads the
//! recording), on a layout the simulator never writes; and a dataset ingested on other topic
//! names, which learning re-probes through the topics its manifest recorded.

use std::path::Path;

use arrow_array::{BooleanArray, Float64Array, StringArray, UInt32Array};
use grasp::contact::ContactSet;
use grasp::epsilon::ELL;
use grasp::trial::{Action, Observation};
use schemas::bag::{RecordOptions, Recorder};
use schemas::dataset::{Table, TableKind};
use schemas::msgs::{
    ControllerEvent, Header, ObjectDescription, Point, Pose, Quaternion, RosMessage, TactileProbe,
    Time, TrialEvent,
};
use schemas::topics::Topics;

use crate::support::*;

fn header(t: u64) -> Header {
    Header {
        stamp: Time::from_nanos(t as i64),
        frame_id: "hand".into(),
    }
}

/// A bare recording of one trial in which the ACTIVATED of the switch names the probe of the
/// CONVERGED before it (probe 3), as a recorder that publishes the switch where it decided it
/// would: T1 from probe 0, CONVERGED(T1) at 3, ACTIVATED(T12) at 3, CONVERGED(T12) at 6,
/// terminated after probe 6. The simulator's world is in the metadata record.
fn write_k_minus_one_layout(path: &Path) {
    let mut rec = Recorder::create(path, RecordOptions::default()).unwrap();
    let ch = Topics::default().add_channels(&mut rec).unwrap();
    rec.set_metadata("graspbag", sim::SimSettings::default().to_metadata_record())
        .unwrap();
    // Each message 1 µs after the one before, its header stamped with its log time.
    let mut t = 1_000_000_000u64;
    let mut put = |channel, payload: &dyn Fn(Header) -> Vec<u8>| {
        t += 1_000;
        rec.write(channel, t, t, &payload(header(t))).unwrap();
    };
    let controller = |k: u32, event: u8, set: &'static str| {
        move |header| {
            ControllerEvent {
                header,
                trial_id: 0,
                probe_index: k,
                event,
                contact_set: set.into(),
            }
            .to_cdr()
        }
    };
    put(ch.trial, &|header| {
        TrialEvent {
            header,
            trial_id: 0,
            event: TrialEvent::STARTED,
            object: ObjectDescription {
                label: "cylinder".into(),
                dimensions: vec![0.03, 0.1],
                pose: Pose {
                    position: Point {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                    },
                    orientation: Quaternion::default(),
                },
                mesh_uri: String::new(),
            },
            mu0: f64::NAN,
            score: f64::NAN,
            end_reason: String::new(),
        }
        .to_cdr()
    });
    put(
        ch.controller,
        &controller(0, ControllerEvent::ACTIVATED, "T1"),
    );
    for k in 0..7 {
        put(ch.probe, &|header| {
            TactileProbe {
                header,
                trial_id: 0,
                probe_index: k,
                contacts: crate::recordings::contacts(k),
            }
            .to_cdr()
        });
        if k == 3 {
            put(
                ch.controller,
                &controller(3, ControllerEvent::CONVERGED, "T1"),
            );
            put(
                ch.controller,
                &controller(3, ControllerEvent::ACTIVATED, "T12"),
            );
        }
        if k == 6 {
            put(
                ch.controller,
                &controller(6, ControllerEvent::CONVERGED, "T12"),
            );
        }
    }
    put(ch.trial, &|header| {
        TrialEvent {
            header,
            trial_id: 0,
            event: TrialEvent::ENDED,
            object: ObjectDescription::default(),
            mu0: 0.2,
            score: 0.8,
            end_reason: "terminated".into(),
        }
        .to_cdr()
    });
    rec.finish().unwrap();
}

/// Each probe row of the probes table as an observation (`None` outside segments).
fn table_observations(dataset: &Path) -> Vec<Option<Observation>> {
    let mut table = Table::open(
        dataset,
        TableKind::Probes,
        &[
            "probe_index",
            "contact_set",
            "epsilon",
            "epsilon_dot",
            "converged",
        ],
    )
    .unwrap();
    let mut out = Vec::new();
    while let Some(batch) = table.next_batch() {
        let batch = batch.unwrap();
        let k = batch
            .column::<UInt32Array>("probe_index", "uint32")
            .unwrap();
        let set = batch.column::<StringArray>("contact_set", "utf8").unwrap();
        let e = batch.column::<Float64Array>("epsilon", "double").unwrap();
        let d = batch
            .column::<Float64Array>("epsilon_dot", "double")
            .unwrap();
        let c = batch.column::<BooleanArray>("converged", "bool").unwrap();
        for i in 0..batch.rows() {
            out.push(set.opt(i).map(|s| Observation {
                probe_index: k.get(i).unwrap(),
                contact_set: s.parse().unwrap(),
                epsilon: e.get(i).unwrap(),
                epsilon_dot: d.get(i).unwrap(),
                converged: c.get(i).unwrap(),
            }));
        }
    }
    out
}

fn same(a: &Observation, b: &Observation) -> bool {
    a.probe_index == b.probe_index
        && a.contact_set == b.contact_set
        && a.epsilon.to_bits() == b.epsilon.to_bits()
        && a.epsilon_dot.to_bits() == b.epsilon_dot.to_bits()
        && a.converged == b.converged
}

#[test]
fn activated_at_the_converged_probe_reads_the_same_in_tables_learning_and_replay() {
    let tmp = tempfile::tempdir().unwrap();
    let recording = tmp.path().join("robot.mcap");
    write_k_minus_one_layout(&recording);
    let dataset = tmp.path().join("dataset");
    ok(&ingest(&[&recording], &dataset));

    // The tables: the old segment ends at probe 2, converged; probe 3 is T12's first.
    let tables = table_observations(&dataset);
    assert_eq!(tables.len(), 7);
    let table: Vec<Observation> = tables.into_iter().map(Option::unwrap).collect();
    assert!(table[2].converged && table[2].contact_set == ContactSet::T1);
    assert!(!table[3].converged && table[3].contact_set == ContactSet::T12);
    assert!(table[3].epsilon_dot.is_nan());
    assert!(table[6].converged);

    // Offline learning reads the same observations, and a switch after probe 2.
    let mut learned = Vec::new();
    learn::offline::for_each_logged_trial::<learn::offline::OfflineError>(&dataset, |t| {
        learned.extend(t.steps);
        Ok(())
    })
    .unwrap();
    assert_eq!(learned.len(), 7);
    for ((o, _), t) in learned.iter().zip(&table) {
        assert!(same(o, t), "learning {o:?}, table {t:?}");
    }
    let actions: Vec<Option<Action>> = learned.iter().map(|(_, a)| *a).collect();
    assert_eq!(actions[2], Some(Action::Switch(ContactSet::T12)));
    assert_eq!(actions[6], Some(Action::Terminate));

    // Replay (and the re-prober) read the recording itself: the same again.
    let read = replay::input::read_recording(&recording, &Topics::default(), None).unwrap();
    let log = &read.trials[0].log;
    for (k, t) in table.iter().enumerate() {
        let o = log.observation(k as u32, ELL).unwrap();
        assert!(same(&o, t), "replay {o:?}, table {t:?}");
        if k < 6 {
            assert_eq!(log.timeline.choice_after(k as u32).ok(), actions[k]);
        }
    }
    let steps = log.steps_to(6, ELL).unwrap();
    for (s, t) in steps.iter().zip(&table) {
        assert!(same(&s.observation, t), "re-prober {:?}", s.observation);
    }

    // The replay command follows it: a policy that runs T1 to convergence and terminates
    // disagrees after probe 2 (it terminates where the log switched) and is re-probed there.
    let policy = tmp.path().join("always-t1.json");
    std::fs::write(
        &policy,
        learn::policy::PolicyFile::always(ContactSet::T1).to_json(),
    )
    .unwrap();
    let out = run([
        "replay".as_ref(),
        "--policy".as_ref(),
        policy.as_os_str(),
        recording.as_os_str(),
        "--json".as_ref(),
    ]);
    let summary = json_of(ok(&out));
    assert_eq!(summary["trials"]["evaluable"], 1, "{summary}");
    // Decisions: the first controller and keeps after probes 0 and 1 agree; the terminate
    // after probe 2 is the re-probed one.
    assert_eq!(
        summary["decisions"]["agreed"].as_f64(),
        Some(0.75),
        "{summary}"
    );
    assert_eq!(
        summary["decisions"]["reprobed"].as_f64(),
        Some(0.25),
        "{summary}"
    );
}

#[test]
fn learn_re_probes_a_dataset_ingested_on_other_topics() {
    let tmp = tempfile::tempdir().unwrap();
    let topics = Topics {
        probe: "/hand/tactile".into(),
        controller: "/hand/controller".into(),
        trial: "/hand/trial".into(),
    };
    // 20 explore trials on the hand's own topic names.
    let (sim, records) = simulated_trials(5, 20, grasp::policies::Explore::new);
    let bag = tmp.path().join("hand-0000");
    let mut rec = Recorder::create_bag(&bag, RecordOptions::default()).unwrap();
    let channels = topics.add_channels(&mut rec).unwrap();
    rec.set_metadata("graspbag", sim.settings().to_metadata_record())
        .unwrap();
    sim::record::write_trials(&mut rec, channels, &records).unwrap();
    rec.finish().unwrap();

    let dataset = tmp.path().join("dataset");
    ok(&run([
        "ingest".as_ref(),
        bag.as_os_str(),
        "--out".as_ref(),
        dataset.as_os_str(),
        "--topic-probe".as_ref(),
        topics.probe.as_ref(),
        "--topic-controller".as_ref(),
        topics.controller.as_ref(),
        "--topic-trial".as_ref(),
        topics.trial.as_ref(),
    ]));
    let manifest = read_json(&dataset.join("manifest.json"));
    assert_eq!(manifest["sources"][0]["topics"]["probe"], "/hand/tactile");

    let models = tmp.path().join("models.json");
    ok(&fit(&dataset, &models, &[]));
    let policy = tmp.path().join("policy.json");
    let summary = json_of(ok(&learn(&dataset, &models, &policy, &["--json"])));
    assert!(
        summary["transitions"]["reprobe"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert_eq!(summary["reprobe"]["trials"], 20, "{summary}");
    assert_eq!(
        summary["reprobe"]["not_reprobable"],
        serde_json::json!({}),
        "{summary}"
    );
}

//! Writes a rosbag2 directory `DIR/bag` with graspbag's Recorder, and `DIR/bag.json` with the
//! values of every message in the interop JSON shape, for `.ci/interop` to check with Python
//! `rosbags` (`fixtures/rosbags/verify_graspbag_bag.py DIR/bag DIR/bag.json`).
//!
//! The messages cover what a codec gets wrong: NaN, ±inf and −0 floats, empty and long
//! sequences, multibyte UTF-8 strings, and big-endian payloads beside little-endian ones.
//!
//! Run: `cargo run --release -p schemas --example write_interop_bag -- DIR`

use std::collections::BTreeMap;
use std::path::PathBuf;

use schemas::bag::{RecordOptions, Recorder};
use schemas::cdr::Endianness;
use schemas::interop::to_json;
use schemas::msgs::{
    Contact, ControllerEvent, HandJoints, Header, ObjectDescription, Point, Pose, Quaternion,
    RosMessage, TactileProbe, Time, TrialEvent, TypedDecoder, Vector3,
};
use schemas::ros2msg::Plan;
use schemas::topics;

struct Written {
    topic: &'static str,
    type_name: &'static str,
    log_time: u64,
    bytes: Vec<u8>,
}

fn header(ns: i64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(ns),
        frame_id: frame.to_owned(),
    }
}

fn contact(finger: u8, k: f64) -> Contact {
    Contact {
        finger,
        in_contact: finger != 2,
        position: Point {
            x: 0.01 * k,
            y: -0.02 * k,
            z: 0.1,
        },
        normal: Vector3 {
            x: (k * 0.7).cos(),
            y: (k * 0.7).sin(),
            z: -0.0,
        },
        normal_force: 0.05 + 0.001 * k,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir: PathBuf = std::env::args_os()
        .nth(1)
        .ok_or("usage: write_interop_bag DIR")?
        .into();
    std::fs::create_dir_all(&dir)?;
    let t0: i64 = 1_767_225_600_000_000_000;
    let mut written: Vec<Written> = Vec::new();
    let mut push = |topic, type_name, ns: i64, bytes| {
        written.push(Written {
            topic,
            type_name,
            log_time: ns as u64,
            bytes,
        })
    };
    for trial in 0..4u32 {
        let base = t0 + i64::from(trial) * 10_000_000_000;
        let endianness = if trial % 2 == 0 {
            Endianness::Little
        } else {
            Endianness::Big
        };
        let started = TrialEvent {
            header: header(base, "hand"),
            trial_id: trial,
            event: TrialEvent::STARTED,
            object: ObjectDescription {
                label: ["cylinder", "cube", "prism", "mesh"][trial as usize].to_owned(),
                dimensions: match trial {
                    0 => vec![0.03, 0.12],
                    1 => vec![0.06, 0.07, 0.055],
                    2 => vec![0.08, 0.078, 0.083, 0.1],
                    _ => vec![],
                },
                pose: Pose {
                    position: Point {
                        x: 0.001,
                        y: -0.002,
                        z: 0.1,
                    },
                    orientation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: (0.3 * f64::from(trial)).sin(),
                        w: (0.3 * f64::from(trial)).cos(),
                    },
                },
                mesh_uri: if trial == 3 {
                    "package://objets/tasse_à_café_☕.stl".to_owned()
                } else {
                    String::new()
                },
            },
            mu0: f64::NAN,
            score: f64::NAN,
            end_reason: String::new(),
        };
        push(
            topics::TRIAL,
            TrialEvent::TYPE_NAME,
            base,
            started.to_cdr_with(endianness),
        );
        let activated = ControllerEvent {
            header: header(base + 1_000, "hand"),
            trial_id: trial,
            probe_index: 0,
            event: ControllerEvent::ACTIVATED,
            contact_set: ["T1", "T2", "12", "T12"][trial as usize].to_owned(),
        };
        push(
            topics::CONTROLLER,
            ControllerEvent::TYPE_NAME,
            base + 1_000,
            activated.to_cdr_with(endianness),
        );
        let probes = 3 + trial * 2;
        for k in 0..probes {
            let ns = base + 100_000_000 * i64::from(k + 1);
            let contacts = match (trial, k) {
                (1, 0) => vec![], // an empty sequence
                (2, 1) => (0..40)
                    .map(|i| contact((i % 3) as u8, f64::from(i)))
                    .collect(), // a long one
                _ => (0..3).map(|f| contact(f, f64::from(k) + 0.5)).collect(),
            };
            // A hand of chains before each probe: names with a multibyte one, an empty
            // sequence at trial 1, and clamps.
            let hand = HandJoints {
                header: header(ns - 1_000, "hand"),
                trial_id: trial,
                probe_index: k,
                name: if trial == 1 {
                    vec![]
                } else {
                    vec!["t_abduction".into(), "doigt_1_flexion_é".into()]
                },
                position: if trial == 1 {
                    vec![]
                } else {
                    vec![0.25 * f64::from(k), -1.5]
                },
                clamped: vec![k % 2 == 0, false, trial == 2],
            };
            push(
                HandJoints::DEFAULT_TOPIC,
                HandJoints::TYPE_NAME,
                ns - 1_000,
                hand.to_cdr_with(endianness),
            );
            let probe = TactileProbe {
                header: header(ns, if k == 0 { "main_droite_ü" } else { "hand" }),
                trial_id: trial,
                probe_index: k,
                contacts,
            };
            push(
                topics::PROBE,
                TactileProbe::TYPE_NAME,
                ns,
                probe.to_cdr_with(endianness),
            );
        }
        let end_ns = base + 100_000_000 * i64::from(probes + 1);
        let (mu0, score, reason) = match trial {
            0 => (0.0, 1.0, "terminated"),
            1 => (f64::INFINITY, 0.0, "terminated"),
            2 => (0.2, 0.8, "probe_limit"),
            _ => (f64::NAN, f64::NAN, "aborted"),
        };
        let ended = TrialEvent {
            header: header(end_ns, "hand"),
            trial_id: trial,
            event: TrialEvent::ENDED,
            object: ObjectDescription::default(),
            mu0,
            score,
            end_reason: reason.to_owned(),
        };
        push(
            topics::TRIAL,
            TrialEvent::TYPE_NAME,
            end_ns,
            ended.to_cdr_with(endianness),
        );
    }

    let bag = dir.join("bag");
    if bag.exists() {
        std::fs::remove_dir_all(&bag)?;
    }
    let mut recorder = Recorder::create_bag(&bag, RecordOptions::default())?;
    let mut channels = BTreeMap::new();
    for (topic, type_name) in [
        (topics::TRIAL, TrialEvent::TYPE_NAME),
        (topics::CONTROLLER, ControllerEvent::TYPE_NAME),
        (topics::PROBE, TactileProbe::TYPE_NAME),
        (HandJoints::DEFAULT_TOPIC, HandJoints::TYPE_NAME),
    ] {
        let schema = schemas::msgs::schema_text(type_name).ok_or("no schema text")?;
        channels.insert(
            topic,
            (
                recorder.add_channel(topic, type_name, &schema)?,
                Plan::from_schema(type_name, &schema)?,
            ),
        );
    }
    recorder.set_metadata(
        "graspbag",
        BTreeMap::from([(
            "simulator".to_owned(),
            r#"{"version":"interop"}"#.to_owned(),
        )]),
    )?;
    let mut expected: BTreeMap<&str, serde_json::Value> = BTreeMap::new();
    for w in &written {
        let (channel, plan) = &channels[w.topic];
        recorder.write(*channel, w.log_time, w.log_time, &w.bytes)?;
        // The expected values come from the schema-driven decoder; the typed by-name path must
        // agree with it, so an encoder bug cannot hide behind a matching decoder bug.
        let value = plan.decode(&w.bytes)?;
        if w.topic == topics::PROBE {
            let by_name =
                TypedDecoder::<TactileProbe>::from_plan(plan.clone())?.decode(&w.bytes)?;
            assert_eq!(by_name, TactileProbe::from_cdr(&w.bytes)?);
        }
        if w.topic == HandJoints::DEFAULT_TOPIC {
            let by_name = TypedDecoder::<HandJoints>::from_plan(plan.clone())?.decode(&w.bytes)?;
            assert_eq!(by_name, HandJoints::from_cdr(&w.bytes)?);
        }
        let entry = expected
            .entry(w.topic)
            .or_insert_with(|| serde_json::json!({"type": w.type_name, "messages": []}));
        entry["messages"]
            .as_array_mut()
            .expect("an array")
            .push(serde_json::json!({"log_time_ns": w.log_time, "fields": to_json(&value)}));
    }
    recorder.finish()?;
    let json = serde_json::json!({ "generator": "schemas/examples/write_interop_bag.rs", "topics": expected });
    // The check's expected values, beside a recording that is itself written atomically.
    #[allow(clippy::disallowed_methods)]
    std::fs::write(dir.join("bag.json"), serde_json::to_string_pretty(&json)?)?;
    println!("wrote {} messages to {}", written.len(), bag.display());
    Ok(())
}

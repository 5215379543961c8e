//! What `graspbag inspect` tells about a recording: duration, topics, trials found and problems
//! found (docs/design.md §7).
//!
//! Every message is read (damage in a chunk only shows when the chunk is read), but only the
//! trial topic's messages are decoded, when its type is TrialEvent by
//! [`RosMessage::is_type_name`] (`graspbag_msgs/msg/TrialEvent` or ROS 1-style
//! `graspbag_msgs/TrialEvent`). A schema that does not parse, or a trial schema that does not
//! fit TrialEvent, is a problem of the topic, reported once; a service's event topic (rosbag2
//! records `pkg/srv/Name_Event` with its `.srv` text) is valid, not decoded, and no problem. A
//! TrialEvent that does not decode is a problem naming the file and offset. What the reader
//! refuses (a chunk compression it lacks, a message-compressed recording) is an error.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

use serde::Serialize;

use crate::bag::{BagMessage, BagReader, Event, ReadOptions, SCHEMA_ENCODING};
use crate::error::Error;
use crate::msgs::{RosMessage, TrialEvent, TypedDecoder};
use crate::ros2msg::{Plan, SchemaError, msg_type_name};
use crate::topics::Topics;

/// One topic of the recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicReport {
    /// Topic name.
    pub name: String,
    /// ROS type name.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages on the topic.
    pub count: u64,
}

/// The trials found on the trial topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TrialsReport {
    /// Distinct trial ids with a TrialEvent.
    pub count: u64,
    /// Trials per object label (from STARTED; "" for unknown objects).
    pub labels: BTreeMap<String, u64>,
}

/// What `inspect` reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct InspectReport {
    /// The recording as given.
    pub path: String,
    /// Last minus first log time, ns.
    pub duration_ns: u64,
    /// Topics, sorted by name.
    pub topics: Vec<TopicReport>,
    /// Trials found.
    pub trials: TrialsReport,
    /// Problems found, each naming the file and byte offset (or the topic).
    pub problems: Vec<String>,
}

/// Inspects the recording at `path` (a bare .mcap or a rosbag2 directory).
///
/// Errors are for recordings that cannot be opened at all (no such path, bad magic, a broken
/// metadata.yaml) and for a topic named in `topics`, other than the protocol's default, that
/// the recording lacks ([`Error::NoSuchTopic`]: a typo is not "no problems"); damage inside is
/// reported in [`InspectReport::problems`].
pub fn inspect(path: &Path, topics: &Topics) -> Result<InspectReport, Error> {
    let reader = BagReader::open(path, ReadOptions::default())?;
    let info = reader.info().clone();
    if let Some((topic, found)) = topics.first_missing(&info.topics) {
        return Err(Error::NoSuchTopic {
            path: path.to_owned(),
            topic,
            found,
        });
    }
    let mut problems: Vec<String> = info.problems.iter().map(ToString::to_string).collect();
    let mut seen_problems: BTreeSet<String> = problems.iter().cloned().collect();
    let mut schema_checked: HashMap<(String, String), Option<TypedDecoder<TrialEvent>>> =
        HashMap::new();
    let mut trial_ids: BTreeSet<u32> = BTreeSet::new();
    let mut labels: BTreeMap<String, u64> = BTreeMap::new();
    for event in reader {
        match event? {
            Event::Problem(p) => {
                let text = p.to_string();
                if seen_problems.insert(text.clone()) {
                    problems.push(text);
                }
            }
            Event::Message(m) => {
                let key = (m.topic().to_owned(), m.type_name().to_owned());
                let decoder = schema_checked
                    .entry(key)
                    .or_insert_with(|| check_schema(&m, topics, &mut problems));
                let Some(decoder) = decoder else { continue };
                match decoder.decode(&m.data) {
                    Ok(e) => {
                        trial_ids.insert(e.trial_id);
                        if e.event == TrialEvent::STARTED {
                            *labels.entry(e.object.label).or_default() += 1;
                        }
                    }
                    Err(e) => problems.push(format!(
                        "{}: at byte {}: topic {}: a TrialEvent does not decode: {e}",
                        m.file.display(),
                        m.offset,
                        m.topic()
                    )),
                }
            }
        }
    }
    Ok(InspectReport {
        path: path.display().to_string(),
        duration_ns: info.duration_ns(),
        topics: info
            .topics
            .iter()
            .map(|t| TopicReport {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                encoding: t.message_encoding.clone(),
                count: t.message_count,
            })
            .collect(),
        trials: TrialsReport {
            count: trial_ids.len() as u64,
            labels,
        },
        problems,
    })
}

/// Parses the schema of `m`'s channel (a `ros2msg` one), listing in `problems` a schema that
/// does not parse; on the trial topic, a TrialEvent (by [`RosMessage::is_type_name`]), the
/// decoder of its trial events, or the problem of a schema that does not fit TrialEvent.
///
/// A service's event topic (`pkg/srv/Name_Event`, recorded by rosbag2 with its `.srv` text) is
/// valid and not decoded: it is no problem.
fn check_schema(
    m: &BagMessage,
    topics: &Topics,
    problems: &mut Vec<String>,
) -> Option<TypedDecoder<TrialEvent>> {
    if m.channel.schema_encoding != SCHEMA_ENCODING {
        return None;
    }
    let wanted = m.topic() == topics.trial && TrialEvent::is_type_name(m.type_name());
    let problem = |what: String| {
        format!(
            "{}: topic {} ({}): {what}",
            m.file.display(),
            m.topic(),
            m.type_name()
        )
    };
    match Plan::from_schema(m.type_name(), m.schema_text()) {
        Ok(plan) if wanted => match TypedDecoder::from_plan(plan) {
            Ok(decoder) => Some(decoder),
            Err(e) => {
                problems.push(problem(format!("the schema does not fit TrialEvent: {e}")));
                None
            }
        },
        Ok(_) => None,
        Err(SchemaError::ServiceOrAction { .. }) if msg_type_name(m.type_name()).is_none() => None,
        Err(e) => {
            problems.push(problem(format!("the schema does not parse: {e}")));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::{RecordOptions, Recorder};
    use crate::msgs::ObjectDescription;

    /// A bare .mcap at `path` with three trials on the trial topic, typed `trial_type`, and one
    /// topic `(name, type, schema text)` of another type.
    fn three_trials(path: &Path, trial_type: &str, other: (&str, &str, &str)) {
        let mut rec = Recorder::create_mcap(path, RecordOptions::default()).unwrap();
        let trial = rec
            .add_channel(
                TrialEvent::DEFAULT_TOPIC,
                trial_type,
                &TrialEvent::schema_text(),
            )
            .unwrap();
        let (name, type_name, text) = other;
        let other = rec.add_channel(name, type_name, text).unwrap();
        for trial_id in 0..3 {
            let started = TrialEvent {
                trial_id,
                event: TrialEvent::STARTED,
                object: ObjectDescription {
                    label: "cube".into(),
                    ..ObjectDescription::default()
                },
                ..TrialEvent::default()
            };
            let t = 1_000 * u64::from(trial_id + 1);
            rec.write(trial, t, t, &started.to_cdr()).unwrap();
            rec.write(other, t + 1, t + 1, &[0, 1, 0, 0, 1, 0, 0, 0])
                .unwrap();
        }
        rec.finish().unwrap();
    }

    /// Issue 17.14: `inspect --topic-trial /nope` read no trial and said "problems none"; a
    /// topic named other than the default that the recording lacks is an error naming it and
    /// listing the recording's topics. A named topic that is there is read as before.
    #[test]
    fn finding_14_a_named_topic_the_recording_lacks_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.mcap");
        three_trials(
            &path,
            TrialEvent::TYPE_NAME,
            ("/count", "std_msgs/msg/UInt32", "uint32 data\n"),
        );
        let typo = Topics {
            trial: "/nope".into(),
            ..Topics::default()
        };
        let e = inspect(&path, &typo).unwrap_err();
        assert!(
            matches!(&e, Error::NoSuchTopic { topic, .. } if topic == "/nope"),
            "{e}"
        );
        let msg = e.to_string();
        for needle in [
            "s.mcap",
            "\"/nope\"",
            TrialEvent::DEFAULT_TOPIC,
            "/count (std_msgs/msg/UInt32)",
        ] {
            assert!(msg.contains(needle), "{needle} not in {msg}");
        }
        let renamed = Topics {
            trial: "/count".into(),
            ..Topics::default()
        };
        assert!(inspect(&path, &renamed).is_ok());
        let probe_typo = Topics {
            probe: "/nope".into(),
            ..Topics::default()
        };
        assert!(matches!(
            inspect(&path, &probe_typo),
            Err(Error::NoSuchTopic { .. })
        ));
    }

    /// Bug: inspect matched the trial topic's type by the exact string
    /// `graspbag_msgs/msg/TrialEvent` and counted 0 trials in a bag that names it ROS 1-style
    /// (`graspbag_msgs/TrialEvent`, as some real bags do), while ingest read 3.
    #[test]
    fn trials_are_counted_when_the_type_is_named_ros1_style() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ros1-names.mcap");
        three_trials(
            &path,
            "graspbag_msgs/TrialEvent",
            ("/count", "std_msgs/UInt32", "uint32 data\n"),
        );
        let report = inspect(&path, &Topics::default()).unwrap();
        assert_eq!(report.trials.count, 3);
        assert_eq!(report.trials.labels["cube"], 3);
        assert!(report.problems.is_empty(), "{:?}", report.problems);
    }

    /// Bug: a rosbag2 service event topic (type `pkg/srv/Name_Event`, schema the `.srv` text with
    /// its `---`), valid, was listed as a problem ("the schema does not parse").
    #[test]
    fn a_service_event_topic_is_no_problem() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("service.mcap");
        let srv = "int64 a\nint64 b\n---\nint64 sum\n";
        three_trials(
            &path,
            TrialEvent::TYPE_NAME,
            (
                "/add_two_ints/_service_event",
                "example_interfaces/srv/AddTwoInts_Event",
                srv,
            ),
        );
        let report = inspect(&path, &Topics::default()).unwrap();
        assert!(report.problems.is_empty(), "{:?}", report.problems);
        assert_eq!(report.trials.count, 3);
        // The same text as a message type's schema is a problem, and says why.
        let msg = dir.path().join("msg.mcap");
        three_trials(&msg, TrialEvent::TYPE_NAME, ("/sum", "pkg/msg/Sum", srv));
        let report = inspect(&msg, &Topics::default()).unwrap();
        assert_eq!(report.problems.len(), 1, "{:?}", report.problems);
        assert!(
            report.problems[0].contains("/sum (pkg/msg/Sum): the schema does not parse")
                && report.problems[0].contains("`---`"),
            "{:?}",
            report.problems
        );
    }

    /// A trial topic of TrialEvent whose schema lacks a field TrialEvent needs is a problem
    /// naming the field (it counted 0 trials silently).
    #[test]
    fn a_trial_schema_that_does_not_fit_is_a_problem() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("unfit.mcap");
        let mut rec = Recorder::create_mcap(&path, RecordOptions::default()).unwrap();
        let ch = rec
            .add_channel(
                TrialEvent::DEFAULT_TOPIC,
                TrialEvent::TYPE_NAME,
                "uint32 trial_id\n",
            )
            .unwrap();
        rec.write(ch, 1, 1, &[0, 1, 0, 0, 7, 0, 0, 0]).unwrap();
        rec.finish().unwrap();
        let report = inspect(&path, &Topics::default()).unwrap();
        assert_eq!(report.trials.count, 0);
        assert_eq!(report.problems.len(), 1, "{:?}", report.problems);
        assert!(
            report.problems[0].contains("does not fit TrialEvent")
                && report.problems[0].contains("header"),
            "{:?}",
            report.problems
        );
    }

    /// Inspect refuses a message-compressed recording, by name (it listed a problem per message:
    /// "unknown encapsulation (0x28b5)").
    #[test]
    fn a_message_compressed_recording_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("compressed.mcap");
        let mut rec = Recorder::create_mcap(&path, RecordOptions::default()).unwrap();
        let ch = rec
            .add_message_channel::<TrialEvent>(TrialEvent::DEFAULT_TOPIC)
            .unwrap();
        rec.write(ch, 1, 1, &[0x28, 0xb5, 0x2f, 0xfd, 0, 0, 0, 0])
            .unwrap();
        rec.finish().unwrap();
        let err = inspect(&path, &Topics::default()).unwrap_err();
        assert!(matches!(err, Error::MessageCompressed { .. }), "{err}");
        assert!(err.to_string().contains("compressed.mcap"), "{err}");
    }

    fn fixture() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/rosbags/rosbags_session")
    }

    #[test]
    fn the_rosbags_fixture_has_five_trials() {
        let report = inspect(&fixture(), &Topics::default()).unwrap();
        assert_eq!(report.trials.count, 5);
        assert!(report.problems.is_empty(), "{:?}", report.problems);
        let labels: Vec<&str> = report.trials.labels.keys().map(String::as_str).collect();
        assert_eq!(labels, ["", "cube", "cylinder", "mesh", "prism"]);
        let names: Vec<&str> = report.topics.iter().map(|t| t.name.as_str()).collect();
        assert!(
            names.contains(&"/tactile/probe") && names.contains(&"/joint_states"),
            "{names:?}"
        );
    }
}

//! What `graspbag inspect` tells about a recording: duration, topics, trials found and problems
//! found (DESIGN.md §7).
//!
//! Every message is read (damage in a chunk only shows when the chunk is read), but only the
//! trial topic's messages are decoded. A schema that does not parse is a problem of the topic,
//! reported once; a TrialEvent that does not decode is a problem naming the file and offset.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

use serde::Serialize;

use crate::bag::{BagReader, Event, ReadOptions};
use crate::error::Error;
use crate::msgs::{RosMessage, TrialEvent, TypedDecoder};
use crate::ros2msg::Plan;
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
/// metadata.yaml); damage inside is reported in [`InspectReport::problems`].
pub fn inspect(path: &Path, topics: &Topics) -> Result<InspectReport, Error> {
    let reader = BagReader::open(path, ReadOptions::default())?;
    let info = reader.info().clone();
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
                let decoder = schema_checked.entry(key).or_insert_with(|| {
                    let is_ros2msg = m.channel.schema_encoding == "ros2msg";
                    let parsed =
                        is_ros2msg.then(|| Plan::from_schema(m.type_name(), m.schema_text()));
                    if let Some(Err(e)) = &parsed {
                        problems.push(format!(
                            "{}: topic {} ({}): the schema does not parse: {e}",
                            m.file.display(),
                            m.topic(),
                            m.type_name()
                        ));
                    }
                    let wanted =
                        m.topic() == topics.trial && m.type_name() == TrialEvent::TYPE_NAME;
                    match (wanted, parsed) {
                        (true, Some(Ok(_))) => TypedDecoder::for_schema(m.schema_text()).ok(),
                        _ => None,
                    }
                });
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

#[cfg(test)]
mod tests {
    use super::*;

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

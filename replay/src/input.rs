//! Recordings (and a dataset's recordings) read into the trials replay walks.
//!
//! Reading is ingest's: [`ingest::source::read`] decodes the three topics (repeats dropped,
//! damage reported) and [`ingest::assemble::assemble`] makes the trial rows — the object, how
//! the trial ended, its score (logged, or measured from the final grasp when ENDED carries no
//! μ0), and which trials damage could have touched (those are dropped, with a warning, as in
//! the tables). The log's *events* — every probe's contacts, the ACTIVATED and CONVERGED
//! events — are taken from the same decoded messages into a [`LoggedTrial`], which is what a
//! [`grasp::trial::Reprober`] continues from.
//!
//! Decisions made here:
//! - ACTIVATED events are taken in (probe_index, log time) order; of two at one probe the later
//!   wins (as in ingest); one that names no recorded probe or an unknown contact set is dropped.
//!   CONVERGED events name the probe they converged at, whatever segment rule ingest applies to
//!   the table: the observation's `converged` is the event.
//! - A trial's probes must run 0, 1, 2, …: the [`LoggedTrial`] holds the run up to the first
//!   missing index; replay cannot follow the log past it ([`RecordedTrial::n_recorded`] keeps the
//!   full count for the decisions).
//! - A DATASET directory (it holds `manifest.json`) stands for the recordings its manifest lists:
//!   each `path` as given, else relative to the dataset directory; each must still have the
//!   sha256 the manifest has. Replay reads recordings, not tables: it needs the metadata record
//!   and the objects, and the contacts as recorded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use grasp::contact::{Contact, ContactSet};
use grasp::math::{Pose, Real};
use grasp::trial::{LoggedTrial, ObjectInfo};
use ingest::IngestOptions;
use ingest::assemble::{self, Conflict};
use ingest::events::{ControllerKind, EventBody, ObjectMsg, TrialKind};
use schemas::topics::Topics;
use sim::SimSettings;

use crate::error::Error;

/// One recorded trial, as replay walks it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedTrial {
    /// The trial id.
    pub trial_id: u32,
    /// The object's label ("" when unknown or when the trial has no STARTED).
    pub label: String,
    /// The log: object (`None` when unknown), contacts of probes 0, 1, 2, … up to the first
    /// missing index, ACTIVATED and CONVERGED events.
    pub log: LoggedTrial,
    /// Probes recorded, gaps or not.
    pub n_recorded: u32,
    /// The ENDED event's end_reason; `None` without ENDED.
    pub end_reason: Option<String>,
    /// The logged score (or the one ingest measured from the final grasp); NaN when unknown.
    pub score: Real,
    /// "logged" or "measured"; `None` without ENDED.
    pub mu0_source: Option<&'static str>,
}

/// One recording: its trials and the world it was recorded in.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The recording (a rosbag2 directory or a bare .mcap file).
    pub path: PathBuf,
    /// The session name (the directory's name or the file stem).
    pub session: String,
    /// The world from the `graspbag` metadata record; `Err` says why there is none (then no
    /// trial of the recording can be re-probed).
    pub world: Result<SimSettings, String>,
    /// The trials, by trial id.
    pub trials: Vec<RecordedTrial>,
    /// What reading had to say (damage, dropped trials and events).
    pub warnings: Vec<String>,
}

/// The recordings `inputs` stand for: each input itself, or a dataset's sources, in order.
/// A recording named twice (the same file) is read once.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, Error> {
    let mut out: Vec<PathBuf> = Vec::new();
    let mut seen: BTreeMap<PathBuf, ()> = BTreeMap::new();
    let mut sessions: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut push = |p: PathBuf| -> Result<(), Error> {
        let canonical = std::fs::canonicalize(&p).map_err(|e| Error::io(&p, e))?;
        if seen.insert(canonical, ()).is_some() {
            return Ok(());
        }
        let session = ingest::source::session_name(&p);
        if let Some(first) = sessions.get(&session) {
            return Err(Error::SessionConflict {
                session,
                first: first.clone(),
                second: p,
            });
        }
        sessions.insert(session, p.clone());
        out.push(p);
        Ok(())
    };
    for input in inputs {
        if input.join("manifest.json").is_file() {
            let manifest = ingest::dataset::read_manifest(input)?.unwrap_or_default();
            for source in &manifest.sources {
                let given = PathBuf::from(&source.path);
                let path = if given.exists() {
                    given
                } else if given.is_relative() && input.join(&given).exists() {
                    input.join(&given)
                } else {
                    return Err(Error::MissingSource {
                        dataset: input.clone(),
                        path: source.path.clone(),
                    });
                };
                let id = ingest::source::identify(&path)?;
                if id.sha256 != source.sha256 {
                    return Err(Error::SourceChanged {
                        dataset: input.clone(),
                        path,
                        expected: source.sha256.clone(),
                        got: id.sha256,
                    });
                }
                push(path)?;
            }
        } else {
            push(input.clone())?;
        }
    }
    Ok(out)
}

/// The object a STARTED describes; `None` when the label is "" (unknown).
fn object(o: &ObjectMsg) -> Option<ObjectInfo> {
    if o.label.is_empty() {
        return None;
    }
    let [x, y, z, qx, qy, qz, qw] = o.pose;
    let q = nalgebra::Quaternion::new(qw, qx, qy, qz);
    // A recorder writes a unit quaternion; keep its bits (renormalising would move the object
    // by an ulp), and normalise only one that is not.
    let rotation = if (q.norm() - 1.0).abs() < 1e-9 {
        nalgebra::UnitQuaternion::new_unchecked(q)
    } else {
        nalgebra::UnitQuaternion::new_normalize(q)
    };
    let pose = Pose::from_parts(nalgebra::Translation3::new(x, y, z), rotation);
    Some(ObjectInfo {
        label: o.label.clone(),
        dimensions: o.dimensions.clone(),
        pose,
        mesh_uri: o.mesh_uri.clone(),
    })
}

#[derive(Default)]
struct Raw {
    probes: BTreeMap<u32, Vec<Contact>>,
    /// (probe_index, log time, event, contact set)
    controller: Vec<(u32, u64, ControllerKind, String)>,
}

fn conflict_text(c: Conflict) -> String {
    match c {
        Conflict::ProbeTwice {
            trial_id,
            probe_index,
        } => {
            format!("trial {trial_id}: probe {probe_index} is logged twice with different contents")
        }
        Conflict::StartedTwice { trial_id } => format!("trial {trial_id}: two STARTED events"),
        Conflict::EndedTwice { trial_id } => format!("trial {trial_id}: two ENDED events"),
    }
}

/// The world of a metadata record (each key's JSON, as ingest parses it).
fn world(metadata: Option<&serde_json::Value>) -> Result<SimSettings, String> {
    let Some(serde_json::Value::Object(map)) = metadata else {
        return Err("the recording has no graspbag metadata record".to_owned());
    };
    let objects: BTreeMap<String, serde_json::Value> =
        map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    SimSettings::from_json_objects(&objects).map_err(|e| {
        format!("its graspbag metadata record does not describe a simulated world: {e}")
    })
}

/// Reads one recording (a rosbag2 directory or a bare .mcap file) on `topics`.
pub fn read_recording(path: &Path, topics: &Topics) -> Result<Recording, Error> {
    let options = IngestOptions::default()
        .with_topic_probe(topics.probe.clone())
        .with_topic_controller(topics.controller.clone())
        .with_topic_trial(topics.trial.clone());
    let rec = ingest::source::read(path, &options)?;

    let mut raw: BTreeMap<u32, Raw> = BTreeMap::new();
    for event in &rec.events {
        let t = raw.entry(event.body.trial_id()).or_default();
        match &event.body {
            EventBody::Probe(p) => {
                // A probe logged twice with other contents is a conflict that assembly reports.
                t.probes.entry(p.probe_index).or_insert_with(|| {
                    p.contacts.iter().filter_map(assemble::to_contact).collect()
                });
            }
            EventBody::Controller(c) => {
                if let Ok(kind) = c.kind {
                    t.controller
                        .push((c.probe_index, event.log_time, kind, c.contact_set.clone()));
                }
            }
            EventBody::Trial(_) => {}
        }
    }
    let mut objects: BTreeMap<u32, ObjectMsg> = BTreeMap::new();
    for event in &rec.events {
        if let EventBody::Trial(m) = &event.body
            && m.kind == Ok(TrialKind::Started)
        {
            objects
                .entry(m.trial_id)
                .or_insert_with(|| m.object.clone());
        }
    }

    let assembled = assemble::assemble(rec.events, &rec.damage, |points| {
        grasp::mu0::mu0(points).map_err(|e| e.to_string())
    })
    .map_err(|c| Error::Conflict {
        path: path.to_owned(),
        what: conflict_text(c),
    })?;
    let mut warnings = rec.warnings;
    warnings.extend(assembled.warnings);
    for id in &assembled.dropped_trials {
        warnings.push(format!(
            "trial {id}: dropped, damage could have touched it (as ingest drops it)"
        ));
    }

    let mut trials = Vec::with_capacity(assembled.trials.len());
    for row in assembled.trials {
        let id = row.trial_id;
        let mut r = raw.remove(&id).unwrap_or_default();
        let n_recorded = r.probes.len() as u32;
        let contiguous = r
            .probes
            .keys()
            .enumerate()
            .take_while(|&(i, &k)| i as u32 == k)
            .count();
        let probes: Vec<Vec<Contact>> = r.probes.values().take(contiguous).cloned().collect();
        r.controller.sort_by_key(|&(k, time, _, _)| (k, time));
        let mut activations: Vec<(u32, ContactSet)> = Vec::new();
        let mut convergences: Vec<u32> = Vec::new();
        for (k, _, kind, set) in &r.controller {
            if !r.probes.contains_key(k) {
                continue;
            }
            let Ok(set) = set.parse::<ContactSet>() else {
                continue;
            };
            match kind {
                ControllerKind::Activated => {
                    if activations.last().is_some_and(|&(p, _)| p == *k) {
                        activations.pop();
                    }
                    activations.push((*k, set));
                }
                ControllerKind::Converged => {
                    if convergences.last() != Some(k) {
                        convergences.push(*k);
                    }
                }
            }
        }
        let started = objects.get(&id);
        trials.push(RecordedTrial {
            trial_id: id,
            label: started.map(|o| o.label.clone()).unwrap_or_default(),
            log: LoggedTrial {
                trial_id: id,
                object: started.and_then(object),
                probes,
                activations,
                convergences,
            },
            n_recorded,
            end_reason: row.end_reason,
            score: row.score,
            mu0_source: row.mu0_source,
        });
    }
    Ok(Recording {
        path: path.to_owned(),
        session: ingest::source::session_name(path),
        world: world(rec.metadata.as_ref()),
        trials,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_keeps_its_pose_bits() {
        let o = ObjectMsg {
            label: "cube".into(),
            dimensions: vec![0.05, 0.06, 0.07],
            pose: [
                0.001,
                -0.002,
                0.0,
                0.0,
                0.0,
                0.3826834323650898,
                0.9238795325112867,
            ],
            mesh_uri: String::new(),
        };
        let info = object(&o).unwrap();
        let q = info.pose.rotation.coords;
        assert_eq!(
            [q.x, q.y, q.z, q.w],
            [o.pose[3], o.pose[4], o.pose[5], o.pose[6]]
        );
        assert_eq!(info.pose.translation.vector.x, 0.001);
        assert!(
            object(&ObjectMsg {
                label: String::new(),
                ..o
            })
            .is_none()
        );
    }

    #[test]
    fn no_metadata_record_means_no_world() {
        assert!(
            world(None)
                .unwrap_err()
                .contains("no graspbag metadata record")
        );
        let partial = serde_json::json!({"hand": {}, "controller": {}, "noise": {}});
        assert!(world(Some(&partial)).unwrap_err().contains("simulator"));
        let full = serde_json::Value::Object(
            SimSettings::default()
                .to_json_objects()
                .into_iter()
                .collect(),
        );
        assert_eq!(world(Some(&full)).unwrap(), SimSettings::default());
    }
}

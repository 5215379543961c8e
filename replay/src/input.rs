//! Recordings (and a dataset's recordings) read into the trials replay walks.
//!
//! Reading is ingest's ([`ingest::TrialReader`], a batch of trials at a time): the three topics
//! decoded (repeats dropped, damage reported), each trial's log read back by the one readback of
//! docs/design.md §2a ([`grasp::log`]) — the same segments, observations and choices the tables
//! hold — with its object, how it ended and its score (logged, or measured from the final grasp
//! when ENDED carries no μ0); the trials damage could have touched are dropped, with a warning,
//! as in the tables. The world comes from the `graspbag` metadata record.
//!
//! Decisions made here:
//! - A DATASET directory (it holds `manifest.json`) stands for the recordings its manifest lists,
//!   where the manifest says they are (relative to the dataset directory); each must still have
//!   the sha256 the manifest has. Replay reads recordings, not tables: it needs the metadata record
//!   and the objects, and the contacts as recorded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use grasp::controller::ControllerSettings;
use grasp::policies::Behaviour;
use grasp::trial::{ReprobeError, Reprober};
use ingest::{IngestOptions, RecordedTrial};
use schemas::dataset::{Dataset, SourceEntry};
use schemas::topics::Topics;
use sim::SimSettings;

use crate::error::Error;

/// One recording: its trials and the world it was recorded in.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The recording (a rosbag2 directory or a bare .mcap file).
    pub path: PathBuf,
    /// The session name (the directory's name or the file stem).
    pub session: String,
    /// The world from the `graspbag` metadata record, or why there is none (then no trial of
    /// the recording can be re-probed).
    pub world: Result<SimSettings, ReprobeError>,
    /// The behaviour policy that made it, as the metadata record's `behaviour` key describes
    /// it, or why there is none.
    pub behaviour: Result<Behaviour, String>,
    /// The trials, by trial id.
    pub trials: Vec<RecordedTrial>,
    /// What reading had to say (damage, dropped trials and events).
    pub warnings: Vec<String>,
}

/// One recording to read, and the topics to read it on when its dataset's manifest says
/// (`None`: a recording named directly, read on the caller's topics).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Input {
    /// The recording.
    pub path: PathBuf,
    /// The topics its dataset ingested it with.
    pub topics: Option<Topics>,
}

/// The recordings `inputs` stand for: each input itself, or a dataset's sources (with the
/// topics they were ingested with), in order. A recording is identified by its content (the
/// sha256 of each of its files, as ingest identifies it): one named twice, under another name,
/// or both alone and inside a bag directory or a dataset, is read once; one that shares only
/// some of its files with another is an error.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<Input>, Error> {
    let mut out: Vec<Input> = Vec::new();
    // File sha256 → the recording it was first met in.
    let mut seen: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut sessions: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut push = |id: ingest::Identity, topics: Option<Topics>| -> Result<(), Error> {
        let known: Vec<&PathBuf> = id.files.iter().filter_map(|f| seen.get(f)).collect();
        if !known.is_empty() {
            if known.len() == id.files.len() {
                return Ok(());
            }
            return Err(Error::RecordingsOverlap {
                first: known[0].clone(),
                second: id.path,
            });
        }
        if let Some(first) = sessions.get(&id.session) {
            return Err(Error::SessionConflict {
                session: id.session,
                first: first.clone(),
                second: id.path,
            });
        }
        for f in &id.files {
            seen.insert(f.clone(), id.path.clone());
        }
        sessions.insert(id.session, id.path.clone());
        out.push(Input {
            path: id.path,
            topics,
        });
        Ok(())
    };
    for input in inputs {
        let dataset = if input.is_dir() {
            Dataset::open_if_any(input)?
        } else {
            None
        };
        match dataset {
            Some(dataset) => {
                for source in &dataset.manifest().sources {
                    let id = source_identity(&dataset, source)?;
                    push(id, Some(source.topics.clone()))?;
                }
            }
            None => push(ingest::identify(input)?, None)?,
        }
    }
    Ok(out)
}

/// A dataset's source where the manifest says it is (relative to the dataset directory), with
/// its identity; it must still have the sha256 the manifest has.
fn source_identity(dataset: &Dataset, source: &SourceEntry) -> Result<ingest::Identity, Error> {
    let path = dataset.source_path(source);
    if !path.exists() {
        return Err(Error::MissingSource {
            dataset: dataset.dir().to_owned(),
            path: path.display().to_string(),
        });
    }
    let id = ingest::identify(&path)?;
    if id.sha256 != source.sha256 {
        return Err(Error::SourceChanged {
            dataset: dataset.dir().to_owned(),
            path,
            expected: source.sha256.clone(),
            got: id.sha256,
        });
    }
    Ok(id)
}

/// The re-prober of the recording at `recording` in `world`: the simulator of `world`, with
/// `controller` instead of the world's own controllers when given (replay runs the policy's),
/// resolving mesh objects' `mesh_uri`s against the recording's folder (a rosbag2 directory,
/// or the folder of a bare .mcap file).
pub fn reprober(
    mut world: SimSettings,
    controller: Option<ControllerSettings>,
    recording: &Path,
) -> Result<Box<dyn Reprober>, ReprobeError> {
    if let Some(c) = controller {
        world.controller = c;
    }
    let folder = if recording.is_dir() {
        recording
    } else {
        recording.parent().unwrap_or(Path::new("."))
    };
    sim::Simulator::in_folder(world, folder)
        .map(|sim| Box::new(sim) as Box<dyn Reprober>)
        .map_err(|e| ReprobeError::BadWorld {
            what: e.to_string(),
        })
}

/// The world re-probing uses: `over` (`--world`) when given, with the recorded world's seed
/// and controllers where the record has them; else the metadata record's own.
fn world_or(
    metadata: Option<&serde_json::Value>,
    over: Option<&sim::WorldDoc>,
) -> Result<SimSettings, ReprobeError> {
    let recorded = world(metadata);
    match over {
        None => recorded,
        Some(doc) => {
            let (seed, controller) = recorded
                .map(|w| (w.simulator.seed, w.controller))
                .unwrap_or_default();
            Ok(doc.settings(seed, controller))
        }
    }
}

/// The world of a metadata record (each key's JSON, as ingest parses it).
fn world(metadata: Option<&serde_json::Value>) -> Result<SimSettings, ReprobeError> {
    let Some(serde_json::Value::Object(map)) = metadata else {
        return Err(ReprobeError::NoWorld);
    };
    let objects: BTreeMap<String, serde_json::Value> =
        map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    SimSettings::from_json_objects(&objects).map_err(|e| ReprobeError::BadWorld {
        what: e.to_string(),
    })
}

/// One recording opened for replay: the world and behaviour of its metadata record, its trials
/// still to be read, a batch at a time ([`OpenedRecording::read`]).
pub struct OpenedRecording {
    /// The recording (a rosbag2 directory or a bare .mcap file).
    pub path: PathBuf,
    /// The session name (the directory's name or the file stem).
    pub session: String,
    /// The world from the `graspbag` metadata record (or `--world`), or why there is none.
    pub world: Result<SimSettings, ReprobeError>,
    /// The behaviour policy that made it, or why there is none.
    pub behaviour: Result<Behaviour, String>,
    reader: ingest::TrialReader,
}

/// Opens one recording (a rosbag2 directory or a bare .mcap file) on `topics`, its world
/// `world` (`--world`) in place of the recording's own when given: its trials are read by
/// [`ingest::TrialReader`] (the tables' readback, the same trials dropped for damage).
pub fn open_recording(
    path: &Path,
    topics: &Topics,
    world: Option<&sim::WorldDoc>,
) -> Result<OpenedRecording, Error> {
    let options = IngestOptions::default().with_topics(topics.clone());
    let reader = ingest::TrialReader::open(path, &options)?;
    Ok(OpenedRecording {
        world: world_or(reader.metadata(), world),
        behaviour: behaviour(reader.metadata()),
        path: path.to_owned(),
        session: ingest::session_name(path),
        reader,
    })
}

impl OpenedRecording {
    /// Reads the trials, handing them to `deliver` a batch at a time
    /// ([`ingest::TrialReader::read`]: after a [`ingest::Delivery::Restart`] they come again
    /// from the first); returns what reading had to say (damage, dropped trials and events).
    pub fn read(self, deliver: &mut dyn FnMut(ingest::Delivery)) -> Result<Vec<String>, Error> {
        Ok(self.reader.read(deliver)?.warnings)
    }
}

/// Reads one recording (a rosbag2 directory or a bare .mcap file) on `topics`, all its trials
/// ([`open_recording`]).
pub fn read_recording(
    path: &Path,
    topics: &Topics,
    world: Option<&sim::WorldDoc>,
) -> Result<Recording, Error> {
    let OpenedRecording {
        path,
        session,
        world,
        behaviour,
        reader,
    } = open_recording(path, topics, world)?;
    let (trials, read) = reader.read_all()?;
    Ok(Recording {
        world,
        behaviour,
        path,
        session,
        trials,
        warnings: read.warnings,
    })
}

/// The behaviour policy of a metadata record (its `behaviour` key), or why there is none.
fn behaviour(metadata: Option<&serde_json::Value>) -> Result<Behaviour, String> {
    let Some(value) = metadata.and_then(|m| m.get("behaviour")) else {
        return Err("the metadata record does not say which policy made the recording".into());
    };
    serde_json::from_value(value.clone())
        .map_err(|e| format!("the metadata record's `behaviour` is not one replay knows: {e}"))
}

/// A dataset's recordings as offline learning re-probes them (docs/design.md §5): each source of
/// the manifest gets, when learning reaches its trials ([`learn::offline::SessionSource`]), a
/// simulator of the world its `graspbag` metadata record (kept in the manifest) describes, with
/// the world's own controllers, or `world` (`--world`) in its place; one that cannot be re-probed
/// is kept with the reason, so that learning counts its trials by it. The recordings themselves
/// are not read: the trials are continued from their logs as the tables hold them
/// ([`learn::offline::for_each_logged_trial_with_logs`]). A mesh object's `mesh_uri` is resolved
/// against the recording's folder, where the manifest says the recording is.
pub struct DatasetReprobers {
    /// The dataset (its manifest).
    dataset: Dataset,
    /// Each source's index in the manifest, by session name.
    sessions: BTreeMap<String, usize>,
    /// The world re-probing uses in place of each recording's own (`--world`).
    world: Option<sim::WorldDoc>,
}

impl DatasetReprobers {
    /// The sources of the dataset in `dataset`, re-probed in `world` when given, else in each
    /// recording's own world.
    pub fn open(dataset: &Path, world: Option<sim::WorldDoc>) -> Result<DatasetReprobers, Error> {
        let dataset = Dataset::open(dataset)?;
        let sessions = (dataset.manifest().sources.iter().enumerate())
            .map(|(i, source)| (source.session.clone(), i))
            .collect();
        Ok(DatasetReprobers {
            dataset,
            sessions,
            world,
        })
    }

    /// Sources it holds.
    pub fn len(&self) -> usize {
        self.sessions.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.sessions.is_empty()
    }
}

impl learn::offline::SessionSource for DatasetReprobers {
    fn session(
        &self,
        name: &str,
    ) -> Result<Option<std::sync::Arc<learn::offline::SessionReprober>>, String> {
        let Some(&i) = self.sessions.get(name) else {
            return Ok(None);
        };
        let manifest = self.dataset.manifest();
        let source = &manifest.sources[i];
        let reprober = world_or(manifest.metadata_of(source), self.world.as_ref())
            .and_then(|world| reprober(world, None, &self.dataset.source_path(source)));
        Ok(Some(std::sync::Arc::new(learn::offline::SessionReprober {
            reprober,
        })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_metadata_record_means_no_world() {
        assert_eq!(world(None).unwrap_err(), ReprobeError::NoWorld);
        let partial = serde_json::json!({"hand": {}, "controller": {}, "noise": {}});
        let e = world(Some(&partial)).unwrap_err();
        assert!(
            matches!(&e, ReprobeError::BadWorld { what } if what.contains("simulator")),
            "{e}"
        );
        let full = serde_json::Value::Object(
            SimSettings::default()
                .to_json_objects()
                .into_iter()
                .collect(),
        );
        assert_eq!(world(Some(&full)).unwrap(), SimSettings::default());
    }

    #[test]
    fn a_given_world_replaces_the_recorded_one_keeping_its_seed_and_controllers() {
        let doc = sim::WorldDoc::stanford_jpl_3d();
        // A robot's recording without a metadata record: the given world, seed 0.
        let got = world_or(None, Some(&doc)).unwrap();
        assert_eq!(got, doc.settings(0, ControllerSettings::default()));
        let recorded = SimSettings {
            controller: ControllerSettings::default().with_delta(0.02),
            ..SimSettings::default().with_seed(7)
        };
        let metadata = serde_json::Value::Object(recorded.to_json_objects().into_iter().collect());
        let got = world_or(Some(&metadata), Some(&doc)).unwrap();
        assert_eq!(got, doc.settings(7, recorded.controller));
        assert!(got.world.is_some());
        assert_eq!(world_or(Some(&metadata), None).unwrap(), recorded);
    }
}

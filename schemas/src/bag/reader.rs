//! The [`BagReader`]: opening a recording (a bare `.mcap`, or a rosbag2 directory of one or
//! more files) and planning every file, then what it holds ([`BagInfo`]) put together across
//! the files. The messages are read by the merge ([`super::merge`]).

use std::collections::{BTreeMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};

use super::file::FileState;
use super::metadata_yaml::BagMetadata;
use super::plan::{Plan, plan_file};
use super::{BagInfo, BagMessage, Problem, ReadOptions, ReadStats, TopicInfo};
use crate::error::Error;

/// Streams the messages of a bare `.mcap` or a rosbag2 directory in log-time order, reporting
/// recoverable damage as it goes. See the [module docs](super).
///
/// ```
/// use schemas::bag::{BagReader, Event, ReadOptions, Recorder, RecordOptions};
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("s.mcap");
/// let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
/// let ch = rec.add_channel("/a", "std_msgs/msg/Empty", "").unwrap();
/// rec.write(ch, 5, 5, &[0, 1, 0, 0]).unwrap();
/// rec.finish().unwrap();
///
/// let reader = BagReader::open(&path, ReadOptions::default().with_topics(["/a"])).unwrap();
/// assert_eq!(reader.info().topics[0].message_count, 1);
/// for event in reader {
///     match event.unwrap() {
///         Event::Message(m) => assert_eq!((m.topic(), m.log_time), ("/a", 5)),
///         Event::Problem(p) => panic!("{p}"),
///     }
/// }
/// ```
pub struct BagReader {
    pub(super) info: BagInfo,
    pub(super) files: Vec<FileState>,
    /// Per file, the channel ids of the chosen topics (`None`: all).
    pub(super) wanted: Vec<Option<HashSet<u16>>>,
    /// Every file's plans, by log time.
    pub(super) plans: Vec<Plan>,
    pub(super) next_plan: usize,
    /// Messages of loaded chunks, one queue per chunk in load order, each in log-time order.
    pub(super) queues: Vec<VecDeque<BagMessage>>,
    pub(super) problems: VecDeque<Problem>,
    /// (file, channel id) of the undefined channels reported so far.
    pub(super) unknown_reported: HashSet<(usize, u16)>,
    pub(super) max_chunk: u64,
    pub(super) stats: ReadStats,
    pub(super) done: bool,
}

impl BagReader {
    /// Opens a recording: a rosbag2 directory (with metadata.yaml) or a bare .mcap file.
    ///
    /// Errors: the path is not there; a file does not start with the MCAP magic; metadata.yaml
    /// does not parse, names missing files or another storage plugin. Damage inside a file is
    /// no error: it shows in [`BagInfo::problems`] and as [`Event::Problem`](super::Event::Problem).
    pub fn open(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, Error> {
        let path = path.as_ref();
        let RecordingFiles {
            files: paths,
            metadata: bag_metadata,
        } = recording_files(path)?;
        let mut files = Vec::new();
        let mut info = BagInfo {
            path: path.to_path_buf(),
            files: paths,
            topics: Vec::new(),
            message_count: 0,
            start_time: None,
            end_time: None,
            metadata: BTreeMap::new(),
            problems: Vec::new(),
            bag_metadata,
        };
        let mut plans = Vec::new();
        let mut topics: BTreeMap<(String, String), TopicInfo> = BTreeMap::new();
        let mut stats = ReadStats::default();
        for (index, p) in info.files.iter().enumerate() {
            let mut fs = FileState::open(p, index)?;
            let fp = plan_file(&mut fs, options.max_chunk_bytes, &mut stats)?;
            plans.extend(fp.plans);
            info.problems.extend(fp.problems);
            info.metadata.extend(fp.metadata);
            if let Some((a, b)) = fp.time_range {
                info.start_time = Some(info.start_time.map_or(a, |x| x.min(a)));
                info.end_time = Some(info.end_time.map_or(b, |y| y.max(b)));
            }
            for (id, ch) in &fs.channels {
                let entry = topics
                    .entry((ch.topic.clone(), ch.type_name.clone()))
                    .or_insert_with(|| TopicInfo {
                        name: ch.topic.clone(),
                        type_name: ch.type_name.clone(),
                        message_encoding: ch.message_encoding.clone(),
                        schema_encoding: ch.schema_encoding.clone(),
                        message_count: 0,
                        offered_qos_profiles: ch
                            .metadata
                            .get("offered_qos_profiles")
                            .cloned()
                            .unwrap_or_default(),
                    });
                entry.message_count += fp.counts.get(id).copied().unwrap_or(0);
            }
            files.push(fs);
        }
        plans.sort_by_key(|p| (p.start, p.file, p.offset));
        info.topics = topics.into_values().collect();
        info.message_count = info.topics.iter().map(|t| t.message_count).sum();

        let wanted = files
            .iter()
            .map(|fs| {
                options.topics.as_ref().map(|topics| {
                    fs.channels
                        .iter()
                        .filter(|(_, ch)| topics.contains(&ch.topic))
                        .map(|(id, _)| *id)
                        .collect::<HashSet<u16>>()
                })
            })
            .collect();
        Ok(BagReader {
            problems: info.problems.clone().into(),
            info,
            files,
            wanted,
            plans,
            next_plan: 0,
            queues: Vec::new(),
            unknown_reported: HashSet::new(),
            max_chunk: options.max_chunk_bytes,
            stats,
            done: false,
        })
    }

    /// What the recording holds.
    pub fn info(&self) -> &BagInfo {
        &self.info
    }

    /// Counters of the work done so far.
    pub fn stats(&self) -> ReadStats {
        self.stats
    }
}

/// The files of a recording, as [`recording_files`] finds them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingFiles {
    /// Its .mcap files, in order: the file itself, or a rosbag2 directory's files in
    /// `relative_file_paths` order.
    pub files: Vec<PathBuf>,
    /// A rosbag2 directory's parsed metadata.yaml.
    pub metadata: Option<BagMetadata>,
}

/// The .mcap files of the recording at `path` (a bare .mcap, or a rosbag2 directory), as
/// [`BagReader::open`] reads them: the one rule for what a recording is, for anything else that
/// reads its files (ingest hashes them).
///
/// Errors: the path is not there ([`Error::NotFound`]) or is neither a directory nor a regular
/// file (a FIFO, a device: refused by kind, never opened); a directory without metadata.yaml
/// ([`Error::NotABag`]); a metadata.yaml that does not parse, names another storage plugin or
/// per-file/per-message compression, or names files that are not there or are not regular
/// files. Each file of a directory is looked for by its file name, in the directory (as rosbag2
/// and rosbags do: old bags wrote "bag/bag_0.mcap").
pub fn recording_files(path: &Path) -> Result<RecordingFiles, Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_dir() {
        // A FIFO would block the open, a device never end (issue 17.10).
        if !meta.is_file() {
            let kind = crate::input::kind_of(&meta.file_type());
            return Err(Error::io(path, crate::input::not_regular(kind)));
        }
        return Ok(RecordingFiles {
            files: vec![path.to_path_buf()],
            metadata: None,
        });
    }
    let yaml = path.join("metadata.yaml");
    if !yaml.exists() {
        return Err(Error::NotABag {
            path: path.to_path_buf(),
        });
    }
    let md = BagMetadata::read(&yaml)?;
    if md.storage_identifier != "mcap" {
        return Err(Error::Unsupported {
            path: yaml,
            field: "storage_identifier",
            expected: "mcap",
            got: md.storage_identifier,
        });
    }
    let mode = md.compression_mode.to_ascii_lowercase();
    if !(mode.is_empty() || mode == "none") {
        return Err(Error::Unsupported {
            path: yaml,
            field: "compression_mode",
            expected: "\"\" (MCAP chunk compression only)",
            got: md.compression_mode,
        });
    }
    let mut paths = Vec::new();
    let mut missing = Vec::new();
    for rel in &md.relative_file_paths {
        let Some(name) = Path::new(rel).file_name().map(Path::new) else {
            missing.push(path.join(rel));
            continue;
        };
        let file = path.join(name);
        match std::fs::metadata(&file) {
            Ok(m) if m.is_file() => paths.push(file),
            // Listed, there, but a FIFO, a device or a directory: named for what it is, not
            // "missing" (issue 17.10).
            Ok(m) => {
                let kind = crate::input::kind_of(&m.file_type());
                return Err(Error::io(file, crate::input::not_regular(kind)));
            }
            Err(_) => missing.push(path.join(rel)),
        }
    }
    if !missing.is_empty() {
        return Err(Error::MissingBagFiles {
            path: yaml,
            missing,
        });
    }
    Ok(RecordingFiles {
        files: paths,
        metadata: Some(md),
    })
}

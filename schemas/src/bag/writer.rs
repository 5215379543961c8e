//! The recorder: a rosbag2 directory or a bare `.mcap`, written atomically.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use super::metadata_yaml::{
    BagMetadata, FileMetadata, METADATA_VERSION, ROS_DISTRO, TopicMetadata,
};
use super::{DEFAULT_QOS_PROFILES, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use crate::error::Error;
use crate::msgs::RosMessage;
use crate::ros2msg::Plan;

/// The MCAP header's library string.
pub const LIBRARY: &str = concat!("graspbag/", env!("CARGO_PKG_VERSION"), " (mcap-rust)");

/// A channel handed out by [`Recorder::add_channel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(pub u16);

/// How a [`Recorder`] writes.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Uncompressed bytes per chunk before it is compressed and written (mcap's default 768 KiB
    /// when `None`).
    pub chunk_size: Option<u64>,
    /// The `offered_qos_profiles` string written for every topic, in the channel metadata and
    /// in metadata.yaml alike.
    pub offered_qos_profiles: String,
    /// Chunk compression; zstd by default.
    pub compression: Option<Compression>,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            chunk_size: None,
            offered_qos_profiles: DEFAULT_QOS_PROFILES.to_string(),
            compression: Some(Compression::Zstd),
        }
    }
}

impl RecordOptions {
    /// Sets the chunk size in uncompressed bytes.
    pub fn with_chunk_size(mut self, bytes: u64) -> Self {
        self.chunk_size = Some(bytes);
        self
    }

    /// Sets the QoS profile string written for every topic.
    pub fn with_offered_qos_profiles(mut self, qos: impl Into<String>) -> Self {
        self.offered_qos_profiles = qos.into();
        self
    }

    /// Sets the chunk compression (`None`: uncompressed chunks).
    pub fn with_compression(mut self, compression: Option<Compression>) -> Self {
        self.compression = compression;
        self
    }
}

/// What [`Recorder::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingSummary {
    /// The recording: the bag directory or the bare .mcap file.
    pub path: PathBuf,
    /// The .mcap file(s) written.
    pub files: Vec<PathBuf>,
    /// Messages written.
    pub message_count: u64,
    /// First and last log time, ns, when there were messages.
    pub time_range: Option<(u64, u64)>,
}

struct TopicEntry {
    topic: String,
    type_name: String,
    schema_text: String,
    /// RIHS01 of the type, or "" when it has none (crate::rihs01).
    type_hash: String,
    count: u64,
}

enum Layout {
    /// A rosbag2 directory: everything goes into `tmp_dir`, which is renamed to `dest`.
    Bag { tmp_dir: PathBuf, file_name: String },
    /// A bare file: `tmp_file` is renamed to `dest`.
    Bare { tmp_file: PathBuf },
}

/// Writes a ROS 2 recording: a rosbag2 directory (`metadata.yaml` + `<dir name>_0.mcap`) or a
/// bare `.mcap` file.
///
/// The MCAP has profile `ros2`, schema encoding `ros2msg`, message encoding `cdr`, zstd chunks,
/// and a summary section with message indexes, chunk indexes and statistics; each channel carries
/// `offered_qos_profiles` (and metadata.yaml the same string).
///
/// The output appears only when [`finish`](Self::finish) succeeds: until then everything is
/// written under temporary names beside the destination, renamed into place at the end. A
/// recorder that failed once stays failed. Dropping an unfinished recorder deletes its temporary
/// files; it never publishes a half-written recording.
///
/// ```
/// use schemas::bag::{Recorder, RecordOptions};
/// let dir = tempfile::tempdir().unwrap();
/// let mut rec = Recorder::create_bag(dir.path().join("session"), RecordOptions::default()).unwrap();
/// let ch = rec.add_channel("/chatter", "std_msgs/msg/String", "string data\n").unwrap();
/// rec.write(ch, 1_000, 1_000, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0, 0]).unwrap();
/// let summary = rec.finish().unwrap();
/// assert!(summary.path.join("metadata.yaml").exists());
/// assert!(summary.path.join("session_0.mcap").exists());
/// ```
pub struct Recorder {
    dest: PathBuf,
    layout: Layout,
    mcap_path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    options: RecordOptions,
    schemas: HashMap<String, (u16, String)>,
    topics: BTreeMap<u16, TopicEntry>,
    by_topic: HashMap<String, u16>,
    time_range: Option<(u64, u64)>,
    message_count: u64,
    failed: bool,
    sequence: u32,
}

/// A temporary name beside `dest` (crate::atomic's pattern), after removing those that killed
/// writers of `dest` left.
fn tmp_name(dest: &Path) -> Result<PathBuf, Error> {
    crate::atomic::remove_stale_temporaries(dest);
    crate::atomic::temporary_name(dest).map_err(|e| Error::io(dest, e))
}

impl Recorder {
    /// Creates a recording at `path`: a bare `.mcap` file when the name ends in `.mcap`, a
    /// rosbag2 directory otherwise.
    pub fn create(path: impl AsRef<Path>, options: RecordOptions) -> Result<Self, Error> {
        let path = path.as_ref();
        if path.extension().is_some_and(|e| e == "mcap") {
            Self::create_mcap(path, options)
        } else {
            Self::create_bag(path, options)
        }
    }

    /// Creates a rosbag2 directory `dir` holding `metadata.yaml` and `<dir name>_0.mcap`. `dir`
    /// must not exist; its parent must.
    pub fn create_bag(dir: impl AsRef<Path>, options: RecordOptions) -> Result<Self, Error> {
        let dest = dir.as_ref().to_path_buf();
        check_absent(&dest)?;
        let tmp_dir = tmp_name(&dest)?;
        std::fs::create_dir(&tmp_dir).map_err(|e| Error::io(&tmp_dir, e))?;
        let stem = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let file_name = format!("{stem}_0.mcap");
        let mcap_path = tmp_dir.join(&file_name);
        let layout = Layout::Bag {
            tmp_dir: tmp_dir.clone(),
            file_name,
        };
        match Self::open_writer(&mcap_path, &options) {
            Ok(writer) => Ok(Self::new(dest, layout, mcap_path, writer, options)),
            Err(e) => {
                let _ = std::fs::remove_dir_all(&tmp_dir);
                Err(e)
            }
        }
    }

    /// Creates a bare `.mcap` file at `path`, which must not exist.
    pub fn create_mcap(path: impl AsRef<Path>, options: RecordOptions) -> Result<Self, Error> {
        let dest = path.as_ref().to_path_buf();
        check_absent(&dest)?;
        let tmp_file = tmp_name(&dest)?;
        let writer = Self::open_writer(&tmp_file, &options).inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp_file);
        })?;
        let layout = Layout::Bare {
            tmp_file: tmp_file.clone(),
        };
        Ok(Self::new(dest, layout, tmp_file, writer, options))
    }

    fn new(
        dest: PathBuf,
        layout: Layout,
        mcap_path: PathBuf,
        writer: Writer<BufWriter<File>>,
        options: RecordOptions,
    ) -> Self {
        Recorder {
            dest,
            layout,
            mcap_path,
            writer: Some(writer),
            options,
            schemas: HashMap::new(),
            topics: BTreeMap::new(),
            by_topic: HashMap::new(),
            time_range: None,
            message_count: 0,
            failed: false,
            sequence: 0,
        }
    }

    fn open_writer(path: &Path, options: &RecordOptions) -> Result<Writer<BufWriter<File>>, Error> {
        let file = File::create_new(path).map_err(|e| Error::io(path, e))?;
        WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(options.compression)
            .chunk_size(options.chunk_size.or(Some(768 * 1024)))
            // One compression thread: the output does not depend on the machine's core count.
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(|source| Error::Mcap {
                path: path.to_path_buf(),
                offset: 0,
                source,
            })
    }

    /// The recording's destination (directory or file).
    pub fn path(&self) -> &Path {
        &self.dest
    }

    fn writer(&mut self) -> Result<&mut Writer<BufWriter<File>>, Error> {
        if self.failed {
            return Err(Error::RecorderFailed {
                path: self.dest.clone(),
            });
        }
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(Error::RecorderFailed {
                path: self.dest.clone(),
            }),
        }
    }

    fn fail(&mut self, source: mcap::McapError) -> Error {
        self.failed = true;
        Error::Mcap {
            path: self.mcap_path.clone(),
            offset: 0,
            source,
        }
    }

    /// Adds a topic of message type `M`, with its schema text as rosbag2 writes it
    /// ([`RosMessage::schema_text`]).
    pub fn add_message_channel<M: RosMessage>(&mut self, topic: &str) -> Result<ChannelId, Error> {
        self.add_channel(topic, M::TYPE_NAME, &M::schema_text())
    }

    /// Adds a topic of ROS type `type_name` (e.g. `graspbag_msgs/msg/TactileProbe`) whose
    /// `ros2msg` schema text is `schema_text`. A type's schema is registered once; adding the
    /// same topic again with the same type returns the same channel, with another type an error.
    pub fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
    ) -> Result<ChannelId, Error> {
        self.writer()?;
        if let Some(&id) = self.by_topic.get(topic) {
            let entry = &self.topics[&id];
            if entry.type_name == type_name && entry.schema_text == schema_text {
                return Ok(ChannelId(id));
            }
            return Err(Error::ConflictingTopic {
                path: self.dest.clone(),
                topic: topic.to_string(),
                expected: entry.type_name.clone(),
                got: if entry.type_name == type_name {
                    format!("{type_name} with another schema text")
                } else {
                    type_name.to_string()
                },
            });
        }
        let schema_id = match self.schemas.get(type_name) {
            Some((id, text)) if text == schema_text => *id,
            Some(_) => {
                return Err(Error::ConflictingTopic {
                    path: self.dest.clone(),
                    topic: topic.to_string(),
                    expected: format!("{type_name} with the schema text registered first"),
                    got: format!("{type_name} with another schema text"),
                });
            }
            None => {
                let res =
                    self.writer()?
                        .add_schema(type_name, SCHEMA_ENCODING, schema_text.as_bytes());
                let id = res.map_err(|e| self.fail(e))?;
                self.schemas
                    .insert(type_name.to_string(), (id, schema_text.to_string()));
                id
            }
        };
        let metadata = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            self.options.offered_qos_profiles.clone(),
        )]);
        let res = self
            .writer()?
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata);
        let id = res.map_err(|e| self.fail(e))?;
        self.topics.insert(
            id,
            TopicEntry {
                topic: topic.to_string(),
                type_name: type_name.to_string(),
                schema_text: schema_text.to_string(),
                type_hash: Plan::from_schema(type_name, schema_text)
                    .ok()
                    .and_then(|plan| plan.rihs01())
                    .unwrap_or_default(),
                count: 0,
            },
        );
        self.by_topic.insert(topic.to_string(), id);
        Ok(ChannelId(id))
    }

    /// Writes one CDR-serialized message (encapsulation header included) on `channel`, with its
    /// log time (when it was recorded) and publish time, ns since the epoch.
    pub fn write(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr_bytes: &[u8],
    ) -> Result<(), Error> {
        self.writer()?;
        let Some(entry) = self.topics.get_mut(&channel.0) else {
            return Err(Error::UnknownChannel {
                path: self.dest.clone(),
                channel: channel.0,
            });
        };
        entry.count += 1;
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let res = self.writer()?.write_to_known_channel(&header, cdr_bytes);
        res.map_err(|e| self.fail(e))?;
        self.message_count += 1;
        self.time_range = Some(match self.time_range {
            None => (log_time_ns, log_time_ns),
            Some((a, b)) => (a.min(log_time_ns), b.max(log_time_ns)),
        });
        Ok(())
    }

    /// Writes an MCAP Metadata record `name` (for graspbag's own record, `graspbag`, with keys
    /// `hand`, `controller`, `noise`, `simulator`, each a JSON object as a string: §2). It is
    /// written at once, so a recording cut short still carries it; readers take the last record
    /// of a name.
    pub fn set_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), Error> {
        let record = Metadata {
            name: name.to_string(),
            metadata,
        };
        let res = self.writer()?.write_metadata(&record);
        res.map_err(|e| self.fail(e))
    }

    /// Finishes the recording: writes the summary section and footer, then (for a bag)
    /// metadata.yaml, and renames everything into place.
    pub fn finish(mut self) -> Result<RecordingSummary, Error> {
        self.writer()?;
        let mut writer = self.writer.take().ok_or_else(|| Error::RecorderFailed {
            path: self.dest.clone(),
        })?;
        if let Err(e) = writer.finish() {
            return Err(self.fail(e));
        }
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| {
            self.failed = true;
            Error::io(&self.mcap_path, e.into_error())
        })?;
        file.sync_all().map_err(|e| {
            self.failed = true;
            Error::io(&self.mcap_path, e)
        })?;
        drop(file);

        let (start, end) = self.time_range.unwrap_or((0, 0));
        let files = match &self.layout {
            Layout::Bare { tmp_file } => {
                let tmp_file = tmp_file.clone();
                self.publish(&tmp_file)?;
                vec![self.dest.clone()]
            }
            Layout::Bag { tmp_dir, file_name } => {
                let tmp_dir = tmp_dir.clone();
                let file_name = file_name.clone();
                let md = BagMetadata {
                    version: METADATA_VERSION,
                    storage_identifier: "mcap".to_string(),
                    duration_ns: end - start,
                    starting_time_ns: start,
                    message_count: self.message_count,
                    topics: self
                        .topics
                        .values()
                        .map(|t| TopicMetadata {
                            name: t.topic.clone(),
                            type_name: t.type_name.clone(),
                            serialization_format: MESSAGE_ENCODING.to_string(),
                            offered_qos_profiles: self.options.offered_qos_profiles.clone(),
                            type_description_hash: t.type_hash.clone(),
                            message_count: t.count,
                        })
                        .collect(),
                    compression_format: String::new(),
                    compression_mode: String::new(),
                    relative_file_paths: vec![file_name.clone()],
                    files: vec![FileMetadata {
                        path: file_name.clone(),
                        starting_time_ns: start,
                        duration_ns: end - start,
                        message_count: self.message_count,
                    }],
                    custom_data: BTreeMap::new(),
                    ros_distro: ROS_DISTRO.to_string(),
                };
                let yaml_path = tmp_dir.join("metadata.yaml");
                write_synced(&yaml_path, md.to_yaml().as_bytes()).inspect_err(|_| {
                    self.failed = true;
                })?;
                self.publish(&tmp_dir)?;
                vec![self.dest.join(file_name)]
            }
        };
        Ok(RecordingSummary {
            path: self.dest.clone(),
            files,
            message_count: self.message_count,
            time_range: self.time_range,
        })
    }

    fn publish(&mut self, tmp: &Path) -> Result<(), Error> {
        // Refuse to replace something that appeared meanwhile (rename would replace a file or an
        // empty directory silently).
        if let Err(e) = check_absent(&self.dest) {
            self.failed = true;
            return Err(e);
        }
        std::fs::rename(tmp, &self.dest).map_err(|e| {
            self.failed = true;
            Error::io(&self.dest, e)
        })?;
        // Now published: nothing left for Drop to clean up.
        self.layout = Layout::Bare {
            tmp_file: PathBuf::new(),
        };
        if let Some(parent) = self.dest.parent()
            && let Ok(dir) = File::open(if parent.as_os_str().is_empty() {
                Path::new(".")
            } else {
                parent
            })
        {
            let _ = dir.sync_all();
        }
        Ok(())
    }
}

impl Drop for Recorder {
    /// Deletes the temporary output of a recorder that was not finished (or failed). Never
    /// finishes it.
    fn drop(&mut self) {
        // `into_inner` hands back the stream without writing a summary (the mcap writer's own
        // Drop would finish it); the temporary file is then removed.
        if let Some(writer) = self.writer.take() {
            drop(writer.into_inner());
        }
        match &self.layout {
            Layout::Bare { tmp_file } if !tmp_file.as_os_str().is_empty() => {
                let _ = std::fs::remove_file(tmp_file);
            }
            Layout::Bag { tmp_dir, .. } => {
                let _ = std::fs::remove_dir_all(tmp_dir);
            }
            Layout::Bare { .. } => {}
        }
    }
}

fn check_absent(path: &Path) -> Result<(), Error> {
    match std::fs::symlink_metadata(path) {
        Ok(_) => Err(Error::DestinationExists {
            path: path.to_path_buf(),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(path, e)),
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    use std::io::Write;
    let mut f = File::create_new(path).map_err(|e| Error::io(path, e))?;
    f.write_all(bytes).map_err(|e| Error::io(path, e))?;
    f.sync_all().map_err(|e| Error::io(path, e))
}

//! The streaming reader of bare `.mcap` files and rosbag2 directories.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet, VecDeque};
use std::fmt;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{MAGIC, McapError};

use super::GRASPBAG_METADATA;
use super::lengths::{RecordError, check_record_framing, parse_record};
use super::metadata_yaml::BagMetadata;
use crate::error::Error;

/// Opcode + record length.
const PREFIX: u64 = 9;
/// Footer record (opcode, length, 20-byte body) plus the end magic.
const FOOTER_AND_MAGIC: u64 = 9 + 20 + 8;
/// Message record header: channel id, sequence, log time, publish time.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;
/// The largest non-chunk record (schema, channel, metadata, summary record) read into memory.
const MAX_RECORD_BYTES: u64 = 64 << 20;
/// Loose (unchunked) messages are read in runs of at most this many bytes.
const LOOSE_RUN_BYTES: u64 = 4 << 20;

/// What to read.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    /// Topics whose messages to yield; `None` for all. Chunks holding none of them are not
    /// decompressed when the file has a summary.
    pub topics: Option<BTreeSet<String>>,
    /// The largest chunk (compressed or decompressed) the reader accepts, in bytes; a larger one
    /// is reported as damage. 256 MiB by default.
    pub max_chunk_bytes: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            topics: None,
            max_chunk_bytes: 256 << 20,
        }
    }
}

impl ReadOptions {
    /// Reads only these topics.
    pub fn with_topics<I, S>(mut self, topics: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.topics = Some(topics.into_iter().map(Into::into).collect());
        self
    }

    /// Sets the chunk size cap.
    pub fn with_max_chunk_bytes(mut self, bytes: u64) -> Self {
        self.max_chunk_bytes = bytes;
        self
    }
}

/// A channel of one file of the recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic name.
    pub topic: String,
    /// ROS type, from the schema name (e.g. `graspbag_msgs/msg/TactileProbe`); empty when the
    /// channel has no schema.
    pub type_name: String,
    /// Schema encoding (`ros2msg` for ROS 2).
    pub schema_encoding: String,
    /// Schema text (the `.msg` text and its dependencies); empty when there is none or it is not
    /// UTF-8.
    pub schema_text: String,
    /// The schema's id in its file (0: none).
    pub schema_id: u16,
    /// The channel's id in its file.
    pub channel_id: u16,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Channel metadata (`offered_qos_profiles` for ROS 2).
    pub metadata: BTreeMap<String, String>,
    /// Index of the file in [`BagInfo::files`].
    pub file_index: usize,
}

/// One message as stored: raw payload bytes, not decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Its channel: topic, type, schema.
    pub channel: Arc<ChannelInfo>,
    /// When it was recorded, ns since the epoch.
    pub log_time: u64,
    /// When it was published, ns since the epoch.
    pub publish_time: u64,
    /// The recorder's sequence number.
    pub sequence: u32,
    /// The serialized message (for ROS 2: CDR with its 4-byte encapsulation header).
    pub data: Vec<u8>,
    /// The file it is in.
    pub file: Arc<Path>,
    /// Byte offset in `file` of the message record, or of the chunk record that holds it.
    pub offset: u64,
    /// For a message in a chunk: its record's offset in the chunk's decompressed records.
    pub offset_in_chunk: Option<u64>,
}

impl BagMessage {
    /// Topic name.
    pub fn topic(&self) -> &str {
        &self.channel.topic
    }
    /// ROS type name.
    pub fn type_name(&self) -> &str {
        &self.channel.type_name
    }
    /// Schema text.
    pub fn schema_text(&self) -> &str {
        &self.channel.schema_text
    }

    /// Wraps the message layer's decode error with where this message is (file, topic, offset,
    /// log time).
    pub fn decode_error(&self, source: crate::cdr::DecodeError) -> Error {
        Error::Decode {
            path: self.file.to_path_buf(),
            topic: self.channel.topic.clone(),
            offset: self.offset,
            offset_in_chunk: self.offset_in_chunk,
            log_time: self.log_time,
            source: Box::new(source),
        }
    }
}

impl ChannelInfo {
    /// Wraps a schema parser error with this channel's topic and type, in `file`
    /// ([`BagInfo::files`]`[self.file_index]`).
    pub fn schema_error(&self, file: &Path, source: crate::ros2msg::SchemaError) -> Error {
        Error::Schema {
            path: file.to_path_buf(),
            topic: self.topic.clone(),
            type_name: self.type_name.clone(),
            source: Box::new(source),
        }
    }
}

/// What kind of damage.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ProblemKind {
    /// The file ends inside a record: the record at the offset needs `needed` bytes after its
    /// 9-byte opcode and length, and only `available` are left. Nothing after it is read.
    Truncated {
        /// Bytes the record claims.
        needed: u64,
        /// Bytes left in the file.
        available: u64,
    },
    /// The file ends at the offset, after whole records, without a footer: the recording was
    /// not finished.
    NoFooter,
    /// The file's data section (up to and including its DataEnd record, at the offset) is
    /// whole, but what follows — the summary, the footer — is cut or missing: every message is
    /// there (a warning, not damage).
    SummaryCut,
    /// A chunk's CRC does not match its records.
    ChunkCrc {
        /// The CRC stored in the chunk.
        expected: u32,
        /// The CRC of its decompressed records.
        got: u32,
    },
    /// A chunk could not be decompressed or its records did not parse.
    BadChunk {
        /// What failed.
        detail: String,
    },
    /// A chunk larger than [`ReadOptions::max_chunk_bytes`].
    ChunkTooLarge {
        /// The chunk's (compressed or decompressed) size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// A record outside chunks that does not parse or is too large.
    BadRecord {
        /// Its opcode.
        opcode: u8,
        /// What is wrong.
        detail: String,
    },
    /// The summary section could not be used; the file was scanned instead.
    BadSummary {
        /// What is wrong.
        detail: String,
    },
    /// A chunk or metadata index points outside the file or at the wrong record.
    BadIndex {
        /// What is wrong.
        detail: String,
    },
    /// Messages name a channel the file never defines.
    UnknownChannel {
        /// The channel id.
        channel_id: u16,
    },
}

/// Recoverable damage found in a recording: where, and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The file.
    pub file: PathBuf,
    /// Byte offset of the damaged record (or of the end of the readable data).
    pub offset: u64,
    /// The log-time range the damage may cover, when known: a damaged chunk's message times, or
    /// for a truncation, from the last whole message's time to `u64::MAX`.
    pub time_range: Option<(u64, u64)>,
    /// What is wrong.
    pub kind: ProblemKind,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: at byte {}: ", self.file.display(), self.offset)?;
        match &self.kind {
            ProblemKind::Truncated { needed, available } => write!(
                f,
                "truncated: record needs {needed} bytes, only {available} left in the file"
            ),
            ProblemKind::NoFooter => write!(f, "file ends without a footer (unfinished recording)"),
            ProblemKind::SummaryCut => write!(
                f,
                "the summary and footer after the data section are cut or missing (every message \
                 is whole; scanned the file)"
            ),
            ProblemKind::ChunkCrc { expected, got } => {
                write!(
                    f,
                    "chunk CRC mismatch: expected {expected:08x}, got {got:08x}"
                )
            }
            ProblemKind::BadChunk { detail } => write!(f, "damaged chunk: {detail}"),
            ProblemKind::ChunkTooLarge { size, limit } => {
                write!(f, "chunk of {size} bytes exceeds the {limit}-byte limit")
            }
            ProblemKind::BadRecord { opcode, detail } => {
                write!(f, "bad record (opcode {opcode:#04x}): {detail}")
            }
            ProblemKind::BadSummary { detail } => {
                write!(f, "summary unusable ({detail}); scanned the file instead")
            }
            ProblemKind::BadIndex { detail } => write!(f, "bad index: {detail}"),
            ProblemKind::UnknownChannel { channel_id } => {
                write!(f, "messages on undefined channel {channel_id}")
            }
        }?;
        if let Some((a, b)) = self.time_range {
            if b == u64::MAX {
                write!(f, " (log times from {a} on)")?;
            } else {
                write!(f, " (log times {a}..={b})")?;
            }
        }
        Ok(())
    }
}

/// What the reader yields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A message of a chosen topic.
    Message(BagMessage),
    /// Recoverable damage; reading goes on.
    Problem(Problem),
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// ROS type name.
    pub type_name: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Messages, from the summary statistics when present, else counted.
    pub message_count: u64,
    /// The channel's `offered_qos_profiles` metadata (empty when absent).
    pub offered_qos_profiles: String,
}

/// What a recording holds, known after [`BagReader::open`] without reading any message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagInfo {
    /// The recording as given.
    pub path: PathBuf,
    /// Its .mcap files, in order.
    pub files: Vec<PathBuf>,
    /// Topics, sorted by name (one entry per topic and type).
    pub topics: Vec<TopicInfo>,
    /// All messages.
    pub message_count: u64,
    /// First log time, ns.
    pub start_time: Option<u64>,
    /// Last log time, ns.
    pub end_time: Option<u64>,
    /// MCAP Metadata records by name (the last record of a name wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Damage found while opening. Files with a summary are not read through at open, so a
    /// chunk with a bad CRC there shows only while reading (read all topics to find all).
    pub problems: Vec<Problem>,
    /// The parsed metadata.yaml of a rosbag2 directory.
    pub bag_metadata: Option<BagMetadata>,
}

impl BagInfo {
    /// The `graspbag` Metadata record: keys `hand`, `controller`, `noise`, `simulator`, each a
    /// JSON object as a string.
    pub fn graspbag_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.get(GRASPBAG_METADATA)
    }

    /// Last minus first log time, ns (0 without messages).
    pub fn duration_ns(&self) -> u64 {
        match (self.start_time, self.end_time) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => 0,
        }
    }
}

/// Counters of the reader's work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Chunks decompressed by the planning scan of files without a summary.
    pub chunks_scanned: u64,
    /// Chunks decompressed while reading.
    pub chunks_decompressed: u64,
    /// Chunks skipped without decompression because they hold no wanted channel.
    pub chunks_skipped: u64,
    /// Bytes read from files while reading (planning excluded).
    pub bytes_read: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PlanKind {
    Chunk,
    /// A run of records outside chunks, `len` bytes from `offset`.
    Loose,
}

#[derive(Debug, Clone)]
struct Plan {
    file: usize,
    offset: u64,
    /// Total bytes from `offset` (the whole record for a chunk).
    len: u64,
    kind: PlanKind,
    start: u64,
    end: u64,
    /// Channels present, when known.
    channels: Option<BTreeSet<u16>>,
}

struct FileState {
    path: Arc<Path>,
    file: File,
    size: u64,
    schemas: HashMap<u16, (String, String, String)>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    index: usize,
}

impl FileState {
    fn problem(&self, offset: u64, time_range: Option<(u64, u64)>, kind: ProblemKind) -> Problem {
        Problem {
            file: self.path.to_path_buf(),
            offset,
            time_range,
            kind,
        }
    }

    /// A [`ProblemKind::BadRecord`] at `offset`: a record of `opcode` that could not be used.
    fn bad_record(&self, offset: u64, opcode: u8, detail: String) -> Problem {
        self.problem(offset, None, ProblemKind::BadRecord { opcode, detail })
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), Error> {
        self.file
            .seek(SeekFrom::Start(offset))
            .and_then(|_| self.file.read_exact(buf))
            .map_err(|e| Error::io(&*self.path, e))
    }

    fn read_vec(&mut self, offset: u64, len: u64) -> Result<Vec<u8>, Error> {
        // Callers bound `len` by the bytes left in the file and a size cap.
        let len = usize::try_from(len).map_err(|_| Error::Io {
            path: self.path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, "length overflow"),
        })?;
        let mut buf = vec![0u8; len];
        self.read_at(offset, &mut buf)?;
        Ok(buf)
    }

    fn add_schema(&mut self, id: u16, name: String, encoding: String, data: &[u8]) {
        self.schemas.entry(id).or_insert_with(|| {
            (
                name,
                encoding,
                String::from_utf8(data.to_vec()).unwrap_or_default(),
            )
        });
    }

    fn add_channel(&mut self, ch: mcap::records::Channel) {
        if self.channels.contains_key(&ch.id) {
            return;
        }
        let (type_name, schema_encoding, schema_text) =
            self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
        self.channels.insert(
            ch.id,
            Arc::new(ChannelInfo {
                topic: ch.topic,
                type_name,
                schema_encoding,
                schema_text,
                schema_id: ch.schema_id,
                channel_id: ch.id,
                message_encoding: ch.message_encoding,
                metadata: ch.metadata,
                file_index: self.index,
            }),
        );
    }
}

#[derive(Default)]
struct ChannelCount {
    count: u64,
}

/// Everything one file contributes to the plan.
struct FilePlan {
    plans: Vec<Plan>,
    problems: Vec<Problem>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    counts: HashMap<u16, ChannelCount>,
    time_range: Option<(u64, u64)>,
}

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
    info: BagInfo,
    files: Vec<FileState>,
    wanted: Vec<Option<HashSet<u16>>>,
    plans: Vec<Plan>,
    next_plan: usize,
    /// Messages of loaded chunks, one queue per chunk in load order, each in log-time order.
    queues: Vec<VecDeque<BagMessage>>,
    problems: VecDeque<Problem>,
    unknown_reported: HashSet<(usize, u16)>,
    max_chunk: u64,
    stats: ReadStats,
    done: bool,
}

impl BagReader {
    /// Opens a recording: a rosbag2 directory (with metadata.yaml) or a bare .mcap file.
    ///
    /// Errors: the path is not there; a file does not start with the MCAP magic; metadata.yaml
    /// does not parse, names missing files or another storage plugin. Damage inside a file is
    /// no error: it shows in [`BagInfo::problems`] and as [`Event::Problem`].
    pub fn open(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, Error> {
        let path = path.as_ref();
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        let (paths, bag_metadata) = if meta.is_dir() {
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
                // As rosbag2 and rosbags do: the file name, in the bag directory (old bags wrote
                // "bag/bag_0.mcap").
                let name = Path::new(rel).file_name().map(Path::new);
                match name {
                    Some(name) if path.join(name).is_file() => paths.push(path.join(name)),
                    _ => missing.push(path.join(rel)),
                }
            }
            if !missing.is_empty() {
                return Err(Error::MissingBagFiles {
                    path: yaml,
                    missing,
                });
            }
            (paths, Some(md))
        } else {
            (vec![path.to_path_buf()], None)
        };

        let mut files = Vec::new();
        let mut plans = Vec::new();
        let mut problems = Vec::new();
        let mut metadata = BTreeMap::new();
        let mut topics: BTreeMap<(String, String), TopicInfo> = BTreeMap::new();
        let mut time_range: Option<(u64, u64)> = None;
        let mut stats = ReadStats::default();
        for (index, p) in paths.iter().enumerate() {
            let file = File::open(p).map_err(|e| Error::io(p, e))?;
            let size = file.metadata().map_err(|e| Error::io(p, e))?.len();
            let mut fs = FileState {
                path: Arc::from(p.as_path()),
                file,
                size,
                schemas: HashMap::new(),
                channels: HashMap::new(),
                index,
            };
            let fp = plan_file(&mut fs, options.max_chunk_bytes, &mut stats)?;
            plans.extend(fp.plans);
            problems.extend(fp.problems);
            for (name, map) in fp.metadata {
                metadata.insert(name, map);
            }
            if let Some((a, b)) = fp.time_range {
                time_range = Some(match time_range {
                    None => (a, b),
                    Some((x, y)) => (x.min(a), y.max(b)),
                });
            }
            for (id, ch) in &fs.channels {
                let count = fp.counts.get(id).map_or(0, |c| c.count);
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
                entry.message_count += count;
            }
            files.push(fs);
        }
        plans.sort_by_key(|p| (p.start, p.file, p.offset));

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
        let topics: Vec<TopicInfo> = topics.into_values().collect();
        let info = BagInfo {
            path: path.to_path_buf(),
            files: paths,
            message_count: topics.iter().map(|t| t.message_count).sum(),
            topics,
            start_time: time_range.map(|r| r.0),
            end_time: time_range.map(|r| r.1),
            metadata,
            problems: problems.clone(),
            bag_metadata,
        };
        Ok(BagReader {
            info,
            files,
            wanted,
            plans,
            next_plan: 0,
            queues: Vec::new(),
            problems: problems.into(),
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

    fn load(&mut self, plan: Plan) -> Result<(), Error> {
        let wanted = &self.wanted[plan.file];
        if let (Some(wanted), Some(present)) = (wanted, &plan.channels)
            && !present.iter().any(|c| wanted.contains(c))
        {
            self.stats.chunks_skipped += 1;
            return Ok(());
        }
        let keep = |channel_id: u16| wanted.as_ref().is_none_or(|w| w.contains(&channel_id));
        let fs = &mut self.files[plan.file];
        // (header, payload, record offset in the file, record offset in the chunk)
        let mut out: Vec<(MessageHeader, Vec<u8>, u64, Option<u64>)> = Vec::new();
        match plan.kind {
            PlanKind::Chunk => {
                let mut prefix = [0u8; PREFIX as usize];
                fs.read_at(plan.offset, &mut prefix)?;
                let (opcode, len) = split_prefix(&prefix);
                if opcode != op::CHUNK || len.checked_add(PREFIX) != Some(plan.len) {
                    self.problems.push_back(fs.problem(
                        plan.offset,
                        Some((plan.start, plan.end)),
                        ProblemKind::BadIndex {
                            detail: format!(
                                "chunk index points at a record of opcode {opcode:#04x} and length {len}"
                            ),
                        },
                    ));
                    return Ok(());
                }
                let body = fs.read_vec(plan.offset + PREFIX, len)?;
                self.stats.bytes_read += plan.len;
                self.stats.chunks_decompressed += 1;
                let res = decode_chunk(&body, self.max_chunk, |opcode, off, data| {
                    if opcode == op::MESSAGE {
                        let (header, payload) = parse_message(data)?;
                        if keep(header.channel_id) {
                            out.push((header, payload.to_vec(), plan.offset, Some(off)));
                        }
                    }
                    Ok(())
                });
                if let Err(kind) = res {
                    let range = chunk_time_range(&body).unwrap_or((plan.start, plan.end));
                    self.problems
                        .push_back(fs.problem(plan.offset, Some(range), kind));
                    return Ok(());
                }
            }
            PlanKind::Loose => {
                let buf = fs.read_vec(plan.offset, plan.len)?;
                self.stats.bytes_read += plan.len;
                let mut pos = 0usize;
                while buf.len() - pos >= PREFIX as usize {
                    let (opcode, len) = split_prefix(&buf[pos..pos + PREFIX as usize]);
                    let start = pos + PREFIX as usize;
                    let Some(end) = usize::try_from(len)
                        .ok()
                        .and_then(|l| start.checked_add(l))
                        .filter(|&e| e <= buf.len())
                    else {
                        break;
                    };
                    if opcode == op::MESSAGE {
                        let at = plan.offset + pos as u64;
                        match parse_message(&buf[start..end]) {
                            Ok((header, payload)) => {
                                if keep(header.channel_id) {
                                    out.push((header, payload.to_vec(), at, None));
                                }
                            }
                            Err(kind) => self.problems.push_back(fs.problem(at, None, kind)),
                        }
                    }
                    pos = end;
                }
            }
        }
        let fs = &self.files[plan.file];
        let mut queue = Vec::with_capacity(out.len());
        for (header, data, offset, offset_in_chunk) in out {
            let Some(channel) = fs.channels.get(&header.channel_id) else {
                if self.unknown_reported.insert((plan.file, header.channel_id)) {
                    self.problems.push_back(fs.problem(
                        offset,
                        None,
                        ProblemKind::UnknownChannel {
                            channel_id: header.channel_id,
                        },
                    ));
                }
                continue;
            };
            queue.push(BagMessage {
                channel: channel.clone(),
                log_time: header.log_time,
                publish_time: header.publish_time,
                sequence: header.sequence,
                data,
                file: fs.path.clone(),
                offset,
                offset_in_chunk,
            });
        }
        // Stable, and linear when the chunk is already in order (the usual case).
        queue.sort_by_key(|m| m.log_time);
        if !queue.is_empty() {
            self.queues.push(queue.into());
        }
        Ok(())
    }

    /// The queue whose next message comes first (ties: the chunk loaded first), and its time.
    fn earliest(&self) -> Option<(usize, u64)> {
        let mut best: Option<(usize, u64)> = None;
        for (i, q) in self.queues.iter().enumerate() {
            if let Some(m) = q.front()
                && best.is_none_or(|(_, t)| m.log_time < t)
            {
                best = Some((i, m.log_time));
            }
        }
        best
    }
}

impl Iterator for BagReader {
    type Item = Result<Event, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(p) = self.problems.pop_front() {
                return Some(Ok(Event::Problem(p)));
            }
            if self.done {
                return None;
            }
            if let Some(plan) = self.plans.get(self.next_plan) {
                let due = match self.earliest() {
                    None => true,
                    Some((_, t)) => plan.start <= t,
                };
                if due {
                    let plan = plan.clone();
                    self.next_plan += 1;
                    if let Err(e) = self.load(plan) {
                        self.done = true;
                        self.queues.clear();
                        return Some(Err(e));
                    }
                    continue;
                }
            }
            match self.earliest() {
                Some((i, _)) => {
                    let queue = &mut self.queues[i];
                    let message = queue.pop_front();
                    if queue.is_empty() {
                        self.queues.remove(i);
                    }
                    if let Some(m) = message {
                        return Some(Ok(Event::Message(m)));
                    }
                }
                None => self.done = true,
            }
        }
    }
}

fn split_prefix(b: &[u8]) -> (u8, u64) {
    let mut len = [0u8; 8];
    len.copy_from_slice(&b[1..9]);
    (b[0], u64::from_le_bytes(len))
}

struct MessageHeader {
    channel_id: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
}

fn parse_message(data: &[u8]) -> Result<(MessageHeader, &[u8]), ProblemKind> {
    if data.len() < MESSAGE_HEADER {
        return Err(ProblemKind::BadRecord {
            opcode: op::MESSAGE,
            detail: format!(
                "message record of {} bytes, shorter than its {MESSAGE_HEADER}-byte header",
                data.len()
            ),
        });
    }
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&data[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let header = MessageHeader {
        channel_id: u16::from_le_bytes([data[0], data[1]]),
        sequence: u32::from_le_bytes([data[2], data[3], data[4], data[5]]),
        log_time: u64_at(6),
        publish_time: u64_at(14),
    };
    Ok((header, &data[MESSAGE_HEADER..]))
}

/// The message time range in a chunk record body's header, if the header is readable.
fn chunk_time_range(body: &[u8]) -> Option<(u64, u64)> {
    if body.len() < 16 {
        return None;
    }
    let mut a = [0u8; 8];
    let mut b = [0u8; 8];
    a.copy_from_slice(&body[0..8]);
    b.copy_from_slice(&body[8..16]);
    Some((u64::from_le_bytes(a), u64::from_le_bytes(b)))
}

fn chunk_problem(e: McapError) -> ProblemKind {
    match e {
        McapError::BadChunkCrc { saved, calculated } => ProblemKind::ChunkCrc {
            expected: saved,
            got: calculated,
        },
        other => ProblemKind::BadChunk {
            detail: other.to_string(),
        },
    }
}

/// Decompresses a chunk record body (after opcode and length), checks its CRC before anything
/// is yielded, and calls `on_record(opcode, offset in the chunk, record body)` for each record
/// inside. Allocation is bounded by the chunk's declared uncompressed size, itself capped by
/// `max`.
fn decode_chunk(
    body: &[u8],
    max: u64,
    mut on_record: impl FnMut(u8, u64, &[u8]) -> Result<(), ProblemKind>,
) -> Result<(), ProblemKind> {
    let (header, records) = match parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, data }) => (header, data),
        Ok(_) => {
            return Err(ProblemKind::BadChunk {
                detail: "not a chunk".to_string(),
            });
        }
        Err(RecordError::Mcap(e)) => return Err(chunk_problem(e)),
        Err(RecordError::Length(detail)) => return Err(ProblemKind::BadChunk { detail }),
    };
    if header.uncompressed_size > max {
        return Err(ProblemKind::ChunkTooLarge {
            size: header.uncompressed_size,
            limit: max,
        });
    }
    if header.compression.is_empty() {
        check_record_framing(&records).map_err(|detail| ProblemKind::BadChunk { detail })?;
    }
    let compressed_len = records.len() as u64;
    let limit = header
        .uncompressed_size
        .max(compressed_len)
        .saturating_add(64)
        .min(max.saturating_add(64));
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut prefix = [0u8; PREFIX as usize];
    prefix[0] = op::CHUNK;
    prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut fed = 0usize;
    let total = PREFIX as usize + body.len();
    let mut offset_in_chunk = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(chunk_problem)? {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(total - fed);
                let dst = reader.insert(k);
                let mut w = 0;
                while w < k {
                    let at = fed + w;
                    let (src, start) = if at < PREFIX as usize {
                        (&prefix[..], at)
                    } else {
                        (body, at - PREFIX as usize)
                    };
                    let m = (k - w).min(src.len() - start);
                    dst[w..w + m].copy_from_slice(&src[start..start + m]);
                    w += m;
                }
                fed += k;
                reader.notify_read(k);
            }
            LinearReadEvent::Record { opcode, data } => {
                let len = data.len() as u64;
                on_record(opcode, offset_in_chunk, data)?;
                offset_in_chunk += PREFIX + len;
            }
        }
    }
    Ok(())
}

/// Reads the footer; `Some(summary_start)` when the file ends with a footer and the end magic.
fn read_footer(fs: &mut FileState) -> Result<Option<u64>, Error> {
    if fs.size < 8 + FOOTER_AND_MAGIC {
        return Ok(None);
    }
    let mut buf = [0u8; FOOTER_AND_MAGIC as usize];
    fs.read_at(fs.size - FOOTER_AND_MAGIC, &mut buf)?;
    if buf[FOOTER_AND_MAGIC as usize - 8..] != *MAGIC || buf[0] != op::FOOTER {
        return Ok(None);
    }
    let mut s = [0u8; 8];
    s.copy_from_slice(&buf[9..17]);
    Ok(Some(u64::from_le_bytes(s)))
}

fn plan_file(fs: &mut FileState, max_chunk: u64, stats: &mut ReadStats) -> Result<FilePlan, Error> {
    let mut magic = [0u8; 8];
    let got = {
        fs.file
            .seek(SeekFrom::Start(0))
            .map_err(|e| Error::io(&*fs.path, e))?;
        let mut n = 0;
        while n < 8 {
            match fs.file.read(&mut magic[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&*fs.path, e)),
            }
        }
        n
    };
    if got < 8 || magic != *MAGIC {
        return Err(Error::BadMagic {
            path: fs.path.to_path_buf(),
            offset: 0,
            got: magic[..got].to_vec(),
        });
    }

    let mut problems = Vec::new();
    let footer = read_footer(fs)?;
    if let Some(summary_start) = footer
        && summary_start != 0
    {
        if summary_start < 8 || summary_start > fs.size - FOOTER_AND_MAGIC {
            problems.push(fs.problem(
                fs.size - FOOTER_AND_MAGIC,
                None,
                ProblemKind::BadSummary {
                    detail: format!("footer's summary start {summary_start} is outside the file"),
                },
            ));
        } else {
            match plan_from_summary(fs, summary_start, max_chunk) {
                Ok(Some(mut fp)) => {
                    problems.append(&mut fp.problems);
                    fp.problems = problems;
                    return Ok(fp);
                }
                // Usable summary, but messages outside chunks or no statistics: scan.
                Ok(None) => {}
                Err(SummaryError::Io(e)) => return Err(e),
                Err(SummaryError::Bad(detail)) => problems.push(fs.problem(
                    summary_start,
                    None,
                    ProblemKind::BadSummary { detail },
                )),
            }
        }
    }
    let mut fp = scan_file(fs, max_chunk, footer.is_some(), stats)?;
    problems.append(&mut fp.problems);
    fp.problems = problems;
    Ok(fp)
}

enum SummaryError {
    Io(Error),
    Bad(String),
}

fn plan_from_summary(
    fs: &mut FileState,
    summary_start: u64,
    max_chunk: u64,
) -> Result<Option<FilePlan>, SummaryError> {
    // The summary section runs from `summary_start` to the footer. It is parsed here, record by
    // record with bounded lengths, taking only the records the plan needs.
    let summary_end = fs.size - FOOTER_AND_MAGIC;
    let summary_len = summary_end - summary_start;
    let limit = max_chunk.max(MAX_RECORD_BYTES);
    if summary_len > limit {
        return Err(SummaryError::Bad(format!(
            "summary section of {summary_len} bytes is larger than {limit}"
        )));
    }
    // Read through the footer's summary_offset_start: the summary CRC covers those bytes too.
    let crc_len = summary_len + PREFIX + 16;
    let mut buf = fs
        .read_vec(summary_start, crc_len + 4)
        .map_err(SummaryError::Io)?;
    let saved = u32::from_le_bytes([
        buf[crc_len as usize],
        buf[crc_len as usize + 1],
        buf[crc_len as usize + 2],
        buf[crc_len as usize + 3],
    ]);
    if saved != 0 {
        let got = crc32fast::hash(&buf[..crc_len as usize]);
        if got != saved {
            return Err(SummaryError::Bad(format!(
                "summary CRC mismatch: expected {saved:08x}, got {got:08x}"
            )));
        }
    }
    buf.truncate(summary_len as usize);
    let mut schemas = Vec::new();
    let mut channels = Vec::new();
    let mut chunk_indexes = Vec::new();
    let mut metadata_indexes = Vec::new();
    let mut stats = None;
    let mut pos = 0usize;
    while pos < buf.len() {
        let at = summary_start + pos as u64;
        if buf.len() - pos < PREFIX as usize {
            return Err(SummaryError::Bad(format!("record at byte {at} cut short")));
        }
        let (opcode, len) = split_prefix(&buf[pos..pos + PREFIX as usize]);
        let start = pos + PREFIX as usize;
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= buf.len())
            .ok_or_else(|| {
                SummaryError::Bad(format!(
                    "record at byte {at} (opcode {opcode:#04x}) claims {len} bytes, beyond the summary"
                ))
            })?;
        if matches!(
            opcode,
            op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::STATISTICS | op::METADATA_INDEX
        ) {
            let bad = |e: &dyn std::fmt::Display| {
                SummaryError::Bad(format!("record at byte {at} (opcode {opcode:#04x}): {e}"))
            };
            let record = parse_record(opcode, &buf[start..end]).map_err(|e| bad(&e))?;
            match record {
                Record::Schema { header, data } => schemas.push((header, data.into_owned())),
                Record::Channel(c) => channels.push(c),
                Record::ChunkIndex(ci) => chunk_indexes.push(ci),
                Record::Statistics(st) => stats = Some(st),
                Record::MetadataIndex(mi) => metadata_indexes.push(mi),
                _ => {}
            }
        }
        pos = end;
    }
    let Some(stats) = stats else {
        return Ok(None);
    };
    if chunk_indexes.is_empty() && stats.message_count > 0 {
        return Ok(None);
    }
    for (header, data) in schemas {
        fs.add_schema(header.id, header.name, header.encoding, &data);
    }
    for c in channels {
        fs.add_channel(c);
    }
    let mut problems = Vec::new();
    let mut plans = Vec::new();
    for ci in &chunk_indexes {
        let range = Some((ci.message_start_time, ci.message_end_time));
        let fits = ci.chunk_start_offset >= 8
            && ci.chunk_length >= PREFIX
            && ci
                .chunk_start_offset
                .checked_add(ci.chunk_length)
                .is_some_and(|e| e <= summary_start);
        if !fits {
            problems.push(fs.problem(
                ci.chunk_start_offset,
                range,
                ProblemKind::BadIndex {
                    detail: format!(
                        "chunk of {} bytes at {} lies outside the data section",
                        ci.chunk_length, ci.chunk_start_offset
                    ),
                },
            ));
            continue;
        }
        if ci.chunk_length > max_chunk.saturating_add(1024) || ci.uncompressed_size > max_chunk {
            problems.push(fs.problem(
                ci.chunk_start_offset,
                range,
                ProblemKind::ChunkTooLarge {
                    size: ci.chunk_length.max(ci.uncompressed_size),
                    limit: max_chunk,
                },
            ));
            continue;
        }
        plans.push(Plan {
            file: fs.index,
            offset: ci.chunk_start_offset,
            len: ci.chunk_length,
            kind: PlanKind::Chunk,
            start: ci.message_start_time,
            end: ci.message_end_time,
            channels: if ci.message_index_offsets.is_empty() {
                None
            } else {
                Some(ci.message_index_offsets.keys().copied().collect())
            },
        });
    }
    let mut metadata = Vec::new();
    for mi in &metadata_indexes {
        let fits = mi.offset >= 8
            && mi.length >= PREFIX
            && mi.length <= MAX_RECORD_BYTES
            && mi
                .offset
                .checked_add(mi.length)
                .is_some_and(|e| e <= fs.size);
        let bad = |detail: String| ProblemKind::BadIndex { detail };
        if !fits {
            problems.push(fs.problem(
                mi.offset,
                None,
                bad(format!(
                    "metadata index {:?} points outside the file",
                    mi.name
                )),
            ));
            continue;
        }
        let buf = fs
            .read_vec(mi.offset, mi.length)
            .map_err(SummaryError::Io)?;
        let (opcode, len) = split_prefix(&buf);
        if opcode != op::METADATA || len != mi.length - PREFIX {
            problems.push(fs.problem(
                mi.offset,
                None,
                bad(format!(
                    "metadata index {:?} points at another record",
                    mi.name
                )),
            ));
            continue;
        }
        match parse_record(op::METADATA, &buf[PREFIX as usize..]) {
            Ok(Record::Metadata(m)) => metadata.push((m.name, m.metadata)),
            Ok(_) => {}
            Err(e) => problems.push(fs.bad_record(mi.offset, op::METADATA, e.to_string())),
        }
    }
    let counts = stats
        .channel_message_counts
        .iter()
        .map(|(&id, &count)| (id, ChannelCount { count }))
        .collect();
    Ok(Some(FilePlan {
        plans,
        problems,
        metadata,
        counts,
        time_range: (stats.message_count > 0)
            .then_some((stats.message_start_time, stats.message_end_time)),
    }))
}

/// Plans a file without a usable summary by walking its records once. Chunks are decompressed
/// (channel definitions live inside them) and checked; damaged ones are reported here and left
/// out of the plan. A file without a footer (`has_footer` false) whose data section ends whole
/// was cut, or left unfinished, in its summary: that is reported too, though no message is lost.
fn scan_file(
    fs: &mut FileState,
    max_chunk: u64,
    has_footer: bool,
    stats: &mut ReadStats,
) -> Result<FilePlan, Error> {
    let mut fp = FilePlan {
        plans: Vec::new(),
        problems: Vec::new(),
        metadata: Vec::new(),
        counts: HashMap::new(),
        time_range: None,
    };
    let mut last_time: Option<u64> = None;
    let mut loose: Option<Plan> = None;
    let mut pos = 8u64;
    let size = fs.size;
    fn note_time(fp: &mut FilePlan, last: &mut Option<u64>, t: u64) {
        fp.time_range = Some(match fp.time_range {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        *last = Some(last.map_or(t, |l| l.max(t)));
    }
    fn flush(fp: &mut FilePlan, loose: &mut Option<Plan>) {
        if let Some(p) = loose.take() {
            fp.plans.push(p);
        }
    }
    // What a cut tail may have lost was logged after the last whole message (rosbag2 and our
    // recorder write in log-time order, and a trial's ENDED is its last message): the stretch
    // starts just after it, so a trial that ended there is whole.
    let after_last = |last: Option<u64>| last.map(|t| (t.saturating_add(1), u64::MAX));
    loop {
        let left = size - pos;
        if left == 0 {
            fp.problems
                .push(fs.problem(pos, after_last(last_time), ProblemKind::NoFooter));
            break;
        }
        if left < PREFIX {
            let mut opcode = [0u8; 1];
            fs.read_at(pos, &mut opcode)?;
            if opcode[0] == op::DATA_END {
                // Cut inside the DataEnd record: the data section is whole.
                fp.problems
                    .push(fs.problem(pos, None, ProblemKind::SummaryCut));
                break;
            }
            fp.problems.push(fs.problem(
                pos,
                after_last(last_time),
                ProblemKind::Truncated {
                    needed: PREFIX,
                    available: left,
                },
            ));
            break;
        }
        let mut prefix = [0u8; PREFIX as usize];
        fs.read_at(pos, &mut prefix)?;
        let (opcode, len) = split_prefix(&prefix);
        let available = left - PREFIX;
        if len > available && opcode == op::DATA_END {
            // Cut inside the DataEnd record: the data section is whole.
            fp.problems
                .push(fs.problem(pos, None, ProblemKind::SummaryCut));
            break;
        }
        if len > available {
            let mut range = after_last(last_time);
            if opcode == op::CHUNK && available >= 16 {
                let mut head = [0u8; 16];
                fs.read_at(pos + PREFIX, &mut head)?;
                // Every message lost is in this chunk, and its header gives their earliest log
                // time: what came before it is whole (a trial that ended there is not cut).
                if let Some((a, _)) = chunk_time_range(&head) {
                    range = Some((a, u64::MAX));
                }
            }
            fp.problems.push(fs.problem(
                pos,
                range,
                ProblemKind::Truncated {
                    needed: len,
                    available,
                },
            ));
            break;
        }
        let next = pos + PREFIX + len;
        match opcode {
            op::CHUNK => {
                flush(&mut fp, &mut loose);
                if len > max_chunk.saturating_add(1024) {
                    fp.problems.push(fs.problem(
                        pos,
                        None,
                        ProblemKind::ChunkTooLarge {
                            size: len,
                            limit: max_chunk,
                        },
                    ));
                } else {
                    let body = fs.read_vec(pos + PREFIX, len)?;
                    stats.chunks_scanned += 1;
                    let mut channels = BTreeSet::new();
                    let mut schema_recs = Vec::new();
                    let mut channel_recs = Vec::new();
                    let mut times = Vec::new();
                    let res = decode_chunk(&body, max_chunk, |opcode, _, data| {
                        match opcode {
                            op::MESSAGE => {
                                let (h, _) = parse_message(data)?;
                                channels.insert(h.channel_id);
                                times.push((h.channel_id, h.log_time));
                            }
                            op::SCHEMA | op::CHANNEL => match parse_record(opcode, data) {
                                Ok(Record::Schema { header, data }) => {
                                    schema_recs.push((header, data.into_owned()))
                                }
                                Ok(Record::Channel(c)) => channel_recs.push(c),
                                Ok(_) => {}
                                Err(e) => {
                                    return Err(ProblemKind::BadChunk {
                                        detail: format!("record of opcode {opcode:#04x}: {e}"),
                                    });
                                }
                            },
                            _ => {}
                        }
                        Ok(())
                    });
                    let range = chunk_time_range(&body);
                    match res {
                        Ok(()) => {
                            for (h, data) in schema_recs {
                                fs.add_schema(h.id, h.name, h.encoding, &data);
                            }
                            for c in channel_recs {
                                fs.add_channel(c);
                            }
                            let (mut lo, mut hi) = (u64::MAX, 0);
                            for (ch, t) in times {
                                fp.counts.entry(ch).or_default().count += 1;
                                note_time(&mut fp, &mut last_time, t);
                                lo = lo.min(t);
                                hi = hi.max(t);
                            }
                            if lo <= hi {
                                fp.plans.push(Plan {
                                    file: fs.index,
                                    offset: pos,
                                    len: PREFIX + len,
                                    kind: PlanKind::Chunk,
                                    start: lo,
                                    end: hi,
                                    channels: Some(channels),
                                });
                            }
                        }
                        Err(kind) => fp.problems.push(fs.problem(pos, range, kind)),
                    }
                }
            }
            op::SCHEMA | op::CHANNEL | op::METADATA => {
                if len > MAX_RECORD_BYTES {
                    let detail = format!("{len} bytes: larger than {MAX_RECORD_BYTES}");
                    fp.problems.push(fs.bad_record(pos, opcode, detail));
                } else {
                    let body = fs.read_vec(pos + PREFIX, len)?;
                    match parse_record(opcode, &body) {
                        Ok(Record::Schema { header, data }) => {
                            fs.add_schema(header.id, header.name, header.encoding, &data)
                        }
                        Ok(Record::Channel(c)) => fs.add_channel(c),
                        Ok(Record::Metadata(m)) => fp.metadata.push((m.name, m.metadata)),
                        Ok(_) => {}
                        Err(e) => fp.problems.push(fs.bad_record(pos, opcode, e.to_string())),
                    }
                }
            }
            op::MESSAGE if len > max_chunk => {
                flush(&mut fp, &mut loose);
                let detail = format!("message of {len} bytes: larger than {max_chunk}");
                fp.problems.push(fs.bad_record(pos, opcode, detail));
            }
            op::MESSAGE => {
                let n = usize::try_from(len.min(MESSAGE_HEADER as u64)).unwrap_or(0);
                let mut head = [0u8; MESSAGE_HEADER];
                fs.read_at(pos + PREFIX, &mut head[..n])?;
                match parse_message(&head[..n]) {
                    Ok((h, _)) => {
                        fp.counts.entry(h.channel_id).or_default().count += 1;
                        note_time(&mut fp, &mut last_time, h.log_time);
                        let extend = loose
                            .as_ref()
                            .is_some_and(|p| next - p.offset <= LOOSE_RUN_BYTES);
                        if !extend {
                            flush(&mut fp, &mut loose);
                        }
                        let p = loose.get_or_insert_with(|| Plan {
                            file: fs.index,
                            offset: pos,
                            len: 0,
                            kind: PlanKind::Loose,
                            start: h.log_time,
                            end: h.log_time,
                            channels: Some(BTreeSet::new()),
                        });
                        p.len = next - p.offset;
                        p.start = p.start.min(h.log_time);
                        p.end = p.end.max(h.log_time);
                        if let Some(c) = p.channels.as_mut() {
                            c.insert(h.channel_id);
                        }
                    }
                    Err(kind) => fp.problems.push(fs.problem(pos, None, kind)),
                }
            }
            // The data section ends here; whatever follows is a summary we could not use.
            op::DATA_END | op::FOOTER => {
                if !has_footer {
                    fp.problems
                        .push(fs.problem(pos, None, ProblemKind::SummaryCut));
                }
                break;
            }
            _ => {}
        }
        pos = next;
    }
    flush(&mut fp, &mut loose);
    Ok(fp)
}

#[cfg(test)]
pub(crate) fn decode_chunk_for_test(body: &[u8], max: u64) -> Result<usize, ProblemKind> {
    let mut n = 0;
    decode_chunk(body, max, |_, _, _| {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}

//! One recording: its identity (session, size, sha256) and its decoded events.
//!
//! [`Messages`] is the one reader of the three topics, one message at a time: [`read`] collects
//! a recording's events for ingest, and `conform` checks them as they stream.
//!
//! Reading asks the reader for the three topics only: other topics are never decoded, and a
//! chunk whose message indexes show none of them is not even decompressed. Decoding is planned
//! once per channel from its schema (a schema with extra fields decodes, with one warning per
//! topic; a missing or retyped field is an error naming topic, type and field). Repeats of a
//! message (same topic, same payload bytes) are dropped before decoding.
//!
//! Damage the reader reports becomes a stretch of log time ([`Damage`]): a damaged chunk's
//! message times; for a tail cut inside a chunk, from that chunk's first log time (its header
//! says it) on; for another truncated or unfinished tail, from just after the last whole message
//! (a trial that ended there is whole; a cut summary loses nothing and is a warning); when the
//! reader does not know the times, the whole recording. A message of a wanted topic that does not
//! decode is damage at its log time. A summary the reader could not use (it scanned the file
//! instead) is only a warning.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use schemas::bag::{self, BagReader, ProblemKind, ReadOptions};
use schemas::msgs::{ControllerEvent, RosMessage, TactileProbe, TrialEvent, TypedDecoder};
use schemas::ros2msg::SchemaError;
use sha2::{Digest, Sha256};

use crate::error::Error;
use crate::events::{
    ContactItem, ControllerKind, ControllerMsg, Damage, Event, EventBody, ObjectMsg, ProbeMsg,
    TrialKind, TrialMsg,
};
use crate::options::IngestOptions;

/// Who a recording is: docs/design.md §4's identity.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// The path as given.
    pub path: PathBuf,
    /// File stem of a bare .mcap, or the bag directory's name.
    pub session: String,
    /// Bytes (a directory: the sum of its files).
    pub size: u64,
    /// Lowercase hex sha256; a directory: of its files' digests, each followed by "\n", in
    /// relative_file_paths order.
    pub sha256: String,
    /// The sha256 of each .mcap file (a bare .mcap: its own): the same file has the same digest
    /// alone and inside a bag directory.
    pub files: Vec<String>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The MCAP magic a recording file starts with.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// (size, sha256) of one recording file. What is not a regular file, or does not start with the
/// MCAP magic, is refused before any hashing (a device or FIFO would never end).
fn hash_file(path: &Path) -> Result<(u64, String), Error> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::NotARecording {
            path: path.to_owned(),
            what: "not a regular file (a device, FIFO or socket is never a recording)".into(),
        });
    }
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut size = 0u64;
    loop {
        let n = file.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        if size < MCAP_MAGIC.len() as u64 {
            let have = &buf[..n.min(MCAP_MAGIC.len() - size as usize)];
            let want = &MCAP_MAGIC[size as usize..size as usize + have.len()];
            if have != want {
                return Err(Error::Read {
                    source: schemas::error::Error::BadMagic {
                        path: path.to_owned(),
                        offset: 0,
                        got: buf[..n.min(8)].to_vec(),
                    },
                });
            }
        }
        hasher.update(&buf[..n]);
        size += n as u64;
    }
    Ok((size, hex(&hasher.finalize())))
}

/// The session name of a recording path.
pub fn session_name(path: &Path) -> String {
    let named = |p: &Path, dir: bool| {
        if dir {
            p.file_name().map(|s| s.to_string_lossy().into_owned())
        } else {
            p.file_stem().map(|s| s.to_string_lossy().into_owned())
        }
    };
    let dir = path.is_dir();
    named(path, dir)
        .or_else(|| path.canonicalize().ok().and_then(|p| named(&p, dir)))
        .unwrap_or_default()
}

/// Hashes a recording (a file, or a rosbag2 directory's files in relative_file_paths order).
pub fn identify(path: &Path) -> Result<Identity, Error> {
    let files = bag::recording_files(path)?;
    let (size, sha256, digests) = if files.metadata.is_some() {
        let mut hasher = Sha256::new();
        let mut size = 0;
        let mut digests = Vec::with_capacity(files.files.len());
        for file in &files.files {
            let (n, digest) = hash_file(file)?;
            size += n;
            hasher.update(digest.as_bytes());
            hasher.update(b"\n");
            digests.push(digest);
        }
        (size, hex(&hasher.finalize()), digests)
    } else {
        let (size, digest) = hash_file(path)?;
        (size, digest.clone(), vec![digest])
    };
    Ok(Identity {
        path: path.to_owned(),
        session: session_name(path),
        size,
        sha256,
        files: digests,
    })
}

/// A recording's events and what the reader had to say.
#[derive(Debug, Default)]
pub struct Recording {
    /// Decoded, de-duplicated events in the reader's order (log time).
    pub events: Vec<Event>,
    /// Damage, as stretches of log time.
    pub damage: Vec<Damage>,
    /// Warnings (damage included), in order.
    pub warnings: Vec<String>,
    /// The `graspbag` Metadata record as a JSON object (each key's JSON text parsed).
    pub metadata: Option<serde_json::Value>,
    /// Bytes of payload on the three topics (before de-duplication).
    pub payload_bytes: u64,
}

/// One of the three topics of the recording protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Topic {
    /// TactileProbe.
    Probe,
    /// ControllerEvent.
    Controller,
    /// TrialEvent.
    Trial,
}

enum Decoder {
    Probe(TypedDecoder<TactileProbe>),
    Controller(TypedDecoder<ControllerEvent>),
    Trial(TypedDecoder<TrialEvent>),
}

fn schema_error(path: &Path, topic: &str, type_name: &str, e: SchemaError) -> Error {
    let (field, problem) = match &e {
        SchemaError::MissingField {
            type_name: t,
            field,
            expected,
        } => (
            format!("{t}.{field}"),
            format!("missing (ingest needs {expected})"),
        ),
        SchemaError::FieldType {
            type_name: t,
            field,
            expected,
            got,
        } => (
            format!("{t}.{field}"),
            format!("expected {expected}, got {got}"),
        ),
        other => (String::new(), other.to_string()),
    };
    Error::Schema {
        path: path.to_owned(),
        topic: topic.to_owned(),
        type_name: type_name.to_owned(),
        field,
        problem,
    }
}

fn plan(path: &Path, topic: Topic, channel: &bag::ChannelInfo) -> Result<Decoder, Error> {
    let fail = |problem: String| Error::Schema {
        path: path.to_owned(),
        topic: channel.topic.clone(),
        type_name: channel.type_name.clone(),
        field: String::new(),
        problem,
    };
    if channel.message_encoding != bag::MESSAGE_ENCODING {
        return Err(fail(format!(
            "message encoding {:?}, expected {:?}",
            channel.message_encoding,
            bag::MESSAGE_ENCODING
        )));
    }
    if channel.schema_encoding != bag::SCHEMA_ENCODING {
        return Err(fail(format!(
            "schema encoding {:?}, expected {:?}",
            channel.schema_encoding,
            bag::SCHEMA_ENCODING
        )));
    }
    let t = &channel.type_name;
    let expected = match topic {
        Topic::Probe => TactileProbe::TYPE_NAME,
        Topic::Controller => ControllerEvent::TYPE_NAME,
        Topic::Trial => TrialEvent::TYPE_NAME,
    };
    let known = match topic {
        Topic::Probe => TactileProbe::is_type_name(t),
        Topic::Controller => ControllerEvent::is_type_name(t),
        Topic::Trial => TrialEvent::is_type_name(t),
    };
    if !known {
        return Err(fail(format!("type {t:?}, expected {expected:?}")));
    }
    let text = &channel.schema_text;
    let err = |e| schema_error(path, &channel.topic, t, e);
    Ok(match topic {
        Topic::Probe => Decoder::Probe(TypedDecoder::for_named_schema(t, text).map_err(err)?),
        Topic::Controller => {
            Decoder::Controller(TypedDecoder::for_named_schema(t, text).map_err(err)?)
        }
        Topic::Trial => Decoder::Trial(TypedDecoder::for_named_schema(t, text).map_err(err)?),
    })
}

impl Decoder {
    fn extra_fields(&self) -> &[String] {
        match self {
            Decoder::Probe(d) => d.extra_fields(),
            Decoder::Controller(d) => d.extra_fields(),
            Decoder::Trial(d) => d.extra_fields(),
        }
    }

    fn decode(&self, payload: &[u8]) -> Result<EventBody, schemas::cdr::DecodeError> {
        Ok(match self {
            Decoder::Probe(d) => EventBody::Probe(probe_msg(d.decode(payload)?)),
            Decoder::Controller(d) => EventBody::Controller(controller_msg(d.decode(payload)?)),
            Decoder::Trial(d) => EventBody::Trial(trial_msg(d.decode(payload)?)),
        })
    }
}

fn probe_msg(m: TactileProbe) -> ProbeMsg {
    ProbeMsg {
        trial_id: m.trial_id,
        probe_index: m.probe_index,
        stamp_ns: m.header.stamp.as_nanos(),
        contacts: m
            .contacts
            .into_iter()
            .map(|c| ContactItem {
                finger: c.finger,
                in_contact: c.in_contact,
                position: c.position.to_array(),
                normal: c.normal.to_array(),
                normal_force: c.normal_force,
            })
            .collect(),
    }
}

fn controller_msg(m: ControllerEvent) -> ControllerMsg {
    ControllerMsg {
        trial_id: m.trial_id,
        probe_index: m.probe_index,
        kind: match m.event {
            ControllerEvent::ACTIVATED => Ok(ControllerKind::Activated),
            ControllerEvent::CONVERGED => Ok(ControllerKind::Converged),
            other => Err(other),
        },
        contact_set: m.contact_set,
    }
}

fn trial_msg(m: TrialEvent) -> TrialMsg {
    let p = m.object.pose;
    TrialMsg {
        trial_id: m.trial_id,
        kind: match m.event {
            TrialEvent::STARTED => Ok(TrialKind::Started),
            TrialEvent::ENDED => Ok(TrialKind::Ended),
            other => Err(other),
        },
        object: ObjectMsg {
            label: m.object.label,
            dimensions: m.object.dimensions,
            pose: [
                p.position.x,
                p.position.y,
                p.position.z,
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ],
            mesh_uri: m.object.mesh_uri,
        },
        mu0: m.mu0,
        score: m.score,
        end_reason: m.end_reason,
    }
}

/// The `graspbag` metadata record as a JSON object: each value parsed as JSON, or kept as a
/// string when it is not JSON.
pub(crate) fn metadata_json(record: &BTreeMap<String, String>) -> serde_json::Value {
    serde_json::Value::Object(
        record
            .iter()
            .map(|(k, v)| {
                let value = serde_json::from_str(v)
                    .unwrap_or_else(|_| serde_json::Value::String(v.clone()));
                (k.clone(), value)
            })
            .collect(),
    )
}

/// A payload's identity for dropping repeats: the 128-bit xxh3 of its bytes, seeded by its
/// topic (equal payloads on two topics are not repeats). Two different payloads share it with
/// probability about 2⁻¹²⁸ a pair, below 1e-20 for a billion messages, so only these 16 bytes
/// are kept per message, never the payloads themselves (docs/decisions.md §4).
pub(crate) fn payload_hash(topic: Topic, data: &[u8]) -> u128 {
    twox_hash::XxHash3_128::oneshot_with_seed(topic as u64, data)
}

/// Passes the low 64 bits of a [`payload_hash`] through as the bucket hash.
#[derive(Default)]
struct PassThrough(u64);

impl std::hash::Hasher for PassThrough {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8) | u64::from(b);
        }
    }
    fn write_u128(&mut self, n: u128) {
        self.0 = n as u64;
    }
}

/// The payloads seen so far on the three topics, by [`payload_hash`], for dropping exact
/// repeats (§4).
#[derive(Default)]
pub(crate) struct Seen(HashSet<u128, std::hash::BuildHasherDefault<PassThrough>>);

impl Seen {
    pub(crate) fn contains(&self, hash: u128) -> bool {
        self.0.contains(&hash)
    }

    /// Whether `hash` is new (and now seen).
    pub(crate) fn insert(&mut self, hash: u128) -> bool {
        self.0.insert(hash)
    }

    /// Forgets `hash` (its trial is written: a repeat of it is then a late event).
    pub(crate) fn remove(&mut self, hash: u128) {
        self.0.remove(&hash);
    }
}

/// One item of a recording's protocol topics, in the reader's order (log time).
pub(crate) enum Item {
    /// A message of one of the three topics, not yet decoded.
    Message(RawMessage),
    /// Damage, as a stretch of log time.
    Damage(Damage),
    /// A warning that is not damage (a summary the reader could not use, extra schema fields).
    Warning(String),
}

/// A message of one of the three topics as read: its payload and how to decode it.
pub(crate) struct RawMessage {
    /// Which of the three topics.
    pub topic: Topic,
    /// MCAP log time (ns).
    pub log_time: u64,
    /// The CDR payload.
    pub data: Vec<u8>,
    decoder: Arc<Decoder>,
    channel: Arc<bag::ChannelInfo>,
    file: Arc<Path>,
    offset: u64,
}

impl RawMessage {
    /// How its channel's messages decode.
    pub fn decoding(&self) -> Decoding {
        Decoding {
            decoder: self.decoder.clone(),
            channel: self.channel.clone(),
        }
    }

    /// The message decoded, or the damage (at its log time) that it does not decode, naming
    /// where it is within the recording `path`.
    pub fn decode(&self, path: &Path) -> Result<EventBody, Damage> {
        self.decoder.decode(&self.data).map_err(|e| Damage {
            start: self.log_time,
            end: self.log_time,
            what: format!(
                "{}at byte {}: topic {} (type {}): message at log time {} does not decode: {e}",
                file_within(path, &self.file),
                self.offset,
                self.channel.topic,
                self.channel.type_name,
                self.log_time,
            ),
        })
    }
}

/// How the messages of one channel decode: to decode a copy of a payload later (`whole.rs`).
#[derive(Clone)]
pub(crate) struct Decoding {
    decoder: Arc<Decoder>,
    channel: Arc<bag::ChannelInfo>,
}

impl Decoding {
    /// Whether messages of `other`'s channel decode as this one's do: the same channel, or the
    /// same type, schema and encodings (a split bag's files each have their own channels).
    pub fn same_as(&self, other: &Decoding) -> bool {
        let (a, b) = (&self.channel, &other.channel);
        Arc::ptr_eq(a, b)
            || (a.type_name == b.type_name
                && a.schema_text == b.schema_text
                && a.schema_encoding == b.schema_encoding
                && a.message_encoding == b.message_encoding)
    }

    /// The payload decoded; `None` where it does not decode.
    pub fn decode(&self, payload: &[u8]) -> Option<EventBody> {
        self.decoder.decode(payload).ok()
    }
}

/// The three topics of a recording, read one message at a time (the one reader of ingest and
/// conform): the topics checked, decoders planned once per channel, damage turned into
/// stretches of log time (module docs).
pub(crate) struct Messages {
    path: PathBuf,
    reader: BagReader,
    wanted: [(String, Topic); 3],
    decoders: HashMap<(usize, u16), Arc<Decoder>>,
    warned_extra: HashSet<String>,
    last_time: Option<u64>,
    /// A message held back while the warning its channel raised is handed out first.
    pending: Option<RawMessage>,
}

/// The three topics of `options`, in the order errors name them.
pub(crate) fn wanted(options: &IngestOptions) -> [(String, Topic); 3] {
    [
        (options.topics.probe.clone(), Topic::Probe),
        (options.topics.controller.clone(), Topic::Controller),
        (options.topics.trial.clone(), Topic::Trial),
    ]
}

/// The error of the recording `path` of which no message of the `wanted` topics decoded, with
/// the first warning reading it gave.
pub(crate) fn nothing_decoded(
    path: &Path,
    wanted: &[(String, Topic)],
    first_problem: Option<&String>,
) -> Error {
    Error::NothingDecoded {
        path: path.to_owned(),
        topics: wanted.iter().map(|(t, _)| t.clone()).collect(),
        first_problem: first_problem.cloned(),
    }
}

/// One item of a recording's protocol topics hashed and decoded, in the reader's order
/// ([`Messages::into_decoded`]).
pub(crate) enum Decoded {
    /// A message of one of the three topics.
    Message {
        /// [`payload_hash`] of its payload.
        hash: u128,
        /// MCAP log time (ns).
        log_time: u64,
        /// What it said, or the damage that it does not decode ([`RawMessage::decode`]).
        body: Result<EventBody, Damage>,
    },
    /// Damage, as a stretch of log time.
    Damage(Damage),
    /// A warning that is not damage.
    Warning(String),
}

impl crate::ahead::Weigh for Result<Decoded, Error> {
    fn weight(&self) -> usize {
        let held = match self {
            Ok(Decoded::Message { body: Ok(body), .. }) => match body {
                EventBody::Probe(p) => p.contacts.len() * std::mem::size_of::<ContactItem>(),
                EventBody::Controller(c) => c.contact_set.len(),
                EventBody::Trial(t) => {
                    8 * t.object.dimensions.len()
                        + t.object.label.len()
                        + t.object.mesh_uri.len()
                        + t.end_reason.len()
                }
            },
            Ok(Decoded::Message { body: Err(d), .. } | Decoded::Damage(d)) => d.what.len(),
            Ok(Decoded::Warning(w)) => w.len(),
            Err(_) => 0,
        };
        std::mem::size_of::<Self>() + held
    }
}

impl Messages {
    /// Opens the recording and checks its topics.
    pub fn open(path: &Path, options: &IngestOptions) -> Result<Messages, Error> {
        let wanted = wanted(options);
        let reader = BagReader::open(
            path,
            ReadOptions::default().with_topics(wanted.iter().map(|(t, _)| t.clone())),
        )
        .map_err(|source| Error::Read { source })?;
        let info = reader.info();
        if !info
            .topics
            .iter()
            .any(|t| wanted.iter().any(|(w, _)| *w == t.name))
        {
            return Err(Error::NoTopics {
                path: path.to_owned(),
                probe: options.topics.probe.clone(),
                controller: options.topics.controller.clone(),
                trial: options.topics.trial.clone(),
                found: info
                    .topics
                    .iter()
                    .map(|t| format!("{} ({})", t.name, t.type_name))
                    .collect(),
            });
        }
        // A topic named other than the protocol's default is one the user asked for: it must be
        // in the recording (a typo must not read as a recording without that topic). A topic
        // that is there with no message on it is no error.
        if let Some((topic, found)) = options.topics.first_missing(&info.topics) {
            return Err(Error::NoSuchTopic {
                path: path.to_owned(),
                topic,
                found,
            });
        }
        Ok(Messages {
            path: path.to_owned(),
            reader,
            wanted,
            decoders: HashMap::new(),
            warned_extra: HashSet::new(),
            last_time: None,
            pending: None,
        })
    }

    /// The recording's `graspbag` Metadata record, as stored (each value JSON text).
    pub fn metadata_record(&self) -> Option<&BTreeMap<String, String>> {
        self.reader.info().graspbag_metadata()
    }

    /// The error of a recording of which no message of the three topics decoded, with the
    /// first warning reading it gave ([`nothing_decoded`]).
    pub fn nothing_decoded(&self, first_problem: Option<&String>) -> Error {
        nothing_decoded(&self.path, &self.wanted, first_problem)
    }

    /// The items, each message hashed and decoded; nothing after an error. A repeat is decoded
    /// too: the caller drops it by its hash, and its decoding with it, as if never decoded.
    pub fn into_decoded(mut self) -> impl Iterator<Item = Result<Decoded, Error>> + Send {
        let mut failed = false;
        std::iter::from_fn(move || {
            if failed {
                return None;
            }
            let next = self.next_item().transpose()?;
            failed = next.is_err();
            Some(next.map(|item| match item {
                Item::Message(m) => Decoded::Message {
                    hash: payload_hash(m.topic, &m.data),
                    log_time: m.log_time,
                    body: m.decode(&self.path),
                },
                Item::Damage(d) => Decoded::Damage(d),
                Item::Warning(w) => Decoded::Warning(w),
            }))
        })
    }

    /// The next item; `None` at the end.
    pub fn next_item(&mut self) -> Result<Option<Item>, Error> {
        if let Some(m) = self.pending.take() {
            return Ok(Some(Item::Message(m)));
        }
        loop {
            let Some(item) = self.reader.next() else {
                return Ok(None);
            };
            match item.map_err(|source| Error::Read { source })? {
                bag::Event::Message(m) => {
                    let Some(&(_, topic)) = self.wanted.iter().find(|(w, _)| *w == m.topic())
                    else {
                        continue;
                    };
                    self.last_time = Some(self.last_time.map_or(m.log_time, |t| t.max(m.log_time)));
                    let key = (m.channel.file_index, m.channel.channel_id);
                    let mut warning = None;
                    let decoder = match self.decoders.get(&key) {
                        Some(d) => d.clone(),
                        None => {
                            let d = Arc::new(plan(&self.path, topic, &m.channel)?);
                            if !d.extra_fields().is_empty()
                                && self.warned_extra.insert(m.topic().to_owned())
                            {
                                warning = Some(format!(
                                    "topic {} (type {}): the schema has fields ingest does not use, ignored: {}",
                                    m.topic(),
                                    m.type_name(),
                                    d.extra_fields().join(", ")
                                ));
                            }
                            self.decoders.insert(key, d.clone());
                            d
                        }
                    };
                    let bag::BagMessage {
                        channel,
                        log_time,
                        data,
                        file,
                        offset,
                        ..
                    } = m;
                    let raw = RawMessage {
                        topic,
                        log_time,
                        data,
                        decoder,
                        channel,
                        file,
                        offset,
                    };
                    // The warning goes first: the message comes back at the next call.
                    if let Some(w) = warning {
                        self.pending = Some(raw);
                        return Ok(Some(Item::Warning(w)));
                    }
                    return Ok(Some(Item::Message(raw)));
                }
                bag::Event::Problem(p) => {
                    let what = p.within(&self.path).to_string();
                    let range = match p.kind {
                        ProblemKind::BadSummary { .. } | ProblemKind::SummaryCut => {
                            return Ok(Some(Item::Warning(what)));
                        }
                        ProblemKind::Truncated { .. } | ProblemKind::NoFooter => {
                            p.time_range.unwrap_or((
                                self.last_time.map_or(0, |t| t.saturating_add(1)),
                                u64::MAX,
                            ))
                        }
                        _ => p.time_range.unwrap_or((0, u64::MAX)),
                    };
                    return Ok(Some(Item::Damage(Damage {
                        start: range.0,
                        end: range.1,
                        what,
                    })));
                }
            }
        }
    }
}

/// Reads the three topics of a recording.
pub fn read(path: &Path, options: &IngestOptions) -> Result<Recording, Error> {
    let mut messages = Messages::open(path, options)?;
    let mut rec = Recording {
        metadata: messages.metadata_record().map(metadata_json),
        ..Recording::default()
    };
    let mut seen = Seen::default();
    while let Some(item) = messages.next_item()? {
        match item {
            Item::Message(m) => {
                rec.payload_bytes += m.data.len() as u64;
                if !seen.insert(payload_hash(m.topic, &m.data)) {
                    continue;
                }
                match m.decode(path) {
                    Ok(body) => rec.events.push(Event {
                        log_time: m.log_time,
                        body,
                    }),
                    Err(d) => rec.damage.push(d),
                }
            }
            Item::Damage(d) => rec.damage.push(d),
            Item::Warning(w) => rec.warnings.push(w),
        }
    }
    for d in &rec.damage {
        rec.warnings.push(d.what.clone());
    }
    if rec.events.is_empty() {
        return Err(messages.nothing_decoded(rec.warnings.first()));
    }
    Ok(rec)
}

/// How a message that names the recording `path` already names `file` of it: not at all when
/// it is the recording (a bare .mcap), by its file name when it is one of a rosbag2
/// directory's files, else by its path ("F: " then).
fn file_within(path: &Path, file: &Path) -> String {
    if file == path {
        String::new()
    } else if file.parent() == Some(path) {
        format!(
            "{}: ",
            file.file_name().map(Path::new).unwrap_or(file).display()
        )
    } else {
        format!("{}: ", file.display())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeats_are_found_by_bytes_and_topic() {
        let mut seen = Seen::default();
        let a = [0u8, 1, 0, 0, 7, 7, 7, 7, 9];
        let b = [0u8, 1, 0, 0, 7, 7, 7, 7, 8];
        assert!(seen.insert(payload_hash(Topic::Probe, &a)));
        assert!(!seen.insert(payload_hash(Topic::Probe, &a)));
        assert!(seen.contains(payload_hash(Topic::Probe, &a)));
        // One byte apart, or the same bytes on another topic: not repeats.
        assert!(!seen.contains(payload_hash(Topic::Probe, &b)));
        assert!(!seen.contains(payload_hash(Topic::Trial, &a)));
        assert!(seen.insert(payload_hash(Topic::Trial, &a)));
    }
}

//! The seed recordings of `mcap_mutated`, and the edit operations that the fuzzer's bytes spell.
//!
//! The seeds are one small valid recording (three trials of docs/design.md §2a on the §2 topics, an
//! unknown topic, the `graspbag` Metadata record), written by [`Recorder`] in several layouts:
//! zstd, lz4 and uncompressed chunks of ~1 kB, and uncompressed chunks with every CRC set to 0
//! (MCAP's "not computed"), so that an edit inside a chunk reaches the record parser instead of
//! failing the CRC; one of those is also cut before its summary, as a recording still being
//! written is. Edits address records as well as bytes: [`records`] walks the file (and the
//! records inside uncompressed chunks), so an edit can set one record's length to 0xFFFFFFFF.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use schemas::bag::{RecordOptions, Recorder};
use schemas::msgs::{
    Contact, ControllerEvent, Header, ObjectDescription, Point, Pose, Quaternion, RosMessage,
    TactileProbe, Time, TrialEvent, Vector3,
};

/// The MCAP magic that starts and ends a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

const OP_FOOTER: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;

/// Most edit operations applied to one seed.
pub const MAX_OPS: usize = 64;
/// An edited file never grows past this.
pub const MAX_MUTATED_BYTES: usize = 1 << 20;

/// One seed recording.
#[derive(Debug, Clone)]
pub struct Seed {
    /// What it is, for reports.
    pub name: &'static str,
    /// The .mcap bytes.
    pub bytes: Vec<u8>,
}

/// The seeds, built once: index 0 is the zstd recording written as a rosbag2 directory
/// `fuzz/` (its .mcap; [`seed_metadata_yaml`] is its metadata.yaml).
pub fn seeds() -> &'static [Seed] {
    static SEEDS: OnceLock<(Vec<Seed>, String)> = OnceLock::new();
    &SEEDS.get_or_init(build_seeds).0
}

/// The metadata.yaml of seed 0's bag directory (it names `fuzz_0.mcap`).
pub fn seed_metadata_yaml() -> &'static str {
    static YAML: OnceLock<String> = OnceLock::new();
    YAML.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let bag = dir.path().join("fuzz");
        let mut rec = Recorder::create_bag(&bag, chunked()).expect("creating the seed bag");
        write_session(&mut rec);
        rec.finish().expect("finishing the seed bag");
        std::fs::read_to_string(bag.join("metadata.yaml")).expect("reading metadata.yaml")
    })
}

fn chunked() -> RecordOptions {
    RecordOptions::default().with_chunk_size(1024)
}

fn build_seeds() -> (Vec<Seed>, String) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let bag = dir.path().join("fuzz");
    let mut rec = Recorder::create_bag(&bag, chunked()).expect("creating the seed bag");
    write_session(&mut rec);
    rec.finish().expect("finishing the seed bag");
    let zstd = std::fs::read(bag.join("fuzz_0.mcap")).expect("reading the seed");
    let yaml = std::fs::read_to_string(bag.join("metadata.yaml")).expect("reading metadata.yaml");

    let bare = |name: &str, options: RecordOptions| -> Vec<u8> {
        let path = dir.path().join(name);
        let mut rec = Recorder::create_mcap(&path, options).expect("creating a seed");
        write_session(&mut rec);
        rec.finish().expect("finishing a seed");
        std::fs::read(&path).expect("reading a seed")
    };
    let lz4 = bare(
        "lz4.mcap",
        chunked().with_compression(Some(mcap::Compression::Lz4)),
    );
    let plain = bare("plain.mcap", chunked().with_compression(None));
    let no_crc = zero_crcs(&plain);
    let one_chunk = zero_crcs(&bare(
        "one_chunk.mcap",
        RecordOptions::default().with_compression(None),
    ));
    let unfinished = cut_before_data_end(&no_crc);

    let seeds = vec![
        Seed {
            name: "zstd chunks (rosbag2 directory's file)",
            bytes: zstd,
        },
        Seed {
            name: "lz4 chunks",
            bytes: lz4,
        },
        Seed {
            name: "uncompressed chunks",
            bytes: plain,
        },
        Seed {
            name: "uncompressed chunks, CRCs 0",
            bytes: no_crc,
        },
        Seed {
            name: "one uncompressed chunk, CRCs 0",
            bytes: one_chunk,
        },
        Seed {
            name: "uncompressed chunks, CRCs 0, no summary (unfinished)",
            bytes: unfinished,
        },
    ];
    (seeds, yaml)
}

const START_NS: u64 = 1_700_000_000_000_000_000;

fn header(ns: u64) -> Header {
    Header {
        stamp: Time::from_nanos(i64::try_from(ns).expect("a 2023 time fits")),
        frame_id: "hand".to_string(),
    }
}

fn contact(finger: u8, x: f64, y: f64, nx: f64, ny: f64) -> Contact {
    Contact {
        finger,
        in_contact: true,
        position: Point { x, y, z: 0.1 },
        normal: Vector3 {
            x: nx,
            y: ny,
            z: 0.0,
        },
        normal_force: 0.07,
    }
}

/// Three trials on the §2 topics: one that converges and terminates with a logged μ0, one that
/// switches controllers and ends at the probe limit with μ0 NaN (ingest measures it), one without
/// ENDED; a camera-like topic ingest must skip; and the `graspbag` Metadata record.
pub fn write_session(rec: &mut Recorder) {
    let probe = rec
        .add_channel(
            TactileProbe::DEFAULT_TOPIC,
            TactileProbe::TYPE_NAME,
            &TactileProbe::schema_text(),
        )
        .expect("probe channel");
    let controller = rec
        .add_channel(
            ControllerEvent::DEFAULT_TOPIC,
            ControllerEvent::TYPE_NAME,
            &ControllerEvent::schema_text(),
        )
        .expect("controller channel");
    let trial = rec
        .add_channel(
            TrialEvent::DEFAULT_TOPIC,
            TrialEvent::TYPE_NAME,
            &TrialEvent::schema_text(),
        )
        .expect("trial channel");
    let camera = rec
        .add_channel("/camera/label", "std_msgs/msg/String", "string data\n")
        .expect("camera channel");
    rec.set_metadata(
        schemas::bag::GRASPBAG_METADATA,
        BTreeMap::from([
            ("hand".to_string(), r#"{"fingers":3}"#.to_string()),
            (
                "controller".to_string(),
                r#"{"delta":0.01,"ell":0.05}"#.to_string(),
            ),
            ("noise".to_string(), r#"{"normal_deg":4.0}"#.to_string()),
            ("simulator".to_string(), r#"{"seed":0}"#.to_string()),
        ]),
    )
    .expect("metadata record");

    // Each message is stamped (header and log time) 1 ms after the one before.
    let mut t = START_NS;
    let mut put = |rec: &mut Recorder, ch, make: &dyn Fn(u64) -> Vec<u8>| {
        t += 1_000_000;
        rec.write(ch, t, t, &make(t))
            .expect("writing a seed message");
    };
    let object = ObjectDescription {
        label: "cylinder".to_string(),
        dimensions: vec![0.03, 0.1],
        pose: Pose {
            position: Point {
                x: 0.0,
                y: 0.0,
                z: 0.1,
            },
            orientation: Quaternion::default(),
        },
        mesh_uri: String::new(),
    };
    let trial_event = |trial_id, event, mu0: f64, end_reason: &str, ns| TrialEvent {
        header: header(ns),
        trial_id,
        event,
        object: if event == TrialEvent::STARTED {
            object.clone()
        } else {
            ObjectDescription::default()
        },
        mu0,
        score: if mu0.is_nan() {
            f64::NAN
        } else {
            (1.0 - mu0).max(0.0)
        },
        end_reason: end_reason.to_string(),
    };
    let ctl = |trial_id, probe_index, event, set: &str, ns| ControllerEvent {
        header: header(ns),
        trial_id,
        probe_index,
        event,
        contact_set: set.to_string(),
    };
    let probe_msg = |trial_id, probe_index: u32, ns| {
        let d = 0.002 * f64::from(probe_index);
        TactileProbe {
            header: header(ns),
            trial_id,
            probe_index,
            contacts: vec![
                contact(Contact::FINGER_T, 0.03 - d, 0.0, 1.0, 0.0),
                contact(Contact::FINGER_1, -0.03, 0.01, -1.0, 0.1),
                contact(Contact::FINGER_2, -0.03, -0.01 + d, -1.0, -0.1),
            ],
        }
    };

    // Trial 0: T12 converges at probe 2, terminated, μ0 logged.
    put(rec, trial, &|t| {
        trial_event(0, TrialEvent::STARTED, f64::NAN, "", t).to_cdr()
    });
    put(rec, controller, &|t| {
        ctl(0, 0, ControllerEvent::ACTIVATED, "T12", t).to_cdr()
    });
    for k in 0..3 {
        put(rec, probe, &|t| probe_msg(0, k, t).to_cdr());
        put(rec, camera, &|_| camera_payload(k));
    }
    put(rec, controller, &|t| {
        ctl(0, 2, ControllerEvent::CONVERGED, "T12", t).to_cdr()
    });
    put(rec, trial, &|t| {
        trial_event(0, TrialEvent::ENDED, 0.0, "terminated", t).to_cdr()
    });

    // Trial 1: T1 for two probes, then 12; probe limit; μ0 NaN (measured by ingest); big-endian
    // payloads, as a big-endian robot would write them.
    let be = schemas::cdr::Endianness::Big;
    put(rec, trial, &|t| {
        trial_event(1, TrialEvent::STARTED, f64::NAN, "", t).to_cdr_with(be)
    });
    put(rec, controller, &|t| {
        ctl(1, 0, ControllerEvent::ACTIVATED, "T1", t).to_cdr_with(be)
    });
    for k in 0..4 {
        if k == 2 {
            put(rec, controller, &|t| {
                ctl(1, 2, ControllerEvent::ACTIVATED, "12", t).to_cdr_with(be)
            });
        }
        put(rec, probe, &|t| probe_msg(1, k, t).to_cdr_with(be));
    }
    put(rec, trial, &|t| {
        trial_event(1, TrialEvent::ENDED, f64::NAN, "probe_limit", t).to_cdr_with(be)
    });

    // Trial 2: started, two probes, never ended.
    put(rec, trial, &|t| {
        trial_event(2, TrialEvent::STARTED, f64::NAN, "", t).to_cdr()
    });
    put(rec, controller, &|t| {
        ctl(2, 0, ControllerEvent::ACTIVATED, "T2", t).to_cdr()
    });
    for k in 0..2 {
        put(rec, probe, &|t| probe_msg(2, k, t).to_cdr());
    }
}

fn camera_payload(k: u32) -> Vec<u8> {
    let text = format!("frame {k}\0");
    let mut out = vec![0, 1, 0, 0];
    out.extend_from_slice(&u32::try_from(text.len()).expect("short").to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out
}

/// One record of an MCAP file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Offset of its opcode.
    pub start: usize,
    /// Its opcode.
    pub opcode: u8,
    /// Offset of its body (after the opcode and the u64 length).
    pub body: usize,
    /// Its body length as written (the file may hold fewer bytes).
    pub len: u64,
}

impl Span {
    /// The end of the body, clamped to the file.
    fn end(&self, file_len: usize) -> usize {
        usize::try_from(self.len)
            .ok()
            .and_then(|l| self.body.checked_add(l))
            .map_or(file_len, |e| e.min(file_len))
    }
}

fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    let b = bytes.get(at..at.checked_add(8)?)?;
    Some(u64::from_le_bytes(b.try_into().ok()?))
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(b.try_into().ok()?))
}

/// The records of an MCAP file in file order, each uncompressed chunk followed by the records
/// inside it; stops at the first record whose length runs past the end (which is included).
pub fn records(bytes: &[u8]) -> Vec<Span> {
    let mut out = Vec::new();
    if !bytes.starts_with(MAGIC) {
        return out;
    }
    walk(bytes, MAGIC.len(), bytes.len(), &mut out, true);
    out
}

fn walk(bytes: &[u8], mut pos: usize, end: usize, out: &mut Vec<Span>, top: bool) {
    while pos.checked_add(9).is_some_and(|p| p <= end) {
        let opcode = bytes[pos];
        let Some(len) = u64_at(bytes, pos + 1) else {
            return;
        };
        let span = Span {
            start: pos,
            opcode,
            body: pos + 9,
            len,
        };
        out.push(span);
        let Some(next) = usize::try_from(len)
            .ok()
            .and_then(|l| span.body.checked_add(l))
            .filter(|&n| n <= end)
        else {
            return;
        };
        if top && opcode == OP_CHUNK {
            walk_chunk(bytes, span.body, next, out);
        }
        pos = next;
    }
}

fn walk_chunk(bytes: &[u8], body: usize, end: usize, out: &mut Vec<Span>) {
    // start u64, end u64, uncompressed size u64, crc u32, compression string, records u64.
    let Some(name_len) = u32_at(bytes, body + 28).and_then(|l| usize::try_from(l).ok()) else {
        return;
    };
    if name_len != 0 {
        return;
    }
    let records_at = body + 32;
    let Some(records_len) = u64_at(bytes, records_at).and_then(|l| usize::try_from(l).ok()) else {
        return;
    };
    let start = records_at + 8;
    let stop = start.saturating_add(records_len).min(end);
    walk(bytes, start, stop, out, false);
}

fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    if let Some(b) = at.checked_add(4).and_then(|e| bytes.get_mut(at..e)) {
        b.copy_from_slice(&v.to_le_bytes());
    }
}

fn put_u64(bytes: &mut [u8], at: usize, v: u64) {
    if let Some(b) = at.checked_add(8).and_then(|e| bytes.get_mut(at..e)) {
        b.copy_from_slice(&v.to_le_bytes());
    }
}

/// The file with every chunk CRC, the data section CRC and the summary CRC set to 0 ("not
/// computed"): an edit inside a chunk then reaches the parser.
pub fn zero_crcs(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for span in records(bytes) {
        match span.opcode {
            OP_CHUNK => put_u32(&mut out, span.body + 24, 0),
            OP_DATA_END => put_u32(&mut out, span.body, 0),
            OP_FOOTER => put_u32(&mut out, span.body + 16, 0),
            _ => {}
        }
    }
    out
}

/// The file up to its DataEnd record: all data, no summary, no footer, no end magic.
pub fn cut_before_data_end(bytes: &[u8]) -> Vec<u8> {
    let spans = records(bytes);
    let cut = spans
        .iter()
        .find(|s| s.opcode == OP_DATA_END)
        .map_or(bytes.len(), |s| s.start);
    bytes[..cut].to_vec()
}

/// A length or count worth trying, for an edit's byte `c` and a record body length `len`.
pub fn special(c: u8, len: u64) -> u64 {
    match c % 20 {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 3,
        4 => 4,
        5 => 7,
        6 => 8,
        7 => 0x7F,
        8 => 0xFF,
        9 => 0xFFFF,
        10 => 0x7FFF_FFFF,
        11 => 0x8000_0000,
        12 => 0xFFFF_FFFF,
        13 => 0x1_0000_0000,
        14 => i64::MAX as u64,
        15 => u64::MAX,
        16 => len.wrapping_sub(1),
        17 => len.wrapping_add(1),
        18 => len.wrapping_mul(2),
        _ => u64::from(c / 20),
    }
}

/// Applies edit operations to `seed`: `ops` is read four bytes at a time, `[kind, a, b, c]`
/// (at most [`MAX_OPS`]); `p` = `a | b << 8` scaled to the file's length is a byte position,
/// `a` picks a record (of [`records`], recomputed after every edit) and `b` an offset in its body.
///
/// | kind % 12 | edit                                                        |
/// |-----------|-------------------------------------------------------------|
/// | 0         | flip bit `c % 8` of the byte at `p`                          |
/// | 1         | set the byte at `p` to `c`                                   |
/// | 2         | truncate the file at `p`                                     |
/// | 3         | set record `a`'s length to `special(c)`                      |
/// | 4         | write `special(c)` as u32 at offset `b` of record `a`'s body |
/// | 5         | write `special(c)` as u64 at offset `b` of record `a`'s body |
/// | 6         | set record `a`'s opcode to `c`                               |
/// | 7         | delete record `a`                                            |
/// | 8         | duplicate record `a` (the copy follows it)                   |
/// | 9         | swap records `a` and `b` when neither contains the other     |
/// | 10        | insert byte `c` at `p`                                       |
/// | 11        | delete `c + 1` bytes at `p`                                  |
pub fn mutate(seed: &[u8], ops: &[u8]) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for op in ops.chunks_exact(4).take(MAX_OPS) {
        let (kind, a, b, c) = (op[0] % 12, op[1], op[2], op[3]);
        let pos = if bytes.is_empty() {
            0
        } else {
            usize::from(u16::from_le_bytes([a, b])) * bytes.len() / 65536
        };
        let spans = records(&bytes);
        let record = (!spans.is_empty()).then(|| spans[usize::from(a) % spans.len()]);
        match (kind, record) {
            (0, _) if pos < bytes.len() => bytes[pos] ^= 1 << (c % 8),
            (1, _) if pos < bytes.len() => bytes[pos] = c,
            (2, _) => bytes.truncate(pos),
            (3, Some(r)) => put_u64(&mut bytes, r.start + 1, special(c, r.len)),
            (4, Some(r)) => {
                let at = r.body + usize::from(b) % (r.end(bytes.len()) - r.body).max(1);
                put_u32(&mut bytes, at, special(c, r.len) as u32);
            }
            (5, Some(r)) => {
                let at = r.body + usize::from(b) % (r.end(bytes.len()) - r.body).max(1);
                put_u64(&mut bytes, at, special(c, r.len));
            }
            (6, Some(r)) => bytes[r.start] = c,
            (7, Some(r)) => {
                let end = r.end(bytes.len());
                bytes.drain(r.start..end);
            }
            (8, Some(r)) => {
                let end = r.end(bytes.len());
                if bytes.len() + (end - r.start) <= MAX_MUTATED_BYTES {
                    let copy = bytes[r.start..end].to_vec();
                    bytes.splice(end..end, copy);
                }
            }
            (9, Some(_)) => {
                let r1 = spans[usize::from(a) % spans.len()];
                let r2 = spans[usize::from(b) % spans.len()];
                let (x, y) = if r1.start <= r2.start {
                    (r1, r2)
                } else {
                    (r2, r1)
                };
                let (x_end, y_end) = (x.end(bytes.len()), y.end(bytes.len()));
                if x_end <= y.start {
                    let first = bytes[x.start..x_end].to_vec();
                    let middle = bytes[x_end..y.start].to_vec();
                    let second = bytes[y.start..y_end].to_vec();
                    let mut swapped = second;
                    swapped.extend_from_slice(&middle);
                    swapped.extend_from_slice(&first);
                    bytes.splice(x.start..y_end, swapped);
                }
            }
            (10, _) if bytes.len() < MAX_MUTATED_BYTES => bytes.insert(pos.min(bytes.len()), c),
            (11, _) => {
                let start = pos.min(bytes.len());
                let end = start.saturating_add(usize::from(c) + 1).min(bytes.len());
                bytes.drain(start..end);
            }
            _ => {}
        }
    }
    bytes
}

/// Writes a recording of the seed session to `path` (a bare .mcap), for the committed corpus;
/// an older file there is replaced (the recorder refuses to overwrite one).
pub fn write_seed_mcap(path: &Path, options: RecordOptions) {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => panic!("removing {}: {e}", path.display()),
    }
    let mut rec = Recorder::create_mcap(path, options).expect("creating the seed");
    write_session(&mut rec);
    rec.finish().expect("finishing the seed");
}

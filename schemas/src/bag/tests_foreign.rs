//! Tests of the reader on valid recordings that other writers make, built in memory with
//! `mcap::Writer` and its options (the summary's optional parts left out), and on recordings it
//! refuses by name: a chunk compression it lacks, per-message compression.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::{MessageHeader, op};
use mcap::{Compression, WriteOptions};

use super::*;
use crate::error::Error;

const SCHEMA: &str = "uint32 n\n";

/// Writes messages `(topic, log time)` with `options`, one `test_msgs/msg/Blob` channel (schema
/// encoding ros2msg, message encoding `encoding`) per topic, each payload `payload(i)`.
fn write_mcap(
    path: &Path,
    options: WriteOptions,
    encoding: &str,
    msgs: &[(&str, u64)],
    payload: impl Fn(u32) -> Vec<u8>,
) {
    let file = BufWriter::new(File::create(path).unwrap());
    let mut w = options.profile("ros2").create(file).unwrap();
    let schema = w
        .add_schema("test_msgs/msg/Blob", "ros2msg", SCHEMA.as_bytes())
        .unwrap();
    let mut channels = BTreeMap::new();
    for (i, (topic, t)) in msgs.iter().enumerate() {
        let channel = *channels.entry(*topic).or_insert_with(|| {
            w.add_channel(schema, topic, encoding, &BTreeMap::new())
                .unwrap()
        });
        let header = MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, &payload(i as u32))
            .unwrap();
    }
    w.finish().unwrap();
}

fn cdr(n: u32) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    v.extend(n.to_le_bytes());
    v
}

fn two_topics() -> Vec<(&'static str, u64)> {
    (0..30)
        .map(|i| (if i % 3 == 0 { "/b" } else { "/a" }, 1_000 + 10 * i))
        .collect()
}

fn small_chunks() -> WriteOptions {
    WriteOptions::new().chunk_size(Some(200))
}

/// Every event of a read of all topics, split into messages and problems.
fn read_all(path: &Path, options: ReadOptions) -> (BagInfo, Vec<BagMessage>, Vec<Problem>) {
    let reader = BagReader::open(path, options).unwrap();
    let info = reader.info().clone();
    let mut msgs = Vec::new();
    let mut problems = Vec::new();
    for ev in reader {
        match ev.unwrap() {
            Event::Message(m) => msgs.push(m),
            Event::Problem(p) => problems.push(p),
        }
    }
    (info, msgs, problems)
}

/// The summary section of a finished file: where it starts.
fn summary_start(bytes: &[u8]) -> usize {
    let footer = bytes.len() - 8 - 29;
    u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize
}

/// The byte offset of the body of the first summary record of `opcode`.
fn summary_record(bytes: &[u8], opcode: u8) -> usize {
    record_from(bytes, summary_start(bytes), opcode) + 9
}

/// The byte offset of the first record of `opcode` from the record at `at`.
fn record_from(bytes: &[u8], mut at: usize, opcode: u8) -> usize {
    loop {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == opcode {
            return at;
        }
        at += 9 + len;
    }
}

/// Bug: the summary fast path (statistics and chunk indexes present) took the channels from the
/// summary alone, so a file whose summary does not repeat them (the spec makes the repeats
/// optional; the python `mcap` writer's `repeat_channels=False`) read as no topics and
/// "messages on undefined channel 1".
#[test]
fn messages_are_kept_when_the_summary_does_not_repeat_the_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-channels.mcap");
    let options = small_chunks().repeat_channels(false);
    write_mcap(&path, options, "cdr", &two_topics(), cdr);
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap())
        .unwrap()
        .unwrap();
    assert!(summary.stats.is_some() && !summary.chunk_indexes.is_empty());
    assert!(
        summary.channels.is_empty(),
        "the summary repeats no channel"
    );

    let (info, msgs, problems) = read_all(&path, ReadOptions::default());
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(msgs.len(), 30);
    let topics: Vec<(&str, u64)> = info
        .topics
        .iter()
        .map(|t| (t.name.as_str(), t.message_count))
        .collect();
    assert_eq!(topics, [("/a", 20), ("/b", 10)]);
    assert_eq!((info.start_time, info.end_time), (Some(1_000), Some(1_290)));
    let (_, only_b, _) = read_all(&path, ReadOptions::default().with_topics(["/b"]));
    assert_eq!(only_b.len(), 10);
    assert!(only_b.iter().all(|m| m.topic() == "/b"));
}

/// Bug: the same path with channels repeated but not their schemas gave every topic a blank
/// type and schema encoding (ingest then refused a valid file: `schema encoding "", expected
/// "ros2msg"`).
#[test]
fn types_are_kept_when_the_summary_does_not_repeat_the_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-schemas.mcap");
    write_mcap(
        &path,
        small_chunks().repeat_schemas(false),
        "cdr",
        &two_topics(),
        cdr,
    );
    // The summary's channels name a schema it does not hold (mcap's own summary reader
    // refuses that).
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap());
    assert!(
        matches!(summary, Err(mcap::McapError::UnknownSchema(..))),
        "{summary:?}"
    );
    let (info, msgs, problems) = read_all(&path, ReadOptions::default());
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(msgs.len(), 30);
    for t in &info.topics {
        assert_eq!(
            (t.type_name.as_str(), t.schema_encoding.as_str()),
            ("test_msgs/msg/Blob", "ros2msg")
        );
    }
    assert!(msgs.iter().all(|m| m.schema_text() == SCHEMA));
}

/// Bug: the duration and counts came from the Statistics record unchecked (libmcap's statistics
/// left out a message at log time 0: a rosbag2 test bag showed 99 ms for 100 ms). Statistics
/// whose time range the chunk indexes contradict are not used: the file is scanned.
#[test]
fn the_time_range_is_the_messages_when_the_statistics_contradict_the_chunk_indexes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stats.mcap");
    let options = small_chunks().calculate_summary_section_crc(false);
    write_mcap(&path, options, "cdr", &two_topics(), cdr);
    let mut bytes = std::fs::read(&path).unwrap();
    // Statistics: message_count u64, schema u16, channel u32, attachment u32, metadata u32,
    // chunk u32, then message_start_time.
    let start = summary_record(&bytes, op::STATISTICS) + 26;
    assert_eq!(
        u64::from_le_bytes(bytes[start..start + 8].try_into().unwrap()),
        1_000
    );
    bytes[start..start + 8].copy_from_slice(&1_010u64.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();

    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(reader.stats().chunks_scanned as usize, chunk_count(&bytes));
    let info = reader.info();
    assert_eq!((info.start_time, info.end_time), (Some(1_000), Some(1_290)));
    assert_eq!(info.duration_ns(), 290);
    assert_eq!(info.message_count, 30);
    assert!(info.problems.is_empty(), "{:?}", info.problems);

    // Counts that do not add up to the message count are not used either.
    let mut bytes = std::fs::read(&path).unwrap();
    let count = summary_record(&bytes, op::STATISTICS);
    bytes[start..start + 8].copy_from_slice(&1_000u64.to_le_bytes());
    bytes[count..count + 8].copy_from_slice(&31u64.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert!(reader.stats().chunks_scanned > 0);
    assert_eq!(reader.info().message_count, 30);

    // Per-channel counts whose sum passes u64::MAX: a disagreement, not an overflow.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[count..count + 8].copy_from_slice(&30u64.to_le_bytes());
    let counts = count + 42 + 4; // the map's byte length, then (u16 id, u64 count) entries
    for entry in 0..2 {
        let at = counts + entry * 10 + 2;
        bytes[at..at + 8].copy_from_slice(&(u64::MAX - 1).to_le_bytes());
    }
    std::fs::write(&path, &bytes).unwrap();
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert!(reader.stats().chunks_scanned > 0);
    assert_eq!(reader.info().message_count, 30);
}

fn chunk_count(bytes: &[u8]) -> usize {
    mcap::Summary::read(bytes)
        .unwrap()
        .unwrap()
        .chunk_indexes
        .len()
}

/// A summary that repeats everything and agrees with itself is the fast path: no chunk is read
/// at open, whichever writer made it.
#[test]
fn a_complete_summary_plans_without_reading_a_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("complete.mcap");
    write_mcap(&path, small_chunks(), "cdr", &two_topics(), cdr);
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(reader.stats().chunks_scanned, 0);
    assert_eq!(reader.info().message_count, 30);
    assert_eq!(reader.count(), 30);
}

/// A chunk compression the reader lacks (`brot`) is a refusal naming the file, the chunk and the
/// compression, from the summary's chunk indexes or from a scan: the file is not damaged, and
/// skipping its chunks would read it as empty.
#[test]
fn an_unknown_chunk_compression_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("brot.mcap");
    let options = small_chunks()
        .compression(Some(Compression::Zstd))
        .calculate_summary_section_crc(false);
    write_mcap(&path, options, "cdr", &two_topics(), cdr);
    let mut bytes = std::fs::read(&path).unwrap();
    let first_chunk = record_from(&bytes, 8, op::CHUNK);
    let mut renamed = 0;
    for at in 0..bytes.len() - 8 {
        if bytes[at..at + 8] == *b"\x04\0\0\0zstd" {
            bytes[at + 4..at + 8].copy_from_slice(b"brot");
            renamed += 1;
        }
    }
    assert!(renamed >= 2, "chunk headers and chunk indexes");
    let check = |bytes: &[u8], what: &str| {
        std::fs::write(&path, bytes).unwrap();
        let err = BagReader::open(&path, ReadOptions::default())
            .err()
            .unwrap();
        match &err {
            Error::UnsupportedCompression {
                path: p,
                offset,
                compression,
            } => {
                assert_eq!(p, &path, "{what}");
                assert_eq!(*offset, first_chunk as u64, "{what}");
                assert_eq!(compression, "brot", "{what}");
            }
            other => panic!("{what}: {other}"),
        }
        let text = err.to_string();
        assert!(
            text.contains("brot.mcap") && text.contains("\"brot\""),
            "{text}"
        );
    };
    check(&bytes, "planned from the summary");
    let data_section = &bytes[..summary_start(&bytes)];
    check(data_section, "scanned");
}

/// Bug (rosbags `--compress-mode message` written as a bare file): every payload is a zstd
/// frame; it read as 71 messages that did not decode ("unknown encapsulation (0x28b5)") and
/// ingest made an empty dataset with exit 0. A `cdr` message that is a compressed frame refuses
/// the recording by name.
#[test]
fn a_message_compressed_recording_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("message-compressed.mcap");
    let zstd_frame = |n: u32| {
        let mut v = vec![0x28, 0xb5, 0x2f, 0xfd, 0x20, 0x08];
        v.extend(cdr(n));
        v
    };
    write_mcap(&path, small_chunks(), "cdr", &two_topics(), zstd_frame);
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    let mut events = reader.into_iter();
    let err = events.next().unwrap().unwrap_err();
    assert!(events.next().is_none(), "the reader stops at the refusal");
    match &err {
        Error::MessageCompressed {
            path: p,
            topic,
            compression,
            ..
        } => {
            assert_eq!(p, &path);
            assert_eq!((topic.as_str(), *compression), ("/b", "zstd"));
        }
        other => panic!("{other}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("message-compressed.mcap") && text.contains("message-compressed ("),
        "{text}"
    );

    // The same bytes on a channel of another encoding are just its payloads.
    let other = dir.path().join("other-encoding.mcap");
    write_mcap(&other, small_chunks(), "raw", &two_topics(), zstd_frame);
    let (_, msgs, problems) = read_all(&other, ReadOptions::default());
    assert_eq!((msgs.len(), problems.len()), (30, 0));
}

/// Our recorder's files (and mcap's writer's) begin with a chunk of definitions only, whose
/// index has times 0 and no message index: that is no disagreement with the statistics, and the
/// fast path holds (a fixture of `graspbag simulate` was scanned at open).
#[test]
fn a_chunk_of_definitions_only_keeps_the_fast_path() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/replay/recordings/explore-s11-0000/explore-s11-0000_0.mcap");
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap())
        .unwrap()
        .unwrap();
    let first = &summary.chunk_indexes[0];
    assert_eq!((first.message_start_time, first.message_end_time), (0, 0));
    assert!(first.message_index_offsets.is_empty());
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(reader.stats().chunks_scanned, 0);
    assert_eq!(reader.info().message_count, 2773);
}

//! Tests of the recorder and the reader on recordings built in a temporary directory.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::op;

use super::chunk::ChunkError;
use super::metadata_yaml::{BagMetadata, FileMetadata, TopicMetadata};
use super::*;
use crate::error::Error;

const SCHEMA: &str = "uint32 n\nuint8[] pad\n";

/// A CDR-like payload of about `size` bytes that encodes `n`.
fn payload(n: u32, size: usize) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    v.extend_from_slice(&n.to_le_bytes());
    while v.len() < size {
        v.push((n as usize + v.len()) as u8);
    }
    v
}

fn n_of(data: &[u8]) -> u32 {
    u32::from_le_bytes(data[4..8].try_into().unwrap())
}

/// Writes `msgs` (topic, log time, n) into a recording at `path`: first a `graspbag` metadata
/// record of `metadata` unless it is empty, then the messages as payloads of about `size` bytes,
/// one `test_msgs/msg/Blob` channel per topic, published 1 ns after their log time.
fn record_with(
    path: &Path,
    options: RecordOptions,
    metadata: &[(&str, &str)],
    msgs: &[(&str, u64, u32)],
    size: usize,
) -> RecordingSummary {
    let mut rec = Recorder::create(path, options).unwrap();
    if !metadata.is_empty() {
        let record = metadata
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        rec.set_metadata(GRASPBAG_METADATA, record).unwrap();
    }
    let mut chans = BTreeMap::new();
    for (topic, t, n) in msgs {
        let ch = *chans.entry(*topic).or_insert_with(|| {
            rec.add_channel(topic, "test_msgs/msg/Blob", SCHEMA)
                .unwrap()
        });
        rec.write(ch, *t, *t + 1, &payload(*n, size)).unwrap();
    }
    rec.finish().unwrap()
}

/// Writes `msgs` (topic, log time, n) into a recording at `path`, payloads of 300 bytes.
fn record(path: &Path, options: RecordOptions, msgs: &[(&str, u64, u32)]) -> RecordingSummary {
    record_with(path, options, &[], msgs, 300)
}

/// Every event of a read, split into messages and problems.
fn read_all(path: &Path, options: ReadOptions) -> (Vec<BagMessage>, Vec<Problem>, ReadStats) {
    let mut reader = BagReader::open(path, options).unwrap();
    let mut msgs = Vec::new();
    let mut problems = Vec::new();
    for ev in reader.by_ref() {
        match ev.unwrap() {
            Event::Message(m) => msgs.push(m),
            Event::Problem(p) => problems.push(p),
        }
    }
    (msgs, problems, reader.stats())
}

fn summary_of(path: &Path) -> mcap::Summary {
    let bytes = std::fs::read(path).unwrap();
    mcap::Summary::read(&bytes).unwrap().unwrap()
}

fn chunk_indexes(path: &Path) -> Vec<mcap::records::ChunkIndex> {
    let mut v = summary_of(path).chunk_indexes;
    v.sort_by_key(|c| c.chunk_start_offset);
    v
}

/// Message counts per chunk, in file order, read with the mcap crate.
fn messages_per_chunk(path: &Path) -> Vec<usize> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    chunk_indexes(path)
        .iter()
        .map(|ci| summary.stream_chunk(&bytes, ci).unwrap().count())
        .collect()
}

fn many(topic: &'static str, from: u64, count: u32) -> Vec<(&'static str, u64, u32)> {
    (0..count)
        .map(|i| (topic, from + u64::from(i) * 10, i))
        .collect()
}

fn small_chunks() -> RecordOptions {
    RecordOptions::default().with_chunk_size(4096)
}

#[test]
fn bag_directory_round_trip_with_rosbag2_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("session");
    let mut msgs = many("/tactile/probe", 1_000, 50);
    msgs.extend(many("/grasp/trial", 1_005, 5));
    let summary = record(&bag, RecordOptions::default(), &msgs);
    assert_eq!(summary.files, vec![bag.join("session_0.mcap")]);
    assert_eq!(summary.message_count, 55);

    // metadata.yaml: parses back, names the file, the QoS string equals the channel metadata.
    let md = BagMetadata::read(&bag.join("metadata.yaml")).unwrap();
    assert_eq!(md.version, 8);
    assert_eq!(md.storage_identifier, "mcap");
    assert_eq!(md.relative_file_paths, vec!["session_0.mcap"]);
    assert_eq!(md.message_count, 55);
    assert_eq!(md.starting_time_ns, 1_000);
    assert_eq!(md.duration_ns, 490);
    assert_eq!(md.files[0].message_count, 55);
    let probe = md
        .topics
        .iter()
        .find(|t| t.name == "/tactile/probe")
        .unwrap();
    assert_eq!(probe.message_count, 50);
    assert_eq!(probe.serialization_format, "cdr");
    // test_msgs/msg/Blob's RIHS01 hash, as rosbags 0.11.9 computes it.
    assert_eq!(
        probe.type_description_hash,
        "RIHS01_5c1a05ac236575213ec1060167950a8b321bd9ddc9acd5f16e5b9cb7f21b5e69"
    );
    assert_eq!(probe.offered_qos_profiles, DEFAULT_QOS_PROFILES);

    let file = &summary.files[0];
    let s = summary_of(file);
    assert!(!s.chunk_indexes.is_empty());
    assert!(
        s.chunk_indexes
            .iter()
            .all(|c| !c.message_index_offsets.is_empty())
    );
    assert!(s.chunk_indexes.iter().all(|c| c.compression == "zstd"));
    assert_eq!(s.stats.as_ref().unwrap().message_count, 55);
    for ch in s.channels.values() {
        assert_eq!(ch.message_encoding, "cdr");
        assert_eq!(ch.metadata["offered_qos_profiles"], DEFAULT_QOS_PROFILES);
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(schema.name, "test_msgs/msg/Blob");
        assert_eq!(&schema.data[..], SCHEMA.as_bytes());
    }
    // One schema for both topics of the same type.
    assert_eq!(s.schemas.len(), 1);
    let bytes = std::fs::read(file).unwrap();
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    match header {
        mcap::records::Record::Header(h) => {
            assert_eq!(h.profile, "ros2");
            assert!(h.library.starts_with("graspbag/"), "{}", h.library);
        }
        other => panic!("first record {other:?}"),
    }

    let reader = BagReader::open(&bag, ReadOptions::default()).unwrap();
    let info = reader.info().clone();
    assert_eq!(info.files, vec![bag.join("session_0.mcap")]);
    assert_eq!(info.message_count, 55);
    assert_eq!(info.start_time, Some(1_000));
    assert_eq!(info.end_time, Some(1_490));
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    let t = info
        .topics
        .iter()
        .find(|t| t.name == "/grasp/trial")
        .unwrap();
    assert_eq!(
        (
            t.type_name.as_str(),
            t.message_encoding.as_str(),
            t.message_count
        ),
        ("test_msgs/msg/Blob", "cdr", 5)
    );
    assert_eq!(t.schema_encoding, "ros2msg");
    let (msgs_read, problems, _) = read_all(&bag, ReadOptions::default());
    assert!(problems.is_empty());
    assert_eq!(msgs_read.len(), 55);
    assert!(msgs_read.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    let first = &msgs_read[0];
    assert_eq!(first.data, payload(0, 300));
    assert_eq!(first.publish_time, 1_001);
    assert_eq!(first.schema_text(), SCHEMA);
}

/// Builds a rosbag2 directory from bare recordings, as a split bag.
fn split_bag(dir: &Path, name: &str, parts: &[Vec<(&'static str, u64, u32)>]) -> PathBuf {
    let bag = dir.join(name);
    std::fs::create_dir(&bag).unwrap();
    let mut md = BagMetadata {
        version: 8,
        storage_identifier: "mcap".into(),
        duration_ns: 0,
        starting_time_ns: 0,
        message_count: 0,
        topics: Vec::new(),
        compression_format: String::new(),
        compression_mode: String::new(),
        relative_file_paths: Vec::new(),
        files: Vec::new(),
        custom_data: BTreeMap::new(),
        ros_distro: "iron".into(),
    };
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    for (i, part) in parts.iter().enumerate() {
        let file = format!("{name}_{i}.mcap");
        let s = record(&bag.join(&file), small_chunks(), part);
        let (a, b) = s.time_range.unwrap();
        md.files.push(FileMetadata {
            path: file.clone(),
            starting_time_ns: a,
            duration_ns: b - a,
            message_count: s.message_count,
        });
        md.relative_file_paths.push(file);
        md.message_count += s.message_count;
        for (topic, _, _) in part {
            *counts.entry(topic).or_default() += 1;
        }
    }
    md.topics = counts
        .iter()
        .map(|(t, c)| TopicMetadata {
            name: t.to_string(),
            type_name: "test_msgs/msg/Blob".into(),
            serialization_format: "cdr".into(),
            offered_qos_profiles: DEFAULT_QOS_PROFILES.into(),
            type_description_hash: String::new(),
            message_count: *c,
        })
        .collect();
    std::fs::write(bag.join("metadata.yaml"), md.to_yaml()).unwrap();
    bag
}

#[test]
fn split_bag_yields_chosen_topics_in_log_time_order_across_files() {
    let dir = tempfile::tempdir().unwrap();
    // A trial spans the two files; the log-time order interleaves topics within each file, and
    // the first file is written out of order (later log times first) to exercise the merge.
    let mut a: Vec<_> = many("/tactile/probe", 1_000, 300);
    a.extend(many("/grasp/trial", 1_003, 30));
    a.extend(many("/camera", 1_001, 300));
    a.sort_by_key(|m| std::cmp::Reverse(m.1));
    let mut b: Vec<_> = many("/tactile/probe", 5_000, 200);
    b.extend(many("/grasp/trial", 5_007, 20));
    b.sort_by_key(|m| m.1);
    // Reverse the numbering in b so that payloads differ from a's.
    let b: Vec<_> = b
        .into_iter()
        .map(|(t, lt, n)| (t, lt, n + 10_000))
        .collect();
    let bag = split_bag(dir.path(), "split", &[a.clone(), b.clone()]);

    let (msgs, problems, stats) = read_all(
        &bag,
        ReadOptions::default().with_topics(["/tactile/probe", "/grasp/trial"]),
    );
    assert!(problems.is_empty(), "{problems:?}");
    let mut expected: Vec<_> = a
        .iter()
        .chain(b.iter())
        .filter(|m| m.0 != "/camera")
        .map(|&(t, lt, n)| (t.to_string(), lt, n))
        .collect();
    expected.sort_by_key(|m| m.1);
    let got: Vec<_> = msgs
        .iter()
        .map(|m| (m.topic().to_string(), m.log_time, n_of(&m.data)))
        .collect();
    assert_eq!(got, expected);
    assert_eq!(msgs[0].file.as_ref(), bag.join("split_0.mcap"));
    assert_eq!(msgs.last().unwrap().file.as_ref(), bag.join("split_1.mcap"));
    assert!(stats.chunks_decompressed > 0);

    let reader = BagReader::open(&bag, ReadOptions::default()).unwrap();
    let info = reader.info();
    assert_eq!(info.files.len(), 2);
    assert_eq!(info.message_count, 850);
    let counts: BTreeMap<_, _> = info
        .topics
        .iter()
        .map(|t| (t.name.as_str(), t.message_count))
        .collect();
    assert_eq!(
        counts,
        BTreeMap::from([
            ("/camera", 300),
            ("/grasp/trial", 50),
            ("/tactile/probe", 500)
        ])
    );
    assert_eq!(info.start_time, Some(1_000));
    assert!(info.bag_metadata.is_some());
}

#[test]
fn chunks_without_a_wanted_channel_are_not_decompressed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cam.mcap");
    let mut msgs = many("/camera", 1_000, 400);
    msgs.extend(many("/tactile/probe", 10_000, 3));
    msgs.extend(many("/camera", 20_000, 400));
    record(&path, small_chunks(), &msgs);
    let summary = summary_of(&path);
    let probe_id = *summary
        .channels
        .iter()
        .find(|(_, c)| c.topic == "/tactile/probe")
        .unwrap()
        .0;
    let with_probe = summary
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.contains_key(&probe_id))
        .count() as u64;
    let total = summary.chunk_indexes.len() as u64;
    assert!(
        total > 10 * with_probe,
        "{total} chunks, {with_probe} with probes"
    );

    let (got, problems, stats) = read_all(
        &path,
        ReadOptions::default().with_topics(["/tactile/probe"]),
    );
    assert!(problems.is_empty());
    assert_eq!(got.len(), 3);
    assert_eq!(stats.chunks_decompressed, with_probe);
    assert_eq!(stats.chunks_skipped, total - with_probe);
    assert_eq!(stats.chunks_scanned, 0);

    // A topic that is not there: nothing is decompressed at all.
    let (got, _, stats) = read_all(&path, ReadOptions::default().with_topics(["/nope"]));
    assert!(got.is_empty());
    assert_eq!(stats.chunks_decompressed, 0);
}

#[test]
fn truncated_mid_chunk_reports_the_offset_and_yields_every_whole_chunk_before() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    let s = record(&path, small_chunks(), &many("/tactile/probe", 1_000, 600));
    assert_eq!(s.message_count, 600);
    let chunks = chunk_indexes(&path);
    let per_chunk = messages_per_chunk(&path);
    assert!(chunks.len() > 5);
    let k = chunks.len() / 2;
    let cut = chunks[k].chunk_start_offset + chunks[k].chunk_length / 2;
    let bytes = std::fs::read(&path).unwrap();
    let cut_path = dir.path().join("cut2.mcap");
    std::fs::write(&cut_path, &bytes[..cut as usize]).unwrap();

    let reader = BagReader::open(&cut_path, ReadOptions::default()).unwrap();
    assert_eq!(reader.info().problems.len(), 1);
    let (msgs, problems, _) = read_all(&cut_path, ReadOptions::default());
    assert_eq!(problems.len(), 1, "{problems:?}");
    let p = &problems[0];
    assert_eq!(p.file, cut_path);
    assert_eq!(p.offset, chunks[k].chunk_start_offset);
    assert!(matches!(p.kind, ProblemKind::Truncated { .. }), "{p}");
    let (from, to) = p.time_range.unwrap();
    assert_eq!(to, u64::MAX);
    assert!(from <= chunks[k].message_start_time);
    let whole: usize = per_chunk[..k].iter().sum();
    assert_eq!(msgs.len(), whole);
    let ns: Vec<u32> = msgs.iter().map(|m| n_of(&m.data)).collect();
    assert_eq!(ns, (0..whole as u32).collect::<Vec<_>>());
    assert!(p.to_string().contains("truncated"), "{p}");
}

#[test]
fn a_file_without_summary_is_read_by_linear_scan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let mut msgs = many("/tactile/probe", 1_000, 400);
    msgs.extend(many("/camera", 1_002, 400));
    // Out of log-time order in the file: the scan still yields in log-time order.
    msgs.reverse();
    let hand = [("hand", "{\"fingers\":3}")];
    record_with(&path, small_chunks(), &hand, &msgs, 300);
    let bytes = std::fs::read(&path).unwrap();
    // Cut before the DataEnd record: what a crashed recorder leaves.
    let cut = data_end(&bytes);
    assert_eq!(bytes[cut], op::DATA_END);
    let cut_path = dir.path().join("crashed.mcap");
    std::fs::write(&cut_path, &bytes[..cut]).unwrap();

    let reader = BagReader::open(&cut_path, ReadOptions::default()).unwrap();
    let info = reader.info().clone();
    assert_eq!(info.message_count, 800);
    assert_eq!(info.start_time, Some(1_000));
    assert_eq!(info.end_time, Some(1_000 + 399 * 10 + 2));
    assert_eq!(
        info.graspbag_metadata().unwrap()["hand"],
        "{\"fingers\":3}".to_string()
    );
    assert_eq!(info.problems.len(), 1);
    assert_eq!(info.problems[0].kind, ProblemKind::NoFooter);
    assert_eq!(info.problems[0].offset, cut as u64);

    let (got, problems, stats) = read_all(
        &cut_path,
        ReadOptions::default().with_topics(["/tactile/probe"]),
    );
    assert_eq!(problems.len(), 1);
    assert_eq!(got.len(), 400);
    assert!(got.windows(2).all(|w| w[0].log_time < w[1].log_time));
    assert!(stats.chunks_scanned > 0);
    assert!(got.iter().all(|m| m.topic() == "/tactile/probe"));

    // The same file with its summary: metadata from the metadata index.
    let reader = BagReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(
        reader.info().graspbag_metadata().unwrap()["hand"],
        "{\"fingers\":3}"
    );
    assert!(reader.info().problems.is_empty());
}

/// Regression: a file cut inside its summary (or in its footer) was read as if whole, with no
/// problem reported, and one cut inside its DataEnd record was damage. Every message is still
/// whole, so it is a warning (SummaryCut), not damage.
#[test]
fn a_file_cut_after_its_data_section_says_so_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let msgs = many("/tactile/probe", 1_000, 300);
    record_with(&path, small_chunks(), &[], &msgs, 300);
    let bytes = std::fs::read(&path).unwrap();
    let data_end = data_end(&bytes);
    let after_data_end = data_end + 13;
    let middle = (after_data_end + bytes.len()) / 2;
    for cut in [
        data_end + 1,
        data_end + 9,
        data_end + 12,
        after_data_end,
        after_data_end + 1,
        middle,
        bytes.len() - 1,
    ] {
        let cut_path = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let (got, problems, _) = read_all(&cut_path, ReadOptions::default());
        assert_eq!(got.len(), 300, "cut at {cut}");
        assert_eq!(problems.len(), 1, "cut at {cut}: {problems:?}");
        assert_eq!(problems[0].kind, ProblemKind::SummaryCut, "cut at {cut}");
        assert_eq!(problems[0].offset, data_end as u64);
        assert_eq!(problems[0].time_range, None);
    }
}

/// A recording of 300 probes written with `options` into `dir`, damaged: the byte in the middle
/// of chunk `k`'s (compressed) records flipped.
struct DamagedChunk {
    /// The damaged copy.
    path: PathBuf,
    /// The chunk indexes of the recording, in file order.
    chunks: Vec<mcap::records::ChunkIndex>,
    /// Messages per chunk, in file order.
    per_chunk: Vec<usize>,
    /// Reading the damaged copy.
    msgs: Vec<BagMessage>,
    problems: Vec<Problem>,
}

fn damage_chunk(dir: &Path, options: RecordOptions, k: usize) -> DamagedChunk {
    let path = dir.join("whole.mcap");
    record(&path, options, &many("/tactile/probe", 1_000, 300));
    let chunks = chunk_indexes(&path);
    let per_chunk = messages_per_chunk(&path);
    let at = chunks[k].compressed_data_offset().unwrap() + chunks[k].compressed_size / 2;
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[at as usize] ^= 0x55;
    let bad = dir.join("damaged.mcap");
    std::fs::write(&bad, bytes).unwrap();
    let (msgs, problems, _) = read_all(&bad, ReadOptions::default());
    DamagedChunk {
        path: bad,
        chunks,
        per_chunk,
        msgs,
        problems,
    }
}

/// Where the DataEnd record of a recording starts (13 bytes before the summary): what a crashed
/// recorder leaves is the file up to there.
fn data_end(bytes: &[u8]) -> usize {
    let footer = mcap::read::footer(bytes).unwrap();
    footer.summary_start as usize - 13
}

#[test]
fn a_chunk_with_a_crc_mismatch_is_reported_and_later_chunks_still_read() {
    let dir = tempfile::tempdir().unwrap();
    let k = 2;
    // Uncompressed, a byte in the middle of the chunk's records is a payload byte: only the CRC
    // can tell.
    let DamagedChunk {
        path: bad,
        chunks,
        per_chunk,
        msgs,
        problems,
    } = damage_chunk(dir.path(), small_chunks().with_compression(None), k);
    assert_eq!(problems.len(), 1, "{problems:?}");
    let p = &problems[0];
    assert_eq!(p.file, bad);
    assert_eq!(p.offset, chunks[k].chunk_start_offset);
    assert!(matches!(p.kind, ProblemKind::ChunkCrc { .. }), "{p}");
    assert_eq!(
        p.time_range,
        Some((chunks[k].message_start_time, chunks[k].message_end_time))
    );
    assert_eq!(msgs.len(), 300 - per_chunk[k]);
    let after = per_chunk[..k + 1].iter().sum::<usize>() as u32;
    assert!(msgs.iter().any(|m| n_of(&m.data) == after));

    // The same damage in a file without summary: found by the planning scan.
    let bytes = std::fs::read(&bad).unwrap();
    let cut = dir.path().join("bad_cut.mcap");
    std::fs::write(&cut, &bytes[..data_end(&bytes)]).unwrap();
    let (msgs, problems, _) = read_all(&cut, ReadOptions::default());
    assert_eq!(msgs.len(), 300 - per_chunk[k]);
    assert!(
        problems
            .iter()
            .any(|p| p.offset == chunks[k].chunk_start_offset
                && matches!(p.kind, ProblemKind::ChunkCrc { .. }))
    );
}

#[test]
fn a_damaged_zstd_chunk_is_reported_and_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let k = 1;
    let d = damage_chunk(dir.path(), small_chunks(), k);
    assert_eq!(d.problems.len(), 1, "{:?}", d.problems);
    assert_eq!(d.problems[0].offset, d.chunks[k].chunk_start_offset);
    assert_eq!(d.msgs.len(), 300 - d.per_chunk[k]);
}

/// The error opening `path` gives.
fn open_err(path: &Path) -> Error {
    BagReader::open(path, ReadOptions::default()).err().unwrap()
}

#[test]
fn bad_input_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let err = open_err(&junk);
    assert!(matches!(&err, Error::BadMagic { path, offset: 0, .. } if path == &junk));
    assert!(err.to_string().contains("junk.mcap"), "{err}");
    assert!(err.to_string().contains("bad magic"), "{err}");

    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let err = open_err(&empty);
    assert!(matches!(err, Error::BadMagic { .. }), "{err}");

    let missing = dir.path().join("missing.mcap");
    let err = open_err(&missing);
    assert!(
        matches!(&err, Error::NotFound { path } if path == &missing),
        "{err}"
    );

    let not_bag = dir.path().join("notbag");
    std::fs::create_dir(&not_bag).unwrap();
    let err = open_err(&not_bag);
    assert!(matches!(err, Error::NotABag { .. }), "{err}");

    let bag = dir.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information: [\n",
    )
    .unwrap();
    let err = open_err(&bag);
    assert!(matches!(&err, Error::Metadata { path, .. } if path == &bag.join("metadata.yaml")));
    assert!(err.to_string().contains("metadata.yaml"), "{err}");

    let bag2 = split_bag(dir.path(), "b2", &[many("/a", 10, 3)]);
    let mut md = BagMetadata::read(&bag2.join("metadata.yaml")).unwrap();
    md.relative_file_paths.push("b2_1.mcap".into());
    std::fs::write(bag2.join("metadata.yaml"), md.to_yaml()).unwrap();
    let err = open_err(&bag2);
    match &err {
        Error::MissingBagFiles { missing, .. } => assert_eq!(missing, &[bag2.join("b2_1.mcap")]),
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("b2_1.mcap"), "{err}");

    md.relative_file_paths.pop();
    md.storage_identifier = "sqlite3".into();
    std::fs::write(bag2.join("metadata.yaml"), md.to_yaml()).unwrap();
    let err = open_err(&bag2);
    assert!(err.to_string().contains("sqlite3"), "{err}");
}

fn mkfifo(path: &Path) {
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(made.success());
}

/// Issue 17.10: a FIFO or a device, given as the recording, listed by metadata.yaml, or as
/// metadata.yaml itself, is refused by what it is (never opened, never read without end), and a
/// listed one is not called "missing". Before, each of these blocked or read forever, or said
/// "names files that are missing".
#[test]
fn finding_10_special_files_in_a_recording_are_refused_by_kind() {
    let dir = tempfile::tempdir().unwrap();
    let message = |e: &Error| {
        let mut text = e.to_string();
        let mut source = std::error::Error::source(e);
        while let Some(s) = source {
            text.push_str(&format!(": {s}"));
            source = s.source();
        }
        text
    };
    // The recording itself.
    let fifo = dir.path().join("fifo.mcap");
    mkfifo(&fifo);
    let e = recording_files(&fifo).unwrap_err();
    assert!(
        message(&e).ends_with("fifo.mcap: a FIFO, not a regular file"),
        "{}",
        message(&e)
    );
    let e = open_err(Path::new("/dev/zero"));
    assert_eq!(
        message(&e),
        "/dev/zero: a character device, not a regular file"
    );
    // Listed by metadata.yaml: a FIFO, and a link to /dev/zero.
    let bag = split_bag(dir.path(), "b", &[many("/a", 10, 3)]);
    let mut md = BagMetadata::read(&bag.join("metadata.yaml")).unwrap();
    md.relative_file_paths.push("b_1.mcap".into());
    std::fs::write(bag.join("metadata.yaml"), md.to_yaml()).unwrap();
    mkfifo(&bag.join("b_1.mcap"));
    let e = open_err(&bag);
    assert!(matches!(e, Error::Io { .. }), "{e}");
    assert!(
        message(&e).ends_with("b_1.mcap: a FIFO, not a regular file"),
        "{}",
        message(&e)
    );
    std::fs::remove_file(bag.join("b_1.mcap")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", bag.join("b_1.mcap")).unwrap();
    let e = recording_files(&bag).unwrap_err();
    assert!(
        message(&e).ends_with("b_1.mcap: a character device, not a regular file"),
        "{}",
        message(&e)
    );
    // metadata.yaml itself.
    let yaml = bag.join("metadata.yaml");
    std::fs::remove_file(&yaml).unwrap();
    mkfifo(&yaml);
    let e = open_err(&bag);
    assert!(
        message(&e).ends_with("metadata.yaml: a FIFO, not a regular file"),
        "{}",
        message(&e)
    );
    std::fs::remove_file(&yaml).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &yaml).unwrap();
    let e = open_err(&bag);
    assert!(
        message(&e).ends_with("a character device, not a regular file"),
        "{}",
        message(&e)
    );
}

/// MCAP magic, a header record, then `rest`.
fn hand_made(rest: &[u8]) -> Vec<u8> {
    let mut v = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    for s in ["ros2", "hand"] {
        header.extend_from_slice(&(s.len() as u32).to_le_bytes());
        header.extend_from_slice(s.as_bytes());
    }
    v.push(op::HEADER);
    v.extend_from_slice(&(header.len() as u64).to_le_bytes());
    v.extend_from_slice(&header);
    v.extend_from_slice(rest);
    v
}

/// An uncompressed chunk record body around `records`, with CRC 0 (unchecked).
fn chunk_body(records: &[u8], uncompressed_size: u64) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&1u64.to_le_bytes()); // start time
    b.extend_from_slice(&2u64.to_le_bytes()); // end time
    b.extend_from_slice(&uncompressed_size.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // crc
    b.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    b.extend_from_slice(&(records.len() as u64).to_le_bytes());
    b.extend_from_slice(records);
    b
}

#[test]
fn hostile_lengths_are_damage_not_allocations() {
    let dir = tempfile::tempdir().unwrap();
    // A top-level record claiming 2^31 bytes.
    let mut rest = vec![op::CHUNK];
    rest.extend_from_slice(&(1u64 << 31).to_le_bytes());
    rest.extend_from_slice(&[0u8; 64]);
    let path = dir.path().join("hostile.mcap");
    std::fs::write(&path, hand_made(&rest)).unwrap();
    let (msgs, problems, _) = read_all(&path, ReadOptions::default());
    assert!(msgs.is_empty());
    assert_eq!(problems.len(), 1);
    assert_eq!(
        problems[0].kind,
        ProblemKind::Truncated {
            needed: 1 << 31,
            available: 64
        }
    );
    assert_eq!(problems[0].offset, hand_made(&[]).len() as u64);

    // A record inside a chunk claiming 2^31 bytes.
    let mut inner = vec![op::MESSAGE];
    inner.extend_from_slice(&(1u64 << 31).to_le_bytes());
    inner.extend_from_slice(&[0u8; 30]);
    let body = chunk_body(&inner, inner.len() as u64);
    let err = chunk::decode_chunk_for_test(&body, 256 << 20).unwrap_err();
    assert!(
        matches!(err, ChunkError::Damaged(ProblemKind::BadChunk { .. })),
        "{err:?}"
    );

    // Regression (fuzzing): a record one byte longer than the chunk's records, which made
    // mcap's reader subtract past zero (a panic with overflow checks on).
    let mut inner_long = vec![op::MESSAGE];
    inner_long.extend_from_slice(&31u64.to_le_bytes());
    inner_long.extend_from_slice(&[0u8; 30]);
    let mut long_body = chunk_body(&inner_long, inner_long.len() as u64);
    long_body.extend_from_slice(&[0u8; 8]); // bytes after the records, inside the chunk record
    let err = chunk::decode_chunk_for_test(&long_body, 256 << 20).unwrap_err();
    assert!(
        matches!(&err, ChunkError::Damaged(ProblemKind::BadChunk { detail }) if detail.contains("runs past")),
        "{err:?}"
    );

    // A chunk declaring 2^40 decompressed bytes.
    let body = chunk_body(&inner, 1 << 40);
    let err = chunk::decode_chunk_for_test(&body, 256 << 20).unwrap_err();
    assert_eq!(
        err,
        ChunkError::Damaged(ProblemKind::ChunkTooLarge {
            size: 1 << 40,
            limit: 256 << 20
        })
    );

    // The same in a file: reported with the file and offset, reading goes on.
    let mut rest = vec![op::CHUNK];
    rest.extend_from_slice(&(body.len() as u64).to_le_bytes());
    rest.extend_from_slice(&body);
    let path = dir.path().join("hostile2.mcap");
    std::fs::write(&path, hand_made(&rest)).unwrap();
    let (_, problems, _) = read_all(&path, ReadOptions::default());
    assert!(
        problems
            .iter()
            .any(|p| matches!(p.kind, ProblemKind::ChunkTooLarge { .. })
                && p.offset == hand_made(&[]).len() as u64),
        "{problems:?}"
    );

    // A compressed size beyond the record.
    let mut body = chunk_body(&[], 0);
    let n = body.len();
    body[n - 8..].copy_from_slice(&(1u64 << 31).to_le_bytes());
    assert!(chunk::decode_chunk_for_test(&body, 256 << 20).is_err());
}

#[test]
fn an_unfinished_recorder_leaves_nothing_and_destinations_are_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("never");
    {
        let mut rec = Recorder::create_bag(&bag, RecordOptions::default()).unwrap();
        let ch = rec.add_channel("/a", "test_msgs/msg/Blob", SCHEMA).unwrap();
        rec.write(ch, 1, 1, &payload(1, 100)).unwrap();
        // Dropped without finish.
    }
    let bare = dir.path().join("never.mcap");
    {
        let mut rec = Recorder::create_mcap(&bare, RecordOptions::default()).unwrap();
        let ch = rec.add_channel("/a", "test_msgs/msg/Blob", SCHEMA).unwrap();
        rec.write(ch, 1, 1, &payload(1, 100)).unwrap();
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

    let done = dir.path().join("done.mcap");
    record(&done, RecordOptions::default(), &many("/a", 1, 2));
    let err = Recorder::create(&done, RecordOptions::default())
        .err()
        .unwrap();
    assert!(matches!(err, Error::DestinationExists { .. }), "{err}");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers, vec![std::ffi::OsString::from("done.mcap")]);
}

#[test]
fn recorder_checks_channels_and_stays_failed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let a = rec.add_channel("/a", "pkg/msg/A", "int32 x\n").unwrap();
    assert_eq!(rec.add_channel("/a", "pkg/msg/A", "int32 x\n").unwrap(), a);
    let err = rec.add_channel("/a", "pkg/msg/B", "int32 y\n").unwrap_err();
    assert!(matches!(err, Error::ConflictingTopic { .. }), "{err}");
    let b = rec.add_channel("/b", "pkg/msg/A", "int32 x\n").unwrap();
    assert_ne!(a, b);
    let err = rec.write(ChannelId(99), 1, 1, &[0, 1, 0, 0]).unwrap_err();
    assert!(
        matches!(err, Error::UnknownChannel { channel: 99, .. }),
        "{err}"
    );
    // Still usable after a refused call (nothing was written).
    rec.write(a, 1, 1, &[0, 1, 0, 0]).unwrap();
    let summary = rec.finish().unwrap();
    assert_eq!(summary.message_count, 1);
    assert_eq!(summary_of(&path).schemas.len(), 1);
}

#[test]
fn problems_display_the_file_and_offset() {
    let p = Problem {
        file: PathBuf::from("/x/y.mcap"),
        offset: 1234,
        time_range: Some((5, 9)),
        kind: ProblemKind::ChunkCrc {
            expected: 1,
            got: 2,
        },
    };
    assert_eq!(
        p.to_string(),
        "/x/y.mcap: at byte 1234: chunk CRC mismatch: expected 00000001, got 00000002 (log times 5..=9)"
    );
}

#[test]
fn reader_is_send() {
    fn is_send<T: Send>() {}
    is_send::<BagReader>();
    is_send::<Recorder>();
}

#[test]
fn reads_the_rosbags_written_fixture() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/rosbags/rosbags_session");
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bag.with_extension("json")).unwrap())
            .unwrap();
    let reader = BagReader::open(&bag, ReadOptions::default()).unwrap();
    let info = reader.info().clone();
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    assert_eq!(info.bag_metadata.as_ref().unwrap().version, 9);
    let topics = expected["topics"].as_object().unwrap();
    assert_eq!(info.topics.len(), topics.len());
    for t in &info.topics {
        let e = &topics[&t.name];
        assert_eq!(t.type_name, e["type"].as_str().unwrap());
        assert_eq!(t.message_encoding, "cdr");
        assert_eq!(t.schema_encoding, "ros2msg");
        assert_eq!(
            t.message_count,
            e["messages"].as_array().unwrap().len() as u64
        );
    }
    let (msgs, problems, _) = read_all(&bag, ReadOptions::default());
    assert!(problems.is_empty());
    assert_eq!(msgs.len() as u64, info.message_count);
    assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    // Per topic, the log times are the expected ones, in order.
    for (name, e) in topics {
        let want: Vec<u64> = e["messages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["log_time_ns"].as_u64().unwrap())
            .collect();
        let got: Vec<u64> = msgs
            .iter()
            .filter(|m| m.topic() == name)
            .map(|m| m.log_time)
            .collect();
        assert_eq!(got, want, "{name}");
    }
    // The bare file reads the same.
    let (bare, _, _) = read_all(&bag.join("rosbags_session.mcap"), ReadOptions::default());
    assert_eq!(bare.len(), msgs.len());
}

/// Writes a sample recording for checking it with Python rosbags by hand:
/// `GRASPBAG_SAMPLE_OUT=/tmp/x cargo test --release -p schemas -- --ignored write_a_sample`.
#[test]
#[ignore = "writes into $GRASPBAG_SAMPLE_OUT"]
fn write_a_sample_recording() {
    let out = PathBuf::from(std::env::var_os("GRASPBAG_SAMPLE_OUT").unwrap());
    let mut msgs = many("/tactile/probe", 1_700_000_000_000_000_000, 500);
    msgs.extend(many("/grasp/trial", 1_700_000_000_000_000_005, 20));
    record(&out.join("bag"), small_chunks(), &msgs);
    record(&out.join("bare.mcap"), small_chunks(), &msgs);
}

#[test]
fn decode_errors_carry_file_topic_and_offset() {
    use crate::msgs::{RosMessage, TactileProbe, TypedDecoder};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.mcap");
    let text = TactileProbe::schema_text();
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let ch = rec
        .add_channel("/tactile/probe", "graspbag_msgs/msg/TactileProbe", &text)
        .unwrap();
    // A payload shorter than its schema needs.
    rec.write(ch, 7, 7, &[0, 1, 0, 0, 1, 0]).unwrap();
    rec.finish().unwrap();
    let (msgs, _, _) = read_all(&path, ReadOptions::default());
    let m = &msgs[0];
    let decoder = TypedDecoder::<TactileProbe>::for_schema(m.schema_text())
        .map_err(|e| m.channel.schema_error(&m.file, e))
        .unwrap();
    let err = m.decode_error(decoder.decode(&m.data).unwrap_err());
    let text = err.to_string();
    assert!(text.contains("short.mcap"), "{text}");
    assert!(text.contains("topic /tactile/probe"), "{text}");
    assert!(text.contains(&format!("at byte {}", m.offset)), "{text}");
    assert!(text.contains("log time 7"), "{text}");
    let bad = m.channel.schema_error(
        &m.file,
        crate::ros2msg::Plan::from_schema("pkg/msg/X", "int32 x\nfoo/Bar y\n").unwrap_err(),
    );
    assert!(
        bad.to_string().contains("graspbag_msgs/msg/TactileProbe"),
        "{bad}"
    );
}

/// Every truncation and many single-byte corruptions of a small recording: never a panic, never
/// an error other than the file's own (bad magic, or a chunk compression made unknown, which is
/// refused at open), and every whole message before a cut read.
#[test]
fn hostile_mutations_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.mcap");
    let mut msgs = many("/a", 1_000, 40);
    msgs.extend(many("/b", 1_005, 40));
    let options = RecordOptions::default().with_chunk_size(1024);
    record_with(&path, options, &[("k", "{}")], &msgs, 40);
    let bytes = std::fs::read(&path).unwrap();
    let target = dir.path().join("mutant.mcap");
    let check = |data: &[u8], what: &str| {
        std::fs::write(&target, data).unwrap();
        match BagReader::open(&target, ReadOptions::default().with_topics(["/a"])) {
            Err(Error::BadMagic { .. } | Error::UnsupportedCompression { .. }) => {}
            Err(e) => panic!("{what}: {e}"),
            Ok(reader) => {
                let mut last = 0;
                for ev in reader {
                    match ev {
                        Ok(Event::Message(m)) => {
                            assert!(m.log_time >= last || m.log_time < 1_000, "{what}");
                            last = last.max(m.log_time);
                        }
                        Ok(Event::Problem(_)) => {}
                        Err(e) => panic!("{what}: {e}"),
                    }
                }
            }
        }
    };
    for cut in (0..bytes.len()).step_by(7) {
        check(&bytes[..cut], &format!("cut at {cut}"));
    }
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..1000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut m = bytes.clone();
        let at = (x % m.len() as u64) as usize;
        m[at] ^= ((x >> 32) as u8) | 1;
        // Sometimes a length-sized overwrite: eight bytes of 0xff.
        if x.is_multiple_of(7) && at + 8 <= m.len() {
            m[at..at + 8].copy_from_slice(&[0xff; 8]);
        }
        check(&m, &format!("byte {at} changed"));
    }
}

/// The reader's rule for what a recording's files are is a function of its own, for ingest to
/// hash the same files: a directory without metadata.yaml is `NotABag` there too.
#[test]
fn recording_files_are_the_files_the_reader_reads() {
    let dir = tempfile::tempdir().unwrap();
    let bare = dir.path().join("bare.mcap");
    record(&bare, RecordOptions::default(), &many("/a", 1, 2));
    let files = recording_files(&bare).unwrap();
    assert_eq!((files.files, files.metadata), (vec![bare.clone()], None));

    let bag = split_bag(
        dir.path(),
        "split",
        &[many("/a", 10, 3), many("/a", 100, 3)],
    );
    let files = recording_files(&bag).unwrap();
    let info = BagReader::open(&bag, ReadOptions::default())
        .unwrap()
        .info()
        .clone();
    assert_eq!(files.files, info.files);
    assert_eq!(files.metadata, info.bag_metadata);

    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert!(matches!(
        recording_files(&empty),
        Err(Error::NotABag { .. })
    ));
}

//! End-to-end tests of `ingest::ingest` on recordings written with the schemas Recorder.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{ArrowPrimitiveType, Float64Type, Int32Type, Int64Type, UInt32Type};
use arrow_array::{Array, RecordBatch};
use ingest::{Error, IngestOptions, IngestReport, Manifest};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use schemas::bag::{RecordOptions, Recorder};
use schemas::cdr::{CdrWriter, Endianness};
use schemas::dataset::{Dataset, TableKind};
use schemas::msgs::{ControllerEvent, Header, RosMessage, TactileProbe, Vector3};

mod support;

use support::{Rec, contacts, probe_msg};

const PROBE: &str = schemas::topics::PROBE;
const CONTROLLER: &str = schemas::topics::CONTROLLER;
const TRIAL: &str = schemas::topics::TRIAL;

/// The table `name` of the dataset in `dir`: the schema of its parts and their batches, the
/// parts in manifest order.
fn read_table(dir: &Path, name: &str) -> (arrow_schema::SchemaRef, Vec<RecordBatch>) {
    let kind = TableKind::ALL
        .into_iter()
        .find(|t| t.name() == name)
        .unwrap();
    let dataset = Dataset::open(dir).unwrap();
    let mut schema = kind.schema();
    let mut batches = Vec::new();
    for part in dataset.parts(kind) {
        let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(&part).unwrap()).unwrap();
        schema = builder.schema().clone();
        batches.extend(builder.build().unwrap().map(|b| b.unwrap()));
    }
    (schema, batches)
}

fn strings(batches: &[RecordBatch], col: &str) -> Vec<Option<String>> {
    batches
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(col).unwrap().as_string::<i32>().clone();
            (0..a.len())
                .map(move |i| a.is_valid(i).then(|| a.value(i).to_string()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The values of a non-null primitive column over all batches.
fn values<T: ArrowPrimitiveType>(batches: &[RecordBatch], col: &str) -> Vec<T::Native> {
    batches
        .iter()
        .flat_map(|b| {
            b.column_by_name(col)
                .unwrap()
                .as_primitive::<T>()
                .values()
                .to_vec()
        })
        .collect()
}

fn u32s(batches: &[RecordBatch], col: &str) -> Vec<u32> {
    values::<UInt32Type>(batches, col)
}

fn f64s(batches: &[RecordBatch], col: &str) -> Vec<f64> {
    values::<Float64Type>(batches, col)
}

/// Ingests the one recording `path` into `out` with default options.
#[allow(clippy::result_large_err)] // what `ingest::ingest` returns
fn ingest_one(path: &Path, out: &Path) -> Result<IngestReport, Error> {
    ingest::ingest(&[path.to_path_buf()], out, &opts())
}

/// The files under `dir` by relative path, with their bytes; dot files (temporaries, the lock)
/// only if `hidden`.
fn files(dir: &Path, hidden: bool) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, hidden: bool, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            if !hidden && e.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let path = e.path();
            if path.is_dir() {
                walk(root, &path, hidden, out);
            } else {
                let rel = path
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, hidden, &mut out);
    out
}

/// The dataset's visible files, with their bytes.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    files(dir, false)
}

fn manifest(dir: &Path) -> Manifest {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn opts() -> IngestOptions {
    IngestOptions::default()
}

/// A bag directory with `trials` protocol trials of 6 probes, converging at 3 on even ids.
fn simple_bag(path: &Path, trials: std::ops::Range<u32>) {
    let mut r = Rec::new(path);
    for id in trials {
        r.trial(id, 6, (id % 2 == 0).then_some(3), 0.25);
    }
    r.finish();
}

#[test]
fn a_bag_becomes_three_tables_and_a_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("native-s1-0000");
    simple_bag(&bag, 0..3);
    let out = tmp.path().join("ds");
    let report = ingest_one(&bag, &out).unwrap();
    assert_eq!(report.rows_added.probes, 18);
    assert_eq!(report.rows_added.segments, 3);
    assert_eq!(report.rows_added.trials, 3);
    assert_eq!(report.added.len(), 1);
    assert!(report.skipped.is_empty());

    let (schema, probes) = read_table(&out, "probes");
    assert_eq!(schema.fields(), schemas::dataset::probes_schema().fields());
    assert_eq!(
        strings(&probes, "session"),
        vec![Some("native-s1-0000".to_string()); 18]
    );
    assert_eq!(u32s(&probes, "trial_id")[..7], [0, 0, 0, 0, 0, 0, 1]);
    assert_eq!(u32s(&probes, "probe_index")[..7], [0, 1, 2, 3, 4, 5, 0]);
    let eps = f64s(&probes, "epsilon");
    assert!(eps[..4].iter().all(|e| e.is_finite()));
    // trial 0 converged at 3: probes 4, 5 are idle
    assert!(eps[4].is_nan() && eps[5].is_nan());
    let seg = probes[0].column_by_name("segment").unwrap();
    assert!(seg.is_valid(3) && seg.is_null(4));
    assert_eq!(seg.as_primitive::<Int32Type>().value(0), 0);
    let stamp = probes[0]
        .column_by_name("stamp_ns")
        .unwrap()
        .as_primitive::<Int64Type>()
        .value(0);
    assert!(stamp > 1_000_000_000);

    let (schema, segments) = read_table(&out, "segments");
    assert_eq!(
        schema.fields(),
        schemas::dataset::segments_schema().fields()
    );
    assert_eq!(u32s(&segments, "last_probe"), [3, 5, 3]);
    assert_eq!(u32s(&segments, "n_probes"), [4, 6, 4]);
    assert!((f64s(&segments, "epsilon_final")[0] - eps[3]).abs() < 1e-12);

    let (schema, trials) = read_table(&out, "trials");
    assert_eq!(schema.fields(), schemas::dataset::trials_schema().fields());
    assert_eq!(
        strings(&trials, "end_reason"),
        [
            Some("terminated".to_string()),
            Some("probe_limit".to_string()),
            Some("terminated".to_string())
        ]
    );
    assert_eq!(strings(&trials, "mu0_source")[0].as_deref(), Some("logged"));
    assert_eq!(
        strings(&trials, "object_label")[0].as_deref(),
        Some("cylinder")
    );
    assert_eq!(u32s(&trials, "n_probes"), [6, 6, 6]);

    let m = manifest(&out);
    assert_eq!(m.row_counts.probes, 18);
    assert_eq!(m.sources.len(), 1);
    let s = &m.sources[0];
    // Issue 17.6: the path is relative to the dataset directory.
    assert!(Path::new(&s.path).is_relative(), "{}", s.path);
    assert_eq!(
        out.join(&s.path).canonicalize().unwrap(),
        bag.canonicalize().unwrap()
    );
    assert_eq!(s.session, "native-s1-0000");
    assert!(!s.partial);
    let file = bag.join("native-s1-0000_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    assert_eq!(s.size, bytes.len() as u64);
    assert_eq!(
        s.sha256,
        sha256_hex(format!("{}\n", sha256_hex(&bytes)).as_bytes())
    );
    let record = m.metadata_of(s).expect("the session's metadata record");
    assert_eq!(record["controller"]["delta"], 0.01);
    assert_eq!(
        s.metadata.as_deref(),
        Some(schemas::dataset::metadata_key(record).as_str())
    );
    assert_eq!(m.metadata.len(), 1);
    assert_eq!(s.files, [sha256_hex(&bytes)]);
    assert_eq!(s.rows.probes, 18);
    // The layout of docs/design.md §4, and no temporaries left.
    let names: Vec<String> = files(&out, true).into_keys().collect();
    let part = schemas::dataset::part_name("native-s1-0000", &s.sha256);
    assert_eq!(
        names,
        [
            ".lock".to_string(),
            "manifest.json".into(),
            format!("probes/{part}"),
            format!("segments/{part}"),
            format!("trials/{part}"),
        ]
    );
}

#[test]
fn reingest_is_a_noop_and_new_sources_merge_sorted() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b.mcap");
    let a = tmp.path().join("a.mcap");
    simple_bag(&b, 0..2);
    simple_bag(&a, 0..3);
    let out = tmp.path().join("ds");
    ingest_one(&b, &out).unwrap();
    let before = tree(&out);
    let again = ingest_one(&b, &out).unwrap();
    assert_eq!(again.skipped, std::slice::from_ref(&b));
    assert_eq!(again.rows_added.probes, 0);
    assert_eq!(tree(&out), before);

    let report = ingest::ingest(&[a.clone(), b.clone()], &out, &opts()).unwrap();
    assert_eq!(report.skipped, std::slice::from_ref(&b));
    assert_eq!(report.rows_added.trials, 3);
    let (_, trials) = read_table(&out, "trials");
    let sessions: Vec<_> = strings(&trials, "session").into_iter().flatten().collect();
    assert_eq!(sessions, ["a", "a", "a", "b", "b"]);
    assert_eq!(u32s(&trials, "trial_id"), [0, 1, 2, 0, 1]);
    let m = manifest(&out);
    assert_eq!(m.row_counts.trials, 5);
    assert_eq!(
        m.sources
            .iter()
            .map(|s| s.session.as_str())
            .collect::<Vec<_>>(),
        ["a", "b"],
        "sources are sorted by session"
    );
    // Issue 14: the metadata record both recordings carry is kept once, added by two ingests.
    assert_eq!(m.metadata.len(), 1);
    assert!(
        m.sources
            .iter()
            .all(|s| s.metadata.as_ref() == m.metadata.keys().next())
    );

    // The same dataset from one call, in either order: the same tables.
    for order in [[a.clone(), b.clone()], [b.clone(), a.clone()]] {
        let out2 = tmp
            .path()
            .join(format!("ds-{}", order[0].display()).replace('/', "_"));
        ingest::ingest(&order, &out2, &opts()).unwrap();
        for table in ["probes", "segments", "trials"] {
            assert_eq!(
                read_table(&out, table).1,
                read_table(&out2, table).1,
                "{table}"
            );
        }
    }
}

#[test]
fn two_recordings_with_one_session_name_are_an_error_naming_both() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("x")).unwrap();
    std::fs::create_dir(tmp.path().join("y")).unwrap();
    let first = tmp.path().join("x/run.mcap");
    let second = tmp.path().join("y/run.mcap");
    simple_bag(&first, 0..1);
    simple_bag(&second, 0..2);
    let out = tmp.path().join("ds");
    let err = ingest::ingest(&[first.clone(), second.clone()], &out, &opts()).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::SessionConflict { .. }), "{msg}");
    assert!(
        msg.contains("x/run.mcap") && msg.contains("y/run.mcap"),
        "{msg}"
    );
    // and against the manifest
    ingest_one(&first, &out).unwrap();
    let err = ingest_one(&second, &out).unwrap_err();
    assert!(matches!(err, Error::SessionConflict { .. }), "{err}");
}

/// Issue 17.18: a recording changed in place and ingested again was refused as "S/x and S/x
/// are different recordings"; the message says that the recording of that path changed.
#[test]
fn finding_18_a_recording_changed_since_ingest_is_named_once() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("run.mcap");
    simple_bag(&path, 0..1);
    let out = tmp.path().join("ds");
    ingest_one(&path, &out).unwrap();
    std::fs::remove_file(&path).unwrap();
    simple_bag(&path, 0..2);
    let err = ingest_one(&path, &out).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::SessionConflict { .. }), "{msg}");
    assert_eq!(msg.matches("run.mcap").count(), 1, "{msg}");
    assert!(
        msg.contains("sha256 changed since it was ingested"),
        "{msg}"
    );
}

#[test]
fn a_truncated_recording_keeps_its_complete_trials() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("cut.mcap");
    let mut r = Rec::create(&path, RecordOptions::default().with_chunk_size(2048));
    for id in 0..8 {
        r.trial(id, 8, Some(4), 0.2);
    }
    r.finish();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let cut = chunk.chunk_start_offset + chunk.chunk_length / 2;
    std::fs::write(&path, &bytes[..cut as usize]).unwrap();

    let out = tmp.path().join("ds");
    let report = ingest_one(&path, &out).unwrap();
    let (_, trials) = read_table(&out, "trials");
    let ids = u32s(&trials, "trial_id");
    assert!(!ids.is_empty() && ids.len() < 8, "{ids:?}");
    assert_eq!(ids, (0..ids.len() as u32).collect::<Vec<_>>());
    assert!(u32s(&trials, "n_probes").iter().all(|&n| n == 8));
    assert!(strings(&trials, "end_reason").iter().all(|r| r.is_some()));
    let s = &report.added[0];
    assert!(s.entry.partial);
    assert!(
        s.entry.warnings.iter().any(|w| w.contains("dropped")),
        "{:?}",
        s.entry.warnings
    );
    assert!(manifest(&out).sources[0].partial);

    let strict_out = tmp.path().join("strict");
    let err = ingest::ingest(
        std::slice::from_ref(&path),
        &strict_out,
        &opts().with_strict(true),
    )
    .unwrap_err();
    assert!(matches!(err, Error::Damaged { .. }), "{err}");
    assert!(err.to_string().contains("cut.mcap"), "{err}");
    assert!(!strict_out.join("manifest.json").exists());
}

/// A cut before or inside any chunk drops exactly the trials still open when that chunk began:
/// every message before it is whole. Regression: the lost stretch began at the last whole
/// message, so a trial whose ENDED was that message was dropped too.
#[test]
fn a_truncation_drops_exactly_the_trials_open_at_the_cut_chunk() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full.mcap");
    // The first chunk size (the writer is deterministic) at which some chunk ends with a
    // trial's ENDED: the regression's case.
    let (bytes, spans, chunks) = (512..4096)
        .step_by(16)
        .find_map(|chunk_size| {
            let mut r = Rec::create(&full, RecordOptions::default().with_chunk_size(chunk_size));
            for id in 0..12 {
                r.trial(id, 3 + id % 5, Some(2), 0.2);
            }
            let spans = r.finish();
            let bytes = std::fs::read(&full).unwrap();
            std::fs::remove_file(&full).unwrap();
            let chunks = mcap::Summary::read(&bytes).unwrap().unwrap().chunk_indexes;
            let ends_a_trial = |c: &mcap::records::ChunkIndex| {
                spans.values().any(|&(_, end)| end == c.message_end_time)
            };
            let n = chunks.len();
            (n >= 4 && chunks[..n - 1].iter().any(ends_a_trial)).then_some((bytes, spans, chunks))
        })
        .expect("some chunk size puts a chunk boundary right after an ENDED");
    for (k, chunk) in chunks.iter().enumerate().skip(1) {
        let expected: Vec<u32> = spans
            .iter()
            .filter(|(_, (_, end))| *end < chunk.message_start_time)
            .map(|(&id, _)| id)
            .collect();
        // Before the chunk (a crash between whole chunks), inside its record prefix, inside it.
        let start = chunk.chunk_start_offset;
        for cut in [start, start + 5, start + chunk.chunk_length / 2] {
            let path = tmp.path().join(format!("cut-{cut}.mcap"));
            std::fs::write(&path, &bytes[..cut as usize]).unwrap();
            let out = tmp.path().join(format!("ds-{cut}"));
            let report = match ingest_one(&path, &out) {
                Ok(report) => report,
                // A cut that leaves no message at all is refused, not an empty dataset.
                Err(Error::NothingDecoded { .. }) if expected.is_empty() => {
                    assert!(!out.exists(), "cut at {cut}: nothing written");
                    continue;
                }
                Err(e) => panic!("cut at {cut}: {e}"),
            };
            let (_, trials) = read_table(&out, "trials");
            assert_eq!(
                u32s(&trials, "trial_id"),
                expected,
                "cut at {cut}, chunk {k}"
            );
            assert!(report.added[0].entry.partial, "cut at {cut}");
        }
    }
}

#[test]
fn a_damaged_chunk_drops_every_trial_it_overlaps() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("damaged.mcap");
    let mut r = Rec::create(&path, RecordOptions::default().with_chunk_size(3000));
    for id in 0..10 {
        r.trial(id, 8, Some(4), 0.2);
    }
    let spans = r.finish();
    let mut bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() >= 5);
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let at = (chunk.chunk_start_offset + chunk.chunk_length - 20) as usize;
    bytes[at] ^= 0xff;
    bytes[at - 7] ^= 0x55;
    std::fs::write(&path, &bytes).unwrap();

    let out = tmp.path().join("ds");
    let report = ingest_one(&path, &out).unwrap();
    let (_, trials) = read_table(&out, "trials");
    let kept = u32s(&trials, "trial_id");
    let overlaps =
        |&(a, b): &(u64, u64)| a <= chunk.message_end_time && chunk.message_start_time <= b;
    let expected: Vec<u32> = spans
        .iter()
        .filter(|(_, span)| !overlaps(span))
        .map(|(&id, _)| id)
        .collect();
    assert!(expected.len() < 10);
    assert_eq!(kept, expected);
    let (_, probes) = read_table(&out, "probes");
    assert_eq!(
        probes.iter().map(|b| b.num_rows()).sum::<usize>(),
        kept.len() * 8
    );
    assert!(report.added[0].entry.partial);
}

#[test]
fn no_graspbag_topics_is_an_error_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("camera.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let ch = rec
        .add_channel("/camera/image", "sensor_msgs/msg/Image", "uint8[] data\n")
        .unwrap();
    rec.write(ch, 1, 1, &[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
    rec.finish().unwrap();
    let err = ingest_one(&path, &tmp.path().join("ds")).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::NoTopics { .. }), "{msg}");
    for needle in [PROBE, CONTROLLER, TRIAL, "camera.mcap", "/camera/image"] {
        assert!(msg.contains(needle), "{needle} not in {msg}");
    }
}

#[test]
fn topics_are_configurable() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("renamed.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let ch = rec
        .add_message_channel::<TactileProbe>("/hand/probe")
        .unwrap();
    rec.write(ch, 5, 5, &probe_msg(3, 0).to_cdr()).unwrap();
    rec.finish().unwrap();
    let out = tmp.path().join("ds");
    let err = ingest_one(&path, &out).unwrap_err();
    assert!(matches!(err, Error::NoTopics { .. }));
    let report = ingest::ingest(
        std::slice::from_ref(&path),
        &out,
        &opts().with_topics(schemas::topics::Topics {
            probe: "/hand/probe".into(),
            ..schemas::topics::Topics::default()
        }),
    )
    .unwrap();
    assert_eq!(report.rows_added.probes, 1);
    assert_eq!(report.rows_added.trials, 1);
}

/// Issue 17.14: `--topic-controller /nope` (even with `--strict`) ingested with exit 0 and an
/// empty segments table, and the corrected command was then refused as "already in the
/// dataset". A named topic the recording lacks is an error naming it and listing the
/// recording's topics, and nothing is written, so the corrected command ingests.
#[test]
fn finding_14_a_named_topic_the_recording_lacks_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("run.mcap");
    simple_bag(&path, 0..2);
    let out = tmp.path().join("ds");
    for strict in [false, true] {
        let typo = opts()
            .with_strict(strict)
            .with_topics(schemas::topics::Topics {
                controller: "/nope".into(),
                ..schemas::topics::Topics::default()
            });
        let err = ingest::ingest(std::slice::from_ref(&path), &out, &typo).unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(&err, Error::NoSuchTopic { topic, .. } if topic == "/nope"),
            "{msg}"
        );
        for needle in ["run.mcap", "\"/nope\"", PROBE, CONTROLLER, TRIAL] {
            assert!(msg.contains(needle), "{needle} not in {msg}");
        }
        assert!(!out.join("manifest.json").exists(), "nothing written");
    }
    let report = ingest_one(&path, &out).unwrap();
    assert_eq!(report.rows_added.trials, 2);
}

/// TactileProbe as an older robot recorded it: no `probe_index`.
fn probe_without_index() -> String {
    let own = "std_msgs/Header header\nuint32 trial_id\ngraspbag_msgs/Contact[] contacts\n";
    schemas::msgs::schema_text_of(TactileProbe::TYPE_NAME, own).unwrap()
}

#[test]
fn a_schema_lacking_a_needed_field_is_an_error_naming_topic_type_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("old.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let ch = rec
        .add_channel(PROBE, TactileProbe::TYPE_NAME, &probe_without_index())
        .unwrap();
    rec.write(ch, 5, 5, &[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
    rec.finish().unwrap();
    let err = ingest_one(&path, &tmp.path().join("ds")).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::Schema { .. }), "{msg}");
    for needle in [
        PROBE,
        "graspbag_msgs/msg/TactileProbe",
        "probe_index",
        "old.mcap",
    ] {
        assert!(msg.contains(needle), "{needle} not in {msg}");
    }
}

#[test]
fn a_schema_with_extra_fields_decodes_with_one_warning_per_topic() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("newer.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let text = TactileProbe::schema_text().replacen(
        "graspbag_msgs/Contact[] contacts",
        "graspbag_msgs/Contact[] contacts\nuint8 quality",
        1,
    );
    assert_ne!(text, TactileProbe::schema_text());
    let ch = rec
        .add_channel(PROBE, TactileProbe::TYPE_NAME, &text)
        .unwrap();
    for k in 0..3 {
        let mut w = CdrWriter::new(Endianness::Little);
        probe_msg(1, k).write_fields(&mut w);
        w.write_u8(9);
        rec.write(ch, 10 + k as u64, 10, &w.finish()).unwrap();
    }
    rec.finish().unwrap();
    let out = tmp.path().join("ds");
    let report = ingest_one(&path, &out).unwrap();
    assert_eq!(report.rows_added.probes, 3);
    let warnings: Vec<String> = report.warnings().collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("quality") && warnings[0].contains(PROBE));
    let (_, probes) = read_table(&out, "probes");
    assert_eq!(u32s(&probes, "probe_index"), [0, 1, 2]);
}

#[test]
fn unrelated_topics_are_never_decoded() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("robot.mcap");
    let mut r = Rec::new(&path);
    // A topic whose schema would not even parse, and whose payloads are junk.
    let junk = r
        .rec
        .add_channel(
            "/camera/image",
            "sensor_msgs/msg/Image",
            "this is not a schema !!",
        )
        .unwrap();
    for i in 0..50 {
        r.rec.write(junk, 500 + i, 500 + i, &[0xde, 0xad]).unwrap();
    }
    r.trial(0, 4, Some(2), 0.1);
    r.finish();
    let report = ingest_one(&path, &tmp.path().join("ds")).unwrap();
    assert_eq!(report.rows_added.probes, 4);
    assert_eq!(report.warnings().count(), 0);
}

#[test]
fn duplicates_out_of_order_times_and_reused_ids() {
    let tmp = tempfile::tempdir().unwrap();
    // Every message logged twice, and log times running backwards.
    let path = tmp.path().join("messy.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let probe = rec.add_message_channel::<TactileProbe>(PROBE).unwrap();
    let ctl = rec
        .add_message_channel::<ControllerEvent>(CONTROLLER)
        .unwrap();
    let act = ControllerEvent {
        header: Header::default(),
        trial_id: 2,
        probe_index: 0,
        event: ControllerEvent::ACTIVATED,
        contact_set: "T12".into(),
    };
    let mut t = 1_000_000;
    for k in (0..5).rev() {
        for _ in 0..2 {
            rec.write(probe, t, t, &probe_msg(2, k).to_cdr()).unwrap();
            t -= 10;
        }
    }
    rec.write(ctl, t, t, &act.to_cdr()).unwrap();
    rec.write(ctl, t + 3, t + 3, &act.to_cdr()).unwrap();
    rec.finish().unwrap();
    let out = tmp.path().join("ds");
    let report = ingest_one(&path, &out).unwrap();
    assert_eq!(report.rows_added.probes, 5);
    assert_eq!(report.rows_added.segments, 1);
    let (_, probes) = read_table(&out, "probes");
    assert_eq!(u32s(&probes, "probe_index"), [0, 1, 2, 3, 4]);
    let dots = f64s(&probes, "epsilon_dot");
    assert!(dots[0].is_nan() && dots[1..].iter().all(|d| d.is_finite()));

    // The same probe index with other contents: an error naming the trial.
    let path = tmp.path().join("reused.mcap");
    let mut rec = Recorder::create(&path, RecordOptions::default()).unwrap();
    let probe = rec.add_message_channel::<TactileProbe>(PROBE).unwrap();
    let mut m = probe_msg(7, 1);
    rec.write(probe, 1, 1, &m.to_cdr()).unwrap();
    m.contacts[0].normal_force = 0.09;
    rec.write(probe, 2, 2, &m.to_cdr()).unwrap();
    rec.finish().unwrap();
    let err = ingest_one(&path, &tmp.path().join("ds2")).unwrap_err();
    assert!(
        matches!(err, Error::ProbeTwice { trial_id: 7, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("trial 7"), "{err}");
}

#[test]
fn the_same_trial_ids_in_two_recordings_are_told_apart_by_session() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("robot-a");
    let b = tmp.path().join("robot-b");
    simple_bag(&a, 0..2);
    let mut r = Rec::new(&b);
    r.trial(0, 3, None, 0.5);
    r.trial(1, 3, None, 0.5);
    r.finish();
    let out = tmp.path().join("ds");
    let report = ingest::ingest(&[b, a], &out, &opts()).unwrap();
    assert_eq!(report.rows_added.trials, 4);
    let (_, trials) = read_table(&out, "trials");
    assert_eq!(u32s(&trials, "trial_id"), [0, 1, 0, 1]);
    assert_eq!(u32s(&trials, "n_probes"), [6, 6, 3, 3]);
}

#[test]
fn measured_mu0_when_the_log_has_none() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("robot.mcap");
    let mut r = Rec::new(&path);
    r.started(0);
    r.controller(0, 0, ControllerEvent::ACTIVATED, "T12");
    for k in 0..3 {
        r.probe(0, k);
    }
    r.ended(0, f64::NAN, "terminated");
    r.started(1);
    r.controller(1, 0, ControllerEvent::ACTIVATED, "T12");
    r.probe(1, 0);
    r.ended(1, f64::NAN, "aborted");
    r.finish();
    let out = tmp.path().join("ds");
    ingest_one(&path, &out).unwrap();
    let (_, trials) = read_table(&out, "trials");
    assert_eq!(
        strings(&trials, "mu0_source"),
        [Some("measured".to_string()), Some("logged".to_string())]
    );
    let mu0 = f64s(&trials, "mu0");
    let expected = grasp::mu0::mu0(
        &contacts(2)
            .iter()
            .map(|c| {
                grasp::contact::ContactPoint::new(
                    grasp::math::Point::new(c.position.x, c.position.y, c.position.z),
                    grasp::math::Vector::new(c.normal.x, c.normal.y, c.normal.z),
                )
            })
            .collect::<Vec<_>>(),
    )
    .unwrap()
    .unwrap_or(f64::INFINITY);
    assert!((mu0[0] - expected).abs() < 1e-9, "{} vs {expected}", mu0[0]);
    assert!(mu0[1].is_nan());
    let score = f64s(&trials, "score");
    assert!((score[0] - grasp::mu0::score(Some(expected).filter(|m| m.is_finite()))).abs() < 1e-9);
}

#[test]
fn bad_normals_keep_the_probe_with_nan_epsilon() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad.mcap");
    let mut r = Rec::new(&path);
    r.controller(0, 0, ControllerEvent::ACTIVATED, "T1");
    for (k, n) in [
        [f64::NAN, 0.0, 0.0],
        [f64::NEG_INFINITY, 0.0, 0.0],
        [0.0; 3],
        [1.0, 0.0, 0.0],
    ]
    .into_iter()
    .enumerate()
    {
        let mut m = r.probe_msg(0, k as u32);
        m.contacts[1].normal = Vector3 {
            x: n[0],
            y: n[1],
            z: n[2],
        };
        r.put(r.ch.probe, 0, &m.to_cdr());
    }
    r.finish();
    let out = tmp.path().join("ds");
    ingest_one(&path, &out).unwrap();
    let (_, probes) = read_table(&out, "probes");
    let eps = f64s(&probes, "epsilon");
    assert_eq!(eps.len(), 4);
    assert!(eps[..3].iter().all(|e| e.is_nan()));
    assert!(eps[3].is_finite());
}

#[test]
fn missing_recording_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let missing: PathBuf = tmp.path().join("nope.mcap");
    let err = ingest::ingest(&[missing], &tmp.path().join("ds"), &opts()).unwrap_err();
    assert!(err.to_string().contains("nope.mcap"), "{err}");
    assert!(!tmp.path().join("ds").join("manifest.json").exists());
}

#[test]
fn the_rosbags_written_fixture_ingests() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/rosbags/rosbags_session");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let report = ingest_one(&bag, &out).unwrap();
    assert_eq!(report.warnings().count(), 0);
    assert_eq!(report.row_counts.trials, 5);
    let (_, trials) = read_table(&out, "trials");
    assert_eq!(
        strings(&trials, "object_label"),
        ["cylinder", "cube", "prism", "mesh", ""].map(|s| Some(s.to_string()))
    );
    assert_eq!(
        strings(&trials, "mu0_source"),
        ["logged", "logged", "logged", "logged", "measured"].map(|s| Some(s.to_string()))
    );
    let mu0 = f64s(&trials, "mu0");
    assert_eq!(mu0[1], f64::INFINITY);
    assert!(mu0[3].is_nan() && mu0[4].is_finite());
    assert_eq!(u32s(&trials, "n_probes")[2], 50);
    let (_, probes) = read_table(&out, "probes");
    assert_eq!(
        probes.iter().map(|b| b.num_rows()).sum::<usize>() as u64,
        report.row_counts.probes
    );
    assert_eq!(manifest(&out).sources[0].session, "rosbags_session");
}

/// The child half of [`kill_9_mid_write_leaves_the_previous_dataset`]: ingests when told to.
#[test]
fn kill_9_child() {
    if let Ok(args) = std::env::var("GRASPBAG_TEST_KILL9_CHILD") {
        let (out, rec) = args.split_once('\n').unwrap();
        let _ = ingest::ingest(&[PathBuf::from(rec)], Path::new(out), &opts());
    }
}

#[test]
fn kill_9_mid_write_leaves_the_previous_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let small = tmp.path().join("small.mcap");
    simple_bag(&small, 0..2);
    let big = tmp.path().join("big.mcap");
    let mut r = Rec::new(&big);
    for id in 0..3000 {
        r.trial(id, 50, None, 0.3);
    }
    r.finish();
    let out = tmp.path().join("ds");
    ingest_one(&small, &out).unwrap();
    let before = files(&out, false);

    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "kill_9_child", "--nocapture", "--test-threads=1"])
        .env(
            "GRASPBAG_TEST_KILL9_CHILD",
            format!("{}\n{}", out.display(), big.display()),
        )
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let mut killed = false;
    while started.elapsed() < std::time::Duration::from_secs(60) {
        let temp_seen = files(&out, true)
            .keys()
            .any(|f| f.contains(".graspbag-tmp-"));
        if temp_seen {
            child.kill().unwrap(); // SIGKILL
            killed = true;
            break;
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_micros(200));
    }
    child.wait().unwrap();
    let m = manifest(&out);
    if killed && m.sources.len() == 1 {
        // Killed before the commit: the previous dataset, byte for byte.
        assert_eq!(files(&out, false), before);
    } else {
        // The child won the race and committed: the whole new dataset.
        assert_eq!(m.sources.len(), 2);
        assert_eq!(m.row_counts.trials, 3002);
    }
    // The next ingest cleans up whatever the kill left and completes.
    ingest_one(&big, &out).unwrap();
    let m = manifest(&out);
    assert_eq!(m.row_counts.trials, 3002);
    assert_eq!(m.row_counts.probes, 12 + 150_000);
    let hidden: Vec<String> = files(&out, true)
        .into_keys()
        .filter(|f| f != ".lock" && f.split('/').any(|c| c.starts_with('.')))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
}

#[test]
fn a_trial_spanning_two_files_of_a_split_bag_is_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("split");
    std::fs::create_dir(&dir).unwrap();
    let first = tmp.path().join("split_0.mcap");
    let second = tmp.path().join("split_1.mcap");
    let mut r = Rec::new(&first);
    r.trial(0, 4, Some(2), 0.2);
    r.started(1);
    r.controller(1, 0, ControllerEvent::ACTIVATED, "T2");
    for k in 0..3 {
        r.probe(1, k);
    }
    let t = r.t;
    r.finish();
    let mut r = Rec::new(&second);
    r.t = t;
    for k in 3..6 {
        r.probe(1, k);
    }
    r.ended(1, 0.4, "probe_limit");
    r.trial(2, 2, None, 0.6);
    r.finish();
    for f in [&first, &second] {
        std::fs::rename(f, dir.join(f.file_name().unwrap())).unwrap();
    }
    let yaml = "rosbag2_bagfile_information:
  version: 8
  storage_identifier: \"mcap\"
  duration:
    nanoseconds: 1
  starting_time:
    nanoseconds_since_epoch: 1000000000
  message_count: 0
  topics_with_message_count: []
  compression_format: \"\"
  compression_mode: \"\"
  relative_file_paths:
    - \"split_0.mcap\"
    - \"split_1.mcap\"
  files:
    - path: \"split_0.mcap\"
      starting_time:
        nanoseconds_since_epoch: 1000000000
      duration:
        nanoseconds: 1
      message_count: 0
    - path: \"split_1.mcap\"
      starting_time:
        nanoseconds_since_epoch: 1000000000
      duration:
        nanoseconds: 1
      message_count: 0
  custom_data: {}
  ros_distro: \"iron\"
";
    std::fs::write(dir.join("metadata.yaml"), yaml).unwrap();
    let out = tmp.path().join("ds");
    let report = ingest_one(&dir, &out).unwrap();
    assert_eq!(report.rows_added.trials, 3);
    let (_, trials) = read_table(&out, "trials");
    assert_eq!(u32s(&trials, "n_probes"), [4, 6, 2]);
    assert_eq!(
        strings(&trials, "end_reason")[1].as_deref(),
        Some("probe_limit")
    );
    let (_, segments) = read_table(&out, "segments");
    assert_eq!(u32s(&segments, "last_probe"), [2, 5, 1]);
    let s = &manifest(&out).sources[0];
    assert_eq!(s.session, "split");
    let a = std::fs::read(dir.join("split_0.mcap")).unwrap();
    let b = std::fs::read(dir.join("split_1.mcap")).unwrap();
    assert_eq!(s.size, (a.len() + b.len()) as u64);
    assert_eq!(
        s.sha256,
        sha256_hex(format!("{}\n{}\n", sha256_hex(&a), sha256_hex(&b)).as_bytes())
    );
}

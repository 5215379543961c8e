//! Tests of offline learning's readers on small tables written here.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, RecordBatch, StringArray, UInt32Array,
};
use arrow_schema::{Field, Schema};
use grasp::contact::ContactSet;
use grasp::trial::{Action, EndReason, Observation};
use parquet::arrow::ArrowWriter;
use schemas::dataset::{MANIFEST_FILE, Manifest, RowCounts, SourceEntry, TableKind};

use super::logged::{ProbeReading, steps_of};
use super::*;
use crate::model::{FitSettings, MergeSettings};

/// Writes `table` of session "s" as the given columns (a subset of §4's: the reader needs no
/// more), as the dataset's one part of it, and the manifest that names it.
fn write(dir: &Path, table: TableKind, columns: Vec<(&str, ArrayRef)>) {
    let schema = Schema::new(
        columns
            .iter()
            .map(|(n, a)| Field::new(*n, a.data_type().clone(), true))
            .collect::<Vec<_>>(),
    );
    let batch = RecordBatch::try_new(
        Arc::new(schema),
        columns.into_iter().map(|(_, a)| a).collect(),
    )
    .unwrap();
    let mut manifest = Manifest::read(dir).unwrap().unwrap_or_default();
    if manifest.sources.is_empty() {
        manifest.sources.push(SourceEntry {
            path: "s.mcap".into(),
            session: "s".into(),
            size: 0,
            sha256: "0".repeat(64),
            files: vec!["0".repeat(64)],
            topics: Default::default(),
            partial: false,
            warnings: Vec::new(),
            metadata: None,
            rows: RowCounts::default(),
        });
    }
    let rows = batch.num_rows() as u64;
    let counts = &mut manifest.sources[0].rows;
    match table {
        TableKind::Probes => counts.probes = rows,
        TableKind::Segments => counts.segments = rows,
        TableKind::Trials => counts.trials = rows,
    }
    manifest.row_counts = *counts;
    std::fs::create_dir_all(dir.join(table.name())).unwrap();
    let f = File::create(part(dir, table)).unwrap();
    let mut w = ArrowWriter::try_new(f, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    std::fs::write(dir.join(MANIFEST_FILE), manifest.to_json()).unwrap();
}

/// The part of session "s" in `table`.
fn part(dir: &Path, table: TableKind) -> std::path::PathBuf {
    dir.join(table.name())
        .join(schemas::dataset::part_name("s", &"0".repeat(64)))
}

fn strs(v: &[Option<&str>]) -> ArrayRef {
    Arc::new(StringArray::from(v.to_vec()))
}
fn u32s(v: &[u32]) -> ArrayRef {
    Arc::new(UInt32Array::from(v.to_vec()))
}
fn i32s(v: &[Option<i32>]) -> ArrayRef {
    Arc::new(Int32Array::from(v.to_vec()))
}
fn f64s(v: &[f64]) -> ArrayRef {
    Arc::new(Float64Array::from(v.to_vec()))
}
fn bools(v: &[bool]) -> ArrayRef {
    Arc::new(BooleanArray::from(v.to_vec()))
}

/// Two trials of session "s": trial 0 runs T1 (probes 0–3, converged at 3) then T12
/// (probes 4–5, converged at 5, terminated); trial 1 runs 12 from probe 1 (probe 0 outside
/// every segment) and is aborted; trial 2 has no ENDED.
fn dataset() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1, 2])),
            ("object_label", strs(&[Some("cube"), Some(""), None])),
            ("n_probes", u32s(&[6, 3, 1])),
            (
                "end_reason",
                strs(&[Some("terminated"), Some("aborted"), None]),
            ),
            ("score", f64s(&[0.9, f64::NAN, f64::NAN])),
        ],
    );
    write(
        d,
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s"); 4])),
            ("trial_id", u32s(&[0, 0, 1, 2])),
            ("segment", i32s(&[Some(0), Some(1), Some(0), Some(0)])),
            (
                "contact_set",
                strs(&[Some("T1"), Some("T12"), Some("12"), Some("T2")]),
            ),
            ("converged", bools(&[true, true, true, false])),
        ],
    );
    let nan = f64::NAN;
    write(
        d,
        TableKind::Probes,
        vec![
            ("session", strs(&[Some("s"); 10])),
            ("trial_id", u32s(&[0, 0, 0, 0, 0, 0, 1, 1, 1, 2])),
            ("probe_index", u32s(&[0, 1, 2, 3, 4, 5, 0, 1, 2, 0])),
            (
                "segment",
                i32s(&[
                    Some(0),
                    Some(0),
                    Some(0),
                    Some(0),
                    Some(1),
                    Some(1),
                    None,
                    Some(0),
                    Some(0),
                    Some(0),
                ]),
            ),
            (
                "contact_set",
                strs(&[
                    Some("T1"),
                    Some("T1"),
                    Some("T1"),
                    Some("T1"),
                    Some("T12"),
                    Some("T12"),
                    None,
                    Some("12"),
                    Some("12"),
                    Some("T2"),
                ]),
            ),
            (
                "epsilon",
                f64s(&[1.0, 0.6, 0.4, 0.395, 0.3, 0.295, nan, 0.5, 0.49, 0.7]),
            ),
            (
                "epsilon_dot",
                f64s(&[nan, -0.4, -0.2, -0.005, nan, -0.005, nan, nan, -0.01, nan]),
            ),
            (
                "converged",
                bools(&[
                    false, false, false, true, false, true, false, false, true, false,
                ]),
            ),
        ],
    );
    dir
}

#[test]
fn converged_segments_carry_their_finite_observations_and_labels() {
    let dir = dataset();
    let data = read_segments(dir.path()).unwrap();
    assert_eq!(
        data.counts,
        SegmentCounts {
            trials: 3,
            segments: 4,
            converged: 3,
            labelled: 2
        }
    );
    let s = &data.segments;
    assert_eq!(s.len(), 3);
    assert_eq!(s[0].controller, ContactSet::T1);
    assert_eq!(s[0].label.as_deref(), Some("cube"));
    assert_eq!(
        s[0].observations,
        vec![(0.6, -0.4), (0.4, -0.2), (0.395, -0.005)]
    );
    assert_eq!(s[1].observations, vec![(0.295, -0.005)]);
    assert_eq!(s[2].controller, ContactSet::F12);
    assert_eq!(s[2].label, None, "\"\" is unknown");
    assert_eq!(s[2].observations, vec![(0.49, -0.01)]);

    let report = fit_dataset(
        dir.path(),
        &FitSettings::default(),
        &MergeSettings::default(),
    )
    .unwrap();
    assert_eq!(report.models.counts.before, 1, "one segment has 3 pairs");
    assert_eq!(report.per_controller[&ContactSet::T1].before, 1);
    assert_eq!(report.per_controller[&ContactSet::T12].after, 0);
}

#[test]
fn the_logs_choices_are_read_back_by_2a() {
    let dir = dataset();
    let mut trials = Vec::new();
    let counts = for_each_logged_trial::<OfflineError>(dir.path(), |t| {
        trials.push(t);
        Ok(())
    })
    .unwrap();
    assert_eq!(
        counts,
        LogCounts {
            trials: 1,
            skipped: 2,
            probes: 6
        }
    );
    let actions: Vec<Option<Action>> = trials[0].steps.iter().map(|s| s.1).collect();
    assert_eq!(
        actions,
        [
            Some(Action::Keep),
            Some(Action::Keep),
            Some(Action::Keep),
            Some(Action::Switch(ContactSet::T12)),
            Some(Action::Keep),
            Some(Action::Terminate),
        ]
    );
    assert!(trials[0].steps[3].0.converged);
    assert_eq!(trials[0].label.as_deref(), Some("cube"));
}

#[test]
fn the_last_probe_asks_no_action() {
    let row = |k, converged| ProbeReading {
        probe_index: k,
        in_segment: Some((
            0,
            Observation {
                probe_index: k,
                contact_set: ContactSet::T2,
                epsilon: 0.1,
                epsilon_dot: -0.001,
                converged,
            },
        )),
        log: None,
    };
    let steps = steps_of(
        vec![row(48, false), row(49, true)],
        Some(EndReason::Terminated),
    );
    assert_eq!(steps[0].1, Some(Action::Keep));
    assert_eq!(steps[1].1, None);
    let steps = steps_of(vec![row(7, false)], Some(EndReason::ProbeLimit));
    assert_eq!(steps[0].1, None);
}

#[test]
fn errors_name_the_file_and_the_column() {
    let dir = dataset();
    // A missing table.
    std::fs::remove_file(part(dir.path(), TableKind::Segments)).unwrap();
    let e = read_segments(dir.path()).unwrap_err().to_string();
    assert!(e.contains("segments/s-") && e.contains("missing"), "{e}");
    // A retyped column.
    write(
        dir.path(),
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s")])),
            ("trial_id", u32s(&[0])),
            ("segment", u32s(&[0])),
            ("contact_set", strs(&[Some("T1")])),
            ("converged", bools(&[true])),
        ],
    );
    let e = read_segments(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("segments/s-") && e.contains("column segment") && e.contains("int32"),
        "{e}"
    );
    // A missing column.
    write(
        dir.path(),
        TableKind::Trials,
        vec![("session", strs(&[Some("s")])), ("trial_id", u32s(&[0]))],
    );
    let e = read_segments(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("trials/s-") && e.contains("column object_label"),
        "{e}"
    );
}

#[test]
fn a_bad_value_names_its_row() {
    let dir = dataset();
    write(
        dir.path(),
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 0])),
            ("segment", i32s(&[Some(0), Some(1)])),
            ("contact_set", strs(&[Some("T1"), Some("T3")])),
            ("converged", bools(&[true, true])),
        ],
    );
    let e = read_segments(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("row 1") && e.contains("contact_set") && e.contains("T3"),
        "{e}"
    );
}

/// Rewrites the dataset's trials table with `scores` for trials 0, 1, 2.
fn with_scores(dir: &Path, scores: [f64; 3]) {
    write(
        dir,
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1, 2])),
            ("object_label", strs(&[Some("cube"), Some(""), None])),
            ("n_probes", u32s(&[6, 3, 1])),
            (
                "end_reason",
                strs(&[Some("terminated"), Some("aborted"), None]),
            ),
            ("score", f64s(&scores)),
        ],
    );
}

#[test]
fn finding_13_learning_refuses_scores_outside_0_1() {
    let dir = dataset();
    for bad in [5.0, -3.0, 1e308, f64::INFINITY] {
        with_scores(dir.path(), [0.9, bad, f64::NAN]);
        let e = for_each_logged_trial::<OfflineError>(dir.path(), |_| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("trials/s-") && e.contains("row 1") && e.contains("column score"),
            "{e}"
        );
        assert!(
            read_segments(dir.path()).is_err(),
            "fit reads the trials too"
        );
    }
    with_scores(dir.path(), [1.0, 0.0, f64::NAN]);
    for_each_logged_trial::<OfflineError>(dir.path(), |_| Ok(())).unwrap();
}

#[test]
fn finding_15_empty_datasets_are_nothing_to_fit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        TableKind::Trials,
        vec![
            ("session", strs(&[])),
            ("trial_id", u32s(&[])),
            ("object_label", strs(&[])),
            ("n_probes", u32s(&[])),
            ("end_reason", strs(&[])),
            ("score", f64s(&[])),
        ],
    );
    write(
        d,
        TableKind::Segments,
        vec![
            ("session", strs(&[])),
            ("trial_id", u32s(&[])),
            ("segment", i32s(&[])),
            ("contact_set", strs(&[])),
            ("converged", bools(&[])),
        ],
    );
    write(
        d,
        TableKind::Probes,
        vec![
            ("session", strs(&[])),
            ("trial_id", u32s(&[])),
            ("probe_index", u32s(&[])),
            ("segment", i32s(&[])),
            ("contact_set", strs(&[])),
            ("epsilon", f64s(&[])),
            ("epsilon_dot", f64s(&[])),
            ("converged", bools(&[])),
        ],
    );
    let e = fit_dataset(d, &FitSettings::default(), &MergeSettings::default()).unwrap_err();
    assert!(matches!(e, OfflineError::Empty { .. }), "{e}");
    assert!(e.to_string().contains("nothing to fit"), "{e}");
    // Converged segments, but none with enough observations.
    let dir = dataset();
    let fit = FitSettings::default().with_min_observations(50);
    let e = fit_dataset(dir.path(), &fit, &MergeSettings::default()).unwrap_err();
    assert!(
        e.to_string().contains("nothing to fit: none of the 3"),
        "{e}"
    );
}

#[test]
fn finding_15_tables_must_refer_to_each_other() {
    let fit = |dir: &Path| read_segments(dir).map(|_| ()).unwrap_err().to_string();
    let learn = |dir: &Path| {
        for_each_logged_trial::<OfflineError>(dir, |_| Ok(()))
            .unwrap_err()
            .to_string()
    };
    // Probes of no trial: the trials table without trial 2.
    let dir = dataset();
    write(
        dir.path(),
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1])),
            ("object_label", strs(&[Some("cube"), Some("")])),
            ("n_probes", u32s(&[6, 3])),
            ("end_reason", strs(&[Some("terminated"), Some("aborted")])),
            ("score", f64s(&[0.9, f64::NAN])),
        ],
    );
    for e in [fit(dir.path()), learn(dir.path())] {
        assert!(
            e.contains("segments/s-0000000000000000.parquet: row 3")
                && e.contains("trial s/2 has no row"),
            "{e}"
        );
    }
    // A segment no probe names, and a probe in a segment the segments table lacks.
    let dir = dataset();
    write(
        dir.path(),
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s"); 5])),
            ("trial_id", u32s(&[0, 0, 0, 1, 2])),
            (
                "segment",
                i32s(&[Some(0), Some(1), Some(2), Some(0), Some(0)]),
            ),
            (
                "contact_set",
                strs(&[Some("T1"), Some("T12"), Some("T2"), Some("12"), Some("T2")]),
            ),
            ("converged", bools(&[true, true, false, true, false])),
        ],
    );
    for e in [fit(dir.path()), learn(dir.path())] {
        assert!(
            e.contains("segments/s-0000000000000000.parquet: row 2")
                && e.contains("segment 2 of trial s/0 has no probe row"),
            "{e}"
        );
    }
    write(
        dir.path(),
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s"); 3])),
            ("trial_id", u32s(&[0, 0, 1])),
            ("segment", i32s(&[Some(0), Some(1), Some(0)])),
            ("contact_set", strs(&[Some("T1"), Some("T12"), Some("12")])),
            ("converged", bools(&[true, true, true])),
        ],
    );
    for e in [fit(dir.path()), learn(dir.path())] {
        assert!(
            e.contains("probes/s-0000000000000000.parquet: row 9")
                && e.contains("segment 0 of trial s/2 has no row"),
            "{e}"
        );
    }
    // A trial listed twice, and an n_probes that is not the trial's probe rows.
    let dir = dataset();
    write(
        dir.path(),
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1, 1])),
            ("object_label", strs(&[Some("cube"), Some(""), None])),
            ("n_probes", u32s(&[6, 3, 1])),
            (
                "end_reason",
                strs(&[Some("terminated"), Some("aborted"), None]),
            ),
            ("score", f64s(&[0.9, f64::NAN, f64::NAN])),
        ],
    );
    let e = fit(dir.path());
    assert!(e.contains("row 2") && e.contains("trial s/1 again"), "{e}");
    let dir = dataset();
    write(
        dir.path(),
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1, 2])),
            ("object_label", strs(&[Some("cube"), Some(""), None])),
            ("n_probes", u32s(&[6, 4, 1])),
            (
                "end_reason",
                strs(&[Some("terminated"), Some("aborted"), None]),
            ),
            ("score", f64s(&[0.9, f64::NAN, f64::NAN])),
        ],
    );
    for e in [fit(dir.path()), learn(dir.path())] {
        assert!(
            e.contains("trials/s-0000000000000000.parquet: row 1")
                && e.contains("n_probes 4 but 3 probe rows"),
            "{e}"
        );
    }
}

/// Rewrites `table`'s part with session `other` at `row`.
fn with_session_at(dir: &Path, table: TableKind, row: usize, other: &str) {
    let file = File::open(part(dir, table)).unwrap();
    let batch = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let schema = batch.schema();
    let columns = schema
        .fields()
        .iter()
        .zip(batch.columns())
        .map(|(field, column)| {
            let column = match field.name().as_str() {
                "session" => {
                    let sessions: Vec<Option<&str>> = (0..batch.num_rows())
                        .map(|i| Some(if i == row { other } else { "s" }))
                        .collect();
                    strs(&sessions)
                }
                _ => column.clone(),
            };
            (field.name().as_str(), column)
        })
        .collect();
    write(dir, table, columns);
}

#[test]
fn a_part_holds_its_own_sources_rows_alone() {
    // Each table in turn with one row of session "t" in the part of session "s": fit and learn
    // refuse it, naming the part and the row (a trial is looked for in its own source's parts).
    for (table, row) in [
        (TableKind::Trials, 2),
        (TableKind::Segments, 1),
        (TableKind::Probes, 7),
    ] {
        let dir = dataset();
        with_session_at(dir.path(), table, row, "t");
        let fit = read_segments(dir.path()).unwrap_err().to_string();
        let learn = for_each_logged_trial::<OfflineError>(dir.path(), |_| Ok(()))
            .unwrap_err()
            .to_string();
        for e in [fit, learn] {
            assert!(
                e.contains(&format!("{table}/s-0000000000000000.parquet: row {row}"))
                    && e.contains(r#"session "t" in a part of session "s""#),
                "{table}: {e}"
            );
        }
    }
    // The dataset as written reads.
    let dir = dataset();
    with_session_at(dir.path(), TableKind::Probes, usize::MAX, "t");
    read_segments(dir.path()).unwrap();
}

#[test]
fn finding_15_learning_needs_models_and_logged_trials() {
    use crate::qlearn::{BatchSettings, LearnSettings};
    let dir = dataset();
    let learn = |models: &crate::model::ModelSet| {
        learn_dataset(
            dir.path(),
            models,
            &LearnSettings::default(),
            &BatchSettings::default(),
            0,
            None,
        )
    };
    let e = learn(&crate::model::ModelSet::empty())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nothing to learn with: the model set has no model"),
        "{e}"
    );
    let segments = read_segments(dir.path()).unwrap().segments;
    let fit = FitSettings::default().with_min_observations(1);
    let models = crate::model::build(&segments, &fit, &MergeSettings::default());
    assert!(!models.models.is_empty());
    learn(&models).unwrap();
    // Only the aborted trial and those without ENDED: nothing to learn.
    write(
        dir.path(),
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s"), Some("s"), Some("s")])),
            ("trial_id", u32s(&[0, 1, 2])),
            ("object_label", strs(&[Some("cube"), Some(""), None])),
            ("n_probes", u32s(&[6, 3, 1])),
            ("end_reason", strs(&[None, Some("aborted"), None])),
            ("score", f64s(&[f64::NAN, f64::NAN, f64::NAN])),
        ],
    );
    let e = learn(&models).unwrap_err().to_string();
    assert!(e.contains("nothing to learn: no trial"), "{e}");
}

/// A `contacts` column: each row's contacts as (finger, or null, x); the rest fixed.
fn contacts_column(rows: &[Vec<(Option<u8>, f64)>]) -> ArrayRef {
    use arrow_array::{FixedSizeListArray, ListArray, StructArray, UInt8Array};
    use arrow_schema::DataType;
    let fixed = |values: Vec<f64>| -> ArrayRef {
        let DataType::FixedSizeList(item, _) = schemas::dataset::fixed_doubles(3) else {
            unreachable!()
        };
        Arc::new(FixedSizeListArray::new(
            item,
            3,
            Arc::new(Float64Array::from(values)),
            None,
        ))
    };
    let all: Vec<(Option<u8>, f64)> = rows.iter().flatten().copied().collect();
    let structs = StructArray::new(
        schemas::dataset::contact_fields(),
        vec![
            Arc::new(UInt8Array::from(
                all.iter().map(|c| c.0).collect::<Vec<_>>(),
            )) as ArrayRef,
            bools(&vec![true; all.len()]),
            fixed(all.iter().flat_map(|c| [c.1, 0.01, 0.0]).collect()),
            fixed(all.iter().flat_map(|_| [1.0, 0.0, 0.0]).collect()),
            f64s(&vec![0.5; all.len()]),
        ],
        None,
    );
    let DataType::List(item) = schemas::dataset::contacts_type() else {
        unreachable!()
    };
    let lengths = rows.iter().map(Vec::len);
    Arc::new(ListArray::new(
        item,
        arrow_buffer::OffsetBuffer::from_lengths(lengths),
        Arc::new(structs),
        None,
    ))
}

/// One trial of a cube, probes 0, 1, 3, 4 (2 is missing): T1 from 0 to 2, then T2 from 3,
/// converged at 4, terminated. `segments` gives each segment's (first_probe, last_probe);
/// `contacts` each probe's contacts.
fn logged_dataset(
    segments: [(u32, u32); 2],
    contacts: &[Vec<(Option<u8>, f64)>],
) -> tempfile::TempDir {
    use arrow_array::{FixedSizeListArray, ListArray};
    use arrow_schema::DataType;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let DataType::FixedSizeList(item, _) = schemas::dataset::fixed_doubles(7) else {
        unreachable!()
    };
    let pose = FixedSizeListArray::new(
        item,
        7,
        Arc::new(Float64Array::from(vec![0.0, 0.01, 0.1, 0.0, 0.0, 0.0, 1.0])),
        None,
    );
    let dimensions = ListArray::from_iter_primitive::<arrow_array::types::Float64Type, _, _>([
        Some([Some(0.05), Some(0.05), Some(0.05)]),
    ]);
    let DataType::List(item) = schemas::dataset::dimensions_type() else {
        unreachable!()
    };
    let dimensions = ListArray::new(
        item,
        dimensions.offsets().clone(),
        dimensions.values().clone(),
        None,
    );
    write(
        d,
        TableKind::Trials,
        vec![
            ("session", strs(&[Some("s")])),
            ("trial_id", u32s(&[0])),
            ("object_label", strs(&[Some("cube")])),
            ("object_dimensions", Arc::new(dimensions)),
            ("object_pose", Arc::new(pose)),
            ("object_mesh_uri", strs(&[Some("")])),
            ("n_probes", u32s(&[4])),
            ("end_reason", strs(&[Some("terminated")])),
            ("score", f64s(&[0.9])),
        ],
    );
    write(
        d,
        TableKind::Segments,
        vec![
            ("session", strs(&[Some("s"); 2])),
            ("trial_id", u32s(&[0, 0])),
            ("segment", i32s(&[Some(0), Some(1)])),
            ("contact_set", strs(&[Some("T1"), Some("T2")])),
            ("first_probe", u32s(&[segments[0].0, segments[1].0])),
            ("last_probe", u32s(&[segments[0].1, segments[1].1])),
            ("converged", bools(&[false, true])),
        ],
    );
    write(
        d,
        TableKind::Probes,
        vec![
            ("session", strs(&[Some("s"); 4])),
            ("trial_id", u32s(&[0; 4])),
            ("probe_index", u32s(&[0, 1, 3, 4])),
            ("segment", i32s(&[Some(0), Some(0), Some(1), Some(1)])),
            (
                "contact_set",
                strs(&[Some("T1"), Some("T1"), Some("T2"), Some("T2")]),
            ),
            ("contacts", contacts_column(contacts)),
            ("epsilon", f64s(&[0.5, 0.4, 0.3, 0.29])),
            ("epsilon_dot", f64s(&[f64::NAN, -0.1, f64::NAN, -0.01])),
            ("converged", bools(&[false, false, false, true])),
        ],
    );
    dir
}

/// Issue 14: re-probing continues a trial from its log as the tables hold it — the segments
/// table's probe ranges (probe 2, unrecorded, stays in T1's), every probe's contacts (a finger
/// the hand lacks left out), the object — and a table that contradicts itself is refused,
/// naming the row, without a panic.
#[test]
fn logs_are_rebuilt_from_the_tables() {
    use grasp::contact::{Contact, Finger};
    use grasp::log::{LoggedTrial, Segment, Timeline};
    use grasp::trial::ObjectInfo;
    let two = |x| vec![(Some(0), x), (Some(1), x)];
    let contacts = [
        two(0.1),
        vec![(Some(0), 0.2), (Some(7), 0.2)],
        two(0.3),
        vec![],
    ];
    let dir = logged_dataset([(0, 2), (3, 4)], &contacts);
    let mut logs = Vec::new();
    for_each_logged_trial_with_logs::<OfflineError>(dir.path(), |t| {
        logs.push(t.log);
        Ok(())
    })
    .unwrap();
    let contact = |finger, x| Contact {
        finger,
        in_contact: true,
        position: grasp::math::Point::new(x, 0.01, 0.0),
        normal: grasp::math::Vector::new(1.0, 0.0, 0.0),
        normal_force: 0.5,
    };
    let segment = |contact_set, first_probe, last_probe, converged| Segment {
        contact_set,
        first_probe,
        last_probe,
        converged,
    };
    let want = LoggedTrial {
        trial_id: 0,
        object: Some(ObjectInfo {
            label: "cube".into(),
            dimensions: vec![0.05; 3],
            pose: grasp::math::pose_from_xyz_quaternion([0.0, 0.01, 0.1, 0.0, 0.0, 0.0, 1.0]),
            mesh_uri: String::new(),
        }),
        contacts: [
            (0, vec![contact(Finger::T, 0.1), contact(Finger::F1, 0.1)]),
            (1, vec![contact(Finger::T, 0.2)]),
            (3, vec![contact(Finger::T, 0.3), contact(Finger::F1, 0.3)]),
            (4, vec![]),
        ]
        .into(),
        timeline: Timeline::from_segments(
            [0, 1, 3, 4],
            vec![
                segment(ContactSet::T1, 0, 2, false),
                segment(ContactSet::T2, 3, 4, true),
            ],
            Some(EndReason::Terminated),
        ),
    };
    assert_eq!(logs, [Some(want)]);
    // Without re-probing, no log (and no contacts read).
    for_each_logged_trial::<OfflineError>(dir.path(), |t| {
        assert_eq!(t.log, None);
        Ok(())
    })
    .unwrap();

    let refused = |dir: tempfile::TempDir| {
        for_each_logged_trial_with_logs::<OfflineError>(dir.path(), |_| Ok(()))
            .unwrap_err()
            .to_string()
    };
    let mut nulled = contacts.clone();
    nulled[1][0].0 = None;
    let e = refused(logged_dataset([(0, 2), (3, 4)], &nulled));
    assert!(
        e.contains("probes/s-") && e.contains("row 1") && e.contains("contact 0 has a null"),
        "{e}"
    );
    let e = refused(logged_dataset([(0, 0), (3, 4)], &contacts));
    assert!(
        e.contains("row 1") && e.contains("probe 1 is outside its segment's probes 0..=0"),
        "{e}"
    );
    let e = refused(logged_dataset([(0, 3), (3, 4)], &contacts));
    assert!(e.contains("row 2") && e.contains("overlap"), "{e}");
    let e = refused(logged_dataset([(2, 0), (3, 4)], &contacts));
    assert!(
        e.contains("segments/s-") && e.contains("before first_probe 2"),
        "{e}"
    );
}

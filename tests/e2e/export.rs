//! `graspbag export`: any topic of a recording as a Parquet table, checked value by value
//! against what Python `rosbags` decoded from the same bag (fixtures/rosbags); refusals exit 2
//! and write nothing.

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::support::*;

fn read(path: &std::path::Path) -> Vec<RecordBatch> {
    let f = std::fs::File::open(path).unwrap();
    ParquetRecordBatchReaderBuilder::try_new(f)
        .unwrap()
        .build()
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

#[test]
fn a_foreign_topic_exports_as_rosbags_decoded_it() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = fixture("rosbags/rosbags_session");
    let expected = read_json(&fixture("rosbags/rosbags_session.json"));
    let out = tmp.path().join("joints.parquet");
    let printed = stdout(ok(&run([
        "export".as_ref(),
        bag.as_os_str(),
        "--topic".as_ref(),
        "/joint_states".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ])));
    assert!(
        printed.contains("205 messages") && printed.contains("JointState"),
        "{printed}"
    );

    let messages = expected["topics"]["/joint_states"]["messages"]
        .as_array()
        .unwrap();
    let batches = read(&out);
    let mut row = 0;
    for batch in &batches {
        let log_time = batch["log_time_ns"].as_primitive::<UInt64Type>();
        let position = batch["position"].as_list::<i32>();
        let name = batch["name"].as_list::<i32>();
        for i in 0..batch.num_rows() {
            let want = &messages[row];
            assert_eq!(log_time.value(i), want["log_time_ns"].as_u64().unwrap());
            let got: Vec<f64> = position
                .value(i)
                .as_primitive::<Float64Type>()
                .values()
                .to_vec();
            let want_position: Vec<f64> = want["fields"]["position"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(got, want_position, "row {row}");
            let names = name.value(i);
            let names = names.as_string::<i32>();
            assert_eq!(
                names.len(),
                want["fields"]["name"].as_array().unwrap().len()
            );
            assert_eq!(names.value(0), want["fields"]["name"][0].as_str().unwrap());
            row += 1;
        }
    }
    assert_eq!(row, messages.len());

    // UTF-8 strings survive.
    let notes = tmp.path().join("notes.parquet");
    ok(&run([
        "export".as_ref(),
        bag.as_os_str(),
        "--topic".as_ref(),
        "/operator/note".as_ref(),
        "--out".as_ref(),
        notes.as_os_str(),
    ]));
    let batches = read(&notes);
    let data = batches[0]["data"].as_string::<i32>();
    assert_eq!(
        data.value(0),
        expected["topics"]["/operator/note"]["messages"][0]["fields"]["data"]
            .as_str()
            .unwrap()
    );
}

#[test]
fn an_unknown_topic_is_refused_by_name_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = fixture("rosbags/rosbags_session");
    let out = tmp.path().join("x.parquet");
    let o = run([
        "export".as_ref(),
        bag.as_os_str(),
        "--topic".as_ref(),
        "/camera/image".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("/camera/image") && e.contains("/joint_states"),
        "{e}"
    );
    assert_eq!(names_in(tmp.path()), Vec::<String>::new());
}

//! Recordings other writers make (docs/design.md §2): the MCAP conformance suite's files read
//! right through the binary, ROS 1-style type names count the same in inspect and ingest, and a
//! recording the reader cannot decode is refused by name (exit 2), never an exit 0 with nothing
//! read.

use std::path::{Path, PathBuf};

use schemas::bag::{RecordOptions, Recorder};
use schemas::msgs::{ControllerEvent, RosMessage, TactileProbe, TrialEvent};

use crate::support::*;

/// A file of foxglove/mcap's conformance suite (shared/ beside the repository, as CI lays it).
fn conformance(rel: &str) -> PathBuf {
    let path = root().join("../shared/conformance/mcap").join(rel);
    assert!(
        path.exists(),
        "{} is missing: the MCAP conformance suite belongs beside the repository (../shared)",
        path.display()
    );
    path
}

#[test]
fn messages_are_counted_when_the_summary_does_not_repeat_the_channels() {
    let file = conformance("TenMessages/TenMessages-ch-chx-st.mcap");
    let report = json_of(ok(&run([
        "inspect".as_ref(),
        file.as_os_str(),
        "--json".as_ref(),
    ])));
    assert_eq!(
        report["topics"],
        serde_json::json!([{"name": "example", "type": "Example", "encoding": "a", "count": 10}]),
        "{report}"
    );
}

/// Writes 3 simulated trials with the three types named the ROS 1 way (`pkg/Type`).
fn ros1_named_session(path: &Path) {
    let (_, records) = simulated_trials(9, 3, grasp::policies::Native::new);
    let mut rec = Recorder::create(path, RecordOptions::default()).unwrap();
    let ros1 = |name: &str| name.replace("/msg/", "/");
    let channels = schemas::topics::Channels {
        trial: rec
            .add_channel(
                schemas::topics::TRIAL,
                &ros1(TrialEvent::TYPE_NAME),
                &TrialEvent::schema_text(),
            )
            .unwrap(),
        controller: rec
            .add_channel(
                schemas::topics::CONTROLLER,
                &ros1(ControllerEvent::TYPE_NAME),
                &ControllerEvent::schema_text(),
            )
            .unwrap(),
        probe: rec
            .add_channel(
                schemas::topics::PROBE,
                &ros1(TactileProbe::TYPE_NAME),
                &TactileProbe::schema_text(),
            )
            .unwrap(),
    };
    sim::record::write_trials(&mut rec, channels, &records).unwrap();
    rec.finish().unwrap();
}

#[test]
fn ros1_style_type_names_count_the_same_in_inspect_and_ingest() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("ros1-names.mcap");
    ros1_named_session(&bag);
    let report = json_of(ok(&run([
        "inspect".as_ref(),
        bag.as_os_str(),
        "--json".as_ref(),
    ])));
    assert_eq!(report["trials"]["count"], 3, "{report}");
    let dataset = tmp.path().join("dataset");
    let out = stdout(ok(&ingest(&[&bag], &dataset)));
    assert!(out.contains("trials 3 (+3)"), "{out}");
}

#[test]
fn a_message_compressed_recording_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("message-compressed.mcap");
    let mut rec = Recorder::create(&bag, RecordOptions::default()).unwrap();
    let channels = schemas::topics::Topics::default()
        .add_channels(&mut rec)
        .unwrap();
    // What `rosbags --compress-mode message` writes: each payload a zstd frame.
    let mut payload = vec![0x28, 0xb5, 0x2f, 0xfd, 0x20, 0x08];
    payload.extend(TrialEvent::default().to_cdr());
    rec.write(channels.trial, 1, 1, &payload).unwrap();
    rec.finish().unwrap();
    let dataset = tmp.path().join("dataset");
    for out in [
        ingest(&[&bag], &dataset),
        run(["inspect".as_ref(), bag.as_os_str()]),
    ] {
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let e = stderr(&out);
        assert!(
            e.contains("message-compressed.mcap") && e.contains("compressed"),
            "{e}"
        );
    }
    assert!(!dataset.exists(), "nothing written");
}

#[test]
fn a_recording_with_no_decodable_message_is_not_an_empty_success() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("empty.mcap");
    let mut rec = Recorder::create(&bag, RecordOptions::default()).unwrap();
    schemas::topics::Topics::default()
        .add_channels(&mut rec)
        .unwrap();
    rec.finish().unwrap();
    let dataset = tmp.path().join("dataset");
    let out = ingest(&[&bag], &dataset);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("no message of"), "{}", stderr(&out));
    assert!(!dataset.exists());
}

#[test]
fn a_warning_names_its_recording_once() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = tmp.path().join("cut.mcap");
    ros1_named_session(&bag);
    let bytes = std::fs::read(&bag).unwrap();
    std::fs::write(&bag, &bytes[..bytes.len() - 40]).unwrap();
    let out = ingest(&[&bag], &tmp.path().join("dataset"));
    let e = stderr(ok(&out));
    let name = bag.display().to_string();
    assert!(e.contains(&name), "{e}");
    for line in e.lines() {
        assert!(line.matches(&name).count() <= 1, "{line}");
    }
}

//! End-to-end tests of the `graspbag` binary: exit codes, outputs, files and pipes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn graspbag() -> Command {
    Command::new(env!("CARGO_BIN_EXE_graspbag"))
}

fn run(args: &[&str]) -> Output {
    graspbag().args(args).output().expect("the binary runs")
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
}

fn stdout_json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn inspect_counts_the_rosbags_fixture() {
    let path = fixture("rosbags/rosbags_session");
    let v = stdout_json(&run(&["inspect", path.to_str().unwrap(), "--json"]));
    assert_eq!(v["trials"]["count"], 5);
    assert_eq!(v["trials"]["labels"]["cylinder"], 1);
    assert_eq!(v["trials"]["labels"][""], 1);
    let count = |name: &str| {
        v["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == name)
            .map(|t| t["count"].as_u64().unwrap())
    };
    assert_eq!(count("/tactile/probe"), Some(77));
    assert_eq!(count("/grasp/trial"), Some(10));
    assert_eq!(count("/grasp/controller"), Some(13));
    assert_eq!(count("/joint_states"), Some(205));
    assert_eq!(v["problems"].as_array().unwrap().len(), 0);
    assert!(v["duration_ns"].as_u64().unwrap() > 0);
}

#[test]
fn inspect_of_a_missing_file_is_bad_input() {
    let out = run(&["inspect", "/nonexistent/recording.mcap"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/recording.mcap"), "{err}");
}

#[test]
fn inspect_of_a_non_mcap_file_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("junk.mcap");
    std::fs::write(&path, b"not an mcap file at all").unwrap();
    let out = run(&["inspect", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("junk.mcap") && err.contains("magic"), "{err}");
}

#[test]
fn simulate_writes_sessions_that_inspect_reads() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    let v = stdout_json(&run(&[
        "simulate",
        "--trials",
        "25",
        "--policy",
        "explore",
        "--seed",
        "4",
        "--trials-per-session",
        "10",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["trials"], 25);
    assert_eq!(v["ci_method"], "wilson");
    assert!(v["frac_above_0.8"].as_f64().unwrap() <= 1.0);
    let mut sessions: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    sessions.sort();
    assert_eq!(
        sessions,
        ["explore-s4-0000", "explore-s4-0001", "explore-s4-0002"]
    );
    let last = out.join("explore-s4-0002");
    let v = stdout_json(&run(&["inspect", last.to_str().unwrap(), "--json"]));
    assert_eq!(v["trials"]["count"], 5);
    assert_eq!(v["problems"].as_array().unwrap().len(), 0);

    // The same seed gives the same trials: a second run writes identical bags.
    let again = dir.path().join("again");
    stdout_json(&run(&[
        "simulate",
        "--trials",
        "25",
        "--policy",
        "explore",
        "--seed",
        "4",
        "--trials-per-session",
        "10",
        "--out",
        again.to_str().unwrap(),
        "--json",
    ]));
    for s in &sessions {
        let mcap = format!("{s}_0.mcap");
        let a = std::fs::read(out.join(s).join(&mcap)).unwrap();
        let b = std::fs::read(again.join(s).join(&mcap)).unwrap();
        assert!(a == b, "{s} differs between two runs of one seed");
    }
}

#[test]
fn simulate_refuses_a_non_empty_out() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("keep.txt"), "mine").unwrap();
    let out = run(&[
        "simulate",
        "--trials",
        "2",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("keep.txt")).unwrap(),
        "mine"
    );
}

fn quality(input: &str) -> Output {
    use std::io::Write;
    let mut child = graspbag()
        .args(["quality", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn quality_of_an_offset_pair_is_tan_a() {
    // Parallel faces x = ±0.03, contacts offset 0.02 in y: the line between them makes
    // atan(0.02 / 0.06) with the normals.
    let v = stdout_json(&quality(
        r#"{"contacts":[{"position":[-0.03,-0.01,0],"normal":[-1,0,0]},{"position":[0.03,0.01,0],"normal":[1,0,0]}]}"#,
    ));
    let mu0 = v["mu0"].as_f64().unwrap();
    assert!((mu0 - 0.02 / 0.06).abs() < 1e-6, "{v}");
    assert!((v["score"].as_f64().unwrap() - (1.0 - mu0)).abs() < 1e-9);
    assert!((v["epsilon"].as_f64().unwrap() - (0.02f64 / 0.05).powi(2)).abs() < 1e-9);
}

#[test]
fn quality_of_one_face_is_infinite() {
    let v = stdout_json(&quality(
        r#"{"contacts":[{"position":[0,-0.01,0],"normal":[1,0,0]},{"position":[0,0.01,0],"normal":[1,0,0]}]}"#,
    ));
    assert!(v["mu0"].is_null(), "{v}");
    assert_eq!(v["score"], 0.0);
}

#[test]
fn quality_names_a_bad_contact() {
    let out = quality(
        r#"{"contacts":[{"position":[0,0,0],"normal":[1,0,0]},{"position":[1,0,0],"normal":[0,0,0]}]}"#,
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("contacts[1]"), "{err}");
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(run(&["simulate"]).status.code(), Some(2));
    assert_eq!(run(&["no-such-verb"]).status.code(), Some(2));
}

#[test]
fn a_closed_pipe_is_success() {
    let path = fixture("rosbags/rosbags_session");
    let mut child = graspbag()
        .args(["inspect", path.to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before the first byte
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn simulate_then_ingest_and_reingest() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let ds = dir.path().join("ds");
    stdout_json(&run(&[
        "simulate",
        "--trials",
        "12",
        "--trials-per-session",
        "6",
        "--policy",
        "explore",
        "--out",
        sim.to_str().unwrap(),
        "--json",
    ]));
    let sessions = [sim.join("explore-s0-0000"), sim.join("explore-s0-0001")];
    let args = |extra: &[&str]| {
        let mut a = vec!["ingest".to_owned()];
        a.extend(sessions.iter().map(|s| s.to_str().unwrap().to_owned()));
        a.extend(["--out".to_owned(), ds.to_str().unwrap().to_owned()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let first = graspbag().args(args(&[])).output().unwrap();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ds.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["row_counts"]["trials"], 12);
    assert_eq!(manifest["sources"].as_array().unwrap().len(), 2);
    let before: Vec<Vec<u8>> = ["probes", "segments", "trials"]
        .iter()
        .map(|t| std::fs::read(ds.join(format!("{t}.parquet"))).unwrap())
        .collect();
    let again = graspbag().args(args(&[])).output().unwrap();
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stdout).contains("skipped"));
    for (t, b) in ["probes", "segments", "trials"].iter().zip(before) {
        assert!(
            std::fs::read(ds.join(format!("{t}.parquet"))).unwrap() == b,
            "{t} changed on re-ingest"
        );
    }
}

//! End-to-end tests of the `graspbag` binary: exit codes, outputs, files and pipes, and
//! snapshots of what a person reads (`--help`, the `inspect` table, error messages).

use std::process::Stdio;

use crate::support::{
    fixture, graspbag, ingest, json_of, names_in, ok, path, read_json, redact, run, run_with_stdin,
    simulate, stderr, stdout,
};

#[test]
fn inspect_counts_the_rosbags_fixture() {
    let bag = fixture("rosbags/rosbags_session");
    let v = json_of(&run(["inspect", path(&bag), "--json"]));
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

/// The table `inspect` prints for the two committed recordings: graspbag's own (the replay
/// fixture) and the one Python rosbags wrote (other topics, an unlabelled trial).
#[test]
fn inspect_tables_of_the_fixtures() {
    for (name, rel) in [
        (
            "inspect_replay_recording",
            "replay/recordings/explore-s11-0000",
        ),
        ("inspect_rosbags_session", "rosbags/rosbags_session"),
    ] {
        let out = run(["inspect", path(&fixture(rel))]);
        assert!(stderr(ok(&out)).is_empty(), "{name}: {}", stderr(&out));
        insta::assert_snapshot!(name, redact(&stdout(&out), None));
    }
}

#[test]
fn inspect_of_a_missing_file_is_bad_input() {
    let out = run(["inspect", "/nonexistent/recording.mcap"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("/nonexistent/recording.mcap"), "{err}");
    insta::assert_snapshot!("inspect_missing_file", err);
}

#[test]
fn inspect_of_a_non_mcap_file_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let out = run(["inspect", path(&junk)]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("junk.mcap") && err.contains("magic"), "{err}");
    insta::assert_snapshot!("inspect_non_mcap_file", redact(&err, Some(dir.path())));
}

/// A recording cut short in its first chunk: `inspect` still describes it (exit 0), with the
/// damage among its problems, named by file and byte offset.
#[test]
fn inspect_of_a_truncated_file_names_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let whole = std::fs::read(fixture(
        "replay/recordings/explore-s11-0000/explore-s11-0000_0.mcap",
    ))
    .unwrap();
    let cut = dir.path().join("truncated.mcap");
    std::fs::write(&cut, &whole[..5000]).unwrap();
    let out = run(["inspect", path(&cut)]);
    let table = stdout(ok(&out));
    assert!(table.contains("truncated.mcap: at byte"), "{table}");
    insta::assert_snapshot!("inspect_truncated_file", redact(&table, Some(dir.path())));
}

/// Found by fuzzing (fuzz/regressions/mcap_to_tables): files of under 100 bytes whose record
/// strings claim 4 GiB made the reader reserve it (mcap's parser reserves a string's declared
/// length), and `inspect` and `ingest` aborted under a memory limit. Under a 2 GB address-space
/// limit both must now report the damage and exit normally.
#[test]
fn hostile_length_fields_are_reported_not_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let regressions = fixture("../fuzz/regressions/mcap_to_tables");
    let mut files: Vec<_> = std::fs::read_dir(&regressions)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    for (k, file) in files.iter().enumerate() {
        let out = dir.path().join(format!("dataset-{k}"));
        for args in [
            vec!["inspect".as_ref(), file.as_os_str()],
            vec![
                "ingest".as_ref(),
                file.as_os_str(),
                "--out".as_ref(),
                out.as_os_str(),
            ],
        ] {
            let run = std::process::Command::new("sh")
                .arg("-c")
                .arg("ulimit -v 2000000 && exec \"$0\" \"$@\"")
                .arg(env!("CARGO_BIN_EXE_graspbag"))
                .args(&args)
                .output()
                .unwrap();
            let code = run.status.code();
            assert!(
                matches!(code, Some(0 | 2)),
                "{args:?}: exit {code:?}\n{}",
                stderr(&run)
            );
            let said = format!("{}{}", stdout(&run), stderr(&run));
            assert!(said.contains(path(file)), "{args:?}: {said}");
        }
    }
}

#[test]
fn simulate_writes_sessions_that_inspect_reads() {
    let dir = tempfile::tempdir().unwrap();
    let explore_s4 = |out| {
        simulate(
            out,
            &[
                "--trials",
                "25",
                "--policy",
                "explore",
                "--seed",
                "4",
                "--trials-per-session",
                "10",
            ],
        )
    };
    let out = dir.path().join("sim");
    let v = explore_s4(&out);
    assert_eq!(v["trials"], 25);
    assert_eq!(v["ci_method"], "wilson");
    assert!(v["frac_above_0.8"].as_f64().unwrap() <= 1.0);
    let sessions = names_in(&out);
    assert_eq!(
        sessions,
        ["explore-s4-0000", "explore-s4-0001", "explore-s4-0002"]
    );
    let last = out.join("explore-s4-0002");
    let v = json_of(&run(["inspect", path(&last), "--json"]));
    assert_eq!(v["trials"]["count"], 5);
    assert_eq!(v["problems"].as_array().unwrap().len(), 0);

    // The same seed gives the same trials: a second run writes identical bags.
    let again = dir.path().join("again");
    explore_s4(&again);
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
    let out = run(["simulate", "--trials", "2", "--out", path(dir.path())]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("keep.txt")).unwrap(),
        "mine"
    );
}

fn quality(input: &str) -> std::process::Output {
    run_with_stdin(&["quality", "-"], input)
}

#[test]
fn quality_of_an_offset_pair_is_tan_a() {
    // Parallel faces x = ±0.03, contacts offset 0.02 in y: the line between them makes
    // atan(0.02 / 0.06) with the normals.
    let v = json_of(&quality(
        r#"{"contacts":[{"position":[-0.03,-0.01,0],"normal":[-1,0,0]},{"position":[0.03,0.01,0],"normal":[1,0,0]}]}"#,
    ));
    let mu0 = v["mu0"].as_f64().unwrap();
    assert!((mu0 - 0.02 / 0.06).abs() < 1e-6, "{v}");
    assert!((v["score"].as_f64().unwrap() - (1.0 - mu0)).abs() < 1e-9);
    assert!((v["epsilon"].as_f64().unwrap() - (0.02f64 / 0.05).powi(2)).abs() < 1e-9);
}

#[test]
fn quality_of_one_face_is_infinite() {
    let v = json_of(&quality(
        r#"{"contacts":[{"position":[0,-0.01,0],"normal":[1,0,0]},{"position":[0,0.01,0],"normal":[1,0,0]}]}"#,
    ));
    assert!(v["mu0"].is_null(), "{v}");
    assert_eq!(v["score"], 0.0);
}

#[test]
fn finding_9_quality_of_a_huge_normal_is_that_of_its_direction() {
    // A normal of 1e155 overflowed its length: its unit normal became 0, ε came out as a
    // "perfect" grasp and μ0's SVD looped for ever. Three contacts take the SOCP path.
    let input = |normal: &str| {
        format!(
            r#"{{"contacts":[{{"position":[-0.03,-0.01,0],"normal":{normal}}},{{"position":[0.03,0.01,0],"normal":[1,0,0]}},{{"position":[0,0.03,0],"normal":[0,1,0]}}]}}"#
        )
    };
    let plain = json_of(&quality(&input("[-1,0.1,0]")));
    let huge = json_of(&quality(&input("[-1e155,1e154,0]")));
    assert!(plain["mu0"].as_f64().is_some(), "{plain}");
    assert!(plain["epsilon"].as_f64().unwrap() > 0.01, "{plain}");
    for k in ["mu0", "score", "epsilon"] {
        let (a, b) = (plain[k].as_f64().unwrap(), huge[k].as_f64().unwrap());
        assert!((a - b).abs() < 2e-6, "{k}: {plain} vs {huge}");
    }
    let exact = json_of(&quality(&input("[-1,0,0]")));
    let huge_exact = json_of(&quality(&input("[-1e155,0,0]")));
    assert_eq!(exact, huge_exact);
}

#[test]
fn quality_names_a_bad_contact() {
    // A zero normal, and no normal at all.
    for (name, input) in [
        (
            "quality_zero_normal",
            r#"{"contacts":[{"position":[0,0,0],"normal":[1,0,0]},{"position":[1,0,0],"normal":[0,0,0]}]}"#,
        ),
        (
            "quality_missing_normal",
            r#"{"contacts":[{"position":[0,0,0],"normal":[1,0,0]},{"position":[1,0,0]}]}"#,
        ),
    ] {
        let out = quality(input);
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = stderr(&out);
        assert!(err.contains("contacts[1]"), "{err}");
        assert!(out.stdout.is_empty(), "{name}");
        insta::assert_snapshot!(name, err);
    }
}

#[test]
fn usage_errors_exit_2() {
    let missing = run(["simulate"]);
    assert_eq!(missing.status.code(), Some(2));
    insta::assert_snapshot!("usage_simulate_without_arguments", stderr(&missing));
    assert_eq!(run(["no-such-verb"]).status.code(), Some(2));
}

/// `graspbag --help` and the help of the verbs people use most.
#[test]
fn help_texts() {
    for (name, args) in [
        ("help", &["--help"][..]),
        ("help_simulate", &["simulate", "--help"]),
        ("help_replay", &["replay", "--help"]),
    ] {
        let out = run(args);
        assert!(stderr(ok(&out)).is_empty(), "{name}: {}", stderr(&out));
        insta::assert_snapshot!(name, stdout(&out));
    }
}

#[test]
fn a_closed_pipe_is_success() {
    let bag = fixture("rosbags/rosbags_session");
    let mut child = graspbag()
        .args(["inspect", path(&bag), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before the first byte
    ok(&child.wait_with_output().unwrap());
}

#[test]
fn simulate_then_ingest_and_reingest() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    let ds = dir.path().join("ds");
    simulate(
        &sim,
        &[
            "--trials",
            "12",
            "--trials-per-session",
            "6",
            "--policy",
            "explore",
        ],
    );
    let sessions = [sim.join("explore-s0-0000"), sim.join("explore-s0-0001")];
    ok(&ingest(&sessions, &ds));
    let manifest = read_json(&ds.join("manifest.json"));
    assert_eq!(manifest["row_counts"]["trials"], 12);
    assert_eq!(manifest["sources"].as_array().unwrap().len(), 2);
    let tables = ["probes", "segments", "trials"];
    let read = || {
        tables.map(|t| {
            let mut parts: Vec<_> = std::fs::read_dir(ds.join(t))
                .unwrap()
                .map(|e| {
                    let e = e.unwrap();
                    (e.file_name(), std::fs::read(e.path()).unwrap())
                })
                .collect();
            parts.sort();
            parts
        })
    };
    let before = read();
    let again = ingest(&sessions, &ds);
    assert!(stdout(ok(&again)).contains("skipped"));
    for ((t, b), a) in tables.iter().zip(before).zip(read()) {
        assert!(a == b, "{t} changed on re-ingest");
    }
}

/// `world show` says what it understood of each shipped world, and its `--json` is a world
/// document that reads back as the same world; `simulate --world` records the 3-D world in the
/// metadata record (issue 12).
#[test]
fn world_show_describes_a_world_and_simulate_records_it() {
    let planar = stdout(ok(&run(["world", "show", "planar"])));
    assert!(
        planar.contains("planar") && planar.contains("azimuth -150°…-30°"),
        "{planar}"
    );
    let spatial = stdout(ok(&run(["world", "show", "stanford-jpl-3d"])));
    for expected in [
        "3-D, kinematic chains",
        "t_abduction [-70°, 70°]",
        "f2_distal [0°, 110°]",
        "in the grasp centre's plane at 35 mm: azimuth all",
        "tilted 0°…30° from upright",
    ] {
        assert!(spatial.contains(expected), "{expected}: {spatial}");
    }
    let dir = tempfile::tempdir().unwrap();
    let doc = dir.path().join("world.json");
    let json = stdout(ok(&run(["world", "show", "stanford-jpl-3d", "--json"])));
    #[allow(clippy::disallowed_methods)] // test set-up
    std::fs::write(&doc, &json).unwrap();
    assert_eq!(stdout(ok(&run(["world", "show", path(&doc)]))), spatial);

    let out = dir.path().join("sessions");
    simulate(
        &out,
        &[
            "--trials",
            "6",
            "--world",
            path(&doc),
            "--trials-per-session",
            "6",
        ],
    );
    let session = out.join(&names_in(&out)[0]);
    let v = json_of(&run(["inspect", path(&session), "--json"]));
    assert_eq!(v["trials"]["count"], 6);
    let rec = ingest::read_recording(&session, &Default::default()).unwrap();
    let metadata = rec.metadata.expect("a metadata record");
    assert_eq!(metadata[sim::WORLD_KEY]["name"], "stanford-jpl-3d");
    assert!(
        metadata[sim::WORLD_KEY]["reach"]["chains"]["hand"]["urdf_xml"]
            .as_str()
            .unwrap()
            .contains("<robot")
    );

    let bad = run(["world", "show", "nowhere.json"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("nowhere.json"), "{}", stderr(&bad));
}

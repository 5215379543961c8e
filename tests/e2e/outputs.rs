//! End-to-end tests of issue 17's outputs and special inputs: `--out` never replaces a file that
//! is not a regular one, nor one of the command's inputs (17.1, 17.2); outputs written whole,
//! and no temporary left by a killed run kept (17.8); FIFOs, devices and endless streams refused
//! or cut off, never waited on (17.10); counts past their limits refused (17.11).
//!
//! Every run that a regression would make hang goes through [`run_within`], which kills it and
//! fails after a minute.

use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::support::{
    fixture, graspbag, ingest, names_in, ok, path, sessions_in, simulate, stderr,
};

/// Runs `graspbag ARGS…` with `stdin`, failing (after killing it) if it takes over a minute.
fn run_within(args: &[&str], stdin: Stdio) -> Output {
    let mut child = graspbag()
        .args(args)
        .stdin(stdin)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("graspbag {args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn run(args: &[&str]) -> Output {
    run_within(args, Stdio::null())
}

/// Exit 2 (bad input) with `needle` in stderr.
#[track_caller]
fn refused(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "expected {needle:?} in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

fn mkfifo(path: &Path) {
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(made.success());
}

fn is_fifo(path: &Path) -> bool {
    std::fs::symlink_metadata(path)
        .unwrap()
        .file_type()
        .is_fifo()
}

/// 40 explore trials of seed 5 in DIR/S, ingested into DIR/D.
fn dataset(dir: &Path) -> (PathBuf, PathBuf) {
    let sessions = dir.join("S");
    simulate(
        &sessions,
        &["--policy", "explore", "--trials", "40", "--seed", "5"],
    );
    let d = dir.join("D");
    ok(&ingest(&sessions_in(&sessions), &d));
    (sessions, d)
}

/// The replay fixture's recording and policy.
fn recording() -> PathBuf {
    fixture("replay/recordings/explore-s11-0000")
}

#[test]
fn finding_1_out_never_replaces_a_special_file_and_writes_through_a_link() {
    let dir = tempfile::tempdir().unwrap();
    let (_, d) = dataset(dir.path());
    // fit --out a FIFO (before: exit 0, the FIFO replaced by a regular file).
    let fifo = dir.path().join("models.fifo");
    mkfifo(&fifo);
    refused(
        &run(&["fit", path(&d), "--out", path(&fifo)]),
        "a FIFO, not a regular file",
    );
    assert!(is_fifo(&fifo), "the FIFO is still there");
    // replay --out a FIFO likewise.
    let policy = fixture("replay/policy.json");
    refused(
        &run(&[
            "replay",
            "--policy",
            path(&policy),
            path(&recording()),
            "--out",
            path(&fifo),
        ]),
        "a FIFO, not a regular file",
    );
    assert!(is_fifo(&fifo));
    // /dev/null itself, and a link to it (checked only for refusal: nothing is written to it),
    // refused before the work.
    refused(
        &run(&["fit", "/nonexistent", "--out", "/dev/null"]),
        "/dev/null: a character device, not a regular file",
    );
    let to_null = dir.path().join("null.json");
    std::os::unix::fs::symlink("/dev/null", &to_null).unwrap();
    refused(
        &run(&["fit", path(&d), "--out", path(&to_null)]),
        "a symbolic link to a character device",
    );
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // A dangling link: said so, not "File exists".
    let dangling = dir.path().join("dangling.json");
    std::os::unix::fs::symlink(dir.path().join("nowhere/m.json"), &dangling).unwrap();
    refused(
        &run(&["fit", path(&d), "--out", path(&dangling)]),
        "a dangling symbolic link",
    );
    // A link to a regular file elsewhere is written through: the target replaced, the link kept.
    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let target = elsewhere.join("models.json");
    std::fs::write(&target, "old").unwrap();
    let link = dir.path().join("models.json");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    ok(&run(&["fit", path(&d), "--out", path(&link)]));
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let written = std::fs::read_to_string(&target).unwrap();
    assert!(written.contains("graspbag-models"), "{written}");
    assert_eq!(names_in(&elsewhere), ["models.json"]);
}

#[test]
fn finding_2_no_verb_writes_its_out_over_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let (sessions, d) = dataset(dir.path());
    let probes = std::fs::read_dir(d.join("probes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "parquet"))
        .unwrap();
    let before = std::fs::read(&probes).unwrap();
    // fit D --out D/probes/<part>.parquet.
    refused(
        &run(&["fit", path(&d), "--out", path(&probes)]),
        "is inside the input",
    );
    assert_eq!(std::fs::read(&probes).unwrap(), before);
    let models = dir.path().join("m.json");
    ok(&run(&["fit", path(&d), "--out", path(&models)]));
    let models_before = std::fs::read(&models).unwrap();
    // learn --out the models, through a link to them, or into the dataset.
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&models, &link).unwrap();
    for out in [&models, &link] {
        refused(
            &run(&[
                "learn",
                path(&d),
                "--models",
                path(&models),
                "--out",
                path(out),
                "--no-reprobe",
            ]),
            "is the input",
        );
    }
    refused(
        &run(&[
            "learn",
            path(&d),
            "--models",
            path(&models),
            "--out",
            path(&d.join("manifest.json")),
            "--no-reprobe",
        ]),
        "is inside the input",
    );
    assert_eq!(std::fs::read(&models).unwrap(), models_before);
    // replay --out the policy, or a recording's file.
    let session = PathBuf::from(&sessions_in(&sessions)[0]);
    let mcap = session.join(format!(
        "{}_0.mcap",
        session.file_name().unwrap().to_string_lossy()
    ));
    let mcap_before = std::fs::read(&mcap).unwrap();
    let policy = dir.path().join("policy.json");
    std::fs::copy(fixture("replay/policy.json"), &policy).unwrap();
    for (out, needle) in [(&policy, "is the input"), (&mcap, "is inside the input")] {
        refused(
            &run(&[
                "replay",
                "--policy",
                path(&policy),
                path(&session),
                "--out",
                path(out),
            ]),
            needle,
        );
    }
    // export a recording over its own file; ingest into the recording.
    refused(
        &run(&[
            "export",
            path(&mcap),
            "--topic",
            "/grasp/trial",
            "--out",
            path(&mcap),
        ]),
        "is the input",
    );
    refused(
        &run(&["ingest", path(&session), "--out", path(&session)]),
        "is the input",
    );
    assert_eq!(std::fs::read(&mcap).unwrap(), mcap_before);
    // simulate --out its own policy file.
    refused(
        &run(&[
            "simulate",
            "--trials",
            "1",
            "--policy",
            path(&policy),
            "--out",
            path(&policy),
        ]),
        "is the input",
    );
}

#[test]
fn finding_8_simulate_writes_whole_and_removes_what_killed_runs_left() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("S");
    std::fs::create_dir(&out).unwrap();
    // A killed run's temporaries, of the old layout (inside DIR) and of the new (beside it);
    // pid 4194304 is never a running process on Linux.
    let inside = out.join(".native-s0-0000.tmp-4194304-0");
    std::fs::create_dir(&inside).unwrap();
    std::fs::write(inside.join("native-s0-0000_0.mcap"), "half").unwrap();
    let beside = dir.path().join(".S.tmp-4194304-2");
    std::fs::create_dir(&beside).unwrap();
    simulate(&out, &["--trials", "3", "--trials-per-session", "2"]);
    assert_eq!(names_in(dir.path()), ["S"]);
    assert_eq!(names_in(&out), ["native-s0-0000", "native-s0-0001"]);
    // experiment refuses a directory holding anything it does not write, before it runs.
    let exp = dir.path().join("exp");
    std::fs::create_dir(&exp).unwrap();
    std::fs::write(exp.join("notes.txt"), "mine").unwrap();
    refused(
        &run(&["experiment", "--out", path(&exp)]),
        "holds notes.txt, which experiment does not write",
    );
    assert_eq!(names_in(&exp), ["notes.txt"]);
}

#[test]
fn finding_10_special_inputs_are_refused_never_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let zero = "/dev/zero";
    let rec = recording();
    // A policy or models file that never ends.
    refused(
        &run(&["replay", "--policy", zero, path(&rec)]),
        "/dev/zero: a character device, not a regular file",
    );
    refused(
        &run(&[
            "simulate",
            "--trials",
            "1",
            "--policy",
            zero,
            "--out",
            path(&dir.path().join("s")),
        ]),
        "a character device, not a regular file",
    );
    let fifo = dir.path().join("in.json");
    mkfifo(&fifo);
    refused(
        &run(&[
            "learn",
            path(&rec),
            "--models",
            path(&fifo),
            "--out",
            path(&dir.path().join("p.json")),
        ]),
        "a FIFO, not a regular file",
    );
    // quality: a FIFO by name, and an endless stdin cut off at the cap.
    refused(
        &run(&["quality", path(&fifo)]),
        "a FIFO, not a regular file",
    );
    let endless = std::fs::File::open(zero).unwrap();
    refused(
        &run_within(&["quality", "-"], Stdio::from(endless)),
        "more than the 268435456 bytes allowed",
    );
    // A recording that is a device; a bag listing a FIFO, or whose metadata.yaml is one.
    refused(
        &run(&["ingest", zero, "--out", path(&dir.path().join("D"))]),
        "not a regular file",
    );
    let bag = dir.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    let sessions = dir.path().join("S");
    simulate(&sessions, &["--trials", "1"]);
    let session = PathBuf::from(&sessions_in(&sessions)[0]);
    let yaml = std::fs::read_to_string(session.join("metadata.yaml")).unwrap();
    let name = session.file_name().unwrap().to_string_lossy().into_owned();
    std::fs::write(bag.join("metadata.yaml"), yaml.replace(&name, "bag")).unwrap();
    mkfifo(&bag.join("bag_0.mcap"));
    for verb in ["inspect", "ingest"] {
        let mut args = vec![verb, path(&bag)];
        let d = dir.path().join(format!("D-{verb}"));
        if verb == "ingest" {
            args.extend(["--out", path(&d)]);
        }
        let out = run(&args);
        refused(&out, "bag_0.mcap: a FIFO, not a regular file");
        assert!(!stderr(&out).contains("missing"), "{}", stderr(&out));
    }
    std::fs::remove_file(bag.join("bag_0.mcap")).unwrap();
    std::fs::copy(
        session.join(format!("{name}_0.mcap")),
        bag.join("bag_0.mcap"),
    )
    .unwrap();
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    std::os::unix::fs::symlink(zero, bag.join("metadata.yaml")).unwrap();
    refused(
        &run(&["inspect", path(&bag)]),
        "metadata.yaml: a character device",
    );
}

#[test]
fn finding_11_huge_counts_exit_2_with_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    refused(
        &run(&["simulate", "--trials", "4294967295", "--out", path(&out)]),
        "10000000",
    );
    refused(
        &run(&[
            "simulate",
            "--trials",
            "3",
            "--trials-per-session",
            "4294967295",
            "--out",
            path(&out),
        ]),
        "100000",
    );
    for flag in ["--trials", "--eval-trials", "--model-trials"] {
        refused(
            &run(&["experiment", flag, "4294967295", "--out", path(&out)]),
            "is not in",
        );
    }
    assert!(!out.exists());
}

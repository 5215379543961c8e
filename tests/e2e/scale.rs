//! Issue 14: memory bounds as tests. 6,000 explore trials in 60 recordings are ingested, fitted
//! and learned from (with re-probing) under an address-space limit of 256 MB (`ulimit -v`, one
//! malloc arena per thread pair).
//! Before the merge ran in rounds, `fit` held every pair of a controller's 1,500 candidates and
//! aborted under 384 MB on this dataset (669 MB resident without a limit).

use std::process::Output;

use crate::support::{path, sessions_in, simulate};

/// The address-space limit, in KiB.
const LIMIT_KIB: u64 = 256 * 1024;

/// `graspbag ARGS…` under the address-space limit.
fn limited(args: &[&str]) -> Output {
    let mut command = std::process::Command::new("sh");
    command
        .arg("-c")
        .arg(format!("ulimit -v {LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_graspbag"))
        .args(args)
        .env("MALLOC_ARENA_MAX", "2")
        .env("NO_COLOR", "1");
    command.output().expect("sh runs")
}

#[track_caller]
fn succeeds(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} under {LIMIT_KIB} KiB: {:?}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn ingest_fit_and_learn_stay_under_256_mb_at_6000_trials() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    simulate(
        &logs,
        &[
            "--trials",
            "6000",
            "--trials-per-session",
            "100",
            "--policy",
            "explore",
            "--seed",
            "3",
        ],
    );
    let sessions = sessions_in(&logs);
    assert_eq!(sessions.len(), 60);
    let dataset = dir.path().join("dataset");
    let mut args = vec!["ingest"];
    args.extend(sessions.iter().map(String::as_str));
    args.extend(["--out", path(&dataset)]);
    succeeds(&limited(&args), "ingest");
    let models = dir.path().join("models.json");
    succeeds(
        &limited(&["fit", path(&dataset), "--out", path(&models)]),
        "fit",
    );
    let m = crate::support::read_json(&models);
    // Enough candidates that every controller's merge runs in rounds (more than 1024 each).
    assert!(
        m["counts"]["before"].as_u64().unwrap() > 4 * 1024,
        "{}",
        m["counts"]
    );
    assert!(
        m["counts"]["after"].as_u64().unwrap() > 10,
        "{}",
        m["counts"]
    );
    // Learning with re-probing too: before transitions were kept as a `TransitionSet` it held
    // 247 MB resident at 4,000 trials of these recordings.
    let policy = dir.path().join("policy.json");
    succeeds(
        &limited(&[
            "learn",
            path(&dataset),
            "--models",
            path(&models),
            "--out",
            path(&policy),
            "--max-reprobes",
            "4",
        ]),
        "learn",
    );
    let p = crate::support::read_json(&policy);
    assert_eq!(p["provenance"]["counts"]["trials"].as_u64(), Some(6000));
}

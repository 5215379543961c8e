//! Issue 14: memory bounds as tests. 6,000 explore trials in 60 recordings are ingested, fitted
//! and learned from (with re-probing) under an address-space limit of 256 MB (`ulimit -v`, one
//! malloc arena per thread pair); one damaged recording of 6,000 trials is ingested under 128 MB,
//! and one recording of 6,000 trials, intact and damaged, is replayed under 128 MB, and learned
//! from (re-probing) under 128 MB.
//! Before the merge ran in rounds, `fit` held every pair of a controller's 1,500 candidates and
//! aborted under 384 MB on this dataset (669 MB resident without a limit).

use std::process::Output;

use crate::support::{ok, path, run, sessions_in, simulate};

/// The address-space limit, in KiB.
const LIMIT_KIB: u64 = 256 * 1024;

/// `graspbag ARGS…` under the address-space limit.
fn limited(args: &[&str]) -> Output {
    limited_to(LIMIT_KIB, args)
}

/// `graspbag ARGS…` under an address-space limit of `kib` KiB, in two malloc arenas.
fn limited_to(kib: u64, args: &[&str]) -> Output {
    limited_in_arenas(kib, 2, args)
}

/// `graspbag ARGS…` under an address-space limit of `kib` KiB, in at most `arenas` malloc
/// arenas. Each arena beyond the first reserves 64 MB of address space, as its threads' timing
/// decides: one arena keeps the limit near the memory used.
fn limited_in_arenas(kib: u64, arenas: u32, args: &[&str]) -> Output {
    let mut command = std::process::Command::new("sh");
    command
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_graspbag"))
        .args(args)
        .env("MALLOC_ARENA_MAX", arenas.to_string())
        .env("NO_COLOR", "1");
    command.output().expect("sh runs")
}

/// `graspbag simulate --policy explore` of `trials` in sessions of `per_session` into `logs`,
/// with `more` arguments.
fn explore(logs: &std::path::Path, trials: u32, per_session: u32, seed: u64, more: &[&str]) {
    let (trials, per_session, seed) = (
        trials.to_string(),
        per_session.to_string(),
        seed.to_string(),
    );
    let mut args = vec![
        "--trials",
        &trials,
        "--trials-per-session",
        &per_session,
        "--policy",
        "explore",
        "--seed",
        &seed,
    ];
    args.extend(more);
    simulate(logs, &args);
}

/// One recording of 6,000 explore trials (seed 5, `more` arguments) in `dir`, and a copy of it
/// cut at 90% (damage: it must be read whole): (the session, the cut file).
fn recording_and_cut(dir: &std::path::Path, more: &[&str]) -> (String, std::path::PathBuf) {
    let logs = dir.join("logs");
    explore(&logs, 6000, 6000, 5, more);
    let session = sessions_in(&logs).swap_remove(0);
    let file = std::path::Path::new(&session).join("explore-s5-0000_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.join("cut.mcap");
    #[allow(clippy::disallowed_methods)] // test set-up
    std::fs::write(&cut, &bytes[..bytes.len() / 10 * 9]).unwrap();
    (session, cut)
}

/// `learn DATASET --models MODELS --out POLICY --max-reprobes 4`: re-probing, a few a trial.
fn learn_args<'a>(
    dataset: &'a std::path::Path,
    models: &'a std::path::Path,
    policy: &'a std::path::Path,
) -> Vec<&'a str> {
    let mut args = crate::support::learn_args(dataset, models, policy);
    args.extend(["--max-reprobes", "4"]);
    args
}

#[track_caller]
fn succeeds(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} under its address-space limit: {:?}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn ingest_fit_and_learn_stay_under_256_mb_at_6000_trials() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    explore(&logs, 6000, 100, 3, &[]);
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
    succeeds(&limited(&learn_args(&dataset, &models, &policy)), "learn");
    let p = crate::support::read_json(&policy);
    assert_eq!(p["provenance"]["counts"]["trials"].as_u64(), Some(6000));
}

/// A recording that must be read whole (here cut short: damage anywhere can drop a trial written
/// long before) is spilled to disk in sorted runs, not held in memory. Read whole in memory, this
/// one (6,000 trials, 60 MB, cut at 90%) held 127 MB resident and aborted under 192 MB; spilled
/// it holds 71 MB and passes under 96 MB (session 15; with session 16's simulator, 72 MB,
/// passing under 96 MB and aborting under 80 MB).
#[test]
fn a_damaged_recording_read_whole_stays_under_128_mb() {
    let dir = tempfile::tempdir().unwrap();
    let (_, cut) = recording_and_cut(dir.path(), &[]);
    let dataset = dir.path().join("dataset");
    let out = limited_to(128 * 1024, &["ingest", path(&cut), "--out", path(&dataset)]);
    succeeds(&out, "ingest of a damaged recording");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("truncated"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest = crate::support::read_json(&dataset.join("manifest.json"));
    let source = &manifest["sources"][0];
    assert_eq!(source["partial"], true);
    let trials = source["rows"]["trials"].as_u64().unwrap();
    assert!((5000..6000).contains(&trials), "{trials} trials kept");
}

/// Replay streams each recording a batch of trials at a time (`ingest::TrialReader`), and reads
/// a damaged one again whole, spilled to disk. Read whole in memory, this recording (6,000
/// planar trials, 43 MB) held 114 MB resident and aborted under 160 MB (one arena); streamed, it
/// holds 37 MB (48 MB cut at 90%) and passes under 64 MB (session 17).
///
/// Learning from it with re-probing rebuilds each batch's logs from the tables: it holds 53 MB
/// and passes under 80 MB (one arena). Re-probing from the recording, which collected all its
/// trials, held 111 MB and aborted under 128 MB (session 18).
#[test]
fn replay_and_learn_take_a_recording_under_128_mb() {
    let dir = tempfile::tempdir().unwrap();
    let (session, cut) = recording_and_cut(dir.path(), &["--world", "planar"]);
    let policy = crate::support::fixture("replay/policy.json");
    for (recording, trials) in [(session.as_str(), 6000..6001), (path(&cut), 5000..6000)] {
        let out = limited_in_arenas(
            128 * 1024,
            1,
            &["replay", "--policy", path(&policy), recording, "--json"],
        );
        succeeds(&out, "replay");
        let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let total = summary["trials"]["total"].as_u64().unwrap();
        assert!(trials.contains(&total), "{recording}: {total} trials");
        assert!(
            summary["trials"]["reprobed"].as_u64().unwrap() > 1000,
            "{recording}: {}",
            summary["trials"]
        );
    }
    let (dataset, models) = (dir.path().join("dataset"), dir.path().join("models.json"));
    ok(&run(["ingest", session.as_str(), "--out", path(&dataset)]));
    ok(&crate::support::fit(&dataset, &models, &[]));
    let policy = dir.path().join("policy.json");
    let mut args = learn_args(&dataset, &models, &policy);
    args.push("--json");
    let out = limited_in_arenas(128 * 1024, 1, &args);
    succeeds(&out, "learn");
    let learned: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(learned["log"]["trials"], 6000, "{learned}");
    assert_eq!(learned["reprobe"]["trials"], 6000, "{learned}");
    assert!(
        learned["reprobe"]["reprobes"].as_u64().unwrap() > 10_000,
        "{learned}"
    );
}

//! End-to-end tests of `graspbag simulate --policy FILE`: the study's learned policy, written by
//! `experiment` as DIR/policy.json, runs in `simulate` on exactly the study's evaluation trials;
//! the minimal "always π_T12" file runs; a policy's own controller settings are used and named.

use std::path::Path;
use std::process::Output;

use crate::support::{
    first_controller_policy, ingest, json_of, names_in, ok, path, read_json, run, simulate, stderr,
    stdout,
};

/// The number of trials above 0.8 behind a `{frac_above_0.8, trials}` object.
fn good(v: &serde_json::Value) -> u64 {
    let frac = v["frac_above_0.8"].as_f64().unwrap();
    let n = v["trials"].as_u64().unwrap();
    (frac * n as f64).round() as u64
}

/// `graspbag simulate --policy FILE --trials N --out OUT ARGS…`, whatever its exit.
fn simulate_file(file: &Path, trials: &str, out: &Path, args: &[&str]) -> Output {
    let mut all = vec![
        "simulate",
        "--policy",
        path(file),
        "--trials",
        trials,
        "--out",
        path(out),
    ];
    all.extend(args);
    run(all)
}

/// Seed S = 3 (learning on seed 3, models on 5); the policy then runs on seed S + 1 = 4, the
/// study's evaluation stream. With `--eval-trials N` equal to simulate's `--trials N`, the two
/// run the same objects with the same initial contacts and the same first controllers (seeded by
/// the trial), so every count must agree exactly — fraction, mean score and fallbacks.
#[test]
fn the_studys_policy_reproduces_its_evaluation_in_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    let n = "150";
    let study = json_of(&run([
        "experiment",
        "--seed",
        "3",
        "--trials",
        "800",
        "--eval-trials",
        n,
        "--out",
        path(&exp),
        "--json",
    ]));
    let policy = exp.join("policy.json");
    assert!(policy.is_file());
    let on_disk = read_json(&exp.join("summary.json"));
    assert_eq!(on_disk["learned"], study["learned"]);

    let sims = dir.path().join("sims");
    let out = simulate_file(
        &policy,
        n,
        &sims,
        &["--seed", "4", "--trials-per-session", "60", "--json"],
    );
    let sim = json_of(&out);
    let err = stderr(&out);
    assert!(
        !err.contains("controller settings"),
        "the study's policy assumes the defaults: {err}"
    );
    assert_eq!(sim["trials"], 150);
    assert_eq!(good(&sim), good(&study["learned"]), "{sim} vs {study}");
    let (a, b) = (
        sim["mean_score"].as_f64().unwrap(),
        study["learned"]["mean_score"].as_f64().unwrap(),
    );
    assert!((a - b).abs() < 1e-12, "mean score {a} vs {b}");
    assert_eq!(sim["fallbacks"], study["fallbacks"]);
    for family in ["cylinder", "cube", "prism"] {
        assert_eq!(
            good(&sim["per_family"][family]),
            good(&study["per_family"][family]["learned"]),
            "{family}"
        );
    }
    // Sessions are named by the file's stem and the seed.
    assert_eq!(
        names_in(&sims),
        ["policy-s4-0000", "policy-s4-0001", "policy-s4-0002"]
    );
}

/// "Always π_T12" is the four-key file; it runs T12 to convergence on every trial and falls back
/// (terminates) at every convergence, so its fallbacks are at most one per trial and it scores
/// as `experiment`'s single controller T12 would.
#[test]
fn the_t12_only_file_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = first_controller_policy(dir.path(), "always-t12.json", "T12");
    let out = dir.path().join("out");
    let v = simulate(&out, &["--policy", path(&file), "--trials", "40"]);
    assert_eq!(v["trials"], 40);
    let fallbacks = v["fallbacks"].as_u64().unwrap();
    assert!(fallbacks > 0 && fallbacks <= 40, "{fallbacks}");
    assert!(out.join("always-t12-s0-0000").is_dir());

    // The table names the fallbacks too.
    let text = simulate_file(&file, "5", &dir.path().join("out2"), &[]);
    assert!(stdout(ok(&text)).contains("fallbacks"));
}

/// A policy that assumes another δ is simulated with its δ, says so on stderr, and records it
/// in the sessions' metadata; the default δ gives different trials.
#[test]
fn a_policys_controller_settings_replace_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("coarse.json");
    let mut controller = serde_json::json!({
        "delta": 0.01, "ell": 0.05, "gain": 0.6, "damping": 100.0, "max_step": 0.008,
        "curvature_prior": 0.04, "curvature_prior_weight": 0.001, "max_curvature": 200.0
    });
    // Writes the T1 policy with `controller` and simulates 30 trials of it into DIR/OUT.
    let simulate_with = |controller: &serde_json::Value, out: &str| {
        let policy = serde_json::json!({
            "format": "graspbag-policy", "version": 1, "first_controller": "T1",
            "controller": controller
        });
        std::fs::write(&file, policy.to_string()).unwrap();
        simulate_file(&file, "30", &dir.path().join(out), &["--json"])
    };
    // The defaults, stated: nothing to say.
    let out = simulate_with(&controller, "a");
    let same = json_of(&out);
    assert!(!stderr(&out).contains("controller settings"));

    controller["delta"] = serde_json::json!(0.05);
    let out = simulate_with(&controller, "b");
    let coarse = json_of(&out);
    let err = stderr(&out);
    assert!(
        err.contains("controller settings") && err.contains("0.05"),
        "{err}"
    );
    assert_ne!(same["mean_score"], coarse["mean_score"]);
    let dataset = dir.path().join("ds");
    ok(&ingest(
        &[dir.path().join("b").join("coarse-s0-0000")],
        &dataset,
    ));
    let manifest = read_json(&dataset.join("manifest.json"));
    let key = manifest["sources"][0]["metadata"]
        .as_str()
        .expect("a metadata key");
    let recorded = &manifest["metadata"][key]["controller"]["delta"];
    assert_eq!(recorded.as_f64(), Some(0.05), "{manifest}");
}

#[test]
fn a_bad_policy_file_is_bad_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = first_controller_policy(dir.path(), "bad.json", "T4");
    let out_dir = dir.path().join("out");
    let out = simulate_file(&file, "3", &out_dir, &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("bad.json") && err.contains("T4"), "{err}");
    assert!(!out_dir.exists(), "no output for bad input");
    let missing = simulate_file(Path::new("/nonexistent/p.json"), "3", &out_dir, &[]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("/nonexistent/p.json"));
}

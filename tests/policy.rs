//! End-to-end tests of `graspbag simulate --policy FILE`: the study's learned policy, written by
//! `experiment` as DIR/policy.json, runs in `simulate` on exactly the study's evaluation trials;
//! the minimal "always π_T12" file runs; a policy's own controller settings are used and named.

use std::path::Path;
use std::process::{Command, Output};

fn graspbag() -> Command {
    Command::new(env!("CARGO_BIN_EXE_graspbag"))
}

fn run(args: &[&str]) -> Output {
    graspbag().args(args).output().expect("the binary runs")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

/// The number of trials above 0.8 behind a `{frac_above_0.8, trials}` object.
fn good(v: &serde_json::Value) -> u64 {
    let frac = v["frac_above_0.8"].as_f64().unwrap();
    let n = v["trials"].as_u64().unwrap();
    (frac * n as f64).round() as u64
}

/// Seed S = 3 (learning on seed 3, models on 5); the policy then runs on seed S + 1 = 4, the
/// study's evaluation stream. With `--eval-trials N` equal to simulate's `--trials N`, the two
/// run the same objects with the same initial contacts and the same first controllers (seeded by
/// the trial), so every count must agree exactly — fraction, mean score and fallbacks.
#[test]
fn the_studys_policy_reproduces_its_evaluation_in_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    let n = 150;
    let study = json_of(&run(&[
        "experiment",
        "--seed",
        "3",
        "--trials",
        "800",
        "--eval-trials",
        &n.to_string(),
        "--out",
        path(&exp),
        "--json",
    ]));
    let policy = exp.join("policy.json");
    assert!(policy.is_file());
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(exp.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk["learned"], study["learned"]);

    let sims = dir.path().join("sims");
    let out = run(&[
        "simulate",
        "--policy",
        path(&policy),
        "--seed",
        "4",
        "--trials",
        &n.to_string(),
        "--trials-per-session",
        "60",
        "--out",
        path(&sims),
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let sim = json_of(&out);
    assert!(
        !stderr.contains("controller settings"),
        "the study's policy assumes the defaults: {stderr}"
    );
    assert_eq!(sim["trials"], n);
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
    let mut names: Vec<String> = std::fs::read_dir(&sims)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["policy-s4-0000", "policy-s4-0001", "policy-s4-0002"]
    );
}

/// "Always π_T12" is the four-key file; it runs T12 to convergence on every trial and falls back
/// (terminates) at every convergence, so its fallbacks are at most one per trial and it scores
/// as `experiment`'s single controller T12 would.
#[test]
fn the_t12_only_file_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("always-t12.json");
    std::fs::write(
        &file,
        r#"{"format":"graspbag-policy","version":1,"first_controller":"T12"}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let v = json_of(&run(&[
        "simulate",
        "--policy",
        path(&file),
        "--trials",
        "40",
        "--out",
        path(&out),
        "--json",
    ]));
    assert_eq!(v["trials"], 40);
    let fallbacks = v["fallbacks"].as_u64().unwrap();
    assert!(fallbacks > 0 && fallbacks <= 40, "{fallbacks}");
    assert!(out.join("always-t12-s0-0000").is_dir());

    // The table names the fallbacks too.
    let out2 = dir.path().join("out2");
    let text = run(&[
        "simulate",
        "--policy",
        path(&file),
        "--trials",
        "5",
        "--out",
        path(&out2),
    ]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("fallbacks"));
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
    let policy = |controller: &serde_json::Value| {
        serde_json::json!({
            "format": "graspbag-policy", "version": 1, "first_controller": "T1",
            "controller": controller
        })
        .to_string()
    };
    // The defaults, stated: nothing to say.
    std::fs::write(&file, policy(&controller)).unwrap();
    let out = run(&[
        "simulate",
        "--policy",
        path(&file),
        "--trials",
        "30",
        "--out",
        path(&dir.path().join("a")),
        "--json",
    ]);
    let same = json_of(&out);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("controller settings"));

    controller["delta"] = serde_json::json!(0.05);
    std::fs::write(&file, policy(&controller)).unwrap();
    let out = run(&[
        "simulate",
        "--policy",
        path(&file),
        "--trials",
        "30",
        "--out",
        path(&dir.path().join("b")),
        "--json",
    ]);
    let coarse = json_of(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("controller settings") && stderr.contains("0.05"),
        "{stderr}"
    );
    assert_ne!(same["mean_score"], coarse["mean_score"]);
    let dataset = dir.path().join("ds");
    let ingest = run(&[
        "ingest",
        path(&dir.path().join("b").join("coarse-s0-0000")),
        "--out",
        path(&dataset),
    ]);
    assert!(ingest.status.success());
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dataset.join("manifest.json")).unwrap()).unwrap();
    let recorded = &manifest["sources"][0]["metadata"]["controller"]["delta"];
    assert_eq!(recorded.as_f64(), Some(0.05), "{manifest}");
}

#[test]
fn a_bad_policy_file_is_bad_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.json");
    std::fs::write(
        &file,
        r#"{"format":"graspbag-policy","version":1,"first_controller":"T4"}"#,
    )
    .unwrap();
    let out_dir = dir.path().join("out");
    let out = run(&[
        "simulate",
        "--policy",
        path(&file),
        "--trials",
        "3",
        "--out",
        path(&out_dir),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.json") && err.contains("T4"), "{err}");
    assert!(!out_dir.exists(), "no output for bad input");
    let missing = run(&[
        "simulate",
        "--policy",
        "/nonexistent/p.json",
        "--trials",
        "3",
        "--out",
        path(&out_dir),
    ]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/p.json"));
}

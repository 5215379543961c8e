//! End-to-end tests of issue 17's "validate once, where values enter": a policy's settings are
//! refused by every reader (replay as well as simulate), and the built-in policies' names are
//! unambiguous.

use std::path::Path;

use crate::support::{fixture, graspbag, names_in, path, simulate, stderr};

/// A policy file "always π_T12" with the controller settings `controller` (a JSON object).
fn policy_with_controller(dir: &Path, controller: &str) -> std::path::PathBuf {
    let file = dir.join("bad.json");
    std::fs::write(
        &file,
        format!(
            r#"{{"format": "graspbag-policy", "version": 1, "first_controller": "T12",
                "controller": {controller}}}"#
        ),
    )
    .unwrap();
    file
}

#[test]
fn finding_12_invalid_policy_settings_fail_replay() {
    let dir = tempfile::tempdir().unwrap();
    let recording = fixture("replay/recordings/explore-s11-0000");
    for (controller, name) in [
        (r#"{"delta": 0}"#, "controller.delta"),
        (r#"{"gain": -5}"#, "controller.gain"),
        (r#"{"max_step": 0}"#, "controller.max_step"),
    ] {
        let file = policy_with_controller(dir.path(), controller);
        let out = graspbag()
            .args([
                "replay",
                "--policy",
                path(&file),
                path(&recording),
                "--require",
                "frac_above_0.8>=0.85",
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(name) && err.contains("bad.json"), "{err}");
        // simulate refuses it the same way.
        let out = graspbag()
            .args([
                "simulate",
                "--trials",
                "1",
                "--policy",
                path(&file),
                "--out",
            ])
            .arg(dir.path().join("sims"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(stderr(&out).contains(name), "{}", stderr(&out));
    }
}

#[test]
fn finding_16_builtin_names_are_unambiguous() {
    let dir = tempfile::tempdir().unwrap();
    let cwd = dir.path();
    // A file named `native` in the working directory: `--policy native` is ambiguous.
    std::fs::write(
        cwd.join("native"),
        r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T1"}"#,
    )
    .unwrap();
    let simulate_in = |policy: &str, out: &str| {
        graspbag()
            .current_dir(cwd)
            .args([
                "simulate", "--trials", "2", "--policy", policy, "--out", out,
            ])
            .output()
            .unwrap()
    };
    let out = simulate_in("native", "a");
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("builtin:native") && err.contains("./native"),
        "{err}"
    );
    assert!(!cwd.join("a").exists());
    // Either spelling says which.
    let out = simulate_in("builtin:native", "b");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(names_in(&cwd.join("b")), ["native-s0-0000"]);
    let out = simulate_in("./native", "c");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(names_in(&cwd.join("c")), ["file-native-s0-0000"]);
    // A policy file named explore.json is not taken for the built-in explore.
    let explore = cwd.join("explore.json");
    std::fs::write(
        &explore,
        r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T12"}"#,
    )
    .unwrap();
    let out = cwd.join("d");
    simulate(&out, &["--trials", "2", "--policy", path(&explore)]);
    assert_eq!(names_in(&out), ["file-explore-s0-0000"]);
    // Without a file in the way, the bare names still work.
    let out = cwd.join("e");
    simulate(&out, &["--trials", "2", "--policy", "explore"]);
    assert_eq!(names_in(&out), ["explore-s0-0000"]);
}

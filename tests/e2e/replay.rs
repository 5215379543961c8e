//! End-to-end tests of `graspbag replay` (docs/design.md §6): the fixture policy passes its gate and
//! the "always π_T12" file fails it (exit 1), bad expressions are bad input (exit 2), a policy
//! replayed against its own recordings agrees everywhere and reproduces every score, replay's
//! prediction comes true online (issue 6), and the fixtures regenerate byte for byte.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use grasp::trial::Action;

use crate::support::{
    first_controller_policy, fit, fixture, ingest, json_of, learn, ok, path, read_json, root, run,
    sessions_in, simulate, stderr, stdout,
};

/// The fixture policy, learned from [`recordings`].
fn fixture_policy() -> PathBuf {
    fixture("replay/policy.json")
}

fn recordings() -> PathBuf {
    fixture("replay/recordings/explore-s11-0000")
}

/// The gate the fixture policy passes and "always π_T12" fails.
const GATE: [&str; 4] = [
    "--require",
    "frac_above_0.8>=0.8",
    "--require",
    "decisions.not_evaluable<=0.05",
];

/// `graspbag replay --policy POLICY INPUTS… ARGS…`, whatever its exit.
fn replay<S: AsRef<str>>(policy: &Path, inputs: &[S], args: &[&str]) -> Output {
    let mut all = vec!["replay", "--policy", path(policy)];
    all.extend(inputs.iter().map(AsRef::as_ref));
    all.extend(args);
    run(all)
}

#[test]
fn the_fixture_policy_passes_its_gate_and_writes_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let rows = dir.path().join("rows.parquet");
    let recordings = [path(&recordings()).to_owned()];
    let mut args = vec!["--out", path(&rows), "--json"];
    args.extend(GATE);
    let out = replay(&fixture_policy(), &recordings, &args);
    let v = json_of(&out);
    let err = stderr(&out);
    assert!(
        err.contains("requirement frac_above_0.8 >= 0.8: holds"),
        "{err}"
    );
    assert!(rows.is_file());

    // Exactly the keys of §6 (and a few more).
    for who in ["policy", "logged"] {
        for key in [
            "frac_above_0.8",
            "frac_above_0.8_ci",
            "ci_method",
            "mean_score",
            "mean_score_ci",
        ] {
            assert!(!v[who][key].is_null(), "{who}.{key}");
        }
        assert_eq!(v[who]["ci_method"], "wilson");
        assert_eq!(v[who]["mean_score_ci_method"], "wilson_bounded");
        assert_eq!(v[who]["frac_above_0.8_ci"].as_array().unwrap().len(), 2);
        assert_eq!(v[who]["trials"], 60);
        assert!(v[who]["decisions"].as_u64().unwrap() >= 60, "{who}");
    }
    let d = &v["decisions"];
    let shares: f64 = ["agreed", "reprobed", "not_evaluable"]
        .iter()
        .map(|k| d[k].as_f64().unwrap())
        .sum();
    assert!((shares - 1.0).abs() < 1e-12, "{d}");
    assert_eq!(v["trials"]["total"], 60);
    assert_eq!(v["trials"]["evaluable"], 60);
    assert!(v["fallbacks"].is_u64());
    for family in ["cube", "cylinder", "prism"] {
        assert!(v["per_family"][family]["policy"]["frac_above_0.8"].is_f64());
        assert!(v["per_family"][family]["logged"]["mean_score_ci"].is_array());
    }
    // The table for people.
    let table = stdout(ok(&replay(&fixture_policy(), &recordings, &GATE)));
    assert!(
        table.contains("agreed with the log") && table.contains("prism"),
        "{table}"
    );
}

#[test]
fn always_t12_fails_the_gate_with_a_line_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = first_controller_policy(dir.path(), "t12.json", "T12");
    let mut args = vec!["--json"];
    args.extend(GATE);
    let out = replay(&bad, &[path(&recordings())], &args);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    let line = err
        .lines()
        .find(|l| l.contains("FAILED"))
        .unwrap_or_else(|| panic!("no failing line in {err}"));
    assert!(line.contains("frac_above_0.8 >= 0.8"), "{line}");
    assert!(line.contains("policy.frac_above_0.8 = "), "{line}");
    assert!(line.contains("wilson"), "{line}");
    assert!(line.contains("on 60 evaluable trials"), "{line}");
    // The summary is still printed.
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["policy"]["frac_above_0.8"].as_f64().unwrap() < 0.8);
}

/// Each bad `--require` is refused with a message naming it; the messages are snapshotted.
#[test]
fn bad_expressions_and_unknown_paths_are_bad_input() {
    let recordings = [path(&recordings()).to_owned()];
    let mut messages = String::new();
    for expr in [
        "frac_above_0.8",
        "frac_above_0.8>=high",
        "frac_above_0.8=0.8",
        "no_such_figure>=0.5",
        "decisions.agreement>=0.5",
        "per_family>=0.5",
    ] {
        let out = replay(&fixture_policy(), &recordings, &["--require", expr]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{expr}: {err}");
        assert!(err.contains(expr), "{expr}: {err}");
        assert!(out.stdout.is_empty(), "{expr}");
        messages += &format!("--require {expr}\n{err}\n");
    }
    insta::assert_snapshot!("replay_bad_requirements", messages);
    // A missing recording too, named.
    let out = replay(&fixture_policy(), &["/nonexistent/bag"], &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("/nonexistent/bag"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn self_replay_agrees_at_every_decision_and_reproduces_every_score() {
    let dir = tempfile::tempdir().unwrap();
    let sims = dir.path().join("sims");
    let online = simulate(
        &sims,
        &[
            "--policy",
            path(&fixture_policy()),
            "--seed",
            "5",
            "--trials",
            "150",
            "--trials-per-session",
            "60",
        ],
    );
    let sessions = sessions_in(&sims);
    assert_eq!(sessions.len(), 3);
    let v = json_of(&replay(
        &fixture_policy(),
        &sessions,
        &["--json", "--require", "decisions.agreed==1"],
    ));
    assert_eq!(v["decisions"]["agreed"], 1.0);
    assert_eq!(v["trials"]["total"], 150);
    assert_eq!(v["trials"]["from_log"], 150);
    // Every logged score reproduced: the policy's figures are the log's, to the bit, and the
    // log's are what simulate reported.
    assert_eq!(v["policy"], v["logged"]);
    assert_eq!(v["per_family"].as_object().unwrap().len(), 3);
    for f in v["per_family"].as_object().unwrap().values() {
        assert_eq!(f["policy"], f["logged"]);
    }
    assert_eq!(v["policy"]["frac_above_0.8"], online["frac_above_0.8"]);
    assert_eq!(v["policy"]["mean_score"], online["mean_score"]);
    assert_eq!(v["fallbacks"], online["fallbacks"]);
}

/// Issue 6, "prediction comes true": 600 fresh explore trials (seed 101), the fixture policy
/// replayed against them, and the same policy run online on the same objects (seed 101). The
/// two fractions above 0.8 must differ by at most 1.96·√(se_replay² + se_online²).
///
/// The issue also asks that `decisions.agreed` be at least 0.3. No log but the policy's own
/// can give that: a learned policy switches at the first change of its membership pattern
/// (mostly after probe 2), and a log agrees with it at most up to its first switch or
/// termination unless the log takes that very action there. The test measures that ceiling on
/// the policy's online run over the same objects — the share of its decisions made before its
/// first non-Keep action: 0.275 for the fixture policy, 0.260 for the study's seed-0 policy —
/// and requires replay to reach most of it (≥ 0.7 of the ceiling; it reaches 0.81: 0.2225).
/// Replay leaning less on the log than it can (leaving the log early, counting re-probed
/// decisions as agreed) fails.
#[test]
fn the_prediction_comes_true_online() {
    let dir = tempfile::tempdir().unwrap();
    let explore = dir.path().join("explore");
    let policy = fixture_policy();
    let trials = ["--seed", "101", "--trials", "600"];
    simulate(&explore, &[&["--policy", "explore"][..], &trials].concat());
    let online = simulate(
        &dir.path().join("online"),
        &[&["--policy", path(&policy)][..], &trials].concat(),
    );
    let replayed = json_of(&replay(&policy, &sessions_in(&explore), &["--json"]));

    let p = replayed["policy"]["frac_above_0.8"].as_f64().unwrap();
    let n_replay = replayed["trials"]["evaluable"].as_f64().unwrap();
    let q = online["frac_above_0.8"].as_f64().unwrap();
    let n_online = online["trials"].as_f64().unwrap();
    let se = (p * (1.0 - p) / n_replay + q * (1.0 - q) / n_online).sqrt();
    let bound = 1.96 * se;
    let agreed = replayed["decisions"]["agreed"].as_f64().unwrap();
    eprintln!(
        "replay {p:.4} (n {n_replay}), online {q:.4} (n {n_online}), |diff| {:.4} <= {bound:.4}; \
         decisions agreed {agreed:.3}, re-probed {:.3}; trials from the log {}, re-probed {}",
        (p - q).abs(),
        replayed["decisions"]["reprobed"],
        replayed["trials"]["from_log"],
        replayed["trials"]["reprobed"],
    );
    assert_eq!(n_replay, 600.0);
    assert!(
        (p - q).abs() <= bound,
        "replay {p} vs online {q}: bound {bound}"
    );
    assert!(agreed >= 0.18, "decisions.agreed {agreed}");

    // The ceiling: the online run's decisions (the first controller, then one per `act`) made
    // before its first switch or termination.
    let dataset = dir.path().join("online-dataset");
    ok(&ingest(&sessions_in(&dir.path().join("online")), &dataset));
    let (mut before, mut total) = (0usize, 0usize);
    learn::offline::for_each_logged_trial::<learn::offline::OfflineError>(&dataset, |trial| {
        let actions: Vec<Action> = trial.steps.iter().filter_map(|(_, a)| *a).collect();
        total += 1 + actions.len();
        before += 1 + actions.iter().take_while(|a| **a == Action::Keep).count();
        Ok(())
    })
    .unwrap();
    let ceiling = before as f64 / total as f64;
    eprintln!("ceiling of agreement with a log other than the policy's own: {ceiling:.4}");
    assert!(
        agreed <= ceiling + 0.02 && agreed >= 0.7 * ceiling,
        "decisions.agreed {agreed} against a ceiling of {ceiling}"
    );
}

/// The fixtures are what fixtures/README.md's commands make, byte for byte.
#[test]
fn the_fixtures_regenerate_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("recordings");
    simulate(
        &rec,
        &[
            "--trials", "60", "--policy", "explore", "--seed", "11", "--world", "planar",
        ],
    );
    for file in ["metadata.yaml", "explore-s11-0000_0.mcap"] {
        let fresh = std::fs::read(rec.join("explore-s11-0000").join(file)).unwrap();
        let committed = std::fs::read(recordings().join(file)).unwrap();
        assert!(
            fresh == committed,
            "fixtures/replay/recordings: {file} drifted"
        );
    }
    let dataset = dir.path().join("dataset");
    let models = dir.path().join("models.json");
    let policy = dir.path().join("policy.json");
    ok(&ingest(&[rec.join("explore-s11-0000")], &dataset));
    ok(&fit(&dataset, &models, &[]));
    ok(&learn(&dataset, &models, &policy, &["--seed", "11"]));
    let fresh = std::fs::read(&policy).unwrap();
    let committed = std::fs::read(fixture_policy()).unwrap();
    assert!(fresh == committed, "fixtures/replay/policy.json drifted");
}

/// Issue 13: no pass on thin evidence. On the rosbags fixture 1 trial of 5 is evaluable (the
/// policy agrees with the log to its end); a gate on it fails by default, exit 1, with a line
/// naming the count, whether on the fraction or on its interval's lower bound — and passes only
/// when the lab lowers `--min-evaluable` itself. The interval of one trial is not [1, 1].
#[test]
fn a_gate_on_one_evaluable_trial_fails_and_names_the_count() {
    let bag = fixture("rosbags/rosbags_session");
    for expr in ["frac_above_0.8>=0.85", "frac_above_0.8_ci.0>=0.5"] {
        let out = replay(
            &fixture_policy(),
            &[path(&bag)],
            &["--json", "--require", expr],
        );
        assert_eq!(out.status.code(), Some(1), "{expr}: {}", stderr(&out));
        let err = stderr(&out);
        let line = err
            .lines()
            .find(|l| l.contains("FAILED"))
            .unwrap_or_else(|| panic!("{err}"));
        assert!(
            line.contains("rests on 1 evaluable trial, fewer than --min-evaluable 30"),
            "{line}"
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(
            (v["trials"]["evaluable"].clone(), v["min_evaluable"].clone()),
            (1.into(), 30.into())
        );
        assert_eq!(v["policy"]["trials"], 1);
        let lower = v["policy"]["frac_above_0.8_ci"][0].as_f64().unwrap();
        assert!(lower < 0.25, "one trial's interval starts at {lower}");
    }
    let out = replay(
        &fixture_policy(),
        &[path(&bag)],
        &["--require", "frac_above_0.8>=0.85", "--min-evaluable", "1"],
    );
    let err = stderr(&out);
    let line = err.lines().find(|l| l.contains("requirement")).unwrap();
    assert!(line.contains("on 1 evaluable trial"), "{line}");
}

/// A recording without a metadata record (the rosbags fixture: a robot-like log with an unknown
/// object, an aborted trial and a μ0 the log does not carry) cannot be re-probed: its trials
/// are not evaluable from their first disagreement, replay says so, and the gate on
/// `decisions.not_evaluable` catches it.
#[test]
fn a_recording_without_a_world_is_not_evaluable_from_its_first_disagreement() {
    let bag = fixture("rosbags/rosbags_session");
    let out = replay(
        &fixture_policy(),
        &[path(&bag)],
        &["--json", "--require", "decisions.not_evaluable<=0.05"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("cannot be re-probed") && err.contains("no graspbag metadata record"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["trials"]["total"], 5);
    assert!(v["trials"]["evaluable"].as_u64().unwrap() < 5);
    assert!(v["decisions"]["not_evaluable"].as_f64().unwrap() > 0.05);
    assert_eq!(v["decisions"]["reprobed"], 0.0);
}

/// The same robot-like recording, re-probed in a world given with `--world` (issue 12). Its
/// objects stand 10 cm above the hand frame's origin, so the default 3-D world's grasp centre
/// (the origin) lies outside them and its trials are refused by name
/// (`centre_outside_object`). A world whose grasp centre and palm are where this robot's are
/// makes its trials of known objects evaluable by re-probing; the unknown object and the mesh
/// stay not evaluable, by name.
#[test]
fn a_world_given_with_world_makes_a_robot_recording_re_probable() {
    let bag = fixture("rosbags/rosbags_session");
    let out = replay(
        &fixture_policy(),
        &[path(&bag)],
        &["--json", "--world", "stanford-jpl-3d"],
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["trials"]["not_evaluable"]["reprobe_centre_outside_object"], 3,
        "{v}"
    );

    let dir = tempfile::tempdir().unwrap();
    let mut world = serde_json::to_value(sim::WorldDoc::stanford_jpl_3d()).unwrap();
    world["spatial"]["grasp_centre"] = serde_json::json!([0.0, 0.0, 0.095]);
    world["spatial"]["reach"]["chains"]["hand"]["palm"]["xyz"] =
        serde_json::json!([0.0, 0.0, 0.18]);
    let file = dir.path().join("robot-world.json");
    #[allow(clippy::disallowed_methods)] // test set-up
    std::fs::write(&file, world.to_string()).unwrap();
    let out = replay(
        &fixture_policy(),
        &[path(&bag)],
        &["--json", "--world", path(&file)],
    );
    assert!(
        !stderr(&out).contains("no graspbag metadata record"),
        "{}",
        stderr(&out)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["trials"]["total"], 5);
    assert!(
        v["trials"]["not_evaluable"]
            .get("reprobe_centre_outside_object")
            .is_none(),
        "{v}"
    );
    assert!(v["decisions"]["reprobed"].as_f64().unwrap() > 0.0, "{v}");
    let bad = replay(
        &fixture_policy(),
        &[path(&bag)],
        &["--world", "no-such-world.json"],
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        stderr(&bad).contains("no-such-world.json"),
        "{}",
        stderr(&bad)
    );
}

/// Issue 12: a world with mesh objects, through the binary. `simulate` writes each `mesh_uri`
/// relative to its recording, so the recording replays from wherever it was written; its chains
/// hand writes `/hand/joints` before every probe. The world document's refusals name the mesh.
#[test]
fn a_mesh_world_records_mesh_uris_relative_to_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let world = fixture("worlds/meshes.json");
    let out = dir.path().join("deep/sessions");
    simulate(
        &out,
        &["--trials", "30", "--seed", "2", "--world", path(&world)],
    );
    let bag = out.join("native-s2-0000");
    let recording = replay::input::read_recording(&bag, &Default::default(), None).unwrap();
    let uris: std::collections::BTreeSet<String> = recording
        .trials
        .iter()
        .filter_map(|t| t.log.object.as_ref())
        .filter(|o| o.label == "mesh")
        .map(|o| o.mesh_uri.clone())
        .collect();
    assert!(!uris.is_empty());
    for uri in &uris {
        assert!(uri.starts_with("../"), "{uri} is relative to the recording");
        assert!(
            bag.join(uri).is_file(),
            "{uri} resolves from {}",
            bag.display()
        );
    }
    let inspect = ok(&run(["inspect", path(&bag)])).clone();
    assert!(
        stdout(&inspect).contains("/hand/joints"),
        "{}",
        stdout(&inspect)
    );
    let v = json_of(&replay(
        &fixture_policy(),
        &[path(&bag)],
        &[
            "--json",
            "--require",
            "frac_above_0.8>=0.0",
            "--min-evaluable",
            "1",
        ],
    ));
    assert_eq!(v["trials"]["total"], 30, "{v}");
    assert!(
        v["trials"]["not_evaluable"]
            .get("reprobe_unknown_mesh")
            .is_none(),
        "{v}"
    );
    assert!(v["per_family"].get("mesh").is_some(), "{v}");

    // A world whose mesh is missing, or not a mesh, is refused naming it.
    let mut doc = read_json(&world);
    doc["spatial"]["reach"]["chains"]["hand"]["urdf"] =
        serde_json::Value::from(path(&root().join("hand/hands/stanford_jpl.urdf")));
    doc["spatial"]["meshes"] = serde_json::json!([{"uri": "nowhere.stl"}]);
    let file = dir.path().join("missing.json");
    #[allow(clippy::disallowed_methods)] // test set-up
    std::fs::write(&file, doc.to_string()).unwrap();
    let bad = run(["world", "show", path(&file)]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("nowhere.stl"), "{}", stderr(&bad));
    doc["spatial"]["meshes"] = serde_json::json!([{"uri": path(&world)}]);
    #[allow(clippy::disallowed_methods)] // test set-up
    std::fs::write(&file, doc.to_string()).unwrap();
    let bad = run([
        "simulate",
        "--world",
        path(&file),
        "--trials",
        "1",
        "--out",
        path(&dir.path().join("x")),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        stderr(&bad).contains("a mesh must be .stl or .obj"),
        "{}",
        stderr(&bad)
    );
}

/// Issue 13: calibration against the log. 400 explore trials recorded in the default world, and
/// the same recorded in worlds whose tactile noise is doubled, whose objects are 15% larger than
/// their recorded descriptions, or whose fingers reach 20° farther — each with a metadata record
/// that describes the default world, so that replay's simulator is not the log's world. In the
/// matched world the score bias's interval covers 0 and nothing is flagged; each mismatched world
/// is flagged by the contact figure that sees it (replay/tests/coverage.rs holds every estimate
/// against the online truth in these worlds). A recording that does not name its behaviour
/// policy gets no calibration re-probes, counted by name.
#[test]
fn calibration_reprobes_the_logs_own_choices() {
    use grasp::policies::Explore;
    use grasp::trial::TrialSpec;
    use sim::{SimSettings, Simulator};
    let dir = tempfile::tempdir().unwrap();
    let seed = 202;
    let default_world = SimSettings::default().with_seed(seed);
    let mut metadata = default_world.to_metadata_record();
    metadata.insert(
        "behaviour".to_owned(),
        serde_json::to_string(&grasp::policies::Behaviour::explore()).unwrap(),
    );
    let mut noisy = default_world.clone();
    noisy.noise.position_sigma *= 2.0;
    noisy.noise.normal_sigma_deg *= 2.0;
    let mut larger = default_world.clone();
    let o = &mut larger.simulator.objects;
    for range in [&mut o.cube_edge, &mut o.cylinder_radius, &mut o.prism_side] {
        range[0] *= 1.15;
        range[1] *= 1.15;
    }
    let mut reach = default_world.clone();
    for f in reach.hand.fingers.iter_mut() {
        f.arc_deg[0] -= 20.0;
        f.arc_deg[1] += 20.0;
    }
    let specs: Vec<TrialSpec> = (0..400)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let calibration = |name: &str, world: SimSettings, metadata: &BTreeMap<String, String>| {
        let shrink = if name == "objects-larger" { 1.15 } else { 1.0 };
        let sim = Simulator::new(world).unwrap();
        let mut records = sim::run_trials(&sim, &specs, |_| Explore::new());
        for r in &mut records {
            for v in r.object.dimensions.iter_mut() {
                *v /= shrink;
            }
        }
        let bag = dir.path().join(name);
        sim::record::record_session(&bag, &records, metadata.clone()).unwrap();
        let out = replay(&fixture_policy(), &[path(&bag)], &["--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let c = v["calibration"].clone();
        eprintln!(
            "{name}: bias {} {} on {} trials, flips {}, KS {}, contacts {}, mismatch {} {}",
            c["score_bias"],
            c["score_bias_ci"],
            c["trials"],
            c["flips"],
            c["ks_distance"],
            c["contacts"],
            c["mismatch"],
            c["mismatch_by"]
        );
        (c, stderr(&out))
    };
    let (matched, _) = calibration("matched", default_world.clone(), &metadata);
    assert!(matched["trials"].as_u64().unwrap() >= 360, "{matched}");
    assert_eq!(matched["attempted"], matched["trials"], "{matched}");
    let ci = &matched["score_bias_ci"];
    assert!(
        ci[0].as_f64().unwrap() < 0.0 && ci[1].as_f64().unwrap() > 0.0,
        "{matched}"
    );
    assert!(
        ci[1].as_f64().unwrap() - ci[0].as_f64().unwrap() < 0.1,
        "{matched}"
    );
    assert_eq!(matched["mismatch"], false);
    assert_eq!(matched["mismatch_by"], serde_json::json!([]));
    assert_eq!(matched["mismatches"], 0);
    assert_eq!(matched["score_bias_ci_method"], "student_t");
    assert!(matched["ks_distance"].as_f64().unwrap() < 0.12, "{matched}");
    let contacts = &matched["contacts"];
    assert!(
        contacts["contacts"].as_u64().unwrap() > 10_000,
        "{contacts}"
    );
    for key in ["normal_rms", "plane_rms"] {
        assert!(
            (contacts[key].as_f64().unwrap() - 1.0).abs() < 0.05,
            "{contacts}"
        );
    }
    for (name, world, by) in [
        ("noise-doubled", noisy, "plane_rms"),
        ("objects-larger", larger, "normal_bias"),
        ("reach-farther", reach, "beyond_reach"),
    ] {
        let (c, _) = calibration(name, world, &metadata);
        assert!(c["trials"].as_u64().unwrap() >= 360, "{name}: {c}");
        assert_eq!(c["mismatch"], true, "{name}: {c}");
        assert!(c["mismatches"].as_u64().unwrap() >= 1, "{name}: {c}");
        assert!(
            c["mismatch_by"].as_array().unwrap().iter().any(|m| m == by),
            "{name}: {c}"
        );
    }
    // Without `behaviour` in the metadata record: no calibration, by name, and a note.
    let mut unnamed = metadata.clone();
    unnamed.remove("behaviour");
    let (c, err) = calibration("unnamed", default_world, &unnamed);
    assert_eq!(c["trials"], 0);
    assert!(
        c["failed"]["behaviour_unknown"].as_u64().unwrap() >= 360,
        "{c}"
    );
    assert!(err.contains("no calibration"), "{err}");
}

/// Issue 13: the summary shows re-probing, IS and DR side by side, and `--require` names any of
/// them; a gate on an estimate whose effective sample size is below `--min-evaluable` fails and
/// says so, and `--replicates` changes DR's model, not IS.
#[test]
fn is_and_dr_stand_beside_reprobing_and_can_be_gated_on() {
    let out = ok(&replay(
        &fixture_policy(),
        &[path(&recordings())],
        &["--json"],
    ))
    .clone();
    let v = json_of(&out);
    for key in ["is", "dr"] {
        let e = &v[key];
        for field in [
            "frac_above_0.8",
            "frac_above_0.8_ci",
            "mean_score",
            "ess",
            "trials",
        ] {
            assert!(!e[field].is_null(), "{key}.{field}: {e}");
        }
        assert_eq!(e["trials"], 60, "{e}");
        assert_eq!(e["unsupported"], 0, "{e}");
    }
    assert_eq!(v["is"]["ci_method"], "wilson_kish");
    assert_eq!(v["dr"]["ci_method"], "student_t");
    let is_ess = v["is"]["ess"].as_f64().unwrap();
    assert!((1.0..30.0).contains(&is_ess), "{is_ess}");
    // The IS figure rests on its effective sample size: thin.
    let gate = replay(
        &fixture_policy(),
        &[path(&recordings())],
        &["--require", "is.frac_above_0.8>=0"],
    );
    assert_eq!(gate.status.code(), Some(1), "{}", stderr(&gate));
    assert!(stderr(&gate).contains("thin evidence"), "{}", stderr(&gate));
    // The same gate holds when the lab accepts that little.
    let gate = replay(
        &fixture_policy(),
        &[path(&recordings())],
        &["--require", "is.frac_above_0.8>=0", "--min-evaluable", "1"],
    );
    assert_eq!(gate.status.code(), Some(0), "{}", stderr(&gate));
    let four = json_of(ok(&replay(
        &fixture_policy(),
        &[path(&recordings())],
        &["--json", "--replicates", "4"],
    )));
    assert_eq!(four["is"], v["is"]);
    assert_ne!(
        four["dr"]["frac_above_0.8_ci"],
        v["dr"]["frac_above_0.8_ci"]
    );
    assert_eq!(four["policy"], v["policy"]);
}

/// Issue 13: a recording made by a policy file names it by sha256; `--behaviour FILE` hands
/// replay that file. Replayed against its own recordings with it, IS weighs every trial 1 and is
/// the log; without it, or with another file, the reason is named and counted.
#[test]
fn a_policy_file_behaviour_is_matched_by_sha256() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    simulate(
        &logs,
        &[
            "--trials",
            "40",
            "--seed",
            "9",
            "--policy",
            path(&fixture_policy()),
        ],
    );
    let sessions = sessions_in(&logs);
    let with = |args: &[&str]| {
        let mut all = vec!["--json"];
        all.extend(args);
        json_of(ok(&replay(&fixture_policy(), &sessions, &all)))
    };
    let v = with(&["--behaviour", path(&fixture_policy())]);
    assert_eq!(v["is"]["failed"], serde_json::json!({}), "{}", v["is"]);
    assert_eq!(v["is"]["frac_above_0.8"], v["logged"]["frac_above_0.8"]);
    assert!((v["is"]["ess"].as_f64().unwrap() - 40.0).abs() < 1e-9);
    let v = with(&[]);
    assert_eq!(v["is"]["failed"]["behaviour_unknown"], 40, "{}", v["is"]);
    let other = first_controller_policy(dir.path(), "t12.json", "T12");
    let out = replay(&other, &sessions, &["--json", "--behaviour", path(&other)]);
    let v = json_of(ok(&out));
    assert_eq!(v["dr"]["failed"]["behaviour_unknown"], 40, "{}", v["dr"]);
    assert!(
        stderr(&out).contains("--behaviour's has sha256"),
        "{}",
        stderr(&out)
    );
    // The right file with another policy under test: calibration re-probes the log's choices
    // with the file, and IS/DR see that a deterministic behaviour does not cover a policy that
    // leaves it.
    let out = replay(
        &other,
        &sessions,
        &["--json", "--behaviour", path(&fixture_policy())],
    );
    let v = json_of(ok(&out));
    assert!(
        v["calibration"]["trials"].as_u64().unwrap() > 20,
        "{}",
        v["calibration"]
    );
    assert!(v["is"]["unsupported"].as_u64().unwrap() > 0, "{}", v["is"]);
}

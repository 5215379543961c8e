//! End-to-end tests of the offline workflow: `simulate` → `ingest` → `fit` (→ `learn`).

use std::path::{Path, PathBuf};

use grasp::policies::Explore;
use grasp::trial::TrialSpec;
use learn::model::{ModelSet, SegmentObservations};
use sim::{SimSettings, Simulator};

use crate::support::{
    fit, ingest, json_of, learn, ok, path, run, sessions_in, simulate, stderr, stdout,
};

/// Records `trials` explore trials of `seed` and ingests them into DIR/dataset.
fn explore_dataset(dir: &Path, trials: u32, seed: u64) -> PathBuf {
    let sessions = dir.join("sessions");
    simulate(
        &sessions,
        &[
            "--policy",
            "explore",
            "--trials",
            &trials.to_string(),
            "--seed",
            &seed.to_string(),
        ],
    );
    let dataset = dir.join("dataset");
    ok(&ingest(&sessions_in(&sessions), &dataset));
    dataset
}

/// Seed 0, 400 explore trials. The models before merging are one per converged segment with at
/// least 3 finite (ε, ε̇) observations: counted here independently, from the same trials run
/// through the library (the records the recorder wrote), not from the tables. After merging by
/// the χ²(3) test at 0.999 the simulator's explore logs leave 77–88 models over seeds 0–4 (their
/// ~650 fitted segments are twice the study's, so the test separates more of them); the test
/// takes 40–100.
#[test]
fn fit_of_400_explore_trials_has_one_model_per_fitted_segment() {
    let dir = tempfile::tempdir().unwrap();
    let (trials, seed) = (400, 0);
    let dataset = explore_dataset(dir.path(), trials, seed);
    let models_path = dir.path().join("models.json");
    let v = json_of(&fit(&dataset, &models_path, &["--json"]));

    // The world `simulate` records by default.
    let world = sim::WorldDoc::load(sim::world::DEFAULT_WORLD).unwrap();
    let simulator = Simulator::new(world.settings(seed, Default::default())).unwrap();
    let specs: Vec<TrialSpec> = (0..trials)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let records = sim::run_trials(&simulator, &specs, |_| Explore::new());
    let segments: Vec<SegmentObservations> = records
        .iter()
        .flat_map(SegmentObservations::from_record)
        .collect();
    let fitted = segments
        .iter()
        .filter(|s| {
            s.observations
                .iter()
                .filter(|(e, d)| e.is_finite() && d.is_finite())
                .count()
                >= 3
        })
        .count();

    assert_eq!(v["dataset_counts"]["trials"], trials);
    assert_eq!(v["dataset_counts"]["converged"], segments.len());
    assert_eq!(v["models"]["segments"], segments.len());
    assert_eq!(v["models"]["before"], fitted, "{v}");
    let after = v["models"]["after"].as_u64().unwrap();
    assert!((40..=100).contains(&after), "{after} models after merging");
    let per: u64 = ["T1", "T2", "12", "T12"]
        .iter()
        .map(|c| v["per_controller"][c]["after"].as_u64().unwrap())
        .sum();
    assert_eq!(per, after);

    let models = ModelSet::read(&models_path).unwrap();
    assert_eq!(models.counts.before, fitted);
    assert_eq!(models.models.len() as u64, after);
    let support: u32 = models.models.iter().map(|m| m.support).sum();
    assert_eq!(support as usize, fitted);
    for m in &models.models {
        let labelled: u32 = m
            .labels
            .iter()
            .filter(|(l, _)| ["cylinder", "cube", "prism"].contains(&l.as_str()))
            .map(|(_, n)| n)
            .sum();
        assert_eq!(labelled, m.support, "model {} labels {:?}", m.id, m.labels);
    }

    // The table for people names every controller; --target-models fixes the count.
    let m60 = dir.path().join("m60.json");
    let text = stdout(ok(&fit(&dataset, &m60, &["--target-models", "60"])));
    for needle in ["before merging", "T1", "T2", "12", "T12", "60 after"] {
        assert!(text.contains(needle), "{needle} in {text}");
    }
}

#[test]
fn fit_of_a_missing_dataset_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("m.json");
    let out = fit(&dir.path().join("nothing"), &models, &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("nothing") && err.contains("not a dataset"),
        "{err}"
    );
    assert!(!models.exists());
}

/// The offline acceptance check of issue 5: `simulate --policy explore --trials 400` (seed 0) →
/// ingest → fit → learn gives a policy that, on 1000 shared fresh objects (trials 0–999 of seed
/// 1), scores at least the online-learned policy's fraction minus 5 points (the study of seed 0,
/// evaluated with `--eval-trials 1000` on exactly those objects), with a nonzero share of logged
/// transitions. With re-probing (the default) the re-probed transitions are counted (> 0) beside
/// the logged ones, in the summary and in the policy's provenance, and the policy on those 1000
/// objects is at least as good as the `--no-reprobe` one minus 3 points (measured: 0.935 with
/// re-probing, 0.918 logged only).
#[test]
fn learn_from_400_explore_trials_nearly_matches_online_learning() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = explore_dataset(dir.path(), 400, 0);
    let models = dir.path().join("models.json");
    ok(&fit(&dataset, &models, &[]));
    let policy = dir.path().join("offline.json");
    let v = json_of(&learn(&dataset, &models, &policy, &["--json"]));
    let logged = v["transitions"]["log"].as_u64().unwrap();
    let reprobed = v["transitions"]["reprobe"].as_u64().unwrap();
    assert!(logged > 1000, "{v}");
    assert!(reprobed > 0, "{v}");
    assert_eq!(v["log"]["trials"], 400);
    assert_eq!(
        v["reprobe"]["trials"], 400,
        "every trial is re-probable: {v}"
    );

    // --no-reprobe: the logged transitions only.
    let logged_only = dir.path().join("logged.json");
    let text = stdout(ok(&learn(
        &dataset,
        &models,
        &logged_only,
        &["--no-reprobe"],
    )));
    assert!(
        text.contains(&format!("{logged} logged, 0 re-probed")),
        "{text}"
    );

    let file = learn::policy::PolicyFile::read(&policy).unwrap();
    assert_eq!(file.provenance.method, "offline");
    assert_eq!(file.provenance.counts["transitions_log"], logged);
    assert_eq!(file.provenance.counts["transitions_reprobe"], reprobed);
    assert!(file.provenance.dataset_sha256.is_some());
    assert_eq!(
        file.controller,
        Some(SimSettings::default().controller),
        "the dataset's controller settings"
    );
    let file = learn::policy::PolicyFile::read(&logged_only).unwrap();
    assert_eq!(file.provenance.counts["transitions_reprobe"], 0);

    let evaluate = |policy: &Path, name: &str| {
        simulate(
            &dir.path().join(name),
            &["--policy", path(policy), "--seed", "1", "--trials", "1000"],
        )["frac_above_0.8"]
            .as_f64()
            .unwrap()
    };
    let off = evaluate(&policy, "eval");
    let log_only = evaluate(&logged_only, "eval-logged");
    let online = json_of(&run([
        "experiment",
        "--seed",
        "0",
        "--eval-trials",
        "1000",
        "--out",
        path(&dir.path().join("study")),
        "--json",
    ]));
    let on = online["learned"]["frac_above_0.8"].as_f64().unwrap();
    let native = online["native"]["frac_above_0.8"].as_f64().unwrap();
    eprintln!(
        "1000 objects of seed 1: offline {off:.3} (logged only {log_only:.3}), online {on:.3}, native {native:.3}"
    );
    assert!(off >= on - 0.05, "offline {off}, online {on}");
    assert!(off - native >= 0.2, "offline {off}, native {native}");
    assert!(
        off >= log_only - 0.03,
        "re-probed {off}, logged only {log_only}"
    );
}

#[test]
fn learn_names_a_bad_models_file() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models.json");
    std::fs::write(&models, "{}").unwrap();
    let policy = dir.path().join("p.json");
    // The dataset is not the directory of the outputs: an output inside it is refused first.
    let out = learn(&dir.path().join("dataset"), &models, &policy, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("models.json"));
    assert!(!policy.exists());
}

/// `learn --max-reprobes N` caps the re-probes of each logged trial at N, says so in its JSON
/// and in the policy's provenance; `--no-reprobe` re-probes nothing and records no cap.
#[test]
fn learn_caps_reprobes_per_trial() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = dir.path().join("dataset");
    let models = dir.path().join("models.json");
    ok(&ingest(
        &[crate::support::fixture(
            "replay/recordings/explore-s11-0000",
        )],
        &dataset,
    ));
    ok(&fit(&dataset, &models, &[]));
    let learn_json = |name: &str, args: &[&str]| {
        let policy = dir.path().join(name);
        let mut all = vec!["--json"];
        all.extend(args);
        let summary = json_of(&learn(&dataset, &models, &policy, &all));
        let provenance = crate::support::read_json(&policy)["provenance"].clone();
        (summary, provenance)
    };
    let (one, one_provenance) = learn_json("one.json", &["--max-reprobes", "1"]);
    let (three, _) = learn_json("three.json", &["--max-reprobes", "3"]);
    let (none, none_provenance) = learn_json("none.json", &["--no-reprobe"]);
    let trials = one["reprobe"]["trials"].as_u64().unwrap();
    let run_one =
        one["reprobe"]["reprobes"].as_u64().unwrap() + one["reprobe"]["failed"].as_u64().unwrap();
    assert_eq!(trials, 60);
    // Each of the 60 trials has more than 3 re-probable alternatives: the cap binds exactly.
    assert_eq!(run_one, trials);
    assert_eq!(three["reprobe"]["reprobes"].as_u64().unwrap(), 3 * trials);
    assert_eq!(one["max_reprobes_per_trial"], 1);
    assert_eq!(one_provenance["counts"]["max_reprobes_per_trial"], 1);
    assert_eq!(none["reprobe"]["reprobes"], 0);
    assert!(none["max_reprobes_per_trial"].is_null());
    assert!(
        none_provenance["counts"]
            .get("max_reprobes_per_trial")
            .is_none()
    );
    assert!(
        one["transitions"]["reprobe"].as_u64().unwrap()
            < three["transitions"]["reprobe"].as_u64().unwrap()
    );
}

/// Issue 17.19: `fit` and `learn` were silent for minutes on a terminal. Their libraries report
/// progress (the binary draws it with indicatif, on a terminal only): fit through fitting,
/// comparing and merging, to the end of each stage; learn through every trial it learns from,
/// then its sweeps.
#[test]
fn finding_19_fit_and_learn_report_their_progress() {
    use learn::Progress;
    use std::sync::Mutex;
    let dir = tempfile::tempdir().unwrap();
    let dataset = explore_dataset(dir.path(), 40, 3);
    let seen: Mutex<Vec<Progress>> = Mutex::new(Vec::new());
    let record = |p: Progress| seen.lock().unwrap().push(p);
    let report = learn::offline::fit_dataset_with_progress(
        &dataset,
        &learn::model::FitSettings::default(),
        &learn::model::MergeSettings::default(),
        &record,
    )
    .unwrap();
    let fitted = report.models.counts.before as u64;
    let last = |what: &str, seen: &[Progress]| seen.iter().rev().find(|p| p.what == what).copied();
    {
        let seen = seen.lock().unwrap();
        let compared = last("models compared pairwise", &seen).expect("pairs reported");
        assert_eq!((compared.done, compared.total), (fitted, Some(fitted)));
        let merged = last("models merged", &seen).expect("merges reported");
        assert_eq!(merged.done, fitted - report.models.counts.after as u64);
        assert!(last("segments fitted", &seen).is_some());
    }
    seen.lock().unwrap().clear();
    let run = learn::offline::learn_dataset_with_progress(
        &dataset,
        &report.models,
        &learn::qlearn::LearnSettings::default(),
        &learn::qlearn::BatchSettings::default(),
        0,
        None,
        &record,
    )
    .unwrap();
    let seen = seen.lock().unwrap();
    let trials = last("trials learned from", &seen).expect("trials reported");
    assert_eq!(trials.done, run.log.trials as u64);
    assert!(seen.last().unwrap().what.contains("sweeps"));
}

/// `graspbag categorize`: models fitted on 300 explore trials of seed 0 name the family of 300
/// held-out explore trials of seed 1 well above chance (≈ 1/3 for three families), better from
/// five pooled grasps; the JSON says what each figure rests on. The models' labels are the
/// categories: a dataset whose objects the models do not know (the rosbags fixture) is an
/// error that says so, not an accuracy of nothing.
#[test]
fn categorize_names_held_out_objects_from_the_models_they_visit() {
    let dir = tempfile::tempdir().unwrap();
    let train = explore_dataset(&dir.path().join("train"), 300, 0);
    let models = dir.path().join("models.json");
    ok(&fit(&train, &models, &[]));
    let held_out = explore_dataset(&dir.path().join("held-out"), 300, 1);

    let v = json_of(ok(&run([
        "categorize",
        path(&held_out),
        "--models",
        path(&models),
        "--json",
    ])));
    let c = &v["categories"];
    assert_eq!(
        c["labels"],
        serde_json::json!(["cube", "cylinder", "prism"])
    );
    assert_eq!(v["log"]["trials"], 300);
    assert_eq!(c["grasps"], 300);
    let categorized = c["categorized"].as_u64().unwrap();
    assert!(categorized >= 295, "{c}");
    let pooled = c["pooled"].as_array().unwrap();
    let (one, five) = (&pooled[0], &pooled[3]);
    assert_eq!((one["k"].clone(), five["k"].clone()), (1.into(), 5.into()));
    assert_eq!(one["groups"].as_u64().unwrap(), categorized);
    assert_eq!(one["ci_method"], "wilson");
    let (accuracy, lower) = (
        one["accuracy"].as_f64().unwrap(),
        one["accuracy_ci"][0].as_f64().unwrap(),
    );
    eprintln!(
        "one grasp {accuracy:.3} (lower {lower:.3}), five {:.3}, chance {:.3}",
        five["accuracy"].as_f64().unwrap(),
        one["chance"].as_f64().unwrap()
    );
    assert!(one["chance"].as_f64().unwrap() < 0.4);
    assert!(lower > 0.5, "{one}");
    assert!(five["accuracy"].as_f64().unwrap() > accuracy, "{five}");
    let confusion: u64 = one["confusion"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|row| row.as_object().unwrap().values())
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(confusion, categorized);

    // The table for people says the same.
    let text = stdout(ok(&run([
        "categorize",
        path(&held_out),
        "--models",
        path(&models),
    ])));
    assert!(text.contains("trials categorised"), "{text}");
    assert!(text.contains("one grasp: true label"), "{text}");

    // Models of other objects (a mug and a bowl) know none of these labels: exit 2, naming the
    // counts, not an accuracy of nothing.
    let mut other: serde_json::Value = crate::support::read_json(&models);
    for (i, m) in other["models"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        let label = if i % 2 == 0 { "mug" } else { "bowl" };
        m["labels"] = serde_json::json!({ label: m["support"].clone() });
    }
    let other_models = dir.path().join("other-models.json");
    std::fs::write(&other_models, other.to_string()).unwrap();
    let out = run([
        "categorize",
        path(&held_out),
        "--models",
        path(&other_models),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let message = stderr(&out);
    assert!(
        message.contains("no grasp could be categorised")
            && message.contains("300 have no label among the models' (bowl, mug)"),
        "{message}"
    );
}

/// Issue 14: learn re-probes the trials of each batch in parallel; the policy it writes does not
/// depend on the number of threads (600 trials: three batches).
#[test]
fn learn_writes_the_same_policy_on_one_thread_and_on_two() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = explore_dataset(dir.path(), 600, 21);
    let models = dir.path().join("models.json");
    ok(&fit(&dataset, &models, &[]));
    let policy = |threads: &str| {
        let out = dir.path().join(format!("policy-{threads}.json"));
        let status = crate::support::graspbag()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "learn",
                path(&dataset),
                "--models",
                path(&models),
                "--out",
                path(&out),
            ])
            .args(["--max-reprobes", "2"])
            .output()
            .unwrap();
        ok(&status);
        std::fs::read(&out).unwrap()
    };
    assert_eq!(policy("1"), policy("2"));
}

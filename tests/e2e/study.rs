//! The acceptance checks of the learning issue (issue 5), as seeded tests of the study run
//! through the library, exactly as `graspbag experiment` runs it (the default simulator, seed S:
//! models from seed S + 2, online learning on seed S, evaluation on trials 0 … N − 1 of S + 1).
//!
//! Seeds: the headline checks use the default study, **seed 0** (1600 learning trials, 35 model
//! trials per family per controller, 600 shared evaluation objects). The short-learning check
//! uses **seeds 1–5** with 100 learning trials each. Every trial of the study is seeded by its
//! index, so these figures are exact for a given simulator and learner; the report of each run
//! is printed (`cargo test --release --test e2e -- study:: --nocapture`).
//!
//! The thresholds are not met by doing nothing: each test also checks that native and the
//! best single controller fail the learned policy's bar, and one test runs the learned policy's
//! own models with an empty Q-table (a broken learner: it keeps and terminates everywhere) and
//! checks it fails.

use grasp::stats::ScoreSummary;
use grasp::trial::{Environment, TrialSpec};
use learn::policy::{LearnedPolicy, PolicyFile};
use learn::study::{StudyResult, StudySettings, StudySummary, run_study};
use sim::{SimSettings, Simulator};

fn simulator(seed: u64) -> Box<dyn Environment> {
    Box::new(Simulator::new(SimSettings::default().with_seed(seed)).unwrap())
}

fn study(seed: u64, trials: u32) -> StudyResult {
    run_study(
        &simulator,
        &StudySettings {
            seed,
            trials,
            ..StudySettings::default()
        },
    )
}

/// The default study of seed 0, run once for the tests that look at it.
fn default_study() -> &'static StudyResult {
    static RESULT: std::sync::OnceLock<StudyResult> = std::sync::OnceLock::new();
    RESULT.get_or_init(|| study(0, 1600))
}

fn frac(s: &ScoreSummary) -> f64 {
    s.frac_above
}

fn report(s: &StudySummary) {
    eprintln!(
        "seed {} ({} learning trials, {} models after merging, {} states): native {:.3}, learned {:.3}, best single ({}) {:.3}, oracle {:.3}; learned − native {:+.3}, McNemar p = {:.2e}",
        s.seed,
        s.trials,
        s.models.after,
        s.states_visited,
        frac(&s.native.summary),
        frac(&s.learned.summary),
        s.best_single.controller.as_deref().unwrap_or("?"),
        frac(&s.best_single.summary),
        frac(&s.oracle.summary),
        s.learned_vs_native.difference,
        s.learned_vs_native.p_value,
    );
    for (family, f) in &s.per_family {
        let d = &f.learned_minus_native;
        eprintln!(
            "  {family:<9} native {:.3} learned {:.3} best single {:.3} oracle {:.3}; learned − native {:+.3} [{:+.3}, {:+.3}] ({})",
            frac(&f["native"]),
            frac(&f["learned"]),
            frac(&f["best_single"]),
            frac(&f["oracle"]),
            d.difference,
            d.ci.0,
            d.ci.1,
            d.ci_method
        );
    }
}

/// The default study, seed 0, on its 600 shared evaluation objects:
/// - learned above 0.8 on at least 85% of them, at least 20 points above native, McNemar
///   p < 1e-6 (the paper: 88% against 59%);
/// - learned at least 5 points above the best single controller;
/// - per family, the 95% lower bound of the paired difference learned − native above −5 points
///   (Newcombe's hybrid score interval for paired proportions, `grasp::stats::paired_difference_ci`).
#[test]
fn the_default_study_meets_the_headline() {
    let s = default_study().summary();
    report(&s);
    assert_eq!(s.eval_trials, 600);
    assert_eq!(s.learned.summary.trials, 600);
    assert_eq!(s.native.summary.trials, 600);

    let (learned, native, best) = (
        frac(&s.learned.summary),
        frac(&s.native.summary),
        frac(&s.best_single.summary),
    );
    assert!(learned >= 0.85, "learned {learned}");
    assert!(
        learned - native >= 0.20,
        "learned {learned}, native {native}"
    );
    // The paired difference is the difference of the fractions on the same objects.
    assert!((s.learned_vs_native.difference - (learned - native)).abs() < 1e-9);
    assert!(
        s.learned_vs_native.p_value < 1e-6,
        "p = {}",
        s.learned_vs_native.p_value
    );
    assert!(
        learned - best >= 0.05,
        "learned {learned}, best single {best}"
    );

    assert_eq!(s.per_family.len(), 3);
    for (family, f) in &s.per_family {
        let d = &f.learned_minus_native;
        assert_eq!(d.ci_method, "newcombe_paired");
        let plain = frac(&f["learned"]) - frac(&f["native"]);
        assert!((d.difference - plain).abs() < 1e-9, "{family}");
        assert!(d.ci.0 <= d.difference && d.difference <= d.ci.1, "{family}");
        assert!(d.ci.0 > -0.05, "{family}: lower bound {}", d.ci.0);
    }

    // Not trivially met: no fixed choice reaches the learned policy's bar.
    assert!(native < 0.85 && best < 0.85, "native {native}, best {best}");
    assert!(
        frac(&s.oracle.summary) > native,
        "the families differ in what works"
    );
}

/// A broken learner — the study's own models and estimator, but an empty Q-table, so it keeps at
/// every q change and terminates at every convergence (a random controller to convergence: native
/// by another name) — fails the headline thresholds on the same objects. Seed 0.
#[test]
fn a_learner_that_learned_nothing_fails_the_thresholds() {
    let result = default_study();
    let empty = PolicyFile {
        q_table: None,
        ..result.policy.clone()
    };
    let policy = LearnedPolicy::new(&empty);
    let env = simulator(1);
    let scores: Vec<f64> = (0..600)
        .map(|index| {
            env.run_trial(
                TrialSpec {
                    index,
                    family: None,
                },
                &mut policy.clone(),
            )
            .outcome
            .score
        })
        .collect();
    let broken = ScoreSummary::of(&scores).frac_above;
    let native = result.summary().native.summary.frac_above;
    eprintln!("an empty Q-table scores {broken:.3} above 0.8; native {native:.3}");
    assert!(broken < 0.85, "{broken}");
    assert!(broken - native < 0.20, "{broken} vs native {native}");
}

/// With only 100 learning trials (seeds 1–5, the rest of the study as by default), learned beats
/// native by at least 10 points on average (the paper reports similar results with 100 trials).
#[test]
fn a_hundred_learning_trials_beat_native_by_ten_points_on_average() {
    let mut differences = Vec::new();
    for seed in 1..=5 {
        let s = study(seed, 100).summary();
        report(&s);
        assert_eq!(s.trials, 100);
        differences.push(frac(&s.learned.summary) - frac(&s.native.summary));
    }
    let mean = differences.iter().sum::<f64>() / differences.len() as f64;
    eprintln!(
        "100 learning trials, seeds 1–5: learned − native {differences:.3?}, mean {mean:+.3}"
    );
    assert!(mean >= 0.10, "mean difference {mean}");
}

/// Haptic categories of the default study (seed 0): the family is named from the models the
/// evaluation grasps visit (held out from the model trials of seed 2) well above chance from one
/// grasp, and better from five pooled grasps. A categoriser that ignored the grasps would score
/// at chance (≈ 36%), one that guessed at random ≈ 33%.
#[test]
fn the_models_a_grasp_visits_name_its_object() {
    use learn::study::Categories;
    let s = default_study().summary();
    for policy in ["learned", "native"] {
        let Categories::Report(r) = &s.categories[policy] else {
            panic!("{policy}: no categories: {:?}", s.categories[policy]);
        };
        assert_eq!(r.labels, ["cube", "cylinder", "prism"]);
        assert_eq!((r.grasps, r.categorized), (600, 600), "{policy}");
        let ks: Vec<usize> = r.pooled.iter().map(|p| p.k).collect();
        assert_eq!(ks, [1, 2, 3, 5]);
        let (one, five) = (&r.pooled[0], &r.pooled[3]);
        eprintln!(
            "{policy}: one grasp {:.3} [{:.3}, {:.3}], five {:.3} [{:.3}, {:.3}], chance {:.3}",
            one.accuracy,
            one.accuracy_ci.0,
            one.accuracy_ci.1,
            five.accuracy,
            five.accuracy_ci.0,
            five.accuracy_ci.1,
            one.chance
        );
        assert!(one.chance < 0.4, "{policy}: chance {}", one.chance);
        assert!(one.accuracy_ci.0 > 0.6, "{policy}: one grasp {one:?}");
        assert!(five.accuracy_ci.0 > 0.7, "{policy}: five grasps {five:?}");
        assert!(
            five.accuracy > one.accuracy,
            "{policy}: pooling does not help"
        );
    }
}

/// The study's policy.json says where it came from: the seeds by role, the counts, and the
/// models' source with their hash.
#[test]
fn the_study_policy_carries_its_provenance() {
    let result = default_study();
    let p = &result.policy.provenance;
    assert_eq!(p.method, "online");
    let seeds: Vec<(&str, u64)> = p.seeds.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(seeds, [("evaluation", 1), ("learn", 0), ("models", 2)]);
    assert_eq!(p.counts["trials"], 1600);
    assert_eq!(p.counts["model_trials"], 3 * 4 * 35);
    assert_eq!(p.counts["models_after"], result.models.models.len() as u64);
    assert_eq!(p.counts["states"], result.states_visited as u64);
    let models = p.models.as_ref().expect("the models' source");
    assert_eq!(models.method, "study");
    assert_eq!(models.sha256, learn::models_sha256(&result.models));
    assert_eq!(
        (models.seed, models.trials_per_family_per_controller),
        (Some(2), Some(35))
    );
}

/// `experiment --mu0 heuristic` scores every grasp by the paper's heuristic μ0, an upper bound on
/// the exact one: native's grasps are the same under both (its choices do not depend on scores),
/// so its mean score must drop and its fraction above 0.8 cannot rise. The choice is reported in
/// summary.json and recorded in the policy's world.
#[test]
fn a_heuristic_mu0_study_scores_the_same_grasps_lower() {
    use crate::support::{json_of, ok, path, read_json, run};
    let dir = tempfile::tempdir().unwrap();
    let study = |mu0: &str| {
        let out = dir.path().join(mu0);
        let summary = json_of(ok(&run([
            "experiment",
            "--trials",
            "100",
            "--model-trials",
            "5",
            "--eval-trials",
            "120",
            "--mu0",
            mu0,
            "--json",
            "--out",
            path(&out),
        ])));
        (summary, read_json(&out.join("policy.json")))
    };
    let (exact, exact_policy) = study("exact");
    let (heuristic, heuristic_policy) = study("heuristic");
    assert_eq!(exact["mu0"], "exact");
    assert_eq!(heuristic["mu0"], "heuristic");
    let native = |s: &serde_json::Value, key: &str| s["native"][key].as_f64().unwrap();
    eprintln!(
        "native mean score: exact {:.3}, heuristic {:.3}; above 0.8: {:.3}, {:.3}",
        native(&exact, "mean_score"),
        native(&heuristic, "mean_score"),
        native(&exact, "frac_above_0.8"),
        native(&heuristic, "frac_above_0.8")
    );
    assert!(native(&heuristic, "mean_score") < native(&exact, "mean_score") - 0.01);
    assert!(native(&heuristic, "frac_above_0.8") <= native(&exact, "frac_above_0.8"));
    let world_mu0 = |p: &serde_json::Value| p["provenance"]["world"]["simulator"]["mu0"].clone();
    assert_eq!(world_mu0(&heuristic_policy), "heuristic");
    assert!(
        world_mu0(&exact_policy).is_null(),
        "the default is not written"
    );
    assert_eq!(exact_policy["provenance"]["method"], "online");
}

/// A world with mesh objects (fixtures/worlds/meshes.json): the study evaluates them as a class
/// of their own, "mesh", in every per-family table and in the oracle's choice, beside the three
/// families (its models are the families').
#[test]
fn a_study_in_a_mesh_world_reports_the_meshes_as_their_own_class() {
    use crate::support::{fixture, json_of, ok, path, run};
    let dir = tempfile::tempdir().unwrap();
    let world = fixture("worlds/meshes.json");
    let summary = json_of(ok(&run([
        "experiment",
        "--world",
        path(&world),
        "--trials",
        "200",
        "--model-trials",
        "5",
        "--eval-trials",
        "100",
        "--json",
        "--out",
        path(&dir.path().join("out")),
    ])));
    let classes: Vec<&str> = summary["per_family"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(classes, ["cube", "cylinder", "mesh", "prism"], "{summary}");
    assert!(
        summary["oracle"]["controllers"]["mesh"].is_string(),
        "{summary}"
    );
    let meshes = summary["per_family"]["mesh"]["native"]["trials"]
        .as_u64()
        .unwrap();
    assert!(
        (20..=60).contains(&meshes),
        "{meshes} of 100 are meshes (2 in 5 drawn)"
    );
}

/// `experiment --regressor previous` fits the models on εₖ₋₁ (docs/decisions.md §5, the K < 0
/// finding): its models say so in policy.json, and far fewer of them have K < 0 than the default
/// regressor's on the same trials (seed 0: 0 of 57–65 against 25–35 of 47–57 on seeds 101–105
/// of the full study).
#[test]
fn the_previous_regressor_leaves_few_models_with_negative_k() {
    use crate::support::{ok, path, read_json, run};
    let dir = tempfile::tempdir().unwrap();
    let negative = |regressor: &str| {
        let out = dir.path().join(regressor);
        ok(&run([
            "experiment",
            "--trials",
            "50",
            "--eval-trials",
            "20",
            "--regressor",
            regressor,
            "--out",
            path(&out),
        ]));
        let policy = read_json(&out.join("policy.json"));
        let models = &policy["models"];
        let fitted = models["settings"]["fit"]["regressor"].clone();
        let ks: Vec<f64> = models["models"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["theta"]["k"].as_f64().unwrap())
            .collect();
        let negative = ks.iter().filter(|k| **k < 0.0).count();
        eprintln!("{regressor}: {negative} of {} models with K < 0", ks.len());
        (fitted, negative, ks.len())
    };
    let (fitted, current, n) = negative("current");
    assert!(fitted.is_null(), "the default is not written");
    assert!(current * 4 > n, "{current} of {n}: the finding is gone");
    let (fitted, previous, m) = negative("previous");
    assert_eq!(fitted, "previous");
    assert!(previous * 10 < m, "{previous} of {m}");
}

/// The study in the default 3-D world (`graspbag experiment --world stanford-jpl-3d`), seed 0,
/// shows the paper's point (issue 12): no single controller is good everywhere (the per-family
/// oracle at least 8 points above the best single controller), and the learned policy at least
/// 20 points above native (McNemar p < 1e-6) and 5 above the best single one. Seeds 0–4 give
/// +30.7, +33.2, +28.7, +34.8 and +34.8 points over native (docs/results.md).
#[test]
fn the_3d_study_shows_the_papers_point() {
    use grasp::controller::ControllerSettings;
    let world = sim::WorldDoc::stanford_jpl_3d();
    let simulator = |seed| -> Box<dyn Environment> {
        Box::new(Simulator::new(world.settings(seed, ControllerSettings::default())).unwrap())
    };
    let result = run_study(
        &simulator,
        &StudySettings {
            seed: 0,
            trials: 1600,
            ..StudySettings::default()
        },
    );
    let s = result.summary();
    report(&s);
    let (learned, native, best, oracle) = (
        frac(&s.learned.summary),
        frac(&s.native.summary),
        frac(&s.best_single.summary),
        frac(&s.oracle.summary),
    );
    assert!(oracle - best >= 0.08, "oracle {oracle}, best single {best}");
    assert!(
        learned - native >= 0.20,
        "learned {learned}, native {native}"
    );
    assert!(
        s.learned_vs_native.p_value < 1e-6,
        "p = {}",
        s.learned_vs_native.p_value
    );
    assert!(
        learned - best >= 0.05,
        "learned {learned}, best single {best}"
    );
    // Not trivially met: no fixed choice clears native by the learned policy's margin.
    assert!(best - native < 0.20, "best single {best}, native {native}");
}

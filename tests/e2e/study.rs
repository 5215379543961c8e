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

//! The off-policy terms on cases whose answers are known: explore replayed against its own logs
//! weighs every trial 1 and gives the log's own figures; a single controller's weight is the
//! product of 1 / b over the log's decisions where it agreed to the end, 0 elsewhere; a policy
//! that keeps at convergence is outside explore's support; a recording that does not name its
//! behaviour gets no terms, by name.

use grasp::contact::ContactSet;
use grasp::policies::{Always, Behaviour, Explore};
use grasp::trial::{Action, TrialSpec};
use replay::{ReplayOptions, Source};
use sim::{SimSettings, Simulator, run_trials};

fn recording(dir: &std::path::Path, behaviour: bool) -> std::path::PathBuf {
    let world = SimSettings::default().with_seed(41);
    let sim = Simulator::new(world.clone()).unwrap();
    let specs: Vec<TrialSpec> = (0..150)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let records = run_trials(&sim, &specs, |_| Explore::new());
    let mut metadata = world.to_metadata_record();
    if behaviour {
        metadata.insert(
            "behaviour".to_owned(),
            serde_json::to_string(&Behaviour::explore()).unwrap(),
        );
    }
    let path = dir.join(if behaviour { "named" } else { "unnamed" });
    sim::record::record_session(&path, &records, metadata).unwrap();
    path
}

#[test]
fn explore_against_its_own_logs_is_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = recording(dir.path(), true);
    let options = ReplayOptions::default();
    let run = replay::replay(&Explore::new(), &[log], &options, &|_| {}).unwrap();
    for r in &run.results {
        let t = r.off_policy.as_ref().unwrap();
        assert_eq!(t.weight, 1.0, "trial {}", r.trial_id);
        assert!((t.dr_score - r.logged_score).abs() < 1e-12);
        assert_eq!(t.reprobes, 0);
    }
    let s = run.summary(&options);
    assert_eq!(s.is.frac_above, s.logged.frac_above);
    assert!((s.dr.frac_above - s.logged.frac_above).abs() < 1e-12);
    assert!((s.is.ess - 150.0).abs() < 1e-9);
    assert_eq!((s.is.unsupported, s.dr.unsupported), (0, 0));
}

#[test]
fn a_single_controller_weighs_the_trials_it_would_have_made() {
    let dir = tempfile::tempdir().unwrap();
    let log = recording(dir.path(), true);
    let options = ReplayOptions::default();
    let c = ContactSet::ALL[1];
    let policy = Always(c);
    let run = replay::replay(&policy, std::slice::from_ref(&log), &options, &|_| {}).unwrap();
    let recording = replay::input::read_recording(&log, &options.topics, None).unwrap();
    let mut agreed = 0;
    for (r, trial) in run.results.iter().zip(&recording.trials) {
        let t = r.off_policy.as_ref().unwrap();
        if r.source != Source::Log {
            assert_eq!(t.weight, 0.0, "trial {}", r.trial_id);
            continue;
        }
        agreed += 1;
        // First controller ¼, each keep 0.9, the terminate at convergence ¼.
        let timeline = &trial.log.timeline;
        let mut expected = 4.0;
        for k in 0..timeline.probes().len() as u32 {
            match timeline.choice_after(k) {
                Ok(Action::Keep) => expected /= 0.9,
                Ok(Action::Terminate) => expected *= 4.0,
                _ => {}
            }
        }
        assert!(
            (t.weight - expected).abs() < 1e-9 * expected,
            "trial {}: {} against {expected}",
            r.trial_id,
            t.weight
        );
    }
    assert!(agreed >= 1, "{agreed}");
    let s = run.summary(&options);
    assert!(s.is.ess > 1.0 && s.is.ess <= agreed as f64);
    assert_eq!(s.is.trials, 150);
}

#[test]
fn keeping_at_convergence_is_outside_explores_support() {
    #[derive(Debug, Clone, Copy)]
    struct Stubborn;
    impl grasp::trial::Policy for Stubborn {
        fn begin_trial(&mut self, _: &grasp::trial::TrialContext) -> ContactSet {
            ContactSet::ALL[0]
        }
        fn act(&mut self, _: &grasp::trial::Observation) -> Action {
            Action::Keep
        }
        fn end_trial(&mut self, _: &grasp::trial::Outcome) {}
    }
    impl replay::ReplayPolicy for Stubborn {
        fn random_first(&self) -> bool {
            false
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let log = recording(dir.path(), true);
    let options = ReplayOptions::default();
    let run = replay::replay(&Stubborn, &[log], &options, &|_| {}).unwrap();
    let s = run.summary(&options);
    assert!(s.is.unsupported >= 5, "{}", s.is.unsupported);
    let json = s.to_json();
    let gate = replay::Requirement::parse("dr.frac_above_0.8>=0").unwrap();
    let checked = gate.check(&json, 1).unwrap();
    assert!(!checked.holds, "{checked}");
    assert!(checked.to_string().contains("biased"), "{checked}");
}

#[test]
fn a_recording_without_its_behaviour_has_no_terms() {
    let dir = tempfile::tempdir().unwrap();
    let log = recording(dir.path(), false);
    let options = ReplayOptions::default();
    let run = replay::replay(&Always(ContactSet::ALL[0]), &[log], &options, &|_| {}).unwrap();
    let s = run.summary(&options);
    assert_eq!(s.is.failed.get("behaviour_unknown"), Some(&150));
    assert!(s.is.frac_above.is_nan() && s.dr.frac_above.is_nan());
    let checked = replay::Requirement::parse("is.frac_above_0.8>=0")
        .unwrap()
        .check(&s.to_json(), 30)
        .unwrap();
    assert!(!checked.holds, "{checked}");
}

//! The simulated world: as hard as the paper's (the thresholds of the simulator's issue, 300
//! seeded trials per family and controller), deterministic, and faithful to the recording
//! protocol of docs/design.md §2a. Fast in --release (a few seconds on 2 cores).
//!
//! `cargo test --release -p sim --test world -- --nocapture` prints the table.

use std::sync::OnceLock;

use grasp::contact::{ContactSet, Finger};
use grasp::policies::{Always, Explore, Native};
use grasp::trial::{
    Action, EndReason, Environment, MAX_PROBES, ObjectFamily, Observation, Outcome, Policy,
    TrialContext, TrialRecord, TrialSpec,
};
use sim::hardness::HardnessTable;
use sim::{SimSettings, Simulator, run_trials};

/// The seed of the hardness tests.
const SEED: u64 = 1;

fn sim(seed: u64) -> Simulator {
    Simulator::new(SimSettings::default().with_seed(seed)).unwrap()
}

fn table() -> &'static HardnessTable {
    static TABLE: OnceLock<HardnessTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        let table = HardnessTable::compute(&sim(SEED), 300);
        println!("{table}");
        table
    })
}

fn above(family: ObjectFamily, set: ContactSet) -> f64 {
    table().cell(family, set).above
}

#[test]
fn native_baseline_is_between_50_and_72_percent() {
    let native = table().native.above;
    assert!(
        (0.50..=0.72).contains(&native),
        "native {native}\n{}",
        table()
    );
}

#[test]
fn cylinders_are_good_with_the_thumb_pairs_and_all_three() {
    for set in [ContactSet::T1, ContactSet::T2, ContactSet::T12] {
        let f = above(ObjectFamily::Cylinder, set);
        assert!(f >= 0.85, "cylinder π_{set}: {f}\n{}", table());
    }
}

#[test]
fn cubes_are_best_with_the_thumb_pairs() {
    for set in [ContactSet::T1, ContactSet::T2] {
        let f = above(ObjectFamily::Cube, set);
        assert!(f >= 0.75, "cube π_{set}: {f}\n{}", table());
    }
    let f = above(ObjectFamily::Cube, ContactSet::T12);
    assert!(f <= 0.70, "cube π_T12: {f}\n{}", table());
}

#[test]
fn prisms_are_good_only_with_three_fingers() {
    let f = above(ObjectFamily::Prism, ContactSet::T12);
    assert!(f >= 0.70, "prism π_T12: {f}\n{}", table());
    for set in [ContactSet::T1, ContactSet::T2, ContactSet::F12] {
        let f = above(ObjectFamily::Prism, set);
        assert!(f <= 0.40, "prism π_{set}: {f}\n{}", table());
    }
}

#[test]
fn the_state_is_worth_having_best_single_trails_the_oracle_by_8_points() {
    let (best, best_frac) = table().best_single();
    let (_, oracle) = table().oracle();
    assert!(
        oracle - best_frac >= 0.08,
        "best single π_{best} {best_frac} vs oracle {oracle}\n{}",
        table()
    );
}

fn specs(n: u32, family: Option<ObjectFamily>) -> Vec<TrialSpec> {
    (0..n).map(|index| TrialSpec { index, family }).collect()
}

/// Records compared by their debug text (ε̇ is NaN at segment starts, and NaN ≠ NaN).
fn text(records: &[TrialRecord]) -> Vec<String> {
    records.iter().map(|r| format!("{r:?}")).collect()
}

#[test]
fn runs_are_deterministic_whatever_the_thread_count() {
    let sim = sim(7);
    let specs = specs(60, None);
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_trials(&sim, &specs, |_| Explore::new()))
    };
    let one = on(1);
    assert_eq!(text(&one), text(&on(2)));
    assert_eq!(text(&one), text(&on(3)));
    // and a trial run alone is the same trial
    let alone = sim.run_trial(specs[41], &mut Explore::new());
    assert_eq!(format!("{alone:?}"), text(&one)[41]);
}

#[test]
fn trial_i_is_the_same_object_and_start_under_any_policy() {
    let sim = sim(3);
    for spec in specs(30, None) {
        let a = sim.run_trial(spec, &mut Native::new());
        let b = sim.run_trial(spec, &mut Explore::new());
        let c = sim.run_trial(spec, &mut Always(ContactSet::F12));
        assert_eq!(a.object, b.object);
        assert_eq!(a.object, c.object);
        assert_eq!(a.steps[0].contacts, b.steps[0].contacts);
        assert_eq!(a.steps[0].contacts, c.steps[0].contacts);
    }
    // the family given is the family drawn: the same object when the spec names it
    for index in 0..30 {
        let open = sim.run_trial(
            TrialSpec {
                index,
                family: None,
            },
            &mut Native::new(),
        );
        let named = sim.run_trial(
            TrialSpec {
                index,
                family: open.family,
            },
            &mut Native::new(),
        );
        assert_eq!(open.object, named.object);
    }
    // other seeds, other objects
    let other = Simulator::new(SimSettings::default().with_seed(4)).unwrap();
    let spec = TrialSpec {
        index: 0,
        family: Some(ObjectFamily::Cube),
    };
    assert_ne!(
        sim.run_trial(spec, &mut Native::new()).object,
        other.run_trial(spec, &mut Native::new()).object
    );
}

fn check_protocol(r: &TrialRecord, settings: &SimSettings) {
    let n = r.steps.len();
    assert!(n >= 1 && n <= MAX_PROBES as usize);
    assert_eq!(r.outcome.n_probes as usize, n);
    assert!(r.steps[0].observation.epsilon_dot.is_nan());
    let label = r.family.unwrap().label();
    assert_eq!(r.object.label, label);
    for (k, step) in r.steps.iter().enumerate() {
        let obs = &step.observation;
        assert_eq!(obs.probe_index as usize, k);
        // every finger, on the surface, loads within the supervisor's range
        assert_eq!(
            step.contacts.iter().map(|c| c.finger).collect::<Vec<_>>(),
            Finger::ALL
        );
        for c in &step.contacts {
            assert!(c.in_contact);
            assert!((c.normal.norm() - 1.0).abs() < 1e-9);
            let [lo, hi] = settings.noise.load_range;
            assert!(c.normal_force >= lo && c.normal_force <= hi);
        }
        assert!(obs.epsilon.is_finite());
        assert_eq!(
            obs.converged,
            obs.epsilon_dot.abs() < settings.controller.delta
        );
        let last = k + 1 == n;
        match step.action {
            None => assert!(last && n == MAX_PROBES as usize),
            Some(Action::Terminate) => assert!(last && obs.converged),
            Some(Action::Switch(next)) => {
                assert!(!last);
                let following = &r.steps[k + 1].observation;
                assert_eq!(following.contact_set, next);
                assert!(following.epsilon_dot.is_nan(), "a new segment starts");
            }
            Some(Action::Keep) => {
                assert!(!last);
                assert_eq!(r.steps[k + 1].observation.contact_set, obs.contact_set);
            }
        }
    }
    let last = r.steps.last().unwrap();
    let expected = match last.action {
        Some(Action::Terminate) => EndReason::Terminated,
        None if last.observation.converged => EndReason::Terminated,
        None => EndReason::ProbeLimit,
        other => panic!("trial ended after {other:?}"),
    };
    assert_eq!(r.outcome.end_reason, expected);
    assert!(
        (0.0..=1.0).contains(&r.outcome.score),
        "score {}",
        r.outcome.score
    );
    if let Some(mu0) = r.outcome.mu0 {
        assert!((r.outcome.score - (1.0 - mu0).max(0.0)).abs() < 1e-12);
    } else {
        assert_eq!(r.outcome.score, 0.0);
    }
}

#[test]
fn trials_follow_the_recording_protocol() {
    let sim = sim(11);
    let records = run_trials(&sim, &specs(300, None), |_| Explore::new());
    let mut switches = 0;
    for r in &records {
        check_protocol(r, sim.settings());
        switches += r
            .steps
            .iter()
            .filter(|s| matches!(s.action, Some(Action::Switch(_))))
            .count();
    }
    assert!(switches > 300, "explore switches ({switches})");
    let natives = run_trials(&sim, &specs(300, None), |_| Native::new());
    for r in &natives {
        check_protocol(r, sim.settings());
    }
    // δ = 1e-2 with 4° of normal noise converges reliably and quickly
    let terminated = natives
        .iter()
        .filter(|r| r.outcome.end_reason == EndReason::Terminated)
        .count();
    assert!(
        terminated >= 225,
        "{terminated} of 300 native trials converged"
    );
}

/// Terminates at every probe, legal or not.
struct Impatient;

impl Policy for Impatient {
    fn begin_trial(&mut self, _: &TrialContext) -> ContactSet {
        ContactSet::T12
    }
    fn act(&mut self, _: &Observation) -> Action {
        Action::Terminate
    }
    fn end_trial(&mut self, _: &Outcome) {}
}

#[test]
fn an_illegal_terminate_is_taken_and_recorded_as_keep() {
    let sim = sim(5);
    for spec in specs(20, Some(ObjectFamily::Prism)) {
        let r = sim.run_trial(spec, &mut Impatient);
        check_protocol(&r, sim.settings());
        for step in &r.steps[..r.steps.len() - 1] {
            assert_eq!(step.action, Some(Action::Keep));
            assert!(!step.observation.converged);
        }
    }
}

#[test]
fn the_metadata_record_rebuilds_the_same_world() {
    let sim = sim(9);
    let record = sim.settings().to_metadata_record();
    let keys: Vec<&str> = record.keys().map(String::as_str).collect();
    assert_eq!(keys, ["controller", "hand", "noise", "simulator"]);
    let again = Simulator::from_metadata_record(&record).unwrap();
    let objects = sim.settings().to_json_objects();
    let third = Simulator::from_json_objects(&objects).unwrap();
    for spec in specs(10, None) {
        let a = format!("{:?}", sim.run_trial(spec, &mut Explore::new()));
        assert_eq!(
            a,
            format!("{:?}", again.run_trial(spec, &mut Explore::new()))
        );
        assert_eq!(
            a,
            format!("{:?}", third.run_trial(spec, &mut Explore::new()))
        );
    }
}

mod reprobe {
    use super::*;
    use grasp::log::{LoggedTrial, Timeline};
    use grasp::trial::{ReprobeError, Reprober};

    /// Calibration without a policy: the recorded contacts against the re-prober's measurement
    /// model. In the world that made them they are the noise (mean 0, mean square 1); twice the
    /// noise, objects 15% larger than described and a hand that reaches 20° farther each show.
    #[test]
    fn residuals_are_the_noise_in_the_world_that_made_the_log() {
        use grasp::trial::Residuals;
        let judge = sim(17);
        let residuals = |world: &Simulator, shrink: f64| {
            let mut total = Residuals::default();
            for spec in specs(200, None) {
                let mut record = world.run_trial(spec, &mut Explore::new());
                for v in record.object.dimensions.iter_mut() {
                    *v /= shrink;
                }
                let log = LoggedTrial::from_record(&record);
                total.merge(&judge.residuals(&log).unwrap());
            }
            let (bias, _) = total.normal.mean_ci();
            let (normal, _) = total.normal_sq.mean_ci();
            let (plane, _) = total.plane_sq.mean_ci();
            let beyond = total.beyond_reach as f64 / total.contacts() as f64;
            eprintln!("bias {bias:.3}, normal² {normal:.3}, plane² {plane:.3}, beyond {beyond:.4}");
            (bias, normal, plane, beyond)
        };
        let (bias, normal, plane, beyond) = residuals(&judge, 1.0);
        assert!(bias.abs() < 0.1 && (normal - 1.0).abs() < 0.1 && (plane - 1.0).abs() < 0.1);
        assert!(beyond < 0.002, "{beyond}");
        let mut noisy = sim(17).settings().clone();
        noisy.noise.position_sigma *= 2.0;
        let (_, normal, plane, _) = residuals(&Simulator::new(noisy).unwrap(), 1.0);
        assert!(normal > 3.0 && plane > 3.0);
        let mut larger = sim(17).settings().clone();
        let o = &mut larger.simulator.objects;
        for range in [&mut o.cube_edge, &mut o.cylinder_radius, &mut o.prism_side] {
            range[0] *= 1.15;
            range[1] *= 1.15;
        }
        let (bias, _, _, _) = residuals(&Simulator::new(larger).unwrap(), 1.15);
        assert!(bias > 1.0, "{bias}");
        let mut reach = sim(17).settings().clone();
        for f in reach.hand.fingers.iter_mut() {
            f.arc_deg[0] -= 20.0;
            f.arc_deg[1] += 20.0;
        }
        let (_, _, _, beyond) = residuals(&Simulator::new(reach).unwrap(), 1.0);
        assert!(beyond > 0.01, "{beyond}");
        // A noiseless world has no measurement model to hold contacts against: refused by name.
        let mut noiseless = sim(17).settings().clone();
        noiseless.noise.position_sigma = 0.0;
        let log =
            LoggedTrial::from_record(&judge.run_trial(specs(1, None)[0], &mut Explore::new()));
        let refused = Simulator::new(noiseless)
            .unwrap()
            .residuals(&log)
            .unwrap_err();
        assert_eq!(refused.name(), "bad_world", "{refused}");
    }

    #[test]
    fn a_reprobe_keeps_the_log_up_to_the_probe_and_continues_by_the_protocol() {
        let sim = sim(13);
        let mut continued = 0;
        for spec in specs(40, None) {
            let original = sim.run_trial(spec, &mut Explore::new());
            let log = LoggedTrial::from_record(&original);
            for at in [
                0,
                original.steps.len() as u32 / 2,
                original.steps.len() as u32 - 1,
            ] {
                for action in [
                    Action::Keep,
                    Action::Switch(ContactSet::T12),
                    Action::Terminate,
                ] {
                    let r = sim.reprobe(&log, at, action, &mut Explore::new()).unwrap();
                    check_protocol(&r, sim.settings());
                    assert_eq!(r.object, original.object);
                    for k in 0..=at as usize {
                        let (a, b) = (&r.steps[k], &original.steps[k]);
                        assert_eq!(a.contacts, b.contacts);
                        assert_eq!(
                            format!("{:?}", a.observation),
                            format!("{:?}", b.observation)
                        );
                        if k < at as usize {
                            assert_eq!(a.action, b.action);
                        }
                    }
                    if r.steps.len() > at as usize + 1 {
                        continued += 1;
                    }
                    let again = sim.reprobe(&log, at, action, &mut Explore::new()).unwrap();
                    assert_eq!(format!("{r:?}"), format!("{again:?}"), "deterministic");
                }
            }
        }
        assert!(continued > 40);
    }

    #[test]
    fn a_reprobe_that_repeats_the_logged_action_scores_like_the_log() {
        // The rebuilt scene starts from projected measurements and the continuation has its
        // own noise, so scores differ trial by trial but agree on average.
        let sim = sim(17);
        let (mut logged, mut reprobed, mut n) = (0.0, 0.0, 0.0);
        for spec in specs(150, None) {
            let original = sim.run_trial(spec, &mut Native::new());
            let log = LoggedTrial::from_record(&original);
            let at = 1.min(original.steps.len() as u32 - 1);
            let action = original.steps[at as usize].action.unwrap_or(Action::Keep);
            let r = sim.reprobe(&log, at, action, &mut Native::new()).unwrap();
            logged += original.outcome.score;
            reprobed += r.outcome.score;
            n += 1.0;
        }
        assert!(
            ((logged - reprobed) / n).abs() < 0.05,
            "mean logged {} vs reprobed {}",
            logged / n,
            reprobed / n
        );
    }

    #[test]
    fn a_reprobe_refuses_what_it_cannot_rebuild() {
        let sim = sim(19);
        let original = sim.run_trial(
            TrialSpec {
                index: 0,
                family: Some(ObjectFamily::Cube),
            },
            &mut Native::new(),
        );
        let mut log = LoggedTrial::from_record(&original);
        let n = log.contacts.len() as u32;
        assert!(matches!(
            sim.reprobe(&log, n, Action::Keep, &mut Native::new()),
            Err(ReprobeError::NoSuchProbe { .. })
        ));
        let mut no_activation = log.clone();
        no_activation.timeline =
            Timeline::from_segments(log.contacts.keys().copied(), Vec::new(), None);
        assert!(matches!(
            sim.reprobe(&no_activation, 0, Action::Keep, &mut Native::new()),
            Err(ReprobeError::NoController { .. })
        ));
        // Tilted 30° about x (issue 12: it was simulated as upright, silently): refused by name;
        // half a degree is within the world's tolerance.
        let upright = log.object.clone();
        for (degrees, refused) in [(30.0f64, true), (0.5, false)] {
            let object = log.object.as_mut().unwrap();
            object.pose = upright.as_ref().unwrap().pose
                * grasp::math::Pose::rotation(grasp::math::Vector::x() * degrees.to_radians());
            let r = sim.reprobe(&log, 0, Action::Keep, &mut Native::new());
            assert_eq!(
                matches!(r, Err(ReprobeError::TiltedObject { .. })),
                refused,
                "{degrees}°: {:?}",
                r.err()
            );
            assert_eq!(
                sim.residuals(&log).err().map(|e| e.name()),
                refused.then_some("tilted_object")
            );
        }
        log.object = upright;
        log.object.as_mut().unwrap().label = "mesh".into();
        let r = sim.reprobe(&log, 0, Action::Keep, &mut Native::new());
        assert_eq!(r.err().map(|e| e.name()), Some("mesh_object"));
        log.object.as_mut().unwrap().label = "sphere".into();
        assert!(matches!(
            sim.reprobe(&log, 0, Action::Keep, &mut Native::new()),
            Err(ReprobeError::BadObject { .. })
        ));
        log.object = None;
        assert!(matches!(
            sim.reprobe(&log, 0, Action::Keep, &mut Native::new()),
            Err(ReprobeError::UnknownObject { .. })
        ));
    }
}

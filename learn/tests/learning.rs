//! End-to-end learning on a toy world: models from fixed-controller trials, online Q-learning
//! through an `Environment`, batch learning from logged exploration, and the greedy policy.
//!
//! The toy world hides a family f ∈ {0, 1, 2} in each trial. Under controller c the residual
//! moves as ε ← ε0(f, c) + (1 − K(f, c))(ε − ε0(f, c)) + noise, so the family shows in the
//! (ε, ε̇) dynamics; the controller converges when |ε̇| < 0.01, and the grasp's score is a
//! quality table q(f, c) (plus a little noise) that no single controller wins everywhere:
//! the best single controller and random natives score above 0.8 on about 2/3 and 1/2 of the
//! objects, the per-family oracle on all of them.

use grasp::contact::ContactSet;
use grasp::math::Pose;
use grasp::stats::frac_above;
use grasp::trial::{
    Action, EndReason, Environment, ObjectFamily, ObjectInfo, Observation, Outcome, Policy, Step,
    TrialContext, TrialRecord, TrialSpec,
};
use learn::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};
use learn::policy::{FirstController, LearnedPolicy, PolicyFile, Provenance};
use learn::qlearn::{
    BatchSettings, LearnSettings, QSettings, Source, learn_batch, learn_online,
    transitions_from_record,
};
use learn::state::{Estimator, EstimatorSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DELTA: f64 = 0.01;

/// K(f, c), rows f, columns T1, T2, 12, T12.
const K: [[f64; 4]; 3] = [
    [0.30, 0.35, 0.25, 0.40],
    [0.55, 0.60, 0.50, 0.65],
    [0.15, 0.20, 0.45, 0.80],
];
/// ε0(f, c).
const E0: [[f64; 4]; 3] = [
    [0.05, 0.05, 0.30, 0.05],
    [0.10, 0.15, 0.40, 0.30],
    [0.30, 0.35, 0.30, 0.05],
];
/// The score of a converged grasp of family f under controller c.
const QUALITY: [[f64; 4]; 3] = [
    [0.95, 0.95, 0.30, 0.92],
    [0.93, 0.90, 0.20, 0.55],
    [0.30, 0.35, 0.25, 0.95],
];

fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

struct Toy {
    seed: u64,
}

impl Toy {
    fn family_of(&self, spec: TrialSpec, rng: &mut ChaCha8Rng) -> usize {
        match spec.family {
            Some(f) => ObjectFamily::ALL.iter().position(|&g| g == f).unwrap(),
            None => rng.random_range(0..3),
        }
    }
}

impl Environment for Toy {
    fn run_trial(&self, spec: TrialSpec, policy: &mut dyn Policy) -> TrialRecord {
        let index = spec.index;
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.seed, u64::from(index)));
        let f = self.family_of(spec, &mut rng);
        let context = TrialContext {
            trial_id: index,
            seed: mix(self.seed ^ 0x5eed, u64::from(index)),
        };
        let mut c = policy.begin_trial(&context);
        let mut epsilon: f64 = rng.random_range(0.8..1.5);
        let mut previous: Option<f64> = None;
        let mut steps = Vec::new();
        let mut end = EndReason::ProbeLimit;
        let mut converged = false;
        for k in 0..grasp::trial::MAX_PROBES {
            if previous.is_some() {
                let (kk, e0) = (K[f][c.index()], E0[f][c.index()]);
                epsilon = e0 + (1.0 - kk) * (epsilon - e0) + 0.002 * gaussian(&mut rng);
            }
            let epsilon_dot = previous.map_or(f64::NAN, |p| epsilon - p);
            converged = epsilon_dot.abs() < DELTA;
            let observation = Observation {
                probe_index: k,
                contact_set: c,
                epsilon,
                epsilon_dot,
                converged,
            };
            if k + 1 == grasp::trial::MAX_PROBES {
                steps.push(Step {
                    contacts: Vec::new(),
                    observation,
                    action: None,
                    hand: None,
                });
                if converged {
                    end = EndReason::Terminated;
                }
                break;
            }
            let action = policy.act(&observation);
            steps.push(Step {
                contacts: Vec::new(),
                observation,
                action: Some(action),
                hand: None,
            });
            match action {
                Action::Keep => previous = Some(epsilon),
                Action::Switch(x) => {
                    assert_ne!(x, c, "a switch to the active controller");
                    c = x;
                    previous = None;
                }
                Action::Terminate => {
                    assert!(converged, "terminate at probe {k}, which did not converge");
                    end = EndReason::Terminated;
                    break;
                }
            }
        }
        let quality = QUALITY[f][c.index()] * if converged { 1.0 } else { 0.5 };
        let score = (quality + 0.02 * gaussian(&mut rng)).clamp(0.0, 1.0);
        let outcome = Outcome {
            trial_id: index,
            end_reason: end,
            mu0: Some(1.0 - score),
            score,
            n_probes: steps.len() as u32,
        };
        policy.end_trial(&outcome);
        TrialRecord {
            trial_id: index,
            family: Some(ObjectFamily::ALL[f]),
            object: ObjectInfo {
                label: ObjectFamily::ALL[f].label().to_owned(),
                dimensions: Vec::new(),
                pose: Pose::identity(),
                mesh_uri: String::new(),
            },
            steps,
            outcome,
        }
    }
}

/// `per` trials of every family under every controller, run to convergence (docs/design.md §5's model
/// trials), from seed `seed`.
fn model_segments(seed: u64, per: u32) -> Vec<SegmentObservations> {
    let env = Toy { seed };
    let mut segments = Vec::new();
    let mut index = 0;
    for family in ObjectFamily::ALL {
        for c in ContactSet::ALL {
            let mut native = LearnedPolicy::new(&PolicyFile::always(c));
            for _ in 0..per {
                let spec = TrialSpec {
                    index,
                    family: Some(family),
                };
                index += 1;
                let record = env.run_trial(spec, &mut native);
                segments.extend(SegmentObservations::from_record(&record));
            }
        }
    }
    segments
}

fn models() -> ModelSet {
    learn::model::build(
        &model_segments(2, 35),
        &FitSettings::default(),
        &MergeSettings::default(),
    )
}

/// Scores of `policy` on trials 0 … n − 1 of seed `seed`.
fn evaluate(policy: &mut dyn Policy, seed: u64, n: u32) -> Vec<f64> {
    let env = Toy { seed };
    (0..n)
        .map(|index| {
            env.run_trial(
                TrialSpec {
                    index,
                    family: None,
                },
                policy,
            )
            .outcome
            .score
        })
        .collect()
}

#[test]
fn models_from_fixed_controller_trials_recover_the_families() {
    let set = models();
    set.validate().unwrap();
    eprintln!("models: {:?}", set.counts);
    assert_eq!(set.counts.segments, 420);
    assert!(set.counts.before >= 400, "{:?}", set.counts);
    // Twelve generators (3 families × 4 controllers): merging lands at a few models per
    // generator (greedy merging splits some by their noise, see MergeSettings), far below one
    // model per segment.
    assert!((12..=48).contains(&set.counts.after), "{:?}", set.counts);
    // The best-supported models are pure: one family each.
    for m in set.models.iter().filter(|m| m.support >= 10) {
        let top = m.labels.values().max().unwrap();
        assert!(
            f64::from(*top) >= 0.9 * f64::from(m.support),
            "model {} mixes families: {:?}",
            m.id,
            m.labels
        );
    }
    // models.json round-trips through a file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("models.json");
    learn::write_models(&set, &path).unwrap();
    assert_eq!(ModelSet::read(&path).unwrap(), set);
}

#[test]
fn online_q_learning_beats_natives_and_the_best_single_controller() {
    let set = models();
    let settings = LearnSettings::default();
    let run = learn_online(&Toy { seed: 0 }, &set, &settings, 1600, 42);
    assert_eq!(run.trials.len(), 1600);
    assert_eq!(run.counts.trials, 1600);
    assert!(run.counts.updates > 1600, "{:?}", run.counts);

    let file = PolicyFile::learned(
        FirstController::Random,
        set.clone(),
        settings.estimator,
        run.table.clone(),
        settings.q,
    )
    .with_controller(grasp::controller::ControllerSettings::default())
    .with_provenance(Provenance {
        method: "online".into(),
        seeds: [("learn".to_owned(), 42), ("models".to_owned(), 2)].into(),
        counts: [("trials".to_owned(), 1600)].into(),
        ..Provenance::default()
    });
    let mut learned = LearnedPolicy::new(&file);
    let n = 600;
    let learned_scores = evaluate(&mut learned, 1, n);
    let native_scores = evaluate(
        &mut LearnedPolicy::new(&PolicyFile {
            first_controller: FirstController::Random,
            ..PolicyFile::always(ContactSet::T1)
        }),
        1,
        n,
    );
    let best_single = ContactSet::ALL
        .into_iter()
        .map(|c| {
            let mut p = LearnedPolicy::new(&PolicyFile::always(c));
            (c, frac_above(&evaluate(&mut p, 1, n), 0.8))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let (learned_frac, native_frac) = (
        frac_above(&learned_scores, 0.8),
        frac_above(&native_scores, 0.8),
    );
    eprintln!(
        "learned {learned_frac:.3}, native {native_frac:.3}, best single {} {:.3}, states {}, \
         fallbacks {:?} in {} decisions",
        best_single.0,
        best_single.1,
        run.table.len(),
        learned.fallbacks(),
        learned.decisions()
    );
    // The oracle is 1.0, the best single about 2/3, natives about 1/2: a learner that does not
    // use the membership state cannot clear these bars.
    assert!(learned_frac >= 0.9, "learned {learned_frac}");
    assert!(
        learned_frac >= best_single.1 + 0.15,
        "best single {best_single:?}"
    );
    assert!(native_frac <= 0.6, "native {native_frac}");
    assert!(
        (learned.fallbacks().total() as f64) < 0.05 * learned.decisions() as f64,
        "{:?}",
        learned.fallbacks()
    );

    // policy.json round-trips and runs the same.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.json");
    learn::write_policy(&file, &path).unwrap();
    let back = PolicyFile::read(&path).unwrap();
    assert_eq!(back, file);
    let again = evaluate(&mut LearnedPolicy::new(&back), 1, n);
    assert_eq!(again, learned_scores);
}

#[test]
fn online_learning_is_deterministic_in_its_seeds() {
    let set = models();
    let settings = LearnSettings::default();
    let a = learn_online(&Toy { seed: 5 }, &set, &settings, 200, 9);
    let b = learn_online(&Toy { seed: 5 }, &set, &settings, 200, 9);
    // Trial records hold NaN (ε̇ at a segment's first probe): compare what the agent did.
    let choices = |run: &learn::qlearn::OnlineRun| -> Vec<(Vec<Option<Action>>, f64)> {
        run.trials
            .iter()
            .map(|t| {
                let actions = t.steps.iter().map(|s| s.action).collect();
                (actions, t.outcome.score)
            })
            .collect()
    };
    assert!(a.table == b.table, "same seeds, different Q-tables");
    assert!(choices(&a) == choices(&b), "same seeds, different trials");
    let c = learn_online(&Toy { seed: 5 }, &set, &settings, 200, 10);
    assert!(
        choices(&a) != choices(&c),
        "another learning seed, the same trials"
    );
}

/// docs/design.md §5's `explore`: at a converged probe terminate with probability ¼, else switch to
/// one of the other three uniformly; elsewhere switch with probability 0.1.
struct Explore {
    rng: ChaCha8Rng,
}

impl Policy for Explore {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        self.rng = ChaCha8Rng::seed_from_u64(context.seed);
        ContactSet::ALL[self.rng.random_range(0..4)]
    }
    fn act(&mut self, o: &Observation) -> Action {
        let other = |rng: &mut ChaCha8Rng| {
            let others: Vec<ContactSet> = ContactSet::ALL
                .into_iter()
                .filter(|&c| c != o.contact_set)
                .collect();
            Action::Switch(others[rng.random_range(0..3)])
        };
        if o.converged {
            if self.rng.random_bool(0.25) {
                Action::Terminate
            } else {
                other(&mut self.rng)
            }
        } else if self.rng.random_bool(0.1) {
            other(&mut self.rng)
        } else {
            Action::Keep
        }
    }
    fn end_trial(&mut self, _: &Outcome) {}
}

#[test]
fn batch_learning_from_logged_exploration_learns_the_switch() {
    let set = models();
    let estimator = Estimator::new(&set, EstimatorSettings::default());
    let env = Toy { seed: 7 };
    let mut explore = Explore {
        rng: ChaCha8Rng::seed_from_u64(0),
    };
    let mut transitions = Vec::new();
    for index in 0..1500 {
        let record = env.run_trial(
            TrialSpec {
                index,
                family: None,
            },
            &mut explore,
        );
        transitions.extend(transitions_from_record(&record, &estimator, Source::Log));
    }
    let q = QSettings::default();
    let (table, report) = learn_batch(&transitions, &q, &BatchSettings::default());
    assert_eq!(report.transitions[&Source::Log], transitions.len());
    assert!(report.last_change <= 1e-9, "{report:?}");
    let file = PolicyFile::learned(
        FirstController::Random,
        set,
        EstimatorSettings::default(),
        table,
        q,
    );
    let mut policy = LearnedPolicy::new(&file);
    let frac = frac_above(&evaluate(&mut policy, 1, 600), 0.8);
    eprintln!(
        "batch: {} transitions, {} sweeps, frac {frac:.3}, fallbacks {:?}",
        transitions.len(),
        report.sweeps,
        policy.fallbacks()
    );
    assert!(frac >= 0.85, "batch-learned {frac}");
}

#[test]
fn without_models_the_state_cannot_tell_families_apart() {
    // The same learning with no models: q is always empty, the state is the controller alone,
    // and the learner can do no better than a fixed choice per controller. The margin the
    // online test demands is the membership state's.
    let none = ModelSet::empty();
    let settings = LearnSettings::default();
    let run = learn_online(&Toy { seed: 0 }, &none, &settings, 1600, 42);
    let file = PolicyFile::learned(
        FirstController::Random,
        none,
        settings.estimator,
        run.table,
        settings.q,
    );
    let frac = frac_above(&evaluate(&mut LearnedPolicy::new(&file), 1, 600), 0.8);
    eprintln!("no models: {frac:.3}");
    assert!(frac <= 0.75, "{frac}");
}

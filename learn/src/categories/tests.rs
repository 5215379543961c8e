//! Tests of the categoriser on models whose labels are known, with noisy grasps drawn from them.

use grasp::contact::ContactSet;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::model::{FitSettings, MergeSettings, SegmentObservations};

/// (label, K, ε0) of π_T12 on three objects: distinct approaches to distinct equilibria.
const OBJECTS: [(&str, f64, f64); 3] = [
    ("cube", 0.5, 0.1),
    ("cylinder", 0.1, 0.9),
    ("prism", 0.3, 0.5),
];

/// A noisy segment of π_T12 on `object` from ε = `start`, `n` probes.
fn grasp(rng: &mut ChaCha8Rng, object: usize, n: usize) -> Vec<Observation> {
    let (_, k, e0) = OBJECTS[object];
    let mut e: f64 = rng.random_range(0.2..1.4);
    (0..n)
        .map(|i| {
            let de = -k * (e - e0) + rng.random_range(-0.01..0.01);
            e += de;
            Observation {
                probe_index: i as u32,
                contact_set: ContactSet::T12,
                epsilon: e,
                epsilon_dot: if i == 0 { f64::NAN } else { de },
                converged: false,
            }
        })
        .collect()
}

fn models(rng: &mut ChaCha8Rng, per_object: usize) -> ModelSet {
    let segments: Vec<SegmentObservations> = (0..OBJECTS.len())
        .flat_map(|o| (0..per_object).map(move |_| o))
        .map(|o| SegmentObservations {
            controller: ContactSet::T12,
            label: Some(OBJECTS[o].0.to_owned()),
            observations: grasp(rng, o, 12)
                .into_iter()
                .skip(1)
                .map(|x| (x.epsilon, x.epsilon_dot))
                .collect(),
        })
        .collect();
    crate::model::build(
        &segments,
        &FitSettings::default(),
        &MergeSettings::default(),
    )
}

#[test]
fn grasps_of_known_objects_are_named_and_pooling_helps() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let models = models(&mut rng, 10);
    let categorizer = Categorizer::new(&models, EstimatorSettings::default()).unwrap();
    assert_eq!(categorizer.labels(), ["cube", "cylinder", "prism"]);
    // Short grasps (3 probes) from held-out draws, 60 per object.
    let grasps: Vec<(usize, Vec<Observation>)> = (0..180)
        .map(|i| (i % 3, grasp(&mut rng, i % 3, 3)))
        .collect();
    let report = CategoryReport::of(
        &categorizer,
        grasps.iter().map(|(o, g)| (Some(OBJECTS[*o].0), g)),
        &POOLED_GRASPS,
    );
    assert_eq!((report.grasps, report.categorized), (180, 180));
    let one = &report.pooled[0];
    assert_eq!((one.k, one.groups), (1, 180));
    assert!(one.accuracy > 0.6, "one grasp: {one:?}");
    assert!((one.chance - 1.0 / 3.0).abs() < 1e-12);
    let five = &report.pooled[3];
    assert_eq!((five.k, five.groups), (5, 36));
    assert!(five.accuracy >= one.accuracy, "{five:?} vs {one:?}");
    assert!(five.accuracy_ci.0 > 1.0 / 3.0, "{five:?}");
    // The confusion matrix holds every prediction, its diagonal the correct ones.
    let total: u64 = five.confusion.values().flat_map(|r| r.values()).sum();
    let diagonal: u64 = five.confusion.iter().map(|(t, r)| r[t]).sum();
    assert_eq!((total, diagonal), (five.groups, five.correct));
}

#[test]
fn a_categoriser_with_the_labels_swapped_is_wrong() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut models = models(&mut rng, 10);
    // The cube's models now claim to be the cylinder's and the other way round.
    for m in &mut models.models {
        let cube = m.labels.remove("cube");
        let cylinder = m.labels.remove("cylinder");
        if let Some(c) = cube {
            m.labels.insert("cylinder".into(), c);
        }
        if let Some(c) = cylinder {
            m.labels.insert("cube".into(), c);
        }
    }
    let categorizer = Categorizer::new(&models, EstimatorSettings::default()).unwrap();
    let grasps: Vec<Vec<Observation>> = (0..60).map(|_| grasp(&mut rng, 0, 6)).collect();
    let report = CategoryReport::of(&categorizer, grasps.iter().map(|g| (Some("cube"), g)), &[1]);
    let one = &report.pooled[0];
    assert!(one.accuracy < 0.2, "{one:?}");
    assert!(one.confusion["cube"]["cylinder"] > 48, "{one:?}");
}

#[test]
fn grasps_without_a_known_label_or_evidence_are_counted_not_guessed() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let models = models(&mut rng, 4);
    let categorizer = Categorizer::new(&models, EstimatorSettings::default()).unwrap();
    let good = grasp(&mut rng, 1, 5);
    let undefined = vec![Observation {
        epsilon_dot: f64::NAN,
        ..good[1]
    }];
    // π_T1 has no models: its probes are no evidence.
    let other_controller: Vec<Observation> = good
        .iter()
        .map(|o| Observation {
            contact_set: ContactSet::T1,
            ..*o
        })
        .collect();
    let grasps: [(Option<&str>, &Vec<Observation>); 5] = [
        (Some("cylinder"), &good),
        (Some("mug"), &good),
        (None, &good),
        (Some("cylinder"), &undefined),
        (Some("cylinder"), &other_controller),
    ];
    let report = CategoryReport::of(&categorizer, grasps, &[1, 2]);
    assert_eq!(
        (
            report.grasps,
            report.categorized,
            report.unknown_label,
            report.no_evidence
        ),
        (5, 1, 2, 2)
    );
    assert_eq!(report.pooled[0].groups, 1);
    // One grasp cannot make a pair: no prediction, and the interval says so.
    assert_eq!(report.pooled[1].groups, 0);
    assert!(report.pooled[1].accuracy.is_nan());
    assert_eq!(report.pooled[1].accuracy_ci, (0.0, 1.0));
}

#[test]
fn models_of_one_label_cannot_categorise() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let mut models = models(&mut rng, 3);
    for m in &mut models.models {
        m.labels = BTreeMap::from([("cube".to_owned(), m.support)]);
    }
    let err = Categorizer::new(&models, EstimatorSettings::default()).unwrap_err();
    assert!(
        err.to_string().contains("1 object label(s) (cube)"),
        "{err}"
    );
}

#[test]
fn pooling_sums_evidence_and_ties_go_to_the_first_label() {
    let a = Evidence {
        log_scores: vec![-1.0, -2.0],
        probes: 3,
    };
    let b = Evidence {
        log_scores: vec![-2.0, -0.5],
        probes: 4,
    };
    assert_eq!(a.predict(), 0);
    assert_eq!(b.predict(), 1);
    let pooled = a.pooled(&b);
    assert_eq!(
        (pooled.log_scores.clone(), pooled.probes),
        (vec![-3.0, -2.5], 7)
    );
    assert_eq!(pooled.predict(), 1);
    let tie = Evidence {
        log_scores: vec![-1.0, -1.0],
        probes: 1,
    };
    assert_eq!(tie.predict(), 0);
}

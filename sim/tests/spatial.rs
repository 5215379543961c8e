//! The 3-D world: the planar world is its special case (fingers held to the plane within the
//! planar arcs), its recordings rebuild it from their metadata record, tilted objects are
//! simulated where they are, and a finger's reach clamps its moves within its joint limits.

use grasp::contact::{ContactSet, Finger};
use grasp::controller::{ControllerSettings, Displacement};
use grasp::math::{Real, Vector};
use grasp::policies::Native;
use grasp::trial::{Environment, ObjectFamily, TrialSpec};
use sim::hardness::HardnessTable;
use sim::{Fingers, Simulator, WorldDoc};

fn sim(world: &WorldDoc, seed: u64) -> Simulator {
    Simulator::new(world.settings(seed, ControllerSettings::default())).unwrap()
}

/// Two proportions of `n` trials each agree within 3 standard errors of their difference
/// (plus one trial, for cells near 0 or 1).
fn agree(a: Real, b: Real, n: usize) -> bool {
    let p = 0.5 * (a + b);
    let se = (2.0 * p * (1.0 - p) / n as Real).sqrt();
    (a - b).abs() <= 3.0 * se + 1.0 / n as Real
}

#[test]
fn the_planar_world_is_the_3d_world_held_to_the_plane() {
    let seed = 3;
    let n = 300;
    let planar = HardnessTable::compute(&sim(&WorldDoc::planar(), seed), n as u32);
    let spatial = HardnessTable::compute(&sim(&WorldDoc::planar_3d(), seed), n as u32);
    for family in ObjectFamily::ALL {
        for set in ContactSet::ALL {
            let (a, b) = (planar.cell(family, set), spatial.cell(family, set));
            assert!(
                agree(a.above, b.above, n),
                "{family:?} {set:?}: planar {:.3}, 3-D {:.3}",
                a.above,
                b.above
            );
            assert!((a.mean_score - b.mean_score).abs() < 0.05);
        }
    }
    assert!(agree(planar.native.above, spatial.native.above, 3 * n));

    // Scene by scene: the same objects and starts, the same true contacts (to the ray casts'
    // precision), the same first measurements up to the normals' last digits.
    let (p, s) = (
        sim(&WorldDoc::planar(), seed),
        sim(&WorldDoc::planar_3d(), seed),
    );
    for index in 0..60 {
        let spec = TrialSpec {
            index,
            family: None,
        };
        let (a, b) = (p.initial_scene(spec), s.initial_scene(spec));
        assert_eq!(a.object, b.object);
        assert!(matches!(b.fingers, Fingers::Spatial(_)));
        for finger in Finger::ALL {
            let (x, y) = (p.true_contact(&a, finger), s.true_contact(&b, finger));
            assert!((x.position - y.position).norm() < 1e-8);
            assert!((x.normal - y.normal).norm() < 1e-3);
        }
    }
}

#[test]
fn a_3d_recording_rebuilds_its_world_from_its_metadata_record() {
    let world = WorldDoc::stanford_jpl_3d();
    let a = sim(&world, 9);
    let record = a.settings().to_metadata_record();
    assert!(record.contains_key(sim::WORLD_KEY));
    // The hand travels as URDF text: the metadata record needs no file.
    assert!(record[sim::WORLD_KEY].contains("<robot"));
    let b = Simulator::from_metadata_record(&record).unwrap();
    assert_eq!(a.settings(), b.settings());
    for index in 0..20 {
        let spec = TrialSpec {
            index,
            family: None,
        };
        let (x, y) = (
            a.run_trial(spec, &mut Native::new()),
            b.run_trial(spec, &mut Native::new()),
        );
        assert_eq!(x.outcome.score.to_bits(), y.outcome.score.to_bits());
        assert_eq!(x.steps.len(), y.steps.len());
    }
    // The planar world's record has no world key, and still reads.
    let planar = sim(&WorldDoc::planar(), 9).settings().to_metadata_record();
    assert!(!planar.contains_key(sim::WORLD_KEY));
    assert!(Simulator::from_metadata_record(&planar).is_ok());
}

#[test]
fn tilted_objects_are_simulated_tilted() {
    let s = sim(&WorldDoc::stanford_jpl_3d(), 4);
    let mut tilted = 0;
    for index in 0..100 {
        let spec = TrialSpec {
            index,
            family: Some(ObjectFamily::Cylinder),
        };
        let scene = s.initial_scene(spec);
        let tilt = sim::spatial::tilt(&scene.object.pose);
        assert!(tilt <= 30f64.to_radians() + 1e-9);
        if tilt > 10f64.to_radians() {
            tilted += 1;
        }
        // Every contact lies on the tilted cylinder's side or caps: at its radius from the
        // tilted axis, or on a cap's plane.
        let radius = scene.object.dimensions[0];
        let half = 0.5 * scene.object.dimensions[1];
        for finger in Finger::ALL {
            let c = s.true_contact(&scene, finger);
            let local = scene.object.pose.inverse_transform_point(&c.position);
            let on_side = (local.x.hypot(local.y) - radius).abs() < 1e-6;
            let on_cap = (local.z.abs() - half).abs() < 1e-6;
            assert!(on_side || on_cap, "trial {index} {finger:?}: {local}");
        }
    }
    assert!(tilted > 50, "{tilted} of 100 tilted more than 10°");
}

#[test]
fn a_move_beyond_reach_is_clamped_within_the_joint_limits() {
    let s = sim(&WorldDoc::stanford_jpl_3d(), 5);
    let spec = TrialSpec {
        index: 0,
        family: Some(ObjectFamily::Cube),
    };
    let mut scene = s.initial_scene(spec);
    // Push the thumb half a metre down: under the object, out of the hanging finger's reach.
    let command = [Displacement {
        finger: Finger::T,
        displacement: Vector::new(0.0, 0.0, -0.5),
    }];
    let before = s.true_contact(&scene, Finger::T);
    s.apply(&mut scene, &command);
    let Fingers::Spatial(fingers) = &scene.fingers else {
        panic!("a 3-D scene");
    };
    assert!(fingers.clamped[0]);
    let after = s.true_contact(&scene, Finger::T);
    assert!(
        (after.position - before.position).norm() > 1e-3,
        "it moved as far as it could"
    );
    let hand = hand::Hand::new(&hand::stanford_jpl()).unwrap();
    for (q, j) in fingers.joints[0].iter().zip(hand.joints(Finger::T)) {
        assert!(j.limits[0] <= *q && *q <= j.limits[1]);
    }
    // Its fingertip is where its joints put it, on the contact's normal.
    let tip = hand.fingertip(Finger::T, &fingers.joints[0]);
    let expected = after.position + after.normal * hand.fingertip_radius();
    assert!((tip - expected).norm() < 1e-5);
    // A small move back is not clamped.
    let back = [Displacement {
        finger: Finger::T,
        displacement: (before.position - after.position) * 0.01,
    }];
    s.apply(&mut scene, &back);
    let Fingers::Spatial(fingers) = &scene.fingers else {
        panic!("a 3-D scene");
    };
    assert!(!fingers.clamped[0]);
}

#[test]
fn a_world_document_is_read_checked_and_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&path, text).unwrap();
        path.to_string_lossy().into_owned()
    };
    // The shipped 3-D world, its hand given as a URDF file beside the document.
    write("hand.urdf", hand::STANFORD_JPL_URDF);
    let mut doc = serde_json::to_value(WorldDoc::stanford_jpl_3d()).unwrap();
    let hand = &mut doc["spatial"]["reach"]["chains"]["hand"];
    hand.as_object_mut().unwrap().remove("urdf_xml");
    hand["urdf"] = "hand.urdf".into();
    let path = write("world.json", &doc.to_string());
    assert_eq!(WorldDoc::load(&path).unwrap(), WorldDoc::stanford_jpl_3d());

    for (what, text, says) in [
        ("a typo", r#"{"graspbag_world": 1, "noize": {}}"#, "noize"),
        (
            "a later format",
            r#"{"graspbag_world": 2}"#,
            "graspbag_world is 2",
        ),
        ("not JSON", "{", "not valid"),
        (
            "a missing URDF",
            &doc.to_string().replace("hand.urdf", "nowhere.urdf"),
            "nowhere.urdf",
        ),
        (
            "a bad tilt",
            &serde_json::to_string(&WorldDoc {
                spatial: Some(sim::spatial::SpatialSettings {
                    tilt_deg: [10.0, 5.0],
                    ..WorldDoc::planar_3d().spatial.unwrap()
                }),
                ..WorldDoc::planar_3d()
            })
            .unwrap(),
            "tilt_deg",
        ),
    ] {
        let path = write("bad.json", text);
        let err = WorldDoc::load(&path).unwrap_err().to_string();
        assert!(err.contains("bad.json"), "{what}: {err}");
        assert!(err.contains(says), "{what}: {err}");
    }
}

/// Fingers 1 and 2 stand side by side: with chains too, a move that would splay them past the
/// planar hand's spread limit (150°) is clamped, so π_12 cannot reach antipodal pairs.
#[test]
fn fingers_1_and_2_do_not_splay_past_the_spread_limit() {
    let s = sim(&WorldDoc::stanford_jpl_3d(), 6);
    let azimuth = |v: &Vector| v.y.atan2(v.x);
    for index in 0..20 {
        let mut scene = s.initial_scene(TrialSpec {
            index,
            family: Some(ObjectFamily::Cylinder),
        });
        // Finger 1 pushed far clockwise, away from finger 2, in small steps.
        for _ in 0..40 {
            let c = s.true_contact(&scene, Finger::F1);
            let away = Vector::z().cross(&c.normal) * -0.01;
            s.apply(
                &mut scene,
                &[Displacement {
                    finger: Finger::F1,
                    displacement: away,
                }],
            );
        }
        let Fingers::Spatial(fingers) = &scene.fingers else {
            panic!("a 3-D scene");
        };
        let spread = (azimuth(&fingers.directions[2]) - azimuth(&fingers.directions[1]))
            .rem_euclid(std::f64::consts::TAU);
        assert!(
            spread <= 150f64.to_radians() + 1e-9,
            "trial {index}: {}",
            spread.to_degrees()
        );
        assert!(
            spread > 100f64.to_radians(),
            "trial {index}: it moved: {}",
            spread.to_degrees()
        );
    }
}

//! The hand's kinematics: forward and inverse kinematics agree, limits hold, the inline form
//! builds the same chains as its URDF, and a hostile URDF is an error, never a panic.

#![allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly

use std::collections::BTreeMap;

use grasp::contact::Finger;
use grasp::math::{Point, Real};
use hand::{Frame, Hand, HandDescription, HandError, InlineFinger, InlineJoint};

/// A deterministic sequence in [0, 1).
fn unit(i: u64) -> Real {
    let x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17) ^ 0xD1B5_4A32_D192_ED03;
    (x >> 11) as Real / (1u64 << 53) as Real
}

fn random_joints(hand: &Hand, finger: Finger, seed: u64) -> Vec<Real> {
    hand.joints(finger)
        .iter()
        .enumerate()
        .map(|(i, j)| j.limits[0] + (j.limits[1] - j.limits[0]) * unit(seed * 7 + i as u64))
        .collect()
}

#[test]
fn inverse_kinematics_reaches_what_forward_kinematics_puts_within_reach() {
    let hand = Hand::new(&hand::stanford_jpl()).unwrap();
    for finger in Finger::ALL {
        assert_eq!(hand.joints(finger).len(), 3, "{finger:?} has three joints");
        let mut reached = 0;
        for seed in 0..200 {
            let q = random_joints(&hand, finger, seed);
            let target = hand.fingertip(finger, &q);
            let reach = hand.place(finger, &target, &hand.rest(finger));
            if reach.reached() {
                reached += 1;
                let again = hand.fingertip(finger, &reach.joints);
                assert!((again - target).norm() < 1e-6);
            }
            let near: Vec<Real> = q.iter().map(|v| v + 0.02).collect();
            assert!(
                hand.reach(finger, &target, &near).reached(),
                "{finger:?} {q:?}"
            );
            for (q, j) in reach.joints.iter().zip(hand.joints(finger)) {
                assert!(j.limits[0] <= *q && *q <= j.limits[1]);
            }
        }
        // From the middle of the ranges one descent can stop at a clamp short of a target the
        // finger reaches (a finger leaning out abducts the other way): the restarts find it.
        // And a move from a configuration next to the target's reaches it.
        assert_eq!(reached, 200, "{finger:?}: {reached} of 200 reached");
    }
}

#[test]
fn a_target_out_of_reach_is_clamped_within_the_limits() {
    let hand = Hand::new(&hand::stanford_jpl()).unwrap();
    let far = Point::new(0.0, 0.0, -1.0);
    for finger in Finger::ALL {
        let start = hand.rest(finger);
        let before = (hand.fingertip(finger, &start) - far).norm();
        let reach = hand.reach(finger, &far, &start);
        assert!(!reach.reached());
        assert!(reach.error > 0.5 && reach.error < before);
        assert!((hand.fingertip(finger, &reach.joints) - reach.tip).norm() < 1e-12);
        for (q, j) in reach.joints.iter().zip(hand.joints(finger)) {
            assert!(j.limits[0] <= *q && *q <= j.limits[1]);
        }
    }
    // Non-finite targets and starts neither panic nor leave the limits.
    let nan = Point::new(Real::NAN, 0.0, 0.0);
    let reach = hand.reach(Finger::T, &nan, &[Real::NAN, Real::INFINITY]);
    assert!(!reach.reached());
    assert_eq!(reach.joints.len(), 3);
}

/// The default hand written inline: the same bases, axes, limits and links as its URDF.
fn inline_stanford_jpl() -> HandDescription {
    let urdf = hand::stanford_jpl();
    let robot = urdf_rs::read_from_string(urdf.urdf_xml.as_deref().unwrap()).unwrap();
    let joint = |name: &str| {
        robot
            .joints
            .iter()
            .find(|j| j.name == name)
            .unwrap()
            .clone()
    };
    let mut inline = BTreeMap::new();
    for finger in Finger::ALL {
        let p = hand::finger_prefix(finger);
        let names = ["abduction", "proximal", "distal"].map(|n| joint(&format!("{p}_{n}")));
        let tip = joint(&format!("{p}_tip"));
        let links = [
            names[1].origin.xyz.0,
            names[2].origin.xyz.0,
            tip.origin.xyz.0,
        ];
        let joints = names
            .iter()
            .zip(links)
            .map(|(j, link)| InlineJoint {
                name: None,
                axis: j.axis.xyz.0,
                limits_deg: [j.limit.lower.to_degrees(), j.limit.upper.to_degrees()],
                link,
            })
            .collect();
        let base = Frame {
            xyz: names[0].origin.xyz.0,
            rpy: names[0].origin.rpy.0,
        };
        inline.insert(finger, InlineFinger { base, joints });
    }
    HandDescription {
        urdf_xml: None,
        tips: BTreeMap::new(),
        inline: Some(inline),
        ..urdf
    }
}

#[test]
fn inline_parts_build_the_chains_of_their_urdf() {
    let from_urdf = Hand::new(&hand::stanford_jpl()).unwrap();
    let resolved = inline_stanford_jpl()
        .resolve(std::path::Path::new("."))
        .unwrap();
    assert!(resolved.inline.is_none() && resolved.urdf_xml.is_some());
    let from_inline = Hand::new(&resolved).unwrap();
    for finger in Finger::ALL {
        for seed in 0..50 {
            let q = random_joints(&from_urdf, finger, seed);
            let a = from_urdf.fingertip(finger, &q);
            let b = from_inline.fingertip(finger, &q);
            assert!((a - b).norm() < 1e-9, "{finger:?} {q:?}: {a} vs {b}");
        }
    }
}

#[test]
fn a_urdf_file_resolves_relative_to_the_world_and_exactly_one_source_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_owned();
    std::fs::write(dir.join("h.urdf"), hand::STANFORD_JPL_URDF).unwrap();
    let by_file = HandDescription {
        urdf: Some("h.urdf".to_owned()),
        urdf_xml: None,
        ..hand::stanford_jpl()
    };
    let resolved = by_file.resolve(&dir).unwrap();
    assert_eq!(resolved, hand::stanford_jpl());
    let err = by_file.resolve(&dir.join("elsewhere")).unwrap_err();
    assert!(matches!(err, HandError::Io { .. }), "{err}");
    assert!(err.to_string().contains("h.urdf"));
    let both = HandDescription {
        urdf: Some("h.urdf".to_owned()),
        ..hand::stanford_jpl()
    };
    assert!(matches!(both.resolve(&dir), Err(HandError::Invalid { .. })));
    // A file larger than a hand's is refused before it is read whole.
    let big = std::fs::File::create(dir.join("big.urdf")).unwrap();
    big.set_len(hand::MAX_URDF_BYTES + 1).unwrap();
    let big = HandDescription {
        urdf: Some("big.urdf".to_owned()),
        urdf_xml: None,
        ..hand::stanford_jpl()
    };
    assert!(matches!(big.resolve(&dir), Err(HandError::TooLarge { .. })));
}

fn with_urdf(xml: &str) -> Result<Hand, HandError> {
    Hand::new(&HandDescription {
        urdf_xml: Some(xml.to_owned()),
        ..hand::stanford_jpl()
    })
}

#[test]
fn a_hostile_urdf_is_an_error_never_a_panic() {
    let good = hand::STANFORD_JPL_URDF;
    let cases: Vec<(&str, String)> = vec![
        ("not xml", "<robot".to_owned()),
        ("empty", String::new()),
        (
            "a mimic of a joint it does not have",
            good.replacen(
                "<axis xyz=\"0 -1 0\"/>",
                "<axis xyz=\"0 -1 0\"/><mimic joint=\"nowhere\"/>",
                1,
            ),
        ),
        (
            "a child link it does not have",
            good.replacen("<child link=\"t_tip\"/>", "<child link=\"ghost\"/>", 1),
        ),
        (
            "a cycle",
            good.replacen(
                "<parent link=\"palm\"/><child link=\"t_knuckle\"/>",
                "<parent link=\"t_tip\"/><child link=\"t_knuckle\"/>",
                1,
            ),
        ),
        (
            "limits that do not order",
            good.replacen("lower=\"0\"", "lower=\"5\"", 1),
        ),
        (
            "a floating joint",
            good.replacen("type=\"revolute\"", "type=\"floating\"", 1),
        ),
        ("a NaN origin", good.replacen("0.012 0 0", "NaN 0 0", 1)),
        (
            "no axis",
            good.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1),
        ),
        (
            "two roots",
            good.replacen(
                "<link name=\"palm\"/>",
                "<link name=\"palm\"/><link name=\"x\"/>",
                1,
            ),
        ),
    ];
    for (what, xml) in cases {
        let got = std::panic::catch_unwind(|| with_urdf(&xml));
        match got {
            Ok(Err(e)) => assert!(!e.to_string().is_empty(), "{what}"),
            Ok(Ok(_)) => panic!("{what}: accepted"),
            Err(_) => panic!("{what}: panicked"),
        }
    }
    let missing_tip = Hand::new(&HandDescription {
        tips: BTreeMap::from([
            (Finger::T, "t_tip".to_owned()),
            (Finger::F1, "t_tip".to_owned()),
            (Finger::F2, "f2_tip".to_owned()),
        ]),
        ..hand::stanford_jpl()
    });
    assert!(missing_tip.unwrap_err().to_string().contains("share a tip"));
    let palm_tip = Hand::new(&HandDescription {
        tips: BTreeMap::from([
            (Finger::T, "palm".to_owned()),
            (Finger::F1, "f1_tip".to_owned()),
            (Finger::F2, "f2_tip".to_owned()),
        ]),
        ..hand::stanford_jpl()
    });
    assert!(palm_tip.unwrap_err().to_string().contains("root link"));
}

#[test]
fn a_clone_computes_on_its_own_chains() {
    let hand = Hand::new(&hand::stanford_jpl()).unwrap();
    let other = hand.clone();
    let q = random_joints(&hand, Finger::F1, 3);
    let a = hand.fingertip(Finger::F1, &q);
    let _ = other.fingertip(Finger::F1, &hand.rest(Finger::F1));
    assert_eq!(hand.fingertip(Finger::F1, &q), a);
}

//! The C API's hand: joint targets for the run time's commands (docs/world.md "Joint
//! targets"), on probes the 3-D world measured, through the exported functions as C calls them.

// Calling the C ABI is what this test is for.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString};
use std::path::Path;

use grasp::contact::Finger;
use grasp::policies::Always;
use grasp::trial::{Environment, TrialSpec};
use graspbag_runtime::*;

fn world_file() -> CString {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/worlds/meshes.json");
    CString::new(path.to_str().unwrap()).unwrap()
}

fn last_error() -> String {
    unsafe { CStr::from_ptr(gb_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn gb_contacts(contacts: &[grasp::contact::Contact]) -> Vec<GbContact> {
    contacts
        .iter()
        .map(|c| GbContact {
            finger: c.finger.id().into(),
            in_contact: c.in_contact,
            position: [c.position.x, c.position.y, c.position.z],
            normal: [c.normal.x, c.normal.y, c.normal.z],
            normal_force: c.normal_force,
        })
        .collect()
}

/// Every command of always-T12's trials in the 3-D world gets a target whose fingertip is the
/// commanded one, or is marked clamped; the hand follows its targets through the trial.
#[test]
fn joint_targets_put_the_fingertips_where_the_run_time_commands_them() {
    let world = sim::WorldDoc::load(world_file().to_str().unwrap()).unwrap();
    let sim = sim::Simulator::new(world.settings(3, Default::default())).unwrap();
    let description =
        hand::HandDescription::load(Path::new(world_file().to_str().unwrap())).unwrap();
    let kinematics = hand::Hand::new(&description).unwrap();
    let mut gb_hand: *mut GbHand = std::ptr::null_mut();
    let mut runtime: *mut GbRuntime = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            gb_hand_new(world_file().as_ptr(), &mut gb_hand),
            GbStatus::Ok
        );
        assert_eq!(
            gb_runtime_new(c"always:T12".as_ptr(), &mut runtime),
            GbStatus::Ok
        );
        for f in 0..3 {
            assert_eq!(gb_hand_n_joints(gb_hand, f), 3);
        }
        assert_eq!(gb_hand_n_joints(gb_hand, 3), 0);
    }
    let (mut reached, mut clamped) = (0, 0);
    for index in 0..6 {
        let record = sim.run_trial(
            TrialSpec {
                index,
                family: None,
            },
            &mut Always(grasp::contact::ContactSet::T12),
        );
        let mut begun = GbBegun::default();
        unsafe {
            assert_eq!(
                gb_runtime_begin(runtime, index, 3, 0, &mut begun),
                GbStatus::Ok
            );
            assert_eq!(gb_hand_begin(gb_hand), GbStatus::Ok);
        }
        for step in &record.steps {
            let contacts = gb_contacts(&step.contacts);
            let mut out = GbStep::default();
            let mut targets = GbJointTargets::default();
            unsafe {
                assert_eq!(
                    gb_runtime_step(runtime, contacts.as_ptr(), 3, &mut out),
                    GbStatus::Ok
                );
                assert_eq!(
                    gb_hand_joint_targets(gb_hand, contacts.as_ptr(), 3, &out, &mut targets),
                    GbStatus::Ok,
                    "{}",
                    last_error()
                );
            }
            assert_eq!(targets.n_targets, out.n_commands);
            for (t, c) in targets
                .targets
                .iter()
                .zip(&out.commands)
                .take(out.n_commands as usize)
            {
                assert_eq!(t.finger, c.finger);
                assert_eq!(t.n_joints, 3);
                let finger = Finger::ALL[t.finger as usize];
                let measured = step.contacts.iter().find(|m| m.finger == finger).unwrap();
                let touching = grasp::contact::ContactPoint::new(
                    measured.position,
                    measured.normal.normalize(),
                );
                let commanded = kinematics.fingertip_centre(&touching)
                    + grasp::math::Vector::from(c.displacement);
                let tip = kinematics.fingertip(finger, &t.joints[..3]);
                assert!(((tip - commanded).norm() - t.error).abs() < 1e-9);
                if t.clamped {
                    clamped += 1;
                } else {
                    assert!(t.error < 1e-5, "{t:?}");
                    reached += 1;
                }
            }
            if out.end_reason != GbEndReason::None {
                let mut ended = GbEvent::default();
                unsafe { assert_eq!(gb_runtime_finish(runtime, &mut ended), GbStatus::Ok) };
                break;
            }
        }
    }
    assert!(
        reached > 100,
        "{reached} targets reached, {clamped} clamped"
    );

    // Refusals, by status and message.
    unsafe {
        let joints = [0.0; 8];
        assert_eq!(
            gb_hand_report(gb_hand, joints.as_ptr(), 8),
            GbStatus::ErrorHand
        );
        assert!(
            last_error().contains("the hand has 9 joints"),
            "{}",
            last_error()
        );
        let rest = [0.1; 9];
        assert_eq!(gb_hand_report(gb_hand, rest.as_ptr(), 9), GbStatus::Ok);
        let mut step = GbStep {
            n_commands: 4,
            ..GbStep::default()
        };
        let contacts = gb_contacts(
            &sim.run_trial(
                TrialSpec {
                    index: 0,
                    family: None,
                },
                &mut Always(grasp::contact::ContactSet::T12),
            )
            .steps[0]
                .contacts,
        );
        let mut targets = GbJointTargets::default();
        assert_eq!(
            gb_hand_joint_targets(gb_hand, contacts.as_ptr(), 3, &step, &mut targets),
            GbStatus::ErrorArgument
        );
        step.n_commands = 1;
        std::ptr::addr_of_mut!(step.commands[0].finger)
            .cast::<u32>()
            .write(7);
        assert_eq!(
            gb_hand_joint_targets(gb_hand, contacts.as_ptr(), 3, &step, &mut targets),
            GbStatus::ErrorArgument
        );
        assert!(last_error().contains("not a finger"), "{}", last_error());
        assert_eq!(
            gb_hand_joint_targets(gb_hand, std::ptr::null(), 3, &step, &mut targets),
            GbStatus::ErrorNull
        );
        let mut other: *mut GbHand = std::ptr::null_mut();
        assert_eq!(
            gb_hand_new(c"/nonexistent/world.json".as_ptr(), &mut other),
            GbStatus::ErrorHand
        );
        assert!(other.is_null());
        assert!(
            last_error().contains("/nonexistent/world.json"),
            "{}",
            last_error()
        );
        gb_hand_free(gb_hand);
        gb_hand_free(std::ptr::null_mut());
        gb_runtime_free(runtime);
    }
}
